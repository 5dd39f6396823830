r"""The closed family of equilibria, located robustly from its two exact end points.

The closed configurations form one curve between two states that are known in closed form:

- **opening** (II↔III): the free arc whose tip just reaches $x = 0$; there $F = 0$, $m \equiv 0$.
- **release** (I↔III at high hydration): the free arc that touches $x = 0$ tangentially at an
  interior point, $\theta(s_c) = 3\pi/2$; there too $F = 0$, $m \equiv 0$. Beyond it the
  unloaded wall coils inside $x > 0$ (model limitation: no self-contact).

From the opening, the case II branch is followed with the tip angle $\theta(1)$ as the
continuation coordinate (λ0⁺ is then an unknown, so the fold in λ0⁺ is no obstacle) up to the
**tangency** $\theta(1) = 3\pi/2$, where it meets case I with $s_c = 1$. From there the case I
branch is followed in $s_c$ down to the release point. Each sample is a Newton solve started from
a secant prediction. The samples are initial guesses and case boundaries for
[`antherjax.equilibrium`][] and [`antherjax.transitions`][]; the **fold** (largest λ0⁺ on the
case II branch, where stability is exchanged) is refined from the parabola through the samples
around the largest one by solving the augmented system $(x(1), m(1), \det J) = 0$.

Samples are guesses and brackets, solved at the cheap `GUESS_NUMERICS`; the boundaries that
decide a case (the tangency, the fold) are refined at the caller's numerics.
[`antherjax.analysis.branches.locate`][] traces the whole family (for the family cache, the
diagrams, and as the fallback of the next one);
[`antherjax.analysis.branches.locate_fast`][] the same samples with fixed-step RK4, the
tangency and the fold refined once and every decision checked (for [`antherjax.transitions`][]
and sweeps: 4–6× cheaper); [`antherjax.analysis.branches.locate_near`][] only what one
equilibrium at one λ0⁺ needs.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ..model import rod
from ..solvers import shooting
from ..solvers.implicit import implicit_root
from ..solvers.numerics import Numerics
from ..solvers.scan import (
    FIXED_STEP, FixedStep, bracket_root, branch_extremum, contact_fixed, lambda_fixed,
    refine_extremum, secant_scan, tangent_scan, tip_angle_fixed,
)

#: Samples along each branch: every secant step converges for the presets and the stress ranges
#: (`make stress`; the branches are checked in tests/analysis/test_{transitions,continuation}.py).
N_CASE_II = 16
N_CASE_I = 12
#: Free-arc scan in the turning angle ψ of the unloaded wall (see `_lambda_for_turning`).
_SCAN = 384
_PSI_RANGE = (-jnp.pi, 8.0 * jnp.pi)


class ClosedBranches(eqx.Module):
    """Samples of the closed branches (not differentiated; see `transitions` for that).

    Rows of `case_ii` and `case_i` are $(m_0, F, \\lambda_0^+)$.
    """

    opening: Float[Array, ""]
    opening_tip_angle: Float[Array, ""]
    release: Float[Array, ""]
    release_contact: Float[Array, ""]
    tip_angle: Float[Array, " n2"]
    case_ii: Float[Array, "n2 3"]
    contact: Float[Array, " n1"]
    case_i: Float[Array, "n1 3"]
    fold_index: Array
    fold: Float[Array, " 3"]
    has_fold: Bool[Array, ""]
    always_open: Bool[Array, ""]
    ok: Bool[Array, ""]
    reason: Array  # 0 ok, see REASONS


REASONS = {
    0: "",
    1: "the free arc never reaches the symmetry line for 0 < λ0⁺ (no closed state)",
    2: "the free arc is already closed at the driest hydration scanned",
    3: "the wall first touches the symmetry line away from its tip (no case II branch)",
    4: "Newton continuation along the case II branch did not converge",
    5: "Newton continuation along the case I branch did not converge",
    6: "refining the case II fold did not converge",
    7: "the fixed-step branch samples failed a check (the adaptive path was not run)",
    8: "refining the opening hydration (the free arc's first touch of x = 0) did not converge",
}
#: The `reason` of a fixed-step location that must be redone with the adaptive path.
UNTRUSTED = 7


def _lambda_for_turning(p, psi):
    """λ0⁺ whose unloaded wall turns by about ψ (exact for α → ∞ in the thin formulation)."""
    lam = p[rod.LAMBDA_MINUS] + (psi - p[rod.KAPPA0]) * (1.0 + p[rod.BETA]) / p[rod.PHI]
    return jnp.maximum(lam, 1e-3 * p[rod.LAMBDA_MINUS])


def _free_min_x(p, lam_plus, formulation):
    q = p.at[rod.LAMBDA_PLUS].set(lam_plus)
    lam, dtheta = rod.free_state(q, formulation)
    return rod.arc_min_x(q[rod.X0], rod.clamp_angle(q), lam, dtheta, 1.0)


def release_residual(u, q, static):
    r"""Release: at λ0⁺ = u[0] the unloaded wall just fits in x ≥ 0 again (high hydration).

    `q` is the packed parameters followed by a flag selecting the kind of contact:

    - `q[8] = 0`, interior tangency: with radius $R = \lambda_f/\theta'_f$ the arc's leftmost
      point, at $x_0 - R(1 + \sin\theta(0))$, touches $x = 0$ at
      $s_c = (3\pi/2 - \theta(0))/\theta'_f$ (the release proper, $s_c < 1$);
    - `q[8] = 1`, tip: the tip is on $x = 0$ (wide locules, where that leftmost point would lie
      beyond the tip); the output contact point is then $s_c = 1$.

    Outputs: $s_c$.
    """
    formulation, _ = static
    p = q[: rod.N_PARAMS].at[rod.LAMBDA_PLUS].set(u[0])
    tip = q[rod.N_PARAMS] > 0.5
    lam, dtheta = rod.free_state(p, formulation)
    theta_base = rod.clamp_angle(p)
    interior = p[rod.X0] * dtheta - lam * (1.0 + jnp.sin(theta_base))
    tip_x = rod.free_arc_tip(p, formulation)[0]
    contact = jnp.where(tip, 1.0, (1.5 * jnp.pi - theta_base) / dtheta)
    return jnp.where(tip, tip_x, interior)[None], contact[None]


def release_kind(p, tip):
    """The `q` of [`antherjax.analysis.branches.release_residual`][]: `p` and the tip flag."""
    return jnp.concatenate([p[: rod.N_PARAMS], jnp.where(tip, 1.0, 0.0)[None]])


def free_arc_events(p, static) -> dict:
    """Opening and release hydrations from the unloaded wall alone (closed-form arcs).

    Scans λ0⁺ (through the free turning angle ψ) for where the free arc first crosses x = 0 and
    where it first fits inside x ≥ 0 again, then refines each by Newton on its closed-form
    condition: no integration, cheap enough for sweeps over 10⁴–10⁶ parameter sets. Its
    `opening_reason` (`REASONS`; 0: found) names a failed solve before the geometry read from it."""
    formulation, _ = static
    p = jnp.asarray(p)
    lams = _lambda_for_turning(p, jnp.linspace(*_PSI_RANGE, _SCAN))
    min_x = jax.vmap(lambda l: _free_min_x(p, l, formulation))(lams)
    crossing = min_x < 0.0
    i_open = jnp.argmax(crossing)
    reopen = (~crossing) & (jnp.arange(_SCAN) > i_open)
    i_release = jnp.argmax(reopen)
    has_release = jnp.any(reopen)

    guess_open = bracket_root(lams, min_x, jnp.maximum(i_open, 1))
    u_open, tip_open, _, ok_open = implicit_root(shooting.opening, static, guess_open[None], p)
    # Re-admissible at high hydration either by the leftmost point of the coiling arc leaving
    # x = 0 inside the wall (the release proper, s_c < 1), or — for wide locules — by the tip
    # curling back across x = 0 (the leftmost point would lie beyond the tip, s_c > 1).
    guess_rel = bracket_root(lams, min_x, jnp.maximum(i_release, 1))
    u_int, sc_int, _, ok_int = implicit_root(
        release_residual, static, guess_rel[None], release_kind(p, False))
    u_tip, _, _, ok_tip = implicit_root(
        release_residual, static, guess_rel[None], release_kind(p, True))
    interior = (ok_int > 0) & (sc_int[0] <= 1.0)
    u_rel = jnp.where(interior, u_int, u_tip)
    sc_rel = jnp.where(interior, sc_int, 1.0)
    released = has_release & jnp.where(interior, ok_int > 0, ok_tip > 0)
    never, tip_first = ~jnp.any(crossing), tip_open[2] < shooting.THREE_HALVES_PI
    return dict(
        opening=u_open[0],
        opening_tip_angle=tip_open[2],
        ok_open=ok_open,
        tip_first=tip_first,
        opening_reason=jnp.select([never, ok_open == 0, ~tip_first], [1, 8, 3], 0),
        never_closes=never,
        closed_at_start=crossing[0],
        release=jnp.where(released, u_rel[0], jnp.inf),
        release_contact=jnp.where(released, sc_rel[0], 0.0),
    )


def _case_ii_samples(p, free, static, n_case_ii):
    """Case II sampled in the tip angle, from the opening (m0 = F = 0) to the tangency 3π/2."""
    lam_open = jnp.where(free["never_closes"], jnp.inf, free["opening"])
    tip_angles = jnp.linspace(free["opening_tip_angle"], shooting.THREE_HALVES_PI, n_case_ii)
    start = jnp.stack([0.0, 0.0, lam_open])
    ii, ok_ii = secant_scan(shooting.case_ii_at_tip_angle, static, p, tip_angles, start)
    return tip_angles, ii, ok_ii


def _case_i_samples(p, free, static, n_case_i, tangency, fn=shooting.case_i_at_contact,
                    solve=None):
    """Case I sampled in the contact point, from the tangency (s_c = 1) towards the release."""
    lam_release, sc_release = free["release"], free["release_contact"]
    sc_end = jnp.where(jnp.isfinite(lam_release), sc_release, 0.5)
    contacts = jnp.linspace(1.0, jnp.clip(sc_end, 0.05, 1.0), n_case_i)
    # Stop just short of the release itself, where F = 0 and the branch ends.
    contacts = contacts.at[-1].set(contacts[-2] + 0.98 * (contacts[-1] - contacts[-2]))
    i_rows, ok_i = secant_scan(fn, static, p, contacts, tangency, solve=solve)
    return contacts, i_rows, ok_i


def fold_estimate(tip_angles, case_ii, k):
    """The fold (m0, F, λ0⁺) interpolated from the samples k−1, k, k+1 of case II.

    λ0⁺ along the branch is a smooth function of the tip angle with a maximum at the fold; the
    parabola through three samples locates it, and (m0, F) follow by the same quadratic
    (Lagrange) interpolation. A start for the augmented fold solve, not the fold itself.
    """
    return fold_angle_estimate(tip_angles, case_ii, k)[1]


def fold_angle_estimate(tip_angles, case_ii, k):
    """`(θ, row)`: the tip angle of the parabola's vertex and the row of `fold_estimate`."""
    n = tip_angles.shape[0]
    k = jnp.clip(k, 1, n - 2)
    x = jax.lax.dynamic_slice(tip_angles, (k - 1,), (3,))
    rows = jax.lax.dynamic_slice(case_ii, (k - 1, 0), (3, 3))
    x0, x1, x2 = x[0], x[1], x[2]
    y0, y1, y2 = rows[0, 2], rows[1, 2], rows[2, 2]
    # Vertex of the parabola through (x_i, y_i).
    num = (x1 - x0) ** 2 * (y1 - y2) - (x1 - x2) ** 2 * (y1 - y0)
    den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0)
    xs = x1 - 0.5 * num / jnp.where(den == 0.0, 1.0, den)
    xs = jnp.where(den == 0.0, x1, jnp.clip(xs, x0, x2))
    weights = jnp.stack([
        (xs - x1) * (xs - x2) / ((x0 - x1) * (x0 - x2)),
        (xs - x0) * (xs - x2) / ((x1 - x0) * (x1 - x2)),
        (xs - x0) * (xs - x1) / ((x2 - x0) * (x2 - x1)),
    ])
    return xs, weights @ rows


def _first_maximum(lam_ii):
    """Index of the first local maximum of λ0⁺ along case II (the last index if none)."""
    n = lam_ii.shape[0]
    rising = jnp.diff(lam_ii) > 0
    k = jnp.where(jnp.all(rising), n - 1, jnp.argmin(rising))
    return k, k < n - 1


def locate(p, static, n_case_ii: int = N_CASE_II, n_case_i: int = N_CASE_I, *,
           guesses: Numerics | None = None, refine: bool = True) -> ClosedBranches:
    """Locate the opening, release, the case II and case I branches and the fold.

    The branch samples are Newton solves at the numerics `guesses` (default: those of
    `static`); the case boundaries that are not closed forms — the tangency (snap-through) and
    the fold — are then refined with the numerics of `static`, from the samples. Samples are
    starting guesses; boundaries decide cases, so only they need full accuracy.

    **Arguments:**

    - `p`: packed parameters (its λ0⁺ entry is ignored).
    - `static`: `(formulation, numerics)`.
    - `n_case_ii`, `n_case_i`: samples along each branch.
    - `guesses`: cheaper numerics for the samples (e.g. `GUESS_NUMERICS`).
    - `refine`: refine the tangency and the fold (False leaves the tangency at the guess
      numerics and the fold at its estimate from the samples, for a caller that refines them
      itself, as [`antherjax.transitions`][] does).

    **Returns:** a [`antherjax.analysis.branches.ClosedBranches`][]; `ok` is False and
    `reason` says why when the family could not be traced.
    """
    p = jax.lax.stop_gradient(p)
    formulation = static[0]
    sample_static = static if guesses is None else (formulation, guesses)
    free = free_arc_events(p, static)
    tip_angles, ii, ok_ii = _case_ii_samples(p, free, sample_static, n_case_ii)
    if guesses is not None and refine:
        # The last sample is the tangency: refine it at full accuracy.
        q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
        u_tan, _, _, ok_tan = implicit_root(shooting.case_ii_at_tip_angle, static, ii[-1], q_tan)
        ii = ii.at[-1].set(jnp.where(ok_tan > 0, u_tan, ii[-1]))
        ok_ii = ok_ii & (ok_tan > 0)
    contacts, i_rows, ok_i = _case_i_samples(p, free, sample_static, n_case_i, ii[-1])
    k_fold, has_fold = _first_maximum(ii[:, 2])
    start = jnp.where(has_fold, fold_estimate(tip_angles, ii, k_fold), ii[k_fold])
    if refine:
        u_fold, _, _, ok_fold = implicit_root(shooting.case_ii_fold, static, start, p)
        fold = jnp.where(has_fold & (ok_fold > 0), u_fold, ii[k_fold])
    else:
        fold, ok_fold = start, jnp.ones(())
    return _assemble(free, tip_angles, ii, ok_ii, contacts, i_rows, ok_i, k_fold, fold,
                     has_fold, ok_fold)


#: Fixed-step samples are trusted only if refining the last one (the tangency) with the caller's
#: numerics moves it by less than this (max norm on (m0, F, λ0⁺)); RK4 places it to ~1e-5 in
#: (m0, F) and ~1e-7 in λ0⁺ over the stress ranges.
SAMPLE_CHECK = 1e-3
#: λ0⁺ of neighbouring samples must differ by more than this multiple of the samples' λ0⁺ error
#: (as measured at the tangency) for their order — which decides whether there is a fold, and
#: which sample is its first maximum — to count.
ORDER_SAFETY = 100.0
#: The fold found on the fixed-step branch is trusted only if the refinement moves its tip angle
#: by less than this fraction of the sample spacing.
FOLD_CHECK = 0.05


def _fold_from_samples(p, static, fixed_static, tip_angles, ii, k):
    """The fold: located on the fixed-step branch, then corrected once with `static`."""
    n = tip_angles.shape[0]
    kc = jnp.clip(k, 1, n - 2)
    lo, hi = tip_angles[kc - 1], tip_angles[kc + 1]
    theta0, row0 = fold_angle_estimate(tip_angles, ii, k)
    theta, u, g_prime, ok = branch_extremum(tip_angle_fixed, fixed_static, p, theta0, row0,
                                            lo, hi)
    fold, _, delta, ok_full = refine_extremum(shooting.case_ii_at_tip_angle, static, p, theta,
                                              u, g_prime)
    spacing = tip_angles[1] - tip_angles[0]
    trusted = ok & ok_full & (g_prime < 0.0) & (jnp.abs(delta) < FOLD_CHECK * spacing)
    return fold, trusted


def tangency_samples(p, static, fixed_static, free, tip_angles):
    r"""Case II's fixed-step samples at `tip_angles` from the opening, and the tangency
    $\theta(1) = 3\pi/2$ refined from the last with the numerics of `static`.

    The fixed-step Jacobian differs from the adaptive one by the RK4 error, ~1e-6 relative, so
    the chord iteration with it ([`antherjax.solvers.newton.chord_solve`][]) contracts by about
    that much a step: from a sample ~1e-5 off, two plain integrations instead of Newton's two
    forward-mode passes (each ≈ 2× a plain one). Newton from the sample follows if the chord
    stops short. The snap-through is this root's λ0⁺, so the chord step from the last
    evaluated iterate is taken too (its residual is at hand: no integration), putting the
    root ~ρ closer than the chord's stopping test (|Δu|/(1 − ρ) < tol) vouches for.

    **Returns:** `(ii, ok_ii, u_tan, ok_tan, moved, lam_error)`: the samples, the tangency,
    how far refining moved it, and from that the samples' λ0⁺ error: λ0⁺'s move plus a share
    of (m0, F)'s, so that a move that happens to be small in λ0⁺ vouches for nothing.
    """
    start = jnp.stack([0.0, 0.0, free["opening"]])
    ii, _, jacs, ok_ii = tangent_scan(tip_angle_fixed, fixed_static, p, tip_angles, start)
    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])
    u, _, res, ok = implicit_root(shooting.case_ii_at_tip_angle, static, ii[-1], q_tan,
                                  jac0=jacs[-1])
    u_tan = u - jnp.linalg.solve(jacs[-1], res)
    moved = jnp.abs(u_tan - ii[-1])
    return ii, ok_ii, u_tan, ok > 0, moved, moved[2] + 1e-2 * jnp.max(moved[:2])


def _no_family(free, tip_angles, n_case_i):
    # No closed family (the free events say why, see `_assemble`): nothing to trace.
    nan = jnp.full((3,), jnp.nan)
    n = tip_angles.shape[0]
    return (jnp.tile(nan, (n, 1)), jnp.ones(n_case_i), jnp.tile(nan, (n_case_i, 1)),
            jnp.array(n - 1), nan, jnp.array(False), jnp.array(True))


#: Case I samples decide nothing (they are equilibrium guesses, interpolated in λ0⁺ to ~1e-3):
#: half the steps of the case II samples place them to ~1e-4, at half the cost.
CASE_I_STEPS = 16


def case_i_fixed(formulation, fixed: FixedStep):
    """The static settings of fixed-step case I samples: `fixed`, at most `CASE_I_STEPS`."""
    return (formulation, fixed._replace(steps=min(fixed.steps, CASE_I_STEPS)))


def locate_fast(p, static, n_case_ii: int = N_CASE_II, n_case_i: int = N_CASE_I, *,
                case_i: bool = True, fixed: FixedStep = FIXED_STEP):
    r"""[`antherjax.analysis.branches.locate`][] from fixed-step samples, checked.

    The same samples as `locate` (the same tip angles, contact points and secant predictor),
    each solved with `fixed` (RK4 at equal steps, ~1e-7; `antherjax.solvers.scan`) instead of
    adaptive integration — 5–10× cheaper. Then, with the numerics of `static`:

    - the **tangency** is refined from the last sample by the chord iteration on that
      sample's fixed-step Jacobian (`tangency_samples`); how far it moves measures the
      samples' error $e$;
    - the **fold**, if the samples have a maximum, is first located on the fixed-step branch
      (secant on $g = d\lambda_0^+/d\theta(1)$, whose Jacobians the Newton solves give for free)
      and then corrected by one solve there: $\delta = -g/g'$ (`refine_extremum`). λ0⁺ is
      stationary at the fold, so its error is $O(\delta^2)$, and $(m_0, F)$ follow to
      $O(\delta^2)$ too.

    No case is chosen by luck: the result is trusted only if every solve converged, the
    tangency moved by less than `SAMPLE_CHECK`, the λ0⁺ differences that decide whether there is
    a fold (and where) exceed `ORDER_SAFETY`·$e$, and the fold correction is below `FOLD_CHECK`
    of the spacing. Otherwise the caller must use `locate` ([`antherjax.transitions`][] does).

    **Arguments:** as `locate`; `case_i=False` skips the case I samples (only equilibria reuse
    them: the rows are then the tangency repeated and `contact` is 1); `fixed`, the fixed-step
    settings (case I with at most `CASE_I_STEPS` steps).

    **Returns:** `(branches, trusted)`: a [`antherjax.analysis.branches.ClosedBranches`][]
    whose tangency (`case_ii[-1]`) and `fold` are refined with `static`, and whether to trust it.
    """
    p = jax.lax.stop_gradient(p)
    fixed_static = (static[0], fixed)
    free = free_arc_events(p, static)
    family = (free["opening_reason"] == 0) & ~free["closed_at_start"]
    tip_angles = jnp.linspace(free["opening_tip_angle"], shooting.THREE_HALVES_PI, n_case_ii)

    def traced():
        ii, ok_ii, u_tan, ok_tan, moved, lam_error = tangency_samples(
            p, static, fixed_static, free, tip_angles)
        k_fold, has_fold = _first_maximum(ii[:, 2])
        # Every difference up to the first fall decides the order that `_first_maximum` read.
        deciding = jnp.arange(n_case_ii - 1) <= k_fold
        clear = jnp.abs(jnp.diff(ii[:, 2])) > ORDER_SAFETY * lam_error + 1e-12
        ordered = jnp.all(clear | ~deciding)
        fold, fold_ok = jax.lax.cond(
            has_fold,
            lambda: _fold_from_samples(p, static, fixed_static, tip_angles, ii, k_fold),
            lambda: (u_tan, jnp.array(True)))
        ii = ii.at[-1].set(u_tan)
        if case_i:
            contacts, i_rows, ok_i = _case_i_samples(p, free, case_i_fixed(static[0], fixed),
                                                     n_case_i, u_tan,
                                                     fn=contact_fixed, solve="newton")
        else:
            contacts, i_rows, ok_i = jnp.ones(n_case_i), jnp.tile(u_tan, (n_case_i, 1)), True
        trusted = ok_ii & ok_tan & (jnp.max(moved) < SAMPLE_CHECK) & ordered & fold_ok & ok_i
        return ii, contacts, i_rows, k_fold, fold, has_fold, trusted

    ii, contacts, i_rows, k_fold, fold, has_fold, trusted = jax.lax.cond(
        family, traced, lambda: _no_family(free, tip_angles, n_case_i))
    b = _assemble(free, tip_angles, ii, jnp.array(True), contacts, i_rows, jnp.array(True),
                  k_fold, fold, has_fold, jnp.ones(()))
    return b, trusted


def _assemble(free, tip_angles, ii, ok_ii, contacts, i_rows, ok_i, k_fold, fold, has_fold,
              ok_fold) -> ClosedBranches:
    never_closes = free["never_closes"]
    reason = jnp.select(
        [never_closes, free["closed_at_start"], free["opening_reason"] != 0,
         ~ok_ii, ~ok_i, has_fold & (ok_fold == 0)],
        [1, 2, free["opening_reason"], 4, 5, 6],
        0,
    )
    return ClosedBranches(
        opening=jnp.where(never_closes, jnp.inf, free["opening"]),
        opening_tip_angle=free["opening_tip_angle"],
        release=free["release"],
        release_contact=free["release_contact"],
        tip_angle=tip_angles,
        case_ii=ii,
        contact=contacts,
        case_i=i_rows,
        fold_index=k_fold,
        fold=fold,
        has_fold=has_fold,
        always_open=never_closes,
        ok=reason == 0,
        reason=reason,
    )


#: How close λ0⁺ may come to a boundary located at the guess numerics before that boundary is
#: refined at full accuracy (the guess numerics locate it to ~1e-7; see `locate_near`).
BOUNDARY_MARGIN = 1e-4


def _on_grid(b: ClosedBranches, n_case_i: int) -> ClosedBranches:
    """A full scan (case II at half the coarse step) reduced to the coarse scan's shapes: every
    other case II sample, and `n_case_i` case I samples spread over the branch."""
    keep = jnp.round(jnp.linspace(0, b.case_i.shape[0] - 1, n_case_i)).astype(int)
    return eqx.tree_at(
        lambda c: (c.tip_angle, c.case_ii, c.contact, c.case_i, c.fold_index),
        b,
        (b.tip_angle[::2], b.case_ii[::2], b.contact[keep], b.case_i[keep], b.fold_index // 2),
    )


def select_case(branches: ClosedBranches, lam_plus, path: str, xp=jnp):
    """Case code (1, 2, 3) reached along `path` at λ0⁺ (see [`antherjax.analysis.equilibrium`][]).

    Open when the free arc is admissible: below the opening, or above the release (which for
    wide locules can come before the snap-through: the closed family then ends there).
    Otherwise case II up to the snap-through on dehydration, up to the fold on rehydration.
    `xp=numpy` decides on the host, from the same float64 values and comparisons (so the same
    case), for a concrete call that then runs only that case's program.
    """
    return case_between(case_bounds(branches, xp), lam_plus, path, xp)


def case_bounds(branches: ClosedBranches, xp=jnp):
    """The λ0⁺ that `select_case` compares with: (opening, release, snap-through, fold)."""
    return (xp.asarray(branches.opening), xp.asarray(branches.release),
            xp.asarray(branches.case_ii)[-1, 2], xp.asarray(branches.fold)[2])


def case_between(bounds, lam_plus, path: str, xp=jnp):
    """`select_case` from its `case_bounds`; with Python floats and `xp=shooting.SCALARS`,
    a warm call's choice in a µs (the same comparisons, so the same case)."""
    opening, release, snap_through, fold = bounds
    upper_ii = snap_through if path == "dehydration" else fold
    open_ = (lam_plus <= opening) | (lam_plus > release)
    return xp.where(open_, 3, xp.where(lam_plus <= upper_ii, 2, 1))


#: The largest λ0⁺ error of `locate_near`'s fixed-step samples (measured at the tangency) that
#: it trusts: 100× below `BOUNDARY_MARGIN`, so no decision near a boundary rests on them.
NEAR_CHECK = 1e-6


def locate_near(p, static, lam_plus, path: str, n_case_ii: int = 8, n_case_i: int = 5, *,
                guesses: Numerics, fallback: bool = True,
                fixed: FixedStep = FIXED_STEP) -> ClosedBranches:
    r"""What one equilibrium at λ0⁺ along `path` needs of the closed family, and no more.

    The opening and the release are closed forms; outside them (an open wall) nothing else is
    located. Case II is sampled at `n_case_ii` tip angles with the fixed-step
    integration `fixed` (RK4), and its last sample, the tangency (snap-through), is refined at
    full accuracy; how far that moves it measures the samples' error, and if it exceeds
    `NEAR_CHECK` the samples are taken again with the adaptive numerics `guesses` (the tangency
    then refined only when λ0⁺ lies within `BOUNDARY_MARGIN` of it). On rehydration the fold
    decides: every sample has λ0⁺ ≤ the fold, so a λ0⁺ below the largest sample by more than
    `BOUNDARY_MARGIN` is on the stable case II segment for sure, and only closer or above it is
    the fold refined. Only if λ0⁺
    selects case I is that branch followed, in λ0⁺ itself, from the tangency to λ0⁺ in
    `n_case_i` fixed-step points (at most `CASE_I_STEPS` RK4 steps: guesses, as in
    `locate_fast`). If the coarse scan fails anywhere (large steps near a difficult
    wall), the full [`antherjax.analysis.branches.locate`][] is run instead, so no case is
    chosen on a failed scan. With `fallback=False` that is left to the caller (the failed scan
    is reported in `ok` and `reason`): [`antherjax.equilibrium`][] then locates the whole
    family on the host, which spares every first call the tracing of the fallback.

    Under `jax.vmap` the conditionals become selects and every branch is computed: use
    `jax.lax.map` for batches.

    **Returns:** a [`antherjax.analysis.branches.ClosedBranches`][] whose case boundaries are
    exact where λ0⁺ needs them and whose samples are guesses.
    """
    p = jax.lax.stop_gradient(p)
    lam_plus = jax.lax.stop_gradient(lam_plus)
    formulation = static[0]
    coarse = (formulation, guesses)
    free = free_arc_events(p, static)
    # Below the opening and above the release the wall is the free arc: no samples needed.
    lam_open = jnp.where(free["never_closes"], jnp.inf, free["opening"])
    closed = (lam_plus > lam_open) & (lam_plus <= free["release"])

    def open_wall():
        angles = jnp.linspace(free["opening_tip_angle"], shooting.THREE_HALVES_PI, n_case_ii)
        return angles, jnp.tile(jnp.stack([0.0, 0.0, lam_open]), (n_case_ii, 1)), jnp.array(True)

    q_tan = jnp.concatenate([p, jnp.array([shooting.THREE_HALVES_PI])])

    def refine_tangency(row):
        u, _, _, ok = implicit_root(shooting.case_ii_at_tip_angle, static, row, q_tan)
        return jnp.where(ok > 0, u, jnp.full_like(u, jnp.nan))

    def adaptive_samples():
        tip_angles, ii, ok_ii = _case_ii_samples(p, free, coarse, n_case_ii)
        near_snap = jnp.abs(lam_plus - ii[-1, 2]) < BOUNDARY_MARGIN
        ii = ii.at[-1].set(jax.lax.cond(near_snap, refine_tangency, lambda r: r, ii[-1]))
        return tip_angles, ii, ok_ii & jnp.all(jnp.isfinite(ii[-1]))

    def closed_samples():
        # Fixed-step samples (4-5x cheaper than adaptive ones), the tangency refined at full
        # accuracy; how far it moved bounds their error. Trusted only if far below the
        # margins the decisions below use, else the adaptive samples are taken instead.
        tip_angles = jnp.linspace(free["opening_tip_angle"], shooting.THREE_HALVES_PI,
                                  n_case_ii)
        ii, ok_ii, u_tan, ok_tan, _, lam_error = tangency_samples(
            p, static, (formulation, fixed), free, tip_angles)
        trusted = ok_ii & ok_tan & (lam_error < NEAR_CHECK) & jnp.all(jnp.isfinite(u_tan))
        return jax.lax.cond(trusted, lambda: (tip_angles, ii.at[-1].set(u_tan), jnp.array(True)),
                            adaptive_samples)

    tip_angles, ii, ok_ii = jax.lax.cond(closed, closed_samples, open_wall)

    k_fold, has_fold = _first_maximum(ii[:, 2])
    estimate = jnp.where(has_fold, fold_estimate(tip_angles, ii, k_fold), ii[k_fold])
    # Below the largest sample the wall is on the stable segment whatever the exact fold is.
    estimate = estimate.at[2].set(jnp.maximum(estimate[2], ii[k_fold, 2]))
    need_fold = (closed & (path == "rehydration") & has_fold
                 & (lam_plus > ii[k_fold, 2] - BOUNDARY_MARGIN))

    def refine_fold(start):
        u, _, _, ok = implicit_root(shooting.case_ii_fold, static, start, p)
        return u, ok

    fold, ok_fold = jax.lax.cond(need_fold, refine_fold, lambda s: (s, jnp.ones(())), estimate)
    fold = jnp.where(ok_fold > 0, fold, estimate)

    coarse_branches = _assemble(free, tip_angles, ii, ok_ii,
                                jnp.ones(n_case_i), jnp.tile(ii[-1], (n_case_i, 1)),
                                jnp.array(True), k_fold, fold, has_fold, ok_fold)
    case = select_case(coarse_branches, lam_plus, path)

    def with_case_i(b):
        # Continue case I in λ0⁺ itself from the tangency (s_c = 1), in fixed steps (guesses,
        # 3-4x cheaper than adaptive): the last sample is the coarse answer, the best guess.
        lams = jnp.linspace(ii[-1, 2], lam_plus, n_case_i)
        start = jnp.stack([ii[-1, 0], ii[-1, 1], 1.0])
        us, ok_i = secant_scan(lambda_fixed, case_i_fixed(formulation, fixed), p, lams, start,
                               solve="newton")
        i_rows = jnp.stack([us[:, 0], us[:, 1], lams], axis=1)
        return _assemble(free, tip_angles, ii, ok_ii, us[:, 2], i_rows, ok_i, k_fold, fold,
                         has_fold, ok_fold)

    located = jax.lax.cond(case == 1, with_case_i, lambda b: b, coarse_branches)
    if not fallback:
        return located
    failed = closed & ~located.ok & ~free["never_closes"]
    # The fallback is `locate` at its default sampling (as robust as ever), on this grid.
    return jax.lax.cond(
        failed,
        lambda: _on_grid(locate(p, static, 2 * n_case_ii - 1, N_CASE_I, guesses=guesses),
                         n_case_i),
        lambda: located,
    )
