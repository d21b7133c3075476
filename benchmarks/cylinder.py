"""Issue 6 (cylinder benchmark, paper Sec. 5.2, Figs. 5–7): the studies behind the presets.

Run:  /opt/venv/bin/python benchmarks/cylinder.py [--skip-3d] [--quick] [--smoke] [--out DIR]
Writes benchmarks/cylinder.md (tables of what was measured), CSV and PNG into
benchmarks/results/cylinder/ (``--out DIR``: DIR/cylinder.md and DIR/results/cylinder/).
``--smoke``: every section with every run shrunk to the fast preset's mesh and under an hour
of baths (the code paths only; the numbers mean nothing), into a temporary folder unless
``--out`` is given; with ``--only-3d`` or ``--only-default`` those sections.

A. mesh (axisymmetric): one 24 h bath at 0.2 M + 1 h back at 0.05 M, each mesh against the
   finest (error = max_t |V − V_ref| / V_ref on the reference's steps);
B. time tolerance on the default mesh, same protocol;
C. the default run (`ngsgel run cylinder`: 2 cycles, 96 h): wall, steps, end-of-bath volumes,
   cycle-to-cycle repeat, who leads in Fig. 6;
D. the long-time limits: one 5000 h bath each way against the equilibrium solver;
E. the 3D 1/8 model against the axisymmetric section (2 cycles), cost ratio (`--only-3d`:
   the revolved 3d mesh, sectors, chord iterations, into cylinder_3d.md).
Times: wall (perf_counter) and CPU (process_time); the load average is recorded (other jobs
may share the 2 cores).
"""
import argparse
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

from _report import LINES, out, table, e   # noqa: E402  (benchmarks/ is on sys.path)

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE                          # where the .md files go (--out)
RESULTS = OUT / "results" / "cylinder"
from ngsgel import solve_equilibrium, salt_bath   # noqa: E402
from ngsgel.scenes import cylinder as cy           # noqa: E402
import ngsolve                                     # noqa: E402

S = cy.SCENE
# --smoke: every run on the fast preset's mesh (one sector in 3d), baths of minutes
SMOKE = None
SMOKE_RUN = {"hours_high": 0.05, "hours_low": 0.05, "dt0_s": 3.0, "maxh": 1.2,
             "boundary_maxh": 0.5, "layers": 4, "layer0": 0.004, "layer_growth": 2.5,
             "layer_max": 0.125, "sectors_3d": 1, "maxh_3d": 1.2, "boundary_maxh_3d": 0.6,
             "layers_3d": 2}
STUDY = {"cycles": 1, "hours_high": 24.0, "hours_low": 1.0}
MESHES = {   # name: settings (axisymmetric); "ref" is the reference of study A
    "coarse": {"maxh": 1.2, "boundary_maxh": 0.5, "layers": 4, "layer_growth": 2.5},
    "default": {},
    "fine": {"maxh": 0.4, "boundary_maxh": 0.1, "layers": 10, "layer0": 0.002,
             "layer_growth": 1.6, "layer_max": 0.05},
    "ref": {"maxh": 0.25, "boundary_maxh": 0.05, "layers": 14, "layer0": 0.001,
            "layer_growth": 1.5, "layer_max": 0.025, "rtol": 1e-3, "atol_u": 1e-4,
            "atol_mu": 1e-4, "dt0_s": 0.05},
}


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def run(over, kind="axisymmetric", preset="paper"):
    p = S.resolve(preset, dict(over, **(SMOKE or {})))
    w, c = time.perf_counter(), time.process_time()
    sim = S.simulate(p, kind, snapshots=over.get("cycles", p["cycles"]) >= 1)
    w, c = time.perf_counter() - w, time.process_time() - c
    st = sim.stats
    return {"p": p, "sim": sim, "wall": w, "cpu": c, "ndof": sim.forms.ndof,
            "ne": sim.mesh.ne, "steps": st.accepted, "its": st.newton_iterations,
            "rejected": st.rejected_error + st.rejected_newton,
            "t": sim.series("t_h"), "V": sim.series("volume_ratio")}


def err(r, ref):
    Vi = np.interp(ref["t"], r["t"], r["V"])
    return float(np.max(np.abs(Vi - ref["V"]) / ref["V"]))


def save_csv(name, runs):
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"{name}.csv", "w") as f:
        f.write("run,t_h,volume_ratio\n")
        for k, r in runs.items():
            for t, v in zip(r["t"], r["V"]):
                f.write(f"{k},{t:.8g},{v:.10g}\n")


def plot(name, runs, title):
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, r in runs.items():
        ax.plot(r["t"], r["V"], label=k)
    ax.set_xlabel("t [h]")
    ax.set_ylabel("V / V_dry")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(RESULTS / f"{name}.png", dpi=120)
    plt.close(fig)


def time_within(r, target, start, t0, frac=0.01):
    """Hours after t0 until V stays within frac·|target − start| of target (in that bath)."""
    t, V = r["t"], r["V"]
    seg = (t >= t0) & (t <= t0 + 5000.0)
    far = np.nonzero(seg & (np.abs(V - target) > frac * abs(target - start)))[0]
    if len(far) and far[-1] + 1 >= len(t):
        return float("nan")         # not within frac by the end of the run
    return float(t[far[-1] + 1] - t0) if len(far) else 0.0


def section_default(J_low, J_high):
    out("## C. Default run: `ngsgel run cylinder` (axisymmetric, 2 cycles, 96 h)")
    out()
    d = run({})
    nums = S.numbers(d["sim"], d["p"])
    out(f"wall {d['wall']:.1f} s (CPU {d['cpu']:.1f} s), {d['ne']} elements, {d['ndof']} dofs, "
        f"{d['steps']} steps, {d['its']} Newton iterations ({d['its'] / d['steps']:.2f} per "
        f"step), {d['rejected']} rejected; load {load()}.")
    out()
    ends = nums["segment_end_volume_ratio"]
    table(["", "0.2 M, 24 h", "0.05 M, 48 h", "0.2 M, 72 h", "0.05 M, 96 h"],
          [["V/V_dry at the end"] + [f"{v:.3f}" for v in ends],
           ["equilibrium J"] + [f"{J_high:.3f}", f"{J_low:.3f}"] * 2])
    out(f"V/V_dry(0) = {nums['volume_ratio_initial']:.6f} (J(50 mM) = {J_low:.6f}). "
        f"Cycle 2 against cycle 1 (same phase): max rel diff "
        f"{e(nums['cycle_repeat_max_rel_diff'])}.")
    out()
    rows = [[ph, f"{v['from_h']:g} → {v['t_h']:g}", f"{v['J_centre']:.2f}",
             f"{v['dJ_centre']:+.2f}", f"{v['J_corner']:.2f}", f"{v['dJ_corner']:+.2f}",
             v["corner_leads"]] for ph, v in nums["corner_lead"].items()]
    table(["Fig. 6", "t [h]", "J centre", "ΔJ centre", "J corner (r = R, z = H/2)",
           "ΔJ corner", "corner leads"], rows)
    return d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-3d", action="store_true")
    ap.add_argument("--quick", action="store_true", help="skip the reference mesh of A")
    ap.add_argument("--only-default", action="store_true",
                    help="section C only, into cylinder_default.md")
    ap.add_argument("--only-3d", action="store_true",
                    help="the 3D model against the axisymmetric one, into cylinder_3d.md")
    ap.add_argument("--smoke", action="store_true", help="every run shrunk (fast mesh, baths "
                    "of minutes): the code paths only, into a temporary folder")
    ap.add_argument("--out", help="folder of the .md files and results/cylinder/ (default: "
                    "benchmarks/; with --smoke a temporary folder)")
    a = ap.parse_args()
    global OUT, RESULTS, SMOKE
    if a.smoke:     # the 3d study: baths of seconds (its 3d runs still take ~2 min in all)
        SMOKE = dict(SMOKE_RUN, hours_high=0.003, hours_low=0.003) if a.only_3d else SMOKE_RUN
    if a.out or a.smoke:
        OUT = pathlib.Path(a.out or tempfile.mkdtemp(prefix="cylinder_smoke_"))
        RESULTS = OUT / "results" / "cylinder"
    OUT.mkdir(parents=True, exist_ok=True)
    if a.only_3d:
        return main_3d()
    out("# Benchmark 2: cylinder under cyclic ionic strength — measured")
    out()
    out(f"NGSolve {ngsolve.__version__}, {os.cpu_count()} cores; load average at start {load()}. "
        f"Regenerate: `/opt/venv/bin/python benchmarks/cylinder.py`."
        + (" **--smoke: every run shrunk, the numbers mean nothing.**" if SMOKE else ""))
    out()
    model = S.model(S.resolve())
    J_low = solve_equilibrium(model, salt_bath(50.0)).J
    J_high = solve_equilibrium(model, salt_bath(200.0)).J
    out(f"Equilibrium solver: J(50 mM) = {J_low:.6f}, J(200 mM) = {J_high:.6f}.")
    out()

    if a.only_default:
        section_default(J_low, J_high)
        (OUT / "cylinder_default.md").write_text("\n".join(LINES) + "\n")
        print(f"written {OUT / 'cylinder_default.md'}")
        return
    out("## A. Mesh (axisymmetric), 24 h at 0.2 M then 1 h at 0.05 M")
    out()
    runs = {k: run(dict(STUDY, **m)) for k, m in MESHES.items() if not (a.quick and k == "ref")}
    ref = runs.get("ref", runs["fine"])
    rows = [[k, r["ne"], r["ndof"], r["steps"], r["its"], r["rejected"], f"{r['wall']:.1f}",
             f"{r['cpu']:.1f}", e(err(r, ref)) if r is not ref else "reference"]
            for k, r in runs.items()]
    table(["mesh", "elements", "dofs", "steps", "Newton", "rejected", "wall s", "CPU s",
           "max rel error of V"], rows)
    save_csv("mesh", runs)
    plot("mesh", runs, "mesh study, axisymmetric")

    out("## B. Time tolerance (default mesh)")
    out()
    tol = {"rtol 1e-2 (default)": runs["default"],
           "rtol 1e-3": run(dict(STUDY, rtol=1e-3, atol_u=1e-4, atol_mu=1e-4, dt0_s=0.05)),
           "rtol 3e-2": run(dict(STUDY, rtol=3e-2, atol_u=3e-3, atol_mu=3e-3))}
    tref = tol["rtol 1e-3"]
    table(["tolerance", "steps", "Newton", "wall s", "max rel diff to rtol 1e-3"],
          [[k, r["steps"], r["its"], f"{r['wall']:.1f}",
            e(err(r, tref)) if r is not tref else "-"] for k, r in tol.items()])

    d = section_default(J_low, J_high)

    out("## D. Long-time limits: one 5000 h bath each way (default mesh)")
    out()
    lr = run({"cycles": 1, "hours_high": 5000.0, "hours_low": 5000.0})
    lend = S.numbers(lr["sim"], lr["p"])["segment_end_volume_ratio"]
    table(["bath", "V/V_dry at the end", "equilibrium J", "rel diff", "steps"],
          [["0.2 M", f"{lend[0]:.5f}", f"{J_high:.5f}", e(abs(lend[0] / J_high - 1)), lr["steps"]],
           ["0.05 M", f"{lend[1]:.5f}", f"{J_low:.5f}", e(abs(lend[1] / J_low - 1)), ""]])
    out(f"Time to come within 1 % of the change: {time_within(lr, J_high, J_low, 0.0):.0f} h "
        f"in 0.2 M, {time_within(lr, J_low, J_high, 5000.0):.0f} h back in 0.05 M.")
    out()

    allruns = {"axisymmetric (default)": d}
    if not a.skip_3d:
        out("## E. 3D 1/8 model (default 3d mesh) against the axisymmetric section, 24 h + 1 h")
        out()
        f3 = run(dict(STUDY), kind="3d")
        a0 = runs["default"]
        table(["model", "elements", "dofs", "steps", "Newton", "wall s", "CPU s",
               "max rel diff to the axisymmetric reference"],
              [[k, r["ne"], r["ndof"], r["steps"], r["its"], f"{r['wall']:.1f}",
                f"{r['cpu']:.1f}", e(err(r, ref))] for k, r in (("axisymmetric", a0), ("3d", f3))])
        out(f"3d vs axisymmetric (default meshes): max rel diff of V/V_dry "
            f"{e(S.compare(a0['sim'], f3['sim'])['max_rel_diff_3d_vs_axisymmetric'])}; "
            f"cost ratio (wall) {f3['wall'] / a0['wall']:.1f}, (CPU) {f3['cpu'] / a0['cpu']:.1f}.")
        out()
    save_csv("cycles", allruns)
    plot("cycles", allruns, "Fig. 7: two cycles")
    out(f"Load average at the end: {load()}.")
    (OUT / "cylinder.md").write_text("\n".join(LINES) + "\n")
    print(f"written {OUT / 'cylinder.md'}")


def row3d(k, r):
    return [k, r["ne"], r["ndof"], r["steps"], r["its"], r["sim"].factorizations,
            f"{r['wall']:.1f}", f"{r['cpu']:.1f}"]


def main_3d():
    """The 3D 1/8 model (revolved section) against the axisymmetric section."""
    LINES.clear()
    out("# Benchmark 2: the 3D 1/8 cylinder against the axisymmetric section — measured")
    out()
    out(f"NGSolve {ngsolve.__version__}, {os.cpu_count()} cores; load average at start {load()}. "
        "Regenerate: `/opt/venv/bin/python benchmarks/cylinder.py --only-3d` (~40 min). "
        "The 3D mesh (`mesh_3d=revolved`, the default) is the axisymmetric section revolved "
        "about the axis in `sectors_3d` sectors of the quarter (hexahedra, and prisms, "
        "pyramids, tetrahedra where the section touches the axis), put on the circles by an "
        "order-2 isoparametric deformation; the two models share the section's boundary "
        "layers, so they differ only by the θ discretisation and the 3D kinematics. Wall and "
        "CPU seconds of the process (NGSolve's TaskManager uses both cores in 3D, so CPU > "
        "wall there).")
    out()
    out("## E. Default runs: `ngsgel run cylinder --set model=both` (2 cycles, 96 h)")
    out()
    a0, f3 = run({}), run({}, kind="3d")
    ar = run({"jacobian": "reuse"})
    hdr = ["model", "elements", "dofs", "steps", "Newton", "factorisations", "wall s", "CPU s"]
    table(hdr, [row3d("axisymmetric (default: jacobian=fresh)", a0),
                row3d("3d (default: 2 sectors, jacobian=reuse)", f3),
                row3d("axisymmetric, jacobian=reuse", ar)])
    cmp = S.compare(a0["sim"], f3["sim"])
    n3 = S.numbers(f3["sim"], f3["p"])
    out(f"Max relative difference of V/V_dry over the two cycles (3d steps against the "
        f"axisymmetric curve): **{e(cmp['max_rel_diff_3d_vs_axisymmetric'])}**; cost ratio "
        f"3d / axisymmetric (defaults): wall {f3['wall'] / a0['wall']:.1f}, CPU "
        f"{f3['cpu'] / a0['cpu']:.1f}; the axisymmetric run with jacobian=reuse is "
        f"{e(S.compare(a0['sim'], ar['sim'])['max_rel_diff_3d_vs_axisymmetric'])} from the "
        f"default one. 3d: V/V_dry(0) = {n3['volume_ratio_initial']:.6f}, "
        f"segment ends {', '.join(f'{v:.3f}' for v in n3['segment_end_volume_ratio'])}, "
        f"cycle repeat {e(n3['cycle_repeat_max_rel_diff'])}; corner leads: "
        + ", ".join(f"{ph} {v['corner_leads']} (ΔJ corner {v['dJ_corner']:+.2f}, centre "
                    f"{v['dJ_centre']:+.2f})" for ph, v in n3["corner_lead"].items()) + ".")
    out()
    save_csv("models", {"axisymmetric": a0, "3d": f3})
    plot("models", {"axisymmetric": a0, "3d": f3}, "Fig. 7: both models, two cycles")

    out("## F. Sectors of the revolved mesh and Newton against chord iterations, 24 h + 1 h")
    out()
    base = run(dict(STUDY, jacobian="reuse"))
    runs = {"axisymmetric": base}
    for n in (1, 2, 4):
        runs[f"3d, {n} sector{'s' if n > 1 else ''}"] = run(dict(STUDY, sectors_3d=n), kind="3d")
    runs["3d, 2 sectors, jacobian=fresh"] = run(dict(STUDY, jacobian="fresh"), kind="3d")
    runs["3d, tetrahedral mesh (old default)"] = run(dict(STUDY, mesh_3d="tetrahedral"),
                                                     kind="3d")
    table(hdr + ["max rel diff to axisymmetric"],
          [row3d(k, r) + ([e(S.compare(base["sim"], r["sim"])
                             ["max_rel_diff_3d_vs_axisymmetric"])] if r is not base else ["-"])
           for k, r in runs.items()])
    out("The θ error falls with the sectors; the tetrahedral mesh (947 elements, prism layers "
        "5 deep, 0.4 mm on the faces) does not resolve the layer the section resolves. "
        "jacobian=fresh is Newton with a factorisation at every iteration; `reuse` (the 3d "
        "default, `jacobian=auto`) keeps the step's first one while the iterations contract "
        "by 4x or more: the same steps, more but cheaper iterations. (Every run of this "
        "section uses jacobian=reuse unless the row says otherwise.)")
    out()
    save_csv("sectors", runs)
    out(f"Load average at the end: {load()}.")
    (OUT / "cylinder_3d.md").write_text("\n".join(LINES) + "\n")
    print(f"written {OUT / 'cylinder_3d.md'}")


if __name__ == "__main__":
    sys.exit(main())
