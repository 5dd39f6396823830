"""Newton's starting guesses from the closed family, and from a sweep's last solutions."""

import math

import numpy as np

import antherjax as aj


def test_stable_guess_near_a_fold_before_the_second_sample_uses_the_opening():
    """With the fold between samples 0 (the opening) and 1, the guess just below the fold lies
    on the parabola through the opening, not towards the last (unstable) sample."""
    import jax.numpy as jnp

    from antherjax.analysis.branches import ClosedBranches
    from antherjax.analysis.guesses import stable_case_ii_guess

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
    from antherjax.analysis.guesses import stable_case_ii_guess, swept_guess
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


def test_the_chords_jacobian_is_a_samples_at_its_lambda_and_nan_beside_the_fold(lily):
    """Interpolated like the guesses: at a sample's λ0⁺ its own Jacobian, between two samples
    between theirs; beside the fold (between the last stable sample and the fold, where the
    Jacobian is singular and the unstable root near) NaN, so that Newton solves there."""
    from antherjax.analysis.family import closed_family, family_jacobians
    from antherjax.analysis.guesses import case_i_jacobian, stable_case_ii_jacobian
    from antherjax.solvers.numerics import DEFAULT

    branches = closed_family(lily, DEFAULT, force=True)
    jacs = family_jacobians(lily, DEFAULT, branches)
    ii = np.asarray(jacs.case_ii)
    lam2, lam3 = float(branches.case_ii[2, 2]), float(branches.case_ii[3, 2])
    np.testing.assert_allclose(np.asarray(stable_case_ii_jacobian(branches, jacs, lam2)), ii[2],
                               rtol=1e-12)
    mid = np.asarray(stable_case_ii_jacobian(branches, jacs, 0.5 * (lam2 + lam3)))
    np.testing.assert_allclose(mid, 0.5 * (ii[2] + ii[3]), rtol=1e-12)
    assert bool(branches.has_fold)
    last = int(branches.fold_index) - 1  # the sample at fold_index may be past the fold
    beside = 0.5 * (float(branches.case_ii[last, 2]) + float(branches.fold[2]))
    assert np.all(np.isnan(np.asarray(stable_case_ii_jacobian(branches, jacs, beside))))
    lam_i = float(branches.case_i[4, 2])
    np.testing.assert_allclose(np.asarray(case_i_jacobian(branches, jacs, lam_i)),
                               np.asarray(jacs.case_i[4]), rtol=1e-12)


def test_the_hermite_guess_is_exact_at_the_samples_closer_between_them_linear_beside_the_fold(
        lily, lily_transitions):
    """The cubic Hermite guess passes through the samples, lies ≥ 10× closer to the root than
    the linear interpolation midway between samples (case II and case I), and is the linear
    (√) guess where it does not apply: beside the fold."""
    from antherjax.analysis.family import closed_family, family_jacobians
    from antherjax.analysis.guesses import (case_i_guess, hermite_case_i_guess,
                                            hermite_case_ii_guess, stable_case_ii_guess)
    from antherjax.solvers.numerics import DEFAULT

    branches = closed_family(lily, DEFAULT, force=True)
    jacs = family_jacobians(lily, DEFAULT, branches)
    np.testing.assert_allclose(np.asarray(hermite_case_ii_guess(branches, jacs,
                                                                float(branches.case_ii[2, 2]))),
                               np.asarray(branches.case_ii[2, :2]), rtol=1e-12)
    tight = aj.Numerics(newton_tol=1e-13)
    rows = ((branches.case_ii[:, 2], 2, "dehydration", hermite_case_ii_guess,
             stable_case_ii_guess, 2),
            (branches.case_i[:, 2], 4, "dehydration", hermite_case_i_guess, case_i_guess, 3))
    for lams, j, path, hermite, linear, n in rows:
        lam = 0.5 * (float(lams[j]) + float(lams[j + 1]))
        eq = aj.equilibrium(lily, lam, path=path, transitions=lily_transitions, numerics=tight)
        u = np.array([float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)])[:n]

        def err(g):
            return np.max(np.abs(np.asarray(g) - u) / (1 + np.abs(u)))

        assert err(hermite(branches, jacs, lam)) < 0.1 * err(linear(branches, lam)), lam
    last = int(branches.fold_index) - 1  # the sample at fold_index may be past the fold
    beside = 0.5 * (float(branches.case_ii[last, 2]) + float(branches.fold[2]))
    np.testing.assert_array_equal(np.asarray(hermite_case_ii_guess(branches, jacs, beside)),
                                  np.asarray(stable_case_ii_guess(branches, beside)))
