"""Sweeps streamed to a CSV file: written as they complete, resumed when rerun, split over
processes and merged back in design order.

The file has one row per parameter set of the design, in design order: the varied
parameters, then the quantity's outputs (`antherjax.analysis.sweep.OUTPUTS`), then `ok`
(`True`/`False`) and `error` (empty, or why the set failed; its outputs are then `nan`). Floats
are written with `repr`, so they read back bit for bit.

**Streaming and resume.** Rows go through the jitted batch in chunks
([`antherjax.analysis.sweep.sweep_chunks`][]) and each chunk is appended and flushed as soon
as it is done, so an interrupted sweep keeps what it computed. Rerunning the same command
reads the file first: its header must be the one this sweep writes and its rows must be the
first rows of the design (their parameters are compared exactly), and only the rest is
computed. A last line cut short by the interruption is dropped.

**Several processes.** Of the rows not yet in the file, process `i` of `P` takes rows
`i, i + P, i + 2P, …` (strided, so that a grid's expensive corner is shared) and streams
them to its own part file `OUT.part-i-of-P.csv` (resumed the same way). When every process is
done, process 0 interleaves the parts back into design order, appends them to `OUT` and
removes them. Part files need no network — only a filesystem that every process sees, as a
cluster's shared home or scratch is — and the merge needs nothing but a barrier.
"""

from __future__ import annotations

import csv
import math
import os
import sys

import numpy as np
from tqdm.auto import tqdm

from ..errors import InputError
from .sweep import OUTPUTS, sweep_chunks


def header(ranges, quantity: str) -> list[str]:
    """The CSV columns of a sweep.

    **Arguments:** `ranges` (the varied parameters), `quantity` (of the sweep's `OUTPUTS`).

    **Returns:** the varied names, the quantity's outputs, `ok`, `error`.
    """
    return [r.name for r in ranges] + list(OUTPUTS[quantity]) + ["ok", "error"]


def part_path(out: str, process_id: int, num_processes: int) -> str:
    """The part file of a distributed sweep.

    **Arguments:** `out` (the sweep's CSV), `process_id` of `num_processes`.

    **Returns:** `OUT.part-I-of-P.csv`.
    """
    return f"{out}.part-{process_id}-of-{num_processes}.csv"


def _text(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    value = float(value)
    return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else repr(value))


def _drop_partial_line(path: str) -> None:
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


def read_done(path: str, columns: list[str], x: np.ndarray, rows=None) -> int:
    """How many rows of a sweep `path` already holds (0 if it does not exist).

    **Arguments:**

    - `path`: the CSV (or part) file; `columns`: the header this sweep writes.
    - `x`: the design, an (n, D) array of the varied values; `rows`: the design indices the
      file's rows are expected to be, in order (default all of them).

    **Returns:** the number of complete rows, each checked to hold exactly its design values.

    **Raises:** [`antherjax.InputError`][] (one line) if the header differs, a row's parameters
    are not the design's, or the file holds more rows than expected.
    """
    if not os.path.exists(path):
        return 0
    _drop_partial_line(path)
    rows = np.arange(x.shape[0]) if rows is None else np.asarray(rows)
    d = x.shape[1]
    with open(path, newline="") as f:
        reader = csv.reader(f)
        found = next(reader, None)
        if found is None:
            return 0
        if found != columns:
            raise InputError(
                f"{path} has columns {','.join(found)}, this sweep writes {','.join(columns)}: "
                "use another --out (or the same --quantity and --vary)")
        k = 0
        for k, line in enumerate(reader, start=1):
            if k > rows.size:
                raise InputError(f"{path} has more rows than this design ({rows.size}): "
                                 "use another --out (or the same --samples)")
            try:
                values = [float(v) for v in line[:d]]
            except ValueError:
                values = None
            if len(line) != len(columns) or values != x[rows[k - 1]].tolist():
                raise InputError(
                    f"row {k} of {path} is not row {int(rows[k - 1]) + 1} of this design: rerun "
                    "with the same --vary, --samples, --design and --seed, or use another --out")
    return k


def _open(path: str, columns: list[str]):
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    f = open(path, "a", newline="")
    writer = csv.writer(f, lineterminator="\n")
    if new:
        writer.writerow(columns)
        f.flush()
    return f, writer


def write_rows(path: str, pmat: np.ndarray, x: np.ndarray, rows, *, ranges, quantity: str,
               formulation: str = "thin", path_kind: str = "dehydration", chunk=None,
               numerics=None, progress: bool = True, desc: str | None = None) -> dict:
    """Compute design rows `rows` and append them to `path` as they complete (resuming).

    **Arguments:**

    - `path`: the CSV (or part) file; rows it already holds are skipped (see `read_done`).
    - `pmat`: (n, 8) packed parameter vectors of the whole design; `x`: its (n, D) varied
      values; `rows`: the design indices to compute, in the order written.
    - `ranges`, `quantity`, `formulation`, `path_kind` (the equilibrium path), `chunk`,
      `numerics`: as [`antherjax.analysis.sweep.sweep_chunks`][].
    - `progress`: a tqdm bar on stderr.

    **Returns:** `{"rows", "computed", "failed"}` counts of this file.
    """
    rows = np.asarray(rows, dtype=np.int64)
    columns = header(ranges, quantity)
    done = read_done(path, columns, x, rows)
    todo = rows[done:]
    failed = 0
    f, writer = _open(path, columns)
    bar = tqdm(total=rows.size, initial=done, unit="set", desc=desc or quantity,
               file=sys.stderr, disable=not progress or todo.size == 0, mininterval=0.5,
               dynamic_ncols=True)
    try:
        for start, out in sweep_chunks(pmat[todo], quantity=quantity, formulation=formulation,
                                       path=path_kind, chunk=chunk, numerics=numerics):
            k = len(out["error"])
            for j in range(k):
                i = todo[start + j]
                writer.writerow([_text(v) for v in x[i]]
                                + [_text(out[name][j]) for name in OUTPUTS[quantity]]
                                + [_text(out["ok"][j]), out["error"][j]])
            f.flush()
            failed += int(k - np.count_nonzero(out["ok"]))
            bar.update(k)
    finally:
        bar.close()
        f.close()
    return {"rows": int(rows.size), "computed": int(todo.size), "failed": failed}


def count_rows(path: str) -> int:
    """Count the data rows of a CSV file without parsing it (cheap enough to poll).

    **Arguments:** `path`, a CSV file with a header line.

    **Returns:** the number of complete lines after the header (0 if the file is missing).
    """
    try:
        with open(path, "rb") as f:
            return max(f.read().count(b"\n") - 1, 0)
    except OSError:
        return 0


def merge_parts(out: str, x: np.ndarray, remaining, num_processes: int, *, ranges,
                quantity: str) -> int:
    """Interleave the part files of `num_processes` processes into `out` in design order.

    Process `i` wrote design rows `remaining[i::num_processes]`; each part is checked to be
    complete (`read_done`) before anything is appended, then the parts are removed.

    **Arguments:** `out`, the sweep's CSV; `x`, the design's varied values; `remaining`, the
    design indices the processes shared; `num_processes`; `ranges`, `quantity` (the header).

    **Returns:** the number of rows appended.
    """
    remaining = np.asarray(remaining, dtype=np.int64)
    columns = header(ranges, quantity)
    parts = [part_path(out, i, num_processes) for i in range(num_processes)]
    lines = []
    for i, part in enumerate(parts):
        share = remaining[i::num_processes]
        if read_done(part, columns, x, share) != share.size:
            raise InputError(f"{part} is incomplete: rerun the same command to finish it")
        with open(part, newline="") as f:
            lines.append(list(csv.reader(f))[1:])
    f, writer = _open(out, columns)
    try:
        for k in range(remaining.size):
            writer.writerow(lines[k % num_processes][k // num_processes])
    finally:
        f.close()
    for part in parts:
        os.remove(part)
    return int(remaining.size)


def read_sweep(path: str) -> dict:
    """Read a sweep's CSV back.

    **Arguments:** `path`, a file written by `antherjax sweep`.

    **Returns:** `{column: NumPy array}`: floats (bit for bit what was computed), `ok` as
    booleans, `error` as a list of strings.
    """
    with open(path, newline="") as f:
        reader = csv.reader(f)
        columns = next(reader)
        data = list(reader)
    out = {}
    for j, name in enumerate(columns):
        values = [row[j] for row in data]
        if name == "error":
            out[name] = values
        elif name == "ok":
            out[name] = np.array([v == "True" for v in values])
        else:
            out[name] = np.array([float(v) for v in values])
    return out


def sweep_to_csv(out: str, pmat: np.ndarray, x: np.ndarray, *, ranges, quantity: str,
                 formulation: str = "thin", path_kind: str = "dehydration", chunk=None,
                 numerics=None, progress: bool = True, process_id: int = 0,
                 num_processes: int = 1, barrier=None) -> dict:
    """Run (or resume) a whole sweep into `out`: this process's share of the rows not yet there.

    **Arguments:**

    - `out`: the CSV file; `pmat`, `x`: the design as packed rows and varied values.
    - `process_id`, `num_processes`: this process's place (1 process: rows go straight into
      `out`; several: into part files, merged by process 0).
    - `barrier`: a callable every process calls once its part is done (e.g.
      [`antherjax.analysis.distributed.barrier`][]); required when `num_processes > 1`.
    - the others as `write_rows`.

    **Returns:** `{"rows", "computed", "failed"}` counts of this process's share, plus
    `"total"`, the design size, and `"merged"`, the rows process 0 appended from the parts.
    """
    columns = header(ranges, quantity)
    done = read_done(out, columns, x)
    remaining = np.arange(done, x.shape[0])
    if num_processes == 1:
        # `out` holds design rows 0, 1, ... in order: `write_rows` skips those already there.
        info = write_rows(out, pmat, x, np.arange(x.shape[0]), ranges=ranges, quantity=quantity,
                          formulation=formulation, path_kind=path_kind, chunk=chunk,
                          numerics=numerics, progress=progress)
        return {**info, "total": int(x.shape[0]), "merged": 0}
    if barrier is None:
        raise InputError("a sweep over several processes needs a barrier")
    share = remaining[process_id::num_processes]
    info = write_rows(part_path(out, process_id, num_processes), pmat, x, share, ranges=ranges,
                      quantity=quantity, formulation=formulation, path_kind=path_kind,
                      chunk=chunk, numerics=numerics, progress=progress,
                      desc=f"{quantity} [{process_id}/{num_processes}]")
    barrier("antherjax-sweep-parts-written")
    merged = 0
    if process_id == 0:
        merged = merge_parts(out, x, remaining, num_processes, ranges=ranges, quantity=quantity)
    barrier("antherjax-sweep-merged")
    return {**info, "total": int(x.shape[0]), "merged": merged}
