"""Independent reference solvers (numpy/scipy only, no NGSolve) for verifying the FEM.

Method of lines with cell-centred finite volumes in the dry (Lagrangian) coordinate, the
same material model (:mod:`ngsgel.material`), implicit variable-step BDF2 with local error
control and Newton on a coloured complex-step band Jacobian:

- :func:`solve_confined1d` — the laterally confined column (paper Sec. 5.3, benchmark 3);
- :func:`solve_radial` — the plane-strain disk (paper Sec. 5.1, the axon, benchmark 1);
- :func:`terzaghi_displacement`, :func:`confined_neutral_diffusivity` — the linearised
  solution of the confined column of a gel without ions (a check of both solvers).

Everything is dimensionless (lengths / L0 or R0, time / (L0²/D1)).
"""
from .confined1d import (solve_confined1d, Confined1DResult, integrate, graded_nodes,
                         StepFailure, Stats)
from .radial import solve_radial, RadialResult
from .analytic import terzaghi_U as terzaghi_displacement   # one Terzaghi series for all


def confined_neutral_diffusivity(model, J, mu, lambda_f):
    """Effective (Lagrangian) diffusivity of the linearised confined column, no ions.

    Derivation.  Only the solvent moves (C_f = 0, no solute, or solutes that do not change:
    this form is for ``species=()``).  In a cell the mechanics is local,
    Π(J, μ1) = Π_mech(J) := NΩ(λz² − 1)/J with λz = J/λf², and Π(J, μ1) = μ1 − f(J) with
    f(J) = ln(1 − 1/J) + 1/J + χ/J² (Eq. 31b), so μ1 = g(J) := f(J) + Π_mech(J) is a function
    of J alone.  The solvent balance ∂C1/∂t + ∂Flux1/∂Z = 0 with C1 = J − 1 and
    Flux1 = −C1 λz⁻² ∂μ1/∂Z (Eq. 58a, no solutes) becomes

        ∂J/∂t = ∂/∂Z ( C1 g'(J) / λz² · ∂J/∂Z ),

    a nonlinear diffusion equation for J; linearised about a state J,

        D_eff = C1 (dΠ_mech/dJ − ∂Π/∂J|_μ) / λz²,
        dΠ_mech/dJ = NΩ (1/λf⁴ + 1/J²),   −∂Π/∂J|_μ = f'(J) = 1/(J²(J − 1)) − 2χ/J³.

    (In units of D1; with no extra factor J: the nominal flux already carries C1.)  Since
    u_top = ∫(λz − 1) dZ is linear in J, u_top(t) obeys the Terzaghi consolidation series
    with one drained face (:func:`terzaghi_displacement`).  ∂Π/∂J|_μ is taken from
    ``material.osmotic_pressure`` by a central difference, so the model is written once.
    """
    lz = J / lambda_f ** 2
    dpm = model.N_Omega * (1.0 / lambda_f ** 4 + 1.0 / J ** 2)
    h = 1e-6 * J
    mu = list(mu)
    from .. import material
    dpc = (material.osmotic_pressure(J + h, mu, model)
           - material.osmotic_pressure(J - h, mu, model)) / (2.0 * h)
    return (J - 1.0) * (dpm - dpc) / lz ** 2


__all__ = ["solve_confined1d", "Confined1DResult", "solve_radial", "RadialResult",
           "integrate", "graded_nodes", "StepFailure", "Stats",
           "confined_neutral_diffusivity", "terzaghi_displacement"]
