"""Issue 5 (axon benchmark, paper Sec. 5.1, Figs. 3–4): convergence study behind the presets.

Run:  /opt/venv/bin/python benchmarks/axon.py [--quick] [--smoke] [--only ABCDEF] [--out DIR]
Writes benchmarks/axon.md (the tables of what was measured) next to this file (a full run
only; ``--out DIR``: DIR/axon.md instead). ``--smoke``: the --quick sections with every run
shrunk to a coarse mesh and t <= 0.01 (the code paths only; the numbers mean nothing), into
a temporary folder unless ``--out`` is given.

A. the radial FD reference against itself (cells, rtol, first step);
B. the 2D FEM on the plain quarter_disk mesh (no boundary layers): the first step;
C. the 2D FEM with boundary layers under the arc (the scene's meshes), mesh × rtol;
D. the 1D radial FEM (model=radial), cells × rtol;
E. Fig. 4: centre Na+ / Cl− peaks, dips and final values with and without cross-diffusion,
   at two resolutions of each solver;
F. the presets as `ngsgel run axon` runs them (wall and CPU time).

Every FEM run is compared with the FD reference of the paper preset (200 cells, rtol 1e-6,
first step = the FEM's dt0 = 1e-6) evaluated at the FEM's accepted times: fd_fem_max_rel_diff
= max_t |λ_FEM − λ_FD| / λ_FD.  Times: wall (perf_counter) and CPU (process_time) of the FEM
run alone; the machine's load average is recorded (other jobs share the 2 cores).
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from _report import LINES, out, table   # noqa: E402  (benchmarks/ is on sys.path)

HERE = pathlib.Path(__file__).resolve().parent
from ngsgel.observers import Timed           # noqa: E402
from ngsgel.scenes import axon as ax          # noqa: E402
import ngsolve                                 # noqa: E402

S = ax.SCENE
SMOKE = False       # --smoke: every run shrunk (see shrink)
SMOKE_T = 1e-2      # --smoke: the end time of every run
FD_PAPER = {"fd_cells": 200, "fd_rtol": 1e-6}
M1 = {"maxh": 0.3, "boundary_maxh": 0.2, "layers": 4, "layer0": 0.004, "layer_growth": 2.0}
M2 = {"maxh": 0.15, "boundary_maxh": 0.15, "layers": 6, "layer0": 0.002, "layer_growth": 1.6}
M2a = dict(M2, boundary_maxh=0.1)
M3 = {"maxh": 0.1, "boundary_maxh": 0.05, "layers": 8, "layer0": 0.001, "layer_growth": 1.5}


def shrink(p):
    """--smoke: the run of settings ``p`` on a coarse mesh, to t = SMOKE_T (numbers
    meaningless)."""
    return dict(p, maxh=max(p["maxh"], 0.4), boundary_maxh=max(p["boundary_maxh"], 0.3),
                layers=min(p["layers"], 2), n_radial=min(p["n_radial"], 10),
                t_end=min(p["t_end"], SMOKE_T), fd_cells=min(p["fd_cells"], 20),
                fd_rtol=max(p["fd_rtol"], 1e-4))


def sample_times(t_last, n):
    """0 and ``n`` log-spaced times from 1e-6 to ``t_last`` (SMOKE_T at most with --smoke)."""
    t_last = min(t_last, SMOKE_T) if SMOKE else t_last
    return np.concatenate([[0.0], np.logspace(-6, np.log10(t_last), n)])


def reference(p, t):
    """The FD reference of settings ``p`` at the times ``t`` (coarse with --smoke)."""
    return S.reference(shrink(p) if SMOKE else p, t)


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def fem(over, cross=True, land_at=None):
    """One FEM run (paper preset + ``over``) and its comparison with the paper FD."""
    p = S.resolve("paper", dict(over, cross_diffusion=cross, figures=False))
    if SMOKE:
        p = shrink(p)
    w, c = time.perf_counter(), time.process_time()
    sim = S.simulate(p, land_at=land_at)
    w, c = time.perf_counter() - w, time.process_time() - c
    t, lam = sim.series("t"), sim.series("stretch")
    fd = reference(dict(p, **FD_PAPER), t)
    rel = np.abs(lam - fd.stretch) / fd.stretch
    i = int(np.argmax(rel))
    st = sim.stats
    return {"p": p, "sim": sim, "t": t, "ne": sim.mesh.ne, "ndof": sim.forms.ndof,
            "steps": st.accepted, "rej": st.rejected_error + st.rejected_newton,
            "newton": st.newton_iterations, "wall": w, "cpu": c, "max": rel[i], "t_max": t[i],
            "first": rel[1], "late": rel[t >= 1e-3].max(), "t_end": t[-1],
            "C": {n: sim.series(f"C_{n}_center") for n in ("Na", "Cl")}, "fd": fd}


def e(x, d=2):
    return f"{x:.{d}e}"


def fem_row(label, r):
    return [label, r["ne"], r["ndof"], f"{r['steps']} ({r['rej']})", r["newton"],
            f"{r['wall']:.1f}", f"{r['cpu']:.1f}", e(r["max"]), f"{r['t_max']:.3g}",
            e(r["first"]), e(r["late"]), f"{ax.extremum(r['t'], r['C']['Na'])[1]:.3f}"]


FEM_HEAD = ["run", "elements", "ndof", "steps (rejected)", "Newton its", "wall s", "CPU s",
            "**fd_fem_max_rel_diff**", "at t", "rel. diff at t = 1e-6", "max for t ≥ 1e-3",
            "Na centre peak mM"]


# ---------------------------------------------------------------------------------------
def section_a(quick):
    out("## A. FD reference against itself")
    out()
    t = sample_times(900.0, 241)
    p = S.resolve("paper")
    cfgs = [(100, 1e-5, 1e-6), (200, 1e-6, 1e-6), (200, 1e-7, 1e-6), (200, 1e-7, 1e-8),
            (400, 1e-7, 1e-6)]
    if quick:
        cfgs = [(100, 1e-5, 1e-6), (200, 1e-6, 1e-6), (200, 1e-6, 1e-8)]
    res = {}
    for n, rtol, fs in cfgs:
        w, c = time.perf_counter(), time.process_time()
        r = reference(dict(p, fd_cells=n, fd_rtol=rtol, dt0=fs), t)
        res[(n, rtol, fs)] = (r, time.perf_counter() - w, time.process_time() - c)
    best = res[cfgs[-1]][0]
    rows, diff = [], {}
    for (n, rtol, fs), (r, w, c) in res.items():
        rel = np.abs(r.stretch - best.stretch) / best.stretch
        diff[(n, rtol, fs)] = rel.max()
        tp, cp = ax.extremum(r.t, r.C_center_mM["Na"])
        rows.append([n, rtol, fs, r.stats.steps, f"{w:.1f}", f"{c:.1f}", e(rel.max()),
                     e(rel[1]), f"{cp:.3f} at {tp:.4g}"])
    table(["cells", "rtol", "first step", "steps", "wall s", "CPU s",
           f"max rel. stretch diff vs {cfgs[-1][:2]}", "at t = 1e-6", "Na centre peak mM"], rows)
    from ngsgel.reference.confined1d import graded_nodes
    rim = np.diff(graded_nodes(200, 100.0)).min()
    scene = diff.get((200, 1e-6, 1e-6), float("nan"))
    first = [k for k in diff if k[2] != 1e-6]
    out(f"Stretch sampled at 241 times, 1e-6 … 900 (log-spaced). The scene's FD (paper "
        f"preset: 200 cells, rtol 1e-6, first step 1e-6) is within {e(scene, 1)} of the finest "
        "solution, far below the FEM–FD differences below (≥ 6e-5). "
        + (f"Starting the FD with 1e-8 instead of 1e-6 changes the stretch by at most "
           f"{e(diff[first[0]], 1)}: with rim cells of {rim:.1e} (200 cells) it resolves the "
           "first step's boundary layer either way, so the shared first step matters for the "
           "FEM only." if first else ""))
    out()


def section_b(quick):
    out("## B. 2D FEM, plain quarter_disk mesh (no boundary layers), rtol 1e-3")
    out()
    meshes = [(0.25, 0.06), (0.2, 0.03), (0.1, 0.02), (0.1, 0.01)]
    if quick:
        meshes = meshes[:2]
    rows, firsts = [], []
    for mh, bh in meshes:
        r = fem({"layers": 0, "maxh": mh, "boundary_maxh": bh})
        rows.append(fem_row(f"maxh {mh}, boundary_maxh {bh}", r))
        firsts.append(r["first"])
    table(FEM_HEAD, rows)
    out("Without boundary layers the largest difference sits at the first step, t = 1e-6 "
        f"(relative difference there: {', '.join(e(x, 1) for x in firsts)}). Backward Euler "
        "over dt0 = 1e-6 with P1 chemical potentials lets the new bath value into the whole "
        "first element row under the arc, whose width h ≫ √(Δt) ~ 1e-3 is much more than "
        "the diffusion length of one step: the disk takes up solvent ∝ h at once and the "
        "stretch jumps. The offset persists for decades (column 'max for t ≥ 1e-3') and "
        "shrinks only slowly with the arc mesh size, at the price of elements along the "
        "whole arc. This is a plausible origin of the paper's 1.43 % (its FEM "
        "started with the same 1e-6 step).")
    out()


def section_c(quick):
    out("## C. 2D FEM with quadrilateral boundary layers under the arc (the scene's meshes)")
    out()
    out("M1 (fast preset): maxh 0.3, boundary_maxh 0.2, 4 layers from 0.004, growth 2.  "
        "M2 (paper preset): maxh 0.15, boundary_maxh 0.15, 6 layers from 0.002, growth 1.6.  "
        "M2a: M2 with boundary_maxh 0.1.  "
        "M3 (fine): maxh 0.1, boundary_maxh 0.05, 8 layers from 0.001, growth 1.5.")
    out()
    runs = [("M1", M1, 3e-3), ("M1", M1, 1e-3), ("M2", M2, 3e-3), ("M2", M2, 1e-3),
            ("M2", M2, 3e-4), ("M2", M2, 1e-4), ("M2a", M2a, 1e-3), ("M3", M3, 1e-3),
            ("M3", M3, 1e-4)]
    if quick:
        runs = runs[:2] + runs[3:4]
    rows, keep = [], {}
    for name, m, rtol in runs:
        r = fem(dict(m, rtol=rtol))
        keep[(name, rtol)] = r
        rows.append(fem_row(f"{name}, rtol {rtol:g}" + (" (fast)" if (name, rtol) == ("M1", 3e-3)
                                                         else " (paper)" if (name, rtol) ==
                                                         ("M2", 1e-3) else ""), r))
    table(FEM_HEAD, rows)
    tmax = [r["t_max"] for r in keep.values()]
    worst = max(r["max"] for r in keep.values())
    best = min(r["max"] for r in keep.values())
    meshes = {"M1": M1, "M2": M2, "M2a": M2a, "M3": M3}
    firsts = {k[0]: r["first"] for k, r in keep.items()}
    out("With the layers the first-step difference scales with the thickness of the "
        "outermost layer (at t = 1e-6: " + ", ".join(
            f"{k} (layer0 {meshes[k]['layer0']:g}) {e(v, 1)}" for k, v in firsts.items())
        + "), and the largest difference moves to the swelling itself "
        f"(t ≈ {min(tmax):.2g} … {max(tmax):.3g}), "
        "where it is set by the mesh (M1 → M2 → M2a → M3; for M2 the maximum sits at t ≈ 3 "
        "and hardly moves with rtol: it is the arc resolution, M2a's finer arc cuts it by 40 "
        "%) and by the time tolerance (down the rtol column of M1 and M3). "
        f"All runs lie between {e(best, 1)} and {e(worst, 1)}, i.e. "
        f"{5e-3 / worst:.0f}–{5e-3 / best:.0f}× below the 0.5 % target, and the number "
        "decreases under refinement in space and time toward the 1D radial FEM's time-error "
        "floor (section D).")
    out()
    return keep


def section_d(quick, cpu_2d=None):
    out("## D. 1D radial FEM (model=radial; nodes as the FD's, grading 100)")
    out()
    runs = [(30, 3e-3), (30, 1e-3), (60, 1e-3), (120, 1e-3), (60, 1e-4), (120, 1e-4),
            (240, 1e-5)]
    if quick:
        runs = runs[:3]
    rows, keep = [], {}
    for n, rtol in runs:
        r = fem({"model": "radial", "n_radial": n, "rtol": rtol})
        keep[(n, rtol)] = r
        tag = " (fast)" if (n, rtol) == (30, 3e-3) else " (paper)" if (n, rtol) == (60, 1e-3) \
            else ""
        rows.append(fem_row(f"{n} cells, rtol {rtol:g}{tag}", r))
    table(FEM_HEAD, rows)
    r3 = {k: r["max"] for k, r in keep.items()}
    if (60, 1e-3) in r3 and (60, 1e-4) in r3 and (240, 1e-5) in r3:
        out("For the stretch the 1D FEM is converged in space at 30–60 cells (doubling the "
            "cells changes nothing at fixed rtol); its difference to the FD is the FEM's time "
            f"error: {e(r3[(60, 1e-3)], 1)} at rtol 1e-3, {e(r3[(60, 1e-4)], 1)} at 1e-4, "
            f"{e(r3[(240, 1e-5)], 1)} at 1e-5 (∝ rtol^"
            f"{np.log10(r3[(60, 1e-3)] / r3[(240, 1e-5)]) / 2:.2f}). It is the same FEM code and "
            "weak form as the 2D disk on a 1D mesh"
            + (f", at {cpu_2d / keep[(60, 1e-3)]['cpu']:.0f}× less CPU time than the 2D paper "
               "preset." if cpu_2d and (60, 1e-3) in keep else "."))
    out()
    return keep


class Profiles(Timed):
    """A table row per time of ``times`` (the steps land on them): J and the true Na+
    concentration at the radii ``radii``, the nominal one at the first."""

    def __init__(self, times, radii, label, rows):
        super().__init__(times, land=True)
        self.radii, self.label, self.rows = radii, label, rows

    def act(self, sim):
        st, mM = sim.fields, sim.model.scales.conc_to_mM
        pts = [sim.mesh(r) for r in self.radii]
        self.rows.append([self.label, f"{sim.t:g}"]
                         + [f"{st['J'](q):.3f}" for q in pts]
                         + [f"{mM(st['c'][1](q)):.2f}" for q in pts]
                         + [f"{mM(st['C'][1](pts[0])):.2f}"])


def profiles():
    """J and the true Na+ concentration along the radius (1D radial FEM, paper preset)."""
    from ngsgel.simulation import Simulation
    from ngsgel.protocol import Protocol
    R = (0.0, 0.5, 0.9)
    T = (1.0, 10.0, 36.0, 100.0, 200.0)
    if SMOKE:
        T = (1e-3, SMOKE_T)
    rows = []
    for cross in (True, False):
        p = S.resolve("paper", {"model": "radial", "cross_diffusion": cross})
        if SMOKE:
            p = shrink(p)
        model = ax.axon_model(cross_diffusion=cross)
        before, after = ax.axon_baths()
        mesh, kin, bcs, _, _ = S.mesh(p)
        with ax.single_blas_thread():
            sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after),
                             rtol=p["rtol"], dt0=p["dt0"],
                             observers=[Profiles(T, R, "with" if cross else "without", rows)])
            sim.run(max(T))
    eq0 = ax.solve_equilibrium(model, before, "plane_strain")
    eq1 = ax.solve_equilibrium(model, after, "plane_strain")
    return rows, eq0, eq1, model


def explain():
    out("### Why the centre overshoots with cross-diffusion and dips without it")
    out()
    rows, eq0, eq1, model = profiles()
    c0 = eq0.true_mM(model)["Na"]
    c1 = eq1.true_mM(model)["Na"]
    table(["cross-diffusion", "t", "J at R=0", "J at R=0.5", "J at R=0.9",
           "c_Na (true) R=0", "c_Na R=0.5", "c_Na R=0.9", "C_Na (nominal) R=0"], rows)
    out(f"1D radial FEM, paper preset. Equilibria: J {eq0.J:.3f} → {eq1.J:.3f}, true Na+ "
        f"{c0:.2f} → {c1:.2f} mM (nominal {eq0.nominal_mM(model)['Na']:.2f} → "
        f"{eq1.nominal_mM(model)['Na']:.2f}); bath Na+ 10 mM throughout. The solvent "
        "(D1) swells the disk about equally fast in both models; the ions (d = 0.01) are "
        "100× slower. Swelling dilutes the fixed charge, so the Donnan enrichment of the "
        "counter-ions falls: the final true c_Na is lower than the initial one, while the "
        "nominal amount per dry volume J·c rises. With cross-diffusion the inflowing solvent "
        "drags the ions along (J_m = (C_m/C1) J1 + …): the disk takes up solution at roughly "
        "its own internal composition, so at the centre c_Na stays near (even above) its "
        f"initial {c0:.1f} mM while J approaches its final value. J·c then exceeds the "
        "final J∞·c∞: the overshoot (peak when J is nearly swollen, t ≈ 200); the excess "
        "leaves by ion diffusion over t ~ 1/d = 100 … 1000. Cl−, the co-ion, follows by "
        "electroneutrality (c_Cl = c_Na + c_K − C_f/J). Without cross-diffusion the solvent "
        "enters alone and dilutes the ions (c_Na at the centre falls to ~9 mM, below the "
        "bath's 10 mM and both equilibria). The rim swells and dilutes first, so early on "
        "ions diffuse from the centre outward: the nominal centre concentration dips (to "
        "48.3 mM at t ≈ 36) before "
        "ions from the bath, diffusing in over t ~ 1/d, fill the disk from below — a "
        "monotone approach without overshoot. (The sign of the early centre drift is what "
        "distinguishes the two: inward advection vs outward diffusion.)")
    out()


def centre(t, C, cross):
    """Fig. 4 numbers of one run: (Na, Cl) peak or dip with time, final value and time."""
    cells = []
    for n in ("Na", "Cl"):
        c = np.asarray(C[n])
        if cross:
            tp, cp = ax.extremum(t, c, "max")
        else:
            tp, cp = ax.extremum(t, c, "min")
        over = c.max() / c[-1] - 1.0
        cells += [f"{cp:.3f} at {tp:.4g}", f"{c[-1]:.3f} (t = {t[-1]:.4g})", e(over, 1)]
    return cells


def section_e(quick, keep_c, keep_d):
    out("## E. Fig. 4: centre Na+ and Cl− with and without cross-diffusion")
    out()
    p = S.resolve("paper")
    t = sample_times(1e4, 801)
    fds = [(200, 1e-7), (400, 1e-7)] if not quick else [(100, 1e-5), (200, 1e-6)]
    ext = {}
    for cross in (True, False):
        what = "peak" if cross else "dip (minimum)"
        out(f"### {'with' if cross else 'without'} cross-diffusion")
        out()
        rows = []
        for n, rtol in fds:
            r = reference(dict(p, fd_cells=n, fd_rtol=rtol, cross_diffusion=cross), t)
            rows.append([f"FD {n} cells, rtol {rtol:g}"] + centre(r.t, r.C_center_mM, cross))
            ext[(cross, "FD")] = ax.extremum(r.t, r.C_center_mM["Na"], "max" if cross else "min")
        radial = [(60, 1e-3), (120, 1e-4), (240, 1e-5)] if not quick else [(30, 3e-3)]
        for n, rtol in radial:
            r = keep_d.get((n, rtol)) if cross else None
            r = r or fem({"model": "radial", "n_radial": n, "rtol": rtol}, cross=cross)
            rows.append([f"FEM radial {n} cells, rtol {rtol:g}"] + centre(r["t"], r["C"], cross))
        twod = [("M2", M2, 1e-3), ("M3", M3, 1e-4)] if not quick else [("M1", M1, 3e-3)]
        for name, m, rtol in twod:
            r = keep_c.get((name, rtol)) if cross else None
            r = r or fem(dict(m, rtol=rtol), cross=cross)
            rows.append([f"FEM 2D {name}, rtol {rtol:g}"] + centre(r["t"], r["C"], cross))
            ext[(cross, name)] = ax.extremum(r["t"], r["C"]["Na"], "max" if cross else "min")
        table(["solver", f"Na {what} mM at t", "Na final mM", "Na max/final − 1",
               f"Cl {what} mM at t", "Cl final mM", "Cl max/final − 1"], rows)
    def dev(cross, name):
        if (cross, name) not in ext or (cross, "FD") not in ext:
            return "–"
        return f"{100 * (ext[(cross, name)][1] / ext[(cross, 'FD')][1] - 1):+.2f} %"
    two = [name for name, _, _ in twod]
    out("Converged values: the FD rows (200 and 400 cells, rtol 1e-7, agree within 0.005 "
        "mM); the FEM rows approach them under refinement in space and time. "
        "'max/final − 1' of ~1e-5 without cross-diffusion is the FEM's time error at the end "
        "of the run, not an overshoot. Na+ extremum of the 2D FEM relative to the FD: "
        + "; ".join(f"{n}: peak {dev(True, n)}, dip {dev(False, n)}" for n in two)
        + ". The dip is a centre value of a P1 field, so on the unstructured 2D meshes it "
        "depends on the elements around the centre as much as on their size (measured while "
        "choosing the preset: maxh 0.2 / boundary_maxh 0.15 gave −0.88 %, maxh 0.15 / 0.1 "
        "−0.41 %); the 1D radial FEM converges to it smoothly.")
    out()
    explain()


def section_f(quick):
    out("## F. The presets as `ngsgel run axon` runs them")
    out()
    runs = [("fast", []), ("fast", ["--set", "model=radial"]), ("paper", []),
            ("paper", ["--set", "model=radial"])]
    if quick:
        runs = runs[:2]
    smoke = []
    if SMOKE:     # the settings of shrink
        for k, v in shrink(S.resolve("fast")).items():
            if k in ("maxh", "boundary_maxh", "layers", "n_radial", "t_end", "fd_cells",
                     "fd_rtol"):
                smoke += ["--set", f"{k}={v}"]
    rows = []
    for preset, extra in runs:
        with tempfile.TemporaryDirectory() as d:
            la = load()
            w, c0 = time.perf_counter(), os.times()
            r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "axon", "--preset", preset,
                                "--no-vtk", "--quiet", "--out", d] + extra + smoke,
                               capture_output=True, text=True)
            w, c1 = time.perf_counter() - w, os.times()
            cpu = (c1.children_user + c1.children_system) - (c0.children_user +
                                                             c0.children_system)
            if r.returncode:
                out(f"FAILED {preset} {extra}: {r.stderr.strip()}")
                continue
            with open(os.path.join(d, "summary.json")) as f:
                s = json.load(f)
        f4 = s["fig4"]
        rows.append([preset + (" " + " ".join(extra[1:]) if extra else ""),
                     s["mesh"]["elements"], s["steps_accepted"], f"{s['wall_s']:.1f}",
                     f"{s['cpu_s']:.1f}", f"{w:.1f}", f"{cpu:.1f}", la,
                     e(s["fd_fem_max_rel_diff"]),
                     f"{s['stretch_initial']:.6f}", f"{s['stretch_final']:.6f}",
                     f"{s['C_Na_center_peak']:.3f} / {s['C_Cl_center_peak']:.2f}",
                     (f"{f4['no_cross']['fem']['C_Na_center_min']:.3f}"
                      if "no_cross" in f4 else "–")])
    table(["preset", "elements", "steps", "FEM wall s (cross run)", "FEM CPU s (cross run)",
           "process wall s", "process CPU s", "load avg before", "fd_fem_max_rel_diff",
           "stretch t=0", "stretch end", "Na / Cl peak mM", "Na dip (no cross) mM"], rows)
    out("The process's wall and CPU time include the start of the interpreter, the second "
        "FEM run without cross-diffusion (Fig. 4; not in `fast`), both FD solves and the "
        "figures; 'FEM wall' is the run with cross-diffusion alone, the issue's benchmark "
        "number.")
    out()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer, coarser runs (only printed)")
    ap.add_argument("--smoke", action="store_true", help="--quick with every run shrunk to a "
                    "coarse mesh and t <= 0.01: the code paths only, into a temporary folder")
    ap.add_argument("--only", default="ABCDEF")
    ap.add_argument("--out", help="folder of axon.md (default: benchmarks/; with --smoke a "
                    "temporary folder, where the smoke run writes its axon.md)")
    args = ap.parse_args()
    global SMOKE
    if args.smoke:
        SMOKE, args.quick = True, True
    folder = pathlib.Path(args.out or (tempfile.mkdtemp(prefix="axon_smoke_") if args.smoke
                                       else HERE))
    t0 = time.perf_counter()
    out("# Axon benchmark (issue 5): convergence of the FEM against the FD reference")
    out()
    flag = " --smoke" if SMOKE else " --quick" if args.quick else ""
    out(f"Generated by `benchmarks/axon.py{flag}` (ngsolve "
        f"{ngsolve.__version__}, {os.cpu_count()} cores, load average at start {load()}: "
        "other jobs shared the machine, so wall times are inflated; CPU times are the "
        "process's own). Dimensionless units: t = D1 t / R0², stretch = r(R0)/R0. "
        "FEM: u P2, μ P1, BDF2 with the error control of ngsgel.stepper, dt0 = 1e-6, "
        "one OpenBLAS thread (see the scene). Every FEM run ends at equilibrium "
        "(|λ − λ∞| < 1e-5 and centre concentrations within 1e-5).")
    out()
    keep_c, keep_d = {}, {}
    if "A" in args.only:
        section_a(args.quick)
    if "B" in args.only:
        section_b(args.quick)
    if "C" in args.only:
        keep_c = section_c(args.quick)
    if "D" in args.only:
        paper = keep_c.get(("M2", 1e-3))
        keep_d = section_d(args.quick, paper["cpu"] if paper else None)
    if "E" in args.only:
        section_e(args.quick, keep_c, keep_d)
    if "F" in args.only:
        section_f(args.quick)
    out(f"Total study time {time.perf_counter() - t0:.0f} s; load average at end {load()}.")
    if SMOKE or (not args.quick and args.only == "ABCDEF"):   # partial runs only print
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "axon.md").write_text("\n".join(LINES) + "\n")
        print(f"written {folder / 'axon.md'}")


if __name__ == "__main__":
    main()
