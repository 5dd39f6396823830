"""What the commands share: the parameter flags (`--preset`, `--alpha`, ...) and number
parsing."""

from __future__ import annotations

import argparse

PRESETS = ("lily", "mutant", "arabidopsis")
PARAM_FIELDS = ("alpha", "beta", "phi", "kappa0", "lambda_minus", "x0", "theta0")


def finite_float(text: str) -> float:
    """argparse type: a number. `nan` and `inf` parse, so that the parameter checks refuse them
    with one line naming the parameter (argparse's own error would print the usage too)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    return value


def add_param_flags(parser: argparse.ArgumentParser) -> None:
    """`--preset`, one flag per parameter, `--formulation` and `--json`."""
    from ..fit.options import FORMULATION_HELP, PARAM_HELP

    parser.add_argument("--preset", choices=PRESETS, default="lily",
                        help="parameter set giving every value not set by a flag (default: lily)")
    for flag, text in PARAM_HELP:
        parser.add_argument(f"--{flag}", type=finite_float, default=None,
                            help=f"{text}; overrides the preset")
    parser.add_argument("--formulation", choices=("thin", "offset"), default=None,
                        help=FORMULATION_HELP)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def params_from(args):
    """The `AntherParams` of the parsed flags: the preset with the flags given."""
    from ..model.params import AntherParams

    overrides = {
        key: getattr(args, key) for key in PARAM_FIELDS if getattr(args, key) is not None
    }
    if args.formulation is not None:
        overrides["formulation"] = args.formulation
    return getattr(AntherParams, args.preset)(**overrides)
