"""Reading and validating traced outlines (CSV, ImageJ ROI): clear one-line errors."""

import numpy as np
import pytest

from antherjax.errors import InputError
from antherjax.fit.outline import Outline, read_outline


def _write(tmp_path, text, name="wall.csv"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _arc(n=20):
    t = np.linspace(0.2, 2.5, n)
    return np.stack([500 * np.cos(t), 500 * np.sin(t)], -1)


def _csv(points, meta=""):
    return meta + "x,y\n" + "".join(f"{x},{y}\n" for x, y in points)


def test_reads_csv_with_metadata(tmp_path):
    pts = _arc()
    out = read_outline(_write(tmp_path, _csv(pts, "# pixel_size: 0.5\n# stage: dehisced\n")))
    assert isinstance(out, Outline) and out.n == 20
    np.testing.assert_allclose(out.xy, pts)
    assert out.metadata == {"pixel_size": "0.5", "stage": "dehisced"}
    assert out.length_um == pytest.approx(500 * 2.3, rel=1e-2)


def test_pixel_units_and_image_y_axis(tmp_path):
    pts = _arc()
    text = _csv(pts, "# units: px\n# pixel_size_um: 2\n# y_axis: down\n")
    out = read_outline(_write(tmp_path, text))
    np.testing.assert_allclose(out.xy, pts * np.array([2.0, -2.0]))


@pytest.mark.parametrize(
    "text, match",
    [
        ("x,y\n1,2\n3,abc\n", "line 3: non-numeric y value 'abc'"),
        ("x,y\n" + "1,2\n" * 3 + "nan,4\n", "line 5: x is not finite"),
        ("x,y\n" + "".join(f"{i},{i * i}\n" for i in range(5)), "at least 10 points, got 5"),
        ("x,y\n" + "3,4\n" * 12, "degenerate outline"),
        ("x,y\n" + "".join(f"{i // 4},{i // 4}\n" for i in range(24)), "degenerate outline"),
        ("a,b\n1,2\n", "expected the header 'x,y'"),
        ("x,y\n1,2,3\n", "expected 2 values"),
        ("# only a comment\n", "empty outline file"),
    ],
)
def test_bad_files_give_one_line_errors(tmp_path, text, match):
    with pytest.raises(InputError, match=match) as info:
        read_outline(_write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="outline file not found"):
        read_outline(str(tmp_path / "nope.csv"))


def test_imagej_roi_roundtrip(tmp_path):
    roifile = pytest.importorskip("roifile")
    px = np.stack([np.linspace(10, 100, 15), 200 - np.linspace(0, 60, 15) ** 1.2], -1)
    roi = roifile.ImagejRoi.frompoints(px)
    path = str(tmp_path / "wall.roi")
    roi.tofile(path)
    out = read_outline(path, pixel_size_um=0.5)
    # Pixels with y down → micrometres with y up.
    np.testing.assert_allclose(out.xy, px * np.array([0.5, -0.5]), atol=0.5)
    with pytest.raises(InputError, match="pixel size"):
        read_outline(path)


def test_outline_from_array_validates():
    with pytest.raises(InputError, match="not finite"):
        Outline(np.array([[0.0, np.nan]] + [[i, i] for i in range(12)]))
    out = Outline(_arc(12))
    assert out.n == 12
