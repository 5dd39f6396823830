r"""Bifurcation diagram in λ0⁺: pseudo-arclength continuation of the closed branches.

Case II is the curve $R_{II}(m_0, F, \lambda_0^+) = (x(1), m(1)) = 0$ in
$z = (m_0, F, \lambda_0^+)$; case I is $R_I(m_0, F, s_c, \lambda_0^+) = 0$. Each is followed by
pseudo-arclength continuation (Keller): from a point $z_k$ with unit tangent $t_k$
(the null vector of $\partial R/\partial z$),

$$\text{predict } \hat z = z_k + h t_k,\qquad
  \text{correct } R(z) = 0,\ t_k\cdot(z - \hat z) = 0 \text{ (Newton)},$$

with the step $h$ grown after easy corrections and halved after failed ones, so the fold of
case II (where $\lambda_0^+$ turns back) is passed without special treatment.

- Case II starts at the **opening** (exact: $F = 0$, $m \equiv 0$, the free arc) in the direction
  of increasing $F$ and ends at the **tangency** $\theta(1) = 3\pi/2$.
- Case I starts at the tangency ($s_c = 1$) with $s_c$ decreasing and ends at the top of the
  λ0⁺ range or at the **release** ($F = 0$).
- Case III is the free arc in closed form on the λ0⁺ where it is admissible.

**Stability** (MODEL.md §3; documented choice): along case II, stability is exchanged where the
branch turns in λ0⁺, i.e. where $\det\partial(x(1), m(1))/\partial(m_0, F)$ changes sign. The
branch is anchored at the opening, where the wall is the unloaded free arc — a stable state — so a
point is stable when that determinant has the sign it has at the opening. Case III (unloaded
arcs) and case I are stable, as in the paper; along case I the sign of its 3×3 shooting
determinant is monitored and a change of sign (a fold, absent for the presets) marks the rest of
the branch unstable.
"""

from __future__ import annotations

import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..cache import program
from ..model import rod

from ..solvers import shooting
from ..errors import ConvergenceError, ParameterError
from ..solvers.newton import newton_solve
from ..solvers.numerics import DEFAULT, Numerics
from ..model.params import AntherParams
from .transitions import Transitions, transitions as locate_transitions


def _residual_ii(z, p, static):
    q = p.at[rod.LAMBDA_PLUS].set(z[2])
    return shooting.case_ii(z[:2], q, static)


def _residual_i(z, p, static):
    q = p.at[rod.LAMBDA_PLUS].set(z[3])
    return shooting.case_i(z[:3], q, static)


_RESIDUALS = {"II": _residual_ii, "I": _residual_i}


@program("continuation-correct", static_argnums=(3, 4))
def _correct(z_pred, tangent, p, case: str, static):
    """Newton corrector on the pseudo-arclength system, then the new tangent and stability."""
    residual = _RESIDUALS[case]
    numerics = static[-1]

    def augmented(z, args):
        res, end = residual(z, p, static)
        return jnp.concatenate([res, (tangent @ (z - z_pred))[None]]), end

    sol = newton_solve(augmented, z_pred, None, tol=numerics.newton_tol, max_steps=12)
    z, end = sol.value, sol.aux
    jac = jax.jacfwd(lambda v: residual(v, p, static)[0])(z)
    bordered = jnp.concatenate([jac, tangent[None, :]])
    new_tangent = jnp.linalg.solve(bordered, jnp.eye(z.shape[0])[-1])
    new_tangent = new_tangent / jnp.linalg.norm(new_tangent)
    det = jnp.linalg.det(jac[:, :-1])
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(new_tangent))
    return z, new_tangent, end, det, ok, sol.stats["num_steps"]


class Branch(eqx.Module):
    """One branch of the diagram: arrays over its points (NumPy).

    `contact_s` is 1 on case II and NaN on case III; `stable` is a boolean mask.
    """

    case: str = eqx.field(static=True)
    lambda_plus: np.ndarray
    y_symmetry: np.ndarray
    contact_force: np.ndarray
    contact_s: np.ndarray
    moment_base: np.ndarray
    stable: np.ndarray

    def __len__(self) -> int:
        return int(self.lambda_plus.shape[0])


class BifurcationDiagram(eqx.Module):
    """All equilibria of one parameter set over a λ0⁺ range (Fig. 2b).

    **Fields:** `params`, `lambda_range` (high, low), `transitions` (exact events), and
    `branches`, a dict {"I", "II", "III"} of [`antherjax.Branch`][]. The
    `events` property gives (λ0⁺, y_symmetry) of the opening, snap-through, fold and release.
    """

    params: AntherParams
    lambda_range: tuple = eqx.field(static=True)
    transitions: Transitions
    branches: dict
    events: dict

    @property
    def n_points(self) -> int:
        return sum(len(b) for b in self.branches.values())

    def _stable_ii_y(self, lam):
        b = self.branches["II"]
        mask = b.stable
        order = np.argsort(b.lambda_plus[mask])
        return float(np.interp(lam, b.lambda_plus[mask][order], b.y_symmetry[mask][order]))

    def _case_i_y(self, lam):
        b = self.branches["I"]
        order = np.argsort(b.lambda_plus)
        return float(np.interp(lam, b.lambda_plus[order], b.y_symmetry[order]))

    def dehydration_path(self):
        """(λ0⁺, y_symmetry, case) along dehydration from the top of the range: I, snap to
        stable II, open to III. Returns a list of (lam array, y array, case) segments."""
        hi = self.lambda_range[0]
        tr = self.transitions
        snap, opening = float(tr.snap_through), float(tr.opening)
        segs = []
        b1 = self.branches["I"]
        keep = b1.lambda_plus <= hi
        segs.append((b1.lambda_plus[keep][::-1], b1.y_symmetry[keep][::-1], "I"))
        segs.append((np.array([snap, snap]),
                     np.array([self._case_i_y(snap), self._stable_ii_y(snap)]), "jump"))
        b2 = self.branches["II"]
        keep = b2.stable & (b2.lambda_plus <= snap)
        order = np.argsort(-b2.lambda_plus[keep])
        segs.append((b2.lambda_plus[keep][order], b2.y_symmetry[keep][order], "II"))
        b3 = self.branches["III"]
        keep = b3.lambda_plus <= opening
        segs.append((b3.lambda_plus[keep][::-1], b3.y_symmetry[keep][::-1], "III"))
        return segs

    def rehydration_path(self):
        """Segments along rehydration of an open wall: III, stable II up to the fold, jump to I."""
        hi = self.lambda_range[0]
        fold, opening = float(self.transitions.fold), float(self.transitions.opening)
        segs = []
        b3 = self.branches["III"]
        keep = b3.lambda_plus <= opening
        segs.append((b3.lambda_plus[keep], b3.y_symmetry[keep], "III"))
        b2 = self.branches["II"]
        keep = b2.stable
        order = np.argsort(b2.lambda_plus[keep])
        segs.append((b2.lambda_plus[keep][order], b2.y_symmetry[keep][order], "II"))
        segs.append((np.array([fold, fold]),
                     np.array([self._stable_ii_y(fold), self._case_i_y(fold)]), "jump"))
        b1 = self.branches["I"]
        keep = (b1.lambda_plus >= fold) & (b1.lambda_plus <= hi)
        segs.append((b1.lambda_plus[keep], b1.y_symmetry[keep], "I"))
        return segs

    def plot(self, ax=None, **kwargs):
        """Fig. 2b: y at the symmetry line against λ0⁺; returns the Axes. A file name in
        place of `ax` draws on a new figure and writes it there."""
        from ..plots.target import axes_and_path, write
        from ..plots.walls import plot_bifurcation

        ax, path = axes_and_path(ax)
        return write(plot_bifurcation(self, ax=ax, **kwargs), path)

    def __repr__(self) -> str:
        sizes = ", ".join(f"{k}: {len(b)}" for k, b in self.branches.items())
        return (
            f"BifurcationDiagram(lambda_range={self.lambda_range}, points={{{sizes}}}, "
            f"{self.transitions!r})"
        )


def _arclength(case, z0, t0, p, static, *, stop, h0, h_max, h_min, progress, label):
    """Follow one branch; `stop(z, end)` ends it. Returns lists of z, end states, dets."""
    zs, ends, dets = [np.asarray(z0)], [None], [None]
    z, t, h = jnp.asarray(z0), jnp.asarray(t0), h0
    while True:
        z_new, t_new, end, det, ok, iters = _correct(z + h * t, t, p, case, static)
        if not bool(ok) or float(t_new @ t) < 0.5:
            # Too long a step: the corrector failed or jumped to another part of the curve.
            h *= 0.5
            if h < h_min:
                raise ConvergenceError(
                    f"continuation of case {case} stalled at lambda_plus="
                    f"{float(z[-1]):.6g} (step below {h_min:g})"
                )
            continue
        z, t = z_new, t_new
        zs.append(np.asarray(z))
        ends.append(np.asarray(end))
        dets.append(float(det))
        if int(iters) <= 3:
            h = min(1.5 * h, h_max)
        if progress and len(zs) % 25 == 0:
            print(f"  {label}: {len(zs)} points, lambda_plus = {float(z[-1]):.4f}", file=sys.stderr)
        if stop(np.asarray(z), np.asarray(end)) or len(zs) > 5000:
            return zs, ends, dets


@program("continuation-free-arcs", static_argnums=(2,))
def _free_arcs(p, lams, formulation):
    def tip(lam):
        return rod.free_arc_tip(p.at[rod.LAMBDA_PLUS].set(lam), formulation)

    _, y, _ = jax.vmap(tip)(lams)
    return y


@program("continuation-end", static_argnums=(2, 3))
def _end_state(z, p, case, static):
    return _RESIDUALS[case](z, p, static)[1]


@program("continuation-tangent", static_argnums=(2, 3))
def _tangent_at(z, p, case, static):
    jac = jax.jacfwd(lambda v: _RESIDUALS[case](v, p, static)[0])(z)
    _, _, vt = jnp.linalg.svd(jac)
    return vt[-1], jnp.linalg.det(jac[:, :-1])


def continuation(
    params: AntherParams,
    lambda_range: tuple[float, float] = (1.9, 0.56),
    *,
    transitions: Transitions | None = None,
    max_step: float = 0.08,
    n_open: int = 160,
    numerics: Numerics = DEFAULT,
    progress: bool = False,
) -> BifurcationDiagram:
    r"""Every branch of equilibria over a λ0⁺ range, with stability and events (Fig. 2b).

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][].
    - `lambda_range`: (high, low) hydration; the dehydration path runs from high to low.
    - `transitions`: precomputed [`antherjax.Transitions`][] of the same params (optional;
      located with their default settings otherwise).
    - `max_step`: largest pseudo-arclength step in $(m_0, F[, s_c], \lambda_0^+)$.
    - `n_open`: points on the case III (closed-form) branch.
    - `numerics`: solver settings; `progress`: report progress on stderr.

    **Returns:** a [`antherjax.BifurcationDiagram`][].
    """
    hi, lo = float(max(lambda_range)), float(min(lambda_range))
    if not (lo > 0 and np.isfinite(hi)):
        raise ParameterError(f"lambda_range must be positive and finite, got {lambda_range}")
    start = time.perf_counter()
    # Transitions keep their own (faster at equal accuracy) default settings.
    tr = locate_transitions(params) if transitions is None else transitions
    static = (params.formulation, numerics)
    p = jnp.asarray(params.to_vector(0.0))
    b = tr.branches
    opening, snap = float(tr.opening), float(tr.snap_through)
    release = float(tr.release)
    if not (np.isfinite(opening) and np.isfinite(snap)):
        raise ConvergenceError(
            "continuation needs a closed family from the opening to a snap-through; for these "
            f"parameters it has none ({tr!r}); use equilibrium() for single states"
        )

    # Case II from the opening (exact) to the tangency θ(1) = 3π/2.
    z0 = np.array([0.0, 0.0, opening])
    t0, det0 = _tangent_at(jnp.asarray(z0), p, "II", static)
    t0 = t0 * np.sign(float(t0[1]))  # into F > 0
    tangency = np.asarray(b.case_ii[-1])

    def stop_ii(z, end):
        return end[2] >= shooting.THREE_HALVES_PI or z[2] < 0.5 * lo

    zs, ends, dets = _arclength(
        "II", z0, t0, p, static, stop=stop_ii, h0=0.05, h_max=max_step, h_min=1e-7,
        progress=progress, label="case II",
    )
    # Replace the overshooting last point by the exact tangency.
    zs[-1] = tangency
    ii = np.array(zs)
    y_ii = np.array([0.0] + [e[1] for e in ends[1:]])
    y_ii[0] = float(_free_arcs(p, jnp.array([opening]), params.formulation)[0])
    tan_y = float(_end_state(jnp.asarray(tangency), p, "II", static)[1])
    y_ii[-1] = tan_y
    sign0 = np.sign(float(det0))
    dets_ii = np.array([float(det0)] + dets[1:])
    stable_ii = np.sign(dets_ii) == sign0
    stable_ii[0] = True

    # Case I from the tangency (s_c = 1) with s_c decreasing.
    z1 = np.array([tangency[0], tangency[1], 1.0, tangency[2]])
    t1, _ = _tangent_at(jnp.asarray(z1), p, "I", static)
    t1 = t1 * -np.sign(float(t1[2]))  # into s_c < 1

    def stop_i(z, end):
        return z[3] >= hi or z[1] <= 0.0 or z[2] <= 1e-3

    zs1, ends1, dets1 = _arclength(
        "I", z1, t1, p, static, stop=stop_i, h0=0.05, h_max=max_step, h_min=1e-7,
        progress=progress, label="case I",
    )
    i_rows = np.array(zs1)
    y_i = np.array([tan_y] + [e[1] for e in ends1[1:]])
    dets_i = np.array(dets1[1:])
    flips = np.concatenate([[False], np.cumsum(np.abs(np.diff(np.sign(dets_i)))) > 0]) if len(dets_i) else []
    stable_i = np.ones(len(i_rows), dtype=bool)
    stable_i[1:] = ~np.asarray(flips, dtype=bool)

    # Case III in closed form where the free arc is admissible.
    lam_open = np.linspace(lo, min(opening, hi), n_open)
    lam_coil = np.linspace(release, hi, max(2, n_open // 8)) if hi > release else np.empty(0)
    lam_iii = np.concatenate([lam_open, lam_coil])
    y_iii = np.asarray(_free_arcs(p, jnp.asarray(lam_iii), params.formulation))
    nan = np.full(len(lam_iii), np.nan)

    branches = {
        "I": Branch("I", i_rows[:, 3], y_i, i_rows[:, 1], i_rows[:, 2], i_rows[:, 0], stable_i),
        "II": Branch("II", ii[:, 2], y_ii, ii[:, 1], np.ones(len(ii)), ii[:, 0], stable_ii),
        "III": Branch("III", lam_iii, y_iii, np.zeros(len(lam_iii)), nan, np.zeros(len(lam_iii)),
                      np.ones(len(lam_iii), dtype=bool)),
    }
    fold_z = np.asarray(b.fold)
    fold_y = float(_end_state(jnp.asarray(fold_z), p, "II", static)[1])
    events = {
        "opening": (opening, float(y_ii[0])),
        "snap_through": (snap, tan_y),
        "fold": (float(tr.fold), fold_y),
        "release": (release, float("nan")),
    }
    if progress:
        print(f"  continuation: {sum(len(v) for v in branches.values())} points in "
              f"{time.perf_counter() - start:.2f} s", file=sys.stderr)
    return BifurcationDiagram(
        params=params, lambda_range=(hi, lo), transitions=tr, branches=branches, events=events
    )
