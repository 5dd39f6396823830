"""The adequacy checks: the outline's own noise level, the length and runs tests, outliers and
the direction of tracing (host-side NumPy; no fits)."""

import numpy as np
import pytest

from antherjax.fit.diagnostics import (
    LENGTH_RANGE, diagnose, leverage, outline_noise, robust_scale, runs_z, traced_length,
)


def _arc(n=80, noise=0.0, seed=0, radius=400.0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 3.0, n))
    xy = np.stack([radius * np.cos(t), radius * np.sin(t)], -1)
    return xy + noise * rng.standard_normal(xy.shape), t


@pytest.mark.parametrize("noise", [1.0, 3.0, 10.0])
def test_noise_of_an_unevenly_clicked_curve_is_estimated(noise):
    est = [outline_noise(_arc(noise=noise, seed=s)[0]) for s in range(10)]
    assert np.median(est) == pytest.approx(noise, rel=0.2)


def test_noise_estimate_is_not_inflated_much_by_a_few_misclicks():
    xy, _ = _arc(noise=3.0, seed=1)
    bad = xy.copy()
    bad[[10, 30, 50, 70]] += 150.0
    assert outline_noise(bad) < 1.6 * outline_noise(xy)


def test_runs_and_scale():
    assert runs_z(np.tile([1, -1], 20)) > 3  # alternating: too many runs
    assert runs_z(np.repeat([1, -1], 20)) < -5  # two runs: systematic
    rng = np.random.default_rng(0)
    assert abs(runs_z(np.sign(rng.standard_normal(400)))) < 3
    assert robust_scale(3.0 * rng.standard_normal(4000)) == pytest.approx(3.0, rel=0.05)


def test_traced_length_removes_the_noise_inflation():
    clean, _ = _arc(n=150, seed=2)  # 8 µm apart on average, 3 µm of noise
    noisy, _ = _arc(n=150, noise=3.0, seed=2)
    true = traced_length(clean, 0.0)
    raw = traced_length(noisy, 0.0)
    assert raw > 1.05 * true  # dense clicking: noise lengthens the polyline
    assert abs(traced_length(noisy, outline_noise(noisy)) - true) < 0.3 * (raw - true)


def _model_wall(radius=400.0, L0=1000.0):
    """A model-frame arc (L0 units) sampled at equally spaced s, and the same in µm."""
    s = np.linspace(0.0, 1.0, 161)
    t = 3.0 * s
    return radius * np.cos(t) / L0, radius * np.sin(t) / L0, t


def test_good_outline_is_adequate_and_bad_ones_are_not():
    x, y, _ = _model_wall()
    xy, t = _arc(noise=3.0, seed=3)
    d = np.random.default_rng(3).normal(0.0, 3.0, len(xy))
    good = diagnose(xy, d, t / 3.0, x, y, 1000.0, converged=True)
    assert good.adequate and good.warnings == () and good.outliers == ()
    assert LENGTH_RANGE[0] < good.length_ratio < LENGTH_RANGE[1]
    # Wrong units: the same points ten times larger against the same wall.
    big = diagnose(10 * xy, 10 * d, t / 3.0, x, y, 1000.0, converged=True)
    assert not big.adequate and any("wrong units" in w for w in big.warnings)
    # Millimetres read as µm: a speck on the wall, whose tiny stretch of wall it matches in
    # length; only its share of the whole wall (0.1 %) gives it away.
    speck = 0.5 + t / 3000.0
    small = diagnose(xy / 1000, d / 1000, speck, x, y, 1000.0, converged=True)
    assert not small.adequate and any("of the 1200 um wall" in w for w in small.warnings)
    # A systematic misfit: the residuals follow a smooth bump.
    bump = 12.0 * np.sin(2 * t) + d
    sys_ = diagnose(xy, bump, t / 3.0, x, y, 1000.0, converged=True)
    assert not sys_.adequate and any("runs" in w or "tracing noise" in w for w in sys_.warnings)
    # A point cloud.
    rng = np.random.default_rng(4)
    cloud = rng.uniform(0, 800, (80, 2))
    bad = diagnose(cloud, rng.normal(0, 150, 80), rng.uniform(0, 1, 80), x, y, 1000.0,
                   converged=True)
    assert not bad.adequate and any("smooth curve" in w for w in bad.warnings)


def test_outliers_and_reversed_order_are_warnings_that_keep_it_adequate():
    x, y, _ = _model_wall()
    xy, t = _arc(noise=3.0, seed=5)
    d = np.random.default_rng(5).normal(0.0, 3.0, len(xy))
    d[[7, 40]] = [150.0, -120.0]
    xy[[7, 40]] += 150.0
    rev = diagnose(xy[::-1], d[::-1], (t / 3.0)[::-1], x, y, 1000.0, converged=True)
    assert rev.reversed and rev.adequate
    assert rev.outliers == (len(xy) - 41, len(xy) - 8)
    assert any("tip to the base" in w for w in rev.warnings)
    assert any("2 of 80 points are outliers" in w for w in rev.warnings)
    assert not diagnose(xy, d, t / 3.0, x, y, 1000.0, converged=False).adequate
    # The same outliers pull a plain least-squares fit: then they make it inadequate.
    plain = diagnose(xy, d, t / 3.0, x, y, 1000.0, converged=True, robust=False)
    assert not plain.adequate and any("pull this least-squares fit" in w for w in plain.warnings)


def test_leverage_is_the_hat_matrix_diagonal():
    rng = np.random.default_rng(7)
    jac = rng.standard_normal((30, 4))
    hat = jac @ np.linalg.solve(jac.T @ jac, jac.T)
    h = leverage(jac)
    assert np.allclose(h, np.diag(hat), atol=1e-12)
    assert h.sum() == pytest.approx(4.0) and np.all((h >= 0) & (h <= 1 + 1e-12))
    # A column that only one row sees: that row fixes its direction alone (h = 1), and a
    # rank-deficient Jacobian (a repeated column) gives the projection on its span.
    lone = np.column_stack([jac, np.eye(30)[:, 12]])
    assert leverage(lone)[12] == pytest.approx(1.0)
    assert leverage(np.column_stack([jac, jac[:, :1]])).sum() == pytest.approx(4.0)
    assert not leverage(np.full((5, 2), np.nan)).any()  # not finite: nothing named


def test_a_lone_point_that_fixes_the_fit_is_named_and_a_crowded_one_is_not():
    x, y, _ = _model_wall()
    xy, t = _arc(noise=3.0, seed=5)
    d = np.random.default_rng(5).normal(0.0, 3.0, len(xy))
    lev = np.full(len(xy), 0.05)
    lev[[0, 40]] = 0.97  # point 0 with the usual spacing, point 40 isolated
    xy[40] += 300.0 * (xy[40] - xy[39]) / np.hypot(*(xy[40] - xy[39]))
    res = diagnose(xy, d, t / 3.0, x, y, 1000.0, converged=True, lev=lev)
    named = [w for w in res.warnings if "fixes a direction" in w]
    assert len(named) == 1 and named[0].startswith("point 40 fixes") and "0.970" in named[0]
    assert "3.0% of itself" in named[0]
    assert res.leverage_max == pytest.approx(0.97) and res.to_dict()["leverage_max"] == 0.97
    assert diagnose(xy, d, t / 3.0, x, y, 1000.0, converged=True).to_dict()["leverage_max"] is None
