"""Error bars: the observed information."""

import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.library import best_starts, build_library
from antherjax.fit.lm import LMSettings
from antherjax.fit.misfit import padded_size, prepare
from antherjax.fit.casefit import case_specs, fit_case, make_setup
from antherjax.fit.uncertainty import observed_information
from antherjax.solvers.numerics import DEFAULT

L0 = 2000.0


def _case_ii_fit(out, params, weights):
    """The forced case II fit of `out` as `fit_outline` runs it (library start, LM), and its
    misfit spec."""
    setup = make_setup(L0, params, ("lambda_plus",), ("II",), None)
    prob = prepare(out, L0, False, weights, padded_size(len(out.xy)))
    specs = case_specs(setup, DEFAULT._replace(max_newton=12), 161)
    lib = build_library(params, setup.tr, None, specs[2].wall)
    start = best_starts(prob, {2: lib}, params, setup.tr, specs[3].wall, from_curvature=False)[2]
    return fit_case(start, prob, setup, specs[2], LMSettings(60, 1e-5)), specs[2]


def test_observed_information_is_gauss_newton_at_zero_residual(lily, lily_transitions):
    # With no noise the residuals vanish at the fit, so ½∇²S = JᵀJ + Σ r ∇²r reduces to JᵀJ:
    # a check of the finite-difference Hessian against an exact identity. The outline stops
    # short of the wall's ends: a point at an end is at a Euclidean distance r from the end
    # vertex, whose Hessian (I − nnᵀ)/r makes r∇²r finite however small r is.
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, rotation=0.9, coverage=(0.02, 0.98),
                                  transitions=lily_transitions)
    fit, spec = _case_ii_fit(out, lily, "arclength")
    z, r, jac = fit.run.z, fit.run.r, fit.run.jac
    assert np.sqrt(np.mean(r**2)) < 0.05  # µm: at the noiseless optimum
    info = observed_information(z, fit.args, spec)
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


def test_score_covariance_is_sigma2_times_the_information_for_least_squares():
    # Least squares (ψ = d, ψ' = 1) with uniform weights: κ̂ = Σd²/(n − p) = σ̂², so the meat is
    # σ̂² H and the sandwich H⁻¹BH⁻¹ reduces to σ̂² H⁻¹. A sum with a negative eigenvalue (the
    # second-order terms have either sign) keeps only its non-negative part.
    from antherjax.fit.uncertainty import score_covariance

    rng = np.random.default_rng(0)
    n, p = 40, 3
    g = rng.standard_normal((n, p))
    hess = np.einsum("ni,nj->nij", g, g)
    d = rng.standard_normal(n)
    sigma2 = np.sum(d**2) / (n - p)
    meat = score_covariance(hess, np.ones(n), d, np.ones(n), p)
    np.testing.assert_allclose(meat, sigma2 * hess.sum(0), rtol=1e-12)
    lam, vec = np.linalg.eigh(hess.sum(0))
    bent = hess.copy()
    bent[0] -= (lam[0] + 1.0) * np.outer(vec[:, 0], vec[:, 0])  # the sum's eigenvalue → −1
    expected = sigma2 * (vec[:, 1:] * lam[1:]) @ vec[:, 1:].T
    np.testing.assert_allclose(score_covariance(bent, np.ones(n), d, np.ones(n), p), expected,
                               rtol=1e-10, atol=1e-12)
    # Weights enter squared: the meat is κ̂ Σ wᵢ Hᵢ with Hᵢ already carrying one wᵢ.
    w = rng.uniform(0.5, 2.0, n)
    np.testing.assert_allclose(score_covariance(hess, w, d, np.ones(n), p),
                               sigma2 * np.einsum("n,nij->ij", w, hess), rtol=1e-12)
    assert score_covariance(hess, np.ones(n), d, -np.ones(n), p) is None


def test_least_squares_error_bars_with_uniform_weights_are_sigma2_over_the_information(
        lily, lily_transitions):
    # The wiring of fit_outline's sandwich: least squares, uniform weights, so H⁻¹BH⁻¹ must be
    # σ̂² H⁻¹ with H the observed information of the same fit (positive definite at a good fit,
    # so the clipping does not act) — recomputed here from the fitted placement, the residuals
    # and the compiled Jacobian.
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, noise_um=3.0, rotation=0.4, uneven=1.0,
                                  seed=3, transitions=lily_transitions)
    res = aj.fit_outline(out, L0, lily, loss="linear", weights="uniform", cases=("II",),
                         check_stability=False)
    fit, spec = _case_ii_fit(out, lily, "uniform")
    assert fit.run.z[0] == pytest.approx(np.log(res.values["lambda_plus"]), abs=1e-6)
    info = observed_information(fit.run.z, fit.args, spec)
    sigma2 = np.sum(fit.run.d[:50] ** 2) / (50 - 4)
    var_log = sigma2 * np.linalg.inv(info)[0, 0]
    se = res.values["lambda_plus"] * np.sqrt(var_log)
    assert res.stderr["lambda_plus"] == pytest.approx(se, rel=1e-3)
