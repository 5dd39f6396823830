"""The result types: dictionaries for JSON, and the plot (drawn by antherjax.plots.fit)."""

import json


def test_fit_result_plot_and_dict(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    ax = noiseless_fit.plot()
    # Wall, mirror wall, symmetry line, data, base and tip markers; a residual panel below.
    assert len(ax.lines) == 6
    labels = [line.get_label() for line in ax.lines]
    assert "base (s = 0)" in labels and "tip (s = 1)" in labels
    assert "Fitted hydration λ0⁺" in ax.get_title() and "case II" in ax.get_title()
    axes = ax.figure.axes
    assert len(axes) == 2 and axes[1].get_ylabel() == "residual (µm)"
    d = noiseless_fit.to_dict()
    json.dumps(d)
    assert set(d["params"]) == {"lambda_plus"}
    assert {"outliers", "adequate", "warnings", "loss", "L0_um"} <= set(d)


def test_plot_draws_into_given_axes_with_title(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, ax = plt.subplots()
    assert noiseless_fit.plot(ax, title="wall 1") is ax
    assert ax.get_title() == "wall 1"
    plt.close("all")


def test_outliers_are_drawn_in_another_colour(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = noiseless_fit
    marked = type(res)(**{**{f: getattr(res, f) for f in res.__dataclass_fields__},
                          "outliers": (3, 7)})
    _, (ax, rax) = plt.subplots(2, 1)
    marked.plot(ax, residual_ax=rax)
    out = [line for line in ax.lines if line.get_label().startswith("outliers")]
    data = [line for line in ax.lines if line.get_label() == "traced outline"]
    assert len(out) == 1 and len(out[0].get_xdata()) == 2
    assert out[0].get_color() != data[0].get_color()
    assert len(data[0].get_xdata()) == res.n_points - 2
    assert any(line.get_label() == "outlier" for line in rax.lines)
    plt.close("all")


def test_plot_to_a_file_name_writes_the_figure(noiseless_fit, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = tmp_path / "fit.png"
    ax = noiseless_fit.plot(str(path))
    assert path.stat().st_size > 1000 and len(ax.figure.axes) == 2
    ax2 = noiseless_fit.plot(tmp_path / "fit2.png")  # a Path works too
    assert (tmp_path / "fit2.png").exists() and ax2 is not ax
    plt.close("all")
