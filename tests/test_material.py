"""Material model (THEORY.md §2–5): thermodynamic consistency, Donnan partition, kinetics.

Every check is numerical: finite differences of the grand energy Ŵ(F, μ) against the
closed-form stress and concentrations, high-precision (decimal) references for the Donnan
partition, and the Onsager/dissipation structure of the Maxwell–Stefan kinetics.
"""
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest

from ngsgel import Bath, Gel, Model, Species, material, nacl, salt_bath

SEEDS = (0, 1, 2, 3, 7)
KINDS = ("table1", "axon", "neutral", "uncharged")


# ----------------------------------------------------------------------------- helpers
def random_F(rng):
    """A random admissible deformation gradient: general (non-symmetric), det F > 1.5."""
    while True:
        F = rng.uniform(1.1, 2.6) * np.eye(3) + 0.35 * rng.standard_normal((3, 3))
        if np.linalg.det(F) > 1.5:
            return F


def random_mu(rng, model):
    """Random chemical potentials: μ1 and μ_m = ln c̄_m with c̄_m in [1e-3, 1e-1]
    (deliberately not an electroneutral bath: Ŵ must handle any μ)."""
    mu1 = rng.uniform(-0.3, 0.05)
    return (mu1,) + tuple(np.log(10.0 ** rng.uniform(-3.0, -1.0, model.n_solutes)))


def W_of_F(F, mu, model):
    return material.grand_energy(np.sum(F * F), np.linalg.det(F), mu, model)


def fd_stress(F, mu, model, h=1e-5):
    P = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            E = np.zeros((3, 3))
            E[i, j] = h
            P[i, j] = (W_of_F(F + E, mu, model) - W_of_F(F - E, mu, model)) / (2 * h)
    return P


def ion_G(phi, J, mu, model):
    """The un-condensed ion energy −J Σ_m e^{μ_m − z_m φ} + z_f C_f φ (THEORY.md §4),
    whose stationary value over φ is Ŵ_ion (neutral solutes contribute −J e^{μ_m})."""
    s = sum(math.exp(mu[m + 1] - z * phi) for m, z in enumerate(model.z))
    return -J * s + model.z_f * model.C_f * phi


# ----------------------------------------------------------------- thermodynamics (§4)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", KINDS)
def test_stress_is_derivative_of_grand_energy(kind, seed, model_factory):
    """∂Ŵ/∂F (central differences, F a full 3×3) = P = NΩ(F − F⁻ᵀ) − Π J F⁻ᵀ to 1e-6."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        F, mu = random_F(rng), random_mu(rng, model)
        P = material.stress(F, mu, model)
        P_fd = fd_stress(F, mu, model)
        scale = np.max(np.abs(P))
        assert scale > 1e-3          # a non-trivial, non-equilibrium state
        assert np.max(np.abs(P_fd - P)) <= 1e-6 * scale
        big = np.abs(P) > 1e-2 * scale
        np.testing.assert_allclose(P_fd[big], P[big], rtol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", KINDS)
def test_cauchy_stress_is_symmetric(kind, seed, model_factory):
    """Isotropy: σ = J⁻¹ P Fᵀ is symmetric for a general non-symmetric F."""
    model = model_factory(kind)
    rng = np.random.default_rng(100 + seed)
    F, mu = random_F(rng), random_mu(rng, model)
    sigma = material.stress(F, mu, model) @ F.T / np.linalg.det(F)
    assert np.max(np.abs(sigma - sigma.T)) <= 1e-13 * np.max(np.abs(sigma))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", KINDS)
def test_concentrations_are_minus_dW_dmu(kind, seed, model_factory):
    """−∂Ŵ/∂μ_k (central differences) = C_k (C1 = J − 1 and the solutes) to 1e-6 relative."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        F, mu = random_F(rng), random_mu(rng, model)
        I1, J = np.sum(F * F), np.linalg.det(F)
        C = material.nominal_concentrations(J, mu, model)
        assert C[0] == pytest.approx(J - 1.0, rel=1e-15)
        for k in range(len(mu)):
            h = 1e-4
            mp, mm = list(mu), list(mu)
            mp[k] += h
            mm[k] -= h
            dW = (material.grand_energy(I1, J, mp, model)
                  - material.grand_energy(I1, J, mm, model)) / (2 * h)
            assert C[k] > 0
            assert abs(-dW - C[k]) <= 1e-6 * C[k], (k, -dW, C[k])


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", KINDS)
def test_electroneutrality_is_stationarity_in_phi(kind, seed, model_factory):
    """∂Ŵ/∂φ = Σ z_m C_m + z_f C_f = 0 (1e-12); Ŵ_ion is the stationary value of
    −J Σ e^{μ−zφ} + z_f C_f φ at φ = electric_potential, which is its maximum."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        F, mu = random_F(rng), random_mu(rng, model)
        J = np.linalg.det(F)
        C = material.nominal_concentrations(J, mu, model)
        charge = sum(z * Cm for z, Cm in zip(model.z, C[1:])) + model.z_f * model.C_f
        scale = sum(abs(z) * Cm for z, Cm in zip(model.z, C[1:])) + model.C_f
        assert abs(charge) <= 1e-12 * scale
        phi = float(material.electric_potential(J, mu, model))
        # C_m = J e^{μ_m − z_m φ}: the concentrations are Boltzmann-distributed in φ
        for m, z in enumerate(model.z):
            assert C[m + 1] == pytest.approx(J * math.exp(mu[m + 1] - z * phi), rel=1e-13)
        G0 = ion_G(phi, J, mu, model)
        assert material.ion_energy_hat(J, mu, model) == pytest.approx(G0, rel=1e-12, abs=1e-15)
        h = 1e-4
        dG = (ion_G(phi + h, J, mu, model) - ion_G(phi - h, J, mu, model)) / (2 * h)
        # FD of a function whose slope terms are O(scale): truncation ~h² scale, roundoff ~eps|G|/h
        assert abs(dG) <= 1e-7 * scale + 1e-11 * abs(G0) / h
        if any(model.z):
            assert ion_G(phi + 1e-2, J, mu, model) < G0
            assert ion_G(phi - 1e-2, J, mu, model) < G0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", KINDS)
def test_osmotic_pressure_is_minus_dW_dJ(kind, seed, model_factory):
    """Π from Eq. 31b agrees with −∂(Ŵ − W_el)/∂J (central differences), so the Π used by
    the equilibrium solver is the same as the one hidden in ∂Ŵ/∂F."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    F, mu = random_F(rng), random_mu(rng, model)
    J = np.linalg.det(F)

    def rest(J):
        return (material.mixing_energy_hat(J, mu[0], model.chi)
                + material.ion_energy_hat(J, mu, model))

    h = 1e-5 * J
    dW = (rest(J + h) - rest(J - h)) / (2 * h)
    Pi = material.osmotic_pressure(J, mu, model)
    assert -dW == pytest.approx(Pi, rel=1e-6, abs=1e-9)


# --------------------------------------------------------------------- Donnan (§3–4)
def _donnan_reference(c0, cF, zF, prec=80):
    """c± = ½(√(c_F² + 4c₀²) ∓ z_F c_F) in 80-digit decimal arithmetic (no cancellation
    issue at that precision), from the exact binary values of the float inputs."""
    with localcontext() as ctx:
        ctx.prec = prec
        c0, cF = Decimal(c0), Decimal(cF)
        s = (cF * cF + 4 * c0 * c0).sqrt()
        return float((s - zF * cF) / 2), float((s + zF * cF) / 2)


@pytest.mark.parametrize("z_f", (+1, -1))
@pytest.mark.parametrize("c_mM", (1e-6, 1e-3, 1.0, 100.0, 1000.0))
@pytest.mark.parametrize("J", (1.5, 30.0, 1e4))
def test_donnan_partition_one_to_one_salt(z_f, c_mM, J):
    """True concentrations in the gel equal the Donnan partition to 1e-10 relative, even at
    1e-6 mM where the co-ion is ~1e-18 and the naive formula cancels to nothing."""
    gel = Gel(N_Omega=1.75e-3, chi=0.206, C_f_mM=9.67e26 / 6.02214076e23, z_f=z_f)
    model = Model(gel, nacl())
    state = model.bath_state(salt_bath(c_mM))
    c0 = state.c[0]
    cF = model.C_f / J
    c_plus, c_minus = material.true_concentrations(J, state.mu, model)[1:]
    ref_plus, ref_minus = _donnan_reference(c0, cF, z_f)
    for got, ref in ((c_plus, ref_plus), (c_minus, ref_minus)):
        assert np.isfinite(got) and got > 0
        assert abs(got - ref) <= 1e-10 * ref, (got, ref)
    # Donnan product c+ c− = c0² and the Donnan potential φ = asinh(z_F c_F / (2 c0))
    assert c_plus * c_minus == pytest.approx(c0 * c0, rel=1e-12)
    phi = float(material.electric_potential(J, state.mu, model))
    assert phi == pytest.approx(math.asinh(z_f * cF / (2 * c0)), rel=1e-12)
    assert np.sign(phi) == z_f      # a positive network raises φ and attracts anions
    if c_mM == 1e-6 and J < 1e3:
        # the test case is a real cancellation trap: the naive float formula is useless here
        s = math.sqrt(cF * cF + 4 * c0 * c0)
        naive_co = 0.5 * (s - cF)
        ref_co = ref_plus if z_f > 0 else ref_minus
        assert abs(naive_co - ref_co) > 1e-3 * ref_co


def test_donnan_osmotic_pressure_far_field():
    """Π of a huge gel: ion part √(c_F² + 4c₀²) − 2c₀ (Donnan); an impermeable solute in the
    bath lowers Π by exactly its concentration (van 't Hoff, §3)."""
    model = Model(Gel(N_Omega=1e-3, chi=0.3, C_f_mM=100.0, z_f=-1), nacl())
    J = 50.0
    st = model.bath_state(salt_bath(20.0))
    st_is = model.bath_state(Bath({"Na": 20.0, "Cl": 20.0}, {"IS": 300.0}))
    c0, cF = st.c[0], model.C_f / J
    mix = -math.log1p(-1 / J) - 1 / J - model.chi / J ** 2
    expected = mix + math.sqrt(cF ** 2 + 4 * c0 ** 2) - 2 * c0
    assert material.osmotic_pressure(J, st.mu, model) == pytest.approx(expected, rel=1e-9)
    dPi = material.osmotic_pressure(J, st_is.mu, model) - material.osmotic_pressure(J, st.mu, model)
    assert dPi == pytest.approx(-model.scales.conc_from_mM(300.0), rel=1e-10)
    # the impermeable solute never enters the gel: ion concentrations are unchanged
    assert material.true_concentrations(J, st_is.mu, model)[1:] == pytest.approx(
        material.true_concentrations(J, st.mu, model)[1:], rel=1e-15)


def test_bath_chemical_potentials():
    mu = material.bath_chemical_potentials([0.01, 0.02, 0.03], 0.004)
    assert mu[0] == pytest.approx(-0.064, rel=1e-15)
    assert mu[1:] == pytest.approx([math.log(0.01), math.log(0.02), math.log(0.03)], rel=1e-15)


# ----------------------------------------------------------------------- kinetics (§5)
def _random_kinetic_state(rng, model, dim):
    F = random_F(rng)
    mu = random_mu(rng, model)
    J = np.linalg.det(F)
    C = [float(c) for c in material.nominal_concentrations(J, mu, model)]
    if dim == 1:
        lz = F[2, 2]
        metric = 1.0 / lz ** 2
        grads = [float(g) for g in rng.standard_normal(len(C))]
    else:
        metric = np.linalg.inv(F.T @ F)
        grads = [rng.standard_normal(3) for _ in C]
    return F, C, metric, grads


def _quad(g, M, h):
    return float(np.atleast_1d(g) @ np.atleast_2d(M) @ np.atleast_1d(h))


@pytest.mark.parametrize("cross", (True, False))
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ("table1", "axon", "neutral"))
def test_onsager_matrix_symmetric_positive_definite(kind, seed, cross, model_factory):
    model = model_factory(kind, cross_diffusion=cross)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        _, C, _, _ = _random_kinetic_state(rng, model, 3)
        L = np.array(material.onsager_coefficients(C, model), float)
        n = len(C)
        assert L.shape == (n, n)
        np.testing.assert_array_equal(L, L.T)
        eig = np.linalg.eigvalsh(L)
        assert eig.min() > 0
        np.linalg.cholesky(L)
        # entries as in THEORY.md §5
        assert L[0, 0] == C[0]
        for m in range(1, n):
            for k in range(1, n):
                expect = (C[m] * C[k] / C[0] if cross else 0.0) + (
                    model.d[m - 1] * C[m] if m == k else 0.0)
                assert L[m, k] == pytest.approx(expect, rel=1e-14, abs=0.0)
            assert L[0, m] == pytest.approx(C[m] if cross else 0.0, rel=1e-15, abs=0.0)


@pytest.mark.parametrize("dim", (1, 3))
@pytest.mark.parametrize("cross", (True, False))
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ("table1", "axon", "neutral"))
def test_dissipation_potential_and_fluxes(kind, seed, cross, dim, model_factory):
    """Φ = ½ Σ L_kl g_k·Cg⁻¹ g_l ≥ 0, and J_k = −∂Φ/∂g_k (central differences) = −Σ L_kl Cg⁻¹ g_l."""
    model = model_factory(kind, cross_diffusion=cross)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        _, C, M, g = _random_kinetic_state(rng, model, dim)
        L = np.array(material.onsager_coefficients(C, model), float)
        n = len(C)
        phi = material.dissipation_potential(g, C, M, model)
        ref = 0.5 * sum(L[k, l] * _quad(g[k], M, g[l]) for k in range(n) for l in range(n))
        assert phi > 0
        assert phi == pytest.approx(ref, rel=1e-12)
        fluxes = material.nominal_fluxes(g, C, M, model)
        assert len(fluxes) == n
        for k in range(n):
            Jk_L = -sum(L[k, l] * (np.atleast_2d(M) @ np.atleast_1d(g[l])) for l in range(n))
            np.testing.assert_allclose(fluxes[k], Jk_L, rtol=1e-12,
                                       atol=1e-14 * np.max(np.abs(Jk_L)))
            # −∂Φ/∂g_k, component by component (Φ is quadratic: central FD is exact up to roundoff)
            gk = np.atleast_1d(np.asarray(g[k], float))
            h = 1e-3 * max(1.0, np.max(np.abs(gk)))
            dphi = np.zeros(gk.size)
            for a in range(gk.size):
                gp, gm = list(g), list(g)
                e = np.zeros(gk.size)
                e[a] = h
                gp[k] = (gk + e) if dim > 1 else float(gk[0] + h)
                gm[k] = (gk - e) if dim > 1 else float(gk[0] - h)
                dphi[a] = (material.dissipation_potential(gp, C, M, model)
                           - material.dissipation_potential(gm, C, M, model)) / (2 * h)
            np.testing.assert_allclose(np.atleast_1d(fluxes[k]), -dphi, rtol=1e-7,
                                       atol=1e-9 * np.max(np.abs(dphi)))
        # zero gradients dissipate nothing
        zero = [0.0 * np.asarray(gk) for gk in g]
        assert material.dissipation_potential(zero, C, M, model) == 0.0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ("table1", "axon", "neutral"))
def test_explicit_switch_equals_model_switch(kind, seed, model_factory):
    """cross_diffusion=... passed to the functions overrides model.cross_diffusion."""
    m_on, m_off = model_factory(kind, True), model_factory(kind, False)
    assert m_on.with_(cross_diffusion=False).cross_diffusion is False
    rng = np.random.default_rng(seed)
    _, C, M, g = _random_kinetic_state(rng, m_on, 3)
    for fn in (material.dissipation_potential, material.nominal_fluxes):
        a = fn(g, C, M, m_on, cross_diffusion=False)
        b = fn(g, C, M, m_off)
        np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float))
    np.testing.assert_array_equal(
        np.array(material.onsager_coefficients(C, m_on, cross_diffusion=False), float),
        np.array(material.onsager_coefficients(C, m_off), float))


@pytest.mark.parametrize("dim", (1, 3))
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ("table1", "axon"))
def test_solvent_flux_coupling_switch(kind, seed, dim, model_factory):
    """Without cross-diffusion J1 depends on Grad μ1 only and J_m on Grad μ_m only;
    with cross-diffusion changing the ion gradients changes J1 (ions drag solvent)."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    _, C, M, g = _random_kinetic_state(rng, model, dim)
    g2 = [g[0]] + [gk + (rng.standard_normal(np.shape(gk)) if dim > 1 else rng.standard_normal())
                   for gk in g[1:]]
    off1 = material.nominal_fluxes(g, C, M, model, cross_diffusion=False)
    off2 = material.nominal_fluxes(g2, C, M, model, cross_diffusion=False)
    np.testing.assert_array_equal(off1[0], off2[0])
    for m in range(1, len(C)):
        own = -model.d[m - 1] * C[m] * (np.atleast_2d(M) @ np.atleast_1d(g[m]))
        np.testing.assert_allclose(off1[m], own, rtol=1e-14)
    on1 = material.nominal_fluxes(g, C, M, model, cross_diffusion=True)
    on2 = material.nominal_fluxes(g2, C, M, model, cross_diffusion=True)
    dJ1 = np.atleast_1d(on2[0] - on1[0])
    expected = -(np.atleast_2d(M) @ sum(C[m] * (np.atleast_1d(g2[m]) - np.atleast_1d(g[m]))
                                         for m in range(1, len(C))))
    assert np.linalg.norm(dJ1) > 1e-6
    np.testing.assert_allclose(dJ1, expected, rtol=1e-9, atol=1e-12 * np.linalg.norm(expected))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ("table1", "axon", "neutral"))
def test_nominal_fluxes_are_pull_back_of_current_fluxes(kind, seed, model_factory):
    """THEORY.md §5: current fluxes j1 = −(c1 grad μ1 + Σ c_m grad μ_m),
    j_m = (c_m/c1) j1 − d_m c_m grad μ_m with grad = F⁻ᵀ Grad, pulled back by J F⁻¹."""
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    F, C, M, G = _random_kinetic_state(rng, model, 3)
    J = np.linalg.det(F)
    Finv = np.linalg.inv(F)
    c = [Ck / J for Ck in C]
    grad = [Finv.T @ Gk for Gk in G]
    j1 = -(c[0] * grad[0] + sum(c[m] * grad[m] for m in range(1, len(c))))
    j = [j1] + [c[m] / c[0] * j1 - model.d[m - 1] * c[m] * grad[m] for m in range(1, len(c))]
    nominal = material.nominal_fluxes(G, C, M, model)
    for k in range(len(c)):
        np.testing.assert_allclose(nominal[k], J * Finv @ j[k], rtol=1e-10,
                                   atol=1e-12 * np.linalg.norm(J * Finv @ j[k]))


def test_solvent_only_model_kinetics():
    model = Model(Gel(N_Omega=1e-2, chi=0.4), ())
    C = [3.0]
    L = material.onsager_coefficients(C, model)
    assert np.array(L, float).tolist() == [[3.0]]
    g = [np.array([0.1, -0.2, 0.3])]
    M = np.diag([0.5, 0.25, 1.0])
    assert material.dissipation_potential(g, C, M, model) == pytest.approx(
        0.5 * 3.0 * (0.5 * 0.01 + 0.25 * 0.04 + 0.09), rel=1e-14)
    np.testing.assert_allclose(material.nominal_fluxes(g, C, M, model)[0], -3.0 * M @ g[0],
                               rtol=1e-15)


# ---------------------------------------------------------------------- NGSolve path
@pytest.fixture(scope="module")
def ng_point():
    ngsolve = pytest.importorskip("ngsolve")
    from netgen.geom2d import unit_square
    mesh = ngsolve.Mesh(unit_square.GenerateMesh(maxh=0.5))
    # a MeshPoint does not keep its mesh alive (evaluating it after the mesh is collected
    # segfaults): yield, so that `mesh` lives as long as the fixture
    yield ngsolve, mesh(0.3, 0.3)
    del mesh


def _close(a, b, rel=1e-12):
    return abs(a - b) <= rel * abs(b)


@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("kind", KINDS)
def test_ngsolve_coefficient_functions_match_numpy(kind, seed, ng_point, model_factory):
    ng, pt = ng_point
    model = model_factory(kind)
    rng = np.random.default_rng(seed)
    F, mu = random_F(rng), random_mu(rng, model)
    I1, J = float(np.sum(F * F)), float(np.linalg.det(F))
    mu_cf = [ng.CF(m) for m in mu]
    # constants
    w_cf = material.grand_energy(ng.CF(I1), ng.CF(J), mu_cf, model)
    assert isinstance(w_cf, ng.CoefficientFunction)
    assert _close(w_cf(pt), material.grand_energy(I1, J, mu, model))
    # spatially varying J (evaluated at x = 0.3) and mixed CF / float arguments
    J_var = J - 0.3 + ng.x
    assert _close(material.grand_energy(I1, J_var, mu, model)(pt),
                  material.grand_energy(I1, J, mu, model))
    for fn in (material.osmotic_pressure, material.electric_potential):
        assert _close(fn(ng.CF(J), mu_cf, model)(pt), float(fn(J, mu, model)))
    for a, b in zip(material.nominal_concentrations(ng.CF(J), mu_cf, model),
                    material.nominal_concentrations(J, mu, model)):
        assert _close(a(pt), b)


@pytest.mark.parametrize("cross", (True, False))
def test_ngsolve_dissipation_matches_numpy(cross, ng_point, axon_model):
    ng, pt = ng_point
    model = axon_model.with_(cross_diffusion=cross)
    rng = np.random.default_rng(5)
    F, mu = random_F(rng), random_mu(rng, model)
    J = np.linalg.det(F)
    C = [float(c) for c in material.nominal_concentrations(J, mu, model)]
    M2 = np.linalg.inv(F[:2, :2].T @ F[:2, :2])          # a 2D (plane-strain) block
    g = [rng.standard_normal(2) for _ in C]
    ref = material.dissipation_potential(g, C, M2, model)
    g_cf = [ng.CF(tuple(gk)) for gk in g]
    C_cf = [ng.CF(c) for c in C]
    M_cf = ng.CF(tuple(M2.ravel()), dims=(2, 2))
    assert _close(material.dissipation_potential(g_cf, C_cf, M_cf, model)(pt), ref)
    # 1D: scalar metric as CF
    g1 = [float(v) for v in rng.standard_normal(len(C))]
    ref1 = material.dissipation_potential(g1, C, 0.7, model)
    got1 = material.dissipation_potential([ng.CF(v) for v in g1], C_cf, ng.CF(0.7), model)(pt)
    assert _close(got1, ref1)
    L_cf = material.onsager_coefficients(C_cf, model)
    L = material.onsager_coefficients(C, model)
    for k in range(len(C)):
        for l in range(len(C)):
            assert _close(L_cf[k][l](pt), L[k][l])


def test_ngsolve_dissipation_with_numpy_metric(ng_point, axon_model):
    """_ops.quad documents 'minv may be ... a numpy matrix' also for CF gradients."""
    ng, pt = ng_point
    C = [1.0, 0.01, 0.02, 0.03]
    M2 = np.array([[0.5, 0.1], [0.1, 0.3]])
    g = [np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([0.0, 0.4]), np.array([1.0, 0.0])]
    ref = material.dissipation_potential(g, C, M2, axon_model)
    got = material.dissipation_potential([ng.CF(tuple(v)) for v in g], C, M2, axon_model)(pt)
    assert _close(got, ref)
