r"""Fits of many outlines that share parameters (one anther traced at many hydrations, or a
population of anthers): profile Gauss–Newton over the shared parameters, with an optional
optax stochastic phase.

Outline $i$ has its own parameters $z_i$ (its per-outline names, e.g. λ0⁺, and its rigid
placement); all share $z_s$ (e.g. Φ). The misfit is $S(z_s) = \sum_i \min_{z_i}
\|r_i(z_s, z_i)\|^2$ — the *profile* over the shared parameters (variable projection): every
evaluation re-fits each outline's own parameters (warm-started Levenberg–Marquardt), so the
shared step never has to drag the per-outline parameters along a curved valley, which is where
a joint Gauss–Newton solve over everything crawls (the wall's shape depends on Φ and λ0⁺ mainly
through Φ(λ0⁺ − λ0⁻)/(1 + β)). At the inner optima the envelope theorem gives the profile's
gradient and Gauss–Newton matrix from one residual Jacobian per outline,

$$\nabla S = 2\sum_i J_{s,i}^\top r_i,\qquad
  H = \sum_i A_{ss,i} - A_{so,i}A_{oo,i}^{-1}A_{os,i}\quad(A_{ab,i} = J_{a,i}^\top J_{b,i}),$$

the Schur complement of the block-arrow system (as in bundle adjustment): cost linear in the
number of outlines $N$, where [`antherjax.fit_joint`][] materialises one Jacobian over all of
them. $\sigma^2 H^{-1}$ ($\sigma^2$ = RSS/(n − p)) is the shared parameters' Gauss–Newton
covariance, and each outline's own parameters get
$\sigma^2(A_{oo,i}^{-1} + A_{oo,i}^{-1}A_{os,i}H^{-1}A_{so,i}A_{oo,i}^{-1})$.

**Stochastic phase (optax).** With `optimizer` (e.g. `optax.adam(0.05)`), the shared
parameters are first moved by that optimizer on minibatches of `batch_size` outlines: each step
re-fits only the sampled outlines and uses $(N/B)\sum_{i\in B} 2J_{s,i}^\top r_i$, an unbiased
estimate of $\nabla S$ — a pass costs as much as one profile evaluation — and the profile
Gauss–Newton steps then finish. Measured (`benchmarks/bench_fit.py --shared 8`): it does not
pay at 8 or 32 outlines (8.1 s against 7.2 s, 65 s against 39 s, same answer), so it is off by
default; it is there for populations too large to re-fit whole at every step.

The case of each outline and the start values come from individual fits
([`antherjax.fit_outlines`][], the shared parameters held at their `params` values).
"""

from __future__ import annotations

import math
import time
from typing import Sequence

import jax.numpy as jnp
import numpy as np

from ..errors import ConvergenceError, ParameterError
from ..model.constants import CASE_CODES
from ..model.params import AntherParams
from ..solvers.numerics import DEFAULT, Numerics
from .curve import WallSpec
from .free import FreeMap, to_fit, to_natural
from .lm import LMSettings, run_lm
from .misfit import (
    FAILED_RESIDUAL, MisfitSpec, ResidualArgs, jacobian, outline_points, padded_size, prepare, rms,
)
from .results import Identifiability, JointFitResult
from .single import fit_outlines, fitted_placement


class _Outline:
    """One outline's state in the profile fit: its data, case, own parameters and anchor."""

    def __init__(self, res, prob, L0_um, mirror, own, full, settings):
        self.prob, self.own, self.full, self.settings = prob, own, full, settings
        self.p = np.asarray(res.params.to_vector(res.lambda_plus), dtype=float)
        case = CASE_CODES[res.case]
        m0, force, sc = (res.state["moment_base"], res.state["contact_force"],
                         res.state["contact_s"])
        self.u = np.array([m0, force] if case == 2 else [m0, force, sc] if case == 1
                          else [0.0, 0.0, 0.0], dtype=float)
        own_z = to_fit([res.values[n] for n in own.free.names], own.free.log)
        self.z = np.concatenate([own_z, fitted_placement(res, prob, L0_um, mirror)])
        self.L0 = L0_um

    def args(self, p_base):
        return ResidualArgs.of(p_base, self.p, self.u, self.prob, self.L0)

    def refit(self, p_base):
        """Re-fit the own parameters with the shared ones in `p_base`; returns the misfit and
        the new state (not yet committed)."""
        run = run_lm(self.z, self.args(p_base), self.own, self.settings)
        ok = bool(np.all(np.isfinite(run.r))) and float(np.max(np.abs(run.r))) < FAILED_RESIDUAL
        return float(run.r @ run.r), run.z, run.state, ok

    def commit(self, p_base, z, state):
        # Re-anchor at the new equilibrium so the first-order prediction stays accurate.
        self.z = z
        self.p = self.own.free.set(p_base, z)
        if self.own.wall.case != 3:
            u = [state.moment_base, state.contact_force, state.contact_s]
            self.u = np.asarray(u[: len(self.u)], dtype=float)

    def blocks(self, z_s, p_base, ks):
        """(A_ss, A_so, A_oo, b_s, r) at the current own optimum."""
        jac, res = jacobian(jnp.asarray(np.concatenate([z_s, self.z])), self.args(p_base),
                            self.full)
        jac, r = np.asarray(jac), np.asarray(res.r)
        js, jo = jac[:, :ks], jac[:, ks:]
        return js.T @ js, js.T @ jo, jo.T @ jo, js.T @ r, r


def fit_shared(
    outlines,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    shared: Sequence[str] | str = ("phi",),
    per_outline: Sequence[str] | str = ("lambda_plus",),
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool = False,
    weights: str = "uniform",
    optimizer=None,
    batch_size: int = 8,
    epochs: int = 3,
    seed: int = 0,
    max_iterations: int = 30,
    step_tol: float = 0.1,
    max_steps: int = 60,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    progress=None,
) -> JointFitResult:
    r"""Fit many outlines with `shared` parameters common to all and `per_outline` ones (and a
    rigid placement) each their own, by profile Gauss–Newton (module docstring).

    **Arguments:**

    - `outlines`, `L0_um`, `params`, `cases`, `mirror`, `weights`, `numerics`, `max_newton`:
      as [`antherjax.fit_outlines`][]; `max_steps`: Levenberg–Marquardt budget of each
      per-outline re-fit.
    - `shared`, `per_outline`: names (`AntherParams` fields and `"lambda_plus"`); `params`
      holds the start values of the shared ones.
    - `optimizer`: an optax `GradientTransformation` for a stochastic first phase on the
      shared parameters (log scale for positive ones), or `None`; `batch_size`, `epochs`,
      `seed`: its minibatches.
    - `max_iterations`, `step_tol`: profile Gauss–Newton iterations; converged when the
      undamped step is below `step_tol` standard errors (Mahalanobis norm).
    - `progress`: optional callable receiving progress messages.

    **Returns:** a [`antherjax.JointFitResult`][] (values and standard errors of the shared
    parameters and of each outline's `name[i]`; `covariance` over all of them).
    """
    shared_map, per_map = FreeMap.of(shared), FreeMap.of(per_outline)
    shared_names, per_names = shared_map.names, per_map.names
    if not shared_names or not per_names:
        raise ParameterError("fit_shared needs at least one shared and one per-outline name")
    if set(shared_names) & set(per_names):
        raise ParameterError("a parameter cannot be both shared and per-outline")
    if not (isinstance(batch_size, int) and batch_size >= 1):
        raise ParameterError(f"batch_size must be a positive integer, got {batch_size!r}")
    params = AntherParams.lily() if params is None else params
    say = progress or (lambda msg: None)
    outlines = list(outlines)
    n_out = len(outlines)
    t_start = time.perf_counter()
    indiv = fit_outlines(outlines, L0_um, params, free=per_names, cases=cases, mirror=mirror,
                         weights=weights, check_stability=False, numerics=numerics,
                         max_newton=max_newton, max_steps=max_steps)
    say(f"individual fits of {n_out} outlines in {time.perf_counter() - t_start:.1f} s")
    bad = [i for i, r in enumerate(indiv) if not r.converged]
    if bad:
        raise ConvergenceError(f"the individual fits of outlines {bad} did not converge; "
                               "fit_shared needs a start for every outline")
    n_pad = padded_size(max(len(outline_points(o)) for o in outlines))
    num = numerics._replace(max_newton=max_newton)
    # Inner fits 10× tighter than a single fit's statistical stop: their residual error is
    # noise in the profile's gradient, summed over all outlines.
    settings = LMSettings(max_steps, 1e-8, stop_frac=0.005)
    items = []
    for res, outline in zip(indiv, outlines):
        wall = WallSpec(CASE_CODES[res.case], params.formulation, num, 161)
        own, full = MisfitSpec(wall, per_map), MisfitSpec(wall, shared_map.join(per_map))
        prob = prepare(outline, float(L0_um), bool(mirror), weights, n_pad)
        items.append(_Outline(res, prob, float(L0_um), bool(mirror), own, full, settings))
    ks, kp = shared_map.size, per_map.size
    p0 = np.asarray(params.to_vector(1.0), dtype=float)

    def p_base(z_s):
        return shared_map.set(p0, z_s)

    def shared_text(z_s):
        return ", ".join(f"{n} = {v:.5g}" for n, v in zip(shared_names, shared_map.natural(z_s)))

    z_s = shared_map.start(p0)

    if optimizer is not None:
        import optax

        rng = np.random.default_rng(seed)
        opt_state = optimizer.init(jnp.asarray(z_s))
        for epoch in range(epochs):
            for start in range(0, n_out, batch_size):
                batch = rng.permutation(n_out)[start : start + batch_size]
                pb, grad = p_base(z_s), np.zeros(ks)
                for i in batch:
                    _, z, state, ok = items[i].refit(pb)
                    if ok:
                        items[i].commit(pb, z, state)
                    grad += 2.0 * items[i].blocks(z_s, pb, ks)[3]
                grad *= n_out / len(batch)
                updates, opt_state = optimizer.update(jnp.asarray(grad), opt_state,
                                                      jnp.asarray(z_s))
                z_s = np.asarray(optax.apply_updates(jnp.asarray(z_s), updates))
            say(f"stochastic epoch {epoch + 1}/{epochs}: {shared_text(z_s)}")

    def profile(z_s):
        """Re-fit every outline at z_s: (misfit, [(z, state)], all converged)."""
        pb, total, new, ok = p_base(z_s), 0.0, [], True
        for item in items:
            rss_i, z, state, ok_i = item.refit(pb)
            total, ok = total + rss_i, ok and ok_i
            new.append((z, state))
        return total, new, ok

    def commit(z_s, new):
        pb = p_base(z_s)
        for item, (z, state) in zip(items, new):
            item.commit(pb, z, state)

    def system(z_s):
        pb = p_base(z_s)
        hess, grad, parts, rss, resid = np.zeros((ks, ks)), np.zeros(ks), [], 0.0, []
        for item in items:
            a_ss, a_so, a_oo, b_s, r = item.blocks(z_s, pb, ks)
            a_oo_inv = np.linalg.pinv(a_oo, hermitian=True)
            hess += a_ss - a_so @ a_oo_inv @ a_so.T
            grad += b_s
            parts.append((a_oo_inv, a_so))
            rss += float(r @ r)
            resid.append(r)
        return hess, grad, parts, rss, resid

    rss, new, ok = profile(z_s)
    if not ok:
        raise ConvergenceError("a per-outline re-fit failed at the start values")
    commit(z_s, new)
    n_data = sum(item.prob.n for item in items)
    dof = max(n_data - ks - n_out * (kp + 3), 1)
    converged, mu = False, 1e-3
    current = system(z_s)
    for it in range(max_iterations):
        hess, grad, parts, rss, _ = current
        step0 = np.linalg.solve(hess, -grad)
        step_se = math.sqrt(max(float(step0 @ hess @ step0), 0.0) / (rss / dof))
        if step_se < step_tol:
            converged = True
            break
        accepted = False
        for _ in range(8):  # Levenberg–Marquardt damping of the profile step
            step = np.linalg.solve(hess + mu * np.diag(np.diag(hess)), -grad)
            rss_new, new, ok = profile(z_s + step)
            if ok and rss_new <= rss:
                accepted = True
                break
            mu *= 10.0
        if not accepted:
            break
        z_s = z_s + step
        commit(z_s, new)
        current = system(z_s)
        mu = max(mu * 0.3, 1e-6)
        say(f"profile Gauss-Newton {it + 1}: rms {math.sqrt(rss_new / n_data):.4g} um, "
            f"{shared_text(z_s)} (undamped step was {step_se:.2g} standard errors)")
    hess, grad, parts, rss, resid = current
    sigma2 = rss / dof
    h_inv = np.linalg.pinv(hess, hermitian=True)
    names = shared_names + tuple(f"{n}[{i}]" for i in range(n_out) for n in per_names)
    k = len(names)
    cov = np.zeros((k, k))
    cov[:ks, :ks] = h_inv
    cross = []
    for i, (a_oo_inv, a_so) in enumerate(parts):
        c_i = (a_oo_inv @ a_so.T)[:kp]  # own ← shared coupling, own names only
        cross.append(c_i)
        sl = slice(ks + i * kp, ks + (i + 1) * kp)
        cov[:ks, sl] = -h_inv @ c_i.T
        cov[sl, :ks] = cov[:ks, sl].T
        cov[sl, sl] = a_oo_inv[:kp, :kp] + c_i @ h_inv @ c_i.T
    for i in range(n_out):
        for j in range(i + 1, n_out):
            si, sj = slice(ks + i * kp, ks + (i + 1) * kp), slice(ks + j * kp, ks + (j + 1) * kp)
            cov[si, sj] = cross[i] @ h_inv @ cross[j].T
            cov[sj, si] = cov[si, sj].T
    z_all = np.concatenate([z_s] + [item.z[:kp] for item in items])
    logs = shared_map.log + per_map.log * n_out
    vals = to_natural(z_all, logs)
    scale = np.where(logs, vals, 1.0)
    cov = sigma2 * cov * np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    d = np.sqrt(np.maximum(np.diag(hess), 1e-300))
    ev = np.linalg.eigvalsh(hess / np.outer(d, d))
    rel = np.sqrt(np.maximum(ev[::-1], 0.0) / max(float(ev.max()), 1e-300))
    not_ident = tuple(shared_names) if rel.min() < 1e-4 else ()
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[:ks, :ks] / np.outer(se[:ks], se[:ks])
    report = Identifiability(
        names=shared_names, singular_values=rel, correlations=corr, not_identifiable=not_ident,
        combinations=(), notes=(("the shared parameters are not identifiable from these "
                                 "outlines",) if not_ident else ()))
    rms_um = [rms(r, item.prob) for r, item in zip(resid, items)]
    say(f"fit_shared: {time.perf_counter() - t_start:.1f} s, converged {converged}")
    return JointFitResult(
        names=names, values=dict(zip(names, vals.tolist())),
        stderr={n: (None if n in not_ident else float(se[i])) for i, n in enumerate(names)},
        covariance=cov, cases=tuple(r.case for r in indiv), rms_um=tuple(rms_um),
        converged=bool(converged), identifiability=report, individual=tuple(indiv),
    )
