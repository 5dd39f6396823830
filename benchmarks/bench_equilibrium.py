"""Work-precision of one case II equilibrium (wild type, λ0⁺ = 1.6): antherjax vs SciPy.

All rows solve the same equations (MODEL.md §2–3, thin formulation) in the same process:

  a. antherjax: one jitted Newton shooting solve (`implicit_root(shooting.case_ii, ...)`)
     from the guess (m0, F) = (−1.2, 1.4), warm;
  b. antherjax: `aj.equilibrium(p, 1.6, transitions=tr)` (branches already located), warm;
  c. antherjax: `aj.equilibrium(p, 1.6)` (also locates the closed branches), warm;
  d. SciPy shooting peer: solve_ivp DOP853 rtol = atol = 1e-10 + fsolve, same guess;
  e. SciPy solve_bvp peer (tol 1e-8), crude arc profile from the same guess.

For each: median wall time, the boundary-condition residual max(|x(1)|, |m(1)|) after
re-integrating the returned (m0, F) with solve_ivp DOP853 at rtol = atol = 1e-13, and the
error in (m0, F) against a tight reference (DOP853 rtol = atol = 1e-13 shooting).

    .venv/bin/python benchmarks/bench_equilibrium.py [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

import antherjax as aj
from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.numerics import DEFAULT
from antherjax.analysis.transitions import transitions

from timing import median_time  # noqa: I001  (puts tests/ on sys.path for peers)

import peers

LAM = 1.6
GUESS = (-1.2, 1.4)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON object")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    n_jax, n_full, n_scipy = (50, 10, 5) if args.quick else (300, 50, 25)

    params = aj.AntherParams.lily()
    prm = peers.params()
    pvec = params.to_vector(LAM)

    # Tight reference (independent of antherjax).
    ref = peers.shoot_case_ii(prm, LAM, GUESS, rtol=1e-13, xtol=1e-15)
    ref_u = np.array([ref["m0"], ref["F"]])

    solve_ii = jax.jit(lambda u0, pv: implicit_root(shooting.case_ii, ("thin", DEFAULT), u0, pv))
    u0 = jnp.array(GUESS)
    tr = transitions(params)

    def run_a():
        # One transfer of the whole result: indexing a device array dispatches a JAX op.
        u, end, res, ok = jax.device_get(solve_ii(u0, pvec))
        return float(u[0]), float(u[1]), bool(ok)

    def eq_tuple(eq):
        jax.block_until_ready(eq.moment_base)
        return float(eq.moment_base), float(eq.contact_force), eq.converged

    def run_b():
        return eq_tuple(aj.equilibrium(params, LAM, transitions=tr))

    def run_c():
        return eq_tuple(aj.equilibrium(params, LAM))

    def run_d():
        r = peers.shoot_case_ii(prm, LAM, GUESS, rtol=1e-10)
        return r["m0"], r["F"], r["success"]

    def run_e():
        r = peers.bvp_case_ii(prm, LAM, GUESS, tol=1e-8)
        return r["m0"], r["F"], r["success"]

    cases = [
        ("a", "antherjax implicit_root (jit, Newton from guess)", run_a, n_jax),
        ("b", "antherjax equilibrium(transitions=tr)", run_b, n_jax),
        ("c", "antherjax equilibrium (locates branches)", run_c, n_full),
        ("d", "scipy solve_ivp DOP853 1e-10 + fsolve", run_d, n_scipy),
        ("e", "scipy solve_bvp tol 1e-8", run_e, n_scipy),
    ]
    rows = {}
    for key, label, fn, n in cases:
        t, (m0, force, ok) = median_time(fn, n, warmup=10)
        rows[key] = dict(
            label=label,
            runs=n,
            time_s=t,
            converged=bool(ok),
            m0=m0,
            F=force,
            bc_residual=peers.bc_residual(prm, LAM, m0, force, rtol=1e-13),
            err_m0=abs(m0 - ref_u[0]),
            err_F=abs(force - ref_u[1]),
        )
    speedup = {
        "a_over_d": rows["d"]["time_s"] / rows["a"]["time_s"],
        "b_over_d": rows["d"]["time_s"] / rows["b"]["time_s"],
    }
    out = dict(
        lambda_plus=LAM,
        guess=list(GUESS),
        reference=dict(m0=float(ref_u[0]), F=float(ref_u[1]),
                       bc_residual=peers.bc_residual(prm, LAM, *ref_u, rtol=1e-13)),
        device=str(jax.devices()[0]),
        rows=rows,
        speedup=speedup,
    )
    if args.json:
        print(json.dumps(out, indent=2))
        return out

    print(f"Case II, wild type, lambda_plus = {LAM}, guess (m0, F) = {GUESS}, "
          f"device {out['device']}")
    print(f"reference (DOP853 rtol 1e-13): m0 = {ref_u[0]:.13f}, F = {ref_u[1]:.13f}")
    head = f"{'':2}{'method':50}{'runs':>5}{'median':>11}{'BC resid':>10}{'|dm0|':>10}{'|dF|':>10}"
    print(head)
    print("-" * len(head))
    for key, r in rows.items():
        t = r["time_s"]
        ts = f"{t * 1e3:8.3f} ms" if t >= 1e-3 else f"{t * 1e6:8.1f} us"
        flag = "" if r["converged"] else "  (NOT CONVERGED)"
        print(f"{key:2}{r['label']:50}{r['runs']:5d}{ts:>11}{r['bc_residual']:10.1e}"
              f"{r['err_m0']:10.1e}{r['err_F']:10.1e}{flag}")
    print(f"speed-up over (d): (a) x{speedup['a_over_d']:.1f}, (b) x{speedup['b_over_d']:.1f}")
    return out


if __name__ == "__main__":
    main()
