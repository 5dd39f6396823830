"""Bar chart of a sensitivity study: Sobol' indices with confidence intervals, and DGSM."""

from __future__ import annotations

import numpy as np

from ..analysis.sensitivity import SYMBOLS
from .target import write


def plot_sensitivity(result, path: str | None = None, *, axes=None):
    r"""Draw the Sobol' indices $S_i$, $S_{T,i}$ (95 % intervals) and the DGSM bound.

    Left: first-order and total indices per parameter, with the bootstrap confidence
    intervals. Right: the DGSM bound $\nu_i(b_i - a_i)^2/(\pi^2\operatorname{Var}Q)$, an upper
    bound on $S_{T,i}$ for uniform inputs, from the exact gradients at fewer points.

    **Arguments:**

    - `result`: an [`antherjax.analysis.sensitivity.SensitivityResult`][] (or its `to_dict()`).
    - `path`: write the figure there (PNG, PDF, ... by the extension) if given.
    - `axes`: two matplotlib Axes to draw in (default a new 9 × 3.6 in figure).

    **Returns:** the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    data = result if isinstance(result, dict) else result.to_dict()
    names = list(data["indices"])
    idx = data["indices"]
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), gridspec_kw={"width_ratios": [2, 1]})
    else:
        fig = axes[0].figure
    pos = np.arange(len(names))
    labels = [SYMBOLS.get(n, n) for n in names]
    ax = axes[0]
    w = 0.38
    for offset, key, colour in ((-w / 2, "S1", "tab:blue"), (w / 2, "ST", "tab:orange")):
        ax.bar(pos + offset, [idx[n][key] for n in names], w, color=colour,
               yerr=[idx[n][key + "_conf"] for n in names], capsize=3,
               label={"S1": "first order $S_i$", "ST": "total $S_{T,i}$"}[key])
    ax.set_xticks(pos, labels)
    ax.set_ylabel("share of Var Q")
    ax.set_ylim(0, max(1.05, ax.get_ylim()[1]))
    ax.axhline(0, color="k", lw=0.6)
    ax.legend(frameon=False, fontsize=8)
    ranges = ", ".join(f"{SYMBOLS.get(n, n)}∈[{lo:g},{hi:g}]"
                       for n, (lo, hi) in data["ranges"].items())
    at = f" at λ0⁺={data['lambda_plus']:g}" if data.get("lambda_plus") is not None else ""
    ax.set_title(f"Sobol' indices of {data['quantity']}{at}\n{ranges}, N={data['samples']} "
                 f"({data['evaluations']} sets)", fontsize=9)
    ax = axes[1]
    ax.bar(pos, [idx[n]["dgsm_bound"] for n in names], 0.6, color="tab:green")
    ax.axhline(1.0, color="0.5", ls=":", lw=1)  # a bound above 1 says nothing more than ST ≤ 1
    ax.set_xticks(pos, labels)
    ax.set_title(f"DGSM bound on $S_{{T,i}}$\n(exact gradients, M={data['dgsm_samples']})",
                 fontsize=9)
    fig.tight_layout()
    write(fig, path)
    return fig
