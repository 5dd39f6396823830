"""Helpers shared by the tests (not a test module)."""

from __future__ import annotations

import math

import diffrax
import jax.numpy as jnp
import numpy as np

from antherjax.model import rod


def central_difference(f, x, h):
    """Central finite difference of a scalar or vector function along each coordinate of x."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h[i] if np.ndim(h) else h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * e[i]))
    return np.stack(cols, axis=-1)


def reintegrate_bc(eq, rtol=1e-13):
    """Boundary-condition residual of a closed equilibrium, re-integrated at a tight tolerance."""
    p = eq.params.to_vector(eq.lambda_plus)
    scale = float(eq.contact_s) if eq.case == "I" else 1.0
    term = diffrax.ODETerm(lambda s, u, a: rod.vector_field(s, u, a, eq.params.formulation))
    y0 = jnp.stack([p[rod.X0], 0.0, rod.clamp_angle(p), eq.moment_base])
    sol = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, 1.0, None, y0, args=(p, eq.contact_force, 0.0, scale),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol), max_steps=100000,
    )
    end = np.asarray(sol.ys[-1])
    if eq.case == "I":
        return max(abs(end[0]), abs(end[2] - 1.5 * math.pi), abs(end[3]))
    return max(abs(end[0]), abs(end[3]))


def stop_event_of_the_calling_chain():
    """The `stop` event of the `run_chains` (antherjax.fit.chains) whose chain thread calls
    this (found in the calling frames: the chain's closure holds it)."""
    import sys
    import threading

    frame = sys._getframe(1)
    while frame is not None:
        stop = frame.f_locals.get("stop")
        if isinstance(stop, threading.Event):
            return stop
        frame = frame.f_back
    raise AssertionError("not called from a chain of run_chains")


def interrupt_main_and_wait_for_the_stop(timeout: float = 120.0) -> None:
    """Ctrl-C (a KeyboardInterrupt in the main thread), sent from a chain's thread, which then
    waits until `run_chains` has told the chains to stop: the caller's chain then stops after
    its current call. A fixed pause is not enough: in a loaded run the main thread took
    longer than 1 s to get the interrupt."""
    import _thread

    stop = stop_event_of_the_calling_chain()
    _thread.interrupt_main()
    if not stop.wait(timeout):
        raise AssertionError(f"run_chains did not stop its chains {timeout} s after Ctrl-C")


def once_every_thread_has_called(fn, threads: int, then):
    """`fn` wrapped to call `then()` once, in the calling thread, when the calls of `threads`
    distinct threads have returned (before that call returns)."""
    import threading

    lock = threading.Lock()
    seen, fired = set(), []

    def wrapped(*args):
        out = fn(*args)
        with lock:
            seen.add(threading.current_thread().name)
            fire = len(seen) == threads and not fired
            if fire:
                fired.append(True)
        if fire:
            then()
        return out

    return wrapped


def interrupt_once_every_thread_has_run(fn, threads: int):
    """`fn` wrapped to send Ctrl-C once, when the calls of `threads` distinct threads have
    returned, and to return only once `run_chains` has told the chains to stop
    ([`interrupt_main_and_wait_for_the_stop`]). Counting calls alone is not enough for the
    posterior's chains (one chain may be calls ahead of the other)."""
    return once_every_thread_has_called(fn, threads, interrupt_main_and_wait_for_the_stop)
