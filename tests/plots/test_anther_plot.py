"""The whole-anther pictures: the 3D PNG and the GIF film are written, with the frames asked."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest
from PIL import Image

from antherjax.analysis.anther import anther_front
from antherjax.analysis.profile import AntherProfile
from antherjax.plots.anther import animate_anther, describe, film_hydrations


@pytest.fixture(scope="module")
def front():
    return anther_front(AntherProfile.lily(5))


def test_png_has_a_3d_panel_per_hydration_and_the_thresholds(front, tmp_path):
    fig = front.plot([1.9, 1.5], n=11)
    axes = fig.get_axes()
    assert [a.name for a in axes] == ["3d", "3d", "rectilinear"]
    assert axes[0].get_title() == "λ0⁺ = 1.900: closed"
    assert axes[1].get_title().startswith("λ0⁺ = 1.500: open ") and "from each tip" in \
        axes[1].get_title()
    path = tmp_path / "anther.png"
    fig.savefig(path, dpi=40)
    plt.close(fig)
    assert path.stat().st_size > 5000


def test_gif_film_is_written_with_its_frames(front, tmp_path):
    out = tmp_path / "anther.gif"
    info = animate_anther(front, str(out), frames=2, dpi=30, n=11)
    assert info["frames"] == 4  # dehydration then rehydration
    with Image.open(out) as im:
        assert im.n_frames == 4
    seq = film_hydrations(front, 3)
    wet, dry = front.hydration_range()
    assert seq[0] == ("dehydration", wet) and seq[2] == ("dehydration", dry)
    assert seq[-1] == ("rehydration", wet)
    assert describe(front, dry - 0.1).endswith("open along its whole length")
