"""The posterior (issue 13 item 5): bad input fails at once with one line; the fixed-grid wall
matches the adaptive one; on a synthetic wall NUTS recovers the truth, mixes (R-hat) and honours
a prior override; the corner plot and the CLI work."""

import inspect
import json
import math
import os
import warnings

import numpy as np
import pytest

import antherjax as aj
from antherjax.cli import build_parser, main
from antherjax.fit.posterior import Posterior, fast_wall_error

L0 = 2000.0
DEMO = os.path.join(os.path.dirname(__file__), "..", "..", "data", "demo")
NOT_AN_OUTLINE = np.zeros((3, 2))  # would fail validation, so these errors come first


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    (dict(free="lambda_plus,nonsense"), "cannot fit 'nonsense'"),
    (dict(prior="phi=5:1"), "LO < HI"),
    (dict(prior="phi=0:10"), "LO must be > 0"),
    (dict(prior="phi=-1:10"), "LO must be > 0"),
    (dict(prior="phi=1"), "NAME=LO:HI"),
    (dict(prior="phi=a:b"), "two numbers"),
    (dict(prior="gamma=1:2"), "unknown parameter 'gamma'"),
    (dict(prior="beta=0.1:1"), "not free"),
    (dict(prior={"phi": (1.0, math.inf)}), "finite"),
    (dict(draws=0), "draws must be an integer >= 1"),
    (dict(draws=-5), "draws must be an integer >= 1"),
    (dict(chains=0), "chains must be an integer >= 1"),
    (dict(draws=10.5), "draws must be an integer"),
    (dict(noise_um=-1.0), "noise_um"),
    (dict(weights="nope"), "weights"),
    (dict(target_accept=1.0), "target_accept must be a rate"),
    (dict(target_accept=0.3), "target_accept must be a rate"),
])
def test_bad_input_is_one_line_before_any_work(kwargs, match):
    with pytest.raises(aj.ParameterError, match=match) as err:
        aj.sample_posterior(NOT_AN_OUTLINE, L0, **kwargs)
    assert "\n" not in str(err.value)


def test_the_cli_and_the_library_share_the_default_target_acceptance():
    # the CLI does not import the sampler to build its parser, so the default is written twice
    from antherjax.fit.chains import TARGET_ACCEPT

    args = build_parser().parse_args(["posterior", "wall.csv", "--L0", "2000"])
    assert args.target_accept == TARGET_ACCEPT
    assert inspect.signature(aj.sample_posterior).parameters["target_accept"].default == TARGET_ACCEPT


def test_cli_bad_input_exits_2_with_one_line(capsys):
    code = main(["posterior", "missing.csv", "--L0", "2000", "--prior", "phi=9:3"])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "LO < HI" in err
    code = main(["posterior", "missing.csv", "--L0", "2000", "--draws", "0"])
    _, err = capsys.readouterr()
    assert code == 2 and "draws must be" in err
    code = main(["posterior", "missing.csv", "--L0", "2000", "--free", "lambda_plus,L1"])
    _, err = capsys.readouterr()
    assert code == 2 and "cannot fit 'L1'" in err
    code = main(["posterior", "missing.csv", "--L0", "2000", "--target-accept", "1.5"])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "target_accept must be a rate" in err


def test_corner_plot_writes_a_png(tmp_path):
    rng = np.random.default_rng(0)
    a = rng.normal(1.6, 0.03, (2, 300))
    b = 5.0 - 8.0 * (a - 1.6) + rng.normal(0, 0.02, (2, 300))
    summ = {n: {"mean": float(x.mean()), "sd": float(x.std()), "q05": float(np.quantile(x, .05)),
                "q50": float(np.median(x)), "q95": float(np.quantile(x, .95)), "rhat": 1.0,
                "ess": 500.0} for n, x in (("lambda_plus", a), ("phi", b))}
    post = Posterior(
        names=("lambda_plus", "phi"), samples={"lambda_plus": a, "phi": b},
        placement=np.zeros((2, 300, 3)), summary=summ, correlation=np.corrcoef(a.ravel(), b.ravel()),
        divergences=6, draws=300, chains=2, warmup=100, case="II", time_s=1.0, noise_um=3.0,
        priors={}, laplace={"lambda_plus": (1.6, 0.03), "phi": (5.0, 0.25)}, step_size=(0.5, 0.5),
        leapfrog_per_draw=3.0, acceptance=0.8, model_error=0.0, warnings=(), fit=None,
        divergent=a > np.quantile(a, 0.99))
    path = tmp_path / "corner.png"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = post.plot(str(path))
    assert path.stat().st_size > 10_000
    # the divergent draws (the 1 % largest λ0⁺ here) are marked, every one of them
    marks = [line for ax in fig.axes for line in ax.get_lines() if line.get_label() == "divergent"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == int(post.divergent.sum()) == 6
    assert "6 divergences (orange ×)" in fig._suptitle.get_text()
    plt.close(fig)
    assert set(post.to_dict()) >= {"params", "correlation", "divergences", "draws", "chains",
                                   "case", "time_s"}
    assert set(post.to_dict()["params"]["phi"]) == {"mean", "sd", "q05", "q50", "q95", "rhat",
                                                    "ess"}


def test_the_point_fits_warnings_are_carried_once():
    from types import SimpleNamespace

    from antherjax.fit.diagnostics import DOWN_WEIGHTED
    from antherjax.fit.posterior import fit_notes

    reversed_ = "the outline runs from the tip to the base (...)"
    outliers = "2 of 60 points are outliers (...): points 4, 9" + DOWN_WEIGHTED
    good = SimpleNamespace(adequate=True, warnings=(outliers, reversed_))
    notes = fit_notes(good)
    assert notes == ["point fit: 2 of 60 points are outliers (...): points 4, 9; mis-clicks? "
                     "they are left out of the likelihood", f"point fit: {reversed_}"]
    # an inadequate fit: its reason first, once, then the rest
    units = "traced length 10x the fitted wall: wrong units or a wrong L0?"
    bad = SimpleNamespace(adequate=False, warnings=("the rms is 9x the noise", units, reversed_))
    notes = fit_notes(bad)
    assert notes[0].startswith(f"the point fit this posterior starts from is not adequate "
                               f"({units})")
    assert notes[1:] == ["point fit: the rms is 9x the noise", f"point fit: {reversed_}"]


# ----------------------------------------------------------------------------- sampling
@pytest.fixture(scope="module")
def synthetic(lily, lily_transitions):
    out, eq = aj.synthetic_outline(lily, 1.5, L0, n=60, noise_um=3.0, rotation=0.4, seed=3,
                                   transitions=lily_transitions)
    assert eq.case == "II"
    fit = aj.fit_outline(out, L0, lily, free=("lambda_plus", "phi"))
    return out, fit


@pytest.mark.slow
def test_fixed_grid_wall_matches_the_adaptive_one(synthetic):
    _, fit = synthetic
    assert fast_wall_error(fit, L0) < 1e-3  # µm, on a 2 mm wall


@pytest.mark.slow
def test_posterior_recovers_the_truth_and_mixes(synthetic, lily):
    out, fit = synthetic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=1000,
                                   chains=2, seed=1, fit=fit)
    truth = {"lambda_plus": 1.5, "phi": 5.0}
    for name, value in truth.items():
        s = post.summary[name]
        assert abs(s["mean"] - value) < 3 * s["sd"], (name, s)
        # The λ0⁺–Φ ridge (ESS ≈ 500 of 2000 measured, 2026-12-20): R-hat, ESS > 50.
        assert s["rhat"] < 1.05 and s["ess"] > 50, (name, s)
        assert s["q05"] < s["q50"] < s["q95"]
    assert post.divergences <= 4
    assert post.divergent.shape == (post.chains, post.draws)
    assert post.opened.shape == post.divergent.shape and not post.opened.any()
    assert int(post.divergent.sum()) == post.divergences
    assert post.correlation[0, 1] < -0.9  # the λ0⁺–Φ ridge
    assert post.model_error < 0.1  # fixed-grid vs exact log-likelihood at checked draws
    assert post.samples["phi"].shape == (2, 1000) and post.case == fit.case

    # A prior override is honoured: a narrow Φ prior confines Φ and, along the ridge, λ0⁺.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        narrow = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=250,
                                     chains=2, warmup=150, seed=2, fit=fit,
                                     prior=f"phi={0.98 * fit.values['phi']}:"
                                           f"{1.02 * fit.values['phi']}")
    phi = narrow.samples["phi"]
    assert phi.min() > 0.98 * fit.values["phi"] and phi.max() < 1.02 * fit.values["phi"]
    assert narrow.summary["lambda_plus"]["sd"] < 0.5 * post.summary["lambda_plus"]["sd"]
    assert narrow.priors["phi"].low == pytest.approx(0.98 * fit.values["phi"])


@pytest.mark.slow
def test_the_chunks_are_sized_to_the_draws_asked_for(synthetic, lily, monkeypatch):
    # 130 draws in chunks of at most 50: three chunks of 44 (132 drawn, 130 kept), not three of
    # 50 (150 drawn): the last chunk overruns by fewer draws than there are chunks.
    from antherjax.fit import chains

    out, fit = synthetic
    sizes = []
    real = chains.draw

    def spy(*args):
        sizes.append(args[-1])
        return real(*args)

    monkeypatch.setattr(chains, "draw", spy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=130,
                                   chains=2, warmup=100, chunk=50, seed=0, fit=fit)
    assert sorted(sizes) == [44] * 6
    assert post.samples["phi"].shape == (2, 130)


def ridge_posterior(out, lily, draws, seed):
    """2 chains of (λ0⁺, Φ), the warnings (checked by other tests) silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=draws,
                                   chains=2, seed=seed)


@pytest.mark.slow
def test_the_curled_walls_ridge_mixes(lily):
    # The curled demo wall's λ0⁺–Φ ridge runs from λ0⁺ ≈ 1.75 to the prior bound 2, narrow
    # (sd of log Φ(λ0⁺ − λ0⁻) 0.003) and curved in the sampler's logit coordinates: with the
    # Laplace metric alone the two chains stayed in different stretches of it (R-hat 1.5–2.6,
    # ESS 1–2 of 2000 draws in seeds 0–2). Sheared straight (fit.ridge), they agree.
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    out = aj.read_outline(root / "data/demo/lily_curled_case_i.csv")
    post = ridge_posterior(out, lily, draws=500, seed=0)
    assert post.case == "I"
    for name in post.names:
        s = post.summary[name]
        assert s["rhat"] < 1.05 and s["ess"] > 100, (name, s)
    lam = post.samples["lambda_plus"]
    assert lam.max() > 1.95 and lam.min() < 1.8  # both ends of the ridge are reached


def test_a_nearly_singular_laplace_precision_is_damped_and_others_are_kept():
    from antherjax.fit.posterior import LAPLACE_COND, LAPLACE_DAMP, regularized_cov

    rng = np.random.default_rng(4)
    q, _ = np.linalg.qr(rng.standard_normal((5, 5)))
    good = (q * [0.3, 5e3, 1e5, 3e6, 3e7]) @ q.T  # the closed demo wall's spectrum
    assert np.allclose(regularized_cov(good), np.linalg.inv(good), rtol=1e-9)
    near = (q * [5e-5, 0.5, 1.5e5, 8e6, 3.5e7]) @ q.T  # the evenly clicked open wall's
    cov = regularized_cov(near)
    damped = near + LAPLACE_DAMP * np.diag(np.diag(near))
    assert np.allclose(cov, np.linalg.inv(damped), rtol=1e-9)
    assert np.linalg.eigvalsh(cov).max() < 1e-3 * np.linalg.eigvalsh(np.linalg.inv(near)).max()
    singular = (q * [0.0, 0.5, 1.5e5, 8e6, 3.5e7]) @ q.T  # a direction no point sees
    assert np.all(np.isfinite(regularized_cov(singular)))
    assert np.linalg.cond(good) < LAPLACE_COND < np.linalg.cond(near)
    assert regularized_cov(-good) is None and regularized_cov(np.full((5, 5), np.nan)) is None


@pytest.mark.slow
def test_an_evenly_clicked_open_wall_is_sampled(lily, lily_transitions):
    # The open demo wall clicked evenly (data/make_demo.py --even): a circular arc, which
    # slides along its circle at second order only, so its Gauss–Newton precision was nearly
    # singular (condition number 6.4e11) and the whitening broke: λ0⁺ pinned at its prior
    # bound with sd 4e-6, R-hat 20, step sizes 0.002. Damped (regularized_cov): R-hat 1.000.
    out, _ = aj.synthetic_outline(lily, 1.25, L0, n=60, noise_um=3.0, rotation=-0.3,
                                  translation_um=(400.0, 900.0), seed=12,
                                  transitions=lily_transitions)
    post = ridge_posterior(out, lily, draws=300, seed=1)
    assert post.case == "III"
    for name in post.names:
        assert post.summary[name]["rhat"] < 1.05, (name, post.summary[name])
    assert min(post.step_size) > 0.01
    # Only Φ(λ0⁺ − λ0⁻)/(1 + β) is determined: the draws run along the whole ridge.
    lam = post.samples["lambda_plus"]
    assert lam.std() > 0.1 and lam.min() < 1.3 and lam.max() > 1.9


@pytest.mark.slow
def test_a_wall_just_closed_is_sampled_across_the_opening(lily, lily_transitions):
    # A case II wall 0.005 in λ0⁺ above the opening (contact force 0.04): part of its
    # posterior has the wall open. The case II likelihood alone fell to −∞ there, a cliff
    # where the outline fits both (80 divergent transitions of 1000, measured 2026-12-20);
    # opened to case III's free arc it goes on, and the draws there are named.
    out, eq = aj.synthetic_outline(lily, float(lily_transitions.opening) + 0.005, L0, n=60,
                                   noise_um=3.0, rotation=0.4, seed=3,
                                   transitions=lily_transitions)
    assert eq.case == "II"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=500,
                                   chains=2, seed=0)
    assert post.case == "II" and post.opened.shape == (2, 500)
    assert post.opened.any() and not post.opened.all()
    assert post.divergences <= 10
    assert post.model_error < 0.1  # the exact wall opens too
    assert any("draws are open walls" in w for w in post.warnings)
    assert post.to_dict()["opened"] == int(post.opened.sum())


@pytest.mark.slow
def test_an_inadequate_point_fit_is_named_in_the_warnings(synthetic, lily):
    import dataclasses

    out, fit = synthetic
    bad = dataclasses.replace(fit, adequate=False, warnings=("the rms is 9x the noise",))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=250,
                                   chains=2, warmup=150, seed=2, fit=bad)
    assert any("not adequate (the rms is 9x the noise)" in w for w in post.warnings)
    ok = [w for w in post.warnings if "adequate" in w]
    assert len(ok) == 1


@pytest.mark.slow
def test_draws_the_exact_wall_excludes_are_flagged(synthetic, lily, monkeypatch):
    # The check re-evaluates draws with the exact wall; a draw finite on the fixed grid but
    # −∞ there (no admissible equilibrium of the case) is the worst disagreement, not one
    # to leave out of model_error. Simulated: the exact wall refuses every third checked draw.
    from antherjax.fit import posterior as post_mod
    from antherjax.fit.curve import WallSpec

    real = post_mod.ll_batch
    calls = []

    def refusing(z, target, fmap, spec):
        v = np.array(real(z, target, fmap, spec))
        if isinstance(spec, WallSpec) and len(v) > 1:  # the check, not σ's single point
            v[::3] = -np.inf
            calls.append(len(v))
        return v

    monkeypatch.setattr(post_mod, "ll_batch", refusing)
    out, fit = synthetic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), draws=250,
                                   chains=2, warmup=150, seed=2, fit=fit)
    assert calls == [40]
    assert post.model_error == np.inf and post.to_dict()["model_error"] is None
    json.dumps(post.to_dict(), allow_nan=False)
    assert any(w.startswith("14 of 40 checked draws lie where the exact wall has no "
                            "admissible case II") for w in post.warnings)


@pytest.mark.slow
def test_a_refused_start_names_why_and_widens_the_prior_only_for_an_adequate_fit(synthetic, lily):
    import dataclasses

    out, fit = synthetic
    units = "traced length 10x the fitted wall: wrong units or a wrong L0?"
    bad = dataclasses.replace(fit, lambda_plus=3.0, adequate=False,
                              warnings=("the rms is 9x the noise", units))
    with pytest.raises(aj.ParameterError) as err:
        aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), fit=bad)
    msg = str(err.value)
    assert "lambda_plus = 3 lies outside its prior 0.5:2" in msg and "\n" not in msg
    assert msg.endswith(f"the point fit is not adequate: {units}")
    assert "prior=" not in msg  # no wider prior rescues a fit that misdescribes its outline
    good = dataclasses.replace(bad, adequate=True, warnings=())
    with pytest.raises(aj.ParameterError) as err:
        aj.sample_posterior(out, L0, lily, free=("lambda_plus", "phi"), fit=good)
    msg = str(err.value)
    assert "lambda_plus = 3 lies outside its prior 0.5:2" in msg and "\n" not in msg
    assert msg.endswith("prior='lambda_plus=0.5:3.3' (--prior lambda_plus=0.5:3.3), if that is "
                        "physical; or check the point fit")


@pytest.mark.slow
def test_cli_posterior_json(tmp_path, capsys):
    path = "data/demo/lily_closed_case_ii.csv"
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    # traced tip -> base, as users sometimes do: the point fit's warning reaches the posterior
    lines = (root / path).read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")] + ["x,y"]
    rows = [ln for ln in lines if ln and not ln.startswith("#") and ln != "x,y"]
    flipped = tmp_path / "tip_to_base.csv"
    flipped.write_text("\n".join(head + rows[::-1]) + "\n")
    plot = tmp_path / "corner.png"
    code = main(["posterior", str(flipped), "--L0", "2000", "--draws", "200", "--warmup",
                 "150", "--prior", "phi=1:50", "--plot", str(plot), "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    data = json.loads(out)
    assert data["draws"] == 200 and data["chains"] == 2 and data["case"] == "II"
    assert set(data["params"]) == {"lambda_plus", "phi"}
    assert data["priors"]["phi"] == {"kind": "log-uniform", "low": 1.0, "high": 50.0}
    assert data["correlation"]["phi"]["lambda_plus"] < -0.9
    assert isinstance(data["divergences"], int) and data["time_s"] > 0
    assert plot.stat().st_size > 10_000
    assert any(w.startswith("point fit: the outline runs from the tip to the base")
               for w in data["warnings"])
    # An ESS warning for exactly the parameters whose ESS is low, each with its advice.
    from antherjax.fit.posterior import ESS_WARN, MORE_DRAWS

    ess_notes = {w.split()[4]: w for w in data["warnings"]
                 if w.startswith("effective sample size of ")}
    assert set(ess_notes) == {n for n, q in data["params"].items() if q["ess"] < ESS_WARN}
    assert all(w.endswith(MORE_DRAWS) for w in ess_notes.values())


@pytest.mark.slow
def test_cli_posterior_ctrl_c_keeps_the_finished_draws(capsys, monkeypatch):
    import pathlib

    from antherjax.fit import chains
    from helpers import interrupt_once_every_thread_has_run

    # Ctrl-C once every chain has finished a chunk (of 2 of 250 draws a chain; counting
    # chunks alone once fired before the slower chain had one, and nothing could be kept)
    draw = interrupt_once_every_thread_has_run(chains.draw, 2)
    monkeypatch.setattr(chains, "draw", draw)
    root = pathlib.Path(__file__).resolve().parents[2]
    code = main(["posterior", str(root / "data/demo/lily_closed_case_ii.csv"), "--L0", "2000",
                 "--draws", "500", "--warmup", "150", "--json"])
    out, err = capsys.readouterr()
    assert code == 130
    assert "interrupted; the summary is of the first 250 draws of each chain" in err
    data = json.loads(out)
    assert data["interrupted"] is True and data["draws"] == 250 and data["chains"] == 2
    assert any("interrupted (Ctrl-C) after 250 of 500 draws" in w for w in data["warnings"])
    assert all(math.isfinite(data["params"][n]["mean"]) for n in ("lambda_plus", "phi"))


def test_the_wall_length_comes_from_the_files_L0_um_line_when_not_given(monkeypatch):
    # As in the fit (issue 13, item 7): `--L0` may be left out where the file says it.
    import antherjax.fit.single as single

    seen = []

    def stop(outline, L0_um, *args, **kwargs):
        seen.append(L0_um)
        raise aj.ConvergenceError("stopped by the test")

    monkeypatch.setattr(single, "fit_outline", stop)
    out = aj.read_outline(os.path.join(DEMO, "lily_closed_case_ii.csv"))
    with pytest.raises(aj.ConvergenceError, match="stopped by the test"):
        aj.sample_posterior(out, None)
    assert seen == [float(out.metadata["L0_um"])]
    with pytest.raises(aj.ParameterError, match="no wall length") as err:
        aj.sample_posterior(np.asarray(out.xy), None)
    assert "\n" not in str(err.value)
    args = build_parser().parse_args(["posterior", "wall.csv"])
    assert args.L0 is None
