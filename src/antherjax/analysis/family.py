r"""The located closed family of one parameter set, cached for repeated calls.

A λ0⁺ sweep at fixed parameters asks the same question of the closed family at every point:
where do the opening, the snap-through, the fold and the release lie, and what are good
starting guesses? [`antherjax.analysis.family.closed_family`][] answers it once per concrete
parameter set and keeps the answer in a small least-recently-used cache keyed on the parameter
values, the formulation and the numerics. A parameter set seen for the first time is not
located in full: [`antherjax.equilibrium`][] then locates only what its λ0⁺ needs
([`antherjax.analysis.branches.locate_near`][]); from the second call on, the family is
located once and reused.

Traced parameters (inside `jax.jit`, `jax.grad`, `jax.vmap`) are never cached: the caller
locates inline, so transformations stay correct.

Beside a cached family, [`antherjax.analysis.family.family_jacobians`][] keeps the shooting
Jacobians $\partial_u R$ at its samples, so that a concrete solve at a λ0⁺ between them starts
with the chord iteration on their interpolation
([`antherjax.analysis.guesses.stable_case_ii_jacobian`][]) instead of forward-mode Newton
steps.
"""

from __future__ import annotations

import collections

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ..cache import program
from ..model import rod
from ..model.params import FIELDS, AntherParams, is_concrete
from ..solvers import shooting
from ..solvers.numerics import GUESS_NUMERICS, Numerics
from .branches import ClosedBranches, locate
from .guesses import case_i_unknowns, hermite_trusted, stable_samples

#: Families kept, and parameter sets remembered as seen once.
CACHE_SIZE = 64
_families: collections.OrderedDict = collections.OrderedDict()
_seen: collections.OrderedDict = collections.OrderedDict()
_jacobians: collections.OrderedDict = collections.OrderedDict()


class SampleJacobians(eqx.Module):
    r"""The shooting Jacobians at the samples of a
    [`ClosedBranches`][antherjax.analysis.branches.ClosedBranches], and the branch's slopes
    there.

    **Fields:**

    - `case_ii`: $J = \partial(x(1), m(1))/\partial(m_0, F)$ at each row of `case_ii`;
    - `case_i`: $J = \partial(x, \theta - 3\pi/2, m)(s_c)/\partial(m_0, F, s_c)$ at each row
      of `case_i` (its contact point from `contact`);
    - `case_ii_slope`, `case_i_slope`: $du/d\lambda_0^+ = -J^{-1}\,\partial R/\partial
      \lambda_0^+$ there (the implicit function theorem along the branch), for the cubic
      Hermite guesses ([`antherjax.analysis.guesses.hermite_case_ii_guess`][]);
    - `case_ii_trusted`, `case_i_trusted`: whether those guesses are trusted on the interval
      from each sample to the next ([`antherjax.analysis.guesses.hermite_trusted`][]; case II
      only on the stable segment).

    Each at the sample's own λ0⁺."""

    case_ii: Float[Array, "n2 2 2"]
    case_i: Float[Array, "n1 3 3"]
    case_ii_slope: Float[Array, "n2 2"]
    case_i_slope: Float[Array, "n1 3"]
    case_ii_trusted: Bool[Array, " n2"]
    case_i_trusted: Bool[Array, " n1"]


@program("family", static_argnums=(1,))
def _locate(p, static) -> ClosedBranches:
    return locate(p, static, guesses=GUESS_NUMERICS)


def family_key(params: AntherParams, numerics: Numerics):
    """The cache key of `params` (None when a field is traced)."""
    values = [getattr(params, n) for n in FIELDS]
    if not all(is_concrete(v) for v in values):
        return None
    try:
        fields = tuple(float(v) for v in values)
    except TypeError:  # batched fields: not one parameter set
        return None
    return (params.formulation, numerics, fields)


def remember(table, key, value, size=CACHE_SIZE):
    """Put `value` in the least-recently-used `table` of at most `size` entries."""
    table[key] = value
    table.move_to_end(key)
    while len(table) > size:
        table.popitem(last=False)


def cached_family(key) -> ClosedBranches | None:
    """The family cached under `key` (a `family_key`), or None; locates nothing."""
    branches = _families.get(key)
    if branches is not None:
        _families.move_to_end(key)
    return branches


def closed_family(params: AntherParams, numerics: Numerics, *, force: bool = False):
    """The cached closed family of `params`, or None if it is not worth locating yet.

    **Arguments:**

    - `params`: a concrete [`antherjax.AntherParams`][].
    - `numerics`: the numerics its case boundaries are refined with.
    - `force`: locate and cache it now, even on a first call (the batch entry point
      [`antherjax.equilibria`][] always needs the whole family).

    **Returns:** a [`antherjax.analysis.branches.ClosedBranches`][] whose snap-through and fold
    are refined at `numerics`, or None: on the first call for a parameter set (the caller then
    locates only what its λ0⁺ needs) and for traced parameters.
    """
    key = family_key(params, numerics)
    if key is None:
        return None
    if key in _families:
        _families.move_to_end(key)
        return _families[key]
    if not force and key not in _seen:
        remember(_seen, key, True, 4 * CACHE_SIZE)
        return None
    # Concrete parameters inside someone's `jax.jit` (over λ0⁺, say): locate now, on the host,
    # rather than stage the location into their program, whose tracers must never be cached.
    with jax.ensure_compile_time_eval():
        branches = _locate(np.asarray(params.to_vector(0.0)), (params.formulation, numerics))
    if not is_concrete(branches.fold):
        return branches
    remember(_families, key, branches)
    _seen.pop(key, None)
    return branches


@program("family-jacobians", static_argnums=(2,))
def _sample_jacobians(p, branches: ClosedBranches, formulation: str) -> SampleJacobians:
    # The samples are roots to the guess numerics only, and the chord needs the Jacobian to
    # ~1e-3 at most, so the cheaper numerics serve.
    static = (formulation, GUESS_NUMERICS)

    def at(fn, u, lam):
        def residual(v, lam_plus):
            return fn(v, p.at[rod.LAMBDA_PLUS].set(lam_plus), static)[0]

        # One forward-mode pass with a tangent per unknown and one for λ0⁺.
        jac, d_lam = jax.jacfwd(residual, argnums=(0, 1))(u, lam)
        return jac, -jnp.linalg.solve(jac, d_lam)

    case_ii, slope_ii = jax.vmap(lambda r: at(shooting.case_ii, r[:2], r[2]))(branches.case_ii)
    u_i = case_i_unknowns(branches)
    case_i, slope_i = jax.vmap(lambda u, lam: at(shooting.case_i, u, lam))(
        u_i, branches.case_i[:, 2])
    xp, before, _ = stable_samples(branches)
    # Case II's intervals between two samples of the stable segment only.
    trusted_ii = (hermite_trusted(xp, branches.case_ii[:, :2], slope_ii)
                  & jnp.concatenate([before[1:], jnp.zeros((1,), bool)]))
    trusted_i = hermite_trusted(branches.case_i[:, 2], u_i, slope_i)
    return SampleJacobians(case_ii=case_ii, case_i=case_i, case_ii_slope=slope_ii,
                           case_i_slope=slope_i, case_ii_trusted=trusted_ii,
                           case_i_trusted=trusted_i)


def family_jacobians(params: AntherParams, numerics: Numerics,
                     branches: ClosedBranches) -> SampleJacobians | None:
    """The [`SampleJacobians`][antherjax.analysis.family.SampleJacobians] of the concrete
    `branches` of `params`, computed once per family and cached beside it (None for traced
    parameters). One vmapped forward-mode pass over the samples (≈ 28 of them)."""
    key = family_key(params, numerics)
    if key is None:
        return None
    hit = _jacobians.get(key)
    if hit is not None and hit[0] is branches:
        _jacobians.move_to_end(key)
        return hit[1]
    with jax.ensure_compile_time_eval():
        jacs = _sample_jacobians(np.asarray(params.to_vector(0.0)), branches, params.formulation)
    remember(_jacobians, key, (branches, jacs))
    return jacs


def clear_cache() -> None:
    """Forget every cached family (e.g. to time first calls)."""
    _families.clear()
    _seen.clear()
    _jacobians.clear()
