"""Numerical stress test over the parameter ranges of issue #5 (`make stress`).

For each parameter set: `transitions` and `equilibrium` at λ0⁺ across 0.3–2.5 and within 1e-6 of
every transition, on both paths. A call passes if it returns an equilibrium whose boundary
condition residual, re-integrated with Dopri8 at rtol 1e-13, is below 1e-8 — or raises a clear
one-line antherjax error. A NaN in a returned answer, any other exception, or a residual above
1e-8 is a failure.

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

import antherjax as aj
from antherjax import rod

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
    stats["failures"] = failures
    stats["seconds"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(stats, indent=2))
    else:
        for key, value in stats.items():
            if key not in ("failures", "examples"):
                print(f"{key:15s} {value}")
        for line in stats.get("examples", [])[:20]:
            print("  clear error:", line)
        for line in failures:
            print("  FAILURE:", line)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
