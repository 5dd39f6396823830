"""The closed family from fixed-step samples (`locate_fast`) against the adaptive `locate`."""

import math

import jax
import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.branches import UNTRUSTED, locate, locate_fast
from antherjax.solvers.numerics import GUESS_NUMERICS, TRANSITIONS_DEFAULT
from antherjax.solvers.scan import FixedStep

STATIC = ("thin", TRANSITIONS_DEFAULT)
_fast = jax.jit(lambda p, fixed: locate_fast(p, STATIC, fixed=fixed), static_argnums=1)
_adaptive = jax.jit(lambda p: locate(p, STATIC, guesses=GUESS_NUMERICS))


@pytest.fixture(scope="module")
def lily_vector(lily):
    return lily.to_vector(0.0)


def test_fixed_step_family_matches_the_adaptive_one(lily_vector):
    fast, trusted = _fast(lily_vector, FixedStep())
    ref = _adaptive(lily_vector)
    assert bool(trusted) and bool(fast.ok)
    # The boundaries that decide a case: refined with the same numerics, to the same roots.
    np.testing.assert_allclose(np.asarray(fast.case_ii[-1]), np.asarray(ref.case_ii[-1]),
                               atol=1e-9)
    np.testing.assert_allclose(np.asarray(fast.fold), np.asarray(ref.fold), atol=1e-8)
    assert bool(fast.has_fold) and int(fast.fold_index) == int(ref.fold_index)
    # The samples are guesses: on the same tip angles and contact points, to RK4's accuracy.
    np.testing.assert_allclose(np.asarray(fast.tip_angle), np.asarray(ref.tip_angle), atol=1e-12)
    np.testing.assert_allclose(np.asarray(fast.case_ii), np.asarray(ref.case_ii), atol=1e-3)
    np.testing.assert_allclose(np.asarray(fast.contact), np.asarray(ref.contact), atol=1e-12)
    np.testing.assert_allclose(np.asarray(fast.case_i), np.asarray(ref.case_i), atol=1e-3)


def test_without_case_i_samples_the_rows_are_the_tangency(lily_vector):
    b, trusted = jax.jit(lambda p: locate_fast(p, STATIC, case_i=False))(lily_vector)
    assert bool(trusted)
    np.testing.assert_array_equal(np.asarray(b.case_i), np.tile(np.asarray(b.case_ii[-1]), (12, 1)))
    assert np.all(np.asarray(b.contact) == 1.0)


def test_no_closed_family_is_reported_without_tracing():
    b, trusted = _fast(aj.AntherParams.lily(x0=0.9).to_vector(0.0), FixedStep())
    assert bool(trusted) and not bool(b.ok) and int(b.reason) == 1


def test_too_coarse_samples_are_not_trusted(lily_vector):
    # Two RK4 steps over the wall: the checks catch it (the caller then takes `locate`).
    _, trusted = _fast(lily_vector, FixedStep(steps=2))
    assert not bool(trusted)


def test_no_fold_without_hysteresis():
    b, trusted = _fast(aj.AntherParams.lily(theta0=5 * math.pi / 6).to_vector(0.0), FixedStep())
    assert bool(trusted) and bool(b.ok) and not bool(b.has_fold)
    np.testing.assert_array_equal(np.asarray(b.fold), np.asarray(b.case_ii[-1]))


def test_untrusted_reason_is_worded():
    from antherjax.analysis.branches import REASONS

    assert "fixed-step" in REASONS[UNTRUSTED]


def test_stable_guess_near_a_fold_before_the_second_sample_uses_the_opening():
    """With the fold between samples 0 (the opening) and 1, the guess just below the fold lies
    on the parabola through the opening, not towards the last (unstable) sample."""
    import jax.numpy as jnp

    from antherjax.analysis.branches import ClosedBranches, stable_case_ii_guess

    case_ii = jnp.array([[1.0, 2.0, 1.50], [3.0, 4.0, 1.40], [5.0, 6.0, 1.30], [7.0, 8.0, 1.20]])
    fold = jnp.array([2.0, 3.0, 1.52])
    z = jnp.zeros(())
    branches = ClosedBranches(
        opening=jnp.array(1.50), opening_tip_angle=z, release=z, release_contact=z,
        tip_angle=jnp.zeros(4), case_ii=case_ii, contact=jnp.zeros(2), case_i=jnp.zeros((2, 3)),
        fold_index=jnp.array(0), fold=fold, has_fold=jnp.array(True),
        always_open=jnp.array(False), ok=jnp.array(True), reason=jnp.array(0))
    lam = 1.51
    t = math.sqrt((1.52 - lam) / (1.52 - 1.50))
    expected = np.array([2.0, 3.0]) + t * (np.array([1.0, 2.0]) - np.array([2.0, 3.0]))
    np.testing.assert_allclose(np.asarray(stable_case_ii_guess(branches, lam)), expected,
                               rtol=1e-12)


def test_swept_guess_extrapolates_a_dense_sweep_and_keeps_the_family_guess_otherwise(lily):
    """Three solutions 0.01 apart put the quadratic within Newton's chord range (1e-4) of the
    next root, far closer than the family's interpolation; too few, too spread out or next to
    the fold, the family's guess is returned unchanged."""
    from antherjax.analysis.branches import stable_case_ii_guess, swept_guess
    from antherjax.analysis.family import closed_family
    from antherjax.solvers.newton import CHORD_SWITCH
    from antherjax.solvers.numerics import DEFAULT

    branches = closed_family(lily, DEFAULT, force=True)
    lams = np.array([1.49, 1.50, 1.51, 1.52])  # case II on both paths, between samples
    eqs = [aj.equilibrium(lily, lam) for lam in lams]
    assert {eq.case for eq in eqs} == {"II"}
    us = np.array([[float(eq.moment_base), float(eq.contact_force)] for eq in eqs])
    guess = np.asarray(swept_guess(branches, 2, lams[3], lams[:3], us[:3], 3))
    family = np.asarray(stable_case_ii_guess(branches, lams[3]))
    err = np.max(np.abs(guess - us[3]) / (1 + np.abs(us[3])))
    assert err < CHORD_SWITCH
    assert err < 0.1 * np.max(np.abs(family - us[3]) / (1 + np.abs(us[3])))

    def unchanged(lam, hist, count=3):
        got = swept_guess(branches, 2, lam, hist, us[:3], count)
        np.testing.assert_array_equal(np.asarray(got),
                                      np.asarray(stable_case_ii_guess(branches, lam)))

    unchanged(lams[3], lams[:3], count=2)  # fewer than three solutions
    unchanged(lams[3], np.array([1.05, 1.20, 1.35]))  # spread over many family samples
    assert bool(branches.has_fold)
    lam = float(branches.fold[2]) - 1e-4
    unchanged(lam, lam - np.array([0.03, 0.02, 0.01]))  # beside the fold
