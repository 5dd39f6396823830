r"""Error bars and identifiability of a fit: the observed information and the sandwich covariance.

**Error bars.** The fit solves $\sum_i w_i \nabla\rho_i = 0$ ($\rho_i = \rho(d_i)$ the loss of
point i's distance, ψ = ρ' and ψ(d) = d for least squares), so the covariance of the fit
coordinates z is the M-estimator's sandwich $H^{-1} B H^{-1}$ with

$$H = \sum_i w_i \nabla^2\rho_i, \qquad
  B = \operatorname{Var}\Big(\sum_i w_i \nabla\rho_i\Big) = \sum_i w_i^2\,
  \mathbb E[\nabla\rho_i \nabla\rho_i^\top] \approx \hat\kappa\,\Big[\sum_i w_i^2 \nabla^2\rho_i\Big]_+,
  \qquad \hat\kappa = \frac{\sum_i \psi(d_i)^2/(n - p)}{\sum_i \psi'(d_i)/n}.$$

$H$ is the *observed information* of the (robust) cost
([`observed_information`][antherjax.fit.uncertainty.observed_information]), not
Gauss–Newton's $J^\top J$ (used only where $H$ is not positive definite). The meat $B$ uses
each point's own observed information ([`point_hessians`][antherjax.fit.uncertainty.point_hessians];
the sum made positive semi-definite, $[\cdot]_+$) through the per-point
information identity $\mathbb E[\psi^2 \nabla d\nabla d^\top] = \kappa\,\mathbb E[\psi' \nabla d
\nabla d^\top]$, $\kappa = \mathbb E\psi^2/\mathbb E\psi'$ ($\sigma^2$ for least squares, whose
uniformly weighted sandwich is then $\hat\sigma^2 H^{-1}$). Why not the first-order meat
$\overline{\psi^2}\sum_i w_i^2\nabla d_i\nabla d_i^\top$ used before: where the placement
slides the points along the wall, $H$ is fixed by the residuals' second-order terms (a point
beyond an end of the wall is at a Euclidean distance from it, so its tangential offset
counts too), and the first-order meat leaves that part of each point's noise out. With a
redescending loss that made the error bars 0.6–0.7× the Monte Carlo spread of crowded whole
walls (`fitting/calibration.py`; 0.8–0.9× with this meat). Then mapped to natural units
(log-scale parameters by the delta method).

**Identifiability.** The singular values of the column-normalised $J$: a direction with a
relative singular value below `tol` marks the parameters it involves as not identifiable
(their `stderr` is `None` and a note names the combination that *is* determined), and strongly
correlated pairs are listed with what the correlation means for the user.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .free import PLACEMENT
from .misfit import MisfitSpec, ResidualArgs, curvature, influence, jacobian
from .results import Identifiability


def point_hessians(z, args: ResidualArgs, spec: MisfitSpec, rel_step=1e-5):
    r"""Each residual's Hessian $\nabla^2(\tfrac12\tilde r_i^2) = w_i\nabla^2\rho(d_i)$ at z, an
    array (rows, p, p), by central differences of the per-point gradients
    $\tilde r_i\nabla\tilde r_i$ (2 p calls of the compiled residual Jacobian, no further
    compilation). Their sum is the [observed information][antherjax.fit.uncertainty.observed_information];
    each one, the sandwich's meat ([`score_covariance`][antherjax.fit.uncertainty.score_covariance])."""
    z = np.asarray(z, dtype=float)
    h = rel_step * (1.0 + np.abs(z))

    def grads(zz):
        jac, res = jacobian(np.asarray(zz, float), args, spec)
        return np.asarray(jac) * np.asarray(res.r)[:, None]

    cols = np.stack([(grads(z + e) - grads(z - e)) / (2.0 * h[i])
                     for i, e in enumerate(np.diag(h))], axis=2)
    return 0.5 * (cols + np.swapaxes(cols, 1, 2))


def observed_information(z, args: ResidualArgs, spec: MisfitSpec, rel_step=1e-5):
    r"""Observed information $\tfrac12\nabla^2 S = J^\top J + \sum_i r_i \nabla^2 r_i$ at z (the
    sum of [`point_hessians`][antherjax.fit.uncertainty.point_hessians]).

    Gauss–Newton keeps only $J^\top J$. That is not enough here: where the placement can
    slide the traced points along the curved wall to mimic a change of λ0⁺ (outlines crowded
    near the base, for instance) the two nearly cancel in $J^\top J$, and the residuals'
    curvature — a point sliding a distance t along a wall of curvature κ moves κt²/2 off it —
    is what fixes the combination; error bars from $J^\top J$ alone came out 2.4× too wide
    (median) and up to 18× on such outlines (`fitting/error_bars.py`).
    """
    return point_hessians(z, args, spec, rel_step).sum(0)


def score_covariance(hessians, w, psi, dpsi, n_params):
    r"""The sandwich's meat $B = \hat\kappa\,[\sum_i w_i H_i]_+$ from the per-point Hessians
    $H_i = w_i\nabla^2\rho_i$ (`hessians`, real points only) and the weights `w`, with
    $\hat\kappa = \sum\psi_i^2/(n - p) \,/\, (\sum\psi'_i/n)$ from ψ(dᵢ) (`psi`) and ψ'(dᵢ)
    (`dpsi`). Each $H_i$ estimates its point's information with noise (its second-order part
    $\psi_i\nabla^2 d_i$ has either sign), so the sum is taken as it is and only then made
    positive semi-definite ($[\cdot]_+$ clips negative eigenvalues, which a covariance cannot
    have). `None` where $\hat\kappa$ is not positive and finite."""
    n = len(psi)
    kappa = (float(np.sum(np.square(psi))) / max(n - n_params, 1)) / (float(np.sum(dpsi)) / n)
    if not (math.isfinite(kappa) and kappa > 0):
        return None
    total = np.einsum("n,nij->ij", np.asarray(w, dtype=float), np.asarray(hessians))
    lam, vec = np.linalg.eigh(0.5 * (total + total.T))
    return kappa * (vec * np.maximum(lam, 0.0)) @ vec.T


def sandwich_parts(hessians, sw, d, scale, loss: str, n_params):
    """The bread (observed information) and the meat (`score_covariance`, or `None`) of a fit,
    from its `point_hessians` (padding rows are zero), the square-root weights `sw` and the
    distances `d` (µm) of its real points, and its loss (`scale`, `loss`): what `error_bars`
    takes as `information` and `meat`."""
    n = len(d)
    meat = score_covariance(hessians[:n], np.asarray(sw) ** 2, influence(d, scale, loss),
                            curvature(d, scale, loss), n_params)
    return hessians.sum(0), meat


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
               information=None, gauss_newton=None, meat=None) -> ErrorBars:
    r"""Covariance, standard errors and identifiability report from the residual Jacobian.

    Columns of `jac` (the Jacobian of the weighted distances $\sqrt{w_i} d_i$): the free
    model parameters (`free`, natural `values`, log flags `log`), then the `nuisance`
    placement ones. `sw`: square-root weights; `r`: the weighted residuals $\sqrt{w_i} d_i$
    of least squares, or $\sqrt{w_i}\psi(d_i)$ of a robust loss; `n`: real data points;
    `tol`: relative singular value below which a direction counts as not identifiable.
    `information`: the observed information at the fit; where it is not given or not
    positive definite, `gauss_newton` (default $J^\top J$) is used. `meat`: the score
    covariance $B$ ([`score_covariance`][antherjax.fit.uncertainty.score_covariance]) that goes
    with `information`; without it (or where `information` is not used) the first-order meat
    $\overline{\psi^2}\sum_i w_i^2\nabla d_i\nabla d_i^\top$.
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
    observed = False
    if information is not None:
        h = np.asarray(information) / np.outer(norms, norms)
        if np.all(np.isfinite(h)) and np.all(np.linalg.eigvalsh(h) > tol**2 * np.trace(a)):
            a, observed = h, True
    a_pinv = np.linalg.pinv(a, rcond=tol**2, hermitian=True)
    if observed and meat is not None and np.all(np.isfinite(meat)):
        cov_s = a_pinv @ (np.asarray(meat) / np.outer(norms, norms)) @ a_pinv
    else:
        b = js.T @ (js * (sw[:, None] ** 2))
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
