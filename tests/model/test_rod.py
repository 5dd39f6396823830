import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.model import rod


def _p(lam_plus=1.6, **kw):
    return aj.AntherParams.lily(**kw).to_vector(lam_plus)


def test_thin_free_state_matches_model_md():
    p = _p(1.6)
    lam, dtheta = rod.free_state(p)
    lam_f = (1 + 0.2 * 1.6) / 1.2
    kappa_p = 5 * (1.6 - 1) / 1.2
    assert float(lam) == pytest.approx(lam_f, rel=1e-14)
    assert float(dtheta) == pytest.approx(lam_f * kappa_p, rel=1e-14)


def test_offset_closure_solves_its_constitutive_laws():
    p = _p(1.7)
    alpha, beta, phi, kappa0, lam_m, _, _, lam_p = np.asarray(p)
    eps = phi / (alpha * beta)
    tension, moment = 0.7, -1.3
    lam, w = map(float, rod.closure(p, tension, moment, "offset"))
    lam_e = lam + eps * w
    assert alpha * (lam - lam_m) + alpha * beta * (lam_e - lam_p) == pytest.approx(tension, abs=1e-10)
    assert w - kappa0 + phi * (lam_e - lam_p) == pytest.approx(moment, abs=1e-12)


def test_thin_closure_is_the_stated_algebra():
    p = _p(1.2, kappa0=0.3)
    lam, w = map(float, rod.closure(p, 2.0, 0.5, "thin"))
    lam_ref = (2.0 + 1000 * 1 + 1000 * 0.2 * 1.2) / (1000 * 1.2)
    assert lam == pytest.approx(lam_ref, rel=1e-14)
    assert w == pytest.approx(lam_ref * (0.5 + 0.3 - 5 * (lam_ref - 1.2)), rel=1e-13)


@pytest.mark.parametrize("formulation", ["thin", "offset"])
@pytest.mark.parametrize("lam_plus", [0.6, 1.0, 1.3, 1.9])
def test_free_arc_closed_form_matches_integration(formulation, lam_plus):
    p = _p(lam_plus)
    lam, dtheta = rod.free_state(p, formulation)
    s = jnp.linspace(0, 1, 11)
    x, y, th = rod.arc(p[rod.X0], 0.0, rod.clamp_angle(p), lam, dtheta, s)
    term = diffrax.ODETerm(lambda t, u, a: rod.vector_field(t, u, a, formulation))
    sol = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, 1.0, None,
        jnp.stack([p[rod.X0], 0.0, rod.clamp_angle(p), 0.0]),
        args=(p, 0.0, 0.0, 1.0), saveat=diffrax.SaveAt(ts=s),
        stepsize_controller=diffrax.PIDController(rtol=1e-13, atol=1e-13),
    )
    np.testing.assert_allclose(sol.ys[:, 0], x, atol=1e-11)
    np.testing.assert_allclose(sol.ys[:, 1], y, atol=1e-11)
    np.testing.assert_allclose(sol.ys[:, 2], th, atol=1e-11)
    np.testing.assert_allclose(sol.ys[:, 3], 0.0, atol=1e-11)


def test_straight_wall_limit_has_finite_values_and_gradients():
    # κ̃0 chosen so that the preferred curvature vanishes exactly at λ0⁺ = 1.6.
    kappa0 = -5 * 0.6 / 1.2
    p = _p(1.6, kappa0=kappa0)
    lam, dtheta = rod.free_state(p)
    assert abs(float(dtheta)) < 1e-14
    x, y, th = rod.free_arc_tip(p)
    assert float(x) == pytest.approx(1 / 3 + float(lam) * np.cos(np.pi / 3), rel=1e-12)
    g = jax.grad(lambda q: rod.free_arc_tip(q)[0])(p)
    assert np.all(np.isfinite(np.asarray(g)))


def test_arc_min_x_finds_the_leftmost_point():
    # Full circle of radius 0.1 starting upwards at x = 0.5: leftmost at x = 0.3.
    assert float(rod.arc_min_x(0.5, jnp.pi / 2, 2 * jnp.pi * 0.1, 2 * jnp.pi, 1.0)) == pytest.approx(0.3)
    # Quarter circle that does not reach θ = 3π/2: minimum at an end point.
    val = float(rod.arc_min_x(0.5, 0.0, 0.1 * jnp.pi / 2, jnp.pi / 2, 1.0))
    assert val == pytest.approx(0.5)
    # Heading left (θ = π) and turning clockwise by π (radius 0.1): the centre is at
    # (0.5, 0.1) and the leftmost point, reached at θ = π/2, is at x = 0.4.
    val = float(rod.arc_min_x(0.5, jnp.pi, 0.1 * jnp.pi, -jnp.pi, 1.0))
    assert val == pytest.approx(0.4, abs=1e-12)
