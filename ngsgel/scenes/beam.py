"""Benchmark 4: beam bending in reversed directions due to cross-diffusion (paper Sec. 5.4,
Figs. 11–12).

A beam of the Table 1 gel, dry width W in Y (the bending direction, the length unit: L0 = W),
depth in X, length along Z; only the face Y = W is permeable, all faces are traction free
apart from the support: u_z = 0 on the bottom face Z = 0 and u_y = 0 on its edge at Y = 0 (a
uniform swelling or shrinking keeps the left face at Y = 0, so a straight beam has u2 = 0).
Equilibrated with c_ion NaCl, the bath becomes ratio·c_ion at t = 0+ (paper: 0.2 → 0.24 M).
Probe: u2 = Y displacement of the top-left corner (Y = 0, Z = length) over W, against
t = D1 t / W².  u2 < 0 is "left" (away from the permeable face).

``model=plane_strain`` (default, the fast path): the Y–Z section, X stretch held at the dry
value 1 (plane strain, as the paper's axon); ``model=3d``: the paper's beam, half of it in X
(symmetry plane X = 0, u2 taken at the free corner X = depth/2).  Both on structured meshes
graded toward the permeable face (benchmarks/beam.md: convergence and the comparison;
benchmarks/beam_d1e-2.md: the default mesh, chosen by the convergence of the smallest
extremum, the left bend at d = 1e-2).
"""
import csv
import os

import numpy as np

from ..inputs import table1_model, salt_bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ..curves import extremum
from ..observers import Observer
from ..plotting import Section
from ..stopping import log_progress
from ..distributed import distribute, output
from ._base import Scene, Setting, Job, jacobian_setting, write_series
from ..parallel import scene_run
from ..files import atomic_file, save_figure

SERIES = ("t", "u2_over_W")
MODEL_WORDS = {"plane_strain": "plane strain", "3d": "3D"}


def sign_sequence(u, floor):
    """Signs ("-" left, "+" right) of the successive extrema of the sampled curve ``u`` whose
    size exceeds ``floor``: the local extrema, those below the floor dropped and neighbours of
    one sign merged (e.g. "-+" for left, then right, then back to straight)."""
    u = np.asarray(u, float)
    signs = []
    for i in range(1, len(u) - 1):
        turning = (u[i] - u[i - 1]) * (u[i + 1] - u[i]) <= 0 and u[i] != u[i - 1]
        if turning and abs(u[i]) > floor:
            s = "-" if u[i] < 0 else "+"
            if not signs or signs[-1] != s:
                signs.append(s)
    return "".join(signs)


class Extremes(Observer):
    """The deformed section (J on it) at the leftmost and rightmost moments of u2."""
    key = "extremes"

    def __init__(self, face=None):
        self.face, self.section = face, None
        self.u_min, self.u_max = 0.0, 0.0
        self.snap = {}            # "left"/"right" -> {"t", "u2", "xy", "J"}

    def start(self, sim, resumed=False):
        # the section's triangles depend on the mesh only: a resumed run rebuilds them
        self.section = Section(sim.mesh) if self.face is None else \
            Section(sim.mesh, self.face, (1, 2))

    def accepted(self, sim):
        u = sim.rows[-1]["u2_over_W"]
        if u < self.u_min:
            self.u_min = u
            self.snap["left"] = self._take(sim, u)
        if u > self.u_max:
            self.u_max = u
            self.snap["right"] = self._take(sim, u)

    def _take(self, sim, u):
        xy, J = self.section.sample(sim.u, sim.fields["J"])
        return {"t": sim.t, "u2": u, "xy": xy, "J": J}

    def state_dict(self):
        return {"u_min": self.u_min, "u_max": self.u_max, "snap": self.snap}

    def load_state(self, state):
        self.u_min, self.u_max = state["u_min"], state["u_max"]
        self.snap = state["snap"]


class Straight:
    """Stop once the beam has bent (|u2| beyond 100 settle) and is straight again: |u2| <
    settle on two steps in a row, and the volume within settle of the final equilibrium."""

    def __init__(self, settle, V_inf):
        self.settle, self.V_inf = settle, V_inf
        self.bent, self._seen = 0.0, 1       # largest |u2| of the rows after t = 0 seen so far
        self._start = None

    def __call__(self, sim):
        s = self.settle
        for row in sim.rows[self._seen:]:    # rows a resumed run restored, then each new one
            self.bent = max(self.bent, abs(row["u2_over_W"]))
        self._seen = len(sim.rows)
        if len(sim.rows) < 3 or self.bent < 100 * s:
            return False
        return (abs(sim.rows[-1]["u2_over_W"]) < s and abs(sim.rows[-2]["u2_over_W"]) < s
                and abs(sim.values["volume"] / self.V_inf - 1.0) < s)

    def progress(self, sim):
        dv = abs(sim.values["volume"] / self.V_inf - 1.0)
        self._start = self._start or max(abs(sim.rows[0]["volume"] / self.V_inf - 1.0), dv)
        u = abs(sim.rows[-1]["u2_over_W"])
        frac = min(log_progress(dv, self._start, self.settle),
                   log_progress(u, max(self.bent, 100 * self.settle), self.settle)
                   if self.bent >= 100 * self.settle else 0.0)
        return frac, (f"|u2|/W = {u:.3g}, |V/V_inf - 1| = {dv:.3g} (stops below "
                      f"{self.settle:g} once bent)")


class Beam(Scene):
    name = "beam"
    title = "beam bending reversed by cross-diffusion (paper Sec. 5.4, Figs. 11-12)"
    settings = {
        "model": Setting("plane_strain", "", "plane_strain: Y-Z section, X stretch 1 (fast "
                         "path); 3d: the beam, half in X", choices=("plane_strain", "3d")),
        "c_ion": Setting(200.0, "mM", "initial NaCl concentration", low=1e-3, high=5000.0),
        "ratio": Setting(1.2, "-", "bath salt factor at t = 0+", low=1e-3, high=1e3),
        "d": Setting(1e-3, "-", "D_ion / D1 (both ions)", low=1e-6, high=1e3),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "W_mm": Setting(1.0, "mm", "dry width W in Y (the length unit; only SI outputs "
                        "depend on it)", low=1e-6, high=1e4),
        "depth": Setting(1.0, "W", "dry depth in X (3d)", low=1e-3, high=1e3),
        "length": Setting(10.0, "W", "dry length in Z", low=1e-2, high=1e3),
        "ny": Setting(80, "", "cells across the width, geometric toward Y = W", low=2,
                      high=10000),
        "grading": Setting(1000.0, "", "largest / smallest cell across the width", low=1.0,
                           high=1e8),
        "nz": Setting(5, "", "uniform cells along the length", low=1, high=10000),
        "nx": Setting(1, "", "uniform cells across the half depth (3d)", low=1, high=1000),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-4, "W", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-3, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0": Setting(1e-6, "W^2/D1", "first step after the jump", low=1e-16, high=1.0),
        "t_end": Setting(1e7, "W^2/D1", "latest end time (runs stop when straight again)",
                         low=1e-12, high=1e12),
        "settle": Setting(1e-4, "W", "stop when |u2| < settle on two steps and the volume is "
                          "within settle (relative) of the final equilibrium", low=1e-12,
                          high=1e-2),
        "sign_floor": Setting(2e-3, "W", "extrema smaller than this do not count in the sign "
                              "sequence (the first step's discretisation bump is ~6 smallest "
                              "cells: 6-7e-4 W plane strain and 3d at the default mesh, "
                              "1.0e-3 W 3d at the old ny 30 / grading 2000)",
                              low=0.0, high=1.0),
        "n_vtk": Setting(25, "", "VTK frames, log-spaced in 1e-3 ... 1e5 (written at the "
                         "first step past each time: no extra steps)", low=0, high=10000),
        "jacobian": jacobian_setting("reuse"),
        "figures": Setting(True, "", "also run without cross-diffusion (reference curve)"),
    }
    # why these defaults: the mesh / tolerance convergence in benchmarks/beam.md, beam_d1e-2.md
    presets = {"fast": {"ny": 12, "grading": 1e4, "nz": 2, "rtol": 3e-3, "atol_u": 3e-4,
                        "atol_mu": 3e-3, "figures": False},
               "paper": {}}

    # ------------------------------------------------------------------------------------
    def mesh(self, p):
        """(mesh, kinematics, bcs, tip point coordinates)."""
        from ..geometries._beam import beam_section_structured, beam3d_structured
        L = p["length"]
        if p["model"] == "plane_strain":
            mesh = beam_section_structured(1.0, L, p["ny"], p["nz"], p["grading"])
            bcs = {"bottom": "fix_y", "right": "permeable", "support": "fix_x"}
            return distribute(mesh), "plane_strain", bcs, (0.0, L)
        mesh = beam3d_structured(1.0, p["depth"], L, p["nx"], p["ny"], p["nz"], p["grading"])
        bcs = {"bottom": "fix_z", "right": "permeable", "support": "fix_y", "xsym": "fix_x"}
        return distribute(mesh), "3d", bcs, (0.5 * p["depth"], 0.0, L)

    def simulate(self, p, out=None, vtk=False, quiet=True, control=None, summary=True,
                 name="beam"):
        """One run until the beam is straight again (or t_end); ``sim.observer("extremes").snap`` holds
        the deformed section at the leftmost / rightmost moments."""
        model = table1_model(p["d"], p["cross_diffusion"], p["W_mm"] * 1e-3)
        before, after = salt_bath(p["c_ion"]), salt_bath(p["ratio"] * p["c_ion"])
        mesh, kin, bcs, tip = self.mesh(p)
        axis = 0 if mesh.dim == 2 else 1
        # the left face stays at Y = 0 in the homogeneous states: u2 is u_Y itself

        def u2(sim):
            return sim.at(*tip)(sim.u)[axis]

        extremes = Extremes(None if mesh.dim == 2 else "xsym")
        sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after),
                         probes={"u2_over_W": u2}, out=out, vtk=vtk and p["n_vtk"] > 0,
                         vtk_times=np.logspace(-3, 5, p["n_vtk"]) if p["n_vtk"] else (),
                         quiet=quiet, rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=p["dt0"], jacobian=p["jacobian"], name=name, observers=[extremes],
                         summary=summary)
        eq1 = solve_equilibrium(model, after, sim.forms.kin)
        sim.run(p["t_end"], stop_when=Straight(p["settle"], eq1.J * sim.dry_volume),
                control=control)
        return sim

    # ------------------------------------------------------------------------------------
    @staticmethod
    def numbers(t, u, floor):
        """u2_min, u2_max (parabola-refined, with times), the sign sequence of the extrema and
        the final value."""
        t_min, u_min = extremum(t, u, "min")
        t_max, u_max = extremum(t, u, "max")
        return {"u2_min": min(u_min, 0.0), "t_u2_min": t_min if u_min < 0 else 0.0,
                "u2_max": max(u_max, 0.0), "t_u2_max": t_max if u_max > 0 else 0.0,
                "signs": sign_sequence(u, floor), "u2_final": float(u[-1]),
                "t_final": float(t[-1])}

    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        with Job(self, out, control, quiet) as job:
            q = dict(p, cross_diffusion=not p["cross_diffusion"])
            key = "cross" if q["cross_diffusion"] else "no_cross"
            with job.workers(1 if p["figures"] else 0) as workers:   # beside the main run
                other = [workers.submit(scene_run, self.name, q, job.folder(key), quiet,
                                        f"beam_{key}")] if p["figures"] else []
                sim = self.simulate(p, out=out, vtk=vtk, quiet=quiet, control=job.control,
                                    summary=False)
                t, u = sim.series("t"), sim.series("u2_over_W")
                model = sim.model
                eq1 = solve_equilibrium(model, salt_bath(p["ratio"] * p["c_ion"]),
                                        sim.forms.kin)
                job.summary = s = dict(sim.summary, settings=p, J_initial=sim.eq0.J,
                                       J_final_equilibrium=eq1.J,
                                       settled=bool(sim.stop_condition(sim)))
                s.update(self.numbers(t, u, p["sign_floor"]))
                curves = {p["cross_diffusion"]: (t, u)}
                for sim2 in workers.results(other):
                    t2, u2 = sim2.series("t"), sim2.series("u2_over_W")
                    curves[q["cross_diffusion"]] = (t2, u2)
                    s[key] = dict(self.numbers(t2, u2, p["sign_floor"]),
                                  steps=sim2.stats.accepted,
                                  newton_iterations=sim2.stats.newton_iterations)
            self.write_series(sim, out)
            self.figure_curves(curves, p, os.path.join(out, "u2.png"))
            self.figure_deformed(sim.observer("extremes"), p, out)
            return job.finish(s)

    @staticmethod
    def write_series(sim, out):
        """series.csv: the issue's columns first, then the simulation's own."""
        write_series(sim, out, SERIES)

    # ------------------------------------------------------------------------------------
    @staticmethod
    def figure_curves(curves, p, path, title=None):
        """u2/W against t; ``curves``: label or cross-diffusion flag -> (t, u)."""
        from ..plotting import plt
        fig, ax = plt.subplots(figsize=(6, 4))
        for j, (key, (t, u)) in enumerate(curves.items()):
            if isinstance(key, bool):
                key = "with cross-diffusion" if key else "without cross-diffusion"
            ls = "--" if "without" in key else "-"
            ax.semilogx(t[1:], u[1:], ls, color=f"C{j}", label=key)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel("D1 t / W²")
        ax.set_ylabel("u2 / W")
        ax.set_title(title or f"Beam ({MODEL_WORDS[p['model']]}): NaCl {p['c_ion']:g} → "
                     f"{p['ratio'] * p['c_ion']:g} mM, D_ion/D1 = {p['d']:g}", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, path, dpi=130)
        plt.close(fig)

    @staticmethod
    def figure_deformed(extremes, p, out):
        """deformed.png: the deformed beam (Y-Z section, colour: J) at the leftmost and
        rightmost moments; deformed.csv: the points drawn."""
        from ..plotting import plt, draw_section
        snap = extremes.snap
        keys = [k for k in ("left", "right") if k in snap]
        if not keys:
            return
        vmin = min(snap[k]["J"].min() for k in keys)
        vmax = max(snap[k]["J"].max() for k in keys)
        allyz = np.vstack([snap[k]["xy"] for k in keys])
        lo, hi = allyz.min(axis=0), allyz.max(axis=0)
        fig, axes = plt.subplots(1, len(keys), figsize=(2.6 * len(keys) + 1.4, 6.5),
                                 squeeze=False, sharex=True, sharey=True,
                                 constrained_layout=True)
        for ax, k in zip(axes[0], keys):
            f = snap[k]
            im = draw_section(ax, extremes.section.triangles, f["xy"], f["J"], vmin, vmax)
            ax.set_xlim(lo[0] - 0.3, hi[0] + 0.3)
            ax.set_ylim(lo[1] - 0.2, hi[1] + 0.2)
            ax.axvline(0, color="0.5", lw=0.6, ls=":")
            ax.set_title(f"{k}most: t = {f['t']:.3g}\nu2/W = {f['u2']:+.3g}", fontsize=9)
            ax.set_xlabel("y / W")
        axes[0][0].set_ylabel("z / W   (permeable face: right)")
        fig.colorbar(im, ax=list(axes[0]), label="swelling ratio J", shrink=0.8)
        fig.suptitle(f"Beam ({MODEL_WORDS[p['model']]}) at its extreme bends", fontsize=10)
        save_figure(fig, os.path.join(out, "deformed.png"), dpi=130)
        plt.close(fig)
        with atomic_file(output(os.path.join(out, "deformed.csv")), newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["moment", "t", "u2_over_W", "y_over_W", "z_over_W", "J"])
            for k in keys:
                f = snap[k]
                for (y, z), J in zip(f["xy"], f["J"]):
                    w.writerow([k, f"{f['t']:.12g}", f"{f['u2']:.12g}", f"{y:.9g}",
                                f"{z:.9g}", f"{J:.9g}"])


SCENE = Beam()
