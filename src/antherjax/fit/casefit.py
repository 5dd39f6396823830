r"""One forced case's fit of an outline, and the refits of a winner.

- [`make_setup`][antherjax.fit.casefit.make_setup]: what one call fixes for all its outlines
  (free map, cases, start parameters, transitions, L0, loss), and `case_specs`, the misfit of
  every case tried;
- [`fit_case`][antherjax.fit.casefit.fit_case]: Levenberg–Marquardt with one case forced,
  from a library start; [`judge`][antherjax.fit.casefit.judge]: its misfit, convergence and
  admissibility;
- [`rescaled`][antherjax.fit.casefit.rescaled]: the winner refitted with the loss scale of its
  own distances (and the final loss, when the cases were fitted with a convex start loss);
- [`as_traced`][antherjax.fit.casefit.as_traced]: where the winner runs against the file's
  order, the same case fitted the way the outline is traced, which is kept where it fits
  about as well (a shape that does not tell its base from its tip).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..analysis.transitions import transitions
from ..errors import ConvergenceError, ParameterError
from ..model.constants import CASE_CODES, CASE_NAMES
from ..model.params import AntherParams
from ..solvers import shooting
from ..solvers.numerics import Numerics
from .curve import CaseState, WallSpec
from .diagnostics import FLOOR_REL, robust_scale, spearman
from .free import FreeMap
from .library import Start, best_starts
from .lm import LMRun, LMSettings, converged, run_lm
from .misfit import MisfitSpec, Problem, ResidualArgs, check_loss
from .outline import check_length

#: Loss scale c in units of the noise level: about 95 % efficiency on Gaussian tracing noise.
SCALE_K = {"linear": 1.0, "soft_l1": 2.0, "huber": 1.345, "cauchy": 2.385}
#: The winner is refitted with the scale of its own distances when it is off by this factor.
RESCALE = 1.25
#: Losses whose cases are first fitted with a convex one (a redescending loss is not convex:
#: far from the optimum it would ignore the points it should move towards).
START_LOSS = {"cauchy": "soft_l1"}


class Setup(NamedTuple):
    """What one call fixes for all its outlines."""

    free: FreeMap
    case_codes: tuple  # the cases to try, in the order given
    params: AntherParams  # start (and fixed) values
    tr: object  # the transitions of `params`, or None (no closed family: only case III)
    L0_um: float  # given (the start when L0 is free)
    loss: str = "linear"


def make_setup(L0_um, params, free, cases, lambda_plus, loss="linear") -> Setup:
    """Validate the arguments shared by the outlines of a call and locate the transitions."""
    free = FreeMap.of(free, length=True)
    check_loss(loss)
    L0_um = check_length(L0_um)
    params = AntherParams.lily() if params is None else params
    codes = []
    for c in cases:
        if c not in CASE_CODES:
            raise ParameterError(f"unknown case {c!r}: choose from I, II, III")
        codes.append(CASE_CODES[c])
    if lambda_plus is None and "lambda_plus" not in free.names:
        raise ParameterError("lambda_plus is not free: give its value")
    try:
        # At transitions' own numerics (Dopri8 at 1e-10), not the fit's: the boundaries place
        # the library and choose the cases of its equilibria, which are then solved at full
        # accuracy. It is the program `aj.transitions` runs (a session that calls both loads
        # it once), and it runs faster than one at Dopri5 and 1e-11 (≈ 0.75×, measured).
        tr = transitions(params)
    except ConvergenceError:
        tr = None  # no closed family at the start parameters: only case III can be started
    return Setup(free, tuple(codes), params, tr, float(L0_um), loss)


def case_specs(setup: Setup, numerics: Numerics, n_model: int) -> dict:
    """The `MisfitSpec` of every case tried, and of case III (the curvature start needs its
    wall even when case III is not tried)."""
    return {case: MisfitSpec(WallSpec(case, setup.params.formulation, numerics, n_model),
                             setup.free, START_LOSS.get(setup.loss, setup.loss))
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
    score: float = math.nan  # √(mean r̃²) (µm): the loss's misfit, = rms for least squares

    @property
    def ok(self) -> bool:
        return self.admissible and self.converged

    @property
    def rank(self) -> tuple:
        """Sort key: admissible and converged first, then the smaller (robust) misfit."""
        return (not self.ok, self.score if math.isfinite(self.score) else math.inf)


def admissibility_note(case: int, state: CaseState) -> str:
    """"" if the fitted equilibrium is admissible, else why not (with the offending value)."""
    code = int(shooting.inadmissibility(
        case, np.float64(state.contact_force), np.float64(state.contact_s),
        np.float64(state.tip_angle), np.float64(state.min_x), xp=np))
    detail = {3: f": s_c = {state.contact_s:.3g}", 4: f" F = {state.contact_force:.3g}"}
    return shooting.INADMISSIBLE[code] + detail.get(code, "")


def fit_case(start: Start, prob: Problem, setup: Setup, spec: MisfitSpec,
             settings: LMSettings, scale: float = 1.0) -> CaseFit:
    """Levenberg–Marquardt of one outline with `spec`'s case forced, from a library start
    (its parameters, placement and unknowns as the Newton anchor); `scale`: the loss scale
    (µm)."""
    z0 = setup.free.pack(start.p, start.rotation, start.translation, setup.L0_um)
    args = ResidualArgs.of(start.p, start.p, start.u, prob, setup.L0_um, scale)
    run = run_lm(z0, args, spec, settings)
    return CaseFit(spec.wall.case, run, run.steps, args, start)


def misfits(run: LMRun, prob: Problem) -> tuple:
    """(rms of the distances, √mean r̃²) in µm over the real points; inf where the last
    residual evaluation failed."""
    n = prob.n
    if not run.last_ok:
        return math.inf, math.inf
    sw = prob.sw[:n]
    rt = np.where(sw > 0, run.r[:n] / np.where(sw > 0, sw, 1.0), run.d[:n])
    return float(np.sqrt(np.mean(run.d[:n] ** 2))), float(np.sqrt(np.mean(rt**2)))


def judge(fit: CaseFit, prob: Problem) -> Verdict:
    """Misfit, convergence and admissibility of a forced-case fit."""
    note = admissibility_note(fit.case, fit.run.state)
    rms_um, score = misfits(fit.run, prob)
    return Verdict(rms_um, converged(fit.run, prob), not note, note, score)


def loss_scale(setup: Setup, sigma: float) -> float:
    """The loss scale c = k·max(σ, floor) (µm) for a noise level σ."""
    floor = FLOOR_REL * setup.L0_um
    sigma = sigma if math.isfinite(sigma) else floor
    return SCALE_K[setup.loss] * max(sigma, floor)


def rescaled(fit: CaseFit, prob: Problem, setup: Setup, spec: MisfitSpec,
             settings: LMSettings) -> CaseFit:
    """The winner refitted (warm) with the loss scale of its own distances, when the outline's
    noise estimate put it more than `RESCALE` off, and with the final loss when the cases were
    fitted with a convex start loss (`START_LOSS`); `spec` has the final loss."""
    if setup.loss == "linear" or not fit.run.last_ok:
        return fit
    scale = loss_scale(setup, robust_scale(fit.run.d[: prob.n]))
    old = float(fit.args.scale)
    if 1.0 / RESCALE < scale / old < RESCALE and setup.loss not in START_LOSS:
        return fit
    args = fit.args._replace(scale=scale)
    run = run_lm(fit.run.z, args, spec, settings)
    return fit._replace(run=run, steps=fit.steps + run.steps, args=args)


#: Largest misfit excess, (S_as_traced − S_reversed)/s² (S = Σ r̃², s the robust scale), for
#: which the outline's own order decides between a fit that runs base → tip as traced and one
#: that runs the other way: 9 is a likelihood ratio of e^4.5 (3 σ on one degree of freedom).
ORDER_EXCESS = 9.0


def as_traced(fit: CaseFit, fits: dict, prob: Problem, setup: Setup, libs, specs,
              settings: LMSettings, from_curvature: bool):
    """`fit`, or a fit that runs the way the outline is traced, and a warning.

    The fit does not depend on the order of the points, so where the winner's foot points run
    tip → base the outline may have been traced the wrong way round — or its shape may not
    tell its ends apart: an open wall traced in part is a circular arc, which the model
    describes as well read backwards, with the curvature's sign and hence λ0⁺ − λ0⁻ reversed
    (λ0⁺ ≈ 0.75 for 1.25 on the lily); and a closed wall traced in part, with 10 µm of noise,
    can fit as well as such a reversed arc. So the winner's case is refitted from placements
    that keep the traced order, and the other cases' fits (`fits`, case → `CaseFit`) that
    already run that way are refitted with the final loss; the best of these that fits about
    as well (excess under `ORDER_EXCESS`) wins — the traced order (the convention: base → tip)
    decides — and a warning gives the other reading's case and values. Returns
    `(fit, warning or None)`.
    """
    n = prob.n
    order = np.arange(n)
    if n < 3 or spearman(order, fit.run.foot[:n]) >= -0.5:
        return fit, None
    tries = [f for case, f in fits.items()
             if case != fit.case and f.run.last_ok and spearman(order, f.run.foot[:n]) > 0.5]
    starts = best_starts(prob, {fit.case: libs.get(fit.case)}, setup.params, setup.tr,
                         specs[3].wall, from_curvature=from_curvature and fit.case == 3,
                         as_traced=True)
    if fit.case in starts:
        tries.append(fit_case(starts[fit.case], prob, setup, specs[fit.case], settings,
                              float(fit.args.scale)))
    s = max(robust_scale(fit.run.d[:n]), FLOOR_REL * setup.L0_um)
    best, best_excess = None, ORDER_EXCESS
    for alt in tries:
        # The final loss at the winner's scale, so that the misfits compare.
        args = alt.args._replace(scale=fit.args.scale)
        run = run_lm(alt.run.z, args, specs[alt.case]._replace(loss=setup.loss), settings)
        alt = alt._replace(run=run, steps=alt.steps + run.steps, args=args)
        if not (judge(alt, prob).ok and spearman(order, alt.run.foot[:n]) > 0.5):
            continue
        excess = (float(alt.run.r @ alt.run.r) - float(fit.run.r @ fit.run.r)) / s**2
        if excess < best_excess:
            best, best_excess = alt, excess
    if best is None:
        return fit, None

    def reading(f):
        return f"case {CASE_NAMES[f.case]}, " + ", ".join(
            f"{name} = {float(v):.4g}" for name, v in
            zip(setup.free.names, setup.free.natural(f.run.z)))

    return best, (f"the outline's shape does not tell its base from its tip: read the other way "
                  f"round it fits about as well (its misfit differs by {best_excess:+.1f} noise "
                  f"variances, under {ORDER_EXCESS:g}) as {reading(fit)} instead of "
                  f"{reading(best)}; the fit keeps the order of the file (first point at the "
                  "base): check which end is the base")
