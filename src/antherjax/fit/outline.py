r"""Traced locule-wall outlines: reading (CSV, ImageJ/Fiji ROI), validation, the `Outline` type.

**CSV format.** A header line `x,y`, then one point per line in micrometres, ordered from the
locule base to the wall tip. Placement and rotation are arbitrary (the fit estimates them).
Lines starting with `#` are comments; `# key: value` lines are kept as metadata. Two keys
are understood:

- `units: px` with `pixel_size_um: 0.65` — the coordinates are pixels; they are multiplied
  by the pixel size. (Default units: µm.)
- `y_axis: down` — image convention (y grows downwards); y is negated on reading so that the
  outline is not mirrored. (Default: `up`.)

**ROI files** (`.roi`, or a `.zip` of ROIs: the first polyline/polygon/freehand ROI is used)
are read with `roifile`. ROI coordinates are pixels with y down, so `pixel_size_um` must be
given (argument or the ROI's own scale is unknown to ImageJ files) and y is negated.

**Orientation convention** (what `mirror=False` of the fit assumes): walking along the outline
from base to tip, the symmetry line (stomium side) lies on the left, i.e. a closed wall curls
anticlockwise (MODEL.md §1). Traces of the other locule of a pair need `mirror=True`.

Every problem with a file raises [`antherjax.errors.InputError`][] with a one-line message.
"""

from __future__ import annotations

import math
import os

import equinox as eqx
import numpy as np

from ..errors import InputError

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


def read_csv(path, *, pixel_size_um: float | None = None) -> Outline:
    """Read the CSV outline format of this module's docstring."""
    name = os.path.basename(str(path))
    if not os.path.isfile(path):
        raise InputError(f"outline file not found: {path}")
    metadata: dict = {}
    points = []
    header_seen = False
    try:
        with open(path, encoding="utf-8-sig") as fh:
            lines = fh.readlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read outline file {path}: {err}") from None
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if ":" in body:
                key, value = body.split(":", 1)
                metadata[key.strip()] = value.strip()
            continue
        fields = [f.strip() for f in line.split(",")]
        if not header_seen:
            if [f.lower() for f in fields[:2]] != ["x", "y"] or len(fields) != 2:
                raise InputError(f"{name}, line {lineno}: expected the header 'x,y', got {line!r}")
            header_seen = True
            continue
        if len(fields) != 2:
            raise InputError(f"{name}, line {lineno}: expected 2 values 'x,y', got {len(fields)}")
        points.append(
            (_parse_float(fields[0], name, lineno, "x"), _parse_float(fields[1], name, lineno, "y"))
        )
    if not header_seen:
        raise InputError(f"{name}: empty outline file (no 'x,y' header)")
    xy = np.array(points, dtype=np.float64).reshape(-1, 2)
    units = metadata.get("units", "um").lower()
    if units in ("px", "pixel", "pixels"):
        size = pixel_size_um if pixel_size_um is not None else metadata.get("pixel_size_um")
        if size is None:
            raise InputError(f"{name}: units are pixels but no pixel_size_um is given")
        xy = xy * _pixel_size(size, name)
    elif units not in ("um", "µm", "micrometre", "micrometres", "micron", "microns"):
        raise InputError(f"{name}: unknown units {units!r} (use 'um' or 'px')")
    if metadata.get("y_axis", "up").lower() == "down":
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
