"""antherjax: a fast, differentiable JAX solver for the biomechanics of anther opening.

Implements the bilayer-rod model of Nelson et al. (New Phytologist 2012) as specified in
MODEL.md: equilibria of the three configurations (closed case I, closed case II, open case III),
their transitions with hysteresis, fits of traced locule outlines, and everything
differentiable in the parameters.

Layers (docs/architecture.md): `antherjax.model` (the physics, jax.numpy only) below
`antherjax.solvers` (integration, Newton, implicit differentiation, shooting) below
`antherjax.analysis` (equilibria, transitions, continuation, sweeps, stresses, stiffness,
phenotypes, the whole anther) and `antherjax.fit` (outlines and parameter estimation), with `antherjax.plots`
(the only importer of matplotlib) and `antherjax.cli` on top. This module only re-exports.

**Double precision.** Importing antherjax sets `jax_enable_x64 = True` for the whole
process: the shooting residuals are solved to 1e-10, out of reach in float32. Arrays the
caller creates afterwards default to float64 too; call
`jax.config.update("jax_enable_x64", False)` after the import to undo it for your own code
(antherjax's results are then no longer guaranteed).

**Compilation cache.** Importing antherjax also points JAX's persistent compilation cache at
`$ANTHERJAX_CACHE` (default `~/.cache/antherjax/jax`; see `antherjax.cache`), so programs
compiled once on a machine load in later processes. `ANTHERJAX_CACHE=off` opts out.
"""

import jax

jax.config.update("jax_enable_x64", True)

# ruff: noqa: E402
from . import cache

# Compile once per machine, not once per process (opt out: ANTHERJAX_CACHE=off).
cache.enable_compilation_cache()

from .errors import AntherError, ConvergenceError, InputError, ParameterError

from .model.cellscale import CellScale
from .model.params import AntherParams

from .solvers.numerics import Numerics

from .analysis.anther import AntherConfiguration, AntherFront, anther_front
from .analysis.continuation import BifurcationDiagram, Branch, continuation
from .analysis.equilibria import Equilibria, equilibria
from .analysis.equilibrium import Equilibrium, Shape, equilibrium
from .analysis.profile import AntherProfile, WallProperties, read_profile
from .analysis.phenotype import (
    PhaseDiagram, Phenotype, Prediction, opening_margin, phase_diagram, predict,
)
from .analysis.sensitivity import SensitivityResult, sensitivity
from .analysis.stiffness import StiffnessResult, stiffness_from_load
from .analysis.sweep import sweep
from .analysis.transitions import Transitions, transitions

from .fit.joint import fit_joint
from .fit.outline import Outline, read_outline
from .fit.posterior import Posterior, sample_posterior
from .fit.results import FitResult, Identifiability, JointFitResult
from .fit.shared import fit_shared
from .fit.batch import fit_files
from .fit.single import fit_outline, fit_outlines
from .fit.synthetic import synthetic_outline

__all__ = [
    # errors
    "AntherError",
    "ConvergenceError",
    "InputError",
    "ParameterError",
    # model
    "AntherParams",
    "CellScale",
    # solvers
    "Numerics",
    # analysis
    "AntherConfiguration",
    "AntherFront",
    "AntherProfile",
    "BifurcationDiagram",
    "Branch",
    "Equilibria",
    "Equilibrium",
    "PhaseDiagram",
    "Phenotype",
    "Prediction",
    "SensitivityResult",
    "Shape",
    "StiffnessResult",
    "Transitions",
    "WallProperties",
    "anther_front",
    "continuation",
    "equilibria",
    "equilibrium",
    "opening_margin",
    "phase_diagram",
    "predict",
    "read_profile",
    "sensitivity",
    "stiffness_from_load",
    "sweep",
    "transitions",
    # fit
    "FitResult",
    "Identifiability",
    "JointFitResult",
    "Outline",
    "Posterior",
    "fit_joint",
    "fit_outline",
    "fit_outlines",
    "fit_files",
    "fit_shared",
    "read_outline",
    "sample_posterior",
    "synthetic_outline",
]
__version__ = "0.1.0"
