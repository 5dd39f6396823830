r"""The model wall of a fit: the equilibrium of a *forced* case at parameters p, as a polyline.

Which configuration (I, II, III) a wall is in is a discrete choice, so a fit forces one: the
case's shooting problem ([`antherjax.solvers.shooting.case_i`][]: unknowns m0, F, s_c;
[`antherjax.solvers.shooting.case_ii`][]: m0, F; case III is the closed-form free arc) is solved
by Newton with implicit differentiation ([`antherjax.solvers.implicit.implicit_root`][]), so
the fit's Jacobian differentiates *through* the equilibrium. Newton starts from an anchor — a
converged equilibrium at parameters p_a — moved to first order along its sensitivity
S = ∂u/∂p, u ≈ u_a + S (p − p_a), so the fit stays on the branch it started on even when the
free parameters move the case boundaries. The polyline is then
[`antherjax.solvers.shooting.wall`][], the construction behind `Equilibrium.shape`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program
from ..model import rod
from ..solvers import shooting
from ..solvers.implicit import implicit_root
from ..solvers.numerics import Numerics


class WallSpec(NamedTuple):
    """What the fitted wall depends on besides p and the anchor (hashable: a static argument)."""

    case: int  # 1, 2, 3
    formulation: str
    numerics: Numerics
    n_model: int = 161  # polyline points, equally spaced in s
    opens: bool = False  # case II opens to case III where its contact force is negative


class CaseState(NamedTuple):
    """The forced case's equilibrium behind a fitted wall (arrays; a pytree)."""

    moment_base: jax.Array  # m0 (0 in case III)
    contact_force: jax.Array  # F (0 in case III)
    contact_s: jax.Array  # s_c (1 in case II, NaN in case III)
    tip_angle: jax.Array  # θ at the contact point (case I) or the tip
    min_x: jax.Array  # smallest x along the wall (admissibility: x ≥ 0)


def _shooting_fn(case):
    return shooting.case_ii if case == 2 else shooting.case_i


def solve_case(p, p_anchor, u_anchor, sens, spec: WallSpec):
    """Newton on the forced case's shooting problem from the first-order prediction
    u_a + S (p − p_a): (unknowns, end state, converged)."""
    guess = u_anchor + sens @ (jax.lax.stop_gradient(p) - p_anchor)
    u, end, _, conv = implicit_root(_shooting_fn(spec.case), (spec.formulation, spec.numerics),
                                    guess, p)
    return u, end, conv > 0


def sensitivity(p_anchor, u_anchor, spec: WallSpec):
    """∂u/∂p at the anchor equilibrium (implicit function theorem; zeros for case III)."""
    if spec.case == 3:
        return jnp.zeros((3, p_anchor.shape[0]))
    static = (spec.formulation, spec.numerics)
    fn = _shooting_fn(spec.case)
    jr_u, jr_p = jax.jacfwd(lambda u, p: fn(u, p, static)[0], argnums=(0, 1))(u_anchor, p_anchor)
    return -jnp.linalg.solve(jr_u, jr_p)


def case_wall(p, p_anchor, u_anchor, sens, spec: WallSpec):
    """The model wall at `spec.n_model` equally spaced s: (x, y, `CaseState`, converged)."""
    s = jnp.linspace(0.0, 1.0, spec.n_model)
    case = spec.case
    if case == 3:
        zero = jnp.zeros(())
        w = shooting.wall(p, 3, zero, zero, zero, jnp.zeros(3), s,
                          formulation=spec.formulation, numerics=spec.numerics)
        lam_f, dth_f = rod.free_state(p, spec.formulation)
        min_x = rod.arc_min_x(p[rod.X0], rod.clamp_angle(p), lam_f, dth_f, 1.0)
        state = CaseState(zero, zero, jnp.array(jnp.nan), w.theta[-1], min_x)
        return w.x, w.y, state, jnp.array(True)
    u, end, ok = solve_case(p, p_anchor, u_anchor, sens, spec)
    sc = u[2] if case == 1 else jnp.ones(())
    w = shooting.wall(p, case, u[0], u[1], sc, end, s,
                      formulation=spec.formulation, numerics=spec.numerics)
    if case == 1:
        # The loaded samples, then the free tail beyond s_c in closed form.
        lam_f, dth_f = rod.free_state(p, spec.formulation)
        tail_min = rod.arc_min_x(end[0], end[2], lam_f, dth_f, 1.0 - sc)
        min_x = jnp.minimum(jnp.min(jnp.where(w.free, jnp.inf, w.x)), tail_min)
    else:
        min_x = jnp.min(w.x)
    return w.x, w.y, CaseState(u[0], u[1], sc, end[2], min_x), ok


# checks="nan": the only run-time check is diffrax's on the save points, a fixed increasing
# grid here (antherjax.cache.Program).
@program("fit-wall", static_argnums=(2,), checks="nan")
def _wall_jit(p, u, spec):
    sens = jnp.zeros((u.shape[0], p.shape[0]))
    return case_wall(p, p, u, sens, spec)


def wall_at(p, u, spec: WallSpec):
    """The wall of the equilibrium of `spec.case` with known unknowns `u` at `p` (Newton
    re-converges from them at once): (x, y, `CaseState`, converged). One compilation per
    `WallSpec` serves every fit."""
    # A Program takes NumPy arguments as they are (no device_put per call; `cache.Program`).
    return _wall_jit(np.asarray(p, float), np.asarray(u, float), spec)
