"""Lagged vs fully implicit mobilities (issue 3, item 1): accuracy per second.

1D confined column (benchmark 3 at 200 mM -> 600 mM, d = 1e-2, 60 cells graded 1000), BDF2
with error control at three tolerances; error of max_swell against a tight implicit run
(rtol 1e-5). Writes benchmarks/mobility.csv and the table in benchmarks/mobility.md.
Run: python benchmarks/mobility.py
"""
import csv
import os
import time

import numpy as np

import ngsgel.simulation as simulation
from ngsgel.scenes.constrained import SCENE

HERE = os.path.dirname(os.path.abspath(__file__))


def run(mobility, rtol, repeats=3):
    params = SCENE.resolve("paper", {"figures": False, "rtol": rtol, "atol_u": rtol / 100,
                                      "atol_mu": rtol / 10})
    orig = simulation.Simulation.__init__

    def init(self, *a, **kw):
        kw["mobility"] = mobility
        orig(self, *a, **kw)
    simulation.Simulation.__init__ = init
    try:
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            sim, u_inf, _ = SCENE.simulate(params)
            walls.append(time.perf_counter() - t0)
    finally:
        simulation.Simulation.__init__ = orig
    u = sim.series("u_top")
    return {"mobility": mobility, "rtol": rtol, "max_swell": float(u.max()),
            "steps": sim.stepper.stats.accepted, "newton": sim.stepper.stats.newton_iterations,
            "wall_s_median": float(np.median(walls))}


def main():
    ref = run("implicit", 1e-5, repeats=1)["max_swell"]
    rows = []
    for mobility in ("implicit", "lagged"):
        for rtol in (1e-2, 1e-3, 1e-4):
            r = run(mobility, rtol)
            r["error_max_swell"] = abs(r["max_swell"] - ref)
            rows.append(r)
            print(r)
    with open(os.path.join(HERE, "mobility.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(HERE, "mobility.md"), "w") as f:
        f.write("# Lagged vs implicit mobilities (1D confined, 200 -> 600 mM, d = 1e-2)\n\n")
        f.write(f"Reference max_swell (implicit, rtol 1e-5): {ref:.6f}. Wall: median of 3.\n\n")
        f.write("| mobility | rtol | steps | Newton its | wall [s] | max_swell | error |\n")
        f.write("|---|---|---|---|---|---|---|\n")
        for r in rows:
            f.write(f"| {r['mobility']} | {r['rtol']:g} | {r['steps']} | {r['newton']} | "
                    f"{r['wall_s_median']:.2f} | {r['max_swell']:.5f} | {r['error_max_swell']:.2e} |\n")


if __name__ == "__main__":
    main()
