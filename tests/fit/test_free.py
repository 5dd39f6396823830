"""The free-parameter map: names → indices, the log scale, pack/unpack."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.free import LOG_SCALE, NAMES, FreeMap, to_fit, to_natural
from antherjax.model import rod

L0 = 2000.0


def test_bad_free_name(lily):
    with pytest.raises(aj.ParameterError, match="cannot fit 'gamma'"):
        aj.fit_outline(np.random.default_rng(0).normal(size=(20, 2)), L0, lily, free="gamma")


def test_repeated_free_name():
    with pytest.raises(aj.ParameterError, match="repeated"):
        FreeMap.of("phi, phi")


def test_log_transform_round_trip_on_host_and_traced():
    values = np.array([5.0, -0.3, 1.6, 0.7])
    log = (True, False, True, False)
    z = to_fit(values, log)
    np.testing.assert_allclose(z, [np.log(5.0), -0.3, np.log(1.6), 0.7], rtol=1e-15)
    np.testing.assert_allclose(to_natural(z, log), values, rtol=1e-15)
    traced = jax.jit(lambda v: to_natural(to_fit(v, log), log))(jnp.asarray(values))
    assert isinstance(traced, jax.Array)
    np.testing.assert_allclose(traced, values, rtol=1e-15)
    # d(natural)/dz: the value itself on the log scale, 1 on the linear one; finite even where
    # the linear entry is large (the exponential never sees it).
    grad = jax.jacfwd(lambda zz: to_natural(zz, log))(jnp.array([0.2, 800.0, 0.0, 1.0]))
    np.testing.assert_allclose(np.diag(grad), [np.exp(0.2), 1.0, 1.0, 1.0])


def test_map_indices_scales_and_pack_unpack(lily):
    free = FreeMap.of("lambda_plus, theta0 ,phi")
    assert free.names == ("lambda_plus", "theta0", "phi")
    assert free.index == (rod.LAMBDA_PLUS, rod.THETA0, rod.PHI)
    assert free.log == (True, False, True)
    assert set(LOG_SCALE) <= set(NAMES)
    p = np.asarray(lily.to_vector(1.6))
    z = free.pack(p, 0.4, (0.1, -0.2))
    np.testing.assert_allclose(z, [np.log(1.6), float(lily.theta0), np.log(float(lily.phi)),
                                   0.4, 0.1, -0.2])
    moved = z.copy()
    moved[:3] = [np.log(1.5), 1.0, np.log(4.0)]
    p_new, rot, t = free.unpack(moved, p)
    assert isinstance(p_new, np.ndarray)
    np.testing.assert_allclose(p_new[[rod.LAMBDA_PLUS, rod.THETA0, rod.PHI]], [1.5, 1.0, 4.0])
    others = [i for i in range(rod.N_PARAMS) if i not in free.index]
    np.testing.assert_array_equal(p_new[others], p[others])
    assert rot == 0.4 and list(t) == [0.1, -0.2]
    # The traced path gives the same vector.
    p_jax, _, _ = jax.jit(free.unpack)(jnp.asarray(moved), jnp.asarray(p))
    np.testing.assert_allclose(np.asarray(p_jax), p_new, rtol=1e-15)
    # Maps join (shared, then per-outline names) and hash (static jit arguments).
    both = FreeMap.of("phi").join(FreeMap.of("lambda_plus"))
    assert both == FreeMap.of("phi,lambda_plus") and hash(both) == hash(FreeMap.of("phi,lambda_plus"))
    np.testing.assert_array_equal(FreeMap().set(p, np.zeros(3)), p)


def test_wall_length_is_free_only_where_allowed():
    import pytest

    from antherjax.errors import ParameterError
    from antherjax.fit.free import FreeMap

    with pytest.raises(ParameterError, match="single-outline"):
        FreeMap.of("lambda_plus,L0")
    fm = FreeMap.of("lambda_plus,L0", length=True)
    assert fm.has_length and fm.log == (True, True)
    p = np.arange(1.0, 9.0)
    z = fm.pack(p, 0.3, [0.1, 0.2], L0_um=1500.0)
    np.testing.assert_allclose(z, [np.log(p[-1]), np.log(1500.0), 0.3, 0.1, 0.2])
    assert fm.length(z, 99.0) == pytest.approx(1500.0)
    assert FreeMap.of("lambda_plus").length(z, 99.0) == 99.0
    # L0 is not a packed entry: set() leaves the packed vector's other entries alone.
    z2 = z.copy()
    z2[0] = np.log(1.7)
    out = fm.set(p, z2)
    np.testing.assert_allclose(out, np.r_[p[:-1], 1.7])
    traced = np.asarray(jax.jit(fm.set)(jnp.asarray(p), jnp.asarray(z2)))
    np.testing.assert_allclose(traced, out)
    with pytest.raises(ParameterError, match="start value"):
        fm.pack(p, 0.0, [0.0, 0.0])
