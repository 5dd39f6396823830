r"""The posterior of a fitted outline's free parameters: [`antherjax.sample_posterior`][] and
[`antherjax.Posterior`][].

**Model.** The case is fixed by the point fit ([`antherjax.fit_outline`][]); the likelihood
is Gaussian in the signed point-to-wall distances, −½ Σ wᵢ dᵢ²/σ², with every point weighted
alike by default (`weights="uniform"`, as the point fit's default: the tracing noise is
independent per point; a likelihood with arc-length weights would make the posterior too
narrow where the clicks are uneven — a weighted point fit corrects its estimator with a
sandwich covariance, a posterior cannot). Walls where the forced case has no admissible equilibrium (F < 0,
s_c ∉ (0, 1], the wall crossing the symmetry line, …) have zero likelihood, except that case
II opens to case III's free arc where its contact force would be negative (the two meet at
F = 0; `Posterior.opened`). The wall is the
fixed-grid one of [`antherjax.fit.likelihood`][] (RK4, Newton from the first-order guess
about the nearest of exact equilibria along the λ0⁺–Φ ridge, [`antherjax.fit.ridge`][];
implicit gradients); the exact adaptive likelihood is re-evaluated at `check` draws and the
largest difference reported (`model_error`). That check cannot see a region where both walls
fail to converge (it re-solves draws, from the same anchors).

**Noise scale.** σ is fixed at the point fit's residual scale,
σ = rms · √(n / (n − k − 3)) (k free parameters, 3 for the placement), not sampled: with
n ≈ 60 points σ is known to ≈ 10 %, and sampling it with a Jeffreys prior widens the intervals
by a factor ≈ 1 + 1/(2n) — far less than the ridge changes them — while it would add a
dimension to every chain and make the comparison with the point fit's error bars (which use
the same σ) less direct. `noise_um` overrides it (e.g. a tracing noise measured elsewhere).

**Priors** (`DEFAULT_PRIORS`, [`antherjax.fit.priors`][]): log-uniform on a
physical interval for the positive groups (α, β, Φ, λ0⁻, λ0⁺), uniform for κ̃0, x0, θ0; flat
for the placement. Each is sampled on an unconstrained scale (the logit of its position in the
interval, with the Jacobian), so NUTS never meets the interval's walls.

**Sampler.** BlackJAX's NUTS, chosen over NumPyro because it takes a plain log-density
function of an array (ours is a custom-gradient JAX function through the shooting solve),
without a model DSL. Each chain runs in its own thread, so chains use separate cores and none
waits for another's trajectories ([`antherjax.fit.chains`][]). Window adaptation (step size
and a dense mass matrix; the first window's NUTS trees capped at 63 leapfrog steps) starts
from the Laplace approximation at the point fit, in coordinates where the λ0⁺–Φ ridge is a
straight line to both of its ends (a rotation and a shear, unit Jacobian,
[`antherjax.fit.ridge`][]: a constant metric cannot follow a curved ridge), the placement is
slid along the outline's arc, and that covariance is the identity; the step size is tuned to
a mean acceptance of 0.9 (`TARGET_ACCEPT`). The chains start at the point fit jittered by
that covariance (so R-hat means something). Diagnostics:
`blackjax.diagnostics` split R-hat and ESS; divergences are counted and warned about.
"""

from __future__ import annotations

import functools
import math
import time
import warnings as _warnings
from typing import NamedTuple, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConvergenceError, ParameterError
from ..model.constants import CASE_CODES
from ..model.params import AntherParams
from ..solvers.numerics import DEFAULT
from .chains import TARGET_ACCEPT, import_blackjax, initial_metric, run_chains
from .curve import WallSpec, sensitivity
from .diagnostics import DOWN_WEIGHTED
from .free import FreeMap
from .geometry import rotate
from .likelihood import (Data, FastWall, Target, from_z, gauss_newton_precision, ll_batch,
                         opened_batch, to_z, value_and_grad_batch, wall_error)
from .outline import Outline, length_from, validate_points
from .priors import Prior, parse_priors, prior_map, widen_prior
from .ridge import make_frame, positions, prior_edges, ridge_anchors, solver_edges

#: Points of the exact (adaptive) wall that fixes σ and checks the fixed-grid one (its chords
#: are then ~0.003 µm from the curve on a 2 mm wall; the fit's 161 points are ~0.05 µm).
EXACT_POINTS = 641
#: What the R-hat and ESS warnings advise. A longer warm-up, because on the partial demo
#: wall 600 steps gave ESS 87–131 against 40–63 with the default 300, in 1.2–1.6× the time
#: (docs/fitting.md, "Re-measured 2026-12-20 (7)").
MORE_DRAWS = "run more draws (draws=, --draws) or a longer warm-up (warmup=, --warmup)"
#: Warn when R-hat exceeds this or the bulk ESS falls below `ESS_WARN`.
RHAT_WARN = 1.05
ESS_WARN = 100.0


# ----------------------------------------------------------------------------- the result
class Posterior(eqx.Module):
    """Posterior draws of an outline's free parameters (NUTS, fixed case).

    **Fields:** `names` (free parameters), `samples` (dict name → array (chains, draws),
    natural units), `placement` (array (chains, draws, 3): rotation, tx, ty of the model
    frame), `summary` (dict name → `mean, sd, q05, q50, q95, rhat, ess`), `correlation`
    (matrix over `names`), `divergences`, `draws`, `chains`, `warmup`, `case`, `time_s`,
    `noise_um` (σ), `priors` (dict name → `Prior`), `laplace` (dict name → (value, stderr)
    of the point fit), `step_size`, `leapfrog_per_draw`, `acceptance`, `model_error` (largest
    |Δ log-likelihood| between the fixed-grid and the exact adaptive wall at checked draws;
    inf where a checked draw has no admissible exact equilibrium, None in the JSON),
    `warnings`, `fit` (the point fit, a `FitResult`), `interrupted` (True when Ctrl-C
    stopped the chains early: `draws` is then what they had finished, and `warnings` says so),
    `divergent` (bool array (chains, draws): whether the NUTS transition to that draw
    diverged; `plot()` marks those draws, which shows where the sampler struggled), and
    `opened` (bool array (chains, draws), case II only: the wall at that draw is case III's
    free arc, because case II's contact force would be negative there — the posterior runs
    across the opening; JSON `opened`, the number of such draws), and `target_accept` (the
    adaptation's target acceptance rate).
    """

    names: tuple
    samples: dict
    placement: np.ndarray
    summary: dict
    correlation: np.ndarray
    divergences: int
    draws: int
    chains: int
    warmup: int
    case: str
    time_s: float
    noise_um: float
    priors: dict
    laplace: dict
    step_size: tuple
    leapfrog_per_draw: float
    acceptance: float
    model_error: float
    warnings: tuple
    fit: object
    interrupted: bool = False
    divergent: np.ndarray | None = None
    opened: np.ndarray | None = None
    target_accept: float = TARGET_ACCEPT

    def to_dict(self) -> dict:
        return {
            "params": {n: dict(self.summary[n]) for n in self.names},
            "correlation": {a: {b: float(self.correlation[i, j])
                                for j, b in enumerate(self.names)}
                            for i, a in enumerate(self.names)},
            "divergences": self.divergences,
            "draws": self.draws,
            "chains": self.chains,
            "warmup": self.warmup,
            "case": self.case,
            "time_s": self.time_s,
            "noise_um": self.noise_um,
            "priors": {n: p.to_dict() for n, p in self.priors.items()},
            "laplace": {n: {"value": v, "stderr": s} for n, (v, s) in self.laplace.items()},
            "step_size": list(self.step_size),
            "leapfrog_per_draw": self.leapfrog_per_draw,
            "acceptance": self.acceptance,
            # JSON has no inf or NaN: None (the warnings say why where it is inf)
            "model_error": self.model_error if math.isfinite(self.model_error) else None,
            "warnings": list(self.warnings),
            "interrupted": self.interrupted,
            "opened": None if self.opened is None else int(np.sum(self.opened)),
            "target_accept": self.target_accept,
        }

    def plot(self, path: str | None = None, *, fig=None):
        """Corner plot of the draws with the point fit's Laplace ellipses; returns the
        Figure (and writes it to `path` if given)."""
        from ..plots.posterior import plot_corner

        return plot_corner(self, fig=fig, path=path)

    def __repr__(self) -> str:
        lines = [f"Posterior(case {self.case}, {self.chains} x {self.draws} draws, "
                 f"{self.divergences} divergences, {self.time_s:.1f} s)"]
        for n in self.names:
            s = self.summary[n]
            v, se = self.laplace.get(n, (None, None))
            lap = f"; point fit {v:.5g} ± {se:.3g}" if v is not None and se is not None else ""
            lines.append(f"  {n:13s} = {s['mean']:.5g} ± {s['sd']:.3g}  90% [{s['q05']:.5g}, "
                         f"{s['q95']:.5g}]  R-hat {s['rhat']:.3f}  ESS {s['ess']:.0f}{lap}")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


@functools.lru_cache(maxsize=None)
def diagnostics(blackjax):
    """BlackJAX's split R-hat and ESS, jitted: the ESS alone costs ≈ 0.19 s a call run op by
    op (its autocorrelation is traced again each time), 0.3 ms compiled."""
    return (jax.jit(blackjax.diagnostics.potential_scale_reduction),
            jax.jit(blackjax.diagnostics.effective_sample_size))


def summarize(names, samples, blackjax) -> dict:
    """mean, sd, 5/50/95 % quantiles, split R-hat and ESS of each (chains, draws) array."""
    rhat_of, ess_of = diagnostics(blackjax)
    out = {}
    for n in names:
        x = np.asarray(samples[n])
        if x.shape[0] > 1:
            rhat = float(rhat_of(jnp.asarray(x)))
        else:  # one chain: split it in halves
            h = x.shape[1] // 2
            rhat = float(rhat_of(jnp.asarray(np.stack([x[0, :h], x[0, h:2 * h]]))))
        ess = float(ess_of(jnp.asarray(x)))
        q05, q50, q95 = (float(v) for v in np.quantile(x, [0.05, 0.5, 0.95]))
        out[n] = {"mean": float(x.mean()), "sd": float(x.std(ddof=1)), "q05": q05, "q50": q50,
                  "q95": q95, "rhat": rhat, "ess": ess}
    return out


# ----------------------------------------------------------------------------- the driver
def check_counts(draws, chains, warmup, n_steps, check):
    for name, v, least in (("draws", draws, 1), ("chains", chains, 1), ("warmup", warmup, 10),
                           ("n_steps", n_steps, 4), ("check", check, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
            raise ParameterError(f"{name} must be an integer >= {least}, got {v!r}")


def check_target_accept(rate):
    if isinstance(rate, bool) or not (isinstance(rate, (int, float)) and 0.5 <= rate < 1.0):
        raise ParameterError(f"target_accept must be a rate in [0.5, 1), got {rate!r}")


def fit_anchor(res, case: int):
    """Newton anchor (packed p, unknowns) of a point fit."""
    p = np.asarray(res.params.to_vector(res.lambda_plus), dtype=float)
    st = res.state
    if case == 3:
        return p, np.zeros(3)
    u = [st["moment_base"], st["contact_force"]] + ([st["contact_s"]] if case == 1 else [])
    return p, np.array(u, dtype=float)


def fit_position(res, free: FreeMap, p, xy_centre, L0_um):
    """Fit coordinates z (free map scale, rotation, tx, ty) of a point fit (the inverse of
    how `FitResult.placement` records the placement)."""
    rot = float(res.placement["rotation_rad"])
    origin = np.asarray(res.placement["origin_um"], dtype=float)
    if res.placement.get("mirror"):
        origin = origin * np.array([-1.0, 1.0])
    t = -rotate((origin - xy_centre) / L0_um, rot)
    return np.concatenate([free.start(p), [rot], t])


#: A Gauss–Newton precision whose condition number exceeds this is damped (`LAPLACE_DAMP`).
LAPLACE_COND = 1e9
#: The damping: `LAPLACE_DAMP` times the precision's own diagonal is added to it.
LAPLACE_DAMP = 1e-6


def laplace_cov(theta, target, free, spec):
    """Laplace covariance of the position at `theta` (Gauss–Newton precision, see
    [`antherjax.fit.likelihood.gauss_newton_precision`][], damped where it is nearly
    singular: [`regularized_cov`][antherjax.fit.posterior.regularized_cov]), or `None` where
    it is not positive definite. It starts the dense mass matrix of the adaptation."""
    return regularized_cov(np.asarray(gauss_newton_precision(jnp.asarray(theta), target, free,
                                                             spec)))


def regularized_cov(prec):
    r"""The inverse of the precision `prec`, damped where it is nearly singular:
    $P + \epsilon\,\mathrm{diag}(P)$ (ε = `LAPLACE_DAMP`, as Levenberg–Marquardt's step) where
    its condition number exceeds `LAPLACE_COND` (or it is singular); `None` where it is not
    finite, or not positive definite even so.

    Why: Gauss–Newton sees only first-order changes of the distances, and sliding an evenly
    traced circular arc along its circle changes them at second order only (at its ends). On
    the open demo wall evenly clicked (`python data/make_demo.py --even DIR`) that direction's
    precision was 5.4×10⁻⁵ against 3.5×10⁷ (a condition number of 6.4×10¹¹, against at
    most 1.7×10⁸ on the demo walls and their evenly clicked copies), so the whitening gave it
    a unit of about 100 rad of rotation, the log density fell to −10⁷ one unit away, and the
    chains' step sizes collapsed to 0.001–0.002: λ0⁺ pinned at its prior bound with sd 4×10⁻⁶,
    R-hat 20, 840 leapfrog steps a draw, 52 s. Damped, the same run took 4.7–9.6 s with R-hat
    1.000 and ESS 164–268. The other walls' precisions are left as they are."""
    prec = np.asarray(prec, dtype=float)
    if not np.all(np.isfinite(prec)):
        return None
    prec = 0.5 * (prec + prec.T)
    w, v = np.linalg.eigh(prec)
    if w[0] * LAPLACE_COND < w[-1]:  # also a singular or slightly indefinite one
        w, v = np.linalg.eigh(prec + LAPLACE_DAMP * np.diag(np.diag(prec)))
    if not w[0] > 0.0:
        return None
    return (v / w) @ v.T


class Setup(NamedTuple):
    """What the sampler needs of one outline (see `posterior_setup`)."""

    target: Target
    theta0: np.ndarray  # the point fit's unconstrained position
    fast: FastWall
    exact: WallSpec
    noise_um: float


def posterior_setup(outline, L0_um: float, params: AntherParams, fit, fmap: FreeMap, priors,
                    weights: str = "uniform", noise_um: float | None = None,
                    n_steps: int = 16) -> Setup:
    """The log density's arrays (`Target`), the point fit's position θ₀ on the sampler's
    scale, the fixed-grid and exact walls of the fit's case, and σ (µm): the point fit's
    residual scale unless `noise_um` is given. Raises [`antherjax.ParameterError`][] where
    the point fit lies outside the prior."""
    case = CASE_CODES[fit.case]
    xy = np.asarray(outline.xy) if isinstance(outline, Outline) else validate_points(outline)
    if fit.placement.get("mirror"):
        xy = xy * np.array([-1.0, 1.0])
    keep = np.ones(len(xy), bool)
    outliers = getattr(fit, "outliers", None) or ()
    keep[list(outliers)] = False  # points a robust point fit flagged stay out of the likelihood
    centre = xy.mean(0)
    p_fit, u_fit = fit_anchor(fit, case)
    z_fit = fit_position(fit, fmap, p_fit, centre, float(L0_um))
    for name, v in zip(fmap.names, fmap.natural(z_fit)):
        if not priors[name].low < float(v) < priors[name].high:
            # A wider prior cannot help a fit that misdescribes its outline: the caller says why.
            advice = f"; {widen_prior(name, float(v), priors[name])}" if fit.adequate else ""
            raise ParameterError(f"the point fit {name} = {float(v):.4g} lies outside its prior "
                                 f"{priors[name].low:g}:{priors[name].high:g}{advice}")
    n = int(keep.sum())
    dof = max(n - fmap.size - 3, 1)
    if weights == "uniform":
        w = keep.astype(float)
    else:
        seg = np.hypot(*np.diff(xy, axis=0).T)
        w = np.zeros(len(xy))
        w[:-1] += 0.5 * seg
        w[1:] += 0.5 * seg
        w = np.where(keep, w, 0.0)
    w = w * n / w.sum()
    exact = WallSpec(case, params.formulation, DEFAULT, EXACT_POINTS, opens=case == 2)
    fast = FastWall(case, params.formulation, n_steps, opens=case == 2, varies=fmap.packed)
    sens = sensitivity(jnp.asarray(p_fit), jnp.asarray(u_fit), exact)
    offset, width = prior_map(fmap, priors)
    lam_prior, phi_prior = (priors.get(n, Prior("", 0.0, math.inf)) for n in ("lambda_plus", "phi"))
    anchor = ridge_anchors(p_fit, u_fit, sens, exact, fmap, (lam_prior.low, lam_prior.high),
                           (phi_prior.low, phi_prior.high))
    data = Data(jnp.asarray((xy - centre) / L0_um), jnp.asarray(w), jnp.asarray(float(L0_um)),
                jnp.asarray(1.0))
    if noise_um is None:
        d2 = -2.0 * float(ll_batch(jnp.asarray(z_fit)[None],
                                          Target(jnp.asarray(p_fit), anchor, data, offset, width),
                                          fmap, exact)[0])
        if not math.isfinite(d2):
            raise ConvergenceError("the exact likelihood is not finite at the point fit "
                                   f"(case {fit.case}); pass noise_um to set the noise scale")
        noise_um = math.sqrt(d2 / dof)
    data = data._replace(sigma_um=jnp.asarray(float(noise_um)))
    target = Target(jnp.asarray(p_fit), anchor, data, jnp.asarray(offset), jnp.asarray(width))
    theta0 = from_z(z_fit, offset, width, fmap.size)
    return Setup(target, theta0, fast, exact, float(noise_um))


def inadequacy(fit) -> str:
    """The reason a point fit is not adequate, for a one-line message: the stretch check's
    warning when there is one (wrong units or a wrong L0 is what a user can fix first),
    else the first warning."""
    ws = list(fit.warnings)
    units = [w for w in ws if "wrong units" in w]
    return (units or ws or ["see its warnings"])[0]


def fit_notes(fit) -> list[str]:
    """What the point fit's checks found, as warnings of its posterior: its inadequacy first
    (the draws are then of a model that does not describe the outline), then its other
    warnings, each once. They hold for the posterior too — an outline traced tip → base is
    sampled the right way round, a partly traced closed wall can slide along its missing
    part — except that the points it names as outliers are left out of the likelihood here,
    not down-weighted."""
    notes, why = [], inadequacy(fit)
    if not fit.adequate:
        notes.append(f"the point fit this posterior starts from is not adequate ({why}): the "
                     "draws describe a model that does not fit this outline")
    for w in fit.warnings:
        if fit.adequate or w != why:
            w = w.replace(DOWN_WEIGHTED, "; mis-clicks? they are left out of the likelihood")
            notes.append(f"point fit: {w}")
    return notes


def sample_posterior(
    outline,
    L0_um: float | None,
    params: AntherParams | None = None,
    *,
    free: Sequence[str] | str = ("lambda_plus", "phi"),
    draws: int = 1000,
    chains: int = 2,
    seed: int = 0,
    warmup: int = 300,
    prior=None,
    noise_um: float | None = None,
    weights: str = "uniform",
    mirror: bool = False,
    lambda_plus: float | None = None,
    cases: Sequence[str] = ("I", "II", "III"),
    n_steps: int = 16,
    check: int = 40,
    chunk: int = 250,
    progress: bool = False,
    fit=None,
    target_accept: float = TARGET_ACCEPT,
) -> Posterior:
    r"""Posterior of the free parameters of one outline by NUTS (BlackJAX), from its point fit.

    **Arguments:**

    - `outline`, `L0_um`, `params`, `free`, `mirror`, `lambda_plus`, `cases`: as
      [`antherjax.fit_outline`][], which is run first (or pass its result as `fit`): it fixes
      the case, the Newton anchor, the start and the noise scale.
    - `draws`, `chains`, `warmup`: kept draws per chain, chains (one thread each, as many at
      once as there are cores), window-adaptation steps per chain.
    - `seed`: the JAX PRNG seed (the run is deterministic for a given seed).
    - `prior`: overrides of `DEFAULT_PRIORS`,
      `{"phi": (1, 50)}` or `"phi=1:50"` (the kind — log-uniform or uniform — stays).
    - `noise_um`: σ of the point-to-wall distances (µm); default the point fit's residual scale.
    - `weights`: `"uniform"` (default, independent noise per point) or `"arclength"`.
    - `n_steps`: RK4 steps of the fixed-grid wall; `check`: draws at which the exact
      likelihood is re-evaluated (`model_error`; 0 also skips the solver-edge check);
      `chunk`: at most this many draws per compiled call, in equal chunks (a progress bar
      on stderr between chunks when `progress`).
    - `target_accept`: the mean acceptance rate the adaptation tunes the step size to (as
      Stan's adapt_delta; default 0.9, not Stan's 0.8): higher takes smaller steps, fewer
      divergent transitions and more time. At 0.9 the closed, curled and open demo walls
      have none; at 0.8 the open wall had up to 137 (docs/fitting.md).

    **Returns:** a [`antherjax.Posterior`][]. Divergences, R-hat > 1.05, ESS < 100, a
    posterior pressed against its prior's bounds, and an end of its λ0⁺ range set by a failed
    Newton solve rather than by the model ([`antherjax.fit.ridge.solver_edges`][]) or by
    Φ's prior ([`antherjax.fit.ridge.prior_edges`][]) are reported in `warnings` (and warned),
    after the point fit's own warnings ("point fit: ...", `fit_notes`). In case II the wall
    opens to case III's free arc where case II's contact force would be negative (the two
    meet at F = 0, so the posterior runs on across the opening); such draws are marked in
    `Posterior.opened` and counted in a warning.
    Ctrl-C while the chains draw stops them at the end of their chunk and returns the draws
    they finished (`interrupted`, and a warning); during the warm-up it raises
    KeyboardInterrupt.
    """
    t_start = time.perf_counter()
    fmap = FreeMap.of(free)
    if not fmap.size:
        raise ParameterError("no free parameters to sample")
    priors = parse_priors(fmap, prior)
    check_counts(draws, chains, warmup, n_steps, check)
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ParameterError(f"chunk must be a positive integer, got {chunk!r}")
    check_target_accept(target_accept)
    if weights not in ("uniform", "arclength"):
        raise ParameterError(f"weights must be 'uniform' or 'arclength', got {weights!r}")
    if noise_um is not None and not (isinstance(noise_um, (int, float)) and
                                     math.isfinite(noise_um) and noise_um > 0):
        raise ParameterError(f"noise_um must be a positive length in micrometres, got {noise_um!r}")
    L0_um = length_from([outline], L0_um)
    if not (isinstance(L0_um, (int, float)) and math.isfinite(L0_um) and L0_um > 0):
        raise ParameterError(f"L0 must be a positive length in micrometres, got {L0_um!r}")
    blackjax = import_blackjax()
    params = AntherParams.lily() if params is None else params

    if fit is None:
        from .single import fit_outline

        fit = fit_outline(outline, float(L0_um), params, free=fmap.names, mirror=mirror,
                          lambda_plus=lambda_plus, cases=cases)
    if not fit.converged:
        raise ConvergenceError(f"the point fit did not converge ({fit.message}); "
                               "no posterior without a start")
    try:
        target, theta0, fast, exact, noise_um = posterior_setup(
            outline, float(L0_um), params, fit, fmap, priors, weights, noise_um, n_steps)
    except (ParameterError, ConvergenceError) as err:
        if fit.adequate:
            raise
        raise type(err)(f"{err}; the point fit is not adequate: {inadequacy(fit)}") from None
    v0, _ = value_and_grad_batch(jnp.asarray(theta0)[None], target, fmap, fast)
    if not np.isfinite(float(v0[0])):
        raise ConvergenceError("the fixed-case likelihood is not finite at the point fit "
                               f"(case {fit.case}); try a larger n_steps")
    cov = laplace_cov(theta0, target, fmap, fast)
    d = theta0.shape[0]
    key = jax.random.PRNGKey(int(seed))
    k_start, k_warm, k_draw = jax.random.split(key, 3)
    if cov is None:
        cov = np.diag((1e-3 * (1.0 + np.abs(theta0))) ** 2)
    frame = make_frame(theta0, cov, target, fmap)
    to_theta = lambda etas: positions(etas, frame, target, fmap)  # noqa: E731
    # The starts, jittered by the Laplace covariance, are standard normal in η.
    etas = np.asarray(jax.random.normal(k_start, (chains, d)))
    vs, _ = value_and_grad_batch(to_theta(jnp.asarray(etas)), target, fmap, fast)
    etas = np.where(np.isfinite(np.asarray(vs))[:, None], etas, 0.0)
    n_chunks = -(-draws // chunk)
    chunk = -(-draws // n_chunks)  # equal chunks: 300 draws cost 2 x 150, not 2 x 250
    chunk_keys = np.stack([np.asarray(jax.random.split(k, chains))
                           for k in jax.random.split(k_draw, n_chunks)])
    bar = None
    if progress and n_chunks > 1:
        from tqdm import tqdm

        bar = tqdm(total=n_chunks * chunk * chains, desc="posterior", unit="draw",
                   leave=False)
    try:
        got = run_chains(np.asarray(jax.random.split(k_warm, chains)), chunk_keys,
                         jnp.asarray(etas), target, frame, fmap, fast, int(warmup), int(draws),
                         int(chunk), bar, target_accept=target_accept,
                         inv_mass0=initial_metric(target, frame, fmap, fast))
    finally:
        if bar is not None:
            bar.close()
    pos, div, steps, acc, eps, interrupted = got
    asked, draws = draws, pos.shape[1]  # fewer than asked after a Ctrl-C
    # Back from the whitened coordinates to fit coordinates, then natural units.
    zs = np.asarray(jax.vmap(lambda th: to_z(th, target, fmap.size))(
        to_theta(jnp.asarray(pos.reshape(-1, d))))).reshape(chains, draws, d)
    kk = fmap.size
    nat = np.where(np.asarray(fmap.log)[None, None, :], np.exp(np.where(
        np.asarray(fmap.log)[None, None, :], zs[..., :kk], 0.0)), zs[..., :kk])
    samples = {name: nat[..., i] for i, name in enumerate(fmap.names)}
    summary = summarize(fmap.names, samples, blackjax)
    flat = np.stack([samples[nm].ravel() for nm in fmap.names])
    corr = np.atleast_2d(np.corrcoef(flat)) if fmap.size > 1 else np.ones((1, 1))

    model_error, outside = math.nan, 0
    if check:
        idx = np.linspace(0, chains * draws - 1, min(check, chains * draws)).astype(int)
        zc = jnp.asarray(zs.reshape(-1, d)[idx])
        ll_exact = np.asarray(ll_batch(zc, target, fmap, exact))
        ll_fast = np.asarray(ll_batch(zc, target, fmap, fast))
        good = np.isfinite(ll_exact) & np.isfinite(ll_fast)
        if good.any():
            model_error = float(np.max(np.abs(ll_exact[good] - ll_fast[good])))
        # a draw is finite on the fixed grid; where the exact wall has no admissible
        # equilibrium there, the fast wall has let the chains into a region the model excludes
        outside = int(np.sum(~np.isfinite(ll_exact) & np.isfinite(ll_fast)))
        if outside:
            model_error = math.inf
    opened = None
    if fast.opens:
        opened = np.asarray(opened_batch(jnp.asarray(zs.reshape(-1, d)), target, fmap, fast)
                            ).reshape(chains, draws)
    n_div = int(div.sum())
    notes = []
    if interrupted:
        notes.append(f"interrupted (Ctrl-C) after {draws} of {asked} draws a chain: the summary "
                     "is of those draws")
    notes.extend(fit_notes(fit))
    if n_div:
        notes.append(f"{n_div} divergent transitions of {chains * draws}: the sampler could not "
                     "follow parts of the posterior (near a prior or admissibility bound, or a "
                     "kink; Posterior.divergent and the corner plot show where); "
                     f"treat the tails with care, or raise target_accept (--target-accept, "
                     f"now {float(target_accept):g}; closer to 1 takes smaller steps)")
    for nm in fmap.names:
        s, pr = summary[nm], priors[nm]
        if s["rhat"] > RHAT_WARN:
            notes.append(f"R-hat of {nm} is {s['rhat']:.3f} > {RHAT_WARN}: the chains disagree; "
                         f"{MORE_DRAWS}")
        if s["ess"] < ESS_WARN:
            notes.append(f"effective sample size of {nm} is {s['ess']:.0f} < {ESS_WARN:.0f}: "
                         f"its mean and quantiles are uncertain; {MORE_DRAWS}")
        span = (math.log(pr.high / pr.low) if pr.kind == "log-uniform" else pr.high - pr.low)
        pos_lo = math.log(s["q05"] / pr.low) if pr.kind == "log-uniform" else s["q05"] - pr.low
        pos_hi = math.log(pr.high / s["q95"]) if pr.kind == "log-uniform" else pr.high - s["q95"]
        if min(pos_lo, pos_hi) < 0.02 * span:
            notes.append(f"the posterior of {nm} reaches its prior bound ({pr.low:g}:{pr.high:g}): "
                         "the data do not bound it there, the prior does")
    if opened is not None and opened.any():
        notes.append(f"{int(opened.sum())} of {chains * draws} draws are open walls: there "
                     "case II's contact force would be negative, and the wall is case III's "
                     "free arc, which it meets at the opening; the posterior runs across the "
                     "opening (Posterior.opened)")
    if model_error == math.inf:
        notes.append(f"{outside} of {len(idx)} checked draws lie where the exact wall has no "
                     f"admissible case {fit.case} equilibrium: the fixed-grid wall admits what "
                     "the model does not; raise n_steps")
    elif model_error > 0.5:
        notes.append(f"the fixed-grid wall differs from the exact one by {model_error:.2g} in "
                     "log-likelihood at checked draws: raise n_steps")
    if check:
        notes.extend(solver_edges(zs.reshape(-1, d), target, fmap, fast, params, fit.case))
    notes.extend(prior_edges(zs.reshape(-1, d), target, fmap))
    for note in notes:
        _warnings.warn(note, stacklevel=2)
    laplace = {nm: (float(fit.values[nm]),
                    None if fit.stderr.get(nm) is None else float(fit.stderr[nm]))
               for nm in fmap.names}
    return Posterior(
        names=fmap.names, samples=samples, placement=zs[..., fmap.size:], summary=summary,
        correlation=corr, divergences=n_div, draws=int(draws), chains=int(chains),
        warmup=int(warmup), case=fit.case, time_s=time.perf_counter() - t_start,
        noise_um=float(noise_um), priors=priors, laplace=laplace,
        step_size=tuple(float(v) for v in np.asarray(eps)),
        leapfrog_per_draw=float(steps.mean()), acceptance=float(acc.mean()),
        model_error=model_error, warnings=tuple(notes), fit=fit, interrupted=interrupted,
        divergent=np.asarray(div, dtype=bool), opened=opened,
        target_accept=float(target_accept),
    )


def fast_wall_error(res, L0_um: float, n_steps: int = 16) -> float:
    """Largest distance (µm) of the fixed-grid wall from the adaptive one at a point fit."""
    case = CASE_CODES[res.case]
    p, u = fit_anchor(res, case)
    exact = WallSpec(case, res.params.formulation, DEFAULT, 1601)
    sens = sensitivity(jnp.asarray(p), jnp.asarray(u), exact)
    err = wall_error(jnp.asarray(p), FastWall(case, res.params.formulation, n_steps),
                     jnp.asarray(p), jnp.asarray(u), sens, exact)
    return float(err) * float(L0_um)
