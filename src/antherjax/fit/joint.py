r"""Joint fits of several outlines of one anther: [`antherjax.fit_joint`][].

Shared parameters (default Φ and β) are common to all outlines; the per-outline ones (default
λ0⁺) and the rigid placements are separate. The case of each outline and the start values come
from individual fits ([`antherjax.fit_outlines`][], the shared parameters held at their
`params` values); then one Levenberg–Marquardt solve over everything forces those cases, each
outline's Newton solve anchored at its individual fit. It materialises one Jacobian over all
outlines; [`antherjax.fit_shared`][] scales better and converges where this crawls.
"""

from __future__ import annotations

import functools
import math
import time
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..errors import ParameterError
from ..model.constants import CASE_CODES
from ..model.params import AntherParams
from ..solvers.numerics import DEFAULT, Numerics
from .curve import WallSpec, case_wall, sensitivity
from .free import PLACEMENT, FreeMap, to_fit, to_natural
from .geometry import signed_distance, to_model_frame
from .misfit import FAILED_RESIDUAL, outline_points, padded_size, prepare, rms
from .results import JointFitResult
from .single import fit_outlines, fitted_placement
from .uncertainty import error_bars


class JointSpec(NamedTuple):
    """The static part of the joint residual (hashable)."""

    groups: tuple  # ((case, (outline indices...)), ...)
    shared: FreeMap
    per: FreeMap
    n_out: int
    formulation: str
    numerics: Numerics
    n_model: int
    max_steps: int
    tol: float

    def wall(self, case) -> WallSpec:
        return WallSpec(case, self.formulation, self.numerics, self.n_model)


class JointArgs(NamedTuple):
    """The array part, stacked over outlines; `sens` (per group) is filled in by `_joint_lm`."""

    p_anchor: jax.Array
    u_anchor: jax.Array  # (n, 3): m0, F, s_c; case II groups use the first two
    data: jax.Array
    sw: jax.Array
    L0_um: float
    sens: tuple | None = None


def _group_anchor(args, case, idx):
    ii = jnp.array(idx)
    u = args.u_anchor[ii][:, :2] if case == 2 else args.u_anchor[ii]
    return ii, u


def _joint_residual(z, args: JointArgs, jc: JointSpec):
    ks, kp, n = jc.shared.size, jc.per.size, jc.n_out
    # z = (shared, per-outline (outline-major), placements (rotation, tx, ty per outline)).
    p = jax.vmap(lambda pa: jc.shared.set(pa, z))(args.p_anchor)
    p = jax.vmap(jc.per.set)(p, z[ks : ks + kp * n].reshape(n, kp))
    place = z[ks + kp * n :].reshape(n, 3)
    res = [None] * n
    oks = []
    for (case, idx), sens in zip(jc.groups, args.sens):
        ii, ua = _group_anchor(args, case, idx)
        spec = jc.wall(case)

        def one(pi, pa, ua, si, zi, di, swi):
            cx, cy, _, ok = case_wall(pi, pa, ua, si, spec)
            d = signed_distance(to_model_frame(di, zi[0], zi[1:3]), cx, cy) * args.L0_um
            return swi * d, ok

        r_g, ok_g = jax.vmap(one)(p[ii], args.p_anchor[ii], ua, sens, place[ii], args.data[ii],
                                  args.sw[ii])
        for j, i in enumerate(idx):
            res[i] = r_g[j]
        oks.append(jnp.all(ok_g))
    r = jnp.concatenate(res)
    ok = jnp.all(jnp.stack(oks)) & jnp.all(jnp.isfinite(r))
    return jnp.where(ok, r, FAILED_RESIDUAL * jnp.maximum(args.sw.reshape(-1), 1e-3))


class JointRun(NamedTuple):
    z: jax.Array
    r: jax.Array
    jac: jax.Array
    success: jax.Array


@functools.partial(jax.jit, static_argnums=2)
def _joint_lm(z0, args: JointArgs, jc: JointSpec) -> JointRun:
    sens = []
    for case, idx in jc.groups:
        ii, ua = _group_anchor(args, case, idx)
        spec = jc.wall(case)
        sens.append(jax.vmap(lambda pa, u: sensitivity(pa, u, spec))(args.p_anchor[ii], ua))
    args = args._replace(sens=tuple(sens))
    solver = optx.LevenbergMarquardt(rtol=jc.tol, atol=jc.tol)
    sol = optx.least_squares(lambda z, a: _joint_residual(z, a, jc), solver, z0, args,
                             max_steps=jc.max_steps, throw=False)
    z = sol.value
    jac = jax.jacfwd(_joint_residual)(z, args, jc)
    return JointRun(z, _joint_residual(z, args, jc), jac, sol.result == optx.RESULTS.successful)


def fit_joint(
    outlines,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    shared: Sequence[str] | str = ("phi", "beta"),
    per_outline: Sequence[str] | str = ("lambda_plus",),
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool = False,
    weights: str = "uniform",
    max_steps: int = 60,
    tol: float = 1e-6,
    ident_tol: float = 1e-4,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    progress=None,
) -> JointFitResult:
    """Jointly fit several outlines of one anther at different hydrations.

    The `shared` parameters (default Φ and β) are common to all outlines; the `per_outline`
    ones (default λ0⁺) and the rigid placements are separate. The case of each outline is
    fixed by an individual fit (`per_outline` free, shared ones at their `params` values),
    which also gives the start values; the joint Levenberg–Marquardt solve then forces those
    cases, each outline's Newton solve starting from its individual fit.

    **Returns:** a [`antherjax.JointFitResult`][].
    """
    shared, per = FreeMap.of(shared), FreeMap.of(per_outline)
    if set(shared.names) & set(per.names):
        raise ParameterError("a parameter cannot be both shared and per-outline")
    params = AntherParams.lily() if params is None else params
    say = progress or (lambda msg: None)
    outlines = list(outlines)
    indiv = fit_outlines(outlines, L0_um, params, free=per.names, cases=cases, mirror=mirror,
                         weights=weights, check_stability=False, numerics=numerics,
                         max_newton=max_newton, progress=progress)
    say("individual fits: " + ", ".join(f"{r.case} ({r.rms_um:.3g} um)" for r in indiv))
    n = len(outlines)
    n_pad = padded_size(max(len(outline_points(o)) for o in outlines))
    probs = [prepare(o, float(L0_um), bool(mirror), weights, n_pad) for o in outlines]
    p_anchor = np.stack([r.params.to_vector(r.lambda_plus) for r in indiv])
    u_anchor = np.stack([[r.state["moment_base"], r.state["contact_force"],
                          r.state["contact_s"] if r.state["contact_s"] is not None else 1.0]
                         for r in indiv])
    groups = {}
    for i, r in enumerate(indiv):
        groups.setdefault(CASE_CODES[r.case], []).append(i)
    jc = JointSpec(
        groups=tuple((c, tuple(ix)) for c, ix in sorted(groups.items())),
        shared=shared, per=per, n_out=n, formulation=params.formulation,
        numerics=numerics._replace(max_newton=max_newton), n_model=161,
        max_steps=max_steps, tol=tol,
    )
    z_per = [to_fit([r.values[s] for s in per.names], per.log) for r in indiv]
    # Re-derive the model-frame placement of each individual fit from its result.
    z_pl = [fitted_placement(r, prob, float(L0_um), bool(mirror)) for r, prob in zip(indiv, probs)]
    z0 = np.concatenate([shared.start(p_anchor[0]), *z_per, np.ravel(z_pl)])
    args = JointArgs(jnp.asarray(p_anchor), jnp.asarray(u_anchor),
                     jnp.asarray(np.stack([p.data for p in probs])),
                     jnp.asarray(np.stack([p.sw for p in probs])), float(L0_um))
    t_start = time.perf_counter()
    run = _joint_lm(jnp.asarray(z0), args, jc)
    say(f"joint fit: {time.perf_counter() - t_start:.2f} s")
    z, r, jac = np.asarray(run.z), np.asarray(run.r), np.asarray(run.jac)
    names = shared.names + tuple(f"{s}[{i}]" for i in range(n) for s in per.names)
    logs = shared.log + per.log * n
    vals = [float(v) for v in to_natural(z[: len(names)], logs)]
    sw_all = np.concatenate([p.sw for p in probs])
    cov, se, report = error_bars(
        jac, names, vals, logs, sw_all, r, sum(p.n for p in probs), ident_tol,
        nuisance=tuple(f"{q}[{i}]" for i in range(n) for q in PLACEMENT),
    )
    rms_um = [rms(r[i * n_pad : (i + 1) * n_pad], prob) for i, prob in enumerate(probs)]
    return JointFitResult(
        names=names, values=dict(zip(names, vals)),
        stderr={nm: (None if nm in report.not_identifiable else float(se[i]))
                for i, nm in enumerate(names)},
        covariance=cov, cases=tuple(r_.case for r_ in indiv), rms_um=tuple(rms_um),
        converged=bool(run.success) and all(math.isfinite(v) for v in rms_um),
        identifiability=report, individual=tuple(indiv),
    )
