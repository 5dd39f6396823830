"""Numerical stress test over the parameter ranges of issue #5 (`make stress`).

For each parameter set: `transitions` and `equilibrium` at λ0⁺ across 0.3–2.5 and within 1e-6 of
every transition, on both paths, each equilibrium both with the transitions given and as a first
call without them (the cheap location of `branches.locate_near`, which must agree). A call passes if it returns an equilibrium whose boundary
condition residual, re-integrated with Dopri8 at rtol 1e-13, is below 1e-8 — or raises a clear
one-line antherjax error. A NaN in a returned answer, any other exception, or a residual above
1e-8 is a failure.

Then "continuation never skips a branch" (`branch_check`): for parameter sets across the same
ranges, the case II branch of `continuation()` is compared, at a grid of λ0⁺ (and just inside the
opening, snap-through and fold), with every admissible case II solution (F ≥ 0, θ(1) ≤ 3π/2,
λ > 0, and x(s) ≥ 0 at 201 points along the wall: MODEL.md §3's "the wall does not cross the
symmetry line") found *independently* — Newton from a dense grid of (m0, F) starts, deduplicated. Each
such solution must lie on the diagram (a crossing of the branch at that λ0⁺, refined by Newton,
within 1e-7), else it is a failure; the number of branch crossings must equal the number found
(a diagram solution the scan missed is reported, not failed: the scan's grid is finite).

    .venv/bin/python benchmarks/stress.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import math
import sys
import time

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

import optimistix as optx

import antherjax as aj
from antherjax.analysis.family import clear_cache
from antherjax.model import rod
from antherjax.solvers import shooting
from antherjax.solvers.newton import newton_solve
from antherjax.solvers.numerics import integrate

BASE = dict(alpha=1000.0, beta=0.2, phi=5.0, x0=1 / 3, theta0=2 * math.pi / 3)
RANGES = {
    "alpha": [10.0, 100.0, 1e4, 1e6, 1e8],
    "beta": [1e-3, 0.05, 0.5, 1.0],
    "phi": [0.1, 1.0, 20.0, 50.0],
    "x0": [0.02, 0.1, 0.6, 0.9],
    "theta0": [math.pi / 2, 5 * math.pi / 6, math.pi],
}


@functools.partial(jax.jit, static_argnums=(5,))
def _end_state(p, m0, force, scale, _unused, formulation):
    term = diffrax.ODETerm(lambda s, u, a: rod.vector_field(s, u, a, formulation))
    y0 = jnp.stack([p[rod.X0], 0.0, rod.clamp_angle(p), m0])
    sol = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, 1.0, None, y0, args=(p, force, 0.0, scale),
        stepsize_controller=diffrax.PIDController(rtol=1e-13, atol=1e-13), max_steps=200_000,
    )
    return sol.ys[-1]


def bc_residual(eq) -> float:
    """Boundary-condition residual re-integrated with Dopri8 at rtol = atol = 1e-13."""
    if eq.case == "III":
        return 0.0
    p = jnp.asarray(eq.params.to_vector(float(eq.lambda_plus)))
    scale = float(eq.contact_s) if eq.case == "I" else 1.0
    end = np.asarray(_end_state(p, eq.moment_base, eq.contact_force, scale, 0, eq.params.formulation))
    if eq.case == "I":
        return float(max(abs(end[0]), abs(end[2] - 1.5 * math.pi), abs(end[3])))
    return float(max(abs(end[0]), abs(end[3])))


def parameter_sets(quick: bool):
    sets = [dict(BASE)]
    for name, values in RANGES.items():
        for v in (values[:: 2] if quick else values):
            sets.append({**BASE, name: v})
    return sets


def probe(overrides, lambdas, stats, failures):
    params = aj.AntherParams(**overrides)
    label = ", ".join(f"{k}={v:.4g}" for k, v in overrides.items() if BASE.get(k) != v) or "wild type"
    try:
        tr = aj.transitions(params)
    except aj.AntherError as err:
        stats["clear errors"] += 1
        stats.setdefault("examples", []).append(f"{label}: transitions: {err}")
        return
    except Exception as err:  # noqa: BLE001 - the point is to catch anything unexpected
        failures.append(f"{label}: transitions raised {type(err).__name__}: {err}")
        return
    events = [float(tr.opening), float(tr.snap_through), float(tr.fold)]
    near = [e + d for e in events if math.isfinite(e) for d in (-1e-6, 1e-6)]
    for lam, path in itertools.product(list(lambdas) + near, ("dehydration", "rehydration")):
        stats["calls"] += 1
        try:
            eq = aj.equilibrium(params, lam, path=path, transitions=tr)
        except aj.AntherError as err:
            stats["clear errors"] += 1
            stats.setdefault("examples", []).append(f"{label}, λ0⁺={lam:.7g} {path}: {err}")
            continue
        except Exception as err:  # noqa: BLE001
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: {type(err).__name__}: {err}")
            continue
        values = [float(eq.contact_force), float(eq.moment_base), float(eq.y_symmetry)]
        if not all(math.isfinite(v) for v in values):
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: NaN in a returned equilibrium")
            continue
        res = bc_residual(eq)
        stats["max residual"] = max(stats["max residual"], res)
        if res > 1e-8:
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: residual {res:.1e} (case {eq.case})")
        else:
            stats["passed"] += 1
            stats[f"case {eq.case}"] = stats.get(f"case {eq.case}", 0) + 1
        # The same call without the transitions, as a first call (nothing cached): the cheap
        # location (`branches.locate_near`) must choose the same case and state.
        clear_cache()
        stats["cheap calls"] = stats.get("cheap calls", 0) + 1
        try:
            cheap = aj.equilibrium(params, lam, path=path)
        except aj.AntherError as err:
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: without transitions: {err}")
            continue
        except Exception as err:  # noqa: BLE001
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: without transitions: "
                            f"{type(err).__name__}: {err}")
            continue
        gap = abs(float(cheap.contact_force) - values[0])
        if cheap.case != eq.case or not gap <= 1e-8 * max(1.0, abs(values[0])):
            failures.append(f"{label}, λ0⁺={lam:.7g} {path}: without transitions case "
                            f"{cheap.case} (F gap {gap:.1e}), with them case {eq.case}")


# ------------------------------------------------------------------ continuation never skips
#: Parameter sets for the branch check (issue #5 ranges; θ0 = π needs a narrow base to close).
BRANCH_SETS = [
    {},
    dict(alpha=10.0), dict(alpha=100.0), dict(alpha=1e4), dict(alpha=1e6), dict(alpha=1e8),
    dict(beta=1e-3), dict(beta=1.0),
    dict(phi=1.0), dict(phi=20.0), dict(phi=50.0),
    dict(x0=0.02), dict(x0=0.1), dict(x0=0.6), dict(x0=0.9),
    dict(theta0=math.pi / 2), dict(theta0=5 * math.pi / 6), dict(theta0=math.pi, x0=0.05),
    dict(phi=50.0, x0=0.02), dict(alpha=10.0, phi=50.0, x0=0.1),
]
_SCAN_NUMERICS = aj.Numerics(max_newton=25, max_steps=2048)


def scan_starts(n_m=15, n_f=12):
    """Dense grid of Newton starts (m0, F): m0 ∈ [-12, 4], F ∈ [0, 30] (denser near 0)."""
    m = np.linspace(-12.0, 4.0, n_m)
    f = np.concatenate([np.linspace(0.0, 6.0, n_f - n_f // 3), np.linspace(9.0, 30.0, n_f // 3)])
    mm, ff = np.meshgrid(m, f)
    return np.stack([mm.ravel(), ff.ravel()], axis=1)


@functools.partial(jax.jit, static_argnums=(2,))
def _newton_batch(starts, p, formulation):
    static = (formulation, _SCAN_NUMERICS)

    def one(u0):
        sol = newton_solve(lambda u, a: shooting.case_ii(u, a, static), u0, p,
                           tol=1e-10, max_steps=_SCAN_NUMERICS.max_newton)
        return sol.value, sol.aux, sol.result == optx.RESULTS.successful

    return jax.lax.map(one, starts)


@functools.partial(jax.jit, static_argnums=(2,))
def _min_x(u, p, formulation):
    """Smallest x at 201 points along the wall (s = 0 … 1)."""
    ys, ok, _ = integrate(shooting.initial_state(p, u[0]), p, u[1], 0.0, 1.0,
                          formulation=formulation, numerics=_SCAN_NUMERICS,
                          ts=jnp.linspace(0.0, 1.0, 201))
    return jnp.where(ok, jnp.min(ys[:, 0]), -jnp.inf)


def _admissible(p, u, end, formulation):
    alpha, beta, lam_minus, lam_plus = (float(p[i]) for i in (rod.ALPHA, rod.BETA,
                                                              rod.LAMBDA_MINUS, rod.LAMBDA_PLUS))
    if not (u[1] >= -1e-8 and end[2] <= 1.5 * math.pi + 1e-8
            and u[1] < alpha * (lam_minus + beta * lam_plus)):
        return False
    # The high-force "buckled" solutions that pass the tests above cross x = 0 inside the wall.
    return float(_min_x(jnp.asarray(u), p, formulation)) >= -1e-8


def _dedupe(sols, tol=1e-7):
    out = []
    for u in sols:
        if not any(np.max(np.abs(u - v)) < tol for v in out):
            out.append(u)
    return out


def independent_case_ii(params, lam, starts):
    """Every admissible case II solution found by Newton from each of `starts` at λ0⁺ = lam."""
    p = jnp.asarray(params.to_vector(lam))
    us, ends, ok = (np.asarray(a) for a in _newton_batch(jnp.asarray(starts), p, params.formulation))
    good = [u for u, e, k in zip(us, ends, ok) if k and np.all(np.isfinite(u)) and _admissible(p, u, e, params.formulation)]
    return _dedupe(good)


def diagram_case_ii(diagram, params, lam):
    """The case II solutions of the diagram at λ0⁺ = lam: one per crossing, refined by Newton."""
    b = diagram.branches["II"]
    lp, m0, force = b.lambda_plus, b.moment_base, b.contact_force
    d = lp - lam
    idx = np.nonzero((d[:-1] * d[1:] <= 0) & (d[:-1] != d[1:]))[0]
    guesses = []
    for i in idx:
        w = d[i] / (d[i] - d[i + 1])
        guesses.append([m0[i] + w * (m0[i + 1] - m0[i]), force[i] + w * (force[i + 1] - force[i])])
    if not guesses:
        return 0, []
    p = jnp.asarray(params.to_vector(lam))
    us, _, ok = (np.asarray(a) for a in _newton_batch(jnp.asarray(guesses), p, params.formulation))
    refined = [u for u, k, g in zip(us, ok, guesses) if k and np.max(np.abs(u - g)) < 0.05 * (1 + np.max(np.abs(g)))]
    return len(idx), _dedupe(refined)


def branch_check(overrides, n_lambda=10, starts=None):
    """Compare `continuation()` with an independent count of case II solutions (module doc).

    Returns a dict: `status` ("ok", "skipped: ..." for a documented clear error, or "FAILED"),
    `lambdas`, and per λ0⁺ the diagram's crossings and the independent count; `failures` and
    `scan_missed` list the discrepancies.
    """
    params = aj.AntherParams(**{**BASE, **overrides})
    starts = scan_starts() if starts is None else starts
    try:
        tr = aj.transitions(params)
        opening, snap, fold = float(tr.opening), float(tr.snap_through), float(tr.fold)
        top = max(snap, fold)
        span = top - opening
        hi, lo = max(1.9, top + 0.2 * span), min(0.56, opening - 0.2 * span)
        diagram = aj.continuation(params, lambda_range=(hi, lo), transitions=tr)
    except aj.AntherError as err:
        return dict(status=f"skipped: {err}", overrides=overrides)
    lambdas = list(np.linspace(opening - 0.1 * span, top + 0.1 * span, n_lambda))
    lambdas += [opening + 1e-3 * span, snap - 1e-3 * span, snap + 1e-3 * span,
                fold - 1e-3 * span, fold + 1e-3 * span]
    rows, failures, missed = [], [], []
    for lam in sorted(lambdas):
        found = independent_case_ii(params, lam, starts)
        crossings, on_diagram = diagram_case_ii(diagram, params, lam)
        for u in found:
            if not any(np.max(np.abs(u - v)) < 1e-7 for v in on_diagram):
                failures.append(f"λ0⁺={lam:.6g}: case II solution m0={u[0]:.6g}, F={u[1]:.6g} "
                                "is on no diagram branch")
        for v in on_diagram:
            if not any(np.max(np.abs(u - v)) < 1e-7 for u in found):
                missed.append(f"λ0⁺={lam:.6g}: m0={v[0]:.6g}, F={v[1]:.6g}")
        if len(found) > crossings:
            failures.append(f"λ0⁺={lam:.6g}: {len(found)} case II solutions, {crossings} crossings")
        rows.append((float(lam), crossings, len(found)))
    return dict(status="FAILED" if failures else "ok", overrides=overrides, rows=rows,
                failures=failures, scan_missed=missed,
                events=(opening, snap, fold), points=diagram.n_points)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    lambdas = np.linspace(0.3, 2.5, 6 if args.quick else 12)
    stats = {"calls": 0, "passed": 0, "clear errors": 0, "max residual": 0.0}
    failures = []
    start = time.perf_counter()
    for overrides in parameter_sets(args.quick):
        probe(overrides, lambdas, stats, failures)
        print(f"  done {overrides}  ({time.perf_counter() - start:.0f} s, {len(failures)} failures)",
              file=sys.stderr)
    # Continuation never skips a branch.
    branch_sets = BRANCH_SETS[::3] if args.quick else BRANCH_SETS
    checks = []
    for overrides in branch_sets:
        check = branch_check(overrides, n_lambda=6 if args.quick else 10)
        checks.append(check)
        failures += [f"branch check {overrides}: {f}" for f in check.get("failures", [])]
        print(f"  branch check {overrides}: {check['status'][:70]} "
              f"({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    stats["branch checks"] = {
        "sets": len(checks),
        "ok": sum(c["status"] == "ok" for c in checks),
        "skipped": sum(c["status"].startswith("skipped") for c in checks),
        "lambda values": sum(len(c.get("rows", [])) for c in checks),
        "solutions matched": sum(r[2] for c in checks for r in c.get("rows", [])),
        "scan missed": sum(len(c.get("scan_missed", [])) for c in checks),
    }
    stats["failures"] = failures
    stats["seconds"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(stats, indent=2))
    else:
        for key, value in stats.items():
            if key not in ("failures", "examples", "branch checks"):
                print(f"{key:15s} {value}")
        print("branch checks  ", stats["branch checks"])
        for line in stats.get("examples", [])[:20]:
            print("  clear error:", line)
        for line in failures:
            print("  FAILURE:", line)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
