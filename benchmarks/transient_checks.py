"""Acceptance checks of issue 3 (transient solver) at higher resolution than tests/test_transient.py.

Run:  /opt/venv/bin/python benchmarks/transient_checks.py [--quick] [--smoke] [--out DIR]
Writes benchmarks/transient_checks.md (tables of what was measured) next to this file
(``--out DIR``: DIR/transient_checks.md). ``--smoke``: every check on coarse meshes, short
runs and few steps (the code paths only; the numbers mean nothing), into a temporary folder
unless ``--out`` is given.

The checks are the same as in tests/test_transient.py (whose helpers are imported), with finer
meshes, tighter tolerances and longer runs. (The fix of the predictor that these checks once
measured by a monkeypatch, "with proposed fix", has landed in the stepper.)
"""
import argparse
import math
import pathlib
import sys
import tempfile
import time

import numpy as np

from _report import LINES, out, table, e   # noqa: E402  (benchmarks/ is on sys.path)
import ngsolve as ng

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import ngsgel as g                                              # noqa: E402
from ngsgel.equilibrium import solve_equilibrium                # noqa: E402
from ngsgel.geometries import interval, quarter_disk            # noqa: E402
from ngsgel.kinematics import Confined1D                        # noqa: E402
from ngsgel.observers import Observer                           # noqa: E402
from ngsgel.protocol import Protocol                            # noqa: E402
from ngsgel.reference import analytic                           # noqa: E402
from ngsgel.simulation import Simulation, SimulationError       # noqa: E402
import test_transient as tt                                     # noqa: E402

LF = tt.LF
SMOKE = False       # --smoke: coarse meshes, short runs (see span, column, disk)


def span(t_end):
    """The end time of a run (at most 1 with --smoke)."""
    return min(t_end, 1.0) if SMOKE else t_end


def column(n=20, grading=100.0):
    """The column of n cells (at most 10 with --smoke)."""
    return interval(1.0, min(n, 10) if SMOKE else n, grading)


def disk(maxh=0.3, boundary_maxh=0.15):
    """The quarter disk (coarse with --smoke)."""
    if SMOKE:
        maxh, boundary_maxh = max(maxh, 0.5), max(boundary_maxh, 0.4)
    return quarter_disk(1.0, maxh=maxh, boundary_maxh=boundary_maxh)


def disk_fine():
    return disk(0.2, 0.05)


def column_fine():
    return column(60, 1000.0)


# ---------------------------------------------------------------------------------------
class Deviation(Observer):
    """Largest departure of the state from the one at the start: per block (gauge-free), and
    raw in the ion potentials from the bath's values."""
    key = "deviation"

    def __init__(self):
        self.max = {"u": 0.0, "mu1": 0.0, "ion": 0.0, "raw": 0.0}

    def start(self, sim, resumed=False):
        self.x0 = sim.forms.gf.vec.CreateVector()
        self.x0.data = sim.forms.gf.vec
        self.mu_bar = sim.bath_mu_at(0.0)        # the bath after the change at t = 0

    def accepted(self, sim):
        p, dev, mu_bar = sim.forms, self.max, self.mu_bar
        d = self.x0.CreateVector()
        d.data = p.gf.vec - self.x0
        norms = p.block_norms(d)
        dev["u"] = max(dev["u"], norms[0])
        dev["mu1"] = max(dev["mu1"], norms[1])
        dev["ion"] = max([dev["ion"]] + norms[2:])
        v = p.gf.vec.FV().NumPy()
        for k in range(1, p.n_mu):
            r = p.X.Range(1 + k)
            dev["raw"] = max(dev["raw"], float(np.abs(v[r.start:r.stop] - mu_bar[k]).max()))


def check_stay_put():
    out("## 1. Started at equilibrium: stays put (bath 200 mM → 200 mM, t = 0 … 1e6)")
    out()
    rows = []
    for case in ("1d", "plane_strain"):
        model = tt.ionic_model()
        if case == "1d":
            mesh, kin, bcs = column_fine(), Confined1D(LF), tt.BCS_1D
        else:
            mesh, kin, bcs = disk_fine(), "plane_strain", tt.BCS_DISK
        dev = Deviation()
        sim = Simulation(mesh, model, kin, bcs,
                         Protocol.step(g.salt_bath(200), g.salt_bath(200)), dt0=1e-8,
                         observers=[dev])
        sim.run(span(1e6))
        d = dev.max
        rows.append([case, len(sim.rows) - 1, e(d["u"]), e(d["mu1"]), e(d["ion"]),
                     e(d["raw"])])
    table(["case", "steps", "max‖u−u0‖∞", "max|μ1−μ̄1|", "max|μ_ion−μ̄| gauge-free",
           "max|μ_ion−μ̄| raw"], rows)
    out("Meshes: column 60 cells graded 1000; quarter disk maxh 0.2 / 0.05 on the arc. "
        "The predictor keeps the fixed displacement dofs (before the fix it extrapolated "
        "them and translated the body by up to 2.8e-4). The raw ion deviation lies in the "
        "electric gauge direction μ_m += z_m δ (first steps at Δt ≈ 1e-8): it moves no concentration.")
    out()


# ---------------------------------------------------------------------------------------
def check_conservation():
    out("## 2. Conservation")
    out()
    rows = []
    for case, t_end in (("1d", 1e5), ("plane_strain", 100.0), ("axisymmetric", 100.0)):
        model = tt.ionic_model()
        t_end = span(t_end)
        if case == "1d":
            sim = Simulation(column_fine(), model, Confined1D(LF), tt.BCS_1D,
                             Protocol.step(g.salt_bath(200), g.salt_bath(600)), dt0=1e-8)
            jump = "200→600 mM"
        else:
            sim = Simulation(disk_fine(), model, case, tt.BCS_DISK,
                             Protocol.step(g.salt_bath(200), g.salt_bath(250)), dt0=1e-6)
            jump = "200→250 mM"
        bal = tt.DiscreteBalance(sim)
        sim.run(t_end)
        cols = tt.conservation_from_columns(sim)
        rel_change, _ = bal.errors()
        names = ["solvent"] + list(model.names)
        rows.append([f"{case}, {jump}, t ≤ {t_end:g}", len(sim.rows) - 1,
                     ", ".join(f"{n} {e(cols[n])}" for n in names),
                     ", ".join(f"{n} {e(v)}" for n, v in zip(names, rel_change))])
    table(["permeable run", "steps", "series columns: max|ΔA − inflow| / max|ΔA|",
           "discrete balance (form quadrature, full reaction)"], rows)

    rows = []
    for case in ("1d", "plane_strain", "axisymmetric"):
        s2, A, moved = tt._closed_box(case, tt.neutral_model(), tt.neutral_baths(50.0),
                                      t_end=span(100.0))
        Acol = s2.series("amount_solvent")
        rows.append([f"neutral gel, {case}", e(moved),
                     e(np.abs(Acol - Acol[0]).max() / abs(Acol[0])),
                     e((np.abs(A - A[0]).max(axis=0) / np.abs(A[0])).max())])
    for case in ("1d", "plane_strain"):
        s2, A, moved = tt._closed_box(case, tt.ionic_model(),
                                      (g.salt_bath(200), g.salt_bath(250)), t_end=span(100.0))
        Acol = np.array([s2.series(f"amount_{n}") for n in ["solvent", "Na", "Cl"]]).T
        rows.append([f"Table 1 gel + NaCl, {case}", e(moved),
                     e((np.abs(Acol - Acol[0]).max(axis=0) / np.abs(Acol[0])).max()),
                     e((np.abs(A - A[0]).max(axis=0) / np.abs(A[0])).max())])
    table(["closed box (state handed over after t = 0.01 permeable)", "max Δu",
           "series amount_: max rel. drift", "form quadrature: max rel. drift"], rows)
    out("The series columns (`amount_`, and `inflow_` = flux rows plus the change of the amount "
        "carried by the boundary hat functions, all in the weak form's own quadrature) agree "
        "with the discrete balance evaluated with the form itself, to round-off.")
    out()


# ---------------------------------------------------------------------------------------
def check_dissipation():
    out("## 3. Grand potential (free energy − bath work) per accepted step")
    out()
    rows = []
    for case in ("1d", "plane_strain", "axisymmetric"):
        for order in (1, 2):
            for rtol in ((1e-3, 1e-4) if not SMOKE else (1e-3,)):
                model = tt.ionic_model()
                if case == "1d":
                    sim = Simulation(column_fine(), model, Confined1D(LF), tt.BCS_1D,
                                     Protocol.step(g.salt_bath(200), g.salt_bath(600)),
                                     dt0=1e-8, rtol=rtol, max_order=order)
                else:
                    sim = Simulation(disk_fine(), model, case, tt.BCS_DISK,
                                     Protocol.step(g.salt_bath(200), g.salt_bath(250)),
                                     dt0=1e-6, rtol=rtol, max_order=order)
                sim.run(span(1e5))
                G = sim.series("grand_potential")
                dG = np.diff(G)
                rise = dG.max() / np.abs(G).max()
                n_rise = int(np.sum(dG > 1e-12 * np.abs(G).max()))
                rows.append([case, "BE" if order == 1 else "BDF2", f"{rtol:g}", len(G) - 1,
                             f"{G[0] - G[-1]:.5g}", e(rise), n_rise])
    table(["case", "scheme", "rtol", "steps", "G(0) − G(end)", "max rise / max|G|",
           "rises > 1e-12|G|"], rows)
    out("BE never increases G. BDF2 is not energy-diminishing: at rtol 1e-3 it may step over "
        "the equilibrium at the large late steps (within its tolerance), and G then rises once "
        "by a few 1e-12 |G|; at rtol 1e-4 the rises stay at round-off.")
    out()


# ---------------------------------------------------------------------------------------
def check_long_time():
    out("## 4. Long-time limit vs solve_equilibrium (t = 1e6)")
    out()
    rows = []
    model = tt.ionic_model()
    b0, b1 = g.salt_bath(200), g.salt_bath(600)
    sim = Simulation(column_fine(), model, Confined1D(LF), tt.BCS_1D, Protocol.step(b0, b1),
                     probes={"u_top": tt.u_top}, dt0=1e-8)
    sim.run(span(1e6))
    e0 = solve_equilibrium(model, b0, Confined1D(LF))
    e1 = solve_equilibrium(model, b1, Confined1D(LF))
    u = sim.series("u_top")
    p = sim.forms
    err_mu = max(float(np.abs(p.gf.components[1 + k].vec.FV().NumPy() - e1.mu[k]).max())
                 for k in range(p.n_mu))
    rows.append(["1d, 200→600 mM",
                 f"u_top − (λz∞ − 1) = {e(u[-1] - (e1.free_stretch - 1))} "
                 f"(/ change: {e((u[-1] - (e1.free_stretch - 1)) / (e1.free_stretch - e0.free_stretch))})",
                 e(sim.series('volume')[-1] / e1.J - 1), e(err_mu)])
    for case in ("plane_strain", "axisymmetric"):
        b0, b1 = g.salt_bath(200), g.salt_bath(250)
        mesh = disk_fine()
        sim = Simulation(mesh, model, case, tt.BCS_DISK, Protocol.step(b0, b1), dt0=1e-6)
        sim.run(span(1e6))
        e1 = solve_equilibrium(model, b1, case)
        p = sim.forms
        dry = ng.Integrate(p.w, mesh)
        err_mu = max(float(np.abs(p.gf.components[1 + k].vec.FV().NumPy() - e1.mu[k]).max())
                     for k in range(p.n_mu))
        rows.append([f"{case}, 200→250 mM", "–",
                     e(sim.series('volume')[-1] / (e1.J * dry) - 1), e(err_mu)])
    table(["case", "displacement", "V_end / (J∞ V_dry) − 1", "max|μ − μ̄∞|"], rows)


# ---------------------------------------------------------------------------------------
def _slope_str(ns, err):
    return f"{tt.slopes(ns, err):.2f}"


def check_convergence(quick):
    out("## 5. Measured convergence")
    out()
    out("### Δt at fixed mesh (fixed steps from the state at t1, reached adaptively with "
        "rtol 1e-6; errors in max norm against BDF2 with 1024 steps)")
    out()
    rows = []
    cases = [
        ("neutral column, 20 cells (grading 10), IS 0 → 20 mM", tt.neutral_model(),
         tt.neutral_baths(20.0), lambda: column(20, 10.0), Confined1D(LF), tt.BCS_1D,
         5.0, 80.0),
        ("Table 1 column, 20 cells (grading 100), 200 → 600 mM", tt.ionic_model(),
         (g.salt_bath(200), g.salt_bath(600)), lambda: column(20, 100.0), Confined1D(LF),
         tt.BCS_1D, 1.0, 101.0),
        ("Table 1 disk, plane strain, maxh 0.3/0.15, 200 → 250 mM", tt.ionic_model(),
         (g.salt_bath(200), g.salt_bath(250)), lambda: disk(), "plane_strain", tt.BCS_DISK,
         0.1, 10.1),
    ]
    Ns, n_ref = ([4, 8, 16, 32, 64], 1024) if not SMOKE else ([2, 4], 8)
    for label, model, baths, mesh, kin, bcs, t1, T in cases:
        mesh = mesh()               # one mesh: the runs hand their states over

        def make(protocol, **kw):
            return Simulation(mesh, model, kin, bcs, protocol, rtol=1e-6, atol_u=1e-10,
                              atol_mu=1e-10, dt0=1e-8, newton_tol=1e-12, **kw)
        errs = tt.time_convergence(make, baths, t1, T, Ns, n_ref)
        names = ["u", "mu_solvent"] + [f"mu_{n}" for n in model.names]
        for order, err in errs.items():
            rows.append([label, f"[{t1:g}, {T:g}]", "BE" if order == 1 else "BDF2"]
                        + [" ".join(e(v, 1) for v in err[:, 0])]
                        + [", ".join(f"{n} {_slope_str(Ns, err[:, k])}"
                                     for k, n in enumerate(names))])
    table(["problem", "interval", "scheme", "error u (N = 4 … 64)", "slopes (fit over N)"], rows)

    out("### h at small Δt (uniform columns, identical fixed Δt on every mesh so the time "
        "error cancels; L2 norms from 6-point Gauss on 256 cells, reference 1024 cells)")
    out()
    rows = []
    specs = [("neutral column, IS 0 → 20 mM, T = 30, Δt = 0.3", tt.neutral_model(),
              tt.neutral_baths(20.0), 30.0, 100, [4, 8, 16, 32, 64, 128]),
             ("Table 1 column, 200 → 600 mM, T = 100, Δt = 1", tt.ionic_model(),
              (g.salt_bath(200), g.salt_bath(600)), 100.0, 100,
              [8, 16, 32, 64, 128] if not quick else [8, 16, 32])]
    n_ref = 1024 if not quick else 256
    if SMOKE:
        specs = [(label, model, baths, T, 4, [4, 8]) for label, model, baths, T, N, ns in specs]
        n_ref = 16
    for label, model, baths, T, N, ns in specs:
        err = tt.space_convergence(model, baths, T, N, ns, n_ref)
        names = ["u", "mu_solvent"] + [f"mu_{n}" for n in model.names] + ["u_top"]
        rows.append([label, " ".join(str(n) for n in ns),
                     "; ".join(f"{n} " + " ".join(e(v, 1) for v in err[:, k])
                               for k, n in enumerate(names)),
                     ", ".join(f"{n} {_slope_str(ns, err[:, k])}" for k, n in enumerate(names)),
                     ", ".join(f"{n} {np.log2(err[-2, k] / err[-1, k]):.2f}"
                               for k, n in enumerate(names))])
    table(["problem", "cells", "errors", "slope (fit)", "slope (last pair)"], rows)
    out("u is P2 and μ_k P1, yet u converges like h² in L2: in the column the stretch is "
        "slaved to μ1 by σ_zz = 0, so u' inherits the O(h²) error of μ1 and u = ∫u' adds no "
        "cancellation. The ionic column is pre-asymptotic on the coarse meshes (the ion "
        "boundary layer); the last pair shows the rate.")
    out()


# ---------------------------------------------------------------------------------------
def check_neutral(quick):
    out("## 6. Neutral gel vs linear analytic solutions (derivations: ngsgel/reference/analytic.py)")
    out()
    model = tt.neutral_model()
    rows = []
    for c in ((0.5, 1.0, 2.0, 5.0) if not SMOKE else (5.0,)):
        b0, b1 = tt.neutral_baths(c)
        sim = Simulation(column(80, 1000.0), model, Confined1D(LF), tt.BCS_1D,
                         Protocol.step(b0, b1), probes={"u_top": tt.u_top},
                         rtol=1e-5 if not SMOKE else 1e-2, atol_u=1e-10, atol_mu=1e-10,
                         dt0=1e-8)
        e0 = solve_equilibrium(model, b0, Confined1D(LF))
        e1 = solve_equilibrium(model, b1, Confined1D(LF))
        D = analytic.confined_diffusivity(model, e1.free_stretch, LF)
        sim.run(5.0 / D)
        t = sim.series("t")
        u = sim.series("u_top") - sim.series("u_top")[0]
        ua = analytic.confined_displacement(t, model, e0.free_stretch, e1.free_stretch, LF)
        change = e1.free_stretch - e0.free_stretch
        err = np.abs(u - ua) / abs(change)
        rows.append([f"{c:g}", f"{D:.6g}", f"{change:.4e}", e(err.max()),
                     f"{t[err.argmax()] * D:.3g}", len(t) - 1])
    table(["IS [mM]", "D_eff (dry coords, at final state)", "λz∞ − λz0",
           "max_t |u − u_lin| / |λz∞ − λz0|", "at D_eff t", "steps"], rows)
    out("Gel NΩ = 0.01, χ = 0.4, C_f = 0, λf = 2, column 80 cells graded 1000, rtol 1e-5. "
        "The deviation is the linearisation error: it scales with the amplitude.")
    out()

    b0, b1 = tt.neutral_baths(5.0)
    e1 = solve_equilibrium(model, b1, "axisymmetric")
    sp = analytic.sphere_poroelastic(model, e1.J)
    out(f"Free sphere (axisymmetric quarter disk), IS 0 → 5 mM: J∞ = {e1.J:.5f}, λ = {sp.lam:.5f}, "
        f"G = {sp.G:.5g}, K = {sp.K:.5g}, M = {sp.M:.5g}, drained ν = {sp.nu:.4f}, "
        f"η = 4G/M = {sp.eta:.5f}, D = kM = {sp.D:.6g}; roots of β² sin β = η(sin β − β cos β): "
        f"{', '.join(f'{b:.6f}' for b in analytic.sphere_eigenvalues(sp.eta, 3))} "
        f"(Tanaka–Fillmore: π, 2π, 3π).")
    out()
    rows = []
    hs = [(0.4, 0.2, 2), (0.2, 0.1, 2), (0.1, 0.05, 2), (0.2, 0.1, None)]
    if quick:
        hs = [(0.4, 0.2, 2), (0.2, 0.1, 2)]
    tau = sp.tau_exact
    rtol, dt_max = 1e-5, tau / 100
    if SMOKE:
        hs, rtol, dt_max = [(0.5, 0.4, 2)], 1e-2, tau / 4
    for maxh, bh, intorder in hs:
        mesh = quarter_disk(1.0, maxh=maxh, boundary_maxh=bh)
        sim = Simulation(mesh, model, "axisymmetric",
                         {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"},
                         Protocol.step(b0, b1), rtol=rtol, atol_u=1e-10, atol_mu=1e-10,
                         dt0=1e-6, dt_max=dt_max, intorder=intorder)
        t0 = time.perf_counter()
        sim.run(8 * tau)
        wall = time.perf_counter() - t0
        t, V = sim.series("t"), sim.series("volume")
        dev = V - e1.J * ng.Integrate(sim.forms.w, mesh)
        sel = (t > 3 * tau) & (t <= 8 * tau)
        rate = -np.polyfit(t[sel], np.log(np.abs(dev[sel])), 1)[0]
        rows.append([f"{maxh:g} / {bh:g}, intorder {intorder}", mesh.ne, len(t) - 1, f"{rate:.6g}",
                     f"{rate / sp.rate_exact - 1:+.3%}", f"{rate / sp.rate_tf - 1:+.2%}",
                     f"{wall:.1f}"])
    table(["maxh / arc, quadrature", "elements", "steps", "FEM decay rate of V − V∞ (fit 3τ … 8τ)",
           f"vs exact β1²D/a² = {sp.rate_exact:.6g}", f"vs Tanaka–Fillmore π²D/a² = {sp.rate_tf:.6g}",
           "wall [s]"], rows)
    out(f"Time constants: exact τ = a²/(β1² D) = {sp.tau_exact:.5g}, Tanaka–Fillmore "
        f"τ_TF = a²/(π² D) = {sp.tau_tf:.5g} (D1 t / R0² units, a = λ R0); ratio "
        f"τ/τ_TF = {sp.tau_exact / sp.tau_tf:.4f}.")
    out()


# ---------------------------------------------------------------------------------------
def check_failures():
    out("## 7. No NaN; impossible steps")
    out()
    rows = []
    for mode in ("fixed_dt_newton_maxit_1", "dt_min_too_large"):
        d = tempfile.mkdtemp()
        kw = dict(fixed_dt=1.0, newton_maxit=1) if mode.startswith("fixed") else \
            dict(dt0=1e-2, dt_min=1e-2, rtol=1e-6)
        sim = Simulation(column(), tt.ionic_model(), Confined1D(LF), tt.BCS_1D,
                         Protocol.step(g.salt_bath(200), g.salt_bath(600), t=5.0), out=d, **kw)
        try:
            sim.run(20.0)
            msg = "(no error)"
        except SimulationError as err:
            msg = str(err)
        rows_csv, summary = tt._read_outputs(d)
        data = np.array(rows_csv[1:], float)
        rows.append([mode, msg.split(": ", 1)[-1], len(data), f"{data[-1, 0]:.4g}",
                     summary["status"], bool(np.all(np.isfinite(data)))])
    table(["impossible step", "message", "rows in series.csv", "last t", "summary status",
           "all finite"], rows)

    out("3× salt (200 → 600 mM) on the plane-strain quarter disk (maxh 0.3 / 0.15), t ≤ 1:")
    out()
    rows = []
    for intorder in (2, None):
        sim, bal, J_min = tt._disk_large_jump(intorder)
        nan_cols = sorted({k for r in sim.rows for k, v in r.items() if not math.isfinite(v)})
        rows.append([str(intorder), len(sim.rows) - 1, sim.summary["continuation_steps"],
                     f"{J_min:.3f}", ", ".join(nan_cols) or "none",
                     e(bal.errors()[0].max())])
    table(["intorder", "steps", "continuation sub-solves", "min J at order-8 points (t = 1)",
           "columns with NaN", "discrete conservation"], rows)
    out("With intorder 2 the first step needs the bath-value continuation and the converged "
        "state is inverted between the form's 3 quadrature points per triangle; the full rule "
        "(intorder None, the default) needs no continuation and stays admissible.")
    out()


# ---------------------------------------------------------------------------------------
def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller h-studies")
    ap.add_argument("--smoke", action="store_true", help="coarse meshes, short runs, few "
                    "steps: the code paths only, into a temporary folder")
    ap.add_argument("--out", help="folder of transient_checks.md (default: benchmarks/; with "
                    "--smoke a temporary folder)")
    args = ap.parse_args()
    global SMOKE
    if args.smoke:
        SMOKE = args.quick = True
    folder = pathlib.Path(args.out or (tempfile.mkdtemp(prefix="transient_checks_smoke_")
                                       if args.smoke else HERE))
    t0 = time.perf_counter()
    out("# Transient solver: acceptance checks of issue 3")
    out()
    flag = " --smoke" if SMOKE else " --quick" if args.quick else ""
    out(f"Generated by `benchmarks/transient_checks.py{flag}` "
        f"(ngsolve {ng.__version__}). Dimensionless units (docs/theory.md §1): time D1 t / L0², "
        "lengths / L0 (dry), μ in kT. Ionic model: Table 1 gel, Na+/Cl−, D_ion = 0.01 D1, "
        "λf = 2 for the column. Neutral model: NΩ = 0.01, χ = 0.4, C_f = 0, no solute, bath "
        "change by an impermeable solute (IS).")
    out()
    for check in (check_stay_put, check_conservation, check_dissipation, check_long_time):
        check()
    check_convergence(args.quick)
    check_neutral(args.quick)
    check_failures()
    out(f"Total wall time {time.perf_counter() - t0:.0f} s.")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "transient_checks.md").write_text("\n".join(LINES) + "\n")
    print(f"written {folder / 'transient_checks.md'}")


if __name__ == "__main__":
    main()
