"""Benchmark 3 (paper Sec. 5.3, Fig. 9): a laterally confined gel after a 3x salt jump.

The Table 1 gel sits between two walls (lateral stretch 2), its bottom glued, its top open
to a 200 mM NaCl bath that becomes 600 mM at t = 0+. With slow ions (D_ion = 0.01 D1) the
incoming ions drag solvent in: the gel first *swells*, then shrinks to its new equilibrium.

The scene ``constrained`` holds the geometry, gel and protocol; from Python you pick a preset,
change settings, run, and get the probes as numpy arrays:

    python examples/constrained.py [--fast] [--out DIR]

Prints the largest swelling and the final displacement (against the homogeneous equilibrium
u_inf); writes DIR/series.csv, DIR/summary.json and DIR/u_top.png.
"""
import json
import os

from ngsgel import scenes


def main(fast=False, out="results/examples/constrained"):
    scene = scenes.get("constrained")
    p = scene.resolve("fast" if fast else "paper", {"c_ion": 200.0, "d": 1e-2})
    sim, u_inf, _ = scene.simulate(p, out=out)        # runs until equilibrium
    t, u = sim.series("t"), sim.series("u_top")       # D1 t / L0², displacement / L0
    result = {"max_swell": float(u.max()), "t_max_swell": float(t[u.argmax()]),
              "u_top_final": float(u[-1]), "u_inf": u_inf, "steps": len(t) - 1}
    scene.figure_single(t, u, u_inf, p, os.path.join(out, "u_top.png"))
    return result


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "constrained")), indent=2))
