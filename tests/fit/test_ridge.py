"""The posterior sampler's coordinates (fit.ridge): the shear that straightens the λ0⁺–Φ
ridge is a bijection with unit Jacobian (so the density the chains see is the posterior's,
unchanged), makes the ridge a straight line, and stays finite where the ridge leaves the prior
or λ0⁺ crosses λ0⁻; the Cholesky frame maps the Laplace covariance to the identity; and the
Newton anchors along the ridge are its exact equilibria; and an end of the posterior set by a
failed solve, or by Φ's prior, is named."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.free import NAMES, FreeMap
from antherjax.fit.likelihood import from_z, to_z
from antherjax.fit.posterior import laplace_cov, posterior_setup
from antherjax.fit.priors import parse_priors
from antherjax.fit.ridge import (ANCHOR_STEP, ANCHORS, EDGE_STEP, along_ridge, anchor_step,
                                 log_curvature, make_frame, position, positions, prior_edges,
                                 ridge_anchors, ridge_log_curvature, shear, solver_edges)

L0 = 2000.0
FREE = FreeMap.of(("lambda_plus", "phi"))


@pytest.fixture(scope="module")
def setup(lily, lily_transitions):
    out, eq = aj.synthetic_outline(lily, 1.5, L0, n=40, noise_um=2.0, rotation=0.3, seed=5,
                                   transitions=lily_transitions)
    fit = aj.fit_outline(out, L0, lily, free=FREE.names, cases=(eq.case,))
    s = posterior_setup(out, L0, lily, fit, FREE, parse_priors(FREE, None))
    cov = laplace_cov(s.theta0, s.target, FREE, s.fast)
    return s, cov, make_frame(s.theta0, cov, s.target, FREE)


def with_lambda(s, lam):
    """θ₀ with λ0⁺ set to `lam` (Φ and the placement kept)."""
    z = np.array(to_z(jnp.asarray(s.theta0), s.target, FREE.size))
    z[0] = np.log(lam)
    return from_z(z, np.asarray(s.target.offset), np.asarray(s.target.width), FREE.size)


def test_the_shear_is_a_bijection_with_unit_jacobian(setup):
    s, _, frame = setup
    rng = np.random.default_rng(1)
    # around the fit, far along λ0⁺, below λ0⁻ (no ridge there) and near λ0⁺'s prior bounds
    thetas = [s.theta0 + rng.normal(size=s.theta0.shape) * [1.0, 1.0, 0.1, 0.01, 0.01]
              for _ in range(4)] + [with_lambda(s, lam) for lam in (0.8, 1.0, 1.02, 1.95)]
    fwd = lambda th: shear(th, frame, s.target, FREE)  # noqa: E731
    for th in thetas:
        th = jnp.asarray(th)
        phi = fwd(th)
        assert np.all(np.isfinite(np.asarray(phi)))
        np.testing.assert_allclose(shear(phi, frame, s.target, FREE, inverse=True), th,
                                   rtol=0, atol=1e-12)
        assert np.linalg.det(np.asarray(jax.jacfwd(fwd)(th))) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(np.asarray(phi)[[0, 2, 3, 4]], np.asarray(th)[[0, 2, 3, 4]])


def test_the_ridge_is_a_straight_line(setup):
    # along the ridge through the fit (m = log Φ + log|λ0⁺ − λ0⁻| − log(1 + β) kept) only
    # λ0⁺ moves in the sheared coordinates: the sampler's Φ coordinate is constant there
    s, _, frame = setup
    phi0 = np.asarray(frame.phi0)
    for d in (-0.3, -0.1, 0.2, 0.4):
        th = along_ridge(s.theta0, s.target, FREE, d)
        m, _ = ridge_log_curvature(jnp.asarray(th), s.target, FREE)
        assert float(m) == pytest.approx(float(frame.m0), abs=1e-12)
        phi = np.asarray(shear(jnp.asarray(th), frame, s.target, FREE))
        assert phi[1] == pytest.approx(phi0[1], abs=1e-9)
        assert abs(phi[0] - phi0[0]) > 0.1


def test_the_frame_whitens_the_laplace_covariance(setup):
    # θ = S⁻¹(φ₀ + Lη): at η = 0 the point fit; to first order, η's covariance is the identity
    s, cov, frame = setup
    np.testing.assert_allclose(position(jnp.zeros(5), frame, s.target, FREE), s.theta0,
                               rtol=0, atol=1e-12)
    jac = np.asarray(jax.jacfwd(lambda e: position(e, frame, s.target, FREE))(jnp.zeros(5)))
    np.testing.assert_allclose(jac @ jac.T, cov, rtol=1e-9, atol=1e-12 * np.abs(cov).max())
    etas = np.random.default_rng(2).normal(size=(3, 5))
    np.testing.assert_allclose(positions(jnp.asarray(etas), frame, s.target, FREE),
                               [position(jnp.asarray(e), frame, s.target, FREE) for e in etas],
                               rtol=0, atol=1e-14)


def test_no_shear_unless_lambda_plus_and_phi_are_free(setup):
    s, _, frame = setup
    th = jnp.asarray(s.theta0)
    np.testing.assert_array_equal(shear(th, frame, s.target, FreeMap.of(("lambda_plus",))), th)
    # λ0⁺ = λ0⁻ at the fit has no ridge: side 0 turns the shear off
    np.testing.assert_array_equal(shear(th, (frame.m0, 0.0), s.target, FREE), th)


def test_the_anchors_are_equilibria_along_the_ridge(setup):
    # rows: the point fit's, then exact equilibria continued along m = m₀ in steps of
    # ANCHOR_STEP until the prior ends (here 2 × Φ's upper bound at small λ0⁺, λ0⁺'s at 2) or the
    # case does; the spare rows repeat the fit's
    s, _, _ = setup
    p_a, u_a, sens = (np.asarray(a) for a in s.target.anchor)
    assert p_a.shape == (ANCHORS, 8) and sens.shape == (ANCHORS, 2, 8)
    lam = p_a[:, 7]
    n = len(np.unique(lam))
    assert n > 10
    np.testing.assert_array_equal(p_a[n:], np.broadcast_to(p_a[0], p_a[n:].shape))
    np.testing.assert_allclose(np.diff(np.sort(lam[:n])), ANCHOR_STEP, rtol=1e-9)
    assert lam.max() + ANCHOR_STEP >= 2.0
    c = p_a[:, 2] * (lam - p_a[:, 4])  # Φ(λ0⁺ − λ0⁻), β fixed
    np.testing.assert_allclose(c, c[0], rtol=1e-12)
    for k in (1, n // 2, n - 1):  # each row solves its own shooting problem
        u, _, good = anchor_step(jnp.asarray(p_a[k]), jnp.asarray(p_a[k]), jnp.asarray(u_a[k]),
                                 jnp.asarray(sens[k]), s.exact)
        assert bool(good)
        np.testing.assert_allclose(u, u_a[k], rtol=0, atol=1e-9)


def test_a_single_anchor_unless_the_ridge_is_free(lily, setup):
    s, _, _ = setup
    p_a, u_a, sens = (np.asarray(a)[0] for a in s.target.anchor)
    rows = ridge_anchors(p_a, u_a, sens, s.exact, FreeMap.of(("lambda_plus",)), (0.5, 2.0),
                         (0.0, np.inf))
    assert all(len(np.unique(np.asarray(r), axis=0)) == 1 for r in rows)


def test_the_anchor_program_is_exported(setup):
    # Exported with equinox's run-time checks as errors it could not be serialised (host
    # callbacks), and every fresh process traced and compiled it again (≈ 5 s of a posterior)
    from antherjax import cache

    if cache.export_dir() is None:
        pytest.skip("the export cache is off (ANTHERJAX_CACHE=off)")
    assert anchor_step.failures == {}
    assert anchor_step.built + anchor_step.loaded >= 1  # the fixture's posterior_setup ran it


def test_a_posterior_end_set_by_a_failed_solve_is_named(setup, lily):
    # With the point fit's anchor alone, Newton fails 0.33 down the ridge of this case II wall
    # although case II has an admissible equilibrium there: a posterior whose lowest λ0⁺ draw
    # sits 0.32 down would be cut off by the solver. The check names that end; with the
    # anchors along the ridge the likelihood goes on there, and nothing is named.
    s, _, _ = setup
    single = s.target._replace(anchor=tuple(a[:1] for a in s.target.anchor))
    zs = np.stack([np.asarray(to_z(along_ridge(s.theta0, s.target, FREE, d), s.target, 2))
                   for d in (-0.32, 0.0, 0.1)])
    notes = solver_edges(zs, single, FREE, s.fast, lily, "II")
    assert len(notes) == 1 and "\n" not in notes[0]
    assert notes[0].startswith("the posterior's lower end in lambda_plus (1.21) is where the "
                               "likelihood's Newton solve fails, not the model: case II has an "
                               "admissible equilibrium at lambda_plus = 1.19")
    assert solver_edges(zs, s.target, FREE, s.fast, lily, "II") == []
    assert solver_edges(zs, single, FREE, s.fast, lily, "III") == []  # no Newton in case III


@pytest.mark.parametrize("gap, named", [(0.5 * EDGE_STEP, True), (5 * EDGE_STEP, False)])
def test_a_posterior_end_set_by_phis_prior_is_named(setup, gap, named):
    # Draws along the ridge down to `gap` above the λ0⁺ where it reaches Φ's upper prior
    # bound: within one EDGE_STEP of it, that end is named; farther, nothing is.
    s, _, _ = setup
    off, wid = np.asarray(s.target.offset), np.asarray(s.target.width)
    z0 = np.asarray(to_z(jnp.asarray(s.theta0), s.target, FREE.size))
    p0 = np.asarray(FREE.set(np.asarray(s.target.p_base), z0))
    m0, side = log_curvature(p0)
    phi_high = float(np.exp(off[1] + wid[1]))
    lam_star = (p0[NAMES.index("lambda_minus")]
                + side * np.exp(m0) * (1 + p0[NAMES.index("beta")]) / phi_high)
    lam_fit = p0[NAMES.index("lambda_plus")]
    zs = np.stack([np.asarray(to_z(along_ridge(s.theta0, s.target, FREE, d), s.target, 2))
                   for d in (lam_star + gap - lam_fit, 0.0, 0.1)])
    notes = prior_edges(zs, s.target, FREE)
    if named:
        assert notes == [f"the posterior's lower end in lambda_plus ({lam_star + gap:.3g}) is "
                         f"where its lambda_plus-phi ridge reaches phi's prior bound "
                         f"({phi_high:.3g}): phi's prior, not the outline, ends it there; a "
                         "wider phi prior (--prior phi=LOW:HIGH) moves it"]
    else:
        assert notes == []
