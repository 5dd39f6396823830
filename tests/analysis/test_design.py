import numpy as np
import pytest
from scipy.stats import qmc

import antherjax as aj
from antherjax.analysis.design import (
    VARIABLES, Range, check_hydration, check_samples, packed_rows, parse_ranges, sample_design,
    sobol_points,
)


@pytest.mark.parametrize("d", [1, 3, 8, 16])
def test_plain_sobol_points_are_scipys(d):
    np.testing.assert_array_equal(sobol_points(128, d, scramble=False),
                                  qmc.Sobol(d, scramble=False).random(128))


def test_scrambled_sobol_points_keep_the_balance_and_follow_the_seed():
    x = sobol_points(256, 4, seed=7)
    assert x.min() >= 0 and x.max() < 1
    for j in range(4):  # one point in each interval [k/256, (k+1)/256)
        assert np.unique(np.floor(x[:, j] * 256)).size == 256
    np.testing.assert_array_equal(x, sobol_points(256, 4, seed=7))
    assert not np.array_equal(x, sobol_points(256, 4, seed=8))
    # A longer run of the same sequence starts with the shorter one (resumable designs).
    np.testing.assert_array_equal(sobol_points(300, 4, seed=7)[:256], x)


def test_parse_ranges_keeps_the_order_and_the_values():
    ranges = parse_ranges(" phi=2:10, beta=0.1:0.4,theta0=1.9:2.4")
    assert ranges == (Range("phi", 2.0, 10.0), Range("beta", 0.1, 0.4), Range("theta0", 1.9, 2.4))
    assert ranges[0].centre == 6.0
    assert parse_ranges("lambda_plus=1.2:1.8")[0].name == "lambda_plus"


@pytest.mark.parametrize("text, words", [
    ("foo=1:2", "unknown parameter 'foo'"),
    ("phi=5:5", "LO < HI"),
    ("phi=10:2", "LO < HI"),
    ("beta=0:0.4", "beta must be > 0, got 0"),
    ("beta=-0.1:0.4", "beta must be > 0"),
    ("x0=0.2:1", "0 < x0 < 1"),
    ("theta0=1:4", "0 < theta0 <= pi"),
    ("lambda_plus=0:1", "lambda_plus must be > 0"),
    ("phi=2-10", "is not NAME=LO:HI"),
    ("phi=a:3", "not a number"),
    ("phi=1:nan", "must be finite"),
    ("phi=1:2,phi=3:4", "varied twice"),
    ("", "at least one"),
])
def test_bad_ranges_are_one_line_errors(text, words):
    with pytest.raises(aj.ParameterError, match=None) as err:
        parse_ranges(text)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_ranges_are_checked_against_the_base_set():
    # theta0 up to pi is physical; the base set's formulation is kept.
    parse_ranges("theta0=2:3.14159", aj.AntherParams.lily(formulation="offset"))


@pytest.mark.parametrize("samples", [0, -3, 2.5, True])
def test_samples_must_be_a_positive_integer(samples):
    with pytest.raises(aj.ParameterError, match="samples must be a positive integer"):
        check_samples(samples, "sobol", 2)


def test_grid_takes_the_largest_full_grid_with_exact_ends():
    ranges = parse_ranges("phi=2:10,beta=0.1:0.4")
    x = sample_design(ranges, 30, "grid")
    assert x.shape == (25, 2)
    assert set(x[:, 0]) == set(np.linspace(2, 10, 5)) and x[:, 1].max() == 0.4
    with pytest.raises(aj.ParameterError, match="needs samples >= 4"):
        check_samples(3, "grid", 2)
    with pytest.raises(aj.ParameterError, match="design must be one of"):
        check_samples(8, "latin", 2)


@pytest.mark.parametrize("kind", ["sobol", "random"])
def test_designs_stay_in_the_box(kind):
    ranges = parse_ranges("phi=2:10,x0=0.2:0.4")
    x = sample_design(ranges, 64, kind, seed=3)
    assert x.shape == (64, 2)
    assert (x[:, 0] >= 2).all() and (x[:, 0] < 10).all() and (x[:, 1] >= 0.2).all()
    np.testing.assert_array_equal(x, sample_design(ranges, 64, kind, seed=3))


def test_packed_rows_replace_the_varied_columns():
    base = aj.AntherParams.mutant()
    ranges = parse_ranges("phi=2:10,lambda_plus=1:2")
    pmat = packed_rows(base, ranges, np.array([[3.0, 1.5], [4.0, 1.7]]), lambda_plus=9.0)
    ref = np.asarray(base.to_vector(9.0))
    assert pmat.shape == (2, len(VARIABLES))
    np.testing.assert_array_equal(pmat[:, VARIABLES.index("phi")], [3.0, 4.0])
    np.testing.assert_array_equal(pmat[:, -1], [1.5, 1.7])
    np.testing.assert_array_equal(pmat[0, [0, 1, 3, 4, 5, 6]], ref[[0, 1, 3, 4, 5, 6]])


def test_the_hydration_rules():
    plain = parse_ranges("phi=2:10")
    wet = parse_ranges("lambda_plus=1.2:1.8")
    assert check_hydration("fold", "transitions", plain, None) is None
    assert check_hydration("contact_force", "equilibrium", plain, 1.6) == 1.6
    assert check_hydration("contact_force", "equilibrium", wet, None) is None
    for kind, ranges, lam, words in [
        ("transitions", plain, 1.6, "hydration itself"),
        ("opening", wet, None, "hydration itself"),
        ("equilibrium", plain, None, "needs --lambda-plus"),
        ("equilibrium", wet, 1.6, "either in --vary or"),
        ("equilibrium", plain, -1.0, "lambda_plus must be finite and > 0"),
    ]:
        with pytest.raises(aj.ParameterError, match=words):
            check_hydration("q", kind, ranges, lam)
