r"""The free-parameter map: which entries of the packed parameter vector a fit moves, and on
what scale.

A fit's unknowns are one vector $z$: the free model parameters, then the rigid placement
(rotation, $t_x$, $t_y$). Positive quantities (α, β, Φ, λ0⁻, λ0⁺) are fitted on a log scale, so
that a Levenberg–Marquardt step cannot make them negative and their error bars are relative;
the others (κ̃0, x0, θ0) as they are. [`to_natural`][antherjax.fit.free.to_natural] and
[`to_fit`][antherjax.fit.free.to_fit] are the one implementation of that transform, on NumPy
(host) and JAX (traced) arrays alike; a [`FreeMap`][antherjax.fit.free.FreeMap] carries the
names, their indices into [`antherjax.AntherParams.to_vector`][] and their scales.

The wall's reference length L0* (`"L0"`, µm) may be freed in single-outline fits: it is not
an entry of the packed vector (its index is `LENGTH_INDEX`), it is fitted on a log scale and
[`FreeMap.length`][antherjax.fit.free.FreeMap.length] reads it from z.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ParameterError
from ..model.params import FIELDS

#: Names that may be fitted: the `AntherParams` fields and λ0⁺ (packed-vector order).
NAMES = FIELDS + ("lambda_plus",)
#: Fitted on a log scale (positive quantities).
LOG_SCALE = frozenset({"alpha", "beta", "phi", "lambda_minus", "lambda_plus"})
#: The rigid placement's entries of z, after the free model parameters.
PLACEMENT = ("rotation", "tx", "ty")
#: The wall's reference length (µm): free in single fits, not a packed-vector entry.
LENGTH = "L0"
#: Its `FreeMap.index` entry (no packed-vector index).
LENGTH_INDEX = -1


def array_module(*arrays):
    """`jax.numpy` if any argument is a JAX array (or a tracer), else NumPy: lets one helper
    serve host code and traced code."""
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


def to_natural(z, log):
    """Natural values of fit coordinates `z`: exp where `log` (a sequence of bools, one per
    entry), unchanged elsewhere. Traceable, and safe to differentiate (the exponential never
    sees the linear entries)."""
    xp = array_module(z)
    z = xp.asarray(z, dtype=float)
    mask = xp.asarray(log, dtype=bool)
    return xp.where(mask, xp.exp(xp.where(mask, z, 0.0)), z)


def to_fit(values, log):
    """Fit coordinates of natural `values`: the inverse of [`to_natural`][antherjax.fit.free.to_natural]."""
    xp = array_module(values)
    values = xp.asarray(values, dtype=float)
    mask = xp.asarray(log, dtype=bool)
    return xp.where(mask, xp.log(xp.where(mask, values, 1.0)), values)


@dataclasses.dataclass(frozen=True)
class FreeMap:
    """Free names, their indices into the packed parameter vector and their log flags.

    Hashable (a static part of the jitted fit configurations). Build it with
    [`FreeMap.of`][antherjax.fit.free.FreeMap.of].
    """

    names: tuple = ()
    index: tuple = ()
    log: tuple = ()

    @classmethod
    def of(cls, free, *, length: bool = False) -> "FreeMap":
        """The map of `free`: a sequence of names or one comma-separated string; raises
        [`antherjax.ParameterError`][] for an unknown or repeated name. `length`: `"L0"` may
        be among them (single-outline fits)."""
        if isinstance(free, str):
            free = [f.strip() for f in free.split(",") if f.strip()]
        free = tuple(free)
        allowed = NAMES + ((LENGTH,) if length else ())
        for name in free:
            if name == LENGTH and not length:
                raise ParameterError("'L0' cannot be free here: the wall length is free only in "
                                     "single-outline point fits (fit_outline; antherjax fit "
                                     "--free lambda_plus,L0), not in joint or shared fits or the "
                                     "posterior")
            if name not in allowed:
                raise ParameterError(f"cannot fit {name!r}: choose from {', '.join(allowed)}")
        if len(set(free)) != len(free):
            raise ParameterError(f"free parameters repeated: {', '.join(free)}")
        return cls(free, tuple(LENGTH_INDEX if n == LENGTH else NAMES.index(n) for n in free),
                   tuple(n in LOG_SCALE or n == LENGTH for n in free))

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def packed(self) -> tuple:
        """The packed-vector indices of the free entries (L0*, not a packed entry, left out)."""
        return tuple(i for i in self.index if i != LENGTH_INDEX)

    @property
    def has_length(self) -> bool:
        return LENGTH in self.names

    def length(self, z, L0_um):
        """L0* (µm) at the fit coordinates z: from z when free, else `L0_um`. Traceable."""
        if not self.has_length:
            return L0_um
        xp = array_module(z)
        return xp.exp(z[self.names.index(LENGTH)])

    def join(self, other: "FreeMap") -> "FreeMap":
        """This map's names followed by `other`'s (e.g. shared then per-outline ones)."""
        return FreeMap(self.names + other.names, self.index + other.index, self.log + other.log)

    def natural(self, z):
        """Natural values of the leading `size` entries of `z`."""
        return to_natural(z[: self.size], self.log)

    def start(self, p, L0_um=None):
        """Fit coordinates of the free entries of the packed vector `p` (and of L0* = `L0_um`
        when it is free) (host)."""
        p = np.asarray(p, dtype=float)
        if self.has_length and L0_um is None:
            raise ParameterError("L0 is free: give its start value")
        vals = [float(L0_um) if i == LENGTH_INDEX else p[i] for i in self.index]
        return to_fit(np.array(vals, dtype=float), self.log)

    def set(self, p, z):
        """A copy of the packed vector `p` with the free entries set from the leading entries
        of `z` (L0*, not a packed entry, is skipped). Traceable (JAX in, JAX out); NumPy in,
        NumPy out."""
        xp = array_module(p, z)
        pos = [k for k, i in enumerate(self.index) if i != LENGTH_INDEX]
        if not pos:
            return xp.array(p, dtype=float)
        idx = list(self.packed)
        if xp is np:
            p = np.array(p, dtype=float)
            p[idx] = self.natural(np.asarray(z, dtype=float))[pos]
            return p
        return jnp.asarray(p).at[jnp.array(idx)].set(self.natural(jnp.asarray(z))[jnp.array(pos)])

    def pack(self, p, rotation, translation, L0_um=None):
        """z of a fit started at the packed vector `p` (and L0* = `L0_um` when free) and the
        given placement (host)."""
        return np.concatenate([self.start(p, L0_um), [float(rotation)],
                               np.asarray(translation, dtype=float)])

    def unpack(self, z, p_base):
        """(p, rotation, translation) of z: the packed vector (free entries from z, others from
        `p_base`) and the placement."""
        k = self.size
        return self.set(p_base, z), z[k], z[k + 1 : k + 3]
