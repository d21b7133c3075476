"""Benchmark 3: 1D constrained swelling with anomalous displacement (paper Sec. 5.3, Figs. 9–10).

Table 1 gel between walls at lateral stretch λf (F = diag(λf, λf, λz)), Z = 0 fixed and
impermeable, Z = L0 free and permeable. Equilibrated with NaCl of c_ion, the bath becomes
ratio·c_ion at t = 0+. Probe: u_top, the free-end displacement from the initial equilibrium
(units of the dry length L0), against t = D1 t / L0². Solved in 1D (the paper's own
reduction); ``model=3d`` solves a square column with roller walls to show the reduction is exact.
"""
import os

import numpy as np

from ..inputs import Model, table1_gel, nacl, salt_bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ..kinematics import Confined1D
from ._base import Scene, Setting, write_json

D1 = 4.69e-8   # m²/s, Table 1


def layered_nodes(n, grading, layer):
    """Nodes 0 = Z_0 < … < Z_n = 1: ``n − m`` uniform cells, then m = round(layer·n) cells
    shrinking geometrically toward Z = 1, the smallest ``grading`` times smaller than the
    uniform ones (layer = 1: one geometric sequence, as ``geometries.interval_nodes``)."""
    from ..geometries import interval_nodes
    m = int(round(layer * n))
    if m >= n or grading <= 1.0:
        return interval_nodes(1.0, n, grading)
    m = max(m, 2)
    r = grading ** (-1.0 / (m - 1))
    h = np.concatenate([np.ones(n - m), r ** np.arange(1, m + 1) / r])
    z = np.concatenate([[0.0], np.cumsum(h)])
    z /= z[-1]
    z[-1] = 1.0
    return z


def column_mesh(nodes):
    """1D mesh of the dry column on ``nodes`` (domain "gel", points "bottom" (Z = 0) and "top"),
    built like ``geometries.interval``, which takes a grading but not a node list."""
    import ngsolve
    from netgen.meshing import Element0D, Element1D, MeshPoint, Pnt
    from netgen.meshing import Mesh as NetgenMesh
    from ..geometries import MATERIAL
    m = NetgenMesh(dim=1)
    pids = [m.Add(MeshPoint(Pnt(float(z), 0.0, 0.0))) for z in nodes]
    idx = m.AddRegion(MATERIAL, dim=1)
    idx_bottom = m.AddRegion("bottom", dim=0)
    idx_top = m.AddRegion("top", dim=0)
    for i in range(len(pids) - 1):
        m.Add(Element1D([pids[i + 1], pids[i]], index=idx))
    m.Add(Element0D(pids[0], index=idx_bottom))
    m.Add(Element0D(pids[-1], index=idx_top))
    return ngsolve.Mesh(m)


def structured_column(width, nodes, n_lateral=1):
    """Hexahedral column [0, w]² × [0, 1] whose Z nodes are ``nodes`` (the 1D mesh extruded).
    Boundaries (``ngsolve.meshes.MakeStructured3DMesh``): back/front X = 0/w, left/right
    Y = 0/w, bottom/top Z = 0/1."""
    from ngsolve.meshes import MakeStructured3DMesh
    nodes = np.asarray(nodes, float)
    nz = len(nodes) - 1
    xi = np.linspace(0.0, 1.0, nz + 1)

    def mapping(x, y, z):
        return width * x, width * y, float(np.interp(z, xi, nodes))
    return MakeStructured3DMesh(hexes=True, nx=n_lateral, ny=n_lateral, nz=nz, mapping=mapping)


def model_for(d, cross_diffusion=True):
    """Table 1 gel with Na+/Cl− of diffusivity d·D1 (``d`` = D_ion/D1)."""
    return Model(table1_gel(D1=D1), nacl(d * D1, d * D1), L0=1e-3, cross_diffusion=cross_diffusion)


class Constrained(Scene):
    name = "constrained"
    title = "1D constrained swelling, anomalous displacement (paper Sec. 5.3, Figs. 9-10)"
    settings = {
        "c_ion": Setting(200.0, "mM", "initial NaCl concentration", low=1e-3, high=5000.0),
        "ratio": Setting(3.0, "-", "bath salt factor at t = 0+", low=1e-3, high=1e3),
        "d": Setting(1e-2, "-", "D_ion / D1 (both ions)", low=1e-6, high=1e3),
        "lambda_f": Setting(2.0, "-", "lateral stretch imposed by the walls", low=1.0, high=100.0),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "model": Setting("1d", "", "1d (the reduction) or 3d (square column, roller walls)",
                         choices=("1d", "3d")),
        "n_cells": Setting(60, "", "cells along Z (1d)", low=4, high=100000),
        "grading": Setting(1000.0, "", "largest/smallest cell, smallest at the permeable end",
                           low=1.0, high=1e8),
        "layer": Setting(1.0, "", "share of the cells in the geometric layer at the permeable "
                         "end (the rest uniform, of the largest size); 1: all graded",
                         low=0.0, high=1.0),
        "mesh3d": Setting("structured", "", "3d mesh: structured hexahedra on the 1d nodes "
                          "(n_lateral² columns) or netgen tetrahedra (maxh, top_maxh)",
                          choices=("structured", "tets")),
        "width": Setting(0.25, "L0", "3d: side of the square cross-section", low=1e-3, high=10.0),
        "n_lateral": Setting(1, "", "3d structured: cells across the width", low=1, high=64),
        "maxh": Setting(0.25, "L0", "3d tets: mesh size", low=1e-3, high=1.0),
        "top_maxh": Setting(0.03, "L0", "3d tets: mesh size on the permeable top", low=1e-4,
                            high=1.0),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-5, "L0", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14, high=1.0),
        "dt0": Setting(1e-8, "L0^2/D1", "first step after the jump", low=1e-16, high=1.0),
        "growth": Setting(4.0, "", "largest step-size growth factor per step", low=1.01, high=100.0),
        "newton_tol": Setting(1e-9, "", "Newton update tolerance (max norm, L0 and kT)",
                              low=1e-14, high=1e-3),
        "n_vtk": Setting(12, "", "VTK output times (log-spaced 1e-6 ... 1e5; 3d only; the "
                         "stepper lands on each)", low=0, high=1000),
        "t_end": Setting(1e6, "L0^2/D1", "latest end time (runs stop at equilibrium)",
                         low=1e-12, high=1e12),
        "figures": Setting(True, "", "also compute the Fig. 9a/9b curves"),
    }
    presets = {"fast": {"n_cells": 30, "rtol": 3e-3, "figures": False},
               "paper": {}}
    default_preset = "paper"

    # ------------------------------------------------------------------------------------
    def simulate(self, p, out=None, vtk=False, quiet=True, t_out=None, stop_when="equilibrium"):
        """One run; returns (sim, u_inf, lambda_z0).

        ``t_out`` given: the stepper lands on those times and runs to p['t_end'].  Otherwise it
        stops according to ``stop_when``: "equilibrium" (|u_top − u∞| < 1e-4 |u∞| and still),
        None (run to t_end) or a callable(sim, u_inf) -> bool."""
        model = model_for(p["d"], p["cross_diffusion"])
        before, after = salt_bath(p["c_ion"]), salt_bath(p["ratio"] * p["c_ion"])
        confined = Confined1D(p["lambda_f"])
        eq0 = solve_equilibrium(model, before, confined)
        eq1 = solve_equilibrium(model, after, confined)
        u_inf = eq1.stretches[2] - eq0.stretches[2]
        from .. import geometries as geo
        if p["model"] == "1d":
            if p["layer"] >= 1.0:
                mesh = geo.interval(1.0, p["n_cells"], p["grading"])
            else:
                mesh = column_mesh(layered_nodes(p["n_cells"], p["grading"], p["layer"]))
            kin, bcs, top = confined, {"bottom": "fix", "top": "permeable"}, (1.0,)
            axis = None
        else:
            w = p["width"]
            kin = "3d"
            if p["mesh3d"] == "structured":
                mesh = structured_column(w, layered_nodes(p["n_cells"], p["grading"], p["layer"]),
                                         p["n_lateral"])
                bcs = {"bottom": "fix_z", "top": "permeable", "back": "fix_x", "front": "fix_x",
                       "left": "fix_y", "right": "fix_y"}
            else:
                mesh = geo.column(width=w, height=1.0, maxh=p["maxh"], top_maxh=p["top_maxh"])
                bcs = {"bottom": "fix_z", "top": "permeable", "left": "fix_x", "right": "fix_x",
                       "front": "fix_y", "back": "fix_y"}
            top, axis = (0.5 * w, 0.5 * w, 1.0), 2
        u0 = eq0.stretches[2] - 1.0     # initial displacement of the top (dry length 1)

        def u_top(sim):
            val = sim.problem.gf.components[0](sim.mesh(*top))
            return (val if axis is None else val[axis]) - u0

        def settled(sim):
            if len(sim.rows) < 3:
                return False
            a, b = sim.rows[-2], sim.rows[-1]
            du = abs(b["u_top"] - a["u_top"])
            return abs(b["u_top"] - u_inf) < 1e-4 * abs(u_inf) and du < 1e-5 * abs(u_inf)

        sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after),
                         probes={"u_top": u_top}, out=out, vtk=vtk, quiet=quiet,
                         rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"], dt0=p["dt0"],
                         growth=p["growth"], newton_tol=p["newton_tol"],
                         equilibrium=confined, name="constrained")
        if t_out is not None:
            stop = None
        elif stop_when == "equilibrium":
            stop = settled
        elif callable(stop_when):
            def stop(sim):
                return stop_when(sim, u_inf)
        else:
            stop = None
        if t_out is None:   # VTK output times (1D writes no VTK: no extra steps there)
            n = p["n_vtk"] if (vtk and out and p["model"] == "3d") else 0
            t_out = np.logspace(-6, 5, n) if n else ()
        sim.run(p["t_end"], t_out=t_out, stop_when=stop)
        return sim, u_inf, eq0.stretches[2]

    def run(self, p, out, *, vtk=True, quiet=True):
        sim, u_inf, lz0 = self.simulate(p, out=out, vtk=vtk, quiet=quiet)
        t, u = sim.series("t"), sim.series("u_top")
        i = int(np.argmax(u))
        extra = {"u_inf": u_inf, "lambda_z0": lz0, "u_top_final": float(u[-1]),
                 "max_swell": float(u[i]), "t_max_swell": float(t[i]),
                 "nonmonotonic": bool(u[i] > 1e-3), "settings": p}
        sim.summary.update(extra)
        write_json(os.path.join(out, "summary.json"), sim.summary)
        self.figure_single(t, u, u_inf, p, os.path.join(out, "u_top.png"))
        if p["figures"]:
            self.figure9(p, out)
        return sim.summary

    # ------------------------------------------------------------------------------------
    def curve(self, p, **changes):
        q = dict(p, **changes, figures=False)
        sim, u_inf, _ = self.simulate(q)
        return sim.series("t"), sim.series("u_top"), u_inf

    def figure_single(self, t, u, u_inf, p, path):
        from ..plotting import plt
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.semilogx(t[1:], u[1:], label=f"c = {p['c_ion']:g} mM, d = {p['d']:g}")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.axhline(u_inf, color="0.4", ls=":", lw=1, label="equilibrium")
        ax.set_xlabel("D1 t / L0²")
        ax.set_ylabel("u_top / L0")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)

    def figure9(self, p, out):
        """Fig. 9a: c_ion = 10 and 200 mM at d = 1e-2; Fig. 9b: d = 1e-2 and 0.5 at 100 mM;
        dashed: without cross-diffusion."""
        from ..plotting import plt
        panels = [("a", [dict(c_ion=10.0, d=1e-2), dict(c_ion=200.0, d=1e-2)]),
                  ("b", [dict(c_ion=100.0, d=1e-2), dict(c_ion=100.0, d=0.5)])]
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        table = []
        for ax, (tag, cases) in zip(axes, panels):
            for j, case in enumerate(cases):
                for cross, ls in ((True, "-"), (False, "--")):
                    t, u, u_inf = self.curve(p, cross_diffusion=cross, **case)
                    lab = f"c = {case['c_ion']:g} mM, d = {case['d']:g}" + ("" if cross else
                                                                          " (no cross-diff.)")
                    ax.semilogx(t[1:], u[1:], ls, color=f"C{j}", label=lab)
                    table.append({"panel": tag, **case, "cross_diffusion": cross,
                                  "max_swell": float(u.max()), "u_inf": u_inf})
            ax.axhline(0, color="0.6", lw=0.8)
            ax.set_xlabel("D1 t / L0²")
            ax.set_ylabel("u_top / L0")
            ax.set_title(f"Fig. 9{tag}")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "fig9.png"), dpi=130)
        plt.close(fig)
        write_json(os.path.join(out, "fig9.json"), table)
        return table


SCENE = Constrained()


# ----------------------------------------------------------------------------------------
def _phase_point(args):
    params, c_ion, d, cross = args
    import time
    t0 = time.perf_counter()
    sim, u_inf, _ = SCENE.simulate(dict(params, c_ion=c_ion, d=d, cross_diffusion=cross))
    u = sim.series("u_top")
    return {"c_ion_mM": c_ion, "d": d, "cross_diffusion": cross,
            "max_swell": float(u.max()), "t_max_swell": float(sim.series("t")[int(u.argmax())]),
            "min_u": float(u.min()), "u_inf": float(u_inf),
            "overshoot": float(max(0.0, (u_inf - u.min()) / abs(u_inf))) if u_inf < 0 else 0.0,
            "nonmonotonic": bool(u.max() > 1e-3), "steps": sim.stepper.stats.accepted,
            "wall_s": time.perf_counter() - t0}


def phase_diagram(out, preset=None, overrides=None, n_salt=8, n_d=6, workers=2, quiet=True):
    """Paper Fig. 10: swell-first (triangles) or monotonic shrinking (circles) over salt
    (10–300 mM) × d = D_ion/D1 (1e-3–1), with and without cross-diffusion."""
    import csv
    import time
    from multiprocessing import get_context
    params = SCENE.resolve(preset or "paper", overrides)
    params["figures"] = False
    salts = np.logspace(np.log10(10.0), np.log10(300.0), n_salt)
    ds = np.logspace(-3, 0, n_d)
    jobs = [(params, float(c), float(d), cross) for cross in (True, False)
            for c in salts for d in ds]
    t0 = time.perf_counter()
    if workers > 1:
        with get_context("spawn").Pool(workers) as pool:
            rows = pool.map(_phase_point, jobs, chunksize=1)
    else:
        rows = [_phase_point(j) for j in jobs]
    wall = time.perf_counter() - t0
    os.makedirs(out, exist_ok=True)
    cols = ["c_ion_mM", "d", "cross_diffusion", "max_swell", "nonmonotonic", "t_max_swell",
            "min_u", "u_inf", "overshoot", "steps", "wall_s"]
    with open(os.path.join(out, "phase.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in cols})
    from ..plotting import plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, cross in zip(axes, (True, False)):
        for r in rows:
            if r["cross_diffusion"] != cross:
                continue
            mark = "^" if r["nonmonotonic"] else "o"
            ax.loglog(r["c_ion_mM"], r["d"], mark, color="C3" if r["nonmonotonic"] else "C0",
                      mfc="none" if mark == "o" else None, ms=8)
        ax.set_xlabel("initial salt c_ion [mM]")
        ax.set_title("with cross-diffusion (Fig. 10)" if cross else "without cross-diffusion")
    axes[0].set_ylabel("D_ion / D1")
    fig.suptitle("triangles: swells first, then shrinks; circles: shrinks only", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "phase.png"), dpi=130)
    plt.close(fig)
    summary = {"wall_s": wall, "runs": len(rows), "workers": workers, "settings": params,
               "nonmonotonic_with_cross": sum(r["nonmonotonic"] for r in rows if r["cross_diffusion"]),
               "nonmonotonic_without_cross": sum(r["nonmonotonic"] for r in rows
                                                 if not r["cross_diffusion"]),
               "max_swell_without_cross": max(r["max_swell"] for r in rows if not r["cross_diffusion"]),
               "max_overshoot_without_cross": max(r["overshoot"] for r in rows
                                                  if not r["cross_diffusion"])}
    write_json(os.path.join(out, "phase_summary.json"), summary)
    if not quiet:
        print(f"phase diagram: {len(rows)} runs in {wall:.1f} s -> {out}/phase.csv, phase.png")
    return rows, summary
