"""`fit_outline`: recovery of known parameters, error bars, identifiability, the robust loss,
the adequacy checks, L0 free, the CLI.

Compilation dominates (≈ 20 s per forced case); the fits share one configuration (cases II
and III, λ0⁺ free) through module- and session-scoped fixtures (tests/fit/conftest.py).
"""

import json

import numpy as np
import pytest

import antherjax as aj
from antherjax.cli import main
from antherjax.fit.diagnostics import LEVERAGE_WARN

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


@pytest.fixture(scope="module")
def wall_150(lily, lily_transitions):
    """A case II wall at λ0⁺ = 1.50 (80 points, 3 µm noise), and the same with 6 points
    mis-clicked by 150 µm."""
    good, _ = aj.synthetic_outline(lily, 1.50, L0, n=80, noise_um=3.0, rotation=0.6, seed=11,
                                   transitions=lily_transitions)
    rng = np.random.default_rng(2)
    idx = np.sort(rng.choice(np.arange(5, 75), 6, replace=False))
    ang = rng.uniform(0, 2 * np.pi, 6)
    xy = good.xy.copy()
    xy[idx] += 150.0 * np.stack([np.cos(ang), np.sin(ang)], -1)
    return good, aj.Outline(xy), tuple(int(i) for i in idx)


def test_misclicks_come_out_as_if_they_were_not_there(lily, wall_150):
    good, bad, idx = wall_150
    clean = aj.fit_outline(good, L0, lily, cases=CASES)
    robust = aj.fit_outline(bad, L0, lily, cases=CASES)
    without = aj.fit_outline(aj.Outline(np.delete(bad.xy, idx, axis=0)), L0, lily, cases=CASES)
    se = without.stderr["lambda_plus"]
    assert clean.adequate and clean.outliers == () and clean.loss == "cauchy"
    assert robust.case == "II" and robust.converged and robust.adequate
    assert robust.outliers == idx
    # The estimate and its error bar are those of the outline without the mis-clicks: well
    # inside one error bar (measured 0.03 se).
    assert abs(robust.values["lambda_plus"] - without.values["lambda_plus"]) < 0.5 * se
    # Measured: 0.0025 against 0.0026 (the weak sliding direction of a closed wall makes error
    # bars of near-identical outlines differ by up to 2×; docs/fitting.md, "Calibrated?").
    assert robust.stderr["lambda_plus"] == pytest.approx(se, rel=0.3)
    assert abs(robust.values["lambda_plus"] - 1.50) < 3 * se
    # Plain least squares is pulled away (measured with uniform weights 1.4921 ± 0.0230, 3.1
    # robust error bars off; its own error bar, swollen by the mis-clicks' residuals, covers
    # the truth; with the arc-length weights it was 1.4743, 9.5 se off) and says the points
    # it follows are outliers that make it inadequate.
    plain = aj.fit_outline(bad, L0, lily, cases=CASES, loss="linear")
    assert abs(plain.values["lambda_plus"] - 1.50) > 2 * se
    assert plain.stderr["lambda_plus"] > 5 * robust.stderr["lambda_plus"]
    assert plain.adequate is False and plain.outliers == idx
    assert any("pull this least-squares fit" in w for w in plain.warnings)
    d = robust.to_dict()
    assert d["outliers"] == list(idx) and d["adequate"] is True and d["loss"] == "cauchy"
    json.dumps(d)


def test_an_isolated_point_that_fixes_the_fit_is_named(lily, wall_150):
    good, _, _ = wall_150
    clean = aj.fit_outline(good, L0, lily, cases=CASES)
    assert clean.diagnostics["leverage_max"] < LEVERAGE_WARN
    assert not any("fixes a direction" in w for w in clean.warnings)
    # The first 50 points and the tip: the tip is then far from its neighbour (793 µm against
    # a median spacing of 28 µm), as on the demo walls, and alone sets the wall's length.
    # Moved by 150 µm it moves the fit instead of showing as an outlier (measured: 1.5026 ±
    # 0.0036 before, 1.6723 ± 0.0085 after, for a true 1.50, no outliers, adequate).
    lone = np.concatenate([good.xy[:50], good.xy[-1:]])
    moved = lone.copy()
    moved[-1] += [100.0, -110.0]
    fits = []
    for pts in (lone, moved):
        res = aj.fit_outline(aj.Outline(pts), L0, lily, cases=CASES)
        fits.append(res)
        note = [w for w in res.warnings if "fixes a direction" in w]
        assert len(note) == 1 and note[0].startswith(f"point {len(pts) - 1} fixes"), note
        assert res.diagnostics["leverage_max"] > LEVERAGE_WARN
        assert res.adequate  # a warning, not a verdict: the point may be right
        assert (len(pts) - 1) not in res.outliers
        assert res.to_dict()["diagnostics"]["leverage_max"] == res.diagnostics["leverage_max"]
    before, after = (f.values["lambda_plus"] for f in fits)
    assert abs(before - 1.50) < 3 * fits[0].stderr["lambda_plus"]
    assert abs(after - before) > 10 * fits[1].stderr["lambda_plus"]  # why the warning is needed


def test_tip_to_base_wrong_units_and_point_clouds(lily, wall_150):
    good, _, _ = wall_150
    ref = aj.fit_outline(good, L0, lily, cases=CASES)
    rev = aj.fit_outline(aj.Outline(good.xy[::-1]), L0, lily, cases=CASES)
    assert rev.case == "II" and rev.adequate
    assert rev.values["lambda_plus"] == pytest.approx(ref.values["lambda_plus"], abs=1e-6)
    assert any("tip to the base" in w for w in rev.warnings)
    assert not any("tip to the base" in w for w in ref.warnings)
    wrong_units = aj.fit_outline(aj.Outline(good.xy * 10), L0, lily, cases=CASES)
    assert wrong_units.adequate is False
    assert any("wrong units" in w for w in wrong_units.warnings)
    # Millimetres as µm: it fitted a speck of the wall and came out adequate before MIN_SHARE.
    in_mm = aj.fit_outline(aj.Outline(good.xy / 1000), L0, lily, cases=CASES)
    assert in_mm.adequate is False
    assert any("wrong units" in w and "% of the" in w for w in in_mm.warnings)
    cloud = aj.Outline(np.random.default_rng(2).uniform(0, 1000, (80, 2)))
    res = aj.fit_outline(cloud, L0, lily, cases=CASES)
    assert res.adequate is False and any("smooth curve" in w for w in res.warnings)


def test_wall_length_free(lily, wall_150):
    good, _, _ = wall_150
    res = aj.fit_outline(good, 1800.0, lily, free=("lambda_plus", "L0"), cases=CASES)
    assert res.names == ("lambda_plus", "L0") and res.converged and res.adequate
    se_l, se_lam = res.stderr["L0"], res.stderr["lambda_plus"]
    # L0 and λ0⁺ lie on a ridge (r = 0.99: the shape fixes the curvature, λ-dependent, over
    # L0), along which one fit's error bar is unreliable: in a one-off Monte Carlo of this
    # design (24 replicates) L0's error bar ranged from 3 to 390 µm (median 58) against a
    # spread of 9.4 µm; the fit's note says so. The estimate itself is sharp: within 50 µm
    # (≈ 5 spreads) here.
    assert se_l is not None and se_l > 1.0
    assert abs(res.values["L0"] - L0) < 3 * se_l and abs(res.values["L0"] - L0) < 50.0
    assert any("unreliable" in note for note in res.identifiability.notes)
    assert abs(res.values["lambda_plus"] - 1.50) < 3 * se_lam
    assert res.L0_um == pytest.approx(res.values["L0"])
    d = res.to_dict()
    assert set(d["params"]["L0"]) == {"value", "stderr"}
    # The wall is drawn at the fitted length: it passes through the data.
    assert res.rms_um < 5.0
    with pytest.raises(aj.ParameterError, match="L0"):
        aj.fit_joint([good, good], L0, lily, shared=("L0",))


def test_L0_from_the_outline_metadata(lily, wall_150):
    good, _, _ = wall_150
    with pytest.raises(aj.ParameterError, match="L0_um"):
        aj.fit_outline(aj.Outline(good.xy), None, lily, cases=CASES)
    tagged = aj.Outline(good.xy, metadata={"L0_um": "2000"})
    res = aj.fit_outline(tagged, params=lily, cases=CASES)
    assert res.L0_um == 2000.0 and res.case == "II"


def test_cli_fit_reads_L0_from_the_file_and_prints_warnings(tmp_path, capsys, wall_150):
    good, bad, idx = wall_150
    path = tmp_path / "wall.csv"
    aj.Outline(bad.xy).to_csv(path, metadata={"L0_um": 2000})
    code = main(["fit", str(path), "--cases", "II,III", "--json"])
    captured = capsys.readouterr()
    assert code == 0
    data = json.loads(captured.out)
    assert data["outliers"] == list(idx) and data["adequate"] is True
    assert "antherjax: warning: 6 of 80 points are outliers" in captured.err
    plain = tmp_path / "plain.csv"
    aj.Outline(good.xy).to_csv(plain)
    code = main(["fit", str(plain), "--cases", "II,III"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--L0" in err and "L0_um" in err and "\n" not in err
    code = main(["fit", str(plain), "--L0", "1800", "--free", "lambda_plus,L0", "--cases",
                 "II,III", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and abs(data["params"]["L0"]["value"] - 2000) < 3 * data["params"]["L0"]["stderr"]


@pytest.mark.parametrize("text, match", [
    ("x,y\n" + "1,2\n" * 3, "at least 10 points"),
    ("x,y\n" + "3,4\n" * 12, "degenerate outline"),
    ("x,y\n" + "1,2\n" * 5 + "nan,1\n" + "3,4\n" * 6, "not finite"),
    ("x;y\n1,5;2;3\n", "line 2: expected 2 values separated by semicolon"),
    ("# units: px\nx,y\n" + "".join(f"{i},{i * i}\n" for i in range(12)), "pixel_size_um"),
])
def test_cli_fit_bad_input_one_line(tmp_path, capsys, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code = main(["fit", str(path), "--L0", "2000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("antherjax: error:") and match in err and "\n" not in err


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


def test_an_open_arc_traced_in_part_says_its_side_is_undetermined(lily, lily_transitions):
    # An arc traced from s = 0.3 fits as well as the other locule (x -> -x, or y the other way
    # up, as in image coordinates) with the curvature reversed: λ0⁺ 1.25 and 0.75, same rms.
    # It used to return whichever side it was given, with no warning.
    kw = dict(n=50, noise_um=2.0, coverage=(0.3, 1.0), rotation=0.7, seed=2,
              transitions=lily_transitions)
    out, _ = aj.synthetic_outline(lily, 1.25, 2000.0, **kw)
    flipped, _ = aj.synthetic_outline(lily, 1.25, 2000.0, mirror=True, **kw)
    for data, mirror, value, other in ((out, False, 1.25, 0.75), (flipped, False, 0.75, 1.25),
                                       (flipped, True, 1.25, 0.75), (out, "auto", 1.25, 0.75)):
        res = aj.fit_outline(data, 2000.0, lily, mirror=mirror, check_stability=False)
        assert res.case == "III" and res.adequate
        assert res.values["lambda_plus"] == pytest.approx(value, abs=0.01)
        (note,) = [w for w in res.warnings if "which side" in w]
        assert float(note.split("lambda_plus = ")[1].split()[0]) == pytest.approx(other, abs=0.01)
    # A whole open wall shows its side (through its base): no such warning.
    whole, _ = aj.synthetic_outline(lily, 1.25, 2000.0, **{**kw, "coverage": (0.0, 1.0)})
    res = aj.fit_outline(whole, 2000.0, lily, check_stability=False)
    assert res.values["lambda_plus"] == pytest.approx(1.25, abs=0.01)
    assert not any("which side" in w for w in res.warnings)
