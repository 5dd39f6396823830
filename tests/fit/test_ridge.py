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
from antherjax.fit.geometry import rotate
from antherjax.fit.likelihood import from_z, to_z
from antherjax.fit.posterior import laplace_cov, posterior_setup
from antherjax.fit.priors import parse_priors
from antherjax.fit.ridge import (ANCHOR_STEP, ANCHORS, EDGE_STEP, along_ridge, anchor_step,
                                 SLIDE_MAX_RADIUS, log_curvature, make_frame, outline_pivot,
                                 position, positions, prior_edges, ridge_anchors,
                                 ridge_log_curvature, shear, slide, solver_edges)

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
        # the placement is not sheared (only slid, below); λ0⁺'s entry is the rotated a
        np.testing.assert_array_equal(np.asarray(phi)[2:], np.asarray(th)[2:])
        side = float(frame.side)
        assert float(phi[0]) == pytest.approx(float(th[0] - side * th[1]) / np.sqrt(2), abs=1e-14)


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


def ridge_theta(s, m0, side, lam):
    """θ₀ with λ0⁺ = `lam` and Φ on the ridge (m₀, side) there (host; Φ may leave its prior)."""
    z = np.array(to_z(jnp.asarray(s.theta0), s.target, FREE.size))
    p = np.asarray(FREE.set(np.asarray(s.target.p_base), z))
    z[0] = np.log(lam)
    z[1] = m0 + np.log1p(p[NAMES.index("beta")]) - np.log(side * (lam - p[NAMES.index("lambda_minus")]))
    return from_z(z, np.asarray(s.target.offset), np.asarray(s.target.width), FREE.size)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_the_ridge_is_straight_to_both_of_its_ends(setup, side):
    # from one end of the ridge to the other (where λ0⁺ or Φ reaches its prior bound), the
    # chains' Φ coordinate stays 0 and their λ0⁺ coordinate a runs monotonically, to large |a|
    # at both ends (the logits' tails), with no clip: the shear has bounded slope there. On
    # the other side of λ0⁻ (λ0⁺ < λ0⁻, Φ rising with λ0⁺) too: there the ridge runs from
    # λ0⁺'s lower bound (Φ = 2) to where Φ reaches 50 (λ0⁺ = 0.98).
    s, _, frame = setup
    assert float(frame.side) == 1.0  # the fixture's fit has λ0⁺ > λ0⁻
    p = np.asarray(s.target.p_base)
    lm, beta = p[NAMES.index("lambda_minus")], p[NAMES.index("beta")]
    lam_lo, lam_hi = np.exp(float(s.target.offset[0])), np.exp(float(s.target.offset[0] + s.target.width[0]))
    phi_lo, phi_hi = np.exp(float(s.target.offset[1])), np.exp(float(s.target.offset[1] + s.target.width[1]))
    if side > 0:
        m0 = float(frame.m0)
        ends = (lm + np.exp(m0) * (1 + beta) / phi_hi, lam_hi)
    else:
        assert lm == 1.0 and (lam_lo, phi_lo, phi_hi) == pytest.approx((0.5, 0.5, 50.0))
        m0 = np.log(0.02 * 50.0) - np.log1p(beta)  # Φ(λ0⁻ − λ0⁺) = 1 on this ridge
        ends = (lam_lo, lm - 1.0 / phi_hi)
    lams = np.concatenate([ends[0] + np.array([1e-9, 1e-6, 1e-3]),
                           np.linspace(ends[0], ends[1], 5)[1:-1],
                           ends[1] - np.array([1e-3, 1e-6, 1e-9])])
    a = []
    for lam in lams:
        th = ridge_theta(s, m0, side, lam)
        phi = np.asarray(shear(jnp.asarray(th), (m0, side), s.target, FREE))
        assert phi[1] == pytest.approx(0.0, abs=1e-8), lam
        a.append(phi[0])
        np.testing.assert_allclose(shear(jnp.asarray(phi), (m0, side), s.target, FREE,
                                         inverse=True), th, rtol=1e-10, atol=1e-10)
    assert np.all(np.diff(a) > 0)
    assert a[0] < -10 and a[-1] > 10


def test_the_positions_derivative_matches_finite_differences(setup):
    # G's derivative is the implicit one (bisection and Newton held fixed); checked where the
    # ridge is solved and where it is continued along its tangent (|a| past RIDGE_W's reach)
    s, _, frame = setup
    fn = lambda e: position(e, frame, s.target, FREE)  # noqa: E731
    a_of = lambda e: float(shear(fn(jnp.asarray(e)), frame, s.target, FREE)[0])  # noqa: E731
    etas = [np.zeros(5), np.random.default_rng(4).normal(size=5)]
    for target_a in (-60.0, 60.0):  # an η whose a is far out on either side
        e = np.zeros(5)
        e[0] = (target_a - float(frame.phi0[0])) / float(frame.chol[0, 0])
        etas.append(e)
    assert a_of(etas[2]) < -40 and a_of(etas[3]) > 40
    h = 1e-6
    for e in etas:
        jac = np.asarray(jax.jacfwd(fn)(jnp.asarray(e)))
        fd = np.stack([(np.asarray(fn(jnp.asarray(e + h * u))) - np.asarray(fn(jnp.asarray(e - h * u))))
                       / (2 * h) for u in np.eye(5)], axis=1)
        assert np.all(np.isfinite(jac))
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.abs(jac).max())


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


def circle_target(s, arc, radius, centre, r0, t0):
    """`s.target` with its points on an arc of the circle (centre, radius) in the model frame,
    given in the data frame of the placement (r0, t0); and θ with that placement."""
    ang = np.linspace(0.0, arc, 30)
    q = np.asarray(centre) + radius * np.column_stack([np.cos(ang), np.sin(ang)])
    x = np.asarray(rotate(q - np.asarray(t0), -r0))
    data = s.target.data._replace(points=jnp.asarray(x), weights=jnp.ones(len(x)))
    theta = np.array(s.theta0, dtype=float)
    theta[FREE.size:] = [r0, *t0]
    return s.target._replace(data=data), theta


def test_the_slide_pivots_on_the_outlines_centre_of_curvature(setup):
    s, _, _ = setup
    centre, t0, r0 = np.array([-0.1, 0.34]), np.array([0.4, 0.4]), 0.3
    target, theta = circle_target(s, 1.2, 0.5, centre, r0, t0)
    pivot = outline_pivot(theta, target, FREE.size)
    np.testing.assert_allclose(pivot, [r0, *(t0 - centre)], rtol=0, atol=1e-12)
    # sliding the outline along its circle (a rotation about the centre) leaves the chains'
    # translation where it was: only their rotation moves
    for dr in (-0.2, 0.05, 0.3):
        th = theta.copy()
        th[FREE.size] = r0 + dr
        th[FREE.size + 1:] = centre + np.asarray(rotate(t0 - centre, dr))
        phi = np.asarray(slide(jnp.asarray(th), jnp.asarray(pivot), FREE.size))
        np.testing.assert_allclose(phi[FREE.size + 1:], t0, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(phi[:FREE.size + 1], th[:FREE.size + 1])
    # a nearly straight outline (radius above SLIDE_MAX_RADIUS) is not slid
    target, theta = circle_target(s, 0.05, 2 * SLIDE_MAX_RADIUS, centre, r0, t0)
    np.testing.assert_array_equal(outline_pivot(theta, target, FREE.size)[1:], [0.0, 0.0])


def test_the_slide_is_a_bijection_with_unit_jacobian(setup):
    s, _, frame = setup
    assert np.linalg.norm(np.asarray(frame.pivot)[1:]) > 0  # the fixture's outline is slid
    fwd = lambda th: slide(th, frame.pivot, FREE.size)  # noqa: E731
    rng = np.random.default_rng(3)
    for _ in range(4):
        th = jnp.asarray(s.theta0 + rng.normal(size=s.theta0.shape) * [1.0, 1.0, 0.3, 0.05, 0.05])
        phi = fwd(th)
        np.testing.assert_allclose(slide(phi, frame.pivot, FREE.size, inverse=True), th,
                                   rtol=0, atol=1e-14)
        assert np.linalg.det(np.asarray(jax.jacfwd(fwd)(th))) == pytest.approx(1.0, abs=1e-12)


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
