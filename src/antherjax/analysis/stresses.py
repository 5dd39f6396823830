r"""The science of the supplementary figures of Nelson et al. (2012): the stresses and strains
along the Fig. 2 configurations (Fig. S4) and the opening hydration against the wall length
$L_0^*$ (Fig. S5 / Notes S3). The figures themselves are drawn by
[`antherjax.plots.supplementary`][].

Everything here is in the thin-bilayer formulation of MODEL.md §2 unless the parameters say
otherwise. With $\lambda$ the endothecial stretch (equal to the epidermal stretch in the thin
formulation), the layer forces per unit anther length, scaled on $D^*/L_0^{*2}$, are

$$T^- = \alpha(\lambda - \lambda_0^-)\ \text{(endothecium)},\qquad
  T^+ = \alpha\beta(\lambda^+ - \lambda_0^+)\ \text{(epidermis)},\qquad T^- + T^+ = N\cdot t,$$

and the strains relative to each layer's resting length are $\lambda/\lambda_0^- - 1$ and
$\lambda^+/\lambda_0^+ - 1$.

**Notes S3 (Fig. S5) assumptions.** The wall length $L_0^*$ is varied with every *dimensional*
property held at its lily value (Table 1, `antherjax.model.constants`): locule width
$x_0^* = 0.67$ mm (the closed anther's width is about uniform along its length, paper
§Results), $h^* = 0.05$ mm, $D^* = 2\times10^{-6}$ Pa m³, $\theta_0 = 2\pi/3$,
$\tilde\kappa_0^* = 0$, $\lambda_0^- = 1$. The unknown extensional stiffnesses are fixed so
that the lily's dimensionless values of Fig. 2 are recovered at $L_0^* = 2$ mm:

$$k^{-*} = \alpha D^*/L_0^{*2} = 1000\cdot2\times10^{-6}/(2\times10^{-3})^2 = 500\ \text{N m}^{-1},
  \qquad k^{+*} = \beta k^{-*} = 100\ \text{N m}^{-1},$$

whence $\Phi = \alpha\beta h^*/L_0^* = 1000\cdot0.2\cdot0.05/2 = 5$ (as Fig. 2). Then
$\alpha \propto L_0^{*2}$, $\Phi = k^{+*}h^*L_0^*/D^* \propto L_0^*$, $x_0 = x_0^*/L_0^* \propto
1/L_0^*$ and $\beta$ is fixed. (With $x_0^* = 0.67$ mm, $x_0 = 0.335$ at $L_0^* = 2$ mm rather
than Fig. 2's 1/3; pass `x0_m=2e-3/3` to recover Fig. 2 exactly.)
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConvergenceError, ParameterError
from ..model import rod
from ..model.constants import LILY_D, LILY_H, LILY_K_MINUS, LILY_K_PLUS, LILY_L0, LILY_X0
from ..model.params import FIELDS, AntherParams
from .equilibrium import Equilibrium
from .transitions import transitions

__all__ = [
    "LILY_D", "LILY_H", "LILY_K_MINUS", "LILY_K_PLUS", "LILY_L0", "LILY_X0",
    "OpeningVsLength", "WallStresses", "min_closing_length", "opening_vs_length",
    "physical_params", "wall_stresses",
]


# --------------------------------------------------------------------------- Fig. S4
class WallStresses(NamedTuple):
    """Layer forces, strains and the moment along one equilibrium (NumPy arrays over `s`).

    Forces are scaled on $D^*/L_0^{*2}$, the moment on $D^*/L_0^*$; strains are dimensionless.
    """

    s: np.ndarray
    case: str
    lambda_plus: float
    stretch: np.ndarray  #: endothecial stretch λ
    epidermal_stretch: np.ndarray  #: λ⁺ (= λ in the thin formulation)
    tension: np.ndarray  #: N·t, the resultant tangential force
    endothecial_tension: np.ndarray  #: α(λ − λ0⁻)
    epidermal_tension: np.ndarray  #: αβ(λ⁺ − λ0⁺)
    endothecial_strain: np.ndarray  #: λ/λ0⁻ − 1
    epidermal_strain: np.ndarray  #: λ⁺/λ0⁺ − 1
    moment: np.ndarray  #: bending moment m
    contact_s: float  #: s_c (1 in case II, NaN in case III)


def wall_stresses(eq: Equilibrium, n: int = 201) -> WallStresses:
    r"""Stresses and strains in both layers along an equilibrium.

    From the sampled shape (tangential force $N\cdot t = F\cos\theta$ on the loaded part, 0 on
    unloaded arcs; moment $m$), the closure of MODEL.md §2 gives $\lambda$ and $\theta'$; the
    epidermal stretch is $\lambda^+ = \lambda$ (thin) or $\lambda + \varepsilon\theta'$ with
    $\varepsilon = \Phi/(\alpha\beta)$ (offset). Then

    $$T^- = \alpha(\lambda - \lambda_0^-),\quad T^+ = \alpha\beta(\lambda^+ - \lambda_0^+),
      \quad e^- = \lambda/\lambda_0^- - 1,\quad e^+ = \lambda^+/\lambda_0^+ - 1.$$

    **Arguments:**

    - `eq`: an [`antherjax.Equilibrium`][].
    - `n`: number of equally spaced samples of $s \in [0, 1]$.

    **Returns:** a `WallStresses` of NumPy arrays ($T^- + T^+ = N\cdot t$ to rounding).
    """
    shape = eq.shape(n)
    params = eq.params
    p = params.to_vector(eq.lambda_plus)
    lam, dtheta = rod.closure(p, shape.tension, shape.moment, params.formulation)
    if params.formulation == "thin":
        lam_epi = lam
    else:
        lam_epi = lam + params.epsilon * dtheta
    alpha, beta = float(params.alpha), float(params.beta)
    lam_minus, lam_plus = float(params.lambda_minus), float(eq.lambda_plus)
    lam = np.asarray(lam)
    lam_epi = np.asarray(lam_epi)
    return WallStresses(
        s=np.asarray(shape.s),
        case=eq.case,
        lambda_plus=lam_plus,
        stretch=lam,
        epidermal_stretch=lam_epi,
        tension=np.asarray(shape.tension),
        endothecial_tension=alpha * (lam - lam_minus),
        epidermal_tension=alpha * beta * (lam_epi - lam_plus),
        endothecial_strain=lam / lam_minus - 1.0,
        epidermal_strain=lam_epi / lam_plus - 1.0,
        moment=np.asarray(shape.moment),
        contact_s=float(eq.contact_s),
    )


# --------------------------------------------------------------------------- Fig. S5
class OpeningVsLength(NamedTuple):
    """Transitions against the wall length (arrays aligned with `L0_m`; NaN where skipped)."""

    L0_m: np.ndarray  #: wall lengths L0* (m)
    opening: np.ndarray  #: critical λ0⁺ for opening (II → III)
    snap_through: np.ndarray  #: I → II on dehydration
    fold: np.ndarray  #: II → I on rehydration
    alpha: np.ndarray  #: α = k⁻*L0*²/D*
    beta: np.ndarray  #: β = k⁺*/k⁻*
    phi: np.ndarray  #: Φ = αβh*/L0*
    x0: np.ndarray  #: x0*/L0*
    converged: np.ndarray  #: False where the transitions could not be located


def physical_params(
    L0_m: float,
    *,
    x0_m: float = LILY_X0,
    h_m: float = LILY_H,
    D: float = LILY_D,
    k_plus: float = LILY_K_PLUS,
    k_minus: float = LILY_K_MINUS,
    theta0: float = 2.0 * math.pi / 3.0,
) -> AntherParams:
    """Dimensionless parameters of a wall of length `L0_m` with the other properties fixed
    (see [`antherjax.analysis.stresses.opening_vs_length`][]); via `AntherParams.from_physical`."""
    if not L0_m > x0_m:
        raise ParameterError(
            f"L0* must exceed the locule width x0* = {x0_m:g} m (x0 = x0*/L0* < 1), got {L0_m:g}"
        )
    return AntherParams.from_physical(
        L0=L0_m, x0=x0_m, h=h_m, D=D, k_plus=k_plus, k_minus=k_minus, theta0=theta0
    )


def opening_vs_length(
    L0_values_m,
    *,
    x0_m: float = LILY_X0,
    h_m: float = LILY_H,
    D: float = LILY_D,
    k_plus: float = LILY_K_PLUS,
    k_minus: float = LILY_K_MINUS,
    theta0: float = 2.0 * math.pi / 3.0,
) -> OpeningVsLength:
    r"""Critical hydration for opening against the wall length $L_0^*$ (Notes S3, Fig. S5).

    Every dimensional property is held fixed while $L_0^*$ varies, and Table 2 gives

    $$\alpha = \frac{k^{-*}L_0^{*2}}{D^*} \propto L_0^{*2},\quad \beta = \frac{k^{+*}}{k^{-*}},\quad
      \Phi = \frac{\alpha\beta h^*}{L_0^*} = \frac{k^{+*}h^*L_0^*}{D^*} \propto L_0^*,\quad
      x_0 = \frac{x_0^*}{L_0^*} \propto \frac{1}{L_0^*},$$

    with $\tilde\kappa_0 = 0$, $\lambda_0^- = 1$. The opening (II → III) is where the free arc's
    tip just reaches the symmetry line ([`antherjax.transitions`][]); the snap-through and fold
    are returned too. Assumptions: the locule width $x_0^*$ is the same at every $L_0^*$ (the
    closed anther is about equally wide along its length, while $L_0^*$ halves near the tips);
    the stiffnesses per unit anther length and $h^*$ do not change along the anther.

    The defaults are Table 1's lily with $k^{-*} = 500$ N m⁻¹, $k^{+*} = 100$ N m⁻¹, chosen so
    that $L_0^* = 2$ mm gives $\alpha = 1000$, $\beta = 0.2$, $\Phi = 5$ (Fig. 2); $x_0 = 0.335$
    there (use `x0_m=2e-3/3` for Fig. 2's 1/3).

    A wall too short to reach the symmetry line at any hydration (for the lily defaults,
    $L_0^* \lesssim 1.01$ mm; see `min_closing_length`) has no closed state and hence no
    opening: such values, and any whose transitions fail to converge, are set to NaN with a
    `RuntimeWarning` (not raised).

    **Arguments:**

    - `L0_values_m`: wall lengths $L_0^*$ (m), each $> x_0^*$.
    - `x0_m`, `h_m`: locule width $x_0^*$ and half the endothecium thickness $h^*$ (m).
    - `D`: endothecial bending stiffness $D^*$ (Pa m³).
    - `k_plus`, `k_minus`: epidermal / endothecial extensional stiffness (N m⁻¹).
    - `theta0`: support angle (rad).

    **Returns:** an `OpeningVsLength` of NumPy arrays aligned with `L0_values_m`.

    **Raises:** [`antherjax.ParameterError`][] if some $L_0^* \le x_0^*$.
    """
    L0 = np.atleast_1d(np.asarray(L0_values_m, dtype=float))
    n = L0.size
    out = {k: np.full(n, np.nan) for k in ("opening", "snap_through", "fold",
                                           "alpha", "beta", "phi", "x0")}
    converged = np.zeros(n, dtype=bool)
    kwargs = dict(x0_m=x0_m, h_m=h_m, D=D, k_plus=k_plus, k_minus=k_minus, theta0=theta0)
    plist = [physical_params(float(L), **kwargs) for L in L0]  # validates every L0 first
    for i, p in enumerate(plist):
        for k in ("alpha", "beta", "phi", "x0"):
            out[k][i] = float(getattr(p, k))
        try:
            tr = transitions(p)
        except ConvergenceError as err:
            warnings.warn(f"opening_vs_length: skipped L0*={L0[i] * 1e3:.4g} mm: {err}",
                          RuntimeWarning, stacklevel=2)
            continue
        out["opening"][i] = float(tr.opening)
        out["snap_through"][i] = float(tr.snap_through)
        out["fold"][i] = float(tr.fold)
        converged[i] = True
    return OpeningVsLength(L0_m=L0, converged=converged, **out)


@functools.partial(jax.jit, static_argnums=(1, 2))
def _reach_margin(fields, formulation: str, n: int = 4001):
    alpha, beta, phi, kappa0, lam_minus, x0, theta0 = fields
    psi = jnp.linspace(1e-3, 8.0 * jnp.pi, n)
    lam_plus = jnp.maximum(lam_minus + (psi - kappa0) * (1.0 + beta) / phi, 1e-3 * lam_minus)
    p = [alpha, beta, phi, kappa0, lam_minus, x0, theta0, lam_plus]
    lam, dtheta = rod.free_state(p, formulation)
    return jnp.min(rod.arc_min_x(x0, rod.clamp_angle(p), lam, dtheta, 1.0))


def _max_reach_margin(params: AntherParams) -> float:
    """min over λ0⁺ of the free arc's smallest x: < 0 iff some hydration closes the wall.

    Scans the turning angle ψ ∈ (0, 8π] of the unloaded wall, as the branch locator does.
    """
    fields = jnp.asarray([float(getattr(params, k)) for k in FIELDS])
    return float(_reach_margin(fields, params.formulation))


def min_closing_length(
    *,
    x0_m: float = LILY_X0,
    h_m: float = LILY_H,
    D: float = LILY_D,
    k_plus: float = LILY_K_PLUS,
    k_minus: float = LILY_K_MINUS,
    theta0: float = 2.0 * math.pi / 3.0,
    L0_max_m: float | None = None,
    rtol: float = 1e-6,
) -> float:
    r"""Shortest wall $L_0^*$ (m) that can close at some hydration (bisection).

    A closed state exists only if, for some $\lambda_0^+$, the unloaded wall (a circular arc of
    stretch $\lambda_f = (\lambda_0^- + \beta\lambda_0^+)/(1+\beta)$ and curvature
    $\kappa_p = \Phi(\lambda_0^+ - \lambda_0^-)/(1+\beta)$) reaches $x \le 0$. The reach
    grows with $L_0^*$ at fixed dimensional properties, so the threshold is found by bisection
    between $x_0^*$ and `L0_max_m` (default $10x_0^*$). Independent of α (λ_f, κ_p are).

    **Returns:** the threshold in metres (NaN if even `L0_max_m` cannot close).
    """
    kwargs = dict(x0_m=x0_m, h_m=h_m, D=D, k_plus=k_plus, k_minus=k_minus, theta0=theta0)
    lo, hi = x0_m * (1.0 + 1e-9), (10.0 * x0_m if L0_max_m is None else L0_max_m)
    if _max_reach_margin(physical_params(hi, **kwargs)) >= 0.0:
        return float("nan")
    if _max_reach_margin(physical_params(lo, **kwargs)) < 0.0:
        return lo
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _max_reach_margin(physical_params(mid, **kwargs)) < 0.0:
            hi = mid
        else:
            lo = mid
    return hi
