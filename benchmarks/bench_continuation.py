"""Cold and warm run times of `transitions` and of the whole Fig. 2b diagram (`continuation`).

Cold = first call in a fresh process (compilation included, no persistent cache);
warm = median of repeated calls with new parameter values each time (no recompilation).

    .venv/bin/python benchmarks/bench_continuation.py [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import antherjax as aj


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    rows = {}
    t, tr = _timed(lambda: aj.transitions(aj.AntherParams.lily()))
    rows["transitions cold"] = t
    t, diagram = _timed(lambda: aj.continuation(aj.AntherParams.lily(), transitions=tr))
    rows["continuation cold (transitions given)"] = t
    warm_tr, warm_diag, points = [], [], []
    for i in range(args.repeats):
        # A slightly different Φ each time: warm means no recompilation, not a cached answer.
        params = aj.AntherParams.lily(phi=5.0 + 0.01 * (i + 1))
        t, tr_i = _timed(lambda: aj.transitions(params))
        float(tr_i.fold)
        warm_tr.append(t)
        t, d = _timed(lambda: aj.continuation(params))
        warm_diag.append(t)
        points.append(d.n_points)
    rows["transitions warm"] = statistics.median(warm_tr)
    rows["continuation warm (incl. transitions)"] = statistics.median(warm_diag)
    if args.json:
        print(json.dumps({"times_s": rows, "points": points[-1]}, indent=2))
        return rows
    print(f"Fig. 2b diagram: {points[-1]} points over all branches")
    for key, value in rows.items():
        print(f"  {key:40s} {value * 1e3:9.1f} ms")
    return rows


if __name__ == "__main__":
    main()
