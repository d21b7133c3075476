"""The cylinder benchmark (paper Sec. 5.2) with each solvent mobility law (issue 22, item 4).

The paper says the cylinder is "almost reaching equilibrium" at the ends of its 24 h baths
(23.85 h in 0.2 M, 47.7 h back in 0.05 M); which Lagrangian mobility its UEL used is not
stated. For each law of ``Model(mobility_law=...)`` (docs/theory.md §5b) this runs the
scene's default axisymmetric section for one cycle and reports how far the volume is from the
bath's equilibrium at those times, as the share of the change still to come:
remaining = (V − J_eq) / (V_start − J_eq) at the end of each bath.

Writes benchmarks/cylinder_mobility.csv and the table of benchmarks/cylinder_mobility.md.
Run: python benchmarks/cylinder_mobility.py [--out DIR] [--smoke]
``--smoke``: the scene's fast preset for 0.5 h per bath, laws current and reference only,
into a temporary folder unless ``--out`` is given (the numbers mean nothing).
"""
import argparse
import csv
import os
import tempfile
import time

import numpy as np

from ngsgel.inputs import MOBILITY_LAWS, salt_bath
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.scenes.cylinder import SCENE

HERE = os.path.dirname(os.path.abspath(__file__))
COLUMNS = ["mobility_law", "bath", "t_h", "V", "J_eq", "V_start", "remaining", "steps", "cpu_s"]


def run(law, smoke=False):
    """One cycle of the cylinder with ``law``; rows at the ends of the two baths."""
    over = {"mobility_law": law, "cycles": 1}
    if smoke:
        over.update(hours_high=0.5, hours_low=0.5)
    p = SCENE.resolve("fast" if smoke else "paper", over)
    model = SCENE.model(p)
    c0 = time.process_time()
    sim = SCENE.simulate(p, "axisymmetric", snapshots=False)
    cpu = time.process_time() - c0
    t, V = sim.series("t_h"), sim.series("volume_ratio")
    ends = [("0.2 M", p["hours_high"] - 0.15 * (not smoke), p["c_high"], 0.0),
            ("0.05 M", p["hours_high"] + p["hours_low"] - 0.3 * (not smoke), p["c_low"],
             p["hours_high"])]
    rows = []
    for bath, t_end, c, t_start in ends:
        J_eq = solve_equilibrium(model, salt_bath(c)).J
        V_end = float(np.interp(t_end, t, V))
        V_start = float(np.interp(t_start, t, V))
        rows.append({"mobility_law": law, "bath": bath, "t_h": t_end, "V": V_end, "J_eq": J_eq,
                     "V_start": V_start, "remaining": (V_end - J_eq) / (V_start - J_eq),
                     "steps": sim.stats.accepted, "cpu_s": cpu})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="folder of the CSV and the table "
                    "(default: benchmarks/, with --smoke a temporary folder)")
    ap.add_argument("--smoke", action="store_true", help="fast preset, 0.5 h per bath")
    args = ap.parse_args()
    out = args.out or (tempfile.mkdtemp() if args.smoke else HERE)
    os.makedirs(out, exist_ok=True)
    # the smoke run: the two extreme laws (the ordering check needs no more)
    laws = ("current", "reference") if args.smoke else MOBILITY_LAWS
    rows = [r for law in laws for r in run(law, args.smoke)]
    with open(os.path.join(out, "cylinder_mobility.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in r.items()})
    lines = ["# The cylinder with each solvent mobility law (issue 22, item 4)", "",
             "`python benchmarks/cylinder_mobility.py`: the scene's default axisymmetric "
             "section, one cycle (24 h in 0.2 M, 24 h back in 0.05 M). remaining = (V − J_eq) / "
             "(V_start − J_eq): the share of the bath's change still to come.", "",
             "| mobility law | bath | t [h] | V/V_dry | J_eq | remaining | steps | CPU s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mobility_law']} | {r['bath']} | {r['t_h']:.2f} | {r['V']:.4f} | "
                     f"{r['J_eq']:.4f} | {r['remaining']:.2e} | {r['steps']} | "
                     f"{r['cpu_s']:.1f} |")
    with open(os.path.join(out, "cylinder_mobility.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
