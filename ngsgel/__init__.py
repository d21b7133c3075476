"""ngsgel: kinetics of polyelectrolyte gels on NGSolve (Zhang, Dehghany & Hu 2020)."""
from .units import Scales, AVOGADRO
from .inputs import Species, Gel, Bath, Model, salt_bath, ph_bath, nacl, table1_gel, table1_model
from .protocol import Protocol
from .equilibrium import solve_equilibrium, Equilibrium
from . import material, kinematics

__version__ = "0.1.0"

__all__ = ["Scales", "AVOGADRO", "Species", "Gel", "Bath", "Model", "salt_bath", "ph_bath", "nacl",
           "table1_gel", "table1_model", "Protocol", "solve_equilibrium", "Equilibrium",
           "material", "kinematics", "Simulation", "RunControl"]


def __getattr__(name):
    # the transient solver on first use: ``import ngsgel`` stays light for the equilibrium layer
    if name in ("Simulation", "RunControl"):
        from . import simulation
        return getattr(simulation, name)
    raise AttributeError(f"module 'ngsgel' has no attribute {name!r}")
