"""Reference solver C (ngsgel.reference.swelling): neutral-gel film on a substrate and long
cylinder, Hong et al. (2008) gel NΩ = 1e-3, χ = 0.4, bath μ̄: −0.01 → 0 at t = 0+.

Checks: homogeneous equilibria (stress free, cross-checked with the general stress formula),
long-time limits = equilibria (1e-10), self-convergence in the mesh (observed order ≈ 2) and
in rtol, discrete volume conservation V(t) − V(0) = ∫ influx, monotone swelling, the
ordering of the three mobility laws, the Boltzmann similarity solution and Terzaghi's series
(film), the film limit of the early-time cylinder, zero net axial force (cylinder).
The measured numbers are printed (pytest -s).  Times in dry-size²/D1.

The full verification (mesh and rtol convergence, the cylinder's long-time limit, ~2.5 min)
runs with NGSGEL_REFERENCE_FULL=1; the default run keeps the fast checks (CI's 15 min).
"""
import os
from functools import lru_cache

import numpy as np
import pytest

from ngsgel.reference import swelling as sw

FULL = os.environ.get("NGSGEL_REFERENCE_FULL") == "1"
full_only = pytest.mark.skipif(not FULL, reason="the full verification: NGSGEL_REFERENCE_FULL=1")
NO, CHI = 1e-3, 0.4
MU0, MU1 = -0.01, 0.0
LAWS = sw.MOBILITY_LAWS
# the swelling is in progress at all these times for all three laws (film and cylinder):
# D_eff ~ 5e-4 … 3e-2 D1, so the front reaches the substrate/axis at t ~ 1e2 … 1e3
T_PROGRESS = np.array([1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0])
T_LONG = 1e7
T_ALL = np.concatenate([[0.0], T_PROGRESS, [1e3, T_LONG]])
MU_15 = sw.free_swelling_mu(NO, CHI, 1.5)      # λf = 1.5 case: starts isotropic, λ3 = 1.5
FILM_CASES = {"lf1": (1.0, MU0), "lf1.5": (1.5, MU_15)}


@lru_cache(maxsize=None)
def film(case, law, n=100, rtol=1e-8):
    lf, mub = FILM_CASES[case]
    return sw.solve_film(NO, CHI, lf, mub, MU1, law, n_cells=n, rtol=rtol, t_out=T_ALL)


@lru_cache(maxsize=None)
def cylinder(law, n=24, rtol=1e-8):
    return sw.solve_long_cylinder(NO, CHI, MU0, MU1, law, n_cells=n, rtol=rtol, t_out=T_ALL)


def _table(title, t, rows):
    print(f"\n{title}")
    print("  t        " + " ".join(f"{x:>10.0e}" for x in t))
    for name, vals in rows:
        print(f"  {name:<8s} " + " ".join(f"{x:>10.3e}" for x in vals))


# --------------------------------------------------------------------------------------
def _piola(F, mu):
    """P = NΩ(F − F⁻ᵀ) − Π J F⁻ᵀ with Π = μ − f(J) (general 3×3 form)."""
    J = np.linalg.det(F)
    FiT = np.linalg.inv(F).T
    Pi = mu - sw.mixing_potential(J, CHI)
    return NO * (F - FiT) - Pi * J * FiT


def test_equilibria_are_stress_free():
    for lf in (1.0, 1.5, 2.0):
        for mu in (MU0, MU1, MU_15):
            l3 = sw.equilibrium_film(NO, CHI, lf, mu)
            assert abs(sw.film_mu(NO, CHI, lf, l3) - mu) < 1e-16
            P = _piola(np.diag([lf, lf, l3]), mu)
            assert abs(P[2, 2]) < 1e-15
    for mu in (MU0, MU1):
        lam = sw.equilibrium_free_swelling(NO, CHI, mu)
        assert np.max(np.abs(_piola(lam * np.eye(3), mu))) < 1e-15
        # a film held at its free-swelling stretch stays isotropic
        assert abs(sw.equilibrium_film(NO, CHI, lam, mu) - lam) < 1e-12
    lam15 = sw.equilibrium_free_swelling(NO, CHI, MU_15)
    assert abs(lam15 - 1.5) < 1e-13
    # the derivative of the cancellation-free difference
    J1, J2 = 4.2, 4.2 + 1e-9
    d = sw.mixing_potential_difference(J1, J2, CHI)
    assert abs(d / (J1 - J2) - sw.mixing_potential_prime(J1, CHI)) < 1e-8
    print(f"\nλ3 film (λf = 1): {sw.equilibrium_film(NO, CHI, 1.0, MU0):.12f} → "
          f"{sw.equilibrium_film(NO, CHI, 1.0, MU1):.12f};  free swelling λ: "
          f"{sw.equilibrium_free_swelling(NO, CHI, MU0):.12f} → "
          f"{sw.equilibrium_free_swelling(NO, CHI, MU1):.12f};  μ(λ = 1.5) = {MU_15:.12e}")


def test_material_module_agrees():
    """Cross-check of the constitutive law written here with ngsgel.material (no ions)."""
    material = pytest.importorskip("ngsgel.material")
    from ngsgel import Gel, Model
    model = Model(Gel(N_Omega=NO, chi=CHI, C_f_mM=0.0, z_f=-1), ())
    for lam in (1.3, 2.0, 2.7):
        F = np.diag([lam, 1.1 * lam, 0.9 * lam])
        P_mat = material.stress(F, [0.003], model)
        assert np.allclose(P_mat, _piola(F, 0.003), rtol=1e-12, atol=1e-17)


# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", [pytest.param(c, marks=full_only) if c != "lf1" else c
                                  for c in FILM_CASES])
def test_film_long_time_limit(case):
    for law in LAWS:
        r = film(case, law)
        assert r.t[-1] == T_LONG
        assert abs(r.H[-1] - r.H_inf) < 1e-10, (law, r.H[-1] - r.H_inf)
        assert abs(r.V[-1] - r.V_inf) < 1e-10 * r.V_inf
        assert abs(r.H[0] - r.H0) < 1e-13
    lf, mub = FILM_CASES[case]
    print(f"\n{case}: H0 = {r.H0:.12f}, H∞ = {r.H_inf:.12f} (λf = {lf}, μ_before = {mub:.6e})")


@full_only
def test_cylinder_long_time_limit_and_axial_force():
    lam_inf = sw.equilibrium_free_swelling(NO, CHI, MU1)
    for law in LAWS:
        r = cylinder(law)
        assert abs(r.a[-1] - lam_inf) < 1e-10 and abs(r.lambda_z[-1] - lam_inf) < 1e-10
        assert abs(r.V[-1] - lam_inf ** 3) < 1e-10 * lam_inf ** 3
        assert abs(r.a[0] - r.lambda0) < 1e-13 and abs(r.lambda_z[0] - r.lambda0) < 1e-13
        # discrete net axial force Σ A_i P_zz,i and the radial equilibrium: round-off
        assert np.max(np.abs(r.axial_force)) < 1e-13, r.axial_force
        assert np.max(r.radial_residual) < 1e-12, r.radial_residual
        assert np.all(np.diff(r.lambda_z) > 0) and np.all(np.diff(r.a) > 0)
    print(f"\ncylinder λ0 = {r.lambda0:.12f} → λ∞ = {lam_inf:.12f}; max |axial force|/(NΩΣA) "
          f"= {np.max(np.abs(r.axial_force)):.1e}")


# --------------------------------------------------------------------------------------
def _orders(values):
    """Observed orders log2(|d_k|/|d_{k+1}|) of successive differences (rows: levels)."""
    d = np.diff(np.asarray(values), axis=0)
    return d, np.log2(np.abs(d[:-1]) / np.abs(d[1:]))


@full_only
@pytest.mark.parametrize("case", list(FILM_CASES))
def test_film_mesh_convergence(case):
    ns = (50, 100, 200, 400) if case == "lf1" else (50, 100, 200)
    runs = [film(case, "current", n, 1e-9) for n in ns]
    sel = slice(1, 1 + T_PROGRESS.size)
    H = [r.H[sel] for r in runs]
    d, p = _orders(H)
    _table(f"film {case} 'current': H differences between meshes n → 2n", T_PROGRESS,
           [(f"{a}-{2*a}", np.abs(x)) for a, x in zip(ns, d)] +
           [(f"order{k}", x) for k, x in enumerate(p)])
    assert np.all((p[-1] > 1.9) & (p[-1] < 2.1)), p
    err = np.abs(d[-1]) / 3.0                   # Richardson estimate of the finest error
    assert np.all(err / H[-1] < (1e-5 if ns[-1] >= 400 else 1e-4))
    print(f"  est. rel. error n={ns[-1]}:", " ".join(f"{x:.1e}" for x in err / H[-1]))


@full_only
def test_film_rtol_convergence():
    rt = (1e-6, 1e-8, 1e-10)
    runs = [film("lf1", "current", 100, r) for r in rt]
    sel = slice(1, 1 + T_PROGRESS.size)
    d = np.abs(np.diff([r.H[sel] for r in runs], axis=0))
    _table("film lf1 'current', n=100: H differences rtol → rtol/100", T_PROGRESS,
           [("1e-6/-8", d[0]), ("1e-8/-10", d[1])])
    assert np.max(d[1]) < 1e-9 and np.max(d[1]) < 0.1 * np.max(d[0])


@full_only
def test_cylinder_mesh_convergence():
    ns = (16, 32, 64)
    runs = [cylinder("current", n) for n in ns]
    sel = slice(1, 1 + T_PROGRESS.size)
    rows = []
    for name in ("V", "a", "lambda_z"):
        vals = [getattr(r, name)[sel] for r in runs]
        d, p = _orders(vals)
        rows += [(f"d{name}", np.abs(d[-1])), (f"p_{name}", p[0])]
        assert np.all((p[0] > 1.6) & (p[0] < 2.4)), (name, p)
    _table("cylinder 'current': differences n=32→64 and observed order (16/32/64)",
           T_PROGRESS, rows)
    r1, r2 = cylinder("current", 32, 1e-8), cylinder("current", 32, 1e-6)
    assert np.max(np.abs(r1.V - r2.V)) < 1e-6


# --------------------------------------------------------------------------------------
@full_only
def test_volume_conservation_and_monotone_swelling():
    worst = 0.0
    for law in LAWS:
        for r in [film(c, law) for c in FILM_CASES] + [cylinder(law)]:
            V0 = r.V[0]
            dev = np.max(np.abs(r.V - V0 - r.influx))
            worst = max(worst, dev)
            assert dev < 1e-12 * r.V_inf
            assert np.all(np.diff(r.V) > 0) and np.all(r.V < r.V_inf + 1e-12)
    print(f"\nmax |V(t) − V(0) − ∫ influx dt| = {worst:.1e}")


@full_only
def test_mobility_law_ordering():
    """reference > constant > current at every time of the transient.

    Along the diffusion direction n the three laws give M_nn = C1/λn² (current), J/λn²
    (constant) and C1 (reference).  J > C1 always, so 'constant' > 'current'; and in a
    swelling gel λn² > J/C1 = J/(J − 1) (λ3 ≥ 1.5, λr ≥ 1.6 here while J/(J − 1) ≤ 1.5), so
    'reference' has the largest mobility: it measures the solvent-potential gradient and the
    flux on the dry configuration and ignores that the gel has become λn times thicker (the
    same μ drop acts over a λn times longer current path, through a cross-section that has
    not grown in the n direction) — Cg⁻¹_nn = 1/λn² < 1.  All three swell monotonically
    toward the same equilibrium, so the faster law is ahead at every time."""
    sel = slice(1, 1 + T_PROGRESS.size)
    rows = []
    for label, runs, q in ([("film lf1", [film("lf1", l) for l in LAWS], "H"),
                            ("film lf1.5", [film("lf1.5", l) for l in LAWS], "H"),
                            ("cylinder", [cylinder(l) for l in LAWS], "V")]):
        cur, con, ref = (getattr(r, q)[sel] - getattr(r, q)[0] for r in runs)
        assert np.all(ref > con) and np.all(con > cur), label
        rows += [(f"{label[:5]}{label[-3:]} r/c", ref / cur), ("  k/c", con / cur)]
    _table("swelling ΔH (film) or ΔV (cylinder): reference/current, constant/current",
           T_PROGRESS, rows)


# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("law", [pytest.param(law, marks=full_only) if law != "current"
                                 else law for law in LAWS])
def test_film_early_time_similarity(law):
    """H − H0 = k √t while the diffusion length ≪ 1; k from the independent Boltzmann ODE."""
    k, tail = sw.film_similarity_constant(NO, CHI, 1.0, MU0, MU1, law)
    assert tail < 1e-15
    t = T_PROGRESS[:3]
    idx = slice(1, 4)
    ks = [(film("lf1", law, n, 1e-9).H[idx] - film("lf1", law, n, 1e-9).H0) / np.sqrt(t)
          for n in (100, 200)]
    k_ex = ks[1] + (ks[1] - ks[0]) / 3.0                # Richardson (order 2)
    print(f"\n{law}: k = {k:.10f}; film n=200: {ks[1]}; extrapolated: {k_ex}")
    assert np.all(np.abs(ks[1] / k - 1.0) < 1e-3)
    assert np.all(np.abs(k_ex / k - 1.0) < 5e-6)


def test_film_small_jump_matches_terzaghi():
    """Linearised film (μ̄: −1e-8 → 0): U(t) = Terzaghi's one-sided drainage series with
    D = M m'(λ3)/λf² (dry coordinate), second-order convergence to it."""
    D = sw.film_linear_diffusivity(NO, CHI, 1.0, MU1, "current")
    t = np.array([0.01, 0.1, 0.3, 1.0]) / D
    errs = []
    for n in (100, 200):
        r = sw.solve_film(NO, CHI, 1.0, -1e-8, MU1, "current", n_cells=n, rtol=1e-10,
                          t_out=t)
        U = (r.H - r.H0) / (r.H_inf - r.H0)
        errs.append(np.abs(U - sw.terzaghi_fraction(D, t)))
    print(f"\nD_eff = {D:.6e}; |U − U_Terzaghi| n=100: {errs[0]}, n=200: {errs[1]}")
    assert np.max(errs[1]) < 5e-5
    assert np.all(errs[1] < 0.35 * errs[0])


@full_only
def test_cylinder_early_time_is_a_film():
    """While the diffusion length δ ≪ 1 the skin of the cylinder is a film bonded at
    λθ = λz = λ0: ΔV_cyl = 2 λ0² ΔH_film(λf = λ0) (1 + O(δ))."""
    lam0 = sw.equilibrium_free_swelling(NO, CHI, MU0)
    rf = sw.solve_film(NO, CHI, lam0, MU0, MU1, "current", n_cells=400, rtol=1e-10,
                       t_out=T_ALL[:3])
    V = [cylinder("current", n).V[:3] for n in (32, 64)]
    Vx = V[1] + (V[1] - V[0]) / 3.0
    ratio = (Vx[1:] - Vx[0]) / (rf.V[1:] - rf.V[0]) / 2.0
    print(f"\nΔV_cyl / (2 ΔV_film) at t = 1e-3, 1e-2: {ratio}")
    assert abs(ratio[0] - 1.0) < 2e-3
    assert abs(ratio[1] - 1.0) > abs(ratio[0] - 1.0)       # the deviation grows with δ


# --------------------------------------------------------------------------------------
def _asymptotic_ratio(x1, x2, ref):
    """|X_n − ref| / (|X_n − X_{n/2}|/3): 1 when ref is the limit and the error ∝ 1/n²."""
    return np.abs(x2 - ref) / (np.abs(x2 - x1) / 3.0)


def test_embedded_reference_values():
    """The converged table (sw.REFERENCE_VALUES, meshes up to 6400 / 1600 cells) against the
    runs of the fast tests: the cylinder at n = 32, 64 differs from it by its asymptotic
    error, the n = 100 film by < 2e-4."""
    assert sw.REFERENCE_TIMES[:7] == tuple(T_ALL[1:8])
    sel, ref_sel = slice(1, 8), slice(0, 7)
    for q in ("V", "a", "lambda_z"):
        ref = sw.reference_values("long_cylinder", "current")[q][ref_sel]
        x1, x2 = (getattr(cylinder("current", n), q)[sel] for n in (32, 64))
        ratio = _asymptotic_ratio(x1, x2, ref)
        print(f"\nlong_cylinder {q}: |X_64 − ref| / (|X_64 − X_32|/3) = {np.round(ratio, 3)}")
        assert np.all((ratio > 0.9) & (ratio < 1.2)), ratio
    for law in LAWS:
        ref = sw.reference_values("film_lf1", law)["H"][ref_sel]
        assert np.max(np.abs(film("lf1", law).H[sel] / ref - 1.0)) < 2e-4


@full_only
def test_embedded_reference_values_full():
    """As above for the film's mesh pairs (200/400, 100/200) and every law and case."""
    sel, ref_sel = slice(1, 8), slice(0, 7)
    for case, fc, (n1, n2) in (("film_lf1", "lf1", (200, 400)),
                               ("film_lf1.5", "lf1.5", (100, 200))):
        ref = sw.reference_values(case, "current")["H"][ref_sel]
        x1, x2 = film(fc, "current", n1, 1e-9).H[sel], film(fc, "current", n2, 1e-9).H[sel]
        ratio = _asymptotic_ratio(x1, x2, ref)
        print(f"\n{case}: |H_{n2} − ref| / (|H_{n2} − H_{n1}|/3) = {np.round(ratio, 3)}")
        assert np.all((ratio > 0.9) & (ratio < 1.1)), ratio
    for law in LAWS:
        ref = sw.reference_values("film_lf1.5", law)["H"][ref_sel]
        assert np.max(np.abs(film("lf1.5", law).H[sel] / ref - 1.0)) < 2e-4
        ref = sw.reference_values("long_cylinder", law)
        for q in ("V", "a", "lambda_z"):
            assert np.max(np.abs(getattr(cylinder(law), q)[sel] / ref[q][ref_sel] - 1)) < 5e-3
