"""Weight-lifting check: D* from the load that keeps the locule closed (MODEL.md §4)."""

import json

import pytest

import antherjax as aj
from antherjax.cli import main


@pytest.fixture(scope="module")
def lily_stiffness():
    return aj.stiffness_from_load(0.01, aj.AntherParams.lily())


def test_lily_value_is_of_the_papers_order(lily_stiffness):
    res = lily_stiffness
    # Paper: D* ≈ 2e-6 Pa m^3 (weight-lifting and theory); same order of magnitude here.
    assert 5e-7 < res.D < 5e-6
    assert res.contact_force < 0  # the tips must be pulled together below the opening
    assert res.lambda_plus == 1.0 and res.lambda_plus < res.opening
    assert "Notes S2" in res.assumptions


def test_scaling_with_load_and_geometry(lily_stiffness):
    base = lily_stiffness.D
    assert aj.stiffness_from_load(0.02).D == pytest.approx(2 * base, rel=1e-12)
    assert aj.stiffness_from_load(0.01, anther_length_m=2e-2).D == pytest.approx(base / 2, rel=1e-12)
    assert aj.stiffness_from_load(0.01, L0_m=4e-3).D == pytest.approx(4 * base, rel=1e-12)


def test_implied_extensional_stiffnesses(lily_stiffness):
    imp = lily_stiffness.implied
    # Lily: Φ = αβh/L0 holds with Table 1's h* = 0.05 mm, so α is reproduced exactly.
    assert imp["alpha_implied"] == pytest.approx(1000.0, rel=1e-9)
    assert imp["h_consistent"] is True
    assert imp["k_minus_N_per_m"] == pytest.approx(imp["k_plus_N_per_m"] / 0.2)


def test_hydration_above_opening_is_rejected():
    with pytest.raises(aj.ParameterError, match="not below the opening"):
        aj.stiffness_from_load(0.01, lambda_plus=1.6)
    with pytest.raises(aj.ParameterError, match="load_N must be a positive"):
        aj.stiffness_from_load(-1.0)


def test_cli_stiffness_json(capsys):
    code = main(["stiffness", "--load", "0.01", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and {"D", "assumptions"} <= set(data)
    assert 5e-7 < data["D"] < 5e-6
