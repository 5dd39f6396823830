"""Throughput of batched evaluation: vmap vs lax.map vs warm-started continuation, 1 vs 2 devices.

1. 10⁴ opening thresholds (random β, Φ) with `sweep(quantity="opening")`, vmap and lax.map.
2. 200 case II/I/III equilibria of the wild type over λ0⁺ ∈ [0.56, 1.9] (branches located once):
   vmap, lax.map, a Python loop of `equilibrium(..., transitions=tr)`, and the pseudo-arclength
   `continuation` (which yields ~300 points of every branch).
3. The opening sweep again on two CPU devices (a subprocess with
   XLA_FLAGS=--xla_force_host_platform_device_count=2): one shard per device.

    .venv/bin/python benchmarks/bench_sweep.py [--n 10000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import antherjax as aj
from antherjax.analysis.equilibrium import equilibrium_of_vector
from antherjax.analysis.sweep import sweep


def timed(fn, repeats=3):
    fn()
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best.append(time.perf_counter() - t0)
    return float(np.median(best))


def opening_batch(n, seed):
    rng = np.random.default_rng(seed)
    return aj.AntherParams(beta=rng.uniform(0.05, 0.5, n), phi=rng.uniform(2.0, 15.0, n))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    n_dev = len(jax.devices())
    batch = opening_batch(args.n, 0)
    for method in ("vmap", "map"):
        t = timed(lambda: sweep(batch, quantity="opening", method=method, batch_size=256))
        print(f"{args.n} opening thresholds, {method:4s}, {n_dev} device(s): {t:.3f} s "
              f"({args.n / t:,.0f} sets/s)")
    if args.child:
        return

    params = aj.AntherParams.lily()
    tr = aj.transitions(params)
    lams = jnp.linspace(0.56, 1.9, 200)
    base = jnp.asarray(params.to_vector(1.0))
    one = lambda lam: equilibrium_of_vector(base.at[7].set(lam), tr.branches, "thin", "dehydration",
                                         aj.Numerics())[0]["contact_force"]
    vm = jax.jit(jax.vmap(one))
    lm = jax.jit(lambda x: jax.lax.map(one, x))
    lm20 = jax.jit(lambda x: jax.lax.map(one, x, batch_size=20))
    # Under vmap the case switch becomes a select (every lane runs the case I *and* II solve, and
    # a lane solving the wrong case iterates to its budget) and adaptive loops run to the slowest
    # lane; sequential lax.map keeps real branches.
    print(f"200 equilibria over λ0⁺, vmap:    {timed(lambda: vm(lams).block_until_ready(), 1):.3f} s")
    print(f"200 equilibria over λ0⁺, lax.map (chunks of 20): "
          f"{timed(lambda: lm20(lams).block_until_ready(), 1):.3f} s")
    print(f"200 equilibria over λ0⁺, lax.map (sequential):   "
          f"{timed(lambda: lm(lams).block_until_ready()):.3f} s")
    loop = lambda: [float(aj.equilibrium(params, float(l), transitions=tr).contact_force) for l in lams]
    print(f"200 equilibria over λ0⁺, warm-started loop (equilibrium(transitions=tr)): {timed(loop):.3f} s")
    d = aj.continuation(params, transitions=tr)
    t = timed(lambda: aj.continuation(params, transitions=tr))
    print(f"pseudo-arclength continuation: {d.n_points} points of every branch in {t:.3f} s")

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, __file__, "--child", "--n", str(args.n)], env=env,
                         capture_output=True, text=True)
    print(out.stdout.strip() or out.stderr[-2000:])


if __name__ == "__main__":
    main()
