"""The posterior's priors (fit.priors): the documented defaults and their overrides."""

import math

from antherjax.fit.free import FreeMap
from antherjax.fit.priors import DEFAULT_PRIORS, Prior, parse_priors, widen_prior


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


def test_the_advice_for_a_fit_outside_its_prior_holds_it():
    advice = widen_prior("lambda_plus", 2.133, Prior("log-uniform", 0.5, 2.0))
    assert "prior='lambda_plus=0.5:2.35' (--prior lambda_plus=0.5:2.35)" in advice
    assert "phi=0.409:50" in widen_prior("phi", 0.45, Prior("log-uniform", 0.5, 50.0))
    # uniform: padded by a tenth of the prior's width (or of the value, if larger)
    assert "x0=0.02:0.6" in widen_prior("x0", 0.07, Prior("uniform", 0.1, 0.6))
    assert "kappa0=-10:12" in widen_prior("kappa0", 10.0, Prior("uniform", -10.0, 10.0))
    parsed = parse_priors(FreeMap.of(("lambda_plus",)), "lambda_plus=0.5:2.35")  # the advice parses
    assert parsed["lambda_plus"].high == 2.35
