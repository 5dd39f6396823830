"""The result types of the fits: [`antherjax.FitResult`][] (one outline),
[`antherjax.JointFitResult`][] (several outlines sharing parameters) and the
[`antherjax.Identifiability`][] report they carry. Their pictures are drawn by
`antherjax.plots.fit` (imported only when `.plot()` is called)."""

from __future__ import annotations

import equinox as eqx
import numpy as np

from ..model.params import AntherParams


class Identifiability(eqx.Module):
    """Identifiability of the free parameters (the placement is included in the analysis).

    **Fields:** `names` (free model parameters, then rotation, tx, ty), `singular_values`
    (of the column-normalised Jacobian, relative to the largest), `correlations` (matrix over
    the free model parameters; NaN rows for non-identifiable ones), `not_identifiable`
    (names), `combinations` (for each near-null direction, the names it involves),
    `notes` (human-readable lines).
    """

    names: tuple
    singular_values: np.ndarray
    correlations: np.ndarray
    not_identifiable: tuple
    combinations: tuple
    notes: tuple

    def to_dict(self) -> dict:
        corr = np.where(np.isfinite(self.correlations), self.correlations, np.nan)
        return {
            "singular_values": [float(v) for v in self.singular_values],
            "not_identifiable": list(self.not_identifiable),
            "combinations": [list(c) for c in self.combinations],
            "correlations": [[None if not np.isfinite(v) else float(v) for v in row] for row in corr],
            "notes": list(self.notes),
        }


class FitResult(eqx.Module):
    """A fitted outline.

    **Fields:** `names` (free parameters), `values`/`stderr` (dicts; `stderr[name]` is `None`
    where the parameter is not identifiable), `covariance` (free model parameters, natural
    units), `case` ("I", "II", "III"), `rms_um` (unweighted RMS point-to-wall distance, µm),
    `converged` (the optimiser converged and the solution is admissible), `params` and
    `lambda_plus` (the full fitted parameter set), `state` (m0, F, s_c of the equilibrium),
    `placement` (`rotation_rad`, `mirror`, and `origin_um`: where the model's origin, the foot
    of the symmetry line, lies in the data frame), `identifiability`, `candidates` (one dict
    per case tried), `stable` (whether the fitted configuration is the equilibrium the model
    reaches on a dehydration or rehydration path; `None` if not checked), `message`,
    `n_points`, and for pictures, in the outline's own frame (µm): `data_um`, `wall_um`
    (from the base to the tip), `mirror_wall_um` (the other locule) and `symmetry_um` (two
    points of the symmetry line). Then: `loss` (the loss fitted), `L0_um` (the wall's
    reference length used: given, or fitted when `"L0"` is free), `outliers` (0-based indices
    of the points more than 4 robust scales off the wall), `adequate` (the fit converged and
    no check of `antherjax.fit.diagnostics` questions the model), `warnings` (sentences),
    `diagnostics` (noise level, robust scale, length ratio, runs z, …), `residuals_um` (each
    point's signed distance to the wall) and `foot_s` (where on the wall, s ∈ [0, 1], its
    nearest point lies).
    """

    names: tuple
    values: dict
    stderr: dict
    covariance: np.ndarray
    case: str
    rms_um: float
    converged: bool
    params: AntherParams
    lambda_plus: float
    state: dict
    placement: dict
    identifiability: Identifiability
    candidates: tuple
    stable: object
    message: str
    n_points: int
    data_um: np.ndarray
    wall_um: np.ndarray
    mirror_wall_um: np.ndarray
    symmetry_um: np.ndarray
    loss: str = "linear"
    L0_um: float = float("nan")
    outliers: tuple = ()
    adequate: bool = True
    warnings: tuple = ()
    diagnostics: dict = eqx.field(default_factory=dict)
    residuals_um: np.ndarray | None = None
    foot_s: np.ndarray | None = None

    def to_dict(self) -> dict:
        return {
            "params": {
                n: {"value": self.values[n], "stderr": self.stderr[n]} for n in self.names
            },
            "case": self.case,
            "rms": self.rms_um,
            "converged": self.converged,
            "stable": self.stable,
            "n_points": self.n_points,
            "state": self.state,
            "placement": self.placement,
            "identifiability": self.identifiability.to_dict(),
            "candidates": list(self.candidates),
            "message": self.message,
            "loss": self.loss,
            "L0_um": self.L0_um,
            "outliers": [int(i) for i in self.outliers],
            "adequate": bool(self.adequate),
            "warnings": list(self.warnings),
            "diagnostics": {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                            for k, v in self.diagnostics.items()},
        }

    def report_lines(self, L0_from: str = "given") -> list:
        """The fit in lines of text (what `antherjax fit` prints)."""
        lines = []
        for name in self.names:
            se = self.stderr[name]
            se_txt = f"+/- {se:.3g}" if se is not None else "(not identifiable)"
            label = {"lambda_plus": "hydration lambda_plus", "L0": "L0 (um)"}.get(name, name)
            lines.append(f"{label:22s}= {self.values[name]:.5g} {se_txt}")
        if "L0" not in self.names:
            lines.append(f"L0 (um)               {self.L0_um:.5g} (fixed, from {L0_from})")
        lines.append(f"case                  {self.case}  (stable: {self.stable})")
        noise = self.diagnostics.get("noise_um")
        lines.append(f"misfit (rms)          {self.rms_um:.3g} um  (loss: {self.loss}"
                     + (f"; noise of the outline {noise:.3g} um)" if noise else ")"))
        if self.outliers:
            lines.append(f"outliers              {len(self.outliers)}: points "
                         + ", ".join(str(i) for i in self.outliers) + " (0-based)")
        lines.append(f"converged             {self.converged}"
                     + (f"  ({self.message})" if self.message else ""))
        lines.append(f"adequate              {self.adequate}"
                     + ("" if self.adequate else "  (see the warnings)"))
        lines += [f"note: {note}" for note in self.identifiability.notes]
        return lines

    def plot(self, ax=None, *, title: str | None = None, residual_ax=None):
        """Data over the fitted wall (base and tip marked, outliers in another colour), its
        mirror image and the symmetry line (µm), and a panel of the residuals along the wall;
        with `ax` given, the residuals go to `residual_ax` (or are left out); with a file name
        instead (`res.plot("fit.png")`), the figure is also written there. Returns the wall's
        Axes."""
        from ..plots.fit import plot_fit
        from ..plots.target import axes_and_path, write

        ax, path = axes_and_path(ax)
        return write(plot_fit(self, ax=ax, title=title, residual_ax=residual_ax), path)

    def __repr__(self) -> str:
        lines = [f"FitResult(case {self.case}, rms {self.rms_um:.3g} um, "
                 f"converged={self.converged}, adequate={self.adequate}, "
                 f"stable={self.stable}, n={self.n_points}, loss={self.loss})"]
        for n in self.names:
            se = self.stderr[n]
            se_txt = f"± {se:.3g}" if se is not None else "(not identifiable)"
            lines.append(f"  {n:13s} = {self.values[n]:.6g} {se_txt}")
        for note in self.identifiability.notes:
            lines.append(f"  note: {note}")
        for text in self.warnings:
            if text not in self.identifiability.notes:
                lines.append(f"  warning: {text}")
        tried = []
        for c in self.candidates:
            if c.get("screened"):
                tried.append(f"{c['case']} screened out ({c['scan_rms']:.3g} um on the library)")
            elif c.get("rms") is None:
                tried.append(f"{c['case']} not started")
            else:
                tried.append(f"{c['case']} {c['rms']:.3g} um"
                             + ("" if c["admissible"] else " (inadmissible)"))
        lines.append("  cases: " + "; ".join(tried))
        return "\n".join(lines)


class JointFitResult(eqx.Module):
    """Joint fit of several outlines of one anther (shared parameters, per-outline hydration).

    **Fields:** `names` (shared names, then `name[i]` per outline), `values`, `stderr`
    (`None` where not identifiable), `covariance`, `cases` (one per outline), `rms_um` (per
    outline), `converged`, `identifiability`, `individual` (the per-outline fits that fixed
    the cases and the start values).
    """

    names: tuple
    values: dict
    stderr: dict
    covariance: np.ndarray
    cases: tuple
    rms_um: tuple
    converged: bool
    identifiability: Identifiability
    individual: tuple

    def to_dict(self) -> dict:
        return {
            "params": {n: {"value": self.values[n], "stderr": self.stderr[n]} for n in self.names},
            "cases": list(self.cases),
            "rms": list(self.rms_um),
            "converged": self.converged,
            "identifiability": self.identifiability.to_dict(),
        }

    def __repr__(self) -> str:
        lines = [f"JointFitResult(cases {', '.join(self.cases)}, rms "
                 f"{', '.join(f'{r:.3g}' for r in self.rms_um)} um, converged={self.converged})"]
        for n in self.names:
            se = self.stderr[n]
            lines.append(f"  {n:16s} = {self.values[n]:.6g} "
                         + (f"± {se:.3g}" if se is not None else "(not identifiable)"))
        for note in self.identifiability.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)
