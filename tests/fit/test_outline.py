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
        ("a,b\n1,2\n", "no x and y columns in the header 'a,b'"),
        ("x,y\n1,2,3\n", "expected 2 values separated by comma"),
        ("x,y\n1,5,2,5\n", "decimal commas in a comma-separated file"),
        ("x;y\n1,5,2,5\n", "expected 2 values separated by semicolon"),
        ("1,2\n3,4\n", "no x and y columns in the header"),
        ("x,y\n" + "".join(f"{i},{i * i}\n" for i in range(12)).replace("5,25", "5;25"),
         "line 7: expected 2 values"),
        ("# only a comment\n", "empty outline file"),
    ],
)
def test_bad_files_give_one_line_errors(tmp_path, text, match):
    with pytest.raises(InputError, match=match) as info:
        read_outline(_write(tmp_path, text))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("sep", ["\t", ";"])
def test_tab_and_semicolon_tables_with_decimal_commas(tmp_path, sep):
    pts = _arc()
    body = "".join(f"{x:.4f}{sep}{y:.4f}\n".replace(".", ",") for x, y in pts)
    out = read_outline(_write(tmp_path, f"# L0_um: 1500\nX (µm){sep}Y (µm)\n" + body))
    np.testing.assert_allclose(out.xy, pts, atol=1e-4)
    assert out.metadata["L0_um"] == "1500"


def test_imagej_results_table_index_column_and_y_down(tmp_path):
    pts = _arc()
    # Fiji's Results window saved as CSV: an unnamed index column, X and Y (and others).
    text = " ,X,Y,Slice\n" + "".join(f"{i + 1},{x},{y},1\n" for i, (x, y) in enumerate(pts))
    out = read_outline(_write(tmp_path, text))
    np.testing.assert_allclose(out.xy, pts * np.array([1.0, -1.0]))  # image y points down
    assert out.metadata["format"] == "ImageJ Results table"
    # Tab-separated (Results.xls / .tsv), in pixels with --pixel-size.
    text = " \tX\tY\n" + "".join(f"{i + 1}\t{x}\t{y}\n" for i, (x, y) in enumerate(pts))
    out = read_outline(_write(tmp_path, text, "Results.xls"), pixel_size_um=0.5)
    np.testing.assert_allclose(out.xy, pts * np.array([0.5, -0.5]))


def test_extra_columns_and_unit_suffixes(tmp_path):
    pts = _arc()
    text = "id,x_um,y_um,note\n" + "".join(f"{i},{x},{y},ok\n" for i, (x, y) in enumerate(pts))
    np.testing.assert_allclose(read_outline(_write(tmp_path, text)).xy, pts)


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
