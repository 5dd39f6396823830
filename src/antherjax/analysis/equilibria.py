r"""Many equilibria of one parameter set: a λ0⁺ sweep in one compiled call (Fig. 2-style curves).

The closed family is located once ([`antherjax.analysis.family.closed_family`][]), then each
λ0⁺ is one Newton shooting solve (cases I, II) or a closed form (case III) started from the
family's samples, inside a `jax.lax.map`. A sequential map rather than `jax.vmap`: on a
CPU a vmapped adaptive solve runs every lane to the slowest, and the case switch would become a
select that runs every case's solve in every lane (`benchmarks/bench_sweep.py`).

Concrete λ0⁺ values are sorted by case on the host first (`select_case(..., xp=numpy)`), and
each case present runs its own scan of that case's solve alone
([`antherjax.analysis.equilibrium.case_of_vector`][]; at most three compiled calls), the result
codes computed on the host: as for one concrete `equilibrium`, XLA's CPU runtime runs the
`lax.switch` program markedly slower than the case's solve alone. Within a case the distinct
λ0⁺ are solved in increasing order, each Newton solve started from the quadratic through the
three solutions before it ([`antherjax.analysis.guesses.swept_guess`][]) where they are close
enough: in a dense sweep that guess is within ~1e-4 of the root, so Newton needs one
forward-mode Jacobian instead of two. Traced λ0⁺ or parameters take the single map of the
switch program.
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
from .branches import locate, select_case
from .equilibrium import (
    RESULTS, Equilibrium, Path, case_of_vector, equilibrium_of_vector, result_code,
)
from .family import closed_family, family_jacobians
from .guesses import swept_guess


def host_result(p, lam_plus, branches, case, conv, fields):
    """`result_code` on the host for the output `fields` of `case_of_vector` (one solve, or
    arrays of them over the NumPy array `lam_plus`)."""
    return np.asarray(result_code(
        np.asarray(p), lam_plus, np.asarray(branches.ok), np.asarray(branches.always_open),
        case, np.asarray(conv), np.asarray(fields["contact_force"]),
        np.asarray(fields["contact_s"]), np.asarray(fields["tip"])[..., 2], xp=np,
    ))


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


@program("equilibria-case", static_argnums=(5, 6, 7))
def _solve_many_case(p, lams, real, branches, jacobians, formulation, numerics, case):
    if case == 3:  # closed forms: nothing to carry from one λ0⁺ to the next
        def arc(lam):
            return case_of_vector(p.at[rod.LAMBDA_PLUS].set(lam), branches, formulation,
                                  numerics, case)
        return jax.lax.map(arc, lams)

    def solve(carry, lam):
        hist_lam, hist_u, count = carry
        guess = swept_guess(branches, case, lam, hist_lam, hist_u, count)
        fields, conv = case_of_vector(p.at[rod.LAMBDA_PLUS].set(lam), branches, formulation,
                                      numerics, case, guess, jacobians)
        u = jnp.stack([fields["moment_base"], fields["contact_force"],
                       fields["contact_s"]])[: hist_u.shape[1]]
        # A failed solve restarts the history: the next three start from the family's guess.
        ok = conv > 0
        carry = (jnp.where(ok, jnp.roll(hist_lam, -1).at[-1].set(lam), hist_lam),
                 jnp.where(ok, jnp.roll(hist_u, -1, axis=0).at[-1].set(u), hist_u),
                 jnp.where(ok, count + 1, jnp.zeros_like(count)))
        return carry, (fields, conv)

    def step(carry, args):
        lam, is_real = args
        # Padding entries skip the solve (a sequential scan: the cond is a real branch).
        return jax.lax.cond(is_real, solve, lambda carry, lam: (carry, jax.tree_util.tree_map(
            jnp.zeros_like, jax.eval_shape(solve, carry, lam)[1])), carry, lam)

    n_u = 3 if case == 1 else 2
    start = (jnp.zeros(3), jnp.zeros((3, n_u)), jnp.zeros((), jnp.int32))
    return jax.lax.scan(step, start, (lams, real))[1]


def _padded(values):
    """`values` padded with its last entry to a power-of-two length (shared compilations),
    and which entries are real."""
    n = values.shape[0]
    pad = (1 << max(n - 1, 0).bit_length()) - n
    return np.concatenate([values, np.full(pad, values[-1])]), np.arange(n + pad) < n


def _solve_by_case(params, lams, branches, path, numerics):
    """The fields of concrete equilibria at the NumPy array `lams`, one map per case present."""
    p = AntherParams.to_vector(params, 0.0)
    cases = np.asarray(select_case(branches, lams, path, xp=np))
    jacobians = family_jacobians(params, numerics, branches) if np.any(cases != 3) else None
    fields, conv = {}, np.zeros(lams.shape)
    for case in (1, 2, 3):
        idx = np.flatnonzero(cases == case)
        if idx.size == 0:
            continue
        # Each distinct λ0⁺ once, in increasing order, so that each solve starts from the
        # quadratic through the three before it (`swept_guess`).
        distinct, where = np.unique(lams[idx], return_inverse=True)
        out, ok = _solve_many_case(p, *_padded(distinct), branches, jacobians,
                                   params.formulation, numerics, case)
        for k, v in out.items():
            v = np.asarray(v)
            if k not in fields:
                fields[k] = np.zeros((lams.size,) + v.shape[1:], v.dtype)
            fields[k][idx] = v[where]
        conv[idx] = np.asarray(ok)[where]
    fields["result"] = host_result(p, lams, branches, cases, conv, fields)
    return jax.device_put(fields)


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
    branches = closed_family(params, numerics, force=True)
    if is_concrete(lams) and branches is not None:
        fields = _solve_by_case(params, np.asarray(lams), branches, path, numerics)
    else:
        padded = 1 << max(n - 1, 0).bit_length()
        lams_p = jnp.concatenate([lams, jnp.full((padded - n,), lams[-1])])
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
