"""The result types: dictionaries for JSON, and the plot (drawn by antherjax.plots.fit)."""

import json


def test_fit_result_plot_and_dict(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    ax = noiseless_fit.plot()
    assert len(ax.lines) == 4
    d = noiseless_fit.to_dict()
    json.dumps(d)
    assert set(d["params"]) == {"lambda_plus"}


def test_plot_draws_into_given_axes_with_title(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, ax = plt.subplots()
    assert noiseless_fit.plot(ax, title="wall 1") is ax
    assert ax.get_title() == "wall 1"
    plt.close("all")
