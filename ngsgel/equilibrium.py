"""Homogeneous equilibrium of a gel in a bath (paper Eqs. 37–40, 49–52, 54; docs/theory.md §8).

μ_k = μ̄_k, electroneutral, stress free in the free directions: with free stretch λ,
Π(J, μ̄) = NΩ (λ² − 1)/J. The unknown is one scalar, solved in y = ln(J − 1) on a bracket
so that it is robust from collapsed (J → 1) to hugely swollen (J ~ 1e6) states. When several
roots exist (volume phase transition) the one of least grand energy Ŵ is returned.
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from . import material
from .inputs import Bath, BathState, Model, _finite
from .kinematics import make_kinematics


@dataclass(frozen=True)
class Equilibrium:
    """A homogeneous equilibrium state (dimensionless; ``model.scales`` converts)."""
    kinematics: str
    stretches: tuple        # principal stretches (mesh axes first)
    free_stretch: float
    J: float
    mu: tuple               # (μ1, μ_2, …)
    C: tuple                # nominal amounts (C1 = J − 1, then solutes; H counts bound H)
    c: tuple                # true concentrations of the free species
    phi: float              # electric potential, kT/e
    Pi: float               # osmotic pressure, kT/Ω
    names: tuple            # ("solvent", solute names…)
    n_roots: int = 1        # number of stationary states found (>1 near a phase transition)

    def nominal_mM(self, model):
        return {n: model.scales.conc_to_mM(C) for n, C in zip(self.names, self.C)}

    def true_mM(self, model):
        return {n: model.scales.conc_to_mM(c) for n, c in zip(self.names, self.c)}

    def alpha(self, model):
        """Charged fraction α of the weak groups (docs/theory.md §4b); None without them."""
        if not model.has_weak_groups:
            return None
        return float(material.dissociation_degree(self.mu[1 + model.i_H], self.phi, model))


def _mechanical_pressure(J, kin, N_Omega):
    lam = kin.free_stretch(J)
    return N_Omega * (lam * lam - 1.0) / J


def _residual(y, mu, model, kin):
    J = 1.0 + np.exp(y)
    return material.osmotic_pressure(J, mu, model) - _mechanical_pressure(J, kin, model.N_Omega)


def _grand_energy_at(J, mu, model, kin):
    st = np.array(kin.stretches(kin.free_stretch(J)))
    return material.grand_energy(np.sum(st ** 2), J, mu, model)


def solve_equilibrium(model, bath, kinematics="3d", *, J_max=1e7, **kin_kw) -> Equilibrium:
    """Homogeneous equilibrium of ``model`` with ``bath`` (a ``Bath`` or a ``BathState``).

    kinematics: "3d" or "axisymmetric" (free isotropic), "plane_strain" (λ, λ, 1),
    "confined1d" (λf, λf, λz; pass ``lambda_f``).
    """
    if not isinstance(model, Model):
        raise TypeError(f"model must be a Model, got {type(model).__name__}")
    J_max = _finite("J_max (largest J searched)", J_max)
    if not J_max > 1:
        raise ValueError(f"J_max (largest J searched) must be > 1, got {J_max!r}")
    kin = make_kinematics(kinematics, **kin_kw)
    if not isinstance(bath, (Bath, BathState)):
        raise TypeError(f"bath must be a Bath (or a BathState), got {type(bath).__name__}")
    state = bath if isinstance(bath, BathState) else model.bath_state(bath)
    mu = tuple(state.mu)
    ys = np.linspace(np.log(1e-10), np.log(J_max), 2000)
    with np.errstate(all="ignore"):         # overflow is reported just below
        r = _residual(ys, mu, model, kin)
    if not np.all(np.isfinite(r)):
        J = 1.0 + np.exp(ys[~np.isfinite(r)][0])
        lam_f = f", lambda_f = {kin.lambda_f:g}" if hasattr(kin, "lambda_f") else ""
        raise ValueError(
            f"the equilibrium equations overflow at J = {J:.3g} ({kin.name} kinematics{lam_f}): "
            f"N_Omega = {model.N_Omega:g}, chi = {model.chi:g}, C_f = {model.C_f:g} and the "
            f"bath's total concentration {sum(state.c) + state.c_impermeable:g} (units of "
            f"1/Omega) must keep them within the float range for J in (1, J_max = {J_max:g})")
    idx = np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) < 0)[0]
    if idx.size == 0:
        raise ValueError(f"no homogeneous equilibrium with J in (1, {J_max:g}) for this gel and "
                         "bath (the gel collapses or swells without bound)")
    roots = [brentq(_residual, ys[i], ys[i + 1], args=(mu, model, kin), xtol=1e-14, rtol=1e-15)
             for i in idx]
    Js = [1.0 + np.exp(y) for y in roots]
    # only sign changes from + to − are stable (energy minima in λ)
    stable = [J for J, i in zip(Js, idx) if r[i] > 0] or Js
    J = min(stable, key=lambda J: _grand_energy_at(J, mu, model, kin))
    return _state(model, kin, mu, J, len(stable))


def _state(model, kin, mu, J, n_roots):
    phi = material.electric_potential(J, mu, model)
    C = tuple(float(v) for v in material.nominal_concentrations(J, mu, model, phi))
    c = tuple(float(v) for v in material.true_concentrations(J, mu, model, phi))
    lam = kin.free_stretch(J)
    return Equilibrium(kinematics=kin.name, stretches=tuple(float(s) for s in kin.stretches(lam)),
                       free_stretch=float(lam), J=float(J), mu=mu, C=C, c=c,
                       phi=float(phi),
                       Pi=float(material.osmotic_pressure(J, mu, model, phi)),
                       names=("solvent",) + tuple(model.names), n_roots=n_roots)


def swelling_curve(model, salts_mM, kinematics="3d", **kin_kw):
    """Equilibrium J in 1:1 salt baths of the given concentrations [mM] (paper Fig. 5)."""
    from .inputs import salt_bath
    return np.array([solve_equilibrium(model, salt_bath(float(c)), kinematics, **kin_kw).J
                     for c in salts_mM])


def write_fig5(out, model=None, c_min=1.0, c_max=1000.0, n=61, prepared_J=None,
               marks=(50.0, 200.0)):
    """Paper Fig. 5: equilibrium J (w.r.t. dry) of ``model`` (default: the Table 1 gel in
    NaCl) from ``c_min`` to ``c_max`` mM: ``out/equilibrium.csv`` (I_mM, J, J_prepared) and
    ``out/equilibrium.png``. Returns (salts, J)."""
    import csv
    import os
    from .inputs import Model, table1_gel, nacl, TABLE1_PREPARED_J
    from .plotting import plt
    # here, not at the top: the physics (and the reference solvers on it) runs without NGSolve
    from .distributed import output
    from .files import atomic_file, save_figure
    model = model or Model(table1_gel(), nacl())
    J_prep = TABLE1_PREPARED_J if prepared_J is None else prepared_J
    if not (0 < c_min < c_max) or int(n) < 2:
        raise ValueError(f"the salt range needs 0 < c_min < c_max and n >= 2, got c_min = "
                         f"{c_min!r}, c_max = {c_max!r}, n = {n!r}")
    salts = np.logspace(np.log10(c_min), np.log10(c_max), int(n))
    Js = swelling_curve(model, salts)
    os.makedirs(out, exist_ok=True)
    with atomic_file(output(os.path.join(out, "equilibrium.csv")), newline="") as f:
        w = csv.writer(f)
        w.writerow(["I_mM", "J", "J_prepared"])
        for c, J in zip(salts, Js):
            w.writerow([f"{c:.10g}", f"{J:.10g}", f"{J / J_prep:.10g}"])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(salts, Js, "-", color="C0", label="equilibrium J (Table 1 gel, NaCl)")
    ax.axhline(J_prep, color="0.4", ls="--", lw=1, label=f"as prepared, J = {J_prep:g}")
    for c, Jc in zip(marks, swelling_curve(model, marks)):
        ax.plot([c], [Jc], "o", color="C1")
        ax.annotate(f"J({c:g} mM) = {Jc:.2f}", (c, Jc), textcoords="offset points",
                    xytext=(6, 6), fontsize=8)
    ax.set_xlabel("ionic strength I [mM]")
    ax.set_ylabel("swelling ratio J = V / V_dry")
    ax.set_title("Equilibrium swelling (paper Fig. 5)")
    ax.set_ylim(0, None)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, os.path.join(out, "equilibrium.png"), dpi=130)
    plt.close(fig)
    return salts, Js
