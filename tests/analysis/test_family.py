"""The closed family located for one λ0⁺ only, and the per-parameter-set cache."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis import family
from antherjax.model.params import is_concrete


@pytest.mark.parametrize("path", ["dehydration", "rehydration"])
def test_case_right_at_the_boundaries_without_transitions(lily, lily_transitions, path):
    # Cheap location must choose the case the exact boundaries choose, even 1e-7 from them.
    tr = lily_transitions
    boundary = float(tr.snap_through if path == "dehydration" else tr.fold)
    family.clear_cache()
    for lam in (boundary - 1e-7, boundary + 1e-7, float(tr.opening) + 1e-7,
                float(tr.release) - 1e-7):
        family.clear_cache()  # every call a first call: only what λ0⁺ needs is located
        cheap = aj.equilibrium(lily, lam, path=path)
        exact = aj.equilibrium(lily, lam, path=path, transitions=tr)
        assert cheap.case == exact.case, (lam, path)
        assert float(cheap.contact_force) == pytest.approx(float(exact.contact_force), abs=1e-9)


def test_second_call_caches_the_family(lily):
    family.clear_cache()
    key = family.family_key(lily, aj.equilibrium(lily, 1.6).numerics)
    assert key not in family._families  # first call: nothing cached yet
    aj.equilibrium(lily, 1.7)
    assert key in family._families
    cached = family._families[key]
    # The cached boundaries are the exact ones.
    tr = aj.transitions(lily)
    assert float(cached.case_ii[-1, 2]) == pytest.approx(float(tr.snap_through), abs=1e-9)
    assert float(cached.fold[2]) == pytest.approx(float(tr.fold), abs=1e-9)


def test_traced_parameters_are_never_cached(lily):
    family.clear_cache()

    def force(phi):
        return aj.equilibrium(aj.AntherParams.lily(phi=phi), 1.6).contact_force

    jax.jit(force)(5.0)
    jax.grad(force)(5.0)
    assert not family._families and not family._seen


def test_cache_is_bounded():
    family.clear_cache()
    for i in range(family.CACHE_SIZE + 5):
        key = ("thin", None, (float(i),))
        family.remember(family._families, key, i)
    assert len(family._families) == family.CACHE_SIZE
    assert ("thin", None, (0.0,)) not in family._families


def test_gradient_through_the_cheap_path_matches_finite_differences():
    def force(phi):
        return aj.equilibrium(aj.AntherParams.lily(phi=phi), 1.9).contact_force  # case I

    g = float(jax.jit(jax.grad(force))(5.0))
    h = 1e-5
    fd = (float(force(5.0 + h)) - float(force(5.0 - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-5)
    assert np.isfinite(g)


def test_concrete_parameters_inside_a_jit_over_lambda_cache_a_concrete_family(lily):
    # The family is located on the host even while someone's jit traces λ0⁺: caching the
    # tracers of that trace broke every later concrete call.
    family.clear_cache()
    lams = jnp.array([1.5, 1.61, 1.9])
    traced = jax.jit(lambda lam: aj.equilibria(lily, lam, throw=False).contact_force)(lams)
    (branches,) = family._families.values()
    assert is_concrete(branches.fold)
    eqs = aj.equilibria(lily, lams)
    # The concrete sweep runs the chord iteration from the family's Jacobians, the traced one
    # Newton: each stops within Newton's tolerance of the root, so both are held to a solve
    # at newton_tol=1e-14.
    tight = jax.jit(lambda lam: aj.equilibria(lily, lam, numerics=aj.Numerics(newton_tol=1e-14),
                                              throw=False).contact_force)(lams)
    tol = aj.Numerics().newton_tol * (1 + np.abs(np.asarray(tight)))
    assert np.all(np.abs(np.asarray(traced) - np.asarray(tight)) < tol)
    assert np.all(np.abs(np.asarray(eqs.contact_force) - np.asarray(tight)) < tol)


def test_the_samples_jacobians_are_the_shooting_jacobians_and_computed_once(lily):
    """The chord's Jacobians (`family_jacobians`) against central differences of the shooting
    residual at the samples (default numerics; they are taken at the guess numerics, good to
    ~1e-6, far inside the ~1e-3 the chord needs), cached per family object."""
    from antherjax.solvers import shooting

    family.clear_cache()
    numerics = aj.Numerics()
    branches = family.closed_family(lily, numerics, force=True)
    jacs = family.family_jacobians(lily, numerics, branches)
    assert family.family_jacobians(lily, numerics, branches) is jacs
    static = (lily.formulation, numerics)
    rows = [(shooting.case_ii, np.asarray(branches.case_ii[3, :2]),
             float(branches.case_ii[3, 2]), np.asarray(jacs.case_ii[3])),
            (shooting.case_i, np.array([*np.asarray(branches.case_i[5, :2]),
                                        float(branches.contact[5])]),
             float(branches.case_i[5, 2]), np.asarray(jacs.case_i[5]))]
    for fn, u, lam, jac in rows:
        p = jnp.asarray(lily.to_vector(lam))
        h = 1e-6
        fd = np.stack([(np.asarray(fn(jnp.asarray(u + h * e), p, static)[0])
                        - np.asarray(fn(jnp.asarray(u - h * e), p, static)[0])) / (2 * h)
                       for e in np.eye(u.size)], axis=1)
        assert np.max(np.abs(jac - fd)) < 1e-4 * np.max(np.abs(fd))
    # Another family object (e.g. located again after clear_cache) gets its own Jacobians.
    family.clear_cache()
    again = family.closed_family(lily, numerics, force=True)
    assert family.family_jacobians(lily, numerics, again) is not jacs


def test_the_samples_slopes_are_the_branchs_derivative_in_lambda(lily, lily_transitions):
    """`du/dλ0⁺ = -J⁻¹ ∂R/∂λ0⁺` at a case II and a case I sample against central differences
    of the equilibria 1e-4 to either side (taken at the guess numerics, so good to ~1e-6)."""
    family.clear_cache()
    numerics = aj.Numerics()
    branches = family.closed_family(lily, numerics, force=True)
    jacs = family.family_jacobians(lily, numerics, branches)
    tight = aj.Numerics(newton_tol=1e-13)
    h = 1e-4

    def unknowns(lam, path):
        eq = aj.equilibrium(lily, lam, path=path, transitions=lily_transitions, numerics=tight)
        return np.array([float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)])

    for lam, path, slope, n in ((float(branches.case_ii[3, 2]), "dehydration",
                                 np.asarray(jacs.case_ii_slope[3]), 2),
                                (float(branches.case_i[5, 2]), "dehydration",
                                 np.asarray(jacs.case_i_slope[5]), 3)):
        fd = (unknowns(lam + h, path) - unknowns(lam - h, path))[:n] / (2 * h)
        assert np.max(np.abs(slope - fd)) < 1e-4 * np.max(np.abs(fd)), (lam, slope, fd)
