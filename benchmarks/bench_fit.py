"""Fitting speed (issue #4): prints measured figures; not a timed test.

- single outline, 1 free parameter (λ0⁺) and 3 free parameters (λ0⁺, Φ, θ0), all three cases
  tried, warm (second call; compilation excluded and reported separately);
- a batch of N outlines (default 100) fitted by `fit_outlines` (one batched (lax.map)
  Levenberg–Marquardt solve per case).

Usage: python benchmarks/bench_fit.py [--batch N]
"""

import argparse
import time

import numpy as np

import antherjax as aj


def timed(fn, repeats=3):
    t = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, first, best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--skip-batch", action="store_true")
    args = ap.parse_args()
    p = aj.AntherParams.lily()
    tr = aj.transitions(p)
    out, _ = aj.synthetic_outline(p, 1.6, 2000.0, n=60, noise_um=3.0, rotation=0.7, seed=1,
                                  transitions=tr)
    for free in ("lambda_plus", "lambda_plus,phi,theta0"):
        res, first, warm = timed(lambda: aj.fit_outline(out, 2000.0, p, free=free))
        print(f"single fit, free={free}: first call {first:.1f} s (compiles), warm {warm:.2f} s; "
              f"case {res.case}, rms {res.rms_um:.2f} um")
    res, first, warm = timed(lambda: aj.fit_outline(out, 2000.0, p, cases=("II",),
                                                    check_stability=False))
    print(f"single fit, case II forced, lambda_plus free: warm {warm:.3f} s")
    if args.skip_batch:
        return
    rng = np.random.default_rng(0)
    outs = [aj.synthetic_outline(p, float(lam), 2000.0, n=50, noise_um=3.0,
                                 rotation=float(rng.uniform(-3, 3)), seed=i, transitions=tr)[0]
            for i, lam in enumerate(rng.uniform(1.2, 1.8, args.batch))]
    t = time.perf_counter()
    rs = aj.fit_outlines(outs, 2000.0, p, check_stability=False)
    first = time.perf_counter() - t
    t = time.perf_counter()
    rs = aj.fit_outlines(outs, 2000.0, p, check_stability=False)
    warm = time.perf_counter() - t
    print(f"batch of {args.batch}: first call {first:.1f} s, warm {warm:.1f} s "
          f"({warm / args.batch:.2f} s per outline); converged {sum(r.converged for r in rs)}")


if __name__ == "__main__":
    main()
