"""Posterior speed and diagnostics (issue 13 item 5): prints measured figures; not a timed test.

For each outline (default: the demo walls of data/demo), in one process:

- the point fit `aj.fit_outline(..., free=FREE)`: first call (compiles) and warm (best of
  `--repeats`);
- `aj.sample_posterior(..., draws, chains)` (its own point fit included): first call and warm;
- the ratio warm posterior / warm point fit (target <= 20 for 1000 draws x 2 chains of
  (lambda_plus, phi)), R-hat, ESS, divergences, and the posterior next to the point fit's
  Laplace error bars;
- the kernel under it: one log-density value and gradient of one chain at the point fit
  (each chain runs in its own thread; warm, best of 5 x 200 calls; an internal figure,
  reported beside the public call's).

Usage: python benchmarks/bench_posterior.py [FILE ...] [--L0 2000] [--free lambda_plus,phi]
       [--draws 1000] [--chains 2] [--repeats 2] [--seeds 1,2] [--target-accept 0.9]
       [--n-steps 16]
"""

import argparse
import glob
import os
import warnings

import time

import jax
import numpy as np

import antherjax as aj
from antherjax.fit.free import FreeMap
from antherjax.fit.likelihood import make_log_density
from antherjax.fit.posterior import posterior_setup
from antherjax.fit.priors import parse_priors
from timing import first_and_best as best_of

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*")
    ap.add_argument("--L0", type=float, default=2000.0)
    ap.add_argument("--free", default="lambda_plus,phi")
    ap.add_argument("--draws", type=int, default=1000)
    ap.add_argument("--chains", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--target-accept", type=float, default=0.9,
                    help="the adaptation's target acceptance rate (sample_posterior's "
                         "target_accept)")
    ap.add_argument("--n-steps", type=int, default=16,
                    help="RK4 steps of the fixed-grid wall (sample_posterior's n_steps)")
    ap.add_argument("--seeds", default="",
                    help="further seeds (comma-separated): one warm call each, its ratio and "
                         "the chains' adapted step sizes")
    args = ap.parse_args()
    files = args.files or sorted(glob.glob(os.path.join(HERE, "..", "data", "demo", "*.csv")))
    params = aj.AntherParams.lily()
    free = tuple(args.free.split(","))
    for path in files:
        out = aj.read_outline(path)
        name = os.path.basename(path)
        res, fit_first, fit_warm = best_of(
            lambda: aj.fit_outline(out, args.L0, params, free=free), args.repeats)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            post, post_first, post_warm = best_of(
                lambda: aj.sample_posterior(out, args.L0, params, free=free, draws=args.draws,
                                            chains=args.chains, seed=0, n_steps=args.n_steps,
                                            target_accept=args.target_accept), args.repeats)
        print(f"{name}: case {post.case}; point fit first {fit_first:.1f} s, warm "
              f"{fit_warm:.2f} s; posterior {args.chains} x {args.draws} first "
              f"{post_first:.1f} s, warm {post_warm:.2f} s; ratio {post_warm / fit_warm:.1f}x")
        print(f"  warm-up {post.warmup}/chain, step sizes "
              f"{', '.join(f'{e:.2f}' for e in post.step_size)}, leapfrog/draw "
              f"{post.leapfrog_per_draw:.1f}, acceptance {post.acceptance:.2f}, divergences "
              f"{post.divergences}, noise {post.noise_um:.2f} um, model error "
              f"{post.model_error:.2g} (log-likelihood)")
        for n in post.names:
            q = post.summary[n]
            v, se = post.laplace[n]
            se_txt = f"{se:.3g}" if se is not None else "n/a"
            print(f"  {n:12s} posterior {q['mean']:.4f} sd {q['sd']:.3g} 90% [{q['q05']:.4f}, "
                  f"{q['q95']:.4f}]  R-hat {q['rhat']:.3f} ESS {q['ess']:.0f}  |  point fit "
                  f"{v:.4f} +/- {se_txt}")
        for i, a in enumerate(post.names):
            for j in range(i + 1, len(post.names)):
                fit_r = res.identifiability.correlations[i][j]
                print(f"  corr({a}, {post.names[j]}) posterior {post.correlation[i, j]:+.3f}, "
                      f"point fit {fit_r:+.3f}")
        for note in post.warnings:
            print(f"  warning: {note}")
        print(f"  one log-density value and gradient (one chain): "
              f"{gradient_ms(out, args.L0, params, res, free, args.n_steps):.3f} ms")
        for seed in [int(v) for v in args.seeds.split(",") if v.strip()]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                p = aj.sample_posterior(out, args.L0, params, free=free, draws=args.draws,
                                        chains=args.chains, seed=seed, n_steps=args.n_steps,
                                        target_accept=args.target_accept)
                dt = time.perf_counter() - t0
            print(f"  seed {seed}: warm {dt:.2f} s, ratio {dt / fit_warm:.1f}x, step sizes "
                  f"{', '.join(f'{e:.2f}' for e in p.step_size)}, leapfrog/draw "
                  f"{p.leapfrog_per_draw:.1f}, divergences {p.divergences}, ESS "
                  f"{min(p.summary[n]['ess'] for n in p.names):.0f}, model error "
                  f"{p.model_error:.2g}")


def gradient_ms(out, L0, params, fit, free, n_steps=16):
    fmap = FreeMap.of(free)
    s = posterior_setup(out, L0, params, fit, fmap, parse_priors(fmap, None), n_steps=n_steps)
    grad = jax.jit(jax.vmap(make_log_density(s.target, fmap, s.fast)[1]))
    x = s.theta0[None]
    jax.block_until_ready(grad(x))
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(200):
            r = grad(x)
        jax.block_until_ready(r)
        best = min(best, (time.perf_counter() - t) / 200 * 1e3)
    return best


if __name__ == "__main__":
    main()
