"""The shape library: screening the cases before fitting them."""

import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.library import N_LIBRARY, library_lambdas

L0 = 2000.0
CASES = ("II", "III")


def test_screen_skips_the_wrong_case_and_agrees_with_fitting_all(lily, lily_transitions):
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, noise_um=2.0, rotation=0.4, seed=11,
                                  transitions=lily_transitions)
    screened = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False)
    full = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False, screen=None)
    by_case = {c["case"]: c for c in screened.candidates}
    # The open arc cannot make a closed outline: screened out on the shape library.
    assert by_case["III"].get("screened") and by_case["III"]["scan_rms"] > 2 * by_case["II"]["scan_rms"]
    assert "screened out" in repr(screened)
    assert all(not c.get("screened") for c in full.candidates)
    assert screened.case == full.case == "II"
    assert screened.values["lambda_plus"] == pytest.approx(full.values["lambda_plus"], abs=1e-6)


def test_library_spans_each_case_region(lily_transitions):
    tr = lily_transitions
    lam_ii = library_lambdas(2, tr, None)
    assert len(lam_ii) == N_LIBRARY
    assert float(tr.opening) < lam_ii.min() and lam_ii.max() < float(tr.fold)
    lam_iii = library_lambdas(3, tr, None)
    assert lam_iii.max() < float(tr.opening)
    np.testing.assert_array_equal(library_lambdas(1, tr, 1.7), [1.7])


def test_placements_in_fixed_batches_are_the_placements_of_each_curve():
    # Arcs of several curvatures, placed in batches of PLACEMENT_BATCH (padded): the same
    # costs and placements as one call per curve, and one compiled shape for every count.
    from antherjax.fit.geometry import place_on_curves, rotate
    from antherjax.fit.library import PLACEMENT_BATCH, placements

    s = np.linspace(0.0, 1.0, 41)
    kappas = np.linspace(0.5, 4.0, PLACEMENT_BATCH + 3)
    curves = np.stack([np.stack([np.sin(k * s) / k, (1 - np.cos(k * s)) / k], -1)
                       for k in kappas])
    rng = np.random.default_rng(0)
    data = rotate(curves[7, ::2] - curves[7, ::2].mean(0), 0.3) + 1e-3 * rng.normal(size=(21, 2))
    data = np.concatenate([data, np.zeros((11, 2))])  # padding, weight 0
    w = np.concatenate([np.ones(21), np.zeros(11)])
    order = np.bool_(False)
    cost, rot, t = placements(data, w, curves, order)
    assert cost.shape == (len(kappas),) and t.shape == (len(kappas), 2)
    for i in (0, 7, PLACEMENT_BATCH, len(kappas) - 1):
        one = [np.asarray(a)[0] for a in place_on_curves(data, w, curves[i:i + 1], order)]
        np.testing.assert_allclose([cost[i], rot[i], *t[i]], [one[0], one[1], *one[2]],
                                   rtol=1e-12, atol=1e-14)
    assert np.argmin(cost) == 7
