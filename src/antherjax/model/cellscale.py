r"""Cell-scale mechanics: the layer stiffnesses $k^{\mp*}$, $D^*$ and the hydration $\lambda_0^+$
from the properties of the cells (paper, "Model" section; Notes S1 §1.4 is not available, so the
derivations are given here). Everything is pure `jax.numpy`: `jax.grad` works with respect to
every cell-scale quantity.

**Helical secondary thickening (the endothecium).** A fibre of circular cross-section (radius
$a$, Young's modulus $E$, Poisson ratio $\nu$) is wound as a helix of radius $R$ and pitch
angle $\psi$ — the angle between the fibre's tangent and the plane perpendicular to the helix
axis, so $\psi \to 0$ is a close-coiled spring (rings) and $\psi = \pi/2$ a straight fibre
parallel to the axis. Its rigidities are

$$B = E\pi a^4/4\ \text{(bending)},\qquad C = GJ = \frac{E}{2(1+\nu)}\frac{\pi a^4}{2}
  = \frac{B}{1+\nu}\ \text{(torsion)},\qquad EA = E\pi a^2\ \text{(extension)}.$$

*Axial force* $P$ (on the helix axis, as through the end plates of a spring; Costello 1977,
*Theory of Wire Rope*, ch. 2; Wahl, *Mechanical Springs*). At a cross-section of the fibre the
moment $PR$ (horizontal, tangent to the helix's circle) splits into a twisting moment
$PR\cos\psi$ and a bending moment $PR\sin\psi$, and the force into a tension $P\sin\psi$ (the
shear $P\cos\psi$ is neglected). The energy per fibre length is
$\tfrac12P^2[R^2\cos^2\psi/C + R^2\sin^2\psi/B + \sin^2\psi/EA]$; by Castigliano the axial
deflection per fibre length is $P[\dots]$, and as the helix advances $\sin\psi$ along its axis
per fibre length, the force per unit axial strain is

$$K_{\rm ext} = \frac{\sin\psi}{R^2\cos^2\psi/C + R^2\sin^2\psi/B + \sin^2\psi/EA}.$$

*Bending moment* $M$ about a transverse axis $e_x$: with the fibre frame
$t = (-\cos\psi\sin\varphi, \cos\psi\cos\varphi, \sin\psi)$,
$n = (-\cos\varphi, -\sin\varphi, 0)$, $b = t\times n = (\sin\psi\sin\varphi,
-\sin\psi\cos\varphi, \cos\psi)$, the fibre carries the twist $M\cdot t = -M\cos\psi\sin\varphi$
and the bending moments $M\cdot n = -M\cos\varphi$, $M\cdot b = M\sin\psi\sin\varphi$. Averaged
over a turn the energy per fibre length is $\tfrac14M^2[\cos^2\psi/C + (1+\sin^2\psi)/B]$, the
rotation per fibre length $\tfrac12M[\cos^2\psi/C + (1+\sin^2\psi)/B]$, and the helix's bending
rigidity about a transverse axis (moment per curvature of its axis)

$$K_{\rm bend} = \frac{2\sin\psi}{\cos^2\psi/C + (1+\sin^2\psi)/B}.$$

A single-start helix under a pure couple carries no force (a cut perpendicular to the axis
crosses the fibre once), so the fibre is not stretched. $K_{\rm bend}$ therefore **neglects the
stretching that a fibre would suffer if the surrounding wall forced it to follow plane sections**
(its offset $R\cos\varphi$ from the neutral axis). That term is of order
$K_{\rm ext}R^2/2$ — about 44 % of $K_{\rm bend}$ for a close coil (which, added, would bring
the helix's $\alpha$ from $\approx 1.4\times10^3$ to $\approx 1.0\times10^3$) — and it dominates
as $\psi \to \pi/2$, where $K_{\rm bend} \to B$ (the fibre bends about its own centroid) while
a fibre pinned to plane sections would give $\sim EA\,R^2/2 \gg B$. Likewise at
$\psi = \pi/2$, $K_{\rm ext} = 1/(R^2/B + 1/EA)$: a straight fibre loaded on an axis at
distance $R$ is an eccentric strut; $K_{\rm ext} \to EA$ only as $R \to 0$.

Checks (tests/model/test_cellscale.py): close-coiled ($\psi \to 0$) spring rate
$K_{\rm ext}/H = G d^4/(8D^3n)$ (wire diameter $d = 2a$, coil diameter $D = 2R$, $n$ turns of
height $H$); Timoshenko's bending rigidity of a close-coiled spring
$\frac{2EI}{2+\nu}\frac{p}{2\pi R}$ (pitch $p$); $K_{\rm ext} \propto \sin\psi \to 0$.

**Endothecium (per unit anther length).** The cells are cylinders of radius $R = h^*$ (half the
endothecium thickness; the fibre centreline is put on the cell's surface) with their axes along
the wall's arc length $s$; there are $n_f$ fibres per metre of anther length (cells of width
$w_c$ with $m$ helix starts each: $n_f = m/w_c$), and a `thickening` factor $f \ge 0$ scales the
fibre amount ($f = 1$ wild type, $f < 1$ reduced thickening, $f = 0$ none). The two periclinal
cell walls (modulus $E_w$, thickness $t_w$) at $\pm h^*$ act in parallel, with plane sections
across the layer (the anticlinal walls and the thickening tie them):

$$k^{-*} = f\,n_f K_{\rm ext} + 2E_wt_w,\qquad
  D^* = f\,n_f K_{\rm bend} + 2E_wt_w\,(h^{*2} + t_w^2/12).$$

(The anticlinal side walls are neglected, or lumped into $E_wt_w$.) For the fibres alone,
$\alpha = k^{-*}L_0^{*2}/D^* = (L_0^*/R)^2\,\frac{(1+\nu)\cos^2\psi + 1 + \sin^2\psi}
{2[(1+\nu)\cos^2\psi + \sin^2\psi]}$ (for $EA\to\infty$), between
$\frac{2+\nu}{2(1+\nu)}(L_0^*/h^*)^2$ and $(L_0^*/h^*)^2$; the walls give exactly
$(L_0^*/h^*)^2$ up to $t_w^2/12h^{*2}$. So **α ≈ (L0*/h*)² = 1600 for the lily whatever the
fibre's properties** — the paper's α ≈ 1000 is the same order ($\alpha \gg 1$), and the plane-
sections term above would bring it down to about 1000.

**Epidermis.** A pressurised cell (cylinder of radius $r_c$, wall modulus $E_e$, wall
thickness $t_e$, turgor $P$) cut perpendicular to the wall: the two wall sections carry the
tension $T = E_et_e(\lambda/\lambda_w - 1)$ each and the turgor pushes on the diameter $2r_c$,
so the layer's tension $N$ (per unit anther length) satisfies $2T = 2Pr_c + N$, i.e.

$$N = k^{+*}(\lambda - \lambda_0^+),\qquad k^{+*} = \frac{2E_et_e}{\lambda_w},\qquad
  \lambda_0^+ = \lambda_w\Big(1 + \frac{P r_c}{E_et_e}\Big),$$

linear in $P$ (the paper's statement). Stretches are relative to the endothecium's rest length
($\lambda_0^- = 1$); $\lambda_w$ is the unpressurised epidermal wall's rest stretch. An
`epidermal_stiffening` factor $S$ (ectopic secondary thickening, MYB26 over-expression)
multiplies $k^{+*}$ only: the added thickening is taken to share the pressurised epidermis's
rest length, so $\lambda_0^+$ remains the hydration coordinate (Fig. 3's normal range is a range
of $\lambda_0^+$) and the turgor relation keeps the primary wall's $E_et_e$.

**Lily defaults (`CellScale.lily()`)** — *calibrated to reproduce Table 1's D* ≈ 2×10⁻⁶ Pa m³
and Table 2's Φ = 5, not measured*: fibres $E = 10$ GPa (lignocellulose), $\nu = 0.3$,
$a = 8$ µm, $\psi = \pi/3$, $n_f = 7\times10^4$ m⁻¹ (7 helix starts per 100-µm cell);
walls $E_w = 100$ MPa, $t_w = 0.2$ µm (5 % of $D^*$); epidermis $E_e = 100$ MPa,
$t_e = 0.5$ µm, $r_c = 50$ µm, $\lambda_w = 1$; geometry $L_0^* = 2$ mm, $x_0^* = L_0^*/3$,
$h^* = 0.05$ mm, $\theta_0 = 2\pi/3$. They give $D^* = 1.98\times10^{-6}$ Pa m³,
$k^{-*} = 762$ N/m, $k^{+*} = 100$ N/m, hence α = 1540, β = 0.131, Φ = 5.05, and the
turgor $P = (\lambda_0^+ - 1)$ MPa: the normal range λ0⁺ ∈ [1.3, 1.9] is 0.3–0.9 MPa.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..errors import ParameterError
from .constants import LILY_H, LILY_L0
from .params import AntherParams, Formulation, check_scalar, is_concrete

#: Field order of [`antherjax.CellScale`][] (all SI units).
CELL_FIELDS = (
    "L0", "x0", "h", "theta0",
    "fibre_modulus", "fibre_poisson", "fibre_radius", "pitch_angle", "fibres_per_length",
    "thickening",
    "wall_modulus", "wall_thickness",
    "epidermal_modulus", "epidermal_wall_thickness", "epidermal_cell_radius",
    "wall_rest_stretch", "epidermal_stiffening",
)

_PI_2 = 0.5 * math.pi

#: (field, predicate, message) validation rules for concrete values.
_RULES = (
    ("L0", lambda v: v > 0, "must be > 0"),
    ("x0", lambda v: v > 0, "must be > 0"),
    ("h", lambda v: v > 0, "must be > 0"),
    ("theta0", lambda v: 0 < v <= math.pi, "must satisfy 0 < theta0 <= pi"),
    ("fibre_modulus", lambda v: v > 0, "must be > 0"),
    ("fibre_poisson", lambda v: -1 < v <= 0.5, "must satisfy -1 < nu <= 0.5"),
    ("fibre_radius", lambda v: v > 0, "must be > 0"),
    ("pitch_angle", lambda v: 0 < v <= _PI_2 + 1e-12, "must satisfy 0 < psi <= pi/2"),
    ("fibres_per_length", lambda v: v >= 0, "must be >= 0"),
    ("thickening", lambda v: v >= 0, "must be >= 0"),
    ("wall_modulus", lambda v: v > 0, "must be > 0"),
    ("wall_thickness", lambda v: v >= 0, "must be >= 0"),
    ("epidermal_modulus", lambda v: v > 0, "must be > 0"),
    ("epidermal_wall_thickness", lambda v: v > 0, "must be > 0"),
    ("epidermal_cell_radius", lambda v: v > 0, "must be > 0"),
    ("wall_rest_stretch", lambda v: v > 0, "must be > 0"),
    ("epidermal_stiffening", lambda v: v > 0, "must be > 0"),
)


# ----------------------------------------------------------------------------- helix
def fibre_rigidities(modulus, poisson, radius):
    r"""Rigidities of a fibre of circular cross-section.

    $$B = E\pi a^4/4,\qquad C = GJ = B/(1+\nu)\ \ (G = E/2(1+\nu),\ J = \pi a^4/2),\qquad
      EA = E\pi a^2.$$

    **Arguments:** `modulus` $E$ (Pa), `poisson` $\nu$, `radius` $a$ (m).

    **Returns:** `(B, C, EA)` in N m², N m², N.
    """
    bending = modulus * jnp.pi * radius**4 / 4.0
    return bending, bending / (1.0 + poisson), modulus * jnp.pi * radius**2


def helix_stiffness(modulus, poisson, radius, helix_radius, pitch_angle):
    r"""Extensional and bending rigidities of an open-coiled helical fibre (linear theory).

    $$K_{\rm ext} = \frac{\sin\psi}{R^2\cos^2\psi/C + R^2\sin^2\psi/B + \sin^2\psi/EA},\qquad
      K_{\rm bend} = \frac{2\sin\psi}{\cos^2\psi/C + (1+\sin^2\psi)/B},$$

    derived in the module docstring (Costello 1977; $K_{\rm bend}$ neglects the fibre's
    stretching from its offset to the neutral axis, which matters as $\psi \to \pi/2$).

    **Arguments:**

    - `modulus` $E$ (Pa), `poisson` $\nu$, `radius` $a$ (m): the fibre.
    - `helix_radius` $R$ (m); `pitch_angle` $\psi \in (0, \pi/2]$ (rad), between the fibre's
      tangent and the plane perpendicular to the helix axis.

    **Returns:** `(K_ext, K_bend)`: axial force per unit axial strain (N) and moment per unit
    curvature of the axis (N m²).
    """
    bend, tors, ext = fibre_rigidities(modulus, poisson, radius)
    s, c = jnp.sin(pitch_angle), jnp.cos(pitch_angle)
    k_ext = s / (helix_radius**2 * (c**2 / tors + s**2 / bend) + s**2 / ext)
    k_bend = 2.0 * s / (c**2 / tors + (1.0 + s**2) / bend)
    return k_ext, k_bend


def endothecium_stiffness(*, fibre_modulus, fibre_poisson, fibre_radius, pitch_angle,
                          fibres_per_length, h, wall_modulus, wall_thickness, thickening=1.0):
    r"""Endothecial extensional stiffness $k^{-*}$ and bending stiffness $D^*$ per unit length.

    $$k^{-*} = f\,n_f K_{\rm ext} + 2E_wt_w,\qquad
      D^* = f\,n_f K_{\rm bend} + 2E_wt_w(h^{*2} + t_w^2/12),$$

    with the helix radius $R = h^*$ ([`antherjax.model.cellscale.helix_stiffness`][]).

    **Arguments:** the fibre (`fibre_modulus`, `fibre_poisson`, `fibre_radius`,
    `pitch_angle`), `fibres_per_length` $n_f$ (1/m), `h` $h^*$ (m), the periclinal walls
    (`wall_modulus` $E_w$, `wall_thickness` $t_w$) and `thickening` $f$.

    **Returns:** `(k_minus, D)` in N/m and Pa m³ (N m per m).
    """
    k_ext, k_bend = helix_stiffness(fibre_modulus, fibre_poisson, fibre_radius, h, pitch_angle)
    fibres = thickening * fibres_per_length
    wall = 2.0 * wall_modulus * wall_thickness
    k_minus = fibres * k_ext + wall
    bending = fibres * k_bend + wall * (h**2 + wall_thickness**2 / 12.0)
    return k_minus, bending


def epidermis_stiffness(*, epidermal_modulus, epidermal_wall_thickness, wall_rest_stretch=1.0,
                        epidermal_stiffening=1.0):
    r"""Epidermal extensional stiffness $k^{+*} = S\cdot 2E_et_e/\lambda_w$ (N/m)."""
    return epidermal_stiffening * 2.0 * epidermal_modulus * epidermal_wall_thickness / wall_rest_stretch


def resting_stretch(turgor, *, epidermal_modulus, epidermal_wall_thickness,
                    epidermal_cell_radius, wall_rest_stretch=1.0):
    r"""Epidermal resting stretch $\lambda_0^+ = \lambda_w(1 + Pr_c/(E_et_e))$ at turgor $P$ (Pa)."""
    return wall_rest_stretch * (
        1.0 + turgor * epidermal_cell_radius / (epidermal_modulus * epidermal_wall_thickness))


def turgor_for(lambda_plus, *, epidermal_modulus, epidermal_wall_thickness,
               epidermal_cell_radius, wall_rest_stretch=1.0):
    r"""Turgor $P = (\lambda_0^+/\lambda_w - 1)E_et_e/r_c$ (Pa) giving the resting stretch
    $\lambda_0^+$; negative below $\lambda_w$ (a wall shrunk past its unpressurised length
    needs tension in the cell sap, or shrinkage of the wall itself)."""
    return (lambda_plus / wall_rest_stretch - 1.0) * (
        epidermal_modulus * epidermal_wall_thickness / epidermal_cell_radius)


# ----------------------------------------------------------------------------- CellScale
class CellScale(eqx.Module):
    r"""Cell-scale properties of one anther wall (SI units), mapped to the dimensionless groups.

    Formulas, assumptions and the calibrated lily defaults: module
    [`antherjax.model.cellscale`][]. Every field is an array leaf, so
    `jax.grad(lambda c: ...)(cell)` differentiates with respect to all of them.

    **Arguments:**

    - `L0`, `x0`, `h`: wall length $L_0^*$, locule width $x_0^*$, half the endothecium
      thickness $h^*$ (= the helix radius $R$), all in m; `theta0`: support angle (rad).
    - `fibre_modulus` $E$ (Pa), `fibre_poisson` $\nu \in (-1, 1/2]$, `fibre_radius` $a$ (m),
      `pitch_angle` $\psi \in (0, \pi/2]$, `fibres_per_length` $n_f$ (1/m of anther).
    - `thickening` $f \ge 0$: multiplies the fibre amount (1 wild type).
    - `wall_modulus` $E_w$ (Pa), `wall_thickness` $t_w$ (m): endothecial periclinal walls.
    - `epidermal_modulus` $E_e$ (Pa), `epidermal_wall_thickness` $t_e$ (m),
      `epidermal_cell_radius` $r_c$ (m), `wall_rest_stretch` $\lambda_w$.
    - `epidermal_stiffening` $S > 0$: multiplies $k^{+*}$ (1 wild type).

    Concrete non-physical values raise [`antherjax.ParameterError`][]; traced values are not
    checked, so transformations are never broken.
    """

    L0: Float[Array, ""]
    x0: Float[Array, ""]
    h: Float[Array, ""]
    theta0: Float[Array, ""]
    fibre_modulus: Float[Array, ""]
    fibre_poisson: Float[Array, ""]
    fibre_radius: Float[Array, ""]
    pitch_angle: Float[Array, ""]
    fibres_per_length: Float[Array, ""]
    thickening: Float[Array, ""]
    wall_modulus: Float[Array, ""]
    wall_thickness: Float[Array, ""]
    epidermal_modulus: Float[Array, ""]
    epidermal_wall_thickness: Float[Array, ""]
    epidermal_cell_radius: Float[Array, ""]
    wall_rest_stretch: Float[Array, ""]
    epidermal_stiffening: Float[Array, ""]

    def __init__(
        self,
        L0: ArrayLike = LILY_L0,
        x0: ArrayLike = LILY_L0 / 3.0,
        h: ArrayLike = LILY_H,
        theta0: ArrayLike = 2.0 * math.pi / 3.0,
        fibre_modulus: ArrayLike = 10.0e9,
        fibre_poisson: ArrayLike = 0.3,
        fibre_radius: ArrayLike = 8.0e-6,
        pitch_angle: ArrayLike = math.pi / 3.0,
        fibres_per_length: ArrayLike = 7.0e4,
        thickening: ArrayLike = 1.0,
        wall_modulus: ArrayLike = 100.0e6,
        wall_thickness: ArrayLike = 0.2e-6,
        epidermal_modulus: ArrayLike = 100.0e6,
        epidermal_wall_thickness: ArrayLike = 0.5e-6,
        epidermal_cell_radius: ArrayLike = 50.0e-6,
        wall_rest_stretch: ArrayLike = 1.0,
        epidermal_stiffening: ArrayLike = 1.0,
    ):
        values = dict(locals())
        del values["self"]
        for name, ok, message in _RULES:
            setattr(self, name, check_scalar(name, values[name], ok, message, batched=True))
        if is_concrete(self.x0) and is_concrete(self.L0) and np.any(
                np.asarray(self.x0) >= np.asarray(self.L0)):
            raise ParameterError("x0 must be smaller than L0 (x0*/L0* < 1)")

    # ------------------------------------------------------------------ presets
    @classmethod
    def lily(cls, **overrides) -> "CellScale":
        """Lily defaults (calibrated to Table 1's D* and Table 2's Φ; see the module docstring)."""
        return cls(**overrides)

    def replace(self, **changes) -> "CellScale":
        """A copy with some fields changed (validated like the constructor)."""
        values = {name: getattr(self, name) for name in CELL_FIELDS}
        unknown = set(changes) - set(values)
        if unknown:
            raise ParameterError(f"unknown CellScale field(s): {', '.join(sorted(unknown))}")
        values.update(changes)
        return type(self)(**values)

    # ------------------------------------------------------------------ layer stiffnesses
    def endothecium(self):
        """`(k_minus, D)`: endothecial extensional (N/m) and bending (Pa m³) stiffness."""
        return endothecium_stiffness(
            fibre_modulus=self.fibre_modulus, fibre_poisson=self.fibre_poisson,
            fibre_radius=self.fibre_radius, pitch_angle=self.pitch_angle,
            fibres_per_length=self.fibres_per_length, h=self.h, wall_modulus=self.wall_modulus,
            wall_thickness=self.wall_thickness, thickening=self.thickening,
        )

    def k_plus(self):
        """Epidermal extensional stiffness $k^{+*} = 2SE_et_e/\\lambda_w$ (N/m)."""
        return epidermis_stiffness(
            epidermal_modulus=self.epidermal_modulus,
            epidermal_wall_thickness=self.epidermal_wall_thickness,
            wall_rest_stretch=self.wall_rest_stretch,
            epidermal_stiffening=self.epidermal_stiffening,
        )

    def _epidermis(self):
        return dict(epidermal_modulus=self.epidermal_modulus,
                    epidermal_wall_thickness=self.epidermal_wall_thickness,
                    epidermal_cell_radius=self.epidermal_cell_radius,
                    wall_rest_stretch=self.wall_rest_stretch)

    def lambda_plus(self, turgor):
        r"""Epidermal resting stretch $\lambda_0^+ = \lambda_w(1 + Pr_c/E_et_e)$ at turgor (Pa)."""
        return resting_stretch(turgor, **self._epidermis())

    def turgor(self, lambda_plus):
        r"""Turgor (Pa) at which the epidermis rests at stretch $\lambda_0^+$ (inverse of
        `lambda_plus`)."""
        return turgor_for(lambda_plus, **self._epidermis())

    def physical(self) -> dict:
        """The SI quantities `from_physical` takes: L0, x0, h, D, k_plus, k_minus, theta0."""
        k_minus, bending = self.endothecium()
        return dict(L0=self.L0, x0=self.x0, h=self.h, D=bending, k_plus=self.k_plus(),
                    k_minus=k_minus, theta0=self.theta0)

    def to_params(self, formulation: Formulation = "thin") -> AntherParams:
        r"""The dimensionless groups via [`antherjax.AntherParams.from_physical`][]:

        $$\alpha = k^{-*}L_0^{*2}/D^*,\quad \beta = k^{+*}/k^{-*},\quad
          \Phi = \alpha\beta h^*/L_0^*,\quad x_0 = x_0^*/L_0^*.$$

        **Returns:** an [`antherjax.AntherParams`][] (λ0⁺ is separate: `lambda_plus(turgor)`).
        """
        return AntherParams.from_physical(**self.physical(), formulation=formulation)

    def __repr__(self) -> str:
        def fmt(v):
            try:
                return f"{float(v):.4g}"
            except (TypeError, ValueError):
                return "traced"

        return "CellScale(" + ", ".join(f"{n}={fmt(getattr(self, n))}" for n in CELL_FIELDS) + ")"


def to_params(cell: CellScale, formulation: Formulation = "thin") -> AntherParams:
    """Function form of [`antherjax.CellScale.to_params`][]."""
    return cell.to_params(formulation)
