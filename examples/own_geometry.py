"""Your own gel on your own shape: a hollow gel sphere with a neutral solute.

What this shows, with nothing but the public API:

* a geometry drawn with ``netgen.occ`` whose boundaries carry *your* names
  ("outside", "cavity", "axis", "equator"), meshed and curved;
* a gel of your own (``Gel``) with three mobile species: Na+, Cl- and glucose, a
  neutral solute (valence z = 0) that enters the gel freely;
* a bath protocol of your own: the gel is equilibrated in 100 mM NaCl, then (t = 0) the
  bath is diluted to 30 mM NaCl with 200 mM glucose, then (t = t1) an impermeable solute
  (e.g. a large polymer, 40 mM) is added, which never enters the gel but draws water out;
* the two checks every user run should pass: **conservation** (the change of each
  species' amount in the gel equals what flowed in through the permeable face, columns
  ``amount_*`` and ``inflow_*`` of ``series.csv``) and **equilibrium** (the final state
  is the homogeneous free-swelling equilibrium of ``solve_equilibrium`` with the last bath).

The sphere (outer dry radius R = L0 = 1 mm, cavity radius 0.5 mm) is axisymmetric, so we
mesh its (r, z) quarter section: mesh x = r, mesh y = z. Only the outer surface touches the
bath; the cavity surface is traction free and impermeable (nothing named = natural BCs).

Run:  python examples/own_geometry.py [--fast] [--out DIR]   (NGSGEL_FAST=1 = --fast;
      default DIR results/examples/own_geometry)
Writes DIR/series.csv, DIR/summary.json, DIR/checks.json, DIR/own_geometry.png and
DIR/vtk/*.pvd (open in ParaView, "Warp By Vector" is not needed: the mesh is deformed).
"""
import json
import math
import os

import numpy as np

import ngsgel as g
from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation


def hollow_sphere_section(R=1.0, a=0.5, maxh=0.15, surface_maxh=0.05):
    """Quarter annulus a <= sqrt(r² + z²) <= R, r, z >= 0, with named boundaries."""
    import ngsolve
    from netgen.occ import ArcOfCircle, Face, OCCGeometry, Segment, Wire
    s = 1.0 / math.sqrt(2.0)
    equator = Segment((a, 0, 0), (R, 0, 0))
    outside = ArcOfCircle((R, 0, 0), (R * s, R * s, 0), (0, R, 0))
    axis = Segment((0, R, 0), (0, a, 0))
    cavity = ArcOfCircle((0, a, 0), (a * s, a * s, 0), (a, 0, 0))
    face = Face(Wire([equator, outside, axis, cavity]))
    face.name = "gel"
    for edge, name in zip(face.edges, ("equator", "outside", "axis", "cavity")):
        edge.name = name
        if name == "outside":
            edge.maxh = surface_maxh
    mesh = ngsolve.Mesh(OCCGeometry(face, dim=2).GenerateMesh(maxh=maxh))
    mesh.Curve(2)
    return mesh


def main(fast=False, out="results/examples/own_geometry"):
    gel = g.Gel(N_Omega=0.01, chi=0.3, C_f_mM=100.0, z_f=-1, D1=1e-9)       # SI inputs
    species = [g.Species("Na", +1, 2e-10), g.Species("Cl", -1, 2e-10),
               g.Species("Glc", 0, 1e-10)]                                  # z = 0: neutral
    model = g.Model(gel, species, L0=1e-3)                                   # lengths in mm
    start = g.Bath({"Na": 100.0, "Cl": 100.0, "Glc": 1.0})                    # mM
    diluted = g.Bath({"Na": 30.0, "Cl": 30.0, "Glc": 200.0})
    crowded = g.Bath({"Na": 30.0, "Cl": 30.0, "Glc": 200.0}, impermeable={"polymer": 40.0})
    t1 = 2.0                                                                 # L0²/D1 units
    protocol = Protocol(start, [(0.0, diluted), (t1, crowded)])

    mesh = hollow_sphere_section(maxh=0.25 if fast else 0.12,
                                 surface_maxh=0.08 if fast else 0.03)
    bcs = {"outside": "permeable", "axis": "fix_x", "equator": "fix_y"}      # cavity: free
    top = mesh(0.0, 1.0)                                                     # the pole

    def pole_z(sim):                      # deformed height of the pole, mm
        return 1.0 + sim.u(top)[1]

    def settled(sim):                     # after the last change, volume still to 1e-7
        if sim.t <= t1 or len(sim.rows) < 3:
            return False
        v0, v1 = sim.rows[-2]["volume"], sim.rows[-1]["volume"]
        return abs(v1 - v0) < 1e-7 * v1 and sim.rows[-1]["dt"] > 1.0

    sim = Simulation(mesh, model, "axisymmetric", bcs, protocol, probes={"pole_z": pole_z},
                     out=out, vtk=True, vtk_times=[0.1, 1.0, t1, 10.0, 100.0], vtk_land=True,
                     rtol=3e-3 if fast else 1e-3, dt0=1e-5, name="hollow_sphere")
    sim.run(t_end=1e4, stop_when=settled)

    # ---- checks ------------------------------------------------------------------------
    names = ["solvent", "Na", "Cl", "Glc"]
    conservation = {}
    for n in names:
        change = sim.series(f"amount_{n}") - sim.series(f"amount_{n}")[0]
        inflow = sim.series(f"inflow_{n}")
        scale = np.abs(change).max()
        conservation[n] = float(np.abs(change - inflow).max() / scale)
    dry = sim.dry_volume                                  # per radian
    eq = g.solve_equilibrium(model, crowded, "axisymmetric")
    final = sim.values                                    # volume, amounts of the last row
    equilibrium = {"J": abs(final["volume"] / dry - eq.J) / eq.J}
    for n, C in zip(names, eq.C):
        equilibrium[f"C_{n}"] = abs(final[f"amount_{n}"] / dry - C) / C
    checks = {"conservation_max_rel": conservation, "equilibrium_rel": equilibrium,
              "J_final": final["volume"] / dry, "J_equilibrium": eq.J,
              "J_initial": sim.rows[0]["volume"] / dry,
              "glucose_in_gel_mM_nominal": model.scales.conc_to_mM(final["amount_Glc"] / dry),
              "steps": sim.stats.accepted, "t_end": sim.t}
    with open(os.path.join(out, "checks.json"), "w") as f:
        json.dump(checks, f, indent=2)

    # ---- a figure ----------------------------------------------------------------------
    from ngsgel.plotting import plt
    t = sim.series("t")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(t[1:], sim.series("volume")[1:] / dry, label="FEM")
    ax.axhline(eq.J, ls=":", color="0.4", label=f"equilibrium, last bath (J = {eq.J:.3f})")
    ax.axvline(t1, color="0.7", lw=0.8)
    ax.set_xlabel("D1 t / L0²")
    ax.set_ylabel("V / V_dry")
    ax.set_title("hollow gel sphere: dilution, then an impermeable solute")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "own_geometry.png"), dpi=120)
    plt.close(fig)
    return checks


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "own_geometry")), indent=2))
