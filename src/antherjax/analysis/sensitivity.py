r"""Global sensitivity of a transition or an equilibrium output: Sobol' indices and DGSM.

For a quantity $Q(x)$ of the parameters $x$, uniform over a box $x_i \in [a_i, b_i]$
(the other parameters fixed at a base set):

- **Sobol' indices** (variance-based, global over the box): the first-order index
  $S_i = \operatorname{Var}(\mathbb E[Q \mid x_i]) / \operatorname{Var} Q$ — the share of the
  variance that $x_i$ explains alone — and the total index
  $S_{T,i} = \mathbb E[\operatorname{Var}(Q \mid x_{\sim i})] / \operatorname{Var} Q$ —
  its share including all its interactions. Estimated with SALib: Saltelli's design ($N$ base
  points give $N(D + 2)$ evaluations), the Saltelli (2010) estimators and bootstrap 95 %
  confidence intervals.
- **DGSM** (derivative-based global sensitivity measures): $\nu_i = \mathbb E[(\partial Q /
  \partial x_i)^2]$, the mean over the box of the squared derivative, computed exactly by
  `jax.jacfwd` through the implicit differentiation of the transitions (or the equilibrium) at
  $M \ll N(D+2)$ of the base points. For uniform inputs
  $S_{T,i} \le \nu_i (b_i - a_i)^2 / (\pi^2 \operatorname{Var} Q)$ (Sobol' & Kucherenko 2009;
  Lamboni et al. 2013): `dgsm_bound`, on the same scale as $S_{T,i}$.
- **Elasticities** (local, at the centre $c$ of the box):
  $e_i = \partial Q / \partial \log x_i = c_i\,\partial Q/\partial x_i$, so a 10 % larger $x_i$
  changes $Q$ by about $0.1\,e_i$. They answer a different question than the Sobol' indices:
  a parameter with a large elasticity but a narrow range can explain little of the variance,
  and the other way round (`summary` says which measure says what, over which ranges).

Quantities: `opening`, `snap_through`, `fold`, `release` (λ0⁺ of the transitions) and the
equilibrium outputs `contact_force`, `moment_base`, `contact_s`, `y_symmetry` at a given λ0⁺.
No plotting here: [`antherjax.plots.sensitivity.plot_sensitivity`][] draws the bars.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from ..errors import AntherError, ConvergenceError, ParameterError
from ..model.constants import CASE_NAMES
from ..model.params import AntherParams
from .branches import free_arc_events
from .design import VARIABLES, check_hydration, packed_rows, parse_ranges
from .equilibrium import equilibrium_of_vector
from .sweep import default_numerics, sweep_chunks
from .transitions import transitions_of_vector

#: Each quantity: (the sweep that computes it, its output there).
QUANTITIES = {
    "opening": ("opening", "opening"),
    "snap_through": ("transitions", "snap_through"),
    "fold": ("transitions", "fold"),
    "release": ("transitions", "release"),
    "contact_force": ("equilibrium", "contact_force"),
    "moment_base": ("equilibrium", "moment_base"),
    "contact_s": ("equilibrium", "contact_s"),
    "y_symmetry": ("equilibrium", "y_symmetry"),
}
SYMBOLS = {"alpha": "α", "beta": "β", "phi": "Φ", "kappa0": "κ̃0", "lambda_minus": "λ0⁻",
           "x0": "x0", "theta0": "θ0", "lambda_plus": "λ0⁺"}
_EFFECTS = {
    "opening": "opens the anther at a λ0⁺ {dir} by {size}",
    "snap_through": "snaps the wall through (I → II, drying) at a λ0⁺ {dir} by {size}",
    "fold": "folds it back (II → I, rewetting) at a λ0⁺ {dir} by {size}",
    "release": "releases the wall (I → III, wet) at a λ0⁺ {dir} by {size}",
    "contact_force": "makes the contact force F{at} {dir} by {size}",
    "moment_base": "makes the base moment m(0){at} {dir} by {size}",
    "contact_s": "moves the contact point s_c{at} {dir} by {size}",
    "y_symmetry": "makes y at the symmetry line{at} {dir} by {size}",
}


def require_salib():
    """Import SALib's Sobol' sampler and analyser (an optional dependency).

    **Returns:** the modules `(SALib.sample.sobol, SALib.analyze.sobol)`.

    **Raises:** [`antherjax.AntherError`][] in one line, naming the extra to install.
    """
    try:
        from SALib.analyze import sobol as analyze
        from SALib.sample import sobol as sample
    except ImportError:
        raise AntherError("Sobol' indices need SALib: pip install 'antherjax[sensitivity]' "
                          "(or pip install SALib)") from None
    return sample, analyze


def quantity_of_vector(p, quantity: str, static, path: str = "dehydration"):
    r"""One scalar quantity of a parameter set, traceable and differentiable.

    Its derivative comes from the implicit function theorem on the augmented system that
    defines it ($\dot u = -(\partial_u R)^{-1}\partial_p R\,\dot p$, see
    [`antherjax.solvers.implicit.implicit_root`][]); the branch location is not
    differentiated.

    **Arguments:** `p` (packed parameters, `FIELDS` then λ0⁺), `quantity` (of `QUANTITIES`),
    `static` (`(formulation, numerics)`), `path` (of an equilibrium output).

    **Returns:** `(value, ok)`: the quantity and whether it converged.
    """
    kind, name = QUANTITIES[quantity]
    if kind == "opening":
        ev = free_arc_events(p, static)
        return ev["opening"], ev["opening_reason"] == 0
    if kind == "transitions":
        tr = transitions_of_vector(p, static)
        return getattr(tr, name), tr.converged
    fields, _ = equilibrium_of_vector(p, None, static[0], path, static[1])
    return fields[name], fields["result"] == 0


@functools.partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _gradients(pmat, columns, quantity, static, path):
    idx = jnp.array(columns)

    def one(p):
        def f(xv):
            value, ok = quantity_of_vector(p.at[idx].set(xv), quantity, static, path)
            return value, (value, ok)

        grad, (value, ok) = jax.jacfwd(f, has_aux=True)(p[idx])
        return value, grad, ok

    return jax.lax.map(one, pmat)


def gradients(base: AntherParams, ranges, x, quantity: str, *, lambda_plus: float = 1.6,
              path: str = "dehydration", chunk: int = 8, progress: bool = False):
    r"""$Q$ and $\partial Q/\partial x_i$ (the varied parameters) at the design rows `x`.

    **Arguments:** `base`, `ranges`, `x` (an (n, D) array of varied values), `quantity` (of
    `QUANTITIES`), `lambda_plus`/`path` for equilibrium outputs; `chunk` rows per jitted call.

    **Returns:** `(values (n,), grads (n, D), ok (n,))` NumPy arrays.
    """
    kind = QUANTITIES[quantity][0]
    static = (base.formulation, default_numerics(kind))
    pmat = packed_rows(base, ranges, x, lambda_plus)
    columns = tuple(VARIABLES.index(r.name) for r in ranges)
    values, grads, oks = [], [], []
    with tqdm(total=pmat.shape[0], unit="set", desc=f"d{quantity}/dx", file=sys.stderr,
              disable=not progress, mininterval=0.5, dynamic_ncols=True) as bar:
        for start in range(0, pmat.shape[0], chunk):
            rows = pmat[start:start + chunk]
            k = rows.shape[0]
            padded = np.concatenate([rows, np.repeat(rows[-1:], chunk - k, axis=0)])
            v, g, ok = _gradients(padded, columns, quantity, static, path)
            values.append(np.asarray(v)[:k])
            grads.append(np.asarray(g)[:k])
            oks.append(np.asarray(ok)[:k])
            bar.update(k)
    return np.concatenate(values), np.concatenate(grads), np.concatenate(oks)


@dataclasses.dataclass(frozen=True)
class SensitivityResult:
    """Sobol' indices, DGSM and elasticities of one quantity over a box of parameters.

    **Fields:** `quantity`; `ranges` (the box); `samples` (base points N) and `evaluations`
    (N(D+2)); `dgsm_samples` (M); `seed`; `lambda_plus` and `path` (equilibrium outputs);
    per varied name (dicts keyed by name): `S1`, `S1_conf`, `ST`, `ST_conf` (95 % half-widths),
    `dgsm` ($\\nu_i$), `dgsm_conf`, `dgsm_bound` ($\\ge S_{T,i}$), `derivative`
    ($\\partial Q/\\partial x_i$ at the centre) and `elasticity` ($\\partial Q/\\partial\\log x_i
    = c_i\\,\\partial Q/\\partial x_i$ there); `centre` and `value_at_centre`;
    `mean`, `variance` of Q over the design; `seconds`; `cases`, the configurations met over
    the box (equilibrium outputs only: Q jumps between them).
    """

    quantity: str
    ranges: tuple
    samples: int
    evaluations: int
    dgsm_samples: int
    seed: int
    lambda_plus: float | None
    path: str
    S1: dict
    S1_conf: dict
    ST: dict
    ST_conf: dict
    dgsm: dict
    dgsm_conf: dict
    dgsm_bound: dict
    derivative: dict
    elasticity: dict
    centre: dict
    value_at_centre: float
    mean: float
    variance: float
    seconds: float
    cases: tuple = ()

    def to_dict(self) -> dict:
        """JSON-ready: `indices.NAME.{S1, S1_conf, ST, ST_conf, dgsm, dgsm_conf, dgsm_bound,
        elasticity}`, the ranges, sample counts, the centre and the summary lines."""
        names = [r.name for r in self.ranges]
        keys = ("S1", "S1_conf", "ST", "ST_conf", "dgsm", "dgsm_conf", "dgsm_bound", "derivative",
                "elasticity")
        return {
            "quantity": self.quantity,
            "lambda_plus": self.lambda_plus,
            "path": self.path,
            "ranges": {r.name: [r.lo, r.hi] for r in self.ranges},
            "samples": self.samples,
            "evaluations": self.evaluations,
            "dgsm_samples": self.dgsm_samples,
            "seed": self.seed,
            "indices": {n: {k: float(getattr(self, k)[n]) for k in keys} for n in names},
            "centre": dict(self.centre),
            "value_at_centre": self.value_at_centre,
            "mean": self.mean,
            "variance": self.variance,
            "seconds": self.seconds,
            "cases": [CASE_NAMES[c] for c in self.cases],
            "summary": self.summary(),
        }

    def summary(self) -> list[str]:
        """Plain-words lines: which measure says what, over which ranges."""
        names = [r.name for r in self.ranges]
        sym = {n: SYMBOLS[n] for n in names}
        at = f" at λ0⁺ = {self.lambda_plus:g}" if self.lambda_plus is not None else ""
        box = ", ".join(f"{sym[r.name]} ∈ [{r.lo:g}, {r.hi:g}]" for r in self.ranges)
        lines = [f"{self.quantity}{at} over {box} (uniform; other parameters fixed):"]
        by_effect = sorted(self._steps(), key=lambda t: -abs(self.derivative[t[0]] * t[1]))
        for n, step, what in by_effect:
            delta = self.derivative[n] * step
            effect = _EFFECTS[self.quantity].format(
                dir="higher" if delta >= 0 else "lower", size=f"{abs(delta):.3g}", at=at)
            lines.append(f"  {what} {effect} (local, at the centre of the ranges).")
        rank = sorted(names, key=lambda n: -self.ST[n])
        lines.append(
            "  Share of the variance over these ranges (Sobol'): "
            + "; ".join(f"{sym[n]} {100 * self.S1[n]:.0f} % alone, {100 * self.ST[n]:.0f} % "
                        f"with interactions" for n in rank) + ".")
        local = [t[0] for t in by_effect]
        if local[0] != rank[0]:
            lines.append(
                f"  The measures disagree on the leader: {sym[local[0]]} has the largest "
                f"local effect per 10 % change, {sym[rank[0]]} explains most of the variance — "
                "the Sobol' indices weigh each parameter by how far it is varied, the "
                "elasticities do not.")
        lines.append("  DGSM bound on ST (∝ mean squared derivative × range², exact gradients): "
                     + ", ".join(f"{sym[n]} {self.dgsm_bound[n]:.2g}" for n in rank)
                     + (" (a bound above 1 rules nothing out)"
                        if any(self.dgsm_bound[n] > 1 for n in names) else "") + ".")
        if len(self.cases) > 1:
            lines.append(
                f"  The wall is in cases {', '.join(CASE_NAMES[c] for c in self.cases)} over the "
                f"box and {self.quantity} jumps between them: the DGSM bound assumes a "
                "differentiable quantity and does not hold across those jumps.")
        return lines

    def _steps(self):
        """(name, step, words) of the local changes the summary speaks of: 10 % of the
        centre value, or 10 % of the range where the centre is 0."""
        for r in self.ranges:
            c, s = self.centre[r.name], SYMBOLS[r.name]
            if c != 0:
                yield r.name, 0.1 * c, f"a 10 % larger {s} ({c * 1.1:.4g} instead of {c:.4g})"
            else:
                step = 0.1 * (r.hi - r.lo)
                yield r.name, step, f"a {s} larger by {step:.3g} (10 % of its range)"

    def plot(self, path: str | None = None):
        """Bar chart of S1/ST with confidence intervals and the DGSM bound; **Returns:** the
        Figure (also written to `path` if given)."""
        from ..plots.sensitivity import plot_sensitivity

        return plot_sensitivity(self, path=path)


def _undefined_message(quantity, n_bad, n, example):
    return (f"{quantity} is undefined (failed or does not occur) for {n_bad} of {n} parameter "
            f"sets, e.g. {example}: narrow --vary so that it occurs everywhere")


def sensitivity(base: AntherParams, ranges, quantity: str, *, samples: int = 1024,
                seed: int = 0, dgsm_samples: int | None = None, lambda_plus: float | None = None,
                path: str = "dehydration", chunk: int | None = None,
                progress: bool = False) -> SensitivityResult:
    r"""Sobol' indices (SALib), DGSM (`jax.jacfwd`) and elasticities of `quantity`.

    **Arguments:**

    - `base`: the [`antherjax.AntherParams`][] the parameters not varied keep.
    - `ranges`: [`antherjax.analysis.design.Range`][]s, the uniform box, or their text
      `"NAME=LO:HI,…"` (parsed and checked by `parse_ranges`).
    - `quantity`: one of `QUANTITIES`.
    - `samples`: Saltelli base points N (a power of 2 keeps the Sobol' balance): N(D+2)
      evaluations.
    - `seed`: seeds the design (and, as seed + 1, the bootstrap of the confidence intervals).
    - `dgsm_samples`: base points M at which the gradient is taken (default N/8, at least 16).
    - `lambda_plus`, `path`: the hydration and path of the equilibrium outputs (required there).
    - `chunk`: rows per jitted batch of the Sobol' evaluations (default
      `antherjax.analysis.sweep.CHUNK`); `progress`: tqdm bars on stderr.

    **Returns:** a [`antherjax.analysis.sensitivity.SensitivityResult`][].

    **Raises:** [`antherjax.ParameterError`][] on bad input (before any work),
    [`antherjax.ConvergenceError`][] if the quantity is undefined somewhere in the box.
    """
    if quantity not in QUANTITIES:
        raise ParameterError(f"quantity must be one of {tuple(QUANTITIES)}, got {quantity!r}")
    if isinstance(ranges, str):
        ranges = parse_ranges(ranges, base)
    if not isinstance(samples, (int, np.integer)) or samples <= 0:
        raise ParameterError(f"samples must be a positive integer, got {samples!r}")
    kind = QUANTITIES[quantity][0]
    names = [r.name for r in ranges]
    lambda_plus = check_hydration(quantity, kind, ranges, lambda_plus)
    m = min(samples, max(16, samples // 8)) if dgsm_samples is None else int(dgsm_samples)
    if not 0 < m <= samples:
        raise ParameterError(f"dgsm_samples must be in 1..samples, got {dgsm_samples}")
    sample, analyze = require_salib()
    lam = 1.6 if lambda_plus is None else float(lambda_plus)
    t0 = time.perf_counter()
    problem = {"num_vars": len(ranges), "names": names,
               "bounds": [[r.lo, r.hi] for r in ranges]}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*power of 2.*")
        x = sample.sample(problem, samples, calc_second_order=False, seed=seed)
    pmat = packed_rows(base, ranges, x, lam)
    y = np.empty(x.shape[0])
    ok = np.zeros(x.shape[0], dtype=bool)
    cases = np.zeros(x.shape[0], dtype=np.int32)
    errors = [""] * x.shape[0]
    with tqdm(total=x.shape[0], unit="set", desc=quantity, file=sys.stderr,
              disable=not progress, mininterval=0.5, dynamic_ncols=True) as bar:
        for start, out in sweep_chunks(pmat, quantity=kind, formulation=base.formulation,
                                       path=path, chunk=chunk):
            k = len(out["error"])
            y[start:start + k] = out[QUANTITIES[quantity][1]]
            ok[start:start + k] = out["ok"]
            errors[start:start + k] = out["error"]
            if "case" in out:
                cases[start:start + k] = out["case"]
            bar.update(k)
    bad = ~ok | ~np.isfinite(y)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        example = ", ".join(f"{n}={v:.4g}" for n, v in zip(names, x[i]))
        why = errors[i] or "it does not occur there"
        raise ConvergenceError(_undefined_message(quantity, int(bad.sum()), y.size,
                                                  f"{example} ({why})"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        si = analyze.analyze(problem, y, calc_second_order=False, seed=seed + 1)
    variance = float(np.var(y))

    # DGSM at the first M base points (the A rows of Saltelli's design).
    base_rows = x[:: len(ranges) + 2][:m]
    _, g, g_ok = gradients(base, ranges, base_rows, quantity, lambda_plus=lam, path=path,
                           progress=progress)
    g = g[g_ok & np.all(np.isfinite(g), axis=1)]
    if g.shape[0] == 0:
        raise ConvergenceError(f"no gradient of {quantity} could be computed on the design")
    nu = np.mean(g**2, axis=0)
    nu_conf = 1.96 * np.std(g**2, axis=0, ddof=1) / math.sqrt(g.shape[0]) if g.shape[0] > 1 \
        else np.full(len(ranges), np.nan)
    widths = np.array([r.hi - r.lo for r in ranges])
    bound = nu * widths**2 / (math.pi**2 * variance) if variance > 0 else np.zeros_like(nu)

    # Elasticities at the centre of the box.
    centre = np.array([[r.centre for r in ranges]])
    v_c, g_c, ok_c = gradients(base, ranges, centre, quantity, lambda_plus=lam, path=path)
    if not bool(ok_c[0]):
        raise ConvergenceError(f"{quantity} did not converge at the centre of the ranges")
    elastic = centre[0] * g_c[0]

    def per_name(values):
        return {n: float(v) for n, v in zip(names, values)}

    return SensitivityResult(
        quantity=quantity, ranges=tuple(ranges), samples=int(samples),
        evaluations=int(x.shape[0]), dgsm_samples=int(g.shape[0]), seed=int(seed),
        lambda_plus=float(lam) if kind == "equilibrium" and "lambda_plus" not in names else None,
        path=path, S1=per_name(si["S1"]), S1_conf=per_name(si["S1_conf"]),
        ST=per_name(si["ST"]), ST_conf=per_name(si["ST_conf"]), dgsm=per_name(nu),
        dgsm_conf=per_name(nu_conf), dgsm_bound=per_name(bound), derivative=per_name(g_c[0]),
        elasticity=per_name(elastic),
        centre=per_name(centre[0]), value_at_centre=float(v_c[0]), mean=float(np.mean(y)),
        variance=variance, seconds=time.perf_counter() - t0,
        cases=tuple(int(c) for c in np.unique(cases) if c > 0),
    )
