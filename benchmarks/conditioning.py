"""Conditioning of single against multiple shooting (issue #5): where does single shooting degrade?

For α ∈ {10, 1e2, 1e3, 1e4, 1e6, 1e8} and three wall geometries (the wild type; a long, tightly
curled wall x0 = 0.02, Φ = 50; a wall clamped nearly flat outwards, θ0 = π, x0 = 0.05) the
equilibria at four points of the closed family are solved by single shooting
(`antherjax.solvers.shooting`, Dopri5 at 1e-11) and by multiple shooting (`antherjax.solvers.multishoot`, K = 8):

- `mid`: stable case II, 60 % of the way from the opening to the snap-through;
- `tangency`: case II at the snap-through, θ(1) = 3π/2 (the most curled case II wall, largest F);
- `case I`: case I just above the snap-through (s_c ≈ 0.99, the longest loaded wall);
- `fold`: stable case II 1e-4 below the fold, where ∂(x(1), m(1))/∂(m0, F) is singular by
  construction.

Columns: 2-norm condition numbers of the column-scaled single (`κ_single`) and multiple
(`κ_multi`) shooting Jacobians, `κ(Φ)` of the wall's state-transition matrix (the integration's
own conditioning; per segment `κ(Φ_k)`), σ_min of the scaled single-shooting Jacobian, the error
in the shooting unknowns against a Dopri8 rtol 1e-13 reference and the boundary residual
re-integrated at 1e-13, Newton iterations from a guess 5 % off, and the fraction of a 5 × 5
grid of starts from which Newton reaches the solution (`basin`, 5 × 5: m0 ± (2|m0| + 1),
F ∈ [0, 3F + 1]). Then rows *outside* the model
(case II continued past the tangency, where the wall has crossed the symmetry line), the only
place where κ(Φ) grows large. Timings: warm medians of one Newton solve.

    .venv/bin/python benchmarks/conditioning.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

import antherjax as aj
from antherjax.solvers import multishoot as ms
from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.newton import newton_solve
from antherjax.solvers.numerics import DEFAULT, Numerics

ALPHAS = [10.0, 1e2, 1e3, 1e4, 1e6, 1e8]
GEOMETRIES = {
    "wild type": dict(beta=0.2, phi=5.0, x0=1 / 3, theta0=2 * math.pi / 3),
    "curled x0=0.02 Φ=50": dict(beta=0.2, phi=50.0, x0=0.02, theta0=2 * math.pi / 3),
    "flat clamp θ0=π x0=0.05": dict(beta=0.2, phi=5.0, x0=0.05, theta0=math.pi),
}
SEGMENTS = 8
REFERENCE = Numerics(solver="dopri8", rtol=1e-13, atol=1e-13, newton_tol=1e-11, max_steps=100_000)
STATIC = ("thin", DEFAULT)


def _fn(case):
    return shooting.case_ii if case == "II" else shooting.case_i


@jax.jit
def _single_ii(u0, p):
    sol = newton_solve(lambda u, a: shooting.case_ii(u, a, STATIC), u0, p,
                       tol=DEFAULT.newton_tol, max_steps=DEFAULT.max_newton)
    return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


@jax.jit
def _single_i(u0, p):
    sol = newton_solve(lambda u, a: shooting.case_i(u, a, STATIC), u0, p,
                       tol=DEFAULT.newton_tol, max_steps=DEFAULT.max_newton)
    return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


def single(case, u0, p):
    return (_single_ii if case == "II" else _single_i)(jnp.asarray(u0), p)


def multiple(case, u0, p, segments=SEGMENTS, vectorise=True):
    u, res, _, conv, it = ms.solve_from_guess(jnp.asarray(u0), p, STATIC, case, segments, vectorise)
    return u[: len(u0)], conv, it


def reference(case, u, p):
    fn = _fn(case)
    v, _, _, conv = implicit_root(fn, ("thin", REFERENCE), jnp.asarray(u), p)
    return np.asarray(v), bool(conv)


def bc_residual(case, u, p):
    res, _ = _fn(case)(jnp.asarray(u), p, ("thin", REFERENCE))
    return float(np.max(np.abs(np.asarray(res))))


def median_ms(fn, repeats=15):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def basin(case, u, p, n=5):
    """Fraction of an n × n grid of (m0, F) starts (s_c kept) reaching `u` (single, multiple)."""
    m_grid = np.linspace(u[0] - 2 * abs(u[0]) - 1, u[0] + 2 * abs(u[0]) + 1, n)
    f_grid = np.linspace(0.0, 3 * abs(u[1]) + 1, n)
    hits = np.zeros(2)
    for m in m_grid:
        for f in f_grid:
            u0 = np.array([m, f, *u[2:]])
            for j, solve in enumerate((single, multiple)):
                v, ok, _ = solve(case, u0, p)
                hits[j] += bool(ok) and float(np.max(np.abs(np.asarray(v) - u))) < 1e-7
    return hits / n**2


def points(params, tr):
    opening, snap, fold = float(tr.opening), float(tr.snap_through), float(tr.fold)
    b = tr.branches
    out = {}
    lam = opening + 0.6 * (snap - opening)
    eq = aj.equilibrium(params, lam, transitions=tr)
    out["mid"] = ("II", lam, np.array([float(eq.moment_base), float(eq.contact_force)]))
    t = np.asarray(b.case_ii[-1])
    out["tangency"] = ("II", float(t[2]), t[:2])
    eq = aj.equilibrium(params, snap + 0.05 * (fold - snap), transitions=tr)
    if eq.case == "I":
        out["case I"] = ("I", float(eq.lambda_plus), np.array(
            [float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)]))
    if bool(b.has_fold):
        eq = aj.equilibrium(params, fold - 1e-4, path="rehydration", transitions=tr)
        out["fold"] = ("II", fold - 1e-4, np.array([float(eq.moment_base), float(eq.contact_force)]))
    return out


def measure(params, case, lam, u, *, grid: bool, timing: bool):
    p = jnp.asarray(params.to_vector(lam))
    u_ref, ok_ref = reference(case, u, p)
    cond = ms.shooting_conditioning(params, lam, u_ref, case=case, segments=SEGMENTS)
    guess = u_ref * np.array([1.05, 0.95, 1.0][: len(u)])
    vs, ok_s, it_s = single(case, guess, p)
    vm, ok_m, it_m = multiple(case, guess, p)
    row = dict(
        case=case, lambda_plus=lam, contact_force=float(u_ref[1]),
        k_single=cond["single"], k_multi=cond["multiple"], k_transfer=cond["transfer"],
        k_segment=cond["transfer_segment"], sigma_min=cond["sigma_min_single"],
        err_single=float(np.max(np.abs(np.asarray(vs) - u_ref))) if bool(ok_s) else float("nan"),
        err_multi=float(np.max(np.abs(np.asarray(vm) - u_ref))) if bool(ok_m) else float("nan"),
        # the perturbed-guess solve converged, but to another root (e.g. across the fold)
        other_root=[bool(ok) and float(np.max(np.abs(np.asarray(v) - u_ref))) > 1e-6
                    for v, ok in ((vs, ok_s), (vm, ok_m))],
        bc_single=bc_residual(case, vs, p), bc_multi=bc_residual(case, vm, p),
        it_single=int(it_s) if bool(ok_s) else -1, it_multi=int(it_m) if bool(ok_m) else -1,
        reference_ok=ok_ref,
    )
    if grid:
        row["basin_single"], row["basin_multi"] = (float(x) for x in basin(case, u_ref, p))
    if timing:
        g = jnp.asarray(guess)
        row["ms_single"] = median_ms(lambda: single(case, g, p)[0])
        row["ms_multi_vmap"] = median_ms(lambda: multiple(case, g, p)[0])
        row["ms_multi_seq"] = median_ms(lambda: multiple(case, g, p, vectorise=False)[0])
    return row


def beyond_tangency(params, tip_angles):
    """Case II continued past θ(1) = 3π/2 (outside the model: the wall crosses x = 0)."""
    tr = aj.transitions(params)
    p = jnp.asarray(params.to_vector(1.0))
    numerics = Numerics(max_steps=100_000)
    solve = jax.jit(lambda g, q: implicit_root(shooting.case_ii_at_tip_angle, ("thin", numerics), g, q))
    th = np.linspace(float(tr.branches.opening_tip_angle), max(tip_angles), 400)
    prev = prevprev = np.array([0.0, 0.0, float(tr.opening)])
    rows, targets = [], sorted(tip_angles)
    for j, t in enumerate(th[1:]):
        u, _, _, conv = solve(jnp.asarray(2 * prev - prevprev if j else prev),
                              jnp.concatenate([p, jnp.array([t])]))
        if float(conv) < 1:
            break
        prevprev, prev = prev, np.asarray(u)
        while targets and t >= targets[0] - 1e-12:
            targets.pop(0)
            lam = float(prev[2])
            row = measure(params, "II", lam, prev[:2], grid=False, timing=False)
            row["tip_angle_over_pi"] = t / math.pi
            rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="α ∈ {10, 1e3, 1e8} only, no basins")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    alphas = [10.0, 1e3, 1e8] if args.quick else ALPHAS
    rows = []
    start = time.perf_counter()
    for (gname, geom) in GEOMETRIES.items():
        for alpha in alphas:
            params = aj.AntherParams(alpha=alpha, **geom)
            try:
                tr = aj.transitions(params)
            except aj.AntherError as err:
                rows.append(dict(geometry=gname, alpha=alpha, error=str(err)))
                continue
            for name, (case, lam, u) in points(params, tr).items():
                row = measure(params, case, lam, u, grid=(name in ("mid", "tangency")) and not args.quick,
                              timing=(name in ("mid", "tangency")) and alpha == 1e3)
                rows.append(dict(geometry=gname, alpha=alpha, point=name, **row))
            print(f"  {gname}, α={alpha:g} ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    outside = beyond_tangency(aj.AntherParams.lily(), [2.45 * math.pi, 4.49 * math.pi])
    for row in outside:
        rows.append(dict(geometry="wild type, past the tangency", alpha=1e3,
                         point=f"θ(1)={row['tip_angle_over_pi']:.2f}π", **row))
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    head = ("geometry", "α", "point", "F", "κ_single", "κ_multi", "κ(Φ)", "κ(Φ_k)", "σ_min",
            "err s/m", "bc s/m", "iters s/m", "basin s/m")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        if "error" in r:
            print(f"| {r['geometry']} | {r['alpha']:g} | — | {r['error'][:60]} |")
            continue
        basin_txt = (f"{r['basin_single']:.2f}/{r['basin_multi']:.2f}" if "basin_single" in r else "")
        its = [("other" if o else str(i)) for i, o in zip((r["it_single"], r["it_multi"]), r["other_root"])]
        errs = [("—" if o else f"{e:.1e}") for e, o in zip((r["err_single"], r["err_multi"]), r["other_root"])]
        print(f"| {r['geometry']} | {r['alpha']:g} | {r['point']} | {r['contact_force']:.3g} | "
              f"{r['k_single']:.3g} | {r['k_multi']:.3g} | {r['k_transfer']:.3g} | "
              f"{r['k_segment']:.3g} | {r['sigma_min']:.2g} | "
              f"{errs[0]}/{errs[1]} | {r['bc_single']:.1e}/{r['bc_multi']:.1e} | "
              f"{its[0]}/{its[1]} | {basin_txt} |")
    for r in rows:
        if "ms_single" in r:
            print(f"timing {r['geometry']} α={r['alpha']:g} {r['point']}: single {r['ms_single']:.2f} ms, "
                  f"multiple K={SEGMENTS} vmap {r['ms_multi_vmap']:.2f} ms, "
                  f"sequential {r['ms_multi_seq']:.2f} ms")
    print(f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
