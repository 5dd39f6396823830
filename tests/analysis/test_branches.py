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
