"""ngsgel: kinetics of polyelectrolyte gels on NGSolve (Zhang, Dehghany & Hu 2020)."""
from .units import Scales, AVOGADRO
from .inputs import Species, Gel, Bath, Model, salt_bath, nacl, table1_gel
from .equilibrium import solve_equilibrium, Equilibrium
from . import material, kinematics

__version__ = "0.1.0"

__all__ = ["Scales", "AVOGADRO", "Species", "Gel", "Bath", "Model", "salt_bath", "nacl",
           "table1_gel", "solve_equilibrium", "Equilibrium", "material", "kinematics"]
