r"""Batched evaluation over many parameter sets, on one device or sharded over all of them.

`sweep(params, quantity=...)` takes an [`antherjax.AntherParams`][] whose fields are arrays of
one common length $n$ (the parameter sets; scalars broadcast) and evaluates, for every set,

- `"opening"`: the opening hydration λ0⁺ (II → III) — closed-form arcs only, no integration;
- `"transitions"`: opening, snap-through, fold and release (the full branch tracing);
- `"equilibrium"`: the equilibrium at `lambda_plus` along `path` (F, m(0), s_c, y, case).

**Batching.** `method="vmap"` vectorises the whole batch; on CPU an adaptive integration under
`vmap` runs every lane for as many steps as the slowest lane needs, so `method="map"`
(`jax.lax.map` over chunks of `batch_size`) can be faster for the integrating quantities —
`benchmarks/bench_sweep.py` measures both.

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
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .branches import free_arc_events
from .equilibrium import equilibrium_of_vector
from ..errors import ParameterError
from ..solvers.numerics import DEFAULT, Numerics
from ..model.params import FIELDS, AntherParams
from .transitions import transitions_of_vector

QUANTITIES = ("opening", "transitions", "equilibrium")


def _one(p, quantity, static, path):
    if quantity == "opening":
        ev = free_arc_events(p, static)
        ok = (ev["ok_open"] > 0) & ev["tip_first"] & ~ev["never_closes"]
        return {"opening": ev["opening"], "ok": ok}
    if quantity == "transitions":
        tr = transitions_of_vector(p, static)
        return {
            "opening": tr.opening,
            "snap_through": tr.snap_through,
            "fold": tr.fold,
            "release": tr.release,
            "ok": tr.converged,
        }
    fields, _ = equilibrium_of_vector(p, None, static[0], path, static[1])
    return {
        "case": fields["case_code"],
        "contact_force": fields["contact_force"],
        "moment_base": fields["moment_base"],
        "contact_s": fields["contact_s"],
        "y_symmetry": fields["y_symmetry"],
        "ok": fields["result"] == 0,
    }


@functools.partial(jax.jit, static_argnums=(1, 2, 3, 4, 5))
def _batched(pmat, quantity, static, path, method, batch_size):
    one = functools.partial(_one, quantity=quantity, static=static, path=path)
    if method == "vmap":
        return jax.vmap(one)(pmat)
    return jax.lax.map(one, pmat, batch_size=batch_size)


def sweep_arrays(pmat, *, quantity="opening", formulation="thin", path="dehydration",
                 method="vmap", batch_size=None, numerics: Numerics = DEFAULT):
    """`sweep` on an (n, 8) array of packed parameter vectors (already placed on devices)."""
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
    numerics: Numerics = DEFAULT,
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

    **Returns:** a dict of NumPy arrays of length n (`"ok"` marks converged sets).
    """
    if quantity not in QUANTITIES:
        raise ParameterError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    method = "map" if method is None else method
    if batch_size is None and quantity == "opening":
        # Closed-form arcs have no adaptive loops: chunks vectorise well.
        batch_size = 256
    if method not in ("vmap", "map"):
        raise ParameterError(f"method must be 'vmap' or 'map', got {method!r}")
    columns = [np.asarray(getattr(params, name), dtype=np.float64) for name in FIELDS]
    columns.append(np.asarray(lambda_plus, dtype=np.float64))
    n = max(c.size for c in columns)
    pmat = np.stack([np.broadcast_to(c.reshape(-1) if c.size > 1 else c, (n,)) for c in columns], 1)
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
        placed, quantity=quantity, formulation=params.formulation, path=path, method=method,
        batch_size=None if batch_size is None else min(batch_size, per_device), numerics=numerics,
    )
    return {k: np.asarray(v)[:n] for k, v in out.items()}
