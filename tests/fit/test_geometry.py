"""Plane geometry of the fit: the one rotation, rigid maps, signed distance, Kabsch."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from antherjax.fit.geometry import (
    circle_curvature, from_model_frame, kabsch, rotate, signed_distance, to_model_frame,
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
