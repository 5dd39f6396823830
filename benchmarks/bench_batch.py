"""Batch fitting from the command line (issue #13, item 4): prints measured figures.

Writes N synthetic outlines (cases I, II and III, hydrations across each case's range,
3 µm tracing noise, uneven clicking) to a temporary folder and times, each in a fresh
process as a user runs it:

- `antherjax fit A.csv B.csv C.csv --L0 2000 --out r.csv` (three files, one per case), and
- `antherjax fit *.csv --L0 2000 --out r.csv` (all N),

after a warm-up run of the batch (so compilation is cached, as on a user's second batch).
The cost per outline after compilation is (T_N − T_3) / (N − 3): the start-up, the shape
library and loading each case's programs are counted once. Beside it, in one process: `aj.fit_files` on the same files
warm (the same rows, no start-up), and the baseline `python -c "import jax;
jax.numpy.zeros(1)"`. There is no SciPy peer for a fit of an outline (SciPy has no model of
the wall); the in-process call is the reference.

Usage: python benchmarks/bench_batch.py [--n 40] [--repeat 2]
"""

import argparse
import glob
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import antherjax as aj

HERE = os.path.dirname(os.path.abspath(__file__))
CLI = [sys.executable, "-m", "antherjax.cli"]


def write_outlines(folder, n):
    p = aj.AntherParams.lily()
    tr = aj.transitions(p)
    # Hydrations within each case's range on the dehydration path.
    ranges = {"III": (1.1, float(tr.opening) - 0.05),
              "II": (float(tr.opening) + 0.02, float(tr.snap_through) - 0.05),
              "I": (float(tr.snap_through) + 0.05, 1.85)}
    names = list(ranges)
    rng = np.random.default_rng(0)
    for i in range(n):
        case = names[i % 3]
        lam = float(rng.uniform(*ranges[case]))
        out, _ = aj.synthetic_outline(p, lam, 2000.0, n=int(rng.integers(50, 90)), noise_um=3.0,
                                   uneven=0.3, rotation=float(rng.uniform(-0.5, 0.5)),
                                   seed=i, transitions=tr)
        out.to_csv(os.path.join(folder, f"wall_{i:03d}_{case}.csv"))


def run(args, env):
    t = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t
    if done.returncode not in (0, 3):
        sys.exit(f"command failed ({done.returncode}): {' '.join(args)}\n{done.stderr[-2000:]}")
    return elapsed


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40, help="outlines in the batch")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs of each command (best)")
    a = ap.parse_args()
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as folder:
        write_outlines(folder, a.n)
        files = sorted(glob.glob(os.path.join(folder, "*.csv")))
        out = os.path.join(folder, "rows.csv")
        one = [*CLI, "fit", *files[:3], "--L0", "2000", "--out", out]
        many = [*CLI, "fit", *files, "--L0", "2000", "--out", out]
        base = [sys.executable, "-c", "import jax; jax.numpy.zeros(1)"]
        print(f"{a.n} outlines (cases I, II, III), warm-up run of the batch ...", flush=True)
        t_first = run(many, env)
        t_base = min(run(base, env) for _ in range(a.repeat))
        t_one = min(run(one, env) for _ in range(a.repeat))
        t_many = min(run(many, env) for _ in range(a.repeat))
        aj.fit_files(files, 2000.0, progress=False)  # compile in this process
        t = time.perf_counter()
        rows = aj.fit_files(files, 2000.0, progress=False)
        t_api = time.perf_counter() - t
    per = (t_many - t_one) / (a.n - 3)
    ok = sum(1 for r in rows if not r["error"] and r["converged"])
    print(f"baseline python -c 'import jax; jax.numpy.zeros(1)': {t_base:.2f} s")
    print(f"antherjax fit, first batch run (this machine's cache state): {t_first:.1f} s")
    print(f"antherjax fit A B C (3 files, one per case) --out: {t_one:.2f} s "
          f"({t_one / t_base:.1f}x baseline)")
    print(f"antherjax fit {a.n} files --out: {t_many:.2f} s")
    print(f"per outline after compilation (CLI, (T_N - T_3)/(N - 3)): {per:.3f} s "
          f"(target <= 0.2 s)")
    print(f"aj.fit_files, {a.n} files, warm, in process: {t_api:.2f} s = "
          f"{t_api / a.n:.3f} s per outline; CLI per outline / API per outline = "
          f"{per / (t_api / a.n):.2f}")
    print(f"{ok}/{a.n} rows converged")


if __name__ == "__main__":
    main()
