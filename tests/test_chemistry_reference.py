"""Independent high-precision reference for the homogeneous equilibrium with mixed-valence
ions and weak (pH-responsive) fixed groups, checked against ``ngsgel.solve_equilibrium``.

The reference is written from the equations below and nothing else: it does not call or read
``ngsgel.material`` / ``ngsgel.equilibrium``. mpmath is not installed in the venv, so it uses
python's ``decimal`` at 50 significant digits, with two nested one-dimensional roots:

- inner: the Donnan potential φ at a given J, from electroneutrality (a strictly monotone
  function of u = ln x = −φ; safeguarded Newton inside a bracket);
- outer: the free-swelling J, from the mechanical balance as a function of y = ln(J − 1)
  (a scan for sign changes, each refined by Anderson–Björck regula falsi). Every root of the
  scan is kept; the tests expect exactly one.

Equations (dimensionless: stress kT/Ω, concentration 1/Ω, potentials kT and kT/e), Zhang,
Dehghany & Hu, J. Appl. Mech. 87 (2020) 061010:

- free energy per dry volume, Eqs. 25–30: W = W_el + W_mix + W_sol + W_dis with Neo-Hookean
  W_el (Eq. 26), Flory–Huggins W_mix (Eq. 27), ideal solutes W_sol (Eq. 28), the dissociation
  energy W_dis of τ weak groups (Eq. 29), incompressibility J = 1 + C1 (Eq. 30). Minimising
  W_dis at fixed H⁺ potential gives the charged fraction α of the weak groups: for an acid
  (AH ⇌ A⁻ + H⁺, z_f = −1) α = Ka/(Ka + c_H), for a base (BH⁺ ⇌ B + H⁺, z_f = +1)
  α = c_H/(Ka + c_H), with c_H the true H⁺ concentration in the gel and
  Ka = 1000·10^(−pKa) mM scaled like a concentration;
- electroneutrality, Eq. 35 (per dry volume, weak groups added):
  J Σ_m z_m c_m + z_f (C_f + τ α) = 0;
- equilibrium with the bath, Eqs. 37–40: the bath has μ̄1 = −Σ_m c̄_m, μ̄_m = ln c̄_m and
  φ̄ = 0, so in the gel c_m = c̄_m e^(−z_m φ), and the osmotic pressure is
  Π = μ̄1 − ln(1 − 1/J) − 1/J − χ/J² + Σ_m c_m (mobile ions only);
  free isotropic swelling, λ = J^(1/3): Π = NΩ (λ² − 1)/J.

Cases: NaCl + CaCl2 mixtures and Na2SO4 on strong gels of either sign, a weak polyacid over
pH 2…12 in 10 and 100 mM NaCl, weak-base cases; all to 1e-8 relative in J (φ to 1e-8, absolute
for |φ| <= 1, relative above). Trends: collapse with the Ca²⁺ fraction at fixed cation charge,
a sigmoid J(pH) for the acid whose half-swelling pH sits above pKa by a Donnan shift that is
larger in 10 than in 100 mM salt (``pytest -s`` prints the numbers). Besides J and φ the
free true concentrations and Π are compared too, and the nominal amounts, whose H entry is the
gel's whole proton content (free H⁺ plus the protons bound on the weak groups).
"""
from decimal import Decimal, getcontext, localcontext
from functools import lru_cache

import pytest

import ngsgel as g

PREC = 50                                   # decimal digits of the reference
AVOGADRO = Decimal("6.02214076e23")         # exact (SI 2019)
VALENCE = {"H": 1, "Na": 1, "Ca": 2, "Mg": 2, "Cl": -1, "SO4": -2, "OH": -1}
RTOL_J = 1e-8
TOL_PHI = 1e-8
D_ION = 1e-9                                # diffusivities do not enter the equilibrium

STRONG = dict(N_Omega=0.01, chi=0.3, C_f_mM=300.0)
WEAK = dict(N_Omega=0.01, chi=0.3, ionizable_mM=500.0)
ACID_PKA = 4.5
BASE_PKA = 9.0


def D(x):
    """A float/int/str as the Decimal of its shortest repr (1e-28 -> Decimal('1E-28'))."""
    return Decimal(repr(x)) if isinstance(x, float) else Decimal(x)


# ------------------------------------------------------------------------------ the reference
def _bracketed_root(f, a, b, fa, fb, tol, maxiter=400):
    """Anderson–Björck regula falsi on a sign-changing bracket [a, b] (Decimals)."""
    if fa == 0:
        return a
    if fb == 0:
        return b
    assert (fa > 0) != (fb > 0), "no sign change on the bracket"
    for _ in range(maxiter):
        c = (a * fb - b * fa) / (fb - fa)
        if not min(a, b) < c < max(a, b):       # round-off at convergence
            c = (a + b) / 2
        fc = f(c)
        if fc == 0 or abs(c - b) <= tol or abs(b - a) <= tol:
            return c
        if (fc > 0) != (fb > 0):
            a, fa = b, fb
        else:
            m = 1 - fc / fb
            fa *= m if m > 0 else Decimal("0.5")
        b, fb = c, fc
    raise RuntimeError("outer root did not converge")


class _Gel:
    """Dimensionless constants in Decimal, built from the SI inputs by the reference itself."""

    def __init__(self, N_Omega, chi, z_f, ions, bath_mM, C_f_mM=0, ionizable_mM=0, pKa=None,
                 Omega=1e-28):
        scale = AVOGADRO * D(Omega)             # 1 mM = N_A particles per m³, times Ω
        self.NO, self.chi, self.z_f = D(N_Omega), D(chi), int(z_f)
        self.Cf = D(C_f_mM) * scale
        self.tau = D(ionizable_mM) * scale
        self.Ka = None if pKa is None else 1000 * Decimal(10) ** (-D(pKa)) * scale
        self.names = tuple(ions)
        self.z = tuple(VALENCE[n] for n in ions)
        self.cbar = tuple(D(bath_mM[n]) * scale for n in ions)
        assert set(bath_mM) == set(ions)
        self.cH = self.cbar[self.names.index("H")] if "H" in self.names else None
        self.mu1 = -sum(self.cbar)
        charge = sum(z * c for z, c in zip(self.z, self.cbar))
        assert abs(charge) <= Decimal("1e-12") * sum(self.cbar), "bath not electroneutral"

    def charge(self, J, u):
        """Charge per dry volume at φ = −u (increasing in u) and its u-derivative."""
        x = u.exp()
        f = df = Decimal(0)
        for z, cb in zip(self.z, self.cbar):
            t = J * cb * x ** z                 # J z c_m, c_m = c̄ e^(−zφ) = c̄ x^z
            f += z * t
            df += z * z * t
        f += self.z_f * self.Cf
        if self.tau:
            h = self.cH * x
            alpha = self.Ka / (self.Ka + h) if self.z_f < 0 else h / (self.Ka + h)
            f += self.z_f * self.tau * alpha
            df += self.tau * self.Ka * h / (self.Ka + h) ** 2
        return f, df

    def donnan(self, J, u0=Decimal(0)):
        """u = −φ with zero charge at J: safeguarded Newton in a bracket (f increasing in u)."""
        tol = Decimal(10) ** (-(getcontext().prec - 8))
        lo, hi = u0 - 1, u0 + 1
        while self.charge(J, lo)[0] > 0:
            lo -= 2 * (hi - lo)
        while self.charge(J, hi)[0] < 0:
            hi += 2 * (hi - lo)
        u = min(max(u0, lo), hi)
        for _ in range(400):
            f, df = self.charge(J, u)
            if f == 0:
                return u
            if f > 0:
                hi = u
            else:
                lo = u
            step = f / df
            un = u - step
            if not lo < un < hi:
                un = (lo + hi) / 2
            if abs(un - u) <= tol or hi - lo <= tol:
                return un
            u = un
        raise RuntimeError("Donnan potential did not converge")

    def state(self, J, u0=Decimal(0)):
        u = self.donnan(J, u0)
        x = u.exp()
        c = tuple(cb * x ** z for z, cb in zip(self.z, self.cbar))
        Pi = self.mu1 - (1 - 1 / J).ln() - 1 / J - self.chi / J ** 2 + sum(c)
        return u, c, Pi

    def residual(self, y):
        """Π − NΩ(λ² − 1)/J at J = 1 + e^y (λ² = J^(2/3))."""
        J = 1 + y.exp()
        u, _, Pi = self.state(J, self._u)
        self._u = u                             # warm start for the next J
        lam2 = (J.ln() * 2 / 3).exp()
        return Pi - self.NO * (lam2 - 1) / J

    def equilibria(self, y_min=-18, y_max=18, n=145):
        """Every free-swelling J in 1 + (e^y_min, e^y_max), refined to ~PREC digits."""
        self._u = Decimal(0)
        ys = [D(y_min) + (D(y_max) - D(y_min)) * k / (n - 1) for k in range(n)]
        rs = [self.residual(y) for y in ys]
        roots = []
        tol = Decimal(10) ** (-(getcontext().prec - 6))
        for k in range(n - 1):
            if (rs[k] > 0) != (rs[k + 1] > 0):
                self._u = Decimal(0)
                y = _bracketed_root(self.residual, ys[k], ys[k + 1], rs[k], rs[k + 1], tol)
                J = 1 + y.exp()
                u, c, Pi = self.state(J)
                c = dict(zip(self.names, c))
                # protons held by the weak groups (AH of an acid, BH⁺ of a base), per gel volume
                bound = self.tau * c["H"] / (self.Ka + c["H"]) / J if self.tau else 0
                roots.append(dict(J=J, phi=-u, c=c, H_bound=bound, Pi=Pi,
                                  solvent=(J - 1) / J, stable=rs[k] > 0))
        return roots


@lru_cache(maxsize=None)
def reference(gel_items, ions, bath_items, prec=PREC):
    """Reference equilibria (a list, one per root) for hashable case data, at ``prec`` digits."""
    with localcontext() as ctx:
        ctx.prec = prec
        return _Gel(ions=ions, bath_mM=dict(bath_items), **dict(gel_items)).equilibria()


# ------------------------------------------------------------------------------ the cases
def _case(gel_kw, bath_mM):
    ions = tuple(bath_mM)
    return tuple(sorted(gel_kw.items())), ions, tuple(bath_mM.items())


def ca_case(salt, f):
    """NaCl + CaCl2 at fixed cation charge ``salt`` mM, fraction f of it carried by Ca²⁺."""
    bath = {"Na": (1 - f) * salt, "Ca": f * salt / 2, "Cl": salt} if f else \
        {"Na": salt, "Cl": salt}
    return _case(dict(STRONG, z_f=-1), bath)


def sulfate_case(c, z_f):
    return _case(dict(STRONG, z_f=z_f), {"Na": 2 * c, "SO4": c})


def ph_bath_mM(pH, salt):
    """The recipe of ``g.ph_bath`` (docstring), in Decimal: H = 10^(−pH) M, Cl = salt + H."""
    with localcontext() as ctx:
        ctx.prec = PREC
        h = 1000 * Decimal(10) ** (-D(pH))
        return {"H": h, "Na": D(salt), "Cl": D(salt) + h}


def weak_case(pH, salt, z_f=-1, pKa=ACID_PKA, C_f_mM=0.0):
    return _case(dict(WEAK, z_f=z_f, pKa=pKa, C_f_mM=C_f_mM), ph_bath_mM(pH, salt))


@lru_cache(maxsize=None)
def ngsgel_solution(case, use_ph_bath=None):
    gel_items, ions, bath_items = case
    model = g.Model(g.Gel(**dict(gel_items)), [g.Species(n, VALENCE[n], D_ION) for n in ions])
    if use_ph_bath is None:
        bath = g.Bath({n: float(v) for n, v in bath_items})
    else:
        bath = g.ph_bath(*use_ph_bath)
        for n, v in bath_items:         # the package's recipe is the reference's
            assert bath.solutes[n] == pytest.approx(float(v), rel=1e-14), n
    return model, g.solve_equilibrium(model, bath, "3d")


def only_root(case, prec=PREC):
    roots = reference(*case, prec=prec)
    assert len(roots) == 1, f"reference has {len(roots)} roots J = {[float(r['J']) for r in roots]}"
    return roots[0]


def rel(a, b):
    """|a − b|/|b| for a float result ``a`` (taken exactly) and a Decimal reference ``b``."""
    return abs(float((Decimal(float(a)) - b) / b))


MAX_DJ = []                     # (rel. J difference, φ difference, case id) per compared case


def check(case, use_ph_bath=None, label=""):
    ref = only_root(case)
    model, eq = ngsgel_solution(case, use_ph_bath)
    dJ = rel(eq.J, ref["J"])
    dphi = abs(float(Decimal(eq.phi) - ref["phi"])) / max(1.0, abs(float(ref["phi"])))
    MAX_DJ.append((dJ, dphi, label))
    assert eq.names == ("solvent",) + case[1]
    assert eq.n_roots == 1, f"{label}: ngsgel found {eq.n_roots} stationary states"
    assert dJ <= RTOL_J, f"{label}: J {eq.J!r} vs reference {ref['J']:.15e} (rel {dJ:.2e})"
    assert dphi <= TOL_PHI, f"{label}: phi {eq.phi!r} vs reference {ref['phi']:.15e} ({dphi:.2e})"
    # the rest of the state, to the same tolerance (c_m = c̄ e^(−zφ), Π, solvent)
    assert rel(eq.c[0], ref["solvent"]) <= RTOL_J
    # eq.c: free true concentrations; eq.C = −∂Ŵ/∂μ: nominal amounts, whose proton entry is
    # the gel's whole proton content, free H⁺ plus the protons bound on the weak groups
    # (AH or BH⁺: τ c_H/(Ka + c_H) per dry volume)
    for name, c, C in zip(eq.names[1:], eq.c[1:], eq.C[1:]):
        tol = RTOL_J * (1 + abs(VALENCE[name]))
        assert rel(c, ref["c"][name]) <= tol, (label, name)
        expected = ref["c"][name] + (ref["H_bound"] if name == "H" else 0)
        assert rel(C, Decimal(eq.J) * expected) <= tol, (label, name)
    assert abs(float(Decimal(eq.Pi) - ref["Pi"])) <= RTOL_J * abs(float(ref["Pi"])) + 1e-15, label
    return ref, eq


# ------------------------------------------------------------------------------ 0. the reference
@pytest.mark.parametrize("case", [ca_case(10.0, 0.5), sulfate_case(1.0, +1),
                                  weak_case(5, 10.0), weak_case(9.0, 10.0, z_f=+1, pKa=BASE_PKA)],
                         ids=["Ca", "SO4", "acid", "base"])
def test_reference_converged(case):
    """The reference is converged far below the 1e-8 of the comparisons: at 50 and at 70
    digits it gives the same J and φ to 1e-35."""
    a, b = only_root(case), only_root(case, prec=70)
    assert abs(a["J"] - b["J"]) <= Decimal("1e-35") * b["J"]
    assert abs(a["phi"] - b["phi"]) <= Decimal("1e-35")


# ------------------------------------------------------------------------------ 1. Ca²⁺
CA_SALTS = (10.0, 100.0)
CA_FRACTIONS = (0.0, 0.1, 0.5, 0.9)


@pytest.mark.parametrize("salt", CA_SALTS)
@pytest.mark.parametrize("f", CA_FRACTIONS)
def test_nacl_cacl2(salt, f):
    check(ca_case(salt, f), label=f"NaCl/CaCl2 {salt:g} mM, Ca fraction {f:g}")


# ------------------------------------------------------------------------------ 2. SO4²⁻
@pytest.mark.parametrize("z_f", (+1, -1))
@pytest.mark.parametrize("c", (1.0, 10.0, 100.0))
def test_na2so4(c, z_f):
    check(sulfate_case(c, z_f), label=f"Na2SO4 {c:g} mM, z_f {z_f:+d}")


# ------------------------------------------------------------------------------ 3. weak groups
PHS = tuple(range(2, 13))
PH_SALTS = (10.0, 100.0)


@pytest.mark.parametrize("salt", PH_SALTS)
@pytest.mark.parametrize("pH", PHS)
def test_weak_acid(pH, salt):
    check(weak_case(pH, salt), (float(pH), salt), label=f"weak acid pH {pH}, {salt:g} mM")


BASE_CASES = ((7.0, 100.0), (9.0, 100.0), (11.0, 100.0), (9.0, 10.0))


@pytest.mark.parametrize("pH, salt", BASE_CASES)
def test_weak_base(pH, salt):
    check(weak_case(pH, salt, z_f=+1, pKa=BASE_PKA), (pH, salt),
          label=f"weak base pH {pH:g}, {salt:g} mM")


def test_weak_and_strong_groups():
    """Strong and weak acid groups together (C_f 100 mM + τ 500 mM, pH 5, 10 mM)."""
    check(weak_case(5.0, 10.0, C_f_mM=100.0), (5.0, 10.0), label="strong + weak acid")


# ------------------------------------------------------------------------------ 3b. OH⁻
def ph_bath_oh_mM(pH, salt):
    """``g.ph_bath(..., hydroxide=True)``'s recipe in Decimal: H = 10^(−pH) M, OH = Kw/H with
    Kw = 1e-14 M² = 1e-8 mM², NaCl brought there with HCl or NaOH."""
    with localcontext() as ctx:
        ctx.prec = PREC
        h = 1000 * Decimal(10) ** (-D(pH))
        oh = Decimal("1e-8") / h
        excess = h - oh
        return {"H": h, "Na": D(salt) + max(-excess, 0), "Cl": D(salt) + max(excess, 0),
                "OH": oh}


@pytest.mark.parametrize("pH", (2.0, 7.0, 10.0, 11.0, 12.0, 13.0))
def test_weak_acid_with_hydroxide(pH):
    """OH⁻ tied to H⁺ by water's ionic product in ngsgel (not a field); in the reference an
    ordinary ion of the bath's concentration: at equilibrium both say c_OH = c̄_OH e^{φ}."""
    case = _case(dict(WEAK, z_f=-1, pKa=ACID_PKA), ph_bath_oh_mM(pH, 10.0))
    ref = only_root(case)
    species = [g.Species(n, VALENCE[n], D_ION) for n in ("H", "Na", "Cl", "OH")]
    model = g.Model(g.Gel(**dict(case[0])), species)
    assert model.names == ("H", "Na", "Cl") and model.tied
    bath = g.ph_bath(pH, 10.0, hydroxide=True)
    for n, v in case[2]:
        assert bath.solutes[n] == pytest.approx(float(v), rel=1e-14), n
    eq = g.solve_equilibrium(model, bath, "3d")
    dJ = rel(eq.J, ref["J"])
    MAX_DJ.append((dJ, abs(eq.phi - float(ref["phi"])), f"weak acid + OH, pH {pH:g}"))
    assert dJ <= RTOL_J
    assert abs(eq.phi - float(ref["phi"])) <= TOL_PHI
    for name, c in zip(eq.names[1:], eq.c[1:]):
        assert rel(c, ref["c"][name]) <= 2 * RTOL_J, name
    # without OH⁻ the pH 12 and 13 baths lack 10 and 100 mM of it: a different gel
    if pH >= 12:
        without = ngsgel_solution(weak_case(pH, 10.0), (pH, 10.0))[1]
        assert abs(without.J / eq.J - 1) > 0.05


# ------------------------------------------------------------------------------ 4. trends
def test_collapse_with_calcium():
    """At fixed cation charge, J falls monotonically as Ca²⁺ replaces Na⁺ (both solvers)."""
    for salt in CA_SALTS:
        ref = [float(only_root(ca_case(salt, f))["J"]) for f in CA_FRACTIONS]
        ng = [ngsgel_solution(ca_case(salt, f))[1].J for f in CA_FRACTIONS]
        print(f"\nNaCl/CaCl2 {salt:g} mM: J(Ca fraction {CA_FRACTIONS}) = "
              + ", ".join(f"{J:.6g}" for J in ref))
        assert all(a > b for a, b in zip(ref, ref[1:])), ref
        assert all(a > b for a, b in zip(ng, ng[1:])), ng


def _J_acid(pH, salt):
    return only_root(weak_case(pH, salt))["J"]


def half_swelling_pH(salt):
    """pH where J = (J(pH 2) + J(pH 12))/2 on the reference J(pH), continuous in pH."""
    with localcontext() as ctx:
        ctx.prec = PREC
        J_half = (_J_acid(2.0, salt) + _J_acid(12.0, salt)) / 2
        grid = [(pH, _J_acid(float(pH), salt) - J_half) for pH in PHS]
        k = next(i for i in range(len(grid) - 1) if grid[i][1] < 0 <= grid[i + 1][1])
        (a, fa), (b, fb) = grid[k], grid[k + 1]
        linear = a + float(-fa / (fb - fa))     # interpolated on the integer grid
        f = lambda pH: _J_acid(float(pH), salt) - J_half  # noqa: E731
        exact = _bracketed_root(f, D(a), D(b), fa, fb, Decimal("1e-9"))
        return float(exact), linear


def test_weak_acid_sigmoid_and_donnan_shift():
    """J(pH) rises monotonically in one sigmoid step; its midpoint lies above pKa by a Donnan
    shift (the gel holds H⁺ at e^(−φ) > 1 times the bath's), larger at 10 than at 100 mM."""
    shifts = {}
    for salt in PH_SALTS:
        J = [float(_J_acid(float(pH), salt)) for pH in PHS]
        ng = [ngsgel_solution(weak_case(pH, salt), (float(pH), salt))[1].J for pH in PHS]
        dJ = [b - a for a, b in zip(J, J[1:])]
        peak = dJ.index(max(dJ))
        assert all(d > 0 for d in dJ), J
        assert all(b > a for a, b in zip(ng, ng[1:])), ng
        # sigmoid: increments rise to one peak and fall after it; flat at both ends
        assert all(b > a for a, b in zip(dJ[:peak], dJ[1:peak + 1])), dJ
        assert all(b < a for a, b in zip(dJ[peak:], dJ[peak + 1:])), dJ
        assert max(dJ[0], dJ[-1]) < 0.05 * dJ[peak], dJ
        mid, linear = half_swelling_pH(salt)
        shifts[salt] = mid - ACID_PKA
        print(f"\nweak acid (pKa {ACID_PKA}) in {salt:g} mM NaCl: J(pH 2..12) = "
              + ", ".join(f"{v:.5g}" for v in J)
              + f"\n  half-swelling pH {mid:.6f} (linear on the integer grid {linear:.4f}), "
              f"Donnan shift {shifts[salt]:+.6f}")
        assert ACID_PKA < mid < 12
    assert shifts[10.0] > shifts[100.0] > 0, shifts


def test_weak_base_falls_with_pH():
    J = [float(only_root(weak_case(pH, 100.0, z_f=+1, pKa=BASE_PKA))["J"]) for pH in (7, 9, 11)]
    assert J[0] > J[1] > J[2], J


def test_report_max_difference():
    """Runs last in this file: the largest J and φ differences over the compared cases."""
    if not MAX_DJ:
        pytest.skip("no comparison ran before this test")
    worst = max(MAX_DJ)
    worst_phi = max(MAX_DJ, key=lambda r: r[1])
    print(f"\n{len(MAX_DJ)} cases compared; max relative J difference {worst[0]:.3e} "
          f"({worst[2]}), max phi difference {worst_phi[1]:.3e} ({worst_phi[2]})")
    assert worst[0] <= RTOL_J and worst_phi[1] <= TOL_PHI
