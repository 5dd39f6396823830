"""Fresh-process costs of what users type: the CLI, a first fit, the README's quick start.

Each row is one new Python process, timed end to end (wall clock), beside the process a user
cannot avoid, `python -c "import jax; jax.numpy.zeros(1)"`, timed in the same run between the
rows (the host is shared, so the ratio to the baseline measured alongside is the steadier
figure). Every command runs against one cache directory (`--cache`, default a new temporary
one): the first run of a command is the machine's first (it exports and compiles), the later
runs are what every later process pays.

    .venv/bin/python benchmarks/bench_startup.py [--repeat 3] [--cache DIR] [--json]
        [--rows equilibrium,transitions,fit,first_fit,quick_start,posterior]

Nothing is asserted: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = pathlib.Path(sys.executable).parent
WALL = ROOT / "data" / "demo" / "lily_closed_case_ii.csv"

FIRST_FIT = f"""
import antherjax as aj
res = aj.fit_outline(aj.read_outline({str(WALL)!r}), 2000.0)
print(res.values["lambda_plus"])
"""


def quick_start() -> str:
    """The README's Python quick start, as a user would paste it."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```python\n(.*?)```", text, re.S)
    return block.group(1)


def _time(cmd, env) -> float:
    start = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    seconds = time.perf_counter() - start
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{out.stderr[-2000:]}")
    return seconds


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="later runs of each row")
    ap.add_argument("--cache", default=None, help="cache directory (default: a new empty one)")
    ap.add_argument("--rows", default="equilibrium,transitions,fit,first_fit,quick_start")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    cache = args.cache or tempfile.mkdtemp(prefix="antherjax-bench-")
    env = {**os.environ, "ANTHERJAX_CACHE": cache}
    py, cli = str(BIN / "python"), str(BIN / "antherjax")
    commands = {
        "equilibrium": [cli, "equilibrium", "--lambda-plus", "1.6"],
        "transitions": [cli, "transitions"],
        "fit": [cli, "fit", str(WALL), "--L0", "2000"],
        "first_fit": [py, "-c", FIRST_FIT],
        "quick_start": [py, "-c", quick_start()],
        # Not in the default rows: it needs the posterior extra (BlackJAX) and takes ~1 min.
        "posterior": [cli, "posterior", str(WALL), "--L0", "2000"],
    }
    baseline_cmd = [py, "-c", "import jax; jax.numpy.zeros(1)"]
    baselines, rows = [], {}
    for name in args.rows.split(","):
        cmd = commands[name]
        baselines.append(_time(baseline_cmd, env))
        first = _time(cmd, env)
        later = []
        for _ in range(args.repeat):
            later.append(_time(cmd, env))
            baselines.append(_time(baseline_cmd, env))
        rows[name] = dict(first_s=first, later_s=statistics.median(later), runs=later)
        if not args.json:
            print(f"  {name:12s} first {first:7.1f} s   later {statistics.median(later):6.2f} s"
                  f"  (runs {', '.join(f'{t:.2f}' for t in later)})", flush=True)
    base = statistics.median(baselines)
    for r in rows.values():
        r["later_over_baseline"] = r["later_s"] / base
    out = dict(cache=cache, baseline_s=base, baselines=baselines, rows=rows)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"  baseline python -c 'import jax; jax.numpy.zeros(1)': {base:.2f} s "
              f"(median of {len(baselines)})")
        for name, r in rows.items():
            print(f"  {name:12s} later / baseline = {r['later_over_baseline']:.2f}x")
    return out


if __name__ == "__main__":
    main()
