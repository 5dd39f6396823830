"""The posterior's chains (fit.chains): one thread per chain, so a chain's draws do not depend
on the chains beside it; progress is counted per chunk; a failing chain's error is raised;
a missing BlackJAX is named with its pip extra."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.fit import chains
from antherjax.fit.chains import DependencyError, import_blackjax, run_chains
from antherjax.fit.free import FreeMap
from antherjax.fit.posterior import laplace_cov, posterior_setup
from antherjax.fit.priors import parse_priors
from antherjax.fit.ridge import make_frame

L0 = 2000.0
WARMUP, DRAWS, CHUNK = 40, 20, 10


def test_missing_blackjax_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "blackjax", None)
    with pytest.raises(DependencyError, match=r"pip install 'antherjax\[posterior\]'"):
        import_blackjax()


@pytest.fixture(scope="module")
def density(lily, lily_transitions):
    out, eq = aj.synthetic_outline(lily, 1.5, L0, n=40, noise_um=2.0, rotation=0.3, seed=5,
                                   transitions=lily_transitions)
    fmap = FreeMap.of(("lambda_plus", "phi"))
    fit = aj.fit_outline(out, L0, lily, free=fmap.names, cases=(eq.case,))
    s = posterior_setup(out, L0, lily, fit, fmap, parse_priors(fmap, None))
    frame = make_frame(s.theta0, laplace_cov(s.theta0, s.target, fmap, s.fast), s.target, fmap)
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    warm = np.asarray(jax.random.split(keys[0], 2))
    chunk_keys = np.stack([np.asarray(jax.random.split(k, 2))
                           for k in jax.random.split(keys[1], DRAWS // CHUNK)])
    starts = jnp.asarray(0.5 * jax.random.normal(keys[2], (2, s.theta0.shape[0])))
    return s, fmap, frame, warm, chunk_keys, starts


class CountingBar:
    def __init__(self):
        self.n = 0

    def update(self, k):
        self.n += k


@pytest.mark.slow
def test_a_chain_does_not_depend_on_the_chains_beside_it(density):
    s, fmap, frame, warm, chunk_keys, starts = density
    bar = CountingBar()
    both = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP, DRAWS,
                      CHUNK, bar)
    assert bar.n == 2 * DRAWS
    assert both.positions.shape == (2, DRAWS, starts.shape[1])
    assert np.isfinite(both.positions).all() and (both.step_size > 0).all()
    alone = run_chains(warm[1:], chunk_keys[:, 1:], starts[1:], s.target, frame, fmap, s.fast,
                       WARMUP, DRAWS, CHUNK)
    np.testing.assert_array_equal(alone.positions[0], both.positions[1])
    np.testing.assert_array_equal(alone.leapfrog[0], both.leapfrog[1])
    assert alone.step_size[0] == both.step_size[1]
    # The two chains moved, and not in step.
    assert not np.array_equal(both.positions[0], both.positions[1])
    assert np.ptp(both.positions[0], axis=0).min() > 0
    # The target acceptance rate reaches the adaptation: at 0.99 the draws are accepted as
    # asked, more often than at 0.8, with smaller steps. After these 40 warm-up steps one
    # chain's step size is still noisy, and which target gives the smaller step in *each*
    # chain follows the floating-point path: a start point 1e-13 away turned 0.8's steps from
    # (0.28, 0.39) to (0.42, 0.29), and in one suite run to (0.18, 0.15) against 0.99's
    # (0.09, 0.18). So the steps are compared over both chains (geometric mean; 0.08-0.13 at
    # 0.99 against 0.17-0.38 at 0.8 over warm-ups of 40, 80 and 150 steps).
    careful = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP,
                         DRAWS, CHUNK, target_accept=0.99)
    assert careful.acceptance.mean() > 0.95
    assert careful.acceptance.mean() > both.acceptance.mean()
    assert np.log(careful.step_size).mean() < np.log(both.step_size).mean()


@pytest.mark.slow
def test_a_failing_chain_raises_its_error(density, monkeypatch):
    s, fmap, frame, warm, chunk_keys, starts = density
    real = chains.draw

    def draw(key, *args):
        if np.array_equal(np.asarray(key), chunk_keys[0, 1]):
            raise RuntimeError("chain 1 broke")
        return real(key, *args)

    monkeypatch.setattr(chains, "draw", draw)
    with pytest.raises(RuntimeError, match="chain 1 broke"):
        run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP, DRAWS,
                   CHUNK)


@pytest.mark.slow
def test_ctrl_c_keeps_the_chunks_every_chain_finished(density, monkeypatch):
    from helpers import interrupt_once_every_thread_has_run

    s, fmap, frame, warm, _, starts = density
    n_chunks, size = 8, 5
    chunk_keys = np.stack([np.asarray(jax.random.split(k, 2))
                           for k in jax.random.split(jax.random.PRNGKey(11), n_chunks)])
    real = chains.draw
    # Ctrl-C once both chains have finished a chunk; the chain that sent it then stops after
    # that chunk (counting calls alone can fire while one chain has none: see
    # test_ctrl_c_before_every_chain_has_drawn_raises)
    draw = interrupt_once_every_thread_has_run(real, 2)
    monkeypatch.setattr(chains, "draw", draw)
    got = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP,
                     n_chunks * size, size)
    assert got.interrupted
    # The chunks every chain finished (the chains stay of equal length), and they are the
    # first draws of an uninterrupted run.
    kept = got.positions.shape[1]
    assert kept in (size, 2 * size) and got.positions.shape == (2, kept, starts.shape[1])
    assert got.divergent.shape == got.leapfrog.shape == got.acceptance.shape == (2, kept)
    monkeypatch.setattr(chains, "draw", real)
    full = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP,
                      n_chunks * size, size)
    assert not full.interrupted and full.positions.shape[1] == n_chunks * size
    np.testing.assert_array_equal(got.positions, full.positions[:, :kept])
    np.testing.assert_array_equal(got.step_size, full.step_size)


@pytest.mark.slow
def test_ctrl_c_before_every_chain_has_drawn_raises(density, monkeypatch):
    from helpers import interrupt_main_and_wait_for_the_stop

    s, fmap, frame, warm, chunk_keys, starts = density
    real = chains.warm_up
    calls = []

    def warm_up(*args):
        out = real(*args)
        calls.append(1)
        if len(calls) == 1:
            interrupt_main_and_wait_for_the_stop()  # this chain stops before its first draw
        return out

    monkeypatch.setattr(chains, "warm_up", warm_up)
    with pytest.raises(KeyboardInterrupt):
        run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP, DRAWS,
                   CHUNK)


@pytest.mark.slow
def test_ctrl_c_while_the_chains_are_started_stops_them(density, monkeypatch):
    # In a loaded test run the main thread was still in `pool.submit` (starting the second
    # chain's thread) when both chains had drawn, and Ctrl-C raised there escaped: the chains
    # ran on to their end and nothing was kept. Here the interrupt is raised inside the
    # second `submit`, once both chains have finished a chunk.
    import _thread
    import threading
    import time

    from helpers import once_every_thread_has_called

    if (os.cpu_count() or 1) < 2:
        pytest.skip("a thread for each of the 2 chains needs 2 cores")
    s, fmap, frame, warm, _, starts = density
    n_chunks, size = 8, 5
    chunk_keys = np.stack([np.asarray(jax.random.split(k, 2))
                           for k in jax.random.split(jax.random.PRNGKey(11), n_chunks)])
    real, real_pool = chains.draw, chains.ThreadPoolExecutor
    both_drew = threading.Event()
    draw = once_every_thread_has_called(lambda *args: jax.block_until_ready(real(*args)), 2,
                                        both_drew.set)

    class Pool(real_pool):
        def submit(self, fn, *args):
            future = super().submit(fn, *args)
            if args == (1,):
                assert both_drew.wait(120.0)
                _thread.interrupt_main()
                for _ in range(12000):  # the KeyboardInterrupt is raised here, inside `submit`
                    time.sleep(0.01)
                raise AssertionError("Ctrl-C did not reach the main thread in 120 s")
            return future

    monkeypatch.setattr(chains, "draw", draw)
    monkeypatch.setattr(chains, "ThreadPoolExecutor", Pool)
    got = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP,
                     n_chunks * size, size)
    assert got.interrupted
    assert not [t.name for t in threading.enumerate() if t.name.startswith("antherjax-chain")]
    kept = got.positions.shape[1]
    assert kept >= size and kept % size == 0
    monkeypatch.setattr(chains, "draw", real)
    monkeypatch.setattr(chains, "ThreadPoolExecutor", real_pool)
    full = run_chains(warm, chunk_keys, starts, s.target, frame, fmap, s.fast, WARMUP,
                      n_chunks * size, size)
    np.testing.assert_array_equal(got.positions, full.positions[:, :kept])


def test_the_initial_metric_narrows_the_stiffer_directions_to_their_curvature(density):
    """`initial_metric` is symmetric with eigenvalues in (0, 1]; along each narrowed
    eigenvector v (eigenvalue μ < 1) the log density's curvature at the fit, from second
    differences of its values alone (not the gradient the metric was built from), over the
    same step, is 1/μ; the other directions keep the Laplace metric's unit scale. (Over 10×
    that step the stiffest direction's curvature is already 26 % lower: the density is not
    quadratic on the posterior's scale there; what is tested is the metric's definition.)"""
    s, fmap, frame, *_ = density
    inv_mass = np.asarray(chains.initial_metric(s.target, frame, fmap, s.fast))
    np.testing.assert_allclose(inv_mass, inv_mass.T, atol=1e-12)
    mu, vec = np.linalg.eigh(inv_mass)
    assert np.all(mu > 0) and np.all(mu <= 1 + 1e-12)
    assert mu[0] < 0.5  # the λ0⁺–Φ ridge: stiffer than Gauss–Newton's Laplace metric
    logdensity = chains.whitened(s.target, fmap, s.fast, frame)
    h = chains.HESSIAN_STEP
    for m, v in zip(mu, vec.T):
        if m > 1 - 1e-9:
            continue
        f = [float(logdensity(jnp.asarray(t * h * v))) for t in (-1.0, 0.0, 1.0)]
        curvature = -(f[0] - 2 * f[1] + f[2]) / h**2
        assert curvature == pytest.approx(1 / m, rel=1e-5)


def test_the_initial_metric_is_the_laplace_one_where_the_density_is_not_finite(density):
    s, fmap, frame, *_ = density
    broken = s.target._replace(data=s.target.data._replace(sigma_um=jnp.asarray(np.nan)))
    inv_mass = np.asarray(chains.initial_metric(broken, frame, fmap, s.fast))
    np.testing.assert_array_equal(inv_mass, np.eye(inv_mass.shape[0]))
