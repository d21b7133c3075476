"""A neutral gel (no ions): a long rod swells when the bath's osmotic pressure drops.

What this shows, with nothing but the public API:

* a neutral gel is ``Model(gel, ())``: no mobile species, C_f = 0; only the solvent moves;
* the bath's solvent potential μ̄1 = −Σ c̄ is set by an impermeable solute (``Bath({},
  {"polymer": c})``: it never enters the gel), here μ̄1 = −0.01 kT before t = 0 and 0 after
  (pure solvent) — the Hong et al. 2008 gel, NΩ = 1e-3, χ = 0.4;
* a long rod, radially symmetric with a free uniform axial stretch λz and zero net axial force
  (kinematics "long_cylinder"; ``series.csv`` gets ``lambda_z`` and ``axial_force``);
* the three solvent mobility laws (``Model(..., mobility_law=...)``, docs/theory.md §5b): how
  much faster "reference" (C I) and "constant" (J Cg⁻¹) swell than "current" (C Cg⁻¹).

Run:  python examples/neutral_gel.py [--fast] [--out DIR]   (NGSGEL_FAST=1 = --fast;
      default DIR results/examples/neutral_gel)
Writes DIR/<law>/series.csv, DIR/checks.json and DIR/neutral_gel.png.
"""
import json
import os

import numpy as np

import ngsgel as g
from ngsgel.geometries import interval
from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation

LAWS = ("current", "constant", "reference")


def main(fast=False, out="results/examples/neutral_gel"):
    checks = {}
    curves = {}
    for law in LAWS:
        model = g.Model(g.Gel(N_Omega=1e-3, chi=0.4, D1=1e-9), (), mobility_law=law)
        c_polymer = model.scales.conc_to_mM(0.01)         # μ̄1 = −0.01 kT, in mM
        before, after = g.Bath({}, {"polymer": c_polymer}), g.Bath({})
        mesh = interval(1.0, 30 if fast else 100, 50.0)
        surface = mesh(1.0)
        sim = Simulation(mesh, model, "long_cylinder", {"bottom": "fix", "top": "permeable"},
                         Protocol.step(before, after), out=os.path.join(out, law),
                         probes={"a": lambda s: 1.0 + s.u(surface)},
                         rtol=1e-3 if fast else 1e-4, dt0=1e-6, name="rod")
        sim.run(t_end=1e6, land_at=[1.0, 10.0, 100.0])
        eq = g.solve_equilibrium(model, after, "long_cylinder")
        t = sim.series("t")
        at = {f"a_t{tt:g}": float(sim.series("a")[np.argmin(np.abs(t - tt))])
              for tt in (1.0, 10.0, 100.0)}
        checks[law] = {"a_initial": float(sim.series("a")[0]), **at,
                       "a_final": float(sim.series("a")[-1]),
                       "lambda_z_final": float(sim.series("lambda_z")[-1]),
                       "free_stretch": eq.free_stretch,
                       "max_abs_axial_force": float(np.abs(sim.series("axial_force")).max()),
                       "steps": sim.stats.accepted}
        curves[law] = (t, sim.series("a"), sim.series("lambda_z"))
    with open(os.path.join(out, "checks.json"), "w") as f:
        json.dump(checks, f, indent=2)

    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for (law, (t, a, lz)), colour in zip(curves.items(), ("C0", "C1", "C2")):
        ax.semilogx(t[1:], a[1:], "-", color=colour, label=f"a ({law})")
        ax.semilogx(t[1:], lz[1:], "--", color=colour, label=f"λz ({law})")
    ax.set_xlabel("D1 t / R²")
    ax.set_ylabel("stretch w.r.t. dry")
    ax.set_title("neutral gel rod: μ̄1 −0.01 → 0 kT")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "neutral_gel.png"), dpi=120)
    plt.close(fig)
    return checks


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "neutral_gel")), indent=2))
