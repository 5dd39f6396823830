"""Phenotype predictions: the paper's Fig. 3 claim, the verdict criterion, gradients, the phase
diagram and the `antherjax phenotype` command (its drawing: tests/plots/test_phase.py)."""

import json
import math

import jax
import numpy as np
import pytest

import antherjax as aj
from antherjax.model.cellscale import CellScale
from antherjax.cli import main
from antherjax.analysis.phenotype import (
    Phenotype, classify, opening_margin, opening_threshold, phase_diagram, predict,
)

LILY = aj.AntherParams.lily()
DRY = 1.3


@pytest.fixture(scope="module")
def grid():
    # One grid size for the module (one compilation of the batched evaluation).
    return dict(f_values=np.array([0.3, 0.5, 0.75, 1.0, 1.25]), S_values=np.array([0.5, 1.0, 2.0, 4.0]))


def test_scaled_route_reproduces_fig_2_and_fig_3():
    wt = predict(Phenotype.wild_type(), base=LILY, full=False)
    mut = predict(Phenotype.reduced_thickening(0.5), base=LILY, full=False)
    # MODEL.md §5 reference values.
    assert float(wt.opening) == pytest.approx(1.4003, abs=5e-5)
    assert wt.verdict == "opens" and float(wt.margin) == pytest.approx(1.4003 - DRY, abs=5e-5)
    assert (float(mut.params.beta), float(mut.params.phi)) == pytest.approx((0.4, 10.0))
    assert float(mut.opening) == pytest.approx(1.2335, abs=5e-5)
    assert mut.verdict == "fails to open"
    assert float(mut.margin) == pytest.approx(1.2335 - DRY, abs=5e-5)
    # MYB26 over-expression S = 2 is the same point of Table 2 (beta, Phi doubled).
    oe = predict(Phenotype.epidermal_thickening(2.0), base=LILY, full=False)
    assert float(oe.opening) == pytest.approx(1.2335, abs=5e-5) and oe.verdict == "fails to open"


def test_full_prediction_has_the_reference_transitions():
    res = predict(base=LILY)
    d = res.to_dict()
    assert d["transitions"]["snap_through"] == pytest.approx(1.6790, abs=5e-5)
    assert d["transitions"]["fold"] == pytest.approx(1.8288, abs=5e-5)
    assert d["transitions"]["opening"] == pytest.approx(d["opening"], abs=1e-9)
    assert d["groups"]["alpha"] == 1000.0 and d["verdict"] == "opens" and d["closed_when_wet"]


def test_cell_scale_route_gives_the_papers_claim():
    wt = predict(full=False)
    assert wt.verdict == "opens" and 1.3 < float(wt.opening) < 1.9
    assert wt.physical["turgor_at_opening_MPa"] == pytest.approx(float(wt.opening) - 1.0)
    for ph in (Phenotype.reduced_thickening(0.5), Phenotype.epidermal_thickening(2.0)):
        res = predict(ph, full=False)
        assert res.verdict == "fails to open" and float(res.margin) < 0
        # Walls keep 5 % of D*, so beta and Phi are nearly (not exactly) doubled.
        assert 1.8 < float(res.params.phi) / float(wt.params.phi) <= 2.0 + 1e-12
    # No thickening at all: the bare walls cannot hold the wall against the epidermis.
    assert predict(Phenotype.reduced_thickening(0.0), full=False).verdict == "fails to open"


def test_partial_opening_uses_the_mouth_at_the_dry_end():
    # Normal range ending just below the wild type's opening: opens, but barely.
    res = predict(base=LILY, normal_range=(1.39, 1.9), full=False)
    assert res.verdict == "partly opens" and 0 <= float(res.margin) < 0.02
    # Independent mouth: the free wall is a circular arc of stretch lam_f and curvature k_p.
    lam = 1.39
    lam_f = (1 + 0.2 * lam) / 1.2
    kappa = 5.0 * (lam - 1.0) / 1.2
    theta_a, turn = math.pi / 3, kappa * lam_f
    x_tip = 1 / 3 + (math.sin(theta_a + turn) - math.sin(theta_a)) / kappa
    assert float(res.mouth) == pytest.approx(x_tip * 3, rel=1e-10)
    assert float(res.mouth) < 0.25
    # With the wild type's own range the mouth is wide.
    wide = predict(base=LILY, full=False)
    assert float(wide.mouth) > 0.5
    assert predict(base=LILY, normal_range=(1.39, 1.9), min_mouth=0.0, full=False).verdict == "opens"


def test_wall_that_never_closes_opens():
    res = predict(base=aj.AntherParams(theta0=math.pi), full=False)
    assert math.isinf(float(res.opening)) and res.verdict == "opens" and not res.closed_when_wet
    assert res.to_dict()["margin"] is None


def test_classify_boundaries():
    codes = classify([1.2, 1.3, 1.35, np.inf, np.nan], [-0.5, 0.1, 0.3, 0.0, 0.0], (1.3, 1.9), 0.25)
    assert codes.tolist() == [0, 1, 2, 2, -1]


def test_margin_gradient_matches_central_differences():
    cell = CellScale.lily()
    grad = jax.grad(opening_margin)(cell)
    for name, rel in (("fibre_radius", 1e-4), ("pitch_angle", 1e-4), ("thickening", 1e-4),
                      ("epidermal_modulus", 1e-4), ("h", 1e-4), ("epidermal_stiffening", 1e-4)):
        x = float(getattr(cell, name))
        step = rel * x

        def margin_at(v):
            return float(opening_margin(cell.replace(**{name: v})))

        fd = (margin_at(x + step) - margin_at(x - step)) / (2 * step)
        assert float(getattr(grad, name)) == pytest.approx(fd, rel=1e-5, abs=1e-9 / x), name
    # The paper: less endothecial thickening or a stiffer epidermis hinders opening.
    assert float(grad.thickening) > 0 and float(grad.epidermal_stiffening) < 0


def test_phase_diagram_categories_and_monotonicity(grid):
    d = phase_diagram(**grid)
    assert d.code.shape == (4, 5) and set(np.unique(d.code)) <= {0, 1, 2}
    assert d.verdict(1, 3) == "opens"  # wild type (S = 1, f = 1)
    assert d.verdict(1, 1) == "fails to open"  # f = 0.5
    assert d.verdict(2, 3) == "fails to open"  # S = 2
    # More thickening never hurts; a stiffer epidermis never helps.
    assert np.all(np.diff(d.code, axis=1) >= 0) and np.all(np.diff(d.code, axis=0) <= 0)
    # Grid values agree with the single predictions.
    one = predict(Phenotype("x", thickening=0.75, epidermal_stiffening=0.5), full=False)
    assert d.opening[0, 2] == pytest.approx(float(one.opening), abs=1e-10)


def test_every_quantity_uses_the_formulation_of_its_parameters(grid):
    # The offset formulation opens at 1.4705, not at the thin threshold 1.4003.
    offset = aj.AntherParams.lily(formulation="offset")
    tr = aj.transitions(offset)
    assert float(tr.opening) == pytest.approx(1.4705, abs=5e-5)
    res = predict(base=offset, full=False)
    assert res.params.formulation == "offset"
    assert float(res.opening) == pytest.approx(float(tr.opening), abs=1e-8)
    assert float(res.margin) == pytest.approx(float(tr.opening) - DRY, abs=1e-8)
    assert float(opening_threshold(offset)) == pytest.approx(float(tr.opening), abs=1e-8)
    # The mouth at the dry end is the offset free arc's.
    mouth = aj.equilibrium(offset, DRY).shape(2).x[-1] / float(offset.x0)
    assert float(res.mouth) == pytest.approx(float(mouth), abs=1e-8)
    # The scaled phase diagram keeps the base's formulation: (f, S) = (1, 1) is the base.
    d = phase_diagram(**grid, base=offset)
    assert d.opening[1, 3] == pytest.approx(float(tr.opening), abs=1e-8)


def test_scaled_phase_diagram_depends_on_S_over_f_only(grid):
    d = phase_diagram(**grid, base=LILY)
    # Points with the same S/f have the same beta and Phi: (f, S) = (0.5, 1) and (1, 2).
    assert d.opening[1, 1] == pytest.approx(d.opening[2, 3], abs=1e-12)
    assert d.opening[1, 1] == pytest.approx(1.2335, abs=5e-5)
    assert d.opening[1, 3] == pytest.approx(1.4003, abs=5e-5)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(thickening=-1.0), "thickening must be >= 0"),
        (dict(epidermal_stiffening=0.0), "epidermal_stiffening must be > 0"),
        (dict(thickening=float("inf")), "thickening must be finite"),
    ],
)
def test_bad_phenotypes(kwargs, words):
    with pytest.raises(aj.ParameterError, match=words):
        Phenotype("bad", **kwargs)


def test_bad_prediction_inputs():
    with pytest.raises(aj.ParameterError, match="thickening must be > 0 when scaling"):
        predict(Phenotype.reduced_thickening(0.0), base=LILY, full=False)
    with pytest.raises(aj.ParameterError, match="0 < dry < wet"):
        predict(normal_range=(1.9, 1.3), full=False)
    with pytest.raises(aj.ParameterError, match="S_values must be finite and > 0"):
        phase_diagram([0.5, 1.0], [0.0, 1.0])


def _run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_phenotype_json(capsys):
    code, out, _ = _run(["phenotype", "--thickening", "0.5", "--scaled", "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["verdict"] == "fails to open"
    assert data["groups"]["beta"] == pytest.approx(0.4) and data["groups"]["phi"] == pytest.approx(10)
    assert data["opening"] == pytest.approx(1.2335, abs=5e-5)
    assert data["transitions"]["fold"] == pytest.approx(1.4822, abs=5e-5)
    assert data["margin"] == pytest.approx(1.2335 - DRY, abs=5e-5)


def test_cli_phenotype_text(capsys):
    code, out, _ = _run(["phenotype"], capsys)
    assert code == 0
    assert "verdict               opens" in out and "D_Pa_m3" in out and "snap_through" in out


@pytest.mark.parametrize(
    "args, words",
    [
        (["phenotype", "--thickening", "-1"], "thickening must be >= 0"),
        (["phenotype", "--epidermal-stiffening", "nan"], "epidermal_stiffening must be finite"),
        (["phenotype", "--thickening", "0", "--scaled"], "thickening must be > 0 when scaling"),
        (["phenotype", "--normal-range", "1.9", "1.3"], "0 < dry < wet"),
    ],
)
def test_cli_bad_values_exit_2(capsys, args, words):
    code, out, err = _run(args, capsys)
    assert code == 2 and out == "" and words in err and err.count("\n") == 1


def test_a_failed_opening_solve_is_named_not_read_as_a_geometry(monkeypatch):
    # The verdict's code: 1 solved, 0 the wall first touches away from its tip, -1 the
    # opening's Newton solve failed (its tip angle then says nothing about the geometry).
    import jax.numpy as jnp

    from antherjax.analysis import phenotype as P
    from antherjax.analysis.branches import free_arc_events
    from antherjax.solvers.numerics import Numerics

    starved = jax.jit(lambda q: free_arc_events(q, ("thin", Numerics(max_newton=1))))
    assert int(starved(aj.AntherParams.lily(phi=5.0002).to_vector(0.0))["opening_reason"]) == 8
    real = P.free_arc_events
    p = LILY.to_vector(0.0)
    for reason, code in ((0, 1), (3, 0), (8, -1)):
        def events(q, static, reason=reason):
            return {**real(q, static), "opening_reason": jnp.asarray(reason)}

        monkeypatch.setattr(P, "free_arc_events", events)
        got = jax.jit(lambda q: P._opening_of_vector(q, 0.56, "thin"))(p)  # traced anew
        assert int(got[2]) == code
    monkeypatch.setattr(P, "_opening_jit", lambda p, dry, f: (jnp.nan, False, -1, jnp.nan))
    with pytest.raises(aj.ConvergenceError, match="did not converge") as err:
        predict(base=LILY, full=False)
    assert "away from its tip" not in str(err.value)
