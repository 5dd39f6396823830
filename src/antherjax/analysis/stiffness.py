r"""Weight-lifting check: the wall's bending stiffness D* from the load that holds a locule shut.

Notes S2 of the paper (the experiment's geometry) is not available, so the check rests on
these stated assumptions (MODEL.md §4):

1. **Configuration.** The load holds the two walls of one locule pair tip to tip at the
   symmetry line while the epidermis is at the (dry) hydration `lambda_plus`, at which the
   unloaded wall would be open (λ0⁺ below the opening threshold). This is the model's case II
   continued below the opening: tips at x = 0, m(1) = 0, N = (F, 0), with F < 0 — the tips
   must be *pulled* together. The load that "just keeps the locule closed" is the smallest
   one that does this: the tips touch with no further squeeze, so the load equals |F|.
2. **Force.** The scaled force F is per unit anther length and scaled on D*/L0*², so the
   dimensional load is $W = |F|\,D^*\,\ell/L_0^{*2}$ for an anther of length ℓ whose stomium
   is held along its whole length by the load, acting perpendicular to the symmetry plane
   (i.e. the load is transmitted as a line force uniformly along the anther). Hence
   $$D^* = \frac{W L_0^{*2}}{|F|\,\ell\,n},$$
   with n the number of locule pairs the load holds shut (1 by default; a lily anther has two
   thecae, so n = 2 if one weight held both).
3. **Hydration.** The default `lambda_plus` is λ0⁻ (= 1 for the presets): the dry state with
   no hygroscopic mismatch left between the layers, in which the unloaded wall is straight
   (κ_p = κ̃0 = 0) — the load then bends the bare endothecium into the closed shape, which is
   what a "weight-lifting" measurement of the endothecium's D* probes. With the lily (Fig. 2)
   parameters |F| = 3.19 there; at the driest state of the Fig. 2 sweep (λ0⁺ = 0.56) it is
   7.16, which would lower D* by a factor 2.2. L0* = 2 mm (Table 1) and ℓ = 1 cm (a typical
   *Lilium* anther length; not in the paper). D* scales as L0*²/ℓ and as 1/|F(λ0⁺)|.

With D* and the fitted Φ, β the extensional stiffnesses follow from Table 2:
$k^{+*} = \Phi D^*/(L_0^* h^*)$, $k^{-*} = k^{+*}/\beta$, and the model's α is consistent with
them if $\alpha_{\rm implied} = k^{-*}L_0^{*2}/D^* = \Phi L_0^*/(\beta h^*)$ equals the α used
(equivalently, $h^*_{\rm implied} = \Phi L_0^*/(\alpha\beta)$ equals Table 1's h*).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program
from ..model import rod

from ..solvers import shooting
from ..errors import ConvergenceError, ParameterError
from ..solvers.implicit import implicit_root
from ..solvers.numerics import DEFAULT, Numerics
from ..model.constants import LILY_H, LILY_L0
from ..model.params import AntherParams, check_scalar
from .transitions import transitions

ASSUMPTIONS = (
    "load holds one locule pair tip to tip (model case II continued below the opening, "
    "tips pulled together, F < 0) at the dry hydration lambda_plus; the load is the smallest "
    "that does so, |F| D*/L0*^2 per unit anther length, transmitted as a uniform line force "
    "along the whole anther length, perpendicular to the symmetry plane; default "
    "lambda_plus = lambda_minus (dry, no layer mismatch: the unloaded wall is straight); "
    "D* = load L0*^2 / (|F| anther_length n_pairs). Notes S2's geometry is not available."
)

#: Default experiment geometry (see module docstring); the wall's L0* and h* default to the
#: lily's Table 1 values, `antherjax.model.constants.LILY_L0` and `LILY_H`.
DEFAULT_ANTHER_LENGTH_M = 1e-2


@program("stiffness-held-closed", static_argnums=(2, 3))
def _held_closed(p, lams, formulation, numerics):
    """Case II (tips at x = 0) continued in λ0⁺ from the opening (F = m0 = 0) along `lams`."""
    static = (formulation, numerics)

    def step(carry, lam):
        prev, prevprev, first = carry
        guess = jnp.where(first, prev, 2.0 * prev - prevprev)
        q = p.at[rod.LAMBDA_PLUS].set(lam)
        u, end, _, conv = implicit_root(shooting.case_ii, static, guess, q)
        return (u, prev, jnp.array(False)), (u, end, conv)

    start = jnp.zeros(2)
    _, (us, ends, convs) = jax.lax.scan(step, (start, start, jnp.array(True)), lams)
    return us, ends, convs


class HeldClosed(eqx.Module):
    """The wall held closed at a dry hydration: `moment_base` m(0), `contact_force` F (< 0)."""

    lambda_plus: float
    moment_base: float
    contact_force: float
    opening: float


def held_closed_force(
    params: AntherParams, lambda_plus: float, *, steps: int = 32, numerics: Numerics = DEFAULT
) -> HeldClosed:
    """Scaled force F (< 0) that keeps the tips at the symmetry line at λ0⁺ below the opening."""
    tr = transitions(params, numerics=numerics)
    opening = float(tr.opening)
    if not lambda_plus < opening:
        raise ParameterError(
            f"lambda_plus = {lambda_plus:g} is not below the opening threshold {opening:.4g}: "
            "the locule is closed without a load"
        )
    p = params.to_vector(opening)
    lams = jnp.linspace(opening, lambda_plus, steps + 1)[1:]
    us, _, convs = _held_closed(jnp.asarray(p), lams, params.formulation, numerics)
    if not bool(np.all(np.asarray(convs) > 0)):
        raise ConvergenceError(
            f"could not continue the closed wall from the opening ({opening:.4g}) down to "
            f"lambda_plus = {lambda_plus:g}"
        )
    m0, force = (float(v) for v in np.asarray(us[-1]))
    return HeldClosed(lambda_plus=float(lambda_plus), moment_base=m0, contact_force=force,
                      opening=opening)


class StiffnessResult(eqx.Module):
    """Result of [`antherjax.stiffness_from_load`][]. `D` in Pa m³ (N m); see `to_dict`."""

    D: float
    load_N: float
    contact_force: float
    moment_base: float
    lambda_plus: float
    opening: float
    anther_length_m: float
    L0_m: float
    n_pairs: int
    implied: dict
    assumptions: str

    def to_dict(self) -> dict:
        return {
            "D": self.D,
            "load_N": self.load_N,
            "contact_force": self.contact_force,
            "moment_base": self.moment_base,
            "lambda_plus": self.lambda_plus,
            "opening": self.opening,
            "anther_length_m": self.anther_length_m,
            "L0_m": self.L0_m,
            "n_pairs": self.n_pairs,
            "implied": self.implied,
            "assumptions": self.assumptions,
        }

    def __repr__(self) -> str:
        return (f"StiffnessResult(D={self.D:.3g} Pa m^3, load={self.load_N:g} N, "
                f"F={self.contact_force:.4g} at lambda_plus={self.lambda_plus:g}, "
                f"k+={self.implied['k_plus_N_per_m']:.3g} N/m, "
                f"k-={self.implied['k_minus_N_per_m']:.3g} N/m)")


def implied_stiffnesses(D: float, params: AntherParams, *, L0_m: float, h_m: float) -> dict:
    r"""k⁺*, k⁻* (N/m) from D* and Φ, β, and the α / h* consistency (module docstring)."""
    phi, beta, alpha = float(params.phi), float(params.beta), float(params.alpha)
    k_plus = phi * D / (L0_m * h_m)
    k_minus = k_plus / beta
    alpha_implied = k_minus * L0_m**2 / D
    h_implied = phi * L0_m / (alpha * beta)
    return {
        "k_plus_N_per_m": k_plus,
        "k_minus_N_per_m": k_minus,
        "alpha_implied": alpha_implied,
        "alpha_used": alpha,
        "h_m": h_m,
        "h_implied_m": h_implied,
        "h_consistent": bool(abs(h_implied / h_m - 1.0) < 0.05),
    }


def stiffness_from_load(
    load_N: float,
    params: AntherParams | None = None,
    *,
    lambda_plus: float | None = None,
    anther_length_m: float = DEFAULT_ANTHER_LENGTH_M,
    L0_m: float = LILY_L0,
    h_m: float = LILY_H,
    n_pairs: int = 1,
    numerics: Numerics = DEFAULT,
) -> StiffnessResult:
    r"""Bending stiffness D* (Pa m³) from the load that just keeps a locule closed.

    $D^* = W L_0^{*2}/(|F(\lambda_0^+)|\,\ell\,n)$ with F the model's case II contact force at
    the dry hydration, continued below the opening (see this module's docstring for the
    assumptions, also in the result's `assumptions`).

    **Arguments:**

    - `load_N`: the load W (N).
    - `params`: dimensionless parameters (default: lily, Fig. 2).
    - `lambda_plus`: hydration of the anther in the experiment (must be below the opening);
      default λ0⁻ of `params` (no layer mismatch, see assumption 3).
    - `anther_length_m`: ℓ, length over which the load holds the stomium (m).
    - `L0_m`: wall length L0* (m); `h_m`: h* (m), used only for the implied k± and checks.
    - `n_pairs`: number of locule pairs held shut by the load.

    **Returns:** a [`antherjax.StiffnessResult`][].
    """
    for name, v in dict(load_N=load_N, anther_length_m=anther_length_m, L0_m=L0_m,
                        h_m=h_m).items():
        check_scalar(name, v, lambda u: math.isfinite(u) and u > 0, "must be a positive number",
                     finite=False)
    if int(n_pairs) < 1:
        raise ParameterError(f"n_pairs must be >= 1, got {n_pairs!r}")
    params = AntherParams.lily() if params is None else params
    if lambda_plus is None:
        lambda_plus = float(params.lambda_minus)
    held = held_closed_force(params, float(lambda_plus), numerics=numerics)
    force = abs(held.contact_force)
    D = float(load_N) * L0_m**2 / (force * anther_length_m * int(n_pairs))
    return StiffnessResult(
        D=D,
        load_N=float(load_N),
        contact_force=held.contact_force,
        moment_base=held.moment_base,
        lambda_plus=float(lambda_plus),
        opening=held.opening,
        anther_length_m=float(anther_length_m),
        L0_m=float(L0_m),
        n_pairs=int(n_pairs),
        implied=implied_stiffnesses(D, params, L0_m=L0_m, h_m=h_m),
        assumptions=ASSUMPTIONS,
    )
