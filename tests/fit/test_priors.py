"""The posterior's priors (fit.priors): the documented defaults and their overrides."""

import math

from antherjax.fit.free import FreeMap
from antherjax.fit.priors import DEFAULT_PRIORS, Prior, parse_priors


def test_priors_default_and_override():
    fmap = FreeMap.of(("lambda_plus", "phi", "theta0"))
    pri = parse_priors(fmap, None)
    assert pri["phi"] == Prior("log-uniform", 0.5, 50.0)
    assert pri["theta0"] == Prior("uniform", 2 * math.pi / 3, math.pi)
    pri = parse_priors(fmap, ["phi=1:50", "lambda_plus=1:1.9,theta0=2.5:3"])
    assert pri["phi"] == Prior("log-uniform", 1.0, 50.0)
    assert pri["lambda_plus"] == Prior("log-uniform", 1.0, 1.9)
    assert pri["theta0"] == Prior("uniform", 2.5, 3.0)
    assert parse_priors(fmap, {"phi": (2, 8)})["phi"] == Prior("log-uniform", 2.0, 8.0)
    # Every fittable name has a documented default inside the physical range.
    for name, (kind, lo, hi) in DEFAULT_PRIORS.items():
        assert lo < hi and (kind == "uniform" or lo > 0), name
