r"""Equilibria of the anther wall at one hydration λ0⁺ (MODEL.md §3).

Which configuration a wall is in depends on its history when several coexist (the hysteresis
window between the snap-through and the fold). The closed family is located first
([`antherjax.branches.locate`][]), which fixes the case boundaries:

| path | case III | case II (stable) | case I | case III (coiled) |
|---|---|---|---|---|
| dehydration | λ0⁺ ≤ opening | opening < λ0⁺ ≤ snap-through | snap-through < λ0⁺ ≤ release | λ0⁺ > release |
| rehydration | λ0⁺ ≤ opening | opening < λ0⁺ ≤ fold | fold < λ0⁺ ≤ release | λ0⁺ > release |

Then one Newton shooting solve (cases I, II) or a closed form (case III) gives the
equilibrium, differentiable in every parameter and λ0⁺ by implicit differentiation.
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..model import rod

from ..solvers import shooting
from .branches import REASONS, ClosedBranches, case_i_guess, locate, stable_case_ii_guess
from ..errors import ConvergenceError, ParameterError
from ..solvers.implicit import implicit_root
from ..solvers.numerics import DEFAULT, Numerics, integrate
from ..model.params import AntherParams, _is_concrete

Path = Literal["dehydration", "rehydration"]
CASES = {1: "I", 2: "II", 3: "III"}

#: Result codes of an [`antherjax.Equilibrium`][].
RESULTS = {
    0: "successful",
    1: "Newton shooting did not converge",
    2: "locating the closed branches failed",
    3: "the converged state is not admissible (negative contact force or the wall crosses "
    "the symmetry line)",
    4: "the contact force is compressive enough to drive the endothecial stretch λ to ≤ 0",
}


class Shape(eqx.Module):
    """The wall sampled along reference arc length s ∈ [0, 1]."""

    s: Float[Array, " n"]
    x: Float[Array, " n"]
    y: Float[Array, " n"]
    theta: Float[Array, " n"]
    moment: Float[Array, " n"]
    stretch: Float[Array, " n"]
    tension: Float[Array, " n"]


class Equilibrium(eqx.Module):
    r"""One equilibrium of the locule wall.

    **Fields:**

    - `params`, `lambda_plus`: what was solved.
    - `case_code`: 1, 2 or 3 (see `case`).
    - `moment_base`: $m(0)$; `contact_force`: $F$ (0 in case III);
      `contact_s`: $s_c$ (1 in case II; NaN in case III).
    - `y_symmetry`: $y(s_c)$ in case I, $y(1)$ in cases II and III.
    - `tip`: $(x, y, \theta, m)$ at the contact point (case I) or the tip (cases II, III).
    - `stable`: whether the equilibrium is stable; `result`: a code of `RESULTS` (0 = ok).
    """

    params: AntherParams
    lambda_plus: Float[Array, ""]
    case_code: Int[Array, ""]
    moment_base: Float[Array, ""]
    contact_force: Float[Array, ""]
    contact_s: Float[Array, ""]
    y_symmetry: Float[Array, ""]
    tip: Float[Array, " 4"]
    stable: Bool[Array, ""]
    result: Int[Array, ""]
    numerics: Numerics = eqx.field(static=True, default=DEFAULT)

    @property
    def case(self) -> str:
        """"I", "II" or "III"."""
        return CASES[int(self.case_code)]

    @property
    def converged(self) -> bool:
        return int(self.result) == 0

    @property
    def message(self) -> str:
        return RESULTS[int(self.result)]

    def shape(self, n: int = 201) -> Shape:
        """The wall at `n` equally spaced values of s (integrated only now, with dense saves)."""
        return _shape(self, n)

    def plot(self, ax=None, *, mirror: bool = True, **kwargs):
        """Draw the wall (and its mirror image, the other locule); returns the Axes."""
        from ..plots.walls import plot_equilibrium

        return plot_equilibrium(self, ax=ax, mirror=mirror, **kwargs)

    def to_dict(self, n: int = 101) -> dict:
        shape = self.shape(n)
        case = self.case
        return {
            "case": case,
            "lambda_plus": float(self.lambda_plus),
            "moment_base": float(self.moment_base),
            "contact_force": float(self.contact_force),
            "contact_s": None if case == "III" else float(self.contact_s),
            "y_symmetry": float(self.y_symmetry),
            "stable": bool(self.stable),
            "shape": {k: [float(v) for v in getattr(shape, k)] for k in ("s", "x", "y", "theta")},
        }

    def __repr__(self) -> str:
        try:
            return (
                f"Equilibrium(case={self.case}, lambda_plus={float(self.lambda_plus):.6g}, "
                f"contact_force={float(self.contact_force):.6g}, "
                f"moment_base={float(self.moment_base):.6g}, "
                f"contact_s={float(self.contact_s):.6g}, "
                f"y_symmetry={float(self.y_symmetry):.6g}, stable={bool(self.stable)}, "
                f"result={self.message!r})"
            )
        except (TypeError, jax.errors.ConcretizationTypeError):
            return "Equilibrium(<traced>)"


def _case_iii(p, static):
    tip = rod.free_arc_tip(p, static[0])
    zero = jnp.zeros(())
    return zero, zero, jnp.array(jnp.nan), jnp.stack([*tip, zero]), jnp.ones(())


def _case_ii(p, branches, static):
    guess = stable_case_ii_guess(branches, p[rod.LAMBDA_PLUS])
    u, end, _, conv = implicit_root(shooting.case_ii, static, guess, p)
    return u[0], u[1], jnp.ones(()), end, conv


def _case_i(p, branches, static):
    guess = case_i_guess(branches, p[rod.LAMBDA_PLUS])
    u, end, _, conv = implicit_root(shooting.case_i, static, guess, p)
    return u[0], u[1], u[2], end, conv


def select_case(branches: ClosedBranches, lam_plus, path: str):
    """Case code (1, 2, 3) reached along `path` at λ0⁺ (see the module docstring's table)."""
    snap_through = branches.case_ii[-1, 2]
    upper_ii = snap_through if path == "dehydration" else branches.fold[2]
    # Open when the free arc is admissible: below the opening, or above the release (which for
    # wide locules can come before the snap-through: the closed family then ends there).
    open_ = (lam_plus <= branches.opening) | (lam_plus > branches.release)
    return jnp.where(open_, 3, jnp.where(lam_plus <= upper_ii, 2, 1))


def equilibrium_of_vector(p, branches, formulation: str, path: str, numerics: Numerics):
    """The equilibrium of the packed parameter vector `p` (traceable; vmappable for sweeps).

    **Returns:** the fields of an [`antherjax.Equilibrium`][] as a dict, and the reason code
    of the branch location (`branches=None` locates the closed family here).
    """
    static = (formulation, numerics)
    lam_plus = p[rod.LAMBDA_PLUS]
    if branches is None:
        branches = locate(p, static)
    case = select_case(branches, lam_plus, path)
    m0, force, sc, tip, conv = jax.lax.switch(
        case - 1,
        [
            lambda: _case_i(p, branches, static),
            lambda: _case_ii(p, branches, static),
            lambda: _case_iii(p, static),
        ],
    )
    admissible = shooting.inadmissibility(case, force, sc, tip[2]) == 0
    # λ = (N·t + αλ0⁻ + αβλ0⁺)/(α(1+β)) ≥ (−F + αλ0⁻ + αβλ0⁺)/(α(1+β)) since |N·t| ≤ F.
    stretch_ok = force < p[rod.ALPHA] * (p[rod.LAMBDA_MINUS] + p[rod.BETA] * lam_plus)
    result = jnp.select(
        [~branches.ok & ~(branches.always_open & (case == 3)), conv == 0, ~admissible, ~stretch_ok],
        [2, 1, 3, 4],
        0,
    )
    fields = dict(
        lambda_plus=lam_plus,
        case_code=case,
        moment_base=m0,
        contact_force=force,
        contact_s=sc,
        y_symmetry=tip[1],
        tip=tip,
        stable=jnp.ones((), dtype=bool),
        result=result,
    )
    return fields, branches.reason


_solve = functools.partial(jax.jit, static_argnums=(2, 3, 4))(equilibrium_of_vector)


def _check_lambda_plus(lambda_plus):
    if _is_concrete(lambda_plus):
        try:
            v = float(lambda_plus)
        except (TypeError, ValueError):
            raise ParameterError(f"lambda_plus must be a number, got {lambda_plus!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise ParameterError(f"lambda_plus must be finite and > 0, got {v}")


def _branches_of(transitions):
    if transitions is None or isinstance(transitions, ClosedBranches):
        return transitions
    return transitions.branches


def equilibrium(
    params: AntherParams,
    lambda_plus: ArrayLike,
    *,
    path: Path = "dehydration",
    transitions=None,
    numerics: Numerics = DEFAULT,
    throw: bool = True,
) -> Equilibrium:
    r"""The equilibrium reached at hydration λ0⁺ along a dehydration or rehydration path.

    Cases I and II solve the shooting problem of MODEL.md §3 (rod equations
    $x' = \lambda\cos\theta$, $y' = \lambda\sin\theta$, $\theta' = \lambda\kappa$,
    $m' = \lambda F\sin\theta$ integrated by diffrax, Newton by optimistix); case III is the
    free arc in closed form. Every output is differentiable (`jax.grad`, `jax.jacfwd`) in the
    fields of `params` and in λ0⁺.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][].
    - `lambda_plus`: epidermal resting stretch λ0⁺ > 0 (falls as the epidermis dehydrates).
    - `path`: `"dehydration"` (from full hydration: I → snap → II → III) or `"rehydration"`
      (from open: III → II up to the fold → I). They differ only in the hysteresis window.
    - `transitions`: optionally the [`antherjax.Transitions`][] (or branches) of the *same*
      `params`, to skip locating the closed branches — much faster for many λ0⁺.
    - `numerics`: solver settings ([`antherjax.numerics.Numerics`][]).
    - `throw`: raise [`antherjax.ConvergenceError`][] on failure (default). With
      `throw=False` the failure is reported in `result` instead.

    **Returns:** an [`antherjax.Equilibrium`][].
    """
    if path not in ("dehydration", "rehydration"):
        raise ParameterError(f"path must be 'dehydration' or 'rehydration', got {path!r}")
    _check_lambda_plus(lambda_plus)
    p = params.to_vector(lambda_plus)
    fields, reason = _solve(p, _branches_of(transitions), params.formulation, path, numerics)
    eq = Equilibrium(params=params, numerics=numerics, **fields)
    if throw:
        if _is_concrete(eq.result):
            code = int(eq.result)
            if code != 0:
                detail = RESULTS[code]
                if code == 2:
                    detail += ": " + REASONS[int(reason)]
                raise ConvergenceError(
                    f"no equilibrium at lambda_plus={float(eq.lambda_plus):g} ({path}): {detail}"
                )
        else:
            eq = eqx.error_if(eq, eq.result != 0, "antherjax.equilibrium did not converge")
    return eq


# ---------------------------------------------------------------------------- shapes
def _head(eq: Equilibrium, taus):
    """Loaded part of the wall (case I: s ∈ [0, s_c]; case II: the whole wall) at τ = s/s_c."""
    p = eq.params.to_vector(eq.lambda_plus)
    state0 = shooting.initial_state(p, eq.moment_base)
    scale = jnp.where(eq.case_code == 1, eq.contact_s, 1.0)
    ys, _, _ = integrate(
        state0, p, eq.contact_force, jnp.zeros(()), scale,
        formulation=eq.params.formulation, numerics=eq.numerics, ts=taus,
        # Both forward and reverse differentiation of the shape are supported.
        adjoint=diffrax.DirectAdjoint(),
    )
    return ys


@eqx.filter_jit
def _shape_jit(eq: Equilibrium, s):
    formulation = eq.params.formulation
    p = eq.params.to_vector(eq.lambda_plus)
    lam_f, dtheta_f = rod.free_state(p, formulation)
    case = eq.case_code
    sc = jnp.where(case == 1, eq.contact_s, 1.0)
    taus = jnp.clip(s / sc, 0.0, 1.0)
    head = jax.lax.cond(
        case == 3, lambda: jnp.zeros((s.shape[0], 4)), lambda: _head(eq, taus)
    )
    # Unloaded parts (case III: all; case I: beyond s_c) are arcs in closed form.
    start = jnp.where(
        case == 3,
        jnp.stack([p[rod.X0], 0.0, rod.clamp_angle(p)]),
        eq.tip[:3],
    )
    s_from = jnp.where(case == 3, s, jnp.maximum(s - sc, 0.0))
    ax, ay, at = rod.arc(start[0], start[1], start[2], lam_f, dtheta_f, s_from)
    free = (case == 3) | (s > sc)
    x = jnp.where(free, ax, head[:, 0])
    y = jnp.where(free, ay, head[:, 1])
    theta = jnp.where(free, at, head[:, 2])
    moment = jnp.where(free, 0.0, head[:, 3])
    tension = jnp.where(free, 0.0, eq.contact_force * jnp.cos(theta))
    stretch, _ = rod.closure(p, tension, moment, formulation)
    return Shape(s=s, x=x, y=y, theta=theta, moment=moment, stretch=stretch, tension=tension)


def _shape(eq: Equilibrium, n: int) -> Shape:
    if n < 2:
        raise ParameterError(f"shape needs n >= 2 points, got {n}")
    return _shape_jit(eq, jnp.linspace(0.0, 1.0, n))
