import pathlib
import sys

import jax
import pytest

# Tests live in one folder per layer (tests/model, tests/solvers, ...; imported with
# --import-mode=importlib); the shared helpers and the SciPy peers sit here in tests/.
sys.path.insert(0, str(pathlib.Path(__file__).parent))

jax.config.update("jax_enable_x64", True)

import antherjax as aj  # noqa: E402


@pytest.fixture(scope="session")
def lily():
    return aj.AntherParams.lily()


@pytest.fixture(scope="session")
def lily_transitions(lily):
    return aj.transitions(lily)


@pytest.fixture(scope="session")
def lily_diagram(lily, lily_transitions):
    return aj.continuation(lily, transitions=lily_transitions)
