"""`python -m antherjax.cli ARGS`: the `antherjax` command (used by `sweep --processes`)."""

import sys

from .commands import main

sys.exit(main())
