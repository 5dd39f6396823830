r"""Designs of parameter sets for sweeps and sensitivity studies: the ranges, and the samples.

A study varies some of the parameters of a base [`antherjax.AntherParams`][] (and, for
equilibria, the hydration λ0⁺) over boxes $x_i \in [a_i, b_i]$, written on the command line as
`NAME=LO:HI[,NAME=LO:HI…]` with the names of `FIELDS` plus `lambda_plus`. Ranges are checked
before any work starts: known names, each at most once, finite $a_i < b_i$, and both ends
physical (every constraint of [`antherjax.AntherParams`][] is an interval, so checking the ends
checks the whole box).

Designs of $n$ points in the unit cube $[0, 1)^D$, mapped to the box by
$x_i = a_i + u_i(b_i - a_i)$:

- `"sobol"`: Sobol' low-discrepancy points (Joe & Kuo 2008 direction numbers, Gray-code
  order) randomised by a linear matrix scramble and a digital shift drawn from the seed, as
  SciPy's `qmc.Sobol` does; pure NumPy. Powers of two keep the balance property (each
  dyadic interval of size $2^{-m}$ of each coordinate holds $n/2^m$ points).
- `"random"`: independent uniform points (`numpy.random.default_rng(seed)`).
- `"grid"`: $k = \lfloor n^{1/D}\rfloor$ equally spaced values per parameter, ends included,
  $k^D \le n$ points in lexicographic order (the last name varies fastest).
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from ..model.params import FIELDS, AntherParams

#: Names a design may vary: the parameter fields, and the hydration.
VARIABLES = FIELDS + ("lambda_plus",)
DESIGNS = ("sobol", "random", "grid")

# Joe & Kuo (2008), new-joe-kuo-6.21201: (degree s, coefficients a, initial m_1..m_s) of the
# primitive polynomial of each dimension after the first (checked against SciPy in the tests).
_JOE_KUO = (
    (1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)), (3, 2, (1, 1, 1)), (4, 1, (1, 1, 3, 3)),
    (4, 4, (1, 3, 5, 13)), (5, 2, (1, 1, 5, 5, 17)), (5, 4, (1, 1, 5, 5, 5)),
    (5, 7, (1, 1, 7, 11, 19)), (5, 11, (1, 1, 5, 1, 1)), (5, 13, (1, 1, 1, 3, 11)),
    (5, 14, (1, 3, 5, 5, 31)), (6, 1, (1, 3, 3, 9, 7, 49)), (6, 13, (1, 1, 1, 15, 21, 21)),
    (6, 16, (1, 3, 1, 13, 27, 49)),
)
_BITS = 30
MAX_SOBOL_DIM = len(_JOE_KUO) + 1


class Range(NamedTuple):
    """One varied quantity: `name` (of `VARIABLES`) over [`lo`, `hi`]."""

    name: str
    lo: float
    hi: float

    @property
    def centre(self) -> float:
        return 0.5 * (self.lo + self.hi)


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{what} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {text!r}")
    return value


def parse_ranges(text: str, base: AntherParams | None = None) -> tuple[Range, ...]:
    """Parse and check `NAME=LO:HI[,NAME=LO:HI…]`.

    **Arguments:**

    - `text`: the ranges, e.g. `"phi=2:10,beta=0.1:0.4"`.
    - `base`: the parameter set the others keep their values from (default the lily); both
      ends of each range are validated by `base.replace(name=end)`.

    **Returns:** a tuple of [`antherjax.analysis.design.Range`][], in the order given.

    **Raises:** [`antherjax.ParameterError`][] with a one-line message naming the problem: a
    malformed item, an unknown or repeated name, LO ≥ HI, or a non-physical end (β ≤ 0, ...).
    """
    base = AntherParams.lily() if base is None else base
    items = [item.strip() for item in str(text).split(",") if item.strip()]
    if not items:
        raise ParameterError("--vary needs at least one NAME=LO:HI")
    ranges: list[Range] = []
    for item in items:
        name, eq, bounds = item.partition("=")
        name = name.strip()
        lo_text, colon, hi_text = bounds.partition(":")
        if not eq or not colon:
            raise ParameterError(f"--vary item {item!r} is not NAME=LO:HI")
        if name not in VARIABLES:
            raise ParameterError(
                f"unknown parameter {name!r} in --vary; choose from {', '.join(VARIABLES)}")
        if any(r.name == name for r in ranges):
            raise ParameterError(f"{name} is varied twice in --vary")
        lo = _number(lo_text.strip(), f"the lower end of {name}")
        hi = _number(hi_text.strip(), f"the upper end of {name}")
        if not lo < hi:
            raise ParameterError(f"range of {name} must have LO < HI, got {lo:g}:{hi:g}")
        for end in (lo, hi):
            if name == "lambda_plus":
                if end <= 0:
                    raise ParameterError(
                        f"range of {name} {lo:g}:{hi:g}: lambda_plus must be > 0, got {end:g}")
                continue
            try:
                base.replace(**{name: end})
            except ParameterError as err:
                raise ParameterError(f"range of {name} {lo:g}:{hi:g}: {err}") from None
        ranges.append(Range(name, lo, hi))
    return tuple(ranges)


def check_samples(samples: int, design: str, dims: int) -> int:
    """Check a sample count and a design before any work.

    **Arguments:** `samples` (> 0), `design` (of `DESIGNS`), `dims` (the number of varied
    parameters; a grid needs $2^D$ samples at least).

    **Returns:** the number of rows the design will have ($k^D$ for a grid, else `samples`).
    """
    if design not in DESIGNS:
        raise ParameterError(f"design must be one of {DESIGNS}, got {design!r}")
    if not isinstance(samples, (int, np.integer)) or isinstance(samples, bool) or samples <= 0:
        raise ParameterError(f"samples must be a positive integer, got {samples!r}")
    if design == "sobol" and dims > MAX_SOBOL_DIM:
        raise ParameterError(f"the sobol design has at most {MAX_SOBOL_DIM} dimensions")
    if design == "grid":
        k = _grid_points(samples, dims)
        if k < 2:
            raise ParameterError(
                f"a grid over {dims} parameters needs samples >= {2 ** dims}, got {samples}")
        return k**dims
    return int(samples)


def _grid_points(samples: int, dims: int) -> int:
    k = int(math.floor(samples ** (1.0 / dims) + 1e-9))
    while (k + 1) ** dims <= samples:
        k += 1
    while k > 1 and k**dims > samples:
        k -= 1
    return k


def _directions(d: int) -> np.ndarray:
    """Sobol' direction numbers v[j, k] (k-th column of dimension j's generator, MSB first)."""
    v = np.zeros((d, _BITS), dtype=np.int64)
    v[0] = [1 << (_BITS - 1 - k) for k in range(_BITS)]
    for j in range(1, d):
        s, a, m = _JOE_KUO[j - 1]
        col = [0] * _BITS
        for k in range(s):
            col[k] = m[k] << (_BITS - 1 - k)
        for k in range(s, _BITS):
            x = col[k - s] ^ (col[k - s] >> s)
            for i in range(1, s):
                if (a >> (s - 1 - i)) & 1:
                    x ^= col[k - i]
            col[k] = x
        v[j] = col
    return v


def _scramble(v: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Linear matrix scramble (random unit lower-triangular bit matrices) and a digital shift."""
    d = v.shape[0]
    out = np.zeros_like(v)
    for j in range(d):
        lower = np.tril(rng.integers(0, 2, size=(_BITS, _BITS)), -1) + np.eye(_BITS, dtype=int)
        for k in range(_BITS):
            digits = np.array([(int(v[j, k]) >> (_BITS - 1 - t)) & 1 for t in range(_BITS)])
            new = lower @ digits % 2
            out[j, k] = int("".join(map(str, new)), 2)
    shift = rng.integers(0, 1 << _BITS, size=d, dtype=np.int64)
    return out, shift


def sobol_points(n: int, d: int, *, seed: int | None = 0, scramble: bool = True) -> np.ndarray:
    r"""The first `n` points of a `d`-dimensional Sobol' sequence in $[0, 1)^d$.

    Point $i$ is $\bigoplus_k g_k(i)\,v_{jk}\,2^{-30}$ in each dimension $j$ ($\oplus$ the
    bitwise XOR, $g(i) = i \oplus \lfloor i/2\rfloor$ the Gray code of $i$, $v_{jk}$ the
    direction numbers), generated recursively by one XOR per point.

    **Arguments:**

    - `n`, `d`: number of points and dimensions (d ≤ 16).
    - `seed`: seeds the scramble; `scramble=False` gives the plain sequence (first point 0),
      identical to SciPy's `qmc.Sobol(d, scramble=False)`.

    **Returns:** an (n, d) float64 array.
    """
    if not 1 <= d <= MAX_SOBOL_DIM:
        raise ParameterError(f"sobol_points supports 1 to {MAX_SOBOL_DIM} dimensions, got {d}")
    v = _directions(d)
    shift = np.zeros(d, dtype=np.int64)
    if scramble:
        v, shift = _scramble(v, np.random.default_rng(seed))
    out = np.empty((n, d), dtype=np.int64)
    x = shift.copy()
    for i in range(n):
        out[i] = x
        c = (~i & (i + 1)).bit_length() - 1  # index of the lowest zero bit of i
        x = x ^ v[:, c]
    return out.astype(np.float64) / float(1 << _BITS)


def unit_design(samples: int, dims: int, design: str = "sobol", seed: int = 0) -> np.ndarray:
    """The design in the unit cube $[0, 1]^D$ (see the module docstring).

    **Arguments:** `samples`, `dims`, `design` as `check_samples`; `seed` its random seed.

    **Returns:** a (rows, dims) float64 array.
    """
    rows = check_samples(samples, design, dims)
    if design == "sobol":
        return sobol_points(rows, dims, seed=seed)
    if design == "random":
        return np.random.default_rng(seed).uniform(size=(rows, dims))
    k = _grid_points(samples, dims)
    axis = np.linspace(0.0, 1.0, k)
    return np.array(list(itertools.product(axis, repeat=dims)), dtype=np.float64)


def sample_design(ranges, samples: int, design: str = "sobol", seed: int = 0) -> np.ndarray:
    r"""Sample the box of `ranges`: $x_i = a_i + u_i (b_i - a_i)$ for the unit design $u$.

    **Arguments:**

    - `ranges`: [`antherjax.analysis.design.Range`][]s (from `parse_ranges`).
    - `samples`: the number of parameter sets (a grid takes the largest $k^D \le$ samples).
    - `design`: `"sobol"`, `"random"` or `"grid"`; `seed`: its random seed.

    **Returns:** an (n, D) float64 array, one column per range, the grid's ends exact.
    """
    lo = np.array([r.lo for r in ranges])
    hi = np.array([r.hi for r in ranges])
    u = unit_design(samples, len(ranges), design, seed)
    x = lo + u * (hi - lo)
    if design == "grid":
        x = np.where(u == 1.0, hi, x)
    return x


def packed_rows(base: AntherParams, ranges, x: np.ndarray, lambda_plus: float = 1.6) -> np.ndarray:
    """The packed parameter vectors of the design rows `x`, as the solvers take them.

    **Arguments:** `base` (the values of the parameters not varied), `ranges` (the varied
    ones, in the order of `x`'s columns), `x` (an (n, D) array), `lambda_plus` (λ0⁺ unless
    varied).

    **Returns:** an (n, 8) float64 array: `FIELDS` order, then λ0⁺.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1, len(ranges))
    row = np.asarray(base.to_vector(lambda_plus), dtype=np.float64)
    pmat = np.repeat(row[None, :], x.shape[0], axis=0)
    for j, r in enumerate(ranges):
        pmat[:, VARIABLES.index(r.name)] = x[:, j]
    return pmat


def check_hydration(quantity: str, kind: str, ranges, lambda_plus) -> float | None:
    """Check how a study sets λ0⁺ (before any work).

    Equilibrium outputs (`kind == "equilibrium"`) need it, from `lambda_plus` or varied in
    `ranges` (not both); the transitions are hydrations themselves, so there it can be
    neither.

    **Arguments:** `quantity` (its name, for the message), `kind` (`"opening"`,
    `"transitions"` or `"equilibrium"`), `ranges`, `lambda_plus` (None or > 0).

    **Returns:** `lambda_plus` as a float, or None.
    """
    varied = any(r.name == "lambda_plus" for r in ranges)
    if lambda_plus is not None:
        lambda_plus = float(lambda_plus)
        if not (lambda_plus > 0 and math.isfinite(lambda_plus)):
            raise ParameterError(f"lambda_plus must be finite and > 0, got {lambda_plus}")
    if kind == "equilibrium":
        if lambda_plus is not None and varied:
            raise ParameterError("give lambda_plus either in --vary or with --lambda-plus")
        if lambda_plus is None and not varied:
            raise ParameterError(
                f"{quantity} is an equilibrium output: it needs --lambda-plus (or lambda_plus "
                "in --vary)")
    elif lambda_plus is not None or varied:
        raise ParameterError(
            f"{quantity} is a hydration itself: lambda_plus cannot be set or varied")
    return lambda_plus
