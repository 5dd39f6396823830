r"""Many equilibria of one parameter set: a λ0⁺ sweep in one compiled call (Fig. 2-style curves).

The closed family is located once ([`antherjax.analysis.family.closed_family`][]), then each
λ0⁺ is one Newton shooting solve (cases I, II) or a closed form (case III) started from the
family's samples, all inside one `jax.lax.map`. A sequential map rather than `jax.vmap`: on a
CPU a vmapped adaptive solve runs every lane to the slowest, and the case switch would become a
select that runs every case's solve in every lane (`benchmarks/bench_sweep.py`).
"""

from __future__ import annotations


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..cache import program
from ..errors import ConvergenceError, ParameterError
from ..model import rod
from ..model.constants import CASE_NAMES
from ..model.params import AntherParams, is_concrete
from ..solvers.numerics import DEFAULT, GUESS_NUMERICS, Numerics
from .branches import locate
from .equilibrium import RESULTS, Equilibrium, Path, equilibrium_of_vector
from .family import closed_family


class Equilibria(eqx.Module):
    """Equilibria of one parameter set at many λ0⁺ (arrays of a common length n).

    **Fields:** as [`antherjax.Equilibrium`][], each an array over the λ0⁺ values:
    `lambda_plus`, `case_code`, `moment_base`, `contact_force`, `contact_s`, `y_symmetry`,
    `tip` (n, 4), `stable`, `result`. `eqs[i]` is the i-th as an `Equilibrium`.
    """

    params: AntherParams
    lambda_plus: Float[Array, " n"]
    case_code: Int[Array, " n"]
    moment_base: Float[Array, " n"]
    contact_force: Float[Array, " n"]
    contact_s: Float[Array, " n"]
    y_symmetry: Float[Array, " n"]
    tip: Float[Array, "n 4"]
    stable: Bool[Array, " n"]
    result: Int[Array, " n"]
    numerics: Numerics = eqx.field(static=True, default=DEFAULT)

    def __len__(self) -> int:
        return int(self.lambda_plus.shape[0])

    def __getitem__(self, i: int) -> Equilibrium:
        fields = {k: getattr(self, k)[i] for k in (
            "lambda_plus", "case_code", "moment_base", "contact_force", "contact_s",
            "y_symmetry", "tip", "stable", "result")}
        return Equilibrium(params=self.params, numerics=self.numerics, **fields)

    @property
    def cases(self) -> list[str]:
        """"I", "II" or "III" for each λ0⁺."""
        return [CASE_NAMES[int(c)] for c in np.asarray(self.case_code)]

    @property
    def converged(self) -> np.ndarray:
        return np.asarray(self.result) == 0

    def __repr__(self) -> str:
        try:
            lam = np.asarray(self.lambda_plus)
            cases = self.cases
            counts = ", ".join(f"{c}: {cases.count(c)}" for c in ("I", "II", "III") if c in cases)
            return (f"Equilibria(n={lam.size}, lambda_plus={lam.min():.4g}…{lam.max():.4g}, "
                    f"cases={{{counts}}}, converged={int(self.converged.sum())}/{lam.size})")
        except (TypeError, jax.errors.ConcretizationTypeError):
            return "Equilibria(<traced>)"


@program("equilibria", static_argnums=(3, 4, 5))
def _solve_many(p, lams, branches, formulation, path, numerics):
    if branches is None:
        branches = locate(p, (formulation, numerics), guesses=GUESS_NUMERICS)

    def one(lam):
        fields, _ = equilibrium_of_vector(p.at[rod.LAMBDA_PLUS].set(lam), branches, formulation,
                                          path, numerics)
        return fields

    return jax.lax.map(one, lams)


def equilibria(
    params: AntherParams,
    lambdas: ArrayLike,
    *,
    path: Path = "dehydration",
    numerics: Numerics = DEFAULT,
    throw: bool = True,
) -> Equilibria:
    r"""The equilibria at many hydrations λ0⁺ of one parameter set, in one compiled call.

    Each is the equilibrium [`antherjax.equilibrium`][] would return at that λ0⁺ along `path`
    (the same shooting problems, numerics and case selection); the closed family is located
    once for all of them. Differentiable like `equilibrium`.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][].
    - `lambdas`: the λ0⁺ values (1-D, each > 0). Padded internally to a power of two, so that
      sweeps of similar lengths share one compilation.
    - `path`: `"dehydration"` or `"rehydration"`.
    - `numerics`: solver settings ([`antherjax.Numerics`][]).
    - `throw`: raise [`antherjax.ConvergenceError`][] naming the first λ0⁺ that failed
      (default); with `throw=False` failures are reported in `result`.

    **Returns:** an [`antherjax.analysis.equilibria.Equilibria`][] of arrays over `lambdas`.
    """
    if path not in ("dehydration", "rehydration"):
        raise ParameterError(f"path must be 'dehydration' or 'rehydration', got {path!r}")
    lams = jnp.asarray(lambdas, dtype=jnp.float64)
    if lams.ndim != 1 or lams.shape[0] == 0:
        raise ParameterError(f"lambdas must be a non-empty 1-D array, got shape {lams.shape}")
    if is_concrete(lams):
        arr = np.asarray(lams)
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            bad = arr[~(np.isfinite(arr) & (arr > 0))][0]
            raise ParameterError(f"every lambda_plus must be finite and > 0, got {bad}")
    n = lams.shape[0]
    padded = 1 << max(n - 1, 0).bit_length()
    lams_p = jnp.concatenate([lams, jnp.full((padded - n,), lams[-1])])
    branches = closed_family(params, numerics, force=True)
    fields = _solve_many(params.to_vector(0.0), lams_p, branches, params.formulation, path,
                         numerics)
    fields = {k: v[:n] for k, v in fields.items()}
    eqs = Equilibria(params=params, numerics=numerics, **fields)
    if throw and is_concrete(eqs.result):
        failed = np.flatnonzero(np.asarray(eqs.result) != 0)
        if failed.size:
            i = int(failed[0])
            raise ConvergenceError(
                f"no equilibrium at lambda_plus={float(lams[i]):g} ({path}): "
                f"{RESULTS[int(eqs.result[i])]} ({failed.size} of {n} failed; "
                "throw=False reports them in result)")
    return eqs
