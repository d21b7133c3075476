"""Lagged vs fully implicit mobilities (issue 3, item 1): accuracy per second.

1D confined column (benchmark 3 at 200 mM -> 600 mM, d = 1e-2, 60 cells graded 1000), BDF2
with error control at three tolerances; error of max_swell against a tight implicit run
(rtol 1e-5). Writes benchmarks/mobility.csv and the table in benchmarks/mobility.md.
Run: python benchmarks/mobility.py [--out DIR] [--smoke]
``--smoke``: one coarse run of each mobility (8 cells, rtol 1e-2) against a coarse reference,
into a temporary folder unless ``--out`` is given (the numbers mean nothing).
"""
import argparse
import csv
import os
import tempfile
import time

import numpy as np

from ngsgel.scenes.constrained import SCENE

HERE = os.path.dirname(os.path.abspath(__file__))
# the study's column and error control, pinned (the scene's paper preset has since moved to
# grading 200 and an absolute displacement tolerance, benchmarks/constrained.md)
STUDY = {"n_cells": 60, "grading": 1000.0, "atol_u_rel": 0.0, "newton_tol": 1e-9,
         "figures": False}


def run(mobility, rtol, repeats=3, over=None):
    params = SCENE.resolve("paper", dict(STUDY, mobility=mobility, rtol=rtol,
                                         atol_u=rtol / 100, atol_mu=rtol / 10, **(over or {})))
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim, u_inf, _ = SCENE.simulate(params)
        walls.append(time.perf_counter() - t0)
    u = sim.series("u_top")
    return {"mobility": mobility, "rtol": rtol, "max_swell": float(u.max()),
            "steps": sim.stats.accepted, "newton": sim.stats.newton_iterations,
            "wall_s_median": float(np.median(walls))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder of mobility.csv and mobility.md (default: "
                    "benchmarks/; with --smoke a temporary folder)")
    ap.add_argument("--smoke", action="store_true", help="one coarse run per mobility")
    args = ap.parse_args()
    out = args.out or (tempfile.mkdtemp(prefix="mobility_smoke_") if args.smoke else HERE)
    os.makedirs(out, exist_ok=True)
    over, rtols, repeats = None, (1e-2, 1e-3, 1e-4), 3
    ref_rtol = 1e-5
    if args.smoke:
        over, rtols, repeats, ref_rtol = {"n_cells": 8}, (1e-2,), 1, 1e-3
    ref = run("implicit", ref_rtol, repeats=1, over=over)["max_swell"]
    rows = []
    for mobility in ("implicit", "lagged"):
        for rtol in rtols:
            r = run(mobility, rtol, repeats, over)
            r["error_max_swell"] = abs(r["max_swell"] - ref)
            rows.append(r)
            print(r)
    with open(os.path.join(out, "mobility.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out, "mobility.md"), "w") as f:
        f.write("# Lagged vs implicit mobilities (1D confined, 200 -> 600 mM, d = 1e-2)\n\n")
        if args.smoke:
            f.write("**--smoke: 8 cells, one tolerance; the numbers mean nothing.**\n\n")
        f.write(f"Reference max_swell (implicit, rtol {ref_rtol:g}): {ref:.6f}. Wall: median of "
                f"{repeats}.\n\n")
        f.write("| mobility | rtol | steps | Newton its | wall [s] | max_swell | error |\n")
        f.write("|---|---|---|---|---|---|---|\n")
        for r in rows:
            f.write(f"| {r['mobility']} | {r['rtol']:g} | {r['steps']} | {r['newton']} | "
                    f"{r['wall_s_median']:.2f} | {r['max_swell']:.5f} | {r['error_max_swell']:.2e} |\n")
    print(f"written {os.path.join(out, 'mobility.md')}")


if __name__ == "__main__":
    main()
