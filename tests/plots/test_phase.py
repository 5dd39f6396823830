"""The phase diagram's drawing (the verdicts themselves: tests/analysis/test_phenotype.py)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from antherjax.analysis.phenotype import phase_diagram  # noqa: E402
from antherjax.plots.phase import plot_phase_diagram  # noqa: E402


@pytest.fixture(scope="module")
def grid():
    # The grid of tests/analysis/test_phenotype.py (one compilation of the batched evaluation).
    return dict(f_values=np.array([0.3, 0.5, 0.75, 1.0, 1.25]), S_values=np.array([0.5, 1.0, 2.0, 4.0]))


def test_plot_phase_diagram(grid, tmp_path):
    out = tmp_path / "pd.png"
    fig = plot_phase_diagram(phase_diagram(**grid), out=str(out))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "endothecial thickening fraction f"
    assert ax.get_ylabel() == "epidermal stiffening factor S" and ax.get_yscale() == "log"
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"fails to open", "partly opens", "opens"} <= labels
    assert any("wild type" in t.get_text() for t in ax.texts)
    assert out.stat().st_size > 10_000
    plt.close(fig)


def test_phase_diagram_plot_method_draws_the_same_map(grid, tmp_path):
    fig = phase_diagram(**grid).plot(out=str(tmp_path / "pd.png"))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "endothecial thickening fraction f"
    assert (tmp_path / "pd.png").stat().st_size > 10_000
    plt.close(fig)
