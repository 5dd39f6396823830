r"""The Levenberg–Marquardt solve of one outline's misfit, and its convergence tests.

optimistix's Levenberg–Marquardt minimises the residual of [`antherjax.fit.misfit`][] with a
forward-mode Jacobian through the equilibrium. Its Cauchy test asks every residual to stop
changing to `rtol`; on the polyline misfit (whose nearest segments switch as the wall moves)
that takes tens of steps, each moving the parameters by a tiny fraction of their error bars,
so [`StatisticalLM`][antherjax.fit.lm.StatisticalLM] also stops once a step is statistically
negligible, and a run that ends on its step budget still counts as converged when the remaining
Gauss–Newton step is ([`gn_step_negligible`][antherjax.fit.lm.gn_step_negligible]).
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..cache import program
from .curve import CaseState
from .misfit import (FAILED_RESIDUAL, MisfitSpec, Problem, ResidualArgs, anchored, jacobian,
                     loss_as_data, residual)


class StatisticalLM(optx.LevenbergMarquardt):
    r"""Levenberg–Marquardt that also stops once the fit is converged *statistically*.

    It stops after an accepted step that lowered the residual sum of squares $S$ by less than
    $f^2 s^2$, $s^2 = S/(n - p)$ the residual variance: near the minimum a Gauss–Newton step
    $\delta$ lowers $S$ by $\|J\delta\|^2 = s^2\,\delta^\top C^{-1}\delta$ ($C$ the parameter
    covariance), so the step just taken was shorter than $f$ standard errors in the
    Mahalanobis norm. The remaining step is checked again afterwards
    ([`gn_step_negligible`][antherjax.fit.lm.gn_step_negligible]).
    """

    dof: jax.Array
    frac: float

    def __init__(self, rtol, atol, dof, frac=0.05):
        super().__init__(rtol=rtol, atol=atol)
        self.dof = dof
        self.frac = frac

    def step(self, fn, y, args, options, state, tags):
        prev = jnp.sum(state.f_info.residual**2)
        y_new, new_state, aux = super().step(fn, y, args, options, state, tags)
        now = jnp.sum(new_state.f_info.residual**2)
        accepted = (new_state.num_accepted_steps > state.num_accepted_steps) & ~state.first_step
        small = accepted & (prev - now < self.frac**2 * now / self.dof)
        return y_new, eqx.tree_at(lambda s: s.terminate, new_state, new_state.terminate | small), aux


class LMSettings(NamedTuple):
    """Budget and stopping of one Levenberg–Marquardt run (hashable)."""

    max_steps: int = 60
    tol: float = 1e-5  # optimistix's rtol and atol
    stop_frac: float = 0.05  # `StatisticalLM`: stop once a step is below this many std errors


class LMRun(NamedTuple):
    """A finished run, on the host: the solution and the residual, its Jacobian, the model
    wall and the equilibrium there."""

    z: np.ndarray
    r: np.ndarray
    jac: np.ndarray
    x: np.ndarray  # the model wall
    y: np.ndarray
    state: CaseState  # of floats
    success: bool  # optimistix converged and the last residual evaluation succeeded
    steps: int
    d: np.ndarray  # unweighted signed distances (µm)
    foot: np.ndarray  # foot points' reference arc length on the wall, in [0, 1]
    L0_um: float  # the wall length (fitted when free)
    last_ok: bool  # the residual evaluation at z succeeded


# checks="nan": the only run-time check is diffrax's on the save points, a fixed increasing
# grid here (antherjax.cache.Program).
@program("fit-lm", static_argnums=(2, 3), checks="nan")
def _lm_core(z0, args, spec, settings):
    """Levenberg–Marquardt from z0: (z, success, steps)."""
    full = anchored(args, spec)
    dof = jnp.maximum(jnp.sum(args.sw > 0) - z0.shape[0], 1).astype(z0.dtype)
    solver = StatisticalLM(rtol=settings.tol, atol=settings.tol, dof=dof, frac=settings.stop_frac)
    sol = optx.least_squares(
        lambda z, a: residual(z, a, spec), solver, z0, full,
        max_steps=settings.max_steps, throw=False,
    )
    return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


def run_lm(z0, args: ResidualArgs, spec: MisfitSpec, settings: LMSettings) -> LMRun:
    """Levenberg–Marquardt from z0, then the residual Jacobian at the solution."""
    z, success, steps = _lm_core(np.asarray(z0, float), *loss_as_data(args, spec), settings)
    jac, res = jacobian(z, args, spec)
    return LMRun(z=np.asarray(z), r=np.asarray(res.r), jac=np.asarray(jac), x=np.asarray(res.x),
                 y=np.asarray(res.y), state=CaseState(*(float(v) for v in res.state)),
                 success=bool(success) and bool(res.ok), steps=int(steps), d=np.asarray(res.d),
                 foot=np.asarray(res.foot), L0_um=float(res.L0_um), last_ok=bool(res.ok))


def gn_step_negligible(jac, r, n, frac=0.05):
    """Statistical convergence test: the remaining Gauss–Newton step is below `frac` of every
    parameter's standard error (used when Levenberg–Marquardt stops on its step budget on the
    slightly kinked polyline misfit)."""
    jac, r = np.asarray(jac), np.asarray(r)
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(r))) or np.max(np.abs(r)) >= FAILED_RESIDUAL:
        return False
    step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
    sigma2 = float(np.sum(r**2)) / max(n - jac.shape[1], 1)
    cov = sigma2 * np.linalg.pinv(jac.T @ jac, hermitian=True)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return bool(np.all(np.abs(step) <= frac * se + 1e-12))


def converged(run: LMRun, prob: Problem) -> bool:
    """Levenberg–Marquardt met one of its tests, or the remaining step is negligible."""
    return run.success or gn_step_negligible(run.jac, run.r, prob.n)
