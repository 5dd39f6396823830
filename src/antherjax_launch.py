"""The `antherjax` command's entry point (`[project.scripts]`).

It lives outside the package on purpose: importing `antherjax` imports JAX, which takes 1-3 s,
and Ctrl-C in that time went wrong in two ways. Raised in the import itself, it ended in
Python's traceback instead of the one line an interruption gives everywhere else
(`antherjax.cli.commands.main`). Raised inside JAX's garbage-collection callback, which runs
often while JAX's modules load, Python printed "Exception ignored in: _xla_gc_callback" and
swallowed it, and the command ran on to its end (seen with Ctrl-C 0.3-1.5 s after the start).
So while the package imports, Ctrl-C is only noted (a SIGINT handler that records it), and
acted on once the import is done.
"""

import signal
import sys


def main() -> int:
    noted = []
    deferred = (signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if deferred:  # not where SIGINT is ignored (a background job) or handled by an embedder
        signal.signal(signal.SIGINT, lambda signum, frame: noted.append(signum))
    try:
        from antherjax.cli import main as run
    except KeyboardInterrupt:
        noted.append(signal.SIGINT)
    finally:
        if deferred:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    if noted:
        print("antherjax: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
