"""Synthetic outlines made by the model, for tests, studies and demos: [`antherjax.synthetic_outline`][]."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..analysis.equilibrium import equilibrium, shape_at
from ..model.params import AntherParams
from .geometry import rotate
from .outline import Outline


def synthetic_outline(
    params: AntherParams,
    lambda_plus: float,
    L0_um: float,
    *,
    n: int = 60,
    noise_um: float = 0.0,
    coverage: tuple = (0.0, 1.0),
    rotation: float = 0.0,
    translation_um=(0.0, 0.0),
    mirror: bool = False,
    uneven: float = 0.0,
    seed: int = 0,
    path: str = "dehydration",
    transitions=None,
):
    """An outline made by the model: the equilibrium wall at λ0⁺, sampled and perturbed.

    Points at reference arc lengths s in `coverage` (equally spaced, or with `uneven` > 0
    randomly clustered), Gaussian noise of `noise_um` (µm, each coordinate), then rotated by
    `rotation`, translated, and optionally mirrored (x → −x, *before* the rotation).
    Deterministic for a given `seed` (NumPy `default_rng`).

    **Returns:** `(Outline, Equilibrium)`.
    """
    rng = np.random.default_rng(seed)
    eq = equilibrium(params, lambda_plus, path=path, transitions=transitions)
    s0, s1 = coverage
    u = np.linspace(0.0, 1.0, n)
    if uneven > 0:
        u = np.sort(np.concatenate([[0.0, 1.0], rng.beta(1.0, 1.0 + 4 * uneven, n - 2)]))
    s = s0 + (s1 - s0) * u
    shape = shape_at(eq, jnp.asarray(s))
    xy = np.stack([np.asarray(shape.x), np.asarray(shape.y)], -1) * L0_um
    xy = xy + noise_um * rng.standard_normal(xy.shape)
    if mirror:
        xy = xy * np.array([-1.0, 1.0])
    xy = rotate(xy, float(rotation)) + np.asarray(translation_um, dtype=float)
    meta = {
        "synthetic": "yes (made by antherjax.fit.synthetic_outline, not a micrograph)",
        "lambda_plus": float(lambda_plus), "L0_um": float(L0_um), "noise_um": float(noise_um),
        "coverage": f"{float(s0):g}-{float(s1):g}", "rotation": float(rotation),
        "mirror": bool(mirror), "seed": int(seed), "params": repr(params),
    }
    return Outline(xy, metadata=meta, source="synthetic"), eq
