r"""Fits of many outline files: [`antherjax.fit_files`][], the rows of
`antherjax fit A.csv B.csv … --out results.csv`.

Every file is read and fitted on its own, so a file that cannot be read (a missing header, a
wrong separator, too few points) or fitted (no case can be started) gets its row with `error`
filled in and costs the others nothing. The readable outlines are fitted by
[`antherjax.fit.single.iter_fits`][]: one shape library and, as the outlines are padded to one
length, one compiled program for them all. Rows are handed to `on_row` as soon as they are
known (the CLI writes each to its CSV file then), so an interrupted batch keeps what it
finished.

A row has the columns of [`antherjax.fit.batch.columns`][]: `file`, `case`, each free
parameter and its `_stderr` (empty where not identifiable), `L0_um`, `rms_um`, `n_points`,
`n_outliers`, `converged`, `adequate`, `stable`, `warnings` (sentences joined by " | ") and
`error` (empty when the file was fitted).
"""

from __future__ import annotations

import csv
import os
import sys
import time
from typing import Callable, Sequence

from ..errors import AntherError, one_line
from .free import FreeMap
from .outline import check_length, read_outline
from .results import FitResult
from .single import iter_fits

#: Columns before and after the free parameters' (value, stderr) pairs.
HEAD = ("file", "case")
TAIL = ("L0_um", "rms_um", "n_points", "n_outliers", "converged", "adequate", "stable",
        "warnings", "error", "time_s")


def columns(free) -> list:
    """The CSV columns of a batch fitting the parameters `free` (names or comma list)."""
    names = FreeMap.of(free, length=True).names
    return [*HEAD, *(c for n in names for c in (n, f"{n}_stderr")), *TAIL]


def result_row(path: str, res: FitResult, seconds: float) -> dict:
    """The batch row of one fitted file."""
    row = {"file": path, "case": res.case}
    for name in res.names:
        row[name] = res.values[name]
        row[f"{name}_stderr"] = res.stderr[name]
    row.update(L0_um=res.L0_um, rms_um=res.rms_um, n_points=res.n_points,
               n_outliers=len(res.outliers), converged=bool(res.converged),
               adequate=bool(res.adequate), stable=res.stable,
               warnings=" | ".join(res.warnings), error="", time_s=round(seconds, 3))
    return row


def error_row(path: str, err: BaseException, seconds: float = 0.0) -> dict:
    """The batch row of a file that could not be read or fitted."""
    return {"file": path, "case": "", "converged": False, "adequate": False,
            "error": one_line(err), "time_s": round(seconds, 3)}


def fit_files(
    paths: Sequence[str | os.PathLike],
    L0_um: float | None = None,
    params=None,
    *,
    pixel_size_um: float | None = None,
    on_row: Callable[[dict, FitResult | None], None] | None = None,
    progress: bool | None = None,
    **fit_options,
) -> list:
    r"""Fit every outline file of a batch with the same model; a bad file is its row's error.

    **Arguments:**

    - `paths`: outline files (anything [`antherjax.read_outline`][] reads).
    - `L0_um`: the walls' reference length $L_0^*$ (µm) for every file; `None`: each file's
      own `# L0_um:` line (a file without one gets an error row).
    - `params`, `fit_options`: as [`antherjax.fit_outline`][] (`free`, `loss`, `cases`,
      `mirror`, ...), shared by all files.
    - `pixel_size_um`: µm per pixel, for files in pixels.
    - `on_row`: called with each row and its `FitResult` (`None` for an error row) as soon as
      the row is known, in the order of `paths`.
    - `progress`: a tqdm bar on stderr (default: when there is more than one file).

    **Returns:** one row (dict; keys from [`antherjax.fit.batch.columns`][]) per path, in
    order. Arguments shared by all files (an unknown free name, a bad preset) raise an
    `AntherError` before any file is read.
    """
    paths = [os.fspath(p) for p in paths]
    if not paths:
        raise AntherError("no outline files to fit")
    FreeMap.of(fit_options.get("free", "lambda_plus"), length=True)
    if L0_um is not None:
        check_length(L0_um)
    outlines, failed = {}, {}
    for i, path in enumerate(paths):
        try:
            outlines[i] = read_outline(path, pixel_size_um=pixel_size_um)
        except Exception as err:  # a binary file, a folder: still that file's row only
            failed[i] = err
    show = len(paths) > 1 if progress is None else bool(progress)
    bar = None
    if show:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(paths), unit="file", desc="fit", file=sys.stderr, leave=False)
    rows = []
    fits = iter(())
    if outlines:
        fits = iter_fits(list(outlines.values()), L0_um, params, errors="yield", **fit_options)
    t_last = time.perf_counter()
    try:
        for i, path in enumerate(paths):
            res = None
            if i in failed:
                row = error_row(path, failed[i])
            else:
                res = next(fits)  # arguments shared by all files raise here, on the first
                now = time.perf_counter()
                if isinstance(res, Exception):
                    row, res = error_row(path, res, now - t_last), None
                else:
                    row = result_row(path, res, now - t_last)
            t_last = time.perf_counter()
            rows.append(row)
            if on_row is not None:
                on_row(row, res)
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(os.path.basename(path)[-24:], refresh=False)
    finally:
        if bar is not None:
            bar.close()
    return rows


class CsvRows:
    """Writes batch rows to a CSV file as they come (flushed each row: an interrupted batch
    keeps the rows it finished). Use as a context manager; `write(row, res)` is an `on_row`."""

    def __init__(self, path: str | os.PathLike, free):
        self.path = os.fspath(path)
        self.fields = columns(free)

    def __enter__(self):
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._fh, fieldnames=self.fields, restval="",
                                      extrasaction="ignore")
        self._writer.writeheader()
        self._fh.flush()
        return self

    def write(self, row: dict, res=None) -> None:
        self._writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
        self._fh.flush()

    def __exit__(self, *exc):
        self._fh.close()
        return False
