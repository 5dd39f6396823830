"""Where a posterior is hard to sample (issue 13, item 5): its ridge in the sampler's own
coordinates, where the divergent transitions are, and what ends its λ0⁺ range.

For each seed, `aj.sample_posterior(outline, L0, free=("lambda_plus", "phi"))` (1000 draws x 2
chains, as the benchmark), then, over the sixths of its λ0⁺ draws:

- Φ's median, and the spread (sd) of the draws across the ridge in the chains' sheared
  coordinate φ_Φ = b − G(a) (`antherjax.fit.ridge.shear`: (a, b) the logit coordinates
  (θ_λ, θ_Φ) rotated by 45°, G the ridge): one step size serves the whole ridge only if this
  spread is about the same along it;
- how many of the draws were reached by a divergent transition (`Posterior.divergent`);
- at the draw with the lowest λ0⁺: its Φ, and whether one step of 0.005 further down the
  ridge leaves Φ's prior interval (then the prior, not the model, ends the range there) or
  what `aj.equilibrium` finds there.

Usage: python fitting/posterior_geometry.py [FILE] [--L0 2000] [--seeds 0,1,2]
(default FILE: data/demo/lily_partial_case_ii.csv); prints the figures.
"""

import argparse
import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np

import antherjax as aj
from antherjax.fit.free import FreeMap
from antherjax.fit.likelihood import from_z
from antherjax.fit.posterior import posterior_setup
from antherjax.fit.priors import parse_priors
from antherjax.fit.ridge import prior_position, ridge_log_curvature, shear, step_along_ridge
from antherjax.model.params import FIELDS

HERE = os.path.dirname(os.path.abspath(__file__))
FREE = ("lambda_plus", "phi")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file", nargs="?",
                    default=os.path.join(HERE, "..", "data", "demo", "lily_partial_case_ii.csv"))
    ap.add_argument("--L0", type=float, default=2000.0)
    ap.add_argument("--seeds", default="0,1,2")
    args = ap.parse_args()
    params = aj.AntherParams.lily()
    out = aj.read_outline(args.file)
    fmap = FreeMap.of(FREE)
    fit = aj.fit_outline(out, args.L0, params, free=FREE)
    s = posterior_setup(out, args.L0, params, fit, fmap, parse_priors(fmap, None))
    off, wid = np.asarray(s.target.offset), np.asarray(s.target.width)
    m0, side = ridge_log_curvature(jnp.asarray(s.theta0), s.target, fmap)
    to_phi = jax.jit(jax.vmap(lambda t: shear(t, (m0, side), s.target, fmap)))
    print(f"{os.path.basename(args.file)}: case {fit.case}, point fit lambda_plus "
          f"{fit.values['lambda_plus']:.4f}, phi {fit.values['phi']:.3f}")
    for seed in (int(v) for v in args.seeds.split(",")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            post = aj.sample_posterior(out, args.L0, params, free=FREE, draws=1000, chains=2,
                                       seed=seed, fit=fit)
        lam, phi = (np.asarray(post.samples[n]).ravel() for n in FREE)
        place = np.asarray(post.placement).reshape(-1, 3)
        z = np.column_stack([np.log(lam), np.log(phi), place])
        theta = np.array([from_z(row, off, wid, fmap.size) for row in z])
        across = np.asarray(to_phi(jnp.asarray(theta)))[:, FREE.index("phi")]
        div = np.asarray(post.divergent).ravel()
        ess = min(post.summary[n]["ess"] for n in FREE)
        print(f"seed {seed}: {post.time_s:.1f} s, ESS {ess:.0f}, divergences {post.divergences}, "
              f"leapfrog/draw {post.leapfrog_per_draw:.1f}, step sizes "
              f"{', '.join(f'{e:.3f}' for e in post.step_size)}")
        edges = np.quantile(lam, np.linspace(0, 1, 7))
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (lam >= a) & (lam <= b)
            print(f"  lambda_plus {a:.3f}-{b:.3f}: phi (median) {np.median(phi[sel]):6.2f}, "
                  f"sd across the ridge (phi_Phi) {across[sel].std():.4f}, divergent "
                  f"{int(div[sel].sum())}")
        low = int(np.argmin(lam))
        zz = step_along_ridge(z[low], s.target, fmap, -0.005)
        q = prior_position(zz, s.target, fmap.size)
        text = "leaves phi's prior interval"
        if np.all((q > 0) & (q < 1)):
            p = np.asarray(fmap.set(np.asarray(s.target.p_base), zz))
            eq = aj.equilibrium(params.replace(**{n: float(p[i]) for i, n in enumerate(FIELDS)}),
                                float(np.exp(zz[0])), throw=False)
            text = f"aj.equilibrium: case {eq.case}, contact force {float(eq.contact_force):.3g}"
        prior = post.priors["phi"]
        print(f"  lowest draw: lambda_plus {lam[low]:.4f}, phi {phi[low]:.2f} (prior "
              f"{prior.low:g}:{prior.high:g}); 0.005 further down the ridge: {text}")


if __name__ == "__main__":
    main()
