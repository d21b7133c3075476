"""Benchmark 2 (paper Sec. 5.2, Figs. 6-7): a gel cylinder in a bath cycled between 0.05 M
and 0.2 M NaCl.

The Table 1 gel, 5 mm x 10 mm as prepared, solved on its axisymmetric (r, z) quarter section
(symmetry on the axis and the mid-plane, the side and end faces permeable). It shrinks in the
high-salt bath and swells back in the low-salt one; in 24 h it gets only part of the way
(the paper's Fig. 7 shows it nearly at equilibrium: benchmarks/cylinder.md discusses why),
so the volume ratio lags the equilibrium values.

    python examples/cylinder.py [--fast] [--out DIR]

``--fast``: the scene's fast preset (a coarse section with 4 boundary layers) and 2 h instead
of 24 h per bath: the shape of the curve in seconds, not the paper's numbers. Prints the
volume ratio V/V_dry at the start and at the end of each bath and the equilibrium values;
writes DIR/series.csv, DIR/summary.json, DIR/vtk/cylinder_axisymmetric.pvd and DIR/volume.png.
"""
import json
import os

import numpy as np

from ngsgel import scenes, solve_equilibrium, salt_bath


def main(fast=False, out="results/examples/cylinder"):
    scene = scenes.get("cylinder")
    short = {"hours_high": 2.0, "hours_low": 2.0, "cycles": 1} if fast else {}
    p = scene.resolve("fast" if fast else "paper", short)
    sim = scene.simulate(p, out=out, vtk=True, snapshots=False)
    th, V = sim.series("t_h"), sim.series("volume_ratio")   # hours, V / V_dry
    jumps = [sim.model.scales.time_to_h(t) for t in sim.protocol.jump_times] + [th[-1]]
    ends = [float(V[int(np.argmin(abs(th - h)))]) for h in jumps[1:]]
    result = {"volume_ratio_initial": float(V[0]), "volume_ratio_end_of_each_bath": ends,
              "J_equilibrium_low": solve_equilibrium(sim.model, salt_bath(p["c_low"])).J,
              "J_equilibrium_high": solve_equilibrium(sim.model, salt_bath(p["c_high"])).J,
              "hours": float(th[-1]), "steps": len(th) - 1}
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(th, V)
    for key, ls in (("J_equilibrium_low", ":"), ("J_equilibrium_high", "--")):
        ax.axhline(result[key], color="0.5", ls=ls, lw=1, label=key)
    ax.set_xlabel("t [h]")
    ax.set_ylabel("V / V_dry")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "volume.png"), dpi=120)
    plt.close(fig)
    return result


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "cylinder")), indent=2))
