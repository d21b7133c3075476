r"""Reference solver C: transient swelling of a neutral gel — bonded film and long cylinder.

numpy/scipy only, and on purpose *independent* of the rest of ngsgel (no import of
:mod:`ngsgel.material`, :mod:`ngsgel.equilibrium` or of the other reference solvers): the
neutral-gel constitutive law is written out below, so that this module checks the
finite-element code and the material module at the same time.

Model (dimensionless: lengths / dry size L0, time / (L0²/D1), energies / kT, C·Ω)
-------------------------------------------------------------------------------------
Free energy per dry volume W = (NΩ/2)(I1 − 3 − 2 ln J) + (J − 1) ln(1 − 1/J) + χ(1 − 1/J),
incompressible constituents J = det F = 1 + C1.  With the osmotic pressure Π (the multiplier
of J = 1 + C1):

    μ  = f(J) + Π,         f(J) = ln(1 − 1/J) + 1/J + χ/J²,   f'(J) = 1/(J²(J−1)) − 2χ/J³
    P  = NΩ (F − F⁻ᵀ) − Π J F⁻ᵀ;   for F = diag(λ_i):  P_ii = NΩ(λ_i − 1/λ_i) − Π J/λ_i
    J1 = −M Grad μ,   ∂C1/∂t + Div J1 = 0,   Div P = 0 (quasi-static)

and the three mobility laws (the component along the diffusion direction n, λ_n the stretch
along it): "current"   M_nn = C1/λ_n²  (M = C1 Cg⁻¹, j = −c1 grad μ),
           "constant"  M_nn = J/λ_n²   (M = J Cg⁻¹,  j = −grad μ),
           "reference" M_nn = C1       (M = C1 I).

(a) film :func:`solve_film` — F = diag(λf, λf, λ3(Z, t)) on 0 < Z < 1, Z = 0 bonded and
    impermeable, Z = 1 traction free at μ = μ̄.  Div P = 0 and P_33(1) = 0 give P_33 ≡ 0, so
    Π = NΩ(λ3² − 1)/J and μ = m(λ3) := f(λf² λ3) + NΩ(λ3² − 1)/(λf² λ3) locally:

        λf² ∂λ3/∂t = ∂/∂Z ( M(λ3) ∂m(λ3)/∂Z ),   m(λ3(1, t)) = μ̄,   M ∂m/∂Z = 0 at Z = 0.

    H(t) = ∫ λ3 dZ, V/V_dry = λf² H.
(b) long cylinder :func:`solve_long_cylinder` — F = diag(λr(R,t), λθ(R,t), λz(t)), dry
    radius 1, λr = ∂r/∂R, λθ = r/R, J = λr λθ λz:

        d(R P_rr)/dR = P_θθ,   P_rr(1) = 0,   ∫0^1 P_zz R dR = 0,
        ∂J/∂t = (1/R) ∂/∂R ( R M_rr ∂μ/∂R ),   μ(1, t) = μ̄,   r(0) = 0.

    a(t) = r(1, t), λz(t), V/V_dry = ∫0^1 J 2R dR.
The initial state is the homogeneous equilibrium with μ_before (film: m(λ3) = μ_before at the
given λf; cylinder: isotropic free swelling, f(λ³) + NΩ(1/λ − 1/λ³) = μ_before); at t = 0+
the bath becomes μ_after.

Discretisation (method of lines, cell-centred finite volumes in the dry coordinate)
-----------------------------------------------------------------------------------
* Grid (:func:`graded_nodes`): a fixed smooth map of a uniform ξ grid, uniform cells on the
  inner/bottom ``1 − fraction`` of ξ, then cell sizes shrinking geometrically toward the
  permeable face, ``grading`` = largest/smallest cell.  Doubling n halves every cell.
* Unknowns: the solvent content of each cell (λ3_i for the film, J_i for the cylinder) —
  the conserved quantity — plus the time-integrated influx Q(t).  The mechanics is
  eliminated exactly at every right-hand-side evaluation, so the semi-discrete system is an
  ODE (a DAE of index 1 with its algebraic part solved inside the RHS):
  - film: μ_i = m(λ3_i) in closed form;
  - cylinder: given J_i and λz the node radii follow from the cell volumes,
    r_{i+1}² = r_i² + J_i (R_{i+1}² − R_i²)/λz (so C1 = J − 1 holds exactly per cell);
    λr_i = J_i/(λz λθ_i), λθ_i = (r_i + r_{i+1})/(R_i + R_{i+1}).  The radial equilibrium is
    the stationarity of Σ_i A_i [W_el(F_i) − Π_i(det F_i − J_i)] in the node radii
    (A_i = (R_{i+1}² − R_i²)/2): at node j,
        Rc_{j−1} P_rr,j−1 + ΔR_{j−1}/2 P_θθ,j−1 − Rc_j P_rr,j + ΔR_j/2 P_θθ,j = 0,
    at the outer node only the cell inside it (traction free) — a finite-volume form of
    d(R P_rr)/dR = P_θθ.  It is linear and upper bidiagonal in the cell multipliers Π_i and
    is solved from the surface inwards.  Its stationarity in λz is the discrete zero axial
    force Σ_i A_i P_zz,i = 0, a scalar equation for λz; since r ∝ λz^(−1/2) at fixed J it
    is a cubic in 1/λz whose coefficients come from two λz-independent bidiagonal solves
    (:meth:`CylinderProblem.scaled_mechanics`), solved by Newton to round-off;
    μ_i = f(J_i) + Π_i.
* Fluxes: interior faces −M̄ (μ_{i+1} − μ_i)/(centre distance), M̄ the arithmetic mean of the
  two cells' mobilities, μ differences evaluated without cancellation
  (:func:`mixing_potential_difference`: the round-off of μ itself, ~1e-17, divided by the
  ~1e-6 surface cells would otherwise stall the Newton iteration at tight tolerances); the
  permeable face uses the half-cell distance to μ̄ and the mean of the last cell's mobility
  and the surface state's: the surface state is at μ̄ and stress free, i.e. the film
  equilibrium with μ̄ (film) or, for the cylinder, the λr solving P_rr = 0, μ = μ̄ at the
  current λθ(1) = r_N and λz.  The impermeable face / the axis carry
  no flux.  The influx is an extra ODE component, so V(t) − V(0) = Q(t) holds to the
  solver's round-off (the scheme is conservative and Runge–Kutta methods keep linear
  invariants).
* The homogeneous equilibrium with μ̄ is an exact discrete steady state: the long-time limit
  is the equilibrium to round-off, whatever the mesh.
* Time: scipy ``solve_ivp`` (Radau IIA order 5 by default, or BDF), restarted at every
  output time so that the outputs are step end values (no dense-output interpolation),
  exact Jacobians: the film's tridiagonal one by complex step with a 3-colouring (sparse
  LU), the cylinder's dense one by complex step in (J_i, λz) at fixed λz plus the implicit
  derivative of λz(J) from the axial-force equation.

Measured (NΩ = 1e-3, χ = 0.4, μ̄: −0.01 → 0; grading 1e4, fraction 0.5): the observed order
is 2.000 in n for H, a, λz, V at every time of the transient (film n = 200 … 6400, cylinder
n = 100 … 1600); errors ≈ C/n² with C ≲ 2 (film H, absolute) and C ≲ 15 (cylinder V), e.g.
film n = 6400: ≤ 6e-8, cylinder n = 1600: ≤ 7e-6 in V, ≤ 8e-7 in a and λz.  Radau at rtol
1e-11 (film) / 1e-9 (cylinder) adds < 2e-11.  Richardson extrapolation of the two finest
meshes: :data:`REFERENCE_VALUES`.  Cost: the film ≈ 4000 steps, seconds; the cylinder's
dense LU ∝ n³ (n = 800: 2 min, n = 1600: 9 min).

Verified (tests/test_reference_swelling.py; the measured numbers are printed there):
long-time limits = homogeneous equilibria to 1e-10; second-order self-convergence in the
mesh and convergence in rtol; discrete volume conservation; the early-time film solution
against the Boltzmann similarity solution (solved independently by shooting); the small-
jump film against Terzaghi's series; the early-time cylinder against the film at
λf = λ(μ_before); zero net axial force at every output time; the ordering of the mobility
laws (reference > constant > current, since Cg⁻¹_nn = 1/λ_n² < 1 in a swollen gel and
J > C1).
"""
from dataclasses import dataclass, field
import math
import time as _time

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

MOBILITY_LAWS = ("current", "constant", "reference")
_EPS_CS = 1e-30          # complex-step size


# ----------------------------------------------------------------------------------------
# constitutive law of the neutral gel (written here on purpose, see the module docstring)
# ----------------------------------------------------------------------------------------
def mixing_potential(J, chi):
    """f(J) = ln(1 − 1/J) + 1/J + χ/J² = μ − Π of the neutral gel (complex-step safe)."""
    return np.log1p(-1.0 / J) + 1.0 / J + chi / (J * J)


def mixing_potential_difference(J1, J2, chi):
    """f(J1) − f(J2) without cancellation (relative accuracy in J1 − J2; complex-step safe):
    ln((J1 − 1)J2/(J1(J2 − 1))) = log1p((J1 − J2)/(J1(J2 − 1))),
    1/J1 − 1/J2 = (J2 − J1)/(J1 J2),  χ(1/J1² − 1/J2²) = χ(J2 − J1)(J2 + J1)/(J1 J2)²."""
    d = J1 - J2
    p = J1 * J2
    return np.log1p(d / (J1 * (J2 - 1.0))) - d / p - chi * d * (J1 + J2) / (p * p)


def mixing_potential_prime(J, chi):
    """f'(J) = 1/(J²(J − 1)) − 2χ/J³ (> 0 for χ < 1/2)."""
    return 1.0 / (J * J * (J - 1.0)) - 2.0 * chi / (J * J * J)


def mobility(law, J, lam):
    """M_nn of a mobility law for the direction of stretch ``lam`` (J = det F)."""
    if law == "current":
        return (J - 1.0) / (lam * lam)
    if law == "constant":
        return J / (lam * lam)
    if law == "reference":
        return J - 1.0
    raise ValueError(f"mobility_law must be one of {MOBILITY_LAWS}, got {law!r}")


def film_mu(N_Omega, chi, lambda_f, lambda3):
    """μ = m(λ3) of a stress-free (P_33 = 0) state at F = diag(λf, λf, λ3)."""
    J = lambda_f * lambda_f * lambda3
    return mixing_potential(J, chi) + N_Omega * (lambda3 * lambda3 - 1.0) / J


def film_mu_prime(N_Omega, chi, lambda_f, lambda3):
    """dm/dλ3 = λf² f'(J) + (NΩ/λf²)(1 + 1/λ3²)."""
    lf2 = lambda_f * lambda_f
    J = lf2 * lambda3
    return lf2 * mixing_potential_prime(J, chi) + N_Omega / lf2 * (1.0 + 1.0 / lambda3 ** 2)


def free_swelling_mu(N_Omega, chi, lam):
    """μ of the isotropic stress-free state F = λ I: f(λ³) + NΩ(1/λ − 1/λ³)."""
    return mixing_potential(lam ** 3, chi) + N_Omega * (1.0 / lam - 1.0 / lam ** 3)


def _solve_monotone(fun, dfun, lo, mu):
    """Root x > lo of the increasing fun(x) = mu (fun → −∞ at lo⁺): bracket, brentq, then
    Newton polishing to round-off."""
    hi = 2.0 * lo + 1.0
    while fun(hi) < mu:
        hi *= 2.0
        if hi > 1e12:
            raise ValueError("no equilibrium found")
    a = lo * (1.0 + 1e-15) + 1e-300
    while fun(a) > mu:
        a = lo + 0.5 * (a - lo)
    x = brentq(lambda s: fun(s) - mu, a, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps,
               maxiter=500)
    for _ in range(3):
        x = x - (fun(x) - mu) / dfun(x)
    return float(x)


def equilibrium_film(N_Omega, chi, lambda_f, mu):
    """λ3 of the homogeneous film equilibrium (P_33 = 0 at λ1 = λ2 = λf) with the bath μ."""
    return _solve_monotone(lambda s: film_mu(N_Omega, chi, lambda_f, s),
                           lambda s: film_mu_prime(N_Omega, chi, lambda_f, s),
                           1.0 / lambda_f ** 2, mu)


def equilibrium_free_swelling(N_Omega, chi, mu):
    """λ of isotropic free swelling (all P_ii = 0) with the bath μ."""
    def dfun(lam):
        J = lam ** 3
        return (3 * lam * lam * mixing_potential_prime(J, chi)
                + N_Omega * (-1.0 / lam ** 2 + 3.0 / lam ** 4))
    return _solve_monotone(lambda s: free_swelling_mu(N_Omega, chi, s), dfun, 1.0, mu)


# ----------------------------------------------------------------------------------------
# grid and time integration
# ----------------------------------------------------------------------------------------
def graded_nodes(n_cells, grading=1e4, fraction=0.5):
    """Nodes 0 = X_0 < … < X_n = 1, graded toward X = 1.

    Cell-size density h(ξ) ∝ exp(−a max(0, (ξ − 1 + f)/f)), a = ln(``grading``),
    f = ``fraction``: uniform cells for ξ < 1 − f, then sizes shrinking by the constant ratio
    grading^(1/(f n)) per cell; largest/smallest cell = ``grading``.  X(ξ) in closed form.
    """
    n = int(n_cells)
    if n < 3 or n != n_cells:
        raise ValueError(f"n_cells must be an integer >= 3, got {n_cells!r}")
    if not grading >= 1.0:
        raise ValueError(f"grading must be >= 1, got {grading!r}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    xi = np.linspace(0.0, 1.0, n + 1)
    a, f = np.log(grading), fraction
    if a < 1e-14:
        return xi
    s = np.maximum(0.0, xi - (1.0 - f))
    I = np.minimum(xi, 1.0 - f) + f / a * (-np.expm1(-a * s / f))
    X = I / ((1.0 - f) + f / a * (-np.expm1(-a)))
    X[0], X[-1] = 0.0, 1.0
    return X


@dataclass
class Stats:
    """Integrator statistics (summed over the output segments)."""
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    steps: int = 0
    wall_time: float = 0.0


def _integrate(fun, jac, y0, t_out, rtol, atol, method):
    """y at the sorted times ``t_out`` (t_out[0] may be 0); one solve_ivp per segment."""
    wall = _time.perf_counter()
    stats = Stats()
    ys, t_prev, y, h = [], 0.0, np.array(y0, float), None
    for t in t_out:
        if t > t_prev:
            seg = t - t_prev
            kw = {} if h is None else {"first_step": min(h, seg)}
            sol = solve_ivp(fun, (t_prev, t), y, method=method, jac=jac, rtol=rtol,
                            atol=atol, **kw)
            if not sol.success:
                raise RuntimeError(f"solve_ivp failed on [{t_prev:g}, {t:g}]: {sol.message}")
            y = sol.y[:, -1].copy()
            steps = np.diff(sol.t)
            h = float(np.max(steps[-2:])) if steps.size else h
            stats.nfev += sol.nfev
            stats.njev += sol.njev
            stats.nlu += sol.nlu
            stats.steps += steps.size
            t_prev = t
        ys.append(y.copy())
    stats.wall_time = _time.perf_counter() - wall
    return np.array(ys), stats


def _times(t_out, t_end):
    if t_out is None:
        t_out = np.concatenate([[0.0], np.logspace(-4, 6, 41)])
    t_out = np.sort(np.atleast_1d(np.asarray(t_out, float)))
    if t_out.size == 0 or t_out[0] < 0.0:
        raise ValueError("t_out must be non-empty and >= 0")
    if t_end is not None and t_end > t_out[-1]:
        t_all = np.append(t_out, float(t_end))
    else:
        t_all = t_out
    return t_out, t_all


# ----------------------------------------------------------------------------------------
# (a) the bonded film
# ----------------------------------------------------------------------------------------
class FilmProblem:
    """Semi-discrete film: y = (λ3_0 … λ3_{n−1}, Q), Q = ∫ influx dt per dry area."""

    def __init__(self, N_Omega, chi, lambda_f, mu_after, mobility_law, nodes):
        mobility(mobility_law, 2.0, 1.0)                  # validates the law
        self.NO, self.chi, self.lf = float(N_Omega), float(chi), float(lambda_f)
        self.lf2 = self.lf ** 2
        self.law, self.mu_b = mobility_law, float(mu_after)
        Z = np.asarray(nodes, float)
        self.Z, self.h = Z, np.diff(Z)
        Zc = 0.5 * (Z[1:] + Z[:-1])
        self.d, self.db = np.diff(Zc), 1.0 - Zc[-1]
        self.n = self.h.size
        self.l3_b = equilibrium_film(self.NO, self.chi, self.lf, self.mu_b)
        self.M_b = mobility(self.law, self.lf2 * self.l3_b, self.l3_b)

    def rhs(self, t, y):
        y = np.asarray(y)
        col = (slice(None),) + (None,) * (y.ndim - 1)
        l3 = y[:-1]
        J = self.lf2 * l3
        M = mobility(self.law, J, l3)
        dmu = self.mu_difference(l3[1:], l3[:-1])                   # μ_{i+1} − μ_i
        wb = self.mu_difference(l3[-1], self.l3_b)                  # μ_{n−1} − μ̄
        Fi = -0.5 * (M[1:] + M[:-1]) * dmu / self.d[col]
        Fb = 0.5 * (M[-1] + self.M_b) * wb / self.db                # outward flux at Z = 1
        dC = np.zeros_like(l3)
        dC[:-1] -= Fi
        dC[1:] += Fi
        dC[-1] -= Fb
        dy = np.empty_like(y)
        dy[:-1] = dC / (self.h[col] * self.lf2)
        dy[-1] = -Fb
        return dy

    def mu_difference(self, a, b):
        """m(a) − m(b) without cancellation: the mixing part by
        :func:`mixing_potential_difference`, the elastic part (NΩ/λf²)(λ3 − 1/λ3) as
        (NΩ/λf²)(a − b)(1 + 1/(ab)).  Exactly 0 for a = b, so the equilibrium λ3_b is an
        exact steady state and the fluxes carry no round-off noise of μ (≈ 1e-17, which
        the tiny surface cells would turn into noise of the rates that stalls the Newton
        iteration of the implicit solver at tight tolerances)."""
        return (mixing_potential_difference(self.lf2 * a, self.lf2 * b, self.chi)
                + self.NO / self.lf2 * (a - b) * (1.0 + 1.0 / (a * b)))

    def jac(self, t, y):
        """Exact tridiagonal Jacobian (+ the Q row) by complex step, 3 colours."""
        n = self.n
        seeds = np.zeros((n + 1, 3), complex)
        for c in range(3):
            seeds[c:n:3, c] = 1j * _EPS_CS
        D = self.rhs(t, np.asarray(y, float)[:, None] + seeds).imag / _EPS_CS
        rows, cols, vals = [], [], []
        for off in (-1, 0, 1):
            i = np.arange(max(0, -off), min(n, n - off))
            j = i + off
            rows.append(i); cols.append(j); vals.append(D[i, j % 3])
        j = np.array([n - 1])
        rows.append(np.array([n])); cols.append(j); vals.append(D[n, j % 3])
        return sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                         np.concatenate(cols))),
                                 shape=(n + 1, n + 1))


@dataclass
class FilmResult:
    """Output of :func:`solve_film` (dimensionless).

    t          output times
    H          thickness / dry thickness, ∫ λ3 dZ (discrete: Σ h_i λ3_i)
    V          volume / dry volume, λf² H
    influx     ∫_0^t (solvent influx through Z = 1) dt per dry area (= V(t) − V(0))
    H0, H_inf  initial and final equilibrium λ3 (μ_before, μ_after)
    V0, V_inf  λf² H0, λf² H_inf
    profiles   λ3 per cell at the output times (n_t, n_cells)
    """
    t: np.ndarray
    H: np.ndarray
    V: np.ndarray
    influx: np.ndarray
    H0: float
    H_inf: float
    V0: float
    V_inf: float
    lambda_f: float
    mobility_law: str
    nodes: np.ndarray
    stats: Stats
    profiles: np.ndarray = field(default=None, repr=False)


def solve_film(N_Omega, chi, lambda_f, mu_before, mu_after, mobility_law="current",
               n_cells=200, grading=1e4, fraction=0.5, rtol=1e-9, atol=None, t_out=None,
               t_end=None, method="Radau"):
    """Swelling of a film bonded to a rigid impermeable substrate (see the module docstring).

    The film starts in the homogeneous equilibrium with ``mu_before`` at the lateral stretch
    ``lambda_f`` and sees ``mu_after`` at its top face from t = 0+.  ``t_out``: output times
    (default 0 and 41 log-spaced times in [1e-4, 1e6]); ``t_end``: integrate further than
    max(t_out) (not reported).  ``grading``, ``fraction``: :func:`graded_nodes`;
    ``rtol``/``atol`` of solve_ivp (atol default 1e-3·rtol on λ3 and Q).
    """
    t_out, t_all = _times(t_out, t_end)
    nodes = graded_nodes(n_cells, grading, fraction)
    prob = FilmProblem(N_Omega, chi, lambda_f, mu_after, mobility_law, nodes)
    l30 = equilibrium_film(N_Omega, chi, lambda_f, mu_before)
    y0 = np.append(np.full(prob.n, l30), 0.0)
    atol = 1e-3 * rtol if atol is None else atol
    Y, stats = _integrate(prob.rhs, prob.jac, y0, t_all, rtol, atol, method)
    Y = Y[:t_out.size]
    H = Y[:, :-1] @ prob.h
    lf2 = prob.lf2
    return FilmResult(t=t_out, H=H, V=lf2 * H, influx=Y[:, -1], H0=l30, H_inf=prob.l3_b,
                      V0=lf2 * l30, V_inf=lf2 * prob.l3_b, lambda_f=float(lambda_f),
                      mobility_law=mobility_law, nodes=nodes, stats=stats,
                      profiles=Y[:, :-1])


# ----------------------------------------------------------------------------------------
# (b) the long cylinder
# ----------------------------------------------------------------------------------------
class CylinderProblem:
    """Semi-discrete long cylinder: y = (J_0 … J_{n−1}, Q), Q = ∫ (dV/dt) dt in V_dry units.

    λz is not an unknown of the ODE: it is the root of the discrete axial force for the
    current J (:meth:`solve_lambda_z`)."""

    def __init__(self, N_Omega, chi, mu_after, mobility_law, nodes):
        mobility(mobility_law, 2.0, 1.0)
        self.NO, self.chi = float(N_Omega), float(chi)
        self.law, self.mu_b = mobility_law, float(mu_after)
        R = np.asarray(nodes, float)
        self.R, self.dR = R, np.diff(R)
        self.Rc = 0.5 * (R[1:] + R[:-1])
        self.Rs = R[1:] + R[:-1]
        self.A = 0.5 * (R[1:] ** 2 - R[:-1] ** 2)
        self.A2 = 2.0 * self.A
        self.dRc, self.dRb = np.diff(self.Rc), 1.0 - self.Rc[-1]
        self.n = self.dR.size
        self.force_scale = self.NO * np.sum(self.A)
        lam = equilibrium_free_swelling(self.NO, self.chi, self.mu_b)
        self.J_ref = lam ** 3
        self.Pi_ref = self.NO * (lam * lam - 1.0) / self.J_ref
        self._lz = None            # last λz (initial guess of the Newton iteration)
        self._lRb = None           # last surface λr

    # -- mechanics -------------------------------------------------------------------------
    def scaled_mechanics(self, J):
        """The λz-independent part of the discrete mechanics.

        With u = 1/λz the node radii scale as r = ρ √u (ρ_{i+1}² = Σ_{m<=i} 2A_m J_m), so
        λθ = θ̂ √u, λr = R̂ √u, and the bidiagonal system of the radial equilibrium for Π is
        (1/√u) B̂ Π = √u P1 − P2/√u, i.e. Π = u Π1 − Π2 with B̂ Π1 = P1, B̂ Π2 = P2.  Then
        Σ A_i P_zz,i = NΩΣA (1/u − u) − u² S1 + u S2 (S_k = Σ A_i J_i Π_k,i): the axial
        force is a cubic in u.  J: (n,) or (n, k), real or complex.
        Returns (ρ, θ̂, R̂, Π1, Π2, S1, S2)."""
        col = (slice(None),) + (None,) * (J.ndim - 1)
        NO = self.NO
        rho = np.sqrt(np.cumsum(self.A2[col] * J, axis=0))
        rho_in = np.concatenate([np.zeros_like(rho[:1]), rho[:-1]], axis=0)
        th = (rho + rho_in) / self.Rs[col]
        Rh = J / th
        Rc, h2 = self.Rc[col], 0.5 * self.dR[col]
        # node j = i+1 (outer node of cell i): Rc P_rr + ΔR/2 P_θθ of cell i, minus
        # (Rc P_rr − ΔR/2 P_θθ) of cell i+1; P_rr = NΩ(λr − 1/λr) − Π λθ λz etc.
        e1, e1p = Rc * Rh + h2 * th, -Rc * Rh + h2 * th
        e2, e2p = Rc / Rh + h2 / th, -Rc / Rh + h2 / th
        P1, P2 = e1.copy(), e2.copy()
        P1[:-1] += e1p[1:]
        P2[:-1] += e2p[1:]
        P1, P2 = NO * P1, NO * P2
        qh, qph = Rc * th + h2 * Rh, -Rc * th + h2 * Rh
        # upper bidiagonal B̂: qh_i Π_i + qph_{i+1} Π_{i+1} = P_i, solved from the surface:
        # Π_i = β_i + α_i Π_{i+1} ⇒ Π_k = A_k Σ_{m>=k} β_m/A_m, A_k = Π_{m=k}^{n−2} α_m
        alpha = -qph[1:] / qh[:-1]
        Ak = np.concatenate([np.cumprod(alpha[::-1], axis=0)[::-1],
                             np.ones_like(alpha[:1])], axis=0)
        qA = qh * Ak
        Pi1 = Ak * np.cumsum((P1 / qA)[::-1], axis=0)[::-1]
        Pi2 = Ak * np.cumsum((P2 / qA)[::-1], axis=0)[::-1]
        AJ = self.A[col] * J
        return rho, th, Rh, Pi1, Pi2, np.sum(AJ * Pi1, axis=0), np.sum(AJ * Pi2, axis=0)

    def mechanics(self, J, lz, parts=None):
        """Node radii r_1 … r_n, λr, λθ, Π per cell and the axial force Σ A_i P_zz,i/(NΩΣA)
        at given J and λz (scalar or (k,)); complex-step safe."""
        col = (slice(None),) + (None,) * (J.ndim - 1)
        rho, th, Rh, Pi1, Pi2, _, _ = self.scaled_mechanics(J) if parts is None else parts
        u = 1.0 / lz
        s = np.sqrt(u)
        r, lT, lR = rho * s, th * s, Rh * s
        Pi = u * Pi1 - Pi2
        Pz = self.NO * (lz - 1.0 / lz) - Pi * J / lz
        Fz = np.sum(self.A[col] * Pz, axis=0) / self.force_scale
        return r, lR, lT, Pi, Fz

    def radial_residual(self, J, lz):
        """max_j |nodal radial equilibrium residual| / NΩ (should be round-off)."""
        r, lR, lT, Pi, _ = self.mechanics(J, lz)
        NO = self.NO
        PR = NO * (lR - 1.0 / lR) - Pi * J / lR
        PT = NO * (lT - 1.0 / lT) - Pi * J / lT
        E = self.Rc * PR + 0.5 * self.dR * PT
        E[:-1] += -self.Rc[1:] * PR[1:] + 0.5 * self.dR[1:] * PT[1:]
        return float(np.max(np.abs(E / self.R[1:])) / NO)

    def solve_lambda_z(self, J, maxit=100):
        """(λz, parts): zero net axial force for the real cell volumes J — the positive root
        u = 1/λz of a0(1 − u²) − S1 u³ + S2 u² = 0 (a0 = NΩΣA, :meth:`scaled_mechanics`),
        by scalar Newton from the previous λz (converged to round-off)."""
        parts = self.scaled_mechanics(J)
        S1, S2 = float(parts[5]), float(parts[6])
        a0 = self.force_scale
        if self._lz is None:
            roots = np.roots([-S1, S2 - a0, 0.0, a0])
            roots = roots[(np.abs(roots.imag) < 1e-8 * np.abs(roots)) & (roots.real > 0)]
            guess = (np.sum(self.A * J) / np.sum(self.A)) ** (-1.0 / 3.0)
            u = float(roots.real[np.argmin(np.abs(roots.real - guess))])
        else:
            u = 1.0 / self._lz
        done = 0
        for _ in range(maxit):
            c = a0 * (1.0 - u * u) - S1 * u ** 3 + S2 * u * u
            dc = -2.0 * a0 * u - 3.0 * S1 * u * u + 2.0 * S2 * u
            du = -c / dc
            u = u + du if u + du > 0.0 else 0.5 * u
            if done or abs(du) <= 1e-10 * u:           # quadratic convergence: 1 more step
                done += 1
                if done >= 2:
                    self._lz = 1.0 / u
                    return 1.0 / u, parts
        raise RuntimeError("axial-force equation: Newton did not converge")

    def surface_lambda_r(self, lT, lz, maxit=100):
        """λr at R = 1 with P_rr = 0 and μ = μ̄ at the given λθ(1), λz: the film equation
        with λf² = λθ λz (Newton; scalar fast path, vectorised complex-step safe path)."""
        NO, chi, mub = self.NO, self.chi, self.mu_b
        if np.ndim(lT) == 0 and np.ndim(lz) == 0 and not np.iscomplexobj(lT):
            s = float(lT) * float(lz)
            x = self._lRb if self._lRb is not None else 2.0 / s + 1.0
            done = 0
            for _ in range(maxit):
                Jb = x * s
                g = NO * (x - 1.0 / x) - (mub - (math.log1p(-1.0 / Jb) + 1.0 / Jb
                                                  + chi / (Jb * Jb))) * s
                dg = NO * (1.0 + 1.0 / (x * x)) + (1.0 / (Jb * Jb * (Jb - 1.0))
                                                   - 2.0 * chi / Jb ** 3) * s * s
                dx = -g / dg
                x = x + dx if x + dx > 1.0 / s else 0.5 * (x + 1.0 / s)
                if done or abs(dx) <= 1e-10 * x:
                    done += 1
                    if done >= 2:
                        self._lRb = x
                        return x
            raise RuntimeError("surface λr Newton did not converge")
        s = lT * lz
        x0 = self._lRb if self._lRb is not None else 2.0 / float(np.max(np.real(s))) + 1.0
        x = x0 * np.ones(np.shape(s)) + 0.0 * s
        lo = 1.0 / np.real(s)
        done = 0
        for _ in range(maxit):
            Jb = x * s
            g = NO * (x - 1.0 / x) - (mub - mixing_potential(Jb, chi)) * s
            dg = NO * (1.0 + 1.0 / (x * x)) + mixing_potential_prime(Jb, chi) * s * s
            dx = -g / dg
            xn = x + dx
            bad = ~(np.real(xn) > lo)
            x = np.where(bad, 0.5 * (x + lo), xn) if np.any(bad) else xn
            if done or np.all(np.abs(np.real(dx)) <= 1e-10 * np.abs(np.real(x))):
                done += 1                    # quadratic convergence: 1 more step
                if done >= 2:
                    return x
        raise RuntimeError("surface λr Newton did not converge")

    def rates(self, J, lz, parts=None):
        """(dJ/dt per cell, dV/dt, axial force) at given J and λz (no λz solve; complex-step
        safe)."""
        col = (slice(None),) + (None,) * (J.ndim - 1)
        r, lR, lT, Pi, Fz = self.mechanics(J, lz, parts)
        chi = self.chi
        # μ differences without cancellation (see FilmProblem.mu_difference); μ̄ is written
        # f(J_ref) + Π_ref with the free-swelling state of the new bath
        dmu = mixing_potential_difference(J[1:], J[:-1], chi) + (Pi[1:] - Pi[:-1])
        wb = mixing_potential_difference(J[-1], self.J_ref, chi) + (Pi[-1] - self.Pi_ref)
        M = mobility(self.law, J, lR)
        lRb = self.surface_lambda_r(r[-1], lz)                        # R = 1: λθ = r_N
        Mb = mobility(self.law, lRb * r[-1] * lz, lRb)
        Fi = -0.5 * (M[1:] + M[:-1]) * dmu / self.dRc[col]
        Fb = 0.5 * (M[-1] + Mb) * wb / self.dRb                        # outward at R = 1
        G = np.zeros_like(M)
        RF = self.R[1:-1][col] * Fi
        G[:-1] -= RF
        G[1:] += RF
        G[-1] -= Fb
        return G / self.A[col], -2.0 * Fb, Fz

    def rhs(self, t, y):
        J = np.asarray(y[:-1], float)
        lz, parts = self.solve_lambda_z(J)
        dJ, dV, _ = self.rates(J, lz, parts)
        return np.append(dJ, dV)

    def jac(self, t, y, chunk=256):
        """Exact dense Jacobian: complex step in (J, λz) at fixed λz, then
        d/dJ = ∂/∂J − ∂/∂λz (∂Fz/∂J)/(∂Fz/∂λz)."""
        n = self.n
        J = np.asarray(y[:-1], float)
        lz, _ = self.solve_lambda_z(J)
        dG = np.empty((n + 1, n + 1))           # rows: dJ/dt, dV/dt; cols: J_j, λz
        dF = np.empty(n + 1)
        for c0 in range(0, n + 1, chunk):
            c1 = min(n + 1, c0 + chunk)
            k = c1 - c0
            Jb = np.repeat(J[:, None], k, axis=1).astype(complex)
            lzb = np.full(k, lz, complex)
            for m, c in enumerate(range(c0, c1)):
                if c < n:
                    Jb[c, m] += 1j * _EPS_CS
                else:
                    lzb[m] += 1j * _EPS_CS
            dJ, dV, Fz = self.rates(Jb, lzb)
            dG[:n, c0:c1] = dJ.imag / _EPS_CS
            dG[n, c0:c1] = dV.imag / _EPS_CS
            dF[c0:c1] = Fz.imag / _EPS_CS
        jac = np.zeros((n + 1, n + 1))
        jac[:, :n] = dG[:, :n] - np.outer(dG[:, n], dF[:n] / dF[n])
        return jac

    def outputs(self, y):
        J = np.asarray(y[:-1], float)
        lz, parts = self.solve_lambda_z(J)
        r, lR, lT, Pi, Fz = self.mechanics(J, lz, parts)
        return {"a": float(r[-1]), "lambda_z": lz, "V": float(self.A2 @ J),
                "axial_force": float(Fz), "radial_residual": self.radial_residual(J, lz),
                "Q": float(y[-1])}


@dataclass
class CylinderResult:
    """Output of :func:`solve_long_cylinder` (dimensionless).

    t            output times
    a            outer radius / dry radius, r(1, t)
    lambda_z     axial stretch (uniform)
    V            volume / dry volume, ∫ J 2R dR (discrete: Σ 2A_i J_i)
    influx       ∫_0^t (dV/dt through R = 1) dt (= V(t) − V(0))
    axial_force  discrete net axial force Σ A_i P_zz,i / (NΩ Σ A_i) at the output times
    radial_residual  max nodal residual of the discrete radial equilibrium / NΩ
    lambda0, lambda_inf   isotropic free-swelling stretches with μ_before, μ_after
    profiles     J per cell at the output times
    """
    t: np.ndarray
    a: np.ndarray
    lambda_z: np.ndarray
    V: np.ndarray
    influx: np.ndarray
    axial_force: np.ndarray
    radial_residual: np.ndarray
    lambda0: float
    lambda_inf: float
    V0: float
    V_inf: float
    mobility_law: str
    nodes: np.ndarray
    stats: Stats
    profiles: np.ndarray = field(default=None, repr=False)


def solve_long_cylinder(N_Omega, chi, mu_before, mu_after, mobility_law="current",
                        n_cells=100, grading=1e4, fraction=0.5, rtol=1e-9, atol=None,
                        t_out=None, t_end=None, method="Radau"):
    """Swelling of a long (generalised plane strain, free ends) cylinder of dry radius 1,
    initially in isotropic free swelling with ``mu_before``; the bath is ``mu_after`` from
    t = 0+.  Arguments as :func:`solve_film`; the Jacobian is dense (cost ∝ n_cells³ per LU).
    """
    t_out, t_all = _times(t_out, t_end)
    nodes = graded_nodes(n_cells, grading, fraction)
    prob = CylinderProblem(N_Omega, chi, mu_after, mobility_law, nodes)
    lam0 = equilibrium_free_swelling(N_Omega, chi, mu_before)
    lam_inf = equilibrium_free_swelling(N_Omega, chi, mu_after)
    prob._lz = lam0
    y0 = np.append(np.full(prob.n, lam0 ** 3), 0.0)
    atol = 1e-3 * rtol if atol is None else atol
    Y, stats = _integrate(prob.rhs, prob.jac, y0, t_all, rtol, atol, method)
    Y = Y[:t_out.size]
    outs = [prob.outputs(y) for y in Y]
    get = lambda k: np.array([o[k] for o in outs])
    return CylinderResult(t=t_out, a=get("a"), lambda_z=get("lambda_z"), V=get("V"),
                          influx=get("Q"), axial_force=get("axial_force"),
                          radial_residual=get("radial_residual"), lambda0=lam0,
                          lambda_inf=lam_inf, V0=lam0 ** 3, V_inf=lam_inf ** 3,
                          mobility_law=mobility_law, nodes=nodes, stats=stats,
                          profiles=Y[:, :-1])


# ----------------------------------------------------------------------------------------
# independent checks: Boltzmann similarity solution of the film, Terzaghi series
# ----------------------------------------------------------------------------------------
def film_similarity_constant(N_Omega, chi, lambda_f, mu_before, mu_after,
                             mobility_law="current", rtol=1e-13):
    """k with H(t) − H0 = k √t for a film much thicker than the diffusion length.

    λ3(Z, t) = Λ(η), η = (1 − Z)/√t:  −(λf²/2) η Λ' = (D(Λ) Λ')',  D = M(Λ) m'(Λ),
    Λ(0) = λ3(μ_after), Λ(∞) = λ3(μ_before); integrating the ODE over (0, ∞),
    k = ∫0^∞ (Λ − Λ(∞)) dη = −2 q(0)/λf² with q = D Λ'.  Solved by shooting on q(0)
    (DOP853 with ``rtol``, brentq): Λ(η_max) = Λ(∞) with q(η_max)/q(0) < e^{−40}.
    Returns (k, |q(η_max)/q(0)|).
    """
    lf2 = lambda_f ** 2
    l0 = equilibrium_film(N_Omega, chi, lambda_f, mu_after)       # surface value
    l1 = equilibrium_film(N_Omega, chi, lambda_f, mu_before)      # far field

    def D(l):
        return mobility(mobility_law, lf2 * l, l) * film_mu_prime(N_Omega, chi, lambda_f, l)

    ls = np.linspace(min(l0, l1), max(l0, l1), 201)
    Dmax = float(np.max(D(ls)))
    eta_max = np.sqrt(4.0 * Dmax / lf2 * 45.0)
    lo_stop = min(l0, l1) - 0.5 * abs(l0 - l1)
    hi_stop = max(l0, l1) + 0.5 * abs(l0 - l1)

    def ode(eta, Y):
        l, qv = Y
        dl = qv / D(l)
        return [dl, -0.5 * lf2 * eta * dl]

    def out_lo(eta, Y):
        return Y[0] - lo_stop
    out_lo.terminal = True

    def out_hi(eta, Y):
        return Y[0] - hi_stop
    out_hi.terminal = True

    def shoot(q0):
        sol = solve_ivp(ode, (0.0, eta_max), [l0, q0], method="DOP853", rtol=rtol,
                        atol=1e-16 * abs(l0 - l1), events=(out_lo, out_hi))
        if sol.status == 1:                  # left the admissible range
            return (-1.0 if sol.t_events[0].size else 1.0) * abs(l0 - l1), sol
        return sol.y[0, -1] - l1, sol

    Dm = float(np.mean(D(ls)))
    q_guess = -(l0 - l1) * np.sqrt(Dm * lf2 / np.pi)
    a, b = 0.25 * q_guess, 4.0 * q_guess
    fa, fb = shoot(a)[0], shoot(b)[0]
    for _ in range(20):
        if fa * fb < 0:
            break
        a, b = 0.5 * a, 2.0 * b
        fa, fb = shoot(a)[0], shoot(b)[0]
    q0 = brentq(lambda q: shoot(q)[0], a, b, xtol=1e-300, rtol=1e-14)
    sol = shoot(q0)[1]
    return float(-2.0 * q0 / lf2), float(abs(sol.y[1, -1] / q0))


def film_linear_diffusivity(N_Omega, chi, lambda_f, mu, mobility_law="current"):
    """D = M m'(λ3)/λf² of the film linearised about its equilibrium with μ (dry
    coordinate)."""
    l = equilibrium_film(N_Omega, chi, lambda_f, mu)
    lf2 = lambda_f ** 2
    return mobility(mobility_law, lf2 * l, l) * film_mu_prime(N_Omega, chi, lambda_f, l) / lf2


def terzaghi_fraction(D, t, n_terms=2000):
    """U(t) = 1 − Σ 8/((2m+1)²π²) exp(−(2m+1)²π² D t/4): layer of thickness 1 drained at
    one face (the fraction of the final change of H)."""
    t = np.atleast_1d(np.asarray(t, float))
    m = 2.0 * np.arange(n_terms) + 1.0
    s = np.sum(8.0 / (m[None, :] ** 2 * np.pi ** 2)
               * np.exp(-np.outer(t, m ** 2) * np.pi ** 2 * D / 4.0), axis=1)
    return 1.0 - s



# ----------------------------------------------------------------------------------------
# converged values (for checking the finite-element code)
# ----------------------------------------------------------------------------------------
#: Output times of :data:`REFERENCE_VALUES` (dry-size² / D1).
REFERENCE_TIMES = (1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3, 1e4)

#: The cases of :data:`REFERENCE_VALUES`: Hong et al. (2008) gel NΩ = 1e-3, χ = 0.4, bath
#: μ̄ = mu_before → 0 at t = 0+ (mu_before "free(1.5)" = :func:`free_swelling_mu` at λ = 1.5,
#: −1.961462209166e-02: the film is bonded in isotropic free swelling, λ3(0) = 1.5).
REFERENCE_CASES = {
    "film_lf1": {"problem": "film", "lambda_f": 1.0, "mu_before": -0.01},
    "film_lf1.5": {"problem": "film", "lambda_f": 1.5, "mu_before": "free(1.5)"},
    "film_lf1.5_mu-0.01": {"problem": "film", "lambda_f": 1.5, "mu_before": -0.01},
    "long_cylinder": {"problem": "long_cylinder", "mu_before": -0.01},
}

#: (case, mobility law) -> {quantity: values at REFERENCE_TIMES}.  Film: H (V/V_dry = λf² H);
#: cylinder: a = r(1), λz, V/V_dry.  Richardson extrapolation (order 2, observed 2.000) of
#: the two finest meshes — film n = 3200/6400 at rtol 1e-11, cylinder n = 800/1600 at rtol
#: 1e-9 (grading 1e4, fraction 0.5); the error estimate is the change of the extrapolated
#: value from the next coarser pair (time-integration errors are below 2e-11).
REFERENCE_VALUES = {
    ("film_lf1", "current"): {  # est. abs. error < 3e-12
        "H": (
            3.893319203145, 3.897055800633, 3.908871959393, 3.94623793427,
            4.064399521872, 4.437973216888, 5.328807160525, 5.588974595452,
        ),
    },
    ("film_lf1", "constant"): {  # est. abs. error < 3e-12
        "H": (
            3.893533775443, 3.897734337816, 3.911017682369, 3.953023306101,
            4.08585675163, 4.505419734264, 5.401592446223, 5.588977639963,
        ),
    },
    ("film_lf1", "reference"): {  # est. abs. error < 3e-12
        "H": (
            3.899990562005, 3.918152489719, 3.975585547994, 4.157204825132,
            4.728931496155, 5.566651362186, 5.588977850671, 5.588977850671,
        ),
    },
    ("film_lf1.5", "current"): {  # est. abs. error < 3e-12
        "H": (
            1.503332627707, 1.510538694146, 1.533326277066, 1.605386941462,
            1.833260335802, 2.503473024904, 3.613499187597, 4.045718661414,
        ),
    },
    ("film_lf1.5", "constant"): {  # est. abs. error < 3e-12
        "H": (
            1.50370266029, 1.511708839919, 1.537026602904, 1.617088399194,
            1.87023593513, 2.584689826998, 3.67480153734, 4.045909610626,
        ),
    },
    ("film_lf1.5", "reference"): {  # est. abs. error < 3e-12
        "H": (
            1.50870667552, 1.527532925492, 1.587066755203, 1.775329254922,
            2.36898872664, 3.67456253118, 4.046018620189, 4.046022122753,
        ),
    },
    ("film_lf1.5_mu-0.01", "current"): {  # est. abs. error < 3e-12
        "H": (
            1.905644252341, 1.910603587764, 1.926286383383, 1.975879737618,
            2.132707693805, 2.623446947791, 3.627225617786, 4.045726037418,
        ),
    },
    ("film_lf1.5_mu-0.01", "constant"): {  # est. abs. error < 3e-12
        "H": (
            1.905853068718, 1.911263923129, 1.928374547154, 1.982483091261,
            2.153589331116, 2.683769173073, 3.68498532979, 4.045912048961,
        ),
    },
    ("film_lf1.5_mu-0.01", "reference"): {  # est. abs. error < 3e-12
        "H": (
            1.910130763901, 1.924791183042, 1.971151498982, 2.117755690397,
            2.581220602002, 3.703791774067, 4.046018872799, 4.046022122753,
        ),
    },
    ("long_cylinder", "current"): {  # est. rel. error < 8e-10
        "a": (
            1.62989590244, 1.632895705682, 1.642448635772, 1.673228345514,
            1.77354845374, 2.056068012319, 2.479837344687, 2.675213962432,
        ),
        "lambda_z": (
            1.630493786245, 1.63476035382, 1.648090137184, 1.688679259002,
            1.803315722911, 2.078125950293, 2.48316279216, 2.675214056561,
        ),
        "V": (
            4.331505637157, 4.358840630306, 4.445949792304, 4.727783663173,
            5.672282932567, 8.785102209155, 15.27044116048, 19.14589102084,
        ),
    },
    ("long_cylinder", "constant"): {  # est. rel. error < 8e-10
        "a": (
            1.630021575214, 1.633293903399, 1.643714700693, 1.677270863952,
            1.785911591006, 2.078241653334, 2.493451714066, 2.67548153391,
        ),
        "lambda_z": (
            1.630655057341, 1.635266396455, 1.649651767111, 1.693256202816,
            1.814958123241, 2.098669002424, 2.496349872293, 2.675481582804,
        ),
        "V": (
            4.332602115056, 4.362316726157, 4.457025873574, 4.763531933326,
            5.788773017661, 9.064336880115, 15.52055968166, 19.15163611416,
        ),
    },
    ("long_cylinder", "reference"): {  # est. rel. error < 1e-09
        "a": (
            1.632036176861, 1.639691860887, 1.664160802954, 1.742597048158,
            1.973898545968, 2.401957767271, 2.67116749559, 2.67617176423,
        ),
        "lambda_z": (
            1.634055040935, 1.645865686825, 1.681711950642, 1.781965574002,
            2.013795661721, 2.409332484929, 2.671170067002, 2.67617176423,
        ),
        "V": (
            4.352374366789, 4.425057037212, 4.657385508672, 5.411195910025,
            7.8463026379, 13.90040552677, 19.0591611449, 19.16646201143,
        ),
    },
}


def reference_values(case, mobility_law="current"):
    """{"t": REFERENCE_TIMES, quantity: values} of :data:`REFERENCE_VALUES` as arrays."""
    out = {"t": np.array(REFERENCE_TIMES)}
    for k, v in REFERENCE_VALUES[(case, mobility_law)].items():
        out[k] = np.array(v)
    if REFERENCE_CASES[case]["problem"] == "film":
        out["V"] = REFERENCE_CASES[case]["lambda_f"] ** 2 * out["H"]
    return out


__all__ = ["solve_film", "FilmResult", "solve_long_cylinder", "CylinderResult",
           "equilibrium_film", "equilibrium_free_swelling", "film_mu", "free_swelling_mu",
           "graded_nodes", "mobility", "MOBILITY_LAWS", "film_similarity_constant",
           "film_linear_diffusivity", "terzaghi_fraction", "Stats", "REFERENCE_TIMES",
           "REFERENCE_CASES", "REFERENCE_VALUES", "reference_values"]
