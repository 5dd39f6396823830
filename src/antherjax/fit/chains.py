r"""NUTS chains of the posterior ([`antherjax.sample_posterior`][]): window adaptation and
draws, one thread per chain.

**Coordinates.** The chains run in coordinates in which the λ0⁺–Φ ridge is straight and
the point fit's Laplace covariance is the identity ([`antherjax.fit.ridge`][],
[`antherjax.fit.chains.whitened`][]).

**Why a thread per chain, not `vmap`.** Under `vmap` the chains advance in lock-step: every
NUTS step costs the longer of their trajectories, and a chain whose adapted step size came
out small paces the other for the whole run (the adapted step sizes of two chains of the
demo wall's posterior differ by 2–3× in some seeds, and by 8× in one). A compiled XLA call releases the GIL, so
chains in threads run on separate cores, each at its own pace. Each chain's draws are
deterministic for its key and do not depend on how many chains run beside it.

**Why the warm-up starts from the curvature at the fit.** The Laplace metric is
Gauss–Newton's, which misses the ridge's curvature: one or two directions of η are 5–1600×
stiffer at the fit than it says, and they set the warm-up's step sizes until the slow windows
have estimated the covariance ([`initial_metric`][antherjax.fit.chains.initial_metric]
narrows them).

**Why the first adaptation window caps the trajectory.** That window (Stan's first 75 steps)
runs with the Laplace metric, whose scales are off by up to 20× along the λ0⁺–Φ ridge (the
ridge is flat to first order, so the Gauss–Newton curvature misses it): the step size falls
to ≈ 0.01–0.03 and an uncapped NUTS tree grows to 255–1023 leapfrog steps a warm-up step:
9,000–21,000 of a chain's 16,000–45,000 warm-up leapfrog steps on the demo wall. The window only has to adapt the step size and reach the typical
set, so its trees are capped at 2⁶ − 1 steps. The slow windows, which estimate the
covariance, and the draws are not capped (BlackJAX's default, 2¹⁰ − 1): capping them too
made the adapted step size of walls whose posterior runs along a narrowing ridge to a prior
bound (the open demo wall) 3× larger, and their chains stayed out of its narrow end (both
measured before the ridge was sheared straight, [`antherjax.fit.ridge`][]).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import NamedTuple

import jax
import numpy as np

from ..cache import program
from ..errors import AntherError
from .likelihood import make_log_density
from .ridge import position

#: Tree depth (doublings) of NUTS in the first adaptation window: at most 2⁶ − 1 = 63
#: leapfrog steps a step there (module docstring; measured in docs/fitting.md).
WARMUP_MAX_DOUBLINGS = 6


class DependencyError(AntherError, ImportError):
    """An optional dependency is missing (the message names the pip extra)."""


def import_blackjax():
    """`blackjax`, or a one-line [`DependencyError`][antherjax.fit.chains.DependencyError]."""
    try:
        import blackjax
        import blackjax.diagnostics
    except ImportError:
        raise DependencyError("the posterior needs BlackJAX: pip install 'antherjax[posterior]'"
                              ) from None
    return blackjax


def whitened(target, free, spec, frame):
    r"""The log density in whitened coordinates η: θ = S⁻¹(φ₀ + Lη) (`frame`, a
    [`Frame`][antherjax.fit.ridge.Frame]: S the rotation and shear that straighten the λ0⁺–Φ
    ridge and the slide of the placement, unit Jacobian; L the Cholesky factor of the Laplace
    covariance; the Jacobian is constant).

    Why: the posterior's standard deviations span four orders of magnitude (1e-4 in the
    placement, 1 along the λ0⁺–Φ ridge, in the sampler's coordinates), and BlackJAX's window
    adaptation, like Stan's, shrinks its covariance estimate towards 1e-3·I. That floor
    swamped the narrow directions, so the adapted metric was 1000× too wide there and NUTS
    needed ≈ 50–100 leapfrog steps a draw; in η every direction is O(1) and the shrinkage is
    harmless."""
    logdensity, _ = make_log_density(target, free, spec)
    return lambda eta: logdensity(position(eta, frame, target, free))


def schedule(n_warmup: int) -> tuple[np.ndarray, int]:
    """Stan's window schedule of `n_warmup` steps (BlackJAX's `build_schedule`: rows of
    (stage, window end)) and the length of its first, step-size-only, window."""
    from blackjax.adaptation.window_adaptation import build_schedule

    with jax.ensure_compile_time_eval():  # called while warm_up is traced
        rows = np.asarray(build_schedule(n_warmup))
    slow = np.nonzero(rows[:, 0] == 1)[0]
    return rows, int(slow[0]) if slow.size else n_warmup


#: The mean acceptance rate the window adaptation tunes the step size to, unless asked
#: otherwise: 0.9, not BlackJAX's and Stan's 0.8, at which the chains had divergent
#: transitions on three of the four demo walls (docs/fitting.md, "Target acceptance rate").
TARGET_ACCEPT = 0.9


#: Step (in η) of the central differences that give the log density's Hessian at the point
#: fit ([`initial_metric`][antherjax.fit.chains.initial_metric]).
HESSIAN_STEP = 1e-3


@program("posterior-initial-metric", static_argnums=(2, 3))
def initial_metric(target, frame, free, spec):
    r"""The warm-up's first inverse mass matrix in η: the Laplace metric (the identity), with
    every direction in which the log density is stiffer at the point fit (η = 0) narrowed to
    that curvature, $M^{-1} = V\,\mathrm{diag}(1/\max(\lambda_i, 1))\,V^\top$ for the
    eigenpairs $(\lambda_i, V)$ of the negative Hessian (central differences of the gradient,
    step `HESSIAN_STEP`, one batched call); the identity where any value there is not finite.

    Why: the Laplace covariance is Gauss–Newton's, which misses the curvature along the
    λ0⁺–Φ ridge (flat to first order), so on the demo walls one or two directions of η are
    stiffer than the metric: closed 66×, open 37× and 26×, curled 5.4×, partial 1580×. The
    first window's step size then fell to that direction's width and most of its trees ran to
    their cap, and the slow windows, which start from the same metric, took 40–50 leapfrog
    steps a step: a chain's warm-up cost as many gradients as 750–1000 of its draws. Softer
    directions are left at the Laplace scale, not widened: the posterior's mass can lie far
    from the fit along the ridge (the open wall's, ≈ 12 Laplace σ away), where the
    curvature at the fit says nothing; the slow windows estimate the covariance from draws as
    before (measured: docs/fitting.md, "Re-measured 2026-12-21 (12)")."""
    logdensity = whitened(target, free, spec, frame)
    eye = jax.numpy.eye(frame.chol.shape[0])
    d = eye.shape[0]
    values, grads = jax.vmap(jax.value_and_grad(logdensity))(
        jax.numpy.concatenate([HESSIAN_STEP * eye, -HESSIAN_STEP * eye]))
    hess = -(grads[:d] - grads[d:]) / (2.0 * HESSIAN_STEP)
    lam, vec = jax.numpy.linalg.eigh(0.5 * (hess + hess.T))
    good = jax.numpy.all(jax.numpy.isfinite(values)) & jax.numpy.all(jax.numpy.isfinite(lam))
    return jax.numpy.where(good, (vec / jax.numpy.maximum(lam, 1.0)) @ vec.T, eye)


@program("posterior-warm-up", static_argnums=(5, 6, 7, 8))
def warm_up(key, position, inv_mass0, target, frame, free, spec, n_warmup,
            target_accept=TARGET_ACCEPT):
    """Window adaptation of one chain from `position` (η): its last state, step size and
    inverse mass matrix (dense, started at `inv_mass0`: [`initial_metric`][antherjax.fit.chains.initial_metric]).
    The step size is tuned to a mean acceptance of `target_accept` (dual averaging, as Stan's
    adapt_delta).

    Stan's schedule in two runs of BlackJAX's `staged_adaptation`: its first window (step
    size only, the Laplace metric) with trees capped at `WARMUP_MAX_DOUBLINGS`, then the slow
    windows (dense covariance) and the final one, uncapped, from where the first stopped and
    with its step size."""
    blackjax = import_blackjax()
    logdensity = whitened(target, free, spec, frame)
    rows, n_first = schedule(n_warmup)

    def stage(k, start, step, rows_here, **extra):
        adapt = blackjax.staged_adaptation(
            blackjax.nuts, logdensity, metric="welford_dense",
            initial_inverse_mass_matrix=inv_mass0,
            initial_step_size=step, schedule_fn=lambda n: jax.numpy.asarray(rows_here),
            target_acceptance_rate=target_accept,
            adaptation_info_fn=lambda state, info, adaptation_state: None, **extra)
        return adapt.run(k, start, num_steps=len(rows_here))[0]

    k_first, k_rest = jax.random.split(key)
    state, params = stage(k_first, position, 0.5, rows[:n_first],
                          max_num_doublings=WARMUP_MAX_DOUBLINGS)
    if n_first < n_warmup:
        state, params = stage(k_rest, state.position, params["step_size"], rows[n_first:])
    return state, params["step_size"], params["inverse_mass_matrix"]


@program("posterior-draws", static_argnums=(6, 7, 8))
def draw(key, state, step_size, inv_mass, target, frame, free, spec, n_draws):
    """`n_draws` NUTS steps of one chain (`lax.scan`): positions (η), divergences, leapfrog
    steps and acceptance rates per draw, and the last state."""
    blackjax = import_blackjax()
    logdensity = whitened(target, free, spec, frame)
    kernel = blackjax.nuts(logdensity, step_size=step_size, inverse_mass_matrix=inv_mass)

    def body(st, k):
        st, info = kernel.step(k, st)
        return st, (st.position, info.is_divergent, info.num_integration_steps,
                    info.acceptance_rate)

    return jax.lax.scan(body, state, jax.random.split(key, n_draws))


class ChainDraws(NamedTuple):
    """Draws of every chain: `positions` (chains, draws, d) in η, `divergent`, `leapfrog`,
    `acceptance` (chains, draws), each chain's adapted `step_size` (chains,), and whether the
    run was `interrupted` (then every chain has the draws of the chunks all chains finished)."""

    positions: np.ndarray
    divergent: np.ndarray
    leapfrog: np.ndarray
    acceptance: np.ndarray
    step_size: np.ndarray
    interrupted: bool = False


#: Seconds between the main thread's checks for Ctrl-C while the chains run. A wait with no
#: timeout would still be interrupted by a real SIGINT, but a poll also wakes it for an
#: interrupt raised from another thread (`_thread.interrupt_main`), as the test does.
POLL_S = 0.2


def run_chains(warm_keys, chunk_keys, starts, target, frame, free, spec, warmup: int,
               draws: int, chunk: int, bar=None, target_accept: float = TARGET_ACCEPT,
               inv_mass0=None) -> ChainDraws:
    """Warm-up and draws of every chain, each in its own thread (at most one per core).

    **Arguments:** `warm_keys` (chains, 2) and `chunk_keys` (chunks, chains, 2): PRNG keys;
    `starts` (chains, d): starting η; `target`, `frame`, `free`, `spec`: the whitened log
    density ([`antherjax.fit.chains.whitened`][]); `warmup`, `draws`: steps per chain;
    `chunk`: draws per compiled call; `bar`: a tqdm bar updated by `chunk` draws, or None;
    `target_accept`: the adaptation's target acceptance rate; `inv_mass0`: the warm-up's first
    inverse mass matrix (d, d) in η ([`initial_metric`][antherjax.fit.chains.initial_metric];
    None: the identity, the Laplace metric).

    **Returns:** a [`antherjax.fit.chains.ChainDraws`][] of the first `draws` draws.

    An exception in a chain stops the others at their next chunk and is raised. A
    KeyboardInterrupt (Ctrl-C) stops every chain at its next chunk too; the chunks that all
    chains finished are then returned, marked `interrupted` (a chunk runs to its end: a
    compiled call cannot be stopped midway). If some chain had not finished a chunk, or a
    second Ctrl-C comes while the chains finish theirs, the KeyboardInterrupt is raised.
    """
    chains = len(starts)
    if inv_mass0 is None:
        inv_mass0 = np.eye(np.shape(starts)[1])
    size = min(chunk, draws)
    stop = threading.Event()
    lock = threading.Lock()
    ended = threading.Condition()
    running = [0]  # chains inside `one`: the main thread returns only once none is
    eps = [None] * chains
    done = [[] for _ in range(chains)]  # each chain's finished chunks, kept for an interrupt

    def one(i):
        with ended:
            running[0] += 1
        try:
            if stop.is_set():  # stopped before this chain began (workers < chains, Ctrl-C)
                return
            state, eps[i], imm = warm_up(warm_keys[i], starts[i], inv_mass0, target, frame,
                                         free, spec, warmup, float(target_accept))
            for keys in chunk_keys:
                if stop.is_set():
                    return
                state, out = draw(keys[i], state, eps[i], imm, target, frame, free, spec,
                                  size)
                done[i].append(jax.tree_util.tree_map(np.asarray, out))
                if bar is not None:
                    with lock:
                        bar.update(size)
        finally:
            with ended:
                running[0] -= 1
                ended.notify_all()

    workers = max(1, min(chains, os.cpu_count() or 1))
    interrupted = False
    pool = ThreadPoolExecutor(workers, thread_name_prefix="antherjax-chain")
    # Ctrl-C reaches the main thread wherever it is, so the chains are started inside the
    # try as well: in a loaded test run the main thread was still in `pool.submit` (in the
    # second thread's `Thread.start`) when both chains had drawn a chunk, and the interrupt,
    # raised there, escaped with the chains left running to their end. An interrupt there
    # can also leave a started thread out of the pool's list, which its join then misses:
    # the end is awaited on `running` instead.
    try:
        futures = []
        for i in range(chains):
            futures.append(pool.submit(one, i))
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, POLL_S, FIRST_EXCEPTION)
            for f in finished:
                f.result()  # a chain's error, raised as soon as it happens
    except KeyboardInterrupt:
        interrupted = True
    finally:
        stop.set()  # after an error or Ctrl-C, every chain stops at its next chunk
        with ended:
            while running[0]:  # a poll: a second Ctrl-C (raised from here) still gets in
                ended.wait(POLL_S)
        pool.shutdown(wait=True, cancel_futures=True)
    kept = min(len(d) for d in done)
    if interrupted and not kept:
        raise KeyboardInterrupt
    parts = [[np.concatenate(arrays)[:draws] for arrays in zip(*d[:kept])] for d in done]
    pos, div, steps, acc = (np.stack([p[j] for p in parts]) for j in range(4))
    return ChainDraws(pos, div, steps, acc, np.array([float(e) for e in eps]), interrupted)
