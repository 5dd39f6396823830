"""The posterior's fixed-grid log density (fit.likelihood): its gradient, taken in forward mode
through the implicit fixed-grid solve, against central finite differences of its value, in
each case, at the point fit and away from it (where Newton starts from a worse guess)."""

import numpy as np
import pytest

import antherjax as aj
from antherjax.fit.free import FreeMap
from antherjax.fit.likelihood import value_and_grad_batch
from antherjax.fit.posterior import posterior_setup
from antherjax.fit.priors import parse_priors

L0 = 2000.0


def setup_of(lily, transitions, lam, case):
    out, eq = aj.synthetic_outline(lily, lam, L0, n=40, noise_um=2.0, rotation=0.3, seed=5,
                                   transitions=transitions)
    assert eq.case == case
    fmap = FreeMap.of(("lambda_plus", "phi"))
    fit = aj.fit_outline(out, L0, lily, free=fmap.names, cases=(case,))
    return posterior_setup(out, L0, lily, fit, fmap, parse_priors(fmap, None))


CASES = {"I": 1.9, "II": 1.5, "III": 1.3}


@pytest.fixture(scope="module", params=list(CASES))
def setup(request, lily, lily_transitions):
    return setup_of(lily, lily_transitions, CASES[request.param], request.param)


@pytest.fixture(scope="module")
def case_ii(lily, lily_transitions):
    return setup_of(lily, lily_transitions, CASES["II"], "II")


@pytest.mark.parametrize("offset", [0.0, 1.0])
def test_log_density_gradient_matches_finite_differences(setup, offset):
    s = setup
    rng = np.random.default_rng(0)
    # away from the fit by ~1e-2 on the sampler's scale in every coordinate (λ0⁺, Φ,
    # rotation, tx, ty), a few posterior standard deviations of this outline
    theta = s.theta0 + offset * 1e-2 * rng.normal(size=s.theta0.shape) * np.array(
        [1.0, 1.0, 0.1, 0.01, 0.01])
    v, g = (np.asarray(a)[0] for a in value_and_grad_batch(theta[None], s.target,
                                                           FreeMap.of(("lambda_plus", "phi")),
                                                           s.fast))
    assert np.isfinite(v)
    h = 1e-6
    pts = theta[None] + h * np.concatenate([np.eye(len(theta)), -np.eye(len(theta))])
    vals = np.asarray(value_and_grad_batch(pts, s.target, FreeMap.of(("lambda_plus", "phi")),
                                           s.fast)[0])
    fd = (vals[:len(theta)] - vals[len(theta):]) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(g)))


#: Moves in λ0⁺ along the ridge, per case (s.exact.case). Cases I and II: −0.25 and −0.3,
#: where a fixed 3 Newton steps from the point fit's guess failed; case II −0.35 and −0.4,
#: where 12 steps from it failed too (both walls are admissible there: the anchors along the
#: ridge reach them). Case III (closed form, no Newton) from 1.3 can go less far before λ0⁺
#: nears λ0⁻ = 1 and Φ leaves its prior.
RIDGE_MOVES = {1: (-0.25, -0.3, -0.4), 2: (-0.25, -0.3, -0.4), 3: (-0.1, -0.15, -0.2)}


@pytest.mark.parametrize("far", [0, 1, 2], ids=["far", "farther", "farthest"])
def test_the_wall_is_solved_far_along_the_ridge(setup, far):
    # Newton starts from the nearest anchor's first-order guess, whose error grows as
    # |p − p_a|²: from the point fit's alone the solve failed here (−∞, counted as
    # divergences), as it did inside the reach of the demo walls' posteriors. The fixed-grid
    # log-likelihood must be finite and agree with the exact adaptive wall's.
    from antherjax.fit.likelihood import ll_batch, to_z
    from antherjax.fit.ridge import along_ridge

    s = setup
    fmap = FreeMap.of(("lambda_plus", "phi"))
    theta = along_ridge(s.theta0, s.target, fmap, RIDGE_MOVES[s.exact.case][far])
    assert np.all(np.isfinite(theta))  # inside the prior
    z = to_z(theta, s.target, fmap.size)[None]
    fast = float(ll_batch(z, s.target, fmap, s.fast)[0])
    exact = float(ll_batch(z, s.target, fmap, s.exact)[0])
    assert np.isfinite(exact)
    assert fast == pytest.approx(exact, abs=0.05 + 1e-3 * abs(exact))


def test_case_ii_opens_to_the_free_arc_where_its_contact_force_turns_negative(
        case_ii, lily, lily_transitions):
    # Below the opening λ0⁺ case II's contact force is negative (inadmissible) and the wall
    # is the free arc of case III; the two coincide at the opening (F = 0). A case II
    # posterior whose likelihood stopped there was cut off by a cliff (−∞) where the outline
    # fits both; with `opens` it goes on, continuously, on the arc.
    import jax.numpy as jnp

    from antherjax.fit.likelihood import fast_wall, ll_batch, nearest_anchor, open_arc
    from antherjax.model import rod

    s = case_ii
    fmap = FreeMap.of(("lambda_plus", "phi"))
    lam_open = float(lily_transitions.opening)  # at the lily's parameters, Φ its own
    p_lily = np.array(s.target.p_base)
    p_lily[rod.PHI] = lily.phi

    def z_at(lam):
        z = np.array(s.theta0)
        z[0], z[1] = np.log(lam), np.log(lily.phi)
        return z[None]

    def p_at(lam):
        p = p_lily.copy()
        p[rod.LAMBDA_PLUS] = lam
        return jnp.asarray(p)

    below, above = lam_open - 1e-4, lam_open + 1e-4
    # the fixed-grid wall opens within 1e-5 of the exact opening too (RK4 on 16 steps)
    forces = [float(fast_wall(p_at(lam_open + h), *nearest_anchor(s.target.anchor,
                                                                 p_at(lam_open + h)),
                              s.fast).u[1]) for h in (-1e-5, 1e-5)]
    assert forces[0] < 0 < forces[1]
    shut = s.fast._replace(opens=False)
    w_shut = fast_wall(p_at(below), *nearest_anchor(s.target.anchor, p_at(below)), shut)
    assert not bool(w_shut.ok) and float(w_shut.u[1]) < 0  # F < 0: case II inadmissible
    w = fast_wall(p_at(below), *nearest_anchor(s.target.anchor, p_at(below)), s.fast)
    arc, arc_ok = open_arc(p_at(below), s.fast)
    assert bool(w.ok) and bool(arc_ok)
    np.testing.assert_array_equal(np.asarray(w.curve.nodes), np.asarray(arc.nodes))
    # continuous across the opening: case II's wall just above it is the arc just below
    w_above = fast_wall(p_at(above), *nearest_anchor(s.target.anchor, p_at(above)), s.fast)
    assert bool(w_above.ok) and 0 < float(w_above.u[1]) < 1e-2
    assert np.max(np.abs(np.asarray(w_above.curve.nodes) - np.asarray(arc.nodes))) < 1e-3
    # and so is the likelihood, on the fixed-grid and on the exact wall: its change across
    # the opening shrinks with the step (a kink there, not a jump)
    for spec in (s.fast, s.exact):
        def across(h):
            lo, hi = (float(ll_batch(jnp.asarray(z_at(lam)), s.target, fmap, spec)[0])
                      for lam in (lam_open - h, lam_open + h))
            assert np.isfinite(lo) and np.isfinite(hi)
            return abs(lo - hi)

        assert across(1e-5) < 0.2 * across(1e-4), spec
    assert float(ll_batch(jnp.asarray(z_at(below)), s.target, fmap, shut)[0]) == -np.inf


@pytest.mark.parametrize("move", [0.0, -0.25])
def test_the_chord_steps_reach_the_plain_newton_root(setup, move):
    # Newton's later steps reuse the last Jacobian (chord steps, CHORD_BELOW): they must land
    # on the root that plain Newton, iterated to rounding from the same guess, finds; and the
    # wall built on it must be the same to rounding.
    import jax.numpy as jnp

    from antherjax.fit.likelihood import (nearest_anchor, newton_root, small_solve, to_z,
                                          value_and_jac_u)
    from antherjax.fit.ridge import along_ridge

    s = setup
    if s.exact.case == 3:
        pytest.skip("case III is a closed form: no Newton solve")
    fmap = FreeMap.of(("lambda_plus", "phi"))
    theta = along_ridge(s.theta0, s.target, fmap, move)
    p, _, _ = fmap.unpack(to_z(theta, s.target, fmap.size), s.target.p_base)
    p_a, u_a, sens = nearest_anchor(s.target.anchor, p)
    guess = u_a + sens @ (p - p_a)
    static = (s.fast.case, s.fast.formulation, s.fast.n_steps, s.fast.numerics)
    u, path, delta = newton_root(static, None, guess, p)
    assert float(delta) < s.fast.numerics.newton_tol
    ref = guess
    for _ in range(12):  # plain Newton, a fresh Jacobian every step
        (r, ref_path), (jr, _) = value_and_jac_u(ref, p, static)
        ref = ref - small_solve(jr, r)
    (r, ref_path), _ = value_and_jac_u(ref, p, static)
    assert float(jnp.max(jnp.abs(r))) < 1e-12
    np.testing.assert_allclose(np.asarray(u), np.asarray(ref), rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.asarray(path), np.asarray(ref_path), rtol=0, atol=1e-11)


def test_the_tangent_along_the_free_entries_is_the_full_one(setup):
    # FastWall.varies: the implicit tangent's last pass carries only the free entries of p.
    # Along them the wall's and the unknowns' derivatives must be the full tangent's; the
    # solve's unknowns do not move with the other entries (held fixed: the posterior moves
    # only the free ones).
    import jax
    import jax.numpy as jnp

    from antherjax.fit.likelihood import fast_wall, nearest_anchor, to_z

    s = setup
    fmap = FreeMap.of(("lambda_plus", "phi"))
    assert s.fast.varies == fmap.packed and len(fmap.packed) == 2
    p, _, _ = fmap.unpack(to_z(jnp.asarray(s.theta0), s.target, fmap.size), s.target.p_base)
    anchor = nearest_anchor(s.target.anchor, p)

    def wall(pp, spec):
        w = fast_wall(pp, *anchor, spec)
        return w.curve.nodes, w.u

    (full_x, full_u), (part_x, part_u) = (
        (np.asarray(a) for a in jax.jacfwd(wall)(p, spec))
        for spec in (s.fast._replace(varies=None), s.fast))
    free = list(fmap.packed)
    fixed = [i for i in range(p.shape[0]) if i not in free]
    assert np.max(np.abs(full_x[..., free])) > 1e-3
    np.testing.assert_allclose(part_x[..., free], full_x[..., free], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(part_u[..., free], full_u[..., free], rtol=1e-12, atol=1e-14)
    assert np.all(part_u[..., fixed] == 0.0)
    if s.fast.case != 3:  # case III has no unknowns
        assert np.max(np.abs(full_u[..., fixed])) > 1e-3


def test_the_loop_jacobian_is_the_forward_mode_one_to_its_difference_error(setup):
    # Newton's loop takes ∂_u R by forward differences (loop_jacobian); the implicit tangent
    # keeps forward mode. The two must agree to the differences' truncation error, ~1e-7.
    import jax.numpy as jnp

    from antherjax.fit.likelihood import (loop_jacobian, nearest_anchor, to_z,
                                          value_and_jac_u)

    s = setup
    if s.exact.case == 3:
        pytest.skip("case III is a closed form: no Newton solve")
    fmap = FreeMap.of(("lambda_plus", "phi"))
    p, _, _ = fmap.unpack(to_z(jnp.asarray(s.theta0), s.target, fmap.size), s.target.p_base)
    p_a, u_a, sens = nearest_anchor(s.target.anchor, p)
    u = u_a + sens @ (p - p_a)
    static = (s.fast.case, s.fast.formulation, s.fast.n_steps, s.fast.numerics)
    r, jac = (np.asarray(a) for a in loop_jacobian(u, p, static))
    (r_ref, _), (jac_ref, _) = value_and_jac_u(u, p, static)
    np.testing.assert_array_equal(r, np.asarray(r_ref))
    err = np.max(np.abs(jac - np.asarray(jac_ref))) / np.max(np.abs(np.asarray(jac_ref)))
    assert 0 < err < 1e-6


def test_case_iii_distances_in_closed_form_are_those_to_the_arc_s_hermite_curve(
        lily, lily_transitions):
    # The open wall's distances are the arc's own (closed form, fit.geometry.arc_distance);
    # the Hermite curve through 17 of its nodes, which they replaced, is within ~1e-7 L0 of
    # the arc, so the two agree to that, sign included, at the fit and along the ridge.
    import jax.numpy as jnp

    from antherjax.fit.geometry import to_model_frame
    from antherjax.fit.likelihood import curve_distance, distances_um, open_arc, to_z

    s = setup_of(lily, lily_transitions, CASES["III"], "III")
    fmap = FreeMap.of(("lambda_plus", "phi"))
    t = s.target
    for move in (0.0, 0.1, -0.1):
        theta = np.asarray(s.theta0, dtype=float).copy()
        theta[0] += move
        z = to_z(jnp.asarray(theta), t, fmap.size)
        d, ok = distances_um(z, fmap, t.p_base, t.anchor, t.data, s.fast)
        p, rot, tr = fmap.unpack(z, t.p_base)
        curve, arc_ok = open_arc(p, s.fast)
        ref = curve_distance(to_model_frame(t.data.points, rot, tr), curve) * t.data.L0_um
        assert bool(ok) and bool(arc_ok)
        assert np.max(np.abs(np.asarray(d) - np.asarray(ref))) < 1e-6 * L0
        assert np.max(np.abs(np.asarray(d))) > 1.0  # the points are µm off the wall, not on it
