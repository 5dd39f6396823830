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
case II branch, where stability is exchanged) is refined from the largest sample by solving the
augmented system $(x(1), m(1), \det J) = 0$.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ..model import rod

from ..solvers import shooting
from ..solvers.implicit import implicit_root

#: Samples along each branch; enough that every secant step converges for the presets and the
#: stress-test ranges (tests/test_branches.py).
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
}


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
    """The `q` of [`antherjax.branches.release_residual`][]: `p` and the tip flag."""
    return jnp.concatenate([p[: rod.N_PARAMS], jnp.where(tip, 1.0, 0.0)[None]])


def _interp_bracket(lams, values, i):
    """Linear root estimate between samples i-1 and i of `values` (a sign change)."""
    a, b = values[i - 1], values[i]
    w = a / jnp.where(a == b, 1.0, a - b)
    return lams[i - 1] + jnp.clip(w, 0.0, 1.0) * (lams[i] - lams[i - 1])


def _continue(fn, static, q_base, coords, start):
    """Natural-parameter continuation of `fn` in the branch coordinate `coords` (lax.scan)."""

    def step(carry, coord):
        prev, prevprev, ok_so_far, first = carry
        guess = jnp.where(first, prev, 2.0 * prev - prevprev)
        q = jnp.concatenate([q_base, coord[None]])
        u, _, _, converged = implicit_root(fn, static, guess, q)
        ok = ok_so_far & (converged > 0)
        u = jnp.where(ok, u, prev)
        return (u, prev, ok, jnp.array(False)), (u, ok)

    init = (start, start, jnp.array(True), jnp.array(True))
    (_, _, ok, _), (us, oks) = jax.lax.scan(step, init, coords)
    return us, ok


def free_arc_events(p, static) -> dict:
    """Opening and release hydrations from the unloaded wall alone (closed-form arcs).

    Scans λ0⁺ (through the free turning angle ψ) for where the free arc first crosses x = 0 and
    where it first fits inside x ≥ 0 again, then refines each by Newton on its closed-form
    condition. No integration: cheap enough for sweeps over 10⁴–10⁶ parameter sets.
    """
    formulation, _ = static
    p = jnp.asarray(p)
    lams = _lambda_for_turning(p, jnp.linspace(*_PSI_RANGE, _SCAN))
    min_x = jax.vmap(lambda l: _free_min_x(p, l, formulation))(lams)
    crossing = min_x < 0.0
    i_open = jnp.argmax(crossing)
    reopen = (~crossing) & (jnp.arange(_SCAN) > i_open)
    i_release = jnp.argmax(reopen)
    has_release = jnp.any(reopen)

    guess_open = _interp_bracket(lams, min_x, jnp.maximum(i_open, 1))
    u_open, tip_open, _, ok_open = implicit_root(shooting.opening, static, guess_open[None], p)
    # Re-admissible at high hydration either by the leftmost point of the coiling arc leaving
    # x = 0 inside the wall (the release proper, s_c < 1), or — for wide locules — by the tip
    # curling back across x = 0 (the leftmost point would lie beyond the tip, s_c > 1).
    guess_rel = _interp_bracket(lams, min_x, jnp.maximum(i_release, 1))
    u_int, sc_int, _, ok_int = implicit_root(
        release_residual, static, guess_rel[None], release_kind(p, False))
    u_tip, _, _, ok_tip = implicit_root(
        release_residual, static, guess_rel[None], release_kind(p, True))
    interior = (ok_int > 0) & (sc_int[0] <= 1.0)
    u_rel = jnp.where(interior, u_int, u_tip)
    sc_rel = jnp.where(interior, sc_int, 1.0)
    released = has_release & jnp.where(interior, ok_int > 0, ok_tip > 0)
    return dict(
        opening=u_open[0],
        opening_tip_angle=tip_open[2],
        ok_open=ok_open,
        tip_first=tip_open[2] < shooting.THREE_HALVES_PI,
        never_closes=~jnp.any(crossing),
        closed_at_start=crossing[0],
        release=jnp.where(released, u_rel[0], jnp.inf),
        release_contact=jnp.where(released, sc_rel[0], 0.0),
    )


def locate(p, static, n_case_ii: int = N_CASE_II, n_case_i: int = N_CASE_I) -> ClosedBranches:
    """Locate the opening, release, the case II and case I branches and the fold.

    **Arguments:**

    - `p`: packed parameters (its λ0⁺ entry is ignored).
    - `static`: `(formulation, numerics)`.

    **Returns:** a [`antherjax.branches.ClosedBranches`][]; `ok` is False and `reason` says
    why when the family could not be traced.
    """
    p = jax.lax.stop_gradient(p)
    free = free_arc_events(p, static)
    # A wall that never reaches the symmetry line is open at every hydration.
    lam_open = jnp.where(free["never_closes"], jnp.inf, free["opening"])
    theta_open = free["opening_tip_angle"]
    lam_release, sc_release = free["release"], free["release_contact"]
    never_closes, closed_at_start = free["never_closes"], free["closed_at_start"]
    tip_first, ok_open = free["tip_first"], free["ok_open"]

    # 2. Case II: tip angle from the opening (exact: m0 = F = 0) to the tangency 3π/2.
    tip_angles = jnp.linspace(theta_open, shooting.THREE_HALVES_PI, n_case_ii)
    start = jnp.stack([0.0, 0.0, lam_open])
    ii, ok_ii = _continue(shooting.case_ii_at_tip_angle, static, p, tip_angles, start)

    # 3. Case I: contact point from the tangency (s_c = 1) towards the release point.
    sc_end = jnp.where(jnp.isfinite(lam_release), sc_release, 0.5)
    contacts = jnp.linspace(1.0, jnp.clip(sc_end, 0.05, 1.0), n_case_i)
    # Stop just short of the release itself, where F = 0 and the branch ends.
    contacts = contacts.at[-1].set(contacts[-2] + 0.98 * (contacts[-1] - contacts[-2]))
    i_rows, ok_i = _continue(shooting.case_i_at_contact, static, p, contacts, ii[-1])

    # 4. Fold: first local maximum of λ0⁺ along case II, refined by the augmented system.
    lam_ii = ii[:, 2]
    rising = jnp.diff(lam_ii) > 0
    k_fold = jnp.where(jnp.all(rising), n_case_ii - 1, jnp.argmin(rising))
    interior = k_fold < n_case_ii - 1
    u_fold, _, _, ok_fold = implicit_root(shooting.case_ii_fold, static, ii[k_fold], p)
    fold = jnp.where(interior & (ok_fold > 0), u_fold, ii[k_fold])

    reason = jnp.select(
        [never_closes, closed_at_start, ~tip_first | (ok_open == 0), ~ok_ii, ~ok_i,
         interior & (ok_fold == 0)],
        [1, 2, 3, 4, 5, 6],
        0,
    )
    return ClosedBranches(
        opening=lam_open,
        opening_tip_angle=theta_open,
        release=lam_release,
        release_contact=sc_release,
        tip_angle=tip_angles,
        case_ii=ii,
        contact=contacts,
        case_i=i_rows,
        fold_index=k_fold,
        fold=fold,
        has_fold=interior,
        always_open=never_closes,
        ok=reason == 0,
        reason=reason,
    )


def stable_case_ii_guess(branches: ClosedBranches, lam_plus):
    """(m0, F) on the stable case II segment (opening → fold) by interpolation in λ0⁺."""
    n = branches.case_ii.shape[0]
    idx = jnp.arange(n)
    before = idx <= branches.fold_index
    xp = jnp.where(before, branches.case_ii[:, 2], branches.fold[2] + 1e-12 * idx)
    fp = jnp.where(before[:, None], branches.case_ii, branches.fold[None, :])
    return jnp.stack([jnp.interp(lam_plus, xp, fp[:, 0]), jnp.interp(lam_plus, xp, fp[:, 1])])


def case_i_guess(branches: ClosedBranches, lam_plus):
    """(m0, F, s_c) on the case I branch by interpolation in λ0⁺."""
    xp = branches.case_i[:, 2]
    return jnp.stack([
        jnp.interp(lam_plus, xp, branches.case_i[:, 0]),
        jnp.interp(lam_plus, xp, branches.case_i[:, 1]),
        jnp.interp(lam_plus, xp, branches.contact),
    ])
