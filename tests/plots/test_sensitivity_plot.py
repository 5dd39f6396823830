import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from antherjax.plots.sensitivity import plot_sensitivity  # noqa: E402


def test_the_bar_chart_writes_a_png(tmp_path):
    one = {"S1": 0.8, "S1_conf": 0.1, "ST": 0.85, "ST_conf": 0.05, "dgsm": 0.02, "dgsm_bound": 1.3}
    two = {"S1": 0.1, "S1_conf": 0.05, "ST": 0.15, "ST_conf": 0.02, "dgsm": 0.2, "dgsm_bound": 0.2}
    data = {"quantity": "fold", "lambda_plus": None, "samples": 64, "evaluations": 256,
            "dgsm_samples": 16, "ranges": {"phi": [2, 10], "theta0": [1.9, 2.4]},
            "indices": {"phi": one, "theta0": two}}
    path = tmp_path / "s.png"
    fig = plot_sensitivity(data, path=str(path))
    assert path.stat().st_size > 10_000 and len(fig.axes) == 2
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["Φ", "θ0"]
    plt.close(fig)
