"""The posterior likelihood's chord steps against plain Newton (fit.likelihood.CHORD_BELOW):
prints measured times and agreement; not a timed test.

For each outline (default: the closed-form-free demo walls, cases I and II), in one process:
the point fit, a short posterior (300 draws a chain) for realistic positions, then the
log-density value and gradient of one chain as the chains call it (inside one compiled
`lax.scan` of 400 evaluations near the point fit), traced once with chord steps
(`CHORD_BELOW` as shipped) and once with plain Newton (`CHORD_BELOW = 0`: a fresh Jacobian
every step), the two alternated `--repeats` times (min and median ms); and the largest
difference of the two log densities and gradients at the draws.

Usage: python benchmarks/bench_chord.py [FILE ...] [--L0 2000] [--repeats 6]
"""

import argparse
import os
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

import antherjax as aj
import antherjax.fit.likelihood as lik
from antherjax.fit.free import FreeMap, to_fit
from antherjax.fit.likelihood import from_z
from antherjax.fit.posterior import posterior_setup
from antherjax.fit.priors import parse_priors

HERE = os.path.dirname(os.path.abspath(__file__))
FREE = ("lambda_plus", "phi")


def thetas_of(post, target, fmap):
    """The posterior's draws as the chains' unconstrained positions θ."""
    nat = np.stack([post.samples[n].ravel() for n in fmap.names], 1)
    place = post.placement.reshape(-1, post.placement.shape[-1])
    z = np.concatenate([to_fit(nat, fmap.log), place], 1)
    off, wid = np.asarray(target.offset), np.asarray(target.width)
    return jnp.asarray(np.array([from_z(row, off, wid, fmap.size) for row in z]))


def variant(chord_below, target, fmap, spec, theta0, steps, thetas):
    """(values and gradients at `thetas`, compiled 400-call loop), both traced with
    `chord_below` (a module constant read while tracing: every trace happens here)."""
    saved = lik.CHORD_BELOW
    lik.CHORD_BELOW = chord_below
    try:
        vg = lik.make_log_density(target, fmap, spec)[1]
        batch = jax.jit(jax.vmap(vg))

        @jax.jit
        def loop(th0):
            def body(c, e):
                v, g = vg(th0 + e)
                return c + v + g.sum(), None
            return jax.lax.scan(body, 0.0, steps)[0]

        jax.block_until_ready(loop(theta0))
        values = [np.asarray(a) for a in batch(thetas)]
    finally:
        lik.CHORD_BELOW = saved
    return values, loop


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*")
    ap.add_argument("--L0", type=float, default=2000.0)
    ap.add_argument("--repeats", type=int, default=6)
    args = ap.parse_args()
    files = args.files or [os.path.join(HERE, "..", "data", "demo", f) for f in (
        "lily_curled_case_i.csv", "lily_closed_case_ii.csv", "lily_partial_case_ii.csv")]
    params = aj.AntherParams.lily()
    fmap = FreeMap.of(FREE)
    for path in files:
        out = aj.read_outline(path)
        fit = aj.fit_outline(out, args.L0, params, free=FREE)
        s = posterior_setup(out, args.L0, params, fit, fmap, parse_priors(fmap, None))
        if s.fast.case == 3:
            print(f"{os.path.basename(path)}: case III, a closed form: no Newton solve")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            post = aj.sample_posterior(out, args.L0, params, free=FREE, fit=fit, draws=300)
        th = thetas_of(post, s.target, fmap)
        theta0 = jnp.asarray(s.theta0)
        steps = 1e-3 * jax.random.normal(jax.random.PRNGKey(0), (400, theta0.shape[0]))
        runs = {"chord": variant(lik.CHORD_BELOW, s.target, fmap, s.fast, theta0, steps, th),
                "plain Newton": variant(0.0, s.target, fmap, s.fast, theta0, steps, th)}
        (v_c, g_c), (v_p, g_p) = (runs[k][0] for k in runs)
        both = np.isfinite(v_c) & np.isfinite(v_p)
        times = {k: [] for k in runs}
        for _ in range(args.repeats):
            for k, (_, loop) in runs.items():
                t = time.perf_counter()
                jax.block_until_ready(loop(theta0))
                times[k].append((time.perf_counter() - t) / len(steps) * 1e3)
        txt = ", ".join(f"{k} min {min(v):.3f} median {np.median(v):.3f} ms"
                        for k, v in times.items())
        rel = np.max(np.abs(g_c[both] - g_p[both]) / (np.abs(g_p[both]) + 1e-8))
        print(f"{os.path.basename(path)}: value and gradient in a compiled loop: {txt}; "
              f"ratio of medians {np.median(times['plain Newton']) / np.median(times['chord']):.2f}; "
              f"at {len(th)} draws finite {int(both.sum())} / {int(np.isfinite(v_p).sum())}, "
              f"max |dlogp| {np.max(np.abs(v_c[both] - v_p[both])):.1e}, max relative dgrad "
              f"{rel:.1e}", flush=True)


if __name__ == "__main__":
    main()
