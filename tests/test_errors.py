"""The one line a user sees for an error (the CLI, a batch's `error` column)."""

import antherjax as aj
from antherjax.errors import one_line


def test_an_antherjax_error_is_its_message_and_anything_else_names_its_type():
    assert one_line(aj.ParameterError("phi must be > 0, got -1")) == "phi must be > 0, got -1"
    assert one_line(ValueError("could not convert\nTraceback ...")) == \
        "ValueError: could not convert"
    assert one_line(RuntimeError()) == "RuntimeError: "
