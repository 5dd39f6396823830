"""Independent NumPy/SciPy peers of the antherjax solvers (no antherjax code is used).

Needs SciPy (the `dev` extra). Used by the tests and by `antherjax bench` as a reference
that shares no code with the JAX solvers.

Written directly from MODEL.md §2–3. Parameters are a plain dict with the keys
``alpha, beta, phi, kappa0, lambda_minus, x0, theta0`` (and optionally ``formulation``,
"thin" or "offset"); λ0⁺ is passed separately.

State along the wall: (x, y, θ, m) with the contact load N = (F, 0) (n_x = F, n_y = 0):

    x' = λ cos θ,  y' = λ sin θ,  θ' = λ κ,  m' = λ F sin θ.

Thin closure: λ = (F cos θ + αλ0⁻ + αβλ0⁺)/(α(1+β)),  κ = m + κ̃0 − Φ(λ − λ0⁺).
Offset closure: λ⁺ = λ + εθ', ε = Φ/(αβ), with
    F cos θ = α(λ − λ0⁻) + αβ(λ⁺ − λ0⁺),   m = θ' − κ̃0 + Φ(λ⁺ − λ0⁺).

Functions
---------
- ``shoot_case_ii``  : solve_ivp (DOP853) + fsolve, unknowns (m0, F).
- ``shoot_case_i``   : unknowns (m0, F, s_c), integrated on τ = s/s_c.
- ``bvp_case_ii``, ``bvp_case_i`` : scipy.integrate.solve_bvp with unknown parameters.
- ``elastica_case_ii`` : the α → ∞ limit (thin) in closed form with incomplete elliptic
  integrals.

Every solver returns a dict with ``m0, F, s_c, end`` (x, y, θ, m at s = 1 or s = s_c),
``y_symmetry``, ``residual`` (the boundary-condition residual vector) and ``success``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import fsolve
from scipy.special import ellipeinc, ellipkinc

WILD_TYPE = dict(
    alpha=1000.0,
    beta=0.2,
    phi=5.0,
    kappa0=0.0,
    lambda_minus=1.0,
    x0=1.0 / 3.0,
    theta0=2.0 * math.pi / 3.0,
    formulation="thin",
)

THREE_HALVES_PI = 1.5 * math.pi


def params(**overrides) -> dict:
    """Wild-type (Fig. 2) parameter dict with overrides."""
    d = dict(WILD_TYPE)
    d.update(overrides)
    return d


# ----------------------------------------------------------------------------- rod model
def free_wall(prm: dict, lam_plus: float):
    """(λ_f, κ_p) of the unloaded thin wall (MODEL.md §2)."""
    b, ph = prm["beta"], prm["phi"]
    lm, k0 = prm["lambda_minus"], prm["kappa0"]
    lam_f = (lm + b * lam_plus) / (1.0 + b)
    kappa_p = k0 + ph * (lam_plus - lm) / (1.0 + b)
    return lam_f, kappa_p


def _stretch_and_turning(prm: dict, lam_plus: float, tension, moment):
    """Stretch λ and turning rate θ' from N·t (`tension`) and m (`moment`); arrays allowed."""
    a, b, ph = prm["alpha"], prm["beta"], prm["phi"]
    lm, k0 = prm["lambda_minus"], prm["kappa0"]
    form = prm.get("formulation", "thin")
    if form == "thin":
        lam = (tension + a * lm + a * b * lam_plus) / (a * (1.0 + b))
        kappa = moment + k0 - ph * (lam - lam_plus)
        return lam, lam * kappa
    if form == "offset":
        eps = ph / (a * b)
        # [[a(1+b), a b eps], [ph, 1 + ph eps]] @ [λ, θ'] = [T + a lm + a b λ0+, m + k0 + ph λ0+]
        r1 = tension + a * lm + a * b * lam_plus
        r2 = moment + k0 + ph * lam_plus
        m11, m12 = a * (1.0 + b), a * b * eps
        m21, m22 = ph, 1.0 + ph * eps
        det = m11 * m22 - m12 * m21
        lam = (m22 * r1 - m12 * r2) / det
        dth = (m11 * r2 - m21 * r1) / det
        return lam, dth
    raise ValueError(f"unknown formulation {form!r}")


def rhs(prm: dict, lam_plus: float, force, state, scale=1.0):
    """d(x, y, θ, m)/ds (times `scale`); `state` may be (4,) or (4, n)."""
    _, _, th, mo = state
    c, s = np.cos(th), np.sin(th)
    lam, dth = _stretch_and_turning(prm, lam_plus, force * c, mo)
    return scale * np.array([lam * c, lam * s, dth, lam * force * s])


def clamp(prm: dict, m0: float):
    return np.array([prm["x0"], 0.0, math.pi - prm["theta0"], m0])


def integrate(prm, lam_plus, m0, force, scale=1.0, *, rtol=1e-10, atol=None, dense=False):
    """Integrate from the clamp over τ ∈ [0, 1] (s = scale·τ) with DOP853."""
    atol = rtol if atol is None else atol
    sol = solve_ivp(
        lambda t, y: rhs(prm, lam_plus, force, y, scale),
        (0.0, 1.0),
        clamp(prm, m0),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        dense_output=dense,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol


# ----------------------------------------------------------------------------- shooting
def _bc_ii(end):
    return np.array([end[0], end[3]])


def _bc_i(end):
    return np.array([end[0], end[2] - THREE_HALVES_PI, end[3]])


def shoot_case_ii(prm: dict, lam_plus: float, guess, rtol: float = 1e-10, xtol: float = 1e-13):
    """Case II by shooting: unknowns (m0, F); x(1) = 0, m(1) = 0."""

    def resid(u):
        return _bc_ii(integrate(prm, lam_plus, u[0], u[1], rtol=rtol).y[:, -1])

    u, info, ier, msg = fsolve(resid, np.asarray(guess, float), xtol=xtol, full_output=True)
    end = integrate(prm, lam_plus, u[0], u[1], rtol=rtol).y[:, -1]
    res = _bc_ii(end)
    return dict(
        m0=float(u[0]), F=float(u[1]), s_c=1.0, end=end, y_symmetry=float(end[1]),
        residual=res, success=bool(ier == 1), nfev=int(info["nfev"]), message=msg,
    )


def shoot_case_i(prm: dict, lam_plus: float, guess, rtol: float = 1e-10, xtol: float = 1e-13):
    """Case I by shooting on τ = s/s_c: unknowns (m0, F, s_c); x, θ − 3π/2, m vanish at s_c."""

    def resid(u):
        return _bc_i(integrate(prm, lam_plus, u[0], u[1], u[2], rtol=rtol).y[:, -1])

    u, info, ier, msg = fsolve(resid, np.asarray(guess, float), xtol=xtol, full_output=True)
    end = integrate(prm, lam_plus, u[0], u[1], u[2], rtol=rtol).y[:, -1]
    res = _bc_i(end)
    return dict(
        m0=float(u[0]), F=float(u[1]), s_c=float(u[2]), end=end, y_symmetry=float(end[1]),
        residual=res, success=bool(ier == 1), nfev=int(info["nfev"]), message=msg,
    )


# ----------------------------------------------------------------------------- solve_bvp
def _arc_guess(prm, lam_plus, m0, theta_end, s_mesh, length=1.0):
    """Crude initial profile: θ linear from the clamp to `theta_end`, m linear from m0 to 0,
    x, y from the free stretch (nothing taken from a shooting solution)."""
    lam_f, _ = free_wall(prm, lam_plus)
    th0 = math.pi - prm["theta0"]
    th = th0 + (theta_end - th0) * s_mesh
    rate = (theta_end - th0) / length
    # x, y of that constant-curvature arc in closed form.
    x = prm["x0"] + lam_f * (np.sin(th) - math.sin(th0)) / rate
    y = -lam_f * (np.cos(th) - math.cos(th0)) / rate
    mo = m0 * (1.0 - s_mesh)
    return np.vstack([x, y, th, mo])


def bvp_case_ii(prm: dict, lam_plus: float, guess, tol: float = 1e-8, theta_end_guess=None,
                n_mesh: int = 41, max_nodes: int = 100000):
    """Case II with solve_bvp: states (x, y, θ, m), unknown parameter F.

    BCs: x(0) = x0, y(0) = 0, θ(0) = π − θ0, x(1) = 0, m(1) = 0 (5 = 4 states + 1 parameter).
    """
    m0g, fg = float(guess[0]), float(guess[1])
    s = np.linspace(0.0, 1.0, n_mesh)
    th_end = math.pi if theta_end_guess is None else theta_end_guess
    y0 = _arc_guess(prm, lam_plus, m0g, th_end, s)
    c = clamp(prm, 0.0)

    def fun(t, y, p):
        return rhs(prm, lam_plus, p[0], y)

    def bc(ya, yb, p):
        return np.array([ya[0] - c[0], ya[1], ya[2] - c[2], yb[0], yb[3]])

    sol = solve_bvp(fun, bc, s, y0, p=np.array([fg]), tol=tol, max_nodes=max_nodes)
    end = sol.y[:, -1]
    return dict(
        m0=float(sol.y[3, 0]), F=float(sol.p[0]), s_c=1.0, end=end, y_symmetry=float(end[1]),
        residual=_bc_ii(end), success=bool(sol.status == 0), sol=sol, message=sol.message,
        rms_residual=float(np.max(sol.rms_residuals)),
    )


def bvp_case_i(prm: dict, lam_plus: float, guess, tol: float = 1e-8, n_mesh: int = 41,
               max_nodes: int = 100000):
    """Case I with solve_bvp on τ = s/s_c: unknown parameters (F, s_c).

    BCs: 3 clamp conditions, x = 0, θ = 3π/2, m = 0 at τ = 1 (6 = 4 states + 2 parameters).
    """
    m0g, fg, scg = (float(g) for g in guess)
    tau = np.linspace(0.0, 1.0, n_mesh)
    y0 = _arc_guess(prm, lam_plus, m0g, THREE_HALVES_PI, tau, length=scg)
    c = clamp(prm, 0.0)

    def fun(t, y, p):
        return rhs(prm, lam_plus, p[0], y, scale=p[1])

    def bc(ya, yb, p):
        return np.array([ya[0] - c[0], ya[1], ya[2] - c[2], yb[0], yb[2] - THREE_HALVES_PI,
                         yb[3]])

    sol = solve_bvp(fun, bc, tau, y0, p=np.array([fg, scg]), tol=tol, max_nodes=max_nodes)
    end = sol.y[:, -1]
    return dict(
        m0=float(sol.y[3, 0]), F=float(sol.p[0]), s_c=float(sol.p[1]), end=end,
        y_symmetry=float(end[1]), residual=_bc_i(end), success=bool(sol.status == 0), sol=sol,
        message=sol.message, rms_residual=float(np.max(sol.rms_residuals)),
    )


# ----------------------------------------------------------------------------- elastica
def ellip_f(phi, m):
    """Incomplete elliptic integral of the first kind F(φ | m), also for m > 1.

    scipy's ``ellipkinc`` returns NaN for m > 1; there the reciprocal-modulus transformation
    (k = √m, sin β = k sin φ, valid while |k sin φ| ≤ 1) gives F(φ | m) = F(β | 1/m)/k.
    """
    if m <= 1.0:
        return ellipkinc(phi, m)
    k = math.sqrt(m)
    return ellipkinc(np.arcsin(k * np.sin(phi)), 1.0 / m) / k


def ellip_e(phi, m):
    """Incomplete elliptic integral of the second kind E(φ | m), also for m > 1:
    E(φ | m) = k E(β | 1/m) + (1 − m)/k · F(β | 1/m) with k = √m, sin β = k sin φ."""
    if m <= 1.0:
        return ellipeinc(phi, m)
    k = math.sqrt(m)
    beta = np.arcsin(k * np.sin(phi))
    return k * ellipeinc(beta, 1.0 / m) + (1.0 - m) / k * ellipkinc(beta, 1.0 / m)


def _elastica_integrals(theta_a, theta_b, c, energy):
    r"""∫ dθ/θ' and ∫ cos θ dθ/θ' over [θ_a, θ_b] for θ' = √(2(E − c cos θ)) > 0.

    With ψ = θ − π, u = ψ/2: E − c cos θ = (E + c)(1 − k² sin² u), k² = 2c/(E + c), so

        ∫ dθ/θ'       = 2/√(2(E+c)) · [F(u, k²)]
        ∫ cos θ dθ/θ' = 2/√(2(E+c)) · [(2/k² − 1) F(u, k²) − (2/k²) E(u, k²)]

    using cos θ = 2 sin² u − 1 and sin² u = (1 − Δ²)/k², Δ² = 1 − k² sin² u.
    """
    ua, ub = 0.5 * (theta_a - math.pi), 0.5 * (theta_b - math.pi)
    k2 = 2.0 * c / (energy + c)
    pref = 2.0 / math.sqrt(2.0 * (energy + c))
    # k² > 1 happens (wild type at λ0⁺ = 1.6: k² ≈ 1.08, E < c): θ' would vanish at
    # cos θ = E/c, outside the wall's range of θ, so the integrands stay real there.
    f_inc = ellip_f(ub, k2) - ellip_f(ua, k2)
    e_inc = ellip_e(ub, k2) - ellip_e(ua, k2)
    length = pref * f_inc
    cos_int = pref * ((2.0 / k2 - 1.0) * f_inc - (2.0 / k2) * e_inc)
    return length, cos_int


def elastica_case_ii(prm: dict, lam_plus: float, guess=None, xtol: float = 1e-14):
    r"""Case II in the α → ∞ limit of the thin formulation, in closed form.

    The stretch is the constant λ_f, θ' = λ_f(m + κ_p) and θ'' = λ_f² F sin θ, whose first
    integral is ½θ'² + c cos θ = E (c = λ_f² F). m(1) = 0 gives θ'(1) = λ_f κ_p, hence
    E = ½(λ_f κ_p)² + c cos θ(1). The unknowns (θ(1), F) solve

        ∫_{θ(0)}^{θ(1)} dθ/θ' = 1,      λ_f ∫ cos θ dθ/θ' = x(1) − x0 = −x0,

    assuming θ' > 0 along the whole wall (true for the wild type at λ0⁺ = 1.6).
    Returns m0 = θ'(0)/λ_f − κ_p, F, θ(1) and y(1): since θ'' = c sin θ,
    ∫ sin θ ds = (θ'(1) − θ'(0))/c, so y(1) = λ_f (θ'(1) − θ'(0))/c.
    """
    lam_f, kappa_p = free_wall(prm, lam_plus)
    th_a = math.pi - prm["theta0"]
    x0 = prm["x0"]
    dth1 = lam_f * kappa_p

    def parts(u):
        th_b, force = u
        c = lam_f**2 * force
        energy = 0.5 * dth1**2 + c * math.cos(th_b)
        return c, energy

    def resid(u):
        th_b, _ = u
        c, energy = parts(u)
        length, cos_int = _elastica_integrals(th_a, th_b, c, energy)
        return np.array([length - 1.0, lam_f * cos_int + x0])

    if guess is None:
        guess = (math.pi, 1.5)
    u, info, ier, msg = fsolve(resid, np.asarray(guess, float), xtol=xtol, full_output=True)
    th_b, force = float(u[0]), float(u[1])
    c, energy = parts(u)
    dth0 = math.sqrt(2.0 * (energy - c * math.cos(th_a)))
    # θ'' = c sin θ  ⇒  ∫_0^1 sin θ ds = (θ'(1) − θ'(0))/c, and y' = λ_f sin θ.
    y1 = lam_f * (dth1 - dth0) / c
    return dict(
        m0=dth0 / lam_f - kappa_p, F=force, theta1=th_b, y_symmetry=y1,
        residual=resid(u), success=bool(ier == 1), message=msg,
    )


# ----------------------------------------------------------------------------- checks
def bc_residual(prm, lam_plus, m0, force, rtol=1e-13):
    """max(|x(1)|, |m(1)|) after re-integrating (m0, F) tightly (case II)."""
    end = integrate(prm, lam_plus, m0, force, rtol=rtol, atol=rtol).y[:, -1]
    return float(max(abs(end[0]), abs(end[3])))
