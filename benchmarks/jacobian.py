"""Newton (a fresh factorisation every iteration) against chord iterations (one factorisation
per step while they contract by 4x or more: reuse; the same kept across steps while Δt changes
by less than 2x: keep) on each scene's default run (issue 19, item 1).

Main run only (no companion runs, no FD reference, no files), the paper preset; per scene the
CPU time (median of --repeats runs), steps, Newton iterations, factorisations and the number the scene exists to show,
with its relative difference between the two. Writes benchmarks/jacobian.csv and the table
in benchmarks/jacobian.md. Run: python benchmarks/jacobian.py [--out DIR] [--smoke]
(``--smoke``: the fast presets, into a temporary folder unless ``--out`` is given).
"""
import argparse
import os
import statistics
import time

from _report import markdown_table, study_folder, write_csv
from ngsgel.scenes import get

HERE = os.path.dirname(os.path.abspath(__file__))


def shown(scene, sim):
    """The scene's phenomenon as (name, value)."""
    if scene == "constrained":
        return "max u_top [L0]", float(sim.series("u_top").max())
    if scene == "axon":
        return "peak centre Na+ [mM]", float(sim.series("C_Na_center").max())
    if scene == "beam":
        return "min u2/W", float(sim.series("u2_over_W").min())
    return "V/V_dry at the end", float(sim.series("volume_ratio")[-1])


def run(scene, preset, jacobian):
    sc = get(scene)
    over = {"jacobian": jacobian}
    if "figures" in sc.settings:
        over["figures"] = False
    if "reference" in sc.settings:
        over["reference"] = False
    p = sc.resolve(preset, over)
    c0, w0 = time.process_time(), time.perf_counter()
    sim = sc.simulate(p)
    sim = sim[0] if isinstance(sim, tuple) else sim
    label, value = shown(scene, sim)
    return {"scene": scene, "jacobian": jacobian, "cpu_s": time.process_time() - c0,
            "wall_s": time.perf_counter() - w0, "steps": sim.stats.accepted,
            "newton": sim.stats.newton_iterations, "factorizations": sim.factorizations,
            "shown": label, "value": value}


MODES = ("fresh", "reuse", "keep")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="fast presets, a temporary folder")
    ap.add_argument("--repeats", type=int, default=3, help="runs per case (median CPU time)")
    ap.add_argument("--scenes", default="constrained,axon,cylinder,beam")
    ap.add_argument("--repeats-3d", type=int, default=None,
                    help="runs per case of the slow scenes (cylinder, beam; default --repeats)")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    preset = "fast" if args.smoke else "paper"
    rows = []
    for scene in args.scenes.split(","):
        for jac in MODES:
            n = args.repeats if scene in ("constrained", "axon") or args.repeats_3d is None \
                else args.repeats_3d
            runs = [run(scene, preset, jac) for _ in range(n)]
            r = dict(runs[0], cpu_s=statistics.median(x["cpu_s"] for x in runs),
                     wall_s=statistics.median(x["wall_s"] for x in runs), repeats=len(runs))
            rows.append(r)
            print(f"{scene:12s} {jac:6s} cpu {r['cpu_s']:7.2f} s  steps {r['steps']:4d}  "
                  f"newton {r['newton']:5d}  fact {r['factorizations']:5d}  "
                  f"{r['shown']} = {r['value']:.8g}", flush=True)
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, "jacobian.csv"), rows)
    table, ratios = [], []
    for i in range(0, len(rows), len(MODES)):
        fresh = rows[i]
        for r in rows[i:i + len(MODES)]:
            diff = abs(r["value"] - fresh["value"]) / abs(fresh["value"])
            table.append((r["scene"], r["jacobian"], f"{r['cpu_s']:.2f}", r["steps"],
                          r["newton"], r["factorizations"], f"{r['shown']} = {r['value']:.8g}",
                          f"{diff:.1e}"))
        ratios.append(f"{fresh['scene']} " + " / ".join(
            f"{r['cpu_s'] / fresh['cpu_s']:.2f}" for r in rows[i + 1:i + len(MODES)]))
    lines = markdown_table(["scene", "jacobian", "CPU [s]", "steps", "Newton its",
                            "factorisations", "shown", "rel. diff to fresh"], table)
    with open(os.path.join(out, "jacobian.md"), "w") as f:
        f.write("# Newton against chord iterations, per scene (benchmarks/jacobian.py)\n\n"
                f"Main run of each scene's {preset} preset, no companions, one process on this "
                f"machine (2 cores), CPU time the median of {args.repeats} runs (cylinder and beam: "
                f"{args.repeats_3d or args.repeats}); written by "
                "`python benchmarks/jacobian.py`.\n\n"
                + "\n".join(lines) + "\n\nCPU time of reuse / fresh and keep / fresh: "
                + ", ".join(ratios) + ".\n")
    print(f"wrote {out}/jacobian.csv, jacobian.md")


if __name__ == "__main__":
    main()
