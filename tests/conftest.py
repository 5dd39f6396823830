import jax
import pytest

jax.config.update("jax_enable_x64", True)

import antherjax as aj  # noqa: E402


@pytest.fixture(scope="session")
def lily():
    return aj.AntherParams.lily()


@pytest.fixture(scope="session")
def lily_transitions(lily):
    return aj.transitions(lily)


def central_difference(f, x, h):
    """Central finite difference of a scalar or vector function along each coordinate of x."""
    import numpy as np

    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h[i] if np.ndim(h) else h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * e[i]))
    return np.stack(cols, axis=-1)


@pytest.fixture(scope="session")
def lily_diagram(lily, lily_transitions):
    return aj.continuation(lily, transitions=lily_transitions)
