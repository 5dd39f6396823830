"""Generate the SYNTHETIC demo outlines in data/demo/ (not micrographs).

Each outline is the model's equilibrium wall (lily parameters, Fig. 2, L0* = 2000 µm) at a
known hydration, sampled at unevenly spaced points, with Gaussian noise, rotated and
translated. Deterministic: `python data/make_demo.py` rewrites the same files (seeds below).

`python data/make_demo.py --even DIR` writes the same walls evenly clicked (`uneven=0`: the
demo files crowd their points towards the base, and their tip point lies 730–880 µm from its
neighbour) into DIR instead, for benchmarks that compare the two
(`benchmarks/bench_posterior.py DIR/*.csv`).
"""

import argparse
import os

import antherjax as aj

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "demo")
L0_UM = 2000.0
#: name: (lambda_plus, noise µm, coverage in s, rotation rad, translation µm, seed)
DEMOS = {
    "lily_closed_case_ii": (1.60, 3.0, (0.0, 1.0), 0.6, (1200.0, 300.0), 11),
    "lily_open_case_iii": (1.25, 3.0, (0.0, 1.0), -0.3, (400.0, 900.0), 12),
    "lily_curled_case_i": (1.75, 3.0, (0.0, 1.0), 2.0, (0.0, 0.0), 13),
    "lily_partial_case_ii": (1.50, 5.0, (0.25, 1.0), 1.2, (800.0, -200.0), 14),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--even", metavar="DIR",
                    help="write the walls evenly clicked (uneven=0) into DIR, not data/demo")
    args = ap.parse_args()
    folder, uneven, suffix = (args.even, 0.0, "_even") if args.even else (HERE, 1.0, "")
    os.makedirs(folder, exist_ok=True)
    params = aj.AntherParams.lily()
    tr = aj.transitions(params)
    for name, (lam, noise, cov, rot, shift, seed) in DEMOS.items():
        out, eq = aj.synthetic_outline(params, lam, L0_UM, n=60, noise_um=noise, coverage=cov,
                                       rotation=rot, translation_um=shift, uneven=uneven,
                                       seed=seed, transitions=tr)
        generator = "data/make_demo.py" + (" --even" if args.even else "")
        out.to_csv(os.path.join(folder, f"{name}{suffix}.csv"),
                   metadata={"true_case": eq.case, "generator": generator})
        print(f"{name}: case {eq.case}, lambda_plus {lam}, {out.n} points")


if __name__ == "__main__":
    main()
