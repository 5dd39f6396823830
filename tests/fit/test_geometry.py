"""Plane geometry of the fit: the one rotation, rigid maps, signed distance, Kabsch."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from antherjax.fit.geometry import (
    arc_distance, circle_curvature, curve_distance, from_model_frame, kabsch, rotate,
    signed_distance, to_model_frame,
)


def test_rotation_host_and_traced():
    xy = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, -1.0]])
    np.testing.assert_allclose(rotate(xy, math.pi / 2), [[0.0, 1.0], [-2.0, 0.0], [1.0, 3.0]],
                               atol=1e-15)
    assert isinstance(rotate(xy, 0.3), np.ndarray)
    traced = jax.jit(rotate)(jnp.asarray(xy), 0.3)
    np.testing.assert_allclose(np.asarray(traced), rotate(xy, 0.3), rtol=1e-14)
    # A rotation keeps lengths and composes by adding angles; one point (2,) works too.
    np.testing.assert_allclose(np.linalg.norm(rotate(xy, 1.1), axis=1), np.linalg.norm(xy, axis=1))
    np.testing.assert_allclose(rotate(rotate(xy, 0.4), 0.7), rotate(xy, 1.1), atol=1e-15)
    np.testing.assert_allclose(rotate(xy[2], 0.3), rotate(xy, 0.3)[2])


def test_model_frame_round_trip():
    rng = np.random.default_rng(0)
    data = rng.normal(size=(10, 2))
    q = to_model_frame(data, -2.1, np.array([0.3, 0.5]))
    np.testing.assert_allclose(from_model_frame(q, -2.1, np.array([0.3, 0.5])), data, atol=1e-14)


def test_kabsch_recovers_a_rigid_motion():
    rng = np.random.default_rng(1)
    src = jnp.asarray(rng.normal(size=(12, 2)))
    w = jnp.full(12, 1 / 12)
    dst = to_model_frame(src, 0.8, jnp.array([1.0, -0.5]))
    rot, t = kabsch(w, src, dst)
    assert float(rot) == pytest.approx(0.8, abs=1e-12)
    np.testing.assert_allclose(np.asarray(t), [1.0, -0.5], atol=1e-12)


def test_signed_distance_is_positive_on_the_left():
    cx, cy = jnp.array([0.0, 1.0, 2.0]), jnp.zeros(3)
    q = jnp.array([[0.5, 0.3], [1.5, -0.2], [2.5, 0.0], [-1.0, 0.0]])
    d = np.asarray(signed_distance(q, cx, cy))
    np.testing.assert_allclose(d[:2], [0.3, -0.2], atol=1e-12)
    np.testing.assert_allclose(np.abs(d[2:]), [0.5, 1.0], atol=1e-12)


def test_circle_curvature_sign_follows_the_turning_direction():
    t = np.linspace(0.0, 2.0, 30)
    arc = np.stack([4.0 * np.cos(t), 4.0 * np.sin(t)], -1)
    assert circle_curvature(arc) == pytest.approx(0.25, abs=1e-12)
    assert circle_curvature(arc[::-1]) == pytest.approx(-0.25, abs=1e-12)


def _circle(n, radius=2.0, span=3.0):
    th = np.linspace(0.0, span, n)
    return jnp.asarray(radius * np.cos(th)), jnp.asarray(radius * np.sin(th))


def test_curve_distance_is_the_exact_distance_to_the_smooth_wall():
    # A coarse polyline (41 vertices) of a circle: the spline projection is exact to ~1e-6 of
    # the radius, the polyline distance only to ~1e-3 (its chords cut the corners).
    cx, cy = _circle(41)
    rng = np.random.default_rng(0)
    a = rng.uniform(0.1, 2.9, 200)
    rad = 2.0 + rng.normal(0.0, 0.05, 200)
    q = jnp.asarray(np.stack([rad * np.cos(a), rad * np.sin(a)], -1))
    d, s = (np.asarray(v) for v in curve_distance(q, cx, cy))
    np.testing.assert_allclose(d, 2.0 - rad, atol=2e-6)  # inside the anticlockwise arc: left, +
    np.testing.assert_allclose(s, a / 3.0, atol=1e-6)
    assert np.abs(np.asarray(signed_distance(q, cx, cy)) - (2.0 - rad)).max() > 1e-4


def test_curve_distance_is_smooth_in_the_wall():
    # The curvature of Σd² in a wall parameter must not jump as feet cross vertices: the
    # second difference of the polyline misfit does, the spline one does not.
    cx, cy = _circle(21)
    q = jnp.asarray(np.stack([2.1 * np.cos(np.linspace(0.2, 2.8, 30)),
                              2.1 * np.sin(np.linspace(0.2, 2.8, 30))], -1))

    def misfit(dist, shift):
        d = dist(q + jnp.array([shift, 0.3 * shift]), cx, cy)
        return float(jnp.sum((d[0] if isinstance(d, tuple) else d) ** 2))

    shifts = np.linspace(0.0, 0.2, 81)
    for dist, smooth in ((curve_distance, True), (signed_distance, False)):
        f = np.array([misfit(dist, s) for s in shifts])
        curv = np.diff(f, 2) / (shifts[1] - shifts[0]) ** 2
        jumps = np.abs(np.diff(curv)).max() / np.abs(curv).mean()
        assert (jumps < 0.01) if smooth else (jumps > 0.03)  # measured: 1.6e-4 and 0.074


def test_curve_distance_gradient_is_the_normal_component():
    cx, cy = _circle(41)
    q = jnp.asarray([[1.5, 0.8], [0.1, 1.7]])
    grad = jax.grad(lambda r: jnp.sum(curve_distance(q, r * cx, r * cy)[0]))(1.0)
    assert float(grad) == pytest.approx(2 * 2.0, rel=1e-6)  # d = rR − |q|: ∂d/∂r = R each


@pytest.mark.parametrize("dtheta", [2.5, -4.0, 1e-7, 0.0, 7.0])
def test_arc_distance_is_the_distance_to_the_dense_arc(dtheta):
    # The closed form against the arc sampled at 2e5 points (a polyline exact to ~1e-11 here),
    # for points near and far, on both sides and beyond both ends; straight (0, 1e-7) and
    # over-turned (7 rad > 2π: the whole circle) arcs included.
    from antherjax.model import rod

    rng = np.random.default_rng(3)
    x0, y0, th0, lam, length = 0.3, -0.2, 2.0, 1.3, 0.9
    cx, cy, _ = rod.arc(x0, y0, th0, lam, dtheta, jnp.linspace(0.0, length, 200001))
    q = jnp.asarray(rng.normal(0.0, 1.0, (400, 2)) + np.array([x0, y0]))
    d = np.asarray(arc_distance(q, x0, y0, th0, lam, dtheta, length))
    ref = np.asarray(signed_distance(q, cx, cy))
    np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9)


def test_arc_distance_is_smooth_through_a_straight_wall():
    # d and its derivative in the turning rate are continuous at θ' = 0 (no 1/κ anywhere):
    # the derivative there matches central differences across it.
    q = jnp.asarray([[0.1, 0.5], [-0.4, 0.9], [0.6, 1.4], [0.2, 2.5]])  # the last beyond the end
    f = lambda k: jnp.sum(arc_distance(q, 0.3, 0.0, 2.0, 1.2, k, 1.0))  # noqa: E731
    h = 1e-5
    fd = (float(f(h)) - float(f(-h))) / (2 * h)
    assert np.isfinite(float(jax.grad(f)(0.0)))
    assert float(jax.grad(f)(0.0)) == pytest.approx(fd, rel=1e-8, abs=1e-10)
    assert float(f(1e-12)) == pytest.approx(float(f(0.0)), abs=1e-11)
