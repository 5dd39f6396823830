"""A result's `.plot()` takes a file name in place of Axes (plots.target)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from antherjax.plots.target import axes_and_path, write  # noqa: E402


def test_a_file_name_is_not_taken_for_axes(tmp_path):
    _, ax = plt.subplots()
    assert axes_and_path(ax) == (ax, None)
    assert axes_and_path(None) == (None, None)
    assert axes_and_path(tmp_path / "a.png") == (None, str(tmp_path / "a.png"))
    assert write(ax, None) is ax
    assert write(ax, str(tmp_path / "a.png")) is ax
    assert (tmp_path / "a.png").stat().st_size > 0
    plt.close("all")


def test_equilibrium_and_transitions_plot_to_a_file(lily, lily_transitions, tmp_path):
    import antherjax as aj

    eq = aj.equilibrium(lily, 1.6)
    eq.plot(str(tmp_path / "eq.png"))
    lily_transitions.plot(str(tmp_path / "tr.png"))
    assert (tmp_path / "eq.png").stat().st_size > 1000
    assert (tmp_path / "tr.png").stat().st_size > 1000
    plt.close("all")
