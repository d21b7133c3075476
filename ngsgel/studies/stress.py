"""Numerical stability stress suite (issue 9): ``ngsgel stress [--out DIR] [--quick]``.

A sparse design around the Table 1 gel on the 1D confined scene (one factor at a time:
salt 1 mM – 1 M, d = D_ion/D1 1e-4 – 1, bath jump ratio 0.1× – 10×, χ 0 – 0.6, NΩ 1e-4 – 0.1,
first step 1e-8 – 1 in L0²/D1; plus corners that combine the hard ends) and a few points of
the axisymmetric cylinder on a very coarse section. Every case runs long enough to
equilibrate and records: outcome, message, steps, rejections, Newton iterations, the
conservation error max_k max_t |amount_k − amount_k(0) − inflow_k| / max |amount_k|, the
largest rise of the grand potential within a constant bath (relative to max |G|), the distance
of the final state from ``solve_equilibrium`` (volume ratio relative, μ in kT) and non-finite
values.

Outcomes: ``ok`` (finished; equilibrium to 1e-4, conservation to 1e-8, G never rises beyond
1e-10 max |G|), ``error`` (stopped with an error message naming the cause), ``inaccurate``
(finished, a check failed), ``nan`` (a non-finite value was recorded), ``timeout`` (the
case's wall-time cap, not a solver verdict).
"""
import csv
import dataclasses
import math
import os
import time

import numpy as np

EQ_TOL, CONS_TOL, DISS_TOL = 1e-4, 1e-8, 1e-10
BASE = {"c_ion": 200.0, "d": 1e-2, "ratio": 3.0, "chi": None, "N_Omega": None, "dt0": 1e-8}
LEVELS = {"c_ion": [1.0, 10.0, 100.0, 1000.0], "d": [1e-4, 1e-3, 0.1, 1.0],
          "ratio": [0.1, 0.3, 1.0, 10.0], "chi": [0.0, 0.3, 0.5, 0.6],
          "N_Omega": [1e-4, 1e-3, 1e-2, 0.1], "dt0": [1e-6, 1e-3, 1e-1, 1.0]}
CORNERS = [dict(c_ion=1.0, d=1e-4, ratio=10.0), dict(c_ion=1000.0, d=1.0, ratio=0.1),
           dict(c_ion=1.0, ratio=0.1, chi=0.6), dict(c_ion=1.0, N_Omega=1e-4, ratio=10.0),
           dict(c_ion=1000.0, chi=0.6, N_Omega=0.1, ratio=10.0),
           dict(c_ion=1.0, ratio=10.0, dt0=1.0), dict(c_ion=1000.0, ratio=0.1, d=1e-4, dt0=1.0)]
# the cylinder on a very coarse section (tests/test_cylinder.py), one long bath each way
CYL_COARSE = {"maxh": 1.2, "boundary_maxh": 0.6, "layers": 3, "layer0": 0.004,
              "layer_growth": 4.0, "cycles": 1, "hours_high": 20000.0, "hours_low": 20000.0}
CYL_CASES = [dict(), dict(c_low=50.0, c_high=500.0), dict(c_low=1.0, c_high=10.0),
             dict(D_ion=5e-12), dict(dt0_s=1e3),
             # the 10x jump on the scene's default mesh (why: benchmarks/stress.md)
             dict(c_low=50.0, c_high=500.0, maxh=0.8, boundary_maxh=0.25, layers=8,
                  layer_growth=2.0)]
# 3D points: the confined column as hexahedra (the 1D nodes extruded, roller side walls),
# the base case and the two hardest 1D corners
CASES_3D = [dict(), CORNERS[0], CORNERS[6]]
# the paper's whole chemistry (issue 21) on the same 1D confined column: weak acid and base
# groups across pH jumps (with OH⁻ tied to H⁺), divalent and trivalent ions
CHEM_CASES = {
    "pH 3->7": dict(groups="acid", before=(3.0, 100.0), after=(7.0, 100.0)),
    "pH 7->3": dict(groups="acid", before=(7.0, 100.0), after=(3.0, 100.0)),
    "pH 2->12 OH": dict(groups="acid", before=(2.0, 10.0), after=(12.0, 10.0), oh=True),
    "pH 12->2 OH": dict(groups="acid", before=(12.0, 10.0), after=(2.0, 10.0), oh=True),
    "base pH 9->5": dict(groups="base", before=(9.0, 100.0), after=(5.0, 100.0), oh=True),
    "Ca 0->5 mM": dict(ions="Ca"),
    "Na2SO4 10->100": dict(ions="SO4"),
    "La 0->1 mM": dict(ions="La"),
}
QUICK = ["base", "c_ion=1", "d=0.0001", "ratio=10", "chi=0.6", "N_Omega=0.1", "dt0=1",
         "corner 1", "3d base", "cylinder base", "chem Ca 0->5 mM"]
COLUMNS = ["case", "scene", "factor", "value", "outcome", "message", "t_reached", "steps",
           "rejected_error", "rejected_newton", "newton_iterations", "conservation",
           "dissipation", "eq_volume", "eq_mu", "J_eq", "nonfinite", "wall_s"]


def design(quick=False):
    """The cases: (name, scene, factor, value, overrides)."""
    cases = [("base", "constrained", "base", "", {})]
    for factor, levels in LEVELS.items():
        cases += [(f"{factor}={v:g}", "constrained", factor, f"{v:g}", {factor: v})
                  for v in levels]
    cases += [(f"corner {i + 1}", "constrained", "corner",
               " ".join(f"{k}={v:g}" for k, v in c.items()), c) for i, c in enumerate(CORNERS)]
    cases += [(f"3d {n}", "constrained3d", "3d", n, c)
              for n, c in zip(["base", "corner 1", "corner 7"], CASES_3D)]
    names = ["base", "ratio 10x", "low salt", "slow ions", "dt0 1e3 s",
             "ratio 10x default mesh"]
    cases += [(f"cylinder {n}", "cylinder", "cylinder", n,
               c) for n, c in zip(names, CYL_CASES)]
    cases += [(f"chem {n}", "chemistry", "chemistry", n, c) for n, c in CHEM_CASES.items()]
    if quick:
        cases = [c for c in cases if c[0] in QUICK]
    return cases


# ----------------------------------------------------------------------------------------
def _control(cap):
    """The wall-time cap of a case; no signals, no checkpoints (nothing to resume)."""
    from ..simulation import RunControl
    return RunControl(max_wall=cap, handle_signals=False, checkpoint_every=0)


def _confined_model(q):
    """The Table 1 gel (χ, NΩ overridden where the case sets them) with NaCl of d·D1."""
    from ..inputs import Model, table1_gel, nacl, TABLE1_D1
    gel = table1_gel()
    gel = dataclasses.replace(gel, **{k: q[k] for k in ("chi", "N_Omega") if q[k] is not None})
    return Model(gel, nacl(q["d"] * TABLE1_D1, q["d"] * TABLE1_D1), L0=1e-3)


def _confined(case, cap, dim=1):
    """Table 1 gel between walls (λf = 2) on the constrained scene's fast mesh (30 cells
    graded 100) and time tolerances, Newton to 1e-9 (conservation to 1e-8 needs it), run to
    t = 1e8 L0²/D1 (many ion diffusion times even at d = 1e-4) or until :func:`stationary`.
    ``dim`` 3: the scene's structured column (0.25 × 0.25 × 1, one cell across, the 1D nodes
    along Z, roller side walls)."""
    from ..inputs import salt_bath
    q = dict(BASE, **case)
    return _column_run(_confined_model(q), salt_bath(q["c_ion"]),
                       salt_bath(q["ratio"] * q["c_ion"]), q["d"], q["dt0"], cap,
                       {"model": "1d" if dim == 1 else "3d", "mesh3d": "structured",
                        "width": 0.25, "n_lateral": 1})


def _column_run(model, before, after, d, dt0, cap, scene_settings=None):
    """A bath change on the constrained scene's column (λf = 2, its fast mesh), to
    :func:`stationary` after an ion diffusion time 1/d; the target: the final equilibrium."""
    from ..kinematics import Confined1D
    from ..protocol import Protocol
    from ..simulation import Simulation
    from ..equilibrium import solve_equilibrium
    from ..scenes.constrained import SCENE
    p = SCENE.resolve("fast", {"lambda_f": 2.0, **(scene_settings or {})})
    kin = Confined1D(p["lambda_f"])
    eq0, eq1 = solve_equilibrium(model, before, kin), solve_equilibrium(model, after, kin)
    u_inf = eq1.stretches[2] - eq0.stretches[2]
    atol_u = 3e-4 * abs(u_inf) if abs(u_inf) > 1e-12 else 1e-5
    mesh, fem_kin, bcs, _, _ = SCENE.mesh(p)
    sim = Simulation(mesh, model, fem_kin, bcs, Protocol.step(before, after), rtol=1e-6,
                     atol_u=atol_u, atol_mu=1e-2, dt0=dt0, newton_tol=1e-9,
                     equilibrium=kin, name="stress")
    sim.run(1e8, stop_when=lambda s: s.t > max(1.0, 1.0 / d) and stationary(s),
            control=_control(cap))
    return sim, [(sim.t, eq1)]


def _chemistry_problem(case):
    """(model, bath before, bath after, d) of a chemistry case: the Table 1 gel's network
    (NΩ, χ) with weak groups (τ = 500 mM, pKa 4.5 acid or 9 base) and H⁺, or strong groups
    with Ca²⁺, SO₄²⁻ or La³⁺; ions of d = 1e-2 (H⁺ 0.2, OH⁻ 0.1)."""
    from ..inputs import Gel, Species, Model, Bath, ph_bath, table1_gel, TABLE1_D1
    D1, d = TABLE1_D1, 1e-2
    net = table1_gel()
    if "groups" in case:
        acid = case["groups"] == "acid"
        gel = Gel(N_Omega=net.N_Omega, chi=net.chi, z_f=-1 if acid else +1, D1=D1,
                  ionizable_mM=500.0, pKa=4.5 if acid else 9.0)
        species = [Species("H", 1, 0.2 * D1), Species("Na", 1, d * D1),
                   Species("Cl", -1, d * D1)]
        oh = case.get("oh", False)
        if oh:
            species.append(Species("OH", -1, 0.1 * D1))
        baths = [ph_bath(*case[k], hydroxide=oh) for k in ("before", "after")]
        return Model(gel, species), baths[0], baths[1], d
    ion = case["ions"]
    if ion == "SO4":            # the Table 1 gel (positive) in Na2SO4
        species = [Species("Na", 1, d * D1), Species("SO4", -2, d * D1)]
        return (Model(table1_gel(), species), Bath({"Na": 20.0, "SO4": 10.0}),
                Bath({"Na": 200.0, "SO4": 100.0}), d)
    z = {"Ca": 2, "La": 3}[ion]
    c = {"Ca": 5.0, "La": 1.0}[ion]
    gel = Gel(N_Omega=net.N_Omega, chi=net.chi, C_f_mM=net.C_f_mM, z_f=-1, D1=D1)
    species = [Species("Na", 1, d * D1), Species(ion, z, d * D1), Species("Cl", -1, d * D1)]
    trace = 1e-4
    return (Model(gel, species), Bath({"Na": 50.0, ion: trace, "Cl": 50.0 + z * trace}),
            Bath({"Na": 50.0, ion: c, "Cl": 50.0 + z * c}), d)


def _chemistry(case, cap):
    """A chemistry case on the column of :func:`_confined`."""
    model, before, after, d = _chemistry_problem(case)
    return _column_run(model, before, after, d, 1e-8, cap)


def stationary(sim):
    """Stop once the state no longer changes: the volume moved less than 1e-8 of itself
    over a step at least t/4 long, twice in a row, after one ion diffusion time over the dry
    length (t > max(1, 1/d): earlier, small steps change little; decided without the
    equilibrium solver, which then judges the final state). Integrating on to t = 1e8
    instead accumulates a conservation drift that grows with Δt (benchmarks/stress.md)."""
    rows = sim.rows
    if len(rows) < 4:
        return False
    return all(abs(rows[i]["volume"] - rows[i - 1]["volume"]) < 1e-8 * rows[i]["volume"]
               and rows[i]["dt"] >= 0.25 * rows[i]["t"] for i in (-1, -2))


def _cylinder(case, cap):
    from ..scenes.cylinder import SCENE
    from ..inputs import salt_bath
    from ..equilibrium import solve_equilibrium
    p = SCENE.resolve("paper", dict(CYL_COARSE, **case))
    model = SCENE.model(p)
    # with the Fig. 6 snapshots: the steps land on their times, as in the scene's own runs
    sim = SCENE.simulate(p, "axisymmetric", control=_control(cap))
    t_jump = sim.protocol.jump_times[1]
    return sim, [(t_jump, solve_equilibrium(model, salt_bath(p["c_high"]))),
                 (sim.t, solve_equilibrium(model, salt_bath(p["c_low"])))]


def _conservation(cols, names):
    """max_k max_t |amount_k − amount_k(0) − inflow_k| / max |amount_k|."""
    cons = 0.0
    for k in names:
        a, q = cols[f"amount_{k}"], cols[f"inflow_{k}"]
        cons = max(cons, float(np.max(np.abs(a - a[0] - q)) / np.max(np.abs(a))))
    return cons


def _dissipation(t, G, jumps):
    """Largest rise of G within one bath, relative to max |G|: the step from row i−1 to row i
    is within one bath unless a jump lies in [t_{i−1}, t_i)."""
    same = np.array([not any(t[i - 1] <= tj < t[i] for tj in jumps) for i in range(1, len(t))],
                    bool)
    rise = np.diff(G)[same] if len(t) > 1 else np.zeros(0)
    return float(max(rise.max(initial=0.0), 0.0) / max(np.abs(G).max(), 1e-300))


def _mu_distance(sim):
    """Max-norm distance (kT) of every μ dof from the acting bath's value, the electric gauge
    direction removed."""
    f = sim.forms
    mu_bar = sim.bath_mu_at(sim.t)
    diff = f.gf.vec.CreateVector()
    d, x = diff.FV().NumPy(), f.gf.vec.FV().NumPy()
    d[:] = 0.0
    for k in range(f.n_mu):
        r = f.X.Range(1 + k)
        d[r.start:r.stop] = x[r.start:r.stop] - mu_bar[k]
    return float(max(f.block_norms(diff)[1:]))


def checks(sim, targets):
    """Conservation, dissipation, equilibrium and finiteness numbers of a run."""
    rows = sim.rows
    cols = {k: np.array([r[k] for r in rows], float) for k in rows[0]}
    nonfinite = int(sum(np.count_nonzero(~np.isfinite(v)) for v in cols.values()))
    cons = _conservation(cols, ["solvent"] + list(sim.model.names))
    t = cols["t"]
    diss = _dissipation(t, cols["grand_potential"], sim.protocol.jump_times)
    dry = sim.dry_volume
    eq_vol, J_eq = 0.0, targets[-1][1].J
    for t_target, eq in targets:
        i = int(np.argmin(np.abs(t - t_target)))
        if abs(t[i] - t_target) > 1e-9 * max(1.0, t_target):
            return cons, diss, math.inf, math.inf, J_eq, nonfinite     # never got there
        eq_vol = max(eq_vol, abs(cols["volume"][i] / dry - eq.J) / eq.J)
    return cons, diss, eq_vol, _mu_distance(sim), J_eq, nonfinite


def _verdict(row, sim, targets):
    """Fill in the checks of a finished run; its outcome."""
    cons, diss, eq_vol, eq_mu, J_eq, nonfinite = checks(sim, targets)
    row.update(conservation=cons, dissipation=diss, eq_volume=eq_vol, eq_mu=eq_mu,
               J_eq=J_eq, nonfinite=nonfinite)
    bad = [n for n, v, tol in (("equilibrium (volume)", eq_vol, EQ_TOL),
                               ("equilibrium (mu)", eq_mu, EQ_TOL),
                               ("conservation", cons, CONS_TOL),
                               ("dissipation", diss, DISS_TOL)) if not v <= tol]
    st = sim.stats
    row.update(t_reached=sim.t, steps=st.accepted, rejected_error=st.rejected_error,
               rejected_newton=st.rejected_newton, newton_iterations=st.newton_iterations)
    if nonfinite:
        return "nan"
    if bad:
        row["message"] = "fails: " + ", ".join(bad)
        return "inaccurate"
    return "ok"


def run_case(case, cap=60.0):
    """One case -> a row of stress.csv."""
    from ..simulation import SimulationError, SimulationInterrupted
    name, scene, factor, value, overrides = case
    row = {"case": name, "scene": scene, "factor": factor, "value": value, "message": ""}
    w0 = time.perf_counter()
    sim = None
    try:
        if scene == "constrained3d":
            sim, targets = _confined(overrides, cap, dim=3)
        else:
            runner = {"constrained": _confined, "cylinder": _cylinder,
                      "chemistry": _chemistry}[scene]
            sim, targets = runner(overrides, cap)
        outcome = "finished"
    except SimulationInterrupted as err:
        outcome, row["message"] = "timeout", str(err)
    except (SimulationError, ValueError) as err:
        outcome, row["message"] = "error", str(err)
    row["wall_s"] = time.perf_counter() - w0
    if outcome == "finished":
        outcome = _verdict(row, sim, targets)
    elif "NaN" in row["message"] or "nan" in row["message"].split():
        outcome = "nan"
    row["outcome"] = outcome
    return row


def _run_case(args):
    return run_case(*args)


def stress(out=None, quick=False, workers=1, cap=60.0, cap_cylinder=240.0, quiet=True):
    """Run the design; write stress.csv, stress.png and stress_summary.json into ``out``."""
    cases = design(quick)
    jobs = [(c, cap if c[1] in ("constrained", "chemistry") else cap_cylinder) for c in cases]
    from ..parallel import is_root, map_runs, mpi_comm
    t0 = time.perf_counter()
    if workers > 1 or mpi_comm() is not None:        # processes, or the MPI ranks
        rows = map_runs(_run_case, jobs, workers)
    else:
        rows = []
        for j in jobs:
            rows.append(run_case(*j))
            if not quiet:
                r = rows[-1]
                print(f"{r['case']:>24}: {r['outcome']:<10} {r.get('steps', '')} steps, "
                      f"{r['wall_s']:.1f} s {r['message'][:100]}", flush=True)
    summary = summarize(rows, time.perf_counter() - t0)
    if out and is_root():                            # under MPI, rank 0 writes the files
        write_outputs(rows, summary, out)
    return rows, summary


def write_outputs(rows, summary, out):
    """stress.csv (a row per case, floats to 6 digits), stress.png, stress_summary.json."""
    from ..observers import write_json
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "stress.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k, ""))
                        for k in COLUMNS})
    plot(rows, os.path.join(out, "stress.png"))
    write_json(os.path.join(out, "stress_summary.json"), summary)


def summarize(rows, wall):
    counts = {}
    for r in rows:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    done = [r for r in rows if r["outcome"] in ("ok", "inaccurate")]
    worst = {}
    for k in ("conservation", "dissipation", "eq_volume", "eq_mu"):
        if done:
            r = max(done, key=lambda r: r[k])
            worst[k] = {"case": r["case"], "value": r[k]}
    slow = max(rows, key=lambda r: r["wall_s"])
    return {"cases": len(rows), "counts": counts, "wall_s": wall, "worst": worst,
            "slowest": {"case": slow["case"], "wall_s": slow["wall_s"]},
            "not_ok": [{"case": r["case"], "outcome": r["outcome"], "message": r["message"]}
                       for r in rows if r["outcome"] != "ok"]}


COLOURS = {"ok": "#4daf4a", "error": "#ff7f00", "inaccurate": "#e41a1c", "nan": "#000000",
           "timeout": "#984ea3"}


def plot(rows, path):
    """Outcome map: one row per factor, one cell per level (text: value and steps)."""
    from ..plotting import plt
    from matplotlib.patches import Patch
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    width = max(sum(r["factor"] == f for r in rows) for f in factors)
    fig, ax = plt.subplots(figsize=(2.0 * width + 1.5, 0.62 * len(factors) + 1.2))
    for i, f in enumerate(factors):
        for j, r in enumerate(x for x in rows if x["factor"] == f):
            ax.add_patch(plt.Rectangle((j, i), 0.96, 0.92, color=COLOURS[r["outcome"]]))
            label = r["value"] or r["case"]
            steps = f"\n{r['steps']} steps" if "steps" in r else f"\n{r['outcome']}"
            ax.text(j + 0.48, i + 0.46, label.replace(" ", "\n", 2) + steps, ha="center",
                    va="center", fontsize=6, color="white")
    ax.set_xlim(0, width)
    ax.set_ylim(len(factors), 0)
    ax.set_yticks([i + 0.46 for i in range(len(factors))], factors)
    ax.set_xticks([])
    ax.legend(handles=[Patch(color=c, label=k) for k, c in COLOURS.items()], ncol=5,
              loc="upper center", bbox_to_anchor=(0.5, -0.02), fontsize=7, frameon=False)
    ax.set_title("stress suite: outcome per case (1D confined: one factor at a time around "
                 "Table 1, 200 mM, d = 1e-2, 3x)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
