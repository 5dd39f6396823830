r"""Error bars and identifiability of a fit: the observed information and the sandwich covariance.

**Error bars.** The fit solves $\sum_i w_i\,\psi(d_i)\,\nabla d_i = 0$ (ψ = ρ' of the loss,
ψ(d) = d for least squares), so the covariance of the fit coordinates z is the M-estimator's
sandwich $\overline{\psi^2}\, H^{-1} (\textstyle\sum_i w_i^2 \nabla d_i \nabla d_i^\top) H^{-1}$
($\overline{\psi^2} = \sum_i \psi(d_i)^2/(n - p)$ with the placement's 3 parameters counted),
where $H = \nabla^2 \sum_i w_i\rho(d_i) = \tfrac12\nabla^2\|\tilde r\|^2$ is the *observed
information* of the robust cost ([`observed_information`][antherjax.fit.uncertainty.observed_information]),
not Gauss–Newton's $J^\top J$ (which is used only where $H$ is not positive definite); it is
then mapped to natural units (log-scale parameters by the delta method). For least squares
this is $\sigma^2 H^{-1} J^\top W J H^{-1}$.

**Identifiability.** The singular values of the column-normalised $J$: a direction with a
relative singular value below `tol` marks the parameters it involves as not identifiable
(their `stderr` is `None` and a note names the combination that *is* determined), and strongly
correlated pairs are listed with what the correlation means for the user.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .free import PLACEMENT
from .misfit import MisfitSpec, ResidualArgs, jacobian
from .results import Identifiability


def observed_information(z, args: ResidualArgs, spec: MisfitSpec, rel_step=1e-5, mask=None):
    r"""Observed information $\tfrac12\nabla^2 S = J^\top J + \sum_i r_i \nabla^2 r_i$ at z, by
    central differences of the exact gradient $J^\top r$ (2 p calls of the compiled residual
    Jacobian, no further compilation).

    Gauss–Newton keeps only $J^\top J$. That is not enough here: where the placement can
    slide the traced points along the curved wall to mimic a change of λ0⁺ (outlines crowded
    near the base, for instance) the two nearly cancel in $J^\top J$, and the residuals'
    curvature — a point sliding a distance t along a wall of curvature κ moves κt²/2 off it —
    is what fixes the combination; error bars from $J^\top J$ alone came out 2.4× too wide
    (median) and up to 18× on such outlines (`fitting/error_bars.py`). `mask`: only the
    residuals where it is true enter the gradient.
    """
    z = np.asarray(z, dtype=float)
    h = rel_step * (1.0 + np.abs(z))

    keep = 1.0 if mask is None else np.asarray(mask, dtype=float)

    def grad(zz):
        jac, res = jacobian(np.asarray(zz, float), args, spec)
        return np.asarray(jac).T @ (np.asarray(res.r) * keep)

    cols = np.stack([(grad(z + e) - grad(z - e)) / (2.0 * h[i])
                     for i, e in enumerate(np.diag(h))], axis=1)
    return 0.5 * (cols + cols.T)


#: The combination the outline's shape fixes, for pairs of parameters it cannot separate:
#: the free arc's curvature is κ̃0 + Φ(λ0⁺ − λ0⁻)/(1 + β) (thin formulation), in µm⁻¹ that
#: over L0*.
MISMATCH = "Φ(λ0⁺ − λ0⁻)/(1 + β)"
CURVATURE = "the wall's curvature (κ̃0 + Φ(λ0⁺ − λ0⁻)/(1 + β))/L0 in 1/µm"


def determined_combination(names) -> str:
    """In words, the combination of `names` (free parameters) that the shape determines."""
    names = {n.split("[")[0] for n in names}  # joint fits: "lambda_plus[2]"
    if "L0" in names:
        return CURVATURE
    if names & {"lambda_plus", "lambda_minus", "phi", "beta", "kappa0"}:
        return MISMATCH if "kappa0" not in names else "κ̃0 + " + MISMATCH
    return "one combination of " + " and ".join(sorted(names))


def correlation_note(a: str, b: str, r: float) -> str:
    """What a strong correlation r between the fitted a and b means for the user."""
    return (f"{a} and {b} are strongly correlated (r = {r:+.3f}): the outline fixes "
            f"{determined_combination((a, b))} much better than either; a change in one is "
            f"{'compensated by the other moving the same way' if r > 0 else 'compensated by the other moving the opposite way'}"
            ", so each error bar holds only with the other free as fitted and the joint "
            "uncertainty is a thin (curved) ridge, not a box"
            # Past |r| = 0.99 the curvature along the ridge is so small that the residuals'
            # second-order terms (noise) change it: the bars vary many-fold with the loss.
            + ("; the error bars along it are unreliable (the misfit is nearly flat there)"
               if abs(r) >= 0.99 else "")
            + ": fix one of them from another measurement, or sample the posterior")


class ErrorBars(NamedTuple):
    """Covariance (natural units) and standard errors of the free model parameters, and the
    identifiability report."""

    covariance: np.ndarray
    stderr: np.ndarray
    identifiability: Identifiability


def error_bars(jac, free, values, log, sw, r, n, tol, corr_tol=0.95, nuisance=PLACEMENT,
               information=None, gauss_newton=None) -> ErrorBars:
    r"""Covariance, standard errors and identifiability report from the residual Jacobian.

    Columns of `jac` (the Jacobian of the weighted distances $\sqrt{w_i} d_i$): the free
    model parameters (`free`, natural `values`, log flags `log`), then the `nuisance`
    placement ones. `sw`: square-root weights; `r`: the weighted residuals $\sqrt{w_i} d_i$
    of least squares, or $\sqrt{w_i}\psi(d_i)$ of a robust loss; `n`: real data points;
    `tol`: relative singular value below which a direction counts as not identifiable.
    `information`: the observed information at the fit; where it is not given or not
    positive definite, `gauss_newton` (default $J^\top J$) is used.
    """
    k = len(free)
    names = tuple(free) + tuple(nuisance)
    jac = np.asarray(jac)
    norms = np.linalg.norm(jac, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    js = jac / norms
    _, svals, vt = np.linalg.svd(js, full_matrices=False)
    rel = svals / svals[0] if svals[0] > 0 else svals
    null = [vt[i] for i in range(len(rel)) if rel[i] < tol]
    bad = set()
    combos = []
    for v in null:
        involved = tuple(names[j] for j in range(len(names)) if abs(v[j]) > 0.05)
        combos.append(involved)
        bad.update(involved)
    a = js.T @ js
    if gauss_newton is not None:
        a = np.asarray(gauss_newton) / np.outer(norms, norms)
    if information is not None:
        h = np.asarray(information) / np.outer(norms, norms)
        if np.all(np.isfinite(h)) and np.all(np.linalg.eigvalsh(h) > tol**2 * np.trace(a)):
            a = h
    b = js.T @ (js * (sw[:, None] ** 2))
    a_pinv = np.linalg.pinv(a, rcond=tol**2, hermitian=True)
    w = sw**2
    d = np.where(w > 0, r / np.where(sw > 0, sw, 1.0), 0.0)
    dof = max(n - len(names), 1)
    sigma2 = float(np.sum(d**2) / dof)
    cov_s = sigma2 * a_pinv @ b @ a_pinv
    cov_z = cov_s / np.outer(norms, norms)
    # Delta method: d(value) = value d(z) on the log scale.
    scale = np.array([v if lg else 1.0 for v, lg in zip(values, log)])
    cov = cov_z[:k, :k] * np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    notes = []
    for combo in combos:
        model_names = [c for c in combo if c in free]
        if len(model_names) >= 2:
            notes.append(
                f"{' and '.join(model_names)} are not separately identifiable from these data "
                f"(only {determined_combination(model_names)} is); fix all but one of them"
            )
        elif len(model_names) == 1:
            others = [c for c in combo if c not in free]
            why = f" (confounded with the placement: {', '.join(others)})" if others else ""
            notes.append(f"{model_names[0]} is not identifiable from these data{why}; fix it")
    bad_model = tuple(n_ for n_ in free if n_ in bad)
    for i in range(k):
        if free[i] in bad:
            corr[i, :] = np.nan
            corr[:, i] = np.nan
    for i in range(k):
        for j in range(i + 1, k):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) > corr_tol:
                notes.append(correlation_note(free[i], free[j], float(corr[i, j])))
    report = Identifiability(
        names=names,
        singular_values=rel,
        correlations=corr,
        not_identifiable=bad_model,
        combinations=tuple(combos),
        notes=tuple(notes),
    )
    return ErrorBars(cov, se, report)
