"""Textbook swelling problems to check a gel code on (issue 22): a film bonded to a substrate,
a long cylinder with a free axial stretch, a sphere.

Not a paper benchmark. A gel (neutral by default: the Hong et al. 2008 gel, NΩ = 1e-3,
χ = 0.4) starts at equilibrium with a bath of solvent potential ``mu_before`` (kT, set by an
impermeable solute; with ``c_ion`` > 0 mM of NaCl as well), then the bath changes to
``mu_after``. Lengths in the dry size (film thickness or radius), time in (dry size)²/D1.

- ``film``: bonded to a rigid impermeable substrate at lateral stretch ``lambda_f``
  (kinematics "confined1d", the substrate at Z = 0, the bath at Z = 1);
- ``long_cylinder``: a long rod, radially symmetric, free uniform axial stretch λz with zero
  net axial force (kinematics "long_cylinder");
- ``sphere``: radially symmetric (kinematics "spherical").

series.csv: t, V (V / V_dry), H (film: thickness / dry) or a (outer radius / dry), lambda_z
(long cylinder), then the simulation's columns. summary.json: the equilibria before and after
and the distance of the end state to the latter.
"""
import os

import numpy as np

from ..inputs import Gel, Model, Bath, nacl, MOBILITY_LAWS
from ..kinematics import Confined1D
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ._base import Scene, Setting, Job, jacobian_setting, write_series
from ..files import save_figure

SHAPES = {"film": "confined1d", "long_cylinder": "long_cylinder", "sphere": "spherical"}


class Swelling(Scene):
    name = "swelling"
    title = "film, long cylinder or sphere after a change of the bath's solvent potential"
    settings = {
        "shape": Setting("film", "", "film (on a substrate), long_cylinder (free axial "
                         "stretch) or sphere", choices=tuple(SHAPES)),
        "lambda_f": Setting(1.0, "", "lateral stretch of the film (bonded at it)", low=0.1,
                            high=100.0),
        "N_Omega": Setting(1e-3, "", "chain density times Omega", low=1e-8, high=10.0),
        "chi": Setting(0.4, "", "Flory-Huggins parameter", low=-5.0, high=5.0),
        "C_f_mM": Setting(0.0, "mM", "fixed charge per dry volume (negative groups; needs "
                          "c_ion > 0)", low=0.0, high=1e4),
        "c_ion": Setting(0.0, "mM", "NaCl in both baths (0: no mobile ions)", low=0.0,
                         high=5000.0),
        "mu_before": Setting(-0.01, "kT", "bath solvent potential before t = 0 (an "
                             "impermeable solute sets it; <= -2 c_ion Omega)", low=-10.0,
                             high=0.0),
        "mu_after": Setting(0.0, "kT", "bath solvent potential after t = 0", low=-10.0,
                            high=0.0),
        "mobility_law": Setting("current", "", "solvent mobility (docs/theory.md §5b)",
                                choices=MOBILITY_LAWS),
        "D_ion": Setting(0.1, "D1", "ion diffusivity / D1 (with c_ion > 0)", low=1e-8,
                         high=1e3),
        "cells": Setting(100, "", "cells of the 1D mesh", low=2, high=100000),
        "grading": Setting(50.0, "", "largest / smallest cell (smallest at the bath)",
                           low=1.0, high=1e8),
        "rtol": Setting(1e-4, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-6, "L0", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-6, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0": Setting(1e-6, "L0^2/D1", "first step", low=1e-14, high=1.0),
        "t_end": Setting(1e5, "L0^2/D1", "latest end time (runs stop at equilibrium)",
                         low=1e-12, high=1e12),
        "settle": Setting(1e-9, "", "stop when the volume is within settle (relative) of "
                          "the equilibrium's", low=1e-14, high=1e-2),
        "jacobian": jacobian_setting("reuse"),
    }
    presets = {"fast": {"cells": 40, "rtol": 1e-3, "atol_u": 1e-5, "atol_mu": 1e-5,
                        "settle": 1e-6},
               "fine": {"cells": 400, "grading": 100.0, "rtol": 1e-6, "atol_u": 1e-8,
                        "atol_mu": 1e-8}, "paper": {}}

    @staticmethod
    def model(p):
        gel = Gel(N_Omega=p["N_Omega"], chi=p["chi"], C_f_mM=p["C_f_mM"], z_f=-1, D1=1e-9)
        species = nacl(p["D_ion"] * 1e-9, p["D_ion"] * 1e-9) if p["c_ion"] > 0 else ()
        return Model(gel, species, L0=1e-3, mobility_law=p["mobility_law"])

    @staticmethod
    def bath(model, p, mu):
        """The bath of solvent potential ``mu`` [kT]: NaCl c_ion plus the impermeable solute
        that brings μ̄1 = −Σ c̄ (van 't Hoff) down to ``mu``."""
        sc = model.scales
        ions = {"Na": p["c_ion"], "Cl": p["c_ion"]} if p["c_ion"] > 0 else {}
        c_imp = -mu - sc.conc_from_mM(2.0 * p["c_ion"])
        if c_imp < -1e-15:
            raise ValueError(f"a bath solvent potential of {mu:g} kT needs less salt: "
                             f"{p['c_ion']:g} mM NaCl alone gives "
                             f"{-sc.conc_from_mM(2.0 * p['c_ion']):.6g} kT")
        return Bath(ions, {"IS": sc.conc_to_mM(max(c_imp, 0.0))} if c_imp > 0 else {})

    def kinematics(self, p):
        shape = SHAPES[p["shape"]]
        return Confined1D(p["lambda_f"]) if shape == "confined1d" else shape

    def simulate(self, p, out=None, quiet=True, control=None, summary=True, land_at=()):
        """One run; its steps land on ``land_at`` (e.g. a reference solution's times)."""
        from .. import geometries as geo
        model = self.model(p)
        before, after = self.bath(model, p, p["mu_before"]), self.bath(model, p, p["mu_after"])
        kin = self.kinematics(p)
        eq1 = solve_equilibrium(model, after, kin)
        mesh = geo.interval(1.0, p["cells"], p["grading"])
        top = mesh(1.0)
        film = p["shape"] == "film"
        probes = {"V": lambda s: s.values["volume"] / dry,
                  ("H" if film else "a"): lambda s: 1.0 + s.u(top)}

        def settled(s):
            return abs(s.values["volume"] / dry / eq1.J - 1.0) < p["settle"]

        sim = Simulation(mesh, model, kin, {"bottom": "fix", "top": "permeable"},
                         Protocol.step(before, after), probes=probes, out=out, quiet=quiet,
                         rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=p["dt0"], jacobian=p["jacobian"], name="swelling",
                         summary=summary)
        dry = sim.dry_volume
        sim.run(p["t_end"], stop_when=settled, control=control, land_at=land_at)
        return sim

    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        with Job(self, out, control, quiet) as job:
            sim = self.simulate(p, out=out, quiet=quiet, control=job.control, summary=False)
            model, kin = sim.model, self.kinematics(p)
            job.summary = summary = dict(sim.summary)
            summary["settings"] = p
            V = sim.series("V")
            for key, mu in (("before", p["mu_before"]), ("after", p["mu_after"])):
                eq = solve_equilibrium(model, self.bath(model, p, mu), kin)
                summary[f"equilibrium_{key}"] = {"J": eq.J, "stretches": list(eq.stretches)}
            summary["V_initial"], summary["V_final"] = float(V[0]), float(V[-1])
            summary["rel_distance_to_equilibrium"] = float(
                V[-1] / summary["equilibrium_after"]["J"] - 1.0)
            if "lambda_z" in sim.columns:
                N = sim.series("axial_force")
                summary["max_abs_axial_force"] = float(np.abs(N).max())
            first = ["t", "V", "H" if p["shape"] == "film" else "a"]
            first += ["lambda_z"] if "lambda_z" in sim.columns else []
            write_series(sim, out, first)
            self.figure(sim, summary, first[2], out, p)
            return job.finish(summary)

    @staticmethod
    def figure(sim, summary, column, out, p):
        from ..plotting import plt
        t = sim.series("t")
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.semilogx(t[1:], sim.series(column)[1:], "-", label=column)
        if "lambda_z" in sim.columns:
            ax.semilogx(t[1:], sim.series("lambda_z")[1:], "--", label="λz")
        ax.set_xlabel("D1 t / L0²")
        ax.set_ylabel("stretch")
        ax.set_title(f"{p['shape']}: μ̄ {p['mu_before']:g} → {p['mu_after']:g} kT "
                     f"({p['mobility_law']} mobility)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, os.path.join(out, "swelling.png"), dpi=130)
        plt.close(fig)


SCENE = Swelling()
