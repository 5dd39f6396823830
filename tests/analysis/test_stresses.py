"""The science of the supplementary figures: S4 (stresses/strains of Fig. 2) and S5 (opening
against L0*). The figures themselves: tests/plots/test_supplementary.py."""

import math

import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis import stresses as sup


@pytest.fixture(scope="module")
def stresses(lily, lily_transitions):
    """Wall stresses of the wild type along the dehydration path, one per case."""
    out = {}
    for lam in (1.9, 1.6, 1.1):
        eq = aj.equilibrium(lily, lam, path="dehydration", transitions=lily_transitions)
        out[eq.case] = (eq, sup.wall_stresses(eq, 201))
    assert set(out) == {"I", "II", "III"}
    return out


@pytest.mark.parametrize("case", ["I", "II", "III"])
def test_layer_forces_sum_to_the_resultant(stresses, lily, case):
    _, w = stresses[case]
    np.testing.assert_allclose(w.endothecial_tension + w.epidermal_tension, w.tension,
                               atol=1e-9)
    # Thin formulation: both layers have the same stretch.
    np.testing.assert_array_equal(w.epidermal_stretch, w.stretch)
    np.testing.assert_allclose(w.epidermal_strain, w.stretch / w.lambda_plus - 1.0, rtol=1e-14)
    np.testing.assert_allclose(w.endothecial_tension,
                               float(lily.alpha) * (w.stretch - float(lily.lambda_minus)),
                               rtol=1e-14)


def test_case_iii_is_force_and_moment_free(stresses, lily):
    _, w = stresses["III"]
    assert np.all(w.tension == 0.0) and np.all(w.moment == 0.0)
    # Free arc: uniform stretch λ_f and equal-and-opposite layer forces set by the mismatch,
    # T⁻ = αβ(λ0⁺ − λ0⁻)/(1 + β) (here 1000·0.2·0.1/1.2 = 16.67, tensile).
    a, b, lm, lp = 1000.0, 0.2, 1.0, 1.1
    np.testing.assert_allclose(w.stretch, (lm + b * lp) / (1 + b), rtol=1e-14)
    np.testing.assert_allclose(w.endothecial_tension, a * b * (lp - lm) / (1 + b), rtol=1e-10)
    np.testing.assert_allclose(w.epidermal_tension, -w.endothecial_tension, rtol=1e-10)


def test_case_ii_tension_is_contact_force_along_the_tangent(stresses):
    eq, w = stresses["II"]
    shape = eq.shape(201)
    force = float(eq.contact_force)
    # MODEL.md §5 reference state at λ0⁺ = 1.6.
    assert force == pytest.approx(1.6877, abs=1e-4)
    assert w.moment[0] == pytest.approx(-1.4087, abs=1e-4)
    np.testing.assert_allclose(w.tension, force * np.cos(np.asarray(shape.theta)), atol=1e-12)
    assert abs(w.moment[-1]) < 1e-8  # m(1) = 0: the tips touch without a moment
    # The contact force modulates the endothecial tension only by F cosθ/(1+β).
    spread = np.ptp(w.endothecial_tension)
    assert 0.0 < spread <= 2 * force / 1.2 + 1e-9


def test_case_i_tail_beyond_contact_is_unloaded(stresses):
    eq, w = stresses["I"]
    sc = float(eq.contact_s)
    assert 0.0 < sc < 1.0
    tail = w.s > sc + 1e-9
    assert tail.any()
    assert np.all(w.tension[tail] == 0.0) and np.all(w.moment[tail] == 0.0)
    head = w.s < sc
    # The moment falls to zero at the contact point (MODEL.md §3: m(s_c) = 0, θ(s_c) = 3π/2)
    # from a positive maximum in the loaded part.
    tip = np.asarray(eq.tip)
    assert abs(tip[0]) < 1e-8 and abs(tip[3]) < 1e-8 and tip[2] == pytest.approx(1.5 * math.pi)
    s1, s2 = w.s[head][-2:]
    m1, m2 = w.moment[head][-2:]
    assert abs(m2 + (m2 - m1) / (s2 - s1) * (sc - s2)) < 1e-3  # linear extrapolation to s_c
    assert w.moment[head].max() > 1.0


def test_k_choice_recovers_fig2_groups():
    assert sup.LILY_K_MINUS == pytest.approx(500.0)
    assert sup.LILY_K_PLUS == pytest.approx(100.0)
    p = sup.physical_params(2e-3)
    assert float(p.alpha) == pytest.approx(1000.0, rel=1e-12)
    assert float(p.beta) == pytest.approx(0.2, rel=1e-12)
    assert float(p.phi) == pytest.approx(5.0, rel=1e-12)
    assert float(p.x0) == pytest.approx(0.335, rel=1e-12)  # 0.67/2, not Fig. 2's 1/3


def test_opening_at_2mm_is_the_lily_opening(lily_transitions):
    res = sup.opening_vs_length([2e-3], x0_m=2e-3 / 3)
    assert res.converged.all()
    assert abs(res.opening[0] - float(lily_transitions.opening)) < 1e-6
    # With Table 1's x0* = 0.67 mm (x0 = 0.335) the threshold barely moves.
    res = sup.opening_vs_length([2e-3])
    assert abs(res.opening[0] - float(lily_transitions.opening)) < 2e-3


def test_shorter_walls_open_with_less_dehydration():
    L0 = np.array([1.2e-3, 1.5e-3, 2e-3, 3e-3])
    res = sup.opening_vs_length(L0)
    assert res.converged.all()
    # Paper (Fig. S5): smaller L0* opens at larger λ0⁺.
    assert np.all(np.diff(res.opening) < 0)
    assert res.opening[0] > 1.8 and res.opening[-1] < 1.25
    # Closed window stays ordered at every length.
    assert np.all(res.opening < res.snap_through)
    # Table 2 groups at fixed dimensional properties.
    r = L0 / 2e-3
    np.testing.assert_allclose(res.alpha, 1000.0 * r**2, rtol=1e-12)
    np.testing.assert_allclose(res.phi, 5.0 * r, rtol=1e-12)
    np.testing.assert_allclose(res.x0, 0.335 / r, rtol=1e-12)
    np.testing.assert_allclose(res.beta, 0.2, rtol=1e-12)


def test_too_short_walls_are_skipped_with_a_warning():
    L_min = sup.min_closing_length()
    assert 1.0e-3 < L_min < 1.02e-3
    with pytest.warns(RuntimeWarning, match="skipped L0"):
        res = sup.opening_vs_length([0.995 * L_min, 1.01 * L_min])
    assert res.converged.tolist() == [False, True]
    assert math.isnan(res.opening[0]) and res.opening[1] > 2.0
    assert res.alpha[0] > 0  # groups are still reported for skipped lengths
    with pytest.raises(aj.ParameterError):
        sup.opening_vs_length([0.6e-3])  # L0* < x0*: x0 would exceed 1
