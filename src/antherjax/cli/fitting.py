"""The fitting commands: `antherjax fit FILE [FILE ...]` and `antherjax posterior FILE`."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import threading
import time

from .args import params_from


def _save_plot(res, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = res.plot().figure
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)


def _compiling_notice() -> threading.Timer:
    timer = threading.Timer(
        1.0, lambda: print("antherjax: fitting (the first run compiles, about a minute)...",
                           file=sys.stderr, flush=True))
    timer.daemon = True
    timer.start()
    return timer


def _fit_options(args) -> dict:
    return dict(free=args.free, lambda_plus=args.lambda_plus,
                cases=tuple(c.strip() for c in args.cases.split(",") if c.strip()),
                mirror={"no": False, "yes": True, "auto": "auto"}[args.mirror], loss=args.loss)


def cmd_fit(args) -> int:
    """`antherjax fit`: one file (a report, or `--json`), or a batch (rows)."""
    if len(args.files) > 1 or args.out:
        return _fit_batch(args)
    from ..fit.outline import read_outline
    from ..fit.single import fit_outline

    outline = read_outline(args.files[0], pixel_size_um=args.pixel_size)
    params = params_from(args)
    start = time.perf_counter()

    def progress(message):
        if time.perf_counter() - start > 1.0:
            print(f"antherjax: {message}", file=sys.stderr, flush=True)

    timer = _compiling_notice()
    try:
        res = fit_outline(outline, args.L0, params, progress=progress, **_fit_options(args))
    finally:
        timer.cancel()
    progress(f"done in {time.perf_counter() - start:.1f} s")
    if args.plot:
        _save_plot(res, args.plot)
    for text in res.warnings:
        print(f"antherjax: warning: {text}", file=sys.stderr)
    if args.json:
        print(json.dumps(res.to_dict()))
    else:
        print(f"outline       {outline.source} ({outline.n} points, {outline.length_um:.0f} um)")
        print("\n".join(res.report_lines(L0_from="--L0" if args.L0 else "the file's L0_um")))
        if args.plot:
            print(f"plot                  {args.plot}")
    return 0 if res.converged else 3


def _plain(value):
    """JSON has no NaN: a non-finite number is null."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _fit_batch(args) -> int:
    from ..fit.batch import CsvRows, fit_files

    params = params_from(args)
    options = _fit_options(args)
    if args.plot:
        os.makedirs(args.plot, exist_ok=True)
    objects, stems, done = [], {}, []

    def on_row(row, res):
        done.append(row)
        if res is not None and args.plot:
            stem = os.path.splitext(os.path.basename(row["file"]))[0]
            stems[stem] = stems.get(stem, 0) + 1
            name = stem if stems[stem] == 1 else f"{stem}-{stems[stem]}"
            _save_plot(res, os.path.join(args.plot, f"{name}.png"))
        if args.json:
            obj = {"file": row["file"], **res.to_dict()} if res is not None else {
                "file": row["file"], "error": row["error"]}
            objects.append(obj)
        if sink is not None:
            sink.write(row)
        if row["error"]:
            from tqdm import tqdm

            # Through tqdm, so that the progress bar is redrawn below the line.
            tqdm.write(f"antherjax: {row['file']}: error: {row['error']}", file=sys.stderr)

    sink = CsvRows(args.out, args.free) if args.out else None
    timer = _compiling_notice() if len(args.files) == 1 else None
    start = time.perf_counter()
    interrupted = False
    with contextlib.ExitStack() as stack:
        if timer is not None:
            stack.callback(timer.cancel)
        if sink is not None:
            stack.enter_context(sink)
        try:
            rows = fit_files(args.files, args.L0, params, pixel_size_um=args.pixel_size,
                             on_row=on_row, **options)
        except KeyboardInterrupt:  # the finished rows are reported (and were written)
            rows, interrupted = done, True
    failed = sum(1 for r in rows if r["error"])
    unconverged = sum(1 for r in rows if not r["error"] and not r["converged"])
    inadequate = sum(1 for r in rows if not r["error"] and not r["adequate"])
    if args.json:
        print(json.dumps([{k: _plain(v) for k, v in o.items()} for o in objects]))
    else:
        _print_table(rows, args)
    print(f"antherjax: {len(rows)} files in {time.perf_counter() - start:.1f} s: "
          f"{len(rows) - failed} fitted ({unconverged} not converged, {inadequate} not "
          f"adequate), {failed} failed" + (f"; rows in {args.out}" if args.out else ""),
          file=sys.stderr)
    if interrupted:
        print(f"antherjax: interrupted after {len(rows)} of {len(args.files)} files",
              file=sys.stderr)
        return 130
    return 2 if failed else (3 if unconverged else 0)


def _print_table(rows, args) -> None:
    from ..fit.free import FreeMap

    names = FreeMap.of(args.free, length=True).names
    head = f"{'file':28s} {'case':4s} " + " ".join(f"{n:>22s}" for n in names)
    print(head + f" {'rms_um':>8s} {'conv':>5s} {'adeq':>5s}")
    for r in rows:
        label = os.path.basename(r["file"])[-28:]
        if r["error"]:
            print(f"{label:28s} error: {r['error']}")
            continue
        cells = []
        for n in names:
            se = r[f"{n}_stderr"]
            cells.append(f"{r[n]:.5g} +/- {se:.2g}" if se is not None else f"{r[n]:.5g} (n.i.)")
        print(f"{label:28s} {r['case']:4s} " + " ".join(f"{c:>22s}" for c in cells)
              + f" {r['rms_um']:8.3g} {str(r['converged']):>5s} {str(r['adequate']):>5s}")


def cmd_posterior(args) -> int:
    """`antherjax posterior FILE`: NUTS draws of the free parameters."""
    from ..fit.outline import read_outline
    from ..fit.posterior import check_counts, check_target_accept, sample_posterior
    from ..fit.priors import parse_priors
    from ..fit.free import FreeMap

    # Bad names, priors and counts fail here, before the file is read or anything compiles.
    fmap = FreeMap.of(args.free)
    parse_priors(fmap, args.prior or [])
    check_counts(args.draws, args.chains, args.warmup, 16, 40)
    check_target_accept(args.target_accept)
    outline = read_outline(args.file, pixel_size_um=args.pixel_size)
    params = params_from(args)
    print(f"antherjax: point fit, then {args.chains} x {args.draws} NUTS draws "
          "(the first run compiles, a few minutes)...", file=sys.stderr, flush=True)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the result's warnings are printed below
        post = sample_posterior(
            outline, args.L0, params, free=fmap.names, draws=args.draws, chains=args.chains,
            seed=args.seed, warmup=args.warmup, prior=args.prior or None,
            mirror=args.mirror == "yes", progress=not args.json,
            target_accept=args.target_accept)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        plt.close(post.plot(args.plot))
    if args.json:
        print(json.dumps(post.to_dict()))
    else:
        print(f"outline       {outline.source} ({outline.n} points), case {post.case}, "
              f"noise {post.noise_um:.3g} um")
        print(f"{'':14s}{'mean':>10s} {'sd':>9s} {'5%':>10s} {'95%':>10s} {'R-hat':>7s} "
              f"{'ESS':>6s}   point fit")
        for name in post.names:
            q = post.summary[name]
            v, se = post.laplace[name]
            fit_txt = f"{v:.5g} +/- {se:.3g}" if se is not None else f"{v:.5g}"
            print(f"{name:14s}{q['mean']:10.5g} {q['sd']:9.3g} {q['q05']:10.5g} "
                  f"{q['q95']:10.5g} {q['rhat']:7.3f} {q['ess']:6.0f}   {fit_txt}")
        for i, a in enumerate(post.names):
            for j in range(i + 1, len(post.names)):
                print(f"correlation   {a}, {post.names[j]}: {post.correlation[i, j]:+.3f}")
        print(f"draws         {post.chains} x {post.draws} (warm-up {post.warmup}, target "
              f"acceptance {post.target_accept:g}), {post.divergences} divergences, "
              f"{post.time_s:.1f} s")
        for note in post.warnings:
            print(f"warning: {note}")
        if args.plot:
            print(f"plot          {args.plot}")
    if post.interrupted:  # the draws finished before Ctrl-C were summarised above
        print(f"antherjax: interrupted; the summary is of the first {post.draws} draws of "
              "each chain, finished before Ctrl-C", file=sys.stderr)
        return 130
    return 0


