"""Benchmark 4 (paper Sec. 5.4, Fig. 12): a gel beam that is permeable on one face only
bends when the salt of its bath rises from 0.2 M to 0.24 M.

Table 1 gel, dry width W = L0, length 10 W, in plane strain (the Y-Z section of the paper's
beam; mesh x = Y, mesh y = Z). Only the face Y = W ("right") touches the bath; the others
are covered by an impermeable film. The bottom rests on rollers (u_z = 0) with the corner
point "support" held in Y. Probe u2: Y displacement of the top-left corner "tip", over W.
With slow ions (D_ion = 0.001 D1) the ions entering at the right face drag solvent in and the
beam first bends to the LEFT (u2 < 0), then to the right as solvent leaves, then back straight.

Built directly from ``ngsgel.geometries.beam_section`` and ``Simulation``: the whole recipe
for a user's own 2D body in ~30 lines.

    python examples/beam.py [--fast] [--out DIR]

``--fast``: a coarse mesh (4 boundary layers), rtol 3e-3, and the run stops once the beam is
on its way back from the right bend (u2 < 0.9 of its peak). Prints the extreme bending to
either side and the final u2; writes DIR/series.csv, DIR/summary.json, DIR/vtk/beam.pvd and
DIR/u2.png.
"""
import json
import os

import ngsgel as g
from ngsgel.geometries import beam_section
from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation


def beam_simulation(d=1e-3, cross_diffusion=True, fast=False, out=None, vtk_times=None):
    """The beam's Simulation (not run yet); ``vtk_times``: VTK frames there, the steps land
    on them (None: no VTK)."""
    D1 = 4.69e-8
    model = g.Model(g.table1_gel(D1=D1), g.nacl(d * D1, d * D1), L0=1e-3,
                    cross_diffusion=cross_diffusion)
    layers = [0.004 * 1.8 ** k for k in range(4 if fast else 8)]   # thickness of each layer
    mesh = beam_section(width=1.0, length=10.0, maxh=0.6 if fast else 0.25,
                        boundary_maxh=0.3 if fast else 0.1, boundary_layer=layers)
    bcs = {"bottom": "fix_y", "right": "permeable", "support": "fix_x"}
    tip = mesh(0.0, 10.0)
    sim = Simulation(mesh, model, "plane_strain", bcs,
                     Protocol.step(g.salt_bath(200.0), g.salt_bath(240.0)),
                     probes={"u2": lambda s: s.u(tip)[0]}, out=out,
                     vtk=vtk_times is not None, vtk_times=vtk_times or (), vtk_land=True,
                     rtol=3e-3 if fast else 1e-3, dt0=1e-6, name="beam")
    return sim


def main(fast=False, out="results/examples/beam"):
    sim = beam_simulation(fast=fast, out=out, vtk_times=[1e-3, 1e-2, 0.1, 1, 10, 100, 1e3])

    def straight_again(s):            # after the left and the right bend, back to straight
        u2 = s.series("u2")
        right = u2[u2.argmin():].max()          # the right bend follows the left one
        back = 0.9 * right if fast else 1e-4    # fast: stop once it turns back
        return u2.min() < -1e-3 and right > 1e-3 and u2[-1] < back

    sim.run(t_end=1e6, stop_when=straight_again)
    t, u2 = sim.series("t"), sim.series("u2")
    i = int(u2.argmin())
    j = i + int(u2[i:].argmax())
    result = {"u2_left": float(u2[i]), "t_left": float(t[i]),
              "u2_right": float(u2[j]), "t_right": float(t[j]),
              "u2_final": float(u2[-1]), "t_final": float(t[-1]),
              "elements": sim.mesh.ne, "steps": len(t) - 1}
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(t[1:], u2[1:])
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("D1 t / W²")
    ax.set_ylabel("u2 / W (top-left corner)")
    ax.set_title("beam, 0.2 M -> 0.24 M NaCl, D_ion = 0.001 D1")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "u2.png"), dpi=120)
    plt.close(fig)
    return result


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "beam")), indent=2))
