"""Newton (a fresh factorisation every iteration) against chord iterations (one factorisation
per step while they contract by 4x or more) on each scene's default run (issue 19, item 1).

Main run only (no companion runs, no FD reference, no files), the paper preset; per scene the
CPU time, steps, Newton iterations, factorisations and the number the scene exists to show,
with its relative difference between the two. Writes benchmarks/jacobian.csv and the table
in benchmarks/jacobian.md. Run: python benchmarks/jacobian.py [--out DIR] [--smoke]
(``--smoke``: the fast presets, into a temporary folder unless ``--out`` is given).
"""
import argparse
import os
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="fast presets, a temporary folder")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    preset = "fast" if args.smoke else "paper"
    rows = []
    for scene in ("constrained", "axon", "cylinder", "beam"):
        for jac in ("fresh", "reuse"):
            rows.append(run(scene, preset, jac))
            r = rows[-1]
            print(f"{scene:12s} {jac:6s} cpu {r['cpu_s']:7.2f} s  steps {r['steps']:4d}  "
                  f"newton {r['newton']:5d}  fact {r['factorizations']:5d}  "
                  f"{r['shown']} = {r['value']:.8g}", flush=True)
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, "jacobian.csv"), rows)
    table = []
    for fresh, reuse in zip(rows[::2], rows[1::2]):
        for r in (fresh, reuse):
            diff = abs(r["value"] - fresh["value"]) / abs(fresh["value"])
            table.append((r["scene"], r["jacobian"], f"{r['cpu_s']:.2f}", r["steps"],
                          r["newton"], r["factorizations"], f"{r['shown']} = {r['value']:.8g}",
                          f"{diff:.1e}"))
    lines = markdown_table(["scene", "jacobian", "CPU [s]", "steps", "Newton its",
                            "factorisations", "shown", "rel. diff to fresh"], table)
    ratio = ", ".join(f"{f['scene']} {r['cpu_s'] / f['cpu_s']:.2f}"
                      for f, r in zip(rows[::2], rows[1::2]))
    with open(os.path.join(out, "jacobian.md"), "w") as f:
        f.write("# Newton against chord iterations, per scene (benchmarks/jacobian.py)\n\n"
                f"Main run of each scene's {preset} preset, no companions, one process on this "
                "machine (2 cores); written by `python benchmarks/jacobian.py`.\n\n"
                + "\n".join(lines) + f"\n\nCPU time of reuse / fresh: {ratio}.\n")
    print(f"wrote {out}/jacobian.csv, jacobian.md")


if __name__ == "__main__":
    main()
