"""The fit command's options: every flag has help text with its meaning and unit."""

import argparse

from antherjax.fit.options import add_fit_arguments


def test_every_fit_flag_has_help_with_units():
    parser = argparse.ArgumentParser()
    add_fit_arguments(parser, float, ("lily", "mutant"))
    for action in parser._actions:
        assert action.help, action.option_strings
    text = parser.format_help()
    assert "radians" in text and "micrometres" in text and "III (open)" in text
    assert "not the traced length" in text
    args = parser.parse_args(["wall.csv", "--free", "lambda_plus,L0", "--theta0", "1.2"])
    assert args.L0 is None and args.loss == "cauchy" and args.theta0 == 1.2
