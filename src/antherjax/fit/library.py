r"""The shape library: screening the cases and starting each fit.

A wrong case costs far more than the right one: its Newton solves fail as Levenberg–Marquardt
pushes λ0⁺ out of the case's region, and it runs to its step budget. So the cases are first
compared on a *shape library* — `N_LIBRARY` equilibria per case across its λ0⁺ region at the
start parameters, computed once per call and shared by a batch — each placed on the outline by
a weighted Kabsch/ICP fit ([`antherjax.fit.geometry.place_on_curves`][], jitted and `vmap`ped
over the library: no adaptive solves, so `vmap` costs nothing extra). Cases whose best library
misfit exceeds `screen` times the best case's are not fitted; each fitted case starts from its
best library member (λ0⁺, placement, and the member's converged unknowns as the Newton anchor).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..analysis.equilibrium import equilibrium
from ..cache import to_device
from .curve import WallSpec, wall_at
from .geometry import circle_curvature, place_on_curves
from .misfit import Problem

#: Equilibria per case in the shape library that screens the cases and starts each fit.
N_LIBRARY = 20
#: Points of each library wall used for the placement (the screen compares misfits of 10 µm
#: and more: 41 of the wall's points are plenty).
SCAN_POINTS = 41
#: Curves per placement call: a library and the curvature start (one program for all).
PLACEMENT_BATCH = N_LIBRARY + 1


class Library(NamedTuple):
    """Equilibria of one forced case at the start parameters, and their walls."""

    lams: np.ndarray  # (k,)
    p: np.ndarray  # (k, 8) packed parameters
    u: np.ndarray  # (k, n_unknowns) converged shooting unknowns (zeros for case III)
    curves: np.ndarray  # (k, n_model, 2) the walls, model frame


class Start(NamedTuple):
    """Where a forced-case fit starts: the best-placed library member."""

    cost: float  # weighted mean-square misfit of the placement (L0 units²)
    p: np.ndarray  # packed parameters
    u: np.ndarray  # converged unknowns (the Newton anchor)
    rotation: float
    translation: np.ndarray


def library_lambdas(case, tr, lam_given):
    """λ0⁺ of the library: the given value, or N_LIBRARY interior points of the case's region
    at the start parameters (case II on the stable branch, opening → fold; case I on the
    dehydration path, snap-through → release; case III below the opening)."""
    if lam_given is not None:
        return np.array([float(lam_given)])
    if case == 3:
        hi = float(tr.opening) if tr is not None else 2.5
        lo = max(0.05, min(0.4, hi - 0.5))
    elif tr is None:
        return np.zeros(0)
    else:
        opening, snap, fold = float(tr.opening), float(tr.snap_through), float(tr.fold)
        release = float(tr.release)
        top = release if math.isfinite(release) else math.inf
        if case == 2:
            lo, hi = opening, fold if math.isfinite(fold) else min(top, opening + 0.5)
        elif math.isfinite(snap):
            lo, hi = snap, min(top, snap + 0.5)
        else:
            return np.zeros(0)
    return lo + (hi - lo) * (np.arange(N_LIBRARY) + 0.5) / N_LIBRARY


def build_library(params, tr, lam_given, spec: WallSpec) -> Library | None:
    """The converged equilibria of `spec.case` at the library's λ0⁺ (`None` if there are
    none); `tr` are the transitions of `params` (or `None`)."""
    case = spec.case
    rows = []
    for lam in library_lambdas(case, tr, lam_given):
        p = params.to_vector(float(lam))
        if case == 3:
            u = np.zeros(3)
        else:
            path = "rehydration" if case == 2 else "dehydration"
            eq = equilibrium(params, float(lam), path=path, transitions=tr, throw=False)
            if not eq.converged or int(eq.case_code) != case:
                continue
            u = np.array([float(eq.moment_base), float(eq.contact_force), float(eq.contact_s)])
            u = u[:2] if case == 2 else u
        cx, cy, _, ok = wall_at(p, u, spec)
        if bool(ok):
            rows.append((float(lam), np.asarray(p), u, np.stack([cx, cy], -1)))
    if not rows:
        return None
    lams, ps, us, curves = zip(*rows)
    return Library(np.array(lams), np.stack(ps), np.stack(us), np.stack(curves))


def lambda_for_curvature(params, kappa):
    """Thin formulation: the λ0⁺ whose free arc has curvature κ (given the other fields)."""
    beta, phi = float(params.beta), float(params.phi)
    return float(params.lambda_minus) + (kappa - float(params.kappa0)) * (1.0 + beta) / phi


def placements(data, w, curves, order):
    """`place_on_curves` of `curves` (k, m, 2), in batches of `PLACEMENT_BATCH` (the last
    padded with copies of its first curve): one compiled program for every library size and
    for the curvature start. **Returns:** cost (k,), rotation (k,), translation (k, 2)."""
    out = []
    for lo in range(0, len(curves), PLACEMENT_BATCH):
        batch = curves[lo:lo + PLACEMENT_BATCH]
        k = len(batch)
        batch = np.concatenate([batch, np.repeat(batch[:1], PLACEMENT_BATCH - k, 0)])
        out.append([np.asarray(a)[:k] for a in place_on_curves(data, w, to_device(batch), order)])
    return [np.concatenate(parts) for parts in zip(*out)]


def best_starts(prob: Problem, libs: dict, params, tr, open_spec: WallSpec, *,
                from_curvature: bool, as_traced: bool = False) -> dict:
    """Per case: the library member the outline fits best after a rigid placement (a
    `Start`). With `from_curvature`, case III also tries the free arc with the outline's own
    curvature (it covers walls opened wider than the library reaches); `open_spec` is case
    III's wall (the libraries' walls have its `n_model` points). `as_traced`: only placements
    that run from the base at the first point to the tip at the last."""
    data, w = to_device(prob.data), to_device(prob.sw**2)
    order = to_device(np.bool_(as_traced))
    sub = np.unique(np.linspace(0, open_spec.n_model - 1, SCAN_POINTS).round().astype(int))
    starts = {}
    for case, lib in libs.items():
        if lib is None:
            continue
        ps, us, curves = lib.p, lib.u, lib.curves[:, sub]
        if case == 3 and from_curvature:
            lam = lambda_for_curvature(params, circle_curvature(prob.data[: prob.n]))
            if tr is not None:
                lam = min(lam, float(tr.opening) - 1e-2)
            p = np.asarray(params.to_vector(max(lam, 0.05)))
            cx, cy, _, _ = wall_at(p, np.zeros(3), open_spec)
            ps, us = np.concatenate([ps, p[None]]), np.concatenate([us, np.zeros((1, 3))])
            curves = np.concatenate([curves, np.stack([np.asarray(cx), np.asarray(cy)],
                                                      -1)[None, sub]])
        cost, rot, t = placements(data, w, curves, order)
        # The first of equal costs: a library member before the curvature start.
        j = int(np.argmin(cost))
        starts[case] = Start(float(cost[j]), ps[j], us[j], float(rot[j]), t[j])
    return starts
