r"""Equilibria of the anther wall at one hydration λ0⁺ (MODEL.md §3).

Which configuration a wall is in depends on its history when several coexist (the hysteresis
window between the snap-through and the fold). The closed family is located first
([`antherjax.analysis.branches.locate_near`][] locates only what the requested λ0⁺ needs),
which fixes the case boundaries:

| path | case III | case II (stable) | case I | case III (coiled) |
|---|---|---|---|---|
| dehydration | λ0⁺ ≤ opening | opening < λ0⁺ ≤ snap-through | snap-through < λ0⁺ ≤ release | λ0⁺ > release |
| rehydration | λ0⁺ ≤ opening | opening < λ0⁺ ≤ fold | fold < λ0⁺ ≤ release | λ0⁺ > release |

Then one Newton shooting solve (cases I, II) or a closed form (case III) gives the
equilibrium, differentiable in every parameter and λ0⁺ by implicit differentiation.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..cache import Program, eager_reverse, export_dir, primal_value, program
from ..model import rod

from ..solvers import shooting
from .family import cached_family, closed_family, family_jacobians, family_key, remember
from .branches import (REASONS, ClosedBranches, case_between, case_bounds, locate_near,
                       select_case)
from .guesses import (case_i_guess, case_i_jacobian, hermite_case_i_guess,
                      hermite_case_ii_guess, stable_case_ii_guess, stable_case_ii_jacobian)
from ..errors import ConvergenceError, ParameterError
from ..solvers.implicit import implicit_root
from ..solvers.numerics import DEFAULT, GUESS_NUMERICS, Numerics
from ..model.params import AntherParams, check_scalar, is_concrete

Path = Literal["dehydration", "rehydration"]
CASES = {1: "I", 2: "II", 3: "III"}

#: Result codes of an [`antherjax.Equilibrium`][].
RESULTS = {
    0: "successful",
    1: "Newton shooting did not converge",
    2: "locating the closed branches failed",
    3: "the converged state is not admissible (negative contact force or the wall crosses "
    "the symmetry line)",
    4: "the contact force is compressive enough to drive the endothecial stretch λ to ≤ 0",
}


class Shape(eqx.Module):
    """The wall sampled along reference arc length s ∈ [0, 1]."""

    s: Float[Array, " n"]
    x: Float[Array, " n"]
    y: Float[Array, " n"]
    theta: Float[Array, " n"]
    moment: Float[Array, " n"]
    stretch: Float[Array, " n"]
    tension: Float[Array, " n"]


class Equilibrium(eqx.Module):
    r"""One equilibrium of the locule wall.

    **Fields:**

    - `params`, `lambda_plus`: what was solved.
    - `case_code`: 1, 2 or 3 (see `case`).
    - `moment_base`: $m(0)$; `contact_force`: $F$ (0 in case III);
      `contact_s`: $s_c$ (1 in case II; NaN in case III).
    - `y_symmetry`: $y(s_c)$ in case I, $y(1)$ in cases II and III.
    - `tip`: $(x, y, \theta, m)$ at the contact point (case I) or the tip (cases II, III).
    - `stable`: whether the equilibrium is stable; `result`: a code of `RESULTS` (0 = ok).

    A concrete call (plain values in, not inside `jit`, `grad` or `vmap`) returns its fields
    as NumPy arrays, read from the device once; a traced one returns JAX arrays (tracers).
    """

    params: AntherParams
    lambda_plus: Float[Array, ""]
    case_code: Int[Array, ""]
    moment_base: Float[Array, ""]
    contact_force: Float[Array, ""]
    contact_s: Float[Array, ""]
    y_symmetry: Float[Array, ""]
    tip: Float[Array, " 4"]
    stable: Bool[Array, ""]
    result: Int[Array, ""]
    numerics: Numerics = eqx.field(static=True, default=DEFAULT)

    @property
    def case(self) -> str:
        """"I", "II" or "III"."""
        return CASES[int(self.case_code)]

    @property
    def converged(self) -> bool:
        return int(self.result) == 0

    @property
    def message(self) -> str:
        return RESULTS[int(self.result)]

    def shape(self, n: int = 201) -> Shape:
        """The wall at `n` equally spaced values of s (integrated only now, with dense saves)."""
        return _shape(self, n)

    def plot(self, ax=None, *, mirror: bool = True, **kwargs):
        """Draw the wall (and its mirror image, the other locule); returns the Axes. A file
        name in place of `ax` draws on a new figure and writes it there."""
        from ..plots.target import axes_and_path, write
        from ..plots.walls import plot_equilibrium

        ax, path = axes_and_path(ax)
        return write(plot_equilibrium(self, ax=ax, mirror=mirror, **kwargs), path)

    def to_dict(self, n: int = 101) -> dict:
        shape = self.shape(n)
        case = self.case
        return {
            "case": case,
            "lambda_plus": float(self.lambda_plus),
            "moment_base": float(self.moment_base),
            "contact_force": float(self.contact_force),
            "contact_s": None if case == "III" else float(self.contact_s),
            "y_symmetry": float(self.y_symmetry),
            "stable": bool(self.stable),
            "shape": {k: [float(v) for v in getattr(shape, k)] for k in ("s", "x", "y", "theta")},
        }

    def __repr__(self) -> str:
        try:
            return (
                f"Equilibrium(case={self.case}, lambda_plus={float(self.lambda_plus):.6g}, "
                f"contact_force={float(self.contact_force):.6g}, "
                f"moment_base={float(self.moment_base):.6g}, "
                f"contact_s={float(self.contact_s):.6g}, "
                f"y_symmetry={float(self.y_symmetry):.6g}, stable={bool(self.stable)}, "
                f"result={self.message!r})"
            )
        except (TypeError, jax.errors.ConcretizationTypeError):
            return "Equilibrium(<traced>)"


#: The array fields of an `Equilibrium`, in the order its tree flattens them.
FIELDS = tuple(f.name for f in dataclasses.fields(Equilibrium)
               if f.name != "params" and not f.metadata.get("static", False))
_treedefs: dict = {}


def assemble(params: AntherParams, numerics: Numerics, fields: dict) -> Equilibrium:
    """`Equilibrium(params=params, numerics=numerics, **fields)`, built by unflattening a tree
    structure cached per parameter structure and numerics: equinox's constructor costs
    ≈ 40 µs, a sixteenth of a warm call. Equilibrium has no `__init__`, `__check_init__` or
    converter for this to skip (keep it so, or build it through the constructor)."""
    leaves, structure = jax.tree_util.tree_flatten(params)
    key = (structure, numerics)
    treedef = _treedefs.get(key)
    if treedef is None:
        treedef = _treedefs[key] = jax.tree_util.tree_structure(
            Equilibrium(params=params, numerics=numerics, **fields))
    return jax.tree_util.tree_unflatten(treedef, leaves + [fields[name] for name in FIELDS])


def _case_iii(p, static):
    tip = rod.free_arc_tip(p, static[0])
    zero = jnp.zeros(())
    return zero, zero, jnp.array(jnp.nan), jnp.stack([*tip, zero]), jnp.ones(())


def _case_ii(p, branches, static, chord=False, guess=None, jacobians=None, fallback=True):
    lam = p[rod.LAMBDA_PLUS]
    if guess is None:
        guess = (stable_case_ii_guess(branches, lam) if jacobians is None
                 else hermite_case_ii_guess(branches, jacobians, lam))
    jac0 = None if jacobians is None else stable_case_ii_jacobian(branches, jacobians, lam)
    u, end, _, conv = implicit_root(shooting.case_ii, static, guess, p, chord=chord, jac0=jac0,
                                    fallback=fallback)
    return u[0], u[1], jnp.ones(()), end, conv


def _case_i(p, branches, static, chord=False, guess=None, jacobians=None, fallback=True):
    lam = p[rod.LAMBDA_PLUS]
    if guess is None:
        guess = (case_i_guess(branches, lam) if jacobians is None
                 else hermite_case_i_guess(branches, jacobians, lam))
    jac0 = None if jacobians is None else case_i_jacobian(branches, jacobians, lam)
    u, end, _, conv = implicit_root(shooting.case_i, static, guess, p, chord=chord, jac0=jac0,
                                    fallback=fallback)
    return u[0], u[1], u[2], end, conv


def result_code(p, lam_plus, branches_ok, always_open, case, conv, force, contact_s, tip_angle,
                xp=jnp):
    """The `result` of an equilibrium (a code of `RESULTS`) from its solve; traceable, or on
    the host with `xp=numpy` (elementwise over arrays of λ0⁺ and solves, too), or with
    `xp=shooting.SCALARS` on Python scalars (one solve)."""
    admissible = shooting.inadmissibility(case, force, contact_s, tip_angle, xp=xp) == 0
    # λ = (N·t + αλ0⁻ + αβλ0⁺)/(α(1+β)) ≥ (−F + αλ0⁻ + αβλ0⁺)/(α(1+β)) since |N·t| ≤ F.
    stretch_ok = force < p[rod.ALPHA] * (p[rod.LAMBDA_MINUS] + p[rod.BETA] * lam_plus)
    no = xp.logical_not
    return xp.select(
        [no(branches_ok) & no(always_open & (case == 3)), conv == 0, no(admissible),
         no(stretch_ok)],
        [2, 1, 3, 4],
        0,
    )


def _fields(p, case, m0, force, sc, tip):
    return dict(
        lambda_plus=p[rod.LAMBDA_PLUS],
        case_code=case,
        moment_base=m0,
        contact_force=force,
        contact_s=sc,
        y_symmetry=tip[1],
        tip=tip,
        stable=jnp.ones((), dtype=bool),
    )


def equilibrium_of_vector(p, branches, formulation: str, path: str, numerics: Numerics,
                          fallback: bool = True):
    """The equilibrium of the packed parameter vector `p` (traceable; vmappable for sweeps).

    **Returns:** the fields of an [`antherjax.Equilibrium`][] as a dict, and the reason code
    of the branch location (`branches=None` locates the closed family here).
    """
    static = (formulation, numerics)
    lam_plus = p[rod.LAMBDA_PLUS]
    if branches is None:
        branches = locate_near(p, static, lam_plus, path, guesses=GUESS_NUMERICS,
                               fallback=fallback)
    case = select_case(branches, lam_plus, path)
    m0, force, sc, tip, conv = jax.lax.switch(
        case - 1,
        [
            lambda: _case_i(p, branches, static),
            lambda: _case_ii(p, branches, static),
            lambda: _case_iii(p, static),
        ],
    )
    fields = _fields(p, case, m0, force, sc, tip)
    fields["result"] = result_code(p, lam_plus, branches.ok, branches.always_open, case, conv,
                                   force, sc, tip[2])
    return fields, branches.reason


def case_of_vector(p, branches, formulation: str, numerics: Numerics, case: int, guess=None,
                   jacobians=None, fallback: bool = True):
    """Only the solve of `case` (1, 2, 3), which `select_case` chose on the host for these
    concrete `branches`; the caller computes `result` on the host
    ([`antherjax.analysis.equilibrium.result_code`][]).

    Why not `equilibrium_of_vector`: XLA's CPU runtime ran its program about 0.3 ms slower
    than the case II solve alone (the untaken case I branch of the `lax.switch`), and the
    scalar admissibility checks after the solve cost another 0.15-0.2 ms inside it (wild
    type, λ0⁺ = 1.61; the solve alone 0.43 ms) — half of a warm call. Never `vmap`ped (one
    concrete call, or a sequential `lax.scan` in [`antherjax.equilibria`][]), so Newton may
    reuse its last Jacobian once close (`chord=True`): the usual third step, which only
    confirms convergence, is then a plain integration. `guess`: Newton's start (cases I, II;
    default the family's interpolation), e.g. a sweep's extrapolation
    ([`antherjax.analysis.guesses.swept_guess`][]). `jacobians`: the family's
    [`SampleJacobians`][antherjax.analysis.family.SampleJacobians], or None; given, the
    default guess is the cubic Hermite interpolation through the samples and their slopes
    ([`antherjax.analysis.guesses.hermite_case_ii_guess`][]: ≈ 1e-5 from the root where the
    linear one is ≈ 2e-3), and Newton is preceded by the chord iteration on the samples'
    Jacobians interpolated at λ0⁺ ([`antherjax.solvers.implicit.implicit_root`][] `jac0`):
    one plain integration a step (3-4 in case II, 4-6 in case I), where a Newton step is a
    forward-mode pass of 3-7 times that cost. `fallback`: whether Newton (from the family's
    linear guess) follows, in the same program, a chord that stops short; a single call on
    the host runs it as a second program instead (`fallback=False`; see `WarmPath`).

    **Returns:** the fields of an [`antherjax.Equilibrium`][] but `result`, and Newton's
    convergence flag.
    """
    static = (formulation, numerics)
    if case == 1:
        m0, force, sc, tip, conv = _case_i(p, branches, static, True, guess, jacobians, fallback)
    elif case == 2:
        m0, force, sc, tip, conv = _case_ii(p, branches, static, True, guess, jacobians,
                                            fallback)
    else:
        m0, force, sc, tip, conv = _case_iii(p, static)
    return _fields(p, jnp.asarray(case), m0, force, sc, tip), conv


#: The fields an equilibrium's derivative flows through (the others are codes and flags).
FLOAT_FIELDS = ("lambda_plus", "moment_base", "contact_force", "contact_s", "y_symmetry", "tip")


def case_pullback(p, u, cotangent, formulation: str, numerics: Numerics, case: int):
    r"""The cotangent of `p` for `cotangent` on the `FLOAT_FIELDS` of the equilibrium of
    `case` whose converged unknowns are `u` = (m0, F, s_c): Newton restarted at `u` (it
    converges at once), then the implicit function theorem's pullback,
    $\bar p = \partial_p g^\top \bar g - J_p^\top J_u^{-\top} \partial_u g^\top \bar g$
    for fields $g(p, u(p))$ and shooting residual Jacobians $J_u, J_p$. The case is fixed:
    a derivative does not see the case boundaries move."""
    static = (formulation, numerics)

    def fields(p):
        if case == 1:
            m0, force, sc, tip, _ = _case_i(p, None, static, guess=u)
        elif case == 2:
            m0, force, sc, tip, _ = _case_ii(p, None, static, guess=u[:2])
        else:
            m0, force, sc, tip, _ = _case_iii(p, static)
        out = _fields(p, jnp.asarray(case), m0, force, sc, tip)
        return {k: out[k] for k in FLOAT_FIELDS}

    return jax.vjp(fields, p)[1](cotangent)[0]


_case_pullback = Program("equilibrium-pullback", case_pullback, static_argnums=(3, 4, 5))


def _zero_cotangent(leaf):
    leaf = np.asarray(leaf)
    float0 = leaf.dtype.kind not in "fc"
    return np.zeros(leaf.shape, jax.dtypes.float0 if float0 else leaf.dtype)


def _solve_adjoint(statics, leaves, outputs, cotangents):
    """The eager pullback of `_solve` (`cache.Program`'s `adjoint`): the case's own
    pullback from the converged unknowns, instead of JAX's exported VJP, which locates the
    family again and differentiates all three cases under the `lax.switch` (a program ~10×
    the size, ≈ 2 s to load in a fresh process)."""
    formulation, _, numerics, _ = statics
    fields, cot = outputs[0], cotangents[0]
    u = np.array([float(fields[k]) for k in ("moment_base", "contact_force", "contact_s")])
    cot = {k: np.asarray(cot[k], dtype=float) for k in FLOAT_FIELDS}
    p_bar = _case_pullback(np.asarray(leaves[0]), u, cot, formulation, numerics,
                           int(fields["case_code"]))
    return (p_bar, *(_zero_cotangent(leaf) for leaf in leaves[1:]))


#: The compiled equilibrium: concrete calls run its serialised export (no tracing in a fresh
#: process once the machine has exported it; [`antherjax.cache.Program`][]), an eager
#: `jax.grad` the case's pullback (`case_pullback`), other traced calls its jit.
_solve = Program("equilibrium", equilibrium_of_vector, static_argnums=(2, 3, 4, 5),
                 reverse=True, adjoint=_solve_adjoint)


#: The fields `checked_case_of_vector` packs (all but `result`): name, shape, host dtype.
PACKED = tuple((n, (4,) if n == "tip" else (), {"case_code": np.int64, "stable": np.bool_}.get(
    n, np.float64)) for n in FIELDS if n != "result")


def checked_case_of_vector(p, branches, formulation: str, numerics: Numerics, case: int,
                           guess=None, jacobians=None, fallback: bool = True):
    """`case_of_vector`'s fields (`PACKED`), then what the host's result code reads (Newton's
    flag, F, s_c, θ at the tip, the branches' `ok`, `always_open`), in one float64 vector:
    one device-to-host copy a call ([`unpack_fields`][antherjax.analysis.equilibrium.unpack_fields])."""
    fields, conv = case_of_vector(p, branches, formulation, numerics, case, guess, jacobians,
                                  fallback)
    checks = (conv, fields["contact_force"], fields["contact_s"], fields["tip"][2],
              branches.ok, branches.always_open)
    return jnp.concatenate([jnp.ravel(fields[name]).astype(jnp.float64) for name, _, _ in PACKED]
                           + [jnp.stack([jnp.asarray(c).astype(jnp.float64) for c in checks])])


def unpack_fields(packed: np.ndarray) -> tuple[dict, list]:
    """The host's (NumPy) fields and checks (Python floats) of `checked_case_of_vector`."""
    fields, i = {}, 0
    for name, shape, dtype in PACKED:
        n = math.prod(shape)
        fields[name], i = packed[i:i + n].reshape(shape).astype(dtype), i + n
    return fields, packed[i:].tolist()


#: A concrete call whose closed family is known (cached, or given) runs only its case.
_solve_case = Program("equilibrium-case", checked_case_of_vector, static_argnums=(2, 3, 4, 7))


class WarmPath:
    """What the concrete equilibria of one parameter set at one located closed family reuse
    from call to call: the packed parameters but λ0⁺, the λ0⁺ that choose the case (Python
    floats), and each case's program bound to the family's arrays
    ([`antherjax.cache.Program.bind`][]). A call then fills in λ0⁺, chooses the case on the
    host, runs that case alone, from the family's Jacobians (the chord iteration, without
    Newton in the same program: if the chord stops short, Newton from the family's linear
    guess runs as a second program, as the traced program would have run it), and computes
    the result code on the host: ≈ 0.1-0.2 ms less than looking the family, its Jacobians
    and the program up again in every call (a one-off A/B, docs/performance.md), and
    ≈ 0.2 ms less than a program that carries the untaken Newton branch
    (`benchmarks/bench_case_program.py`)."""

    def __init__(self, params: AntherParams, numerics: Numerics, branches: ClosedBranches):
        self.params, self.numerics, self.branches = params, numerics, branches
        # NumPy even for fields that are concrete jax arrays (e.g. set by `eqx.tree_at`).
        self.template = np.array(params.to_vector(0.0), dtype=np.float64)
        self.bounds = tuple(float(b) for b in case_bounds(branches, np))
        self.reason = branches.reason
        self._calls: dict = {}

    def fields(self, lam_plus: float, path: str):
        """The fields of the equilibrium at the Python float `lam_plus`, and the family's
        reason code."""
        case = case_between(self.bounds, lam_plus, path, shooting.SCALARS)
        p = self.template.copy()
        p[rod.LAMBDA_PLUS] = lam_plus
        fields, checks = self._run(case, case != 3, p)
        if checks[0] == 0 and case != 3:  # the chord stopped short: Newton, a program apart
            fields, checks = self._run(case, False, p)
        conv, force, contact_s, tip_angle, ok, always_open = checks
        fields["result"] = np.asarray(result_code(
            p, lam_plus, bool(ok), bool(always_open), case, conv, force, contact_s,
            tip_angle, xp=shooting.SCALARS))
        return fields, self.reason

    def _run(self, case, chord, p):
        bound = self._calls.get((case, chord))
        if bound is None:
            bound = self._calls[case, chord] = self._bind(case, chord)
        return unpack_fields(np.asarray(bound[0](p, *bound[1])))

    def _bind(self, case, chord):
        # Without the chord (case III, or Newton after a chord that stopped short) no
        # Jacobians: an open wall never locates them.
        jacobians = (family_jacobians(self.params, self.numerics, self.branches)
                     if chord else None)
        call, leaves = _solve_case.bind(self.template, self.branches, self.params.formulation,
                                        self.numerics, case, None, jacobians, False)
        return call, leaves[1:]  # the first leaf is the parameter vector


_warm_paths: collections.OrderedDict = collections.OrderedDict()


def warm_path(params: AntherParams, numerics: Numerics, branches: ClosedBranches,
              key=None) -> WarmPath:
    """The [`WarmPath`][antherjax.analysis.equilibrium.WarmPath] of concrete `params` at their
    concrete `branches` (kept per parameter set, numerics and export folder, and rebuilt for
    another family object); `key`: `params`' `family_key`, if known."""
    key = family_key(params, numerics) if key is None else key
    if key is None:  # no one parameter set to keep it for
        return WarmPath(params, numerics, branches)
    key = (key, export_dir())
    warm = _warm_paths.get(key)
    if warm is None or warm.branches is not branches:
        warm = WarmPath(params, numerics, branches)
        remember(_warm_paths, key, warm)
    return warm


#: Branch-location failures of the coarse scan that the full `locate` may still trace.
_SCAN_FAILURES = (4, 5)


def _check_lambda_plus(lambda_plus):
    check_scalar("lambda_plus", lambda_plus, lambda v: math.isfinite(v) and v > 0,
                 "must be finite and > 0", finite=False)


def _branches_of(transitions):
    if transitions is None or isinstance(transitions, ClosedBranches):
        return transitions
    return transitions.branches


def equilibrium(
    params: AntherParams,
    lambda_plus: ArrayLike,
    *,
    path: Path = "dehydration",
    transitions=None,
    numerics: Numerics = DEFAULT,
    throw: bool = True,
) -> Equilibrium:
    r"""The equilibrium reached at hydration λ0⁺ along a dehydration or rehydration path.

    Cases I and II solve the shooting problem of MODEL.md §3 (rod equations
    $x' = \lambda\cos\theta$, $y' = \lambda\sin\theta$, $\theta' = \lambda\kappa$,
    $m' = \lambda F\sin\theta$ integrated by diffrax, Newton by optimistix); case III is the
    free arc in closed form. Every output is differentiable (`jax.grad`, `jax.jacfwd`) in the
    fields of `params` and in λ0⁺.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][].
    - `lambda_plus`: epidermal resting stretch λ0⁺ > 0 (falls as the epidermis dehydrates).
    - `path`: `"dehydration"` (from full hydration: I → snap → II → III) or `"rehydration"`
      (from open: III → II up to the fold → I). They differ only in the hysteresis window.
    - `transitions`: optionally the [`antherjax.Transitions`][] (or branches) of the *same*
      `params`, to skip locating the closed branches. Without it, the first call for a
      parameter set locates only what its λ0⁺ needs (the tangency or the fold only when λ0⁺
      lies near one, the case I samples only in case I); later calls with the same
      (concrete) parameters reuse the family located once and cached
      ([`antherjax.analysis.family.closed_family`][]), so a λ0⁺ sweep pays for it once.
    - `numerics`: solver settings ([`antherjax.Numerics`][]).
    - `throw`: raise [`antherjax.ConvergenceError`][] on failure (default). With
      `throw=False` the failure is reported in `result` instead.

    **Returns:** an [`antherjax.Equilibrium`][].
    """
    if path not in ("dehydration", "rehydration"):
        raise ParameterError(f"path must be 'dehydration' or 'rehydration', got {path!r}")
    _check_lambda_plus(lambda_plus)
    branches = _branches_of(transitions)
    key = family_key(params, numerics)
    if key is not None and is_concrete(lambda_plus):
        # A parameter set met before has its closed family cached: the warm path.
        if branches is None:
            branches = cached_family(key)
        if branches is not None and is_concrete(branches.opening):
            fields, reason = warm_path(params, numerics, branches, key).fields(
                float(lambda_plus), path)
            return _checked(assemble(params, numerics, fields), reason, path, throw)
    # Through the class: a bound method of an equinox Module is built as a Module (~30 µs).
    p = AntherParams.to_vector(params, lambda_plus)
    if branches is None:
        # A new parameter set gets only what this λ0⁺ needs (located inside the compiled
        # solve); one met once before is located now, whole, and cached.
        branches = closed_family(params, numerics)
    # A concrete first call that fails (a coarse scan, or a solve from its coarse guess ending
    # off the branch 1e-6 above a snap-through) is retried with the whole family; traced calls
    # carry the scan's fallback inside the program; an eager `jax.grad` reruns only a failed scan.
    concrete = is_concrete(p)
    on_host = eager_reverse([p])  # concrete, or an eager gradient's
    if concrete and branches is not None and is_concrete(branches.opening):
        fields, reason = warm_path(params, numerics, branches, key).fields(
            float(p[rod.LAMBDA_PLUS]), path)
    else:
        fields, reason = _solve(p, branches, params.formulation, path, numerics, not on_host)
        if concrete:  # host values, as the warm path's (one copy)
            fields = jax.device_get(fields)
    code = int(fields["result"]) if branches is None and on_host else 0  # traced: no retry
    scan = code == 2 and int(reason) in _SCAN_FAILURES
    if scan and not concrete:  # an eager gradient: the program with the fallback
        fields, reason = _solve(p, None, params.formulation, path, numerics, True)
    elif code != 0 and concrete:  # the retry's answer kept if it succeeds or the scan failed
        branches = closed_family(params, numerics, force=True)
        retry = warm_path(params, numerics, branches, key).fields(float(p[rod.LAMBDA_PLUS]), path)
        if scan or int(retry[0]["result"]) == 0:
            fields, reason = retry
    return _checked(assemble(params, numerics, fields), reason, path, throw)


def _checked(eq: Equilibrium, reason, path: str, throw: bool) -> Equilibrium:
    if throw:
        # An eager gradient's result is concrete too: the same one-line error as a plain call.
        if eager_reverse([eq.result]):
            code = int(eq.result)
            if code != 0:
                detail = RESULTS[code]
                if code == 2:
                    detail += ": " + REASONS[int(reason)]
                lam = float(primal_value(eq.lambda_plus))
                raise ConvergenceError(f"no equilibrium at lambda_plus={lam:g} ({path}): {detail}")
        else:
            eq = eqx.error_if(eq, eq.result != 0, "antherjax.equilibrium did not converge")
    return eq


# ---------------------------------------------------------------------------- shapes
# diffrax checks at run time that the save points increase (an equinox host callback, which
# jax.export cannot serialise): `shape_at` checks them on the host instead, and the exported
# program turns that check into NaN.
@program("shape", checks="nan")
def _shape_program(eq: Equilibrium, s) -> Shape:
    import diffrax  # where traced only (antherjax.solvers.numerics)

    formulation = eq.params.formulation
    p = eq.params.to_vector(eq.lambda_plus)
    w = shooting.wall(
        p, eq.case_code, eq.moment_base, eq.contact_force, eq.contact_s, eq.tip, s,
        formulation=formulation, numerics=eq.numerics,
        # Both forward and reverse differentiation of the shape are supported.
        adjoint=diffrax.DirectAdjoint(),
    )
    tension = jnp.where(w.free, 0.0, eq.contact_force * jnp.cos(w.theta))
    stretch, _ = rod.closure(p, tension, w.moment, formulation)
    return Shape(s=s, x=w.x, y=w.y, theta=w.theta, moment=w.moment, stretch=stretch,
                 tension=tension)


def shape_at(eq: Equilibrium, s) -> Shape:
    """The wall of `eq` at the reference arc lengths `s` (an increasing array in [0, 1]), built
    by [`antherjax.solvers.shooting.wall`][] (the construction the fits use too)."""
    if is_concrete(s):
        values = np.asarray(s, dtype=float)
        if (values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values))
                or np.any(np.diff(values) < 0) or values[0] < 0 or values[-1] > 1):
            raise ParameterError("shape_at needs arc lengths s: a 1-D increasing array in [0, 1]")
    return _shape_program(eq, jnp.asarray(s))


def _shape(eq: Equilibrium, n: int) -> Shape:
    if n < 2:
        raise ParameterError(f"shape needs n >= 2 points, got {n}")
    return shape_at(eq, jnp.linspace(0.0, 1.0, n))
