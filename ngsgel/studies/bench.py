"""Work-precision benchmarks (``ngsgel bench``): run time against error for every scene.

For each scene a ladder of settings (time tolerance × mesh size, and the discretisation
choices that matter) is run and timed, and the error of its probe curve is measured against
a reference:

* ``constrained``: u_top(t), error = max_t |u_top − u_ref| / |u∞|; ladders: implicit and
  lagged mobilities, and the scipy method-of-lines solver (:func:`solve_confined1d`,
  cells × rtol);
* ``axon``: stretch(t), error = max_t |λ − λ_ref| / λ_ref (the scene's fd_fem_max_rel_diff);
  ladders: 1D radial FEM, 2D quarter disk, and the scipy radial solver (:func:`solve_radial`);
* ``cylinder``: V/V_dry(t) over 24 h at 0.2 M + 1 h back at 0.05 M, error = max_t
  |V − V_ref| / V_ref; axisymmetric only (3D: benchmarks/cylinder_3d.md);
* ``beam``: the extrema of u2/W (parabola-refined), error = max(|Δu2_min|, |Δu2_max|) /
  max(|u2_min|, |u2_max|) of the reference; plane strain only.

The reference of a ladder is its last (finest) point; for constrained and axon the finest
scipy run is the independent reference (column ``error_ref``), and that is the error plotted.
Curves are compared on fixed common times (log-spaced from the first step on, 40 per
decade, plus the cylinder's second segment); an FEM curve is interpolated there by PCHIP in
log t (linear t for the cylinder) from its accepted steps and held at its last value after
it stopped at equilibrium; the scipy solvers give dense output at those times.

Work = CPU time of the process (``time.process_time``; the machine may be shared, so wall
time is also reported): after a cold run (excluded), the median of 3 warm runs for runs
under 2 s, one warm run otherwise. Every run uses one OpenBLAS thread (:mod:`ngsgel._blas`).
"""
import csv
import os
import platform
import statistics
import time
from dataclasses import dataclass, field

import numpy as np

from .._blas import single_blas_thread

COLUMNS = ["scene", "solver", "setting", "default", "dofs", "assembly", "steps", "rejected",
           "newton",
           "wall_s", "cpu_s", "error", "error_ref", "peak_err", "peak_t_err", "peak_err_ref",
           "peak_t_err_ref"]
FLOAT_COLUMNS = ("wall_s", "cpu_s", "error", "error_ref", "peak_err", "peak_t_err",
                 "peak_err_ref", "peak_t_err_ref")
REPEAT_BELOW_S = 2.0


@dataclass
class Case:
    """One point of a ladder: ``run()`` -> Outcome (no timing inside)."""
    solver: str            # series of the plot: "ngsgel implicit", "scipy MOL", ...
    label: str
    run: object
    default: bool = False


@dataclass
class Outcome:
    t: np.ndarray = None
    y: np.ndarray = None
    extrema: tuple = None
    peaks: dict = None         # the phenomenon: name -> (t, value), parabola-refined
    dofs: int = 0
    steps: int = 0
    rejected: int = 0
    newton: int = 0
    assembly: str = "scipy"    # "pointwise" (compiled, ngsgel.pointwise) or "NGSolve"
    wall_s: float = 0.0
    cpu_s: float = 0.0
    row: dict = field(default_factory=dict)


def timed(run, repeat_below=REPEAT_BELOW_S, repeats=3):
    """A cold run, then warm runs: ``repeats`` of them if the first warm run took less than
    ``repeat_below`` s CPU, else that one; the medians of the warm runs' wall and CPU (the
    outcome of the cold run). Every case is timed warm: the cold run pays a mesh's one-time
    costs (the forms, the points' basis values), and a case timed cold only where its
    first run crossed ``repeat_below`` (the finest points: 2.3 s warm, 3.0-3.3 s cold at
    480 cells) had its ratio to the scipy solver jump between benches."""
    first = run()
    walls, cpus = [], []
    for k in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        run()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
        if k == 0 and cpus[0] >= repeat_below:
            break
    first.wall_s, first.cpu_s = statistics.median(walls), statistics.median(cpus)
    return first


def _from_sim(sim, t, y):
    st = sim.stats
    return Outcome(t=np.asarray(t, float), y=np.asarray(y, float), dofs=sim.forms.ndof,
                   steps=st.accepted, rejected=st.rejected_error + st.rejected_newton,
                   newton=st.newton_iterations,
                   assembly="NGSolve" if sim.forms.pointwise_skipped else "pointwise")


def _from_scipy(res, y):
    st = res.stats
    nb = res.state.shape[1] if res.state is not None else 0
    return Outcome(t=np.asarray(res.t, float), y=np.asarray(y, float),
                   dofs=len(res.nodes[1:]) * nb, steps=st.steps,
                   rejected=st.rejected_error + st.rejected_newton, newton=st.newton_iterations)


def log_times(t_first, t_last, per_decade=40):
    n = int(np.ceil(per_decade * np.log10(t_last / t_first))) + 1
    return np.logspace(np.log10(t_first), np.log10(t_last), n)


def resample(t, y, times, log=True):
    """The curve (t, y) of accepted steps at ``times``: PCHIP (in log t when ``log``), the
    last value after the curve's end, the first positive-time value before its start."""
    from scipy.interpolate import PchipInterpolator
    t, y = np.asarray(t, float), np.asarray(y, float)
    keep = t > 0 if log else np.ones(len(t), bool)
    t, y = t[keep], y[keep]
    t, i = np.unique(t, return_index=True)
    y = y[i]
    x, xq = (np.log(t), np.log(times)) if log else (t, np.asarray(times, float))
    if len(t) < 2:
        return np.full(len(xq), y[-1])
    f = PchipInterpolator(x, y, extrapolate=False)
    v = f(np.clip(xq, x[0], x[-1]))
    return np.where(xq > x[-1], y[-1], v)


def curve_error(out, ref, times, scale, log=True):
    """max over ``times`` of |y − y_ref| / scale (scale: a number or an array)."""
    a = resample(out.t, out.y, times, log)
    b = resample(ref.t, ref.y, times, log)
    return float(np.max(np.abs(a - b) / scale))


def peak_errors(out, ref):
    """(amplitude, time) errors of the phenomenon: max over the named peaks of
    |v − v_ref| / |v_ref| and |t − t_ref| / t_ref (NaN where the scene has none)."""
    if not out.peaks or not ref.peaks:
        return np.nan, np.nan
    names = [k for k in out.peaks if k in ref.peaks]
    amp = max(abs(out.peaks[k][1] - ref.peaks[k][1]) / abs(ref.peaks[k][1]) for k in names)
    when = max(abs(out.peaks[k][0] - ref.peaks[k][0]) / ref.peaks[k][0] for k in names)
    return float(amp), float(when)


def curve_peaks(t, curves):
    """{name: extremum(t, y, kind)} of ``curves`` = {name: (y, kind)}."""
    from ..curves import extremum
    return {k: extremum(t, y, kind) for k, (y, kind) in curves.items()}


# ----------------------------------------------------------------------------------------
# ladders: one bench per scene, its runs through the scene's own ``simulate``
# ----------------------------------------------------------------------------------------
class SceneBench:
    """The ladder of one scene: ``cases`` (:class:`Case`) and ``error(out, ref)``; each
    outcome's ``peaks`` are the phenomenon the scene exists to show (``peak_err``)."""
    name, probe, log, note, phenomenon = "", "", True, "", ""
    scene_name = None          # the scene (default: name)

    def __init__(self, quick):
        from ..scenes import get
        self.scene = get(self.scene_name or self.name)
        self.cases = []

    def error(self, out, ref):  # pragma: no cover
        raise NotImplementedError


class ConstrainedBench(SceneBench):
    """200 mM → 600 mM, d = 1e-2 (the paper preset's case)."""
    name, probe, log = "constrained", "u_top", True
    note = ("u_top(t), error = max_t |u_top − u_ref| / |u∞| on 40 log-spaced times per decade "
            "from 1e-8 (the first step) to 3e4 L0²/D1")
    phenomenon = "the anomalous swelling peak max u_top (amplitude and time)"
    CASE = {}                  # the bath and ions, if not the paper preset's

    def __init__(self, quick):
        super().__init__(quick)
        self.times = log_times(1e-8, 3e4)
        self.u_inf = None       # from the scene's runs (the same case in all of them)
        # beyond the default (120 cells, the grading that Fig. 9b's late peak needs) the
        # ladder refines at grading 200: at grading 50 the error of 240 and 480 cells was
        # set by the first cell at the bath at t ≈ 2e-7 (9.2e-4 at 240 cells, whatever
        # atol_u), where grading 200 takes it 3x lower at the same cost
        fem = [(10, 50.0, 3e-3), (20, 100.0, 1e-3), (30, 100.0, 3e-4), (60, 200.0, 1e-4),
               (120, 50.0, 3e-5), (240, 200.0, 1e-5), (480, 200.0, 3e-6)]
        mol = [(50, 1e-4), (100, 1e-5), (200, 1e-6), (400, 1e-7)]
        lagged = fem[1:4]
        if quick:
            fem, mol, lagged = fem[2:5], [(50, 1e-4), (100, 1e-5)], fem[1:3]
        self.cases = [self._fem(n, g, a, "implicit") for n, g, a in fem]
        self.cases += [self._fem(n, g, a, "lagged") for n, g, a in lagged]
        self.cases += [self._mol(n, r) for n, r in mol]

    def _fem(self, n, g, a, mobility):
        over = dict(n_cells=n, grading=g, atol_u_rel=a, mobility=mobility)
        p = self.scene.resolve("paper", dict(over, figures=False, **self.CASE))
        default = all(p[k] == self.scene.resolve("paper")[k] for k in over)

        def run():
            sim, self.u_inf, _ = self.scene.simulate(p)
            t, u = sim.series("t"), sim.series("u_top")
            o = _from_sim(sim, t, u)
            o.peaks = curve_peaks(t, {"u_top max": (u, "max")})
            return o
        return Case(f"ngsgel {mobility}", f"{n} cells g {g:g}, atol_u {a:g}|u∞|", run, default)

    def _mol(self, n, rtol):
        from ..reference import solve_confined1d
        from ..inputs import table1_model, salt_bath
        p = self.scene.resolve(None, self.CASE)

        def run():
            r = solve_confined1d(table1_model(p["d"], p["cross_diffusion"]), salt_bath(p["c_ion"]),
                                 salt_bath(p["ratio"] * p["c_ion"]), p["lambda_f"], n_cells=n,
                                 rtol=rtol, t_out=self.times, t_end=float(self.times[-1]),
                                 first_step=p["dt0"])
            o = _from_scipy(r, r.u_top)
            o.peaks = curve_peaks(r.t, {"u_top max": (r.u_top, "max")})
            return o
        return Case("scipy MOL", f"{n} cells g 1e4, rtol {rtol:g}", run)

    def error(self, out, ref):
        return curve_error(out, ref, self.times, abs(self.u_inf))


class ConstrainedFig9bBench(ConstrainedBench):
    """Fig. 9b's swell-first case, 100 mM → 300 mM at d = 1e-3: the smallest anomalous peak
    of the figure (0.036 L0, late, at t ≈ 2800), the hardest to resolve."""
    name, scene_name = "constrained_fig9b", "constrained"
    note = ("Fig. 9b's case 100 → 300 mM, d = 1e-3 (the paper preset's mesh and tolerances "
            "otherwise); u_top(t), error = max_t |u_top − u_ref| / |u∞| as for constrained")
    CASE = {"c_ion": 100.0, "d": 1e-3}


class AxonBench(SceneBench):
    name, probe, log = "axon", "stretch", True
    phenomenon = "the overshoot peaks of the centre Na+ and Cl− (amplitude and time)"
    note = ("stretch(t) = r(R0)/R0, error = max_t |λ − λ_ref| / λ_ref on 40 log-spaced times "
            "per decade from 1e-6 (the first step) to 900 R0²/D1")

    def __init__(self, quick):
        super().__init__(quick)
        self.times = log_times(1e-6, 900.0)
        # atol tied to rtol (why: benchmarks/axon.md)
        radial = [(6, 5e-2), (15, 1e-2), (30, 1e-3), (60, 1e-4), (120, 1e-5)]
        disk = [("fast", {}), ("paper", dict(rtol=3e-3)), ("paper", {})]
        mol = [(50, 1e-4), (100, 1e-5), (200, 1e-6), (400, 1e-7)]
        if quick:
            radial, disk, mol = radial[:3], disk[:1], [(50, 1e-4), (100, 1e-5)]
        self.cases = [self._fem("radial", "paper", dict(n_radial=n, rtol=r, atol_u=1e-2 * r,
                                                       atol_mu=0.1 * r)) for n, r in radial]
        self.cases += [self._fem("2d", pr, over) for pr, over in disk]
        self.cases += [self._mol(n, r) for n, r in mol]

    def _fem(self, model, preset, over):
        over = dict(over, model=model, figures=False, reference=False)
        p = self.scene.resolve(preset, over)
        base = self.scene.resolve("paper", dict(model=model))
        keys = [k for k in self.scene.settings if k not in ("figures", "reference")]
        default = model == "2d" and all(p[k] == base[k] for k in keys)
        if model == "radial":
            label = f"{p['n_radial']} cells, rtol {p['rtol']:g}"
        else:
            label = (f"{preset} mesh (maxh {p['maxh']:g}, {p['layers']} layers), "
                     f"rtol {p['rtol']:g}")

        def run():
            sim = self.scene.simulate(p)
            t = sim.series("t")
            o = _from_sim(sim, t, sim.series("stretch"))
            o.peaks = curve_peaks(t, {"centre Na+ peak": (sim.series("C_Na_center"), "max"),
                                      "centre Cl- peak": (sim.series("C_Cl_center"), "max")})
            return o
        return Case(f"ngsgel {model}", label, run, default)

    def _mol(self, n, rtol):
        p = self.scene.resolve(None, dict(fd_cells=n, fd_rtol=rtol))

        def run():
            r = self.scene.reference(p, self.times)      # the scene's radial FD solver
            o = _from_scipy(r, r.stretch)
            o.peaks = curve_peaks(r.t, {"centre Na+ peak": (r.C_center_mM["Na"], "max"),
                                        "centre Cl- peak": (r.C_center_mM["Cl"], "max")})
            return o
        return Case("scipy MOL", f"{n} cells g {p['fd_grading']:g}, rtol {rtol:g}", run)

    def error(self, out, ref):
        b = resample(ref.t, ref.y, self.times)
        return curve_error(out, ref, self.times, b)


class CylinderBench(SceneBench):
    name, probe, log = "cylinder", "volume_ratio", False
    note = ("V/V_dry(t), 24 h at 0.2 M then 1 h at 0.05 M (cycles=1, hours_high=24, "
            "hours_low=1), axisymmetric; error = max_t |V − V_ref| / V_ref on 40 log-spaced "
            "times per decade in each segment (from 1e-3 h after each bath change)")
    STUDY = {"cycles": 1, "hours_high": 24.0, "hours_low": 1.0, "model": "axisymmetric"}

    def __init__(self, quick):
        super().__init__(quick)
        self.times = np.concatenate([log_times(1e-3, 24.0), 24.0 + log_times(1e-3, 1.0)])
        coarse = {"maxh": 1.2, "boundary_maxh": 0.5, "layers": 4, "layer_growth": 2.5}
        mid = {"maxh": 0.6, "boundary_maxh": 0.18, "layers": 9, "layer0": 0.003,
               "layer_growth": 1.8, "layer_max": 0.09}
        layered = {"maxh": 1.2, "boundary_maxh": 0.5}     # coarse, the default's 8 layers
        fine = self.scene.presets["fine"]
        plain = {"maxh": 1.2, "boundary_maxh": 0.5, "layers": 0}   # no boundary layers
        ladder = [("coarse, no layers", plain, 3e-2), ("coarse", coarse, 3e-2),
                  ("coarse, 8 layers", layered, 1e-2),
                  ("default", {}, 1e-2), ("mid", mid, 3e-3), ("fine preset", fine, 1e-3)]
        if quick:
            ladder = ladder[1:3] + [("default", {}, 1e-2)]
        self.cases = [self._fem(n, m, r) for n, m, r in ladder]

    def _fem(self, name, mesh, rtol):
        over = dict(mesh, **self.STUDY, rtol=rtol)
        p = self.scene.resolve("paper", over)
        default = name == "default" and rtol == self.scene.settings["rtol"].default

        def run():      # with the Fig. 6 snapshots: steps land on their times, as by default
            sim = self.scene.simulate(p)
            return _from_sim(sim, sim.series("t_h"), sim.series("volume_ratio"))
        return Case("ngsgel axisymmetric", f"{name} mesh, rtol {rtol:g}", run, default)

    def error(self, out, ref):
        b = resample(ref.t, ref.y, self.times, log=False)
        return curve_error(out, ref, self.times, b, log=False)


class BeamBench(SceneBench):
    name, probe, log = "beam", "u2_over_W", True
    phenomenon = "the extrema of u2/W (amplitude and time)"
    note = ("extrema of u2/W (parabola-refined, curves.extremum), error = max(|Δu2_min|, "
            "|Δu2_max|) / max(|u2_min|, |u2_max|) of the reference; plane strain, d = 1e-3")

    def __init__(self, quick):
        super().__init__(quick)
        # the reference finer than the default in ny (why: benchmarks/beam_d1e-2.md)
        ladder = [({"ny": 12, "grading": 1e4, "nz": 2}, 3e-3),
                  ({"ny": 16, "grading": 5000.0, "nz": 3}, 3e-3),
                  ({"ny": 20, "grading": 3000.0, "nz": 5}, 3e-3),
                  ({}, 1e-3),
                  ({"ny": 100, "grading": 1000.0, "nz": 5}, 3e-4),
                  ({"ny": 120, "grading": 1000.0, "nz": 5}, 3e-4)]
        if quick:
            ladder = ladder[:2] + [({"ny": 20, "grading": 3000.0, "nz": 5}, 1e-3)]
        self.cases = [self._fem(m, r) for m, r in ladder]

    def _fem(self, mesh, rtol):
        base = self.scene.resolve("paper")
        over = dict(mesh, rtol=rtol, atol_u=0.1 * rtol, atol_mu=rtol, figures=False, n_vtk=0)
        p = self.scene.resolve("paper", over)
        default = all(p[k] == base[k] for k in ("ny", "grading", "nz", "rtol", "atol_u",
                                                  "atol_mu"))

        def run():
            sim = self.scene.simulate(p)
            t, u = sim.series("t"), sim.series("u2_over_W")
            o = _from_sim(sim, t, u)
            o.peaks = curve_peaks(t, {"u2 min": (u, "min"), "u2 max": (u, "max")})
            o.extrema = (o.peaks["u2 min"][1], o.peaks["u2 max"][1])
            return o
        label = f"ny {p['ny']} g {p['grading']:g} nz {p['nz']}, rtol {rtol:g}"
        return Case("ngsgel plane strain", label, run, default)

    def error(self, out, ref):
        d = max(abs(a - b) for a, b in zip(out.extrema, ref.extrema))
        return float(d / max(abs(v) for v in ref.extrema))


BENCHES = {"constrained": ConstrainedBench, "constrained_fig9b": ConstrainedFig9bBench,
           "axon": AxonBench, "cylinder": CylinderBench, "beam": BeamBench}


# ----------------------------------------------------------------------------------------
def interleaved(a, b):
    """The items of ``a`` and ``b`` alternating, each in its own order, spread evenly where
    one list is longer (a run of FEM cases between two scipy cases, or the reverse)."""
    if len(a) < len(b):
        a, b = b, a
    out, taken = [], 0
    for k, item in enumerate(a):
        out.append(item)
        due = (k + 1) * len(b) // len(a)        # of b, this many by the end of a[k]
        out += b[taken:due]
        taken = due
    return out


def run_scene(name, quick=False, quiet=True, repeats=3):
    """Run one scene's ladder; returns (rows, bench) with the errors filled in."""
    if name not in BENCHES:
        raise ValueError(f"bench: unknown scene '{name}'; scenes are {sorted(BENCHES)}")
    from ..parallel import map_runs
    bench = BENCHES[name](quick)

    def run_case(i):
        case = bench.cases[i]
        with single_blas_thread():
            o = timed(case.run, repeats=repeats)
        if not quiet:
            print(f"  {name}: {case.solver:22s} {case.label:42s} cpu {o.cpu_s:7.2f} s  "
                  f"wall {o.wall_s:7.2f} s  steps {o.steps}", flush=True)
        return o
    fem = [i for i, c in enumerate(bench.cases) if not c.solver.startswith("scipy")]
    mol = [i for i, c in enumerate(bench.cases) if c.solver.startswith("scipy")]
    # under mpirun the cases spread over the ranks (each rank runs whole cases, one thread:
    # its timings are its own core's), else one after another in this process; FEM and scipy
    # cases alternate, so that a drift of the machine's speed (seen here: 1.5-2x within an
    # hour) falls on both ladders alike
    order = interleaved(fem, mol)
    outs = [None] * len(bench.cases)
    for i, o in zip(order, map_runs(run_case, order)):
        outs[i] = o
    # the reference: the last (finest) case of the first FEM ladder
    main = [i for i in fem if bench.cases[i].solver == bench.cases[fem[0]].solver]
    finest = outs[main[-1]]
    independent = outs[mol[-1]] if mol else None
    rows = []
    for case, o in zip(bench.cases, outs):
        pe, pt = (np.nan, np.nan) if o is finest else peak_errors(o, finest)
        pe_ref, pt_ref = (np.nan, np.nan) if independent is None or o is independent \
            else peak_errors(o, independent)
        row = {"scene": name, "solver": case.solver, "setting": case.label,
               "peak_err": pe, "peak_t_err": pt, "peak_err_ref": pe_ref,
               "peak_t_err_ref": pt_ref,
               "default": case.default, "dofs": o.dofs, "assembly": o.assembly,
               "steps": o.steps, "rejected": o.rejected,
               "newton": o.newton, "wall_s": o.wall_s, "cpu_s": o.cpu_s,
               "error": np.nan if o is finest else bench.error(o, finest),
               "error_ref": (np.nan if independent is None or o is independent
                             else bench.error(o, independent))}
        rows.append(row)
    bench.outcomes = outs
    return rows, bench


def has_ref(row):
    return row["scene"] in ("constrained", "constrained_fig9b", "axon")


def error_of(row):
    return row["error_ref"] if has_ref(row) else row["error"]


def monotone(rows):
    """Per solver: (monotone?, decades of error spanned) of the points sorted by CPU time
    (points without an error, i.e. the references, left out)."""
    res = {}
    for s in dict.fromkeys(r["solver"] for r in rows):
        pts = sorted((r["cpu_s"], error_of(r)) for r in rows
                     if r["solver"] == s and np.isfinite(error_of(r)))
        if len(pts) < 2:
            res[s] = (None, 0.0)
            continue
        e = [p[1] for p in pts]
        res[s] = (all(b < a for a, b in zip(e, e[1:])), float(np.log10(max(e) / min(e))))
    return res


def plot(rows, bench, path):
    from ..plotting import plt
    fig, ax = plt.subplots(figsize=(6.2, 4.4))
    for j, s in enumerate(dict.fromkeys(r["solver"] for r in rows)):
        pts = sorted((r["cpu_s"], error_of(r), r["default"]) for r in rows
                     if r["solver"] == s and np.isfinite(error_of(r)) and error_of(r) > 0)
        if not pts:
            continue
        x, y, d = zip(*pts)
        ax.loglog(x, y, "o-", color=f"C{j}", label=s, ms=5)
        for xi, yi, di in pts:
            if di:
                ax.loglog([xi], [yi], "*", color="k", ms=14, mfc="gold", zorder=5,
                          label="default preset")
    ref = "the finest scipy run" if has_ref(rows[0]) else "the finest run"
    ax.set_xlabel("CPU time per run [s] (time.process_time)")
    ax.set_ylabel(f"error of {bench.probe} vs {ref}")
    ax.set_title(f"{bench.name}: work-precision", fontsize=10)
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(rows, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k])
                        for k in COLUMNS})


def read_csv(path):
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            for k in ("dofs", "steps", "rejected", "newton"):
                r[k] = int(r[k])
            for k in FLOAT_COLUMNS:          # a file of an older bench lacks some
                r[k] = float(r[k]) if r.get(k, "") not in ("", "nan") else np.nan
            r["default"] = r["default"] == "True"
            rows.append(r)
    return rows


# ----------------------------------------------------------------------------------------
# profile of a default run
# ----------------------------------------------------------------------------------------
#: the parts of a run that the profile reports: the cumulative time of ngsgel's own calls,
#: whichever assembly (NGSolve's or ngsgel.pointwise) and factorisation (UMFPACK, banded LU,
#: Krylov) serve them underneath; their calls do not nest in one another
PROFILE_GROUPS = (("matrix", ("forms", "GelForms.linearization")),
                  ("factorisation", ("solvers", "factor")),
                  ("solves", ("solvers", "DirectSolver.solve"), ("solvers", "KrylovSolver.solve")),
                  ("residual", ("forms", "GelForms.residual")),
                  ("history load", ("forms", "GelForms._assemble_history")),
                  ("diagnostics", ("forms", "GelForms.diagnostics")))
PROFILE_CASES = {"constrained": ("constrained", {}, "paper preset (the default run)"),
                 "axon": ("axon", {}, "paper preset (the default run)"),
                 "cylinder": ("cylinder", {}, "paper preset (the default run: 2 cycles, 96 h)"),
                 "beam": ("beam", {}, "paper preset (the default run, plane strain, one "
                                      "simulation)")}


def profile_default(name):
    """cProfile of a scene's default run (``simulate`` only, no output): fractions of the
    profiled time in the parts of :data:`PROFILE_GROUPS` (Newton's matrix, factorisations,
    solves, residuals, history loads, diagnostics) and everything else (the stepper, norms,
    probes: Python), plus Newton iterations per step and the rejected-step fraction."""
    import cProfile
    import pstats
    from ..scenes import get
    scene_name, over, what = PROFILE_CASES[name]
    scene = get(scene_name)
    p = scene.resolve(None, over)
    if "figures" in p:
        p["figures"] = False
    prof = cProfile.Profile()
    with single_blas_thread():
        w, c = time.perf_counter(), time.process_time()
        scene.simulate(p)                                   # the time without the profiler
        plain = {"unprofiled_wall_s": time.perf_counter() - w,
                 "unprofiled_cpu_s": time.process_time() - c}
        w, c = time.perf_counter(), time.process_time()
        prof.enable()
        r = scene.simulate(p)
        prof.disable()
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    sim = r[0] if isinstance(r, tuple) else r
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values())     # tottime: every second counted once
    groups = _groups(st)
    other = total - sum(groups.values())
    s = sim.stats
    tried = s.accepted + s.rejected_error + s.rejected_newton
    return {"scene": name, "run": what, "wall_s": wall, "cpu_s": cpu, **plain,
            "profiled_s": total,
            **{_frac_key(g): v / total for g, v in groups.items()},
            "frac_other": other / total, "frac_kernels": sum(groups.values()) / total,
            "steps": s.accepted, "newton": s.newton_iterations,
            "newton_per_step": s.newton_iterations / max(1, s.accepted),
            "rejected": s.rejected_error + s.rejected_newton,
            "rejected_fraction": (tried - s.accepted) / max(1, tried), "dofs": sim.forms.ndof,
            "top": _top(st, total)}


def _frac_key(group):
    """A profile part's key in the profile dict (and bench.json): its share of the time."""
    return "frac_" + group.replace(" ", "_")


def _groups(st):
    """Cumulative time of the calls of each of PROFILE_GROUPS, found by their module and
    qualified name (from the function objects: where each is defined)."""
    import importlib
    where = {}
    for name, *functions in PROFILE_GROUPS:
        for module, qualname in functions:
            obj = importlib.import_module(f"ngsgel.{module}")
            for part in qualname.split("."):
                obj = getattr(obj, part)
            code = obj.__code__
            where[(code.co_filename, code.co_firstlineno, code.co_name)] = name
    groups = dict.fromkeys((g[0] for g in PROFILE_GROUPS), 0.0)
    for key, v in st.stats.items():
        if key in where:
            groups[where[key]] += v[3]
    return groups


def _top(st, total, n=8):
    items = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:n]
    return [(f"{os.path.basename(k[0])}:{k[2]}" if k[0] != "~" else
             k[2].replace("<built-in method ", "").rstrip(">"), v[2] / total) for k, v in items]


# ----------------------------------------------------------------------------------------
def machine():
    import ngsolve
    return {"cores": os.cpu_count(), "ngsolve": ngsolve.__version__,
            "python": platform.python_version(), "cpu": _cpu_name(),
            "load_average": os.getloadavg()}


def _cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for ln in f:
                if ln.startswith("model name"):
                    return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def bench(names=None, out="results/bench", quick=False, profile=False, quiet=True,
          repeats=3):
    """Run the ladders of ``names`` (default: all scenes), write bench.csv, one PNG per scene
    and bench.json (machine, load, monotonicity, profiles) into ``out``; returns the rows."""
    import json
    from ..parallel import is_root, mpi_comm
    names = list(names or BENCHES)
    for n in names:
        if n not in BENCHES:
            raise ValueError(f"bench: unknown scene '{n}'; scenes are {sorted(BENCHES)}")
    root = is_root()                # under mpirun every rank runs its cases, rank 0 writes
    if root:
        os.makedirs(out, exist_ok=True)
    comm = mpi_comm()
    meta = {"machine_start": machine(), "quick": quick, "scenes": {}, "profiles": {},
            "mpi_ranks": 1 if comm is None else comm.size}
    rows = []
    t0, c0 = time.perf_counter(), time.process_time()
    for n in names:
        w = time.perf_counter()
        r, b = run_scene(n, quick, quiet or not root, repeats)   # rank 0 reports
        rows += r
        if not root:
            continue
        plot(r, b, os.path.join(out, f"{n}.png"))
        np.savez(os.path.join(out, f"{n}_curves.npz"),     # the probe curves, for re-analysis
                 **{f"{k}_{a}": getattr(o, a) for k, o in enumerate(b.outcomes)
                    for a in ("t", "y", "extrema") if getattr(o, a) is not None})
        meta["scenes"][n] = {"note": b.note, "monotone": monotone(r),
                             "wall_s": time.perf_counter() - w,
                             "reference": "finest scipy run" if has_ref(r[0]) else "finest run"}
        write_csv(rows, os.path.join(out, "bench.csv"))
    if profile:                  # every rank (the phase diagram's runs spread over them)
        for n in names:
            if n in PROFILE_CASES:
                meta["profiles"][n] = profile_default(n)
        if "constrained" in names:
            meta["phase_diagram"] = phase_timing()
            meta["main_job"] = main_job_timing(repeats)
    meta["wall_s"], meta["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    if comm is not None:
        meta["cpu_s"] = comm.allreduce(meta["cpu_s"])        # the CPU of every rank
    meta["machine_end"] = machine()
    if not root:
        return rows
    with open(os.path.join(out, "bench.json"), "w") as f:
        json.dump(meta, f, indent=2, default=float)
    if not quiet:
        print(f"bench: {len(rows)} runs in {meta['wall_s']:.0f} s wall, {meta['cpu_s']:.0f} s "
              f"CPU -> {out}/bench.csv, " + ", ".join(f"{n}.png" for n in names))
    return rows


def phase_timing():
    """Wall and CPU of the default phase diagram (``ngsgel phase-diagram``: fast preset, 2
    workers, early stop), nothing written."""
    from ..scenes.constrained import phase_diagram
    w = time.perf_counter()
    rows, summary = phase_diagram(None)
    return {"wall_s": time.perf_counter() - w, "cpu_s_runs": summary["cpu_s_runs"],
            "runs": summary["runs"], "workers": summary["workers"]}


#: the README's main job, timed as a user runs it (a fresh process, default settings)
MAIN_JOB = ("run", "constrained", "--quiet")


def main_job_timing(repeats=3, extra=()):
    """Wall time of ``ngsgel run constrained`` (with Fig. 9's companion runs) in a fresh
    process, ``repeats`` times into a temporary folder: {"walls", "median_s", "args"}."""
    import subprocess
    import sys
    import tempfile
    walls = []
    args = [sys.executable, "-m", "ngsgel", *MAIN_JOB, *extra]
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            w = time.perf_counter()
            subprocess.run(args + ["--out", os.path.join(tmp, "job")], check=True,
                           stdout=subprocess.DEVNULL)
            walls.append(time.perf_counter() - w)
    return {"walls": walls, "median_s": float(np.median(walls)),
            "args": " ".join(["ngsgel", *MAIN_JOB, *extra])}


def equal_error_ratio(rows, solver="ngsgel implicit", against="scipy MOL"):
    """[(setting, error, cpu, cpu of ``against`` at the same error, ratio)] for the points
    of ``solver`` inside the error range of ``against`` (log-log interpolation)."""
    ref = sorted((error_of(r), r["cpu_s"]) for r in rows
                 if r["solver"] == against and np.isfinite(error_of(r)))
    out = []
    if len(ref) < 2:
        return out
    le, lc = np.log([e for e, _ in ref]), np.log([c for _, c in ref])
    for r in rows:
        e = error_of(r)
        if r["solver"] == solver and np.isfinite(e) and le[0] <= np.log(e) <= le[-1]:
            c = float(np.exp(np.interp(np.log(e), le, lc)))
            out.append((r["setting"], e, r["cpu_s"], c, r["cpu_s"] / c))
    return out


#: issue 19's targets: scene -> [(what, kind, limit)]; kind "ratio" (CPU of ngsgel / scipy
#: MOL at equal error, over the solver's points in the reference's range), "wall" (the
#: default point's wall and CPU time), "run" (the default run's unprofiled time)
TARGETS = {"constrained": [("≤ 0.5× scipy MOL CPU at equal error", "ratio", 0.5)],
           "axon": [("radial ≤ 1× scipy MOL CPU at equal error", "ratio", 1.0),
                    ("2d disk ≤ 5 s", "wall", 5.0)],
           "cylinder": [("axisymmetric, two cycles ≤ 15 s", "run", 15.0)],
           "beam": [("plane strain ≤ 15 s", "wall", 15.0)]}
PEAK_TARGET = 0.01             # the phenomenon within 1 % (amplitude) at the default preset


def results_md(out, path):
    """The markdown report of the bench in ``out`` (bench.csv, bench.json, PNGs)."""
    import json
    rows = read_csv(os.path.join(out, "bench.csv"))
    with open(os.path.join(out, "bench.json")) as f:
        meta = json.load(f)
    _copy_plots(rows, out, path)
    L = _md_header(meta, out, path)
    for name in dict.fromkeys(r["scene"] for r in rows):
        L += _md_scene(name, [r for r in rows if r["scene"] == name],
                       meta["scenes"].get(name, {}), out)
    L += _md_targets(rows, meta)
    before = os.path.join(os.path.dirname(os.path.abspath(path)), "plots", BEFORE_CSV)
    if os.path.exists(before):
        L += _md_before_after(read_csv(before), rows)
    if meta.get("profiles"):
        L += _md_profiles(meta["profiles"])
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")
    return path


def _copy_plots(rows, out, path):
    """The plots and bench.csv next to the report (``plots/``), committed with it."""
    import shutil
    plots = os.path.join(os.path.dirname(os.path.abspath(path)), "plots")
    os.makedirs(plots, exist_ok=True)
    for name in dict.fromkeys(r["scene"] for r in rows):
        if os.path.exists(os.path.join(out, f"{name}.png")):
            shutil.copy(os.path.join(out, f"{name}.png"), os.path.join(plots, f"bench_{name}.png"))
    shutil.copy(os.path.join(out, "bench.csv"), os.path.join(plots, "bench.csv"))


def _md_header(meta, out, path):
    m0, m1 = meta["machine_start"], meta.get("machine_end", meta["machine_start"])
    return [
        "# Work-precision benchmarks (issue 8)", "",
        f"Generated by `ngsgel bench --out {out} --profile --results-md {path}` "
        f"({'quick ladder' if meta['quick'] else 'full ladder'}; "
        f"{meta['wall_s']:.0f} s wall, {meta['cpu_s']:.0f} s CPU in all).", "",
        f"Machine: {m0['cores']} cores ({m0['cpu']}), NGSolve {m0['ngsolve']}, Python "
        f"{m0['python']}; load average {' '.join(f'{x:.2f}' for x in m0['load_average'])} at "
        f"the start, {' '.join(f'{x:.2f}' for x in m1['load_average'])} at the end: the "
        "machine was shared with other jobs, so **work = CPU time of the process** "
        "(`time.process_time`), after a cold run (excluded) the median of 3 warm runs for runs "
        "under 2 s, one warm run otherwise; wall time is listed "
        "too. One OpenBLAS thread, no TaskManager.", "",
        "Error: the scene's probe curve against a reference, both on fixed common times "
        "(FEM curves PCHIP-interpolated from their accepted steps, held at their final "
        "value once stopped at equilibrium). `error` is against the finest run of the main "
        "FEM ladder (its own row: blank); `error_ref` against the finest run of the "
        "independent scipy method-of-lines solver (constrained and axon), which is the "
        "error on those two plots. ★ = the default preset's point.", ""]


def _md_scene(name, sr, sm, out):
    """A scene's section: its plot (redrawn from the CSV), table and findings."""
    L = [f"## {name}", "", f"Probe and norm: {sm.get('note', '')}.", "",
         f"![{name}](plots/bench_{name}.png)", "",
         "| solver | setting | dofs | assembly | steps | rejected | Newton | Newton/step | "
         "wall s | CPU s | error | error_ref | peak err | peak t err | peak err_ref | "
         "peak t err_ref |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sr:
        star = " ★" if r["default"] else ""
        L.append(f"| {r['solver']} | {_cell(r['setting'])}{star} | {r['dofs']} | "
                 f"{r.get('assembly', '')} | {r['steps']} | "
                 f"{r['rejected']} | {r['newton']} | {r['newton'] / max(1, r['steps']):.2f}"
                 f" | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {_e(r['error'])} | "
                 f"{_e(r['error_ref'])} | " + " | ".join(
                     _e(r[k]) for k in ("peak_err", "peak_t_err", "peak_err_ref",
                                        "peak_t_err_ref")) + " |")
    L.append("")
    if BENCHES[name].phenomenon:
        L.append(f"Peak errors: {BENCHES[name].phenomenon}, relative, against the finest run "
                 "(`peak err`) and the finest independent run (`_ref`).")
        L.append("")
    for s, (mono, dec) in sm.get("monotone", {}).items():
        if mono is not None:
            L.append(f"- {s}: error {'falls monotonically' if mono else 'is NOT monotone'}"
                     f" with CPU time over {dec:.1f} decades.")
    plot(sr, BENCHES[name], os.path.join(out, f"{name}.png"))    # from the CSV
    if has_ref(sr[0]):
        ratios = equal_error_ratio(sr, "ngsgel radial" if name == "axon"
                                   else "ngsgel implicit")
        for s, e, c, cr, q in ratios:
            L.append(f"- equal error {100 * e:.3g} % ({s}): ngsgel {c:.2f} s CPU, scipy "
                     f"MOL {cr:.2f} s (log-log interpolated): ratio {q:.2f}.")
    L.append("")
    return L


def _md_targets(rows, meta):
    """The default presets against the targets (TARGETS, PEAK_TARGET), and the phase
    diagram's time."""
    L = ["## Default presets against the targets (issue 19)", "",
         "| scene | target | measured | holds |", "|---|---|---|---|"]
    for name, targets in TARGETS.items():
        sr = [r for r in rows if r["scene"] == name]
        d = [r for r in sr if r["default"]]
        for what, kind, lim in targets:
            if kind == "ratio":
                solver = "ngsgel radial" if name == "axon" else "ngsgel implicit"
                q = equal_error_ratio(sr, solver)
                if not q:
                    L.append(f"| {name} | {what} | no {solver} point in the reference's "
                             "error range | no |")
                    continue
                # at every error of the ladder in the reference's range, not only the best
                text = ", ".join(f"{x[4]:.2f} at {100 * x[1]:.2g} %" for x in q)
                ok = all(x[4] <= lim for x in q)
                L.append(f"| {name} | {what} | {text} | {'yes' if ok else 'no'} |")
            elif kind == "wall" and d:
                r = [x for x in d if name != "axon" or x["solver"] == "ngsgel 2d"] or d
                r = r[0]
                ok = max(r["wall_s"], r["cpu_s"]) <= lim
                L.append(f"| {name} | {what} | {r['solver']}: {_cell(r['setting'])}: "
                         f"{r['cpu_s']:.2f} s CPU, {r['wall_s']:.2f} s wall | "
                         f"{'yes' if ok else 'no'} |")
            elif kind == "run":
                pr = meta.get("profiles", {}).get(name)
                if pr and "unprofiled_wall_s" in pr:
                    ok = max(pr["unprofiled_wall_s"], pr["unprofiled_cpu_s"]) <= lim
                    L.append(f"| {name} | {what} | {pr['run']}, no profiler: "
                             f"{pr['unprofiled_cpu_s']:.2f} s CPU, "
                             f"{pr['unprofiled_wall_s']:.2f} s wall | {'yes' if ok else 'no'} |")
    job = meta.get("main_job")
    if job:
        walls = ", ".join(f"{w:.2f}" for w in job["walls"])
        L.append(f"| constrained | main job ≤ 5 s wall | `{job['args']}` in a fresh process, "
                 f"median of {len(job['walls'])}: {job['median_s']:.2f} s ({walls}) | "
                 f"{'yes' if job['median_s'] <= 5.0 else 'no'} |")
    ph = meta.get("phase_diagram")
    if ph:
        L.append(f"| constrained | phase diagram ≤ 60 s | `ngsgel phase-diagram` ({ph['runs']} "
                 f"runs, {ph['workers']} workers): {ph['cpu_s_runs']:.1f} s CPU (runs), "
                 f"{ph['wall_s']:.1f} s wall | {'yes' if ph['wall_s'] <= 60 else 'no'} |")
    L += ["", f"The phenomenon at the default preset (target: amplitude within "
          f"{100 * PEAK_TARGET:g} % of the finest run and of the independent solver):", "",
          "| scene | phenomenon | default point | peak err | peak t err | peak err_ref | "
          "peak t err_ref | holds |", "|---|---|---|---|---|---|---|---|"]
    for name, b in BENCHES.items():
        for r in [r for r in rows if r["scene"] == name and r["default"]]:
            if not np.isfinite(r["peak_err"]):
                continue
            errs = [r["peak_err"]] + ([r["peak_err_ref"]] if np.isfinite(r["peak_err_ref"])
                                      else [])
            L.append(f"| {name} | {b.phenomenon} | {r['solver']}: {_cell(r['setting'])} | "
                     + " | ".join(_e(r[k]) for k in ("peak_err", "peak_t_err", "peak_err_ref",
                                                     "peak_t_err_ref"))
                     + f" | {'yes' if max(errs) <= PEAK_TARGET else 'no'} |")
    L += ["", "The cylinder's ladder runs 24 h + 1 h; its default run (`ngsgel run cylinder`: "
          "2 cycles, 96 h) is timed before its profile. 3D models are not in this bench: they "
          "are measured in benchmarks/cylinder_3d.md and benchmarks/beam_d1e-2.md.", ""]
    return L


#: the bench.csv of the bench before issue 19 (committed next to the report's plots)
BEFORE_CSV = "bench_before.csv"


def _md_before_after(before, after):
    """Per scene: the default point and the equal-error ratio to the scipy solver, before
    (BEFORE_CSV) and now. CPU times of two benches compare only on the same machine; the
    ratios, measured side by side within each bench, compare across machines."""
    L = ["## Before and after (issue 19)", "",
         f"Before: `plots/{BEFORE_CSV}` (the bench of the previous version, possibly on another "
         "machine: compare its CPU seconds only through the ratios to the scipy solver run "
         "beside it); after: this bench.", "",
         "| scene | | default point | CPU s | error | error_ref | ngsgel / scipy CPU at "
         "equal error |", "|---|---|---|---|---|---|---|"]
    for name in dict.fromkeys(r["scene"] for r in after):
        for label, rows in (("before", before), ("after", after)):
            sr = [r for r in rows if r["scene"] == name]
            d = [r for r in sr if r["default"]]
            if not d:
                continue
            solver = "ngsgel radial" if name == "axon" else "ngsgel implicit"
            q = equal_error_ratio(sr, solver) if has_ref(sr[0]) else []
            ratio = ", ".join(f"{x[4]:.2f} at {100 * x[1]:.2g} %" for x in q) or "–"
            r = d[0]
            L.append(f"| {name} | {label} | {r['solver']}: {_cell(r['setting'])} | "
                     f"{r['cpu_s']:.2f} | {_e(r['error'])} | {_e(r['error_ref'])} | {ratio} |")
    L.append("")
    return L


def _md_profiles(profiles):
    names = [g[0] for g in PROFILE_GROUPS]
    L = ["## Profile of the default runs (cProfile, `simulate` only)", "",
         "Fractions of the profiled time: the cumulative time of ngsgel's calls for Newton's "
         "matrix (`GelForms.linearization`), the factorisations (`solvers.factor`), the "
         "linear solves, the residuals (`GelForms.residual`), the history loads and the "
         "diagnostics (probes, conservation), whichever assembly and solver serve them; "
         "other = the stepper, norms and the rest (Python); kernels = all but other.", "",
         "| run | wall s (profiled) | dofs | steps | Newton/step | rejected | "
         + " | ".join(names) + " | other | kernels |",
         "|---|---|---|---|---|---|" + "---|" * (len(names) + 2)]
    for n, p in profiles.items():
        L.append(f"| {n}: {p['run']} | {p['wall_s']:.1f} | {p['dofs']} | {p['steps']} | "
                 f"{p['newton_per_step']:.2f} | {p['rejected']} "
                 f"({100 * p['rejected_fraction']:.1f} %) | "
                 + " | ".join(f"{100 * p[_frac_key(g)]:.1f} %" for g in names + ["other"])
                 + f" | **{100 * p['frac_kernels']:.1f} %** |")
    L.append("")
    for n, p in profiles.items():
        L.append(f"- {n}, largest tottime: " + ", ".join(f"{k} {100 * v:.1f} %"
                                                         for k, v in p["top"]))
    L.append("")
    return L


def _e(x):
    return "" if not np.isfinite(x) else f"{x:.2e}"


def _cell(text):
    return text.replace("|", "\\|")      # a literal | inside a markdown table cell
