import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from helpers import reintegrate_bc
from antherjax import cache
from antherjax.model import rod
from antherjax.solvers.numerics import Numerics


@pytest.mark.parametrize(
    "lam, path, case",
    [
        (1.9, "dehydration", "I"),
        (1.7, "dehydration", "I"),  # above the snap-through (1.679): still curled
        (1.7, "rehydration", "II"),  # below the fold (1.829): still tips touching
        (1.8, "rehydration", "II"),
        (1.85, "rehydration", "I"),
        (1.6, "dehydration", "II"),
        (1.6, "rehydration", "II"),
        (1.3, "dehydration", "III"),
        (0.56, "rehydration", "III"),
        (2.4, "dehydration", "III"),  # above the release (2.34): the unloaded wall coils in x > 0
    ],
)
def test_path_picks_the_case_of_figure_2b(lily, lily_transitions, lam, path, case):
    eq = aj.equilibrium(lily, lam, path=path, transitions=lily_transitions)
    assert eq.case == case
    assert eq.converged and bool(eq.stable)
    if case != "III":
        assert reintegrate_bc(eq) < 1e-8
        assert float(eq.contact_force) > 0


def test_hysteresis_window_has_two_stable_states(lily, lily_transitions):
    dry = aj.equilibrium(lily, 1.75, path="dehydration", transitions=lily_transitions)
    wet = aj.equilibrium(lily, 1.75, path="rehydration", transitions=lily_transitions)
    assert (dry.case, wet.case) == ("I", "II")
    # Fig. 2b: the curled state meets the symmetry line much lower than the tips-touching one.
    assert float(dry.y_symmetry) < 0.5 < float(wet.y_symmetry)


def test_without_transitions_gives_the_same_answer(lily, lily_transitions):
    a = aj.equilibrium(lily, 1.62)
    b = aj.equilibrium(lily, 1.62, transitions=lily_transitions)
    assert float(a.contact_force) == pytest.approx(float(b.contact_force), rel=1e-10)


def test_case_iii_is_the_closed_form_free_arc(lily, lily_transitions):
    eq = aj.equilibrium(lily, 1.1, transitions=lily_transitions)
    lam_f = (1 + 0.2 * 1.1) / 1.2
    kappa_p = 5 * (1.1 - 1) / 1.2
    th0 = math.pi / 3
    th1 = th0 + lam_f * kappa_p
    y_tip = (math.cos(th0) - math.cos(th1)) / kappa_p
    assert float(eq.y_symmetry) == pytest.approx(y_tip, rel=1e-13)
    assert float(eq.contact_force) == 0.0 and math.isnan(float(eq.contact_s))
    shape = eq.shape(51)
    np.testing.assert_allclose(np.diff(np.asarray(shape.theta)), lam_f * kappa_p / 50, rtol=1e-12)
    assert np.all(np.asarray(shape.moment) == 0.0)


def test_case_ii_shape_meets_its_boundary_conditions(lily, lily_transitions):
    eq = aj.equilibrium(lily, 1.6, transitions=lily_transitions)
    shape = eq.shape(101)
    assert abs(float(shape.x[-1])) < 1e-9 and abs(float(shape.moment[-1])) < 1e-9
    assert float(shape.x[0]) == pytest.approx(1 / 3) and float(shape.theta[0]) == pytest.approx(math.pi / 3)
    assert float(shape.y[-1]) == pytest.approx(float(eq.y_symmetry), abs=1e-12)
    # N·t = F cos θ and λ > 0 everywhere.
    np.testing.assert_allclose(shape.tension, float(eq.contact_force) * np.cos(shape.theta), atol=1e-14)
    assert np.all(np.asarray(shape.stretch) > 0)


def test_case_i_shape_contact_and_free_tail(lily, lily_transitions):
    eq = aj.equilibrium(lily, 1.8, transitions=lily_transitions)
    sc = float(eq.contact_s)
    assert 0 < sc < 1
    shape = eq.shape(401)
    s = np.asarray(shape.s)
    tail = s > sc
    # The tail is the unloaded arc: zero moment, constant turning rate λ_f κ_p.
    lam_f, dtheta_f = map(float, rod.free_state(lily.to_vector(1.8)))
    assert np.all(np.asarray(shape.moment)[tail] == 0.0)
    ds = s[1] - s[0]
    np.testing.assert_allclose(np.diff(np.asarray(shape.theta)[tail]), dtheta_f * ds, rtol=1e-10)
    # Contact point on the symmetry line, tangent to it; the tail curls back into x > 0.
    assert float(eq.tip[0]) == pytest.approx(0.0, abs=1e-10)
    assert float(eq.tip[2]) == pytest.approx(1.5 * math.pi, abs=1e-10)
    assert np.all(np.asarray(shape.x)[tail] > 0)
    # Position is continuous across the contact point.
    k = int(np.argmax(tail))
    assert abs(float(shape.x[k]) - float(shape.x[k - 1])) < 2 * ds


@pytest.mark.parametrize("bad", [float("nan"), 0.0, -1.0, float("inf"), "wet"])
def test_bad_lambda_plus_is_a_one_line_error(lily, bad):
    with pytest.raises(aj.ParameterError) as info:
        aj.equilibrium(lily, bad)
    assert "lambda_plus" in str(info.value) and "\n" not in str(info.value)


def test_bad_path(lily):
    with pytest.raises(aj.ParameterError, match="path"):
        aj.equilibrium(lily, 1.6, path="sideways")


def test_non_convergence_is_reported_never_returned(lily, lily_transitions):
    starved = Numerics(max_newton=1)
    with pytest.raises(aj.ConvergenceError) as info:
        aj.equilibrium(lily, 1.6, transitions=lily_transitions, numerics=starved)
    assert "did not converge" in str(info.value) and "\n" not in str(info.value)
    eq = aj.equilibrium(lily, 1.6, transitions=lily_transitions, numerics=starved, throw=False)
    assert not eq.converged and int(eq.result) == 1
    # An eager gradient says the same in one line (its primal values are concrete).
    with pytest.raises(aj.ConvergenceError) as info:
        jax.grad(lambda phi: aj.equilibrium(lily.replace(phi=phi), 1.6, numerics=starved,
                                            transitions=lily_transitions).contact_force)(5.0)
    assert "did not converge" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "lam, path, numerics",
    [
        (1.9, "dehydration", Numerics()),
        (1.75, "dehydration", Numerics()),
        (1.75, "rehydration", Numerics()),
        (1.827, "rehydration", Numerics()),  # beside the fold (1.829): no chord, Newton
        (1.6, "dehydration", Numerics()),
        (1.3, "dehydration", Numerics()),
        (1.6, "dehydration", Numerics(max_newton=1)),  # result 1, decided on the host
    ],
)
def test_host_chosen_case_matches_the_traced_switch(lily, lily_transitions, lam, path, numerics):
    # A concrete call with known branches picks its case and result code on the host and
    # compiles that case alone; a traced λ0⁺ takes the lax.switch program. Same case and
    # result. The host's solve starts with the chord iteration from the family's Jacobians,
    # the traced one runs Newton: each stops within Newton's tolerance of the root (held to a
    # solve at newton_tol=1e-14), so they agree to twice it. A starved solve fails the chord
    # and runs the same single Newton step (from the family's linear guess) on both paths,
    # on the host as a second program.
    host = aj.equilibrium(lily, lam, path=path, transitions=lily_transitions,
                          numerics=numerics, throw=False)
    traced = jax.jit(lambda l: aj.equilibrium(lily, l, path=path, transitions=lily_transitions,
                                              numerics=numerics, throw=False))(lam)
    assert int(host.case_code) == int(traced.case_code)
    assert int(host.result) == int(traced.result)
    names = ("moment_base", "contact_force", "y_symmetry")
    if not host.converged:
        for name in names:
            a, b = float(getattr(host, name)), float(getattr(traced, name))
            assert a == pytest.approx(b, rel=1e-12, abs=1e-14), name
        return
    tight = aj.equilibrium(lily, lam, path=path, transitions=lily_transitions,
                           numerics=numerics._replace(newton_tol=1e-14))
    for name in names:
        a, b, ref = (float(getattr(e, name)) for e in (host, traced, tight))
        tol = numerics.newton_tol * (1 + abs(ref))
        assert abs(a - b) < 2 * tol, name
        if name != "y_symmetry":  # the unknowns, to which Newton's tolerance applies
            assert abs(a - ref) < tol and abs(b - ref) < tol, name


def test_no_recompilation_across_parameter_values(lily, lily_transitions):
    aj.equilibrium(lily, 1.6, transitions=lily_transitions)  # warm
    events = []

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            events.append(duration)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        for lam, phi in [(1.55, 5.0), (1.62, 5.1), (1.5, 4.9)]:
            params = aj.AntherParams.lily(phi=phi)
            aj.equilibrium(params, lam, transitions=lily_transitions)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert events == []


def test_repr_is_readable(lily, lily_transitions):
    text = repr(aj.equilibrium(lily, 1.6, transitions=lily_transitions))
    assert text.startswith("Equilibrium(case=II") and "contact_force=1.6876" in text


def test_the_assembled_equilibrium_is_the_constructed_one(lily, lily_transitions):
    """`assemble` unflattens a cached tree structure instead of running equinox's constructor:
    the same tree, the same leaves (also for parameters of another tree structure: the
    formulation is static)."""
    from antherjax.analysis.equilibrium import FIELDS, Equilibrium, assemble

    offset = aj.AntherParams(formulation="offset")
    for params, tr in ((lily, lily_transitions), (offset, None)):
        eq = aj.equilibrium(params, 1.6, transitions=tr)
        fields = {name: getattr(eq, name) for name in FIELDS}
        built = Equilibrium(params=params, numerics=eq.numerics, **fields)
        fast = assemble(params, eq.numerics, fields)
        assert jax.tree_util.tree_structure(fast) == jax.tree_util.tree_structure(built)
        assert all(a is b for a, b in zip(jax.tree_util.tree_leaves(fast),
                                          jax.tree_util.tree_leaves(built)))
        assert fast.case == eq.case and fast.params.formulation == params.formulation


def test_a_cached_familys_warm_path_is_kept_and_rebuilt_for_another_family(lily):
    """From the second call on, a parameter set's calls share one `WarmPath` (its cases'
    programs bound once); a family located again (another object) gets a new one; and the
    warm answers are the traced program's (Newton's tolerance apart)."""
    from antherjax.analysis import equilibrium as E, family

    family.clear_cache()
    aj.equilibrium(lily, 1.6)
    aj.equilibrium(lily, 1.6)  # the second call locates and caches the family
    key = (family.family_key(lily, Numerics()), E.export_dir())
    warm = E._warm_paths[key]
    for lam, path in ((1.55, "dehydration"), (1.9, "dehydration"), (1.3, "dehydration"),
                      (1.8, "rehydration")):
        eq = aj.equilibrium(lily, lam, path=path)
        traced = jax.jit(lambda l, path=path: aj.equilibrium(lily, l, path=path))(lam)
        assert E._warm_paths[key] is warm and eq.case == traced.case
        force = float(eq.contact_force)
        tol = 2 * Numerics().newton_tol * (1 + abs(force))
        assert force == pytest.approx(float(traced.contact_force), abs=tol)
    assert {case for case, _ in warm._calls} == {1, 2, 3}
    family.clear_cache()
    aj.equilibrium(lily, 1.6)
    aj.equilibrium(lily, 1.6)
    assert E._warm_paths[key] is not warm


def test_a_concrete_call_returns_host_fields_equal_to_the_traced_ones(lily):
    """A concrete call's fields are NumPy arrays (the warm path reads one packed vector from
    the device; the first call copies its fields once), of the traced fields' shapes and
    dtypes and, case by case, their values (Newton's tolerance apart); a traced call's are
    JAX arrays."""
    from antherjax.analysis import equilibrium as E, family

    family.clear_cache()
    for lam, path in ((1.6, "dehydration"), (1.9, "dehydration"), (1.3, "dehydration"),
                      (1.8, "rehydration")):
        traced = jax.jit(lambda l, path=path: aj.equilibrium(lily, l, path=path))(lam)
        for call in range(3):  # first call (located near λ0⁺), family located, warm path
            eq = aj.equilibrium(lily, lam, path=path)
            for name in E.FIELDS:
                host, ref = getattr(eq, name), getattr(traced, name)
                assert isinstance(host, np.ndarray) and not isinstance(host, jax.Array), name
                assert isinstance(ref, jax.Array), name
                assert host.shape == ref.shape and host.dtype == ref.dtype, (name, call)
                if host.dtype == np.float64:
                    np.testing.assert_allclose(host, ref, rtol=0, equal_nan=True,
                                               atol=2 * Numerics().newton_tol
                                               * (1 + float(np.max(np.abs(ref)))))
                else:
                    assert np.array_equal(host, ref), (name, call)
    family.clear_cache()


def test_the_warm_path_takes_parameters_held_as_jax_arrays(lily):
    """A parameter set whose fields are concrete jax arrays (set by `eqx.tree_at`, as the fit
    layer does) packs to a jax vector; its warm calls fill λ0⁺ into a NumPy copy."""
    import equinox as eqx
    import jax.numpy as jnp

    from antherjax.analysis import family

    family.clear_cache()
    held = eqx.tree_at(lambda q: q.phi, lily, jnp.float64(float(lily.phi)))
    assert isinstance(held.to_vector(1.6), jax.Array)
    reference = float(aj.equilibrium(lily, 1.6).contact_force)
    for _ in range(3):  # the first locates a little, the second the family, the third is warm
        assert float(aj.equilibrium(held, 1.6).contact_force) == pytest.approx(reference,
                                                                              rel=1e-9)


def test_a_first_call_just_above_a_snap_through_is_retried_with_the_whole_family():
    # θ0 = π/2, 1e-6 above the snap-through on dehydration (`make stress` found it): the cheap
    # location's coarse case I guess led Newton to an inadmissible state, and the first call
    # raised where the call given the transitions returns case I. A concrete first call that
    # fails is now retried with the whole family located on the host.
    from antherjax.analysis import family

    params = aj.AntherParams.lily(alpha=1000.0, beta=0.2, phi=5.0, x0=1 / 3,
                                  theta0=math.pi / 2)
    tr = aj.transitions(params)
    lam = float(tr.snap_through) + 1e-6
    ref = aj.equilibrium(params, lam, transitions=tr)
    family.clear_cache()
    first = aj.equilibrium(params, lam)
    assert first.case == ref.case == "I"
    assert float(first.contact_force) == pytest.approx(float(ref.contact_force), rel=1e-8)
    assert reintegrate_bc(first) < 1e-8


def test_starved_numerics_name_the_solve_that_failed_not_a_geometry():
    # One Newton step cannot refine the opening hydration; the message had read from the
    # unconverged solve that "the wall first touches the symmetry line away from its tip".
    from antherjax.solvers.numerics import Numerics

    with pytest.raises(aj.AntherError) as err:
        aj.equilibrium(aj.AntherParams.lily(phi=5.0002), 1.9, numerics=Numerics(max_newton=1))
    message = str(err.value)
    assert "refining the opening hydration" in message and "did not converge" in message
    assert "away from its tip" not in message and "\n" not in message


@pytest.mark.parametrize("lam, field", [(1.6, "contact_force"), (1.9, "moment_base"),
                                        (1.2, "tip")])
def test_an_eager_gradient_takes_the_cases_pullback_and_equals_the_traced_one(lam, field,
                                                                              monkeypatch):
    # The public call's eager `jax.grad` runs the case's own pullback from the converged
    # unknowns (a small program), not JAX's VJP of the whole call; the same derivative as
    # the traced gradient and central differences.
    from antherjax.analysis import equilibrium as E

    used, fallbacks = [], []
    pullback, solve = E._case_pullback, E._solve
    monkeypatch.setattr(E, "_case_pullback", lambda *a: used.append(a[-1]) or pullback(*a))
    monkeypatch.setattr(E, "_solve", lambda *a: fallbacks.append(a[-1]) or solve(*a))

    def f(phi):
        return jnp.sum(jnp.asarray(getattr(aj.equilibrium(aj.AntherParams.lily(phi=phi), lam),
                                           field)))

    eager = float(jax.grad(f)(5.0))
    # Its forward is the plain call's program (the fallback decided on the host), not the
    # traced program that carries the fallback.
    assert fallbacks == [False]
    traced = float(jax.jit(jax.grad(f))(5.0))
    h = 1e-5
    fd = float(f(5.0 + h) - f(5.0 - h)) / (2 * h)
    if cache.export_dir() is not None:
        assert used == [{1.6: 2, 1.9: 1, 1.2: 3}[lam]]
    assert eager == pytest.approx(traced, rel=1e-9, abs=1e-12)
    assert eager == pytest.approx(fd, rel=1e-6, abs=1e-9)
