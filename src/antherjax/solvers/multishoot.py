r"""Multiple shooting for the closed configurations, and a conditioning report.

Single shooting (`antherjax.shooting`) integrates the whole wall from the clamp and solves for
$(m_0, F)$ (case II) or $(m_0, F, s_c)$ (case I). Its Jacobian contains the state-transition
matrix $\Phi(1, 0) = \partial X(1)/\partial X(0)$ of the rod equations, which grows like
$\exp(\int_0^1 \mu\,ds)$ with $\mu$ the local growth rate of perturbations. For the elastica
limit $\theta'' = \lambda_f^2F\sin\theta$ the linearisation is
$\delta\theta'' = \lambda_f^2F\cos\theta\,\delta\theta$, so perturbations grow like
$\exp(\lambda_f\sqrt{F\cos\theta}\,s)$ wherever $\cos\theta > 0$: a large contact force on a
wall that spends long stretches pointing outwards makes single shooting ill-conditioned.

Multiple shooting splits $[0, 1]$ into $K$ equal segments with nodes $s_k = k/K$. The unknowns
are the single-shooting ones plus the states $X_k = (x, y, \theta, m)(s_k)$ at the $K-1$
interior nodes; each segment is integrated from its own node (all $K$ at once, `jax.vmap`), and
the residual is

$$R = \big(\phi_0(X_0(m_0)) - X_1,\ \dots,\ \phi_{K-2}(X_{K-2}) - X_{K-1},\
      \mathrm{bc}(\phi_{K-1}(X_{K-1}))\big),$$

with $\phi_k$ the flow over one segment ($\Delta s = 1/K$; case I: $\Delta\tau = 1/K$ on
$\tau = s/s_c$, the vector field scaled by $s_c$). The Jacobian is block bidiagonal; it is
assembled from one forward-mode Jacobian per segment (5–6 tangents each, vmapped) and solved
densely ($n = 2 + 4(K-1)$, or one more for case I).

The fold of case II is singular *by construction*: there $\det\partial(x(1), m(1))/\partial
(m_0, F) = 0$, and the multiple-shooting Jacobian has the same null vector, so both condition
numbers diverge there. [`antherjax.solvers.multishoot.shooting_conditioning`][] therefore also reports
$\|\Phi(1, 0)\|\,\|\Phi(1, 0)^{-1}\|$, the conditioning of the integration alone, which is what
multiple shooting improves (to that of one segment).

**Measured** (`benchmarks/conditioning.py`, README "Conditioning"): over α = 10 … 1e8 and the
most curled walls of the model's ranges (x0 = 0.02 with Φ = 50; θ0 = π), $\kappa(\Phi(1, 0))$
stays below 100 and the single-shooting condition number below 75 away from the fold (≈ 300 at
1e-4 from it, where $\sigma_{\min} \to 0$ by construction); α hardly matters (the field tends to
the elastica). Both methods reach the same error (≤ 8.5e-10 in $(m_0, F)$). Multiple shooting's
per-segment $\kappa(\Phi_k)$ is ≤ 5, but single shooting never needed it, and from poor
guesses plain multiple-shooting Newton is no more robust (with K ≥ 8 it diverged from a guess
5 % off at the curled wall's tangency, where single shooting converged). So
[`antherjax.equilibrium`][] does **not** fall back to it: no call of the stress run
(`make stress`, 676 equilibria) fails to converge, so there is nothing for a fallback to
rescue. It is kept as an option, and it is the tool for walls curled past the model's range
(case II continued beyond θ(1) = 3π/2), where $\kappa(\Phi(1, 0))$ reaches 1e3–2e3.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import shooting
from .numerics import DEFAULT, Numerics, integrate
from ..model.params import AntherParams

CASES = ("II", "I")


class MultipleShootingSolution(NamedTuple):
    r"""Result of [`antherjax.solvers.multishoot.solve_case_ii_multiple`][] or
    [`antherjax.solvers.multishoot.solve_case_i_multiple`][].

    **Fields:**

    - `moment_base`, `contact_force`, `contact_s` ($m(0)$, $F$, $s_c$; $s_c = 1$ in case II).
    - `tip`: $(x, y, \theta, m)$ at $s = 1$ (case II) or $s = s_c$ (case I).
    - `nodes`: the states at the $K+1$ nodes, shape $(K+1, 4)$ (first: the clamp).
    - `residual`: max-norm of the multiple-shooting residual (continuity and boundary
      conditions) at the solution; `iterations`, `converged`.
    - `condition_single`, `condition_multiple`: 2-norm condition numbers of the
      column-scaled single- and multiple-shooting Jacobians at the solution.
    """

    moment_base: float
    contact_force: float
    contact_s: float
    tip: np.ndarray
    nodes: np.ndarray
    residual: float
    iterations: int
    converged: bool
    condition_single: float
    condition_multiple: float


# ----------------------------------------------------------------------------- residual
def _n_shoot(case: str) -> int:
    return 2 if case == "II" else 3


def _segment(v, p, static, segments: int):
    """Flow over one segment: `v = (x, y, θ, m, F, s_c)` → end state (4,)."""
    formulation, numerics = static
    end, ok, _ = integrate(v[:4], p, v[4], jnp.zeros(()), v[5] / segments,
                           formulation=formulation, numerics=numerics)
    return jnp.where(ok, end, jnp.nan)


def _split(u, p, case: str, segments: int):
    """Unknown vector → (segment start states (K, 4), F, s_c)."""
    n = _n_shoot(case)
    m0, force = u[0], u[1]
    sc = u[2] if case == "I" else jnp.ones(())
    first = shooting.initial_state(p, m0)
    starts = jnp.concatenate([first[None], u[n:].reshape(segments - 1, 4)])
    return starts, force, sc


def _segment_inputs(u, p, case, segments):
    starts, force, sc = _split(u, p, case, segments)
    k = starts.shape[0]
    return jnp.concatenate([starts, jnp.full((k, 1), force), jnp.full((k, 1), sc)], axis=1)


def _ends(u, p, static, case, segments, vectorise: bool):
    vs = _segment_inputs(u, p, case, segments)
    seg = lambda v: _segment(v, p, static, segments)  # noqa: E731
    return jax.vmap(seg)(vs) if vectorise else jax.lax.map(seg, vs)


def residual(u, p, static, case: str = "II", segments: int = 8, vectorise: bool = True):
    r"""Multiple-shooting residual (continuity at the $K-1$ interior nodes, then the BCs).

    **Arguments:**

    - `u`: $(m_0, F[, s_c], X_1, \dots, X_{K-1})$, length $n_s + 4(K-1)$.
    - `p`: packed parameters; `static`: `(formulation, numerics)`.
    - `case`: `"II"` or `"I"`; `segments`: $K$; `vectorise`: `jax.vmap` over the segments
      (otherwise a sequential `lax.map`).

    **Returns:** `(residual, end_states)`, the latter of shape $(K, 4)$.
    """
    n = _n_shoot(case)
    ends = _ends(u, p, static, case, segments, vectorise)
    cont = (ends[:-1] - u[n:].reshape(segments - 1, 4)).reshape(-1)
    return jnp.concatenate([cont, shooting.boundary_residual(case, ends[-1])]), ends


def _residual_and_jacobian(u, p, static, case, segments, vectorise):
    """Residual and its block-bidiagonal Jacobian from one Jacobian per segment."""
    n = _n_shoot(case)
    vs = _segment_inputs(u, p, case, segments)

    def seg(v):
        end = _segment(v, p, static, segments)
        return end, end

    jac_seg = jax.jacfwd(seg, has_aux=True)
    g, ends = jax.vmap(jac_seg)(vs) if vectorise else jax.lax.map(jac_seg, vs)  # (K, 4, 6)
    nodes = u[n:].reshape(segments - 1, 4)
    cont = (ends[:-1] - nodes).reshape(-1)
    bc = functools.partial(shooting.boundary_residual, case)
    res = jnp.concatenate([cont, bc(ends[-1])])
    # The conditions are linear in the end state: their Jacobian is a constant selection.
    dbc = jax.jacfwd(bc)(ends[-1])

    size = n + 4 * (segments - 1)
    jac = jnp.zeros((size, size))
    shoot_cols = [4, 5][: n - 1]  # F (and s_c) columns of a segment Jacobian
    for k in range(segments):
        rows = slice(4 * k, 4 * k + 4) if k < segments - 1 else slice(4 * k, 4 * k + n)
        gk = g[k] if k < segments - 1 else dbc @ g[k]
        # dependence on F (and s_c) of every segment
        jac = jac.at[rows, 1:n].set(gk[:, jnp.array(shoot_cols)])
        if k == 0:
            jac = jac.at[rows, 0].set(gk[:, 3])  # the clamp state depends on m0 only
        else:
            col = n + 4 * (k - 1)
            jac = jac.at[rows, col:col + 4].set(gk[:, :4])
        if k < segments - 1:
            col = n + 4 * k
            jac = jac.at[rows, col:col + 4].add(-jnp.eye(4))
    return res, jac, ends


@functools.partial(jax.jit, static_argnums=(2, 3, 4, 5))
def _newton(u0, p, static, case: str, segments: int, vectorise: bool):
    numerics = static[-1]
    tol = numerics.newton_tol

    def cond(carry):
        _, _, _, _, done, it = carry
        return (~done) & (it < numerics.max_newton)

    def body(carry):
        u, _, _, _, _, it = carry
        res, jac, ends = _residual_and_jacobian(u, p, static, case, segments, vectorise)
        du = jnp.linalg.solve(jac, res)
        small = (jnp.max(jnp.abs(du) / (tol + tol * jnp.abs(u))) < 1) & (jnp.max(jnp.abs(res)) < tol)
        failed = ~jnp.all(jnp.isfinite(du))
        # Keep the last evaluated iterate (value, residual and end states consistent).
        return (jnp.where(small | failed, u, u - du), u, res, ends, small | failed, it + 1)

    n = u0.shape[0]
    init = (u0, u0, jnp.full((n,), jnp.inf), jnp.zeros((segments, 4)), jnp.array(False),
            jnp.array(0))
    u, u_eval, res, ends, done, it = jax.lax.while_loop(cond, body, init)
    small = jnp.max(jnp.abs(res)) < tol
    converged = done & small & jnp.all(jnp.isfinite(u_eval))
    return u_eval, res, ends, converged, it


@functools.partial(jax.jit, static_argnums=(4, 5, 6))
def _initial_nodes(p, m0, force, sc, segments: int, formulation: str, numerics: Numerics):
    ts = jnp.linspace(0.0, 1.0, segments + 1)[1:-1]
    ys, ok, _ = integrate(shooting.initial_state(p, m0), p, force, jnp.zeros(()), sc,
                          formulation=formulation, numerics=numerics, ts=ts)
    return ys


@functools.partial(jax.jit, static_argnums=(2, 3, 4, 5))
def solve_from_guess(guess, p, static, case: str = "II", segments: int = 8,
                     vectorise: bool = True):
    r"""Jitted multiple-shooting Newton from a single-shooting guess (nodes by integrating it).

    **Arguments:** `guess` ($(m_0, F)$ or $(m_0, F, s_c)$), packed `p`, `static =
    (formulation, numerics)`, `case`, `segments`, `vectorise` — all but the first two static.

    **Returns:** `(u, residual, end_states, converged, iterations)` with `u` the full unknown
    vector (its first entries the shooting unknowns); batch it with `jax.lax.map`.
    """
    formulation, numerics = static
    sc = guess[2] if case == "I" else jnp.ones(())
    if segments > 1:
        nodes = _initial_nodes(p, guess[0], guess[1], sc, segments, formulation, numerics)
    else:
        nodes = jnp.zeros((0, 4))
    u0 = jnp.concatenate([guess, nodes.reshape(-1)])
    return _newton(u0, p, static, case, segments, vectorise)


def _check_segments(segments):
    if not isinstance(segments, int) or segments < 1:
        raise ValueError(f"segments must be a positive int, got {segments!r}")


def _solve(params: AntherParams, lambda_plus, guess, case, segments, nodes, numerics,
           vectorise, with_condition=True):
    _check_segments(segments)
    p = jnp.asarray(params.to_vector(lambda_plus))
    guess = jnp.asarray(guess, dtype=float)
    n = _n_shoot(case)
    sc = guess[2] if case == "I" else 1.0
    if segments == 1:
        node_states = jnp.zeros((0, 4))
    elif nodes is None:
        # Interior node states from integrating the single-shooting guess.
        node_states = _initial_nodes(p, guess[0], guess[1], sc, segments, params.formulation,
                                     numerics)
    else:
        node_states = jnp.asarray(nodes, dtype=float).reshape(segments - 1, 4)
    u0 = jnp.concatenate([guess[:n], node_states.reshape(-1)])
    static = (params.formulation, numerics)
    u, res, ends, conv, it = _newton(u0, p, static, case, segments, vectorise)
    u_np = np.asarray(u)
    cond_s = cond_m = float("nan")
    if with_condition and bool(conv):
        cond_s = condition_number(single_jacobian(params, lambda_plus, u_np[:n], case=case,
                                                  numerics=numerics), u_np[:n])
        cond_m = condition_number(np.asarray(_jacobian_jit(u, p, static, case, segments)), u_np)
    starts = np.asarray(_split(u, p, case, segments)[0])
    ends_np = np.asarray(ends)
    return MultipleShootingSolution(
        moment_base=float(u_np[0]),
        contact_force=float(u_np[1]),
        contact_s=float(u_np[2]) if case == "I" else 1.0,
        tip=ends_np[-1],
        nodes=np.concatenate([starts, ends_np[-1:]]),
        residual=float(np.max(np.abs(np.asarray(res)))),
        iterations=int(it),
        converged=bool(conv),
        condition_single=cond_s,
        condition_multiple=cond_m,
    )


def solve_case_ii_multiple(
    params: AntherParams,
    lambda_plus: float,
    guess=(-1.2, 1.4),
    *,
    segments: int = 8,
    nodes=None,
    numerics: Numerics = DEFAULT,
    vectorise: bool = True,
    with_condition: bool = True,
) -> MultipleShootingSolution:
    r"""Case II ($x(1) = 0$, $m(1) = 0$, $N = (F, 0)$) by multiple shooting with $K$ segments.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][]; `lambda_plus`: λ0⁺.
    - `guess`: $(m_0, F)$ to start Newton from.
    - `segments`: $K$ (static; each value compiles once). $K = 1$ is single shooting.
    - `nodes`: optional $(K-1, 4)$ interior node states; by default the guess is integrated
      once and sampled at $s_k = k/K$.
    - `numerics`: integration and Newton settings; `vectorise`: integrate the segments with
      `jax.vmap` (default) rather than a sequential `lax.map`.
    - `with_condition`: also compute the condition numbers at the solution.

    **Returns:** a [`antherjax.solvers.multishoot.MultipleShootingSolution`][].
    """
    return _solve(params, lambda_plus, guess, "II", segments, nodes, numerics, vectorise,
                  with_condition)


def solve_case_i_multiple(
    params: AntherParams,
    lambda_plus: float,
    guess,
    *,
    segments: int = 8,
    nodes=None,
    numerics: Numerics = DEFAULT,
    vectorise: bool = True,
    with_condition: bool = True,
) -> MultipleShootingSolution:
    r"""Case I (contact at $s_c$: $x = 0$, $\theta = 3\pi/2$, $m = 0$) by multiple shooting on
    $\tau = s/s_c \in [0, 1]$, $K$ equal segments in τ.

    **Arguments:** as [`antherjax.solvers.multishoot.solve_case_ii_multiple`][], with
    `guess = (m0, F, s_c)`.

    **Returns:** a [`antherjax.solvers.multishoot.MultipleShootingSolution`][].
    """
    return _solve(params, lambda_plus, guess, "I", segments, nodes, numerics, vectorise,
                  with_condition)


# ----------------------------------------------------------------------------- conditioning
@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _jacobian_jit(u, p, static, case, segments):
    return _residual_and_jacobian(u, p, static, case, segments, True)[1]


@functools.partial(jax.jit, static_argnums=(2, 3))
def _single_jacobian_jit(u, p, static, case):
    fn = shooting.case_ii if case == "II" else shooting.case_i
    return jax.jacfwd(lambda v: fn(v, p, static)[0])(u)


@functools.partial(jax.jit, static_argnums=(2,))
def _monodromy_jit(u, p, static):
    """State-transition matrix ∂X(end)/∂X(0) of the loaded wall (at fixed F, s_c)."""
    sc = u[2] if u.shape[0] == 3 else 1.0

    def flow(x0):
        end, ok, _ = integrate(x0, p, u[1], jnp.zeros(()), sc, formulation=static[0],
                               numerics=static[1])
        return jnp.where(ok, end, jnp.nan)

    return jax.jacfwd(flow)(shooting.initial_state(p, u[0]))


def single_jacobian(params: AntherParams, lambda_plus, u, *, case: str = "II",
                    numerics: Numerics = DEFAULT) -> np.ndarray:
    r"""Single-shooting Jacobian $\partial(x(1), m(1))/\partial(m_0, F)$ (case II) or
    $\partial(x, \theta, m)(s_c)/\partial(m_0, F, s_c)$ (case I), forward mode."""
    p = jnp.asarray(params.to_vector(lambda_plus))
    return np.asarray(_single_jacobian_jit(jnp.asarray(u, dtype=float), p,
                                           (params.formulation, numerics), case))


def multiple_jacobian(params: AntherParams, lambda_plus, u, *, case: str = "II",
                      segments: int = 8, numerics: Numerics = DEFAULT) -> np.ndarray:
    """Multiple-shooting Jacobian at the full unknown vector `u` (see `residual`)."""
    p = jnp.asarray(params.to_vector(lambda_plus))
    return np.asarray(_jacobian_jit(jnp.asarray(u, dtype=float), p,
                                    (params.formulation, numerics), case, segments))


def condition_number(jac, u=None) -> float:
    r"""2-norm condition number $\sigma_{\max}/\sigma_{\min}$ of $J D$, with the column scaling
    $D = \mathrm{diag}(\max(1, |u_i|))$ (the unknowns in their natural units; MODEL.md §6)."""
    jac = np.asarray(jac, dtype=float)
    if u is not None:
        jac = jac * np.maximum(1.0, np.abs(np.asarray(u, dtype=float)))[None, :]
    if not np.all(np.isfinite(jac)):
        return float("inf")
    sv = np.linalg.svd(jac, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def shooting_conditioning(
    params: AntherParams,
    lambda_plus: float,
    u,
    *,
    case: str = "II",
    segments: int = 8,
    numerics: Numerics = DEFAULT,
) -> dict:
    r"""Conditioning of single against multiple shooting at a solution `u` (the shooting
    unknowns $(m_0, F)$ or $(m_0, F, s_c)$).

    **Arguments:**

    - `params`, `lambda_plus`: the problem; `u`: a converged solution (single shooting).
    - `case`: `"II"` or `"I"`; `segments`: $K$ for the multiple-shooting Jacobian.

    **Returns:** a dict with

    - `single`, `multiple`: 2-norm condition numbers of the column-scaled Jacobians
      ([`antherjax.solvers.multishoot.condition_number`][]); both diverge at the case II fold.
    - `sigma_min_single`: the smallest singular value of the scaled single-shooting Jacobian
      (→ 0 at the fold, whatever the integration).
    - `transfer`: $\kappa_2(\Phi(1, 0))$ of the state-transition matrix of the loaded wall — the
      part of the conditioning due to the integration alone;
      `transfer_segment`: the largest $\kappa_2$ of an interior segment's transfer matrix;
      `growth`: $\|\Phi(1, 0)\|_2$.
    """
    _check_segments(segments)
    u = np.asarray(u, dtype=float)
    p = jnp.asarray(params.to_vector(lambda_plus))
    static = (params.formulation, numerics)
    js = single_jacobian(params, lambda_plus, u, case=case, numerics=numerics)
    sc = u[2] if case == "I" else 1.0
    nodes = _initial_nodes(p, u[0], u[1], sc, segments, params.formulation, numerics) \
        if segments > 1 else jnp.zeros((0, 4))
    full = np.concatenate([u, np.asarray(nodes).reshape(-1)])
    jm = multiple_jacobian(params, lambda_plus, full, case=case, segments=segments,
                           numerics=numerics)
    mono = np.asarray(_monodromy_jit(jnp.asarray(u), p, static))
    n = _n_shoot(case)
    seg_conds = []  # interior segments: their 4×4 transfer blocks in the Jacobian
    for k in range(1, segments - 1):
        blk = jm[4 * k:4 * k + 4, n + 4 * (k - 1):n + 4 * k]
        seg_conds.append(np.linalg.cond(blk))
    scaled = js * np.maximum(1.0, np.abs(u))[None, :]
    return dict(
        single=condition_number(js, u),
        multiple=condition_number(jm, full),
        sigma_min_single=float(np.linalg.svd(scaled, compute_uv=False)[-1]),
        transfer=float(np.linalg.cond(mono)),
        transfer_segment=float(max(seg_conds)) if seg_conds else float("nan"),
        growth=float(np.linalg.norm(mono, 2)),
    )


__all__ = [
    "MultipleShootingSolution",
    "condition_number",
    "multiple_jacobian",
    "residual",
    "shooting_conditioning",
    "single_jacobian",
    "solve_case_i_multiple",
    "solve_from_guess",
    "solve_case_ii_multiple",
]
