"""User-facing inputs in SI (mM, m²/s, m, K) with validation, and their dimensionless form.

``Model`` is what the physics sees: dimensionless gel constants plus the mobile species.
Every error names the parameter and the allowed range.
"""
from dataclasses import dataclass, field
import math
import numbers

import numpy as np

from .units import Scales, AVOGADRO, is_finite_number


def _finite(name, value, *, positive=False, nonnegative=False):
    if not is_finite_number(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


#: solvent mobility laws of ``Model(mobility_law=...)`` (docs/theory.md §5b)
MOBILITY_LAWS = ("current", "constant", "reference")
#: largest |z| of a mobile ion
MAX_VALENCE = 3
#: the species name of the proton that weak fixed groups exchange
PROTON = "H"
#: the species name of the hydroxide ion, tied to H⁺ by water's ionic product
HYDROXIDE = "OH"
#: water's ionic product c_H c_OH [mM²] (1e-14 mol²/L², 25 °C)
KW_MM2 = 1e-8
#: pKa range accepted for weak fixed groups (water's pH scale, with margin)
PKA_RANGE = (-2.0, 16.0)


def _valence(name, z):
    """z as an int: an integer (numpy's too, not a bool) from −MAX_VALENCE to +MAX_VALENCE."""
    if isinstance(z, (bool, np.bool_)) or not isinstance(z, numbers.Integral) \
            or not -MAX_VALENCE <= z <= MAX_VALENCE:
        raise ValueError(f"{name} must be an integer from -{MAX_VALENCE} to +{MAX_VALENCE}, "
                         f"got {z!r}")
    return int(z)


@dataclass(frozen=True)
class Species:
    """A mobile solute: name, valence z (an integer from −3 to +3) and diffusivity D [m²/s].

    The solvent is implicit (species 1 of the paper); list only solutes here. The name "H" is
    the proton of weak fixed groups (:class:`Gel` ``ionizable_mM``) and must have z = +1.
    """
    name: str
    z: int
    D: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"species name must be a non-empty string, got {self.name!r}")
        _valence(f"valence z of species '{self.name}'", self.z)
        if self.name == PROTON and self.z != 1:
            raise ValueError(f"valence z of species '{PROTON}' (the proton) must be +1, "
                             f"got {self.z!r}")
        _finite(f"diffusivity D of species '{self.name}' [m^2/s]", self.D, positive=True)


@dataclass(frozen=True)
class Gel:
    """Gel network constants in SI.

    N_Omega: chain density times Ω (dimensionless, paper's NΩ), > 0.
    chi: Flory–Huggins parameter χ (finite).
    C_f_mM: nominal concentration of strong (always charged) fixed groups [mM per dry
    volume], >= 0.
    z_f: sign of the fixed charge, −1 or +1 (strong and weak groups alike).
    ionizable_mM: weak fixed groups τ [mM per dry volume], >= 0 (paper Eq. 29): acid groups
    AH ⇌ A⁻ + H⁺ for z_f = −1, base groups BH⁺ ⇌ B + H⁺ for z_f = +1, in local equilibrium
    with the gel's H⁺ (the model needs a mobile species "H").
    pKa: −log10 of the groups' dissociation constant Ka [mol/L]; needed with ionizable_mM.
    D1: solvent diffusivity [m²/s]; Omega: solvent molecule volume [m³]; T [K].
    """
    N_Omega: float
    chi: float
    C_f_mM: float = 0.0
    z_f: int = -1
    D1: float = 1e-8
    Omega: float = 1e-28
    T: float = 300.0
    ionizable_mM: float = 0.0
    pKa: float = None

    def __post_init__(self):
        _finite("N_Omega (chain density N times Omega)", self.N_Omega, positive=True)
        _finite("chi (Flory-Huggins parameter)", self.chi)
        _finite("C_f_mM (nominal fixed charge, mM)", self.C_f_mM, nonnegative=True)
        if isinstance(self.z_f, (bool, np.bool_)) or not isinstance(self.z_f, numbers.Integral) \
                or self.z_f not in (-1, 1):
            raise ValueError(f"z_f (sign of the fixed charge) must be -1 or +1, got {self.z_f!r}")
        _finite("D1 (solvent diffusivity, m^2/s)", self.D1, positive=True)
        _finite("Omega (solvent molecule volume, m^3)", self.Omega, positive=True)
        _finite("T (temperature, K)", self.T, positive=True)
        _finite("ionizable_mM (weak fixed groups, mM)", self.ionizable_mM, nonnegative=True)
        if self.ionizable_mM > 0 and self.pKa is None:
            raise ValueError("pKa (of the weak fixed groups) is needed with ionizable_mM > 0; "
                             f"give a number in [{PKA_RANGE[0]:g}, {PKA_RANGE[1]:g}]")
        if self.pKa is not None:
            pKa = _finite("pKa (of the weak fixed groups)", self.pKa)
            if not PKA_RANGE[0] <= pKa <= PKA_RANGE[1]:
                raise ValueError(f"pKa (of the weak fixed groups) must be in "
                                 f"[{PKA_RANGE[0]:g}, {PKA_RANGE[1]:g}], got {self.pKa!r}")

    @property
    def Ka_mM(self):
        """Dissociation constant of the weak groups [mM] (None without them)."""
        return None if self.pKa is None else 1000.0 * 10.0 ** (-self.pKa)

    @classmethod
    def from_number_densities(cls, N, C_f, chi, z_f, Omega=1e-28, **kw):
        """Paper Table 1 style: N and C_f as numbers per dry m³."""
        # as floats: numpy integers would overflow (wrap) in N * Omega
        N = _finite("N (chains per m^3)", N, positive=True)
        C_f = _finite("C_f (fixed charges per m^3)", C_f, nonnegative=True)
        Omega = _finite("Omega (solvent molecule volume, m^3)", Omega, positive=True)
        return cls(N_Omega=N * Omega, chi=chi, C_f_mM=C_f / AVOGADRO, z_f=z_f, Omega=Omega, **kw)


#: valences of common mobile solutes, so that a Bath can check its charge when it is made
KNOWN_VALENCES = {"H": +1, "Li": +1, "Na": +1, "K": +1, "NH4": +1, "Cs": +1,
                  "Ca": +2, "Mg": +2, "Ba": +2, "Sr": +2, "Zn": +2, "Cu": +2, "Fe": +3,
                  "La": +3, "Al": +3, "SO4": -2, "CO3": -2, "HPO4": -2, "PO4": -3,
                  "Cl": -1, "Br": -1, "I": -1, "F": -1, "OH": -1, "NO3": -1, "HCO3": -1,
                  "Glc": 0, "glucose": 0, "sucrose": 0, "urea": 0}


@dataclass(frozen=True)
class Bath:
    """An external solution: true concentrations [mM] of the mobile solutes (``solutes``,
    each > 0: a solute's potential is ln c) and of impermeable solutes that never enter the
    gel (``impermeable``, >= 0). ``valences``: name -> z for solutes not in
    :data:`KNOWN_VALENCES`. The bath must be electroneutral, Σ z c = 0 to 1e-9 relative
    (docs/theory.md §3); this is checked here, when the bath is made."""
    solutes: dict
    impermeable: dict = field(default_factory=dict)
    valences: dict = field(default_factory=dict)

    def __post_init__(self):
        for group, values in (("solutes", self.solutes), ("impermeable", self.impermeable),
                              ("valences", self.valences)):
            if not isinstance(values, dict):
                raise ValueError(f"Bath.{group} must be a dict name -> "
                                 f"{'z' if group == 'valences' else 'mM'}, "
                                 f"got {type(values).__name__}")
        for name, c in self.solutes.items():
            c = _finite(f"bath concentration of '{name}' [mM]", c)
            if not c > 0:
                raise ValueError(
                    f"bath concentration of '{name}' [mM] must be > 0, got {c:g}: a mobile "
                    "solute's potential is ln c (leave an absent solute out, or use a trace "
                    "such as 1e-6 mM)")
        for name, c in self.impermeable.items():
            _finite(f"bath concentration of '{name}' [mM]", c, nonnegative=True)
        both = set(self.solutes) & set(self.impermeable)
        if both:
            raise ValueError(f"bath lists {sorted(both, key=str)} as both mobile and "
                             "impermeable")
        # relative to the largest concentration: sums of c near the float limit overflow
        top = max(self.solutes.values(), default=1.0)
        charge = sum(self.valence(n) * (c / top) for n, c in self.solutes.items())
        scale = sum(abs(self.valence(n)) * (c / top) for n, c in self.solutes.items()) or 1.0
        if abs(charge) > 1e-9 * scale:
            raise ValueError(f"bath is not electroneutral: sum z*c = {charge * top:+.6g} mM "
                             f"(cations minus anions; must be 0 to within 1e-9 relative)")

    def valence(self, name):
        """z of the mobile solute ``name`` (``valences``, else :data:`KNOWN_VALENCES`)."""
        z = self.valences.get(name, KNOWN_VALENCES.get(name))
        if z is None:
            raise ValueError(f"valence of bath solute '{name}' is unknown: pass "
                             f"Bath(..., valences={{'{name}': z}}) (known: "
                             f"{sorted(KNOWN_VALENCES)})")
        return _valence(f"valence of bath solute '{name}'", z)

    def scaled(self, factor):
        """The same bath with every concentration multiplied by ``factor`` (e.g. a 3× salt jump)."""
        return Bath({k: factor * v for k, v in self.solutes.items()},
                    {k: factor * v for k, v in self.impermeable.items()}, dict(self.valences))


@dataclass(frozen=True)
class BathState:
    """Dimensionless bath: true concentrations c̄ (per mobile species, model order) and
    the chemical potentials μ̄ = (μ̄1, μ̄_2, …) (docs/theory.md §3)."""
    c: tuple
    c_impermeable: float
    mu: tuple


def _scaled(name, si, value, positive=True):
    """``value``, the SI input ``si`` in the model's units (1/Omega, D1): finite, and (with
    ``positive``) > 0 where ``si`` is: extreme but finite SI inputs overflow or underflow
    there (an underflow to 0 is harmless only where 0 means none, as for a fixed charge)."""
    if not (math.isfinite(value) and (value > 0 or si == 0 or not positive)):
        raise ValueError(f"{name} must be a finite number{' > 0' if positive else ''} in the "
                         f"model's units, got {value!r} (from {si!r}: an overflow or underflow "
                         "of the SI inputs)")
    return value


class Model:
    """Dimensionless constitutive constants (docs/theory.md §1–5) for one gel and its mobile solutes.

    mobility_law: the solvent mobility (docs/theory.md §5b): "current" (THEORY §5, C_k Cg⁻¹),
    "constant" (a constant Eulerian solvent mobility, J Cg⁻¹) or "reference" (C_k I).
    electroneutrality: "auto" eliminates φ in closed form (Eq. 35) where that exists — every
    ion monovalent and no weak groups — and otherwise carries φ as a field of the step;
    "field" carries φ as a field always (to check the two against each other).
    """

    def __init__(self, gel: Gel, species, L0=1e-3, cross_diffusion=True,
                 electroneutrality="auto", mobility_law="current"):
        if not isinstance(gel, Gel):
            raise TypeError(f"gel must be a Gel, got {type(gel).__name__}")
        try:
            species = tuple(species)
        except TypeError:
            raise TypeError(f"species must be an iterable of Species, got "
                            f"{type(species).__name__}") from None
        for s in species:
            if not isinstance(s, Species):
                raise TypeError(f"species must be an iterable of Species, got an item {s!r}")
        names = [s.name for s in species]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"species list has duplicate names: {dup}")
        if not isinstance(cross_diffusion, bool):
            raise ValueError(f"cross_diffusion must be True or False, got {cross_diffusion!r}")
        if not isinstance(mobility_law, str) or mobility_law not in MOBILITY_LAWS:
            raise ValueError(f"mobility_law must be one of {list(MOBILITY_LAWS)}, "
                             f"got {mobility_law!r}")
        self.mobility_law = mobility_law
        if not isinstance(electroneutrality, str) or electroneutrality not in ("auto", "field"):
            raise ValueError(f"electroneutrality must be 'auto' or 'field', "
                             f"got {electroneutrality!r}")
        self.gel = gel
        self.species = species
        self.scales = Scales(Omega=gel.Omega, T=gel.T, L0=L0, D1=gel.D1)
        self.N_Omega = gel.N_Omega
        self.chi = gel.chi
        conc = self.scales.conc_from_mM
        self.C_f = _scaled("C_f_mM (nominal fixed charge, mM) times N_A Omega", gel.C_f_mM,
                           conc(gel.C_f_mM), positive=False)
        self.z_f = gel.z_f
        self.tau = _scaled("ionizable_mM (weak fixed groups, mM) times N_A Omega",
                           gel.ionizable_mM, conc(gel.ionizable_mM), positive=False)
        self.Ka = None if self.tau == 0 else _scaled(
            "pKa (of the weak fixed groups): Ka [mM] times N_A Omega", gel.Ka_mM,
            conc(gel.Ka_mM))
        # OH⁻ next to H⁺ is tied to it by water's ionic product, μ_OH = ln Kw − μ_H: a species
        # of the free energy and the kinetics, but not a field (docs/theory.md §4b)
        tied = [s for s in species if s.name == HYDROXIDE and PROTON in names]
        if tied and tied[0].z != -1:
            raise ValueError(f"valence z of species '{HYDROXIDE}' must be -1, got {tied[0].z!r}")
        self.all_species = species
        species = tuple(s for s in species if s not in tied)
        self.species = species
        names = [s.name for s in species]
        self.names = tuple(names)
        self.z = tuple(s.z for s in species)
        self.d = tuple(_scaled(f"D/D1 of species '{s.name}' (its diffusivity over the "
                               "solvent's)", s.D, s.D / gel.D1) for s in species)
        self.cross_diffusion = cross_diffusion
        self.electroneutrality = electroneutrality
        self.i_H = names.index(PROTON) if PROTON in names else None
        #: tied species: (name, z, d, ln K) with μ = ln K − μ_H
        self.tied = tuple((s.name, s.z, _scaled(f"D/D1 of species '{s.name}' (its diffusivity "
                                                "over the solvent's)", s.D, s.D / gel.D1),
                           2.0 * math.log(_scaled(
                               "Omega (solvent molecule volume, m^3): sqrt(Kw) [mM] times N_A "
                               "Omega", math.sqrt(KW_MM2), conc(math.sqrt(KW_MM2)))))
                          for s in tied)
        #: which terms the free energy has (its structure; the constants are numbers)
        self.has_strong_groups, self.has_weak_groups = self.C_f != 0.0, self.tau > 0
        if self.tau > 0 and self.i_H is None:
            raise ValueError(f"weak fixed groups (ionizable_mM > 0) exchange protons: the "
                             f"species need a '{PROTON}' (z = +1; species: {list(names)})")
        ions = [z for z in self.z + tuple(t[1] for t in self.tied) if z != 0]
        #: φ in closed form (Eq. 35): no ions, or every ion monovalent and no weak groups
        self.closed_form = (not ions) or (
            electroneutrality == "auto" and self.tau == 0 and not self.tied
            and all(abs(z) == 1 for z in ions))
        if self.C_f + self.tau > 0 and not any(z * self.z_f < 0 for z in ions):
            raise ValueError(
                "a charged gel needs a mobile counter-ion: no species has a valence of sign "
                f"{-self.z_f:+d} (species: {list(self.names)})")
        positive = any(z > 0 for z in ions) or (self.z_f > 0 and self.C_f + self.tau > 0)
        negative = any(z < 0 for z in ions) or (self.z_f < 0 and self.C_f + self.tau > 0)
        if ions and not (positive and negative):
            raise ValueError("electroneutrality needs charges of both signs: the mobile ions "
                             f"(valences {list(self.z)}) and the fixed groups (z_f = "
                             f"{self.z_f:+d}) carry only one sign")

    @property
    def n_solutes(self):
        return len(self.species)

    def with_(self, **changes):
        """A copy with other switches (e.g. ``cross_diffusion=False``)."""
        kw = dict(gel=self.gel, species=self.all_species, L0=self.scales.L0,
                  cross_diffusion=self.cross_diffusion, electroneutrality=self.electroneutrality,
                  mobility_law=self.mobility_law)
        kw.update(changes)
        return Model(**kw)

    def bath_state(self, bath: Bath) -> BathState:
        """Validate ``bath`` against the species and return its dimensionless state."""
        from .material import bath_chemical_potentials
        if not isinstance(bath, Bath):
            raise TypeError(f"bath must be a Bath, got {type(bath).__name__}")
        tied = {t[0] for t in self.tied}
        unknown = sorted(set(bath.solutes) - set(self.names) - tied, key=str)
        if unknown:
            raise ValueError(f"bath has unknown species {unknown}; the model's mobile species are "
                             f"{list(self.names)} (impermeable solutes go in Bath.impermeable)")
        for name, z in zip(self.names, self.z):
            if name not in bath.solutes:
                raise ValueError(
                    f"bath concentration of '{name}' must be > 0 mM, got none: its chemical "
                    "potential ln c is needed (use a tiny value such as 1e-6 mM for a trace)")
            if bath.valence(name) != z:
                raise ValueError(f"species '{name}' has valence {z:+d} in the model but "
                                 f"{bath.valence(name):+d} in the bath")
        for name in tied:
            if name not in bath.solutes:
                raise ValueError(f"bath concentration of '{name}' must be > 0 mM, got none: "
                                 f"c_H c_OH = Kw = {KW_MM2:g} mM^2 (ph_bath builds such baths)")
            product = bath.solutes[name] * bath.solutes[PROTON]
            if abs(product / KW_MM2 - 1.0) > 1e-6:
                raise ValueError(f"bath has c_H c_OH = {product:.6g} mM^2; water's ionic "
                                 f"product Kw = {KW_MM2:g} mM^2 (to 1e-6 relative)")
        c = tuple(_scaled(f"bath concentration of '{n}' [mM] times N_A Omega", bath.solutes[n],
                          self.scales.conc_from_mM(bath.solutes[n])) for n in self.names)
        # tied solutes count in the bath's osmotic pressure, like every other solute
        c_imp_mM = sum(bath.impermeable.values()) + sum(bath.solutes[n] for n in tied)
        c_imp = _scaled("the bath's impermeable and tied solutes [mM] times N_A Omega",
                        c_imp_mM, self.scales.conc_from_mM(c_imp_mM))
        return BathState(c=c, c_impermeable=c_imp, mu=tuple(bath_chemical_potentials(c, c_imp)))


def _salt_ions(cation, anion):
    """The ions of a 1:1 salt: two names, of valence +1 and -1 where known (an unknown name
    is named by :class:`Bath`)."""
    if cation == anion:
        raise ValueError(f"cation and anion of the salt must differ, got {cation!r} twice")
    for role, name, z in (("cation", cation, +1), ("anion", anion, -1)):
        known = KNOWN_VALENCES.get(name) if isinstance(name, str) else None
        if known is not None and known != z:
            raise ValueError(f"{role} of a 1:1 salt must have valence {z:+d}, got {name!r} "
                             f"({known:+d})")


def salt_bath(c_mM, cation="Na", anion="Cl"):
    """A 1:1 salt bath of concentration ``c_mM`` > 0 (ionic strength I = c); the same checks
    as :class:`Bath` (zero is not a bath of the salt's ions: their potentials are ln c)."""
    _salt_ions(cation, anion)
    return Bath({cation: c_mM, anion: c_mM})


def ph_bath(pH, salt_mM, cation="Na", anion="Cl", hydroxide=False):
    """An electroneutral bath of a 1:1 salt (``salt_mM`` > 0) brought to ``pH`` with the
    salt's acid or base (HCl or NaOH for NaCl): c_H = 10^(−pH) mol/L. With ``hydroxide``
    the bath also carries OH⁻ at water's ionic product (c_OH = Kw / c_H; a model with "H"
    and "OH" ties them), otherwise OH⁻ is left out (fine below pH ≈ 10, where it is
    ≪ the salt). The counter-ions of the acid or base go to ``anion`` or ``cation``."""
    pH = _finite("pH of the bath", pH)
    if not 0.0 <= pH <= 14.0:
        raise ValueError(f"pH of the bath must be in [0, 14], got {pH!r}")
    salt = _finite("salt_mM (bath salt concentration, mM)", salt_mM, positive=True)
    _salt_ions(cation, anion)
    h = 1000.0 * 10.0 ** (-pH)
    oh = KW_MM2 / h if hydroxide else 0.0
    excess = h - oh                     # > 0: acid added (anions), < 0: base (cations)
    solutes = {PROTON: h, cation: salt + max(-excess, 0.0), anion: salt + max(excess, 0.0)}
    if hydroxide:
        solutes[HYDROXIDE] = oh
    return Bath(solutes)


def nacl(D_Na=5e-10, D_Cl=5e-10):
    """The Na+/Cl− species pair of the paper."""
    return (Species("Na", +1, D_Na), Species("Cl", -1, D_Cl))


#: solvent diffusivity of the Table 1 gel [m²/s] (paper Sec. 5.2)
TABLE1_D1 = 4.69e-8
#: J of the as-prepared Table 1 gel w.r.t. the dry one (paper Sec. 5.2: water fraction 0.689)
TABLE1_PREPARED_J = 3.215


def table1_gel(D1=TABLE1_D1):
    """AAm/DMAEA-Q gel calibrated in paper Table 1 (docs/theory.md §8)."""
    return Gel.from_number_densities(N=1.75e25, C_f=9.67e26, chi=0.206, z_f=+1, D1=D1,
                                     Omega=1e-28, T=300.0)


def table1_model(d, cross_diffusion=True, L0=1e-3):
    """The Table 1 gel with Na+/Cl− of diffusivity d·D1 (``d`` = D_ion/D1), lengths in L0 [m]:
    the model of benchmarks 3 and 4."""
    return Model(table1_gel(), nacl(d * TABLE1_D1, d * TABLE1_D1), L0=L0,
                 cross_diffusion=cross_diffusion)
