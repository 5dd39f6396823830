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

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from ..cache import Program, eager_reverse
from ..solvers import shooting
from .branches import (
    REASONS, UNTRUSTED, ClosedBranches, locate, locate_fast, release_kind, release_residual,
)
from ..errors import ConvergenceError
from ..solvers.implicit import implicit_root
from ..solvers.scan import FIXED_STEP, FixedStep, root_tangent
from ..solvers.numerics import GUESS_NUMERICS, TRANSITIONS_DEFAULT, Numerics
from ..model.params import AntherParams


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
        [`antherjax.plots.walls.plot_transitions`][]); returns the Axes. A file name in
        place of `ax` draws on a new figure and writes it there."""
        from ..plots.target import axes_and_path, write
        from ..plots.walls import plot_transitions

        ax, path = axes_and_path(ax)
        return write(plot_transitions(self, ax=ax), path)

    def __repr__(self) -> str:
        try:
            return (
                f"Transitions(opening={float(self.opening):.8g}, "
                f"snap_through={float(self.snap_through):.8g}, fold={float(self.fold):.8g}, "
                f"release={float(self.release):.8g}, hysteresis={bool(self.hysteresis)})"
            )
        except (TypeError, jax.errors.ConcretizationTypeError):
            return "Transitions(<traced>)"


def _reference(p, static):
    """The family from adaptive samples (`locate`), its tangency and fold refined by Newton on
    their own systems: the robust path, taken whenever the fixed-step samples are not trusted."""
    b = locate(p, static, guesses=GUESS_NUMERICS, refine=False)
    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
    u_tan, _, _, ok_tan = implicit_root(shooting.case_ii_at_tip_angle, static, b.case_ii[-1], q_tan)

    def refine_fold():
        u, _, _, ok = implicit_root(shooting.case_ii_fold, static, b.fold, p)
        return jnp.where(ok > 0, u, b.fold), ok > 0

    fold, ok_fold = jax.lax.cond(b.has_fold, refine_fold, lambda: (b.fold, jnp.array(True)))
    b = eqx.tree_at(lambda c: (c.case_ii, c.fold), b,
                    (b.case_ii.at[-1].set(jnp.where(ok_tan > 0, u_tan, b.case_ii[-1])), fold))
    return b, (ok_tan > 0) & ok_fold


def transitions_of_vector(p, static, *, case_i: bool = True, fast: bool = True,
                          fallback: bool = True, fixed: FixedStep = FIXED_STEP) -> Transitions:
    """The transitions of the packed parameter vector `p` (traceable; use `jax.lax.map` for
    batches: under `jax.vmap` the fallback below becomes a select and always runs).

    With `fast` (default) the family comes from fixed-step samples, the tangency and the fold
    refined once with `static` and checked ([`antherjax.analysis.branches.locate_fast`][]);
    when a check fails, the adaptive path (`locate` and Newton on the augmented tangency and
    fold systems; `fast=False` forces it) is taken instead — or, with `fallback=False`, the
    result is reported unconverged with `reason` `branches.UNTRUSTED` for the caller to redo
    with `fast=False` (so that a concrete call compiles the adaptive path only if ever needed).
    `case_i=False` skips the case I samples, which only [`antherjax.equilibrium`][] reuses (a
    sweep needs none); `fixed` sets the fixed-step samples.

    Derivatives do not depend on how a point was located: the tangency and the fold carry the
    implicit tangents of their defining systems ([`antherjax.solvers.scan.root_tangent`][]).
    """
    p_fixed = jax.lax.stop_gradient(p)
    if fast and fallback:
        b, trusted = locate_fast(p_fixed, static, case_i=case_i, fixed=fixed)
        b, ok_refined = jax.lax.cond(trusted, lambda: (b, jnp.array(True)),
                                     lambda: _reference(p_fixed, static))
    elif fast:
        b, ok_refined = locate_fast(p_fixed, static, case_i=case_i, fixed=fixed)
        b = eqx.tree_at(lambda c: (c.ok, c.reason), b,
                        (b.ok & ok_refined, jnp.where(ok_refined, b.reason, UNTRUSTED)))
    else:
        b, ok_refined = _reference(p_fixed, static)
    u_open, _, _, ok_open = implicit_root(shooting.opening, static, b.opening[None], p)
    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
    tangency = root_tangent(shooting.case_ii_at_tip_angle, static, b.case_ii[-1], q_tan)[2]
    # The fold's tangent comes from the augmented system (x(1), m(1), det J) = 0, only where
    # there is a fold (elsewhere that system is singular: no NaN in reverse mode).
    fold = jax.lax.cond(b.has_fold,
                        lambda: root_tangent(shooting.case_ii_fold, static, b.fold, p)[2],
                        lambda: tangency)
    # Refine the release of the kind `locate` found (interior tangency, or the tip: s_c = 1).
    q_rel = release_kind(p, b.release_contact >= 1.0)
    u_rel, _, _, ok_rel = implicit_root(release_residual, static, b.release[None], q_rel)
    release = jnp.where(jnp.isfinite(b.release), u_rel[0], jnp.inf)
    # Past the release the free arc is admissible again and the closed family has ended: a
    # snap-through or fold beyond it is not a physical transition.
    snap = jnp.where(tangency < release, tangency, jnp.nan)
    fold = jnp.where(fold < release, fold, jnp.nan)
    ok = (
        b.ok
        & (ok_open > 0)
        & ok_refined
        & jnp.all(jnp.isfinite(b.case_ii[-1]))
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


def boundary_pullback(p, root, tip, cotangent, static, system: str):
    r"""The cotangent of `p` for `cotangent` on one located boundary, whose defining system's
    root is `root`: the implicit function theorem's pullback
    $\bar p = -J_p^\top J_u^{-\top} e_\lambda\,\bar\lambda$ of `system`, one of
    `"opening"` (the free arc's tip at x = 0; `root` its λ0⁺), `"tangency"` (case II with
    θ(1) = 3π/2; `root` (m0, F, λ0⁺)), `"fold"` (the augmented fold system; `root` (m0, F,
    λ0⁺)) or `"release"` (`root` its λ0⁺; `tip`: whether the release is at the tip,
    s_c = 1). The opening and the release restart Newton at their root (it converges at once);
    the tangency and the fold take the root's tangent alone
    ([`antherjax.solvers.scan.root_tangent`][]), as `transitions_of_vector` does."""

    def boundary(p):
        if system == "opening":
            return implicit_root(shooting.opening, static, root[:1], p)[0][0]
        if system == "tangency":
            q = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
            return root_tangent(shooting.case_ii_at_tip_angle, static, root, q)[2]
        if system == "fold":
            return root_tangent(shooting.case_ii_fold, static, root, p)[2]
        q = release_kind(p, tip)
        return implicit_root(release_residual, static, root[:1], q)[0][0]

    return jax.vjp(boundary, p)[1](cotangent)[0]


_boundary_pullback = Program("transitions-pullback", boundary_pullback, static_argnums=(4, 5))


def _systems(tr: Transitions) -> dict:
    """Which defining system, at which root, each boundary of the concrete `tr` moves with
    (None: it does not occur, so it carries no derivative): as `transitions_of_vector`
    masks them, a snap-through or fold past the release is NaN, and without a fold the fold
    is the tangency."""
    b = tr.branches
    tangency = ("tangency", np.asarray(b.case_ii[-1]))
    return {
        "opening": ("opening", np.asarray(tr.opening)[None]),
        "snap_through": tangency if math.isfinite(float(tr.snap_through)) else None,
        "fold": (None if not math.isfinite(float(tr.fold)) else
                 ("fold", np.asarray(b.fold)) if bool(b.has_fold) else tangency),
        "release": (("release", np.asarray(tr.release)[None])
                    if math.isfinite(float(tr.release)) else None),
    }


def _transitions_adjoint(statics, leaves, outputs, cotangents):
    """The eager pullback of `_transitions` (`cache.Program`'s `adjoint`): one small program
    per boundary whose cotangent is not zero (`boundary_pullback`), instead of JAX's exported
    VJP, which locates the whole family again (the branches carry no derivative: they are
    located at `stop_gradient(p)`)."""
    static = statics[0]
    p = np.asarray(leaves[0])
    tip = bool(np.asarray(outputs.branches.release_contact) >= 1.0)
    p_bar = np.zeros_like(p)
    for name, system in _systems(outputs).items():
        ct = float(np.asarray(getattr(cotangents, name)))
        if ct == 0.0 or system is None:
            continue
        p_bar = p_bar + np.asarray(_boundary_pullback(p, system[1], tip, ct, static,
                                                      system[0]))
    return (p_bar,)


# Concrete calls run the serialised export (no tracing in a later process; `cache.Program`),
# an eager `jax.grad` the pullbacks of the boundaries it asks for (`_transitions_adjoint`).
def _transitions_of(p, static, fast=True, fallback=True) -> Transitions:
    return transitions_of_vector(p, static, fast=fast, fallback=fallback)


_transitions = Program("transitions", _transitions_of, static_argnums=(1, 2, 3), reverse=True,
                       adjoint=_transitions_adjoint)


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
    p, static = params.to_vector(0.0), (params.formulation, numerics)
    # A concrete call redoes an untrusted fixed-step location with the adaptive path on the
    # host (compiled only if ever needed); a traced one carries that fallback in its program.
    # An eager `jax.grad` counts as concrete (its primal values are): it then shares the
    # plain call's program, and its pullback is `_transitions_adjoint`'s.
    concrete = eager_reverse([p])
    tr = _transitions(p, static, True, not concrete)
    if concrete and int(tr.reason) == UNTRUSTED:
        tr = _transitions(p, static, False, False)
    if throw:
        if concrete:  # an eager gradient too: the same one-line error as a plain call
            if not bool(tr.converged):
                why = REASONS[int(tr.reason)] or "a refinement Newton solve did not converge"
                raise ConvergenceError(f"could not locate the transitions: {why}")
        else:
            tr = eqx.error_if(tr, ~tr.converged, "antherjax.transitions did not converge")
    return tr
