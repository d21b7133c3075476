"""Benchmark 3 (issue 4): 1D constrained swelling — accuracy, cost, convergence, phase diagram.

Run:  /opt/venv/bin/python benchmarks/constrained.py [--sections a,b,...] [--quick] [--out DIR]
Writes benchmarks/constrained.md (the tables) and benchmarks/results/constrained/
(phase.csv, phase.png, phase_summary.json, fem_vs_reference.png, cached reference curves);
``--out DIR``: DIR/constrained.md and DIR/results/constrained/ instead. ``--smoke``: every
section's code path with every run shrunk to a few cells and a short time (the numbers mean
nothing), into a temporary folder unless ``--out`` is given (~1 min).

Sections (default: all): preset, space, equilibrium, convergence, reference, phase, threed.
Times are measured on the machine that runs the script: CPU = process time of the run, wall =
the smallest of ``REPEAT`` runs (the machine may be shared; CPU time is the steadier number).
The error measure is max over the FEM's accepted steps of |u_top − u_ref(t)| / |u∞|, u_ref the
reference solver (ngsgel.reference.confined1d, finite volumes, BDF2) at 400 cells, rtol 1e-7,
interpolated (cubic spline in log t) from 60 output times per decade.
"""
import argparse
import math
import os
import pathlib
import tempfile
import time

import numpy as np

from _report import LINES, out, table   # noqa: E402  (benchmarks/ is on sys.path)

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE                          # where constrained.md goes (--out)
RES = OUT / "results" / "constrained"

from ngsgel.equilibrium import solve_equilibrium                    # noqa: E402
from ngsgel.geometries import interval_nodes                        # noqa: E402
from ngsgel.forms import GelForms                                   # noqa: E402
from ngsgel.inputs import salt_bath, table1_model                   # noqa: E402
from ngsgel.kinematics import Confined1D                            # noqa: E402
from ngsgel.reference import solve_confined1d                       # noqa: E402
from ngsgel.scenes import constrained as sc                         # noqa: E402

SCENE = sc.SCENE
REPEAT = 3
SMOKE = False       # --smoke: every run shrunk (code paths only, see shrink)


def shrink(p):
    """--smoke: the run of settings ``p`` on a few cells, to t = 1 at most, on a coarse
    tetrahedral column (its numbers mean nothing)."""
    return dict(p, n_cells=min(p["n_cells"], 8), t_end=min(p["t_end"], 1.0),
                maxh=max(p["maxh"], 0.5), top_maxh=max(p["top_maxh"], 0.25))

def pct(x, digits=3):
    return f"{100 * x:.{digits}f} %"


# ---------------------------------------------------------------------------------------
# reference curves (cached) and the error measure
def reference(c=200.0, d=1e-2, cross=True, n=400, rtol=1e-7, t_end=1e7):
    if SMOKE:
        n, rtol, t_end = min(n, 20), max(rtol, 1e-4), min(t_end, 1.0)
    os.makedirs(RES / "cache", exist_ok=True)
    f = RES / "cache" / f"ref_{c:g}_{d:g}_{int(cross)}_{n}_{rtol:g}_{t_end:g}.npz"
    if f.exists():
        z = np.load(f)
        return z["t"], z["u"], float(z["uinf"]), float(z["cpu"])
    decades = math.log10(t_end) + 9
    tt = np.concatenate([[0.0], np.logspace(-9, math.log10(t_end), int(60 * decades) + 1)])
    c0 = time.process_time()
    r = solve_confined1d(table1_model(d, cross), salt_bath(c), salt_bath(3 * c), n_cells=n,
                         rtol=rtol, t_out=tt, t_end=t_end)
    cpu = time.process_time() - c0
    np.savez(f, t=r.t, u=r.u_top, uinf=r.u_inf, cpu=cpu)
    return r.t, r.u_top, r.u_inf, cpu


def ref_at(ref, t):
    from scipy.interpolate import CubicSpline
    tr, ur = ref[0], ref[1]
    s = CubicSpline(np.log(tr[1:]), ur[1:])
    t = np.asarray(t, float)
    v = np.where(t >= tr[1], s(np.log(np.clip(t, tr[1], tr[-1]))), 0.0)
    return np.where(t > tr[-1], ur[-1], v)


def error(t, u, ref):
    m = t > 0
    e = np.abs(u[m] - ref_at(ref, t[m])) / abs(ref[2])
    i = int(np.argmax(e))
    return float(e[i]), float(t[m][i])


def error_by_decade(t, u, ref, lo=-8, hi=6):
    m = t > 0
    e = np.abs(u[m] - ref_at(ref, t[m])) / abs(ref[2])
    lt = np.log10(t[m])
    return [float(e[(lt >= a) & (lt < a + 1)].max(initial=0.0)) for a in range(lo, hi)]


def fem(params, repeat=1, **kw):
    """Run ``SCENE.simulate``; returns a dict with the curve and the costs."""
    if SMOKE:
        params = shrink(params)
    best = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        sim, u_inf, lz0 = SCENE.simulate(params, **kw)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        st = sim.stats
        r = {"t": sim.series("t"), "u": sim.series("u_top"), "u_inf": u_inf, "lz0": lz0,
             "wall": wall, "cpu": cpu, "steps": st.accepted, "newton": st.newton_iterations,
             "rejected": st.rejected_error + st.rejected_newton, "sim": sim}
        if best is None:
            best = r
        else:
            best["wall"], best["cpu"] = min(best["wall"], wall), min(best["cpu"], cpu)
    return best


def paper(**over):
    return SCENE.resolve("paper", over)


OLD_DEFAULT = dict(n_cells=60, grading=1000.0, rtol=1e-3, atol_u_rel=0.0, atol_u=1e-5,
                   atol_mu=1e-4, newton_tol=1e-9)


# ---------------------------------------------------------------------------------------
def section_preset(quick):
    out("## 1. Paper preset: error vs cost (200 mM → 600 mM, d = 1e-2, cross-diffusion)")
    out()
    ref = reference()
    out(f"Reference: 400 cells (grading 1e4), rtol 1e-7, {ref[3]:.0f} s CPU; its max u_top "
        f"{ref[1].max():.5f}. Check of the reference: 200 cells / rtol 1e-6 differs from it "
        f"by {pct(error(*reference(n=200, rtol=1e-6)[:2], ref)[0])}.")
    out()
    cases = [
        ("old default + 12 VTK times (as found)", dict(OLD_DEFAULT), {"t_out_vtk": True}),
        ("old default", dict(OLD_DEFAULT), {}),
        ("old default, newton_tol 1e-7", dict(OLD_DEFAULT, newton_tol=1e-7), {}),
        ("old default, rtol 1e-4", dict(OLD_DEFAULT, rtol=1e-4, newton_tol=1e-7), {}),
        ("old default, 120 cells, rtol 1e-4", dict(OLD_DEFAULT, n_cells=120, rtol=1e-4,
                                                   newton_tol=1e-7), {}),
        ("60 cells, g 300, rtol 1e-3, atol_mu 1e-5, atol_u 1e-6",
         dict(OLD_DEFAULT, grading=300.0, atol_mu=1e-5, atol_u=1e-6, newton_tol=1e-7), {}),
        ("60 cells, g 300, abs. 8e-5", dict(grading=300.0, atol_u_rel=8e-5), {}),
        ("60 cells, g 300, abs. 1.4e-4", dict(grading=300.0, atol_u_rel=1.4e-4), {}),
        ("**paper: 60 cells, g 200, abs. 1e-4**", {}, {}),
        ("60 cells, g 150, abs. 1e-4", dict(grading=150.0), {}),
        ("60 cells, g 200, abs. 1e-4, atol_mu 3e-2", dict(atol_mu=3e-2), {}),
        ("50 cells, g 150, abs. 8e-5", dict(n_cells=50, grading=150.0, atol_u_rel=8e-5), {}),
        ("80 cells, g 300, abs. 8e-5", dict(n_cells=80, grading=300.0, atol_u_rel=8e-5), {}),
        ("120 cells, g 300, abs. 3e-5", dict(n_cells=120, grading=300.0, atol_u_rel=3e-5), {}),
        ("fast preset: 30 cells, g 100, abs. 3e-4", dict(SCENE.presets["fast"]), {}),
        ("20 cells, g 100, abs. 1e-3", dict(SCENE.presets["fast"], n_cells=20,
                                                          atol_u_rel=1e-3), {}),
    ]
    if quick:
        cases = cases[1:2] + cases[8:9] + cases[-2:-1]
    rows = []
    for label, over, extra in cases:
        p = paper(**over)
        kw = {}
        if extra.get("t_out_vtk"):    # as found: every run landed on 12 VTK output times
            kw = {"land_at": list(np.logspace(-6, 5, 12)), "stop_when": "equilibrium"}
        r = fem(p, repeat=REPEAT, **kw)
        e, te = error(r["t"], r["u"], ref)
        abs_u = f"{p['atol_u_rel']:g} abs(u_inf)" if p["atol_u_rel"] > 0 else f"{p['atol_u']:g}"
        rows.append([label, p["n_cells"], f"{p['grading']:g}", f"{p['rtol']:g}", abs_u,
                     f"{p['atol_mu']:g}", f"{p['newton_tol']:g}", r["steps"], r["newton"],
                     f"{r['cpu']:.2f}", f"{r['wall']:.2f}", f"{1e3 * r['cpu'] / r['steps']:.1f}",
                     f"{r['u'].max():.5f}", pct(e), f"{te:.3g}"])
    table(["setting", "cells", "grading", "rtol", "atol_u", "atol_mu", "newton_tol", "steps",
           "Newton its", "CPU [s]", "wall [s]", "CPU/step [ms]", "max u_top",
           "max |Δu_top| / |u∞|", "at t"], rows)
    out("`abs. x`: rtol = 1e-6 (off) and atol_u = x·|u∞|, atol_mu = 1e-2 (the new defaults).")
    out()
    # what the per-step diagnostics of Simulation cost (proposed option, measured by patch)
    p = paper()
    base = fem(p, repeat=REPEAT)
    from ngsgel.simulation import Simulation
    orig_sv, orig_inflow = Simulation.standard_values, GelForms.boundary_inflow
    Simulation.standard_values = lambda self, diagnostics=None: {}
    GelForms.boundary_inflow = lambda self: [0.0] * self.n_mu
    try:
        lean = fem(p, repeat=REPEAT)
    finally:
        Simulation.standard_values = orig_sv
        GelForms.boundary_inflow = orig_inflow
    out(f"Per-step diagnostics: the paper preset takes {base['cpu']:.2f} s CPU ({base['wall']:.2f} "
        f"s wall); without Simulation.standard_values and GelForms.boundary_inflow (volume, "
        f"amounts, inflow, grand potential: series.csv columns the scene does not need; "
        f"patched out here, not in ngsgel; the grand potential of the stepper's energy check "
        f"is still computed) {lean['cpu']:.2f} s CPU ({lean['wall']:.2f} s wall), same curve "
        f"(max |Δu| {np.abs(lean['u'] - base['u']).max():.1e}).")
    out()


def section_space(quick):
    out("## 1b. Space error alone (time error removed: rtol 1e-6, atol_u 1e-9, atol_mu 1e-8)")
    out()
    ref = reference()
    ns = (40, 60, 80, 120) if not quick else (40,)
    gs = (30, 100, 300, 1000) if not quick else (100,)
    rows = []
    for n in ns:
        for g in gs:
            p = paper(n_cells=n, grading=float(g), rtol=1e-6, atol_u_rel=0.0, atol_u=1e-9,
                      atol_mu=1e-8, newton_tol=1e-10)
            r = fem(p)
            dec = error_by_decade(r["t"], r["u"], ref)
            h = np.diff(interval_nodes(1.0, n, g))
            rows.append([n, g, f"{h.min():.1e}", f"{h.max():.3f}", pct(max(dec)),
                         pct(max(dec[:4])), pct(max(dec[9:12])), f"{r['u'].max():.5f}"])
    table(["cells", "grading", "smallest cell", "largest cell", "max error", "t < 1e-4",
           "1e1 ≤ t < 1e4", "max u_top"], rows)
    out("Two errors: at early times an offset ∝ the smallest cell (the first step's response "
        "of the unresolved boundary layer: with P1 μ the top element changes volume at once), "
        "in the shrinkage 1e2 < t < 1e4 an error ∝ (ln g / n)² (second order in the cell-size "
        "ratio of the geometric grading). Grading 100–300 balances them at 60 cells.")
    out()


def section_equilibrium(quick):
    out("## 2. Homogeneous states (docs/theory.md §8)")
    out()
    m = table1_model(1e-2)
    rows = []
    for c, quoted in ((10.0, 6.850), (100.0, 4.679), (300.0, 4.072)):
        lam = solve_equilibrium(m, salt_bath(c), Confined1D(2.0)).stretches[2]
        rows.append([f"{c:g}", f"{quoted:.3f}", f"{lam:.6f}", f"{(lam - quoted) / quoted:+.1e}"])
    table(["c_ion [mM]", "λz0 docs/theory.md", "λz0 scene", "relative difference"], rows)
    r = fem(paper(t_end=1e6), stop_when=None)
    r2 = fem(paper())
    out(f"u∞ (200 → 600 mM) = λz∞ − λz0 = {r['u_inf']:.8f} from the equilibrium solver. FEM "
        f"(paper preset): stops at t = {r2['t'][-1]:.3g} with u_top − u∞ = "
        f"{r2['u'][-1] - r2['u_inf']:+.2e} ({(r2['u'][-1] - r2['u_inf']) / abs(r2['u_inf']):+.1e}"
        f" |u∞|); run on to t = 1e6: u_top − u∞ = {r['u'][-1] - r['u_inf']:+.2e}.")
    out()


CONV_POINTS = [(200.0, 1e-2), (184.5457009472568, 0.0630957344480193),
               (300.0, 0.25118864315095796), (113.52371912704774, 0.003981071705534973)]
NEIGHBOURS = [(184.5457009472568, 0.25118864315095796), (300.0, 1.0),
              (113.52371912704774, 0.015848931924611134)]


def section_convergence(quick):
    out("## 3. Convergence of max_swell")
    out()
    pts = CONV_POINTS if not quick else CONV_POINTS[:1]
    ns = (30, 60, 120, 240) if not quick else (30, 60)
    tols = (1e-3, 3e-4, 1e-4, 3e-5) if not quick else (1e-4,)
    rows = []
    for c, d in pts:
        vals = [fem(paper(c_ion=c, d=d, n_cells=n, grading=200.0))["u"].max() for n in ns]
        tv = [fem(paper(c_ion=c, d=d, atol_u_rel=tol))["u"].max() for tol in tols]
        rf = reference(c, d, True, n=200, rtol=1e-6)
        rows.append([f"{c:.4g}", f"{d:.3g}"] + [f"{v:.5f}" for v in vals] +
                     [f"{v:.5f}" for v in tv] + [f"{rf[1].max():.5f}"])
    table(["c_ion [mM]", "d"] + [f"{n} cells" for n in ns] +
          [f"atol_u {t:g}·|u∞|" for t in tols] + ["reference 200 cells, 1e-6"], rows)
    out("Mesh columns: grading 200, atol_u 1e-4 |u∞|; tolerance columns: 60 cells, grading 200. "
        "The first three are the diagram's swelling points closest to the threshold.")
    out()
    rows = []
    for c, d in (NEIGHBOURS if not quick else NEIGHBOURS[:1]):
        a = fem(paper(c_ion=c, d=d, **SCENE.presets["fast"]))["u"].max()
        b = fem(paper(c_ion=c, d=d))["u"].max()
        f = fem(paper(c_ion=c, d=d, n_cells=120, atol_u_rel=3e-5))["u"].max()
        rf = reference(c, d, True, n=200, rtol=1e-6)[1].max()
        rows.append([f"{c:.4g}", f"{d:.3g}", f"{a:.2e}", f"{b:.2e}", f"{f:.2e}", f"{rf:.2e}"])
    table(["c_ion [mM]", "d", "max_swell fast", "paper", "120 cells, 3e-5", "reference"], rows)
    out("Slow ions at high salt: FEM (grading 200, atol_u 1e-4 |u∞|) against the reference at "
        "400 cells, rtol 1e-7:")
    out()
    rows = []
    for c, d in ([(300.0, 1e-3), CONV_POINTS[3]] if not quick else [(300.0, 1e-3)]):
        ref = reference(c, d, True)
        for n in ((60, 120, 240) if not quick else (60,)):
            r = fem(paper(c_ion=c, d=d, n_cells=n))
            e, te = error(r["t"], r["u"], ref)
            rows.append([f"{c:.4g}", f"{d:.3g}", n, r["steps"], f"{r['u'].max():.5f}",
                         f"{ref[1].max():.5f}", f"{r['u_inf']:.5f}", pct(e), f"{te:.3g}"])
    table(["c_ion [mM]", "d", "cells", "steps", "FEM max u_top", "ref max u_top", "u∞",
           "max |Δu_top| / |u∞|", "at t"], rows)
    out("At 300 mM, d = 1e-3 the paper mesh is too coarse for 0.5 % of the small |u∞| "
        "(3.8 %, i.e. 0.6 % of the swing max u_top − u∞): the error falls ~4.7× and ~2.4× per "
        "mesh doubling and needs ~200 cells; the flag (max 1.47 ≫ 1e-3) is unaffected. At "
        "113.5 mM, d = 4e-3 the remaining ~0.15 % is time error (measured while writing this: "
        "0.057 % at 240 cells with atol_u = 2e-5 |u∞|).")
    out()
    out("Monotonic neighbours of those points: the curve never rises above its initial value "
        "(max_swell is the t = 0 value, 0 up to round-off) at every resolution and in the "
        "reference, so no flag of the diagram is near the 1e-3 threshold: the smallest "
        "swelling is 16× the threshold.")
    out()


FIG9 = [(10.0, 1e-2), (200.0, 1e-2), (100.0, 1e-2), (100.0, 0.5), (300.0, 1e-3)]


def section_reference(quick):
    out("## 6. FEM (paper preset) vs the independent reference solver")
    out()
    from ngsgel.plotting import plt
    cases = FIG9 if not quick else FIG9[1:2]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    rows = []
    for j, (c, d) in enumerate(cases):
        for cross in (True, False):
            r = fem(paper(c_ion=c, d=d, cross_diffusion=cross))
            ref = reference(c, d, cross, n=200, rtol=1e-6)
            e, te = error(r["t"], r["u"], ref)
            u_min = r["u"].min()
            rows.append([f"{c:g}", f"{d:g}", "yes" if cross else "no", r["steps"],
                         f"{r['cpu']:.2f}", f"{ref[3]:.1f}", f"{r['u'].max():.5f}",
                         f"{ref[1].max():.5f}", f"{u_min:.5f}", f"{ref[1].min():.5f}",
                         f"{r['u_inf']:.5f}", pct(e), f"{te:.3g}"])
            ax = axes[0 if cross else 1]
            ax.semilogx(r["t"][1:], r["u"][1:], "-", color=f"C{j}", lw=1.5,
                        label=f"FEM c = {c:g} mM, d = {d:g}")
            ax.semilogx(ref[0][1:], ref[1][1:], "--", color="k", lw=0.8)
    for ax, title in zip(axes, ("with cross-diffusion", "without cross-diffusion")):
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlim(1e-6, 1e7)
        ax.set_xlabel("D1 t / L0²")
        ax.set_ylabel("u_top / L0")
        ax.set_title(title + " (dashed: reference solver)", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(RES, exist_ok=True)
    fig.savefig(RES / "fem_vs_reference.png", dpi=130)
    plt.close(fig)
    table(["c_ion [mM]", "d", "cross-diff.", "FEM steps", "FEM CPU [s]", "ref CPU [s]",
           "FEM max u_top", "ref max u_top", "FEM min u_top", "ref min u_top", "u∞",
           "max |Δu_top| / |u∞|", "at t"], rows)
    out("Reference: 200 cells, rtol 1e-6 (its own error vs 400 cells / 1e-7 is given in §1). "
        "Figure: benchmarks/results/constrained/fem_vs_reference.png.")
    out()
    # the cheap comparison of tests/test_constrained.py::test_fem_matches_reference_solver
    fine = reference()
    r = fem(SCENE.resolve("fast"))
    c0 = time.process_time()
    cheap = solve_confined1d(table1_model(1e-2), salt_bath(200.0), salt_bath(600.0),
                             n_cells=20 if SMOKE else 100, rtol=1e-4 if SMOKE else 1e-5,
                             t_out=r["t"], t_end=float(r["t"][-1]))
    cpu = time.process_time() - c0
    e_fast = error(r["t"], r["u"], fine)[0]
    e_cheap = error(r["t"], cheap.u_top, fine)[0]
    e_test = float(np.max(np.abs(cheap.u_top - r["u"]))) / abs(r["u_inf"])
    out(f"Test setting (fast preset FEM vs the reference at 100 cells, rtol 1e-5, {cpu:.1f} s "
        f"CPU): fast FEM vs the converged reference {pct(e_fast)}, the 100-cell reference vs "
        f"the converged one {pct(e_cheap)}, the tested difference {pct(e_test)} (test "
        "tolerance 1 %).")
    out()


def section_phase(quick):
    out("## 4. Phase diagram (Fig. 10), 8 salts × 6 d × {with, without cross-diffusion}")
    out()
    n_salt, n_d = (8, 6) if not quick else (3, 2)
    over = None
    if SMOKE:
        n_salt, n_d, over = 2, 1, {"n_cells": 8, "t_end": 1.0}
    res = {}
    for name, preset, early in (("diagram (fast preset), early stop", "fast", True),
                                ("fast preset, full runs", "fast", False),
                                ("paper preset, full runs", "paper", False)):
        if quick and preset == "paper":
            continue
        o = RES if (preset == "fast" and early) else None
        rows, summ = sc.phase_diagram(o, preset, over, n_salt=n_salt, n_d=n_d, workers=2,
                                      early_stop=early)
        res[name] = (rows, summ)
    key = lambda r: (round(r["c_ion_mM"], 6), round(r["d"], 9), r["cross_diffusion"])  # noqa
    fine = res.get("paper preset, full runs", res["fast preset, full runs"])[0]
    ref = {key(r): r for r in fine}
    trows = []
    for name, (rows, summ) in res.items():
        flips = sum(ref[key(r)]["nonmonotonic"] != r["nonmonotonic"] for r in rows)
        sw = [abs(r["max_swell"] - ref[key(r)]["max_swell"]) / ref[key(r)]["max_swell"]
              for r in rows if ref[key(r)]["nonmonotonic"]]
        ov = [abs(r["overshoot"] - ref[key(r)]["overshoot"]) / ref[key(r)]["overshoot"]
              for r in rows if not r["cross_diffusion"] and ref[key(r)]["overshoot"] > 1e-3]
        trows.append([name, summ["runs"], summ["steps"], f"{summ['cpu_s_runs']:.1f}",
                      f"{summ['wall_s']:.1f}", summ.get("nonmonotonic_with_cross"),
                      summ.get("nonmonotonic_without_cross"), flips,
                      pct(max(sw, default=0), 2), pct(max(ov, default=0), 2)])
    table(["run", "runs", "steps", "CPU of the runs [s]", "wall, 2 workers [s]",
           "nonmonotonic with cross", "without", "flags ≠ paper", "max rel. Δ max_swell",
           "max rel. Δ overshoot"], trows)
    rows, summ = res["diagram (fast preset), early stop"]
    salts, ds = summ["salts_mM"], summ["d"]
    for cross, keyname, fmt in ((True, "max_swell", "{:.3g}"), (False, "max_swell", "{:.1e}"),
                                (False, "overshoot", "{:.3g}")):
        out(f"{keyname} {'with' if cross else 'without'} cross-diffusion (diagram run; rows "
            "c_ion [mM], columns d):")
        out()
        grid = []
        for c in salts:
            line = [f"{c:.4g}"]
            for d in ds:
                r = next(r for r in rows if r["cross_diffusion"] == cross and
                         abs(r["c_ion_mM"] - c) < 1e-9 and abs(r["d"] - d) < 1e-12)
                v = r[keyname]
                line.append(("**" + fmt.format(v) + "**") if (keyname == "max_swell" and
                                                             r["nonmonotonic"]) else
                            fmt.format(max(v, 0.0) if keyname == "max_swell" else v))
            grid.append(line)
        table(["c_ion \\ d"] + [f"{d:.3g}" for d in ds], grid)
    out("overshoot = (u∞ − min u_top)/|u∞|; values ≲ 6e-5 are the time-stepping undershoot of "
        "a gel that approaches u∞ from above (2e-5 at the paper preset), not an overshoot. "
        "max_swell: negative round-off (≥ −5e-15) shown as 0. Files: "
        "benchmarks/results/constrained/phase.csv, phase.png, phase_summary.json.")
    out()


def section_threed(quick):
    out("## 5. 3D column vs the 1D reduction")
    out()
    rows = []
    for n in ((20, 60) if not quick else (8,)):
        a = fem(paper(n_cells=n))
        b = fem(paper(n_cells=n, model="3d"))
        same = len(a["t"]) == len(b["t"])
        du = np.abs(a["u"] - b["u"]).max() / abs(a["u_inf"]) if same else float("nan")
        ndof = (a["sim"].forms.ndof, b["sim"].forms.ndof)
        rows.append([n, f"{ndof[0]} / {ndof[1]}", f"{a['steps']} / {b['steps']}",
                     f"{a['newton']} / {b['newton']}", f"{a['cpu']:.2f}", f"{b['cpu']:.1f}",
                     f"{b['cpu'] / a['cpu']:.0f}", f"{du:.1e}"])
    table(["cells along Z", "ndof 1d / 3d", "steps", "Newton its", "CPU 1d [s]", "CPU 3d [s]",
           "cost ratio", "max |Δu_top| / |u∞|"], rows)
    out("3D: ``model=3d`` (default ``mesh3d=structured``): the 1D nodes extruded into a "
        "0.25 × 0.25 column of hexahedra (one across), VectorH1 order 2 × H1 order 1, roller "
        "walls (u·n = 0 relative to the laterally confined state λf = 2: the wall dofs stay at "
        "their initial values (λf − 1)X), bottom u_z = 0, top permeable.")
    out()


def section_tets(quick):
    out("## 5b. 3D column of netgen tetrahedra (``mesh3d=tets``): short runs")
    out()
    land_at = [1e-4, 1e-3]
    cases = [(0.25, 0.06, 1e-4), (0.25, 0.06, 1e-8), (0.25, 0.03, 1e-4)]
    if quick:
        cases = cases[:1]
    rows = []
    for maxh, top, dt0 in cases:
        p1 = paper(t_end=land_at[-1], dt0=dt0)
        one = fem(p1, land_at=land_at)
        p = paper(t_end=land_at[-1], dt0=dt0, model="3d", mesh3d="tets", maxh=maxh, top_maxh=top)
        try:
            r = fem(p, land_at=land_at)
        except Exception as err:       # report what fails
            rows.append([maxh, top, f"{dt0:g}", "–", "–", "–", f"failed: {err}"[:200], "", ""])
            continue
        vals = []
        for t in land_at:
            a = r["u"][int(np.argmin(abs(r["t"] - t)))]
            b = one["u"][int(np.argmin(abs(one["t"] - t)))]
            vals.append(f"{a:+.4f} / {b:+.5f}")
        rows.append([maxh, top, f"{dt0:g}", r["sim"].mesh.ne, r["sim"].forms.ndof,
                     r["steps"], f"{r['newton']} ({r['sim'].stats.rejected_newton} "
                     "rejected)", f"{r['cpu'] / r['steps']:.1f}"] + vals)
    table(["maxh", "top_maxh", "dt0", "tets", "ndof", "steps", "Newton its", "CPU/step [s]"] +
          [f"u_top tets / 1d at t = {t:g}" for t in land_at], rows)
    out("Nothing fails (Newton converges, no rejected step), but the result is wrong from the "
        "first step on: the top moves at once by −(0.8–1.1) × top_maxh, i.e. 6.6 % and 18 % "
        "of |u∞|, and stays there (1D has the same O(h) first-step response of an unresolved "
        "boundary layer, ≈ −1.0 × the smallest cell at 200 mM: 0.12 % of |u∞| at the paper "
        "mesh, §1b). With P1 μ the whole first element layer sees the new bath at once. "
        "Isotropic tetrahedra fine enough at the top (h ~ 1e-4) are out of reach — the "
        "715-tet column already costs tens of seconds and ~15 Newton iterations per step — so "
        "a faithful tetrahedral column needs anisotropic boundary-layer prisms at the top "
        "(not available in geometries.column). The structured column of §5 is the exact test "
        "of the reduction.")
    out()



ORDER = ["notes", "preset", "space", "equilibrium", "convergence", "reference", "phase",
         "threed", "tets"]


def section_notes(quick):
    out("## 0. Summary, reproduction, proposals")
    out()
    out("- Reproduce: `/opt/venv/bin/python benchmarks/constrained.py` (all sections, ~25 min "
        "on 2 CPUs; `--sections phase,threed` for a subset: each section's text is kept in "
        "benchmarks/results/constrained/sections/ and this file is assembled from all of them, "
        "so a partial run replaces only its sections). Single runs: `ngsgel run constrained "
        "[--preset fast|paper] [--set c_ion=...] --no-vtk`; the diagram: `ngsgel "
        "phase-diagram [--out DIR]` (default preset fast, 2 workers, early stop).")
    out("- Paper preset (the defaults): 60 cells graded 200, absolute time-error control "
        "(rtol 1e-6, atol_u = 1e-4 |u∞|, atol_mu = 1e-2 kT), Newton tolerance 1e-7, no "
        "output times in 1D (§1). The ≤ 1 s target is not met: the cheapest settings within "
        "0.5 % with margin cost ~1.4–1.6 s; ~9 ms per step, 2.3 Newton iterations per step, "
        "each dominated by AssembleLinearization (~30 µs per 1D element).")
    out("- Relative time-error control (rtol × the state change since the jump) puts the "
        "error where the state change is large and the error accumulates: the late shrinkage "
        "1e3 < t < 1e4 (§1: 0.6 % at rtol 1e-3, of which ~0.48 % time error).")
    out("- Proposed outside the scene (not made): (1) `Simulation(..., diagnostics=False)` "
        "skipping `standard_values()` and `boundary_inflow()` per accepted step (the scene "
        "needs t and u_top only; measured saving in §1); (2) move `structured_column` "
        "(hexahedral column on given Z nodes) into `geometries` with the names of "
        "`geometries.column` (left/right = X walls, front/back = Y walls; "
        "`MakeStructured3DMesh` calls the X walls back/front); (3) the first-step response "
        "of an unresolved boundary layer (§1b, §5b) is O(h_top) — a lumped (nodal-quadrature) "
        "storage term is the usual cure and worth a test in forms.py.")
    out()


def _section_path(name):
    return RES / "sections" / f"{name}.md"


SECTIONS = {"notes": section_notes, "preset": section_preset, "space": section_space,
            "equilibrium": section_equilibrium, "convergence": section_convergence,
            "reference": section_reference, "phase": section_phase, "threed": section_threed,
            "tets": section_tets}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default=",".join(ORDER))
    ap.add_argument("--quick", action="store_true", help="a few cases of each")
    ap.add_argument("--smoke", action="store_true", help="--quick with every run shrunk to a "
                    "few cells and t <= 1: the code paths only, into a temporary folder")
    ap.add_argument("--out", help="folder of constrained.md and results/constrained/ "
                    "(default: benchmarks/; with --smoke a temporary folder)")
    args = ap.parse_args()
    global OUT, RES, SMOKE, REPEAT
    if args.smoke:
        SMOKE, REPEAT, args.quick = True, 1, True
    if args.out or args.smoke:
        OUT = pathlib.Path(args.out or tempfile.mkdtemp(prefix="constrained_smoke_"))
        RES = OUT / "results" / "constrained"
    import ngsolve
    t0 = time.perf_counter()
    os.makedirs(RES / "sections", exist_ok=True)
    for name in [n for n in args.sections.split(",") if n]:   # "": only reassemble the file
        s0, l0 = time.perf_counter(), len(LINES)
        load = os.getloadavg()[0]
        SECTIONS[name](args.quick)
        out(f"(section {name}: {time.perf_counter() - s0:.0f} s wall, load average at its "
            f"start {load:.1f}{', --smoke' if SMOKE else ', --quick' if args.quick else ''}; "
            f"{time.strftime('%Y-%m-%d %H:%M')})")
        out()
        _section_path(name).write_text("\n".join(LINES[l0:]) + "\n")
    head = ["# Benchmark 3: 1D constrained swelling (issue 4)", "",
            f"Generated by `benchmarks/constrained.py` (ngsolve {ngsolve.__version__}, "
            f"{os.cpu_count()} CPUs; the machine may be shared with other jobs: CPU time is "
            "the steadier number). Table 1 gel, NaCl, λf = 2, bath c_ion → 3 c_ion at t = 0+; "
            "t in L0²/D1, u_top in L0 (free-end displacement from the initial equilibrium). "
            "Sections in the order of the issue's deliverables.", ""]
    body = [_section_path(n).read_text() for n in ORDER if _section_path(n).exists()]
    (OUT / "constrained.md").write_text("\n".join(head) + "\n" + "\n".join(body))
    print(f"total {time.perf_counter() - t0:.0f} s; written {OUT / 'constrained.md'}")


if __name__ == "__main__":
    main()
