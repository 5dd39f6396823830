"""Helpers shared by the tests (not a test module)."""

from __future__ import annotations

import numpy as np


def central_difference(f, x, h):
    """Central finite difference of a scalar or vector function along each coordinate of x."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h[i] if np.ndim(h) else h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * e[i]))
    return np.stack(cols, axis=-1)
