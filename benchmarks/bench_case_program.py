"""Inside the warm same-parameter `equilibrium`: what the case program and the chord step save.

Wild type, closed family cached, case II λ0⁺ values; best of repeated runs of each compiled
program, the variants alternated in one process (the host drifts):

- the case II Newton solve alone, with plain Newton, with the chord step
  (`ForwardNewton(chord=...)`), and started with the chord iteration on the family's sample
  Jacobians (`family_jacobians`, `newton.chord_solve`, from the cubic Hermite guess), with
  Newton as its fallback in the same program or apart (what a warm call runs), against the
  plain solve inside the traced program's `lax.switch` (case I branch present but not taken)
  and the whole traced program (`equilibrium_of_vector`, admissibility checks included);
  then the case I solve, Newton with the chord step against the chord iteration from the
  family's Jacobians (Newton in the same program, and apart);
- what a cached family costs once (locating it, its sample Jacobians), and one plain
  integration of each case at its root (a chord step's cost);
- how close a cubic guess (4-point Lagrange in λ0⁺ through the stable case II samples) and
  the cubic Hermite guess through the samples and their slopes (what a warm call starts
  from) come to the root, against the linear guess of the traced solve;
- in a dense sweep (`aj.equilibria`, steps of 0.01, case II 1.41–1.67 and case I 1.70–2.30),
  how close the sweep's quadratic guess (`guesses.swept_guess`, through the three roots before
  each point) comes to the root against the family's interpolation, and how far the sweep's
  (m(0), F) lie from a solve at `newton_tol=1e-14`.

    .venv/bin/python benchmarks/bench_case_program.py [--rounds N]
"""

from __future__ import annotations

import argparse
import timeit

import jax
import jax.numpy as jnp
import numpy as np

import antherjax as aj
from antherjax.analysis import equilibrium as E, family
from antherjax.analysis.guesses import (case_i_guess, hermite_case_ii_guess,
                                        stable_case_ii_guess, swept_guess)
from antherjax.analysis.family import closed_family, family_jacobians
from antherjax.model import rod
from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.numerics import DEFAULT

LAMS = np.linspace(1.41, 1.67, 12)
LAMS_I = np.linspace(1.70, 2.30, 12)


def _best(fn, args_list, number=20, repeat=3):
    def run():
        for a in args_list:
            jax.block_until_ready(fn(*a))
    return min(timeit.repeat(run, number=number, repeat=repeat)) / (number * len(args_list))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds")
    args = ap.parse_args(argv)
    params = aj.AntherParams.lily()
    aj.equilibrium(params, 1.6)
    aj.equilibrium(params, 1.6)  # the second call caches the family
    br = closed_family(params, DEFAULT)
    static = (params.formulation, DEFAULT)
    ps = [(jnp.asarray(params.to_vector(float(lam))), br) for lam in LAMS]

    def switch(p, b):
        case = E.select_case(b, p[rod.LAMBDA_PLUS], "dehydration")
        return jax.lax.switch(case - 1, [lambda: E._case_i(p, b, static),
                                         lambda: E._case_ii(p, b, static),
                                         lambda: E._case_iii(p, static)])

    jacs = family_jacobians(params, DEFAULT, br)
    variants = {
        "case II solve alone, plain Newton": jax.jit(lambda p, b: E._case_ii(p, b, static)),
        "the same, chord step": jax.jit(lambda p, b: E._case_ii(p, b, static, chord=True)),
        "the same, from the family's Jacobians": jax.jit(
            lambda p, b: E._case_ii(p, b, static, True, None, jacs)),
        "the same, Newton apart (the warm call)": jax.jit(
            lambda p, b: E._case_ii(p, b, static, True, None, jacs, False)),
        "plain Newton inside the lax.switch": jax.jit(switch),
        "traced program (switch + checks)": jax.jit(
            lambda p, b: E.equilibrium_of_vector(p, b, "thin", "dehydration", DEFAULT, False)),
    }
    times = {k: [] for k in variants}
    for _ in range(args.rounds):
        for k, f in variants.items():
            times[k].append(_best(f, ps))
    print(f"device {jax.devices()[0]}; {len(LAMS)} case II λ0⁺, best per round, "
          f"{args.rounds} alternating rounds (ms)")
    for k, v in times.items():
        print(f"  {k:40s} " + " ".join(f"{1e3 * t:.3f}" for t in v)
              + f"   min {1e3 * min(v):.3f}")
    ps_i = [(jnp.asarray(params.to_vector(float(lam))), br) for lam in LAMS_I]
    case_i = {
        "case I solve, Newton with the chord step": jax.jit(
            lambda p, b: E._case_i(p, b, static, chord=True)),
        "the same, from the family's Jacobians": jax.jit(
            lambda p, b: E._case_i(p, b, static, True, None, jacs)),
        "the same, Newton apart (the warm call)": jax.jit(
            lambda p, b: E._case_i(p, b, static, True, None, jacs, False)),
    }
    times = {k: [] for k in case_i}
    for _ in range(args.rounds):
        for k, f in case_i.items():
            times[k].append(_best(f, ps_i, number=5))
    print(f"  {len(LAMS_I)} case I λ0⁺ ({LAMS_I[0]:.2f}–{LAMS_I[-1]:.2f}):")
    for k, v in times.items():
        print(f"  {k:40s} " + " ".join(f"{1e3 * t:.3f}" for t in v)
              + f"   min {1e3 * min(v):.3f}")

    # Guesses: the solver's linear interpolation against a cubic through the same samples.
    solve = jax.jit(lambda g, p: implicit_root(shooting.case_ii, static, g, p)[0])
    guess = jax.jit(stable_case_ii_guess)
    last = int(br.fold_index) - (1 if bool(br.has_fold) else 0)
    xs = np.append(np.asarray(br.case_ii[: last + 1, 2]), float(br.fold[2]))
    ys = np.vstack([np.asarray(br.case_ii[: last + 1, :2]), np.asarray(br.fold[:2])])

    def cubic(lam):
        i = int(np.clip(np.searchsorted(xs, lam) - 2, 0, len(xs) - 4))
        x, y = xs[i:i + 4], ys[i:i + 4]
        w = [np.prod([(lam - x[k]) / (x[j] - x[k]) for k in range(4) if k != j])
             for j in range(4)]
        return np.tensordot(w, y, 1)

    hermite = jax.jit(lambda b, lam: hermite_case_ii_guess(b, jacs, lam))
    lin, cub, her = [], [], []
    for lam in np.linspace(1.4125, 1.6625, 21):
        p = jnp.asarray(params.to_vector(float(lam)))
        g = np.asarray(guess(br, lam))
        u = np.asarray(solve(jnp.asarray(g), p))
        lin.append(np.abs(g - u).max())
        cub.append(np.abs(cubic(lam) - u).max())
        her.append(np.abs(np.asarray(hermite(br, lam)) - u).max())
    print(f"  guess error over 21 λ0⁺ in (1.41, 1.67): linear {min(lin):.1e}–{max(lin):.1e}, "
          f"cubic {min(cub):.1e}–{max(cub):.1e}, cubic Hermite with the samples' slopes "
          f"(the warm call's) {min(her):.1e}–{max(her):.1e}")
    swept(params, br)
    once_per_family(params)


SWEEPS = {2: np.arange(1.41, 1.675, 0.01), 1: np.arange(1.70, 2.305, 0.01)}


def once_per_family(params):
    """What a cached family costs once (its location and its sample Jacobians, warm programs),
    and one plain integration of each closed case at its root (what a chord step costs)."""
    static = (params.formulation, DEFAULT)
    jacs = family._jacobians

    def locate():
        family.clear_cache()
        return closed_family(params, DEFAULT, force=True)

    br = locate()
    t_locate = min(timeit.repeat(lambda: jax.block_until_ready(locate().fold), number=3,
                                 repeat=3)) / 3
    br = closed_family(params, DEFAULT, force=True)

    def jacobians():
        jacs.clear()
        return family_jacobians(params, DEFAULT, br).case_i

    t_jacs = min(timeit.repeat(lambda: jax.block_until_ready(jacobians()), number=5,
                               repeat=3)) / 5
    plain = {}
    for name, fn, lam in (("II", shooting.case_ii, 1.6), ("I", shooting.case_i, 2.0)):
        eq = aj.equilibrium(params, lam, transitions=br)
        u = jnp.asarray([eq.moment_base, eq.contact_force, eq.contact_s][: 2 if name == "II"
                                                                          else 3])
        p = jnp.asarray(params.to_vector(lam))
        run = jax.jit(lambda uu, pp, fn=fn: fn(uu, pp, static)[0])
        plain[name] = _best(run, [(u, p)], number=50)
    print(f"  once per family: locating it {1e3 * t_locate:.1f} ms, its sample Jacobians "
          f"{1e3 * t_jacs:.2f} ms; one plain integration at the root: case II "
          f"{1e3 * plain['II']:.3f} ms, case I {1e3 * plain['I']:.3f} ms")


def swept(params, br):
    """The sweep's quadratic guess and its accuracy (relative to 1 + |u|)."""
    tight = aj.Numerics(newton_tol=1e-14)
    for case, lams in SWEEPS.items():
        eq = aj.equilibria(params, lams)
        ref = aj.equilibria(params, lams, numerics=tight)
        keys = ("moment_base", "contact_force") + (("contact_s",) if case == 1 else ())
        u = np.stack([np.asarray(getattr(eq, k)) for k in keys], -1)
        u_ref = np.stack([np.asarray(getattr(ref, k)) for k in keys], -1)
        family_of = stable_case_ii_guess if case == 2 else case_i_guess
        quad, fam, chosen = [], [], 0
        for j in range(3, len(lams)):
            g = np.asarray(swept_guess(br, case, lams[j], jnp.asarray(lams[j - 3:j]),
                                       jnp.asarray(u_ref[j - 3:j]), 3))
            f = np.asarray(family_of(br, lams[j]))
            scale = 1.0 + np.abs(u_ref[j])
            fam.append(np.max(np.abs(f - u_ref[j]) / scale))
            if not np.array_equal(g, f):
                chosen += 1
                quad.append(np.max(np.abs(g - u_ref[j]) / scale))
        err = np.max(np.abs(u[:, :2] - u_ref[:, :2]) / (1.0 + np.abs(u_ref[:, :2])))
        name = "II" if case == 2 else "I"
        q = f"{min(quad):.1e}–{max(quad):.1e}" if quad else "never used"
        print(f"  case {name} sweep, {len(lams)} λ0⁺ {lams[0]:.2f}–{lams[-1]:.2f}: quadratic "
              f"guess used at {chosen} of {len(lams) - 3}, {q} from the root; family guess "
              f"{min(fam):.1e}–{max(fam):.1e}; sweep against newton_tol=1e-14: {err:.1e}")


if __name__ == "__main__":
    main()
