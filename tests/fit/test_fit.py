"""The fitting layer: recovery of known parameters, error bars, identifiability, the CLI.

Compilation dominates (≈ 20 s per forced case); the fits share one configuration (cases II
and III, λ0⁺ free) through module-scoped fixtures.
"""

import json

import numpy as np
import pytest

import antherjax as aj
from antherjax.cli import main

L0 = 2000.0
CASES = ("II", "III")


@pytest.fixture(scope="module")
def lily_tr(lily):
    return aj.transitions(lily)


@pytest.fixture(scope="module")
def noiseless_fit(lily, lily_tr):
    out, eq = aj.synthetic_outline(lily, 1.6, L0, n=50, rotation=0.9, translation_um=(300, -40),
                                   transitions=lily_tr)
    assert eq.case == "II"
    return aj.fit_outline(out, L0, lily, cases=CASES)


@pytest.fixture(scope="module")
def noisy_fit(lily, lily_tr):
    out, _ = aj.synthetic_outline(lily, 1.55, L0, n=60, noise_um=4.0, rotation=-2.0,
                                  uneven=1.0, seed=3, transitions=lily_tr)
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


def test_fit_result_plot_and_dict(noiseless_fit):
    import matplotlib

    matplotlib.use("Agg")
    ax = noiseless_fit.plot()
    assert len(ax.lines) == 4
    d = noiseless_fit.to_dict()
    json.dumps(d)
    assert set(d["params"]) == {"lambda_plus"}


def test_bad_free_name(lily):
    with pytest.raises(aj.ParameterError, match="cannot fit 'gamma'"):
        aj.fit_outline(np.random.default_rng(0).normal(size=(20, 2)), L0, lily, free="gamma")


def test_cli_fit_json(tmp_path, capsys, lily, lily_tr):
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=40, noise_um=2.0, seed=7, transitions=lily_tr)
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


def test_screen_skips_the_wrong_case_and_agrees_with_fitting_all(lily, lily_tr):
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, noise_um=2.0, rotation=0.4, seed=11,
                                  transitions=lily_tr)
    screened = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False)
    full = aj.fit_outline(out, L0, lily, cases=CASES, check_stability=False, screen=None)
    by_case = {c["case"]: c for c in screened.candidates}
    # The open arc cannot make a closed outline: screened out on the shape library.
    assert by_case["III"].get("screened") and by_case["III"]["scan_rms"] > 2 * by_case["II"]["scan_rms"]
    assert "screened out" in repr(screened)
    assert all(not c.get("screened") for c in full.candidates)
    assert screened.case == full.case == "II"
    assert screened.values["lambda_plus"] == pytest.approx(full.values["lambda_plus"], abs=1e-6)


def test_observed_information_is_gauss_newton_at_zero_residual(lily, lily_tr):
    # With no noise the residuals vanish at the fit, so ½∇²S = JᵀJ + Σ r ∇²r reduces to JᵀJ:
    # a check of the finite-difference Hessian against an exact identity. The outline stops
    # short of the wall's ends: a point at an end is at a Euclidean distance r from the end
    # vertex, whose Hessian (I − nnᵀ)/r makes r∇²r finite however small r is.
    from antherjax.fit import single as F

    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=50, rotation=0.9, coverage=(0.02, 0.98),
                                  transitions=lily_tr)
    setup = F._setup(L0, lily, ("lambda_plus",), ("II",), None, F.DEFAULT)
    prob = F._prepare(out, L0, False, "arclength", F._pad(50))
    cfg = F._Config(2, setup.free_idx, setup.log, "thin", F.DEFAULT._replace(max_newton=12),
                    161, 60, 1e-5)
    lib = F._library(2, setup, None, cfg)
    _, p_s, u_s, rot, t = F._starts(prob, setup, {2: lib}, {2: cfg, 3: cfg._replace(case=3)},
                                    None)[2]
    args = (p_s, p_s, u_s, prob.data, prob.sw, L0)
    z0 = np.array([np.log(p_s[7]), rot, *t])
    z, r, jac = F._lm(z0, args, cfg)[:3]
    assert np.sqrt(np.mean(r**2)) < 0.05  # µm: at the noiseless optimum
    info = F._information(z, args, cfg)
    gn = jac.T @ jac
    assert np.abs(info - gn).max() < 1e-5 * np.abs(gn).max()
