"""Timing helpers shared by the benchmarks, and the path to the SciPy peers in `tests/`.

The peers (`tests/peers.py`) need SciPy, a test-only dependency, so they live with the tests;
importing this module puts `tests/` on `sys.path` so that `import peers` works here too.
"""

from __future__ import annotations

import pathlib
import statistics
import sys
import time

_TESTS = pathlib.Path(__file__).resolve().parents[1] / "tests"
if str(_TESTS) not in sys.path:
    sys.path.insert(0, str(_TESTS))


def median_time(fn, repeats, warmup=1):
    """Median wall time of `fn()` over `repeats` calls after `warmup` calls; and its last value."""
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def first_and_best(fn, repeats=3):
    """`fn()`'s last value, the time of its first call (compilation included) and the best of
    `repeats` later calls."""
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, first, best
