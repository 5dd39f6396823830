r"""Phenotypes: which cell-scale changes stop an anther from opening (paper, Fig. 3 and
Discussion).

A [`antherjax.Phenotype`][] is a wild type, a **reduced endothecial thickening**
(*myb26*, *nst1nst2*: the fibre amount times $f < 1$) or an **epidermal thickening** (MYB26
over-expression, ectopic secondary thickening of the epidermis: $k^{+*}$ times $S > 1$). It is
mapped to the dimensionless groups in one of two ways:

- **cell scale** (default): through [`antherjax.CellScale`][] (`cell.thickening *= f`,
  `cell.epidermal_stiffening *= S`) and [`antherjax.AntherParams.from_physical`][]. The
  endothecial walls keep their stiffness, so $f$ lowers $k^{-*}$ and $D^*$ by slightly
  different factors and $f = 0$ is the bare walls;
- **scaled** (`base=AntherParams`): the paper's reading, "the endothecial extensional and
  bending stiffnesses are reduced by the same factor" — $k^{-*}, D^* \to fk^{-*}, fD^*$ and
  $k^{+*} \to Sk^{+*}$, hence $\alpha$ unchanged, $\beta \to \beta S/f$, $\Phi \to \Phi S/f$.
  $f = 1/2$ on `AntherParams.lily()` is exactly the Fig. 3 mutant (β = 0.4, Φ = 10).

**Verdict** (with the normal range $[\lambda_{\rm dry}, \lambda_{\rm wet}]$ of λ0⁺, Fig. 3;
default `antherjax.model.constants.NORMAL_RANGE` = (1.3, 1.9)). Dehydration lowers λ0⁺ from $\lambda_{\rm wet}$
to $\lambda_{\rm dry}$; the closed anther opens (II → III) at the opening threshold
$\lambda_{\rm open}$, where the free arc's tip reaches the symmetry line. The **margin** is
$\lambda_{\rm open} - \lambda_{\rm dry}$ (λ0⁺ units; $+\infty$ if the wall never closes).

- **fails to open**: margin < 0 — the threshold lies below the dry end, so the anther stays
  closed over the whole normal range (Fig. 3's criterion).
- **partly opens**: margin ≥ 0, but at the dry end the mouth is still narrow: the free wall's
  tip half-width $x(1)$ at $\lambda_{\rm dry}$ is below `min_mouth` (default 1/4) of the
  locule's half-width $x_0$. Past the opening the tips separate continuously from zero, so an
  anther opening just before the dry end has hardly parted its walls; a mouth of a quarter of
  the locule width (for the lily $2x(1)L_0^* \ge 0.33$ mm, about three *Lilium* pollen grains)
  is taken as the least that sheds the pollen freely. (Requiring $x(1) \ge x_0$, the locule
  fully uncovered, would call the wild type "partly open": its tip reaches $x_0$ only at
  λ0⁺ ≈ 1.24, below the normal range.)
- **opens**: otherwise (including a wall open throughout the normal range,
  $\lambda_{\rm open} > \lambda_{\rm wet}$, flagged by `closed_when_wet = False`).

The opening threshold is closed-form (arcs only, [`antherjax.analysis.branches.free_arc_events`][]) and
implicitly differentiated, so [`antherjax.opening_margin`][] is cheap under
`jax.grad` and [`antherjax.phase_diagram`][] evaluates a whole (f, S) grid in one
vectorised call. Every quantity is computed in the formulation (thin or offset) of the
parameters it is evaluated for. The map of verdicts is drawn by
[`antherjax.plots.phase.plot_phase_diagram`][] (or `PhaseDiagram.plot()`).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..cache import Program, program
from ..errors import ConvergenceError, ParameterError
from ..model import rod
from ..model.cellscale import CellScale
from ..model.constants import NORMAL_RANGE
from ..model.params import FIELDS, AntherParams, Formulation, check_scalar, is_concrete
from ..solvers.numerics import DEFAULT
from .branches import free_arc_events

VERDICTS = ("fails to open", "partly opens", "opens")
#: Default least mouth half-width x(1)/x0 at the dry end for "opens" (see module docstring).
MIN_MOUTH = 0.25


def _check_range(normal_range, min_mouth):
    try:
        dry, wet = (float(v) for v in normal_range)
    except (TypeError, ValueError):
        raise ParameterError(f"normal_range must be two numbers, got {normal_range!r}") from None
    if not (math.isfinite(dry) and math.isfinite(wet) and 0 < dry < wet):
        raise ParameterError(f"normal_range must satisfy 0 < dry < wet, got {normal_range!r}")
    check_scalar("min_mouth", min_mouth, lambda v: v >= 0, "must be >= 0")
    return dry, wet


class Phenotype(eqx.Module):
    r"""A genotype's cell-scale change relative to the wild type.

    **Arguments:**

    - `name`: label (static).
    - `thickening` $f \ge 0$: endothecial secondary thickening relative to the wild type.
    - `epidermal_stiffening` $S > 0$: epidermal extensional stiffness relative to the wild type.
    """

    name: str = eqx.field(static=True)
    thickening: Float[Array, ""]
    epidermal_stiffening: Float[Array, ""]

    def __init__(self, name: str = "wild type", thickening: ArrayLike = 1.0,
                 epidermal_stiffening: ArrayLike = 1.0):
        thickening = check_scalar("thickening", thickening, lambda v: v >= 0, "must be >= 0")
        epidermal_stiffening = check_scalar("epidermal_stiffening", epidermal_stiffening,
                                            lambda v: v > 0, "must be > 0")
        self.name = str(name)
        self.thickening = np.float64(thickening) if is_concrete(thickening) else thickening
        self.epidermal_stiffening = (np.float64(epidermal_stiffening)
                                     if is_concrete(epidermal_stiffening) else epidermal_stiffening)

    @classmethod
    def wild_type(cls) -> "Phenotype":
        """f = 1, S = 1."""
        return cls("wild type")

    @classmethod
    def reduced_thickening(cls, f: ArrayLike = 0.5, name: str | None = None) -> "Phenotype":
        """*myb26* / *nst1nst2*: endothecial thickening times `f` (paper: Dawson et al. 1999,
        Mitsuda et al. 2005)."""
        return cls(name or f"reduced thickening (f = {float(f):g})", thickening=f)

    @classmethod
    def epidermal_thickening(cls, S: ArrayLike = 2.0, name: str | None = None) -> "Phenotype":
        """MYB26 over-expression: ectopic epidermal thickening, k⁺* times `S` (Yang et al. 2007)."""
        return cls(name or f"epidermal thickening (S = {float(S):g})", epidermal_stiffening=S)

    def apply(self, cell: CellScale) -> CellScale:
        """The cell-scale properties of this phenotype: `thickening` and `epidermal_stiffening`
        of `cell` multiplied by f and S."""
        return cell.replace(thickening=cell.thickening * self.thickening,
                            epidermal_stiffening=cell.epidermal_stiffening * self.epidermal_stiffening)

    def scale(self, base: AntherParams) -> AntherParams:
        r"""Scaled route: $\alpha$ kept, $\beta \to \beta S/f$, $\Phi \to \Phi S/f$ (needs f > 0)."""
        check_scalar("thickening", self.thickening, lambda v: v > 0,
               "must be > 0 when scaling dimensionless parameters (the endothecium is all thickening)")
        factor = self.epidermal_stiffening / self.thickening
        return base.replace(beta=base.beta * factor, phi=base.phi * factor)

    def to_params(self, cell: CellScale | None = None, *, base: AntherParams | None = None,
                  formulation: Formulation = "thin") -> AntherParams:
        """Dimensionless parameters: cell-scale route (default `CellScale.lily()`, in
        `formulation`), or the scaled route when `base` is given (in `base.formulation`)."""
        if base is not None:
            if cell is not None:
                raise ParameterError("give either cell or base, not both")
            return self.scale(base)
        cell = CellScale.lily() if cell is None else cell
        return self.apply(cell).to_params(formulation)

    def __repr__(self) -> str:
        try:
            return (f"Phenotype({self.name!r}, thickening={float(self.thickening):g}, "
                    f"epidermal_stiffening={float(self.epidermal_stiffening):g})")
        except (TypeError, jax.errors.ConcretizationTypeError):
            return f"Phenotype({self.name!r}, <traced>)"


# ----------------------------------------------------------------------------- closed form
def _opening_of_vector(p, dry, formulation: Formulation):
    """Opening threshold, whether the wall ever closes, success (1; 0 where the wall first
    touches away from its tip, −1 where the opening's Newton solve failed), and the mouth at
    `dry`, all in the parameters' own `formulation` (thin or offset)."""
    ev = free_arc_events(p, (formulation, DEFAULT))
    never, reason = ev["never_closes"], ev["opening_reason"]
    ok = never | (reason == 0)
    opening = jnp.where(never, jnp.inf, jnp.where(ok, ev["opening"], jnp.nan))
    tip = rod.free_arc_tip(p.at[rod.LAMBDA_PLUS].set(dry), formulation)
    code = jnp.where(ok, 1, jnp.where(reason == 3, 0, -1))
    return opening, never, code, tip[0] / p[rod.X0]


_opening_jit = Program("phenotype-opening", _opening_of_vector, static_argnums=(2,))


@program("phenotype-openings", static_argnums=(2, 3))
def _opening_batch(pmat, dry, batch_size, formulation):
    return jax.lax.map(lambda p: _opening_of_vector(p, dry, formulation), pmat,
                       batch_size=batch_size)


def opening_threshold(params: AntherParams):
    r"""Opening hydration λ0⁺ (II → III) in closed form, in `params.formulation`;
    differentiable (`jax.grad` works).

    **Returns:** the threshold ($+\infty$ if the wall never reaches the symmetry line, NaN if
    it first touches away from its tip, so that no opening threshold exists, or if the
    threshold's Newton solve failed).
    """
    return _opening_jit(params.to_vector(0.0), 1.0, params.formulation)[0]


def classify(opening, mouth, normal_range=NORMAL_RANGE, min_mouth: float = MIN_MOUTH):
    """Verdict codes (0 fails, 1 partly, 2 opens, −1 undetermined) of NumPy arrays of opening
    thresholds and dry-end mouths x(1)/x0 (see the module docstring)."""
    dry, _ = _check_range(normal_range, min_mouth)
    opening, mouth = np.asarray(opening, dtype=float), np.asarray(mouth, dtype=float)
    code = np.where(opening < dry, 0, np.where(np.isposinf(opening) | (mouth >= min_mouth), 2, 1))
    return np.where(np.isnan(opening), -1, code)


# ----------------------------------------------------------------------------- prediction
class Prediction(eqx.Module):
    """What a phenotype does (see the module docstring for the criterion).

    **Fields:** `phenotype`, `params` (the dimensionless groups), `opening` (λ_open),
    `margin` (λ_open − λ_dry), `mouth` (x(1)/x0 of the free wall at λ_dry), `verdict` (one of
    `VERDICTS`), `closed_when_wet` (λ_open < λ_wet: the anther is closed at full hydration),
    `transitions` (the full set, or None), `normal_range`, `min_mouth`, `physical` (k⁻*, D*,
    k⁺* and the turgor at the opening, cell-scale route only, else None).
    """

    phenotype: Phenotype
    params: AntherParams
    opening: Float[Array, ""]
    margin: Float[Array, ""]
    mouth: Float[Array, ""]
    transitions: object
    physical: object
    verdict: str = eqx.field(static=True)
    closed_when_wet: bool = eqx.field(static=True)
    normal_range: tuple = eqx.field(static=True)
    min_mouth: float = eqx.field(static=True)

    def to_dict(self) -> dict:
        """JSON-ready values (non-finite numbers are None)."""

        def value(x):
            v = float(x)
            return v if math.isfinite(v) else None

        groups = {name: value(getattr(self.params, name)) for name in FIELDS}
        groups["epsilon"] = value(self.params.epsilon)
        out = {
            "phenotype": self.phenotype.name,
            "thickening": value(self.phenotype.thickening),
            "epidermal_stiffening": value(self.phenotype.epidermal_stiffening),
            "groups": groups,
            "opening": value(self.opening),
            "transitions": None if self.transitions is None else self.transitions.to_dict(),
            "normal_range": list(self.normal_range),
            "verdict": self.verdict,
            "margin": value(self.margin),
            "mouth": value(self.mouth),
            "min_mouth": self.min_mouth,
            "closed_when_wet": self.closed_when_wet,
        }
        if self.physical is not None:
            out["physical"] = {k: value(v) for k, v in self.physical.items()}
        return out


def predict(
    phenotype: Phenotype | None = None,
    *,
    cell: CellScale | None = None,
    base: AntherParams | None = None,
    normal_range=NORMAL_RANGE,
    min_mouth: float = MIN_MOUTH,
    full: bool = True,
) -> Prediction:
    r"""Predict whether `phenotype` opens within the normal range of hydration.

    **Arguments:**

    - `phenotype`: a [`antherjax.Phenotype`][] (default the wild type).
    - `cell`: wild-type [`antherjax.CellScale`][] (default `CellScale.lily()`), or
    - `base`: wild-type [`antherjax.AntherParams`][] for the scaled route (β, Φ × S/f).
    - `normal_range`: $(\lambda_{\rm dry}, \lambda_{\rm wet})$.
    - `min_mouth`: least $x(1)/x_0$ at $\lambda_{\rm dry}$ for "opens".
    - `full`: also locate snap-through, fold and release ([`antherjax.transitions`][]; the
      first call compiles for about 10 s); the verdict needs only the closed-form opening.

    **Returns:** a [`antherjax.Prediction`][].
    """
    phenotype = Phenotype.wild_type() if phenotype is None else phenotype
    dry, wet = _check_range(normal_range, min_mouth)
    params = phenotype.to_params(cell, base=base)
    opening, never, code, mouth = _opening_jit(params.to_vector(0.0), dry, params.formulation)
    if int(code) < 0:  # the geometry read from a failed solve would be meaningless
        raise ConvergenceError("refining the opening threshold (the free arc's first touch of "
                               "x = 0) did not converge: no verdict")
    if int(code) == 0:
        raise ConvergenceError("the wall first touches the symmetry line away from its tip: "
                               "no opening threshold (no case II branch)")
    tr = None
    if full and not bool(never):
        from .transitions import transitions

        tr = transitions(params, throw=False)
    physical = None
    if base is None:
        phys = phenotype.apply(CellScale.lily() if cell is None else cell)
        quantities = phys.physical()
        physical = {
            "k_minus_N_per_m": quantities["k_minus"],
            "D_Pa_m3": quantities["D"],
            "k_plus_N_per_m": quantities["k_plus"],
            "turgor_at_opening_MPa": phys.turgor(opening) / 1e6,
        }
    code = int(classify(opening, mouth, (dry, wet), min_mouth))
    return Prediction(
        phenotype=phenotype, params=params, opening=opening, margin=opening - dry, mouth=mouth,
        transitions=tr, physical=physical, verdict=VERDICTS[code],
        closed_when_wet=bool(opening < wet), normal_range=(dry, wet), min_mouth=float(min_mouth),
    )


def opening_margin(cell: CellScale, normal_range=NORMAL_RANGE, phenotype: Phenotype | None = None):
    r"""Differentiable margin $\lambda_{\rm open} - \lambda_{\rm dry}$ of a cell-scale anther.

    `jax.grad(opening_margin)(cell)` gives its sensitivity to every cell-scale quantity (a
    [`antherjax.CellScale`][] of derivatives); negative margins fail to open.
    """
    dry = normal_range[0]
    if phenotype is not None:
        cell = phenotype.apply(cell)
    return opening_threshold(cell.to_params()) - dry


# ----------------------------------------------------------------------------- phase diagram
class PhaseDiagram(NamedTuple):
    """Verdicts over a grid; arrays are indexed `[i_S, i_f]`."""

    thickening: np.ndarray  #: f values (columns)
    epidermal_stiffening: np.ndarray  #: S values (rows)
    code: np.ndarray  #: verdict codes (0 fails, 1 partly, 2 opens, −1 undetermined)
    opening: np.ndarray  #: opening thresholds λ_open
    margin: np.ndarray  #: λ_open − λ_dry
    mouth: np.ndarray  #: x(1)/x0 at λ_dry
    normal_range: tuple
    min_mouth: float
    route: str  #: "cell scale" or "scaled"
    seconds: float  #: wall time of the evaluation

    def verdict(self, i_s: int, i_f: int) -> str:
        c = int(self.code[i_s, i_f])
        return VERDICTS[c] if c >= 0 else "undetermined"

    def plot(self, ax=None, **kwargs):
        """The map of verdicts ([`antherjax.plots.phase.plot_phase_diagram`][]); returns the
        matplotlib Figure. A file name in place of `ax` writes the figure there too."""
        from ..plots.phase import plot_phase_diagram
        from ..plots.target import axes_and_path

        ax, path = axes_and_path(ax)
        if path is not None:
            kwargs.setdefault("out", path)
        return plot_phase_diagram(self, ax=ax, **kwargs)


def _grid_params(f, s, cell, base):
    if base is not None:
        if np.any(f <= 0):
            raise ParameterError("thickening must be > 0 on the scaled route")
        factor = s / f
        values = {n: np.broadcast_to(np.asarray(getattr(base, n), dtype=float), f.shape)
                  for n in FIELDS}
        values["beta"] = values["beta"] * factor
        values["phi"] = values["phi"] * factor
        return AntherParams(**values, formulation=base.formulation)
    cell = CellScale.lily() if cell is None else cell
    grid = cell.replace(thickening=np.asarray(cell.thickening) * f,
                        epidermal_stiffening=np.asarray(cell.epidermal_stiffening) * s)
    q = {k: np.asarray(v, dtype=float) for k, v in grid.physical().items()}
    if np.any(q["k_minus"] <= 0) or np.any(q["D"] <= 0):
        raise ParameterError("k_minus and D must be > 0: with thickening 0 the walls need "
                             "wall_thickness > 0")
    alpha = q["k_minus"] * q["L0"] ** 2 / q["D"]
    beta = q["k_plus"] / q["k_minus"]
    shape = f.shape
    return AntherParams(
        alpha=np.broadcast_to(alpha, shape), beta=np.broadcast_to(beta, shape),
        phi=np.broadcast_to(alpha * beta * q["h"] / q["L0"], shape),
        x0=np.broadcast_to(q["x0"] / q["L0"], shape), theta0=np.broadcast_to(q["theta0"], shape),
        kappa0=np.zeros(shape), lambda_minus=np.ones(shape),
    )


def phase_diagram(
    f_values=None,
    S_values=None,
    *,
    cell: CellScale | None = None,
    base: AntherParams | None = None,
    normal_range=NORMAL_RANGE,
    min_mouth: float = MIN_MOUTH,
    batch_size: int = 256,
) -> PhaseDiagram:
    """Verdicts over a grid of thickening fractions f and epidermal stiffening factors S.

    One vectorised closed-form evaluation (`jax.lax.map` in chunks of `batch_size`; no
    equilibrium solves). Default grid: f ∈ [0.05, 1.5] (146 values), S ∈ [0.25, 8]
    (log-spaced, 121 values); the cell-scale route unless `base` is given.

    **Returns:** a [`antherjax.PhaseDiagram`][].
    """
    dry, _ = _check_range(normal_range, min_mouth)
    f_values = np.linspace(0.05, 1.5, 146) if f_values is None else np.asarray(f_values, float)
    S_values = np.geomspace(0.25, 8.0, 121) if S_values is None else np.asarray(S_values, float)
    if f_values.ndim != 1 or S_values.ndim != 1 or not f_values.size or not S_values.size:
        raise ParameterError("f_values and S_values must be non-empty 1-D sequences")
    if np.any(~np.isfinite(f_values)) or np.any(f_values < 0):
        raise ParameterError("f_values must be finite and >= 0")
    if np.any(~np.isfinite(S_values)) or np.any(S_values <= 0):
        raise ParameterError("S_values must be finite and > 0")
    start = time.perf_counter()
    F, S = np.meshgrid(f_values, S_values)
    params = _grid_params(F.ravel(), S.ravel(), cell, base)
    cols = [np.broadcast_to(np.asarray(getattr(params, n), float), F.size) for n in FIELDS]
    pmat = np.stack(cols + [np.zeros(F.size)], axis=1)
    opening, _, _, mouth = _opening_batch(pmat, dry, min(batch_size, F.size), params.formulation)
    opening = np.asarray(opening).reshape(F.shape)
    mouth = np.asarray(mouth).reshape(F.shape)
    code = classify(opening, mouth, normal_range, min_mouth)
    return PhaseDiagram(f_values, S_values, code, opening, opening - dry, mouth,
                        (dry, float(normal_range[1])), float(min_mouth), "scaled" if base is not None else "cell scale",
                        time.perf_counter() - start)
