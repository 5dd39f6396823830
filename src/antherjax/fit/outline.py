r"""Traced locule-wall outlines: reading (CSV, ImageJ/Fiji ROI), validation, the `Outline` type.

**CSV format.** A header line `x,y`, then one point per line in micrometres, ordered from the
locule base to the wall tip (an outline traced tip → base is detected and fitted the right
way round). Placement and rotation are arbitrary (the fit estimates them). Also read: tab- or
semicolon-separated tables, decimal commas (with those separators), extra columns (the ones
named `x`/`X`/`x_um`/`X (µm)` and `y` … are used) and ImageJ/Fiji "Results" tables (an
index column and `X`, `Y` headers: image coordinates, y down). Lines starting with `#` are
comments; `# key: value` lines are kept as metadata. Keys understood:

- `units: px` with `pixel_size_um: 0.65` — the coordinates are pixels; they are multiplied
  by the pixel size. (Default units: µm.)
- `y_axis: down` — image convention (y grows downwards); y is negated on reading so that the
  outline is not mirrored. (Default: `up`; `down` for ImageJ Results tables.)
- `L0_um: 2000` — the wall's reference length, used by the fit when none is given.

**ROI files** (`.roi`, or a `.zip` of ROIs: the first polyline/polygon/freehand ROI is used)
are read with `roifile`. ROI coordinates are pixels with y down, so `pixel_size_um` must be
given (argument or the ROI's own scale is unknown to ImageJ files) and y is negated.

**Orientation convention** (what `mirror=False` of the fit assumes): walking along the outline
from base to tip, the symmetry line (stomium side) lies on the left, i.e. a closed wall curls
anticlockwise (MODEL.md §1). Traces of the other locule of a pair need `mirror=True`.

Every problem with a file raises [`antherjax.errors.InputError`][] with a one-line message.
"""

from __future__ import annotations

import csv
import math
import os
import re

import equinox as eqx
import numpy as np

from ..errors import InputError, ParameterError

#: Fewest points an outline may have.
MIN_POINTS = 10


class Outline(eqx.Module):
    """A traced wall: points (µm) ordered from the locule base to the wall tip.

    **Fields:** `xy` (float64 NumPy array, shape (n, 2), micrometres), `metadata` (dict of the
    file's `# key: value` lines), `source` (file name or a description).
    """

    xy: np.ndarray
    metadata: dict = eqx.field(static=True, default_factory=dict)
    source: str = eqx.field(static=True, default="")

    def __init__(self, xy, metadata=None, source: str = ""):
        self.xy = validate_points(xy, source or "outline")
        self.metadata = dict(metadata or {})
        self.source = source

    @property
    def n(self) -> int:
        return int(self.xy.shape[0])

    @property
    def length_um(self) -> float:
        """Polyline length of the traced points (µm)."""
        return float(np.sum(np.hypot(*np.diff(self.xy, axis=0).T)))

    @classmethod
    def read(cls, path, *, pixel_size_um: float | None = None) -> "Outline":
        """Read a CSV (`.csv`, `.txt`) or ImageJ ROI (`.roi`, `.zip`) outline."""
        return read_outline(path, pixel_size_um=pixel_size_um)

    def to_csv(self, path, *, metadata: dict | None = None) -> None:
        """Write the outline in the CSV format above (µm)."""
        meta = {**self.metadata, **(metadata or {})}
        meta.pop("units", None)
        meta.pop("pixel_size_um", None)
        meta.pop("y_axis", None)
        with open(path, "w") as fh:
            for key, value in meta.items():
                fh.write(f"# {key}: {value}\n")
            fh.write("x,y\n")
            for x, y in self.xy:
                fh.write(f"{x:.6f},{y:.6f}\n")

    def __repr__(self) -> str:
        return f"Outline(n={self.n}, length={self.length_um:.1f} um, source={self.source!r})"


def validate_points(xy, where: str = "outline") -> np.ndarray:
    """Check an (n, 2) point array: finite, at least `MIN_POINTS` distinct points, extent > 0."""
    try:
        arr = np.asarray(xy, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: points must be numbers") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{where}: expected an (n, 2) array of x, y points, got shape {arr.shape}")
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        raise InputError(f"{where}: point {int(np.argmax(bad)) + 1} is not finite (NaN or inf)")
    if arr.shape[0] < MIN_POINTS:
        raise InputError(
            f"{where}: an outline needs at least {MIN_POINTS} points, got {arr.shape[0]}"
        )
    step = np.hypot(*np.diff(arr, axis=0).T)
    extent = float(np.max(np.ptp(arr, axis=0)))
    if extent == 0.0 or not np.any(step > 0):
        raise InputError(f"{where}: degenerate outline (all points coincide)")
    distinct = 1 + int(np.sum(step > 1e-9 * extent))
    if distinct < MIN_POINTS:
        raise InputError(
            f"{where}: degenerate outline (only {distinct} distinct consecutive points; "
            f"need {MIN_POINTS})"
        )
    # Keep distinct consecutive points only (duplicates carry no information).
    keep = np.concatenate([[True], step > 1e-9 * extent])
    return arr[keep]


def _parse_float(text: str, where: str, lineno: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}, line {lineno}: non-numeric {column} value {text.strip()!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{where}, line {lineno}: {column} is not finite ({text.strip()})")
    return value


#: Separators tried, in order, on the header line.
SEPARATORS = (("\t", "tab"), (";", "semicolon"), (",", "comma"))
#: A number written with a decimal comma ("1,5", "-0,25e3").
_DECIMAL_COMMA = re.compile(r"^[+-]?\d*,\d+([eE][+-]?\d+)?$|^[+-]?\d+,\d*([eE][+-]?\d+)?$")
#: Column names of an index column (ImageJ/Fiji's Results tables have an unnamed one).
_INDEX_NAMES = ("", " ", "#", "index", "n", "no", "nr", "point")
#: Columns that mark an ImageJ/Fiji Results table besides X and Y.
_IMAGEJ_COLUMNS = {"area", "mean", "min", "max", "slice", "ch", "frame", "counter", "count",
                   "xm", "ym", "length", "angle"}


def _column_key(name: str) -> str:
    """'X (µm)', 'x_um', ' Y ' → 'x', 'y'; other names lower-cased."""
    key = re.sub(r"[\(\[].*?[\)\]]", "", name).strip().strip('"').strip().lower()
    for suffix in ("_um", "_µm", "_px", " um", " µm"):
        if key.endswith(suffix):
            key = key[: -len(suffix)].strip()
    return key


def _split(line: str, sep):
    if sep is None:
        return line.split()
    return [f.strip() for f in next(csv.reader([line], delimiter=sep))]


def read_csv(path, *, pixel_size_um: float | None = None) -> Outline:
    """Read a table of points: the CSV format of this module's docstring, and tables as users
    export them — tab- or semicolon-separated, decimal commas (with a tab or semicolon
    separator), extra columns, and ImageJ/Fiji "Results" tables (an index column, `X` and `Y`
    headers; image coordinates, so y is taken to point down unless a `y_axis` line says
    otherwise)."""
    name = os.path.basename(str(path))
    if not os.path.isfile(path):
        raise InputError(f"outline file not found: {path}")
    metadata: dict = {}
    points = []
    header = None
    try:
        with open(path, encoding="utf-8-sig") as fh:
            lines = fh.readlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read outline file {path}: {err}") from None
    expected = ("expected a header naming the x and y columns: 'x,y' (comma, tab or semicolon "
                "separated) or an ImageJ/Fiji Results table with X and Y columns")
    for lineno, raw in enumerate(lines, start=1):
        line = raw.rstrip("\r\n")
        if not line.strip():
            continue
        if line.lstrip().startswith("#"):
            body = line.strip()[1:].strip()
            if ":" in body:
                key, value = body.split(":", 1)
                metadata[key.strip()] = value.strip()
            continue
        if header is None:
            sep, sep_name = next(((c, n) for c, n in SEPARATORS if c in line),
                                 (None, "whitespace"))
            fields = _split(line, sep)
            keys = [_column_key(f) for f in fields]
            if "x" not in keys or "y" not in keys:
                raise InputError(f"{name}, line {lineno}: no x and y columns in the header "
                                 f"{line.strip()!r}; {expected}")
            ix, iy = keys.index("x"), keys.index("y")
            imagej = ("X" in [f.strip() for f in fields] and
                      (keys[0] in _INDEX_NAMES or bool(_IMAGEJ_COLUMNS & set(keys))))
            header = (sep, sep_name, len(fields), ix, iy, imagej)
            continue
        sep, sep_name, width, ix, iy, _ = header
        fields = _split(line, sep)
        if len(fields) != width:
            hint = (": decimal commas in a comma-separated file? save it with a semicolon or a "
                    "tab as the separator" if sep == "," and len(fields) > width else "")
            raise InputError(f"{name}, line {lineno}: expected {width} values separated by "
                             f"{sep_name} as in the header, got {len(fields)}{hint}")
        if sep != ",":
            fields = [f.replace(",", ".") if _DECIMAL_COMMA.match(f) else f for f in fields]
        points.append((_parse_float(fields[ix], name, lineno, "x"),
                       _parse_float(fields[iy], name, lineno, "y")))
    if header is None:
        raise InputError(f"{name}: empty outline file (no header line); {expected}")
    imagej = header[5]
    if imagej:
        metadata.setdefault("format", "ImageJ Results table")
    xy = np.array(points, dtype=np.float64).reshape(-1, 2)
    units = metadata.get("units", "um").lower()
    if units in ("px", "pixel", "pixels") or (imagej and pixel_size_um is not None):
        size = pixel_size_um if pixel_size_um is not None else metadata.get("pixel_size_um")
        if size is None:
            raise InputError(f"{name}: units are pixels but no pixel_size_um is given")
        xy = xy * _pixel_size(size, name)
    elif units not in ("um", "µm", "micrometre", "micrometres", "micron", "microns"):
        raise InputError(f"{name}: unknown units {units!r} (use 'um' or 'px')")
    if metadata.get("y_axis", "down" if imagej else "up").lower() == "down":
        xy = xy * np.array([1.0, -1.0])
    return Outline(xy, metadata=metadata, source=name)


def _pixel_size(value, name) -> float:
    try:
        size = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: pixel_size_um must be a number, got {value!r}") from None
    if not (math.isfinite(size) and size > 0):
        raise InputError(f"{name}: pixel_size_um must be > 0, got {value!r}")
    return size


def read_roi(path, *, pixel_size_um: float | None = None) -> Outline:
    """Read an ImageJ/Fiji ROI (`.roi`, or the first line-type ROI of a `.zip`)."""
    name = os.path.basename(str(path))
    if not os.path.isfile(path):
        raise InputError(f"outline file not found: {path}")
    if pixel_size_um is None:
        raise InputError(f"{name}: ImageJ ROIs are in pixels; give the pixel size (µm/pixel)")
    size = _pixel_size(pixel_size_um, name)
    import roifile

    try:
        rois = roifile.roiread(path)
    except Exception as err:  # roifile raises assorted errors on bad files
        raise InputError(f"{name}: not a readable ImageJ ROI file ({err})") from None
    if not isinstance(rois, list):
        rois = [rois]
    for roi in rois:
        coords = np.asarray(roi.coordinates(), dtype=np.float64)
        if coords.ndim == 2 and coords.shape[0] >= 2:
            xy = coords * np.array([size, -size])  # pixels, y down → µm, y up
            return Outline(xy, metadata={"pixel_size_um": size, "roi_name": roi.name}, source=name)
    raise InputError(f"{name}: no polyline, polygon or freehand ROI in the file")


def read_outline(path, *, pixel_size_um: float | None = None) -> Outline:
    """Read an outline by extension: `.roi`/`.zip` via roifile, anything else as CSV."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputError(f"outline file not found: {path}")
    if path.lower().endswith((".roi", ".zip")):
        return read_roi(path, pixel_size_um=pixel_size_um)
    return read_csv(path, pixel_size_um=pixel_size_um)


def length_from(outlines, L0_um):
    """`L0_um`, or (when it is None) the `L0_um` line of the outlines' metadata."""
    if L0_um is not None:
        return L0_um
    found = set()
    for o in outlines:
        meta = o.metadata if isinstance(o, Outline) else {}
        if "L0_um" not in meta:
            raise ParameterError("no wall length: give L0 (the wall's reference length in "
                                 "micrometres; --L0 on the command line) or put a '# L0_um: "
                                 "VALUE' line in the outline file")
        try:
            found.add(float(meta["L0_um"]))
        except (TypeError, ValueError):
            raise ParameterError(f"the outline's L0_um line is not a number: "
                                 f"{meta['L0_um']!r}") from None
    if len(found) != 1:
        raise ParameterError("the outlines' L0_um lines differ: give L0_um")
    return found.pop()


def lengths_from(outlines, L0_um) -> list:
    """One L0 per outline: a number, or a sequence of numbers and `None`s (metadata)."""
    if L0_um is None or isinstance(L0_um, (int, float)):
        if L0_um is None:
            return [length_from([o], None) for o in outlines]
        return [L0_um] * len(outlines)
    lengths = list(L0_um)
    if len(lengths) != len(outlines):
        raise ParameterError(f"{len(lengths)} lengths L0_um for {len(outlines)} outlines")
    return [length_from([o], L) for o, L in zip(outlines, lengths)]


def check_length(L0_um) -> float:
    """A wall length L0 in µm, checked (a positive finite number)."""
    if isinstance(L0_um, bool) or not (isinstance(L0_um, (int, float)) and math.isfinite(L0_um)
                                       and L0_um > 0):
        raise ParameterError(f"L0 must be a positive length in micrometres, got {L0_um!r}")
    return float(L0_um)
