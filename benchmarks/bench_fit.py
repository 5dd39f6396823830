"""Fitting speed (issue #4): prints measured figures; not a timed test.

- single outline, 1 free parameter (λ0⁺) and 3 free parameters (λ0⁺, Φ, θ0), all three cases
  tried, warm (second call; compilation excluded and reported separately);
- a batch of N outlines (default 100) fitted by `fit_outlines` (one shape library shared by
  the batch; the outlines are fitted one after another).

- with `--shared N`: N outlines of one anther (hydrations 1.2-1.8) sharing Φ, started 20 %
  off (Φ = 4 for a true 5): `fit_shared` (profile Gauss–Newton; and with an optax Adam phase)
  against `fit_joint` (one Levenberg–Marquardt solve over everything), at N and, for
  `fit_shared` alone, at 4 N.

- robust against plain (issue 13): the default robust fit (`loss="cauchy"`: soft-L1 over the
  cases, then Cauchy on the winner, error bars from the sandwich) against `loss="linear"` on
  the same outlines (a clean case II wall, the same with 6 of 80 points mis-clicked by
  150 µm, an open wall), warm; prints the ratios (target ≤ 1.5).

Usage: python benchmarks/bench_fit.py [--batch N] [--skip-batch] [--shared N] [--robust-only]
"""

import argparse
import time

import numpy as np

import antherjax as aj
from timing import first_and_best as timed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument("--shared", type=int, default=0)
    ap.add_argument("--robust-only", action="store_true")
    args = ap.parse_args()
    p = aj.AntherParams.lily()
    tr = aj.transitions(p)
    robust_bench(p, tr)
    if args.robust_only:
        return
    out, _ = aj.synthetic_outline(p, 1.6, 2000.0, n=60, noise_um=3.0, rotation=0.7, seed=1,
                                  transitions=tr)
    for free in ("lambda_plus", "lambda_plus,phi,theta0"):
        res, first, warm = timed(lambda: aj.fit_outline(out, 2000.0, p, free=free))
        print(f"single fit, free={free}: first call {first:.1f} s (compiles), warm {warm:.2f} s; "
              f"case {res.case}, rms {res.rms_um:.2f} um")
    res, first, warm = timed(lambda: aj.fit_outline(out, 2000.0, p, cases=("II",),
                                                    check_stability=False))
    print(f"single fit, case II forced, lambda_plus free: warm {warm:.3f} s")
    if args.shared:
        shared_bench(p, tr, args.shared)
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
    steps = [c["steps"] for r in rs for c in r.candidates if c.get("steps") is not None]
    print(f"batch of {args.batch}: first call {first:.1f} s, warm {warm:.1f} s "
          f"({warm / args.batch:.2f} s per outline); converged {sum(r.converged for r in rs)}; "
          f"{len(steps)} cases fitted, {np.mean(steps):.1f} Levenberg-Marquardt steps each")


def robust_bench(p, tr, repeats=5):
    """Warm time of the default robust fit over the plain least-squares fit, same outlines."""
    good, _ = aj.synthetic_outline(p, 1.50, 2000.0, n=80, noise_um=3.0, rotation=0.6, seed=11,
                                   transitions=tr)
    rng = np.random.default_rng(2)
    xy = good.xy.copy()
    idx = rng.choice(np.arange(5, 75), 6, replace=False)
    ang = rng.uniform(0, 2 * np.pi, 6)
    xy[idx] += 150.0 * np.stack([np.cos(ang), np.sin(ang)], -1)
    open_wall, _ = aj.synthetic_outline(p, 1.2, 2000.0, n=60, noise_um=3.0, rotation=-0.4,
                                        seed=4, transitions=tr)
    ratios = []
    for label, out in (("clean case II wall", good), ("6 of 80 points mis-clicked", aj.Outline(xy)),
                       ("open case III wall", open_wall)):
        times = {}
        for loss in ("linear", "cauchy"):
            res, first, warm = timed(lambda: aj.fit_outline(out, 2000.0, p, loss=loss), repeats)
            times[loss] = warm
            print(f"  {label}, loss={loss}: warm {warm:.3f} s (first {first:.1f} s); case "
                  f"{res.case}, lambda_plus {res.values['lambda_plus']:.4f} +/- "
                  f"{res.stderr['lambda_plus']:.4f}, outliers {len(res.outliers)}, "
                  f"adequate {res.adequate}")
        ratios.append(times["cauchy"] / times["linear"])
        print(f"robust / plain, {label}: {ratios[-1]:.2f}x (target <= 1.5)", flush=True)
    print(f"robust / plain: median {np.median(ratios):.2f}x, max {np.max(ratios):.2f}x")


def shared_bench(p, tr, n):
    import optax

    from antherjax.fit.shared import fit_shared

    rng = np.random.default_rng(1)
    start = p.replace(phi=4.0)
    for size, joint in ((n, True), (4 * n, False)):
        lams = rng.uniform(1.2, 1.8, size)
        outs = [aj.synthetic_outline(p, float(lam), 2000.0, n=50, noise_um=3.0,
                                     rotation=float(rng.uniform(-3, 3)), seed=100 + i,
                                     transitions=tr)[0] for i, lam in enumerate(lams)]
        runs = [("fit_shared (profile Gauss-Newton)", lambda: fit_shared(outs, 2000.0, start)),
                ("fit_shared + optax.adam(0.05) phase", lambda: fit_shared(
                    outs, 2000.0, start, optimizer=optax.adam(0.05), batch_size=4, epochs=3))]
        if joint:
            runs.append(("fit_joint (LM over everything)",
                         lambda: aj.fit_joint(outs, 2000.0, start, shared=("phi",))))
        for label, fn in runs:
            res, first, warm = timed(fn, repeats=1)
            print(f"{size} outlines sharing phi, {label}: warm {warm:.1f} s (first {first:.1f} s);"
                  f" phi = {res.values['phi']:.3f} +- {res.stderr['phi'] or float('nan'):.3f}"
                  f" (true 5), converged {res.converged}")


if __name__ == "__main__":
    main()
