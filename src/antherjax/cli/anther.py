"""`antherjax anther`: the whole anther opening along its length — the per-station transitions
(table or `--json`), a 3D picture at a few hydrations (`--out FILE.png`) or the film of a
dehydrating anther opening from its tips inwards, then rehydrating (`--out FILE.gif`)."""

from __future__ import annotations

import json
import os
import sys
import time

from .args import PRESETS, finite_float


def cmd_anther(args) -> int:
    """Run `antherjax anther` (errors are `AntherError`s: one line, exit status 2)."""
    from ..analysis.anther import anther_front
    from ..analysis.profile import AntherProfile, read_profile
    from ..errors import InputError, ParameterError

    start = time.perf_counter()
    suffix = os.path.splitext(args.out)[1].lower() if args.out else None
    if suffix not in (None, ".png", ".gif"):
        raise InputError(f"cannot write {args.out!r}: --out must end in .png or .gif")
    if args.dpi is not None and args.dpi <= 0:
        raise ParameterError(f"--dpi must be a positive integer, got {args.dpi}")
    if args.out and not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        raise InputError(f"--out: no such folder for {args.out}")
    if args.profile is not None:
        profile = read_profile(args.profile)
        source = args.profile
    elif args.preset == "arabidopsis":
        raise ParameterError("there is no default Arabidopsis anther profile: give --profile FILE "
                             "(z_mm,L0_um,x0_um[,h_um])")
    else:
        profile = AntherProfile.lily(args.stations, x0=args.x0_profile)
        source = f"lily default ({args.stations} stations, x0* {args.x0_profile})"
    front = anther_front(profile, args.preset)
    say = (lambda msg: print(msg, file=sys.stderr)) if not args.json else None
    info = None
    if suffix is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        if suffix == ".gif":
            from ..plots.anther import animate_anther

            lam_range = None if args.range is None else tuple(args.range)
            title = f"{args.preset.capitalize()} anther dehydrating, then rehydrating"
            info = animate_anther(front, args.out, frames=args.frames, fps=args.fps,
                                  dpi=args.dpi or 80, lambda_range=lam_range, progress=say,
                                  title=title)
        else:
            title = f"{args.preset.capitalize()} anther opening along its length ({args.path})"
            fig = front.plot(args.lambda_plus, path=args.path, title=title)
            fig.savefig(args.out, dpi=args.dpi or 110)
            plt.close(fig)
    seconds = time.perf_counter() - start
    data = front.to_dict()
    if args.json:
        op = [s["opening"] for s in data["stations"] if s["opening"] is not None]
        data.update(preset=args.preset, profile=source, out=args.out, seconds=seconds,
                    first_open=max(op) if op else None, all_open=min(op) if op else None)
        print(json.dumps(data))
        return 0
    print(f"{'z_mm':>7s} {'L0_um':>8s} {'x0_um':>8s} {'opening':>9s} {'snap':>9s} "
          f"{'fold':>9s} {'release':>9s}")

    def fmt(v):
        return f"{v:9.5f}" if v is not None else f"{'-':>9s}"

    for s in data["stations"]:
        print(f"{s['z_mm']:7.3f} {s['L0_um']:8.1f} {s['x0_um']:8.1f} {fmt(s['opening'])} "
              f"{fmt(s['snap_through'])} {fmt(s['fold'])} {fmt(s['release'])}")
    print(f"profile: {source}; preset: {args.preset}; transitions in {front.seconds:.1f} s")
    if args.out:
        print(f"wrote {args.out}" + (f" ({info['frames']} frames)" if info else "")
              + f" in {seconds:.1f} s")
    return 0


def add_anther_parser(sub) -> None:
    """Register `anther` on the sub-parsers of `antherjax`."""
    p = sub.add_parser("anther", help="the whole anther: per-station transitions, a 3D picture "
                       "(.png) or the film of it dehydrating and rehydrating (.gif)")
    p.add_argument("--profile", default=None,
                   help="CSV with header z_mm,L0_um,x0_um[,h_um] (mm, micrometres); default: "
                        "the lily profile (L0* 2 mm mid-length, 1 mm at the tips, 10 mm long)")
    p.add_argument("--preset", choices=PRESETS, default="lily",
                   help="wall properties: stiffnesses per unit length and h* fixed so that the "
                        "2 mm section (0.19 mm for arabidopsis) has the preset's alpha, beta, phi")
    p.add_argument("--stations", type=int, default=21,
                   help="stations of the default profile (odd: one at mid-length)")
    p.add_argument("--x0-profile", choices=("similar", "fixed"), default="similar",
                   help="default profile's locule width: x0* = 0.335 L0* (geometrically similar "
                        "sections) or 0.67 mm everywhere")
    p.add_argument("--out", default=None, help="write a 3D picture (.png) or a film (.gif)")
    p.add_argument("--lambda-plus", type=finite_float, nargs="+", default=None,
                   help="hydrations of the .png panels (default: four across the front's range)")
    p.add_argument("--path", choices=("dehydration", "rehydration"), default="dehydration",
                   help="path of the .png configurations")
    p.add_argument("--frames", type=int, default=24, help="film frames per path (.gif)")
    p.add_argument("--fps", type=finite_float, default=8.0, help="film frames per second")
    p.add_argument("--range", type=finite_float, nargs=2, default=None, metavar=("DRY", "WET"),
                   help="film lambda_plus range (default: all closed to all open)")
    p.add_argument("--dpi", type=int, default=None, help="resolution (default 110 png, 80 gif)")
    p.add_argument("--json", action="store_true",
                   help='print {"stations": [{"z_mm", "L0_um", "x0_um", "opening", '
                        '"snap_through", "fold", "release"}, ...]} (null: no such transition)')
    p.set_defaults(func=cmd_anther)
