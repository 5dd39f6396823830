"""One forced case's fit and the refits of a winner (`antherjax.fit.casefit`): the
admissibility note, and the file's order deciding between two readings of an outline."""

import pytest

import antherjax as aj
from antherjax.fit.casefit import ORDER_EXCESS, admissibility_note
from antherjax.fit.curve import CaseState

L0 = 2000.0
CASES = ("II", "III")


def test_inadmissible_note_names_the_offending_value():
    ok = CaseState(0.5, 1.2, 1.0, 4.0, 0.1)
    assert admissibility_note(2, ok) == ""
    assert admissibility_note(2, ok._replace(contact_force=-0.25)) == \
        "negative contact force F = -0.25"
    assert "s_c = 1.2" in admissibility_note(1, ok._replace(contact_s=1.2))
    assert admissibility_note(3, ok._replace(min_x=-1e-3)) == "the wall crosses the symmetry line"
    # One slack for fits and equilibria: 1e-8 (solvers.shooting.ADMISSIBLE_TOL).
    assert admissibility_note(2, ok._replace(contact_force=-1e-9)) == ""
    assert admissibility_note(2, ok._replace(contact_force=-1e-7)) != ""


def test_an_open_arc_traced_in_part_keeps_the_order_of_the_file(lily, lily_transitions):
    # A free arc from s = 0.3 to the tip is a circle arc: read backwards it fits as well with
    # the curvature reversed, λ0⁺ − λ0⁻ → −(λ0⁺ − λ0⁻). This outline (replicate 4 of the
    # recovery study's 1 µm row) was fitted backwards, λ0⁺ = 0.7508 for 1.25, and called
    # "traced tip → base". The file's order (base first) now decides, with a warning that
    # names the other reading (the two readings' misfits differ by under ORDER_EXCESS).
    out, _ = aj.synthetic_outline(lily, 1.25, L0, n=50, noise_um=1.0, coverage=(0.3, 1.0),
                                  rotation=0.3871162138359576,
                                  translation_um=(454.1294727691205, 394.59745379948413),
                                  uneven=1.0, seed=1545586501, transitions=lily_transitions)
    res = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False)
    assert res.case == "III" and res.adequate
    assert res.values["lambda_plus"] == pytest.approx(1.25, abs=3 * res.stderr["lambda_plus"])
    assert not any("tip to the base" in w for w in res.warnings)
    (note,) = [w for w in res.warnings if "base from its tip" in w]
    assert f"under {ORDER_EXCESS:g}" in note
    other = float(note.split("lambda_plus = ")[1].split()[0])
    assert other == pytest.approx(0.75, abs=0.01)
    back = aj.fit_outline(aj.Outline(out.xy[::-1]), L0, lily, cases=CASES, check_stability=False)
    assert back.values["lambda_plus"] == pytest.approx(0.75, abs=0.01)
    assert any("base from its tip" in w for w in back.warnings)


def test_a_closed_wall_traced_in_part_is_not_read_as_a_reversed_open_arc(lily, lily_transitions):
    # The curled part of a closed wall (s = 0.3 to the tip) with 10 µm of noise fits about as
    # well as an open arc read backwards. This outline (replicate 0 of the recovery study's
    # 10 µm partial row; 6 of its 20 went this way) came out case III, λ0⁺ = 0.47 for 1.6,
    # "traced tip → base". The case II fit that runs the way the file is traced now wins.
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, noise_um=10.0, coverage=(0.3, 1.0),
                                  rotation=-0.9485462723207148,
                                  translation_um=(408.5846226217592, -380.4264470990151),
                                  uneven=1.0, seed=183138154, transitions=lily_transitions)
    res = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False)
    assert res.case == "II"
    assert res.values["lambda_plus"] == pytest.approx(1.6, abs=3 * res.stderr["lambda_plus"])
    assert not any("tip to the base" in w for w in res.warnings)
    (note,) = [w for w in res.warnings if "base from its tip" in w]
    assert "case III" in note
