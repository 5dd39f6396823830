"""Several processes on JAX's own distributed runtime: joining them, a barrier, and a local
launcher.

Every process calls `jax.distributed.initialize(coordinator_address, num_processes,
process_id)` before any JAX computation; process 0 hosts the coordination service at the
coordinator's address and the others connect to it. Afterwards `jax.devices()` lists the
devices of every process and `jax.local_devices()` this process's own; each process solves its
share of a design on its local devices and the processes meet at barriers of the coordination
service (`barrier`).

**Local runs** (`antherjax sweep --processes P`): `launch_local` starts P copies of the same
command as child processes joined on the loopback interface only — the coordinator binds
`127.0.0.1:<a free port>` — with a bounded time to join
(`INIT_TIMEOUT`). **Several hosts**: one command per host with `--coordinator HOST:PORT
--num-processes P --process-id I` (HOST is process 0's address), or `--coordinator auto` under
SLURM (and the other clusters JAX detects), where `jax.distributed.initialize()` reads the
process count and ids from the environment.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

from ..errors import AntherError, ParameterError

#: Seconds the processes may take to join the coordinator before giving up.
INIT_TIMEOUT = 120
#: Seconds the first process to finish its share may wait for the last (one week).
BARRIER_TIMEOUT = 7 * 24 * 3600
_LOOPBACK = ("127.0.0.1", "localhost")


def free_port() -> int:
    """Pick a TCP port for a local coordinator.

    **Returns:** a port free on 127.0.0.1 right now (the OS picks it).
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def parse_coordinator(text: str) -> tuple[str, int]:
    """Split a coordinator address.

    **Arguments:** `text`, `HOST:PORT` with 0 < PORT < 65536.

    **Returns:** `(host, port)`. **Raises:** a one-line [`antherjax.ParameterError`][].
    """
    host, colon, port = str(text).rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ParameterError(f"--coordinator must be HOST:PORT (or auto), got {text!r}")
    return host, int(port)


def initialize(coordinator: str, num_processes: int | None = None,
               process_id: int | None = None, *, timeout: int = INIT_TIMEOUT) -> tuple[int, int]:
    """Join this process to a distributed run (before any JAX computation).

    **Arguments:**

    - `coordinator`: `HOST:PORT` of process 0, or `"auto"` to let
      `jax.distributed.initialize()` read SLURM's (or another cluster's) environment.
    - `num_processes`, `process_id`: required with `HOST:PORT`.
    - `timeout`: seconds to wait for every process to join.

    With a loopback HOST (`127.0.0.1`, `localhost`) the coordinator binds the loopback
    interface only; otherwise every interface, so that the other hosts can reach it.

    **Returns:** `(process_id, num_processes)` as JAX sees them.
    """
    import jax

    if coordinator == "auto":
        jax.distributed.initialize(initialization_timeout=timeout)
    else:
        host, port = parse_coordinator(coordinator)
        bind = f"127.0.0.1:{port}" if host in _LOOPBACK else None
        jax.distributed.initialize(
            coordinator_address=f"{'127.0.0.1' if host == 'localhost' else host}:{port}",
            num_processes=num_processes, process_id=process_id,
            initialization_timeout=timeout, coordinator_bind_address=bind,
        )
    return jax.process_index(), jax.process_count()


def barrier(name: str, *, timeout: float = BARRIER_TIMEOUT) -> None:
    """Wait until every process of the run has reached the barrier `name`.

    The wait is on the coordination service (`wait_at_barrier` of JAX's distributed client,
    what JAX's own checkpointing uses), so the first process to finish its share may wait for
    the last for as long as `timeout` seconds; a process that dies is detected by the
    service's heartbeats instead. No collective runs (a device barrier,
    `multihost_utils.sync_global_devices`, gives its peers only 30 s to arrive; it is the
    fallback where the client is not reachable).

    **Arguments:** `name`, the same in every process; `timeout`, seconds.

    **Returns:** None, once every process has arrived.
    """
    try:
        from jax._src import distributed as jax_distributed

        client = jax_distributed.global_state.client
    except (ImportError, AttributeError):
        client = None
    if client is not None and hasattr(client, "wait_at_barrier"):
        client.wait_at_barrier(name, timeout_in_ms=int(timeout * 1000))
    else:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def shutdown() -> None:
    """Leave the distributed run: wait for the other processes, then stop the coordinator.

    **Returns:** None.
    """
    import jax

    jax.distributed.shutdown()


def _error_line(log: str) -> str:
    try:
        with open(log, errors="replace") as f:
            lines = [ln.strip() for ln in f if ln.strip()]
    except OSError:
        return ""
    mine = [ln for ln in lines if ln.startswith("antherjax: error:")]
    if mine:
        return mine[-1].removeprefix("antherjax: error:").strip()
    return lines[-1][:200] if lines else ""


def launch_local(argv: list[str], processes: int, *, logs: list[str], poll=None,
                 poll_interval: float = 0.5) -> None:
    """Run `antherjax ARGV` as `processes` local processes joined on 127.0.0.1.

    Child `i` runs `python -m antherjax.cli ARGV --processes 1 --coordinator 127.0.0.1:PORT
    --num-processes P --process-id i` (the later flags override any in ARGV), with its
    stderr in `logs[i]`. `poll()` is called every `poll_interval` seconds while they run (a
    progress bar). If a child fails the others are stopped and its one-line error raised;
    on an interrupt (Ctrl-C) the children are stopped too and what they wrote is kept.

    **Arguments:** `argv` (the command's arguments), `processes`, `logs` (one stderr file per
    child), `poll` and `poll_interval`.

    **Returns:** None, once every child has exited successfully.

    **Raises:** [`antherjax.AntherError`][] naming the process that failed and why.
    """
    port = free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    children = []
    try:
        for i in range(processes):
            cmd = [sys.executable, "-m", "antherjax.cli", *argv, "--processes", "1",
                   "--coordinator", f"127.0.0.1:{port}", "--num-processes", str(processes),
                   "--process-id", str(i), "--no-progress"]
            with open(logs[i], "w") as log:
                children.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log,
                                                 stdin=subprocess.DEVNULL, env=env))
        while True:
            codes = [c.poll() for c in children]
            bad = [i for i, code in enumerate(codes) if code not in (None, 0)]
            if bad:
                i = bad[0]
                time.sleep(poll_interval)  # let a coordinated failure settle on its first cause
                raise AntherError(
                    f"process {i} of {processes} failed (exit {codes[i]}): "
                    f"{_error_line(logs[i]) or 'see ' + logs[i]}")
            if poll is not None:
                poll()
            if all(code == 0 for code in codes):
                return
            time.sleep(poll_interval)
    finally:
        for child in children:
            if child.poll() is None:
                child.terminate()
        for child in children:
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()


def sweep_local(argv: list[str], out: str, processes: int, *, total: int, done: int,
                progress: bool = True) -> int:
    """`antherjax sweep ARGV` over `processes` local processes, one progress bar for all.

    The bar counts the rows in `out` (`done` at the start) and in the part files; each
    child's stderr goes to `OUT.part-i-of-P.log`, removed once the sweep has succeeded.

    **Arguments:** `argv`, `out`, `processes`; `total` (design rows), `done` (rows already in
    `out`), `progress` (the bar on stderr).

    **Returns:** the number of rows computed by this run (not already in `out` or the parts).
    """
    from tqdm.auto import tqdm

    from .sweepfile import count_rows, part_path

    parts = [part_path(out, i, processes) for i in range(processes)]
    logs = [part[: -len(".csv")] + ".log" for part in parts]
    before = done + sum(count_rows(part) for part in parts)
    bar = tqdm(total=total, initial=before, unit="set", file=sys.stderr, disable=not progress,
               mininterval=0.5, dynamic_ncols=True, desc=f"{processes} processes")

    def poll():
        # After the merge the parts are gone and the rows are in `out`.
        n = max(count_rows(out), done + sum(count_rows(part) for part in parts))
        if n != bar.n:
            bar.update(n - bar.n)

    try:
        launch_local(argv, processes, logs=logs, poll=poll)
        poll()
    finally:
        bar.close()
    for log in logs:
        if os.path.exists(log):
            os.remove(log)
    return total - before
