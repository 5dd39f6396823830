"""antherjax against independent SciPy peers (tests/peers.py shares no code with the solvers).

Peers: solve_ivp (DOP853) + fsolve shooting, solve_bvp collocation, and the α → ∞ elastica
in closed form (incomplete elliptic integrals). antherjax solves to a Newton tolerance of
1e-10 with dopri5 at rtol = atol = 1e-11; the worst measured disagreement is 6e-10, so 1e-8
relative is a meaningful bar (a wrong equation or boundary condition moves these numbers at
O(1e-2) or more).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.transitions import transitions  # = aj.transitions

import peers

REL = 1e-8  # m0, F, s_c, y_symmetry
SHAPE_ABS = 1e-6  # x(s), y(s) against solve_bvp's collocation polynomial

# λ0⁺, path, rough independent guess (m0, F) for the peers (not taken from antherjax).
CASE_II = [
    (1.45, "dehydration", (-0.3, 0.4)),
    (1.6, "dehydration", (-1.2, 1.4)),
    (1.75, "rehydration", (-2.3, 3.0)),
]
CASE_I = [(1.8, (-2.0, 9.0, 0.8)), (1.9, (-1.5, 8.5, 0.7))]


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def wt():
    return aj.AntherParams.lily()


@pytest.fixture(scope="module")
def wt_tr(wt):
    return transitions(wt)


@pytest.fixture(scope="module")
def wt_dict():
    return peers.params()


def _solve(wt, wt_tr, lam, path):
    return aj.equilibrium(wt, lam, transitions=wt_tr, path=path)


def _close(a, b, rel=REL):
    return abs(float(a) - float(b)) <= rel * max(abs(float(b)), 1.0)


def _assert_close(eq_value, peer_value, what, rel=REL):
    assert _close(eq_value, peer_value, rel), (
        f"{what}: antherjax {float(eq_value):.12g} vs peer {float(peer_value):.12g} "
        f"(diff {float(eq_value) - float(peer_value):.3g})"
    )


# ----------------------------------------------------------------------------- case II
@pytest.mark.parametrize("lam,path,guess", CASE_II)
def test_case_ii_vs_shooting_and_bvp(wt, wt_tr, wt_dict, lam, path, guess):
    eq = _solve(wt, wt_tr, lam, path)
    assert eq.case == "II"
    shot = peers.shoot_case_ii(wt_dict, lam, guess)
    bvp = peers.bvp_case_ii(wt_dict, lam, guess)
    assert shot["success"] and np.max(np.abs(shot["residual"])) < 1e-12
    assert bvp["success"], bvp["message"]
    for peer, name in ((shot, "shooting"), (bvp, "solve_bvp")):
        _assert_close(eq.moment_base, peer["m0"], f"m0 at {lam} vs {name}")
        _assert_close(eq.contact_force, peer["F"], f"F at {lam} vs {name}")
        _assert_close(eq.y_symmetry, peer["y_symmetry"], f"y_symmetry at {lam} vs {name}")
    # the tip state too (θ(1) decides admissibility)
    np.testing.assert_allclose(np.asarray(eq.tip), shot["end"], rtol=0, atol=1e-7)
    # The wall's shape against the solve_bvp collocation solution.
    shape = eq.shape(101)
    s = np.asarray(shape.s)
    ref = bvp["sol"].sol(s)
    np.testing.assert_allclose(np.asarray(shape.x), ref[0], rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.y), ref[1], rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.theta), ref[2], rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.moment), ref[3], rtol=0, atol=SHAPE_ABS)


def test_rehydration_and_dehydration_differ_at_1_75(wt, wt_tr, wt_dict):
    """In the hysteresis window the dehydration path is in case I; the peer agrees with it."""
    eq = _solve(wt, wt_tr, 1.75, "dehydration")
    assert eq.case == "I"
    peer = peers.shoot_case_i(wt_dict, 1.75, (-2.2, 8.9, 0.86))
    assert peer["success"]
    _assert_close(eq.moment_base, peer["m0"], "m0 case I at 1.75")
    _assert_close(eq.contact_force, peer["F"], "F case I at 1.75")
    _assert_close(eq.contact_s, peer["s_c"], "s_c case I at 1.75")


# ----------------------------------------------------------------------------- case I
@pytest.mark.parametrize("lam,guess", CASE_I)
def test_case_i_vs_shooting_and_bvp(wt, wt_tr, wt_dict, lam, guess):
    eq = _solve(wt, wt_tr, lam, "dehydration")
    assert eq.case == "I"
    shot = peers.shoot_case_i(wt_dict, lam, guess)
    bvp = peers.bvp_case_i(wt_dict, lam, guess)
    assert shot["success"] and np.max(np.abs(shot["residual"])) < 1e-12
    assert bvp["success"], bvp["message"]
    for peer, name in ((shot, "shooting"), (bvp, "solve_bvp")):
        _assert_close(eq.moment_base, peer["m0"], f"m0 at {lam} vs {name}")
        _assert_close(eq.contact_force, peer["F"], f"F at {lam} vs {name}")
        _assert_close(eq.contact_s, peer["s_c"], f"s_c at {lam} vs {name}")
        _assert_close(eq.y_symmetry, peer["y_symmetry"], f"y_symmetry at {lam} vs {name}")
    # Shape: loaded part vs solve_bvp (τ = s/s_c), free tail vs the circular arc.
    shape = eq.shape(101)
    s = np.asarray(shape.s)
    sc = bvp["s_c"]
    head = s <= sc
    ref = bvp["sol"].sol(s[head] / sc)
    np.testing.assert_allclose(np.asarray(shape.x)[head], ref[0], rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.y)[head], ref[1], rtol=0, atol=SHAPE_ABS)
    lam_f, kappa_p = peers.free_wall(wt_dict, lam)
    xc, yc, thc, _ = shot["end"]
    ds = s[~head] - shot["s_c"]
    rate = lam_f * kappa_p  # θ' of the free arc; its radius is λ_f/θ' = 1/κ_p
    x_tail = xc + (np.sin(thc + rate * ds) - math.sin(thc)) / kappa_p
    y_tail = yc - (np.cos(thc + rate * ds) - math.cos(thc)) / kappa_p
    np.testing.assert_allclose(np.asarray(shape.x)[~head], x_tail, rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.y)[~head], y_tail, rtol=0, atol=SHAPE_ABS)
    np.testing.assert_allclose(np.asarray(shape.moment)[~head], 0.0, atol=0)


# ----------------------------------------------------------------------------- offset
def test_offset_formulation_case_ii_vs_peers():
    lam = 1.6
    eq = aj.equilibrium(aj.AntherParams.lily(formulation="offset"), lam)
    assert eq.case == "II"
    prm = peers.params(formulation="offset")
    shot = peers.shoot_case_ii(prm, lam, (-1.0, 1.2))
    bvp = peers.bvp_case_ii(prm, lam, (-1.0, 1.2))
    assert shot["success"] and bvp["success"]
    for peer, name in ((shot, "shooting"), (bvp, "solve_bvp")):
        _assert_close(eq.moment_base, peer["m0"], f"offset m0 vs {name}")
        _assert_close(eq.contact_force, peer["F"], f"offset F vs {name}")
        _assert_close(eq.y_symmetry, peer["y_symmetry"], f"offset y_symmetry vs {name}")
    # The formulation matters: the thin solution at the same point is far away.
    thin = peers.shoot_case_ii(peers.params(), lam, (-1.2, 1.4))
    assert abs(thin["F"] - shot["F"]) > 0.1


# ----------------------------------------------------------------------------- elastica
def test_elliptic_elastica_matches_stiff_shooting(wt_dict):
    """The closed-form solver on its own: against DOP853 shooting at α = 1e6 and 1e8, where
    the difference must be O(1/α) — shrinking ×100 from α = 1e6 to 1e8."""
    ela = peers.elastica_case_ii(wt_dict, 1.6)
    assert ela["success"] and np.max(np.abs(ela["residual"])) < 1e-13
    diffs = {}
    for alpha in (1e6, 1e8):
        shot = peers.shoot_case_ii(peers.params(alpha=alpha), 1.6, (-1.2, 1.4), rtol=1e-12)
        assert shot["success"]
        diffs[alpha] = np.array(
            [shot["m0"] - ela["m0"], shot["F"] - ela["F"], shot["y_symmetry"] - ela["y_symmetry"],
             shot["end"][2] - ela["theta1"]]
        )
    assert np.max(np.abs(diffs[1e8])) < 1e-7
    ratio = np.abs(diffs[1e6]) / np.abs(diffs[1e8])
    np.testing.assert_allclose(ratio, 100.0, rtol=0.02)


def test_antherjax_stiff_limit_vs_elastica(wt_dict):
    """antherjax at α = 1e8 (thin) against the α → ∞ elliptic-integral solution."""
    p = aj.AntherParams.lily(alpha=1e8)
    tr = transitions(p)  # same compiled function as the wild type's (α is traced)
    eq = aj.equilibrium(p, 1.6, transitions=tr)
    assert eq.case == "II"
    ela = peers.elastica_case_ii(wt_dict, 1.6)
    for key, value in (("m0", eq.moment_base), ("F", eq.contact_force),
                       ("y_symmetry", eq.y_symmetry), ("theta1", eq.tip[2])):
        _assert_close(value, ela[key], f"elastica {key}", rel=1e-6)
    # and it is genuinely a different solution from α = 1000 (O(1e-3) away)
    assert abs(ela["m0"] - (-1.4087)) > 1e-3


# ----------------------------------------------------------------------------- MODEL.md
def test_model_md_reference_values_at_1_6(wt, wt_tr):
    eq = _solve(wt, wt_tr, 1.6, "dehydration")
    assert eq.case == "II"
    assert round(float(eq.moment_base), 4) == -1.4087
    assert round(float(eq.contact_force), 4) == 1.6877


def test_model_md_reference_transitions(wt_tr):
    assert round(float(wt_tr.opening), 4) == 1.4003
    assert round(float(wt_tr.snap_through), 4) == 1.6790
    assert round(float(wt_tr.fold), 4) == 1.8288


def test_case_iii_free_arc_vs_closed_form(wt, wt_tr, wt_dict):
    """Case III at 1.2: the whole wall is the free arc; its tip from the peer's formula."""
    lam = 1.2
    eq = _solve(wt, wt_tr, lam, "dehydration")
    assert eq.case == "III"
    lam_f, kappa_p = peers.free_wall(wt_dict, lam)
    th0 = math.pi - wt_dict["theta0"]
    th1 = th0 + lam_f * kappa_p
    x1 = wt_dict["x0"] + (math.sin(th1) - math.sin(th0)) / kappa_p
    y1 = -(math.cos(th1) - math.cos(th0)) / kappa_p
    np.testing.assert_allclose(np.asarray(eq.tip[:3]), [x1, y1, th1], rtol=0, atol=1e-13)
    assert x1 > 0
