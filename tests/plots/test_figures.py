import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from antherjax.plots import figures  # noqa: E402


def test_figure_2b_draws_every_branch_and_the_paths(lily_diagram, tmp_path):
    out = tmp_path / "f2b.png"
    fig = figures.figure_2b(diagram=lily_diagram, out=str(out))
    ax = fig.axes[0]
    labels = [l.get_label() for l in ax.get_lines()]
    for wanted in ("case I", "case II", "case II (unstable)", "case III", "dehydration path",
                   "rehydration path"):
        assert wanted in labels
    dashed = [l for l in ax.get_lines() if l.get_label() == "case II (unstable)"][0]
    assert dashed.get_linestyle() == "--"
    assert out.stat().st_size > 10_000
    plt.close(fig)


def test_figure_2a_has_closed_and_open_panels(lily_diagram, tmp_path):
    fig = figures.figure_2a(diagram=lily_diagram, out=str(tmp_path / "f2a.png"))
    closed, opened = fig.axes
    grey = [l for l in closed.get_lines() if l.get_color() == "0.7"]
    assert len(grey) >= 4  # unattained case II shapes, both locules
    # Open walls never cross the symmetry line; their mirror images stay on the other side.
    for line in opened.get_lines():
        x = np.asarray(line.get_xdata())
        if len(x) > 10:
            assert np.all(x >= -1e-9) or np.all(x <= 1e-9)
    plt.close(fig)


def test_figure_3_greys_the_wild_type(lily_diagram, tmp_path):
    import antherjax as aj

    fig = figures.figure_3(lily_diagram, aj.continuation(aj.AntherParams.mutant()),
                           out=str(tmp_path / "f3.png"))
    ax = fig.axes[0]
    wt = [l for l in ax.get_lines() if l.get_label().startswith("wild type")]
    assert wt and all(l.get_color() == "0.65" for l in wt)
    assert any(p.get_label() == "normal range (speculated)" for p in ax.patches)
    plt.close(fig)
