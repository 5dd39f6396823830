"""JAX's persistent compilation cache for antherjax, on by default.

Importing antherjax points JAX's persistent compilation cache at `$ANTHERJAX_CACHE` (default
`~/.cache/antherjax/jax`), so a program compiled once on a machine is loaded, not recompiled,
by later processes: the second notebook kernel, the next CLI call. JAX caches *compilation*,
not tracing; tracing the diffrax/optimistix programs is still paid once per process.

This changes a process-wide JAX setting, like `jax_enable_x64`. Opt out with
`ANTHERJAX_CACHE=off` in the environment before importing antherjax. A cache directory that
cannot be created (a read-only home) leaves the cache off rather than failing, and a directory
the user already configured (`jax_compilation_cache_dir`) is left as it is.
"""

from __future__ import annotations

import os

import jax

#: Values of `$ANTHERJAX_CACHE` that turn the cache off.
OFF = ("off", "0", "false", "no", "")


def cache_dir() -> str | None:
    """The directory antherjax caches compilations in, or None when the cache is off."""
    value = os.environ.get("ANTHERJAX_CACHE")
    if value is not None and value.strip().lower() in OFF:
        return None
    return value or os.path.expanduser("~/.cache/antherjax/jax")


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
