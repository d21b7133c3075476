"""User-facing inputs in SI (mM, m²/s, m, K) with validation, and their dimensionless form.

``Model`` is what the physics sees: dimensionless gel constants plus the mobile species.
Every error names the parameter and the allowed range.
"""
from dataclasses import dataclass, field
import math
import numbers

import numpy as np

from .units import Scales, AVOGADRO


def _finite(name, value, *, positive=False, nonnegative=False):
    if (not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_))
            or not math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Species:
    """A mobile solute: name, valence z (−1, 0 or +1) and diffusivity D [m²/s].

    The solvent is implicit (species 1 of the paper); list only solutes here.
    """
    name: str
    z: int
    D: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"species name must be a non-empty string, got {self.name!r}")
        if isinstance(self.z, (bool, np.bool_)) or not isinstance(self.z, numbers.Integral) \
                or self.z not in (-1, 0, 1):
            raise ValueError(
                f"valence z of species '{self.name}' must be -1, 0 or +1 (got {self.z!r}); "
                "general valences need a pointwise electroneutrality solve, not implemented")
        _finite(f"diffusivity D of species '{self.name}' [m^2/s]", self.D, positive=True)


@dataclass(frozen=True)
class Gel:
    """Gel network constants in SI.

    N_Omega: chain density times Ω (dimensionless, paper's NΩ), > 0.
    chi: Flory–Huggins parameter χ (finite).
    C_f_mM: nominal fixed-charge concentration [mM per dry volume], >= 0.
    z_f: sign of the fixed charge, −1 or +1.
    D1: solvent diffusivity [m²/s]; Omega: solvent molecule volume [m³]; T [K].
    """
    N_Omega: float
    chi: float
    C_f_mM: float = 0.0
    z_f: int = -1
    D1: float = 1e-8
    Omega: float = 1e-28
    T: float = 300.0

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

    @classmethod
    def from_number_densities(cls, N, C_f, chi, z_f, Omega=1e-28, **kw):
        """Paper Table 1 style: N and C_f as numbers per dry m³."""
        _finite("N (chains per m^3)", N, positive=True)
        _finite("C_f (fixed charges per m^3)", C_f, nonnegative=True)
        return cls(N_Omega=N * Omega, chi=chi, C_f_mM=C_f / AVOGADRO, z_f=z_f, Omega=Omega, **kw)


#: valences of common mobile solutes, so that a Bath can check its charge when it is made
KNOWN_VALENCES = {"H": +1, "Li": +1, "Na": +1, "K": +1, "NH4": +1, "Cs": +1,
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
            c = _finite(f"bath concentration of '{name}' [mM]", c, nonnegative=True)
            if c == 0:
                raise ValueError(
                    f"bath concentration of '{name}' [mM] must be > 0, got 0: a mobile solute's "
                    "potential is ln c (leave an absent solute out, or use a trace such as "
                    "1e-6 mM)")
        for name, c in self.impermeable.items():
            _finite(f"bath concentration of '{name}' [mM]", c, nonnegative=True)
        both = set(self.solutes) & set(self.impermeable)
        if both:
            raise ValueError(f"bath lists {sorted(both)} as both mobile and impermeable")
        charge = sum(self.valence(n) * c for n, c in self.solutes.items())
        scale = sum(abs(self.valence(n)) * c for n, c in self.solutes.items()) or 1.0
        if abs(charge) > 1e-9 * scale:
            raise ValueError(f"bath is not electroneutral: sum z*c = {charge:+.6g} mM "
                             f"(cations minus anions; must be 0 to within 1e-9 relative)")

    def valence(self, name):
        """z of the mobile solute ``name`` (``valences``, else :data:`KNOWN_VALENCES`)."""
        z = self.valences.get(name, KNOWN_VALENCES.get(name))
        if z is None:
            raise ValueError(f"valence of bath solute '{name}' is unknown: pass "
                             f"Bath(..., valences={{'{name}': z}}) (known: "
                             f"{sorted(KNOWN_VALENCES)})")
        if isinstance(z, (bool, np.bool_)) or not isinstance(z, numbers.Integral):
            raise ValueError(f"valence of bath solute '{name}' must be an integer, got {z!r}")
        return int(z)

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


class Model:
    """Dimensionless constitutive constants (docs/theory.md §1–5) for one gel and its mobile solutes."""

    def __init__(self, gel: Gel, species, L0=1e-3, cross_diffusion=True):
        species = tuple(species)
        names = [s.name for s in species]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"species list has duplicate names: {dup}")
        if not isinstance(cross_diffusion, bool):
            raise ValueError(f"cross_diffusion must be True or False, got {cross_diffusion!r}")
        self.gel = gel
        self.species = species
        self.scales = Scales(Omega=gel.Omega, T=gel.T, L0=L0, D1=gel.D1)
        self.N_Omega = gel.N_Omega
        self.chi = gel.chi
        self.C_f = self.scales.conc_from_mM(gel.C_f_mM)
        self.z_f = gel.z_f
        self.names = tuple(names)
        self.z = tuple(s.z for s in species)
        self.d = tuple(s.D / gel.D1 for s in species)
        self.cross_diffusion = cross_diffusion
        if self.C_f > 0 and not any(z == -self.z_f for z in self.z):
            raise ValueError(
                "a charged gel needs a mobile counter-ion: no species has valence "
                f"{-self.z_f:+d} (species: {list(self.names)})")

    @property
    def n_solutes(self):
        return len(self.species)

    def with_(self, **changes):
        """A copy with other switches (e.g. ``cross_diffusion=False``)."""
        kw = dict(gel=self.gel, species=self.species, L0=self.scales.L0,
                  cross_diffusion=self.cross_diffusion)
        kw.update(changes)
        return Model(**kw)

    def bath_state(self, bath: Bath) -> BathState:
        """Validate ``bath`` against the species and return its dimensionless state."""
        from .material import bath_chemical_potentials
        unknown = sorted(set(bath.solutes) - set(self.names))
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
        c = tuple(self.scales.conc_from_mM(bath.solutes[n]) for n in self.names)
        c_imp = self.scales.conc_from_mM(sum(bath.impermeable.values()))
        return BathState(c=c, c_impermeable=c_imp, mu=tuple(bath_chemical_potentials(c, c_imp)))


def salt_bath(c_mM, cation="Na", anion="Cl"):
    """A 1:1 salt bath of concentration ``c_mM`` > 0 (ionic strength I = c); the same checks
    as :class:`Bath` (zero is not a bath of the salt's ions: their potentials are ln c)."""
    return Bath({cation: c_mM, anion: c_mM})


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
