"""Exceptions raised by antherjax. Each carries a one-line message naming what is wrong."""


class AntherError(Exception):
    """Base class of antherjax's errors (the CLI prints these as one line)."""


class ParameterError(AntherError, ValueError):
    """A non-physical or malformed parameter value."""


class ConvergenceError(AntherError, RuntimeError):
    """A Newton shooting solve did not converge, or its answer failed a check."""


class InputError(AntherError, ValueError):
    """A missing, malformed or degenerate input file (e.g. a traced outline)."""


def one_line(err: BaseException) -> str:
    """The line a user sees for `err`: an `AntherError`'s message, any other error's type and
    the first line of its message (the CLI, and the `error` column of a batch)."""
    text = str(err).strip()
    text = text.splitlines()[0] if text else ""
    return text if isinstance(err, AntherError) else f"{type(err).__name__}: {text}"
