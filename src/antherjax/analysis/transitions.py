r"""Transition points in λ0⁺, each the solution of an augmented system (differentiable).

- `opening` (II → III): the free arc's tip reaches $x = 0$ (closed form; $F = 0$).
- `snap_through` (I → II on dehydration): case II with $\theta(1) = 3\pi/2$, i.e. case I with
  $s_c = 1$; unknowns $(m_0, F, \lambda_0^+)$.
- `fold` (II → I on rehydration): turning point of the case II branch; unknowns
  $(m_0, F, \lambda_0^+)$ with $(x(1), m(1), \det\partial(x(1), m(1))/\partial(m_0, F)) = 0$.
- `release` (I → III at high hydration): case I with $F = 0$, where the unloaded wall just
  touches the symmetry line at an interior point (closed form).

Gradients come from the implicit function theorem on those systems
([`antherjax.solvers.implicit.implicit_root`][]).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..solvers import shooting
from .branches import REASONS, ClosedBranches, locate, release_kind, release_residual
from ..errors import ConvergenceError
from ..solvers.implicit import implicit_root
from ..solvers.numerics import GUESS_NUMERICS, TRANSITIONS_DEFAULT, Numerics
from ..model.params import AntherParams, is_concrete


class Transitions(eqx.Module):
    """Critical hydrations of one parameter set.

    **Fields:** `opening`, `snap_through`, `fold`, `release` (λ0⁺ values; `fold` equals
    `snap_through` when the case II branch has no turning point, i.e. no hysteresis; for wide
    locules the closed family can end at the release, before the tangency — then
    `snap_through` (and a fold beyond the release) is NaN: the wall re-opens instead),
    `hysteresis` (whether fold > snap-through), `converged`, and `branches` (the samples of the
    closed branches, reusable by [`antherjax.equilibrium`][] as initial guesses).
    """

    opening: Float[Array, ""]
    snap_through: Float[Array, ""]
    fold: Float[Array, ""]
    release: Float[Array, ""]
    hysteresis: Bool[Array, ""]
    converged: Bool[Array, ""]
    reason: Int[Array, ""]
    branches: ClosedBranches

    def to_dict(self) -> dict:
        """JSON-ready values; a transition that does not occur is None."""

        def value(x):
            v = float(x)
            return v if math.isfinite(v) else None

        return {
            "opening": value(self.opening),
            "snap_through": value(self.snap_through),
            "fold": value(self.fold),
            "release": value(self.release),
            "hysteresis": bool(self.hysteresis),
        }

    def plot(self, ax=None):
        """Mark the transitions on a λ0⁺ axis (vertical lines, labelled;
        [`antherjax.plots.walls.plot_transitions`][]); returns the Axes."""
        from ..plots.walls import plot_transitions

        return plot_transitions(self, ax=ax)

    def __repr__(self) -> str:
        try:
            return (
                f"Transitions(opening={float(self.opening):.8g}, "
                f"snap_through={float(self.snap_through):.8g}, fold={float(self.fold):.8g}, "
                f"release={float(self.release):.8g}, hysteresis={bool(self.hysteresis)})"
            )
        except (TypeError, jax.errors.ConcretizationTypeError):
            return "Transitions(<traced>)"


def transitions_of_vector(p, static) -> Transitions:
    """The transitions of the packed parameter vector `p` (traceable; vmappable for sweeps)."""
    # Samples at the cheap guess numerics; the tangency and the fold are refined here, once,
    # at full accuracy (and differentiably), and written back into the branches.
    b = locate(p, static, guesses=GUESS_NUMERICS, refine=False)
    u_open, _, _, ok_open = implicit_root(shooting.opening, static, b.opening[None], p)
    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
    u_tan, _, _, ok_tan = implicit_root(shooting.case_ii_at_tip_angle, static, b.case_ii[-1], q_tan)
    u_fold, _, _, ok_fold = implicit_root(shooting.case_ii_fold, static, b.fold, p)
    # Refine the release of the kind `locate` found (interior tangency, or the tip: s_c = 1).
    q_rel = release_kind(p, b.release_contact >= 1.0)
    u_rel, _, _, ok_rel = implicit_root(release_residual, static, b.release[None], q_rel)
    fold = jnp.where(b.has_fold, u_fold[2], u_tan[2])
    release = jnp.where(jnp.isfinite(b.release), u_rel[0], jnp.inf)
    # Past the release the free arc is admissible again and the closed family has ended: a
    # snap-through or fold beyond it is not a physical transition.
    snap = jnp.where(u_tan[2] < release, u_tan[2], jnp.nan)
    fold = jnp.where(fold < release, fold, jnp.nan)
    b = eqx.tree_at(
        lambda c: (c.case_ii, c.fold),
        b,
        jax.lax.stop_gradient((
            b.case_ii.at[-1].set(jnp.where(ok_tan > 0, u_tan, b.case_ii[-1])),
            jnp.where(b.has_fold & (ok_fold > 0), u_fold, b.fold),
        )),
    )
    ok = (
        b.ok
        & (ok_open > 0)
        & (ok_tan > 0)
        & ((ok_fold > 0) | ~b.has_fold)
        & ((ok_rel > 0) | ~jnp.isfinite(b.release))
    )
    return Transitions(
        opening=u_open[0],
        snap_through=snap,
        fold=fold,
        release=release,
        hysteresis=b.has_fold & jnp.isfinite(fold) & jnp.isfinite(snap),
        converged=ok,
        reason=b.reason,
        branches=b,
    )


@functools.partial(jax.jit, static_argnums=(1,))
def _transitions(p, static) -> Transitions:
    return transitions_of_vector(p, static)


def transitions(
    params: AntherParams, *, numerics: Numerics = TRANSITIONS_DEFAULT, throw: bool = True
) -> Transitions:
    """Locate the opening, snap-through, fold and release hydrations of `params`.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][].
    - `numerics`: solver settings (default Dopri8 at rtol = atol = 1e-10, the fastest at
      equal accuracy for this task in `antherjax bench`).
    - `throw`: raise [`antherjax.ConvergenceError`][] if any transition could not be located.

    **Returns:** a [`antherjax.Transitions`][], differentiable in every field of `params`.
    """
    tr = _transitions(params.to_vector(0.0), (params.formulation, numerics))
    if throw:
        if is_concrete(tr.converged):
            if not bool(tr.converged):
                why = REASONS[int(tr.reason)] or "a refinement Newton solve did not converge"
                raise ConvergenceError(f"could not locate the transitions: {why}")
        else:
            tr = eqx.error_if(tr, ~tr.converged, "antherjax.transitions did not converge")
    return tr
