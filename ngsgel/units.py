"""SI at the user's surface, dimensionless inside (docs/theory.md §1, paper App. B).

Scales: stress kT/Ω, length L0, time L0²/D1, concentration 1/Ω, chemical potential kT,
electric potential kT/e, flux D1/(Ω L0), diffusivity D1.
"""
from dataclasses import dataclass
import math
import numbers

AVOGADRO = 6.02214076e23      # 1/mol; 1 mM = 1 mol/m³ = AVOGADRO particles per m³
BOLTZMANN = 1.380649e-23      # J/K
ELEMENTARY_CHARGE = 1.602176634e-19  # C


def is_finite_number(value):
    """A real number (not a bool) that is a finite float: nan, ±inf and integers beyond the
    float range (math.isfinite raises OverflowError for those) are not."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


@dataclass(frozen=True)
class Scales:
    """Reference scales that turn SI input into the dimensionless model and back.

    Omega: volume of a solvent molecule [m³]; T: temperature [K];
    L0: reference (dry) length [m]; D1: solvent diffusivity [m²/s].
    """
    Omega: float = 1e-28
    T: float = 300.0
    L0: float = 1e-3
    D1: float = 1e-8

    def __post_init__(self):
        for name in ("Omega", "T", "L0", "D1"):
            value = getattr(self, name)
            if not (is_finite_number(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")

    # concentration: mM (= mol/m³) <-> Ω·c
    def conc_from_mM(self, c_mM):
        return c_mM * AVOGADRO * self.Omega

    def conc_to_mM(self, c):
        return c / (AVOGADRO * self.Omega)

    def conc_from_number_density(self, n_per_m3):
        return n_per_m3 * self.Omega

    # time: s <-> D1 t / L0²
    @property
    def time_scale_s(self):
        return self.L0 ** 2 / self.D1

    def time_from_s(self, t_s):
        return t_s / self.time_scale_s

    def time_to_s(self, t):
        return t * self.time_scale_s

    def time_from_h(self, t_h):
        return self.time_from_s(3600.0 * t_h)

    def time_to_h(self, t):
        return self.time_to_s(t) / 3600.0

    # length: m <-> x / L0
    def length_from_m(self, x_m):
        return x_m / self.L0

    def length_to_m(self, x):
        return x * self.L0

    # stress: Pa <-> σ Ω / kT
    @property
    def stress_scale_Pa(self):
        return BOLTZMANN * self.T / self.Omega

    def stress_to_Pa(self, s):
        return s * self.stress_scale_Pa

    def diffusivity_from_SI(self, D):
        return D / self.D1
