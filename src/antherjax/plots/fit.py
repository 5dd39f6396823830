"""Pictures of fits: a traced outline over its fitted wall (`FitResult.plot`)."""

from __future__ import annotations


def plot_fit(res, ax=None, *, title: str | None = None):
    """Data (dots) over the fitted wall, its mirror image and the symmetry line (µm).

    **Arguments:** `res`, an [`antherjax.FitResult`][]; `ax`, matplotlib Axes (a new figure if
    None); `title` (default: the fitted λ0⁺ with its error bar, the case and the misfit).

    **Returns:** the Axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(*res.wall_um.T, "-", color="C0", lw=2, label=f"fitted wall (case {res.case})")
    ax.plot(*res.mirror_wall_um.T, "-", color="C0", lw=1, alpha=0.35, label="mirror locule")
    ax.plot(*res.symmetry_um.T, "--", color="0.5", lw=1, label="symmetry line")
    ax.plot(*res.data_um.T, ".", color="C3", ms=4, label="traced outline")
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    if title is None:
        lam = res.values.get("lambda_plus", res.lambda_plus)
        se = res.stderr.get("lambda_plus")
        lam_txt = f"λ0⁺ = {lam:.4g}" + (f" ± {se:.2g}" if se is not None else "")
        title = f"{lam_txt}, case {res.case}, rms {res.rms_um:.2g} µm"
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    return ax
