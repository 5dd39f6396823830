"""Corner plot of a [`antherjax.Posterior`][] (plain matplotlib): histograms of each free
parameter on the diagonal, the pairs' draws below it, and the point fit's Laplace
approximation (normal density, 1σ and 2σ ellipses) over them, every panel framed on the
draws (the title says when the Laplace approximation reaches beyond that frame). Draws reached
by a divergent transition are marked (orange ×), all of them: where they gather is where the
sampler could not follow the posterior."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from .target import write

LABELS = {"lambda_plus": "λ0⁺", "phi": "Φ", "beta": "β", "alpha": "α", "lambda_minus": "λ0⁻",
          "kappa0": "κ̃0", "x0": "x0", "theta0": "θ0"}


def _laplace(post):
    """(mean, covariance) of the point fit over `post.names`, or None without error bars."""
    vals, ses = zip(*(post.laplace.get(n, (None, None)) for n in post.names))
    if any(v is None for v in vals) or any(s is None for s in ses):
        return None
    cov = np.asarray(getattr(post.fit, "covariance", np.diag(np.square(ses))), dtype=float)
    if cov.shape != (len(vals), len(vals)) or not np.all(np.isfinite(cov)):
        cov = np.diag(np.square(ses))
    return np.asarray(vals, dtype=float), cov


def plot_corner(post, *, fig=None, path=None, bins: int = 40, max_points: int = 4000):
    """Corner plot of `post`; returns the Figure (written to `path` if given)."""
    names = post.names
    k = len(names)
    if fig is None:
        fig = plt.figure(figsize=(2.6 * k + 1.0, 2.6 * k + 1.0))
    axes = fig.subplots(k, k, squeeze=False)
    lap = _laplace(post)
    rng = np.random.default_rng(0)
    flat = {n: np.asarray(post.samples[n]).ravel() for n in names}
    div = (np.zeros(len(flat[names[0]]), bool) if post.divergent is None
           else np.asarray(post.divergent, bool).ravel())
    total = len(flat[names[0]])
    pick = rng.choice(total, size=min(total, max_points), replace=False)
    # Every panel is framed on the draws: on a ridge the point fit's Laplace error bars can be
    # 10x the posterior's, and autoscaling to its ellipse hid the draws in a few pixels.
    limits = {}
    for n in names:
        lo, hi = float(np.min(flat[n])), float(np.max(flat[n]))
        pad = 0.08 * (hi - lo) if hi > lo else 0.05 * max(abs(lo), 1e-12)
        limits[n] = (lo - pad, hi + pad)
    wider = lap is not None and any(
        lap[0][i] - 2 * np.sqrt(lap[1][i, i]) < limits[n][0]
        or lap[0][i] + 2 * np.sqrt(lap[1][i, i]) > limits[n][1] for i, n in enumerate(names))
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            ax = axes[i, j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                ax.hist(flat[a], bins=bins, density=True, color="0.6", label="posterior")
                if lap is not None:
                    m, s = lap[0][i], np.sqrt(lap[1][i, i])
                    x = np.linspace(*limits[a], 200)
                    ax.plot(x, np.exp(-0.5 * ((x - m) / s) ** 2) / (s * np.sqrt(2 * np.pi)),
                            color="C3", lw=1.2, label="point fit (Laplace)")
                q = post.summary[a]
                for v in (q["q05"], q["q50"], q["q95"]):
                    ax.axvline(v, color="k", lw=0.6, ls=":")
                ax.set_yticks([])
                ax.set_title(f"{LABELS.get(a, a)} = {q['q50']:.4g}"
                             f" (+{q['q95'] - q['q50']:.2g}/−{q['q50'] - q['q05']:.2g})",
                             fontsize=9)
                if i == 0 and k > 1:
                    ax.legend(fontsize=7, loc="upper right", frameon=False)
            else:
                ax.plot(flat[b][pick], flat[a][pick], ".", ms=1.5, color="0.35", alpha=0.4)
                if div.any():
                    ax.plot(flat[b][div], flat[a][div], "x", ms=3, mew=0.7, color="C1",
                            label="divergent")
                if lap is not None:
                    m = lap[0][[j, i]]
                    c = lap[1][np.ix_([j, i], [j, i])]
                    w, v = np.linalg.eigh(c)
                    t = np.linspace(0, 2 * np.pi, 200)
                    circle = np.stack([np.cos(t), np.sin(t)])
                    for r in (1.0, 2.0):
                        e = v @ (np.sqrt(np.maximum(w, 0))[:, None] * circle * r)
                        ax.plot(m[0] + e[0], m[1] + e[1], color="C3", lw=1.0)
                ax.set_ylim(*limits[a])
            ax.set_xlim(*limits[b])
            if i == k - 1:
                ax.set_xlabel(LABELS.get(b, b))
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(LABELS.get(a, a))
            elif j > 0:
                ax.set_yticklabels([])
    fig.suptitle(f"Posterior, case {post.case}: {post.chains} chains × {post.draws} draws, "
                 f"{post.divergences} divergences" + (" (orange ×)" if div.any() else "")
                 + ("" if lap is None else " (red: point fit ± 1σ, 2σ"
                    + ("; it reaches beyond the frame" if wider else "") + ")"), fontsize=10)
    write(fig, path)
    return fig
