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
from .errors import InputError  # noqa: E402
from .outline import Outline, read_outline  # noqa: E402
from .fit import FitResult, fit_outline, fit_outlines, fit_joint, synthetic_outline  # noqa: E402
from .stiffness import StiffnessResult, stiffness_from_load  # noqa: E402
from .population import fit_shared  # noqa: E402
from .cellscale import CellScale  # noqa: E402
from .phenotype import Phenotype, Prediction, opening_margin, phase_diagram, predict  # noqa: E402

__all__ = [
    "CellScale",
    "Phenotype",
    "Prediction",
    "opening_margin",
    "phase_diagram",
    "predict",
    "FitResult",
    "InputError",
    "Outline",
    "StiffnessResult",
    "fit_joint",
    "fit_shared",
    "fit_outline",
    "fit_outlines",
    "read_outline",
    "stiffness_from_load",
    "synthetic_outline",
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
