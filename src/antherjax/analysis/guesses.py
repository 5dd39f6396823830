r"""Newton's starting guesses for the closed cases, from the closed family's samples.

[`antherjax.analysis.branches.locate`][] samples the case II and case I branches once per
parameter set; a solve at any λ0⁺ then starts from those samples, interpolated
(`stable_case_ii_guess`, `case_i_guess`; with the samples' slopes, cubic Hermite:
`hermite_case_ii_guess`, `hermite_case_i_guess`), or, inside a sweep, from the sweep's own last
solutions (`swept_guess`). A concrete solve whose family is cached also starts with the
samples' Jacobians, interpolated the same way (`stable_case_ii_jacobian`, `case_i_jacobian`),
for the chord iteration.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .branches import ClosedBranches


def stable_case_ii_guess(branches: ClosedBranches, lam_plus):
    r"""(m0, F) on the stable case II segment (opening → fold) by interpolation in λ0⁺.

    The sample with the largest λ0⁺ (`fold_index`) may lie past the fold, on the unstable
    segment, so with a fold only the samples before it and the fold itself are used; between
    the last of those and the fold the two segments meet in a parabola,
    $u - u_f \propto \sqrt{\lambda_f - \lambda_0^+}$, and the guess is interpolated in
    $\sqrt{\lambda_f - \lambda_0^+}$, so that just below the fold it lies on the stable side
    (a guess interpolated linearly towards an unstable sample converged to the unstable
    solution there)."""
    xp, before, last = stable_samples(branches)
    fp = jnp.where(before[:, None], branches.case_ii[:, :2], branches.fold[None, :2])
    linear = _interp_rows(lam_plus, xp, fp)
    lam_f, u_f = branches.fold[2], branches.fold[:2]
    lam_a, u_a = branches.case_ii[last, 2], branches.case_ii[last, :2]
    t = jnp.sqrt(jnp.maximum(lam_f - lam_plus, 0.0) / jnp.maximum(lam_f - lam_a, 1e-300))
    near = u_f + jnp.clip(t, 0.0, 1.0) * (u_a - u_f)
    return jnp.where(beside_fold(branches, lam_plus), near, linear)


def hermite_case_ii_guess(branches: ClosedBranches, jacobians, lam_plus):
    r"""(m0, F) on the stable case II segment by cubic Hermite interpolation in λ0⁺ between
    the samples before the fold, from their values $u_j$ and slopes $u'_j$ (`jacobians`, a
    [`SampleJacobians`][antherjax.analysis.family.SampleJacobians]): on
    $[\lambda_j, \lambda_{j+1}]$, with $h = \lambda_{j+1} - \lambda_j$ and
    $t = (\lambda_0^+ - \lambda_j)/h$,

    $$u \approx (2t^3 - 3t^2 + 1)\,u_j + (t^3 - 2t^2 + t)\,h u'_j + (3t^2 - 2t^3)\,u_{j+1}
      + (t^3 - t^2)\,h u'_{j+1}.$$

    Its error is $O(h^4)$ where the linear interpolation's is $O(h^2)$: on the wild type
    1.8e-6-6.5e-5 against 9.5e-4-7.4e-3 over 21 λ0⁺ (`benchmarks/bench_case_program.py`),
    which saves the chord iteration a step or two. Outside the stable samples (beside the
    fold, past the last sample), and on an interval the family did not trust
    (`hermite_trusted`), it is `stable_case_ii_guess`."""
    xp, _, last = stable_samples(branches)
    j = _interval(lam_plus, xp, last)
    use = ((lam_plus >= xp[0]) & (lam_plus <= branches.case_ii[last, 2]) & (last > 0)
           & jacobians.case_ii_trusted[j])
    return jnp.where(use, _hermite(lam_plus, j, xp, branches.case_ii[:, :2],
                                   jacobians.case_ii_slope),
                     stable_case_ii_guess(branches, lam_plus))


def hermite_case_i_guess(branches: ClosedBranches, jacobians, lam_plus):
    """(m0, F, s_c) on the case I branch by cubic Hermite interpolation in λ0⁺, as
    `hermite_case_ii_guess` (on the wild type 1.5e-7-6.9e-5 against 3.1e-4-2.6e-2 for
    `case_i_guess`, which it falls back on, relative to $1 + |u|$ at 12 λ0⁺ in 1.70-2.30:
    a one-off probe)."""
    xp = branches.case_i[:, 2]
    j = _interval(lam_plus, xp, xp.shape[0] - 1)
    use = (lam_plus >= xp[0]) & (lam_plus <= xp[-1]) & jacobians.case_i_trusted[j]
    return jnp.where(use, _hermite(lam_plus, j, xp, case_i_unknowns(branches),
                                   jacobians.case_i_slope),
                     case_i_guess(branches, lam_plus))


def case_i_unknowns(branches: ClosedBranches):
    """The case I samples' unknowns (m0, F, s_c), a row each."""
    return jnp.concatenate([branches.case_i[:, :2], branches.contact[:, None]], axis=1)


def hermite_trusted(xp, fp, dp):
    r"""Whether to trust the cubic Hermite interpolation on each interval
    $[\lambda_j, \lambda_{j+1}]$ of rows `fp` with slopes `dp` at the increasing `xp` (the
    last entry pads): its values and slopes are finite, and at the interval's middle it lies
    within `EXTRAPOLATION_GAP` of the linear interpolation, from which it departs there by
    $h(u'_j - u'_{j+1})/8$. Decided once per family
    ([`antherjax.analysis.family.family_jacobians`][]): a guess chosen in the solve's
    program on its own values made XLA's CPU runtime run that program ≈ 0.1 ms slower
    (a quarter of a warm call), where one chosen by a table lookup did not."""
    h = xp[1:] - xp[:-1]
    middle = 0.5 * (fp[1:] + fp[:-1])
    gap = jnp.abs(h[:, None] * (dp[:-1] - dp[1:]) / 8.0) / (1.0 + jnp.abs(middle))
    finite = (jnp.all(jnp.isfinite(fp[1:]) & jnp.isfinite(fp[:-1]) & jnp.isfinite(dp[1:])
                      & jnp.isfinite(dp[:-1]), axis=1) & jnp.isfinite(h))
    ok = finite & jnp.all(gap <= EXTRAPOLATION_GAP, axis=1)
    return jnp.concatenate([ok, jnp.zeros((1,), bool)])


def _interval(x, xp, last):
    """The interval $[x_j, x_{j+1}]$ of the increasing `xp` (rows 0..`last`) that holds `x`
    (the first or last one outside)."""
    return jnp.clip(jnp.searchsorted(xp, x, side="right") - 1, 0, jnp.maximum(last - 1, 0))


def _hermite(x, j, xp, fp, dp):
    """The cubic Hermite interpolant at `x` of values `fp` and slopes `dp` (rows at `xp`) on
    the interval of rows j, j + 1."""
    h = xp[j + 1] - xp[j]
    t = (x - xp[j]) / h
    return ((2 * t**3 - 3 * t**2 + 1) * fp[j] + (t**3 - 2 * t**2 + t) * h * dp[j]
            + (3 * t**2 - 2 * t**3) * fp[j + 1] + (t**3 - t**2) * h * dp[j + 1])


def stable_case_ii_jacobian(branches: ClosedBranches, jacobians, lam_plus):
    r"""$\partial(x(1), m(1))/\partial(m_0, F)$ on the stable case II segment, interpolated
    linearly in λ0⁺ between the family's samples before the fold (`jacobians`, a
    [`SampleJacobians`][antherjax.analysis.family.SampleJacobians]), for the chord iteration
    ([`antherjax.solvers.newton.chord_solve`][]). NaN (no chord) beside the fold: the
    Jacobian is singular there, so the chord would crawl, and the unstable root is close."""
    xp, before, last = stable_samples(branches)
    # Past the stable segment the λ0⁺ lie beside or beyond the fold (NaN below), or, without a
    # fold, beyond the last sample, where the last sample's Jacobian is the nearest.
    fp = jnp.where(before[:, None, None], jacobians.case_ii, jacobians.case_ii[last][None])
    jac = _interp_rows(lam_plus, xp, fp)
    return jnp.where(beside_fold(branches, lam_plus), jnp.nan, jac)


def case_i_jacobian(branches: ClosedBranches, jacobians, lam_plus):
    r"""$\partial(x, \theta - 3\pi/2, m)(s_c)/\partial(m_0, F, s_c)$ on the case I branch,
    interpolated linearly in λ0⁺ between the family's samples (as `case_i_guess`)."""
    return _interp_rows(lam_plus, branches.case_i[:, 2], jacobians.case_i)


def stable_samples(branches: ClosedBranches):
    """The case II samples' λ0⁺ for interpolating along the stable segment, which samples lie
    on it, and the last that does: past it the abscissae are the fold's λ0⁺ plus 1e-12 per
    index (increasing, as `jnp.interp` needs), and the callers give those rows the values to
    approach there (the fold's, or the last stable sample's)."""
    idx = jnp.arange(branches.case_ii.shape[0])
    last = _last_stable_sample(branches)
    before = idx <= last
    return jnp.where(before, branches.case_ii[:, 2], branches.fold[2] + 1e-12 * idx), before, last


def _interp_rows(x, xp, fp):
    """`jnp.interp(x, xp, ·)` of every column of `fp` (rows at `xp`), in `fp`'s row shape."""
    flat = fp.reshape(fp.shape[0], -1)
    return jax.vmap(lambda col: jnp.interp(x, xp, col), in_axes=1)(flat).reshape(fp.shape[1:])


def beside_fold(branches: ClosedBranches, lam_plus):
    """Whether λ0⁺ lies between the last stable case II sample and the fold, where the
    stable and unstable solutions meet as a √ and only the √ guess stays on the stable side."""
    return branches.has_fold & (lam_plus > branches.case_ii[_last_stable_sample(branches), 2])


def _last_stable_sample(branches: ClosedBranches):
    """Index of the last case II sample on the stable segment, before the fold."""
    # Sample 0 is the opening, on the stable segment even when it is the largest sample
    # (a fold before sample 1): never index -1.
    return jnp.maximum(jnp.where(branches.has_fold, branches.fold_index - 1,
                                 branches.fold_index), 0)


def case_i_guess(branches: ClosedBranches, lam_plus):
    """(m0, F, s_c) on the case I branch by interpolation in λ0⁺."""
    return _interp_rows(lam_plus, branches.case_i[:, 2], case_i_unknowns(branches))


#: Largest relative gap between a sweep's extrapolated guess, or a cubic Hermite one, and the
#: family's linear interpolation (whose error is 1e-3-1e-2) for which the former is trusted.
EXTRAPOLATION_GAP = 0.05


def swept_guess(branches: ClosedBranches, case: int, lam_plus, lams, us, count):
    r"""The Newton guess at λ0⁺ in a sweep of one case, from the sweep's last solutions.

    With three previous solutions $(\lambda_j, u_j)$ (`lams`, `us`, oldest first; `count`
    how many are valid), the guess is the quadratic through them, extrapolated:

    $$u(\lambda_0^+) \approx \sum_j u_j \prod_{k \ne j}
      \frac{\lambda_0^+ - \lambda_k}{\lambda_j - \lambda_k}.$$

    On the wild type, in sweeps with steps of 0.01, it lies 2.0e-5-6.2e-5 (case II,
    1.41-1.67) and 1.2e-5-1.3e-4 (case I, 1.70-2.30) from the root, relative to $1 + |u|$,
    against 1.6e-4-2.3e-3 and 8.4e-5-2.6e-2 for the family's interpolation
    (`stable_case_ii_guess`, `case_i_guess`; `benchmarks/bench_case_program.py`): close enough
    that Newton's second step is a chord step ([`antherjax.solvers.newton.ForwardNewton`][]).
    The family's guess is kept where the three solutions span more than twice the family's
    sample spacing, where the two guesses differ by more than `EXTRAPOLATION_GAP` (a sign the
    quadratic is not to be trusted), and, in case II, next to the fold (`beside_fold`), where
    the stable and unstable solutions meet as $\sqrt{\lambda_f - \lambda_0^+}$ and only the
    family's guess is built to stay on the stable side.
    """
    if case == 1:
        family = case_i_guess(branches, lam_plus)
        samples = branches.case_i[:, 2]
        near_fold = jnp.zeros((), bool)
    else:
        family = stable_case_ii_guess(branches, lam_plus)
        samples = branches.case_ii[:, 2]
        near_fold = beside_fold(branches, lam_plus)
    spacing = (jnp.max(samples) - jnp.min(samples)) / (samples.shape[0] - 1)
    weights = []
    for j in range(3):
        w = jnp.ones(())
        for k in range(3):
            if k != j:
                w = w * (lam_plus - lams[k]) / jnp.where(lams[j] == lams[k], jnp.inf,
                                                         lams[j] - lams[k])
        weights.append(w)
    quad = jnp.stack(weights) @ us
    gap = jnp.max(jnp.abs(quad - family) / (1.0 + jnp.abs(family)))
    use = ((count >= 3) & (jnp.abs(lam_plus - lams[0]) <= 2.0 * spacing) & ~near_fold
           & jnp.all(jnp.isfinite(quad)) & (gap <= EXTRAPOLATION_GAP))
    return jnp.where(use, quad, family)
