import gc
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


#: Memory maps above which the compiled programs are dropped (Linux allows 65,530).
MAX_MAPS = 30_000


def memory_maps() -> int:
    """The process's memory maps (0 where /proc is not there)."""
    try:
        with open("/proc/self/maps", "rb") as fh:
            return sum(1 for _ in fh)
    except OSError:
        return 0


@pytest.fixture(autouse=True)
def release_compiled_programs():
    """Free the compiled programs when the process holds too many memory maps.

    XLA:CPU maps every compiled kernel's code and data into the process (about 3 maps per
    kernel: 35 for a small program, 700 for a first equilibrium), and a process that keeps
    them all reaches Linux's limit of 65,530 maps (`vm.max_map_count`): the suite, which
    compiles thousands of programs in one process, died of SIGABRT inside an XLA compilation
    after about 280 tests. Past `MAX_MAPS`, `jax.clear_caches()` drops them after the test;
    later tests reload what they need from the persistent compilation cache.
    """
    yield
    if memory_maps() > MAX_MAPS:
        jax.clear_caches()
        gc.collect()
