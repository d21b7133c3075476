"""A weak polyacid gel rod moved from pH 3 to pH 7 and back at fixed salt (issue 21).

Not a paper benchmark: the paper's free energy has the dissociation term W_dis (Eq. 29) but
its benchmarks take the groups as fully dissociated. Here τ acid groups (pKa) per dry volume
dissociate in local equilibrium with the gel's H⁺ (docs/theory.md §4b), H⁺ is a mobile species
with its own diffusivity, and φ is a field (no closed form). A long rod, plane strain: the
quarter disk of the axon (``model=2d``) or the same physics in 1D (``model=radial``, default).
Equilibrated at ``pH_low``, then ``pH_high`` for ``hours_high`` and ``pH_low`` for
``hours_low``; NaCl ``salt_mM`` throughout, pH set with HCl (``ngsgel.ph_bath``).

series.csv: t_h, stretch (outer radius / dry), volume_ratio (V / V_dry), pH and α at the
centre; the VTK carries the local pH and α. summary.json: the equilibria at both pH and how
far the run came to them.
"""
import os

import numpy as np

from ..inputs import Gel, Species, Model, ph_bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..distributed import distribute
from ..equilibrium import solve_equilibrium
from ._base import Scene, Setting, Job, jacobian_setting, write_series
from ..files import save_figure

SERIES = ("t_h", "stretch", "volume_ratio", "pH_center", "alpha_center")


class PH(Scene):
    name = "ph"
    title = "weak polyacid gel rod, pH 3 -> 7 -> 3 at fixed salt (W_dis, Eq. 29; not in the paper)"
    settings = {
        "model": Setting("radial", "", "radial: 1D in the dry radius; 2d: plane-strain quarter "
                         "disk (the same physics)", choices=("radial", "2d")),
        "N_Omega": Setting(0.01, "", "chain density times Omega", low=1e-8, high=10.0),
        "chi": Setting(0.3, "", "Flory-Huggins parameter", low=-5.0, high=5.0),
        "ionizable_mM": Setting(500.0, "mM", "acid groups per dry volume", low=1e-6, high=1e4),
        "pKa": Setting(4.5, "", "pKa of the acid groups", low=-2.0, high=16.0),
        "salt_mM": Setting(100.0, "mM", "NaCl in the bath", low=1e-3, high=5000.0),
        "pH_low": Setting(3.0, "", "pH of the initial and last bath", low=0.0, high=14.0),
        "pH_high": Setting(7.0, "", "pH of the second bath", low=0.0, high=14.0),
        "hours_high": Setting(12.0, "h", "time at pH_high", low=1e-9, high=1e6),
        "hours_low": Setting(12.0, "h", "time back at pH_low", low=1e-9, high=1e6),
        "radius_mm": Setting(0.1, "mm", "dry radius of the rod", low=1e-6, high=1e3),
        "D1": Setting(4.69e-8, "m^2/s", "solvent diffusivity (Table 1 gel's)", low=1e-15,
                      high=1e-3),
        "D_H": Setting(9.3e-9, "m^2/s", "H+ diffusivity", low=1e-15, high=1e-3),
        "D_Na": Setting(1.33e-9, "m^2/s", "Na+ diffusivity", low=1e-15, high=1e-3),
        "D_Cl": Setting(2.03e-9, "m^2/s", "Cl- diffusivity", low=1e-15, high=1e-3),
        "hydroxide": Setting(True, "", "OH- as a species, tied to H+ by water's ionic product "
                             "(in the baths and the gel)"),
        "D_OH": Setting(5.27e-9, "m^2/s", "OH- diffusivity", low=1e-15, high=1e-3),
        "maxh": Setting(0.03, "R0", "mesh size (model 2d)", low=1e-3, high=1.0),
        "boundary_maxh": Setting(0.03, "R0", "mesh size along the permeable arc (model 2d)",
                                 low=1e-4, high=1.0),
        "cells": Setting(100, "", "cells of the 1D mesh (model radial)", low=2, high=100000),
        "grading": Setting(1.0, "", "largest / smallest cell, smallest at the surface (model "
                           "radial; the fronts cross the whole rod, so uniform)", low=1.0,
                           high=1e6),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-5, "R0", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0_s": Setting(1e-4, "s", "first step after each bath change", low=1e-12, high=1e4),
        "jacobian": jacobian_setting("reuse"),
    }
    # the protonation front after the return to pH_low is self-sharpening: where cells are
    # coarser than it, the centre's pH overshoots by units (graded 20 cells: pH 9.4 for a
    # true 6.8; uniform 100: none), so the meshes are uniform and fine
    presets = {"fast": {"cells": 40, "rtol": 3e-3}, "paper": {}}

    @staticmethod
    def model(p):
        gel = Gel(N_Omega=p["N_Omega"], chi=p["chi"], z_f=-1, D1=p["D1"],
                  ionizable_mM=p["ionizable_mM"], pKa=p["pKa"])
        species = (Species("H", +1, p["D_H"]), Species("Na", +1, p["D_Na"]),
                   Species("Cl", -1, p["D_Cl"]))
        if p["hydroxide"]:
            species += (Species("OH", -1, p["D_OH"]),)
        return Model(gel, species, L0=1e-3 * p["radius_mm"])

    @staticmethod
    def bath(p, pH):
        """The bath at ``pH``: NaCl of salt_mM brought there with HCl or NaOH."""
        return ph_bath(pH, p["salt_mM"], hydroxide=p["hydroxide"])

    def simulate(self, p, out=None, vtk=False, quiet=True, control=None, summary=True):
        from .. import geometries as geo
        model = self.model(p)
        sc = model.scales
        low, high = self.bath(p, p["pH_low"]), self.bath(p, p["pH_high"])
        t1 = sc.time_from_h(p["hours_high"])
        prot = Protocol(low, [(0.0, high), (t1, low)])
        if p["model"] == "2d":
            mesh = distribute(geo.quarter_disk(1.0, p["maxh"], p["boundary_maxh"]))
            kin, bcs = "plane_strain", {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}
            centre, edge = (0.0, 0.0), (1.0, 0.0)
        else:
            mesh = geo.interval(1.0, p["cells"], p["grading"])
            kin, bcs = "radial", {"bottom": "fix", "top": "permeable"}
            centre, edge = (0.0,), (1.0,)
        radial = p["model"] == "radial"
        t_end = t1 + sc.time_from_h(p["hours_low"])
        hours = [h for h in (0.5, 1, 2, 4, 8, 16, 32) if h < p["hours_high"]]
        vtk_times = [0.0] + [sc.time_from_h(h) for h in hours] + [t1, t_end]
        probes = {
            "stretch": lambda s: 1.0 + (s.at(*edge)(s.u) if radial else s.at(*edge)(s.u)[0]),
            "pH_center": lambda s: s.at(*centre)(s.fields["pH"]),
            "alpha_center": lambda s: s.at(*centre)(s.fields["alpha"])}
        sim = Simulation(mesh, model, kin, bcs, prot, probes=probes, out=out, vtk=vtk,
                         vtk_times=vtk_times, vtk_land=True, quiet=quiet,
                         time_unit=("t_h", sc.time_to_h), rtol=p["rtol"], atol_u=p["atol_u"],
                         atol_mu=p["atol_mu"], dt0=sc.time_from_s(p["dt0_s"]),
                         jacobian=p["jacobian"], name="ph", summary=summary)
        dry = sim.dry_volume
        sim.probes["volume_ratio"] = lambda s: s.values["volume"] / dry
        sim.run(t_end, control=control)
        return sim

    def equilibrium(self, model, p, pH):
        """The homogeneous equilibrium (plane strain) and its α at ``pH``."""
        eq = solve_equilibrium(model, self.bath(p, pH), "plane_strain")
        return eq, eq.alpha(model)

    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        with Job(self, out, control, quiet) as job:
            sim = self.simulate(p, out=out, vtk=vtk, quiet=quiet, control=job.control,
                                summary=False)
            model, sc = sim.model, sim.model.scales
            t1 = sc.time_from_h(p["hours_high"])
            t = sim.series("t")
            V = sim.series("volume_ratio")
            job.summary = summary = dict(sim.summary)
            summary["settings"] = p
            for key, pH, i in (("low", p["pH_low"], -1),
                               ("high", p["pH_high"], int(np.searchsorted(t, t1)))):
                eq, alpha = self.equilibrium(model, p, pH)
                summary[f"equilibrium_{key}"] = {
                    "pH": pH, "J": eq.J, "stretch": eq.free_stretch, "phi": eq.phi,
                    "alpha": alpha,
                    "pH_inside": float(pH + eq.phi / np.log(10.0))}
                summary[f"volume_ratio_end_{key}"] = float(V[i])
                summary[f"rel_distance_to_equilibrium_end_{key}"] = float(V[i] / eq.J - 1.0)
            summary["volume_ratio_initial"] = float(V[0])
            summary["volume_ratio_max"] = float(V.max())
            write_series(sim, out, SERIES)
            self.figure(sim, summary, out, p)
            return job.finish(summary)

    @staticmethod
    def figure(sim, summary, out, p):
        from ..plotting import plt
        t = sim.series("t_h")
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        a1.plot(t, sim.series("volume_ratio"), "-", color="C0")
        for key, ls in (("high", "--"), ("low", ":")):
            eq = summary[f"equilibrium_{key}"]
            a1.axhline(eq["J"], color="0.5", ls=ls, lw=1,
                       label=f"equilibrium at pH {eq['pH']:g}: J = {eq['J']:.3f}")
        a1.axvline(p["hours_high"], color="0.8", lw=1)
        a1.set_xlabel("t [h]")
        a1.set_ylabel("V / V_dry")
        a1.legend(fontsize=8)
        a2.plot(t, sim.series("pH_center"), "-", color="C1", label="pH at the centre")
        a2.set_xlabel("t [h]")
        a2.set_ylabel("pH")
        b = a2.twinx()
        b.plot(t, sim.series("alpha_center"), "--", color="C2", label="α at the centre")
        b.set_ylabel("degree of dissociation α")
        a2.legend(loc="upper left", fontsize=8)
        b.legend(loc="lower right", fontsize=8)
        fig.suptitle(f"weak polyacid rod (pKa {p['pKa']:g}) in {p['salt_mM']:g} mM NaCl: "
                     f"pH {p['pH_low']:g} -> {p['pH_high']:g} -> {p['pH_low']:g}")
        fig.tight_layout()
        save_figure(fig, os.path.join(out, "ph.png"), dpi=130)
        plt.close(fig)


SCENE = PH()
