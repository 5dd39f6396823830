r"""Error bars and identifiability of a fit: the observed information and the sandwich covariance.

**Error bars.** The covariance of the fit coordinates z is the sandwich
$\sigma^2 H^{-1} J^\top W J H^{-1}$ ($J$ the weighted residual Jacobian, $W$ the point
weights, $\sigma^2$ = residual sum of squares / (n − p) with the placement's 3 parameters
counted), where $H = \tfrac12\nabla^2 S = J^\top J + \sum_i r_i\nabla^2 r_i$ is the *observed
information* ([`observed_information`][antherjax.fit.uncertainty.observed_information]), not
Gauss–Newton's $J^\top J$ (which is used only where $H$ is not positive definite); it is then
mapped to natural units (log-scale parameters by the delta method).

**Identifiability.** The singular values of the column-normalised $J$: a direction with a
relative singular value below `tol` marks the parameters it involves as not identifiable
(their `stderr` is `None` and a note names the combination), and strongly correlated pairs are
listed.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .free import PLACEMENT
from .misfit import MisfitSpec, ResidualArgs, jacobian
from .results import Identifiability


def observed_information(z, args: ResidualArgs, spec: MisfitSpec, rel_step=1e-5):
    r"""Observed information $\tfrac12\nabla^2 S = J^\top J + \sum_i r_i \nabla^2 r_i$ at z, by
    central differences of the exact gradient $J^\top r$ (2 p calls of the compiled residual
    Jacobian, no further compilation).

    Gauss–Newton keeps only $J^\top J$. That is not enough here: where the placement can
    slide the traced points along the curved wall to mimic a change of λ0⁺ (outlines crowded
    near the base, for instance) the two nearly cancel in $J^\top J$, and the residuals'
    curvature — a point sliding a distance t along a wall of curvature κ moves κt²/2 off it —
    is what fixes the combination; error bars from $J^\top J$ alone came out 2.4× too wide
    (median) and up to 18× on such outlines (`fitting/error_bars.py`).
    """
    z = np.asarray(z, dtype=float)
    h = rel_step * (1.0 + np.abs(z))

    def grad(zz):
        jac, res = jacobian(jnp.asarray(zz), args, spec)
        return np.asarray(jac).T @ np.asarray(res.r)

    cols = np.stack([(grad(z + e) - grad(z - e)) / (2.0 * h[i])
                     for i, e in enumerate(np.diag(h))], axis=1)
    return 0.5 * (cols + cols.T)


class ErrorBars(NamedTuple):
    """Covariance (natural units) and standard errors of the free model parameters, and the
    identifiability report."""

    covariance: np.ndarray
    stderr: np.ndarray
    identifiability: Identifiability


def error_bars(jac, free, values, log, sw, r, n, tol, corr_tol=0.95, nuisance=PLACEMENT,
               information=None) -> ErrorBars:
    r"""Covariance, standard errors and identifiability report from the residual Jacobian.

    Columns of `jac`: the free model parameters (`free`, natural `values`, log flags `log`),
    then the `nuisance` placement ones. `sw`, `r`: square-root weights and weighted residuals;
    `n`: real data points; `tol`: relative singular value below which a direction counts as
    not identifiable. `information`: the observed information at the fit (Gauss–Newton's
    $J^\top J$ when not given or not positive definite).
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
                "(only a combination is); fix all but one of them"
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
                notes.append(f"{free[i]} and {free[j]} are strongly correlated (r = {corr[i, j]:+.3f})")
    report = Identifiability(
        names=names,
        singular_values=rel,
        correlations=corr,
        not_identifiable=bad_model,
        combinations=tuple(combos),
        notes=tuple(notes),
    )
    return ErrorBars(cov, se, report)
