import math

import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.continuation import Branch
from antherjax.plots.figures import case_ii_equilibrium
from helpers import reintegrate_bc


def test_diagram_has_every_branch_and_enough_points(lily_diagram):
    assert set(lily_diagram.branches) == {"I", "II", "III"}
    assert lily_diagram.n_points >= 300
    assert all(isinstance(b, Branch) for b in lily_diagram.branches.values())


def test_case_ii_goes_round_the_fold(lily_diagram, lily_transitions):
    b = lily_diagram.branches["II"]
    lam = b.lambda_plus
    k = int(np.argmax(lam))
    # Starts at the opening, rises to the fold, turns back to the snap-through (tangency).
    assert lam[0] == pytest.approx(float(lily_transitions.opening), abs=1e-12)
    assert lam[-1] == pytest.approx(float(lily_transitions.snap_through), abs=1e-9)
    assert lam[k] == pytest.approx(float(lily_transitions.fold), abs=2e-4)
    assert 0 < k < len(lam) - 1
    assert np.all(np.diff(lam[: k + 1]) > 0) and np.all(np.diff(lam[k:]) < 0)
    # The contact force grows monotonically along the whole branch.
    assert np.all(np.diff(b.contact_force) > 0) and b.contact_force[0] == 0.0


def test_stability_stable_to_the_fold_then_unstable(lily_diagram):
    b = lily_diagram.branches["II"]
    k = int(np.argmax(b.lambda_plus))
    assert np.all(b.stable[: k + 1]) or np.all(b.stable[:k])
    assert not np.any(b.stable[k + 1:])
    assert np.all(lily_diagram.branches["I"].stable)
    assert np.all(lily_diagram.branches["III"].stable)


def test_branch_points_are_equilibria(lily, lily_transitions, lily_diagram):
    b = lily_diagram.branches["II"]
    for i in (5, len(b) // 2, len(b) - 5):
        eq = case_ii_equilibrium(lily_diagram, i)
        assert reintegrate_bc(eq) < 1e-8
    # Stable case II points agree with a direct equilibrium solve.
    i = int(np.argmin(np.abs(b.lambda_plus - 1.6)))
    eq = aj.equilibrium(lily, float(b.lambda_plus[i]), transitions=lily_transitions)
    assert float(eq.contact_force) == pytest.approx(b.contact_force[i], rel=1e-8)
    assert float(eq.y_symmetry) == pytest.approx(b.y_symmetry[i], rel=1e-8)
    c = lily_diagram.branches["I"]
    j = len(c) // 2
    eq = aj.equilibrium(lily, float(c.lambda_plus[j]), transitions=lily_transitions)
    assert eq.case == "I" and float(eq.contact_s) == pytest.approx(c.contact_s[j], rel=1e-8)


def test_case_i_branch_spans_snap_through_to_the_top(lily_diagram, lily_transitions):
    c = lily_diagram.branches["I"]
    assert c.contact_s[0] == 1.0 and np.all(np.diff(c.contact_s) < 0)
    assert c.lambda_plus[0] == pytest.approx(float(lily_transitions.snap_through), abs=1e-9)
    assert c.lambda_plus[-1] >= 1.9


def test_paths_show_hysteresis(lily_diagram, lily_transitions):
    dry = lily_diagram.dehydration_path()
    wet = lily_diagram.rehydration_path()
    assert [s[2] for s in dry] == ["I", "jump", "II", "III"]
    assert [s[2] for s in wet] == ["III", "II", "jump", "I"]
    snap_jump, fold_jump = dry[1], wet[2]
    assert snap_jump[0][0] == pytest.approx(float(lily_transitions.snap_through))
    assert fold_jump[0][0] == pytest.approx(float(lily_transitions.fold))
    assert snap_jump[1][1] > snap_jump[1][0]  # snaps up to tips touching
    assert fold_jump[1][1] < fold_jump[1][0]  # falls back to the curled state
    # Every segment of the dehydration path runs towards drier λ0⁺.
    for lam, _, case in dry:
        if case != "jump":
            assert np.all(np.diff(lam) <= 0)


def test_case_iii_is_the_free_arc(lily_diagram):
    b = lily_diagram.branches["III"]
    lam = b.lambda_plus
    lam_f = (1 + 0.2 * lam) / 1.2
    kappa = 5 * (lam - 1) / 1.2
    th0 = math.pi / 3
    y = np.where(np.abs(kappa) > 1e-12,
                 (math.cos(th0) - np.cos(th0 + lam_f * kappa)) / np.where(kappa == 0, 1, kappa),
                 lam_f * math.sin(th0))
    np.testing.assert_allclose(b.y_symmetry, y, rtol=1e-12, atol=1e-14)


def test_mutant_curves_are_pushed_towards_one(lily_diagram):
    mutant = aj.continuation(aj.AntherParams.mutant())
    for key in ("opening", "snap_through", "fold"):
        wt, mu = lily_diagram.events[key][0], mutant.events[key][0]
        assert 1.0 < mu < wt
    # Fig. 3's "squashing about λ0⁺ = 1": the distances to 1 shrink by similar factors.
    ratios = [(mutant.events[k][0] - 1) / (lily_diagram.events[k][0] - 1)
              for k in ("opening", "snap_through", "fold")]
    assert max(ratios) - min(ratios) < 0.05


def test_bad_range():
    with pytest.raises(aj.ParameterError, match="lambda_range"):
        aj.continuation(aj.AntherParams.lily(), lambda_range=(1.9, -1.0))
