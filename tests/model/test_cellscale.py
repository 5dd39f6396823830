"""Cell-scale mechanics: helix limits against textbook results, calibration, gradients."""

import math

import jax
import numpy as np
import pytest

import antherjax as aj
from antherjax.model import cellscale as cs
from antherjax.model.cellscale import CellScale

E, NU, A, R = 10e9, 0.3, 8e-6, 50e-6


def _rigidities():
    # Independent of the module: textbook section properties.
    inertia = math.pi * A**4 / 4.0
    shear = E / (2.0 * (1.0 + NU))
    polar = math.pi * A**4 / 2.0
    return E * inertia, shear * polar, E * math.pi * A**2, shear


def test_fibre_rigidities_are_the_textbook_ones():
    B, C, EA, _ = _rigidities()
    got = cs.fibre_rigidities(E, NU, A)
    np.testing.assert_allclose(got, (B, C, EA), rtol=1e-14)


def test_close_coiled_spring_rate_is_wahls_formula():
    # Spring of n turns, wire diameter d = 2a, coil diameter D = 2R: k = G d^4 / (8 D^3 n).
    psi, n = 1e-3, 12.0
    _, _, _, G = _rigidities()
    height = 2.0 * math.pi * R * n * math.tan(psi)  # n turns of pitch 2 pi R tan(psi)
    k_ext, _ = cs.helix_stiffness(E, NU, A, R, psi)
    rate = float(k_ext) / height  # force per axial extension
    wahl = G * (2 * A) ** 4 / (8.0 * (2 * R) ** 3 * n)
    assert rate == pytest.approx(wahl, rel=1e-5)


def test_close_coiled_bending_is_timoshenkos():
    # Flexural rigidity of a close-coiled spring: 2EI/(2+nu) * pitch/(2 pi R).
    psi = 1e-3
    _, k_bend = cs.helix_stiffness(E, NU, A, R, psi)
    EI = E * math.pi * A**4 / 4.0
    pitch = 2.0 * math.pi * R * math.tan(psi)
    assert float(k_bend) == pytest.approx(2.0 * EI / (2.0 + NU) * pitch / (2 * math.pi * R),
                                          rel=1e-5)


def test_vanishing_pitch_softens_like_sin_psi():
    _, C, _, _ = _rigidities()
    small = np.array([1e-2, 1e-3, 1e-4])
    k_ext, k_bend = cs.helix_stiffness(E, NU, A, R, small)
    # K_ext / sin(psi) -> C / R^2 (the classical spring), K_ext -> 0.
    np.testing.assert_allclose(np.asarray(k_ext) / np.sin(small), C / R**2, rtol=2e-3)
    assert float(k_ext[-1] / k_ext[0]) == pytest.approx(math.sin(1e-4) / math.sin(1e-2), rel=1e-3)
    assert np.all(np.diff(np.asarray(k_bend)) < 0)


def test_straight_fibre_limits():
    B, _, EA, _ = _rigidities()
    k_ext, k_bend = cs.helix_stiffness(E, NU, A, R, math.pi / 2)
    # psi = 90 deg: a straight fibre loaded on an axis at distance R is an eccentric strut,
    # delta / L = P/EA + P R^2 / B, and bends about its own centroid under a couple.
    assert float(k_ext) == pytest.approx(1.0 / (1.0 / EA + R**2 / B), rel=1e-12)
    assert float(k_bend) == pytest.approx(B, rel=1e-12)
    # Loaded through its own centroid (R -> 0) it is a plain bar: EA.
    k_bar, _ = cs.helix_stiffness(E, NU, A, 1e-12, math.pi / 2)
    assert float(k_bar) == pytest.approx(EA, rel=1e-9)


def test_no_thickening_leaves_the_walls():
    cell = CellScale.lily(fibres_per_length=0.0)
    k_minus, D = cell.endothecium()
    Ew, tw, h = 100e6, 0.2e-6, 0.05e-3
    # Two periclinal walls at +-h: sandwich stiffness plus their own (tiny) bending.
    assert float(k_minus) == pytest.approx(2 * Ew * tw, rel=1e-12)
    assert float(D) == pytest.approx(2 * Ew * tw * h**2 + 2 * Ew * tw**3 / 12, rel=1e-12)
    # Same for thickening f = 0.
    k0, D0 = CellScale.lily(thickening=0.0).endothecium()
    assert (float(k0), float(D0)) == pytest.approx((float(k_minus), float(D)), rel=1e-12)
    # Wall-only alpha is (L0/h)^2 up to the walls' own bending.
    alpha = float(cell.to_params().alpha)
    assert alpha == pytest.approx((2e-3 / h) ** 2 / (1 + tw**2 / (12 * h**2)), rel=1e-12)


def test_helix_alpha_is_of_order_L0_over_R_squared():
    # Fibres alone, slender (a << R): alpha R^2 / L0^2 = [(1+nu)c^2 + 1 + s^2] / (2[(1+nu)c^2 + s^2])
    # between (2+nu)/(2(1+nu)) (close coil) and 1 (straight).
    L0 = 2e-3
    for psi in (1e-3, 0.3, math.pi / 4, 1.2, math.pi / 2):
        cell = CellScale.lily(pitch_angle=psi, wall_thickness=0.0, fibre_radius=1e-7)
        s2, c2 = math.sin(psi) ** 2, math.cos(psi) ** 2
        ratio = ((1 + NU) * c2 + 1 + s2) / (2 * ((1 + NU) * c2 + s2))
        alpha = float(cell.to_params().alpha)
        assert alpha * R**2 / L0**2 == pytest.approx(ratio, rel=1e-4)
        assert (2 + NU) / (2 * (1 + NU)) - 1e-4 <= alpha * R**2 / L0**2 <= 1 + 1e-4


def test_lily_calibration_reproduces_table_1_and_2():
    cell = CellScale.lily()
    phys = cell.physical()
    p = cell.to_params()
    # MODEL.md Table 1: D* = 2e-6 Pa m^3; Table 2 / Fig. 2: Phi = 5 (the controlling group).
    assert float(phys["D"]) == pytest.approx(2e-6, rel=0.02)
    assert float(p.phi) == pytest.approx(5.0, rel=0.02)
    # alpha is set by geometry, ~ (L0/h)^2 = 1600 (paper's estimate 1000: same order).
    assert 0.88 * 1600 < float(p.alpha) < 1600
    # Phi = alpha beta h/L0 (Table 2).
    assert float(p.phi) == pytest.approx(float(p.alpha * p.beta) * 0.05 / 2.0, rel=1e-12)
    assert float(p.x0) == pytest.approx(1 / 3) and float(p.theta0) == pytest.approx(2 * math.pi / 3)


def test_thickening_scales_both_stiffnesses_without_walls():
    cell = CellScale.lily(wall_thickness=0.0)
    half = cell.replace(thickening=0.5)
    p, q = cell.to_params(), half.to_params()
    # The paper: reduced thickening lowers k- and D by the same factor -> beta, Phi doubled.
    assert float(q.alpha) == pytest.approx(float(p.alpha), rel=1e-12)
    assert float(q.beta) == pytest.approx(2 * float(p.beta), rel=1e-12)
    assert float(q.phi) == pytest.approx(2 * float(p.phi), rel=1e-12)
    # Epidermal stiffening S = 2 does the same to beta and Phi.
    r = cell.replace(epidermal_stiffening=2.0).to_params()
    assert (float(r.beta), float(r.phi)) == pytest.approx((float(q.beta), float(q.phi)), rel=1e-12)


def test_epidermal_force_balance_and_turgor_inverse():
    cell = CellScale.lily(wall_rest_stretch=0.9)
    Ee, te, rc, lw = 100e6, 0.5e-6, 50e-6, 0.9
    P = 0.4e6
    lam0 = float(cell.lambda_plus(P))
    k_plus = float(cell.k_plus())
    for lam in (0.8, 1.0, 1.37):
        # Cut through one cell: two walls of tension T, turgor over the diameter 2 r_c.
        T = Ee * te * (lam / lw - 1.0)
        N = 2 * T - 2 * P * rc
        assert N == pytest.approx(k_plus * (lam - lam0), rel=1e-12, abs=1e-9)
    # Linear in P; zero turgor rests at the wall's own length; inverse round trip.
    assert float(cell.lambda_plus(0.0)) == pytest.approx(lw)
    assert float(cell.lambda_plus(2 * P)) - lw == pytest.approx(2 * (lam0 - lw), rel=1e-12)
    assert float(cell.turgor(lam0)) == pytest.approx(P, rel=1e-12)
    # Lily defaults: P = (lambda0+ - 1) MPa, so the normal range 1.3-1.9 is 0.3-0.9 MPa.
    assert float(CellScale.lily().turgor(1.3)) == pytest.approx(0.3e6, rel=1e-12)
    assert float(CellScale.lily(epidermal_stiffening=3.0).turgor(1.9)) == pytest.approx(0.9e6)


def test_gradients_match_analytic_and_finite_differences():
    cell = CellScale.lily()

    def D(c):
        return c.endothecium()[1]

    g = jax.grad(D)(cell)
    k_ext, k_bend = cs.helix_stiffness(E, NU, A, R, math.pi / 3)
    # D_fibres = n_f K_bend with K_bend proportional to a^4 -> dD/da = 4 D_fibres / a.
    assert float(g.fibre_radius) == pytest.approx(4 * 7e4 * float(k_bend) / A, rel=1e-10)
    assert float(g.thickening) == pytest.approx(7e4 * float(k_bend), rel=1e-10)

    def alpha(psi):
        return cell.replace(pitch_angle=psi).to_params().alpha

    psi, step = math.pi / 3, 1e-5
    fd = (float(alpha(psi + step)) - float(alpha(psi - step))) / (2 * step)
    assert float(jax.grad(alpha)(psi)) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("fibre_modulus", -1e9, "fibre_modulus must be > 0"),
        ("wall_modulus", 0.0, "wall_modulus must be > 0"),
        ("pitch_angle", 0.0, "0 < psi <= pi/2"),
        ("pitch_angle", 2.0, "0 < psi <= pi/2"),
        ("fibre_poisson", 0.6, "-1 < nu <= 0.5"),
        ("fibre_poisson", -1.0, "-1 < nu <= 0.5"),
        ("thickening", -0.1, "thickening must be >= 0"),
        ("epidermal_stiffening", 0.0, "epidermal_stiffening must be > 0"),
        ("fibre_radius", float("nan"), "fibre_radius must be finite"),
        ("x0", 3e-3, "x0 must be smaller than L0"),
    ],
)
def test_bad_values_raise_one_line(field, value, words):
    with pytest.raises(aj.ParameterError) as info:
        CellScale.lily(**{field: value})
    assert words in str(info.value) and "\n" not in str(info.value)


def test_traced_values_are_not_validated():
    # Inside jax.grad the constructor must not inspect values.
    g = jax.grad(lambda nu: CellScale(fibre_poisson=nu).to_params().alpha)(0.3)
    assert np.isfinite(float(g)) and float(g) != 0.0
