"""The persistent compilation cache turned on by `import antherjax`, and its opt-out."""

import os
import subprocess
import sys
import time


def _cache_dir(env):
    code = "import antherjax, jax; print(jax.config.jax_compilation_cache_dir)"
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_import_enables_the_cache_in_the_given_directory(tmp_path):
    assert _cache_dir({"ANTHERJAX_CACHE": str(tmp_path / "c")}) == str(tmp_path / "c")
    assert (tmp_path / "c").is_dir()


def test_opt_out(tmp_path):
    assert _cache_dir({"ANTHERJAX_CACHE": "off"}) == "None"


def test_unwritable_directory_leaves_the_cache_off(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert _cache_dir({"ANTHERJAX_CACHE": str(blocker / "sub")}) == "None"


# ------------------------------------------------------------------ exported programs
import json
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from antherjax import cache

TOY = textwrap.dedent("""
    import json, jax.numpy as jnp, numpy as np
    import antherjax
    from antherjax.cache import Program

    def spring(k, x, power):
        return {"energy": 0.5 * k * x ** power, "force": (k * x, -k * x)}

    prog = Program("test-spring", spring, static_argnums=(2,))
    out = prog(np.float64(2.0), jnp.arange(3.0), 2)
    print(json.dumps([prog.loaded, prog.built, np.asarray(out["energy"]).tolist(),
                      np.asarray(out["force"][1]).tolist()]))
""")


SPRING = [[0.0, 1.0, 4.0], [-0.0, -2.0, -4.0]]


def _run(code, cache_dir, timeout=300):
    env = {**os.environ, "ANTHERJAX_CACHE": str(cache_dir)}
    env.pop("ANTHERJAX_DEBUG", None)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=timeout)


def _fields(out):
    assert out.returncode == 0, out.stderr
    loaded, built, *values = json.loads(out.stdout.strip().splitlines()[-1])
    return loaded, built, values


def test_a_second_process_loads_the_program_instead_of_tracing(tmp_path):
    first = _fields(_run(TOY, tmp_path))
    second = _fields(_run(TOY, tmp_path))
    assert first[:2] == (0, 1) and second[:2] == (1, 0)
    assert first[2] == second[2] == SPRING
    assert len(list((tmp_path / cache.EXPORT_SUBDIR).glob("test-spring-*.jaxexp"))) == 1


@pytest.mark.parametrize("damage", [b"", b"garbage", None])
def test_a_damaged_entry_is_rebuilt_with_a_one_line_notice(tmp_path, damage):
    _fields(_run(TOY, tmp_path))
    (entry,) = (tmp_path / cache.EXPORT_SUBDIR).glob("test-spring-*.jaxexp")
    data = entry.read_bytes()
    entry.write_bytes(data[: len(data) // 2] if damage is None else damage)
    out = _run(TOY, tmp_path)
    loaded, built, values = _fields(out)
    assert (loaded, built) == (0, 1) and values == SPRING
    notice = [line for line in out.stderr.splitlines() if line.startswith("antherjax:")]
    assert len(notice) == 1 and "rebuilding" in notice[0] and "Traceback" not in out.stderr
    assert _fields(_run(TOY, tmp_path))[:2] == (1, 0)  # and the rebuilt entry is good


def test_two_processes_racing_on_an_empty_cache_both_succeed(tmp_path):
    env = {**os.environ, "ANTHERJAX_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", TOY], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    assert all(json.loads(o.strip().splitlines()[-1])[2:] == SPRING for o, _ in outs)
    assert not list((tmp_path / cache.EXPORT_SUBDIR).glob(".*.tmp"))  # no half-written files
    assert _fields(_run(TOY, tmp_path))[:2] == (1, 0)


def test_the_equilibrium_loaded_in_a_fresh_process_equals_the_traced_one(tmp_path):
    # And a process that only loads programs never imports diffrax (≈ 0.5 s of a fresh
    # process): it is imported where an integration is traced.
    code = textwrap.dedent("""
        import json, sys
        import antherjax as aj
        from antherjax.analysis import equilibrium as E
        imported = "diffrax" in sys.modules
        eq = aj.equilibrium(aj.AntherParams.lily(), 1.6)
        sh = eq.shape(11)
        print(json.dumps([E._solve.loaded, E._solve.built, float(eq.contact_force),
                          [float(v) for v in sh.x], imported, "diffrax" in sys.modules]))
    """)
    first = _fields(_run(code, tmp_path))
    second = _fields(_run(code, tmp_path))
    assert first[:2] == (0, 1) and second[:2] == (1, 0)
    assert first[2][:2] == second[2][:2]  # bit for bit
    assert first[2][2:] == [False, True] and second[2][2:] == [False, False]
    plain = _fields(_run(code, "off"))
    assert plain[:2] == (0, 0) and plain[2][:2] == first[2][:2]
    assert plain[2][2:] == [False, True]


def _spring(k, x, power):
    return {"energy": 0.5 * k * x ** power}


def test_traced_calls_run_the_jit_and_differentiate(tmp_path, monkeypatch):
    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path))
    prog = cache.Program("test-spring-traced", _spring, static_argnums=(2,))
    grad = jax.grad(lambda k: prog(k, jnp.arange(3.0), 2)["energy"].sum())(2.0)
    assert float(grad) == pytest.approx(2.5)
    assert jax.jacfwd(lambda x: prog(2.0, x, 2)["energy"])(jnp.arange(3.0))[2, 2] == 4.0
    assert prog.built == 0 and prog.loaded == 0  # nothing exported for traced calls
    assert float(prog(2.0, jnp.arange(3.0), 2)["energy"][2]) == 4.0 and prog.built == 1


def test_what_cannot_be_exported_falls_back_to_the_jit(tmp_path, monkeypatch):
    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path))
    monkeypatch.delenv("ANTHERJAX_DEBUG", raising=False)

    def checked(x):
        import equinox as eqx

        return eqx.error_if(x, x < 0, "negative")

    prog = cache.Program("test-checked", checked)
    assert float(prog(jnp.float64(3.0))) == 3.0
    assert prog.built == 0 and "host_callback" in " ".join(prog.failures.values())
    with pytest.raises(Exception, match="negative"):  # the check still runs, through the jit
        jax.block_until_ready(prog(jnp.float64(-1.0)))

    opaque = cache.Program("test-opaque", lambda x, f: f(x), static_argnums=(1,))
    assert float(opaque(jnp.float64(2.0), jnp.sqrt)) == pytest.approx(2.0 ** 0.5)
    assert opaque.built == 0 and opaque.failures


def test_threads_calling_a_new_program_at_once_export_it_once(tmp_path, monkeypatch):
    # The posterior's chains call their programs from one thread each.
    import threading

    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path))
    traces = []

    def slow_to_trace(x):
        traces.append(1)
        time.sleep(0.5)  # keeps the first thread inside the export while the others arrive
        return 2.0 * x

    prog = cache.Program("test-threads", slow_to_trace)
    out = [None] * 4

    def call(i):
        out[i] = float(prog(jnp.float64(i)))

    threads = [threading.Thread(target=call, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [0.0, 2.0, 4.0, 6.0]
    assert prog.built == 1 and len(traces) == 1


def test_the_cache_off_means_no_exports(monkeypatch):
    monkeypatch.setenv("ANTHERJAX_CACHE", "off")
    prog = cache.Program("test-off", _spring, static_argnums=(2,))
    assert float(prog(2.0, jnp.arange(3.0), 2)["energy"][1]) == 1.0
    assert prog.built == prog.loaded == 0


@pytest.mark.parametrize("setting", ["dir", "off"])
def test_a_bound_program_is_the_program_with_new_leaf_values(tmp_path, monkeypatch, setting):
    """`bind` resolves the call once (the export, or the jit with the cache off); the bound
    call on new leaves of the same shapes is the program on the arguments they make."""
    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path) if setting == "dir" else "off")
    prog = cache.Program(f"test-spring-bound-{setting}", _spring, static_argnums=(2,))
    call, leaves = prog.bind(2.0, jnp.arange(3.0), 2)
    assert [np.shape(leaf) for leaf in leaves] == [(), (3,)]
    assert prog.built == (1 if setting == "dir" else 0)
    out = call(np.float64(3.0), jnp.arange(1.0, 4.0))
    np.testing.assert_array_equal(np.asarray(out["energy"]),
                                  np.asarray(prog(3.0, jnp.arange(1.0, 4.0), 2)["energy"]))
    np.testing.assert_array_equal(np.asarray(out["energy"]), [1.5, 6.0, 13.5])


def _pull(k, x, power, traces):
    traces.append(1)  # runs only when the function is traced
    return {"energy": 0.5 * k * x ** power, "steps": jnp.int32(3) + 0 * jnp.int32(power)}


def test_an_eager_gradient_runs_the_exported_vjp_and_other_transforms_the_jit(tmp_path,
                                                                               monkeypatch):
    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path))
    traces = []
    prog = cache.Program("test-pull", lambda k, x: _pull(k, x, 2, traces), reverse=True)
    x = jnp.arange(3.0)

    def energy(k, x):
        return prog(k, x)["energy"].sum()  # the integer output gets a float0 cotangent

    assert float(jax.grad(energy)(2.0, x)) == pytest.approx(2.5)
    assert prog.built == 1  # the forward and its VJP, exported together
    before = len(traces)
    # A second eager gradient, at other values, traces nothing: the exported VJP serves it.
    g_k, g_x = jax.grad(energy, argnums=(0, 1))(3.0, jnp.array([1.0, 2.0, 4.0]))
    assert len(traces) == before
    assert float(g_k) == pytest.approx(10.5) and np.allclose(g_x, [3.0, 6.0, 12.0])
    # Everything else runs the jit, with the same derivatives.
    assert float(jax.jit(jax.grad(energy))(2.0, x)) == pytest.approx(2.5)
    assert np.allclose(jax.jacfwd(lambda x: prog(2.0, x)["energy"])(x), np.diag([0.0, 2.0, 4.0]))
    # jax.jacrev vmaps the pullback, which an exported call cannot be: it takes the jit's VJP.
    assert np.allclose(jax.jacrev(lambda x: prog(2.0, x)["energy"])(x), np.diag([0.0, 2.0, 4.0]))
    assert np.allclose(jax.vmap(jax.grad(energy))(jnp.array([1.0, 2.0]), jnp.tile(x, (2, 1))),
                       [2.5, 2.5])


def test_a_second_process_takes_the_gradient_from_the_cache(tmp_path):
    code = textwrap.dedent("""
        import json, jax, jax.numpy as jnp
        import antherjax
        from antherjax.cache import Program

        def spring(k, x):
            return {"energy": 0.5 * k * x ** 2}

        prog = Program("test-spring-vjp", spring, reverse=True)
        g = jax.grad(lambda k: prog(k, jnp.arange(3.0))["energy"].sum())(2.0)
        print(json.dumps([prog.loaded, prog.built, float(g)]))
    """)
    first = _fields(_run(code, tmp_path))
    second = _fields(_run(code, tmp_path))
    assert first[:2] == (0, 1) and second[:2] == (1, 0)
    assert first[2] == second[2] == [2.5]


def test_the_newest_versions_of_a_program_are_kept_side_by_side(tmp_path):
    # Two environments sharing a cache keep their own entries; older versions go.
    from antherjax.cache import KEEP_VERSIONS, prune_versions

    stems = [f"equilibrium-abc-v{i}.jaxexp" for i in range(KEEP_VERSIONS + 2)]
    for i, name in enumerate(stems):
        (tmp_path / name).write_bytes(b"x")
        os.utime(tmp_path / name, (1000 + i, 1000 + i))
    (tmp_path / "equilibrium-abd-v0.jaxexp").write_bytes(b"x")  # another program: untouched
    prune_versions(str(tmp_path), "equilibrium-abc")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(stems[-KEEP_VERSIONS:] + ["equilibrium-abd-v0.jaxexp"])


def test_an_eager_gradient_takes_the_programs_adjoint_and_falls_back_when_it_fails(
        tmp_path, monkeypatch):
    monkeypatch.setenv("ANTHERJAX_CACHE", str(tmp_path))
    calls = []

    def adjoint(statics, leaves, outputs, cotangents):
        calls.append(statics)
        if outputs["fail"]:
            raise ValueError("not this one")
        k, x = (np.asarray(leaf) for leaf in leaves)
        bar = np.asarray(cotangents["energy"])
        return np.sum(bar * 0.5 * x**2), bar * k * x  # d(½ k x²)

    def spring(k, x, fail):
        return {"energy": 0.5 * k * x**2, "fail": jnp.asarray(fail)}

    prog = cache.Program("test-adjoint", spring, static_argnums=(2,), reverse=True,
                         adjoint=adjoint)
    x = jnp.array([1.0, 2.0, 4.0])
    for fail in (False, True):
        g_k, g_x = jax.grad(lambda k, x: prog(k, x, fail)["energy"].sum(), argnums=(0, 1))(3.0, x)
        assert float(g_k) == pytest.approx(10.5) and np.allclose(g_x, [3.0, 6.0, 12.0])
    assert calls == [(False,), (True,)]  # the second raised: the VJP served it


def test_concrete_leaves_count_as_eager_even_where_jax_moves_its_linearize_tracer(monkeypatch):
    # `aj.transitions` and the equilibrium's error check ask `eager_reverse` whether they may
    # decide on the host: concrete values always may, whether or not this JAX's internal
    # tracer class can be found.
    seen = []
    jax.grad(lambda x: seen.append(cache.eager_reverse([x])) or x * 2.0)(1.0)
    assert seen == [True] and cache.eager_reverse([np.ones(2), 3.0])
    monkeypatch.setattr(cache, "linearize_tracer", lambda: ())
    seen.clear()
    jax.grad(lambda x: seen.append(cache.eager_reverse([x])) or x * 2.0)(1.0)
    assert seen == [False] and cache.eager_reverse([np.ones(2), 3.0])
    assert not jax.jit(lambda x: jnp.asarray(cache.eager_reverse([x])))(1.0)
