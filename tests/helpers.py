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


def interrupt_once_every_thread_has_run(fn, threads: int, chains_module, monkeypatch):
    """`fn` wrapped to send Ctrl-C (a KeyboardInterrupt in the main thread) once, when the
    calls of `threads` distinct threads have returned; the calling thread then waits until
    the main thread has caught it in `run_chains`' wait for the chains (`chains_module.wait`,
    patched to say so), so it stops after this call. Counting calls alone is not enough for
    the posterior's chains (one chain may be calls ahead of the other), nor is a fixed pause
    (on a loaded host the interrupt reached the main thread after every chain had finished)."""
    import _thread
    import threading

    lock = threading.Lock()
    seen, fired = set(), []
    caught = threading.Event()
    real_wait = chains_module.wait

    def wait(*args, **kwargs):
        try:
            return real_wait(*args, **kwargs)
        except KeyboardInterrupt:
            caught.set()
            raise

    monkeypatch.setattr(chains_module, "wait", wait)

    def wrapped(*args):
        out = fn(*args)
        with lock:
            seen.add(threading.current_thread().name)
            fire = len(seen) == threads and not fired
            if fire:
                fired.append(True)
        if fire:
            _thread.interrupt_main()
            caught.wait(120.0)
        return out

    return wrapped
