"""The public calls a user makes, timed end to end beside their SciPy peers in the same run.

Rows (wild type unless said; medians of warm calls):

- `aj.equilibrium(params, lam)`, same parameters, a new λ0⁺ each call (the family is cached
  after the second call), against SciPy shooting (solve_ivp DOP853 rtol 1e-10 + fsolve) and
  SciPy `solve_bvp` (tol 1e-8) on the same wall at λ0⁺ = 1.6;
- `aj.equilibrium(new_params, 1.6)`, a new parameter set each call (Φ moved by ~1e-6: nothing
  cached), against the same `solve_bvp`;
- `jax.grad` of F through the public call (jitted), against the jitted forward call;
- `aj.transitions(new_params)`;
- `aj.equilibria(params, lambdas)` per point: 64 λ0⁺ across all three cases, and 64 in case II
  only and in case I only.

    .venv/bin/python benchmarks/bench_public.py [--quick] [--json]

The ratios are printed, not asserted: they depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np

from timing import median_time  # noqa: I001  (puts tests/ on sys.path for peers)

import peers

import antherjax as aj

LAM = 1.6
GUESS = (-1.2, 1.4)


def _new_params(rng):
    return aj.AntherParams.lily(phi=5.0 + 1e-6 * rng.random())


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    n_fast, n_slow, n_peer = (30, 10, 5) if args.quick else (200, 30, 20)
    rng = np.random.default_rng(0)
    lily = aj.AntherParams.lily()
    prm = peers.params()

    def block(eq):
        return float(eq.contact_force)

    rows = {}

    def row(key, label, fn, n, warmup=3):
        t, _ = median_time(fn, n, warmup=warmup)
        rows[key] = dict(label=label, time_s=t, runs=n)
        return t

    aj.equilibrium(lily, LAM)
    aj.equilibrium(lily, LAM)  # the second call caches the family
    row("eq_same", "aj.equilibrium(params, new λ0⁺), same params",
        lambda: block(aj.equilibrium(lily, LAM + 1e-3 * rng.random())), n_fast)
    row("eq_new", "aj.equilibrium(new params, 1.6)",
        lambda: block(aj.equilibrium(_new_params(rng), LAM)), n_slow)
    row("eq_new_case_i", "aj.equilibrium(new params, 1.9) (case I)",
        lambda: block(aj.equilibrium(_new_params(rng), 1.9)), n_slow)
    row("scipy_shoot", "SciPy solve_ivp DOP853 1e-10 + fsolve",
        lambda: peers.shoot_case_ii(prm, LAM, GUESS, rtol=1e-10), n_peer, warmup=1)
    row("scipy_bvp", "SciPy solve_bvp tol 1e-8",
        lambda: peers.bvp_case_ii(prm, LAM, GUESS, tol=1e-8), n_peer, warmup=1)

    def force(phi):
        return aj.equilibrium(aj.AntherParams.lily(phi=phi), LAM).contact_force

    fwd = jax.jit(force)
    grad = jax.jit(jax.grad(force))
    row("jit_fwd", "jax.jit(F of equilibrium(lily(phi)))",
        lambda: float(fwd(5.0 + 1e-6 * rng.random())), n_slow)
    row("jit_grad", "jax.jit(jax.grad(F of equilibrium(lily(phi))))",
        lambda: float(grad(5.0 + 1e-6 * rng.random())), n_slow)
    row("transitions", "aj.transitions(new params)",
        lambda: float(aj.transitions(_new_params(rng)).fold), n_slow)
    lams = np.linspace(0.6, 2.5, 64)
    t_batch = row("equilibria", "aj.equilibria(params, 64 λ0⁺), per point",
                  lambda: float(aj.equilibria(lily, lams).contact_force[0]), max(n_slow // 3, 3))
    rows["equilibria"]["time_s"] = t_batch / lams.size
    for key, (lo, hi, case) in {"equilibria_ii": (1.41, 1.67, "II"),
                                "equilibria_i": (1.70, 2.30, "I")}.items():
        sweep = np.linspace(lo, hi, 64)
        t_sweep = row(key, f"aj.equilibria(params, 64 λ0⁺, all case {case}), per point",
                      lambda s=sweep: float(aj.equilibria(lily, s).contact_force[0]),
                      max(n_slow // 3, 3))
        rows[key]["time_s"] = t_sweep / sweep.size

    t = {k: r["time_s"] for k, r in rows.items()}
    ratios = {
        "eq_same vs scipy shooting": t["scipy_shoot"] / t["eq_same"],
        "eq_same vs solve_bvp": t["scipy_bvp"] / t["eq_same"],
        "eq_new vs solve_bvp": t["scipy_bvp"] / t["eq_new"],
        "grad / forward": t["jit_grad"] / t["jit_fwd"],
    }
    out = dict(device=str(jax.devices()[0]), rows=rows, ratios=ratios)
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    print(f"device {out['device']}")
    for r in rows.values():
        s = r["time_s"]
        print(f"  {r['label']:55s} {s * 1e3:9.3f} ms")
    for k, v in ratios.items():
        print(f"  {k:55s} {v:9.2f}x")
    return out


if __name__ == "__main__":
    main()
