r"""Analytic solutions of the *linearised* kinetics of a neutral gel (no ions, solvent only).

numpy/scipy only.  Everything is dimensionless (docs/theory.md §1): stresses and chemical
potentials in kT/Ω resp. kT, lengths in L0, time in L0²/D1, diffusivities in D1.

Material (docs/theory.md §2–5) with ``species=()`` and C_f = 0:

    Π(J, μ1) = μ1 − f(J),   f(J) = ln(1 − 1/J) + 1/J + χ/J²                      (Eq. 31b)
    f'(J)    = 1/(J²(J − 1)) − 2χ/J³
    P        = NΩ (F − F⁻ᵀ) − Π J F⁻ᵀ,    σ = J⁻¹ P Fᵀ = (NΩ/J)(F Fᵀ − I) − Π I
    J1       = −C1 Cg⁻¹ Grad μ1  (nominal),   j1 = −c1 grad μ1 (true, c1 = (J − 1)/J)
    ∂C1/∂t + Div J1 = 0,   C1 = J − 1.

1. Laterally confined column (paper Eqs. 53–58), :func:`confined_diffusivity`
---------------------------------------------------------------------------
F = diag(λf, λf, λz), λz = 1 + du/dZ, J = λf² λz, dry coordinate Z ∈ [0, H]; Z = 0 fixed and
impermeable, Z = H traction free and permeable (μ1 = μ̄1).

* Mechanics.  Div P = 0 in 1D says P_zz is constant in Z, and P_zz = 0 at the free top, so
  P_zz = NΩ(λz − 1/λz) − Π J/λz = 0 everywhere: Π = NΩ(λz² − 1)/J.  With Π = μ1 − f(J)
  the stress-free condition makes μ1 a function of the local stretch alone,

      μ1 = m(λz) := f(λf² λz) + NΩ(λz² − 1)/(λf² λz),
      m'(λz) = λf² f'(J) + (NΩ/λf²)(1 + 1/λz²).

* Transport.  Cg⁻¹ restricted to Z is 1/λz², so J1 = −(C1/λz²) ∂μ1/∂Z
  = −(C1/λz²) m'(λz) ∂λz/∂Z, and the solvent balance ∂C1/∂t = λf² ∂λz/∂t = −∂J1/∂Z gives
  the nonlinear diffusion equation

      ∂λz/∂t = ∂/∂Z ( D(λz) ∂λz/∂Z ),   D(λz) = C1 m'(λz)/(λf² λz²).

* Linearised about the final state (new bath), in dry (Lagrangian) coordinates:

      D_eff = (J − 1)/λz² · [ f'(J) + NΩ/λf⁴ · (1 + 1/λz²) ]        (J = λf² λz∞)

  (in the current coordinate z = λz Z it is D_eff λz² = (J − 1)[f' + NΩ(1/λf⁴ + 1/J²)]).
  Boundary conditions: λz(H, t) = λz∞ (μ1 = μ̄1 and m is monotone) for t > 0,
  ∂λz/∂Z = 0 at Z = 0 (no flux), λz(Z, 0) = λz0.  This is Terzaghi's consolidation
  problem of a layer drained at one face; since u(H) = ∫₀ᴴ (λz − 1) dZ is the mean of λz,

      u_top(t) − u_top(0) = H (λz∞ − λz0) U(t),
      U(t) = 1 − Σ_{n≥0} 8/((2n+1)²π²) exp(−(2n+1)²π² D_eff t / (4H²))      (:func:`terzaghi_U`).

2. Free sphere (Tanaka–Fillmore problem), :func:`sphere_poroelastic`
--------------------------------------------------------------------
Base state: free isotropic swelling λ, J0 = λ³, stress free, μ1 = μ̄1.  Write the small
displacement w from the swollen state in current coordinates, ε its symmetric gradient,
e = tr ε = δJ/J0 and p = δμ1 (the solvent potential relative to the final bath).  Linearising
σ = (NΩ/J)(FFᵀ − I) − (μ1 − f(J)) I with F = λ(I + ∇w), using Π0 = NΩ(λ² − 1)/J0:

    σ = 2G ε + λ_d e I − p I,    G = NΩ λ²/J0 = NΩ/λ,
                                  λ_d = J0 f'(J0) − NΩ(λ² − 1)/J0,
    longitudinal modulus M = λ_d + 2G = J0 f'(J0) + NΩ(λ² + 1)/J0,  K = M − 4G/3,
    Darcy: j1 = −k ∇p with k = c1 = (J0 − 1)/J0;  volume balance ∂e/∂t = −∇·j1 = k ∇²p.

This is Biot's linear poroelasticity with incompressible constituents.  Radial symmetry,
w = w(r) e_r, is irrotational, so ∇·(2Gε) = 2G∇e and equilibrium reads ∇(M e − p) = 0:
M e − p = M e_a(t) (p = 0 at r = a), hence

    ∂e/∂t = D ∇²e,   D = k M = (J0 − 1) [ f'(J0) + NΩ(λ² + 1)/J0² ]   (units of D1)

(the same D as the confined column in current coordinates when λf = λz = λ).  Boundary
r = a (a = λ R0, the swollen radius): p = 0 and σ_rr = M e − 4G w/r − p = 0, and
w(a)/a = ē/3 with ē = (3/a³)∫₀ᵃ e r² dr, so the boundary condition is non-local:

    e(a, t) = (η/3) ē(t),    η = 4G/M.

Modes e = j0(β r/a) exp(−β² D t/a²), ē = 3 j1(β)/β, give the exact eigenvalue equation

    β² sin β = η (sin β − β cos β)        ⇔   tan β = η β / (η − β²),

whose smallest positive root β1 ∈ (0, π) (η < 3 for K > 0) sets the late-time decay of the
volume, V − V∞ ∝ exp(−t/τ), τ = a²/(β1² D).  Tanaka & Fillmore (1979) replaced the
traction-free condition by e(a, t) = 0 (the network at the surface is instantly at its
final swelling), i.e. sin β = 0, β1 = π, τ_TF = a²/(π² D) — exact only in the limit
η = 4G/M → 0 (G ≪ K).  For a highly swollen gel η ≈ 4/3 (drained Poisson ratio ≈ 1/4) and
the two time constants differ by tens of per cent.  In the FEM's dimensionless time
(D1 t/L0² with the dry radius R0) the decay rate is s = β1² D/(λ R0)².
"""
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq


def f_prime(J, chi):
    """f'(J) for f(J) = ln(1 − 1/J) + 1/J + χ/J²: 1/(J²(J − 1)) − 2χ/J³  (= −∂Π/∂J at fixed μ1)."""
    return 1.0 / (J * J * (J - 1.0)) - 2.0 * chi / J ** 3


def _check_neutral(model):
    if model.n_solutes or model.has_strong_groups:
        raise ValueError("the linear analytic solutions are for a neutral gel without solutes "
                         "(C_f = 0, species = ())")


def confined_diffusivity(model, lambda_z, lambda_f):
    """D_eff of the linearised confined column in dry coordinates Z (module docstring §1):
    (J − 1)/λz² · [f'(J) + NΩ/λf⁴ (1 + 1/λz²)], J = λf² λz, in units of D1."""
    _check_neutral(model)
    lz, lf = float(lambda_z), float(lambda_f)
    J = lf * lf * lz
    return (J - 1.0) / lz ** 2 * (f_prime(J, model.chi)
                                  + model.N_Omega / lf ** 4 * (1.0 + 1.0 / lz ** 2))


def terzaghi_U(t, D, H=1.0, n_terms=2000):
    """Degree of consolidation of a layer of thickness H drained at one face:
    U(t) = 1 − Σ_n 8/((2n+1)²π²) exp(−(2n+1)²π² D t/(4H²)); U(0) = 0, U(∞) = 1."""
    t = np.atleast_1d(np.asarray(t, float))
    k = (2.0 * np.arange(n_terms) + 1.0) ** 2
    terms = 8.0 / (k * np.pi ** 2) * np.exp(-np.outer(t, k) * np.pi ** 2 * D / (4.0 * H * H))
    return 1.0 - terms.sum(axis=1)


def confined_displacement(t, model, lambda_z0, lambda_zinf, lambda_f, H=1.0):
    """Linearised u_top(t) − u_top(0) = H (λz∞ − λz0) U(t) with D_eff at the final state."""
    D = confined_diffusivity(model, lambda_zinf, lambda_f)
    return H * (lambda_zinf - lambda_z0) * terzaghi_U(t, D, H)


def sphere_eigenvalues(eta, n=3):
    """The n smallest positive roots of β² sin β = η (sin β − β cos β) (module docstring §2).

    For 0 < η < 3 the k-th root lies in ((k − 1)π, kπ) for k >= 2 and in (0, π) for k = 1."""
    if not (0.0 <= eta < 3.0):
        raise ValueError(f"eta = 4G/M must lie in [0, 3), got {eta!r}")
    h = lambda b: (b * b - eta) * math.sin(b) + eta * b * math.cos(b)
    roots = []
    for k in range(1, n + 1):
        if eta == 0.0:
            roots.append(k * math.pi)
            continue
        lo = (k - 1) * math.pi + (1e-6 if k == 1 else 1e-12)
        hi = k * math.pi - 1e-12
        if k == 1:
            # h ~ (1 − η/3) β³ > 0 near 0 and h(π) = −η π < 0
            lo = 1e-3
        roots.append(brentq(h, lo, hi, xtol=1e-15, rtol=1e-15))
    return np.array(roots)


@dataclass(frozen=True)
class SpherePoroelastic:
    """Linear poroelastic constants of a freely swollen neutral gel and its sphere time constants.

    lam, J: base state; G, M, K: shear, longitudinal and bulk modulus (kT/Ω); k: permeability
    (c1); D = k M; eta = 4G/M; beta1: exact first root; rate_exact, rate_tf: late-time decay
    rates of V − V∞ in the FEM's units (D1 t/L0², dry radius R0): β² D/(λ R0)²."""
    lam: float
    J: float
    G: float
    M: float
    K: float
    k: float
    D: float
    eta: float
    beta1: float
    nu: float
    rate_exact: float
    rate_tf: float

    @property
    def tau_exact(self):
        return 1.0 / self.rate_exact

    @property
    def tau_tf(self):
        return 1.0 / self.rate_tf


def sphere_poroelastic(model, J, R0=1.0):
    """Constants of module docstring §2 about the free isotropic state of volume ratio J."""
    _check_neutral(model)
    J = float(J)
    lam = J ** (1.0 / 3.0)
    NO = model.N_Omega
    G = NO * lam * lam / J
    M = J * f_prime(J, model.chi) + NO * (lam * lam + 1.0) / J
    K = M - 4.0 * G / 3.0
    k = (J - 1.0) / J
    D = k * M
    eta = 4.0 * G / M
    beta1 = float(sphere_eigenvalues(eta, 1)[0])
    nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
    a = lam * R0
    return SpherePoroelastic(lam=lam, J=J, G=G, M=M, K=K, k=k, D=D, eta=eta, beta1=beta1, nu=nu,
                             rate_exact=beta1 ** 2 * D / a ** 2,
                             rate_tf=math.pi ** 2 * D / a ** 2)


__all__ = ["f_prime", "confined_diffusivity", "terzaghi_U", "confined_displacement",
           "sphere_eigenvalues", "SpherePoroelastic", "sphere_poroelastic"]
