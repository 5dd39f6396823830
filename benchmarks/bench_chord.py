"""The posterior likelihood's Newton solve as shipped against the variants it replaced:
prints measured times and agreement; not a timed test.

For each outline (default: the closed-form-free demo walls, cases I and II), in one process:
the point fit, a short posterior (300 draws a chain) for realistic positions, then the
log-density value and gradient of one chain as the chains call it (inside one compiled
`lax.scan` of 400 evaluations near the point fit), traced once as shipped and once per
variant, all alternated `--repeats` times (min and median ms), with the largest difference
of each variant's log densities and gradients from the shipped ones at the draws. Variants:

- `plain Newton`: `CHORD_BELOW = 0`, a fresh Jacobian every step (no chord steps);
- `forward-mode loop Jacobian`: the loop's ∂_u R by forward mode instead of
  `loop_jacobian`'s differences;
- `tangent along all entries`: `FastWall.varies = None`, the implicit tangent's last pass
  along all packed entries instead of the free ones.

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


def forward_mode_jacobian(u, p, static):
    (r, _), (jr, _) = lik.value_and_jac_u(u, p, static)
    return r, jr


#: name: (module attributes set while tracing, FastWall fields replaced)
VARIANTS = {
    "shipped": ({}, {}),
    "plain Newton": ({"CHORD_BELOW": 0.0}, {}),
    "forward-mode loop Jacobian": ({"loop_jacobian": forward_mode_jacobian}, {}),
    "tangent along all entries": ({}, {"varies": None}),
}


def variant(name, target, fmap, spec, theta0, steps, thetas):
    """(values and gradients at `thetas`, compiled 400-call loop) of variant `name`, traced
    with its module attributes set (read while tracing: every trace happens here)."""
    attrs, fields = VARIANTS[name]
    saved = {k: getattr(lik, k) for k in attrs}
    for k, v in attrs.items():
        setattr(lik, k, v)
    spec = spec._replace(**fields)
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
        for k, v in saved.items():
            setattr(lik, k, v)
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
        runs = {k: variant(k, s.target, fmap, s.fast, theta0, steps, th) for k in VARIANTS}
        times = {k: [] for k in runs}
        for _ in range(args.repeats):
            for k, (_, loop) in runs.items():
                t = time.perf_counter()
                jax.block_until_ready(loop(theta0))
                times[k].append((time.perf_counter() - t) / len(steps) * 1e3)
        v_s, g_s = runs["shipped"][0]
        ship = np.median(times["shipped"])
        print(f"{os.path.basename(path)}: value and gradient in a compiled loop, shipped: min "
              f"{min(times['shipped']):.3f} median {ship:.3f} ms", flush=True)
        for k in list(runs)[1:]:
            v, g = runs[k][0]
            both = np.isfinite(v_s) & np.isfinite(v)
            rel = np.max(np.abs(g_s[both] - g[both]) / (np.abs(g[both]) + 1e-8))
            print(f"  {k}: min {min(times[k]):.3f} median {np.median(times[k]):.3f} ms, "
                  f"its median / shipped {np.median(times[k]) / ship:.2f}; at {len(th)} draws "
                  f"finite {int(both.sum())} / {int(np.isfinite(v).sum())}, max |dlogp| "
                  f"{np.max(np.abs(v_s[both] - v[both])):.1e}, max relative dgrad {rel:.1e}",
                  flush=True)


if __name__ == "__main__":
    main()
