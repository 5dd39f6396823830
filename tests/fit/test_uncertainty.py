"""Error bars: the observed information."""

import numpy as np

import antherjax as aj
from antherjax.fit.library import best_starts, build_library
from antherjax.fit.lm import LMSettings
from antherjax.fit.misfit import padded_size, prepare
from antherjax.fit.single import case_specs, fit_case, make_setup
from antherjax.fit.uncertainty import observed_information
from antherjax.solvers.numerics import DEFAULT

L0 = 2000.0


def test_observed_information_is_gauss_newton_at_zero_residual(lily, lily_transitions):
    # With no noise the residuals vanish at the fit, so ½∇²S = JᵀJ + Σ r ∇²r reduces to JᵀJ:
    # a check of the finite-difference Hessian against an exact identity. The outline stops
    # short of the wall's ends: a point at an end is at a Euclidean distance r from the end
    # vertex, whose Hessian (I − nnᵀ)/r makes r∇²r finite however small r is.
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, rotation=0.9, coverage=(0.02, 0.98),
                                  transitions=lily_transitions)
    setup = make_setup(L0, lily, ("lambda_plus",), ("II",), None, DEFAULT)
    prob = prepare(out, L0, False, "arclength", padded_size(50))
    specs = case_specs(setup, DEFAULT._replace(max_newton=12), 161)
    lib = build_library(lily, setup.tr, None, specs[2].wall)
    start = best_starts(prob, {2: lib}, lily, setup.tr, specs[3].wall, from_curvature=False)[2]
    fit = fit_case(start, prob, setup, specs[2], LMSettings(60, 1e-5))
    z, r, jac = fit.run.z, fit.run.r, fit.run.jac
    assert np.sqrt(np.mean(r**2)) < 0.05  # µm: at the noiseless optimum
    info = observed_information(z, fit.args, specs[2])
    gn = jac.T @ jac
    assert np.abs(info - gn).max() < 1e-5 * np.abs(gn).max()


def test_notes_name_the_determined_combination_and_what_a_correlation_means():
    from antherjax.fit.uncertainty import correlation_note, determined_combination

    assert determined_combination(("lambda_plus", "phi")) == "Φ(λ0⁺ − λ0⁻)/(1 + β)"
    assert "L0" in determined_combination(("lambda_plus", "L0"))
    assert determined_combination(("phi", "lambda_plus[2]")) == "Φ(λ0⁺ − λ0⁻)/(1 + β)"
    note = correlation_note("lambda_plus", "phi", -0.996)
    assert "r = -0.996" in note and "Φ(λ0⁺ − λ0⁻)/(1 + β)" in note
    assert "opposite way" in note and "fix one" in note


def test_correlation_note_names_the_combination_and_warns_on_a_ridge():
    from antherjax.fit.uncertainty import correlation_note

    ridge = correlation_note("lambda_plus", "phi", -0.997)
    assert "Φ(λ0⁺ − λ0⁻)/(1 + β)" in ridge and "opposite way" in ridge
    assert "unreliable" in ridge and "sample the posterior" in ridge
    loose = correlation_note("lambda_plus", "phi", -0.96)
    assert "unreliable" not in loose and "sample the posterior" in loose
