r"""A whole anther as cross-sections along its length: the profile $L_0^*(z)$, $x_0^*(z)$
(optionally $h^*(z)$) and the wall properties shared by every cross-section.

Each station $z$ along the anther is one cross-section of the Nelson et al. (2012) model, a
locule wall of length $L_0^*(z)$ clamped at half-width $x_0^*(z)$. As in Fig. S5 / Notes S3
([`antherjax.analysis.stresses.opening_vs_length`][]) the stiffnesses per unit anther length
$k^{\pm*}$, $D^*$ — and $h^*$ unless the profile gives it — are the same at every station, so
Table 2 gives, station by station,

$$\alpha = \frac{k^{-*}L_0^{*2}}{D^*},\quad \beta = \frac{k^{+*}}{k^{-*}},\quad
  \Phi = \frac{\alpha\beta h^*}{L_0^*} = \frac{k^{+*}h^*L_0^*}{D^*},\quad
  x_0 = \frac{x_0^*}{L_0^*},\quad \tilde\kappa_0 = \tilde\kappa_0^*L_0^*,$$

i.e. $\alpha \propto L_0^{*2}$ and $\Phi \propto L_0^*$.

**The lily default** ([`antherjax.analysis.profile.AntherProfile.lily`][]). The paper measures
that $L_0^*$ falls from its maximum, 2 mm (Table 1), to about half near the tips, while the
closed anther is about equally wide along its length. Assumed here: a 10 mm anther
(the weight-lifting default, `antherjax.analysis.stiffness.DEFAULT_ANTHER_LENGTH_M`) with
$L_0^*(z) = L_0^*(\text{mid})\,[1 - \tfrac12 u^2]$, $u = (z - z_\text{mid})/(\ell/2) \in
[-1, 1]$: 2 mm at mid-length, 1 mm at the tips. For the locule width two choices were
examined (`x0="similar"`, the default, and `x0="fixed"`):

- *fixed* $x_0^* = 0.67$ mm (Table 1) at every station — literally "equally wide", and
  what Fig. S5 assumes. Walls shorter than 1.007 mm then cannot reach the symmetry line at
  any hydration ([`antherjax.analysis.stresses.min_closing_length`][]), so the last ~17 µm at
  each tip of the 1 mm-tipped profile never close, and walls up to about 1.07 mm close only
  as case II, for λ0⁺ between their opening (2.04–2.25) and their release (≈ 2.34). At the
  wet end of the normal range, λ0⁺ = 1.9, that anther is already open 0.41 mm from each tip:
  it cannot have been closed in the bud at the hydrations where the rest of it is.
- *geometrically similar* cross-sections (default): $x_0^* = 0.335\,L_0^*$, i.e.
  $x_0 = x_0^*/L_0^* = 0.335$ at every station (Table 1's ratio at mid-length), so the tips
  are half-scale copies of the middle. Every station then closes when hydrated (at
  λ0⁺ = 1.9 the middle is in case I, the tips in case II), and the only differences between
  stations are $\alpha \propto L_0^{*2}$ and $\Phi \propto L_0^*$. This gives up the "uniform
  width" observation near the tips, where the anther visibly tapers (Fig. 1a).

Both choices predict that the anther opens from its tips inwards (a shorter wall opens at a
larger λ0⁺; with fixed $x_0^*$ the larger $x_0$ at the tips strengthens the effect). With the
default the opening hydration rises from 1.401 at mid-length to 1.743 at the tips
([`antherjax.analysis.anther.anther_front`][]); with fixed $x_0^*$ from 1.401 to about 2.25.
"""

from __future__ import annotations

import os

import equinox as eqx
import numpy as np

from ..errors import InputError, ParameterError
from ..model.constants import LILY_D, LILY_L0, LILY_X0
from ..model.params import AntherParams, check_scalar

#: The profile file's columns (the last optional); lengths in mm (z) and micrometres.
COLUMNS = ("z_mm", "L0_um", "x0_um", "h_um")
#: Default anther length of the lily profile (mm): the weight-lifting default, 1 cm.
LILY_LENGTH_MM = 10.0
#: Table 1's x0*/L0* at mid-length (0.67 mm / 2 mm).
LILY_X0_RATIO = LILY_X0 / LILY_L0
PRESET_NAMES = ("lily", "mutant", "arabidopsis")
#: The wall length at which a preset's dimensionless groups hold (m).
REFERENCE_L0 = {"lily": LILY_L0, "mutant": LILY_L0, "arabidopsis": 0.19e-3}


class WallProperties(eqx.Module):
    r"""What every cross-section of an anther shares: stiffnesses per unit anther length,
    $h^*$ (unless the profile gives it), the support angle and the resting state.

    **Fields:** `D` ($D^*$, Pa m³), `k_plus`, `k_minus` ($k^{\pm*}$, N m⁻¹), `h_m` ($h^*$, m),
    `theta0` (rad), `kappa0_per_m` ($\tilde\kappa_0^*$, m⁻¹), `lambda_minus` ($\lambda_0^-$),
    `formulation`.
    """

    D: float
    k_plus: float
    k_minus: float
    h_m: float
    theta0: float
    kappa0_per_m: float
    lambda_minus: float
    formulation: str = eqx.field(static=True, default="thin")

    @classmethod
    def from_params(cls, params: AntherParams, L0_m: float = LILY_L0,
                    D: float = LILY_D) -> WallProperties:
        r"""The SI properties whose wall of length `L0_m` has the dimensionless `params`.

        $D^*$ is kept (only ratios matter), and Table 2 is inverted:
        $k^{-*} = \alpha D^*/L_0^{*2}$, $k^{+*} = \beta k^{-*}$, $h^* = \Phi L_0^*/(\alpha\beta)$,
        $\tilde\kappa_0^* = \tilde\kappa_0/L_0^*$. For the lily preset at 2 mm this gives
        $k^{-*} = 500$, $k^{+*} = 100$ N m⁻¹, $h^* = 0.05$ mm (Table 1, as Fig. S5); for the
        Fig. 3 mutant ($\beta = 0.4$, $\Phi = 10$) $k^{+*} = 200$ N m⁻¹ with the same $h^*$ and
        $k^{-*}$. Only the groups matter, so that is the same anther as one whose endothecium
        has half the thickening ($k^{-*} = 250$ N m⁻¹, $D^* = 10^{-6}$ Pa m³, $k^{+*} = 100$;
        `antherjax phenotype --thickening 0.5 --scaled`). `params.x0` is not used (the profile
        gives $x_0^*$).
        """
        alpha, beta, phi = float(params.alpha), float(params.beta), float(params.phi)
        k_minus = alpha * D / L0_m**2
        return cls(D=float(D), k_plus=beta * k_minus, k_minus=k_minus,
                   h_m=phi * L0_m / (alpha * beta), theta0=float(params.theta0),
                   kappa0_per_m=float(params.kappa0) / L0_m,
                   lambda_minus=float(params.lambda_minus), formulation=params.formulation)

    @classmethod
    def preset(cls, name: str) -> WallProperties:
        """`"lily"` (Fig. 2), `"mutant"` (Fig. 3) or `"arabidopsis"`: the preset's
        [`antherjax.AntherParams`][] at its reference wall length (2 mm; 0.19 mm for
        Arabidopsis), by `from_params`."""
        if name not in PRESET_NAMES:
            raise ParameterError(f"preset must be one of {', '.join(PRESET_NAMES)}, got {name!r}")
        return cls.from_params(getattr(AntherParams, name)(), REFERENCE_L0[name])

    def vector(self) -> np.ndarray:
        """(D, k⁺, k⁻, h, θ0, κ̃0*, λ0⁻) as one array (for the compiled front)."""
        return np.array([self.D, self.k_plus, self.k_minus, self.h_m, self.theta0,
                         self.kappa0_per_m, self.lambda_minus], dtype=np.float64)


def section_params(props, L0_m, x0_m, h_m=None, formulation: str = "thin") -> AntherParams:
    """The [`antherjax.AntherParams`][] of one cross-section (`AntherParams.from_physical`).

    **Arguments:** `props`, a `WallProperties` or its `vector()` (then `formulation` is
    needed); `L0_m`, `x0_m`, `h_m` (default: the properties' $h^*$), in metres. Traceable.
    """
    if isinstance(props, WallProperties):
        formulation, props = props.formulation, props.vector()
    D, k_plus, k_minus, h_default, theta0, kappa0, lam_minus = (props[i] for i in range(7))
    return AntherParams.from_physical(
        L0=L0_m, x0=x0_m, h=h_default if h_m is None else h_m, D=D, k_plus=k_plus,
        k_minus=k_minus, theta0=theta0, kappa0=kappa0, lambda_minus=lam_minus,
        formulation=formulation)


def _check(name, values, n, ok, message):
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1 or arr.size != n:
        raise ParameterError(f"profile: {name} must be a 1-D array of {n} values (one per "
                             f"station), got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ParameterError(f"profile: {name} must be finite, got {arr[bad[0]]:g} at station "
                             f"{bad[0]}")
    bad = np.flatnonzero(~ok(arr))
    if bad.size:
        raise ParameterError(f"profile: {name} {message}, got {arr[bad[0]]:g} at station "
                             f"{bad[0]}")
    return arr


class AntherProfile(eqx.Module):
    r"""An anther as cross-sections (stations) along its length $z$.

    **Arguments / fields:** `z_mm` (station positions, strictly increasing, mm), `L0_um`
    (wall length $L_0^*$, µm, > 0), `x0_um` (locule half-width $x_0^*$, µm,
    $0 < x_0^* < L_0^*$), optional `h_um` (half the endothecium thickness $h^*$, µm; default:
    the [`antherjax.analysis.profile.WallProperties`][]' value at every station).
    Between stations the three lengths are taken to vary linearly in $z$.

    **Raises:** [`antherjax.ParameterError`][] with one line naming the problem (fewer than two
    stations, non-increasing `z_mm`, a non-positive or non-finite length, $x_0^* \ge L_0^*$).
    """

    z_mm: np.ndarray
    L0_um: np.ndarray
    x0_um: np.ndarray
    h_um: np.ndarray | None = None

    def __init__(self, z_mm, L0_um, x0_um, h_um=None):
        z = np.asarray(z_mm, dtype=np.float64)
        if z.ndim != 1 or z.size < 2:
            raise ParameterError(f"profile: needs at least 2 stations (a 1-D z_mm), got shape "
                                 f"{z.shape}")
        n = z.size
        z = _check("z_mm", z, n, lambda a: np.ones(a.shape, bool), "")
        step = np.flatnonzero(np.diff(z) <= 0)
        if step.size:
            i = int(step[0]) + 1
            raise ParameterError(f"profile: z_mm must be strictly increasing, got z = {z[i]:g} "
                                 f"mm after {z[i - 1]:g} mm (station {i})")
        positive = lambda a: a > 0
        self.z_mm = z
        self.L0_um = _check("L0_um", L0_um, n, positive, "must be > 0")
        self.x0_um = _check("x0_um", x0_um, n, positive, "must be > 0")
        wide = np.flatnonzero(self.x0_um >= self.L0_um)
        if wide.size:
            i = int(wide[0])
            raise ParameterError(f"profile: x0_um must be < L0_um (x0 = x0*/L0* < 1), got "
                                 f"x0* = {self.x0_um[i]:g} um >= L0* = {self.L0_um[i]:g} um at "
                                 f"z = {z[i]:g} mm (station {i})")
        self.h_um = None if h_um is None else _check("h_um", h_um, n, positive, "must be > 0")

    @classmethod
    def lily(cls, n: int = 21, *, x0: str = "similar", length_mm: float = LILY_LENGTH_MM,
             L0_mid_um: float = 1e6 * LILY_L0, tip_ratio: float = 0.5) -> AntherProfile:
        r"""The default lily anther (module docstring): $L_0^* = L_0^*(\text{mid})[1 -
        (1 - r)u^2]$ with $u \in [-1, 1]$ along `length_mm`, $r$ = `tip_ratio`.

        **Arguments:**

        - `n`: number of stations (odd keeps one at mid-length), symmetric about mid-length
          (the values are mirrored exactly, so symmetric stations are computed once).
        - `x0`: `"similar"` ($x_0^* = 0.335L_0^*$, default) or `"fixed"` ($x_0^* = 0.67$ mm).
        - `length_mm`, `L0_mid_um` (2 mm), `tip_ratio` (0.5: "about half").
        """
        if not (isinstance(n, int) and n >= 2):
            raise ParameterError(
                f"profile: the number of stations must be an integer >= 2, got {n!r}")
        if x0 not in ("similar", "fixed"):
            raise ParameterError(f"profile: x0 must be 'similar' or 'fixed', got {x0!r}")
        for name, v in dict(length_mm=length_mm, L0_mid_um=L0_mid_um).items():
            check_scalar(name, v, lambda u: u > 0, "must be > 0")
        check_scalar("tip_ratio", tip_ratio, lambda u: 0 < u <= 1, "must satisfy 0 < r <= 1")
        z = np.linspace(0.0, float(length_mm), n)
        u = 2.0 * z / float(length_mm) - 1.0
        L0 = np.round(L0_mid_um * (1.0 - (1.0 - tip_ratio) * u**2), 9)
        L0 = 0.5 * (L0 + L0[::-1])  # mirrored exactly: symmetric stations are computed once
        x0_um = np.round(LILY_X0_RATIO * L0, 9) if x0 == "similar" else np.full(n, 1e6 * LILY_X0)
        return cls(z, L0, x0_um)

    @classmethod
    def from_function(cls, z_mm, L0_um, x0_um, h_um=None) -> AntherProfile:
        """Stations at `z_mm` of functions of z (mm) giving µm: `L0_um(z)`, `x0_um(z)` and
        optionally `h_um(z)` (NumPy-vectorised callables or plain numbers)."""
        z = np.asarray(z_mm, dtype=np.float64)

        def at(f):
            return None if f is None else np.broadcast_to(
                np.asarray(f(z) if callable(f) else f, dtype=np.float64), z.shape)

        return cls(z, at(L0_um), at(x0_um), at(h_um))

    def __len__(self) -> int:
        return int(self.z_mm.size)

    def lengths_m(self, props: WallProperties) -> np.ndarray:
        """(n, 3) array of $(L_0^*, x_0^*, h^*)$ per station, in metres."""
        h = np.full(len(self), props.h_m) if self.h_um is None else 1e-6 * self.h_um
        return np.stack([1e-6 * self.L0_um, 1e-6 * self.x0_um, h], axis=1)

    def params(self, props: WallProperties, i: int) -> AntherParams:
        """The [`antherjax.AntherParams`][] of station `i` (Table 2 from the SI values)."""
        L0, x0, h = self.lengths_m(props)[i]
        return section_params(props, float(L0), float(x0), float(h))

    def to_csv(self, path) -> None:
        """Write the profile in the format `read_profile` reads."""
        cols = [self.z_mm, self.L0_um, self.x0_um] + ([] if self.h_um is None else [self.h_um])
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(",".join(COLUMNS[:len(cols)]) + "\n")
            fh.writelines(",".join(f"{v:.10g}" for v in row) + "\n" for row in zip(*cols))

    def __repr__(self) -> str:
        return (f"AntherProfile(n={len(self)}, z_mm={self.z_mm[0]:g}…{self.z_mm[-1]:g}, "
                f"L0_um={self.L0_um.min():g}…{self.L0_um.max():g}, "
                f"x0_um={self.x0_um.min():g}…{self.x0_um.max():g}"
                f"{'' if self.h_um is None else ', h_um given'})")


def read_profile(path) -> AntherProfile:
    """Read an anther profile: a comma-separated file with the header `z_mm,L0_um,x0_um`
    (and optionally `,h_um`) in any order, one station per line; `#` lines are comments.

    **Raises:** [`antherjax.InputError`][] for a missing file or a malformed table (another
    separator, a missing column, a line with the wrong number of values, a value that is not a
    number); [`antherjax.ParameterError`][] for a profile that is not physical
    (`AntherProfile`).
    """
    path = os.fspath(path)
    name = os.path.basename(path)
    if not os.path.isfile(path):
        raise InputError(f"profile file not found: {path}")
    try:
        with open(path, encoding="utf-8-sig") as fh:
            lines = fh.readlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read profile file {path}: {err}") from None
    expected = "expected a comma-separated header z_mm,L0_um,x0_um[,h_um]"
    header, rows = None, []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        if header is None:
            if len(fields) == 1:
                sep = next((s for s in (";", "\t", " ") if s in line), None)
                what = {";": "semicolons", "\t": "tabs", " ": "spaces"}.get(sep, "no separator")
                raise InputError(f"{name}, line {lineno}: the header {line!r} is not "
                                 f"comma-separated ({what}); {expected}")
            missing = [c for c in COLUMNS[:3] if c not in fields]
            if missing:
                raise InputError(f"{name}, line {lineno}: missing column(s) {', '.join(missing)}"
                                 f" in the header {line!r}; {expected}")
            header = fields
            continue
        if len(fields) != len(header):
            raise InputError(f"{name}, line {lineno}: expected {len(header)} comma-separated "
                             f"values as in the header, got {len(fields)}")
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            bad = next(f for f in fields if not _is_number(f))
            raise InputError(f"{name}, line {lineno}: {bad!r} is not a number") from None
    if header is None:
        raise InputError(f"{name}: empty profile file (no header line); {expected}")
    if not rows:
        raise InputError(f"{name}: no stations below the header")
    table = np.array(rows, dtype=np.float64)
    col = {c: table[:, header.index(c)] for c in COLUMNS if c in header}
    return AntherProfile(col["z_mm"], col["L0_um"], col["x0_um"], col.get("h_um"))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
