"""Cost of the study commands as a user runs them: `antherjax sweep` and `antherjax sensitivity`.

Each command runs as its own process (as from a shell) with the persistent compilation cache
in a fresh folder, twice: cold (compiling) and warm (the cache filled, as every later run).
Reported: wall-clock seconds and the CPU seconds of the process (user + system), which on a
shared machine is the fairer measure of what an idle one would take.

    .venv/bin/python benchmarks/bench_study.py [--opening-n 10000] [--transitions-n 64]
        [--fold-n 16] [--processes 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

EXE = os.path.join(os.path.dirname(sys.executable), "antherjax")
VARY = "phi=2:10,beta=0.1:0.4,theta0=1.9:2.4"


def timed(args, env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    run = subprocess.run([EXE, *args], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed: {run.stderr.strip().splitlines()[-1]}")
    return wall, cpu, run.stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--opening-n", type=int, default=10_000)
    ap.add_argument("--transitions-n", type=int, default=64)
    ap.add_argument("--fold-n", type=int, default=16, help="Saltelli base points (0: skip)")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--only", default="opening,transitions,processes,fold",
                    help="which of opening,transitions,processes,fold to run")
    args = ap.parse_args(argv)
    only = set(args.only.split(","))
    folder = tempfile.mkdtemp(prefix="bench_study_")
    env = dict(os.environ, ANTHERJAX_CACHE=os.path.join(folder, "cache"))
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    jobs = [
        ("opening", "sweep opening", args.opening_n,
         ["sweep", "--quantity", "opening", "--vary", VARY, "--samples", str(args.opening_n)]),
        ("transitions", "sweep transitions", args.transitions_n,
         ["sweep", "--quantity", "transitions", "--vary", VARY, "--samples",
          str(args.transitions_n)]),
        ("processes", f"sweep transitions --processes {args.processes}", args.transitions_n,
         ["sweep", "--quantity", "transitions", "--vary", VARY, "--samples",
          str(args.transitions_n), "--processes", str(args.processes)]),
    ]
    if args.fold_n:
        jobs.append(("fold", f"sensitivity fold N={args.fold_n}", None,
                     ["sensitivity", "--quantity", "fold", "--vary", VARY, "--samples",
                      str(args.fold_n)]))
    for key, name, n, cmd in jobs:
        if key not in only:
            continue
        for kind in ("cold", "warm"):
            out = os.path.join(folder, f"{name.replace(' ', '_')}_{kind}.csv")
            extra = ["--out", out, "--no-progress"] if cmd[0] == "sweep" else ["--no-progress"]
            wall, cpu, stdout = timed(cmd + extra, env)
            per = (f", {1e3 * wall / n:.3g} ms wall / {1e3 * cpu / n:.3g} ms CPU per set"
                   if n else "")
            print(f"{name:38s} {kind}: {wall:7.1f} s wall, {cpu:7.1f} s CPU{per}")
            if cmd[0] == "sensitivity" and kind == "warm":
                print("    " + stdout.splitlines()[4])
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
