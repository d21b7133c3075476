"""Benchmark 2: cylinder under cyclic ionic strength (paper Sec. 5.2, Figs. 5–7).

AAm/DMAEA-Q gel of Table 1 in NaCl; as prepared 5 mm in diameter and 10 mm long with
J = 3.215 w.r.t. the dry gel, so the dry cylinder is that size / 3.215^(1/3). Equilibrated
at 0.05 M, then 0.2 M for 24 h, 0.05 M for 24 h, … All outer surfaces permeable.
Default: the axisymmetric (r, z) quarter section; ``model=3d`` the paper's 1/8 model.
Lengths in mm (L0 = 1 mm), times reported in hours.
"""
import csv
import os

import numpy as np

from ..inputs import Model, table1_gel, nacl, salt_bath
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium
from ._base import Scene, Setting, write_json

J_PREPARED = 3.215
SNAPSHOTS_H = (0.0, 3.97, 23.85, 24.25, 47.7)


class Cylinder(Scene):
    name = "cylinder"
    title = "cylinder under cyclic ionic strength 0.05 M <-> 0.2 M (paper Sec. 5.2, Figs. 5-7)"
    settings = {
        "model": Setting("axisymmetric", "", "axisymmetric quarter section or 3d 1/8 model",
                         choices=("axisymmetric", "3d")),
        "cycles": Setting(2, "", "number of (0.2 M, 0.05 M) cycles", low=1, high=1000),
        "c_low": Setting(50.0, "mM", "low ionic strength (initial bath)", low=1e-3, high=5000.0),
        "c_high": Setting(200.0, "mM", "high ionic strength", low=1e-3, high=5000.0),
        "hours_high": Setting(24.0, "h", "time in the high-salt bath", low=1e-6, high=1e5),
        "hours_low": Setting(24.0, "h", "time in the low-salt bath", low=1e-6, high=1e5),
        "diameter_mm": Setting(5.0, "mm", "as-prepared diameter", low=1e-3, high=1e4),
        "length_mm": Setting(10.0, "mm", "as-prepared length", low=1e-3, high=1e4),
        "D1": Setting(4.69e-8, "m^2/s", "solvent diffusivity", low=1e-15, high=1.0),
        "D_ion": Setting(5e-10, "m^2/s", "Na+ and Cl- diffusivity", low=1e-15, high=1.0),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "maxh": Setting(0.4, "mm (dry)", "mesh size", low=1e-3, high=10.0),
        "boundary_maxh": Setting(0.08, "mm (dry)", "mesh size at the permeable faces",
                                 low=1e-4, high=10.0),
        "layers": Setting(8, "", "boundary layers (quads, growth 1.6) at the permeable faces",
                          low=0, high=40),
        "layer0": Setting(0.002, "mm (dry)", "thickness of the first boundary layer",
                          low=1e-6, high=1.0),
        "rtol": Setting(1e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-4, "mm", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14, high=1.0),
        "dt0_s": Setting(0.02, "s", "first step after each bath change", low=1e-12, high=1e4),
    }
    presets = {"fast": {"maxh": 0.8, "boundary_maxh": 0.25, "rtol": 3e-3, "cycles": 1,
                        "layers": 6, "layer0": 0.004},
               "paper": {}}

    def model(self, p):
        return Model(table1_gel(D1=p["D1"]), nacl(p["D_ion"], p["D_ion"]), L0=1e-3,
                     cross_diffusion=p["cross_diffusion"])

    def simulate(self, p, out=None, vtk=False, quiet=True, snapshots=True):
        from .. import geometries as geo
        model = self.model(p)
        sc = model.scales
        shrink = J_PREPARED ** (1.0 / 3.0)
        R, H2 = 0.5 * p["diameter_mm"] / shrink, 0.5 * p["length_mm"] / shrink   # dry, mm
        low, high = salt_bath(p["c_low"]), salt_bath(p["c_high"])
        prot = Protocol.cycle(low, high, low, sc.time_from_h(p["hours_high"]),
                              sc.time_from_h(p["hours_low"]), p["cycles"])
        if p["model"] == "axisymmetric":
            layers = list(np.cumsum(p["layer0"] * 1.6 ** np.arange(p["layers"]))) \
                if p["layers"] else None
            mesh = geo.cylinder_section(R, H2, maxh=p["maxh"], boundary_maxh=p["boundary_maxh"],
                                        boundary_layer=layers)
            bcs = {"axis": "fix_x", "midplane": "fix_y", "side": "permeable", "end": "permeable"}
        else:
            mesh = geo.cylinder_eighth(R, H2, maxh=p["maxh"], boundary_maxh=p["boundary_maxh"])
            bcs = {"x0": "fix_x", "y0": "fix_y", "z0": "fix_z", "side": "permeable",
                   "end": "permeable"}
        sim = Simulation(mesh, model, p["model"], bcs, prot, out=out, vtk=vtk, quiet=quiet,
                         rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=sc.time_from_s(p["dt0_s"]), name="cylinder")
        dry_volume = sim.problem.integrate(1.0)
        sim.probes["t_h"] = lambda s: sc.time_to_h(s.t)
        sim.probes["volume_ratio"] = lambda s: s.standard_values_cache["volume"] / dry_volume
        sim.probes["volume_ratio_prepared"] = lambda s: s.probes["volume_ratio"](s) / J_PREPARED
        sim.snapshots = {}
        t_end = prot.jump_times[-1] + sc.time_from_h(p["hours_low"])
        t_snap = [sc.time_from_h(h) for h in SNAPSHOTS_H if sc.time_from_h(h) < t_end]

        def snapshot(s, t):
            if snapshots and any(abs(t - ts) <= 1e-9 * max(1.0, ts) for ts in t_snap):
                s.snapshots[round(sc.time_to_h(t), 6)] = self._section_J(s)

        sim.run(t_end, t_out=t_snap + prot.jump_times[1:], on_output=snapshot)
        return sim

    @staticmethod
    def _section_J(sim):
        """Deformed positions and J at the vertices of the (r, z) section (or z = 0 face in 3D)."""
        mesh = sim.mesh
        u = sim.problem.gf.components[0]
        J = sim.problem.state_cf(sim.problem.gf)["J"]
        pts, vals = [], []
        for v in mesh.vertices:
            p = v.point
            if mesh.dim == 3 and abs(p[1]) > 1e-9:      # the y = 0 plane: the (x, z) section
                continue
            mp = mesh(*p)
            d = u(mp)
            if mesh.dim == 2:
                pts.append((p[0] + d[0], p[1] + d[1]))
            else:
                pts.append((p[0] + d[0], p[2] + d[2]))
            vals.append(J(mp))
        return np.array(pts), np.array(vals)

    def run(self, p, out, *, vtk=True, quiet=True):
        sim = self.simulate(p, out=out, vtk=vtk, quiet=quiet)
        model = sim.model
        J_low = solve_equilibrium(model, salt_bath(p["c_low"])).J
        J_high = solve_equilibrium(model, salt_bath(p["c_high"])).J
        th, V = sim.series("t_h"), sim.series("volume_ratio")
        jumps_h = [model.scales.time_to_h(t) for t in sim.protocol.jump_times]
        ends = {}
        for k, tj in enumerate(jumps_h[1:] + [th[-1]]):     # value just before each change
            i = int(np.argmin(abs(th - tj)))
            ends[f"end_of_segment_{k + 1}_h{tj:g}"] = float(V[i])
        s = sim.summary
        s.update({"settings": p, "J_equilibrium_low": J_low, "J_equilibrium_high": J_high,
                  "volume_ratio_initial": float(V[0]), "volume_ratio_final": float(V[-1]),
                  "volume_ratio_min": float(V.min()), "volume_ratio_max": float(V.max()),
                  "segment_end_values": ends})
        write_json(os.path.join(out, "summary.json"), s)
        self.figures(sim, out, J_low, J_high)
        return s

    def figures(self, sim, out, J_low, J_high):
        from ..plotting import plt
        from ..cli import cmd_equilibrium   # Fig. 5 belongs to this benchmark's figure set
        import argparse
        cmd_equilibrium(argparse.Namespace(out=out, c_min=1.0, c_max=1000.0, n=61,
                                           prepared_J=J_PREPARED, quiet=True))
        th, V = sim.series("t_h"), sim.series("volume_ratio")
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(th, V, "-", label=f"{sim.problem.kin.name}")
        ax.axhline(J_low, color="0.5", ls=":", lw=1, label=f"J(c_low) = {J_low:.2f}")
        ax.axhline(J_high, color="0.5", ls="--", lw=1, label=f"J(c_high) = {J_high:.2f}")
        ax.set_xlabel("t [h]")
        ax.set_ylabel("V / V_dry")
        ax.set_title("Fig. 7: volume under cycling")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "fig7.png"), dpi=130)
        plt.close(fig)
        snaps = sim.snapshots
        if snaps:
            import matplotlib.tri as mtri
            vmin = min(v.min() for _, v in snaps.values())
            vmax = max(v.max() for _, v in snaps.values())
            fig, axes = plt.subplots(1, len(snaps), figsize=(3 * len(snaps), 4.2), squeeze=False)
            for ax, (h, (pts, vals)) in zip(axes[0], sorted(snaps.items())):
                tri = mtri.Triangulation(pts[:, 0], pts[:, 1])
                im = ax.tripcolor(tri, vals, shading="gouraud", vmin=vmin, vmax=vmax, cmap="viridis")
                ax.set_aspect("equal")
                ax.set_title(f"t = {h:g} h", fontsize=9)
                ax.set_xlabel("r [mm]")
            axes[0][0].set_ylabel("z [mm]")
            fig.colorbar(im, ax=list(axes[0]), label="swelling ratio J")
            fig.suptitle("Fig. 6: J on the (r, z) section, deformed")
            fig.savefig(os.path.join(out, "fig6.png"), dpi=130)
            plt.close(fig)
            with open(os.path.join(out, "fig6.csv"), "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["t_h", "r_mm", "z_mm", "J"])
                for h, (pts, vals) in sorted(snaps.items()):
                    for (r, z), J in zip(pts, vals):
                        w.writerow([h, f"{r:.6g}", f"{z:.6g}", f"{J:.6g}"])


SCENE = Cylinder()
