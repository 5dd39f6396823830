"""Many λ0⁺ of one parameter set in one compiled call."""

import jax
import numpy as np
import pytest

import antherjax as aj


@pytest.mark.parametrize("path", ["dehydration", "rehydration"])
def test_equilibria_equal_single_equilibria(lily, lily_transitions, path):
    lams = np.linspace(0.7, 2.45, 23)
    eqs = aj.equilibria(lily, lams, path=path)
    assert len(eqs) == lams.size and eqs.converged.all()
    for i in range(0, lams.size, 3):
        one = aj.equilibrium(lily, lams[i], path=path, transitions=lily_transitions)
        assert eqs.cases[i] == one.case
        assert float(eqs.contact_force[i]) == pytest.approx(float(one.contact_force), abs=1e-9)
        assert float(eqs.y_symmetry[i]) == pytest.approx(float(one.y_symmetry), abs=1e-9)
    assert eqs[4].case == eqs.cases[4]
    assert "Equilibria(n=23" in repr(eqs)


@pytest.mark.parametrize("numerics", [aj.Numerics(), aj.Numerics(max_newton=2)])
def test_case_by_case_host_path_matches_the_traced_switch(lily, numerics):
    # Concrete λ0⁺ are sorted by case on the host, each case mapped alone, result codes
    # computed on the host; traced λ0⁺ take the switch program. A starved Newton cannot even
    # locate the closed family: every λ0⁺ then reports code 2, on both paths. The host solves
    # by the chord iteration from the family's Jacobians, the traced program by Newton: each
    # within Newton's tolerance of the root (held to a solve at newton_tol=1e-14).
    lams = np.linspace(0.9, 2.45, 12)
    host = aj.equilibria(lily, lams, numerics=numerics, throw=False)
    traced = jax.jit(lambda l: aj.equilibria(lily, l, numerics=numerics, throw=False))(lams)
    np.testing.assert_array_equal(np.asarray(host.result), np.asarray(traced.result))
    np.testing.assert_array_equal(np.asarray(host.case_code), np.asarray(traced.case_code))
    assert set(host.cases) == {"I", "II", "III"}
    if numerics.max_newton == 2:
        assert (np.asarray(host.result) == 2).all()
    else:
        assert host.converged.all()
        tight = jax.jit(lambda l: aj.equilibria(lily, l, numerics=numerics._replace(
            newton_tol=1e-14)).contact_force)(lams)
        tol = numerics.newton_tol * (1 + np.abs(np.asarray(tight)))
        for eqs in (host, traced):
            assert np.all(np.abs(np.asarray(eqs.contact_force) - np.asarray(tight)) < tol)


def test_equilibria_is_differentiable(lily):
    def total_force(phi):
        return aj.equilibria(aj.AntherParams.lily(phi=phi), np.array([1.5, 1.6, 1.9])).contact_force.sum()

    g = float(jax.grad(total_force)(5.0))
    h = 1e-5
    fd = (float(total_force(5.0 + h)) - float(total_force(5.0 - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize("bad", [[], [[1.5]], [1.5, -1.0], [1.5, float("nan")]])
def test_bad_lambdas_get_one_line_errors(lily, bad):
    with pytest.raises(aj.ParameterError) as err:
        aj.equilibria(lily, np.array(bad))
    assert "\n" not in str(err.value)


def test_a_dense_sweep_up_to_the_fold_stays_on_the_stable_branch(lily, lily_transitions):
    # 0.01 apart, each solve starts from the quadratic through the three before it
    # (`swept_guess`); beside the fold it keeps the family's guess, built for the stable side.
    # Both paths stop Newton within its tolerance of the root: so they agree to twice that.
    fold = float(lily_transitions.fold)
    lams = np.linspace(fold - 0.15, fold - 1e-4, 16)
    host = aj.equilibria(lily, lams, path="rehydration")
    traced = jax.jit(lambda l: aj.equilibria(lily, l, path="rehydration"))(lams)
    assert set(host.cases) == {"II"}
    tol = 2 * aj.Numerics().newton_tol
    for field in ("moment_base", "contact_force"):
        a, b = np.asarray(getattr(host, field)), np.asarray(getattr(traced, field))
        np.testing.assert_array_less(np.abs(a - b), tol * (1 + np.abs(b)))
    one = aj.equilibrium(lily, lams[-1], path="rehydration", transitions=lily_transitions)
    assert float(host.contact_force[-1]) == pytest.approx(float(one.contact_force), rel=1e-9)
