"""Homogeneous equilibrium (THEORY.md §8): the stated checks, an independent high-precision
reference, and robustness of ``solve_equilibrium`` over salts, crosslink densities and kinematics.
"""
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from scipy.optimize import brentq

from ngsgel import Bath, Gel, Model, material, nacl, salt_bath, solve_equilibrium, table1_gel
from ngsgel.kinematics import Confined1D, make_kinematics

AXON_BATH = {"Na": 10.0, "K": 100.0, "Cl": 110.0}
AXON_IS = {"IS": 402.7}


# ------------------------------------------------------------------------------ helpers
def assert_stated(value, stated, rel=1e-4):
    """``value`` agrees with the number ``stated`` (a string, as printed in THEORY.md §8).

    Always: |value − stated| <= half a unit in the last stated digit (the number is a correct
    rounding of ``value``) and THEORY's own criterion, 1e-3 relative. Additionally the 1e-4
    relative check, but only where the stated precision allows it (half a unit <= 1e-4 of the
    number): a 4-digit number such as 101.9 or 48.86 is itself only known to ±0.05 / ±0.005,
    i.e. to 1e-4 … 5e-4 relative, and the half-unit check is then the precise criterion.
    """
    ref = float(stated)
    decimals = len(stated.split(".")[1]) if "." in stated else 0
    half = 0.5 * 10.0 ** (-decimals)
    err = abs(value - ref)
    assert err <= half * (1 + 1e-12), f"{value!r} does not round to {stated}"
    assert err <= 1e-3 * abs(ref)
    if half <= rel * abs(ref):
        assert err <= rel * abs(ref), f"{value!r} vs {stated}: rel {err / abs(ref):.3g} > {rel}"


def free_components(kinematics):
    """Indices of the stress-free principal directions of each kinematics."""
    return {"3d": (0, 1, 2), "axisymmetric": (0, 1, 2), "plane_strain": (0, 1),
            "confined1d": (2,)}[kinematics]


def principal_stress(eq, model):
    return np.diag(material.stress(np.diag(eq.stretches), eq.mu, model))


def reference_equilibrium(N_Omega, chi, C_f, z_f, ions, c_imp=0.0, fixed=1.0, n_free=3,
                          prec=50):
    """Independent homogeneous equilibrium from THEORY.md §3 and §8 in 50-digit decimals.

    ions: list of (z, c̄) with c̄ the dimensionless bath concentration; c_imp: impermeable solute.
    Free stretch λ with J = fixed·λ^n_free and Π(J) = NΩ(λ² − 1)/J where
    Π = μ̄1 − ln(1 − 1/J) − 1/J − χ/J² + Σ c_m, μ̄1 = −Σ c̄ − c_imp, and the Donnan
    concentrations c_m = c̄_m e^{−z_m φ} with Σ z_m c_m + z_f C_f/J = 0.
    Returns (λ, J, [true concentrations in ``ions`` order]).
    """
    with localcontext() as ctx:
        ctx.prec = prec
        D = lambda v: Decimal(repr(v)) if isinstance(v, float) else Decimal(v)  # noqa: E731
        NO, chi, Cf, fixed = D(N_Omega), D(chi), D(C_f), D(fixed)
        ions = [(z, D(c)) for z, c in ions]
        A = sum((c for z, c in ions if z > 0), Decimal(0))
        B = sum((c for z, c in ions if z < 0), Decimal(0))
        Nn = sum((c for z, c in ions if z == 0), Decimal(0))
        mu1 = -(sum((c for _, c in ions), Decimal(0)) + D(c_imp))

        def donnan(J):
            q = z_f * Cf / J
            if A == 0 and B == 0:
                return Decimal(1), Decimal(0)
            s = (q * q + 4 * A * B).sqrt()
            return (s - q) / (2 * A), s          # x = e^{−φ}, Σ ion concentrations

        def residual(loglam):
            lam = loglam.exp()
            J = fixed * lam ** n_free
            _, s = donnan(J)
            Pi = mu1 - (1 - 1 / J).ln() - 1 / J - chi / J ** 2 + s + Nn
            return Pi - NO * (lam * lam - 1) / J

        lo = (Decimal(1) / fixed).ln() / n_free + Decimal("1e-12")     # J → 1+
        assert residual(lo) > 0
        hi = lo
        while residual(hi) > 0:                  # first + → − change (no phase transition here)
            lo, hi = hi, hi + Decimal("0.05")
        for _ in range(170):
            mid = (lo + hi) / 2
            if residual(mid) > 0:
                lo = mid
            else:
                hi = mid
        lam = ((lo + hi) / 2).exp()
        J = fixed * lam ** n_free
        x, _ = donnan(J)
        c = [cb * (x if z > 0 else 1 / x if z < 0 else 1) for z, cb in ions]
        return float(lam), float(J), [float(v) for v in c]


def conc(mM, Omega=1e-28):
    """mM → dimensionless Ω c in exact decimals (1 mM = 6.02214076e23 m⁻³)."""
    return Decimal(repr(mM)) * Decimal("6.02214076e23") * Decimal(repr(Omega))


def table1_gel_model():
    return Model(table1_gel(), nacl())


@pytest.fixture
def weak_model():
    """Table-1 gel with 175× fewer crosslinks (NΩ = 1e-5): J in the hundreds to thousands."""
    return Model(Gel(N_Omega=1e-5, chi=0.206, C_f_mM=table1_gel().C_f_mM, z_f=+1), nacl())


# ------------------------------------------------------------------------ THEORY.md §8
def test_axon_theory_numbers(axon_model):
    """Axon, plane strain: λ0 = 2.0003 with IS, λ∞ = 2.6973 without; nominal Na+ 50.1 → 82.4 mM,
    Cl− 351.3 → 706.5 mM. The concentrations are stated to 4 digits (±0.05 mM, i.e. 1e-4 to
    1e-3 relative) and are compared at that precision (see assert_stated)."""
    eq0 = solve_equilibrium(axon_model, Bath(AXON_BATH, AXON_IS), "plane_strain")
    eq1 = solve_equilibrium(axon_model, Bath(AXON_BATH), "plane_strain")
    assert_stated(eq0.free_stretch, "2.0003")
    assert_stated(eq1.free_stretch, "2.6973")
    n0, n1 = eq0.nominal_mM(axon_model), eq1.nominal_mM(axon_model)
    assert_stated(n0["Na"], "50.1")
    assert_stated(n1["Na"], "82.4")
    assert_stated(n0["Cl"], "351.3")
    assert_stated(n1["Cl"], "706.5")
    # K+ shares the Donnan factor of Na+: exactly 10× (bath ratio 100 : 10)
    assert n0["K"] == pytest.approx(10 * n0["Na"], rel=1e-14)
    # plane strain: λ = √J, third stretch fixed
    assert eq0.stretches == pytest.approx((eq0.free_stretch, eq0.free_stretch, 1.0), rel=1e-15)
    assert eq0.J == pytest.approx(eq0.free_stretch ** 2, rel=1e-14)
    assert eq0.n_roots == 1 and eq1.n_roots == 1


@pytest.mark.parametrize("I_mM, stated", [(10, "101.9"), (50, "48.86"), (1000, "25.68")])
def test_table1_free_swelling_theory_numbers(table1_model, I_mM, stated):
    eq = solve_equilibrium(table1_model, salt_bath(I_mM), "3d")
    assert_stated(eq.J, stated)


def test_table1_free_swelling_J200(table1_model):
    """THEORY.md states J(200 mM) = 31.63; this model gives 31.6248 (rel diff 1.7e-4, within
    THEORY's own 1e-3 criterion), which rounds to 31.62, not 31.63.

    The 50-digit reference below (test_matches_high_precision_reference) confirms 31.624831…
    for the model as written in THEORY §2–4 with N_A = 6.02214076e23. With N_A rounded to
    6.022e23 (the "6.022e-5·c" of THEORY §1) the same model gives 31.62499, on the rounding
    boundary 31.625, while J(10), J(50), J(1000) keep their stated roundings: the 31.63 is most
    likely a rounding of such a ≈31.625 value in THEORY.md, not a model difference.
    """
    eq = solve_equilibrium(table1_model, salt_bath(200), "3d")
    assert abs(eq.J - 31.63) / 31.63 < 1e-3
    assert abs(eq.J - 31.62) <= 0.005          # what the number rounds to (pins our value)


@pytest.mark.parametrize("I_mM, stated", [(10, "6.850"), (100, "4.679"), (300, "4.072")])
def test_confined1d_theory_numbers(table1_model, I_mM, stated):
    eq = solve_equilibrium(table1_model, salt_bath(I_mM), "confined1d", lambda_f=2.0)
    assert_stated(eq.free_stretch, stated)
    assert eq.stretches[:2] == (2.0, 2.0)
    assert eq.stretches[2] == eq.free_stretch
    assert eq.J == pytest.approx(4.0 * eq.free_stretch, rel=1e-14)


# ------------------------------------------------------- independent 50-digit reference
TABLE1 = dict(N_Omega=Decimal("1.75e-3"), chi=Decimal("0.206"), C_f=Decimal("0.0967"), z_f=+1)


@pytest.mark.parametrize("case", [
    "table1-3d-10", "table1-3d-50", "table1-3d-200", "table1-3d-1000",
    "table1-confined-10", "table1-confined-100", "table1-confined-300",
    "axon-IS", "axon-noIS", "weak-1", "weak-10", "weak-1000", "uncharged"])
def test_matches_high_precision_reference(case, table1_model, axon_model, weak_model):
    """The float solver agrees with an independently coded 50-digit solution to 1e-10."""
    kind, rest = case.split("-", 1) if "-" in case else (case, "")
    if kind == "table1":
        kin, I = rest.split("-")
        I = float(I)
        ions = [(+1, conc(I)), (-1, conc(I))]
        if kin == "3d":
            lam, J, c = reference_equilibrium(**TABLE1, ions=ions)
            eq = solve_equilibrium(table1_model, salt_bath(I), "3d")
        else:
            lam, J, c = reference_equilibrium(**TABLE1, ions=ions, fixed=4, n_free=1)
            eq = solve_equilibrium(table1_model, salt_bath(I), "confined1d", lambda_f=2.0)
        model = table1_model
    elif kind == "axon":
        ions = [(+1, conc(10)), (+1, conc(100)), (-1, conc(110))]
        c_imp = conc(402.7) if rest == "IS" else 0
        lam, J, c = reference_equilibrium(Decimal("0.01"), Decimal("0.1"), conc(200), -1, ions,
                                          c_imp=c_imp, fixed=1, n_free=2)
        bath = Bath(AXON_BATH, AXON_IS if rest == "IS" else {})
        eq = solve_equilibrium(axon_model, bath, "plane_strain")
        model = axon_model
    elif kind == "weak":
        I = float(rest)
        ions = [(+1, conc(I)), (-1, conc(I))]
        lam, J, c = reference_equilibrium(Decimal("1e-5"), Decimal("0.206"), Decimal("0.0967"),
                                          +1, ions)
        eq = solve_equilibrium(weak_model, salt_bath(I), "3d")
        model = weak_model
    else:  # neutral network in pure solvent: Flory–Rehner
        model = Model(Gel(N_Omega=2e-3, chi=0.45), ())
        lam, J, c = reference_equilibrium(Decimal("2e-3"), Decimal("0.45"), 0, -1, [])
        eq = solve_equilibrium(model, Bath({}), "3d")
    assert abs(eq.J - J) <= 1e-10 * J, (eq.J, J)
    assert abs(eq.free_stretch - lam) <= 1e-10 * lam
    for got, ref in zip(eq.c[1:], c):
        assert abs(got - ref) <= 1e-10 * ref
    assert len(eq.c) == 1 + len(c) == 1 + model.n_solutes


# --------------------------------------------------------------------------- robustness
def test_salt_sweep_1mM_to_1M(table1_model):
    """20 log-spaced salts: finite, monotonically deswelling, stress free, electroneutral."""
    model = table1_model
    salts = np.logspace(0, 3, 20)
    Js = []
    for I in salts:
        eq = solve_equilibrium(model, salt_bath(float(I)), "3d")
        assert np.isfinite(eq.J) and eq.J > 1
        assert eq.n_roots == 1
        P = principal_stress(eq, model)
        assert np.max(np.abs(P)) <= 1e-10 * model.N_Omega, P
        charge = sum(z * C for z, C in zip(model.z, eq.C[1:])) + model.z_f * model.C_f
        assert abs(charge) <= 1e-12 * model.C_f
        assert eq.mu == pytest.approx(model.bath_state(salt_bath(float(I))).mu, rel=1e-15)
        # the swollen gel's osmotic pressure balances the network: Π = NΩ(λ² − 1)/J
        assert eq.Pi == pytest.approx(model.N_Omega * (eq.free_stretch ** 2 - 1) / eq.J,
                                      rel=1e-9)
        Js.append(eq.J)
    Js = np.array(Js)
    assert np.all(np.diff(Js) < 0)
    assert 200 < Js[0] < 300 and 25 < Js[-1] < 26      # 267 at 1 mM, 25.68 at 1 M


def test_equilibrium_state_is_consistent(table1_model):
    model = table1_model
    eq = solve_equilibrium(model, salt_bath(100.0), "3d")
    assert eq.kinematics == "3d"
    assert eq.names == ("solvent", "Na", "Cl")
    assert eq.C[0] == pytest.approx(eq.J - 1, rel=1e-15)
    assert eq.c == pytest.approx(tuple(C / eq.J for C in eq.C), rel=1e-15)
    assert eq.stretches == pytest.approx((eq.J ** (1 / 3),) * 3, rel=1e-14)
    # counter-ion (Cl−) enriched, co-ion (Na+) depleted w.r.t. the bath; φ > 0 for z_f = +1
    cbar = model.scales.conc_from_mM(100.0)
    assert eq.c[2] > cbar > eq.c[1]
    assert eq.phi > 0
    assert eq.c[1] == pytest.approx(cbar * math.exp(-eq.phi), rel=1e-13)
    nom, true = eq.nominal_mM(model), eq.true_mM(model)
    assert true["Na"] == pytest.approx(nom["Na"] / eq.J, rel=1e-14)
    assert nom["Cl"] == pytest.approx(eq.C[2] / 6.02214076e-5, rel=1e-14)
    # a BathState gives the same answer as the Bath it came from
    eq2 = solve_equilibrium(model, model.bath_state(salt_bath(100.0)), "3d")
    assert eq2 == eq


def test_low_salt_limit(table1_model):
    """1e-6 mM bath: the gel holds its counter-ions and swells to the salt-free limit."""
    eq = solve_equilibrium(table1_model, salt_bath(1e-6), "3d")
    assert np.isfinite(eq.J) and 400 < eq.J < 450
    co, counter = eq.c[1], eq.c[2]
    assert 0 < co < 1e-15
    assert counter == pytest.approx(table1_model.C_f / eq.J, rel=1e-12)
    c0 = table1_model.scales.conc_from_mM(1e-6)
    assert co * counter == pytest.approx(c0 * c0, rel=1e-10)      # Donnan product
    P = principal_stress(eq, table1_model)
    assert np.max(np.abs(P)) <= 1e-10 * table1_model.N_Omega


@pytest.mark.parametrize("I_mM", (1.0, 10.0, 1000.0))
def test_weakly_crosslinked_gel(weak_model, I_mM):
    """NΩ = 1e-5: J from ~500 to ~9000, still found and stress free to 1e-10 NΩ.

    This needs Π evaluated with log1p(−1/J): with log(1 − 1/J) the rounded argument gives Π an
    absolute error ~eps, i.e. P_free ~ eps·J/λ ≈ 2e-9 NΩ at J ≈ 9000 (and J off by ~1e-11).
    The accuracy of J itself is checked against the 50-digit reference (1e-10) above.
    """
    eq = solve_equilibrium(weak_model, salt_bath(I_mM), "3d")
    assert eq.J > 100
    P = principal_stress(eq, weak_model)
    assert np.max(np.abs(P)) <= 1e-10 * weak_model.N_Omega, P / weak_model.N_Omega
    # swelling far beyond the Table-1 gel in the same bath
    assert eq.J > 5 * solve_equilibrium(table1_gel_model(), salt_bath(I_mM), "3d").J


@pytest.mark.parametrize("kinematics", ("3d", "axisymmetric", "plane_strain", "confined1d"))
@pytest.mark.parametrize("I_mM", (10.0, 100.0, 1000.0))
def test_kinematics_are_stress_free_in_free_directions(table1_model, axon_model, kinematics,
                                                       I_mM):
    for model in (table1_model, axon_model):
        bath = salt_bath(I_mM) if model is table1_model else Bath(
            {k: v * I_mM / 100.0 for k, v in AXON_BATH.items()})
        kw = {"lambda_f": 2.0} if kinematics == "confined1d" else {}
        eq = solve_equilibrium(model, bath, kinematics, **kw)
        P = principal_stress(eq, model)
        free = free_components(kinematics)
        fixed = [i for i in range(3) if i not in free]
        assert np.max(np.abs(P[list(free)])) <= 1e-10 * model.N_Omega, P
        # the constrained directions carry a real reaction: the gel pushes on the constraint
        for i in fixed:
            assert P[i] < -1e-3 * model.N_Omega
        assert eq.J == pytest.approx(np.prod(eq.stretches), rel=1e-14)
        assert eq.kinematics == kinematics


@pytest.mark.parametrize("kinematics", ("3d", "plane_strain", "confined1d"))
def test_equilibrium_is_a_minimum_of_grand_energy(table1_model, kinematics):
    """d Ŵ/dλ = 0 (central differences) and d²Ŵ/dλ² > 0 at the returned free stretch."""
    model = table1_model
    kw = {"lambda_f": 2.0} if kinematics == "confined1d" else {}
    kin = make_kinematics(kinematics, **kw)
    eq = solve_equilibrium(model, salt_bath(50.0), kinematics, **kw)

    def W(lam):
        st = np.array(kin.stretches(lam))
        return material.grand_energy(np.sum(st ** 2), np.prod(st), eq.mu, model)

    lam, h = eq.free_stretch, 1e-4 * eq.free_stretch
    d1 = (W(lam + h) - W(lam - h)) / (2 * h)
    d2 = (W(lam + h) - 2 * W(lam) + W(lam - h)) / h ** 2
    assert d2 > 0
    # a generic λ has dŴ/dλ ~ NΩ λ; at equilibrium it vanishes up to the O(h²) truncation
    # (~5e-10 here) and roundoff (eps·|Ŵ|/h ~ 3e-13)
    assert abs(d1) <= 1e-6 * model.N_Omega * lam
    assert abs(d1) <= 1e-3 * abs((W(1.1 * lam + h) - W(1.1 * lam - h)) / (2 * h))


def test_axisymmetric_equals_3d(table1_model, axon_model):
    for model, bath in ((table1_model, salt_bath(30.0)), (axon_model, Bath(AXON_BATH))):
        a = solve_equilibrium(model, bath, "axisymmetric")
        b = solve_equilibrium(model, bath, "3d")
        assert a.J == b.J and a.stretches == b.stretches and a.C == b.C


def test_kinematics_instance_and_lateral_prestretch(table1_model):
    a = solve_equilibrium(table1_model, salt_bath(100.0), Confined1D(lambda_f=2.0))
    b = solve_equilibrium(table1_model, salt_bath(100.0), "confined1d", lambda_f=2.0)
    assert a.J == b.J
    # a smaller lateral prestretch makes the column swell more axially (λz up, J down)
    c = solve_equilibrium(table1_model, salt_bath(100.0), "confined1d", lambda_f=1.5)
    assert c.free_stretch > b.free_stretch and c.J < b.J
    assert principal_stress(c, table1_model)[2] == pytest.approx(0.0, abs=1e-10 * 1.75e-3)


def test_phase_transition_picks_least_grand_energy():
    """A gel with a volume phase transition (χ = 0.7, NΩ = 1e-4, C_f = 200 mM, 1 mM NaCl) has
    two stable stress-free states; the solver returns the one of least Ŵ."""
    model = Model(Gel(N_Omega=1e-4, chi=0.7, C_f_mM=200.0, z_f=-1), nacl())
    bath = salt_bath(1.0)
    mu = model.bath_state(bath).mu
    eq = solve_equilibrium(model, bath, "3d")

    def r(logJ1):              # Π − NΩ(λ² − 1)/J in y = ln(J − 1), evaluated independently
        J = 1 + math.exp(logJ1)
        return material.osmotic_pressure(J, mu, model) - model.N_Omega * (J ** (2 / 3) - 1) / J

    ys = np.linspace(math.log(1e-8), math.log(1e6), 20001)
    rs = np.array([r(y) for y in ys])
    stable = [1 + math.exp(brentq(r, ys[i], ys[i + 1], xtol=1e-14))
              for i in range(len(ys) - 1) if rs[i] > 0 > rs[i + 1]]
    assert len(stable) == 2 == eq.n_roots

    def W(J):
        return material.grand_energy(3 * J ** (2 / 3), J, mu, model)

    best = min(stable, key=W)
    other = max(stable, key=W)
    assert eq.J == pytest.approx(best, rel=1e-10)
    assert W(other) - W(best) > 1e-6            # a genuine energy difference, not a tie
    assert abs(best - other) > 1                # collapsed vs swollen branch


# -------------------------------------------------------------------------------- errors
def test_no_equilibrium_in_bracket(table1_model):
    with pytest.raises(ValueError, match=r"no homogeneous equilibrium with J in \(1, 50\)"):
        solve_equilibrium(table1_model, salt_bath(10.0), "3d", J_max=50.0)


def test_unknown_kinematics_and_bad_lambda_f(table1_model):
    with pytest.raises(ValueError, match=r"kinematics must be one of .*got 'cylinder'"):
        solve_equilibrium(table1_model, salt_bath(10.0), "cylinder")
    for bad in (0.0, -2.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"lambda_f \(lateral stretch\) must be a finite "
                                             r"number > 0"):
            solve_equilibrium(table1_model, salt_bath(10.0), "confined1d", lambda_f=bad)
