"""Profile Gauss–Newton fits of outlines sharing Φ (and the optax stochastic phase)."""

import numpy as np
import optax
import pytest

import antherjax as aj
from antherjax.fit.shared import fit_shared

L0 = 2000.0
LAMS = (1.25, 1.35, 1.5, 1.6)  # open (III) and closed (II) walls of one anther


@pytest.fixture(scope="module")
def outlines(lily):
    tr = aj.transitions(lily)
    rng = np.random.default_rng(4)
    return [aj.synthetic_outline(lily, lam, L0, n=50, noise_um=2.0,
                                 rotation=float(rng.uniform(-3, 3)), seed=20 + i,
                                 transitions=tr)[0] for i, lam in enumerate(LAMS)]


@pytest.fixture(scope="module")
def shared_fit(lily, outlines):
    # Start 20 % off the true Φ = 5.
    return fit_shared(outlines, L0, lily.replace(phi=4.0), cases=("II", "III"))


@pytest.mark.slow
def test_shared_phi_is_recovered_with_an_error_bar(shared_fit):
    res = shared_fit
    assert res.converged and res.cases == ("III", "III", "II", "II")
    se = res.stderr["phi"]
    assert se is not None and 0.01 < se < 2.0
    assert abs(res.values["phi"] - 5.0) < 3 * se
    for i, lam in enumerate(LAMS):
        assert abs(res.values[f"lambda_plus[{i}]"] - lam) < 3 * res.stderr[f"lambda_plus[{i}]"]
    # The per-outline error bars include the shared parameter's: wider than fixed-Φ fits.
    for i, ind in enumerate(res.individual):
        assert res.stderr[f"lambda_plus[{i}]"] > ind.stderr["lambda_plus"]
    assert all(r < 4.0 for r in res.rms_um)


def test_profile_misfit_is_lower_than_at_the_start_and_the_truth(lily, outlines, shared_fit):
    def total(phi):
        fits = aj.fit_outlines(outlines, L0, lily.replace(phi=phi), cases=("II", "III"),
                               check_stability=False)
        return sum(f.rms_um**2 * f.n_points for f in fits)

    best = sum(r**2 * 50 for r in shared_fit.rms_um)
    assert best <= total(4.0) and best <= total(5.0) * (1 + 1e-3)


def test_stochastic_phase_reaches_the_same_optimum(lily, outlines, shared_fit):
    res = fit_shared(outlines, L0, lily.replace(phi=4.0), cases=("II", "III"),
                     optimizer=optax.adam(0.05), batch_size=2, epochs=2)
    assert res.converged
    assert abs(res.values["phi"] - shared_fit.values["phi"]) < shared_fit.stderr["phi"]


def test_bad_arguments(lily, outlines):
    with pytest.raises(aj.ParameterError, match="both shared and per-outline"):
        fit_shared(outlines, L0, lily, shared="phi", per_outline="phi")
    with pytest.raises(aj.ParameterError, match="batch_size"):
        fit_shared(outlines, L0, lily, batch_size=0)
