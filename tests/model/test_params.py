import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj


def test_presets_match_model_md():
    wt = aj.AntherParams.lily()
    assert (float(wt.alpha), float(wt.beta), float(wt.phi)) == (1000.0, 0.2, 5.0)
    assert float(wt.x0) == pytest.approx(1 / 3) and float(wt.theta0) == pytest.approx(2 * math.pi / 3)
    mut = aj.AntherParams.mutant()
    assert (float(mut.beta), float(mut.phi), float(mut.alpha)) == (0.4, 10.0, 1000.0)
    ara = aj.AntherParams.arabidopsis()
    assert float(ara.x0) == pytest.approx(0.06 / 0.19)
    assert float(ara.phi) == pytest.approx(1000 * 0.2 * 4e-6 / 0.19e-3)
    assert float(aj.AntherParams.lily(phi=7.0).phi) == 7.0


def test_from_physical_applies_table_2():
    p = aj.AntherParams.from_physical(
        L0=2e-3, x0=0.67e-3, h=0.05e-3, D=2e-6, k_plus=100.0, k_minus=500.0
    )
    alpha = 500.0 * (2e-3) ** 2 / 2e-6
    assert float(p.alpha) == pytest.approx(alpha)
    assert float(p.beta) == pytest.approx(0.2)
    assert float(p.phi) == pytest.approx(alpha * 0.2 * 0.05e-3 / 2e-3)
    assert float(p.x0) == pytest.approx(0.335)
    assert float(p.epsilon) == pytest.approx(0.05e-3 / 2e-3)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("alpha", -1.0, "alpha must be > 0"),
        ("beta", 0.0, "beta must be > 0"),
        ("phi", float("nan"), "phi must be finite"),
        ("x0", 1.0, "0 < x0 < 1"),
        ("theta0", 4.0, "0 < theta0 <= pi"),
        ("lambda_minus", float("inf"), "lambda_minus must be finite"),
        ("alpha", "abc", "alpha must be a number"),
    ],
)
def test_bad_parameters_raise_one_line(field, value, words):
    with pytest.raises(aj.ParameterError) as info:
        aj.AntherParams.lily(**{field: value})
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("field, value, words", [("beta", -1.0, "beta must be > 0, got -1"),
                                                 ("phi", float("nan"), "phi must be finite")])
def test_an_eager_gradient_at_a_bad_value_is_the_same_one_line_error(field, value, words):
    # An eager `jax.grad`'s primal value is concrete: it is checked as a plain value is
    # (inside `jit` or `vmap` nothing is: the constructor stays transparent, below).
    with pytest.raises(aj.ParameterError) as info:
        jax.grad(lambda v: aj.AntherParams.lily(**{field: v}).alpha * v)(value)
    assert words in str(info.value) and "\n" not in str(info.value)
    traced = jax.jit(jax.grad(lambda v: aj.AntherParams.lily(**{field: v}).alpha * v))
    assert float(traced(value)) == 1000.0


def test_bad_formulation_and_physical_values():
    with pytest.raises(aj.ParameterError, match="formulation"):
        aj.AntherParams(formulation="thick")
    with pytest.raises(aj.ParameterError, match="D must be a positive"):
        aj.AntherParams.from_physical(L0=2e-3, x0=1e-3, h=1e-5, D=-1.0, k_plus=1, k_minus=1)


def test_constructor_is_transparent_to_jax_transformations():
    def f(phi):
        p = aj.AntherParams.lily(phi=phi)
        return p.phi * p.alpha

    assert float(jax.grad(f)(5.0)) == 1000.0
    batched = jax.vmap(lambda b: aj.AntherParams.lily(beta=b).beta)(jnp.array([0.1, 0.3]))
    assert batched.shape == (2,)


def test_repr_and_replace():
    p = aj.AntherParams.lily()
    assert "alpha=1000" in repr(p) and "formulation='thin'" in repr(p)
    q = p.replace(phi=10.0, formulation="offset")
    assert float(q.phi) == 10.0 and q.formulation == "offset" and float(p.phi) == 5.0
    assert p.to_vector(1.6).shape == (8,)


def test_check_scalar_is_the_one_validator():
    from antherjax.model.params import check_scalar

    positive = (lambda v: v > 0, "must be > 0")
    assert float(check_scalar("a", 2, *positive)) == 2.0
    for value, words in ((-1.5, "a must be > 0, got -1.5"),
                         (float("nan"), "a must be finite, got nan"),
                         ("x", "a must be a number, got 'x'"), (None, "a must be a number"),
                         ([1.0, 2.0], "a must be a number")):
        with pytest.raises(aj.ParameterError) as info:
            check_scalar("a", value, *positive)
        assert words in str(info.value) and "\n" not in str(info.value)
    # Batched values are checked elementwise and the offending entry is named.
    with pytest.raises(aj.ParameterError, match=r"a must be > 0, got -2 \(entry 1 of an array"):
        check_scalar("a", np.array([1.0, -2.0]), *positive, batched=True)
    # finite=False leaves non-finite values to the predicate.
    with pytest.raises(aj.ParameterError, match="a must be finite and > 0, got inf"):
        check_scalar("a", float("inf"), lambda v: math.isfinite(v) and v > 0,
                     "must be finite and > 0", finite=False)
    # Traced values pass unchecked; an eager gradient's is checked by its concrete primal.
    assert float(jax.jit(jax.grad(lambda x: check_scalar("a", x, *positive) * 3.0))(-1.0)) == 3.0
    assert float(jax.grad(lambda x: check_scalar("a", x, *positive) * 3.0)(1.0)) == 3.0
    with pytest.raises(aj.ParameterError, match="a must be > 0, got -1"):
        jax.grad(lambda x: check_scalar("a", x, *positive) * 3.0)(-1.0)
