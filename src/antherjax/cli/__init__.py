"""The `antherjax` command (`antherjax COMMAND --help`): the parser and most commands in
`antherjax.cli.commands`, the fitting commands (`fit`, `posterior`) in `antherjax.cli.fitting`."""

from .commands import build_parser, main

__all__ = ["build_parser", "main"]
