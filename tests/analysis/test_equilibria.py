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

