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
