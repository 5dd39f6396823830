"""Estimating parameters from traced locule outlines: reading outlines (`outline`), the
fitting machinery and its result types, fits of one outline, joint and shared fits of many,
and synthetic outlines for tests and studies. Imports `antherjax.model`, `solvers` and
`analysis`; never `antherjax.plots` at import time."""
