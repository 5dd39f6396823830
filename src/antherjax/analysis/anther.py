r"""The whole anther: where it is open along its length at a hydration, and the opening front.

A lily anther "gradually unpeels from its tips, the central portion of the anther opening
last" (Nelson et al. 2012, Fig. 1a, Video S1), and Fig. S5 shows that a shorter wall opens at
a larger λ0⁺. Here the cross-sections of an [`antherjax.analysis.profile.AntherProfile`][] are
put together: each station $z$ is a wall of the model with the Table 2 groups of its own
$L_0^*(z)$, $x_0^*(z)$, $h^*(z)$ and the shared stiffnesses per unit length
([`antherjax.analysis.profile.WallProperties`][]; see that module for the scalings
$\alpha \propto L_0^{*2}$, $\Phi \propto L_0^*$, $x_0 = x_0^*/L_0^*$, and for the lily default
and its assumption on $x_0^*(z)$).

[`antherjax.analysis.anther.anther_front`][] locates every station's transitions (opening
II → III, snap-through I → II, fold II → I, release) with [`antherjax.transitions`][] of that
cross-section (or, `method="map"`, the same computation in one compiled `jax.lax.map`).
Open at hydration λ0⁺ means $\lambda_0^+ \le \lambda_\text{open}(z)$ (on either path: the
opening and the closing III ↔ II happen at the same hydration). The **opening front**
$z_\text{open}(\lambda_0^+)$ is where $\lambda_\text{open}(z) = \lambda_0^+$, found from each
tip inwards; its derivative follows from the implicit function theorem,

$$\frac{dz_\text{open}}{d\lambda_0^+} = \left(\frac{d\lambda_\text{open}}{dz}\right)^{-1},$$

with $d\lambda_\text{open}/dz$ the forward-mode derivative (`jax.jvp`) of the differentiable
closed-form opening ([`antherjax.analysis.branches.free_arc_events`][]) along the profile,
whose lengths vary linearly between stations. The front is exact for that piecewise-linear
profile, not an interpolation of the station values.
"""

from __future__ import annotations

import math
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program
from ..errors import ParameterError
from ..model import rod
from ..model.constants import CASE_NAMES, NORMAL_RANGE
from ..model.params import AntherParams
from ..solvers import shooting
from ..solvers.numerics import DEFAULT, TRANSITIONS_DEFAULT, Numerics
from .branches import UNTRUSTED, ClosedBranches, free_arc_events
from .equilibrium import equilibrium_of_vector
from .profile import AntherProfile, WallProperties, section_params
from .transitions import transitions, transitions_of_vector

#: Bisection steps of the front inside one interval between stations (2⁻⁵⁴ of it).
BISECTIONS = 54


def _pad(n: int) -> int:
    """Batch sizes are padded to a power of two: similar sizes share one compilation."""
    return 1 << max(n - 1, 0).bit_length()


def _padded(a, n):
    a = np.asarray(a)
    return np.concatenate([a, np.repeat(a[-1:], n - a.shape[0], axis=0)]) if n > a.shape[0] else a


# ------------------------------------------------------------------ compiled programs
@program("anther-stations", static_argnums=(1, 2))
def _stations(pmat, formulation, numerics):
    # As a concrete `transitions` call: the fixed-step path, an untrusted row redone on the host.
    static = (formulation, numerics)
    return jax.lax.map(lambda p: transitions_of_vector(p, static, fallback=False), pmat)


def _opening_along(a, b, t, props, formulation, numerics):
    """λ_open at t ∈ [0, 1] between the lengths `a` and `b` (m), and d λ_open/dt."""

    def g(t):
        L0, x0, h = (1.0 - t) * a + t * b
        p = section_params(props, L0, x0, h, formulation).to_vector(jnp.zeros(()))
        ev = free_arc_events(p, (formulation, numerics))
        return jnp.where(ev["never_closes"], jnp.inf, ev["opening"])

    return jax.jvp(g, (t,), (jnp.ones_like(t),))


@program("anther-threshold", static_argnums=(4, 5))
def _threshold(a, b, t, props, formulation, numerics):
    return jax.vmap(lambda a, b, t: _opening_along(a, b, t, props, formulation, numerics))(a, b, t)


@program("anther-front", static_argnums=(4, 5))
def _front(a, b, lam, props, formulation, numerics):
    # `a` open (λ_open ≥ λ), `b` closed: bisect t, then the slope at the root.
    def one(a, b, lam):
        def step(_, bracket):
            lo, hi = bracket
            mid = 0.5 * (lo + hi)
            is_open = _opening_along(a, b, mid, props, formulation, numerics)[0] >= lam
            return jnp.where(is_open, mid, lo), jnp.where(is_open, hi, mid)

        lo, hi = jax.lax.fori_loop(0, BISECTIONS, step, (jnp.zeros(()), jnp.ones(())))
        t = 0.5 * (lo + hi)
        value, slope = _opening_along(a, b, t, props, formulation, numerics)
        return t, value, slope

    return jax.vmap(one)(a, b, lam)


@program("anther-walls", static_argnums=(5, 6, 7), checks="nan")
def _walls(pmat, branches, rows, lams, s, formulation, path, numerics):
    def one(args):
        i, lam = args
        p = pmat[i].at[rod.LAMBDA_PLUS].set(lam)
        b = jax.tree_util.tree_map(lambda leaf: leaf[i], branches)
        fields, _ = equilibrium_of_vector(p, b, formulation, path, numerics)
        w = shooting.wall(p, fields["case_code"], fields["moment_base"],
                          fields["contact_force"], fields["contact_s"], fields["tip"], s,
                          formulation=formulation, numerics=numerics)
        return fields, w.x, w.y

    return jax.lax.map(one, (rows, lams))


# ------------------------------------------------------------------ results
class AntherConfiguration(eqx.Module):
    """The anther at one hydration: each station's equilibrium along `path`.

    **Fields:** `z_mm`, `L0_um`, `x0_um` (the stations), `lambda_plus` (per station),
    `path`, `case_code` (1, 2, 3), `contact_force`, `moment_base`, `contact_s`,
    `y_symmetry` (as [`antherjax.Equilibrium`][], dimensionless), `result` (0 = ok, codes of
    `antherjax.analysis.equilibrium.RESULTS`), and the walls `x_um`, `y_um` (stations × points,
    in micrometres: $x^* = xL_0^*$, $y^* = yL_0^*$; the mirror locule is $-x^*$).
    """

    z_mm: np.ndarray
    L0_um: np.ndarray
    x0_um: np.ndarray
    lambda_plus: np.ndarray
    case_code: np.ndarray
    contact_force: np.ndarray
    moment_base: np.ndarray
    contact_s: np.ndarray
    y_symmetry: np.ndarray
    result: np.ndarray
    x_um: np.ndarray
    y_um: np.ndarray
    path: str = eqx.field(static=True, default="dehydration")

    @property
    def cases(self) -> list[str]:
        """"I", "II" or "III" per station."""
        return [CASE_NAMES[int(c)] for c in self.case_code]

    @property
    def is_open(self) -> np.ndarray:
        """Stations in case III (open; above a release the coiled wall is case III too)."""
        return self.case_code == 3

    def __repr__(self) -> str:
        cases = self.cases
        counts = ", ".join(f"{c}: {cases.count(c)}" for c in ("I", "II", "III") if c in cases)
        lam = self.lambda_plus
        return (f"AntherConfiguration(stations={lam.size}, lambda_plus={lam.min():.4g}"
                f"{'' if np.ptp(lam) == 0 else f'…{lam.max():.4g}'}, path={self.path!r}, "
                f"cases={{{counts}}})")


class AntherFront(eqx.Module):
    r"""Every station's transitions, and the opening front along the anther.

    **Fields:** `profile`, `properties`; per station (arrays over `profile.z_mm`):
    `opening`, `snap_through`, `fold`, `release` (λ0⁺; NaN where the transition does not
    occur, `opening` = +∞ where the wall never closes), `hysteresis`, `converged`, `reason`
    (codes of `antherjax.analysis.branches.REASONS`); `pmat` (the stations' packed
    parameters), `branches` and `index` (the closed families of the distinct stations, reused
    by `configuration`); `seconds` (time to locate the transitions).

    **Gradients.** The table holds numbers; each station's thresholds are differentiable
    through [`antherjax.transitions`][] of its cross-section, which
    [`antherjax.analysis.profile.section_params`][] builds from traced SI values, e.g.
    `jax.grad(lambda kp: aj.transitions(section_params(jnp.asarray(props.vector()).at[1]
    .set(kp), L0, x0)).opening)` for $\partial\lambda_\text{open}/\partial k^{+*}$ at a
    station of lengths `L0`, `x0` (m); the front's own derivative is `dz_open`.
    """

    profile: AntherProfile
    properties: WallProperties
    pmat: np.ndarray
    opening: np.ndarray
    snap_through: np.ndarray
    fold: np.ndarray
    release: np.ndarray
    hysteresis: np.ndarray
    converged: np.ndarray
    reason: np.ndarray
    branches: ClosedBranches
    index: np.ndarray
    seconds: float
    numerics: Numerics = eqx.field(static=True, default=TRANSITIONS_DEFAULT)

    @property
    def z_mm(self) -> np.ndarray:
        return self.profile.z_mm

    @property
    def closes(self) -> np.ndarray:
        """Stations that some hydration closes (`opening` finite)."""
        return np.isfinite(self.opening)

    def params(self, i: int) -> AntherParams:
        """The [`antherjax.AntherParams`][] of station `i`."""
        return self.profile.params(self.properties, i)

    def to_dict(self) -> dict:
        """`{"stations": [{"z_mm", "L0_um", "x0_um", "opening", "snap_through", "fold",
        "release"}, …]}`, None where a station has no such transition."""

        def value(x):
            return float(x) if math.isfinite(float(x)) else None

        pr = self.profile
        return {"stations": [
            {"z_mm": float(pr.z_mm[i]), "L0_um": float(pr.L0_um[i]), "x0_um": float(pr.x0_um[i]),
             **{k: value(getattr(self, k)[i])
                for k in ("opening", "snap_through", "fold", "release")}}
            for i in range(len(pr))]}

    # -------------------------------------------------------------- the front
    def _lengths(self):
        return self.profile.lengths_m(self.properties)

    def _static(self):
        return self.properties.formulation, self.numerics

    def opening_at(self, z_mm):
        r"""The opening hydration $\lambda_\text{open}(z)$ and $d\lambda_\text{open}/dz$ (per mm)
        at positions `z_mm` along the piecewise-linear profile (closed form, `jax.jvp`).

        **Returns:** two NumPy arrays shaped like `z_mm` (+∞ and 0 where the wall cannot close).
        """
        z = np.atleast_1d(np.asarray(z_mm, dtype=np.float64))
        zn, lengths = self.z_mm, self._lengths()
        if not np.all((z >= zn[0]) & (z <= zn[-1])):
            raise ParameterError(f"z_mm must lie in [{zn[0]:g}, {zn[-1]:g}] mm")
        j = np.clip(np.searchsorted(zn, z, side="right") - 1, 0, zn.size - 2)
        t = (z - zn[j]) / (zn[j + 1] - zn[j])
        n, m = z.size, _pad(z.size)
        value, slope = _threshold(_padded(lengths[j], m), _padded(lengths[j + 1], m),
                                  _padded(t, m), self.properties.vector(), *self._static())
        value, slope = np.asarray(value)[:n], np.asarray(slope)[:n] / (zn[j + 1] - zn[j])
        slope = np.where(np.isfinite(value), slope, 0.0)
        shape = np.shape(z_mm)
        return value.reshape(shape), slope.reshape(shape)

    def station_openings(self) -> np.ndarray:
        """λ_open at the stations from the closed form (+∞ where the wall cannot close); equal
        to `opening` where that converged."""
        return self.opening_at(self.z_mm)[0]

    def fronts(self, lambda_plus) -> dict:
        r"""The opening front at each hydration of `lambda_plus` (uniform along the anther).

        From the tip at `z_mm[0]` inwards the anther is open up to the first station that is
        closed ($\lambda_\text{open}(z) < \lambda_0^+$); the front `left` is the root of
        $\lambda_\text{open}(z) = \lambda_0^+$ between that station and the previous one;
        likewise `right` from the other tip. Closed at a tip: the front is at the tip and does
        not move (derivative 0). Open everywhere: both fronts are at the station that opens
        last (derivative 0). A profile whose threshold is not monotone towards the middle can
        have further open patches inside: see `is_open`.

        **Returns:** a dict of NumPy arrays shaped like `lambda_plus`: `left`, `right` (mm),
        `dleft`, `dright` ($dz_\text{open}/d\lambda_0^+$, mm per unit λ0⁺).
        """
        lam = np.asarray(lambda_plus, dtype=np.float64)
        flat = lam.reshape(-1)
        if flat.size == 0 or not np.all(np.isfinite(flat) & (flat > 0)):
            raise ParameterError("lambda_plus must be finite and > 0")
        z, lengths = self.z_mm, self._lengths()
        op = self.station_openings()
        last = int(np.argmin(np.where(np.isnan(op), np.inf, op)))
        out = {k: np.zeros(flat.size) for k in ("left", "right", "dleft", "dright")}
        jobs = []  # (key, index into flat, open station, closed station)
        for k, lv in enumerate(flat):
            closed = ~(lv <= op)  # NaN (failed) counts as closed
            if not closed.any():
                out["left"][k] = out["right"][k] = z[last]
                continue
            first, final = int(np.argmax(closed)), int(closed.size - 1 - np.argmax(closed[::-1]))
            out["left"][k], out["right"][k] = z[first], z[final]
            if first > 0:
                jobs.append(("left", k, first - 1, first))
            if final < closed.size - 1:
                jobs.append(("right", k, final + 1, final))
        if jobs:
            n, m = len(jobs), _pad(len(jobs))
            a = np.array([j[2] for j in jobs])
            b = np.array([j[3] for j in jobs])
            lams = np.array([flat[j[1]] for j in jobs])
            t, _, slope = _front(_padded(lengths[a], m), _padded(lengths[b], m),
                                 _padded(lams, m), self.properties.vector(), *self._static())
            t, slope = np.asarray(t)[:n], np.asarray(slope)[:n]
            for (key, k, _, _), ti, si, ia, ib in zip(jobs, t, slope, a, b):
                out[key][k] = z[ia] + ti * (z[ib] - z[ia])
                out["d" + key][k] = (z[ib] - z[ia]) / si  # dz/dλ = (dz/dt) / (dλ_open/dt)
        return {k: v.reshape(lam.shape) for k, v in out.items()}

    def z_open(self, lambda_plus):
        """The opening fronts `(left, right)` in mm: at hydration λ0⁺ the anther is open on
        `[z_mm[0], left]` and `[right, z_mm[-1]]`, i.e. `left - z_mm[0]` and
        `z_mm[-1] - right` from each tip (see `fronts`)."""
        f = self.fronts(lambda_plus)
        return f["left"], f["right"]

    def dz_open(self, lambda_plus):
        r"""$dz_\text{open}/d\lambda_0^+$ of both fronts, `(dleft, dright)` in mm per unit λ0⁺
        (negative on the left for an anther opening from its tips: the front moves in as
        λ0⁺ falls; see `fronts`)."""
        f = self.fronts(lambda_plus)
        return f["dleft"], f["dright"]

    def is_open(self, lambda_plus) -> np.ndarray:
        """Stations open at `lambda_plus` (a number, or one per station): λ0⁺ ≤ λ_open."""
        lam = np.broadcast_to(np.asarray(lambda_plus, dtype=np.float64), self.opening.shape)
        return lam <= self.station_openings()

    def hydration_range(self) -> tuple[float, float]:
        """A default `(wet, dry)` for pictures: wet closes every station that can close (the
        normal range's wet end 1.9, lowered below the smallest release if need be), dry opens
        them all."""
        op = self.opening[np.isfinite(self.opening)]
        if op.size == 0:
            return NORMAL_RANGE[1], NORMAL_RANGE[0]
        lo, hi = float(op.min()), float(op.max())
        rel = self.release[np.isfinite(self.release)]
        wet = NORMAL_RANGE[1]
        if rel.size and float(rel.min()) <= wet + 0.01:
            wet = float(rel.min()) - 0.25 * (float(rel.min()) - hi)
        return max(wet, hi + 0.02), lo - 0.25 * (hi - lo) - 0.02

    # -------------------------------------------------------------- configurations
    def configurations(self, lambdas, *, path: str = "dehydration", n: int = 41,
                       numerics: Numerics = DEFAULT) -> list:
        """The anther at each hydration of `lambdas`, all in one compiled call.

        **Arguments:**

        - `lambdas`: a list of hydrations, each a number (uniform) or one λ0⁺ per station.
        - `path`: `"dehydration"` or `"rehydration"` (they differ in the hysteresis window).
        - `n`: points per wall; `numerics`: as [`antherjax.equilibrium`][].

        **Returns:** a list of [`antherjax.analysis.anther.AntherConfiguration`][]; each
        station's fields are those of `antherjax.equilibrium(front.params(i), λ0⁺, path=path,
        transitions=…)` with that station's transitions.
        """
        if path not in ("dehydration", "rehydration"):
            raise ParameterError(f"path must be 'dehydration' or 'rehydration', got {path!r}")
        if not (isinstance(n, int) and n >= 2):
            raise ParameterError(f"n must be an integer >= 2 points per wall, got {n!r}")
        ns = len(self.profile)
        grid = np.stack([np.broadcast_to(np.asarray(lv, dtype=np.float64), (ns,))
                         for lv in lambdas]) if len(lambdas) else np.zeros((0, ns))
        if grid.size == 0 or not np.all(np.isfinite(grid) & (grid > 0)):
            raise ParameterError("every lambda_plus must be finite and > 0 (one number or one "
                                 "per station)")
        pairs = np.stack([np.broadcast_to(self.index, grid.shape).ravel(), grid.ravel()], 1)
        unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
        k, m = unique.shape[0], _pad(unique.shape[0])
        fields, x, y = _walls(self.pmat_unique(), self.branches,
                              _padded(unique[:, 0].astype(np.int32), m), _padded(unique[:, 1], m),
                              jnp.linspace(0.0, 1.0, n), self.properties.formulation, path,
                              numerics)
        inverse = inverse.reshape(grid.shape)
        fields = {key: np.asarray(v)[:k][inverse] for key, v in fields.items()}
        scale = self.profile.L0_um[None, :, None]
        x, y = np.asarray(x)[:k][inverse] * scale, np.asarray(y)[:k][inverse] * scale
        pr = self.profile
        return [AntherConfiguration(
            z_mm=pr.z_mm, L0_um=pr.L0_um, x0_um=pr.x0_um, lambda_plus=grid[r],
            case_code=fields["case_code"][r], contact_force=fields["contact_force"][r],
            moment_base=fields["moment_base"][r], contact_s=fields["contact_s"][r],
            y_symmetry=fields["y_symmetry"][r], result=fields["result"][r], x_um=x[r],
            y_um=y[r], path=path) for r in range(grid.shape[0])]

    def configuration(self, lambda_plus, *, path: str = "dehydration", n: int = 41,
                      numerics: Numerics = DEFAULT) -> AntherConfiguration:
        """The anther at one hydration (a number, or one λ0⁺ per station); see
        `configurations`."""
        return self.configurations([lambda_plus], path=path, n=n, numerics=numerics)[0]

    def pmat_unique(self) -> np.ndarray:
        """The packed parameters of the distinct stations (rows of `branches`)."""
        rows = np.zeros((int(self.index.max()) + 1, self.pmat.shape[1]))
        rows[self.index] = self.pmat
        return rows

    def plot(self, lambdas=None, **kwargs):
        """3D view of the anther at a few hydrations
        ([`antherjax.plots.anther.plot_anther`][]); returns the Figure."""
        from ..plots.anther import plot_anther

        return plot_anther(self, lambdas, **kwargs)

    def __repr__(self) -> str:
        op = self.opening[np.isfinite(self.opening)]
        span = f"{op.min():.4g}…{op.max():.4g}" if op.size else "none"
        return (f"AntherFront(stations={len(self.profile)}, opening={span}, "
                f"converged={int(self.converged.sum())}/{self.converged.size})")


# ------------------------------------------------------------------ entry point
def wall_properties(properties=None, reference_L0_m: float | None = None) -> WallProperties:
    """`properties` as [`antherjax.analysis.profile.WallProperties`][]: None (lily), a preset
    name, an [`antherjax.AntherParams`][] (its groups at `reference_L0_m`, default 2 mm) or a
    `WallProperties`."""
    if properties is None:
        return WallProperties.preset("lily")
    if isinstance(properties, WallProperties):
        return properties
    if isinstance(properties, str):
        return WallProperties.preset(properties)
    if isinstance(properties, AntherParams):
        kwargs = {} if reference_L0_m is None else {"L0_m": reference_L0_m}
        return WallProperties.from_params(properties, **kwargs)
    raise ParameterError("properties must be a preset name, an AntherParams or WallProperties, "
                         f"got {type(properties).__name__}")


def anther_front(
    profile: AntherProfile | None = None,
    properties=None,
    *,
    reference_L0_m: float | None = None,
    numerics: Numerics = TRANSITIONS_DEFAULT,
    method: str = "loop",
) -> AntherFront:
    r"""Every cross-section's transitions along an anther, and its opening front.

    Station $i$ is the wall with the Table 2 groups of its own lengths (the shared
    stiffnesses per unit length, $h^*$ unless the profile gives it):
    $\alpha_i = k^{-*}L_{0,i}^{*2}/D^*$, $\beta = k^{+*}/k^{-*}$,
    $\Phi_i = \alpha_i\beta h_i^*/L_{0,i}^*$, $x_{0,i} = x_{0,i}^*/L_{0,i}^*$.

    **Arguments:**

    - `profile`: an [`antherjax.analysis.profile.AntherProfile`][] (default
      `AntherProfile.lily()`: 21 stations, geometrically similar cross-sections).
    - `properties`: the shared wall properties: None (the lily, Fig. 2), a preset name
      (`"lily"`; `"mutant"`, Fig. 3: $k^{+*} = 200$ N m⁻¹, equivalently half the endothecial
      thickening; `"arabidopsis"`), an [`antherjax.AntherParams`][] (the groups of the wall
      of length `reference_L0_m`, default 2 mm, from which $k^{\pm*}$, $h^*$ are inverted)
      or a `WallProperties` (`WallProperties.from_params`).
    - `reference_L0_m`: see `properties`.
    - `numerics`: as [`antherjax.transitions`][].
    - `method`: `"loop"` (default: one [`antherjax.transitions`][] call per distinct
      station, reusing its compiled program) or `"map"` (the distinct stations in one compiled
      `jax.lax.map` over `transitions_of_vector`, padded to a power of two; the same numbers,
      bit for bit on CPU). Either way identical stations — a symmetric profile's mirror
      halves — are computed once. Measured on a 2-core CPU for the 21-station lily profile
      (11 distinct): 0.057 s (loop) against 0.067 s (map) warm, 0.7 s against 0.8 s in a fresh
      process with the exported programs on disk, about 10 s each with an empty cache — the
      batched call is not faster, since `jax.lax.map` runs the stations one after another too.

    **Returns:** an [`antherjax.analysis.anther.AntherFront`][]: the per-station table
    (`to_dict()`), the front `z_open(λ0⁺)` and `dz_open(λ0⁺)`, and `configuration(λ0⁺)`.
    Station transitions that cannot be located are NaN (`converged` False, `reason` why), never
    raised; a wall too short to close has `opening` = +∞ (open at every hydration).
    """
    profile = AntherProfile.lily() if profile is None else profile
    if not isinstance(profile, AntherProfile):
        raise ParameterError(f"profile must be an AntherProfile, got {type(profile).__name__}")
    if method not in ("map", "loop"):
        raise ParameterError(f"method must be 'map' or 'loop', got {method!r}")
    props = wall_properties(properties, reference_L0_m)
    start = time.perf_counter()
    plist = [profile.params(props, i) for i in range(len(profile))]
    pmat = np.stack([p.to_vector(0.0) for p in plist])
    unique, first, index = np.unique(pmat, axis=0, return_index=True, return_inverse=True)
    index = index.reshape(-1)
    static = (props.formulation, numerics)
    n_unique = unique.shape[0]
    if method == "map":
        trs = _stations(_padded(unique, _pad(n_unique)), *static)
        trs = jax.tree_util.tree_map(lambda a: np.array(a)[:n_unique], trs)  # writable copies
        redo = np.flatnonzero(trs.reason == UNTRUSTED)
    else:
        trs, redo = None, np.arange(n_unique)
    for r in redo:  # as `transitions` does on the host: the adaptive path, only if needed
        tr = jax.tree_util.tree_map(
            np.array, transitions(plist[int(first[r])], numerics=numerics, throw=False))
        if trs is None:
            trs = jax.tree_util.tree_map(lambda a: np.repeat(a[None], n_unique, 0), tr)
        for whole, one in zip(jax.tree_util.tree_leaves(trs), jax.tree_util.tree_leaves(tr)):
            whole[r] = one
    seconds = time.perf_counter() - start
    ok = np.asarray(trs.converged)[index]
    never = np.asarray(trs.reason)[index] == 1

    def column(name):
        return np.where(ok, np.asarray(getattr(trs, name), dtype=np.float64)[index], np.nan)

    opening = np.where(ok, column("opening"), np.where(never, np.inf, np.nan))
    return AntherFront(
        profile=profile, properties=props, pmat=pmat, opening=opening,
        snap_through=column("snap_through"), fold=column("fold"), release=column("release"),
        hysteresis=np.asarray(trs.hysteresis)[index] & ok, converged=ok,
        reason=np.asarray(trs.reason)[index], branches=trs.branches, index=index,
        seconds=seconds, numerics=numerics)


__all__ = ["AntherConfiguration", "AntherFront", "anther_front", "wall_properties"]
