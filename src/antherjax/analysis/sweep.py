r"""Batched evaluation over many parameter sets, on one device or sharded over all of them.

`sweep(params, quantity=...)` takes an [`antherjax.AntherParams`][] whose fields are arrays of
one common length $n$ (the parameter sets; scalars broadcast) and evaluates, for every set,

- `"opening"`: the opening hydration λ0⁺ (II → III) — closed-form arcs only, no integration;
- `"transitions"`: opening, snap-through, fold and release (the case II branch from
  fixed-step samples, checked, with the adaptive tracing as the fallback of a set that fails a
  check; no case I samples: [`antherjax.analysis.transitions.transitions_of_vector`][]);
- `"equilibrium"`: the equilibrium at `lambda_plus` along `path` (F, m(0), s_c, y, case).

**Batching.** `method="vmap"` vectorises the whole batch; on CPU an adaptive integration under
`vmap` runs every lane for as many steps as the slowest lane needs, so `method="map"`
(`jax.lax.map` over chunks of `batch_size`) can be faster for the integrating quantities —
`benchmarks/bench_sweep.py` measures both. For `"transitions"` one set at a time (the default)
is fastest: inside a chunk the conditionals (is there a fold, is the fallback needed) become
selects and every set pays for every branch (`benchmarks/bench_transitions.py`).

**Devices.** With several local devices (GPUs, or CPU devices from
`XLA_FLAGS=--xla_force_host_platform_device_count=N`) the batch is padded to a multiple of the
device count and sharded along its axis with `jax.sharding.NamedSharding` over a 1-D mesh;
XLA partitions the vectorised computation, one shard per device.

**Several hosts.** Call `jax.distributed.initialize()` in every process first; `jax.devices()`
then lists the devices of all hosts and the same mesh spans them. Each process passes its own
slice of the parameter sets; build the global input with
`jax.make_array_from_process_local_data(sharding, local_block)` and call `sweep_arrays` with
it — the computation is the same, only the array's placement changes.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .branches import REASONS, free_arc_events
from .equilibrium import RESULTS, equilibrium_of_vector
from ..cache import program
from ..errors import ParameterError
from ..solvers.numerics import DEFAULT, TRANSITIONS_DEFAULT, Numerics
from ..model.params import FIELDS, AntherParams
from .transitions import transitions_of_vector

QUANTITIES = ("opening", "transitions", "equilibrium")

#: The output columns of each quantity (besides `ok` and `reason`), in the order a CSV has them.
OUTPUTS = {
    "opening": ("opening",),
    "transitions": ("opening", "snap_through", "fold", "release"),
    "equilibrium": ("case", "contact_force", "moment_base", "contact_s", "y_symmetry"),
}


def _one(p, quantity, static, path):
    # `reason` codes: those of `branches.REASONS` (opening, transitions; -1 for a refinement
    # Newton solve that failed after the branches were located), or for equilibria
    # 10 × `equilibrium.RESULTS` code + the branch reason. See `failure_message`.
    if quantity == "opening":
        ev = free_arc_events(p, static)
        reason = ev["opening_reason"]
        return {"opening": ev["opening"], "ok": reason == 0, "reason": reason}
    if quantity == "transitions":
        # A sweep keeps the four values only: no case I samples (equilibrium guesses).
        tr = transitions_of_vector(p, static, case_i=False)
        reason = jnp.where(tr.converged, 0, jnp.where(tr.reason > 0, tr.reason, -1))
        return {
            "opening": tr.opening,
            "snap_through": tr.snap_through,
            "fold": tr.fold,
            "release": tr.release,
            "ok": tr.converged,
            "reason": reason,
        }
    fields, branch_reason = equilibrium_of_vector(p, None, static[0], path, static[1])
    return {
        "case": fields["case_code"],
        "contact_force": fields["contact_force"],
        "moment_base": fields["moment_base"],
        "contact_s": fields["contact_s"],
        "y_symmetry": fields["y_symmetry"],
        "ok": fields["result"] == 0,
        "reason": 10 * fields["result"] + jnp.where(fields["result"] == 2, branch_reason, 0),
    }


def failure_message(quantity: str, reason: int) -> str:
    """Put a failed parameter set's `reason` code into words.

    **Arguments:** `quantity` (of the sweep), `reason` (the code [`antherjax.sweep`][] returns).

    **Returns:** one line, e.g. "the free arc never reaches the symmetry line …".
    """
    reason = int(reason)
    if quantity == "equilibrium":
        result, branch = divmod(reason, 10)
        text = RESULTS.get(result, f"result code {result}")
        return f"{text}: {REASONS[branch]}" if result == 2 and branch else text
    if reason == -1:
        return "a refinement Newton solve did not converge"
    return REASONS.get(reason) or "did not converge"


@program("sweep", static_argnums=(1, 2, 3, 4, 5))
def _batched(pmat, quantity, static, path, method, batch_size):
    one = functools.partial(_one, quantity=quantity, static=static, path=path)
    if method == "vmap":
        return jax.vmap(one)(pmat)
    return jax.lax.map(one, pmat, batch_size=batch_size)


def default_numerics(quantity: str) -> Numerics:
    """The solver settings a sweep uses unless told.

    **Arguments:** `quantity`, of `QUANTITIES`.

    **Returns:** those of [`antherjax.transitions`][] for `"transitions"` (Dopri8, 1e-10),
    those of [`antherjax.equilibrium`][] otherwise.
    """
    return TRANSITIONS_DEFAULT if quantity == "transitions" else DEFAULT


def sweep_arrays(pmat, *, quantity="opening", formulation="thin", path="dehydration",
                 method="vmap", batch_size=None, numerics: Numerics | None = None):
    """`sweep` on an (n, 8) array of packed parameter vectors (already placed on devices).

    **Arguments:** as [`antherjax.sweep`][], with `pmat` the rows `params.to_vector(λ0⁺)`.

    **Returns:** a dict of (n,) device arrays: the quantity's `OUTPUTS`, `ok` and `reason`.
    """
    numerics = default_numerics(quantity) if numerics is None else numerics
    return _batched(pmat, quantity, (formulation, numerics), path, method, batch_size)


def sweep(
    params: AntherParams,
    *,
    quantity: str = "opening",
    lambda_plus=1.6,
    path: str = "dehydration",
    method: str | None = None,
    batch_size: int | None = None,
    devices=None,
    numerics: Numerics | None = None,
) -> dict:
    """Evaluate `quantity` for every parameter set of a batched `params`.

    **Arguments:**

    - `params`: [`antherjax.AntherParams`][] with array fields of a common length (scalars
      broadcast).
    - `quantity`: `"opening"`, `"transitions"` or `"equilibrium"`.
    - `lambda_plus`: λ0⁺ (scalar or per set) for `"equilibrium"`; `path`: its path.
    - `method`: `"vmap"` or `"map"` (`jax.lax.map`, sequential or in chunks of `batch_size`).
      Default: `"map"` — measured fastest on CPU for every quantity
      (`benchmarks/bench_sweep.py`); for `"equilibrium"` by far, since under `vmap` the case
      switch becomes a select and every lane runs every case's Newton solve.
    - `batch_size`: chunk size of `"map"` (default 256 for `"opening"`, sequential otherwise:
      an adaptive solve under `vmap` runs every lane to the slowest).
    - `devices`: devices to shard over (default: all local devices).
    - `numerics`: solver settings (default: those of [`antherjax.transitions`][] for
      `"transitions"` — Dopri8 at 1e-10, the same answers to 1e-8 in λ0⁺ — and of
      [`antherjax.equilibrium`][] otherwise).

    **Returns:** a dict of NumPy arrays of length n: the quantity's outputs (`OUTPUTS`),
    `"ok"` (converged sets) and `"reason"` (why a set failed; `failure_message` words it).
    """
    columns = [np.asarray(getattr(params, name), dtype=np.float64) for name in FIELDS]
    columns.append(np.asarray(lambda_plus, dtype=np.float64))
    n = max(c.size for c in columns)
    pmat = np.stack([np.broadcast_to(c.reshape(-1) if c.size > 1 else c, (n,)) for c in columns], 1)
    return sweep_matrix(pmat, quantity=quantity, formulation=params.formulation, path=path,
                        method=method, batch_size=batch_size, devices=devices, numerics=numerics)


def _check_options(quantity, method):
    if quantity not in QUANTITIES:
        raise ParameterError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    if method not in (None, "vmap", "map"):
        raise ParameterError(f"method must be 'vmap' or 'map', got {method!r}")


def sweep_matrix(pmat, *, quantity="opening", formulation="thin", path="dehydration",
                 method=None, batch_size=None, devices=None, numerics: Numerics | None = None):
    """[`antherjax.sweep`][] on an (n, 8) NumPy array of packed parameter vectors.

    **Arguments:** `pmat`, rows `params.to_vector(λ0⁺)` (`FIELDS` order, then λ0⁺); the
    others as [`antherjax.sweep`][].

    **Returns:** a dict of (n,) NumPy arrays, as [`antherjax.sweep`][].
    """
    _check_options(quantity, method)
    method = "map" if method is None else method
    if batch_size is None and quantity == "opening":
        # Closed-form arcs have no adaptive loops: chunks vectorise well.
        batch_size = 256
    pmat = np.asarray(pmat, dtype=np.float64)
    n = pmat.shape[0]
    devices = jax.local_devices() if devices is None else list(devices)
    n_dev = len(devices)
    pad = (-n) % n_dev
    if pad:
        pmat = np.concatenate([pmat, np.repeat(pmat[-1:], pad, axis=0)])
    if n_dev > 1:
        mesh = Mesh(np.array(devices), ("batch",))
        placed = jax.device_put(pmat, NamedSharding(mesh, PartitionSpec("batch", None)))
    else:
        placed = jax.device_put(pmat, devices[0])
    per_device = pmat.shape[0] // n_dev
    out = sweep_arrays(
        placed, quantity=quantity, formulation=formulation, path=path, method=method,
        batch_size=None if batch_size is None else min(batch_size, per_device), numerics=numerics,
    )
    return {k: np.asarray(v)[:n] for k, v in out.items()}


#: Rows per chunk of `sweep_chunks` (about 0.1–0.5 s of work each on one CPU core).
CHUNK = {"opening": 512, "transitions": 8, "equilibrium": 32}


def _failed_rows(quantity, n, message):
    # No case is known for a set that raised: code 0 (the case codes are 1, 2, 3).
    out = {name: np.zeros(n, dtype=np.int32) if name == "case" else np.full(n, np.nan)
           for name in OUTPUTS[quantity]}
    out["ok"] = np.zeros(n, dtype=bool)
    out["error"] = [message] * n
    return out


def _one_line_error(err) -> str:
    text = str(err).strip()
    return f"{type(err).__name__}: {text.splitlines()[0] if text else ''}"[:200]


def sweep_chunks(pmat, *, quantity="opening", formulation="thin", path="dehydration",
                 chunk: int | None = None, numerics: Numerics | None = None, devices=None):
    """Evaluate the rows of `pmat` chunk by chunk, yielding each chunk as soon as it is done.

    Every chunk is padded to `chunk` rows (by repeating its last row), so one compilation
    serves the whole sweep. A parameter set that fails never stops the sweep: its outputs are
    NaN, `ok` is False and `error` says why — the solver's reason, or the exception a chunk
    raised (the chunk is then bisected, so that only the culprits are lost).

    **Arguments:** `pmat`, an (n, 8) array of packed rows; `chunk`, rows per chunk (default
    `CHUNK[quantity]`); the others as [`antherjax.sweep`][].

    **Yields:** `(start, out)`: the first row index of the chunk and a dict of NumPy arrays
    (`OUTPUTS[quantity]`, `ok`) plus `error`, a list of strings (`""` for a converged set).
    """
    _check_options(quantity, None)
    pmat = np.asarray(pmat, dtype=np.float64)
    chunk = CHUNK[quantity] if chunk is None else int(chunk)
    if chunk <= 0:
        raise ParameterError(f"chunk must be a positive integer, got {chunk}")

    def run(rows):
        k = rows.shape[0]
        padded = np.concatenate([rows, np.repeat(rows[-1:], chunk - k, axis=0)])
        out = sweep_matrix(padded, quantity=quantity, formulation=formulation, path=path,
                           devices=devices, numerics=numerics)
        out = {key: value[:k] for key, value in out.items()}
        reasons = out.pop("reason")
        out["error"] = ["" if ok else failure_message(quantity, r)
                        for ok, r in zip(out["ok"].tolist(), reasons.tolist())]
        for name in OUTPUTS[quantity]:
            if name != "case":
                out[name] = np.where(out["ok"], out[name], np.nan)
        return out

    def isolate(rows):
        # Bisect a chunk that raised (each half padded to the same shape: no recompilation)
        # until only the sets that raise are left; they get NaN and the exception's first line.
        try:
            return [run(rows)]
        except Exception as err:  # noqa: BLE001 — never stop the sweep
            if rows.shape[0] == 1:
                return [_failed_rows(quantity, 1, _one_line_error(err))]
            half = rows.shape[0] // 2
            return isolate(rows[:half]) + isolate(rows[half:])

    for start in range(0, pmat.shape[0], chunk):
        parts = isolate(pmat[start:start + chunk])
        out = {key: (sum((p[key] for p in parts), []) if key == "error"
                     else np.concatenate([p[key] for p in parts])) for key in parts[0]}
        yield start, out
