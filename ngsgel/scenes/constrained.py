"""Benchmark 3: 1D constrained swelling with anomalous displacement (paper Sec. 5.3, Figs. 9–10).

Table 1 gel between walls at lateral stretch λf (F = diag(λf, λf, λz)), Z = 0 fixed and
impermeable, Z = L0 free and permeable. Equilibrated with NaCl of c_ion, the bath becomes
ratio·c_ion at t = 0+. Probe: u_top, the free-end displacement from the initial equilibrium
(units of the dry length L0), against t = D1 t / L0². Solved in 1D (the paper's own
reduction); ``model=3d`` solves a square column with roller walls to show the reduction is exact
(the structured hexahedral column reproduces the 1D curve to 1e-9 |u∞|, at ~100–170× the cost).

Presets (measured in benchmarks/constrained.md, 200 mM, d = 1e-2, against the independent
reference solver at 400 cells): ``paper`` (the defaults) 60 cells graded 200, absolute time-error
control (atol_u = 1e-4 |u∞|, atol_mu = 1e-2 kT, rtol ≈ 0): max |Δu_top| = 0.25 % of |u∞|,
175 steps, ~1.7 s CPU; ``fast`` 30 cells graded 100, atol_u = 3e-4 |u∞|: 0.72 %, 134 steps,
~0.8 s — the phase diagram's default (same flags as the paper preset, max_swell within 5 %).
Relative control (rtol · the state change since the jump) is a poor fit here: it spends steps
early and too few in the late shrinkage (1e3 < t < 1e4), where the time error accumulates.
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
        "mobility": Setting("implicit", "", "mobilities at the new state (implicit) or the "
                            "old one (lagged: symmetric energy)", choices=("implicit", "lagged")),
        "model": Setting("1d", "", "1d (the reduction) or 3d (square column, roller walls)",
                         choices=("1d", "3d")),
        "n_cells": Setting(60, "", "cells along Z (1d; also the 3d structured column)", low=4,
                           high=100000),
        "grading": Setting(200.0, "", "largest/smallest cell, geometric, smallest at the "
                           "permeable end", low=1.0, high=1e8),
        "mesh3d": Setting("structured", "", "3d mesh: structured hexahedra on the 1d nodes "
                          "(n_lateral² columns) or netgen tetrahedra (maxh, top_maxh)",
                          choices=("structured", "tets")),
        "width": Setting(0.25, "L0", "3d: side of the square cross-section", low=1e-3, high=10.0),
        "n_lateral": Setting(1, "", "3d structured: cells across the width", low=1, high=64),
        "maxh": Setting(0.25, "L0", "3d tets: mesh size", low=1e-3, high=1.0),
        "top_maxh": Setting(0.03, "L0", "3d tets: mesh size on the permeable top", low=1e-4,
                            high=1.0),
        "rtol": Setting(1e-6, "", "relative time-error tolerance (x 'state change since the "
                        "jump'; ~0: absolute control, see benchmarks/constrained.md)",
                        low=1e-10, high=0.5),
        "atol_u": Setting(1e-5, "L0", "absolute displacement tolerance (atol_u_rel = 0)",
                          low=1e-14, high=1.0),
        "atol_u_rel": Setting(1e-4, "|u_inf|", "absolute displacement tolerance as a fraction "
                              "of the final displacement |u_inf| (0: use atol_u)", low=0.0,
                              high=1.0),
        "atol_mu": Setting(1e-2, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0": Setting(1e-8, "L0^2/D1", "first step after the jump", low=1e-16, high=1.0),
        "growth": Setting(4.0, "", "largest step-size growth factor per step", low=1.01,
                          high=100.0),
        "newton_tol": Setting(1e-7, "", "Newton update tolerance (max norm, L0 and kT)",
                              low=1e-14, high=1e-3),
        "n_vtk": Setting(12, "", "VTK output times (log-spaced 1e-6 ... 1e5; 3d only; the "
                         "stepper lands on each)", low=0, high=1000),
        "t_end": Setting(1e7, "L0^2/D1", "latest end time (runs stop at equilibrium)",
                         low=1e-12, high=1e12),
        "figures": Setting(True, "", "also compute the Fig. 9a/9b curves"),
    }
    presets = {"fast": {"n_cells": 30, "grading": 100.0, "atol_u_rel": 3e-4, "figures": False},
               "paper": {}}
    default_preset = "paper"

    # ------------------------------------------------------------------------------------
    def simulate(self, p, out=None, vtk=False, quiet=True, t_out=None, stop_when="auto"):
        """One run; returns (sim, u_inf, lambda_z0).

        ``t_out``: times the stepper lands on (default: the VTK times of a 3d run that writes
        VTK, else none: every landing costs steps). ``stop_when``: "equilibrium"
        (|u_top − u∞| < 1e-4 |u∞| and still), None (run to p['t_end']), a
        callable(sim, u_inf, settled) -> bool (``settled(sim)``: the equilibrium test), or
        "auto": "equilibrium" unless ``t_out`` is given."""
        model = model_for(p["d"], p["cross_diffusion"])
        before, after = salt_bath(p["c_ion"]), salt_bath(p["ratio"] * p["c_ion"])
        confined = Confined1D(p["lambda_f"])
        eq0 = solve_equilibrium(model, before, confined)
        eq1 = solve_equilibrium(model, after, confined)
        u_inf = eq1.stretches[2] - eq0.stretches[2]
        from .. import geometries as geo
        if p["model"] == "1d":
            mesh = geo.interval(1.0, p["n_cells"], p["grading"])
            kin, bcs, top = confined, {"bottom": "fix", "top": "permeable"}, (1.0,)
            axis = None
        else:
            w = p["width"]
            kin = "3d"
            if p["mesh3d"] == "structured":
                mesh = structured_column(w, geo.interval_nodes(1.0, p["n_cells"], p["grading"]),
                                         p["n_lateral"])
                bcs = {"bottom": "fix_z", "top": "permeable", "back": "fix_x", "front": "fix_x",
                       "left": "fix_y", "right": "fix_y"}
            else:
                mesh = geo.column(width=w, height=1.0, maxh=p["maxh"], top_maxh=p["top_maxh"])
                bcs = {"bottom": "fix_z", "top": "permeable", "left": "fix_x", "right": "fix_x",
                       "front": "fix_y", "back": "fix_y"}
            top, axis = (0.5 * w, 0.5 * w, 1.0), 2
        u0 = eq0.stretches[2] - 1.0     # initial displacement of the top (dry length 1)
        use_rel = p["atol_u_rel"] > 0 and abs(u_inf) > 1e-12
        atol_u = p["atol_u_rel"] * abs(u_inf) if use_rel else p["atol_u"]
        settle = max(1e-4 * abs(u_inf), 1e-12)

        def u_top(sim):
            val = sim.problem.gf.components[0](sim.mesh(*top))
            return (val if axis is None else val[axis]) - u0

        def settled(sim):
            if len(sim.rows) < 3:
                return False
            a, b = sim.rows[-2], sim.rows[-1]
            du = abs(b["u_top"] - a["u_top"])
            return abs(b["u_top"] - u_inf) < settle and du < 0.1 * settle

        sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after),
                         probes={"u_top": u_top}, out=out, vtk=vtk, quiet=quiet,
                         rtol=p["rtol"], atol_u=atol_u, atol_mu=p["atol_mu"], dt0=p["dt0"],
                         growth=p["growth"], newton_tol=p["newton_tol"],
                         mobility=p["mobility"], equilibrium=confined, name="constrained")
        if stop_when == "auto":
            stop_when = "equilibrium" if t_out is None else None
        if stop_when == "equilibrium":
            stop = settled
        elif callable(stop_when):
            def stop(sim):
                return stop_when(sim, u_inf, settled)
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
                 "settled": bool(abs(u[-1] - u_inf) < 1e-4 * abs(u_inf)),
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
        """Fig. 9a: c_ion = 10 mM (shrinks only) and 200 mM (swells first) at d = 1e-2;
        Fig. 9b: d = 1e-3 (swells first: max u_top ≈ 0.035) and 0.5 (shrinks only) at 100 mM —
        at 100 mM the gel swells first only for d ≲ 2e-3; dashed: without cross-diffusion."""
        from ..plotting import plt
        panels = [("a", [dict(c_ion=10.0, d=1e-2), dict(c_ion=200.0, d=1e-2)]),
                  ("b", [dict(c_ion=100.0, d=1e-3), dict(c_ion=100.0, d=0.5)])]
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
class Decided:
    """Early stop for the phase diagram (u∞ < 0, the gel ends shrunk).

    ``max_swell`` and the ``nonmonotonic`` flag are decided once the curve has passed its
    maximum and is falling below u∞/2: it would have to climb back by more than |u∞|/2 to
    change them. ``need_min``: also wait until the minimum is decided — either the curve
    undershoots u∞ and has recovered half of the undershoot, or it settles without one
    (then the run goes to equilibrium). Checked against full runs in benchmarks/constrained.py.
    """

    def __init__(self, need_min):
        self.need_min = need_min
        self.u_max, self.u_min, self.i_min, self.n = -np.inf, np.inf, -1, 0
        self.reason = ""

    def __call__(self, sim, u_inf, settled=None):
        rows = sim.rows
        for k in range(self.n, len(rows)):      # every row, the initial state included
            u = rows[k]["u_top"]
            self.u_max = max(self.u_max, u)
            if u < self.u_min:
                self.u_min, self.i_min = u, k
        self.n = len(rows)
        if settled is not None and settled(sim):
            self.reason = "equilibrium"
            return True
        if not (u_inf < 0 and len(rows) >= 2):
            return False
        u, prev = rows[-1]["u_top"], rows[-2]["u_top"]
        if not self.need_min:
            if u < prev and u < 0.5 * u_inf and self.u_max > u:
                self.reason = "max decided"
                return True
            return False
        if self.u_min < u_inf and self.i_min < len(rows) - 1 and \
                u - self.u_min >= 0.5 * (u_inf - self.u_min):
            self.reason = "min decided"
            return True
        return False


def _phase_point(args):
    params, c_ion, d, cross, early, keep = args
    import time
    t0, c0 = time.perf_counter(), time.process_time()
    q = dict(params, c_ion=c_ion, d=d, cross_diffusion=cross)
    rule = Decided(need_min=not cross)
    if early:
        sim, u_inf, _ = SCENE.simulate(q, stop_when=rule)
    else:
        sim, u_inf, _ = SCENE.simulate(q)
    t, u = sim.series("t"), sim.series("u_top")
    settled = abs(u[-1] - u_inf) < 1e-4 * abs(u_inf)
    reason = rule.reason if early else ("equilibrium" if settled else "t_end")
    min_known = (not early) or (not cross) or reason == "equilibrium"
    row = {"c_ion_mM": c_ion, "d": d, "cross_diffusion": cross,
           "max_swell": float(u.max()), "t_max_swell": float(t[int(u.argmax())]),
           "nonmonotonic": bool(u.max() > 1e-3), "u_inf": float(u_inf),
           "min_u": float(u.min()) if min_known else float("nan"),
           "t_min": float(t[int(u.argmin())]) if min_known else float("nan"),
           "overshoot": (float(max(0.0, (u_inf - u.min()) / abs(u_inf))) if u_inf < 0 else 0.0)
           if min_known else float("nan"),
           "t_stop": float(t[-1]), "stop": reason, "steps": sim.stepper.stats.accepted,
           "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    if keep:
        row["curve"] = (t, u)
    return row


PHASE_COLUMNS = ["c_ion_mM", "d", "cross_diffusion", "max_swell", "nonmonotonic", "t_max_swell",
                 "min_u", "t_min", "u_inf", "overshoot", "t_stop", "stop", "steps", "wall_s",
                 "cpu_s"]


def phase_diagram(out, preset=None, overrides=None, n_salt=8, n_d=6, workers=2, quiet=True,
                  early_stop=True, keep_curves=False, cross=(True, False)):
    """Paper Fig. 10: swell-first (triangles) or monotonic shrinking (circles) over salt
    (10–300 mM) × d = D_ion/D1 (1e-3–1), with and without cross-diffusion.

    ``preset`` defaults to "fast": its flags equal the paper preset's at every point (the
    smallest swelling is 16× the 1e-3 threshold, the monotonic points never rise at all).

    ``early_stop``: a run stops once what the diagram reports is decided (:class:`Decided`);
    without cross-diffusion it waits for the minimum (the overshoot of the final shrinkage).
    Writes phase.csv, phase.png and phase_summary.json into ``out`` (None: nothing written);
    returns (rows, summary)."""
    import csv
    import time
    from multiprocessing import get_context
    params = SCENE.resolve(preset or "fast", overrides)
    params["figures"] = False
    salts = np.logspace(np.log10(10.0), np.log10(300.0), n_salt)
    ds = np.logspace(-3, 0, n_d)
    jobs = [(params, float(c), float(d), x, early_stop, keep_curves) for x in cross
            for c in salts for d in ds]
    # longest first (no cross-diffusion waits for the minimum, slow ions take longest)
    order = sorted(range(len(jobs)), key=lambda i: (jobs[i][3], jobs[i][2], -jobs[i][1]))
    t0 = time.perf_counter()
    if workers > 1:
        with get_context("spawn").Pool(workers) as pool:
            done = pool.map(_phase_point, [jobs[i] for i in order], chunksize=1)
        rows = [None] * len(jobs)
        for i, r in zip(order, done):
            rows[i] = r
    else:
        rows = [_phase_point(j) for j in jobs]
    wall = time.perf_counter() - t0
    with_x = [r for r in rows if r["cross_diffusion"]]
    without = [r for r in rows if not r["cross_diffusion"]]
    summary = {"wall_s": wall, "runs": len(rows), "workers": workers, "early_stop": early_stop,
               "steps": sum(r["steps"] for r in rows),
               "cpu_s_runs": sum(r["cpu_s"] for r in rows), "settings": params,
               "salts_mM": [float(c) for c in salts], "d": [float(d) for d in ds]}
    if with_x:
        summary["nonmonotonic_with_cross"] = sum(r["nonmonotonic"] for r in with_x)
    if without:
        worst = max(without, key=lambda r: r["overshoot"])
        summary.update({
            "nonmonotonic_without_cross": sum(r["nonmonotonic"] for r in without),
            "max_swell_without_cross": max(r["max_swell"] for r in without),
            "max_overshoot_without_cross": worst["overshoot"],
            "max_overshoot_at": {"c_ion_mM": worst["c_ion_mM"], "d": worst["d"]},
            "overshooting_without_cross": sum(r["overshoot"] > 1e-3 for r in without)})
    if out is None:
        return rows, summary
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "phase.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=PHASE_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.8g}" if isinstance(r[k], float) else r[k])
                        for k in PHASE_COLUMNS})
    plot_phase(rows, os.path.join(out, "phase.png"))
    write_json(os.path.join(out, "phase_summary.json"), summary)
    if not quiet:
        print(f"phase diagram: {len(rows)} runs in {wall:.1f} s -> {out}/phase.csv, phase.png")
    return rows, summary


def plot_phase(rows, path):
    from ..plotting import plt
    crosses = [x for x in (True, False) if any(r["cross_diffusion"] == x for r in rows)]
    fig, axes = plt.subplots(1, len(crosses), figsize=(5 * len(crosses), 4), sharey=True,
                             squeeze=False)
    for ax, cross in zip(axes[0], crosses):
        for r in rows:
            if r["cross_diffusion"] != cross:
                continue
            if r["nonmonotonic"]:
                ax.loglog(r["c_ion_mM"], r["d"], "^", color="C3", ms=8)
            else:
                ax.loglog(r["c_ion_mM"], r["d"], "o", color="C0", mfc="none", ms=8)
        ax.set_xlabel("initial salt c_ion [mM]")
        ax.set_title("with cross-diffusion (Fig. 10)" if cross else "without cross-diffusion")
    axes[0][0].set_ylabel("D_ion / D1")
    fig.suptitle("triangles: swells first, then shrinks (max u_top > 1e-3 L0); "
                 "circles: shrinks only", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
