"""Benchmark 3: 1D constrained swelling with anomalous displacement (paper Sec. 5.3, Figs. 9–10).

Table 1 gel between walls at lateral stretch λf (F = diag(λf, λf, λz)), Z = 0 fixed and
impermeable, Z = L0 free and permeable. Equilibrated with NaCl of c_ion, the bath becomes
ratio·c_ion at t = 0+. Probe: u_top, the free-end displacement from the initial equilibrium
(units of the dry length L0), against t = D1 t / L0². Solved in 1D (the paper's own
reduction); ``model=3d`` solves a square column with roller walls to show the reduction is exact
(the structured hexahedral column reproduces the 1D curve to 1e-9 |u∞|, at ~100–170× the cost).

Presets (measured in benchmarks/RESULTS.md against the independent reference solver at 400
cells): ``paper`` (the defaults) 120 cells graded 50, absolute time-error control (atol_u =
3e-5 |u∞|, atol_mu = 1e-2 kT, rtol ≈ 0): Fig. 9b's late anomalous peak (100 mM, d = 1e-3)
within 1 % (60 cells graded 200, the defaults before, missed it by 3.9 %; at 60 cells a
grading of 20 instead of 200 halves that error: it sits in the coarse cells far from the
permeable face), max |Δu_top| ≈ 0.2 % of |u∞|;
``fast`` 30 cells graded 100, atol_u = 3e-4 |u∞|: 0.72 %, 134 steps — the phase
diagram's default (same flags as the paper preset, max_swell within 5 %).
Relative control (rtol · the state change since the jump) is a poor fit here: it spends steps
early and too few in the late shrinkage (1e3 < t < 1e4), where the time error accumulates.
"""
import contextlib
import csv
import os

import numpy as np

from ..inputs import table1_model, salt_bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ..kinematics import Confined1D
from ..stopping import Near
from .. import geometries as geo
from ._base import Scene, Setting, Job, jacobian_setting
from ..parallel import RunSeries
from ..observers import write_json
from ..distributed import distribute, output
from ..files import atomic_file, save_figure

#: Fig. 9 of the paper: (panel, salt before the jump in mM, d = D_ion/D1) of each case
SWELL_THRESHOLD = 1e-3      # L0: "swells first" when max u_top exceeds this
FIG9_CASES = (("a", 10.0, 1e-2), ("a", 200.0, 1e-2), ("b", 100.0, 1e-3), ("b", 100.0, 0.5))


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
        "n_cells": Setting(120, "", "cells along Z (1d; also the 3d structured column)", low=4,
                           high=100000),
        "grading": Setting(50.0, "", "largest/smallest cell, geometric, smallest at the "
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
        "atol_u_rel": Setting(3e-5, "|u_inf|", "absolute displacement tolerance as a fraction "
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
        "jacobian": jacobian_setting("reuse"),
        "figures": Setting(True, "", "also compute Fig. 9 (fig9.png: always the paper's four "
                           "cases, with and without cross-diffusion, at this run's mesh and "
                           "tolerances; u_top.png shows this run's case)"),
    }
    presets = {"fast": {"n_cells": 30, "grading": 100.0, "atol_u_rel": 3e-4, "figures": False},
               "paper": {}}
    default_preset = "paper"

    # ------------------------------------------------------------------------------------
    def mesh(self, p):
        """(mesh, kinematics, boundary conditions, the free-end point, the axis of u_top)."""
        if p["model"] == "1d":
            mesh = geo.interval(1.0, p["n_cells"], p["grading"])
            return mesh, Confined1D(p["lambda_f"]), {"bottom": "fix", "top": "permeable"}, \
                (1.0,), None
        w = p["width"]
        if p["mesh3d"] == "structured":
            mesh = geo.column_structured(w, geo.interval_nodes(1.0, p["n_cells"], p["grading"]),
                                         p["n_lateral"])
            bcs = {"bottom": "fix_z", "top": "permeable", "back": "fix_x", "front": "fix_x",
                   "left": "fix_y", "right": "fix_y"}
        else:
            mesh = geo.column(width=w, height=1.0, maxh=p["maxh"], top_maxh=p["top_maxh"])
            bcs = {"bottom": "fix_z", "top": "permeable", "left": "fix_x", "right": "fix_x",
                   "front": "fix_y", "back": "fix_y"}
        return distribute(mesh), "3d", bcs, (0.5 * w, 0.5 * w, 1.0), 2

    def simulate(self, p, out=None, vtk=False, quiet=True, land_at=None, stop_when="auto",
                 control=None, summary=True, name="constrained", on_start=None):
        """One run; returns (sim, u_inf, lambda_z0); ``on_start(sim)`` is called before it
        steps.

        ``land_at``: times the stepper lands on (default none; a 3d run that writes VTK lands
        on its ``n_vtk`` frame times). ``stop_when``: "equilibrium" (|u_top − u∞| < 1e-4 |u∞|
        and still), None (run to p['t_end']), a callable(sim, u_inf, settled) -> bool
        (``settled(sim)``: the equilibrium test), or "auto": "equilibrium" unless ``land_at``
        is given."""
        model = table1_model(p["d"], p["cross_diffusion"])
        before, after = salt_bath(p["c_ion"]), salt_bath(p["ratio"] * p["c_ion"])
        confined = Confined1D(p["lambda_f"])
        eq0 = solve_equilibrium(model, before, confined)
        eq1 = solve_equilibrium(model, after, confined)
        u_inf = eq1.stretches[2] - eq0.stretches[2]
        mesh, kin, bcs, top, axis = self.mesh(p)
        u0 = eq0.stretches[2] - 1.0     # initial displacement of the top (dry length 1)
        use_rel = p["atol_u_rel"] > 0 and abs(u_inf) > 1e-12
        atol_u = p["atol_u_rel"] * abs(u_inf) if use_rel else p["atol_u"]
        def u_top(sim):
            val = sim.at(*top)(sim.u)
            return (val if axis is None else val[axis]) - u0

        settled = Near({"u_top": (u_inf, max(1e-4 * abs(u_inf), 1e-12), False)}, still=0.1)
        n_vtk = p["n_vtk"] if (vtk and out and p["model"] == "3d") else 0
        sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after),
                         probes={"u_top": u_top}, out=out, vtk=bool(n_vtk), quiet=quiet,
                         vtk_times=np.logspace(-6, 5, n_vtk) if n_vtk else "auto",
                         vtk_land=True, rtol=p["rtol"], atol_u=atol_u, atol_mu=p["atol_mu"],
                         dt0=p["dt0"], growth=p["growth"], newton_tol=p["newton_tol"],
                         mobility=p["mobility"], jacobian=p["jacobian"],
                         equilibrium=confined, name=name,
                         summary=summary)
        if stop_when == "auto":
            stop_when = "equilibrium" if land_at is None else None
        if stop_when == "equilibrium":
            stop = settled
        elif callable(stop_when):
            def stop(sim):
                return stop_when(sim, u_inf, settled)
        else:
            stop = None
        if on_start is not None:
            on_start(sim)
        sim.run(p["t_end"], stop_when=stop, land_at=land_at or (), control=control)
        return sim, u_inf, eq0.stretches[2]

    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        with Job(self, out, control, quiet) as job:
            cases = self.fig9_cases(p) if p["figures"] else []
            # a Fig. 9 case with this run's settings is this run (the defaults' 200 mM,
            # d = 1e-2 with cross-diffusion): its curve is the main run's, not a ninth run
            mine = [k for k, (_, q) in enumerate(cases) if q == dict(p, figures=False)]
            companions = [c for k, c in enumerate(cases) if k not in mine]
            with contextlib.ExitStack() as stack:
                started = {}

                def start_companions(sim):
                    # Fig. 9's runs beside this one, in workers forked once this run's forms
                    # are built: they inherit its compiled forms (ngsgel.pointwise.shared).
                    # This run's model structure last, for this process to take (on its
                    # forms) as it asks for the results
                    workers = started["workers"] = stack.enter_context(
                        job.workers(len(companions)))
                    order = sorted(companions, key=lambda c: c[1]["cross_diffusion"]
                                   == p["cross_diffusion"])
                    handles = {key: workers.submit(fig9_curve, q, job.folder(key), job.quiet,
                                                   key) for key, q in order}
                    started["curves"] = [handles[key] for key, _ in companions]
                sim, u_inf, lz0 = self.simulate(p, out=out, vtk=vtk, quiet=quiet,
                                                control=job.control, summary=False,
                                                on_start=start_companions)
                t, u = sim.series("t"), sim.series("u_top")
                i = int(np.argmax(u))
                job.summary = dict(sim.summary, u_inf=u_inf, lambda_z0=lz0,
                                   u_top_final=float(u[-1]),
                                   settled=bool(abs(u[-1] - u_inf) < 1e-4 * abs(u_inf)),
                                   max_swell=float(u[i]), t_max_swell=float(t[i]),
                                   nonmonotonic=bool(u[i] > SWELL_THRESHOLD), settings=p)
                self.figure_single(t, u, u_inf, p, os.path.join(out, "u_top.png"))
                if cases:
                    curves = started["workers"].results(started["curves"])
                    for k in mine:
                        curves.insert(k, fig9_series(sim, u_inf, "."))
                    job.summary["fig9"] = self.figure9(cases, curves, job)
            return job.finish(job.summary)

    # ------------------------------------------------------------------------------------
    @staticmethod
    def figure_single(t, u, u_inf, p, path):
        from ..plotting import plt
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.semilogx(t[1:], u[1:], label=f"with cross-diffusion" if p["cross_diffusion"]
                    else "without cross-diffusion")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.axhline(u_inf, color="0.4", ls=":", lw=1, label=f"equilibrium, u∞ = {u_inf:.4g} L0")
        ax.set_xlabel("D1 t / L0²")
        ax.set_ylabel("free-end displacement u_top / L0")
        ax.set_title(f"Confined gel: NaCl {p['c_ion']:g} → {p['ratio'] * p['c_ion']:g} mM, "
                     f"D_ion/D1 = {p['d']:g}", fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, path, dpi=130)
        plt.close(fig)

    @staticmethod
    def fig9_cases(p):
        """Fig. 9a: 10 mM (shrinks only) and 200 mM (swells first) at d = 1e-2; Fig. 9b:
        d = 1e-3 (swells first) and 0.5 (shrinks only) at 100 mM; each with and without
        cross-diffusion, the salt tripled at t = 0+. Always these paper cases, at the mesh and
        tolerances of ``p``: [(key, settings)], the companion runs in ``runs/KEY`` (a case
        with ``p``'s own settings is the main run: fig9.json names each curve's folder)."""
        return [(f"fig9_{c_ion:g}mM_d{d:g}_{'cross' if cross else 'nocross'}",
                 dict(p, c_ion=c_ion, d=d, ratio=3.0, cross_diffusion=cross, figures=False,
                      model="1d"))
                for _, c_ion, d in FIG9_CASES for cross in (True, False)]

    def figure9(self, cases, curves, job):
        """fig9.png (solid: with cross-diffusion, dashed: without) from the runs of
        :meth:`fig9_cases` (``curves``: their :func:`fig9_curve` RunSeries), their data in fig9.csv,
        the extrema in fig9.json."""
        from ..plotting import plt
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        axes = dict(zip("ab", axes))
        table, rows = [], []
        panels = [panel for panel, _, _ in FIG9_CASES for _ in (True, False)]
        for k, ((key, q), curve, panel) in enumerate(zip(cases, curves, panels)):
            c_ion, d, cross = q["c_ion"], q["d"], q["cross_diffusion"]
            t, u = curve.series("t"), curve.series("u_top")
            lab = f"{c_ion:g} mM, D_ion/D1 = {d:g}" + ("" if cross else ", no cross-diff.")
            axes[panel].semilogx(t[1:], u[1:], "-" if cross else "--",
                                 color=f"C{(k // 2) % 2}", label=lab)
            table.append({"panel": panel, "c_ion_mM": c_ion, "d": d,
                          "cross_diffusion": cross, "folder": curve.folder,
                          "max_swell": float(u.max()),
                          "u_inf": curve.u_inf, "steps": curve.stats.accepted,
                          "newton_iterations": curve.stats.newton_iterations,
                          "factorizations": curve.factorizations})
            rows += [(panel, c_ion, d, cross, ti, ui) for ti, ui in zip(t, u)]
        for panel, ax in axes.items():
            ax.axhline(0, color="0.6", lw=0.8)
            ax.set_xlabel("D1 t / L0²")
            ax.set_ylabel("free-end displacement u_top / L0")
            ax.set_title(f"Fig. 9{panel}: NaCl tripled at t = 0+ (legend: salt before the jump)",
                         fontsize=9)
            ax.legend(fontsize=7)
        fig.tight_layout()
        save_figure(fig, os.path.join(job.out, "fig9.png"), dpi=130)
        plt.close(fig)
        with atomic_file(output(os.path.join(job.out, "fig9.csv")), newline="") as f:
            w = csv.writer(f)
            w.writerow(["panel", "c_ion_mM", "d", "cross_diffusion", "t", "u_top"])
            for panel, c_ion, d, cross, ti, ui in rows:
                w.writerow([panel, f"{c_ion:g}", f"{d:g}", int(cross), f"{ti:.12g}", f"{ui:.12g}"])
        write_json(os.path.join(job.out, "fig9.json"), table)
        return table


SCENE = Constrained()


def fig9_curve(q, folder, quiet, key, control):
    """One companion run of Fig. 9 (in a worker process, ``ngsgel.parallel``): its
    :func:`fig9_series`."""
    sim, u_inf, _ = SCENE.simulate(q, out=folder, quiet=quiet, control=control, name=key)
    return fig9_series(sim, u_inf, os.path.join("runs", key))


def fig9_series(sim, u_inf, folder):
    """A Fig. 9 curve: the run's RunSeries with its u∞ and its folder (relative to the job's;
    "." for the main run)."""
    curve = RunSeries(sim)
    curve.u_inf, curve.folder = u_inf, folder
    return curve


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
    return phase_point(*args)


def phase_point(params, c_ion, d, cross, early=True, keep=False):
    """One point of the phase diagram (Fig. 10): the run (with ``early``: stopped by
    :class:`Decided` once its numbers are decided; without cross-diffusion only after the
    minimum) and its max_swell, minimum, overshoot and cost (``keep``: also the curve)."""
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
           "nonmonotonic": bool(u.max() > SWELL_THRESHOLD), "u_inf": float(u_inf),
           "min_u": float(u.min()) if min_known else float("nan"),
           "t_min": float(t[int(u.argmin())]) if min_known else float("nan"),
           "overshoot": (float(max(0.0, (u_inf - u.min()) / abs(u_inf))) if u_inf < 0 else 0.0)
           if min_known else float("nan"),
           "t_stop": float(t[-1]), "stop": reason, "steps": sim.stats.accepted,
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
    from ..parallel import is_root, map_runs, mpi_comm
    params = SCENE.resolve(preset or "fast", overrides)
    params["figures"] = False
    salts = np.logspace(np.log10(10.0), np.log10(300.0), n_salt)
    ds = np.logspace(-3, 0, n_d)
    jobs = [(params, float(c), float(d), x, early_stop, keep_curves) for x in cross
            for c in salts for d in ds]
    # longest first (no cross-diffusion waits for the minimum, slow ions take longest)
    order = sorted(range(len(jobs)), key=lambda i: (jobs[i][3], jobs[i][2], -jobs[i][1]))
    t0 = time.perf_counter()
    done = map_runs(_phase_point, [jobs[i] for i in order], workers)    # processes or ranks
    rows = [None] * len(jobs)
    for i, r in zip(order, done):
        rows[i] = r
    wall = time.perf_counter() - t0
    with_x = [r for r in rows if r["cross_diffusion"]]
    without = [r for r in rows if not r["cross_diffusion"]]
    comm = mpi_comm()
    summary = {"wall_s": wall, "runs": len(rows), "workers": workers,
               "mpi_ranks": comm.size if comm is not None else 1, "early_stop": early_stop,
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
    if out is None or not is_root():       # under MPI, rank 0 writes the files
        return rows, summary
    os.makedirs(out, exist_ok=True)
    with atomic_file(output(os.path.join(out, "phase.csv")), newline="") as f:
        w = csv.DictWriter(f, fieldnames=PHASE_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.8g}" if isinstance(r[k], float) else r[k])
                        for k in PHASE_COLUMNS})
    boundaries = plot_phase(rows, os.path.join(out, "phase.png"))
    for cross, segs in boundaries.items():
        summary["boundary_" + ("with_cross" if cross else "without_cross")] = segs
    write_json(os.path.join(out, "phase_summary.json"), summary)
    if not quiet:
        print(f"phase diagram: {len(rows)} runs in {wall:.1f} s -> {out}/phase.csv, phase.png")
    return rows, summary


def phase_boundary(rows, cross):
    """Polylines [(c_ion_mM, d), ...] where max_swell crosses the 1e-3 L0 threshold:
    max_swell − 1e-3 interpolated linearly on the triangulated (log c, log d) grid."""
    import matplotlib.tri as mtri
    from ..plotting import plt
    pts = [r for r in rows if r["cross_diffusion"] == cross]
    if len({r["c_ion_mM"] for r in pts}) < 2 or len({r["d"] for r in pts}) < 2:
        return []
    x = np.log10([r["c_ion_mM"] for r in pts])
    y = np.log10([r["d"] for r in pts])
    f = np.array([r["max_swell"] for r in pts]) - SWELL_THRESHOLD
    if f.min() >= 0 or f.max() <= 0:
        return []
    fig, ax = plt.subplots()
    cs = ax.tricontour(mtri.Triangulation(x, y), f, levels=[0.0])
    plt.close(fig)
    return [[(float(10 ** a), float(10 ** b)) for a, b in seg] for seg in cs.allsegs[0]
            if len(seg) > 1]


def plot_phase(rows, path):
    """Fig. 10: the flags of every run and the boundary between the two regions."""
    from ..plotting import plt
    crosses = [x for x in (True, False) if any(r["cross_diffusion"] == x for r in rows)]
    fig, axes = plt.subplots(1, len(crosses), figsize=(5 * len(crosses), 4), sharey=True,
                             squeeze=False)
    boundaries = {}
    for ax, cross in zip(axes[0], crosses):
        for r in rows:
            if r["cross_diffusion"] != cross:
                continue
            if r["nonmonotonic"]:
                ax.loglog(r["c_ion_mM"], r["d"], "^", color="C3", ms=8)
            else:
                ax.loglog(r["c_ion_mM"], r["d"], "o", color="C0", mfc="none", ms=8)
        boundaries[cross] = phase_boundary(rows, cross)
        for k, seg in enumerate(boundaries[cross]):
            c, d = np.array(seg).T
            ax.loglog(c, d, "k-", lw=1.2, label="boundary (max u_top = 1e-3 L0)" if k == 0
                      else None)
        if boundaries[cross]:
            ax.legend(fontsize=7, loc="lower right")
        ax.set_xlabel("initial salt c_ion [mM]")
        ax.set_title("with cross-diffusion (Fig. 10)" if cross else "without cross-diffusion")
    axes[0][0].set_ylabel("D_ion / D1")
    fig.suptitle("triangles: swells first, then shrinks (max u_top > 1e-3 L0); "
                 "circles: shrinks only", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)
    plt.close(fig)
    return boundaries
