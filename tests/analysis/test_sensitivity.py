import json
import sys

import numpy as np
import pytest
from helpers import central_difference

import antherjax as aj
from antherjax.analysis.design import parse_ranges
from antherjax.analysis.sensitivity import gradients, require_salib, sensitivity

RANGES = parse_ranges("phi=2:10,beta=0.1:0.4,theta0=1.9:2.4")
BASE = aj.AntherParams.lily()
POINTS = np.array([[5.0, 0.2, 2.0], [8.5, 0.33, 2.3]])


@pytest.fixture(scope="module")
def opening_study():
    return sensitivity(BASE, RANGES, "opening", samples=64, seed=0, chunk=8)


def test_gradient_of_the_opening_matches_finite_differences():
    values, grads, ok = gradients(BASE, RANGES, POINTS, "opening")
    assert ok.all()

    def opening(v):
        p = aj.AntherParams(phi=v[0], beta=v[1], theta0=v[2])
        return aj.sweep(p, quantity="opening", batch_size=8)["opening"][0]

    for i, point in enumerate(POINTS):
        assert values[i] == pytest.approx(opening(point), abs=1e-12)
        fd = central_difference(opening, point, 1e-5 * point)
        np.testing.assert_allclose(grads[i], fd, rtol=1e-6, atol=1e-8)


@pytest.mark.slow
def test_gradients_of_the_fold_and_a_contact_force_match_finite_differences():
    point = POINTS[:1]
    _, grads, ok = gradients(BASE, RANGES, point, "fold")
    assert ok.all()

    def fold(v):
        return float(aj.transitions(aj.AntherParams(phi=v[0], beta=v[1], theta0=v[2])).fold)

    fd = central_difference(fold, point[0], 1e-5 * point[0])
    np.testing.assert_allclose(grads[0], fd, rtol=1e-5, atol=1e-7)

    _, grads, ok = gradients(BASE, RANGES, point, "contact_force", lambda_plus=1.6)
    assert ok.all()

    def force(v):
        p = aj.AntherParams(phi=v[0], beta=v[1], theta0=v[2])
        return float(aj.equilibrium(p, 1.6).contact_force)

    fd = central_difference(force, point[0], 1e-6 * point[0])
    np.testing.assert_allclose(grads[0], fd, rtol=1e-5, atol=1e-7)


def test_sobol_indices_dgsm_and_elasticities_of_the_opening(opening_study):
    res = opening_study
    assert res.evaluations == 64 * 5 and res.dgsm_samples == 16
    for n in ("phi", "beta", "theta0"):
        assert -0.2 < res.S1[n] < 1.2 and res.S1_conf[n] > 0 and res.ST_conf[n] >= 0
        assert res.dgsm[n] > 0
        # DGSM bounds the total index (for uniform inputs), up to the estimators' noise.
        assert res.dgsm_bound[n] >= res.ST[n] - 3 * res.ST_conf[n]
        assert res.elasticity[n] == pytest.approx(res.centre[n] * res.derivative[n])
    # Over these ranges Φ explains most of the variance; θ0 has the larger local effect.
    assert max(res.ST, key=res.ST.get) == "phi"
    assert abs(res.elasticity["theta0"]) > abs(res.elasticity["phi"])
    assert res.elasticity["phi"] < 0  # a larger Φ opens the anther earlier (lower λ0⁺)


def test_the_summary_says_which_measure_says_what(opening_study):
    lines = opening_study.summary()
    text = "\n".join(lines)
    assert lines[0].startswith("opening over Φ ∈ [2, 10], β ∈ [0.1, 0.4], θ0 ∈ [1.9, 2.4]")
    phi = next(line for line in lines if "10 % larger Φ" in line)
    assert "(6.6 instead of 6) opens the anther at a λ0⁺ lower by" in phi
    step = -0.1 * opening_study.elasticity["phi"]
    assert f"lower by {step:.3g}" in phi
    assert "Share of the variance over these ranges (Sobol')" in text
    assert "The measures disagree on the leader: θ0" in text


def test_json_layout(opening_study):
    data = json.loads(json.dumps(opening_study.to_dict()))
    assert set(data["indices"]) == {"phi", "beta", "theta0"}
    assert {"S1", "S1_conf", "ST", "ST_conf", "dgsm"} <= set(data["indices"]["phi"])
    assert data["ranges"] == {"phi": [2.0, 10.0], "beta": [0.1, 0.4], "theta0": [1.9, 2.4]}
    assert data["quantity"] == "opening" and data["samples"] == 64 and data["summary"]


def test_bad_input_fails_before_any_work():
    with pytest.raises(aj.ParameterError, match="quantity must be one of"):
        sensitivity(BASE, RANGES, "everything", samples=8)
    with pytest.raises(aj.ParameterError, match="samples must be a positive integer"):
        sensitivity(BASE, RANGES, "opening", samples=0)
    with pytest.raises(aj.ParameterError, match="needs --lambda-plus"):
        sensitivity(BASE, RANGES, "contact_force", samples=8)
    with pytest.raises(aj.ParameterError, match="hydration itself"):
        sensitivity(BASE, RANGES, "fold", samples=8, lambda_plus=1.6)


def test_a_missing_salib_is_one_line(monkeypatch):
    for name in ("SALib", "SALib.sample", "SALib.analyze", "SALib.sample.sobol",
                 "SALib.analyze.sobol"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(aj.AntherError, match=r"need SALib: pip install 'antherjax\[sensitivity\]'"):
        require_salib()


def test_an_undefined_quantity_names_where():
    # Wide locules (x0 near 1) never close: no opening anywhere near there.
    wide = parse_ranges("x0=0.3:0.97")
    words = r"opening is undefined .* for \d+ of 24 parameter sets, e.g. x0="
    with pytest.raises(aj.ConvergenceError, match=words):
        sensitivity(BASE, wide, "opening", samples=8, chunk=8)


@pytest.mark.slow
def test_an_equilibrium_output_notes_the_jumps_between_cases():
    # At λ0⁺ = 1.6 the wall is in case II for small Φ and in case I for large Φ.
    res = sensitivity(BASE, "phi=4:8", "contact_force", samples=8, lambda_plus=1.6)
    assert res.cases == (1, 2) and res.lambda_plus == 1.6
    assert res.to_dict()["cases"] == ["I", "II"]
    assert any("jumps between them" in line for line in res.summary())
