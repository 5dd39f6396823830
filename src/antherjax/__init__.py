"""antherjax: a fast, differentiable JAX solver for the biomechanics of anther opening.

Implements the bilayer-rod model of Nelson et al. (New Phytologist 2012) as specified in
MODEL.md: equilibria of the three configurations (closed case I, closed case II, open case III),
their transitions with hysteresis, and everything differentiable in the parameters.
"""

import jax

# Double precision throughout: shooting residuals are solved to 1e-10.
jax.config.update("jax_enable_x64", True)

from .errors import AntherError, ConvergenceError, ParameterError  # noqa: E402
from .params import AntherParams  # noqa: E402
from .numerics import Numerics  # noqa: E402
from .equilibrium import Equilibrium, Shape, equilibrium  # noqa: E402
from .transitions import Transitions, transitions  # noqa: E402
from .continuation import BifurcationDiagram, continuation  # noqa: E402

__all__ = [
    "AntherError",
    "AntherParams",
    "BifurcationDiagram",
    "ConvergenceError",
    "Equilibrium",
    "Numerics",
    "ParameterError",
    "Shape",
    "Transitions",
    "continuation",
    "equilibrium",
    "transitions",
]
__version__ = "0.1.0"
