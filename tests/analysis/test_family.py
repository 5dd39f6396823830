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
        family._remember(family._families, key, i)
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
    np.testing.assert_allclose(np.asarray(eqs.contact_force), np.asarray(traced), rtol=1e-12)
