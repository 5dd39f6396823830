"""The whole anther: each station is the cross-section's own transitions, the front opens from
the tips inwards, its derivative is right, and bad profiles are refused with one line."""

import math

import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.anther import anther_front
from antherjax.analysis.profile import AntherProfile, WallProperties, read_profile

NAMES = ("opening", "snap_through", "fold", "release")


@pytest.fixture(scope="module")
def profile():
    return AntherProfile.lily(5)  # L0* = 1, 1.75, 2, 1.75, 1 mm; x0* = 0.335 L0*


@pytest.fixture(scope="module")
def front(profile):
    return anther_front(profile)


def _same(a, b, tol):
    return (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= tol


def test_every_station_is_transitions_of_its_cross_section(front, profile):
    for i in range(len(profile)):
        p = front.params(i)
        L = profile.L0_um[i] / 2000.0  # Table 2 scalings from the lily's 2 mm section
        assert float(p.alpha) == pytest.approx(1000.0 * L**2, rel=1e-12)
        assert float(p.beta) == pytest.approx(0.2, rel=1e-12)
        assert float(p.phi) == pytest.approx(5.0 * L, rel=1e-12)
        assert float(p.x0) == pytest.approx(0.335, rel=1e-12)
        tr = aj.transitions(p)
        for name in NAMES:
            assert _same(float(getattr(tr, name)), float(getattr(front, name)[i]), 1e-8), name
    # The batched program gives the same numbers.
    mapped = anther_front(profile, method="map")
    for name in NAMES:
        np.testing.assert_allclose(getattr(mapped, name), getattr(front, name), rtol=0, atol=1e-10)


def test_the_anther_opens_from_its_tips_inwards(front):
    op = front.opening
    assert op[0] == op[-1] > op[1] == op[3] > op[2]  # symmetric, and the middle opens last
    assert front.z_open(op[0] + 0.01) == (0.0, 10.0)  # closed at the tips: no front yet
    left, right = front.z_open(op[2] - 0.01)
    assert left == right == 5.0  # open everywhere: the fronts met at mid-length
    left, right = front.z_open(0.5 * (op[1] + op[2]))
    assert 2.5 < left < 5.0 < right < 7.5 and left == pytest.approx(10.0 - right, abs=1e-9)
    assert list(front.is_open(0.5 * (op[1] + op[2]))) == [True, True, False, True, True]


def test_front_derivative_matches_finite_differences(front):
    lam, h = 1.55, 1e-5
    left, right = front.z_open(lam)
    lam_at, _ = front.opening_at(np.array([left, right]))
    np.testing.assert_allclose(lam_at, lam, atol=1e-10)  # the front is the threshold's root
    dleft, dright = front.dz_open(lam)
    (lp, rp), (lm, rm) = front.z_open(lam + h), front.z_open(lam - h)
    assert dleft < 0 < dright  # drier: the fronts move in
    assert dleft == pytest.approx((lp - lm) / (2 * h), rel=1e-5)
    assert dright == pytest.approx((rp - rm) / (2 * h), rel=1e-5)
    _, slope = front.opening_at(np.array([left]))
    assert dleft == pytest.approx(1.0 / slope[0], rel=1e-12)


def test_configuration_is_each_stations_equilibrium(front):
    config = front.configuration(1.5, n=11)
    assert config.cases == ["III", "II", "II", "II", "III"]
    p = front.params(1)
    eq = aj.equilibrium(p, 1.5, transitions=aj.transitions(p))
    assert config.contact_force[1] == pytest.approx(float(eq.contact_force), abs=1e-8)
    assert config.moment_base[1] == pytest.approx(float(eq.moment_base), abs=1e-8)
    np.testing.assert_allclose(config.x_um[:, 0], front.profile.x0_um, rtol=1e-12)  # clamps
    np.testing.assert_array_equal(config.y_um[0], config.y_um[-1])  # mirror-image stations


def test_to_dict_has_the_keys_and_nulls():
    # x0* fixed at 0.67 mm: the 1 mm tips can never close (Fig. S5), so they have no transitions.
    front = anther_front(AntherProfile.lily(3, x0="fixed"))
    stations = front.to_dict()["stations"]
    assert [sorted(s) for s in stations] == [sorted(
        ["z_mm", "L0_um", "x0_um", "opening", "snap_through", "fold", "release"])] * 3
    assert [s[k] for s in (stations[0],) for k in ("opening", "snap_through", "fold")] == [None] * 3
    assert stations[1]["opening"] == pytest.approx(float(front.opening[1]))
    assert front.opening[0] == math.inf and list(front.closes) == [False, True, False]
    assert list(front.is_open(1.9)) == [True, False, True]


def test_presets_reproduce_their_groups_at_two_millimetres():
    lily, mutant = WallProperties.preset("lily"), WallProperties.preset("mutant")
    assert (lily.k_minus, lily.k_plus, lily.h_m) == pytest.approx((500.0, 100.0, 5e-5))
    assert (mutant.k_minus, mutant.k_plus, mutant.h_m) == pytest.approx((500.0, 200.0, 5e-5))
    p = AntherProfile([0.0, 1.0], [2000.0, 1000.0], [670.0, 335.0]).params(mutant, 0)
    assert (float(p.alpha), float(p.beta), float(p.phi)) == pytest.approx((1000.0, 0.4, 10.0))


def test_profile_file_round_trip_and_h(tmp_path, profile):
    path = tmp_path / "p.csv"
    profile.to_csv(path)
    back = read_profile(path)
    np.testing.assert_array_equal(back.L0_um, profile.L0_um)
    path.write_text("# a comment\nx0_um,z_mm,L0_um,h_um\n600,0,2000,25\n300,2,1000,50\n")
    p = read_profile(path).params(WallProperties.preset("lily"), 0)
    assert float(p.phi) == pytest.approx(2.5) and float(p.x0) == pytest.approx(0.3)


@pytest.mark.parametrize("z, L0, x0, message", [
    ([0, 2, 2], [1, 2, 1], [0.5] * 3, "z_mm must be strictly increasing, got z = 2 mm after 2"),
    ([0, 1, 2], [1, -2, 1], [0.5] * 3, "L0_um must be > 0, got -2 at station 1"),
    ([0, 1, 2], [1, 2, 1], [0.5, 2.5, 0.5], "x0_um must be < L0_um"),
    ([0, 1, 2], [1, np.nan, 1], [0.5] * 3, "L0_um must be finite, got nan at station 1"),
    ([0], [1], [0.5], "needs at least 2 stations"),
])
def test_bad_profiles_are_refused_in_one_line(z, L0, x0, message):
    with pytest.raises(aj.ParameterError, match=message) as err:
        AntherProfile(z, L0, x0)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("text, message", [
    ("z_mm;L0_um;x0_um\n0;2000;600\n", "not comma-separated \\(semicolons\\)"),
    ("z_mm,L0_um\n0,2000\n", "missing column\\(s\\) x0_um"),
    ("z_mm,L0_um,x0_um\n0,2000\n", "line 2: expected 3 comma-separated values"),
    ("z_mm,L0_um,x0_um\n0,2mm,600\n", "line 2: '2mm' is not a number"),
    ("z_mm,L0_um,x0_um\n", "no stations below the header"),
])
def test_malformed_profile_files_are_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(aj.InputError, match=message) as err:
        read_profile(path)
    assert "\n" not in str(err.value)
    with pytest.raises(aj.InputError, match="not found"):
        read_profile(tmp_path / "missing.csv")
