"""Numerical settings shared by the solvers, and the diffrax integration of the rod.

Default: Dopri5 with rtol = atol = 1e-11. On the wild-type case II solve it reaches an error
of about 2e-11 in (m(0), F) — as accurate as SciPy's DOP853 shooting at rtol 1e-10 — in
about 0.5 ms warm; Tsit5 and Dopri8 were slower at equal error on this problem
(`benchmarks/bench_equilibrium.py`, README "Speed").
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax

from ..model.rod import vector_field

# diffrax is imported where an integration is traced, not with antherjax: a fresh process
# whose calls all run exported programs (antherjax.cache) never traces one, and importing
# diffrax was ≈ 0.5 s of `import antherjax`'s 3 s.
_SOLVERS = {
    "tsit5": "Tsit5",
    "dopri5": "Dopri5",
    "dopri8": "Dopri8",
    "heun": "Heun",
    "bosh3": "Bosh3",
    "kvaerno5": "Kvaerno5",
}


class Numerics(NamedTuple):
    """Hashable solver settings (a static argument of every jitted solve).

    **Arguments:**

    - `solver`: diffrax solver name (`"tsit5"`, `"dopri5"`, `"dopri8"`, `"heun"`,
      `"bosh3"`, `"kvaerno5"`).
    - `rtol`, `atol`: the adaptive step-size controller's tolerances.
    - `newton_tol`: Newton's tolerance on the (O(1)-scaled) shooting unknowns and residual.
    - `max_steps`: integration step budget; exceeding it is reported as a failure.
    - `max_newton`: Newton iteration budget.
    """

    solver: str = "dopri5"
    rtol: float = 1e-11
    atol: float = 1e-11
    newton_tol: float = 1e-10
    max_steps: int = 4096
    max_newton: int = 40


DEFAULT = Numerics()

#: Locating transitions runs many Newton solves with 3–4 tangents and, for the fold, second
#: derivatives; there Dopri8's fewer steps win: at rtol 1e-10 it locates the fold to 2e-12 in
#: about 47 ms against Dopri5's 3e-11 in 85 ms (`antherjax bench`, README).
TRANSITIONS_DEFAULT = Numerics(solver="dopri8", rtol=1e-10, atol=1e-10)


#: Samples of the closed branches are only starting guesses and brackets: Dopri5 at 1e-8 with a
#: Newton tolerance of 1e-7 places them to ~1e-7 at a fraction of the cost; the case boundaries
#: that decide a case are then refined at the caller's numerics
#: ([`antherjax.analysis.branches.locate_near`][]).
GUESS_NUMERICS = Numerics(solver="dopri5", rtol=1e-8, atol=1e-8, newton_tol=1e-7)


def _make_solver(name: str):
    import diffrax

    try:
        return getattr(diffrax, _SOLVERS[name])()
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; choose from {sorted(_SOLVERS)}") from None


def integrate(state0, p, nx, ny, scale, *, formulation, numerics: Numerics, ts=None, adjoint=None,
              tolerance=None):
    """Integrate the rod equations over s ∈ [0, 1] from `state0 = (x, y, θ, m)`.

    Returns the end state (shape (4,)) or, with `ts`, the states at those s (shape (n, 4)),
    the success flag and the number of steps. `adjoint` defaults to forward mode, which is what
    Newton's Jacobians need; implicit differentiation of the equilibria never
    reverse-differentiates through this integration (see `implicit.py`). `tolerance`, if given,
    replaces `numerics.rtol` and `numerics.atol` and may be a traced array (one compilation for a
    whole work-precision sweep).
    """
    if adjoint is None:
        import diffrax

        adjoint = diffrax.ForwardMode()
    # One jitted function with the settings static: tracing a diffrax solve costs ~0.1-0.5 s of
    # Python, and a first equilibrium traces ~18 Newton solves of a handful of distinct
    # integrations. Inside an outer trace, a jit of a module-level function is traced once per
    # (settings, shapes) and process, and its JVP and batched forms are cached too, so repeated
    # integrations cost nothing more to trace. XLA inlines the call: the compiled program and its
    # run time are unchanged.
    return _integrate(state0, p, nx, ny, scale, ts, tolerance, formulation, numerics, adjoint)


@functools.partial(jax.jit, static_argnums=(7, 8, 9))
def _integrate(state0, p, nx, ny, scale, ts, tolerance, formulation, numerics, adjoint):
    import diffrax

    solver = _make_solver(numerics.solver)
    term = diffrax.ODETerm(lambda s, y, a: vector_field(s, y, a, formulation))
    saveat = diffrax.SaveAt(t1=True) if ts is None else diffrax.SaveAt(ts=ts)
    sol = diffrax.diffeqsolve(
        term,
        solver,
        t0=0.0,
        t1=1.0,
        dt0=None,
        y0=state0,
        args=(p, nx, ny, scale),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(
            rtol=numerics.rtol if tolerance is None else tolerance,
            atol=numerics.atol if tolerance is None else tolerance,
        ),
        max_steps=numerics.max_steps,
        adjoint=adjoint,
        throw=False,
    )
    ys = sol.ys[0] if ts is None else sol.ys
    return ys, sol.result == diffrax.RESULTS.successful, sol.stats["num_steps"]
