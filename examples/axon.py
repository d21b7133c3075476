"""Benchmark 1 (paper Sec. 5.1, Figs. 3-4): an axon swells when the impermeable solute is
removed from its bath.

Plane-strain quarter disk of dry radius R0 = 1 um, equilibrated with Na+/K+/Cl- and 402.7 mM
of an impermeable solute (stretch 2.0003); at t = 0+ the solute is gone and the axon swells to
the stretch 2.6973 (docs/theory.md §8). The centre Na+ and Cl- overshoot their final values.

    python examples/axon.py [--fast] [--out DIR]

Prints initial/final stretch against the homogeneous equilibria and the centre Na+ peak;
writes DIR/series.csv, DIR/summary.json, DIR/vtk/axon.pvd (open in ParaView) and DIR/stretch.png.
"""
import json
import os

from ngsgel import scenes, solve_equilibrium
from ngsgel.scenes.axon import axon_baths


def main(fast=False, out="results/examples/axon"):
    scene = scenes.get("axon")
    p = scene.resolve("fast" if fast else "paper", {"reference": False, "figures": False})
    sim = scene.simulate(p, out=out, vtk=True)        # to equilibrium
    t, lam = sim.series("t"), sim.series("stretch")
    na = sim.series("C_Na_center")                     # nominal mM at the centre
    before, after = axon_baths()
    lam0 = solve_equilibrium(sim.model, before, "plane_strain").free_stretch
    lam_inf = solve_equilibrium(sim.model, after, "plane_strain").free_stretch
    result = {"stretch_initial": float(lam[0]), "lambda0": lam0,
              "stretch_final": float(lam[-1]), "lambda_inf": lam_inf,
              "C_Na_center_initial": float(na[0]), "C_Na_center_peak": float(na.max()),
              "C_Na_center_final": float(na[-1]), "t_final": float(t[-1])}
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(t[1:], lam[1:], label="FEM")
    ax.axhline(lam_inf, ls=":", color="0.4", label=f"λ∞ = {lam_inf:.4f}")
    ax.set_xlabel("D1 t / R0²")
    ax.set_ylabel("r(R0) / R0")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "stretch.png"), dpi=120)
    plt.close(fig)
    return result


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "axon")), indent=2))
