"""What antherjax keeps across processes: JAX's compilation cache and exported programs.

Importing antherjax points JAX's persistent compilation cache at `$ANTHERJAX_CACHE` (default
`~/.cache/antherjax/jax`), so a program compiled once on a machine is loaded, not recompiled,
by later processes: the second notebook kernel, the next CLI call. JAX caches *compilation*,
not tracing, and tracing the diffrax/optimistix programs is most of a first call; so the
solver's entry points are [`antherjax.cache.Program`][]s, which also keep their traced and
lowered form (`jax.export`, in `$ANTHERJAX_CACHE/exported`): a later process deserialises it
instead of tracing. The exports are keyed on antherjax's source, the JAX version and the
static settings, so an upgrade or an edit never loads a stale program (the newest
`KEEP_VERSIONS` versions of each program are kept, so that environments sharing one cache do
not evict each other); a damaged entry is rebuilt with a one-line notice.

This changes a process-wide JAX setting, like `jax_enable_x64`. Opt out of both with
`ANTHERJAX_CACHE=off` in the environment before importing antherjax. A cache directory that
cannot be created (a read-only home) leaves the cache off rather than failing, and a directory
the user already configured (`jax_compilation_cache_dir`) is left as it is.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import pickle
import re
import sys
import tempfile
import threading

import jax
import jax.numpy as jnp
import numpy as np

#: Values of `$ANTHERJAX_CACHE` that turn the cache off.
OFF = ("off", "0", "false", "no", "")


def cache_dir() -> str | None:
    """The directory antherjax caches compilations in, or None when the cache is off."""
    # Read on every Program call, so resolved once per value of the two variables it reads
    # (`expanduser` alone cost ≈ 5 µs of a ≈ 0.4 ms warm equilibrium).
    return _cache_dir(os.environ.get("ANTHERJAX_CACHE"), os.environ.get("HOME"))


@functools.lru_cache(maxsize=16)
def _cache_dir(value, home):
    if value is not None and value.strip().lower() in OFF:
        return None
    return value or os.path.expanduser("~/.cache/antherjax/jax")


@functools.lru_cache(maxsize=16)
def _export_dir(path):
    return None if path is None else os.path.join(path, EXPORT_SUBDIR)


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent compilation cache at [`antherjax.cache.cache_dir`][].

    **Returns:** the directory in use, or None if the cache is off (opted out, or the
    directory cannot be created).
    """
    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    path = cache_dir()
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    # Small programs too: a CLI call compiles dozens of sub-second programs.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


# ------------------------------------------------------------------ exported programs
# JAX's compilation cache skips compiling but not tracing, and tracing the diffrax/optimistix
# programs is most of a fresh process's first call (5 s of the 6 s of a first equilibrium).
# A `Program` therefore serialises its lowered StableHLO with `jax.export` the first time a
# machine needs it; later processes deserialise it (no Python tracing at all) and compile it
# through the compilation cache above.

#: Files that hold the exported programs, under the cache directory.
EXPORT_SUBDIR = "exported"
_MAGIC = b"antherjax-export 1\n"
_source_digest: str | None = None


def _package_digest() -> str:
    """A digest of antherjax's own source: an export of older code is never loaded."""
    global _source_digest
    if _source_digest is None:
        root = os.path.dirname(os.path.abspath(__file__))
        h = hashlib.sha256()
        for folder, dirs, files in sorted(os.walk(root)):
            dirs.sort()
            for name in sorted(f for f in files if f.endswith(".py")):
                path = os.path.join(folder, name)
                h.update(os.path.relpath(path, root).encode())
                with open(path, "rb") as fh:
                    h.update(fh.read())
        _source_digest = h.hexdigest()
    return _source_digest


def export_dir() -> str | None:
    """The directory of the exported programs, or None when the cache is off."""
    return _export_dir(cache_dir())


def _environment() -> str:
    import jaxlib

    return json.dumps([
        _package_digest(), jax.__version__, jaxlib.__version__, jax.default_backend(),
        bool(jax.config.jax_enable_x64),
    ])


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _notice(message: str) -> None:
    print(f"antherjax: {message}", file=sys.stderr, flush=True)


class Program:
    """A jitted function whose concrete calls run a serialised `jax.export` of it.

    Called with concrete arrays, a `Program` looks for the function's StableHLO in
    [`antherjax.cache.export_dir`][], keyed on its name, its static arguments, the structure,
    shapes and dtypes of the others, antherjax's source, the JAX and jaxlib versions, the
    backend and `jax_enable_x64`. Found, it is deserialised and compiled (through the
    compilation cache) without tracing any Python; missing, it is exported, written
    atomically (two processes racing on an empty cache both succeed) and used. An entry that
    cannot be read is rebuilt with a one-line notice on stderr, never an error.

    Traced calls (inside `jit`, `grad`, `vmap`; but see `reverse`) and calls with the cache
    off, or whose static arguments have no deterministic `repr`, run the plain `jax.jit` of
    the function, so transformations behave exactly as without the cache. A function that
    cannot be exported (for instance one with host callbacks, `eqx.error_if`, unless
    `checks="nan"`) falls back
    the same way; `failures` keeps why. Outputs may be any pytree whose nodes pickle
    (equinox Modules, named tuples): their structure is stored beside the program.

    **Arguments:**

    - `name`: the file-name stem of the exported entries (one concept, e.g. `"equilibrium"`).
    - `fn`: a pure function of arrays (and the static arguments), defined in antherjax
      (its source is part of the key).
    - `static_argnums`: as for `jax.jit`.
    - `checks`: `"raise"` (default), or `"nan"` to export equinox's run-time checks
      (`eqx.error_if`, host callbacks that cannot be serialised) as NaN outputs, for a
      function whose caller has already checked on the host what they would check.
    - `reverse`: also export the function's VJP, for an eager `jax.grad`/`jax.vjp` (one whose
      primal values are concrete: not inside `jit`; a second entry, built the first time a
      gradient is asked for). Without it such a gradient traces the whole solver on every
      call. Every other transformation (`jit`, `jvp`, `vmap`, `jit(grad)`, higher orders)
      runs the jit as before, and a pullback that is itself transformed (`jax.jacrev`, which
      vmaps it) takes the jit's VJP, since JAX has no batching rule for an exported call.
    - `adjoint`: optionally, for `reverse`, the eager pullback written by hand:
      `adjoint(statics, leaves, outputs, cotangents)` → the cotangents of the dynamic leaves,
      given the static arguments, the concrete input leaves, the forward's outputs and their
      cotangents (both as the output tree). JAX's exported VJP recomputes the whole forward
      inside it; an adjoint can start from what the forward found (an equilibrium's
      converged unknowns) and be a far smaller program to load. Where it raises, the
      exported VJP runs instead.
    """

    def __init__(self, name: str, fn, static_argnums=(), checks: str = "raise",
                 reverse: bool = False, adjoint=None):
        self.name = name
        self.checks = checks
        self.reverse = reverse
        self.adjoint = adjoint
        self.fn = fn
        self.static_argnums = tuple(sorted(static_argnums))
        self.jitted = jax.jit(fn, static_argnums=self.static_argnums)
        self.failures: dict = {}
        self._calls: dict = {}
        self._prepared: dict = {}  # entry path -> (Exported, output tree, its jit)
        self._lock = threading.Lock()
        self.loaded = 0  # entries read from disk (for tests and benchmarks)
        self.built = 0  # entries exported in this process
        functools.update_wrapper(self, fn)

    def __call__(self, *args):
        folder = export_dir()
        if folder is None:
            return self.jitted(*args)
        call, leaves = self._resolve(folder, len(args), *self._split(args))
        return self.jitted(*args) if call is None else call(*leaves)

    def bind(self, *args):
        """`(call, leaves)` with `call(*leaves) == self(*args)`, resolved once: for a caller
        that calls the program many times with arguments of the same structure, shapes and
        static values, changing only the values of the leaves (a cached family's warm
        equilibria), without flattening and looking it up again on every call
        (≈ 30 µs). `leaves` are the flat dynamic arguments, in `jax.tree_util` order."""
        folder = export_dir()
        statics, treedef, leaves = self._split(args)
        n = len(args)
        if folder is not None:
            call, exported_leaves = self._resolve(folder, n, statics, treedef, leaves)
            if call is not None:
                return call, exported_leaves
        return (lambda *values: self.jitted(*self._arguments(statics, treedef, n, values)),
                leaves)

    def _split(self, args):
        """The static arguments, and the tree structure and leaves of the dynamic ones."""
        statics = tuple(args[i] for i in self.static_argnums)
        dynamic = tuple(a for i, a in enumerate(args) if i not in self.static_argnums)
        leaves, treedef = jax.tree_util.tree_flatten(dynamic)
        return statics, treedef, leaves

    def _resolve(self, folder, n, statics, treedef, leaves):
        """The exported call for these concrete arguments (`n` of them, split by `_split`)
        and the leaves to call it with, or `(None, None)` where the jit must run (traced
        arguments, or no export)."""
        traced = any(isinstance(leaf, jax.core.Tracer) for leaf in leaves)
        if traced and not (self.reverse and eager_reverse(leaves)):
            return None, None
        # jax and NumPy arrays go to the jit as they are: it moves a NumPy array in its C++
        # dispatch, whereas a `jax.device_put` first costs ~0.3 ms of a ~1 ms warm equilibrium.
        # Python scalars become NumPy arrays (no weak type for the exported program's avals).
        leaves = [leaf if isinstance(leaf, (jax.Array, np.ndarray)) else np.asarray(leaf)
                  for leaf in leaves]
        avals = tuple((leaf.shape, leaf.dtype) for leaf in leaves)
        key = (traced, statics, treedef, avals)
        call = self._calls.get(key)
        if call is None:
            with self._lock:  # threads (the posterior's chains) would each export it again
                call = self._calls.get(key)
                if call is None:
                    call = self._calls[key] = self._prepare(folder, statics, treedef, avals,
                                                            n, vjp=traced)
        return (None, None) if call is False else (call, leaves)

    def _prepare(self, folder, statics, treedef, avals, n, vjp=False):
        static_text = repr(statics)
        avals = tuple((shape, str(dtype)) for shape, dtype in avals)
        # With a hand-written adjoint an eager gradient needs only the forward: it shares the
        # plain call's entry and its compiled program (the exported VJP is then a fallback).
        with_vjp = vjp and self.adjoint is None
        what = json.dumps([self.name, static_text, str(treedef), avals]
                          + (["vjp"] if with_vjp else []))
        if re.search(r" at 0x[0-9a-fA-F]+", what):
            self.failures[static_text] = "static arguments have no deterministic repr"
            return False
        environment = _environment()
        stem = f"{self.name}{'-vjp' if with_vjp else ''}-{_digest(what)}"
        path = os.path.join(folder, f"{stem}-{_digest(environment)}.jaxexp")
        prepared = self._prepared.get(path)
        if prepared is None:
            header = _MAGIC + json.dumps([what, environment]).encode() + b"\n"
            entry = self._read(path, header)
            if entry is None:
                entry = self._export(statics, treedef, avals, static_text, n)
                if entry is None:
                    return False
                self._write(folder, stem, path, header, *entry, vjp_order=int(with_vjp))
            exp, skeleton = entry
            out_tree = jax.tree_util.tree_structure(skeleton, is_leaf=_is_hole)
            prepared = self._prepared[path] = (exp, out_tree, jax.jit(exp.call))
        exp, out_tree, run = prepared
        if vjp:
            run = self._differentiable(run, exp, statics, treedef, n, out_tree)
        return lambda *leaves: jax.tree_util.tree_unflatten(out_tree, run(*leaves))

    def _arguments(self, statics, treedef, n, leaves):
        """The `n` arguments from the flat dynamic leaves and the static arguments."""
        dynamic = iter(jax.tree_util.tree_unflatten(treedef, leaves))
        fixed = iter(statics)
        return [next(fixed) if i in self.static_argnums else next(dynamic) for i in range(n)]

    def _apply(self, statics, treedef, n, leaves):
        """The function on the flat dynamic leaves and the static arguments (its output tree)."""
        return self.fn(*self._arguments(statics, treedef, n, leaves))

    def _flat(self, statics, treedef, n):
        """The function of the flat dynamic leaves, returning its output leaves."""
        return lambda *leaves: jax.tree_util.tree_leaves(self._apply(statics, treedef, n, leaves))

    def _differentiable(self, run, exp, statics, treedef, n, out_tree):
        """`run` with the exported VJP as its reverse-mode derivative.

        JAX's own `Exported.call` does the same, but its backward pass fails when the pullback
        is vmapped (`jax.jacrev`); this one then falls back to the jit's VJP."""
        flat = jax.jit(self._flat(statics, treedef, n))
        exported_vjp = functools.cache(exp.vjp)  # a fresh export traces its VJP when asked

        @jax.custom_vjp
        def f(*leaves):
            return run(*leaves)

        def forward(*leaves):
            out = run(*leaves)
            return out, (leaves, out)

        def backward(saved, cotangents):
            leaves, out = saved
            if self.adjoint is not None:
                try:
                    unflat = functools.partial(jax.tree_util.tree_unflatten, out_tree)
                    return tuple(self.adjoint(statics, leaves, unflat(list(out)),
                                              unflat(list(cotangents))))
                except Exception:
                    if os.environ.get("ANTHERJAX_DEBUG"):
                        raise
            try:
                vjp = exported_vjp()
                expected = vjp.in_avals[len(leaves):]
                cotangents = [np.zeros(a.shape, jax.dtypes.float0)
                              if a.dtype == jax.dtypes.float0 else c
                              for c, a in zip(cotangents, expected)]
                return tuple(vjp.call(*leaves, *cotangents))
            except Exception:  # a transformed pullback: no batching rule for exported calls
                return tuple(jax.vjp(flat, *leaves)[1](list(cotangents)))

        f.defvjp(forward, backward)
        return f

    def _read(self, path, header):
        from jax import export

        try:
            with open(path, "rb") as fh:
                data = fh.read()
        except FileNotFoundError:
            return None
        except OSError as err:
            _notice(f"cannot read the cached program {path} ({err.strerror}); rebuilding it")
            return None
        try:
            if not data.startswith(header):
                raise ValueError("its key does not match")
            body = data[len(header):]
            size = int.from_bytes(body[:8], "little")
            skeleton = pickle.loads(body[8:8 + size])
            exp = export.deserialize(bytearray(body[8 + size:]))
        except Exception as err:  # any damage: rebuild, never fail the user's call
            _notice(f"the cached program {os.path.basename(path)} is unreadable "
                    f"({type(err).__name__}); rebuilding it")
            return None
        self.loaded += 1
        return exp, skeleton

    def _export(self, statics, treedef, avals, static_text, n):
        from jax import export

        shapes = {}

        def flat(*leaves):
            out = self._apply(statics, treedef, n, leaves)
            # Outputs leave as a flat list; their structure (equinox Modules and named
            # tuples included) is kept beside the program as a skeleton with holes.
            out_leaves, out_tree = jax.tree_util.tree_flatten(out)
            shapes["skeleton"] = jax.tree_util.tree_unflatten(out_tree, [_HOLE] * len(out_leaves))
            return out_leaves

        specs = [jax.ShapeDtypeStruct(shape, dtype) for shape, dtype in avals]
        try:
            with _runtime_checks(self.checks):
                try:
                    exp = export.export(jax.jit(flat))(*specs)
                except ValueError as err:
                    # LAPACK kernels (QR in the fits) carry no cross-version compatibility
                    # guarantee; an entry is only ever loaded by the same jaxlib (it is in
                    # the key), so that guarantee is not needed.
                    targets = sorted(set(re.findall(r"custom_call @(\w+)", str(err))))
                    if "no compatibility guarantees" not in str(err) or not targets:
                        raise
                    checks = [export.DisabledSafetyCheck.custom_call(t) for t in targets]
                    exp = export.export(jax.jit(flat), disabled_checks=checks)(*specs)
            skeleton = shapes["skeleton"]
            pickle.loads(pickle.dumps(skeleton))  # fails now, not in the next process
        except Exception as err:
            self.failures[static_text] = f"{type(err).__name__}: {err}"
            if os.environ.get("ANTHERJAX_DEBUG"):
                raise
            return None
        self.built += 1
        return exp, skeleton

    def _write(self, folder, stem, path, header, exp, skeleton, vjp_order=0):
        try:
            payload = pickle.dumps(skeleton)
            program = exp.serialize(vjp_order=vjp_order)
        except Exception as err:
            self.failures[stem] = f"{type(err).__name__}: {err}"
            return
        try:
            os.makedirs(folder, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{stem}-", suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                fh.write(header)
                fh.write(len(payload).to_bytes(8, "little"))
                fh.write(payload)
                fh.write(program)
            os.replace(tmp, path)  # atomic: a reader sees no file or the whole of one
            prune_versions(folder, stem)
        except OSError:
            pass  # a read-only cache: the program still runs, it is just not kept


#: Versions (antherjax source, JAX) of one exported program kept side by side.
KEEP_VERSIONS = 3


def prune_versions(folder: str, stem: str, keep: int = KEEP_VERSIONS) -> None:
    """Remove all but the `keep` newest versions of the exported program `stem` in `folder`.

    Why not only the newest: two environments sharing one cache (two checkouts, or a venv per
    project) would then delete each other's entry on every switch, and each switch re-traced
    and re-exported every program (≈ 40 s for the README's quick start). Why not all: every
    edit or upgrade leaves a new version, and the cache would grow without bound."""
    try:
        names = [n for n in os.listdir(folder)
                 if n.startswith(stem + "-") and n.endswith(".jaxexp")]
        dated = sorted(((os.path.getmtime(os.path.join(folder, n)), n) for n in names),
                       reverse=True)
    except OSError:
        return
    for _, name in dated[keep:]:
        with contextlib.suppress(OSError):
            os.remove(os.path.join(folder, name))


def to_device(x):
    """A host value (NumPy array or scalar) as a jax Array, without compiling anything:
    `jnp.asarray` of a NumPy array runs a small jitted copy, one compiled (or, in a fresh
    process, loaded) program per shape and dtype. jax Arrays and tracers pass through."""
    if isinstance(x, jax.Array):
        return x
    x = np.asarray(x)
    return jax.device_put(x) if x.dtype.kind in "fiub" else jnp.asarray(x)


def eager_reverse(leaves) -> bool:
    """Whether every traced leaf is being linearised by an eager `jax.grad`/`jax.vjp`, its
    primal a concrete array (so the exported VJP can serve it; see `Program`)."""
    linearize = linearize_tracer()
    return all(not isinstance(leaf, jax.core.Tracer)
               or (isinstance(leaf, linearize)
                   and not isinstance(primal_value(leaf), jax.core.Tracer))
               for leaf in leaves)


def linearize_tracer():
    """JAX's linearize tracer class, or `()` (no tracer is an instance) where this JAX has
    moved it: the class has no public name. Without it an eager gradient runs the jit, and
    concrete leaves still count as concrete."""
    try:
        from jax._src.interpreters.ad import LinearizeTracer
    except ImportError:
        return ()
    return LinearizeTracer


def primal_value(x):
    """`x`, or the concrete primal of an eager `jax.grad`'s tracer `x` (where `eager_reverse`
    holds), for a host-side message: `float` of such a tracer of a differentiated output
    raises."""
    return getattr(x, "primal", x) if isinstance(x, jax.core.Tracer) else x


def program(name: str, static_argnums=(), checks: str = "raise", reverse: bool = False):
    """Decorator form of [`antherjax.cache.Program`][]: `@program("family", static_argnums=(1,))`
    where one would write `@functools.partial(jax.jit, static_argnums=(1,))`."""
    return lambda fn: Program(name, fn, static_argnums, checks, reverse)


@contextlib.contextmanager
def _runtime_checks(mode: str):
    """Trace with equinox's `EQX_ON_ERROR` set to `mode` (it is read when tracing)."""
    if mode == "raise":
        yield
        return
    import equinox._errors as errors  # the module global equinox reads at trace time

    saved = errors.EQX_ON_ERROR
    errors.EQX_ON_ERROR = mode
    try:
        yield
    finally:
        errors.EQX_ON_ERROR = saved


class _Hole:
    """Stands for an output array in a program's pickled output skeleton."""

    def __reduce__(self):
        return (_hole, ())


def _hole():
    return _HOLE


_HOLE = _Hole()


def _is_hole(x) -> bool:
    return x is _HOLE
