import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.analysis.branches import UNTRUSTED
from antherjax.analysis.transitions import transitions_of_vector
from antherjax.solvers import shooting
from antherjax.solvers.numerics import TRANSITIONS_DEFAULT, Numerics
from antherjax.solvers.scan import FixedStep
from helpers import central_difference

# MODEL.md §5, thin formulation (printed to 4 decimals).
REFERENCE = {
    "lily": (1.4003, 1.6790, 1.8288),
    "mutant": (1.2335, 1.3956, 1.4822),
}


@pytest.mark.parametrize("preset", ["lily", "mutant"])
def test_reference_transitions(preset, lily_transitions):
    tr = lily_transitions if preset == "lily" else aj.transitions(aj.AntherParams.mutant())
    opening, snap, fold = REFERENCE[preset]
    assert float(tr.opening) == pytest.approx(opening, abs=5e-5)
    assert float(tr.snap_through) == pytest.approx(snap, abs=5e-5)
    assert float(tr.fold) == pytest.approx(fold, abs=5e-5)
    assert bool(tr.hysteresis) and bool(tr.converged)
    assert float(tr.opening) < float(tr.snap_through) < float(tr.fold) < float(tr.release)


def test_transitions_are_located_to_1e_8(lily, lily_transitions):
    tight = aj.transitions(lily, numerics=Numerics(solver="dopri8", rtol=1e-13, atol=1e-13, newton_tol=1e-12))
    for key in ("opening", "snap_through", "fold", "release"):
        assert abs(float(getattr(tight, key)) - float(getattr(lily_transitions, key))) < 1e-8, key


def test_fold_is_where_the_shooting_jacobian_is_singular(lily, lily_transitions):
    static = ("thin", Numerics())
    p = lily.to_vector(float(lily_transitions.fold))
    u = lily_transitions.branches.fold[:2]
    jac = np.asarray(jax.jacfwd(lambda v: shooting.case_ii(v, p, static)[0])(u))
    sv = np.linalg.svd(jac, compute_uv=False)
    assert sv[-1] / sv[0] < 1e-8
    # Either side of the fold the Jacobian is regular: the branch turns there.
    p_below = lily.to_vector(float(lily_transitions.fold) - 0.02)
    eq = aj.equilibrium(lily, float(lily_transitions.fold) - 0.02, path="rehydration",
                        transitions=lily_transitions)
    jac = np.asarray(jax.jacfwd(lambda v: shooting.case_ii(v, p_below, static)[0])(
        jnp.stack([eq.moment_base, eq.contact_force])))
    sv = np.linalg.svd(jac, compute_uv=False)
    assert sv[-1] / sv[0] > 1e-3


def test_offset_formulation_moves_transitions_by_5_to_13_percent(lily_transitions):
    offset = aj.transitions(aj.AntherParams.lily(formulation="offset"))
    for key in ("opening", "snap_through", "fold"):
        thin, off = float(getattr(lily_transitions, key)), float(getattr(offset, key))
        # MODEL.md §2: "moves the paper's transitions by 5–13 %" (whole percent, so ±0.5 %).
        shift = abs(off - thin) / thin
        assert 0.045 < shift < 0.135, (key, thin, off)
        assert off > thin  # every transition moves to larger λ0⁺ (wetter) in the offset form


def test_transition_gradients_match_finite_differences():
    nominal = np.array([1000.0, 0.2, 5.0, 0.0, 1.0, 1 / 3, 2 * np.pi / 3])
    steps = np.array([1.0, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5])

    def f(v):
        tr = aj.transitions(aj.AntherParams(*[v[i] for i in range(7)]))
        return jnp.stack([tr.opening, tr.snap_through, tr.fold, tr.release])

    jac = np.asarray(jax.jacfwd(f)(jnp.asarray(nominal)))
    fd = central_difference(lambda x: np.asarray(f(jnp.asarray(x))), nominal, steps)
    scale = np.max(np.abs(fd), axis=1, keepdims=True)
    np.testing.assert_allclose(jac / scale, fd / scale, atol=2e-6)
    g = np.asarray(jax.grad(lambda v: f(v)[2])(jnp.asarray(nominal)))
    np.testing.assert_allclose(g, jac[2], rtol=1e-9, atol=1e-12)
    # Φ is the dominant group (paper, Results): it moves every transition.
    assert np.all(np.abs(jac[:, 2]) > 1e-3)


@pytest.mark.parametrize("x0", [1 / 3, 0.6])
def test_an_eager_gradient_takes_each_boundarys_pullback(x0, monkeypatch):
    # An eager `jax.grad` of one boundary runs that boundary's own pullback (a small program
    # per defining system), not JAX's VJP of the whole location; the same derivative as the
    # forward-mode Jacobian. At x0 = 0.6 the closed family ends at the release: no
    # snap-through or fold (NaN), so they carry no derivative, and none is run for them.
    from antherjax import cache
    from antherjax.analysis import transitions as T

    used, fallbacks = [], []
    pullback, forward = T._boundary_pullback, T._transitions
    monkeypatch.setattr(T, "_boundary_pullback", lambda *a: used.append(a[-1]) or pullback(*a))
    monkeypatch.setattr(T, "_transitions", lambda *a: fallbacks.append(a[-1]) or forward(*a))
    nominal = jnp.array([1000.0, 0.2, 5.0, 0.0, 1.0, x0, 2 * np.pi / 3])

    def f(v):
        tr = aj.transitions(aj.AntherParams(*[v[i] for i in range(7)]))
        return jnp.stack([tr.opening, tr.snap_through, tr.fold, tr.release])

    jac = np.asarray(jax.jacfwd(f)(nominal))
    systems = {1 / 3: ["opening", "tangency", "fold", "release"],
               0.6: ["opening", None, None, "release"]}[x0]
    for row, system in enumerate(systems):
        used.clear(), fallbacks.clear()
        g = np.asarray(jax.grad(lambda v: f(v)[row])(nominal))
        assert fallbacks == [False]  # the plain call's program (the fallback on the host)
        np.testing.assert_allclose(g, jac[row], rtol=1e-9, atol=1e-12)
        if cache.export_dir() is not None:
            assert used == ([] if system is None else [system])
    masked = np.isnan(np.asarray(f(nominal))[1:3])
    assert np.all(masked) == (x0 == 0.6) and np.any(masked) == (x0 == 0.6)


@pytest.mark.parametrize("overrides", [{"theta0": 0.3}, {"x0": 0.95}])
def test_a_failed_location_is_one_line_under_an_eager_gradient_too(overrides):
    with pytest.raises(aj.ConvergenceError) as plain:
        aj.transitions(aj.AntherParams.lily(**overrides))
    with pytest.raises(aj.ConvergenceError) as eager:
        jax.grad(lambda b: aj.transitions(aj.AntherParams.lily(beta=b, **overrides)).opening)(0.2)
    assert str(eager.value) == str(plain.value) and "\n" not in str(eager.value)


def test_plot_marks_every_transition(lily_transitions):
    import matplotlib

    matplotlib.use("Agg")
    ax = lily_transitions.plot()
    xs = sorted(round(float(line.get_xdata()[0]), 4) for line in ax.get_lines())
    expected = sorted(round(float(getattr(lily_transitions, k)), 4)
                      for k in ("opening", "snap_through", "fold", "release"))
    assert xs == expected


# ------------------------------------------------------------- fixed-step samples, checked
_STATIC = ("thin", TRANSITIONS_DEFAULT)
_adaptive = jax.jit(lambda p, static: transitions_of_vector(p, static, fast=False),
                    static_argnums=1)
_fast = jax.jit(lambda p, static: transitions_of_vector(p, static, fallback=False),
                static_argnums=1)
KEYS = ("opening", "snap_through", "fold", "release")


@pytest.mark.parametrize("overrides", [
    {},                                       # hysteresis
    {"theta0": 5 * np.pi / 6},                # none: the fold is the snap-through
    {"x0": 0.6},                              # wide locule: the release comes first
    {"x0": 0.02, "phi": 20.0},                # narrow, strongly coupled
    {"alpha": 10.0, "beta": 1.0},             # soft
    {"x0": 0.9},                              # never closes
    {"formulation": "offset"},
])
def test_fixed_step_transitions_equal_the_adaptive_ones(overrides):
    params = aj.AntherParams.lily(**overrides)
    static = (params.formulation, TRANSITIONS_DEFAULT)
    p = params.to_vector(0.0)
    fast, ref = _fast(p, static), _adaptive(p, static)
    assert int(fast.reason) != UNTRUSTED  # the checks passed: no fallback was needed
    for key in KEYS:
        a, b = float(getattr(fast, key)), float(getattr(ref, key))
        if math.isfinite(b):
            assert abs(a - b) < 1e-9, (key, a, b)
        else:
            assert (math.isnan(a) and math.isnan(b)) or a == b, (key, a, b)
    assert bool(fast.converged) == bool(ref.converged) and int(fast.reason) == int(ref.reason)
    assert bool(fast.hysteresis) == bool(ref.hysteresis)


def test_untrusted_samples_take_the_adaptive_path(lily):
    p = lily.to_vector(0.0)
    coarse = FixedStep(steps=2)
    reported = jax.jit(lambda q: transitions_of_vector(q, _STATIC, fallback=False,
                                                       fixed=coarse))(p)
    assert not bool(reported.converged) and int(reported.reason) == UNTRUSTED
    fallen_back = jax.jit(lambda q: transitions_of_vector(q, _STATIC, fixed=coarse))(p)
    ref = _adaptive(p, _STATIC)
    assert bool(fallen_back.converged)
    for key in KEYS:
        assert float(getattr(fallen_back, key)) == pytest.approx(float(getattr(ref, key)),
                                                                 abs=1e-12), key


def test_sweep_values_skip_the_case_i_samples_only(lily, lily_transitions):
    tr = jax.jit(lambda q: transitions_of_vector(q, _STATIC, case_i=False))(lily.to_vector(0.0))
    for key in KEYS:
        assert float(getattr(tr, key)) == pytest.approx(float(getattr(lily_transitions, key)),
                                                        abs=1e-12)
    assert np.all(np.asarray(tr.branches.contact) == 1.0)


def test_case_i_samples_still_serve_equilibrium(lily, lily_transitions):
    lam = 0.5 * (float(lily_transitions.snap_through) + float(lily_transitions.release))
    with_tr = aj.equilibrium(lily, lam, transitions=lily_transitions)
    alone = aj.equilibrium(lily, lam)
    assert with_tr.case == alone.case == "I"
    assert float(with_tr.contact_force) == pytest.approx(float(alone.contact_force), abs=1e-9)
    assert float(with_tr.contact_s) == pytest.approx(float(alone.contact_s), abs=1e-9)


def test_no_recompilation_across_parameter_values(lily):
    aj.transitions(lily)  # warm
    events = []

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            events.append(duration)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        for phi, beta in [(5.1, 0.2), (4.8, 0.25), (6.0, 0.18)]:
            aj.transitions(aj.AntherParams.lily(phi=phi, beta=beta))
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert events == []
