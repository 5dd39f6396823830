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

And what sets the step size NUTS can take (`--stiffness`, at 200 draws evenly spread):

- the largest eigenvalue of the log density's Hessian (finite differences of its gradient) in
  the chains' coordinates (`antherjax.fit.ridge`), whitened by the draws' own covariance
  there, which is what the adapted dense metric approximates: about 1 where the posterior is
  Gaussian. A leapfrog step is stable only below about 2/sqrt(eigenvalue), so the stiffest
  place the chains visit sets the step size for all of them;
- the statistical leverage of the outline's last point (the one nearest the tip), of its
  first point and the largest of the others': the Gauss–Newton hat-matrix diagonal
  w_i J_i^T (J^T W J)^-1 J_i, 0 to 1, mean (free + 3) / points; 1 means the point alone fixes a
  direction of the parameters;
- at the stiffest tenth of those draws, which point leads the Gauss–Newton curvature along the
  stiffest direction, and its share. Where the model wall's end falls short of the last
  point, that point's distance is to the tip, and grows with the wall's length (L0 times the
  change in stretch), not with its shape.

Usage: python fitting/posterior_geometry.py [FILE] [--L0 2000] [--seeds 0,1,2] [--stiffness]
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
from antherjax.fit.likelihood import distances_um, from_z, to_z
from antherjax.fit.chains import whitened
from antherjax.fit.diagnostics import leverage
from antherjax.fit.posterior import laplace_cov, posterior_setup
from antherjax.fit.priors import parse_priors
from antherjax.fit.ridge import (make_frame, position, prior_position, ridge_log_curvature,
                                 shear, slide, step_along_ridge)
from antherjax.model.params import FIELDS

HERE = os.path.dirname(os.path.abspath(__file__))
FREE = ("lambda_plus", "phi")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file", nargs="?",
                    default=os.path.join(HERE, "..", "data", "demo", "lily_partial_case_ii.csv"))
    ap.add_argument("--L0", type=float, default=2000.0)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--stiffness", action="store_true",
                    help="also the Hessian's largest eigenvalue and the points' leverage")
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
    stiff_kernels = None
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
        if args.stiffness:
            stiff_kernels = stiff_kernels or stiffness_kernels(s, fmap)
            stiffness(theta, s, stiff_kernels)


def stiffness_kernels(s, fmap):
    """The chains' frame at the point fit and three jitted maps over draws, built once for all
    seeds: θ → η (the inverse of `antherjax.fit.ridge.position`), the whitened log density's
    gradient in η, and the Jacobian of the points' distances (µm) in η."""
    k = fmap.size
    frame = make_frame(s.theta0, laplace_cov(s.theta0, s.target, fmap, s.fast), s.target, fmap)

    def to_eta(t):
        phi = slide(shear(t, frame, s.target, fmap), frame.pivot, k)
        return jnp.linalg.solve(frame.chol, phi - frame.phi0)

    def dist(e):
        z = to_z(position(e, frame, s.target, fmap), s.target, k)
        return distances_um(z, fmap, s.target.p_base, s.target.anchor, s.target.data, s.fast)[0]

    return (jax.jit(jax.vmap(to_eta)),
            jax.jit(jax.vmap(jax.grad(whitened(s.target, fmap, s.fast, frame)))),
            jax.jit(jax.vmap(jax.jacfwd(dist))))


def stiffness(theta, s, kernels, n_draws=200, h=1e-4):
    """Print the Hessian's largest eigenvalue in the chains' coordinates whitened by the draws'
    covariance there, the leverage of the outline's end points and which point leads the
    stiffest direction (module docstring); `kernels` from `stiffness_kernels`."""
    to_eta, grad, jac_dist = kernels
    eta_all = np.asarray(to_eta(jnp.asarray(theta)))
    eta = eta_all[np.linspace(0, len(theta) - 1, n_draws).astype(int)]
    chol = np.linalg.cholesky(np.cov(eta_all.T))  # the draws' own metric in η
    cols = []
    for j in range(eta.shape[1]):
        step = h * chol[:, j]
        cols.append((np.asarray(grad(jnp.asarray(eta + step))) -
                     np.asarray(grad(jnp.asarray(eta - step)))) / (2 * h) @ chol)
    hess = -np.stack(cols, 1)
    vals, vecs = np.linalg.eigh(0.5 * (hess + np.swapaxes(hess, 1, 2)))
    top = vals[:, -1]

    jac = np.asarray(jac_dist(jnp.asarray(eta)))  # (m, points, d)
    w = np.asarray(s.target.data.weights)
    lev = np.stack([leverage(np.sqrt(w)[:, None] * j) for j in jac])
    stiff = top >= np.quantile(top, 0.9)
    along = np.einsum("mni,ij,mj->mn", jac, chol, vecs[:, :, -1]) ** 2 * w
    share = along[stiff] / along[stiff].sum(1, keepdims=True)
    lead = np.argmax(share, axis=1)
    n_points = share.shape[1]
    common = int(np.bincount(lead).argmax())  # 0-based; n_points - 1 is the last point
    q = np.quantile(top, [0.5, 0.9, 1.0])
    print(f"  stiffness at {n_draws} draws: largest Hessian eigenvalue in the chains' "
          f"coordinates whitened by the draws median {q[0]:.1f}, q90 {q[1]:.1f}, max {q[2]:.1f} "
          f"(largest stable step ~ {2 / np.sqrt(q[2]):.2f}); leverage (median) of the last "
          f"point {np.median(lev[:, -1]):.3f}, the first {np.median(lev[:, 0]):.3f}, the "
          f"largest other {np.median(lev[:, 1:-1].max(1)):.3f} (mean "
          f"{eta.shape[1] / lev.shape[1]:.3f}); at the stiffest tenth the Gauss-Newton "
          f"curvature along the stiffest direction is led by point {common} of {n_points} at "
          f"{int(np.sum(lead == common))} of {int(stiff.sum())} draws (the leading point's "
          f"share, median {np.median(share.max(1)):.2f}; the last point's "
          f"{np.median(share[:, -1]):.2f})")


if __name__ == "__main__":
    main()
