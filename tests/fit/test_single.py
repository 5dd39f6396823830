"""`fit_outline`: recovery of known parameters, error bars, identifiability, the CLI.

Compilation dominates (≈ 20 s per forced case); the fits share one configuration (cases II
and III, λ0⁺ free) through module- and session-scoped fixtures (tests/fit/conftest.py).
"""

import json

import pytest

import antherjax as aj
from antherjax.cli import main

L0 = 2000.0
CASES = ("II", "III")


@pytest.fixture(scope="module")
def noisy_fit(lily, lily_transitions):
    out, _ = aj.synthetic_outline(lily, 1.55, L0, n=60, noise_um=4.0, rotation=-2.0,
                                  uneven=1.0, seed=3, transitions=lily_transitions)
    return aj.fit_outline(out, L0, lily, cases=CASES)


def test_noiseless_case_ii_outline_is_recovered_tightly(noiseless_fit):
    res = noiseless_fit
    assert res.converged and res.case == "II" and res.stable is True
    assert res.values["lambda_plus"] == pytest.approx(1.6, abs=2e-4)
    assert res.rms_um < 0.1
    assert res.state["contact_force"] == pytest.approx(1.6877, abs=2e-3)
    assert res.placement["rotation_rad"] == pytest.approx(-0.9, abs=1e-3)
    # Both cases were tried; case III is rejected (it crosses the symmetry line or misfits).
    assert [c["case"] for c in res.candidates] == ["II", "III"]


def test_noisy_nonuniform_outline_within_three_stderr(noisy_fit):
    res = noisy_fit
    se = res.stderr["lambda_plus"]
    assert res.converged and res.case == "II"
    assert se is not None and 1e-4 < se < 0.05
    assert abs(res.values["lambda_plus"] - 1.55) < 3 * se
    # The RMS misfit estimates the noise (4 µm per coordinate → ≈ 4 µm normal to the wall).
    assert 2.5 < res.rms_um < 6.0
    assert res.identifiability.not_identifiable == ()


def test_open_wall_and_non_identifiable_pair(lily):
    # A partial open arc: its curvature fixes only Φ(λ0⁺ − λ0⁻)/(1 + β), not Φ and λ0⁺ apart.
    out, eq = aj.synthetic_outline(lily, 1.2, L0, n=40, noise_um=2.0, coverage=(0.2, 0.8),
                                   rotation=0.4, seed=5)
    assert eq.case == "III"
    res = aj.fit_outline(out, L0, lily, free="lambda_plus,phi", cases=("III",))
    assert res.case == "III"
    report = res.identifiability
    assert set(report.not_identifiable) == {"lambda_plus", "phi"}
    assert res.stderr["lambda_plus"] is None and res.stderr["phi"] is None
    assert any("not separately identifiable" in n for n in report.notes)
    assert "not identifiable" in repr(res)
    # λ0⁺ alone (Φ fixed) is identifiable from the same partial arc and recovered.
    res1 = aj.fit_outline(out, L0, lily, cases=CASES)
    assert res1.case == "III" and res1.converged
    assert abs(res1.values["lambda_plus"] - 1.2) < 3 * res1.stderr["lambda_plus"] + 1e-3


def test_cli_fit_json(tmp_path, capsys, lily, lily_transitions):
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=40, noise_um=2.0, seed=7,
                                  transitions=lily_transitions)
    path = tmp_path / "wall.csv"
    out.to_csv(path)
    plot = tmp_path / "fit.png"
    code = main(["fit", str(path), "--L0", "2000", "--free", "lambda_plus", "--cases", "II,III",
                 "--plot", str(plot), "--json"])
    captured = capsys.readouterr()
    assert code == 0
    data = json.loads(captured.out)
    assert {"params", "case", "rms", "converged"} <= set(data)
    assert set(data["params"]["lambda_plus"]) == {"value", "stderr"}
    assert data["case"] == "II" and data["converged"] is True
    assert abs(data["params"]["lambda_plus"]["value"] - 1.6) < 0.02
    assert plot.exists() and plot.stat().st_size > 1000


def test_cli_fit_bad_file_one_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("x,y\n1,2\n3,oops\n")
    code = main(["fit", str(path), "--L0", "2000"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("antherjax: error:") and "non-numeric" in err and "\n" not in err
    code = main(["fit", str(tmp_path / "missing.csv"), "--L0", "2000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "not found" in err and "\n" not in err


def test_inadmissible_note_names_the_offending_value():
    from antherjax.fit.curve import CaseState
    from antherjax.fit.single import admissibility_note

    ok = CaseState(0.5, 1.2, 1.0, 4.0, 0.1)
    assert admissibility_note(2, ok) == ""
    assert admissibility_note(2, ok._replace(contact_force=-0.25)) == \
        "negative contact force F = -0.25"
    assert "s_c = 1.2" in admissibility_note(1, ok._replace(contact_s=1.2))
    assert admissibility_note(3, ok._replace(min_x=-1e-3)) == "the wall crosses the symmetry line"
    # One slack for fits and equilibria: 1e-8 (solvers.shooting.ADMISSIBLE_TOL).
    assert admissibility_note(2, ok._replace(contact_force=-1e-9)) == ""
    assert admissibility_note(2, ok._replace(contact_force=-1e-7)) != ""
