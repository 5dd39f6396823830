"""Dimensionless parameters of the anther-wall bilayer rod (MODEL.md §2, §4; paper Table 2)."""

from __future__ import annotations

import math
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..cache import eager_reverse, primal_value
from ..errors import ParameterError

Formulation = Literal["thin", "offset"]

#: Order of the parameter vector used by the solvers (the last entry is λ0⁺).
FIELDS = ("alpha", "beta", "phi", "kappa0", "lambda_minus", "x0", "theta0")

#: Validation rule (predicate, message) of each field, for concrete values.
_RULES = {
    "alpha": (lambda v: v > 0, "must be > 0"),
    "beta": (lambda v: v > 0, "must be > 0"),
    "phi": (lambda v: v > 0, "must be > 0"),
    "kappa0": (None, ""),
    "lambda_minus": (lambda v: v > 0, "must be > 0"),
    "x0": (lambda v: 0 < v < 1, "must satisfy 0 < x0 < 1"),
    "theta0": (lambda v: 0 < v <= math.pi, "must satisfy 0 < theta0 <= pi"),
}


def is_concrete(x) -> bool:
    """True unless `x` is a JAX tracer (a value inside `jax.jit`, `jax.grad`, `jax.vmap`, ...)."""
    return not isinstance(x, jax.core.Tracer)


def _one_line(value, limit: int = 60) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_scalar(name: str, value, ok=None, message: str = "", *, finite: bool = True,
                 batched: bool = False):
    """Validate a concrete number; the one validator of the package's scalar inputs.

    Traced values (inside `jit`, `vmap`, a traced gradient) are returned unchecked, so no
    constructor or function ever breaks a transformation (an eager `jax.grad`, below, is
    checked). A concrete value is converted to a float64 NumPy
    array and checked, raising [`antherjax.ParameterError`][] with a one-line message that
    names the value:

    - `"{name} must be a number, got {value!r}"` if it is not a number (or, unless
      `batched`, not exactly one);
    - `"{name} must be finite, got nan"` if `finite` and it is NaN or infinite (pass
      `finite=False` to leave non-finite values to `ok`);
    - `"{name} {message}, got {v:g}"` if `ok(v)` is false.

    With `batched=True` arrays are checked elementwise (the first offending entry is named).

    An eager `jax.grad`'s tracer (`antherjax.cache.eager_reverse`: its primal value is
    concrete) is checked by that value and returned as it is, so a gradient at a non-physical
    point gets the same one-line error as a plain call.

    **Returns:** the value as a float64 NumPy array (0-d for a number), or the traced value.
    """
    if not is_concrete(value):
        if eager_reverse([value]):
            check_scalar(name, primal_value(value), ok, message, finite=finite, batched=batched)
        return value
    try:
        if value is None:
            raise TypeError
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {_one_line(value)}") from None
    if arr.size != 1 and not batched:
        raise ParameterError(f"{name} must be a number, got {_one_line(value)}")
    flat = arr.ravel()

    def fail(text, i):
        where = "" if arr.ndim == 0 else f" (entry {i} of an array of shape {arr.shape})"
        raise ParameterError(f"{name} {text}, got {flat[i]:g}{where}")

    if finite:
        bad = np.flatnonzero(~np.isfinite(flat))
        if bad.size:
            fail("must be finite", int(bad[0]))
    if ok is not None:
        for i, v in enumerate(flat.tolist()):
            if not ok(v):
                fail(message, i)
    return arr


class AntherParams(eqx.Module):
    r"""Dimensionless parameters of one locule wall.

    With $L_0^*$ the wall length, $D^*$ the endothecial bending stiffness, $k^{\mp*}$ the
    endothecial/epidermal extensional stiffnesses and $h^*$ half the endothecium thickness
    (paper, Table 2):

    $$\alpha = k^{-*}L_0^{*2}/D^*,\quad \beta = k^{+*}/k^{-*},\quad
      \Phi = \alpha\beta h^*/L_0^*,\quad \tilde\kappa_0 = \tilde\kappa_0^* L_0^*,\quad
      x_0 = x_0^*/L_0^*.$$

    `theta0` is the paper's interior angle between the locule base and the wall; the clamp
    is $\theta(0) = \pi - \theta_0$. `lambda_minus` is the endothecial resting stretch
    $\lambda_0^-$. The epidermal resting stretch $\lambda_0^+$ (hydration) is not a field:
    it is the control parameter passed to the solvers.

    **Arguments:**

    - `alpha`, `beta`, `phi`: stiffness ratios, all $> 0$.
    - `kappa0`: preferred curvature of the endothecium $\tilde\kappa_0$.
    - `lambda_minus`: $\lambda_0^- > 0$.
    - `x0`: locule half-width, $0 < x_0 < 1$.
    - `theta0`: support angle, $0 < \theta_0 \le \pi$.
    - `formulation`: `"thin"` (MODEL.md §2, default) or `"offset"` (variational, the
      epidermis offset by $h^*$).

    Concrete values are validated eagerly (raising [`antherjax.ParameterError`][]); traced
    values (inside `jax.grad`, `jax.vmap`, ...) are not checked, so the constructor never
    breaks a transformation.
    """

    alpha: Float[Array, ""]
    beta: Float[Array, ""]
    phi: Float[Array, ""]
    kappa0: Float[Array, ""]
    lambda_minus: Float[Array, ""]
    x0: Float[Array, ""]
    theta0: Float[Array, ""]
    formulation: Formulation = eqx.field(static=True, default="thin")

    def __init__(
        self,
        alpha: ArrayLike = 1000.0,
        beta: ArrayLike = 0.2,
        phi: ArrayLike = 5.0,
        kappa0: ArrayLike = 0.0,
        lambda_minus: ArrayLike = 1.0,
        x0: ArrayLike = 1.0 / 3.0,
        theta0: ArrayLike = 2.0 * math.pi / 3.0,
        formulation: Formulation = "thin",
    ):
        if formulation not in ("thin", "offset"):
            raise ParameterError(
                f"formulation must be 'thin' or 'offset', got {formulation!r}"
            )
        self.formulation = formulation
        values = dict(
            alpha=alpha,
            beta=beta,
            phi=phi,
            kappa0=kappa0,
            lambda_minus=lambda_minus,
            x0=x0,
            theta0=theta0,
        )
        for name, value in values.items():
            # NumPy, not jnp: constructing and validating a parameter set then costs
            # microseconds instead of a device round trip per field. Batched parameter sets
            # (sweeps) are checked elementwise.
            ok, message = _RULES[name]
            setattr(self, name, check_scalar(name, value, ok, message, batched=True))

    # ------------------------------------------------------------------ presets
    @classmethod
    def lily(cls, **overrides) -> "AntherParams":
        """Wild type of Fig. 2: α = 1000, β = 0.2, Φ = 5, κ̃0 = 0, λ0⁻ = 1, x0 = 1/3, θ0 = 2π/3."""
        return cls(**overrides)

    @classmethod
    def mutant(cls, **overrides) -> "AntherParams":
        """Fig. 3 (myb26 / nst1nst2, or a stiffened epidermis): β = 0.4, Φ = 10, rest as Fig. 2."""
        return cls(**{"beta": 0.4, "phi": 10.0, **overrides})

    @classmethod
    def arabidopsis(cls, **overrides) -> "AntherParams":
        r"""Table 1 geometry of *Arabidopsis*: $x_0 = 0.06/0.19$, $\Phi$ from $h^*/L_0^* = 4/190$.

        The stiffnesses $k^{\pm*}$ are unknown (Table 1); α and β keep the Fig. 2 values and
        $\Phi = \alpha\beta h^*/L_0^*$ follows from them and the geometry.
        """
        alpha = overrides.get("alpha", 1000.0)
        beta = overrides.get("beta", 0.2)
        defaults = dict(
            alpha=alpha,
            beta=beta,
            phi=alpha * beta * 4e-6 / 0.19e-3,
            x0=0.06 / 0.19,
        )
        return cls(**{**defaults, **overrides})

    @classmethod
    def from_physical(
        cls,
        *,
        L0: float,
        x0: float,
        h: float,
        D: float,
        k_plus: float,
        k_minus: float,
        theta0: float = 2.0 * math.pi / 3.0,
        kappa0: float = 0.0,
        lambda_minus: float = 1.0,
        formulation: Formulation = "thin",
    ) -> "AntherParams":
        r"""Build the dimensionless groups of Table 2 from SI quantities.

        $$\alpha = k^{-*}L_0^{*2}/D^*,\quad \beta = k^{+*}/k^{-*},\quad
          \Phi = \alpha\beta h^*/L_0^*,\quad x_0 = x_0^*/L_0^*,\quad
          \tilde\kappa_0 = \tilde\kappa_0^* L_0^*.$$

        **Arguments:**

        - `L0`: wall length $L_0^*$ (m); `x0`: locule width $x_0^*$ (m); `h`: half the
          endothecium thickness $h^*$ (m).
        - `D`: endothecial bending stiffness $D^*$ (Pa m³, i.e. N m).
        - `k_plus`, `k_minus`: epidermal/endothecial extensional stiffness (N/m, per unit
          anther length).
        - `theta0`: support angle (rad); `kappa0`: preferred curvature $\tilde\kappa_0^*$
          (1/m); `lambda_minus`: endothecial resting stretch.

        **Returns:** an [`antherjax.AntherParams`][].
        """
        for name, v in dict(L0=L0, x0=x0, h=h, D=D, k_plus=k_plus, k_minus=k_minus).items():
            check_scalar(name, v, lambda u: math.isfinite(u) and u > 0,
                         "must be a positive finite number", finite=False, batched=True)
        alpha = k_minus * L0**2 / D
        beta = k_plus / k_minus
        return cls(
            alpha=alpha,
            beta=beta,
            phi=alpha * beta * h / L0,
            kappa0=kappa0 * L0,
            lambda_minus=lambda_minus,
            x0=x0 / L0,
            theta0=theta0,
            formulation=formulation,
        )

    # ------------------------------------------------------------------ helpers
    def replace(self, **changes) -> "AntherParams":
        """A copy with some fields changed (validated like the constructor)."""
        values = {name: getattr(self, name) for name in FIELDS}
        values["formulation"] = self.formulation
        values.update(changes)
        return type(self)(**values)

    def to_vector(self, lambda_plus: ArrayLike) -> Float[Array, "8"]:
        """Pack the fields (in `FIELDS` order) and λ0⁺ into one vector for the solvers.

        Concrete values give a NumPy vector (one transfer when it enters a jitted solve);
        traced values a JAX one.
        """
        values = [getattr(self, n) for n in FIELDS] + [lambda_plus]
        if all(is_concrete(v) and not isinstance(v, jax.Array) for v in values):
            return np.array([np.float64(v) for v in values])
        return jnp.stack([jnp.asarray(v, dtype=jnp.float64) for v in values])

    @property
    def epsilon(self):
        """Offset of the epidermis from the centreline, ε = h*/L0* = Φ/(αβ)."""
        return self.phi / (self.alpha * self.beta)

    def __repr__(self) -> str:
        def fmt(v):
            try:
                return f"{float(v):.6g}"
            except (TypeError, ValueError):
                return "traced" if not is_concrete(v) else repr(v)

        body = ", ".join(f"{n}={fmt(getattr(self, n))}" for n in FIELDS)
        return f"AntherParams({body}, formulation={self.formulation!r})"
