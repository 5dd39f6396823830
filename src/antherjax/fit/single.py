r"""Fits of single outlines: [`antherjax.fit_outline`][] and [`antherjax.fit_outlines`][].

For each outline:

1. **Screen** the cases on the shape library ([`antherjax.fit.library`][]): every candidate
   case's library walls are rigidly placed on the outline, and a case whose best misfit is
   more than `screen` times the best case's is not fitted.
2. **Fit** each remaining case with the case *forced* ([`antherjax.fit.curve`][]):
   Levenberg–Marquardt ([`antherjax.fit.lm`][]) on the weighted point-to-wall residual
   ([`antherjax.fit.misfit`][]) over the free parameters (on the scale of
   [`antherjax.fit.free`][]) and the rigid placement, from the case's best library member;
   `refine` gives the competitive unconverged candidates more rounds.
3. **Choose.** A solution is inadmissible if F < 0, s_c ∉ (0, 1], θ(1) > 3π/2 (case II) or
   the wall crosses the symmetry line ([`antherjax.solvers.shooting.inadmissibility`][], the
   check and the 1e-8 slack of the equilibria). The admissible converged candidate with the
   smallest misfit wins; all are reported in `candidates`.
4. **Robust scale.** With a robust loss, every case is fitted with the loss scale c = k·σ̂
   from the outline's own noise level σ̂ ([`antherjax.fit.diagnostics.outline_noise`][]),
   with the convex soft-L1 loss when the loss asked for is the redescending Cauchy (the
   default); the winner is then refitted (warm) with the loss asked for and c = k·s, s the
   robust scale of its distances (for soft-L1 and Huber only when c is off by over 25 %).
5. **Error bars** of the winner from the observed information of the (robust) cost and the
   M-estimator's sandwich, and identifiability ([`antherjax.fit.uncertainty`][]); a note
   when a closed wall is covered only in part.
6. **Diagnostics** ([`antherjax.fit.diagnostics`][]): outliers, `adequate` and `warnings`.
7. **Stability** (optional): whether the fitted configuration is the equilibrium the model
   reaches on a dehydration or rehydration path at the fitted parameters.

The transitions are computed once per call, at the start parameters: they only place the
library's λ0⁺ (and hence the start values and Newton anchors).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Sequence

import equinox as eqx
import numpy as np

from ..analysis.equilibrium import equilibrium
from ..analysis.transitions import transitions
from ..errors import AntherError, ConvergenceError, ParameterError
from ..model import rod
from ..model.constants import CASE_NAMES
from ..model.params import FIELDS, AntherParams
from ..solvers.numerics import DEFAULT, Numerics
from .casefit import (
    ORDER_EXCESS, CaseFit, Setup, Verdict, as_traced, case_specs, fit_case, judge, loss_scale,
    make_setup, misfits, rescaled,
)
from .curve import CaseState
from .diagnostics import diagnose, leverage, outline_noise
from .geometry import from_model_frame, rotate
from .library import best_starts, build_library
from .lm import LMSettings, converged, run_lm
from .misfit import (
    Problem, influence, outline_points, padded_size, prepare, slope,
)
from .outline import check_length, length_from, lengths_from
from .results import FitResult
from .uncertainty import error_bars, point_hessians, sandwich_parts

#: Below this fraction of the wall covered by the outline, a fit counts as partial.
PARTIAL = 0.9
#: `refine` continues unconverged candidates whose misfit is within this factor of the best.
COMPETITIVE = 3.0
def _to_outline_frame(points_model, rot, t, centre, L0_um, mirror):
    """Model-frame points (n, 2) → the outline's own frame (µm)."""
    back = from_model_frame(np.asarray(points_model), rot, t) * L0_um + centre
    if mirror:
        back = back * np.array([-1.0, 1.0])
    return back


def fitted_placement(res: FitResult, prob: Problem, L0_um, mirror) -> list:
    """Model-frame placement [rotation, tx, ty] that maps `prob.data` onto the fitted wall of
    `res` (the inverse of how `FitResult.placement` records it: the data-frame point
    `origin_um` maps to the model origin)."""
    rot = res.placement["rotation_rad"]
    origin = np.asarray(res.placement["origin_um"], dtype=float)
    if mirror:
        origin = origin * np.array([-1.0, 1.0])
    t = -rotate((origin - prob.centre) / L0_um, rot)
    return [rot, float(t[0]), float(t[1])]


def check_stable(params, lam, case, state: CaseState) -> bool:
    """Is the fitted (case, m0, F) the equilibrium reached on a dehydration or rehydration path?"""
    try:
        tr = transitions(params)  # its own numerics: see `casefit.make_setup`
    except ConvergenceError:
        return case == 3
    force = float(state.contact_force)
    for path in ("dehydration", "rehydration"):
        eq = equilibrium(params, lam, path=path, transitions=tr, throw=False)
        if not eq.converged or int(eq.case_code) != case:
            continue
        if case == 3:
            return True
        if abs(float(eq.contact_force) - force) < 1e-4 * (1 + abs(force)):
            return True
    return False


def _finish(outline, prob, best: CaseFit, verdict: Verdict, candidates, setup, mirror,
            ident_tol, check_stability, hessians, notes=()) -> FitResult:
    run, case, free = best.run, best.case, setup.free
    z, state = run.z, run.state
    ok, why = verdict.ok, verdict.note
    k, n = free.size, prob.n
    vals = [float(v) for v in free.natural(z)]
    scale, loss = float(best.args.scale), setup.loss
    # The sandwich of the M-estimator: the robust cost's observed information as the bread
    # (Gauss–Newton of r̃ where that is not usable), the points' own Hessians as the meat
    # (the first-order meat from the plain distances' Jacobian and ψ(d) where they are not).
    d = np.where(prob.sw > 0, run.d, 0.0)
    jac_d = run.jac / slope(d, scale, loss)[:, None]
    info, meat = sandwich_parts(hessians, prob.sw[:n], d[:n], scale, loss, run.jac.shape[1])
    cov, se, report = error_bars(jac_d, free.names, vals, free.log, prob.sw,
                                 prob.sw * influence(d, scale, loss), n, ident_tol,
                                 information=info, gauss_newton=run.jac.T @ run.jac, meat=meat)
    rot, t = float(z[k]), np.asarray(z[k + 1 : k + 3])
    L0_fit = float(run.L0_um)
    covered = float(np.ptp(run.foot[:n]))
    warnings = list(notes)
    if covered < PARTIAL and case != 3:
        text = (f"the outline covers {covered:.0%} of the wall: a closed (case "
                f"{CASE_NAMES[case]}) wall traced in part can slide along the part that is "
                "missing, which biases lambda_plus by up to about one error bar (recovery "
                "study, walls traced from s = 0.3: 80-90 % coverage of nominal 95 % intervals)")
        report = eqx.tree_at(lambda rep: rep.notes, report, report.notes + (text,))
        warnings.append(text)
    p_fit = free.set(best.start.p, z)
    lam_fit = float(p_fit[rod.LAMBDA_PLUS])
    try:
        fitted = AntherParams(**{n_: float(p_fit[i]) for i, n_ in enumerate(FIELDS)},
                              formulation=setup.params.formulation)
    except ParameterError as err:
        fitted, ok, why = setup.params, False, f"fitted parameters are not physical: {err}"
    stable = None
    if check_stability and ok:
        stable = check_stable(fitted, lam_fit, case, state)
    frame = dict(rot=rot, t=t, centre=prob.centre, L0_um=L0_fit, mirror=mirror)
    cx, cy = run.x, run.y
    ytop = max(float(np.max(cy)), 0.0) * 1.1 + 0.05
    message = "" if ok else (why or "the optimiser did not converge")
    if stable is False:
        message = ("the fitted configuration is an unstable or unreachable equilibrium at the "
                   "fitted parameters")
    data_um = outline_points(outline)
    diag = diagnose(data_um, run.d[:n], run.foot[:n], cx, cy, L0_fit, converged=bool(ok),
                    L0_given=setup.L0_um, L0_free=free.has_length, robust=loss != "linear",
                    lev=leverage(run.jac[:n]))
    return FitResult(
        names=free.names,
        values=dict(zip(free.names, vals)),
        stderr={n_: (None if n_ in report.not_identifiable else float(se[i]))
                for i, n_ in enumerate(free.names)},
        covariance=cov,
        case=CASE_NAMES[case],
        rms_um=verdict.rms,
        converged=bool(ok),
        params=fitted,
        lambda_plus=lam_fit,
        state={"moment_base": float(state.moment_base),
               "contact_force": float(state.contact_force),
               "contact_s": None if case == 3 else float(state.contact_s)},
        placement={"rotation_rad": rot, "mirror": bool(mirror),
                   # where the model's origin (foot of the symmetry line) lies in the data frame
                   "origin_um": [float(v) for v in _to_outline_frame(np.zeros((1, 2)), **frame)[0]]},
        identifiability=report,
        candidates=tuple(candidates),
        stable=stable,
        message=message,
        n_points=n,
        data_um=data_um,
        wall_um=_to_outline_frame(np.stack([cx, cy], -1), **frame),
        mirror_wall_um=_to_outline_frame(np.stack([-cx, cy], -1), **frame),
        symmetry_um=_to_outline_frame(np.array([[0.0, -0.05], [0.0, ytop]]), **frame),
        loss=loss,
        L0_um=L0_fit,
        outliers=diag.outliers,
        adequate=bool(diag.adequate),
        warnings=tuple(warnings) + diag.warnings + (
            (message,) if stable is False else ()),
        diagnostics=dict(diag.to_dict(), loss_scale_um=scale if loss != "linear" else None,
                         coverage=covered),
        residuals_um=np.asarray(run.d[:n], dtype=float),
        foot_s=np.asarray(run.foot[:n], dtype=float),
    )


def _fit_one(outline, prob, setup, libs, specs, settings, *, lam_given, screen, refine, mirror,
             ident_tol, check_stability, say) -> FitResult:
    """Screen the cases on the shape library, fit the competitive ones, keep the best."""
    starts = best_starts(prob, libs, setup.params, setup.tr, specs[3].wall,
                         from_curvature="lambda_plus" in setup.free.names and lam_given is None)
    L0 = setup.L0_um
    scale = 1.0 if setup.loss == "linear" else loss_scale(setup, outline_noise(
        outline_points(outline)))
    scan_rms = {c: math.sqrt(max(s.cost, 0.0)) * L0 for c, s in starts.items()}
    best_scan = min(scan_rms.values(), default=math.inf)
    entries, fits = {}, {}
    for case in setup.case_codes:
        name = CASE_NAMES[case]
        if case not in starts:
            entries[case] = {"case": name, "rms": None, "admissible": False,
                             "converged": False, "note": "no start equilibrium"}
            continue
        if screen is not None and scan_rms[case] > screen * best_scan:
            entries[case] = {"case": name, "rms": None, "admissible": False, "converged": False,
                             "scan_rms": scan_rms[case], "screened": True,
                             "note": f"screened out: library misfit {scan_rms[case]:.3g} um "
                                     f"> {screen:g} x the best case's {best_scan:.3g} um"}
            continue
        t_start = time.perf_counter()
        fits[case] = fit_case(starts[case], prob, setup, specs[case], settings, scale)
        say(f"case {name}: fitted in {time.perf_counter() - t_start:.2f} s "
            f"(rms {misfits(fits[case].run, prob)[0]:.3g} um)")
    for _ in range(refine):
        misfit = {c: misfits(f.run, prob)[1] for c, f in fits.items()}
        best_rms = min(misfit.values(), default=math.inf)
        todo = [c for c, f in fits.items()
                if not converged(f.run, prob) and misfit[c] <= COMPETITIVE * best_rms]
        if not todo:
            break
        for case in todo:
            fit = fits[case]
            new = run_lm(fit.run.z, fit.args, specs[case], settings)
            fits[case] = fit._replace(run=new, steps=fit.steps + new.steps)
    best = None
    for case, fit in fits.items():
        verdict = judge(fit, prob)
        if best is None or verdict.rank < best[1].rank:
            best = (fit, verdict)
    if best is None:
        raise ConvergenceError("no case could be started for this outline "
                               "(no start equilibrium at the start parameters)")
    fit = rescaled(best[0], prob, setup, specs[best[0].case]._replace(loss=setup.loss),
                   settings)
    fit, order_note = as_traced(fit, fits, prob, setup, libs, specs, settings,
                                "lambda_plus" in setup.free.names and lam_given is None)
    final = specs[fit.case]._replace(loss=setup.loss)
    fits[fit.case] = fit
    for case, f in fits.items():
        verdict = judge(f, prob)
        entries[case] = {"case": CASE_NAMES[case], "rms": verdict.rms,
                         "admissible": verdict.admissible, "converged": verdict.converged,
                         "steps": f.steps}
        if verdict.note:
            entries[case]["note"] = verdict.note
        entries[case]["scan_rms"] = scan_rms[case]
        if case == fit.case:
            best = (f, verdict)
    fit, verdict = best
    hessians = point_hessians(fit.run.z, fit.args, final)
    return _finish(outline, prob, fit, verdict, [entries[c] for c in setup.case_codes], setup,
                   mirror, ident_tol, check_stability, hessians,
                   notes=(order_note,) if order_note else ())


def fit_outline(
    outline,
    L0_um: float | None = None,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    loss: str = "cauchy",
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool | str = False,
    weights: str = "uniform",
    check_stability: bool = True,
    n_model: int = 161,
    max_steps: int = 60,
    tol: float = 1e-5,
    ident_tol: float = 1e-4,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    refine: int = 0,
    screen: float | None = 2.0,
    progress=None,
) -> FitResult:
    r"""Fit the wall model to one traced outline.

    **Arguments:**

    - `outline`: an [`antherjax.Outline`][] or an (n, 2) array of points (µm, base → tip).
    - `L0_um`: the wall's reference length $L_0^*$ in µm — the length of the wall at the
      reference state, *not* the traced length (which is about λ·L0*); it sets the scale.
      `None`: the `L0_um` line of the outline's metadata. Fixed unless `"L0"` is in `free`,
      when it is the start value.
    - `params`: fixed values of the parameters that are not free, and start values of those
      that are (default: the lily preset).
    - `free`: names to fit (`AntherParams` fields, `"lambda_plus"` and `"L0"`), e.g.
      `("lambda_plus",)`, `"lambda_plus,phi"` or `("lambda_plus", "L0")`.
    - `loss`: `"cauchy"` (default; robust and redescending: every case is fitted with the
      convex soft-L1 loss, scale from the outline's own noise level, then the winner with the
      Cauchy loss, scale from its robust residual scale — points far off the wall end up with
      no influence), `"soft_l1"` (pseudo-Huber) or `"huber"` (bounded influence), or
      `"linear"` (plain least squares). Error bars come from the matching sandwich
      covariance; points more than 4 robust scales off the wall are reported in `outliers`.
    - `lambda_plus`: start value (free) or fixed value (not free) of λ0⁺; when free and `None`,
      each case starts from the member of the shape library (below) that fits the outline best.
    - `cases`: configurations to try; the admissible best fit wins (all are in `candidates`).
    - `screen`: the cases are first compared on a shape library (`N_LIBRARY` equilibria per
      case across its λ0⁺ region at the start parameters, each rigidly placed on the outline);
      a case whose best library misfit is more than `screen` times the best case's is not
      fitted (its candidate says so). `None` fits every case.
    - `mirror`: `False` (the outline follows the convention of `antherjax.fit.outline`), `True`
      (it is the mirror locule), or `"auto"` (fit both, keep the better — not meaningful for a
      circular open wall, whose mirror image is another circular arc).
    - `weights`: `"uniform"` (default: every click counts alike, the tracing noise being
      independent per click) or `"arclength"` (each point weighted by its share of the
      outline's length, so that a densely clicked stretch does not dominate; it loses
      precision on unevenly clicked walls: docs/fitting.md, "Weights").
    - `check_stability`: also check that the fitted configuration is the one the model reaches
      on a dehydration or rehydration path at the fitted parameters (one transitions solve).
    - `n_model`: points of the model polyline; `max_steps`, `tol`: Levenberg–Marquardt budget
      per round and (relative and absolute) tolerance; `refine`: extra rounds for the
      competitive candidates (see [`antherjax.fit_outlines`][]); `ident_tol`: relative singular value below which
      a direction counts as not identifiable.
    - `numerics`: solver settings of the fitted walls; inside the fit, Newton is capped at
      `max_newton` steps (it starts from a first-order prediction, so a solve that needs more
      is a step that Levenberg–Marquardt should reject anyway). The transitions that place
      the shape library and check stability keep [`antherjax.transitions`][]' own.
    - `progress`: optional callable receiving progress messages.

    **Returns:** a [`antherjax.FitResult`][].
    """
    L0_um = length_from([outline], L0_um)
    kwargs = dict(free=free, loss=loss, lambda_plus=lambda_plus, cases=cases, weights=weights,
                  check_stability=check_stability, n_model=n_model, max_steps=max_steps, tol=tol,
                  ident_tol=ident_tol, numerics=numerics, max_newton=max_newton,
                  refine=refine, screen=screen, progress=progress)
    return fit_outlines([outline], L0_um, params, mirror=mirror, **kwargs)[0]


def fit_outlines(
    outlines,
    L0_um: float | None = None,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    loss: str = "cauchy",
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool | str = False,
    weights: str = "uniform",
    check_stability: bool = True,
    n_model: int = 161,
    max_steps: int = 60,
    tol: float = 1e-5,
    ident_tol: float = 1e-4,
    numerics: Numerics = DEFAULT,
    max_newton: int = 12,
    refine: int = 0,
    screen: float | None = 2.0,
    progress=None,
) -> list:
    """Fit many outlines of the same wall model (the same `params` and free names);
    arguments as [`antherjax.fit_outline`][], except that `L0_um` may also be a sequence, one
    length per outline (`None` entries: that outline's `L0_um` metadata line).

    The shape library (`N_LIBRARY` equilibria per case at the start parameters) is computed
    once and shared, and the outlines are padded to one length, so all share one compiled
    program: each outline is screened on the library and fitted in the cases that pass the
    screen, one after another (a sequential loop, not `vmap`: under `vmap` every outline's
    adaptive shooting and Levenberg–Marquardt loop would run for as long as the slowest
    one's). Progress goes to `progress` about once a second. **Returns:** a list of
    `FitResult`, in the order of `outlines`.
    """
    return list(iter_fits(
        outlines, L0_um, params, free=free, loss=loss, lambda_plus=lambda_plus, cases=cases,
        mirror=mirror, weights=weights, check_stability=check_stability, n_model=n_model,
        max_steps=max_steps, tol=tol, ident_tol=ident_tol, numerics=numerics,
        max_newton=max_newton, refine=refine, screen=screen, progress=progress))


def iter_fits(outlines, L0_um=None, params=None, *, errors: str = "raise", free="lambda_plus",
              loss="cauchy", lambda_plus=None, cases=("I", "II", "III"), mirror=False,
              weights="uniform", check_stability=True, n_model=161, max_steps=60, tol=1e-5,
              ident_tol=1e-4, numerics=DEFAULT, max_newton=12, refine=0, screen=2.0,
              progress=None):
    """[`antherjax.fit_outlines`][] one outline at a time: yields each outline's `FitResult`
    as soon as it is fitted. With `errors="yield"`, an outline that cannot be fitted (its
    `AntherError`: no length, too few points, no case started; or a numerical failure, an
    `ArithmeticError`, `ValueError` or `RuntimeError`) yields that exception instead and the
    others go on; arguments shared by all outlines are still checked first and
    raise."""
    if errors not in ("raise", "yield"):
        raise ParameterError(f"errors must be 'raise' or 'yield', got {errors!r}")
    if screen is not None and not (isinstance(screen, (int, float)) and screen >= 1):
        raise ParameterError(f"screen must be None or a factor >= 1, got {screen!r}")
    if mirror not in (False, True, "auto"):
        raise ParameterError(f"mirror must be False, True or 'auto', got {mirror!r}")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ParameterError(f"max_steps must be a positive integer, got {max_steps!r}")
    outlines = list(outlines)
    if not outlines:
        raise ParameterError("no outlines to fit")
    if L0_um is not None and not isinstance(L0_um, (list, tuple, np.ndarray)):
        check_length(L0_um)  # one length for all outlines: check it now
    # Lengths and point sets are per outline: a bad one is that outline's error.
    if errors == "raise":
        lengths = lengths_from(outlines, L0_um)
    else:
        per = ([L0_um] * len(outlines) if L0_um is None or isinstance(L0_um, (int, float))
                 else list(L0_um))
        if len(per) != len(outlines):
            raise ParameterError(f"{len(per)} lengths L0_um for {len(outlines)} outlines")
        lengths = []
        for o, one in zip(outlines, per):
            try:
                lengths.append(length_from([o], one))
            except ParameterError as err:
                lengths.append(err)
    # The length is checked per outline (`make_length`); 1.0 stands in for it here.
    setup = make_setup(1.0, params, free, cases, lambda_plus, loss)
    say = progress or (lambda msg: None)
    sizes = []
    for o in outlines:
        try:
            sizes.append(len(outline_points(o)))
        except ParameterError:
            if errors == "raise":
                raise
    n_pad = padded_size(max(sizes, default=1))
    specs = case_specs(setup, numerics._replace(max_newton=max_newton), n_model)
    settings = LMSettings(max_steps, tol)
    t_start = time.perf_counter()
    libs = {case: build_library(setup.params, setup.tr, lambda_plus, specs[case].wall)
            for case in setup.case_codes}
    say(f"shape library ({sum(len(lb.lams) for lb in libs.values() if lb is not None)} "
        f"equilibria) in {time.perf_counter() - t_start:.2f} s")
    single = len(outlines) == 1
    t_start = last = time.perf_counter()
    for i, (outline, L0) in enumerate(zip(outlines, lengths)):
        try:
            if isinstance(L0, Exception):
                raise L0
            here = make_length(setup, L0)

            def fit_side(m, setup=here, report=say if single else (lambda msg: None)):
                prob = prepare(outline, setup.L0_um, m, weights, n_pad)
                return _fit_one(outline, prob, setup, libs, specs, settings,
                                lam_given=lambda_plus, screen=screen, refine=refine, mirror=m,
                                ident_tol=ident_tol, check_stability=check_stability,
                                say=report)

            fits = [fit_side(m) for m in ((False, True) if mirror == "auto" else (bool(mirror),))]
            ok = [r for r in fits if r.converged] or fits
            result = min(ok, key=lambda r: (not r.adequate, r.rms_um))
            if (result.case == "III" and 3 in here.case_codes and result.foot_s is not None
                    and float(np.ptp(result.foot_s)) < PARTIAL):
                result = _other_side(result, fits, mirror, lambda m: fit_side(
                    m, here._replace(case_codes=(3,)), lambda msg: None))
        except Exception as err:  # noqa: BLE001 - in a batch, one outline's failure is its own
            if errors == "raise" or not isinstance(err, (AntherError, ArithmeticError,
                                                         ValueError, RuntimeError)):
                raise
            result = err
        yield result
        now = time.perf_counter()
        if not single and (now - last > 1.0 or i + 1 == len(outlines)):
            say(f"fitted {i + 1}/{len(outlines)} outlines in {now - t_start:.1f} s")
            last = now


def _other_side(result, fits, mirror, fit_open) -> FitResult:
    """`result` (an open wall) with a warning where the outline does not tell which side of
    the anther its locule lies on.

    An open wall is a circular arc, and an arc's mirror image is the same arc turning the
    other way. Whole walls are told apart by the base (read as the other locule, a whole wall
    runs tip → base and `as_traced` refits it to the same values), so only walls covered
    below `PARTIAL` are checked; an arc traced in part fits as well read
    as the other locule — mirrored, or with the y axis the other way up as in image
    coordinates — with the curvature and so λ0⁺ − λ0⁻ reversed (λ0⁺ ≈ 0.75 for 1.25 on the
    lily, same rms). So the case III fit of the other side is made (or taken from
    `mirror="auto"`'s pair), and where it fits about as well (misfit within `ORDER_EXCESS`
    noise variances of the winner's), the side the caller gave wins (with `"auto"`, the
    file's own, `mirror=False`) and a warning gives the other reading. `fit_open(mirror)`
    fits the outline in case III alone on the side given."""
    side = bool(result.placement.get("mirror"))
    other = [r for r in fits if r is not result and r.case == "III"
             and bool(r.placement.get("mirror")) != side]
    alt = other[0] if other else fit_open(not side)
    if not (alt.converged and alt.adequate and alt.case == "III"):
        return result
    n = max(result.n_points, 1)
    excess = n * (alt.rms_um**2 - result.rms_um**2) / max(result.rms_um, 1e-12) ** 2
    if excess >= ORDER_EXCESS:
        return result
    # A whole wall read as the other locule runs tip -> base and is refitted the right way
    # round (`as_traced`): the same values, and so no ambiguity to report.
    if all(abs(alt.values[nm] - result.values[nm]) <= 2.0 * max(
            result.stderr.get(nm) or 0.0, alt.stderr.get(nm) or 0.0) for nm in result.names):
        return result
    if mirror == "auto" and side:  # ambiguous: the file's own side decides
        result, alt, excess = alt, result, -excess
    shown = round(excess, 1) + 0.0  # no "-0.0"

    def reading(r):
        return ", ".join(f"{nm} = {r.values[nm]:.4g}" for nm in r.names)

    keep = "the mirror locule (mirror=True)" if result.placement.get("mirror") else \
        "the file's side (mirror=False)"
    text = (f"this open (case III) wall is a circular arc that does not show which side of the "
            f"anther its locule lies on: read as the other locule (mirrored, or with the y axis "
            f"the other way up) it fits about as well (its misfit differs by {shown:+.1f} "
            f"noise variances, under {ORDER_EXCESS:g}) with {reading(alt)} instead of "
            f"{reading(result)}; the fit keeps {keep}: check which side of the symmetry line "
            "the locule lies on (--mirror)")
    return dataclasses.replace(result, warnings=tuple(result.warnings) + (text,))


def make_length(setup: Setup, L0_um) -> Setup:
    """`setup` for an outline of reference length `L0_um` (µm; checked)."""
    return setup._replace(L0_um=check_length(L0_um))
