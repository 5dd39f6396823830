"""Transitions of a new parameter set, and sweep throughput: each variant beside the peer.

Variants of locating (opening, snap-through, fold, release) for one parameter set, each a
jitted `transitions_of_vector` on a parameter set it has not seen (Φ moved each call), warm:

- `adaptive` — the robust path: 16 + 12 branch samples with adaptive Dopri5 (1e-8) guesses,
  Newton on the augmented tangency and fold systems at Dopri8 1e-10 (`fast=False`; the
  implementation before the fixed-step samples, and the fallback of the others);
- `adaptive, n2 = 8, n1 = 2` — fewer adaptive samples (the fold is still refined by its
  augmented solve from the parabola through the samples);
- `fixed-step` — the default: the same samples solved with RK4 at 32 equal steps, the tangency
  refined by one Newton solve, the fold located on the fixed-step branch and corrected once,
  every check passed or the adaptive path taken (`branches.locate_fast`);
- `fixed-step, no case I` — the same without the case I samples (what a sweep computes);
- `aj.transitions(new_params)` — the public call end to end (host overhead included).

Sweeps of `--n` sets through `aj.sweep(quantity="transitions")`: `lax.map` one set at a time
(the default), `lax.map` in chunks of 8 (vmapped inside: every conditional runs both ways),
`vmap`, and a Python loop of `aj.transitions`.

Peer, in the same run: one SciPy `solve_bvp` case II equilibrium (tol 1e-8, wild type,
λ0⁺ = 1.6). Accuracy: the largest |Δλ0⁺| of the fixed-step variants against `adaptive` at the
default numerics over ~30 parameter sets across the stress and test ranges (hysteresis and
none, wide locules whose release comes first, walls that never close, the offset formulation),
and how many of them fell back to the adaptive path.

    .venv/bin/python benchmarks/bench_transitions.py [--quick] [--n 64] [--json]

Timings are medians over calls interleaved across the variants (a shared machine is noisy); the
ratios are printed, not asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from timing import median_time  # noqa: I001  (puts tests/ on sys.path for peers)

import peers

import antherjax as aj
from antherjax.analysis.branches import locate, locate_fast
from antherjax.analysis.sweep import sweep
from antherjax.analysis.transitions import transitions_of_vector
from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.numerics import GUESS_NUMERICS, TRANSITIONS_DEFAULT

from stress import BASE, RANGES  # the stress run's one-at-a-time moves

KEYS = ("opening", "snap_through", "fold", "release")


def accuracy_sets():
    """~30 named parameter sets across the design ranges."""
    out = [("lily", aj.AntherParams.lily()), ("mutant", aj.AntherParams.mutant()),
           ("lily offset", aj.AntherParams.lily(formulation="offset")),
           ("mutant offset", aj.AntherParams.mutant(formulation="offset"))]
    for name, values in RANGES.items():
        out += [(f"{name}={v:g}", aj.AntherParams(**{**BASE, name: v})) for v in values]
    rng = np.random.default_rng(3)
    for i in range(8):
        d = {"beta": rng.uniform(0.1, 0.4), "phi": rng.uniform(2, 12),
             "theta0": rng.uniform(1.9, 2.4), "x0": rng.uniform(0.2, 0.7)}
        out.append((f"random {i}", aj.AntherParams(**d, formulation="offset" if i % 4 == 3
                                                   else "thin")))
    return out


def _adaptive_fewer(p, static):
    # Fewer adaptive samples; the fold by its augmented solve (the variant of issue 14).
    b = locate(p, static, 8, 2, guesses=GUESS_NUMERICS, refine=False)
    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
    u_tan = implicit_root(shooting.case_ii_at_tip_angle, static, b.case_ii[-1], q_tan)[0]
    fold = jax.lax.cond(b.has_fold,
                        lambda: implicit_root(shooting.case_ii_fold, static, b.fold, p)[0][2],
                        lambda: u_tan[2])
    return jnp.stack([b.opening, u_tan[2], fold, b.release])


def _values(tr):
    return jnp.stack([tr.opening, tr.snap_through, tr.fold, tr.release])


def _interleaved(fns, args_list, rounds):
    """Median ms of each of `fns` over `rounds` passes through `args_list`, interleaved."""
    for f in fns.values():
        jax.block_until_ready(f(args_list[0]))
    times = {k: [] for k in fns}
    for _ in range(rounds):
        for a in args_list:
            for k, f in fns.items():
                t0 = time.perf_counter()
                jax.block_until_ready(f(a))
                times[k].append(time.perf_counter() - t0)
    return {k: 1e3 * statistics.median(v) for k, v in times.items()}


def _peer_ms(n):
    prm = peers.params()
    t, r = median_time(lambda: peers.bvp_case_ii(prm, 1.6, (-1.2, 1.4), tol=1e-8), n)
    assert r["success"]
    return 1e3 * t


def _accuracy(static_of):
    fast = jax.jit(lambda p, static: transitions_of_vector(p, static), static_argnums=1)
    sweepish = jax.jit(lambda p, static: transitions_of_vector(p, static, case_i=False),
                       static_argnums=1)
    ref = jax.jit(lambda p, static: transitions_of_vector(p, static, fast=False),
                  static_argnums=1)
    trusted = jax.jit(lambda p, static: locate_fast(p, static)[1], static_argnums=1)
    worst, worst_name, fallbacks, flags = 0.0, "", [], 0
    for name, params in accuracy_sets():
        p, static = jnp.asarray(params.to_vector(0.0)), static_of(params)
        r = ref(p, static)
        for tr in (fast(p, static), sweepish(p, static)):
            a, b = np.asarray(_values(tr)), np.asarray(_values(r))
            both = np.isfinite(a) & np.isfinite(b)
            same_kind = np.all((np.isnan(a) == np.isnan(b)) & (np.isinf(a) == np.isinf(b)))
            diff = float(np.max(np.abs(a[both] - b[both]), initial=0.0)) if same_kind else math.inf
            if diff > worst:
                worst, worst_name = diff, name
            flags += int(bool(tr.converged) != bool(r.converged) or int(tr.reason) != int(r.reason)
                         or bool(tr.hysteresis) != bool(r.hysteresis))
        if not bool(trusted(p, static)):
            fallbacks.append(name)
    return {"sets": len(accuracy_sets()), "max_abs_dlambda": worst, "worst_set": worst_name,
            "flag_mismatches": flags, "fallbacks": fallbacks}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and sets")
    ap.add_argument("--n", type=int, default=None, help="parameter sets per sweep")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    rounds, n_peer = (2, 5) if args.quick else (5, 15)
    n_sweep = args.n or (16 if args.quick else 64)
    static = ("thin", TRANSITIONS_DEFAULT)
    rng = np.random.default_rng(0)
    news = [jnp.asarray(aj.AntherParams.lily(phi=4.5 + rng.random(), beta=0.15 + 0.1 * rng.random())
                        .to_vector(0.0)) for _ in range(8)]

    variants = {
        "adaptive (before; the fallback)": jax.jit(
            lambda p: _values(transitions_of_vector(p, static, fast=False))),
        "adaptive, n2 = 8, n1 = 2": jax.jit(lambda p: _adaptive_fewer(p, static)),
        "fixed-step (default)": jax.jit(lambda p: _values(transitions_of_vector(p, static))),
        "fixed-step, no case I (sweep)": jax.jit(
            lambda p: _values(transitions_of_vector(p, static, case_i=False))),
    }
    public = {"aj.transitions(new_params)": lambda p: aj.transitions(
        aj.AntherParams(*[float(v) for v in np.asarray(p)[:7]])).fold}
    peer_before = _peer_ms(n_peer)
    rows = _interleaved({**variants, **public}, news, rounds)
    peer_after = _peer_ms(n_peer)
    peer = statistics.median([peer_before, peer_after])

    print(f"SciPy solve_bvp equilibrium (tol 1e-8), the peer: {peer:.2f} ms "
          f"(before {peer_before:.2f}, after {peer_after:.2f})")
    print("one new parameter set, warm:")
    for k, ms in rows.items():
        print(f"  {k:36s} {ms:8.2f} ms   {ms / peer:5.2f}× the peer")

    batch = aj.AntherParams(beta=rng.uniform(0.1, 0.4, n_sweep), phi=rng.uniform(3, 12, n_sweep),
                            theta0=rng.uniform(1.9, 2.4, n_sweep))
    sweeps = {
        "sweep, lax.map one at a time (default)": lambda: sweep(batch, quantity="transitions"),
        "sweep, lax.map chunks of 8": lambda: sweep(batch, quantity="transitions", method="map",
                                                    batch_size=8),
        "sweep, vmap": lambda: sweep(batch, quantity="transitions", method="vmap"),
        "Python loop of aj.transitions": lambda: [
            aj.transitions(aj.AntherParams(beta=float(b), phi=float(f), theta0=float(t)),
                           throw=False).fold
            for b, f, t in zip(batch.beta, batch.phi, batch.theta0)],
    }
    print(f"sweeps of {n_sweep} sets (ms per set; 10⁴ sets would take):")
    sweep_rows = {}
    for k, fn in sweeps.items():
        t, _ = median_time(fn, 1 if args.quick else 3)
        per = 1e3 * t / n_sweep
        sweep_rows[k] = per
        print(f"  {k:40s} {per:8.2f} ms/set  {per / peer:5.2f}× the peer  "
              f"10⁴ sets: {per * 10:.0f} s")

    acc = _accuracy(lambda prm: (prm.formulation, TRANSITIONS_DEFAULT))
    print(f"accuracy over {acc['sets']} sets: max |Δλ0⁺| vs adaptive = {acc['max_abs_dlambda']:.2e}"
          f" ({acc['worst_set']}); converged/reason/hysteresis mismatches: "
          f"{acc['flag_mismatches']}; fell back to adaptive: {acc['fallbacks'] or 'none'}")
    out = {"peer_ms": peer, "one_set_ms": rows, "sweep_ms_per_set": sweep_rows, "accuracy": acc}
    if args.json:
        print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
