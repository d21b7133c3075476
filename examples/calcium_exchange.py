"""Na⁺ → Ca²⁺ exchange collapses a polyanion gel bead (divalent counter-ions).

What this shows, with nothing but the public API:

* a divalent mobile ion (``Species("Ca", +2, D)``): electroneutrality has no closed form, so
  ngsgel carries the electric potential φ as a field of the step (docs/theory.md §4b);
* a strongly charged, poorly solvated gel (a polyacrylate-like bead: 1 M fixed charge, χ =
  0.55) equilibrated in 10 mM NaCl, then (t = 0) 5 mM CaCl₂ is added to the bath: each Ca²⁺
  replaces two Na⁺ as counter-ion, the gel holds fewer ions and loses about half its volume;
* the Donnan enrichment of the divalent ion: inside, c_Ca / c̄_Ca = (c_Na / c̄_Na)²;
* the checks every run should pass: conservation of every species and the equilibrium of
  ``solve_equilibrium`` with the last bath.

A bead of dry radius 0.1 mm, radially symmetric (kinematics "spherical", a 1D mesh).

Run:  python examples/calcium_exchange.py [--fast] [--out DIR]   (NGSGEL_FAST=1 = --fast;
      default DIR results/examples/calcium_exchange)
Writes DIR/series.csv, DIR/summary.json, DIR/checks.json and DIR/calcium_exchange.png.
"""
import json
import os

import numpy as np

import ngsgel as g
from ngsgel.geometries import interval
from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation


def main(fast=False, out="results/examples/calcium_exchange"):
    gel = g.Gel(N_Omega=0.002, chi=0.55, C_f_mM=1000.0, z_f=-1, D1=1e-8)
    species = [g.Species("Na", +1, 1.33e-9), g.Species("Ca", +2, 0.79e-9),
               g.Species("Cl", -1, 2.03e-9)]
    model = g.Model(gel, species, L0=1e-4)                       # lengths in 0.1 mm
    sodium = g.Bath({"Na": 10.0, "Ca": 1e-4, "Cl": 10.0002})    # a trace of Ca²⁺
    calcium = g.Bath({"Na": 10.0, "Ca": 5.0, "Cl": 20.0})
    sc = model.scales
    mesh = interval(1.0, 30 if fast else 80, 10.0)
    surface = mesh(1.0)

    def radius_mm(sim):
        return 0.1 * (1.0 + sim.u(surface))

    sim = Simulation(mesh, model, "spherical", {"bottom": "fix", "top": "permeable"},
                     Protocol.step(sodium, calcium), probes={"radius_mm": radius_mm},
                     out=out, rtol=3e-3 if fast else 1e-3, dt0=sc.time_from_s(1e-3),
                     time_unit=("t_s", sc.time_to_s), name="calcium_exchange")
    sim.run(t_end=sc.time_from_s(1e5))

    # ---- checks ------------------------------------------------------------------------
    names = ["solvent"] + list(model.names)
    conservation = {}
    for n in names:
        change = sim.series(f"amount_{n}") - sim.series(f"amount_{n}")[0]
        conservation[n] = float(np.abs(change - sim.series(f"inflow_{n}")).max()
                                / np.abs(change).max())
    dry = sim.dry_volume
    eq0 = g.solve_equilibrium(model, sodium, "3d")
    eq = g.solve_equilibrium(model, calcium, "3d")
    final = sim.values
    equilibrium = {"J": abs(final["volume"] / dry - eq.J) / eq.J}
    for n, C in zip(names, eq.C):
        equilibrium[f"C_{n}"] = abs(final[f"amount_{n}"] / dry - C) / C
    inside = eq.true_mM(model)
    checks = {"conservation_max_rel": conservation, "equilibrium_rel": equilibrium,
              "J_initial": sim.rows[0]["volume"] / dry, "J_final": final["volume"] / dry,
              "J_equilibrium_Na": eq0.J, "J_equilibrium_Ca": eq.J,
              "enrichment_Na": inside["Na"] / 10.0, "enrichment_Ca": inside["Ca"] / 5.0,
              "t_half_s": float(np.interp(0.5 * (eq0.J + eq.J),
                                          (sim.series("volume") / dry)[::-1],
                                          sim.series("t_s")[::-1])),
              "steps": sim.stats.accepted}
    with open(os.path.join(out, "checks.json"), "w") as f:
        json.dump(checks, f, indent=2)

    # ---- a figure ----------------------------------------------------------------------
    from ngsgel.plotting import plt
    t = sim.series("t_s")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(t[1:], sim.series("volume")[1:] / dry, label="FEM (1D spherical)")
    ax.axhline(eq.J, ls=":", color="0.4", label=f"equilibrium with 5 mM CaCl2 (J = {eq.J:.2f})")
    ax.axhline(eq0.J, ls="--", color="0.6", label=f"equilibrium in 10 mM NaCl (J = {eq0.J:.2f})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V / V_dry")
    ax.set_title("Na+ -> Ca2+ exchange collapses a polyanion bead")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "calcium_exchange.png"), dpi=120)
    plt.close(fig)
    return checks


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "calcium_exchange")), indent=2))
