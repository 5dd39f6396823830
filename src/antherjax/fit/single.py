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
4. **Error bars** of the winner from the observed information and identifiability
   ([`antherjax.fit.uncertainty`][]); a note when a closed wall is covered only in part.
5. **Stability** (optional): whether the fitted configuration is the equilibrium the model
   reaches on a dehydration or rehydration path at the fitted parameters.

The transitions are computed once per call, at the start parameters: they only place the
library's λ0⁺ (and hence the start values and Newton anchors).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..analysis.equilibrium import equilibrium
from ..analysis.transitions import transitions
from ..errors import ConvergenceError, ParameterError
from ..model import rod
from ..model.constants import CASE_CODES, CASE_NAMES
from ..model.params import FIELDS, AntherParams
from ..solvers import shooting
from ..solvers.numerics import DEFAULT, Numerics
from .curve import CaseState, WallSpec
from .free import FreeMap
from .geometry import coverage, from_model_frame, rotate
from .library import Start, best_starts, build_library
from .lm import LMRun, LMSettings, converged, run_lm
from .misfit import MisfitSpec, Problem, ResidualArgs, outline_points, padded_size, prepare, rms
from .results import FitResult
from .uncertainty import error_bars, observed_information

#: Below this fraction of the wall covered by the outline, a fit counts as partial.
PARTIAL = 0.9
#: `refine` continues unconverged candidates whose misfit is within this factor of the best.
COMPETITIVE = 3.0


class Setup(NamedTuple):
    """What one call fixes for all its outlines."""

    free: FreeMap
    case_codes: tuple  # the cases to try, in the order given
    params: AntherParams  # start (and fixed) values
    tr: object  # the transitions of `params`, or None (no closed family: only case III)
    L0_um: float


def make_setup(L0_um, params, free, cases, lambda_plus, numerics) -> Setup:
    """Validate the arguments shared by the outlines of a call and locate the transitions."""
    free = FreeMap.of(free)
    if not (isinstance(L0_um, (int, float)) and math.isfinite(L0_um) and L0_um > 0):
        raise ParameterError(f"L0 must be a positive length in micrometres, got {L0_um!r}")
    params = AntherParams.lily() if params is None else params
    codes = []
    for c in cases:
        if c not in CASE_CODES:
            raise ParameterError(f"unknown case {c!r}: choose from I, II, III")
        codes.append(CASE_CODES[c])
    if lambda_plus is None and "lambda_plus" not in free.names:
        raise ParameterError("lambda_plus is not free: give its value")
    try:
        tr = transitions(params, numerics=numerics)
    except ConvergenceError:
        tr = None  # no closed family at the start parameters: only case III can be started
    return Setup(free, tuple(codes), params, tr, float(L0_um))


def case_specs(setup: Setup, numerics: Numerics, n_model: int) -> dict:
    """The `MisfitSpec` of every case tried, and of case III (the curvature start needs its
    wall even when case III is not tried)."""
    return {case: MisfitSpec(WallSpec(case, setup.params.formulation, numerics, n_model),
                             setup.free)
            for case in (*setup.case_codes, 3)}


class CaseFit(NamedTuple):
    """One forced case's Levenberg–Marquardt fit of an outline (host side)."""

    case: int
    run: LMRun
    steps: int  # over all rounds
    args: ResidualArgs
    start: Start


class Verdict(NamedTuple):
    """How a `CaseFit` fared."""

    rms: float  # µm
    converged: bool
    admissible: bool
    note: str  # why it is inadmissible ("" if it is not)

    @property
    def ok(self) -> bool:
        return self.admissible and self.converged

    @property
    def rank(self) -> tuple:
        """Sort key: admissible and converged first, then the smaller misfit."""
        return (not self.ok, self.rms if math.isfinite(self.rms) else math.inf)


def admissibility_note(case: int, state: CaseState) -> str:
    """"" if the fitted equilibrium is admissible, else why not (with the offending value)."""
    code = int(shooting.inadmissibility(
        case, jnp.asarray(state.contact_force), jnp.asarray(state.contact_s),
        jnp.asarray(state.tip_angle), jnp.asarray(state.min_x)))
    detail = {3: f": s_c = {state.contact_s:.3g}", 4: f" F = {state.contact_force:.3g}"}
    return shooting.INADMISSIBLE[code] + detail.get(code, "")


def fit_case(start: Start, prob: Problem, setup: Setup, spec: MisfitSpec,
             settings: LMSettings) -> CaseFit:
    """Levenberg–Marquardt of one outline with `spec`'s case forced, from a library start
    (its parameters, placement and unknowns as the Newton anchor)."""
    z0 = setup.free.pack(start.p, start.rotation, start.translation)
    args = ResidualArgs.of(start.p, start.p, start.u, prob, setup.L0_um)
    run = run_lm(z0, args, spec, settings)
    return CaseFit(spec.wall.case, run, run.steps, args, start)


def judge(fit: CaseFit, prob: Problem) -> Verdict:
    """Misfit, convergence and admissibility of a forced-case fit."""
    note = admissibility_note(fit.case, fit.run.state)
    return Verdict(rms(fit.run.r, prob), converged(fit.run, prob), not note, note)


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


def check_stable(params, lam, case, state: CaseState, numerics) -> bool:
    """Is the fitted (case, m0, F) the equilibrium reached on a dehydration or rehydration path?"""
    try:
        tr = transitions(params, numerics=numerics)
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
            ident_tol, check_stability, numerics, information) -> FitResult:
    run, case, free = best.run, best.case, setup.free
    z, state = run.z, run.state
    ok, why = verdict.ok, verdict.note
    k = free.size
    vals = [float(v) for v in free.natural(z)]
    cov, se, report = error_bars(run.jac, free.names, vals, free.log, prob.sw, run.r, prob.n,
                                 ident_tol, information=information)
    rot, t = float(z[k]), np.asarray(z[k + 1 : k + 3])
    covered = coverage(prob.data[: prob.n], rot, t, run.x, run.y)
    if covered < PARTIAL and case != 3:
        report = eqx.tree_at(lambda rep: rep.notes, report, report.notes + (
            f"the outline covers {covered:.0%} of the wall: error bars of closed (case "
            f"{CASE_NAMES[case]}) walls traced in part are linearised and too narrow "
            "(recovery study: 75-85 % coverage of nominal 95 % intervals)",))
    p_fit = free.set(best.start.p, z)
    lam_fit = float(p_fit[rod.LAMBDA_PLUS])
    try:
        fitted = AntherParams(**{n: float(p_fit[i]) for i, n in enumerate(FIELDS)},
                              formulation=setup.params.formulation)
    except ParameterError as err:
        fitted, ok, why = setup.params, False, f"fitted parameters are not physical: {err}"
    stable = None
    if check_stability and ok:
        stable = check_stable(fitted, lam_fit, case, state, numerics)
    frame = dict(rot=rot, t=t, centre=prob.centre, L0_um=setup.L0_um, mirror=mirror)
    cx, cy = run.x, run.y
    ytop = max(float(np.max(cy)), 0.0) * 1.1 + 0.05
    message = "" if ok else (why or "the optimiser did not converge")
    if stable is False:
        message = ("the fitted configuration is an unstable or unreachable equilibrium at the "
                   "fitted parameters")
    return FitResult(
        names=free.names,
        values=dict(zip(free.names, vals)),
        stderr={n: (None if n in report.not_identifiable else float(se[i]))
                for i, n in enumerate(free.names)},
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
        n_points=prob.n,
        data_um=outline_points(outline),
        wall_um=_to_outline_frame(np.stack([cx, cy], -1), **frame),
        mirror_wall_um=_to_outline_frame(np.stack([-cx, cy], -1), **frame),
        symmetry_um=_to_outline_frame(np.array([[0.0, -0.05], [0.0, ytop]]), **frame),
    )


def _fit_one(outline, prob, setup, libs, specs, settings, *, lam_given, screen, refine, mirror,
             ident_tol, check_stability, numerics, say) -> FitResult:
    """Screen the cases on the shape library, fit the competitive ones, keep the best."""
    starts = best_starts(prob, libs, setup.params, setup.tr, specs[3].wall,
                         from_curvature="lambda_plus" in setup.free.names and lam_given is None)
    L0 = setup.L0_um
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
        fits[case] = fit_case(starts[case], prob, setup, specs[case], settings)
        say(f"case {name}: fitted in {time.perf_counter() - t_start:.2f} s "
            f"(rms {rms(fits[case].run.r, prob):.3g} um)")
    for _ in range(refine):
        misfit = {c: rms(f.run.r, prob) for c, f in fits.items()}
        misfit = {c: v if math.isfinite(v) else math.inf for c, v in misfit.items()}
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
        entries[case] = {"case": CASE_NAMES[case], "rms": verdict.rms,
                         "admissible": verdict.admissible, "converged": verdict.converged,
                         "steps": fit.steps}
        if verdict.note:
            entries[case]["note"] = verdict.note
        entries[case]["scan_rms"] = scan_rms[case]
        if best is None or verdict.rank < best[1].rank:
            best = (fit, verdict)
    if best is None:
        raise ConvergenceError("no case could be started for this outline "
                               "(no start equilibrium at the start parameters)")
    fit, verdict = best
    info = observed_information(fit.run.z, fit.args, specs[fit.case])
    return _finish(outline, prob, fit, verdict, [entries[c] for c in setup.case_codes], setup,
                   mirror, ident_tol, check_stability, numerics, info)


def fit_outline(
    outline,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool | str = False,
    weights: str = "arclength",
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
    - `L0_um`: the wall length $L_0^*$ in µm (sets the scale; not fitted).
    - `params`: fixed values of the parameters that are not free, and start values of those
      that are (default: the lily preset).
    - `free`: names to fit (`AntherParams` fields and `"lambda_plus"`), e.g. `("lambda_plus",)`
      or `"lambda_plus,phi"`.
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
    - `weights`: `"arclength"` (each point weighted by its share of the outline) or `"uniform"`.
    - `check_stability`: also check that the fitted configuration is the one the model reaches
      on a dehydration or rehydration path at the fitted parameters (one transitions solve).
    - `n_model`: points of the model polyline; `max_steps`, `tol`: Levenberg–Marquardt budget
      per round and (relative and absolute) tolerance; `refine`: extra rounds for the
      competitive candidates (see [`antherjax.fit_outlines`][]); `ident_tol`: relative singular value below which
      a direction counts as not identifiable.
    - `numerics`: solver settings; inside the fit, Newton is capped at `max_newton` steps
      (it starts from a first-order prediction, so a solve that needs more is a step that
      Levenberg–Marquardt should reject anyway).
    - `progress`: optional callable receiving progress messages.

    **Returns:** a [`antherjax.FitResult`][].
    """
    kwargs = dict(free=free, lambda_plus=lambda_plus, cases=cases, weights=weights,
                  check_stability=check_stability, n_model=n_model, max_steps=max_steps, tol=tol,
                  ident_tol=ident_tol, numerics=numerics, max_newton=max_newton,
                  refine=refine, screen=screen, progress=progress)
    if mirror == "auto":
        results = [fit_outline(outline, L0_um, params, mirror=m, **kwargs) for m in (False, True)]
        ok = [r for r in results if r.converged] or results
        return min(ok, key=lambda r: r.rms_um)
    return fit_outlines([outline], L0_um, params, mirror=mirror, **kwargs)[0]


def fit_outlines(
    outlines,
    L0_um: float,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus",),
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    mirror: bool = False,
    weights: str = "arclength",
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
    """Fit many outlines of the same wall model (the same `L0_um`, `params` and free names);
    arguments as [`antherjax.fit_outline`][].

    The shape library (`N_LIBRARY` equilibria per case at the start parameters) is computed
    once and shared: each outline is screened on it and fitted in the cases that pass the
    screen, one after another (a sequential loop, not `vmap`: under `vmap` every outline's
    adaptive shooting and Levenberg–Marquardt loop would run for as long as the slowest
    one's). Progress goes to `progress` about once a second. **Returns:** a list of
    `FitResult`, in the order of `outlines`.
    """
    if screen is not None and not (isinstance(screen, (int, float)) and screen >= 1):
        raise ParameterError(f"screen must be None or a factor >= 1, got {screen!r}")
    setup = make_setup(L0_um, params, free, cases, lambda_plus, numerics)
    say = progress or (lambda msg: None)
    outlines = list(outlines)
    if not outlines:
        raise ParameterError("no outlines to fit")
    n_pad = padded_size(max(len(outline_points(o)) for o in outlines))
    probs = [prepare(o, setup.L0_um, bool(mirror), weights, n_pad) for o in outlines]
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ParameterError(f"max_steps must be a positive integer, got {max_steps!r}")
    specs = case_specs(setup, numerics._replace(max_newton=max_newton), n_model)
    settings = LMSettings(max_steps, tol)
    t_start = time.perf_counter()
    libs = {case: build_library(setup.params, setup.tr, lambda_plus, specs[case].wall)
            for case in setup.case_codes}
    say(f"shape library ({sum(len(lb.lams) for lb in libs.values() if lb is not None)} "
        f"equilibria) in {time.perf_counter() - t_start:.2f} s")
    single = len(probs) == 1
    results, t_start, last = [], time.perf_counter(), time.perf_counter()
    for i, (outline, prob) in enumerate(zip(outlines, probs)):
        results.append(_fit_one(
            outline, prob, setup, libs, specs, settings, lam_given=lambda_plus, screen=screen,
            refine=refine, mirror=bool(mirror), ident_tol=ident_tol,
            check_stability=check_stability, numerics=numerics,
            say=say if single else (lambda msg: None)))
        now = time.perf_counter()
        if not single and (now - last > 1.0 or i + 1 == len(probs)):
            say(f"fitted {i + 1}/{len(probs)} outlines in {now - t_start:.1f} s")
            last = now
    return results
