"""The PE-gel material model of Zhang, Dehghany & Hu (2020), dimensionless (docs/theory.md §2–5).

Every function takes plain numbers, numpy arrays or NGSolve CoefficientFunctions (via
``ngsgel._ops``), so the weak forms and the numpy solvers evaluate the same expressions.
The state is (I1 = F:F, J = det F, μ) with μ = (μ1, μ2, …, μ_n): solvent first, then the
mobile solutes in ``model.names`` order. Where ``model.closed_form`` holds (monovalent ions,
strong groups) φ is eliminated by electroneutrality in closed form (Eq. 35); otherwise φ is
an argument (``phi``): a field of the weak form, or solved pointwise (:func:`solve_phi`) when
the arguments are numbers or arrays.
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


def dissociation_energy_hat(mu_H, phi, model):
    """Ŵ_dis, the Legendre transform of W_dis (Eq. 29) in the bound protons, made stationary in
    the degree of dissociation α (docs/theory.md §4b): τ weak groups per dry volume with
    dissociation constant Ka, in equilibrium with the gel's H⁺ (c_H = e^{μ_H − φ}):
        acid (z_f = −1, AH ⇌ A⁻ + H⁺):   −τ ln(e^{μ_H} + Ka e^{φ}),
        base (z_f = +1, BH⁺ ⇌ B + H⁺):   −τ ln(Ka + e^{μ_H − φ}).
    −∂/∂μ_H is the bound H (τ(1 − α) or τα), ∂/∂φ the groups' charge z_f τ α."""
    if model.z_f < 0:
        return -model.tau * op.log(op.exp(mu_H) + model.Ka * op.exp(phi))
    return -model.tau * op.log(model.Ka + op.exp(mu_H - phi))


def dissociation_degree(mu_H, phi, model):
    """α, the charged fraction of the weak groups: Ka/(Ka + c_H) (acid), c_H/(Ka + c_H) (base)."""
    c_H = op.exp(mu_H - phi)
    return (model.Ka if model.z_f < 0 else c_H) / (model.Ka + c_H)


def _mu_H(mu, model):
    return mu[1 + model.i_H]


def fixed_charge(mu, phi, model):
    """Nominal charge of the network per dry volume, z_f (C_f + τ α)."""
    Q = model.z_f * model.C_f
    if model.has_weak_groups:
        Q = Q + model.z_f * model.tau * dissociation_degree(_mu_H(mu, model), phi, model)
    return Q


def _free_ions(J, mu, phi, model):
    """J e^{μ_m − z_m φ} of every solute (the free, mobile amounts per dry volume)."""
    return [J * op.exp(mu[m + 1] - z * phi) if z else J * op.exp(mu[m + 1])
            for m, z in enumerate(model.z)]


def tied_concentrations(J, mu, model, phi):
    """Nominal amounts of the tied species (OH⁻: μ_OH = ln Kw − μ_H, water's ionic product),
    J e^{ln K − μ_H − z φ}."""
    return [J * op.exp(lnK - _mu_H(mu, model) - z * phi) for _, z, _, lnK in model.tied]


def _all_ions(J, mu, phi, model):
    """(z, C) of every solute, the tied ones included."""
    pairs = list(zip(model.z, _free_ions(J, mu, phi, model)))
    if model.tied:
        pairs += list(zip((t[1] for t in model.tied), tied_concentrations(J, mu, model, phi)))
    return pairs


def charge_density(J, mu, phi, model):
    """∂Ŵ/∂φ = Σ_m z_m C_m + z_f (C_f + τα), nominal charge per dry volume (Eq. 35's
    electroneutrality sets it to 0); strictly decreasing in φ."""
    rho = fixed_charge(mu, phi, model)
    for z, C in _all_ions(J, mu, phi, model):
        if z:
            rho = rho + z * C
    return rho


def _charge_slope(J, mu, phi, model):
    """∂ρ/∂φ = −Σ z_m² C_m − τ α(1 − α) < 0."""
    slope = 0.0 * J
    for z, C in _all_ions(J, mu, phi, model):
        if z:
            slope = slope - z * z * C
    if model.has_weak_groups:
        alpha = dissociation_degree(_mu_H(mu, model), phi, model)
        slope = slope - model.tau * alpha * (1.0 - alpha)
    return slope


def solve_phi(J, mu, model, tol=1e-15, max_iter=200):
    """φ with :func:`charge_density` = 0 (Eq. 35) for numbers or numpy arrays: Newton on the
    monotone function, safeguarded by bisection on a bracket that always holds the root."""
    if any(op.is_cf(v) for v in [J] + list(mu)):
        raise TypeError("solve_phi takes numbers or arrays; in a weak form φ is a field")
    shape = np.broadcast(J, *mu).shape
    J = np.broadcast_to(np.asarray(J, float), shape)
    mu = [np.broadcast_to(np.asarray(m, float), shape) for m in mu]
    lo, hi = np.full(shape, -1.0), np.full(shape, 1.0)
    for _ in range(60):                     # widen until the bracket holds the sign change
        with np.errstate(over="ignore", invalid="ignore"):
            grow_lo = ~(charge_density(J, mu, lo, model) > 0)
            grow_hi = ~(charge_density(J, mu, hi, model) < 0)
        if not (grow_lo.any() or grow_hi.any()):
            break
        lo, hi = np.where(grow_lo, 2.0 * lo, lo), np.where(grow_hi, 2.0 * hi, hi)
    else:
        raise FloatingPointError("electroneutrality has no root with |φ| < 2^60 kT/e")
    phi = 0.5 * (lo + hi)
    for _ in range(max_iter):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            f = charge_density(J, mu, phi, model)
            lo, hi = np.where(f > 0, phi, lo), np.where(f > 0, hi, phi)
            step = phi - f / _charge_slope(J, mu, phi, model)
        inside = np.isfinite(step) & (step > lo) & (step < hi)
        new = np.where(inside, step, 0.5 * (lo + hi))
        done = np.abs(new - phi) <= tol * np.maximum(1.0, np.abs(phi))
        phi = new
        if np.all(done | (hi - lo <= tol * np.maximum(1.0, np.abs(phi)))):
            break
    return phi if shape else float(phi)


def _phi(J, mu, model, phi):
    """φ of a state: the closed form, the given field, or the pointwise solve."""
    if model.closed_form:
        x, _ = donnan_factor(J, mu, model)
        return None if x is None else -op.log(x)
    return solve_phi(J, mu, model) if phi is None else phi


def ion_energy_hat(J, mu, model, phi=None):
    """Ŵ_ion, the Legendre transform of W_sol (Eq. 28) at stationary φ (Eq. 35):
    −J Σ_m e^{μ_m − z_m φ} + z_f C_f φ + Ŵ_dis, whose φ-derivative is :func:`charge_density`.
    Closed form (monovalent, strong groups): −J √(q² + 4ab) − z_f C_f ln x."""
    if model.closed_form:
        x, s = donnan_factor(J, mu, model)
        _, _, n = _ion_sums(mu, model)
        w = -J * s
        if x is not None and model.has_strong_groups:
            w = w - model.z_f * model.C_f * op.log(x)
        if n is not None:
            w = w - J * n
        return w
    phi = _phi(J, mu, model, phi)
    w = model.z_f * model.C_f * phi
    for _, C in _all_ions(J, mu, phi, model):
        w = w - C
    if model.has_weak_groups:
        w = w + dissociation_energy_hat(_mu_H(mu, model), phi, model)
    return w


def grand_energy(I1, J, mu, model, phi=None):
    """Ŵ(F, μ) per dry volume (docs/theory.md §4): W_el + Legendre transforms of W_mix and W_sol
    (and W_dis); stationary in φ (a maximum).

    ∂Ŵ/∂F = P (Eq. 31a) and −∂Ŵ/∂μ_k = C_k (Eq. 31b–c)."""
    return (elastic_energy(I1, J, model.N_Omega)
            + mixing_energy_hat(J, mu[0], model.chi)
            + ion_energy_hat(J, mu, model, phi))


def mobile_concentrations(J, mu, model, phi=None):
    """The mobile (free) nominal concentrations: C1 = J − 1 and J e^{μ_m − z_m φ}; the
    mobilities of the kinetics (Eqs. 21–24) are made of them."""
    if model.closed_form:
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
    return [J - 1.0] + _free_ions(J, mu, _phi(J, mu, model, phi), model)


def bound_protons(mu, phi, model):
    """H bound to the weak groups per dry volume: τ(1 − α) (acid) or τα (base)."""
    alpha = dissociation_degree(_mu_H(mu, model), phi, model)
    return model.tau * (1.0 - alpha if model.z_f < 0 else alpha)


def nominal_concentrations(J, mu, model, phi=None):
    """C_k = −∂Ŵ/∂μ_k (Eqs. 14, 31c): C1 = J − 1 and C_m = J e^{μ_m} x^{z_m} (x = e^{−φ});
    the proton's C_H counts the bound H as well, less the OH⁻ tied to it (what its balance
    conserves: H⁺ + bound H − OH⁻)."""
    if model.closed_form:
        return mobile_concentrations(J, mu, model)
    phi = _phi(J, mu, model, phi)
    C = mobile_concentrations(J, mu, model, phi)
    if model.has_weak_groups:
        C[1 + model.i_H] = C[1 + model.i_H] + bound_protons(mu, phi, model)
    for C_t in (tied_concentrations(J, mu, model, phi) if model.tied else ()):
        C[1 + model.i_H] = C[1 + model.i_H] - C_t
    return C


def true_concentrations(J, mu, model, phi=None):
    """c_k = C_k / J of the mobile species (free ions)."""
    return [C / J for C in mobile_concentrations(J, mu, model, phi)]


def electric_potential(J, mu, model, phi=None):
    """φ = −ln x (Eq. 35), in units of kT/e; 0 for a model without ions."""
    phi = _phi(J, mu, model, phi)
    return 0.0 * J if phi is None else phi


def osmotic_pressure(J, mu, model, phi=None):
    """Π from the solvent potential, Eq. 31b: μ1 = ln(1−1/J) + 1/J + χ/J² + Π − Σ_m c_m
    (free solutes: bound protons belong to the network)."""
    c = true_concentrations(J, mu, model, phi)[1:]
    if model.tied:
        c += [C / J for C in tied_concentrations(J, mu, model, _phi(J, mu, model, phi))]
    total = sum(c) if c else 0.0
    return mu[0] - op.log1p(-1.0 / J) - 1.0 / J - model.chi / J ** 2 + total


def stress(F, mu, model, phi=None):
    """First Piola–Kirchhoff stress P = NΩ(F − F⁻ᵀ) − Π J F⁻ᵀ (Eq. 31a), numpy 3×3."""
    F = np.asarray(F, float)
    J = np.linalg.det(F)
    FinvT = np.linalg.inv(F).T
    return model.N_Omega * (F - FinvT) - osmotic_pressure(J, mu, model, phi) * J * FinvT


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
    Without cross-diffusion: L = diag(C1, d_m C_m). ``C`` are the mobile nominal
    concentrations (:func:`mobile_concentrations`).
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


def mobility_weights(J, C_mobile, model):
    """The concentrations that weigh the mobilities of :func:`mobility_form`, by the model's
    solvent mobility law (docs/theory.md §5b): "current" and "reference" C_k (the Eulerian
    mobility c_k D_k, THEORY §5), "constant" with C1 replaced by J (a constant Eulerian
    solvent mobility, j1 = −(D1/ΩkT) grad μ1 for a neutral gel; the ions keep c_m D_m)."""
    if model.mobility_law == "constant":
        return [J] + list(C_mobile[1:])
    return C_mobile


def mobility_metric(metric_inv, model):
    """The tensor of the Lagrangian mobilities: Cg⁻¹ (an isotropic Eulerian mobility pulled
    back, "current" and "constant"), or I ("reference": isotropic in the dry body)."""
    return 1.0 if model.mobility_law == "reference" else metric_inv


def mobility_form(grads, tests, C, metric_inv, model, cross_diffusion=None, pairing=None,
                  C_tied=None):
    """B(Grad μ, Grad s) = −Σ_k J_k · Grad s_k, the bilinear form of the kinetics (Eqs. 21–24):
    with the solvent drag D = C1 Grad μ1 + Σ C_m Grad μ_m (docs/theory.md §5),
        B = D · Cg⁻¹ (Grad s1 + Σ (C_m/C1) Grad s_m) + Σ d_m C_m Grad μ_m · Cg⁻¹ Grad s_m,
    and without cross-diffusion B = C1 Grad μ1 · Cg⁻¹ Grad s1 + Σ d_m C_m Grad μ_m · Cg⁻¹ Grad s_m.

    The one home of the kinetics: Φ = ½ B(g, g) (:func:`dissipation_potential`), the nominal
    fluxes J_k = −∂Φ/∂Grad μ_k (:func:`nominal_fluxes`) and the weak form's flux term all come
    from it. Written through the drag so that it never subtracts large numbers (far cheaper
    than Σ_kl L_kl). ``grads``, ``tests``: gradients (numpy vectors or CFs), solvent first;
    ``metric_inv``: Cg⁻¹ on the directions the gradients live in (a scalar in 1D);
    ``pairing(g, h)`` replaces g·Cg⁻¹h where the "gradients" are unit scalars; ``C_tied``:
    the amounts of the tied species (:func:`tied_concentrations`), which move with −Grad μ_H."""
    cross = model.cross_diffusion if cross_diffusion is None else cross_diffusion
    pair = pairing or (lambda g, h: op.quad(g, metric_inv, h))
    d = model.d
    if C_tied:                  # OH⁻: Grad μ_OH = −Grad μ_H, and so for the tests
        h = 1 + model.i_H
        grads = list(grads) + [-1.0 * grads[h]] * len(C_tied)
        tests = list(tests) + [-1.0 * tests[h]] * len(C_tied)
        C = list(C) + list(C_tied)
        d = d + tuple(t[2] for t in model.tied)
    n = len(C)
    drag, weight = C[0] * grads[0], tests[0]
    if op.is_cf(cross) or cross:
        # ``cross`` a Parameter κ of 1 or 0 (realcompiled forms, forms.ParameterModel): one
        # code serves both; κ = 0 leaves the solvent's own term, the form without
        kappa = (lambda x: cross * x) if op.is_cf(cross) else (lambda x: x)
        for m in range(1, n):
            drag = drag + kappa(C[m] * grads[m])
            weight = weight + kappa((C[m] / C[0]) * tests[m])
    total = pair(drag, weight)
    for m in range(1, n):
        total = total + d[m - 1] * C[m] * pair(grads[m], tests[m])
    return total


def dissipation_potential(grads, C, metric_inv, model, cross_diffusion=None, C_tied=None):
    """Φ(Grad μ) = ½ B(Grad μ, Grad μ) (docs/theory.md §5, from Eqs. 24a–b):
    1/(2C1)|C1 Grad μ1 + Σ C_m Grad μ_m|² + Σ (d_m C_m/2)|Grad μ_m|², norms in Cg⁻¹."""
    return 0.5 * mobility_form(grads, grads, C, metric_inv, model, cross_diffusion,
                               C_tied=C_tied)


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


def grand_potential_density(I1, J, mu, mu_bar, model, phi=None):
    """W(F, C) − Σ μ̄_k C_k = Ŵ + Σ (μ_k − μ̄_k) C_k per dry volume (docs/theory.md §4, §6): the free
    energy minus the work of a bath of potentials μ̄; its integral never increases while the
    bath is constant (the Lyapunov functional of the kinetics)."""
    C = nominal_concentrations(J, mu, model, phi)
    W = grand_energy(I1, J, mu, model, phi)
    for k in range(len(C)):
        W = W + (mu[k] - mu_bar[k]) * C[k]
    return W
