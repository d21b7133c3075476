"""Benchmark 1: swelling of an axon when the impermeable solute is removed (paper Sec. 5.1,
Figs. 3–4).

An infinitely long axon as a plane-strain quarter disk of dry radius R0 (= L0), symmetry
edges on the axes, the arc permeable and traction free. NΩ = 0.01, χ = 0.1, fixed charge
200 mM nominal (negative); Na+ 10, K+ 100, Cl− 110 mM and 402.7 mM impermeable solute until
t = 0, the same ions without it afterwards. Probes: ``stretch`` = outer radius / R0 and the
nominal concentrations at the centre, against t = D1 t / R0².

``model=radial`` solves the same physics on a 1D mesh in the dry radius (kinematics
"radial", F = diag(1 + u', 1 + u/R, 1)): the same FEM code, a cheap fast path.

The run also solves the problem with the independent radial method-of-lines solver
(:func:`ngsgel.reference.radial.solve_radial`, "FD") from the same first step, evaluated at
the FEM's accepted times, and reports ``fd_fem_max_rel_diff`` = max_t |λ_FEM − λ_FD| / λ_FD.
"""
import csv
import os

import numpy as np

from ..inputs import Model, Gel, Species, Bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ..curves import extremum
from ..stopping import Near
from ..distributed import distribute, output
from ._base import Scene, Setting, Job, jacobian_setting
from ..parallel import scene_run
from .._blas import single_blas_thread   # also for the scipy reference solver
from ..files import atomic_file, save_figure

IONS_mM = {"Na": 10.0, "K": 100.0, "Cl": 110.0}
MODEL_WORDS = {"2d": "plane-strain quarter disk", "radial": "1D in the radius"}
IS_mM = 402.7
SERIES = ("t", "stretch", "C_Na_center", "C_K_center", "C_Cl_center")


def axon_model(d=1e-2, D1=5e-8, cross_diffusion=True):
    gel = Gel(N_Omega=0.01, chi=0.1, C_f_mM=200.0, z_f=-1, D1=D1)
    species = [Species("Na", +1, d * D1), Species("K", +1, d * D1), Species("Cl", -1, d * D1)]
    return Model(gel, species, L0=1e-6, cross_diffusion=cross_diffusion)


def axon_baths(is_mM=IS_mM):
    return Bath(dict(IONS_mM), {"IS": is_mM}), Bath(dict(IONS_mM))


def layer_thicknesses(p):
    """Thicknesses of the individual boundary layers (netgen's meaning: per layer, not
    depths): layer0 · (1 + g + … + g^k) for layer k, the partial sums (the meshes of
    benchmarks/axon.md were measured with exactly these)."""
    return list(np.cumsum(p["layer0"] * p["layer_growth"] ** np.arange(p["layers"])))


class Axon(Scene):
    name = "axon"
    title = "axon swelling after removal of the impermeable solute (paper Sec. 5.1, Figs. 3-4)"
    settings = {
        "model": Setting("2d", "", "2d: plane-strain quarter disk; radial: 1D FEM in the dry "
                         "radius (same physics and code, kinematics 'radial')",
                         choices=("2d", "radial")),
        "d": Setting(1e-2, "-", "D_ion / D1 for Na+, K+, Cl-", low=1e-6, high=1e3),
        "IS": Setting(IS_mM, "mM", "impermeable solute in the initial bath", low=0.0, high=1e4),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "maxh": Setting(0.15, "R0", "mesh size (model 2d)", low=1e-3, high=1.0),
        "boundary_maxh": Setting(0.15, "R0", "mesh size along the permeable arc (model 2d)",
                                 low=1e-4, high=1.0),
        "layers": Setting(6, "", "quadrilateral boundary layers under the arc (model 2d; 0: "
                          "none, the plain quarter_disk mesh)", low=0, high=60),
        "layer0": Setting(0.002, "R0", "thickness of the outermost boundary layer",
                          low=1e-7, high=0.5),
        "layer_growth": Setting(1.6, "", "thickness ratio of successive boundary layers",
                                low=1.0, high=10.0),
        "n_radial": Setting(60, "", "cells of the 1D mesh (model radial; nodes as the FD's)",
                            low=3, high=100000),
        "grading_radial": Setting(100.0, "", "largest / smallest cell of the 1D mesh (uniform "
                                  "inner half, geometric toward R = R0; model radial)",
                                  low=1.0, high=1e8),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-5, "R0", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0": Setting(1e-6, "R0^2/D1", "first step (the paper's FEM used 1e-6; the FD "
                       "reference starts with the same step)", low=1e-16, high=1.0),
        "t_end": Setting(1e5, "R0^2/D1", "latest end time (runs stop at equilibrium)",
                         low=1e-12, high=1e12),
        "settle": Setting(1e-5, "", "stop when |stretch - lambda_inf| < settle and the centre "
                          "concentrations are within settle (relative) of equilibrium",
                          low=1e-12, high=1e-4),
        "jacobian": jacobian_setting("reuse"),
        "figures": Setting(True, "", "also run the other cross-diffusion setting (Fig. 4)"),
        "reference": Setting(True, "", "also solve with the radial FD reference (Fig. 3, "
                             "fd_fem_max_rel_diff)"),
        "fd_cells": Setting(200, "", "cells of the FD reference", low=3, high=100000),
        "fd_grading": Setting(100.0, "", "largest / smallest cell of the FD reference",
                              low=1.0, high=1e8),
        "fd_rtol": Setting(1e-6, "", "time-error tolerance of the FD reference",
                           low=1e-12, high=0.1),
    }
    # benchmarks/axon.md: mesh / time convergence behind these choices
    presets = {"fast": {"maxh": 0.3, "boundary_maxh": 0.2, "layers": 4, "layer0": 0.004,
                        "layer_growth": 2.0, "rtol": 3e-3, "n_radial": 30, "figures": False,
                        "fd_cells": 100, "fd_rtol": 1e-5},
               "paper": {}}

    # ------------------------------------------------------------------------------------
    def mesh(self, p):
        from .. import geometries as geo
        if p["model"] == "2d":
            mesh = geo.quarter_disk(1.0, p["maxh"], p["boundary_maxh"],
                                    boundary_layer=layer_thicknesses(p) if p["layers"] else None)
            bcs = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}
            return distribute(mesh), "plane_strain", bcs, (0.0, 0.0), (1.0, 0.0)
        from ..reference.confined1d import graded_nodes   # the FD reference's own nodes
        mesh = geo.line(graded_nodes(int(p["n_radial"]), p["grading_radial"]))
        return mesh, "radial", {"bottom": "fix", "top": "permeable"}, (0.0,), (1.0,)

    def simulate(self, p, out=None, vtk=False, quiet=True, land_at=None, control=None,
                 summary=True, name="axon"):
        """The FEM run, to equilibrium (``settle``) or p['t_end']. Steps land on ``land_at``
        (default: the decades 1e-3 … 100, which are also the VTK times);
        ``sim.series(name)`` gives t, stretch, C_<ion>_center at the accepted steps."""
        model = axon_model(p["d"], cross_diffusion=p["cross_diffusion"])
        before, after = axon_baths(p["IS"])
        eq1 = solve_equilibrium(model, after, "plane_strain")
        mesh, kin, bcs, centre, edge = self.mesh(p)
        mM = model.scales.conc_to_mM
        radial = p["model"] == "radial"

        def stretch(sim):
            u = sim.at(*edge)(sim.u)
            return 1.0 + (u if radial else u[0])

        def centre_conc(k):
            return lambda sim: mM(sim.at(*centre)(sim.fields["C"][k]))

        probes = {"stretch": stretch}
        for k, n in enumerate(model.names):
            probes[f"C_{n}_center"] = centre_conc(k + 1)
        eq_mM = eq1.nominal_mM(model)
        settled = Near({"stretch": (eq1.free_stretch, p["settle"], False),
                        **{f"C_{n}_center": (eq_mM[n], p["settle"], True) for n in model.names}})
        if land_at is None:
            land_at = [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0]
        land_at = [t for t in land_at if 0 < t < p["t_end"]]
        sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after), probes=probes,
                         out=out, vtk=vtk, vtk_times=land_at, vtk_land=True, quiet=quiet,
                         rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=p["dt0"], jacobian=p["jacobian"], name=name, summary=summary)
        sim.run(p["t_end"], stop_when=settled, land_at=land_at, control=control)
        return sim

    @staticmethod
    def reference(p, t_out, cross_diffusion=None):
        """The radial FD solution of the same problem at the times ``t_out`` (first step dt0)."""
        from ..reference.radial import solve_radial
        cross = p["cross_diffusion"] if cross_diffusion is None else cross_diffusion
        model = axon_model(p["d"], cross_diffusion=cross)
        before, after = axon_baths(p["IS"])
        t_out = np.asarray(t_out, float)
        with single_blas_thread():
            return solve_radial(model, before, after, n_cells=p["fd_cells"],
                                grading=p["fd_grading"], rtol=p["fd_rtol"],
                                t_end=float(t_out[-1]), first_step=p["dt0"], t_out=t_out)

    @staticmethod
    def centre_numbers(t, series, suffix=""):
        """Initial, peak, minimum (with times, parabola-refined) and final values of the
        centre Na+ and Cl−."""
        out = {}
        for n in ("Na", "Cl"):
            c = np.asarray(series[n])
            tp, cp = extremum(t, c, "max")
            tm, cm = extremum(t, c, "min")
            out[f"C_{n}_center_initial{suffix}"] = float(c[0])
            out[f"C_{n}_center_peak{suffix}"] = cp
            out[f"C_{n}_center_t_peak{suffix}"] = tp
            out[f"C_{n}_center_min{suffix}"] = cm
            out[f"C_{n}_center_t_min{suffix}"] = tm
            out[f"C_{n}_center_final{suffix}"] = float(c[-1])
            out[f"C_{n}_center_t_final{suffix}"] = float(t[-1])
        return out

    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        with Job(self, out, control, quiet) as job, \
                job.workers(1 if p["figures"] else 0) as workers:    # beside the main run
            key = "cross" if p["cross_diffusion"] else "no_cross"
            other = "no_cross" if p["cross_diffusion"] else "cross"
            q = dict(p, cross_diffusion=not p["cross_diffusion"])
            companion = [workers.submit(scene_run, self.name, q, job.folder(other), quiet,
                                        f"axon_{other}")] if p["figures"] else []
            sim = self.simulate(p, out=out, vtk=vtk, quiet=quiet, control=job.control,
                                summary=False)
            model = sim.model
            before, after = axon_baths(p["IS"])
            eq0 = solve_equilibrium(model, before, "plane_strain")
            eq1 = solve_equilibrium(model, after, "plane_strain")
            t, lam = sim.series("t"), sim.series("stretch")
            C = {n: sim.series(f"C_{n}_center") for n in model.names}
            job.summary = summary = dict(sim.summary)
            summary.update({
                "settings": p, "lambda0": eq0.free_stretch, "lambda_inf": eq1.free_stretch,
                "stretch_initial": float(lam[0]), "stretch_final": float(lam[-1]),
                "t_final": float(t[-1]), "settled": bool(sim.stop_condition(sim)),
                "equilibrium_nominal_mM_initial": eq0.nominal_mM(model),
                "equilibrium_nominal_mM_final": eq1.nominal_mM(model),
                "nominal_mM_center_initial": {n: float(c[0]) for n, c in C.items()},
                "nominal_mM_center_final": {n: float(c[-1]) for n, c in C.items()}})
            summary.update(self.centre_numbers(t, C))
            curves, fig4, extra = {key: sim}, {key: {"fem": self.centre_numbers(t, C)}}, {}
            if p["reference"]:
                fd = self.reference(p, t)
                rel = np.abs(lam - fd.stretch) / fd.stretch
                i = int(np.argmax(rel))
                summary.update({"fd_fem_max_rel_diff": float(rel[i]),
                                "fd_fem_t_max_rel_diff": float(t[i]),
                                "fd_fem_max_rel_diff_t_ge_1e-3": float(rel[t >= 1e-3].max()),
                                "fd_stretch_final": float(fd.stretch[-1])})
                extra = {"stretch_fd": fd.stretch, "stretch_rel_diff": rel}
                extra.update({f"C_{n}_center_fd": fd.C_center_mM[n] for n in model.names})
                curves[key + "_fd"] = fd
                fig4[key]["fd"] = self.centre_numbers(t, fd.C_center_mM)
            for sim2 in workers.results(companion):
                t2 = sim2.series("t")
                curves[other] = sim2
                fig4[other] = {"fem": self.centre_numbers(
                    t2, {n: sim2.series(f"C_{n}_center") for n in ("Na", "Cl")}),
                    "stretch_final": float(sim2.series("stretch")[-1]),
                    "steps": sim2.stats.accepted,
                    "newton_iterations": sim2.stats.newton_iterations}
                if p["reference"]:
                    fd2 = self.reference(q, t2)
                    curves[other + "_fd"] = fd2
                    fig4[other]["fd"] = self.centre_numbers(t2, fd2.C_center_mM)
                    fig4[other]["fd_fem_max_rel_diff"] = float(
                        np.max(np.abs(sim2.series("stretch") - fd2.stretch) / fd2.stretch))
            summary["fig4"] = fig4
            self.write_series(sim, extra, out)
            self.figures(curves, key, eq1.free_stretch, out, p)
            return job.finish(summary)

    @staticmethod
    def write_series(sim, extra, out):
        """series.csv: the issue's columns first, then the FD comparison, then the rest."""
        cols = list(SERIES) + list(extra) + [c for c in sim.columns if c not in SERIES]
        data = {c: sim.series(c) for c in sim.columns}
        data.update(extra)
        with atomic_file(output(os.path.join(out, "series.csv")), newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for i in range(len(data["t"])):
                w.writerow([f"{float(data[c][i]):.12g}" for c in cols])

    def figures(self, curves, key, lam_inf, out, p):
        from ..plotting import plt
        sim = curves[key]
        t = sim.series("t")
        fig, ax = plt.subplots(figsize=(5.5, 4))
        if key + "_fd" in curves:
            fd = curves[key + "_fd"]
            ax.plot(fd.t[1:], fd.stretch[1:], "-", color="C0", lw=1.2,
                    label=f"FD reference ({p['fd_cells']} cells)")
        ax.plot(t[1:], sim.series("stretch")[1:], "o", ms=3, mfc="none", color="C1",
                label="FEM ngsgel (" + MODEL_WORDS[p["model"]] + ")")
        ax.axhline(lam_inf, color="0.5", ls=":", label=f"λ∞ = {lam_inf:.4f}")
        ax.set_xscale("log")
        ax.set_xlabel("D1 t / R0²")
        ax.set_ylabel("stretch r(R0) / R0")
        ax.set_title("Fig. 3: axon stretch" + ("" if p["cross_diffusion"]
                                                 else " (no cross-diffusion)"))
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, os.path.join(out, "fig3.png"), dpi=130)
        plt.close(fig)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        styles = {"cross": ("-", "C0", "with cross-diffusion"),
                  "no_cross": ("--", "C3", "without cross-diffusion")}
        for ax, n in zip(axes, ("Na", "Cl")):
            for k, (ls, col, lab) in styles.items():
                if k in curves:
                    s = curves[k]
                    ax.semilogx(s.series("t")[1:], s.series(f"C_{n}_center")[1:], ls, color=col,
                                label=f"{lab}, FEM")
                if k + "_fd" in curves:
                    r = curves[k + "_fd"]
                    ax.semilogx(r.t[1:], r.C_center_mM[n][1:], "o", ms=2, color=col,
                                label=f"{lab}, FD")
            ax.set_xlim(left=1e-2)
            ax.set_xlabel("D1 t / R0²")
            ax.set_ylabel(f"nominal C_{n} at the centre [mM per dry volume]")
            ax.legend(fontsize=8)
        fig.suptitle("Fig. 4: centre concentrations")
        fig.tight_layout()
        save_figure(fig, os.path.join(out, "fig4.png"), dpi=130)
        plt.close(fig)
        with atomic_file(output(os.path.join(out, "fig4.csv")), newline="") as f:
            w = csv.writer(f)
            w.writerow(["case", "solver", "t", "C_Na_center_mM", "C_Cl_center_mM"])
            for k in styles:
                if k in curves:
                    s = curves[k]
                    for row in zip(s.series("t"), s.series("C_Na_center"),
                                   s.series("C_Cl_center")):
                        w.writerow([k, "fem"] + [f"{v:.12g}" for v in row])
                if k + "_fd" in curves:
                    r = curves[k + "_fd"]
                    for row in zip(r.t, r.C_center_mM["Na"], r.C_center_mM["Cl"]):
                        w.writerow([k, "fd"] + [f"{v:.12g}" for v in row])


SCENE = Axon()
