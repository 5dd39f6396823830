r"""Shooting residuals of the closed configurations (MODEL.md §3).

Every function has the signature `fn(u, q, static) -> (residual, outputs)` expected by
[`antherjax.solvers.implicit.implicit_root`][]; `static = (formulation, numerics)`. `q` is the packed
parameter vector `p` (8 entries), possibly followed by a branch coordinate.

Clamp: $x(0) = x_0$, $y(0) = 0$, $\theta(0) = \pi - \theta_0$; contact load $N = (F, 0)$.

- Case II (tips touching), unknowns $(m_0, F)$: $x(1) = 0$, $m(1) = 0$.
- Case I (contact at $s_c$), unknowns $(m_0, F, s_c)$, integrated on $\tau = s/s_c$:
  $x(s_c) = 0$, $\theta(s_c) = 3\pi/2$, $m(s_c) = 0$.

The outputs are the end state $(x, y, \theta, m)$ at $s = 1$ (case II) or $s = s_c$ (case I).
[`antherjax.solvers.shooting.wall`][] samples the whole wall of a solved configuration (the one
construction behind `Equilibrium.shape` and the fitted walls).
"""

from __future__ import annotations

import math
import operator
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..model import rod
from .numerics import integrate

THREE_HALVES_PI = 1.5 * jnp.pi
#: Slack of the admissibility checks. Newton stops at residuals and steps below 1e-10 on
#: O(1)-scaled unknowns, so a contact force or tip angle that is exactly on its bound at the
#: true root lies within ~1e-10 of it; 1e-8 leaves a factor 100 for the integration error and
#: the conditioning near the bounds, and is still far below any physically meaningful F or angle.
#: (The fitting layer once used 1e-6 and the equilibria 1e-8: one value serves both.)
ADMISSIBLE_TOL = 1e-8

#: Codes of [`antherjax.solvers.shooting.inadmissibility`][] and what each means.
INADMISSIBLE = {
    0: "",
    1: "non-finite state",
    2: "the wall crosses the symmetry line",
    3: "the contact point s_c lies outside (0, 1)",
    4: "negative contact force",
    5: "the tip turns past the symmetry line",
}
#: Weight of the fold condition det ∂(x(1), m(1))/∂(m0, F) = 0 against the two boundary
#: residuals; it changes only the scaling of Newton's residual, not the root.
_DET_SCALE = 10.0


def initial_state(p, m0):
    return jnp.stack([p[rod.X0], jnp.zeros(()), rod.clamp_angle(p), m0])


def _shoot(p, m0, force, scale, static):
    formulation, numerics = static
    end, ok, _ = integrate(
        initial_state(p, m0), p, force, jnp.zeros(()), scale,
        formulation=formulation, numerics=numerics,
    )
    # A failed integration poisons the residual, so Newton reports it instead of returning it.
    return jnp.where(ok, end, jnp.nan)


def case_ii(u, p, static):
    """Case II at fixed λ0⁺: unknowns (m0, F); residual (x(1), m(1))."""
    end = _shoot(p, u[0], u[1], 1.0, static)
    return boundary_residual("II", end), end


def case_i(u, p, static):
    """Case I at fixed λ0⁺: unknowns (m0, F, s_c); residual (x, θ − 3π/2, m) at s_c."""
    end = _shoot(p, u[0], u[1], u[2], static)
    return boundary_residual("I", end), end


def boundary_residual(case: str, end):
    r"""The far-end conditions of a closed case on the end state `end = (x, y, θ, m)`.

    Case II at the tip: $(x(1), m(1))$; case I at the contact point:
    $(x(s_c), \theta(s_c) - 3\pi/2, m(s_c))$. The one definition used by single and multiple
    shooting and by the benchmarks.
    """
    if case == "II":
        return jnp.stack([end[0], end[3]])
    if case == "I":
        return jnp.stack([end[0], end[2] - THREE_HALVES_PI, end[3]])
    raise ValueError(f"case must be 'I' or 'II', got {case!r}")


class ScalarOps:
    """The array functions `inadmissibility`, the equilibrium's result code and its case
    choice use, on Python scalars (`xp=SCALARS`): one concrete solve decides on the host in a
    few µs, where NumPy's 0-d arrays took ≈ 45 µs of a ≈ 0.7 ms call. The same expressions,
    so the same decision."""

    isfinite = staticmethod(math.isfinite)
    isnan = staticmethod(math.isnan)
    logical_not = staticmethod(operator.not_)

    @staticmethod
    def select(conditions, values, default):
        return next((v for c, v in zip(conditions, values) if c), default)

    @staticmethod
    def where(condition, x, y):
        return x if condition else y


SCALARS = ScalarOps()


def inadmissibility(case_code, force, contact_s, tip_angle, min_x=jnp.inf, tol=ADMISSIBLE_TOL,
                    xp=jnp):
    r"""0 if a converged state is admissible (MODEL.md §3), else the code of the first violated
    condition (see `INADMISSIBLE`).

    Case I needs $0 < s_c \le 1$ and $F \ge 0$; case II $F \ge 0$ and $\theta(1) \le 3\pi/2$;
    every case $x \ge 0$ along the wall when its smallest `min_x` is given. All bounds have the
    slack `tol`. Traceable; case codes 1, 2, 3 as in [`antherjax.Equilibrium`][]. `xp=numpy`
    on the host (eager `jax.numpy` loads one small compiled program per operation), or
    `xp=SCALARS` on Python floats (one concrete solve).
    """
    finite = xp.isfinite(force) & xp.isfinite(tip_angle) & xp.logical_not(xp.isnan(min_x))
    return xp.select(
        [
            xp.logical_not(finite),
            min_x < -tol,
            (case_code == 1) & xp.logical_not((contact_s > 0.0) & (contact_s < 1.0 + tol)),
            (case_code != 3) & (force < -tol),
            (case_code == 2) & (tip_angle > THREE_HALVES_PI + tol),
        ],
        [1, 2, 3, 4, 5],
        0,
    )


def _with_lambda(q, lam):
    return q[: rod.N_PARAMS].at[rod.LAMBDA_PLUS].set(lam)


def case_ii_at_tip_angle(u, q, static):
    """Case II with λ0⁺ unknown and the tip angle θ(1) = q[8] prescribed (branch coordinate)."""
    p = _with_lambda(q, u[2])
    end = _shoot(p, u[0], u[1], 1.0, static)
    return jnp.concatenate([boundary_residual("II", end), (end[2] - q[rod.N_PARAMS])[None]]), end


def case_i_at_contact(u, q, static):
    """Case I with λ0⁺ unknown and the contact point s_c = q[8] prescribed."""
    p = _with_lambda(q, u[2])
    end = _shoot(p, u[0], u[1], q[rod.N_PARAMS], static)
    return boundary_residual("I", end), end


def case_i_at_lambda(u, q, static):
    """Case I at the λ0⁺ = q[8] (a branch coordinate): unknowns (m0, F, s_c)."""
    return case_i(u, _with_lambda(q, q[rod.N_PARAMS]), static)


def case_ii_fold(u, q, static):
    r"""Fold of case II: unknowns (m0, F, λ0⁺); residual $(x(1), m(1), \det J)$ with
    $J = \partial(x(1), m(1))/\partial(m_0, F)$ — the shooting Jacobian is singular at a fold."""
    p = _with_lambda(q, u[2])

    def bc(mf):
        return case_ii(mf, p, static)

    res, end = bc(u[:2])
    jac = jax.jacfwd(lambda mf: bc(mf)[0])(u[:2])
    det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
    return jnp.concatenate([res, (_DET_SCALE * det)[None]]), end


def opening(u, p, static):
    """Opening threshold: λ0⁺ = u[0] at which the free arc's tip reaches x = 0 (closed form)."""
    formulation, _ = static
    tip = rod.free_arc_tip(_with_lambda(p, u[0]), formulation)
    return tip[0][None], jnp.stack(tip)


class Wall(NamedTuple):
    """The wall sampled at reference arc lengths s: position, tangent angle and moment, and
    which samples lie on an unloaded (free-arc) part."""

    x: jax.Array
    y: jax.Array
    theta: jax.Array
    moment: jax.Array
    free: jax.Array


def wall(p, case_code, moment_base, contact_force, contact_s, end, s, *, formulation, numerics,
         adjoint=None) -> Wall:
    r"""The wall of a solved configuration at the reference arc lengths `s`.

    The loaded part (case I: $s \le s_c$, integrated on $\tau = s/s_c$; case II: the whole
    wall) is integrated from the clamp with the solved $m_0$ = `moment_base` and
    $F$ = `contact_force`; the unloaded parts (case III: the whole wall, from the clamp; case I:
    beyond $s_c$, from `end` = $(x, y, \theta)$ at $s_c$) are free arcs in closed form
    ([`antherjax.model.rod.arc`][]). `contact_s` is used in case I only.

    `case_code` (1, 2, 3) is a Python int — only that case is traced (the fit, whose case is
    fixed) — or a traced integer (one compilation serves every equilibrium). `adjoint` is
    passed to the integration (forward mode by default; reverse differentiation of the shape
    needs e.g. `diffrax.DirectAdjoint()`).
    """
    lam_f, dtheta_f = rod.free_state(p, formulation)
    sc = jnp.where(case_code == 1, contact_s, 1.0)

    def loaded():
        ys, _, _ = integrate(
            initial_state(p, moment_base), p, contact_force, jnp.zeros(()), sc,
            formulation=formulation, numerics=numerics, ts=jnp.clip(s / sc, 0.0, 1.0),
            adjoint=adjoint,
        )
        return ys

    def unloaded():
        return jnp.zeros((s.shape[0], 4))

    if isinstance(case_code, int):
        head = unloaded() if case_code == 3 else loaded()
    else:
        head = jax.lax.cond(case_code == 3, unloaded, loaded)
    start = jnp.where(case_code == 3, jnp.stack([p[rod.X0], 0.0, rod.clamp_angle(p)]), end[:3])
    s_from = jnp.where(case_code == 3, s, jnp.maximum(s - sc, 0.0))
    ax, ay, at = rod.arc(start[0], start[1], start[2], lam_f, dtheta_f, s_from)
    free = (case_code == 3) | (s > sc)
    return Wall(
        x=jnp.where(free, ax, head[:, 0]),
        y=jnp.where(free, ay, head[:, 1]),
        theta=jnp.where(free, at, head[:, 2]),
        moment=jnp.where(free, 0.0, head[:, 3]),
        free=free,
    )
