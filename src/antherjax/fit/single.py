r"""Fitting the model to a traced wall: hydration λ0⁺ (and other parameters) with error bars.

**Misfit.** The outline (µm, any placement) is mapped into the model frame by a rigid motion
(rotation φ, translation t; optionally a mirror, a discrete choice) estimated jointly with the
free model parameters. The residual of each traced point is its *signed distance to the model
wall* (a 161-point polyline of the equilibrium shape; chord error < 0.05 µm for lily
dimensions), in µm. Point-to-curve distances need no point correspondences, so an outline that
covers only part of the wall is fitted by the part it covers; each point is weighted by its
share of the outline's length (`weights="arclength"`), so densely clicked stretches do not
dominate.

**Fixed-case fits.** Which configuration (I, II, III) a wall is in is a discrete choice. For
each candidate case the misfit is minimised with that case forced: the case's shooting
problem (`shooting.case_i`: unknowns m0, F, s_c; `shooting.case_ii`: m0, F; case III is the
closed-form free arc) is solved inside the residual by Newton with implicit differentiation
(`implicit.implicit_root`), so the Levenberg–Marquardt Jacobian (optimistix, forward mode)
differentiates *through* the equilibrium. Newton starts from an anchor — a converged
equilibrium of the start parameters (the best library member, below) — and
predicts the current unknowns to first order (its sensitivity ∂u/∂p), so the fit stays on the branch it started
on even when Φ, β, ... move the case boundaries (the transitions are computed once per fit, at
the start parameters; they only supply guesses and start values). After the fit, a solution is
rejected as inadmissible if F < 0, s_c ∉ (0, 1), θ(1) > 3π/2 (case II), or the wall crosses the
symmetry line. The admissible candidate with the smallest misfit wins; all are reported.

**Uncertainty.** Standard errors come from the Gauss–Newton covariance
$\sigma^2 A^{+} B A^{+}$ ($A = J^\top J$, $B = J^\top W J$ for the weighted residual Jacobian
$J$; $\sigma^2$ = residual sum of squares / (n − p), with the placement's 3 parameters
counted). Identifiability: the singular values of the column-normalised $J$; a direction with a
relative singular value below `ident_tol` marks the parameters it involves as not identifiable
(their `stderr` is `None`, and the report names the combination), and strongly correlated pairs
are listed.

**Screening and starts.** A wrong case costs far more than the right one: its Newton solves
fail as Levenberg–Marquardt pushes λ0⁺ out of the case's region, and it runs to its step
budget. So the cases are first compared on a *shape library* — 20 equilibria per case across
its λ0⁺ region at the start parameters, computed once per call and shared by a batch — each
placed on the outline by a weighted Kabsch/ICP fit (closed-form 2-D rotation; `_scan`, jitted,
`vmap`ped over the library: no adaptive solves, so `vmap` costs nothing extra). Cases whose best
library misfit exceeds `screen` (default 2) times the best case's are not fitted; each fitted
case starts from its best library member (λ0⁺, placement, and the member's converged unknowns as
the Newton anchor).
"""

from __future__ import annotations

import functools
import math
import time
from typing import NamedTuple, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..model import rod

from ..solvers import shooting
from ..analysis.equilibrium import equilibrium
from ..errors import ConvergenceError, ParameterError
from ..solvers.implicit import implicit_root
from ..solvers.numerics import DEFAULT, Numerics, integrate
from .outline import Outline, validate_points
from ..model.params import FIELDS, AntherParams
from ..analysis.transitions import transitions

#: Names that may be fitted: the `AntherParams` fields and λ0⁺.
NAMES = FIELDS + ("lambda_plus",)
#: Fitted on a log scale (positive quantities).
_LOG = frozenset({"alpha", "beta", "phi", "lambda_minus", "lambda_plus"})
CASE_NAMES = {1: "I", 2: "II", 3: "III"}
CASE_CODES = {"I": 1, "II": 2, "III": 3}
_PLACEMENT = ("rotation", "tx", "ty")
_ADMISSIBLE_TOL = 1e-6
#: Residual of a point where the equilibrium solve failed (per unit weight): large and constant,
#: so Levenberg–Marquardt rejects the step; a residual this large marks a failed solve.
_FAILED_RESIDUAL = 1e3


class _Config(NamedTuple):
    case: int
    free: tuple  # indices into the packed parameter vector
    log: tuple  # bools, same length
    formulation: str
    numerics: Numerics
    n_model: int
    max_steps: int
    tol: float
    stop_frac: float = 0.05  # `_StatisticalLM`: stop once a step is below this many std errors


# ----------------------------------------------------------------------------- model
def _with_free(p, idx, log, z):
    """Host side: a copy of the packed parameters `p` with entries `idx` set from the leading
    entries of `z` (exponentiated where `log`)."""
    p = np.array(p, dtype=float)
    for j, (ix, lg) in enumerate(zip(idx, log)):
        p[ix] = math.exp(z[j]) if lg else float(z[j])
    return p


def _unpack(z, p_base, cfg):
    k = len(cfg.free)
    vals = [jnp.exp(z[i]) if cfg.log[i] else z[i] for i in range(k)]
    p = p_base
    if k:
        p = p_base.at[jnp.array(cfg.free)].set(jnp.stack(vals))
    return p, z[k], z[k + 1 : k + 3]


def _solve_case(p, p_anchor, u_anchor, sens, cfg):
    """Newton on the forced case's shooting problem, from a first-order prediction.

    The guess is the anchor's unknowns moved along their sensitivity
    `sens` = ∂u/∂p (implicit function theorem at the anchor): u ≈ u_a + S (p − p_a).
    """
    static = (cfg.formulation, cfg.numerics)
    fn = shooting.case_ii if cfg.case == 2 else shooting.case_i
    guess = u_anchor + sens @ (jax.lax.stop_gradient(p) - p_anchor)
    u, end, _, conv = implicit_root(fn, static, guess, p)
    return u, end, conv > 0


def _sensitivity(p_anchor, u_anchor, cfg):
    """∂u/∂p at the anchor equilibrium (zeros for case III)."""
    if cfg.case == 3:
        return jnp.zeros((3, p_anchor.shape[0]))
    static = (cfg.formulation, cfg.numerics)
    fn = shooting.case_ii if cfg.case == 2 else shooting.case_i
    jr_u, jr_p = jax.jacfwd(lambda u, p: fn(u, p, static)[0], argnums=(0, 1))(u_anchor, p_anchor)
    return -jnp.linalg.solve(jr_u, jr_p)


def _curve(p, p_anchor, u_anchor, sens, cfg):
    """Model wall (x, y) at `n_model` equally spaced s, the case unknowns and convergence.

    `state` = (m0, F, s_c, θ at contact/tip, min x along the wall).
    """
    s = jnp.linspace(0.0, 1.0, cfg.n_model)
    lam_f, dth_f = rod.free_state(p, cfg.formulation)
    if cfg.case == 3:
        x, y, theta = rod.arc(p[rod.X0], 0.0, rod.clamp_angle(p), lam_f, dth_f, s)
        min_x = rod.arc_min_x(p[rod.X0], rod.clamp_angle(p), lam_f, dth_f, 1.0)
        state = jnp.stack([0.0, 0.0, jnp.nan, theta[-1], min_x])
        return x, y, state, jnp.array(True)
    u, end, ok = _solve_case(p, p_anchor, u_anchor, sens, cfg)
    sc = u[2] if cfg.case == 1 else jnp.ones(())
    ys, _, _ = integrate(
        shooting.initial_state(p, u[0]), p, u[1], jnp.zeros(()), sc,
        formulation=cfg.formulation, numerics=cfg.numerics, ts=jnp.clip(s / sc, 0.0, 1.0),
    )
    x, y = ys[:, 0], ys[:, 1]
    if cfg.case == 1:
        ax, ay, _ = rod.arc(end[0], end[1], end[2], lam_f, dth_f, jnp.maximum(s - sc, 0.0))
        free = s > sc
        x, y = jnp.where(free, ax, x), jnp.where(free, ay, y)
        tail_min = rod.arc_min_x(end[0], end[2], lam_f, dth_f, 1.0 - sc)
        min_x = jnp.minimum(jnp.min(ys[:, 0]), tail_min)
    else:
        min_x = jnp.min(x)
    state = jnp.stack([u[0], u[1], sc, end[2], min_x])
    return x, y, state, ok


def _signed_distance(q, cx, cy):
    """Signed distance of points q (n, 2) to the polyline (cx, cy); + on the left of it."""
    a = jnp.stack([cx[:-1], cy[:-1]], axis=-1)
    ab = jnp.stack([cx[1:], cy[1:]], axis=-1) - a
    ap = q[:, None, :] - a[None, :, :]
    len2 = jnp.sum(ab * ab, axis=-1)
    t = jnp.sum(ap * ab[None], axis=-1) / len2[None]
    tc = jnp.clip(t, 0.0, 1.0)
    diff = ap - tc[..., None] * ab[None]
    d2 = jnp.sum(diff * diff, axis=-1)
    j = jnp.argmin(jax.lax.stop_gradient(d2), axis=1)
    pick = lambda arr: jnp.take_along_axis(arr, j[:, None], axis=1)[:, 0]  # noqa: E731
    ab_j = ab[j]
    ap_j = jnp.take_along_axis(ap, j[:, None, None], axis=1)[:, 0]
    cross = ab_j[:, 0] * ap_j[:, 1] - ab_j[:, 1] * ap_j[:, 0]
    t_j = pick(t)
    interior = (t_j > 0.0) & (t_j < 1.0)
    perp = cross / jnp.sqrt(len2[j])
    end = jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(pick(d2) + 1e-30)
    return jnp.where(interior, perp, end)


def _to_model_frame(data, rot, t):
    c, s = jnp.cos(rot), jnp.sin(rot)
    return jnp.stack([c * data[:, 0] - s * data[:, 1], s * data[:, 0] + c * data[:, 1]], -1) + t


def _residuals_aux(z, args, cfg):
    p_base, p_anchor, u_anchor, sens, data, sw, L0 = args
    p, rot, t = _unpack(z, p_base, cfg)
    cx, cy, state, ok = _curve(p, p_anchor, u_anchor, sens, cfg)
    d = _signed_distance(_to_model_frame(data, rot, t), cx, cy) * L0
    r = sw * d
    ok = ok & jnp.all(jnp.isfinite(r))
    # A failed Newton solve gives a large constant misfit: Levenberg–Marquardt rejects the step.
    r = jnp.where(ok, r, _FAILED_RESIDUAL * jnp.maximum(sw, 1e-3))
    return r, (r, cx, cy, state, ok)


def _residuals(z, args, cfg):
    return _residuals_aux(z, args, cfg)[0]


class _StatisticalLM(optx.LevenbergMarquardt):
    r"""Levenberg–Marquardt that also stops once the fit is converged *statistically*.

    optimistix's Cauchy test asks every residual to stop changing to `rtol`; on the polyline
    misfit (whose nearest segments switch as the wall moves) that takes tens of steps, each
    moving the parameters by a tiny fraction of their error bars. This solver also stops after
    an accepted step that lowered the residual sum of squares $S$ by less than $f^2 s^2$,
    $s^2 = S/(n - p)$ the residual variance: near the minimum a Gauss–Newton step $\delta$
    lowers $S$ by $\|J\delta\|^2 = s^2\,\delta^\top C^{-1}\delta$ ($C$ the parameter
    covariance), so the step just taken was shorter than $f$ standard errors in the
    Mahalanobis norm. The remaining step is checked again afterwards (`_gn_step_negligible`).
    """

    dof: jax.Array
    frac: float

    def __init__(self, rtol, atol, dof, frac=0.05):
        super().__init__(rtol=rtol, atol=atol)
        self.dof = dof
        self.frac = frac

    def step(self, fn, y, args, options, state, tags):
        prev = jnp.sum(state.f_info.residual**2)
        y_new, new_state, aux = super().step(fn, y, args, options, state, tags)
        now = jnp.sum(new_state.f_info.residual**2)
        accepted = (new_state.num_accepted_steps > state.num_accepted_steps) & ~state.first_step
        small = accepted & (prev - now < self.frac**2 * now / self.dof)
        return y_new, eqx.tree_at(lambda s: s.terminate, new_state, new_state.terminate | small), aux


def _full_args(args, cfg):
    """Residual arguments with the anchor's sensitivity ∂u/∂p (zeros for case III)."""
    p_base, p_anchor, u_anchor, data, sw, L0 = args
    sens = _sensitivity(p_anchor, u_anchor, cfg)
    if cfg.case == 3:
        u_anchor = jnp.zeros(3)
    return (p_base, p_anchor, u_anchor, sens, data, sw, L0)


@functools.partial(jax.jit, static_argnums=2)
def _lm_core(z0, args, cfg):
    """Levenberg–Marquardt (optimistix, `_StatisticalLM`) from z0: (z, success, steps).

    `args` = (p_base, p_anchor, u_anchor, data, sqrt_weights, L0).
    """
    full = _full_args(args, cfg)
    sw = args[4]
    dof = jnp.maximum(jnp.sum(sw > 0) - z0.shape[0], 1).astype(z0.dtype)
    solver = _StatisticalLM(rtol=cfg.tol, atol=cfg.tol, dof=dof, frac=cfg.stop_frac)
    sol = optx.least_squares(
        lambda z, a: _residuals(z, a, cfg), solver, z0, full,
        max_steps=cfg.max_steps, throw=False,
    )
    return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


@functools.partial(jax.jit, static_argnums=2)
def _jacobian(z, args, cfg):
    """Residual Jacobian at z and the residual's aux: (jac, (r, cx, cy, state, ok))."""
    return jax.jacfwd(_residuals_aux, has_aux=True)(z, _full_args(args, cfg), cfg)


def _lm(z0, args, cfg):
    """Levenberg–Marquardt from z0, then the residual Jacobian at the solution (host arrays):
    (z, r, jac, cx, cy, state, success, steps)."""
    z, success, steps = _lm_core(jnp.asarray(z0), args, cfg)
    jac, (r, cx, cy, state, ok) = _jacobian(z, args, cfg)
    return tuple(np.asarray(o) for o in (z, r, jac, cx, cy, state, success & ok, steps))


def _information(z, args, cfg, rel_step=1e-5):
    r"""Observed information $\tfrac12\nabla^2 S = J^\top J + \sum_i r_i \nabla^2 r_i$ at z, by
    central differences of the exact gradient $J^\top r$ (2 p calls of the compiled residual
    Jacobian, no further compilation).

    Gauss–Newton keeps only $J^\top J$. That is not enough here: where the placement can
    slide the traced points along the curved wall to mimic a change of λ0⁺ (outlines crowded
    near the base, for instance) the two nearly cancel in $J^\top J$, and the residuals'
    curvature — a point sliding a distance t along a wall of curvature κ moves κt²/2 off it —
    is what fixes the combination; error bars from $J^\top J$ alone came out 2.4× too wide
    (median) and up to 18× on such outlines (`fitting/error_bars.py`).
    """
    z = np.asarray(z, dtype=float)
    h = rel_step * (1.0 + np.abs(z))

    def grad(zz):
        jac, aux = _jacobian(jnp.asarray(zz), args, cfg)
        return np.asarray(jac).T @ np.asarray(aux[0])

    cols = np.stack([(grad(z + e) - grad(z - e)) / (2.0 * h[i])
                     for i, e in enumerate(np.diag(h))], axis=1)
    return 0.5 * (cols + cols.T)


@functools.partial(jax.jit, static_argnums=3)
def _curve_jit(p, p_anchor, u_anchor, cfg):
    sens = jnp.zeros((u_anchor.shape[0], p.shape[0]))
    return _curve(p, p_anchor, u_anchor, sens, cfg)


def _curve_at(p, u, cfg):
    """The wall of an equilibrium with known unknowns `u`; the configuration is stripped of
    what the wall does not depend on (free names, LM settings), so one compilation per case
    serves every fit."""
    cfg = cfg._replace(free=(), log=(), max_steps=0, tol=0.0)
    return _curve_jit(jnp.asarray(p), jnp.asarray(p), jnp.asarray(u), cfg)


# ----------------------------------------------------------------------------- results
class Identifiability(eqx.Module):
    """Identifiability of the free parameters (the placement is included in the analysis).

    **Fields:** `names` (free model parameters, then rotation, tx, ty), `singular_values`
    (of the column-normalised Jacobian, relative to the largest), `correlations` (matrix over
    the free model parameters; NaN rows for non-identifiable ones), `not_identifiable`
    (names), `combinations` (for each near-null direction, the names it involves),
    `notes` (human-readable lines).
    """

    names: tuple
    singular_values: np.ndarray
    correlations: np.ndarray
    not_identifiable: tuple
    combinations: tuple
    notes: tuple

    def to_dict(self) -> dict:
        corr = np.where(np.isfinite(self.correlations), self.correlations, np.nan)
        return {
            "singular_values": [float(v) for v in self.singular_values],
            "not_identifiable": list(self.not_identifiable),
            "combinations": [list(c) for c in self.combinations],
            "correlations": [[None if not np.isfinite(v) else float(v) for v in row] for row in corr],
            "notes": list(self.notes),
        }


class FitResult(eqx.Module):
    """A fitted outline.

    **Fields:** `names` (free parameters), `values`/`stderr` (dicts; `stderr[name]` is `None`
    where the parameter is not identifiable), `covariance` (free model parameters, natural
    units), `case` ("I", "II", "III"), `rms_um` (unweighted RMS point-to-wall distance, µm),
    `converged` (the optimiser converged and the solution is admissible), `params` and
    `lambda_plus` (the full fitted parameter set), `state` (m0, F, s_c of the equilibrium),
    `placement` (rotation, translation, mirror), `identifiability`, `candidates` (one dict
    per case tried), `stable` (whether the fitted configuration is the equilibrium the model
    reaches on a dehydration or rehydration path; `None` if not checked), `message`.
    """

    names: tuple
    values: dict
    stderr: dict
    covariance: np.ndarray
    case: str
    rms_um: float
    converged: bool
    params: AntherParams
    lambda_plus: float
    state: dict
    placement: dict
    identifiability: Identifiability
    candidates: tuple
    stable: object
    message: str
    n_points: int
    data_um: np.ndarray
    wall_um: np.ndarray
    mirror_wall_um: np.ndarray
    symmetry_um: np.ndarray

    def to_dict(self) -> dict:
        return {
            "params": {
                n: {"value": self.values[n], "stderr": self.stderr[n]} for n in self.names
            },
            "case": self.case,
            "rms": self.rms_um,
            "converged": self.converged,
            "stable": self.stable,
            "n_points": self.n_points,
            "state": self.state,
            "placement": self.placement,
            "identifiability": self.identifiability.to_dict(),
            "candidates": list(self.candidates),
            "message": self.message,
        }

    def plot(self, ax=None, *, title: str | None = None):
        """Data (dots) over the fitted wall, its mirror image and the symmetry line (µm)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.5, 5.5))
        ax.plot(*self.wall_um.T, "-", color="C0", lw=2, label=f"fitted wall (case {self.case})")
        ax.plot(*self.mirror_wall_um.T, "-", color="C0", lw=1, alpha=0.35, label="mirror locule")
        ax.plot(*self.symmetry_um.T, "--", color="0.5", lw=1, label="symmetry line")
        ax.plot(*self.data_um.T, ".", color="C3", ms=4, label="traced outline")
        ax.set_aspect("equal")
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("y (µm)")
        if title is None:
            lam = self.values.get("lambda_plus", self.lambda_plus)
            se = self.stderr.get("lambda_plus")
            lam_txt = f"λ0⁺ = {lam:.4g}" + (f" ± {se:.2g}" if se is not None else "")
            title = f"{lam_txt}, case {self.case}, rms {self.rms_um:.2g} µm"
        ax.set_title(title)
        ax.legend(loc="best", fontsize=8)
        return ax

    def __repr__(self) -> str:
        lines = [f"FitResult(case {self.case}, rms {self.rms_um:.3g} um, "
                 f"converged={self.converged}, stable={self.stable}, n={self.n_points})"]
        for n in self.names:
            se = self.stderr[n]
            se_txt = f"± {se:.3g}" if se is not None else "(not identifiable)"
            lines.append(f"  {n:13s} = {self.values[n]:.6g} {se_txt}")
        for note in self.identifiability.notes:
            lines.append(f"  note: {note}")
        tried = []
        for c in self.candidates:
            if c.get("screened"):
                tried.append(f"{c['case']} screened out ({c['scan_rms']:.3g} um on the library)")
            elif c.get("rms") is None:
                tried.append(f"{c['case']} not started")
            else:
                tried.append(f"{c['case']} {c['rms']:.3g} um"
                             + ("" if c["admissible"] else " (inadmissible)"))
        lines.append("  cases: " + "; ".join(tried))
        return "\n".join(lines)


# ----------------------------------------------------------------------------- helpers
def _weights(xy, mode):
    if mode == "uniform":
        return np.ones(len(xy))
    if mode != "arclength":
        raise ParameterError(f"weights must be 'arclength' or 'uniform', got {mode!r}")
    seg = np.hypot(*np.diff(xy, axis=0).T)
    w = np.zeros(len(xy))
    w[:-1] += 0.5 * seg
    w[1:] += 0.5 * seg
    return w / w.mean()


def _pad(n, block=32):
    return max(block, int(math.ceil(n / block)) * block)


def _kabsch(w, src, dst):
    """Weighted 2-D Kabsch: rotation angle and translation with R src + t ≈ dst (closed form:
    the angle is atan2 of the weighted cross and dot sums of the centred pairs)."""
    cs, cd = w @ src, w @ dst
    a, b = src - cs, dst - cd
    dot = jnp.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    cross = jnp.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    rot = jnp.arctan2(cross, dot)
    c, s = jnp.cos(rot), jnp.sin(rot)
    return rot, cd - jnp.stack([c * cs[0] - s * cs[1], s * cs[0] + c * cs[1]])


@jax.jit
def _scan(data, w, curves):
    """Best rigid placement of one outline on each of a set of model curves, and its misfit.

    Correspondence by arc length under three hypotheses — the outline covers the whole wall,
    starts at the base, ends at the tip — refined by four ICP iterations (nearest model
    vertex); the best hypothesis is kept. `data` (n, 2) centred, in L0 units; `w` (n,) weights
    (0 on padding); `curves` (k, m, 2). **Returns:** weighted mean-square signed distance (k,),
    rotation (k,), translation (k, 2).
    """
    w = w / jnp.sum(w)
    sd = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.hypot(*jnp.diff(data, axis=0).T))])
    total = sd[-1]

    def one_curve(curve):
        sm = jnp.concatenate([jnp.zeros(1),
                              jnp.cumsum(jnp.hypot(*jnp.diff(curve, axis=0).T))])
        length = sm[-1]
        hyps = jnp.stack([sd / total * length, jnp.clip(sd, 0.0, length),
                          jnp.clip(length - (total - sd), 0.0, length)])

        def one_hyp(target):
            m = jnp.stack([jnp.interp(target, sm, curve[:, 0]),
                           jnp.interp(target, sm, curve[:, 1])], -1)

            def icp(placement, _):
                q = _to_model_frame(data, *placement)
                d2 = jnp.sum((q[:, None, :] - curve[None]) ** 2, -1)
                return _kabsch(w, data, curve[jnp.argmin(d2, axis=1)]), None

            (rot, t), _ = jax.lax.scan(icp, _kabsch(w, data, m), None, length=4)
            d = _signed_distance(_to_model_frame(data, rot, t), curve[:, 0], curve[:, 1])
            return jnp.sum(w * d**2), rot, t

        cost, rot, t = jax.vmap(one_hyp)(hyps)
        j = jnp.argmin(cost)
        return cost[j], rot[j], t[j]

    return jax.vmap(one_curve)(curves)


def _curvature_start(data):
    """λ0⁺-free estimate of the wall's signed curvature (1/L0 units): algebraic circle fit."""
    x, y = data[:, 0], data[:, 1]
    a = np.stack([x, y, np.ones_like(x)], -1)
    sol, *_ = np.linalg.lstsq(a, x**2 + y**2, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = math.sqrt(max(sol[2] + cx**2 + cy**2, 1e-30))
    # Sign: turning direction from base to tip (anticlockwise positive).
    d = np.diff(data, axis=0)
    turn = np.sum(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0])
    return math.copysign(1.0 / r, turn)


def _lambda_for_curvature(params, kappa):
    """Thin formulation: the λ0⁺ whose free arc has curvature κ (given the other fields)."""
    beta, phi = float(params.beta), float(params.phi)
    return float(params.lambda_minus) + (kappa - float(params.kappa0)) * (1.0 + beta) / phi


def _coerce_free(free) -> tuple:
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",") if f.strip()]
    free = tuple(free)
    for name in free:
        if name not in NAMES:
            raise ParameterError(f"cannot fit {name!r}: choose from {', '.join(NAMES)}")
    if len(set(free)) != len(free):
        raise ParameterError(f"free parameters repeated: {', '.join(free)}")
    return free


def _coerce_data(outline, mirror):
    if isinstance(outline, Outline):
        xy = np.asarray(outline.xy)
    else:
        xy = validate_points(outline)
    if mirror:
        xy = xy * np.array([-1.0, 1.0])
    return xy


class _Problem(NamedTuple):
    """Host-side description of one outline's fit (before padding)."""

    data: np.ndarray  # centred, in L0 units (mirrored if asked)
    centre: np.ndarray  # µm
    sw: np.ndarray
    n: int


def _prepare(outline, L0_um, mirror, weights, n_pad):
    xy = _coerce_data(outline, mirror)
    centre = xy.mean(0)
    data = (xy - centre) / L0_um
    w = _weights(xy, weights)
    pad = n_pad - len(xy)
    data = np.concatenate([data, np.repeat(data[-1:], pad, 0)])
    sw = np.concatenate([np.sqrt(w), np.zeros(pad)])
    return _Problem(data, centre, sw, len(xy))


#: Equilibria per case in the shape library that screens the cases and starts each fit.
N_LIBRARY = 20
_SCAN_POINTS = 41


class _Library(NamedTuple):
    """Equilibria of one forced case at the start parameters, and their walls."""

    lams: np.ndarray  # (k,)
    p: np.ndarray  # (k, 8) packed parameters
    u: np.ndarray  # (k, n_unknowns) converged shooting unknowns (zeros for case III)
    curves: np.ndarray  # (k, n_model, 2) the walls, model frame


def _library_lambdas(case, tr, lam_given):
    """λ0⁺ of the library: the given value, or N_LIBRARY interior points of the case's region
    at the start parameters (case II on the stable branch, opening → fold; case I on the
    dehydration path, snap-through → release; case III below the opening)."""
    if lam_given is not None:
        return np.array([float(lam_given)])
    if case == 3:
        hi = float(tr.opening) if tr is not None else 2.5
        lo = max(0.05, min(0.4, hi - 0.5))
    elif tr is None:
        return np.zeros(0)
    else:
        opening, snap, fold = float(tr.opening), float(tr.snap_through), float(tr.fold)
        release = float(tr.release)
        top = release if math.isfinite(release) else math.inf
        if case == 2:
            lo, hi = opening, fold if math.isfinite(fold) else min(top, opening + 0.5)
        elif math.isfinite(snap):
            lo, hi = snap, min(top, snap + 0.5)
        else:
            return np.zeros(0)
    return lo + (hi - lo) * (np.arange(N_LIBRARY) + 0.5) / N_LIBRARY


def _library(case, setup, lam_given, cfg) -> _Library | None:
    """The converged equilibria of `case` at the library's λ0⁺ (`None` if there are none)."""
    rows = []
    for lam in _library_lambdas(case, setup.tr, lam_given):
        p = setup.params.to_vector(float(lam))
        if case == 3:
            u = np.zeros(3)
        else:
            path = "rehydration" if case == 2 else "dehydration"
            eq = equilibrium(setup.params, float(lam), path=path, transitions=setup.tr,
                             throw=False)
            if not eq.converged or int(eq.case_code) != case:
                continue
            u = np.array([float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)])
            u = u[:2] if case == 2 else u
        cx, cy, _, ok = _curve_at(p, u, cfg)
        if bool(ok):
            rows.append((float(lam), np.asarray(p), u, np.stack([cx, cy], -1)))
    if not rows:
        return None
    lams, ps, us, curves = zip(*rows)
    return _Library(np.array(lams), np.stack(ps), np.stack(us), np.stack(curves))


def _admissible(case, state, tol=_ADMISSIBLE_TOL):
    m0, force, sc, theta_end, min_x = (float(v) for v in state)
    if not all(math.isfinite(v) for v in (m0, force, theta_end, min_x)):
        return False, "non-finite state"
    if min_x < -tol:
        return False, "the wall crosses the symmetry line"
    if case == 1 and not (0.0 < sc < 1.0):
        return False, f"contact point s_c = {sc:.3g} outside (0, 1)"
    if case in (1, 2) and force < -tol:
        return False, f"negative contact force F = {force:.3g}"
    if case == 2 and theta_end > 1.5 * math.pi + tol:
        return False, "the tip turns past the symmetry line"
    return True, ""


def _identifiability(jac, free, z_model_vals, log, sw, r, n, tol, corr_tol=0.95,
                     nuisance=_PLACEMENT, information=None):
    r"""Covariance (natural units) and identifiability report from the residual Jacobian.

    Columns of `jac`: the free model parameters (`free`), then the `nuisance` placement ones.
    The covariance is the sandwich $\sigma^2 H^{-1} J^\top W J H^{-1}$ with $H$ the observed
    `information` ($\tfrac12\nabla^2 S$; Gauss–Newton's $J^\top J$ when not given or not
    positive definite).
    """
    k = len(free)
    names = tuple(free) + tuple(nuisance)
    jac = np.asarray(jac)
    norms = np.linalg.norm(jac, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    js = jac / norms
    _, svals, vt = np.linalg.svd(js, full_matrices=False)
    rel = svals / svals[0] if svals[0] > 0 else svals
    null = [vt[i] for i in range(len(rel)) if rel[i] < tol]
    bad = set()
    combos = []
    for v in null:
        involved = tuple(names[j] for j in range(len(names)) if abs(v[j]) > 0.05)
        combos.append(involved)
        bad.update(involved)
    a = js.T @ js
    if information is not None:
        h = np.asarray(information) / np.outer(norms, norms)
        if np.all(np.isfinite(h)) and np.all(np.linalg.eigvalsh(h) > tol**2 * np.trace(a)):
            a = h
    b = js.T @ (js * (sw[:, None] ** 2))
    a_pinv = np.linalg.pinv(a, rcond=tol**2, hermitian=True)
    w = sw**2
    d = np.where(w > 0, r / np.where(sw > 0, sw, 1.0), 0.0)
    dof = max(n - len(names), 1)
    sigma2 = float(np.sum(d**2) / dof)
    cov_s = sigma2 * a_pinv @ b @ a_pinv
    cov_z = cov_s / np.outer(norms, norms)
    scale = np.array([v if lg else 1.0 for v, lg in zip(z_model_vals, log)])
    cov = cov_z[:k, :k] * np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    notes = []
    for combo in combos:
        model_names = [c for c in combo if c in free]
        if len(model_names) >= 2:
            notes.append(
                f"{' and '.join(model_names)} are not separately identifiable from these data "
                "(only a combination is); fix all but one of them"
            )
        elif len(model_names) == 1:
            others = [c for c in combo if c not in free]
            why = f" (confounded with the placement: {', '.join(others)})" if others else ""
            notes.append(f"{model_names[0]} is not identifiable from these data{why}; fix it")
    bad_model = tuple(n_ for n_ in free if n_ in bad)
    for i in range(k):
        if free[i] in bad:
            corr[i, :] = np.nan
            corr[:, i] = np.nan
    for i in range(k):
        for j in range(i + 1, k):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) > corr_tol:
                notes.append(f"{free[i]} and {free[j]} are strongly correlated (r = {corr[i, j]:+.3f})")
    report = Identifiability(
        names=names,
        singular_values=rel,
        correlations=corr,
        not_identifiable=bad_model,
        combinations=tuple(combos),
        notes=tuple(notes),
    )
    return cov, se, report


#: Below this fraction of the wall covered by the outline, a fit counts as partial.
_PARTIAL = 0.9


def _wall_coverage(prob, rot, t, cx, cy):
    """Fraction of the model wall's length between the outline's first and last projections."""
    c, s = math.cos(float(rot)), math.sin(float(rot))
    d = prob.data[: prob.n]
    q = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], -1) + np.asarray(t)
    idx = np.argmin((q[:, None, 0] - cx[None]) ** 2 + (q[:, None, 1] - cy[None]) ** 2, axis=1)
    return float(idx.max() - idx.min()) / (len(cx) - 1)


def _frame_points(points_model, rot, t, centre, L0_um, mirror):
    """Model-frame points (n, 2) → the outline's own frame (µm)."""
    m = np.asarray(points_model) - t
    c, s = math.cos(rot), math.sin(rot)
    back = m @ np.array([[c, -s], [s, c]]) * L0_um + centre
    if mirror:
        back = back * np.array([-1.0, 1.0])
    return back


# ----------------------------------------------------------------------------- driver
class _Setup(NamedTuple):
    free: tuple
    free_idx: tuple
    log: tuple
    case_codes: tuple
    params: AntherParams
    tr: object
    L0_um: float


def _setup(L0_um, params, free, cases, lambda_plus, numerics) -> _Setup:
    free = _coerce_free(free)
    if not (isinstance(L0_um, (int, float)) and math.isfinite(L0_um) and L0_um > 0):
        raise ParameterError(f"L0 must be a positive length in micrometres, got {L0_um!r}")
    params = AntherParams.lily() if params is None else params
    codes = []
    for c in cases:
        if c not in CASE_CODES:
            raise ParameterError(f"unknown case {c!r}: choose from I, II, III")
        codes.append(CASE_CODES[c])
    if lambda_plus is None and "lambda_plus" not in free:
        raise ParameterError("lambda_plus is not free: give its value")
    try:
        tr = transitions(params, numerics=numerics)
    except ConvergenceError:
        tr = None  # no closed family at the start parameters: only case III can be started
    return _Setup(free, tuple(NAMES.index(n) for n in free), tuple(n in _LOG for n in free),
                  tuple(codes), params, tr, float(L0_um))


def _candidate(case, prob, out):
    """Summarise one LM run (host side): (candidate dict, best-tuple)."""
    z, r, jac, cx, cy, state, _, steps = out
    success = _converged(out, prob)
    rms = _rms(r, prob)
    adm, why = _admissible(case, state)
    ok = adm and bool(success)
    cand = {"case": CASE_NAMES[case], "rms": rms, "admissible": adm,
            "converged": bool(success), "steps": int(steps)}
    if why:
        cand["note"] = why
    score = (not ok, rms if math.isfinite(rms) else math.inf)
    return cand, (score, case, z, r, jac, cx, cy, state, ok, why)


def _gn_step_negligible(jac, r, n, frac=0.05):
    """Statistical convergence test: the remaining Gauss–Newton step is below `frac` of every
    parameter's standard error (used when Levenberg–Marquardt stops on its step budget on the
    slightly kinked polyline misfit)."""
    jac, r = np.asarray(jac), np.asarray(r)
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(r))) or np.max(np.abs(r)) >= _FAILED_RESIDUAL:
        return False
    step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
    sigma2 = float(np.sum(r**2)) / max(n - jac.shape[1], 1)
    cov = sigma2 * np.linalg.pinv(jac.T @ jac, hermitian=True)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return bool(np.all(np.abs(step) <= frac * se + 1e-12))


def _finish(outline, prob, best, candidates, setup, mirror, ident_tol, check_stability,
            numerics, p_base, information=None) -> FitResult:
    _, case, z, r, jac, cx, cy, state, ok, why = best
    free, free_idx, log = setup.free, setup.free_idx, setup.log
    k = len(free)
    vals = [math.exp(z[i]) if log[i] else float(z[i]) for i in range(k)]
    cov, se, report = _identifiability(jac, free, vals, log, prob.sw, r, prob.n, ident_tol,
                                       information=information)
    covered = _wall_coverage(prob, z[k], z[k + 1 : k + 3], cx, cy)
    if covered < _PARTIAL and case != 3:
        report = eqx.tree_at(lambda rep: rep.notes, report, report.notes + (
            f"the outline covers {covered:.0%} of the wall: error bars of closed (case "
            f"{CASE_NAMES[case]}) walls traced in part are linearised and too narrow "
            "(recovery study: 75-85 % coverage of nominal 95 % intervals)",))
    values = dict(zip(free, vals))
    stderr = {n: (None if n in report.not_identifiable else float(se[i]))
              for i, n in enumerate(free)}
    p_fit = _with_free(p_base, free_idx, log, z)
    lam_fit = float(p_fit[rod.LAMBDA_PLUS])
    try:
        fitted = AntherParams(**{n: float(p_fit[i]) for i, n in enumerate(FIELDS)},
                              formulation=setup.params.formulation)
    except ParameterError as err:
        fitted, ok, why = setup.params, False, f"fitted parameters are not physical: {err}"
    stable = None
    if check_stability and ok:
        stable = _check_stable(fitted, lam_fit, case, state, numerics)
    rot, t = float(z[k]), np.asarray(z[k + 1 : k + 3])
    L0 = setup.L0_um
    wall = _frame_points(np.stack([cx, cy], -1), rot, t, prob.centre, L0, mirror)
    mirror_wall = _frame_points(np.stack([-cx, cy], -1), rot, t, prob.centre, L0, mirror)
    ytop = max(float(np.max(cy)), 0.0) * 1.1 + 0.05
    sym = _frame_points(np.array([[0.0, -0.05], [0.0, ytop]]), rot, t, prob.centre, L0, mirror)
    message = "" if ok else (why or "the optimiser did not converge")
    if stable is False:
        message = ("the fitted configuration is an unstable or unreachable equilibrium at the "
                   "fitted parameters")
    return FitResult(
        names=free,
        values=values,
        stderr=stderr,
        covariance=cov,
        case=CASE_NAMES[case],
        rms_um=_rms(r, prob),
        converged=bool(ok),
        params=fitted,
        lambda_plus=lam_fit,
        state={"moment_base": float(state[0]), "contact_force": float(state[1]),
               "contact_s": None if case == 3 else float(state[2])},
        placement={"rotation_rad": rot, "mirror": bool(mirror),
                   # where the model's origin (foot of the symmetry line) lies in the data frame
                   "origin_um": [float(v) for v in _frame_points(
                       np.zeros((1, 2)), rot, t, prob.centre, L0, mirror)[0]]},
        identifiability=report,
        candidates=tuple(candidates),
        stable=stable,
        message=message,
        n_points=prob.n,
        data_um=_coerce_data(outline, False),
        wall_um=wall,
        mirror_wall_um=mirror_wall,
        symmetry_um=sym,
    )


_COMPETITIVE = 3.0


def _starts(prob, setup, libs, cfgs, lam_given):
    """Per case: the library member the outline fits best (after a rigid placement) —
    (mean-square misfit, p, u, rotation, translation)."""
    data, w = jnp.asarray(prob.data), jnp.asarray(prob.sw**2)
    # The screen compares misfits of 10 µm and more: 41 of the wall's points are plenty.
    sub = np.unique(np.linspace(0, cfgs[3].n_model - 1, _SCAN_POINTS).round().astype(int))
    starts = {}
    for case, lib in libs.items():
        if lib is None:
            continue
        cost, rot, t = (np.asarray(a) for a in _scan(data, w, jnp.asarray(lib.curves[:, sub])))
        j = int(np.argmin(cost))
        starts[case] = (float(cost[j]), lib.p[j], lib.u[j], float(rot[j]), t[j])
    if 3 in starts and "lambda_plus" in setup.free and lam_given is None:
        # Also the free arc with the outline's own curvature (covers walls opened wider than
        # the library reaches).
        lam = _lambda_for_curvature(setup.params, _curvature_start(prob.data[: prob.n]))
        if setup.tr is not None:
            lam = min(lam, float(setup.tr.opening) - 1e-2)
        p = setup.params.to_vector(max(lam, 0.05))
        cx, cy, _, _ = _curve_at(p, np.zeros(3), cfgs[3])
        cost, rot, t = (np.asarray(a)[0] for a in _scan(
            data, w, jnp.stack([cx, cy], -1)[None, sub]))
        if float(cost) < starts[3][0]:
            starts[3] = (float(cost), np.asarray(p), np.zeros(3), float(rot), t)
    return starts


def _fit_one(outline, prob, setup, libs, cfgs, *, lam_given, screen, refine, mirror,
             ident_tol, check_stability, numerics, say):
    """Screen the cases on the shape library, fit the competitive ones, keep the best."""
    starts = _starts(prob, setup, libs, cfgs, lam_given)
    L0 = setup.L0_um
    scan_rms = {c: math.sqrt(max(s[0], 0.0)) * L0 for c, s in starts.items()}
    best_scan = min(scan_rms.values(), default=math.inf)
    entries, runs = {}, {}
    for case in setup.case_codes:
        name = CASE_NAMES[case]
        if case not in starts:
            entries[case] = {"case": name, "rms": None, "admissible": False,
                             "converged": False, "note": "no start equilibrium"}
            continue
        if screen is not None and scan_rms[case] > screen * best_scan:
            entries[case] = {"case": name, "rms": None, "admissible": False, "converged": False,
                             "scan_rms": scan_rms[case], "screened": True,
                             "note": f"screened out: library misfit {scan_rms[case]:.3g} um "
                                     f"> {screen:g} x the best case's {best_scan:.3g} um"}
            continue
        _, p_s, u_s, rot, t = starts[case]
        vals = [float(p_s[i]) for i in setup.free_idx]
        z0 = np.array([math.log(v) if lg else v for v, lg in zip(vals, setup.log)]
                      + [rot, *np.asarray(t)])
        args = (jnp.asarray(p_s), jnp.asarray(p_s), jnp.asarray(u_s), jnp.asarray(prob.data),
                jnp.asarray(prob.sw), L0)
        t_start = time.perf_counter()
        out = _lm(z0, args, cfgs[case])
        runs[case] = [out, int(out[7]), args, p_s]
        say(f"case {name}: fitted in {time.perf_counter() - t_start:.2f} s "
            f"(rms {_rms(out[1], prob):.3g} um)")
    # Refine: continue unconverged candidates whose misfit is within a factor `_COMPETITIVE`
    # of the best, for up to `refine` more budgets.
    for _ in range(refine):
        rms = {c: _rms(r[0][1], prob) for c, r in runs.items()}
        rms = {c: v if math.isfinite(v) else math.inf for c, v in rms.items()}
        best_rms = min(rms.values(), default=math.inf)
        todo = [c for c, r in runs.items()
                if not _converged(r[0], prob) and rms[c] <= _COMPETITIVE * best_rms]
        if not todo:
            break
        for case in todo:
            out, steps, args, p_s = runs[case]
            new = _lm(out[0], args, cfgs[case])
            runs[case] = [new, steps + int(new[7]), args, p_s]
    best, p_base, best_args = None, None, None
    for case, (out, steps, args, p_s) in runs.items():
        cand, tup = _candidate(case, prob, out)
        cand["steps"] = steps
        cand["scan_rms"] = scan_rms[case]
        entries[case] = cand
        if best is None or tup[0] < best[0]:
            best, p_base, best_args = tup, p_s, args
    if best is None:
        raise ConvergenceError("no case could be started for this outline "
                               "(no start equilibrium at the start parameters)")
    cands = [entries[c] for c in setup.case_codes]
    info = _information(best[2], best_args, cfgs[best[1]])
    return _finish(outline, prob, best, cands, setup, mirror, ident_tol, check_stability,
                   numerics, p_base, information=info)


def _rms(r, prob):
    """RMS misfit (µm) of the outline's real points from the weighted residual `r`."""
    return float(np.sqrt(np.mean((r[: prob.n] / prob.sw[: prob.n]) ** 2)))


def _converged(out, prob):
    return bool(out[6]) or _gn_step_negligible(out[2], out[1], prob.n)


def fit_outline(
    outline,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool | str = False,
    weights: str = "arclength",
    check_stability: bool = True,
    n_model: int = 161,
    max_steps: int = 60,
    tol: float = 1e-5,
    ident_tol: float = 1e-4,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    refine: int = 0,
    screen: float | None = 2.0,
    progress=None,
) -> FitResult:
    r"""Fit the wall model to one traced outline.

    **Arguments:**

    - `outline`: an [`antherjax.outline.Outline`][] or an (n, 2) array of points (µm, base → tip).
    - `L0_um`: the wall length $L_0^*$ in µm (sets the scale; not fitted).
    - `params`: fixed values of the parameters that are not free, and start values of those
      that are (default: the lily preset).
    - `free`: names to fit (`AntherParams` fields and `"lambda_plus"`), e.g. `("lambda_plus",)`
      or `"lambda_plus,phi"`.
    - `lambda_plus`: start value (free) or fixed value (not free) of λ0⁺; when free and `None`,
      each case starts from the member of the shape library (below) that fits the outline best.
    - `cases`: configurations to try; the admissible best fit wins (all are in `candidates`).
    - `screen`: the cases are first compared on a shape library (`N_LIBRARY` equilibria per
      case across its λ0⁺ region at the start parameters, each rigidly placed on the outline);
      a case whose best library misfit is more than `screen` times the best case's is not
      fitted (its candidate says so). `None` fits every case.
    - `mirror`: `False` (the outline follows the convention of `antherjax.outline`), `True`
      (it is the mirror locule), or `"auto"` (fit both, keep the better — not meaningful for a
      circular open wall, whose mirror image is another circular arc).
    - `weights`: `"arclength"` (each point weighted by its share of the outline) or `"uniform"`.
    - `check_stability`: also check that the fitted configuration is the one the model reaches
      on a dehydration or rehydration path at the fitted parameters (one transitions solve).
    - `n_model`: points of the model polyline; `max_steps`, `tol`: Levenberg–Marquardt budget
      per round and (relative and absolute) tolerance; `refine`: extra rounds for the
      competitive candidates (see [`antherjax.fit_outlines`][]); `ident_tol`: relative singular value below which
      a direction counts as not identifiable.
    - `numerics`: solver settings; inside the fit, Newton is capped at `max_newton` steps
      (it starts from a first-order prediction, so a solve that needs more is a step that
      Levenberg–Marquardt should reject anyway).
    - `progress`: optional callable receiving progress messages.

    **Returns:** a [`antherjax.fit.FitResult`][].
    """
    kwargs = dict(free=free, lambda_plus=lambda_plus, cases=cases, weights=weights,
                  check_stability=check_stability, n_model=n_model, max_steps=max_steps, tol=tol,
                  ident_tol=ident_tol, numerics=numerics, max_newton=max_newton,
                  refine=refine, screen=screen, progress=progress)
    if mirror == "auto":
        results = [fit_outline(outline, L0_um, params, mirror=m, **kwargs) for m in (False, True)]
        ok = [r for r in results if r.converged] or results
        return min(ok, key=lambda r: r.rms_um)
    return fit_outlines([outline], L0_um, params, mirror=mirror, **kwargs)[0]


def fit_outlines(
    outlines,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool = False,
    weights: str = "arclength",
    check_stability: bool = True,
    n_model: int = 161,
    max_steps: int = 60,
    tol: float = 1e-5,
    ident_tol: float = 1e-4,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    refine: int = 0,
    screen: float | None = 2.0,
    progress=None,
) -> list:
    """Fit many outlines of the same wall model (the same `L0_um`, `params` and free names);
    arguments as [`antherjax.fit_outline`][].

    The shape library (`N_LIBRARY` equilibria per case at the start parameters) is computed
    once and shared: each outline is screened on it and fitted in the cases that pass the
    screen, one after another (a sequential loop, not `vmap`: under `vmap` every outline's
    adaptive shooting and Levenberg–Marquardt loop would run for as long as the slowest
    one's). Progress goes to `progress` about once a second. **Returns:** a list of
    `FitResult`, in the order of `outlines`.
    """
    if screen is not None and not (isinstance(screen, (int, float)) and screen >= 1):
        raise ParameterError(f"screen must be None or a factor >= 1, got {screen!r}")
    setup = _setup(L0_um, params, free, cases, lambda_plus, numerics)
    say = progress or (lambda msg: None)
    outlines = list(outlines)
    if not outlines:
        raise ParameterError("no outlines to fit")
    n_pad = _pad(max(len(_coerce_data(o, False)) for o in outlines))
    probs = [_prepare(o, setup.L0_um, bool(mirror), weights, n_pad) for o in outlines]
    num = numerics._replace(max_newton=max_newton)
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ParameterError(f"max_steps must be a positive integer, got {max_steps!r}")
    cfgs = {case: _Config(case, setup.free_idx, setup.log, setup.params.formulation, num,
                          n_model, max_steps, tol)
            for case in (*setup.case_codes, 3)}
    t_start = time.perf_counter()
    libs = {case: _library(case, setup, lambda_plus, cfgs[case]) for case in setup.case_codes}
    say(f"shape library ({sum(len(lb.lams) for lb in libs.values() if lb is not None)} "
        f"equilibria) in {time.perf_counter() - t_start:.2f} s")
    single = len(probs) == 1
    results, t_start, last = [], time.perf_counter(), time.perf_counter()
    for i, (outline, prob) in enumerate(zip(outlines, probs)):
        results.append(_fit_one(
            outline, prob, setup, libs, cfgs, lam_given=lambda_plus, screen=screen,
            refine=refine, mirror=bool(mirror), ident_tol=ident_tol,
            check_stability=check_stability, numerics=numerics,
            say=say if single else (lambda msg: None)))
        now = time.perf_counter()
        if not single and (now - last > 1.0 or i + 1 == len(probs)):
            say(f"fitted {i + 1}/{len(probs)} outlines in {now - t_start:.1f} s")
            last = now
    return results


def _check_stable(params, lam, case, state, numerics):
    """Is the fitted (case, m0, F) the equilibrium reached on a dehydration or rehydration path?"""
    try:
        tr = transitions(params, numerics=numerics)
    except ConvergenceError:
        return case == 3
    for path in ("dehydration", "rehydration"):
        eq = equilibrium(params, lam, path=path, transitions=tr, throw=False)
        if not eq.converged or int(eq.case_code) != case:
            continue
        if case == 3:
            return True
        if abs(float(eq.contact_force) - float(state[1])) < 1e-4 * (1 + abs(float(state[1]))):
            return True
    return False


# ----------------------------------------------------------------------------- joint fits
class JointFitResult(eqx.Module):
    """Joint fit of several outlines of one anther (shared parameters, per-outline hydration).

    **Fields:** `names` (shared names, then `name[i]` per outline), `values`, `stderr`
    (`None` where not identifiable), `covariance`, `cases` (one per outline), `rms_um` (per
    outline), `converged`, `identifiability`, `individual` (the per-outline fits that fixed
    the cases and the start values).
    """

    names: tuple
    values: dict
    stderr: dict
    covariance: np.ndarray
    cases: tuple
    rms_um: tuple
    converged: bool
    identifiability: Identifiability
    individual: tuple

    def to_dict(self) -> dict:
        return {
            "params": {n: {"value": self.values[n], "stderr": self.stderr[n]} for n in self.names},
            "cases": list(self.cases),
            "rms": list(self.rms_um),
            "converged": self.converged,
            "identifiability": self.identifiability.to_dict(),
        }

    def __repr__(self) -> str:
        lines = [f"JointFitResult(cases {', '.join(self.cases)}, rms "
                 f"{', '.join(f'{r:.3g}' for r in self.rms_um)} um, converged={self.converged})"]
        for n in self.names:
            se = self.stderr[n]
            lines.append(f"  {n:16s} = {self.values[n]:.6g} "
                         + (f"± {se:.3g}" if se is not None else "(not identifiable)"))
        for note in self.identifiability.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)


class _JointConfig(NamedTuple):
    groups: tuple  # ((case, (outline indices...)), ...)
    shared_idx: tuple
    per_idx: tuple
    shared_log: tuple
    per_log: tuple
    n_out: int
    formulation: str
    numerics: Numerics
    n_model: int
    max_steps: int
    tol: float


def _joint_residuals(z, args, jc):
    p_anchor, u_anchor, data, sw, L0 = args  # stacked over outlines
    ks, kp, n = len(jc.shared_idx), len(jc.per_idx), jc.n_out
    shared = [jnp.exp(z[i]) if jc.shared_log[i] else z[i] for i in range(ks)]
    per = z[ks : ks + kp * n].reshape(n, kp) if kp else jnp.zeros((n, 0))
    place = z[ks + kp * n :].reshape(n, 3)
    per = jnp.stack([jnp.exp(per[:, j]) if jc.per_log[j] else per[:, j] for j in range(kp)], 1) \
        if kp else per
    p = p_anchor
    if ks:
        p = p.at[:, jnp.array(jc.shared_idx)].set(jnp.broadcast_to(jnp.stack(shared), (n, ks)))
    if kp:
        p = p.at[:, jnp.array(jc.per_idx)].set(per)
    res = [None] * n
    oks = []
    for case, idx in jc.groups:
        ii = jnp.array(idx)
        cfg = _Config(case, (), (), jc.formulation, jc.numerics, jc.n_model, jc.max_steps, jc.tol)
        ua_g = u_anchor[ii][:, :2] if case == 2 else u_anchor[ii]
        sens = jax.vmap(lambda pa, ua: _sensitivity(pa, ua, cfg))(p_anchor[ii], ua_g)

        def one(pi, pa, ua, si, zi, di, swi):
            cx, cy, _, ok = _curve(pi, pa, ua, si, cfg)
            d = _signed_distance(_to_model_frame(di, zi[0], zi[1:3]), cx, cy) * L0
            return swi * d, ok

        r_g, ok_g = jax.vmap(one)(p[ii], p_anchor[ii], ua_g, sens, place[ii], data[ii],
                                  sw[ii])
        for j, i in enumerate(idx):
            res[i] = r_g[j]
        oks.append(jnp.all(ok_g))
    r = jnp.concatenate(res)
    ok = jnp.all(jnp.stack(oks)) & jnp.all(jnp.isfinite(r))
    return jnp.where(ok, r, _FAILED_RESIDUAL * jnp.maximum(sw.reshape(-1), 1e-3))


@functools.partial(jax.jit, static_argnums=2)
def _joint_lm(z0, args, jc):
    solver = optx.LevenbergMarquardt(rtol=jc.tol, atol=jc.tol)
    sol = optx.least_squares(lambda z, a: _joint_residuals(z, a, jc), solver, z0, args,
                             max_steps=jc.max_steps, throw=False)
    z = sol.value
    jac = jax.jacfwd(_joint_residuals)(z, args, jc)
    return z, _joint_residuals(z, args, jc), jac, sol.result == optx.RESULTS.successful


def fit_joint(
    outlines,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    shared: Sequence[str] | str = ("phi", "beta"),
    per_outline: Sequence[str] | str = ("lambda_plus",),
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool = False,
    weights: str = "arclength",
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
    """
    shared, per = _coerce_free(shared), _coerce_free(per_outline)
    if set(shared) & set(per):
        raise ParameterError("a parameter cannot be both shared and per-outline")
    params = AntherParams.lily() if params is None else params
    say = progress or (lambda msg: None)
    outlines = list(outlines)
    indiv = fit_outlines(outlines, L0_um, params, free=per, cases=cases, mirror=mirror,
                         weights=weights, check_stability=False, numerics=numerics,
                         max_newton=max_newton, progress=progress)
    say("individual fits: " + ", ".join(f"{r.case} ({r.rms_um:.3g} um)" for r in indiv))
    n = len(outlines)
    n_pad = _pad(max(len(_coerce_data(o, False)) for o in outlines))
    probs = [_prepare(o, float(L0_um), bool(mirror), weights, n_pad) for o in outlines]
    p_anchor = np.stack([r.params.to_vector(r.lambda_plus) for r in indiv])
    u_anchor = np.stack([[r.state["moment_base"], r.state["contact_force"],
                          r.state["contact_s"] if r.state["contact_s"] is not None else 1.0]
                         for r in indiv])
    groups = {}
    for i, r in enumerate(indiv):
        groups.setdefault(CASE_CODES[r.case], []).append(i)
    # Anchors carry 3 unknowns (m0, F, s_c); case II groups use the first two.
    jc = _JointConfig(
        groups=tuple((c, tuple(ix)) for c, ix in sorted(groups.items())),
        shared_idx=tuple(NAMES.index(s) for s in shared),
        per_idx=tuple(NAMES.index(s) for s in per),
        shared_log=tuple(s in _LOG for s in shared),
        per_log=tuple(s in _LOG for s in per),
        n_out=n, formulation=params.formulation,
        numerics=numerics._replace(max_newton=max_newton), n_model=161,
        max_steps=max_steps, tol=tol,
    )
    z_sh = [math.log(float(p_anchor[0, i])) if lg else float(p_anchor[0, i])
            for i, lg in zip(jc.shared_idx, jc.shared_log)]
    z_per = [math.log(r.values[s]) if s in _LOG else r.values[s] for r in indiv for s in per]
    z_pl = []
    for r, prob in zip(indiv, probs):
        # Re-derive the model-frame placement of the individual fit from its result.
        z_pl += _placement_z(r, prob, float(L0_um), bool(mirror))
    z0 = np.array(z_sh + z_per + z_pl)
    args = (jnp.asarray(p_anchor), jnp.asarray(u_anchor),
            jnp.asarray(np.stack([p.data for p in probs])),
            jnp.asarray(np.stack([p.sw for p in probs])), float(L0_um))
    t_start = time.perf_counter()
    z, r, jac, success = _joint_lm(jnp.asarray(z0), args, jc)
    say(f"joint fit: {time.perf_counter() - t_start:.2f} s")
    z, r, jac = np.asarray(z), np.asarray(r), np.asarray(jac)
    names = tuple(shared) + tuple(f"{s}[{i}]" for i in range(n) for s in per)
    logs = jc.shared_log + tuple(jc.per_log[j] for _ in range(n) for j in range(len(per)))
    k = len(names)
    vals = [math.exp(z[i]) if logs[i] else float(z[i]) for i in range(k)]
    sw_all = np.concatenate([p.sw for p in probs])
    cov, se, report = _identifiability(
        jac, names, vals, logs, sw_all, r, sum(p.n for p in probs), ident_tol,
        nuisance=tuple(f"{q}[{i}]" for i in range(n) for q in _PLACEMENT),
    )
    rms = []
    for i, prob in enumerate(probs):
        ri = r[i * n_pad : i * n_pad + prob.n] / prob.sw[: prob.n]
        rms.append(float(np.sqrt(np.mean(ri**2))))
    return JointFitResult(
        names=names, values=dict(zip(names, vals)),
        stderr={nm: (None if nm in report.not_identifiable else float(se[i]))
                for i, nm in enumerate(names)},
        covariance=cov, cases=tuple(r_.case for r_ in indiv), rms_um=tuple(rms),
        converged=bool(success) and all(math.isfinite(v) for v in rms),
        identifiability=report, individual=tuple(indiv),
    )


def _placement_z(res: FitResult, prob, L0_um, mirror):
    """Model-frame placement (rotation, tx, ty) that maps `prob.data` onto the fitted wall."""
    # FitResult stores the placement via the data-frame origin; recompute z from rotation and
    # the origin: the data-frame point origin_um maps to the model origin (0, 0).
    rot = res.placement["rotation_rad"]
    origin = np.asarray(res.placement["origin_um"], dtype=float)
    if mirror:
        origin = origin * np.array([-1.0, 1.0])
    q = (origin - prob.centre) / L0_um
    c, s = math.cos(rot), math.sin(rot)
    t = -np.array([c * q[0] - s * q[1], s * q[0] + c * q[1]])
    return [rot, float(t[0]), float(t[1])]


# ----------------------------------------------------------------------------- synthetic data
def synthetic_outline(
    params: AntherParams,
    lambda_plus: float,
    L0_um: float,
    *,
    n: int = 60,
    noise_um: float = 0.0,
    coverage: tuple = (0.0, 1.0),
    rotation: float = 0.0,
    translation_um=(0.0, 0.0),
    mirror: bool = False,
    uneven: float = 0.0,
    seed: int = 0,
    path: str = "dehydration",
    transitions=None,
):
    """An outline made by the model: the equilibrium wall at λ0⁺, sampled and perturbed.

    Points at reference arc lengths s in `coverage` (equally spaced, or with `uneven` > 0
    randomly clustered), Gaussian noise of `noise_um` (µm, each coordinate), then rotated by
    `rotation`, translated, and optionally mirrored (x → −x, *before* the rotation).
    Deterministic for a given `seed` (NumPy `default_rng`).

    **Returns:** `(Outline, Equilibrium)`.
    """
    from ..analysis.equilibrium import _shape_jit

    rng = np.random.default_rng(seed)
    eq = equilibrium(params, lambda_plus, path=path, transitions=transitions)
    s0, s1 = coverage
    u = np.linspace(0.0, 1.0, n)
    if uneven > 0:
        u = np.sort(np.concatenate([[0.0, 1.0], rng.beta(1.0, 1.0 + 4 * uneven, n - 2)]))
    s = s0 + (s1 - s0) * u
    shape = _shape_jit(eq, jnp.asarray(s))
    xy = np.stack([np.asarray(shape.x), np.asarray(shape.y)], -1) * L0_um
    xy = xy + noise_um * rng.standard_normal(xy.shape)
    if mirror:
        xy = xy * np.array([-1.0, 1.0])
    c, s_ = math.cos(rotation), math.sin(rotation)
    xy = xy @ np.array([[c, s_], [-s_, c]]) + np.asarray(translation_um, dtype=float)
    meta = {
        "synthetic": "yes (made by antherjax.fit.synthetic_outline, not a micrograph)",
        "lambda_plus": float(lambda_plus), "L0_um": float(L0_um), "noise_um": float(noise_um),
        "coverage": f"{float(s0):g}-{float(s1):g}", "rotation": float(rotation),
        "mirror": bool(mirror), "seed": int(seed), "params": repr(params),
    }
    return Outline(xy, metadata=meta, source="synthetic"), eq
