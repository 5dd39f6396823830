"""Command line: `antherjax equilibrium | transitions | figures | demo | fit | stiffness |
animate | anther | phenotype | sweep | sensitivity` (`antherjax COMMAND --help`).

Errors are one line on stderr and a non-zero exit (set ANTHERJAX_DEBUG=1 for a traceback).
JAX's persistent compilation cache (`$ANTHERJAX_CACHE`, default `~/.cache/antherjax/jax`;
turned on by `import antherjax`, see `antherjax.cache`) makes repeated calls skip compilation.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from ..analysis.phenotype import MIN_MOUTH
from ..analysis.stiffness import DEFAULT_ANTHER_LENGTH_M
from ..model.constants import LILY_H, LILY_L0, NORMAL_RANGE
from .anther import add_anther_parser
from .args import PRESETS, add_param_flags, finite_float, params_from
from .fitting import cmd_fit, cmd_posterior

def _cmd_equilibrium(args) -> int:
    from ..analysis.equilibrium import equilibrium

    eq = equilibrium(params_from(args), args.lambda_plus, path=args.path)
    if args.json:
        print(json.dumps(eq.to_dict()))
    else:
        print(f"lambda_plus   {float(eq.lambda_plus):.6g}  ({args.path})")
        print(f"case          {eq.case}")
        print(f"contact force F = {float(eq.contact_force):.8g}")
        print(f"moment m(0)   = {float(eq.moment_base):.8g}")
        if eq.case == "I":
            print(f"contact s_c   = {float(eq.contact_s):.8g}")
        print(f"y at symmetry = {float(eq.y_symmetry):.8g}")
        print(f"stable        {bool(eq.stable)}")
    return 0


def _cmd_transitions(args) -> int:
    from ..analysis.transitions import transitions

    tr = transitions(params_from(args))
    if args.json:
        print(json.dumps(tr.to_dict()))
    else:
        for key, value in tr.to_dict().items():
            print(f"{key:13s} {value}")
    return 0


def _cmd_demo(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..analysis.equilibrium import equilibrium
    from ..model.params import AntherParams
    from ..plots.walls import plot_configurations
    from ..analysis.transitions import transitions

    params = AntherParams.lily()
    start = time.perf_counter()
    tr = transitions(params)
    print(f"wild type (Fig. 2): {tr}")
    print(f"{'lambda_plus':>11s}  case  {'F':>10s}  {'y_symmetry':>10s}")
    lams = np.round(np.linspace(1.9, 0.56, args.points), 6)
    eqs = []
    for lam in lams:
        eq = equilibrium(params, float(lam), transitions=tr)
        eqs.append(eq)
        print(
            f"{lam:11.4f}  {eq.case:>4s}  {float(eq.contact_force):10.5f}"
            f"  {float(eq.y_symmetry):10.5f}"
        )
    os.makedirs(args.out, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 5.5))
    picks = eqs[:: max(1, len(eqs) // 14)]
    plot_configurations(picks, ax=ax, title="Wild type, dehydration λ0⁺ = 1.9 → 0.56")
    path = os.path.join(args.out, "demo_dehydration_configurations.png")
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path}  ({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_figures(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..plots.figures import write_all

    start = time.perf_counter()
    write_all(args.out, progress=print)
    print(f"figures written to {args.out}/ in {time.perf_counter() - start:.1f} s")
    return 0


def _cmd_stiffness(args) -> int:
    from ..analysis.stiffness import stiffness_from_load

    res = stiffness_from_load(
        args.load, params_from(args), lambda_plus=args.lambda_plus,
        anther_length_m=args.anther_length, L0_m=args.L0, h_m=args.h,
    )
    if args.json:
        print(json.dumps(res.to_dict()))
    else:
        print(f"D* = {res.D:.3g} Pa m^3  (load {res.load_N:g} N, F = {res.contact_force:.4g} "
              f"at lambda_plus = {res.lambda_plus:g})")
        imp = res.implied
        print(f"implied k+* = {imp['k_plus_N_per_m']:.3g} N/m, "
              f"k-* = {imp['k_minus_N_per_m']:.3g} N/m,"
              f" alpha = {imp['alpha_implied']:.4g} (used {imp['alpha_used']:.4g}),"
              f" h* consistent: {imp['h_consistent']}")
        print(f"assumptions: {res.assumptions}")
    return 0


def _cmd_phenotype(args) -> int:
    from ..model.params import AntherParams
    from ..analysis.phenotype import Phenotype, predict

    f, S = args.thickening, args.epidermal_stiffening
    if f == 1.0 and S == 1.0:
        phenotype = Phenotype.wild_type()
    elif S == 1.0:
        phenotype = Phenotype.reduced_thickening(f)
    elif f == 1.0:
        phenotype = Phenotype.epidermal_thickening(S)
    else:
        phenotype = Phenotype(f"f = {f:g}, S = {S:g}", thickening=f, epidermal_stiffening=S)
    res = predict(phenotype, base=AntherParams.lily() if args.scaled else None,
                  normal_range=tuple(args.normal_range), min_mouth=args.min_mouth)
    data = res.to_dict()
    data["route"] = "scaled lily preset" if args.scaled else "cell scale, CellScale.lily()"
    if args.json:
        print(json.dumps(data))
        return 0

    def line(key, value, note=""):
        text = value if isinstance(value, str) else (
            str(value) if isinstance(value, bool) or value is None else f"{value:.6g}")
        print(f"{key:22s}{text}{'  ' + note if note else ''}")

    line("phenotype", f"{data['phenotype']}  ({data['route']})")
    for key in ("alpha", "beta", "phi", "x0", "theta0", "kappa0", "lambda_minus"):
        line(key, data["groups"][key])
    for key, value in (data.get("physical") or {}).items():
        line(key, value)
    for key, value in (data["transitions"] or {"opening": data["opening"]}).items():
        line(key, value)
    dry, wet = data["normal_range"]
    line("normal range", f"[{dry:g}, {wet:g}]")
    line("verdict", data["verdict"])
    line("margin", data["margin"], "(lambda_open - lambda_dry)")
    line("mouth", data["mouth"], f"(x(1)/x0 at lambda_dry; 'opens' needs >= {data['min_mouth']:g})")
    return 0


def _cmd_animate(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..plots.animation import animate

    info = animate(args.out, params_from(args), path=args.path, frames=args.frames,
                   fps=args.fps, lambda_range=tuple(args.range),
                   progress=None if args.json else (lambda msg: print(msg, file=sys.stderr)))
    if args.json:
        print(json.dumps(info))
    else:
        for event in info["events"]:
            print(f"{event['path']:12s} lambda_plus = {event['lambda_plus']:.4f}  "
                  f"{event['caption']}")
    return 0


def _study(args, kind: str):
    """The base set, the checked ranges and λ0⁺ of a sweep or sensitivity study."""
    from ..analysis.design import check_hydration, parse_ranges

    base = params_from(args)
    ranges = parse_ranges(args.vary, base)
    lam = check_hydration(f"--quantity {args.quantity}", kind, ranges, args.lambda_plus)
    return base, ranges, lam


def _cmd_sweep(args) -> int:
    from ..analysis import distributed
    from ..analysis.design import check_samples, packed_rows, sample_design
    from ..analysis.sweepfile import (count_rows, header, part_path, read_done, read_sweep,
                                     sweep_to_csv)
    from ..errors import ParameterError

    # Everything is checked before any work starts.
    base, ranges, lam = _study(args, args.quantity)
    check_samples(args.samples, args.design, len(ranges))
    multi = args.coordinator is not None
    if args.processes < 1 or (multi and args.processes > 1):
        raise ParameterError("--processes must be >= 1, and 1 with --coordinator")
    if multi and args.coordinator != "auto":
        distributed.parse_coordinator(args.coordinator)
        P, i = args.num_processes, args.process_id
        if P is None or i is None or P < 1 or not 0 <= i < P:
            raise ParameterError("--coordinator HOST:PORT needs --num-processes P >= 1 and "
                                 f"--process-id in 0..P-1, got {i} of {P}")
    if not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        raise ParameterError(f"--out: no such folder for {args.out}")
    x = sample_design(ranges, args.samples, args.design, args.seed)
    pmat = packed_rows(base, ranges, x, 1.6 if lam is None else lam)
    done = read_done(args.out, header(ranges, args.quantity), x)  # a mismatched file fails now
    common = dict(ranges=ranges, quantity=args.quantity, formulation=base.formulation,
                  path_kind=args.path, chunk=args.chunk, progress=not args.no_progress)
    start, process_id = time.perf_counter(), 0
    try:
        if args.processes > 1:
            computed = distributed.sweep_local(args._argv, args.out, args.processes,
                                               total=x.shape[0], done=done,
                                               progress=not args.no_progress)
        elif multi:
            process_id, P = distributed.initialize(args.coordinator, args.num_processes,
                                                   args.process_id)
            computed = sweep_to_csv(args.out, pmat, x, process_id=process_id, num_processes=P,
                                    barrier=distributed.barrier, **common)["computed"]
            distributed.shutdown()
        else:
            computed = sweep_to_csv(args.out, pmat, x, **common)["computed"]
    except KeyboardInterrupt:
        P = args.processes if args.processes > 1 else (args.num_processes or 1)
        kept = count_rows(args.out) + sum(count_rows(part_path(args.out, i, P))
                                          for i in range(P) if P > 1)
        print(f"antherjax: interrupted; {kept} of {x.shape[0]} rows are kept in {args.out}"
              f"{' and its part files' if P > 1 else ''}: rerun the same command to resume",
              file=sys.stderr)
        return 130
    seconds = time.perf_counter() - start
    if process_id != 0:
        return 0
    ok = read_sweep(args.out)["ok"]
    summary = {"out": args.out, "quantity": args.quantity, "rows": int(ok.size),
               "computed": int(computed), "failed": int(ok.size - ok.sum()), "seconds": seconds,
               "seconds_per_set": seconds / computed if computed else None}
    if args.json:
        print(json.dumps(summary))
    else:
        per = f" ({1e3 * seconds / computed:.3g} ms per set)" if computed else ""
        print(f"{summary['rows']} rows in {args.out}: {computed} computed in {seconds:.1f} s"
              f"{per}, {summary['failed']} failed")
    return 0


def _cmd_sensitivity(args) -> int:
    from ..analysis.sensitivity import QUANTITIES, require_salib, sensitivity

    from ..analysis.design import check_samples

    base, ranges, lam = _study(args, QUANTITIES[args.quantity][0])
    check_samples(args.samples, "sobol", len(ranges))
    require_salib()
    res = sensitivity(base, ranges, args.quantity, samples=args.samples, seed=args.seed,
                      dgsm_samples=args.dgsm_samples, lambda_plus=lam, path=args.path,
                      progress=not args.no_progress and not args.json)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        plt.close(res.plot(args.plot))
    if args.json:
        print(json.dumps(res.to_dict()))
        return 0
    print(f"{'':13s}{'S1':>14s}{'ST':>14s}{'DGSM nu':>11s}{'bound':>8s}{'dQ/dlog x':>11s}")
    for n in (r.name for r in ranges):
        print(f"{n:13s}{res.S1[n]:7.3f} ±{res.S1_conf[n]:5.3f}{res.ST[n]:8.3f} ±"
              f"{res.ST_conf[n]:5.3f}{res.dgsm[n]:11.3g}{res.dgsm_bound[n]:8.3g}"
              f"{res.elasticity[n]:11.4g}")
    print(f"{res.evaluations} sets for the Sobol' indices, {res.dgsm_samples} gradients for DGSM,"
          f" {res.seconds:.1f} s")
    for line in res.summary():
        print(line)
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


#: What `--lambda-plus` and `--path` mean where they name one equilibrium.
HYDRATION_HELP = ("hydration lambda_plus (dimensionless resting stretch of the epidermis; it "
                  "falls as the wall dries)")
PATH_HELP = ("which branch where they overlap (the hysteresis between cases I and II): "
             "dehydration (coming from wet) or rehydration (coming from dry) (default: "
             "dehydration)")


def _add_study_flags(parser, quantities, samples_help):
    parser.add_argument("--quantity", choices=quantities, required=True,
                        help="the output computed for each parameter set")
    parser.add_argument("--vary", required=True, metavar="NAME=LO:HI[,NAME=LO:HI...]",
                        help="parameters to vary (alpha beta phi kappa0 lambda_minus x0 theta0 "
                             "lambda_plus) and their ranges")
    parser.add_argument("--lambda-plus", type=finite_float, default=None,
                        help="hydration of an equilibrium output")
    parser.add_argument("--path", choices=("dehydration", "rehydration"), default="dehydration",
                        help=f"of an equilibrium output: {PATH_HELP}")
    parser.add_argument("--samples", type=int, required=True, help=samples_help)
    parser.add_argument("--seed", type=int, default=0,
                        help="random seed of the design (default: 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_param_flags(parser)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line, as every other error of the CLI (argparse prints
    the usage first; the line says where it is instead). Subcommands inherit the class."""

    command = None  # set by `main`: the command named, whose help an unknown flag points to

    def error(self, message):
        where = f"{self.prog} {self.command}" if self.command else self.prog
        self.exit(2, f"{self.prog}: error: {message} (see {where} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="antherjax", description="Differentiable biomechanics of anther opening."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p_eq = sub.add_parser("equilibrium", help="one equilibrium at a hydration lambda_plus")
    p_eq.add_argument("--lambda-plus", type=finite_float, required=True, metavar="STRETCH",
                      help=HYDRATION_HELP)
    p_eq.add_argument("--path", choices=("dehydration", "rehydration"), default="dehydration",
                      help=PATH_HELP)
    add_param_flags(p_eq)
    p_eq.set_defaults(func=_cmd_equilibrium)

    p_tr = sub.add_parser("transitions", help="opening, snap-through, fold and release")
    add_param_flags(p_tr)
    p_tr.set_defaults(func=_cmd_transitions)

    p_fig = sub.add_parser("figures",
                           help="write the figures (2a, 2b, 3, S4, S5, phase diagram) as PNG")
    p_fig.add_argument("--out", default="out", metavar="DIR",
                       help="folder for the PNG files (created; default: out)")
    p_fig.set_defaults(func=_cmd_figures)


    from ..fit.options import FIT_DESCRIPTION, FIT_HELP, add_fit_arguments

    p_fit = sub.add_parser("fit", help=FIT_HELP, description=FIT_DESCRIPTION)
    add_fit_arguments(p_fit, finite_float, PRESETS)
    p_fit.set_defaults(func=cmd_fit)

    p_po = sub.add_parser("posterior", help="posterior of a traced wall's free parameters (NUTS; "
                          "needs antherjax[posterior])")
    p_po.add_argument("file", help="outline: CSV with header x,y (micrometres) or ImageJ .roi/.zip")
    p_po.add_argument("--L0", type=finite_float, default=None, metavar="UM",
                      help="the wall's reference length L0 in micrometres (not the traced "
                           "length, which is about lambda x L0); default: the file's "
                           "'# L0_um:' line")
    p_po.add_argument("--free", default="lambda_plus,phi",
                      help="parameters to sample, comma-separated (default lambda_plus,phi)")
    p_po.add_argument("--draws", type=int, default=1000,
                      help="kept draws per chain (Ctrl-C stops the chains and summarises the "
                           "draws they finished, in chunks of 250)")
    p_po.add_argument("--chains", type=int, default=2,
                      help="chains (one thread each, as many at once as there are cores)")
    p_po.add_argument("--warmup", type=int, default=300,
                      help="window-adaptation steps per chain (step size, dense mass matrix)")
    p_po.add_argument("--target-accept", type=float, default=0.9, metavar="RATE",
                      help="mean acceptance rate the adaptation tunes the step size to, in "
                           "[0.5, 1) (default 0.9; higher takes smaller steps: fewer "
                           "divergent transitions, more time; 0.8 had divergences on three "
                           "of the four demo walls)")
    p_po.add_argument("--seed", type=int, default=0, help="random seed (JAX PRNG)")
    p_po.add_argument("--prior", action="append", default=None, metavar="NAME=LO:HI",
                      help="prior range of a free parameter in its own units, e.g. phi=1:50 "
                           "(log-uniform for alpha, beta, phi, lambda_minus, lambda_plus; "
                           "uniform for kappa0, x0, theta0 [radians]); repeatable")
    p_po.add_argument("--mirror", choices=("no", "yes"), default="no",
                      help="the outline is the mirror locule")
    p_po.add_argument("--pixel-size", type=finite_float, default=None,
                      help="micrometres per pixel (ROI files, or CSV in pixels)")
    p_po.add_argument("--plot", default=None, help="write a corner plot (PNG)")
    add_param_flags(p_po)
    p_po.set_defaults(func=cmd_posterior)

    p_st = sub.add_parser("stiffness", help="bending stiffness D* from a weight-lifting load")
    p_st.add_argument("--load", type=finite_float, required=True, help="newtons")
    p_st.add_argument("--anther-length", type=finite_float, default=DEFAULT_ANTHER_LENGTH_M,
                      help="metres")
    p_st.add_argument("--lambda-plus", type=finite_float, default=None, metavar="STRETCH",
                      help="hydration lambda_plus of the anther in the experiment, below the "
                           "opening (default: the preset's lambda_minus, no layer mismatch)")
    p_st.add_argument("--L0", type=finite_float, default=LILY_L0, help="wall length, metres")
    p_st.add_argument("--h", type=finite_float, default=LILY_H, help="h*, metres")
    add_param_flags(p_st)
    p_st.set_defaults(func=_cmd_stiffness)

    p_ph = sub.add_parser("phenotype", help="does a thickening / epidermal-stiffening mutant open?")
    p_ph.add_argument("--thickening", type=finite_float, default=1.0,
                      help="endothecial thickening fraction f (1 = wild type)")
    p_ph.add_argument("--epidermal-stiffening", type=finite_float, default=1.0,
                      help="epidermal stiffness factor S (1 = wild type)")
    p_ph.add_argument("--scaled", action="store_true",
                      help="scale the lily preset (beta, phi x S/f) instead of the cell-scale "
                           "model")
    p_ph.add_argument("--normal-range", type=finite_float, nargs=2, default=NORMAL_RANGE,
                      metavar=("DRY", "WET"), help="normal range of lambda_plus")
    p_ph.add_argument("--min-mouth", type=finite_float, default=MIN_MOUTH,
                      help="least x(1)/x0 at the dry end for 'opens'")
    p_ph.add_argument("--json", action="store_true", help="print one JSON object")
    p_ph.set_defaults(func=_cmd_phenotype)

    p_an = sub.add_parser("animate", help="film of the dehydration/rehydration path (GIF or MP4)")
    p_an.add_argument("--out", required=True, help="file to write (.gif, or .mp4 with ffmpeg)")
    p_an.add_argument("--path", choices=("dehydration", "rehydration", "both"), default="both",
                      help="drying from wet, rewetting from dry, or both in turn (default: both)")
    p_an.add_argument("--frames", type=int, default=40, help="frames per path")
    p_an.add_argument("--fps", type=finite_float, default=12.0,
                      help="frames per second of the film (default: 12)")
    p_an.add_argument("--range", type=finite_float, nargs=2, default=(0.56, 1.9),
                      metavar=("DRY", "WET"), help="lambda_plus range of the sweep")
    add_param_flags(p_an)
    p_an.set_defaults(func=_cmd_animate)

    add_anther_parser(sub)

    p_sw = sub.add_parser("sweep", help="one quantity over a design of parameter sets, to CSV")
    _add_study_flags(p_sw, ("opening", "transitions", "equilibrium"),
                     "parameter sets (a grid takes the largest k^D <= N)")
    p_sw.add_argument("--design", choices=("sobol", "random", "grid"), default="sobol",
                      help="how the box of --vary is filled: a scrambled Sobol' sequence, "
                           "uniform random points or a regular grid (default: sobol)")
    p_sw.add_argument("--out", required=True, help="CSV file (rerun the same command to resume)")
    p_sw.add_argument("--processes", type=int, default=1,
                      help="local processes joined by jax.distributed on 127.0.0.1")
    p_sw.add_argument("--coordinator", default=None, metavar="HOST:PORT|auto",
                      help="several hosts: process 0's address (auto: SLURM's environment)")
    p_sw.add_argument("--num-processes", type=int, default=None,
                      help="several hosts: how many processes in all (with --coordinator)")
    p_sw.add_argument("--process-id", type=int, default=None,
                      help="several hosts: this process's index, 0 to --num-processes - 1")
    p_sw.add_argument("--chunk", type=int, default=None, help="rows per jitted batch and write")
    p_sw.set_defaults(func=_cmd_sweep)

    p_se = sub.add_parser("sensitivity", help="Sobol' indices (SALib) and DGSM of one quantity")
    _add_study_flags(p_se, ("opening", "snap_through", "fold", "release", "contact_force",
                            "moment_base", "contact_s", "y_symmetry"),
                     "Saltelli base points N: N(D+2) parameter sets (a power of 2)")
    p_se.add_argument("--dgsm-samples", type=int, default=None,
                      help="base points with exact gradients for DGSM (default N/8, >= 16)")
    p_se.add_argument("--plot", default=None, help="bar chart of the indices (PNG)")
    p_se.set_defaults(func=_cmd_sensitivity)

    p_demo = sub.add_parser("demo", help="wild-type dehydration sweep and a Fig. 2a plot")
    p_demo.add_argument("--out", default="out", metavar="DIR",
                        help="folder for the plot of the configurations (created; default: out)")
    p_demo.add_argument("--points", type=int, default=28,
                        help="hydrations lambda_plus from 1.9 down to 0.56 (default: 28)")
    p_demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    # argparse reports unknown flags from the top parser: point them to the command's help
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parser.command = next((a for a in argv[:1] if a in commands.choices), None)
    args = parser.parse_args(argv)
    args._argv = argv  # `sweep --processes` starts copies of this command
    from ..errors import AntherError, one_line

    try:
        return args.func(args)
    except AntherError as err:
        print(f"antherjax: error: {one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # commands that keep partial work catch it themselves
        print("antherjax: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # one line for users; ANTHERJAX_DEBUG=1 shows the traceback
        if os.environ.get("ANTHERJAX_DEBUG"):
            raise
        print(f"antherjax: error: {one_line(err)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
