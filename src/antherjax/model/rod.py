r"""The bilayer rod: constitutive closure, vector field and the free (unloaded) arc.

All functions take the packed parameter vector `p` of [`antherjax.AntherParams.to_vector`][]
(α, β, Φ, κ̃0, λ0⁻, x0, θ0, λ0⁺) so that solvers can differentiate with respect to all
of them at once.

Field equations (MODEL.md §2), with $N = (n_x, n_y)$ constant and $t = (\cos\theta, \sin\theta)$:

$$x' = \lambda\cos\theta,\quad y' = \lambda\sin\theta,\quad \theta' = \lambda\kappa,\quad
  m' = \lambda(n_x\sin\theta - n_y\cos\theta).$$
"""

from __future__ import annotations

import jax.numpy as jnp

ALPHA, BETA, PHI, KAPPA0, LAMBDA_MINUS, X0, THETA0, LAMBDA_PLUS = range(8)
N_PARAMS = 8


def clamp_angle(p):
    """Tangent angle at the locule base, θ(0) = π − θ0 (MODEL.md §1)."""
    return jnp.pi - p[THETA0]


def closure(p, tension, moment, formulation: str = "thin"):
    r"""Endothecial stretch λ and turning rate θ' from the tangential force and the moment.

    Thin bilayer (default; epidermal stretch $\lambda^+ = \lambda$):

    $$N\cdot t = \alpha(\lambda - \lambda_0^-) + \alpha\beta(\lambda - \lambda_0^+),\qquad
      m = \kappa - \tilde\kappa_0 + \Phi(\lambda - \lambda_0^+),\qquad \theta' = \lambda\kappa.$$

    Offset (variational; $\lambda^+ = \lambda + \varepsilon\theta'$, $\varepsilon = \Phi/(\alpha\beta)$):

    $$N\cdot t = \alpha(\lambda - \lambda_0^-) + \alpha\beta(\lambda^+ - \lambda_0^+),\qquad
      m = \theta' - \tilde\kappa_0 + \Phi(\lambda^+ - \lambda_0^+),$$

    a linear 2×2 system in $(\lambda, \theta')$ solved here in closed form.
    """
    alpha, beta, phi = p[ALPHA], p[BETA], p[PHI]
    kappa0, lam_minus, lam_plus = p[KAPPA0], p[LAMBDA_MINUS], p[LAMBDA_PLUS]
    rhs_t = tension + alpha * lam_minus + alpha * beta * lam_plus
    if formulation == "thin":
        lam = rhs_t / (alpha * (1.0 + beta))
        kappa = moment + kappa0 - phi * (lam - lam_plus)
        return lam, lam * kappa
    if formulation == "offset":
        eps = phi / (alpha * beta)
        a11 = alpha * (1.0 + beta)
        a22 = 1.0 + phi * eps
        rhs_m = moment + kappa0 + phi * lam_plus
        det = a11 * a22 - phi * phi
        lam = (rhs_t * a22 - phi * rhs_m) / det
        dtheta = (a11 * rhs_m - phi * rhs_t) / det
        return lam, dtheta
    raise ValueError(f"unknown formulation {formulation!r}")


def vector_field(s, state, args, formulation: str = "thin"):
    """Right-hand side d(x, y, θ, m)/ds, scaled by `scale` (case I's τ = s/s_c domain).

    `args = (p, nx, ny, scale)`.
    """
    del s
    p, nx, ny, scale = args
    _, _, theta, moment = state
    c, s_ = jnp.cos(theta), jnp.sin(theta)
    lam, dtheta = closure(p, nx * c + ny * s_, moment, formulation)
    return scale * jnp.stack([lam * c, lam * s_, dtheta, lam * (nx * s_ - ny * c)])


def free_state(p, formulation: str = "thin"):
    r"""Stretch $\lambda_f$ and turning rate $\theta'_f$ of the unloaded wall (N = 0, m = 0).

    Thin: $\lambda_f = (\lambda_0^- + \beta\lambda_0^+)/(1+\beta)$ and
    $\kappa_p = \tilde\kappa_0 + \Phi(\lambda_0^+ - \lambda_0^-)/(1+\beta)$, $\theta'_f = \lambda_f\kappa_p$.
    """
    return closure(p, jnp.zeros(()), jnp.zeros(()), formulation)


def arc(x_start, y_start, theta_start, lam, dtheta, s):
    r"""Closed-form circular arc: position and angle after reference length `s`.

    $$\theta(s) = \theta_a + \theta' s,\qquad
      x(s) = x_a + \lambda s\cos(\theta_a + \tfrac12\theta' s)\,\mathrm{sinc}(\tfrac12\theta' s),$$

    and likewise $y$ with $\sin$; written with sinc so that a straight wall ($\theta' = 0$)
    needs no special case and gradients stay finite there.
    """
    half = 0.5 * dtheta * s
    mid = theta_start + half
    chord = lam * s * jnp.sinc(half / jnp.pi)
    return x_start + chord * jnp.cos(mid), y_start + chord * jnp.sin(mid), theta_start + 2.0 * half


def free_arc_tip(p, formulation: str = "thin"):
    """(x, y, θ) at s = 1 of the whole wall as a free arc (case III)."""
    lam, dtheta = free_state(p, formulation)
    return arc(p[X0], jnp.zeros(()), clamp_angle(p), lam, dtheta, 1.0)


def arc_min_x(x_start, theta_start, lam, dtheta, length):
    """Smallest x reached by a circular arc (endpoints, or a leftmost point inside it)."""
    x_end, _, theta_end = arc(x_start, 0.0, theta_start, lam, dtheta, length)
    radius = lam / jnp.where(dtheta == 0.0, 1.0, dtheta)
    centre_x = x_start - radius * jnp.sin(theta_start)
    # Leftmost point: θ = 3π/2 (mod 2π) when turning anticlockwise, π/2 when clockwise.
    target = jnp.where(dtheta > 0, 1.5 * jnp.pi, 0.5 * jnp.pi)
    lo, hi = jnp.minimum(theta_start, theta_end), jnp.maximum(theta_start, theta_end)
    k = jnp.ceil((lo - target) / (2.0 * jnp.pi))
    passes = (target + 2.0 * jnp.pi * k <= hi) & (dtheta != 0.0)
    interior = jnp.where(passes, centre_x - jnp.abs(radius), jnp.inf)
    return jnp.minimum(jnp.minimum(x_start, x_end), interior)
