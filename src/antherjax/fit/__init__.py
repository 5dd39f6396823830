"""Estimating parameters from traced locule outlines. Imports `antherjax.model`, `solvers` and
`analysis`; never `antherjax.plots` at import time (the result types' `.plot()` import it
when called).

- `outline`: reading and validating outlines (CSV, ImageJ ROI), the `Outline` type.
- The machinery, bottom up: `free` (which parameters move, on what scale), `geometry` (rigid
  maps, point-to-curve distance, Kabsch/ICP), `curve` (the wall of a forced case), `misfit`
  (an outline's weighted residual), `library` (the shape library that screens the cases and
  starts the fits), `lm` (Levenberg–Marquardt), `uncertainty` (observed information, error
  bars, identifiability), `results` (the result types).
- The fits: `single` (`fit_outline`, `fit_outlines`), `joint` (`fit_joint`), `shared`
  (`fit_shared`, profile Gauss–Newton), and `synthetic` (`synthetic_outline`). Their public
  names are re-exported by `antherjax`.
"""
