"""The `antherjax` command (`antherjax COMMAND --help`): the parser and most commands in
`antherjax.cli.commands`, the fitting commands (`fit`, `posterior`) in `antherjax.cli.fitting`,
the whole-anther command (`anther`) in `antherjax.cli.anther`."""

from .commands import build_parser, main

__all__ = ["build_parser", "main"]
