"""Benchmark 1: swelling of an axon when the impermeable solute is removed (paper Sec. 5.1,
Figs. 3–4).

An infinitely long axon as a plane-strain quarter disk of dry radius R0 (= L0), symmetry
edges on the axes, the arc permeable and traction free. NΩ = 0.01, χ = 0.1, fixed charge
200 mM nominal (negative); Na+ 10, K+ 100, Cl− 110 mM and 402.7 mM impermeable solute until
t = 0, the same ions without it afterwards. Probes: ``stretch`` = outer radius / R0 and the
nominal concentrations at the centre, against t = D1 t / R0².
"""
import os

import numpy as np

from ..inputs import Model, Gel, Species, Bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ._base import Scene, Setting, write_json

IONS_mM = {"Na": 10.0, "K": 100.0, "Cl": 110.0}
IS_mM = 402.7


def axon_model(d=1e-2, D1=5e-8, cross_diffusion=True):
    gel = Gel(N_Omega=0.01, chi=0.1, C_f_mM=200.0, z_f=-1, D1=D1)
    species = [Species("Na", +1, d * D1), Species("K", +1, d * D1), Species("Cl", -1, d * D1)]
    return Model(gel, species, L0=1e-6, cross_diffusion=cross_diffusion)


def axon_baths(is_mM=IS_mM):
    return Bath(dict(IONS_mM), {"IS": is_mM}), Bath(dict(IONS_mM))


class Axon(Scene):
    name = "axon"
    title = "axon swelling after removal of the impermeable solute (paper Sec. 5.1, Figs. 3-4)"
    settings = {
        "d": Setting(1e-2, "-", "D_ion / D1 for Na+, K+, Cl-", low=1e-6, high=1e3),
        "IS": Setting(IS_mM, "mM", "impermeable solute in the initial bath", low=0.0, high=1e4),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "maxh": Setting(0.1, "R0", "mesh size", low=1e-3, high=1.0),
        "boundary_maxh": Setting(0.02, "R0", "mesh size at the permeable arc", low=1e-4, high=1.0),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-5, "R0", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14, high=1.0),
        "dt0": Setting(1e-6, "R0^2/D1", "first step (the paper's FEM used 1e-6)", low=1e-16, high=1.0),
        "t_end": Setting(100.0, "R0^2/D1", "latest end time (runs stop at equilibrium)",
                         low=1e-12, high=1e12),
        "figures": Setting(True, "", "also compute the no-cross-diffusion curves of Fig. 4"),
    }
    presets = {"fast": {"maxh": 0.25, "boundary_maxh": 0.06, "rtol": 3e-3, "figures": False},
               "paper": {}}

    def simulate(self, p, out=None, vtk=False, quiet=True, t_out=None):
        from .. import geometries as geo
        model = axon_model(p["d"], cross_diffusion=p["cross_diffusion"])
        before, after = axon_baths(p["IS"])
        lam_inf = solve_equilibrium(model, after, "plane_strain").free_stretch
        mesh = geo.quarter_disk(1.0, maxh=p["maxh"], boundary_maxh=p["boundary_maxh"])
        centre = mesh(0.0, 0.0)
        edge = mesh(1.0, 0.0)
        mM = model.scales.conc_to_mM

        def stretch(sim):
            return 1.0 + sim.problem.gf.components[0](edge)[0]

        def centre_conc(k):
            def probe(sim):
                return mM(sim.centre_C[k](centre))
            return probe

        probes = {"stretch": stretch}
        for k, n in enumerate(model.names):
            probes[f"C_{n}_center"] = centre_conc(k + 1)

        def settled(sim):
            return abs(sim.rows[-1]["stretch"] - lam_inf) < 1e-5 * lam_inf if sim.rows else False

        sim = Simulation(mesh, model, "plane_strain",
                         {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"},
                         Protocol.step(before, after), probes=probes, out=out, vtk=vtk,
                         quiet=quiet, rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=p["dt0"], name="axon")
        sim.centre_C = sim.problem.state_cf(sim.problem.gf)["C"]
        sim.run(p["t_end"], t_out=[1e-3, 1e-2, 0.1, 1.0, 10.0] if t_out is None else t_out,
                stop_when=None if t_out is not None else settled)
        return sim, lam_inf

    def run(self, p, out, *, vtk=True, quiet=True):
        sim, lam_inf = self.simulate(p, out=out, vtk=vtk, quiet=quiet)
        model = sim.model
        before, after = axon_baths(p["IS"])
        eq0 = solve_equilibrium(model, before, "plane_strain")
        eq1 = solve_equilibrium(model, after, "plane_strain")
        t = sim.series("t")
        summary = sim.summary
        summary.update({"settings": p, "lambda0": eq0.free_stretch, "lambda_inf": lam_inf,
                        "stretch_initial": float(sim.series("stretch")[0]),
                        "stretch_final": float(sim.series("stretch")[-1]),
                        "equilibrium_nominal_mM_initial": eq0.nominal_mM(model),
                        "equilibrium_nominal_mM_final": eq1.nominal_mM(model)})
        for n in ("Na", "Cl"):
            c = sim.series(f"C_{n}_center")
            i = int(np.argmax(c))
            summary[f"C_{n}_center_peak"] = float(c[i])
            summary[f"C_{n}_center_t_peak"] = float(t[i])
            summary[f"C_{n}_center_final"] = float(c[-1])
        curves = {"cross": sim}
        if p["figures"]:
            curves["no_cross"], _ = self.simulate(dict(p, cross_diffusion=not p["cross_diffusion"]))
            for n in ("Na", "Cl"):
                c = curves["no_cross"].series(f"C_{n}_center")
                summary[f"C_{n}_center_peak_no_cross"] = float(c.max())
                summary[f"C_{n}_center_final_no_cross"] = float(c[-1])
        self.figures(curves, lam_inf, out)
        write_json(os.path.join(out, "summary.json"), summary)
        return summary

    def figures(self, curves, lam_inf, out):
        from ..plotting import plt
        sim = curves["cross"]
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.plot(sim.series("t"), sim.series("stretch"), "o", ms=3, label="FEM (ngsgel)")
        ax.axhline(lam_inf, color="0.5", ls=":", label=f"λ∞ = {lam_inf:.4f}")
        ax.set_xscale("symlog", linthresh=1e-3)
        ax.set_xlabel("D1 t / R0²")
        ax.set_ylabel("stretch r(R0) / R0")
        ax.set_title("Fig. 3")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "fig3.png"), dpi=130)
        plt.close(fig)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, n in zip(axes, ("Na", "Cl")):
            for key, ls in (("cross", "-"), ("no_cross", "--")):
                if key in curves:
                    s = curves[key]
                    ax.semilogx(s.series("t")[1:], s.series(f"C_{n}_center")[1:], ls,
                                label="with cross-diffusion" if key == "cross" else "without")
            ax.set_xlabel("D1 t / R0²")
            ax.set_ylabel(f"nominal C_{n} at the centre [mM]")
            ax.legend(fontsize=8)
        fig.suptitle("Fig. 4")
        fig.tight_layout()
        fig.savefig(os.path.join(out, "fig4.png"), dpi=130)
        plt.close(fig)


SCENE = Axon()
