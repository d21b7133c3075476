"""The PE-gel material model of Zhang, Dehghany & Hu (2020), dimensionless (docs/theory.md §2–5).

Every function takes plain numbers, numpy arrays or NGSolve CoefficientFunctions (via
``ngsgel._ops``), so the weak forms and the numpy solvers evaluate the same expressions.
The state is (I1 = F:F, J = det F, μ) with μ = (μ1, μ2, …, μ_n): solvent first, then the
mobile solutes in ``model.names`` order. φ is eliminated by electroneutrality (Eq. 35).
"""
import numpy as np

from . import _ops as op


def elastic_energy(I1, J, N_Omega):
    """W_el, Eq. 26: Neo-Hookean (NΩ/2)(F:F − 3 − 2 ln J)."""
    return 0.5 * N_Omega * (I1 - 3.0 - 2.0 * op.log(J))


def mixing_energy_hat(J, mu1, chi):
    """Legendre transform in C1 of W_mix (Eq. 27) with C1 = J − 1 (Eq. 14):
    (J−1) ln(1−1/J) + χ(1−1/J) − μ1 (J−1)."""
    return (J - 1.0) * op.log1p(-1.0 / J) + chi * (1.0 - 1.0 / J) - mu1 * (J - 1.0)


def _ion_sums(mu, model):
    """a = Σ_{z=+1} e^{μ_m}, b = Σ_{z=−1} e^{μ_m}, n = Σ_{z=0} e^{μ_m} (None when empty)."""
    a = b = n = None
    for m, z in enumerate(model.z):
        e = op.exp(mu[m + 1])
        if z > 0:
            a = e if a is None else a + e
        elif z < 0:
            b = e if b is None else b + e
        else:
            n = e if n is None else n + e
    return a, b, n


def donnan_factor(J, mu, model):
    """x = e^{−φ} from electroneutrality, Eq. 35 (docs/theory.md §4), and s = Σ_ions c_m.

    For monovalent ions Σ z c + q = 0 with q = z_f C_f/J gives a x² + q x − b = 0;
    the root is taken in the form that does not cancel at low salt (|q| ≫ √(ab)).
    Returns (x, s); x is None when the model has no ions.
    """
    a, b, _ = _ion_sums(mu, model)
    q = model.z_f * model.C_f / J
    if a is None and b is None:
        return None, 0.0 * J
    if a is None or b is None:
        raise ValueError("electroneutrality needs ions of both signs in a model with ions")
    s = op.sqrt(q * q + 4.0 * a * b)
    if model.z_f > 0:           # q >= 0: the first form would cancel
        x = 2.0 * b / (q + s)
    else:
        x = (s - q) / (2.0 * a)
    return x, s


def ion_energy_hat(J, mu, model):
    """Ŵ_ion, the Legendre transform of W_sol (Eq. 28) made stationary in φ (Eq. 35):
    −J √(q² + 4ab) − z_f C_f ln x, plus −J e^{μ_m} for each neutral solute."""
    x, s = donnan_factor(J, mu, model)
    _, _, n = _ion_sums(mu, model)
    w = -J * s
    if x is not None and model.C_f != 0.0:
        w = w - model.z_f * model.C_f * op.log(x)
    if n is not None:
        w = w - J * n
    return w


def grand_energy(I1, J, mu, model):
    """Ŵ(F, μ) per dry volume (docs/theory.md §4): W_el + Legendre transforms of W_mix and W_sol.

    ∂Ŵ/∂F = P (Eq. 31a) and −∂Ŵ/∂μ_k = C_k (Eq. 31b–c)."""
    return (elastic_energy(I1, J, model.N_Omega)
            + mixing_energy_hat(J, mu[0], model.chi)
            + ion_energy_hat(J, mu, model))


def nominal_concentrations(J, mu, model):
    """C_k = −∂Ŵ/∂μ_k (Eqs. 14, 31c): C1 = J − 1 and C_m = J e^{μ_m} x^{z_m} (x = e^{−φ})."""
    x, _ = donnan_factor(J, mu, model)
    out = [J - 1.0]
    for m, z in enumerate(model.z):
        c = J * op.exp(mu[m + 1])
        if z > 0:
            c = c * x
        elif z < 0:
            c = c / x
        out.append(c)
    return out


def true_concentrations(J, mu, model):
    """c_k = C_k / J."""
    return [C / J for C in nominal_concentrations(J, mu, model)]


def electric_potential(J, mu, model):
    """φ = −ln x (Eq. 35), in units of kT/e; 0 for a model without ions."""
    x, _ = donnan_factor(J, mu, model)
    return 0.0 * J if x is None else -op.log(x)


def osmotic_pressure(J, mu, model):
    """Π from the solvent potential, Eq. 31b: μ1 = ln(1−1/J) + 1/J + χ/J² + Π − Σ_m c_m."""
    c = true_concentrations(J, mu, model)[1:]
    total = sum(c) if c else 0.0
    return mu[0] - op.log1p(-1.0 / J) - 1.0 / J - model.chi / J ** 2 + total


def stress(F, mu, model):
    """First Piola–Kirchhoff stress P = NΩ(F − F⁻ᵀ) − Π J F⁻ᵀ (Eq. 31a), numpy 3×3."""
    F = np.asarray(F, float)
    J = np.linalg.det(F)
    FinvT = np.linalg.inv(F).T
    return model.N_Omega * (F - FinvT) - osmotic_pressure(J, mu, model) * J * FinvT


def bath_chemical_potentials(c_bath, c_impermeable=0.0):
    """Bath potentials (docs/theory.md §3): μ̄1 = −Σ c̄ (van 't Hoff, impermeable solutes included),
    μ̄_m = ln c̄_m, φ̄ = 0. ``c_bath`` are the mobile solutes' true concentrations."""
    mu1 = -(sum(c_bath) + c_impermeable)
    return [mu1] + [float(np.log(c)) for c in c_bath]


def onsager_coefficients(C, model, cross_diffusion=None):
    """Species mobility matrix L (Eqs. 21–24) of :func:`mobility_form`,
    B(g, s) = Σ_kl L_kl g_k · Cg⁻¹ s_l: L_kl = ½ (B(e_k, e_l) + B(e_l, e_k)) with unit scalar
    gradients (B is symmetric; the mean makes L symmetric to the last bit as well).

    Maxwell–Stefan with solvent friction: L11 = C1, L1m = C_m, L_mn = C_m C_n/C1 + δ_mn d_m C_m.
    Without cross-diffusion: L = diag(C1, d_m C_m). ``C`` are nominal concentrations.
    Returned as a nested list so entries can be CoefficientFunctions (the finite-volume
    reference solvers take their face mobilities from it).
    """
    n = len(C)
    unit = [[1.0 if i == k else 0.0 for i in range(n)] for k in range(n)]
    B = [[mobility_form(unit[k], unit[l], C, None, model, cross_diffusion,
                        pairing=_scalar_pairing)
          for l in range(n)] for k in range(n)]
    return [[0.5 * (B[k][l] + B[l][k]) for l in range(n)] for k in range(n)]


def _scalar_pairing(g, h):
    """g·h of scalar gradients whose coefficients may be arrays (finite-volume faces)."""
    return g * h


def mobility_form(grads, tests, C, metric_inv, model, cross_diffusion=None, pairing=None):
    """B(Grad μ, Grad s) = −Σ_k J_k · Grad s_k, the bilinear form of the kinetics (Eqs. 21–24):
    with the solvent drag D = C1 Grad μ1 + Σ C_m Grad μ_m (docs/theory.md §5),
        B = D · Cg⁻¹ (Grad s1 + Σ (C_m/C1) Grad s_m) + Σ d_m C_m Grad μ_m · Cg⁻¹ Grad s_m,
    and without cross-diffusion B = C1 Grad μ1 · Cg⁻¹ Grad s1 + Σ d_m C_m Grad μ_m · Cg⁻¹ Grad s_m.

    The one home of the kinetics: Φ = ½ B(g, g) (:func:`dissipation_potential`), the nominal
    fluxes J_k = −∂Φ/∂Grad μ_k (:func:`nominal_fluxes`) and the weak form's flux term all come
    from it. Written through the drag so that it never subtracts large numbers (far cheaper
    than Σ_kl L_kl). ``grads``, ``tests``: gradients (numpy vectors or CFs), solvent first;
    ``metric_inv``: Cg⁻¹ on the directions the gradients live in (a scalar in 1D);
    ``pairing(g, h)`` replaces g·Cg⁻¹h where the "gradients" are unit scalars."""
    cross = model.cross_diffusion if cross_diffusion is None else cross_diffusion
    pair = pairing or (lambda g, h: op.quad(g, metric_inv, h))
    n = len(C)
    if cross:
        drag = C[0] * grads[0]
        for m in range(1, n):
            drag = drag + C[m] * grads[m]
        weight = tests[0]
        for m in range(1, n):
            weight = weight + (C[m] / C[0]) * tests[m]
        total = pair(drag, weight)
    else:
        total = C[0] * pair(grads[0], tests[0])
    for m in range(1, n):
        total = total + model.d[m - 1] * C[m] * pair(grads[m], tests[m])
    return total


def dissipation_potential(grads, C, metric_inv, model, cross_diffusion=None):
    """Φ(Grad μ) = ½ B(Grad μ, Grad μ) (docs/theory.md §5, from Eqs. 24a–b):
    1/(2C1)|C1 Grad μ1 + Σ C_m Grad μ_m|² + Σ (d_m C_m/2)|Grad μ_m|², norms in Cg⁻¹."""
    return 0.5 * mobility_form(grads, grads, C, metric_inv, model, cross_diffusion)


def nominal_fluxes(grads, C, metric_inv, model, cross_diffusion=None):
    """Nominal fluxes J_k = −∂Φ/∂Grad μ_k (Eqs. 24a–b), numpy, from :func:`mobility_form`:
    J1 = −Cg⁻¹(C1 Grad μ1 + Σ C_m Grad μ_m), J_m = (C_m/C1) J1 − d_m C_m Cg⁻¹ Grad μ_m."""
    g = [np.atleast_1d(np.asarray(gk, float)) for gk in grads]
    n, dim = len(g), len(g[0])
    out = []
    for k in range(n):
        flux = np.zeros(dim)
        for i in range(dim):
            tests = [np.zeros(dim) for _ in range(n)]
            tests[k][i] = 1.0
            flux[i] = -mobility_form(g, tests, C, metric_inv, model, cross_diffusion)
        out.append(flux)
    return out


def grand_potential_density(I1, J, mu, mu_bar, model):
    """W(F, C) − Σ μ̄_k C_k = Ŵ + Σ (μ_k − μ̄_k) C_k per dry volume (docs/theory.md §4, §6): the free
    energy minus the work of a bath of potentials μ̄; its integral never increases while the
    bath is constant (the Lyapunov functional of the kinetics)."""
    C = nominal_concentrations(J, mu, model)
    W = grand_energy(I1, J, mu, model)
    for k in range(len(C)):
        W = W + (mu[k] - mu_bar[k]) * C[k]
    return W
