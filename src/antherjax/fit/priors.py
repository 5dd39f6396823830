r"""The posterior's priors: `DEFAULT_PRIORS` (from the paper's Tables 1 and 2), their
overrides (`--prior phi=1:50`) and the map from an unconstrained coordinate to each prior
interval. Log-uniform on a physical interval for the positive groups (α, β, Φ, λ0⁻, λ0⁺),
uniform for κ̃0, x0, θ0; each is sampled on the logit of its position in the interval (with
the Jacobian), so NUTS never meets the interval's walls."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from .free import FreeMap

#: Default priors, (kind, low, high) in natural units. From the paper's Tables 1 and 2
#: (data/table1_dimensional.csv, data/table2_dimensionless.csv): λ0⁺ over the Fig. 2 sweep
#: 0.56–1.9 (rounded out); θ0 over Table 1's stated 2π/3–π; x0 = x0*/L0 is 0.335 (lily) and
#: 0.316 (Arabidopsis), prior 0.1–0.6; α = k⁻L0²/D, β = k⁺/k⁻ and Φ = αβh/L0 depend on the
#: extensional stiffnesses the paper leaves unknown, so a decade either side of the values of
#: Figs 2 and 3 (α 1000; β 0.2, 0.4; Φ 5, 10); λ0⁻ (1 in the paper) like λ0⁺; κ̃0 (0 in the
#: paper) up to a curvature that curls the wall 1.6 turns.
DEFAULT_PRIORS = {
    "lambda_plus": ("log-uniform", 0.5, 2.0),
    "phi": ("log-uniform", 0.5, 50.0),
    "beta": ("log-uniform", 0.02, 4.0),
    "alpha": ("log-uniform", 100.0, 1.0e4),
    "lambda_minus": ("log-uniform", 0.5, 2.0),
    "kappa0": ("uniform", -10.0, 10.0),
    "x0": ("uniform", 0.1, 0.6),
    "theta0": ("uniform", 2.0 * math.pi / 3.0, math.pi),
}


class Prior(NamedTuple):
    kind: str  # "log-uniform" or "uniform"
    low: float
    high: float

    def to_dict(self) -> dict:
        return {"kind": self.kind, "low": self.low, "high": self.high}


def parse_priors(free: FreeMap, prior) -> dict:
    """The prior of every free name: the defaults, overridden by `prior` — a dict
    `{name: (low, high)}` or strings `"name=LO:HI"` (one, comma-separated, or a list).
    Raises [`antherjax.ParameterError`][] for an unknown or non-free name or a bad range."""
    items = []
    if prior is None:
        prior = {}
    if isinstance(prior, str):
        prior = [prior]
    if isinstance(prior, dict):
        items = list(prior.items())
    else:
        for text in prior:
            for part in str(text).split(","):
                part = part.strip()
                if not part:
                    continue
                name, sep, rng = part.partition("=")
                lo, sep2, hi = rng.partition(":")
                if not (sep and sep2):
                    raise ParameterError(f"prior {part!r}: write NAME=LO:HI, e.g. phi=1:50")
                items.append((name.strip(), (lo, hi)))
    out = {n: Prior(*DEFAULT_PRIORS[n]) for n in free.names if n in DEFAULT_PRIORS}
    for name, rng in items:
        if name not in DEFAULT_PRIORS:
            raise ParameterError(f"prior for unknown parameter {name!r}: choose from "
                                 f"{', '.join(DEFAULT_PRIORS)}")
        if name not in free.names:
            raise ParameterError(f"prior for {name!r}, which is not free (free: "
                                 f"{', '.join(free.names)})")
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise ParameterError(f"prior for {name!r} must be two numbers LO:HI, got {rng!r}"
                                 ) from None
        kind = DEFAULT_PRIORS[name][0]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"prior for {name!r} needs finite LO < HI, got {lo:g}:{hi:g}")
        if kind == "log-uniform" and lo <= 0:
            raise ParameterError(f"prior for {name!r} is log-uniform: LO must be > 0, got {lo:g}")
        out[name] = Prior(kind, lo, hi)
    return out


def prior_map(free: FreeMap, priors: dict):
    """(offset, width) per free name: fit coordinate z = offset + width · sigmoid(y)."""
    off, wid = [], []
    for name, log in zip(free.names, free.log):
        pr = priors[name]
        lo, hi = (math.log(pr.low), math.log(pr.high)) if log else (pr.low, pr.high)
        off.append(lo)
        wid.append(hi - lo)
    return np.array(off), np.array(wid)


def widen_prior(name: str, value: float, prior: Prior) -> str:
    """The advice for a point fit outside its prior: a range that holds it with a margin (a
    factor 1.1 for a log-uniform prior; for a uniform one a tenth of its width, or of the value
    where that is larger), in both spellings (`prior=` and `--prior`). Whether so wide a range
    is physical is the user's call: the defaults are Table 1's ranges."""
    lo, hi = prior.low, prior.high
    if prior.kind == "log-uniform":
        lo, hi = min(lo, value / 1.1), max(hi, value * 1.1)
    else:
        pad = 0.1 * max(abs(value), hi - lo)
        lo, hi = (min(lo, value - pad), hi) if value <= lo else (lo, max(hi, value + pad))
    text = f"{name}={lo:.3g}:{hi:.3g}"
    return (f"a range that holds it: prior='{text}' (--prior {text}), if that is physical; "
            f"or check the point fit")
