"""Work-precision benchmark: run time against error for case II equilibria and transitions.

`python benchmarks/work_precision.py [--quick] [--json] [--plot FILE]` (`make bench`). Two problems, both the wild type at
λ0⁺ = 1.6 solved from the same guess (m0, F) = (−1.2, 1.4):

- `finite_alpha` (α = 1000): error in (m(0), F) against SciPy DOP853 shooting at
  rtol = atol = 1e-13 (independent code, `tests/peers.py`), cross-checked against diffrax
  Dopri8 at 1e-13;
- `elastica` (α = 1e12): error against the inextensible elastica solved with incomplete elliptic
  integrals (`peers.elastica_case_ii`; the O(1/α) model difference is ~1e-12).

Rows: diffrax solvers (explicit Bosh3, Tsit5, Dopri5, Dopri8; implicit Kvaerno5) at several
tolerances — the tolerance is a traced argument, so each solver compiles once — and the SciPy
peers (solve_ivp + fsolve shooting, solve_bvp) on the same equations in the same process.
Without `--quick`, `transitions` is also timed for three solvers at three tolerances, its error
measured on the fold (the hardest transition) against Dopri8 at 1e-13.
"""

from __future__ import annotations

import functools
import json
import argparse
import sys

import jax
import jax.numpy as jnp
import numpy as np

from antherjax.analysis.transitions import transitions
from antherjax.model.params import AntherParams
from antherjax.solvers import shooting
from antherjax.solvers.newton import newton_solve
from antherjax.solvers.numerics import DEFAULT, Numerics, integrate
from timing import median_time

import peers

LAMBDA_PLUS = 1.6
GUESS = (-1.2, 1.4)
SOLVERS = ("bosh3", "tsit5", "dopri5", "dopri8", "kvaerno5")
TOLERANCES = (1e-6, 1e-8, 1e-10, 1e-12)


@functools.partial(jax.jit, static_argnums=(3,))
def _solve(u0, p, tolerance, solver: str):
    numerics = Numerics(solver=solver, max_steps=100_000, max_newton=60)

    def residual(u, args):
        end, ok, _ = integrate(
            shooting.initial_state(p, u[0]), p, u[1], 0.0, 1.0,
            formulation="thin", numerics=numerics, tolerance=tolerance,
        )
        end = jnp.where(ok, end, jnp.nan)
        return shooting.boundary_residual("II", end), end

    # The Newton tolerance follows the integration tolerance (no tighter than 1e-13).
    sol = newton_solve(residual, u0, None, tol=jnp.maximum(0.1 * tolerance, 1e-13), max_steps=60)
    return sol.value


def _problem_rows(problem, params, reference, repeats, tolerances, progress):
    p = jnp.asarray(params.to_vector(LAMBDA_PLUS))
    u0 = jnp.asarray(GUESS)
    rows = []
    for solver in SOLVERS:
        for tol in tolerances:
            tol_arr = jnp.asarray(tol)
            t, u = median_time(lambda: np.asarray(_solve(u0, p, tol_arr, solver)), repeats)
            err = float(np.max(np.abs(u - reference)))
            rows.append(dict(problem=problem, solver=solver, rtol=tol, error=err, time_s=t))
            progress(f"  {problem:12s} {solver:9s} rtol {tol:.0e}  error {err:.1e}  {t * 1e3:8.3f} ms")
    prm = peers.params(alpha=float(params.alpha))
    peer_repeats = max(3, repeats // 10)
    for tol in tolerances:
        t, r = median_time(lambda: peers.shoot_case_ii(prm, LAMBDA_PLUS, GUESS, rtol=tol), peer_repeats)
        err = float(max(abs(r["m0"] - reference[0]), abs(r["F"] - reference[1])))
        rows.append(dict(problem=problem, solver="scipy-shooting", rtol=tol, error=err, time_s=t))
        progress(f"  {problem:12s} scipy-shooting rtol {tol:.0e}  error {err:.1e}  {t * 1e3:8.3f} ms")
    for tol in (1e-6, 1e-8, 1e-10):
        t, r = median_time(lambda: peers.bvp_case_ii(prm, LAMBDA_PLUS, GUESS, tol=tol), peer_repeats)
        err = float(max(abs(r["m0"] - reference[0]), abs(r["F"] - reference[1])))
        rows.append(dict(problem=problem, solver="scipy-solve_bvp", rtol=tol, error=err, time_s=t))
        progress(f"  {problem:12s} scipy-solve_bvp tol {tol:.0e}  error {err:.1e}  {t * 1e3:8.3f} ms")
    return rows


def _transition_rows(repeats, progress):
    params = AntherParams.lily()
    ref = transitions(params, numerics=Numerics("dopri8", 1e-13, 1e-13, newton_tol=1e-12))
    rows = []
    for solver in ("tsit5", "dopri5", "dopri8"):
        for tol in (1e-8, 1e-10, 1e-12):
            numerics = Numerics(solver, tol, tol, newton_tol=max(tol, 1e-12))
            t, tr = median_time(lambda: transitions(params, numerics=numerics), repeats)
            err = abs(float(tr.fold) - float(ref.fold))
            rows.append(dict(problem="transitions", solver=solver, rtol=tol, error=err, time_s=t))
            progress(f"  transitions  {solver:9s} rtol {tol:.0e}  fold error {err:.1e}  {t * 1e3:8.1f} ms")
    return rows


def run(quick: bool = False, progress=None) -> dict:
    """Run the benchmark; returns `{"rows": [...], "reference": {...}}`."""
    progress = progress or (lambda msg: print(msg, file=sys.stderr))
    repeats = 10 if quick else 50
    rows = []
    wt = AntherParams.lily()
    ref = peers.shoot_case_ii(peers.params(), LAMBDA_PLUS, GUESS, rtol=1e-13, xtol=1e-15)
    ref_u = np.array([ref["m0"], ref["F"]])
    dopri8 = np.asarray(_solve(jnp.asarray(GUESS), jnp.asarray(wt.to_vector(LAMBDA_PLUS)),
                               jnp.asarray(1e-13), "dopri8"))
    progress(f"reference (SciPy DOP853 1e-13) vs diffrax Dopri8 1e-13: {np.max(np.abs(dopri8 - ref_u)):.1e}")
    rows += _problem_rows("finite_alpha", wt, ref_u, repeats, TOLERANCES, progress)
    stiff = AntherParams.lily(alpha=1e12)
    ela = peers.elastica_case_ii(peers.params(), LAMBDA_PLUS)
    rows += _problem_rows("elastica", stiff, np.array([ela["m0"], ela["F"]]), repeats,
                          TOLERANCES, progress)
    if not quick:
        rows += _transition_rows(max(3, repeats // 10), progress)
    return {
        "reference": {"m0": float(ref_u[0]), "F": float(ref_u[1]),
                      "dopri8_vs_scipy": float(np.max(np.abs(dopri8 - ref_u)))},
        "default": {"solver": DEFAULT.solver, "rtol": DEFAULT.rtol},
        "rows": rows,
    }


def plot(result: dict, path: str) -> None:
    """Work-precision diagram: error against time, one curve per solver, one panel per problem."""
    import matplotlib.pyplot as plt

    problems = sorted({r["problem"] for r in result["rows"]}, key=["finite_alpha", "elastica",
                                                                   "transitions"].index)
    fig, axes = plt.subplots(1, len(problems), figsize=(5.2 * len(problems), 4.4))
    for ax, problem in zip(np.atleast_1d(axes), problems):
        rows = [r for r in result["rows"] if r["problem"] == problem]
        for solver in dict.fromkeys(r["solver"] for r in rows):
            sel = [r for r in rows if r["solver"] == solver]
            err = np.maximum([r["error"] for r in sel], 1e-16)
            ax.loglog([r["time_s"] for r in sel], err, "o-" if "scipy" not in solver else "s--",
                      label=solver, ms=4)
        ax.set_xlabel("warm run time (s)")
        ax.set_ylabel("error in (m(0), F)" if problem != "transitions" else "error in the fold λ0⁺")
        ax.set_title({"finite_alpha": "case II, α = 1000", "elastica": "case II, α = 1e12 vs elastica",
                      "transitions": "transitions (fold)"}[problem])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(quick: bool, as_json: bool, plot_path: str | None) -> int:
    result = run(quick=quick)
    if plot_path:
        plot(result, plot_path)
    if as_json:
        print(json.dumps(result))
        return 0
    print(f"{'problem':13s}{'solver':17s}{'rtol':>8s}{'error':>10s}{'time':>12s}")
    for r in result["rows"]:
        print(f"{r['problem']:13s}{r['solver']:17s}{r['rtol']:8.0e}{r['error']:10.1e}"
              f"{r['time_s'] * 1e3:10.3f} ms")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no transitions")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument("--plot", default=None, help="write the work-precision PNG here")
    a = parser.parse_args()
    sys.exit(main(quick=a.quick, as_json=a.json, plot_path=a.plot))
