"""Fast stress tests at the edges of issue #5's ranges (the long run is `make stress`)."""

import math

import numpy as np
import pytest

# Branch checks across the parameter ranges: ~1 min.
pytestmark = pytest.mark.slow

import antherjax as aj

import importlib.util
import pathlib

_spec = importlib.util.spec_from_file_location(
    "stress", pathlib.Path(__file__).parents[1] / "benchmarks" / "stress.py")
stress = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stress)


@pytest.mark.parametrize(
    "overrides",
    [
        dict(alpha=10.0),
        dict(alpha=1e8),
        dict(beta=1e-3),
        dict(phi=50.0),
        dict(phi=0.1),
        dict(x0=0.02),
        dict(x0=0.6),
        dict(theta0=5 * math.pi / 6),
    ],
)
def test_edges_converge_or_fail_clearly(overrides):
    stats = {"calls": 0, "passed": 0, "clear errors": 0, "max residual": 0.0}
    failures = []
    stress.probe({**stress.BASE, **overrides}, np.array([0.3, 1.2, 1.6, 2.0, 2.5]), stats, failures)
    assert failures == []
    assert stats["passed"] > 0 and stats["max residual"] < 1e-8


def test_contact_point_near_the_tip_and_near_the_base(lily, lily_transitions):
    near_tip = aj.equilibrium(lily, float(lily_transitions.snap_through) + 1e-6,
                              transitions=lily_transitions)
    assert near_tip.case == "I" and 1 - float(near_tip.contact_s) < 1e-3
    assert stress.bc_residual(near_tip) < 1e-8
    # Just below the release the contact point is as close to the base as case I gets here.
    near_release = aj.equilibrium(lily, float(lily_transitions.release) - 1e-6,
                                  transitions=lily_transitions)
    assert near_release.case == "I" and float(near_release.contact_force) < 1e-3
    assert stress.bc_residual(near_release) < 1e-8


def test_never_closing_wall_is_open_everywhere():
    p = aj.AntherParams.lily(theta0=math.pi)
    for lam in (0.5, 1.5, 2.5):
        assert aj.equilibrium(p, lam).case == "III"
    with pytest.raises(aj.ConvergenceError, match="never reaches the symmetry line"):
        aj.transitions(p)


@pytest.mark.parametrize("overrides", [dict(), dict(x0=0.1, phi=20.0)])
def test_continuation_never_skips_a_case_ii_solution(overrides):
    """Every admissible case II solution found by Newton from a grid of starts lies on the
    diagram, and each λ0⁺ has as many branch crossings as solutions (long run: `make stress`)."""
    check = stress.branch_check(overrides, n_lambda=4, starts=stress.scan_starts(9, 8))
    assert check["status"] == "ok", check["failures"]
    counts = {crossings for _, crossings, _ in check["rows"]}
    assert counts == {0, 1, 2}  # outside, on the stable-only part, and in the hysteresis window
    assert all(found == crossings for _, crossings, found in check["rows"])
