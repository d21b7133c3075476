"""Benchmark 2: cylinder under cyclic ionic strength (paper Sec. 5.2, Figs. 5–7).

AAm/DMAEA-Q gel of Table 1 in NaCl; as prepared 5 mm in diameter and 10 mm long with
J = 3.215 w.r.t. the dry gel, so the dry cylinder is that size / 3.215^(1/3). Equilibrated
at 0.05 M, then 0.2 M for 24 h, 0.05 M for 24 h, … All outer surfaces permeable.
``model=axisymmetric`` (default): the (r, z) quarter section; ``model=3d``: the paper's 1/8
model, on the same netgen section revolved in ``sectors_3d`` sectors (``mesh_3d=revolved``:
hexahedra that keep its boundary layers, curved to order 2) or on netgen's tetrahedra
(``mesh_3d=tetrahedral``); ``model=both``: both, in ``out/axisymmetric`` and ``out/3d``, and
their comparison.
Lengths in mm (L0 = 1 mm), times reported in hours.  benchmarks/cylinder.md: the mesh and
tolerance studies behind the defaults.
"""
import csv
import dataclasses
import os

import numpy as np

from ..inputs import (Model, table1_gel, nacl, salt_bath, MOBILITY_LAWS, TABLE1_D1,
                      TABLE1_PREPARED_J as J_PREPARED)
from ..protocol import Protocol
from ..simulation import Simulation
from ..equilibrium import solve_equilibrium, write_fig5
from ..observers import Timed, write_json
from ..plotting import Section
from ..distributed import distribute, output
from ._base import Scene, Setting, Job, jacobian_setting
from ..files import atomic_file, save_figure

SNAPSHOTS_H = (0.0, 3.97, 23.85, 24.25, 47.7)
MODELS = ("axisymmetric", "3d")
MODEL_WORDS = {"axisymmetric": "axisymmetric", "3d": "3D"}
TABLE1 = table1_gel()


class Snapshots(Timed):
    """Fig. 6's data at its times (the steps land on them): J on the deformed (r, z) section
    (the y = 0 face in 3D), element by element, and J at the centre and the corner."""
    key = "fig6"

    def __init__(self, times_h, scales, points):
        super().__init__([scales.time_from_h(h) for h in times_h], land=True)
        self.scales, self.points = scales, points
        self.section = None
        self.frames = {}         # hours -> {"xy": array, "J": array, "centre": J, "corner": J}

    def start(self, sim, resumed=False):
        # the section's triangles depend on the mesh only: a resumed run rebuilds them
        mesh = sim.mesh
        self.section = Section(mesh) if mesh.dim == 2 else Section(mesh, "y0", (0, 2))
        super().start(sim, resumed)

    def act(self, sim):
        J = sim.fields["J"]
        xy, vals = self.section.sample(sim.u, J)
        frame = {"xy": xy, "J": vals}
        frame.update({k: float(sim.at(*X)(J)) for k, X in self.points.items()})
        self.frames[round(self.scales.time_to_h(sim.t), 6)] = frame

    def state_dict(self):
        return {"next": self._next, "frames": {str(h): f for h, f in self.frames.items()}}

    def load_state(self, state):
        self._next = int(state["next"])
        self.frames = {float(h): f for h, f in state["frames"].items()}


def _layers(p, n=None):
    """Thicknesses of the boundary layers: layer0 · growth^k, at most layer_max.

    They must reach the depth the bath change penetrates in the hours of interest (about
    0.6 mm of the dry gel in 24 h here), finely near the surface: consistent-mass FEM
    overshoots where an element is thicker than the diffusion length (benchmarks/cylinder.md)."""
    n = p["layers"] if n is None else n
    if not n:
        return None
    return [min(p["layer0"] * p["layer_growth"] ** k, p["layer_max"]) for k in range(n)]


class Cylinder(Scene):
    name = "cylinder"
    title = "cylinder under cyclic ionic strength 0.05 M <-> 0.2 M (paper Sec. 5.2, Figs. 5-7)"
    settings = {
        "model": Setting("axisymmetric", "", "axisymmetric quarter section, 3d 1/8 model, or both",
                         choices=("axisymmetric", "3d", "both")),
        "cycles": Setting(2, "", "number of (0.2 M, 0.05 M) cycles", low=1, high=1000),
        "c_low": Setting(50.0, "mM", "low ionic strength (initial bath)", low=1e-3, high=5000.0),
        "c_high": Setting(200.0, "mM", "high ionic strength", low=1e-3, high=5000.0),
        "hours_high": Setting(24.0, "h", "time in the high-salt bath", low=1e-6, high=1e6),
        "hours_low": Setting(24.0, "h", "time in the low-salt bath", low=1e-6, high=1e6),
        "diameter_mm": Setting(5.0, "mm", "as-prepared diameter", low=1e-3, high=1e4),
        "length_mm": Setting(10.0, "mm", "as-prepared length", low=1e-3, high=1e4),
        "D1": Setting(TABLE1_D1, "m^2/s", "solvent diffusivity", low=1e-15, high=1.0),
        "D_ion": Setting(5e-10, "m^2/s", "Na+ and Cl- diffusivity", low=1e-15, high=1.0),
        "cross_diffusion": Setting(True, "", "Maxwell-Stefan solvent-ion drag"),
        "mobility_law": Setting("current", "", "solvent mobility law (docs/theory.md §5b; "
                                "benchmarks/cylinder.md: how far each is from equilibrium)",
                                choices=MOBILITY_LAWS),
        # gel constants: Table 1 by default (settable, e.g. from `ngsgel fit equilibrium`)
        "N_Omega": Setting(TABLE1.N_Omega, "", "chain density x Omega", low=1e-12, high=10.0),
        "chi": Setting(TABLE1.chi, "", "Flory-Huggins parameter", low=-10.0, high=10.0),
        "C_f_mM": Setting(TABLE1.C_f_mM, "mM", "fixed charge per dry volume", low=0.0,
                          high=1e5),
        "maxh": Setting(0.8, "mm (dry)", "mesh size (axisymmetric)", low=1e-3, high=10.0),
        "boundary_maxh": Setting(0.25, "mm (dry)", "mesh size along the permeable faces "
                                 "(axisymmetric)", low=1e-4, high=10.0),
        "mesh_3d": Setting("revolved", "", "3d mesh: the axisymmetric section revolved in "
                           "sectors_3d sectors (hexahedra, prisms), or netgen's tetrahedra with "
                           "prism layers", choices=("revolved", "tetrahedral")),
        "sectors_3d": Setting(2, "", "sectors of the revolved 3d mesh over 90 degrees", low=1,
                              high=64),
        "maxh_3d": Setting(0.8, "mm (dry)", "mesh size (tetrahedral 3d mesh)", low=1e-3,
                           high=10.0),
        "boundary_maxh_3d": Setting(0.4, "mm (dry)", "mesh size on the permeable faces "
                                    "(tetrahedral 3d mesh)", low=1e-4, high=10.0),
        "layers": Setting(8, "", "boundary layers at the permeable faces (quads of the "
                          "section, hexahedra of the revolved 3d mesh)", low=0, high=40),
        "layers_3d": Setting(5, "", "boundary layers (prisms) of the tetrahedral 3d mesh",
                             low=0, high=40),
        "layer0": Setting(0.004, "mm (dry)", "thickness of the first boundary layer",
                          low=1e-6, high=1.0),
        "layer_growth": Setting(2.0, "", "thickness ratio of successive boundary layers",
                                low=1.0, high=10.0),
        "layer_max": Setting(0.125, "mm (dry)", "largest boundary-layer thickness",
                             low=1e-6, high=1.0),
        "rtol": Setting(1e-2, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-3, "mm", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-3, "kT", "absolute chemical-potential tolerance", low=1e-14, high=1.0),
        "newton_tol": Setting(1e-9, "kT, mm", "Newton tolerance (max-norm of the error left)",
                              low=1e-14, high=1e-3),
        "dt0_s": Setting(0.3, "s", "first step after each bath change", low=1e-12, high=1e4),
        # (keep is ~10-20 % faster here, benchmarks/jacobian.md, but a run resumed from its
        # checkpoint would not repeat the uninterrupted one bit for bit: the factorisation it
        # carries across steps is not in the checkpoint)
        "jacobian": jacobian_setting("reuse"),
    }
    presets = {"fast": {"cycles": 1, "hours_high": 6.0, "hours_low": 6.0, "maxh": 1.2,
                        "boundary_maxh": 0.5, "layers": 4, "layer_growth": 2.5},
               "paper": {},
               "fine": {"maxh": 0.4, "boundary_maxh": 0.1, "layers": 10, "layer0": 0.002,
                        "layer_growth": 1.6, "layer_max": 0.05, "rtol": 1e-3, "atol_u": 1e-4,
                        "atol_mu": 1e-4, "dt0_s": 0.05, "maxh_3d": 0.5,
                        "boundary_maxh_3d": 0.25}}

    def model(self, p):
        gel = dataclasses.replace(TABLE1, D1=p["D1"], N_Omega=p["N_Omega"], chi=p["chi"],
                                  C_f_mM=p["C_f_mM"])
        return Model(gel, nacl(p["D_ion"], p["D_ion"]), L0=1e-3,
                     cross_diffusion=p["cross_diffusion"], mobility_law=p["mobility_law"])

    @staticmethod
    def dry_size(p):
        """Dry radius and half length in mm."""
        shrink = J_PREPARED ** (1.0 / 3.0)
        return 0.5 * p["diameter_mm"] / shrink, 0.5 * p["length_mm"] / shrink

    def mesh(self, p, kind):
        """Mesh, boundary conditions, the section's centre and corner points of one model."""
        from .. import geometries as geo
        R, H2 = self.dry_size(p)
        section = geo.cylinder_section(R, H2, maxh=p["maxh"], boundary_maxh=p["boundary_maxh"],
                                       boundary_layer=_layers(p)) \
            if kind == "axisymmetric" or p["mesh_3d"] == "revolved" else None
        if kind == "axisymmetric":
            mesh = section
            bcs = {"axis": "fix_x", "midplane": "fix_y", "side": "permeable", "end": "permeable"}
            return distribute(mesh), bcs, (0.0, 0.0), (R, H2)
        if p["mesh_3d"] == "revolved":      # the same section, so the models differ only in 3D
            mesh = geo.revolve_section(section, p["sectors_3d"])
        else:
            mesh = geo.cylinder_eighth(R, H2, maxh=p["maxh_3d"],
                                       boundary_maxh=p["boundary_maxh_3d"],
                                       boundary_layer=_layers(p, p["layers_3d"]))
        bcs = {"x0": "fix_x", "y0": "fix_y", "z0": "fix_z", "side": "permeable",
               "end": "permeable"}
        return distribute(mesh), bcs, (0.0, 0.0, 0.0), (R, 0.0, H2)

    def protocol(self, p, sc):
        low, high = salt_bath(p["c_low"]), salt_bath(p["c_high"])
        return Protocol.cycle(low, high, low, sc.time_from_h(p["hours_high"]),
                              sc.time_from_h(p["hours_low"]), p["cycles"])

    def simulate(self, p, kind=None, out=None, vtk=False, quiet=True, snapshots=True,
                 control=None, summary=True):
        """One model's run; ``sim.series('t_h')``, ``sim.series('volume_ratio')``;
        ``sim.observer("fig6")``: the :class:`Snapshots` of Fig. 6 (None without ``snapshots``)."""
        kind = kind or (p["model"] if p["model"] != "both" else "axisymmetric")
        model = self.model(p)
        sc = model.scales
        mesh, bcs, centre, corner = self.mesh(p, kind)
        prot = self.protocol(p, sc)
        t_end = prot.jump_times[-1] + sc.time_from_h(p["hours_low"])
        t_snap = [sc.time_from_h(h) for h in SNAPSHOTS_H if sc.time_from_h(h) < t_end]
        snaps = Snapshots([h for h in SNAPSHOTS_H if sc.time_from_h(h) < t_end], sc,
                          {"centre": centre, "corner": corner}) \
            if snapshots else None
        sim = Simulation(mesh, model, kind, bcs, prot, out=out, vtk=vtk, quiet=quiet,
                         vtk_times=[0.0] + t_snap + prot.jump_times[1:], vtk_land=True,
                         time_unit=("t_h", sc.time_to_h),
                         rtol=p["rtol"], atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=sc.time_from_s(p["dt0_s"]), newton_tol=p["newton_tol"],
                         jacobian=p["jacobian"], name=f"cylinder_{kind}",
                         observers=[snaps] if snaps else (), summary=summary)
        dry_volume = sim.dry_volume
        sim.probes["volume_ratio"] = lambda s: s.values["volume"] / dry_volume
        sim.probes["volume_ratio_prepared"] = lambda s: s.values["volume"] / dry_volume \
            / J_PREPARED
        sim.run(t_end, land_at=prot.jump_times[1:], control=control)
        return sim

    # ------------------------------------------------------------------------------------
    def run(self, p, out, *, vtk=True, quiet=True, control=None):
        kinds = MODELS if p["model"] == "both" else (p["model"],)
        model = self.model(p)
        J_low = solve_equilibrium(model, salt_bath(p["c_low"])).J
        J_high = solve_equilibrium(model, salt_bath(p["c_high"])).J
        sims, summaries = {}, {}
        with Job(self, out, control, quiet) as job:
            for kind in kinds:
                sub = out if len(kinds) == 1 else os.path.join(out, kind)
                sim = self.simulate(p, kind, out=sub, vtk=vtk, quiet=quiet, control=job.control,
                                    summary=len(kinds) > 1)
                s = dict(sim.summary, settings=p, J_equilibrium_low=J_low,
                         J_equilibrium_high=J_high, **self.numbers(sim, p))
                self.fig6(sim, sub)
                sims[kind], summaries[kind] = sim, s
                if len(kinds) > 1:
                    write_json(os.path.join(sub, "summary.json"), dict(s, status="finished"))
            if len(kinds) == 1:
                summary = summaries[kinds[0]]
            else:
                summary = {"models": summaries, **self.compare(sims["axisymmetric"], sims["3d"])}
            self.fig7(sims, out, J_low, J_high)
            write_fig5(out, prepared_J=J_PREPARED)    # Fig. 5 belongs to this benchmark
            return job.finish(summary)

    def numbers(self, sim, p):
        """End-of-segment volumes, the repeat of the cycles and who leads in Fig. 6."""
        th, V = sim.series("t_h"), sim.series("volume_ratio")
        jumps_h = [sim.model.scales.time_to_h(t) for t in sim.protocol.jump_times]
        ends = [float(V[int(np.argmin(abs(th - tj)))]) for tj in jumps_h[1:] + [th[-1]]]
        period = p["hours_high"] + p["hours_low"]
        repeat = None
        if p["cycles"] >= 2:       # cycle 2 against cycle 1 at the same phase
            second = th >= period
            V1 = np.interp(th[second] - period, th, V)
            repeat = float(np.max(np.abs(V[second] - V1) / V1))
        # Fig. 6: the corner leads when its J has moved further toward the new bath's value
        # than the centre's since the transfer (0 h → 3.97 h shrinking, 23.85 h → 24.25 h
        # swelling); the centre starts elsewhere (it swells while the surface shrinks)
        lead = {}
        snaps = sim.observer("fig6")
        snapJ = snaps.frames if snaps else {}
        for h0, h, phase, sign in ((0.0, 3.97, "shrinking", -1), (23.85, 24.25, "swelling", 1)):
            if h0 in snapJ and h in snapJ:
                dc = snapJ[h]["centre"] - snapJ[h0]["centre"]
                de = snapJ[h]["corner"] - snapJ[h0]["corner"]
                lead[phase] = {"from_h": h0, "t_h": h, "J_centre": snapJ[h]["centre"],
                               "J_corner": snapJ[h]["corner"], "dJ_centre": dc, "dJ_corner": de,
                               "corner_leads": bool(sign * de > sign * dc)}
        return {"volume_ratio_initial": float(V[0]), "volume_ratio_final": float(V[-1]),
                "volume_ratio_min": float(V.min()), "volume_ratio_max": float(V.max()),
                "segment_end_volume_ratio": ends, "cycle_repeat_max_rel_diff": repeat,
                "snapshot_J": {str(h): {k: v[k] for k in ("centre", "corner")}
                               for h, v in snapJ.items()}, "corner_lead": lead}

    @staticmethod
    def compare(axi, full):
        """Max relative difference of V/V_dry, 3d against axisymmetric, on the 3d's steps."""
        th, V = full.series("t_h"), full.series("volume_ratio")
        Va = np.interp(th, axi.series("t_h"), axi.series("volume_ratio"))
        return {"max_rel_diff_3d_vs_axisymmetric": float(np.max(np.abs(V - Va) / Va)),
                "ndof": {"axisymmetric": axi.forms.ndof, "3d": full.forms.ndof},
                "elements": {"axisymmetric": axi.mesh.ne, "3d": full.mesh.ne},
                "wall_s": {"axisymmetric": axi.summary["wall_s"], "3d": full.summary["wall_s"]},
                "cost_ratio_3d_over_axisymmetric": full.summary["wall_s"]
                / axi.summary["wall_s"]}

    # ------------------------------------------------------------------------------------
    @staticmethod
    def fig7(sims, out, J_low, J_high):
        from ..plotting import plt
        fig, ax = plt.subplots(figsize=(6, 4))
        for (kind, sim), style in zip(sims.items(), ("-", "--")):
            ax.plot(sim.series("t_h"), sim.series("volume_ratio"), style,
                    label=f"{MODEL_WORDS[kind]} model")
        ax.axhline(J_low, color="0.5", ls=":", lw=1, label=f"J(c_low) = {J_low:.2f}")
        ax.axhline(J_high, color="0.5", ls="-.", lw=1, label=f"J(c_high) = {J_high:.2f}")
        ax.set_xlabel("t [h]")
        ax.set_ylabel("V / V_dry")
        ax.set_title("Fig. 7: volume under cycling")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, os.path.join(out, "fig7.png"), dpi=130)
        plt.close(fig)

    @staticmethod
    def fig6(sim, out):
        """J on the deformed section at the snapshot times (fig6.png; fig6.csv: every sample
        point of every element, as drawn)."""
        snapshots = sim.observer("fig6")
        snaps = snapshots.frames if snapshots else {}
        if not snaps:
            return
        from ..plotting import plt, draw_section
        frames = sorted(snaps.items())
        vmin = min(f["J"].min() for _, f in frames)
        vmax = max(f["J"].max() for _, f in frames)
        allxy = np.vstack([f["xy"] for _, f in frames])
        width = np.ptp(allxy[:, 0]) / max(np.ptp(allxy[:, 1]), 1e-12)
        fig, axes = plt.subplots(1, len(frames), figsize=(1.2 + len(frames) * 3.2 * min(
            1.0, 1.6 * width), 4.2), squeeze=False, sharey=True, constrained_layout=True)
        tris = snapshots.section.triangles
        for ax, (h, f) in zip(axes[0], frames):
            im = draw_section(ax, tris, f["xy"], f["J"], vmin, vmax)
            ax.set_xlim(0, allxy[:, 0].max() * 1.02)
            ax.set_ylim(0, allxy[:, 1].max() * 1.02)
            ax.set_title(f"t = {h:g} h", fontsize=9)
            ax.set_xlabel("r [mm]")
        axes[0][0].set_ylabel("z [mm]")
        fig.colorbar(im, ax=list(axes[0]), label="swelling ratio J", shrink=0.9)
        fig.suptitle(f"Fig. 6: J on the mid (r, z) section, deformed "
                     f"({MODEL_WORDS[sim.forms.kin.name]} model)", fontsize=10)
        save_figure(fig, os.path.join(out, "fig6.png"), dpi=130)
        plt.close(fig)
        with atomic_file(output(os.path.join(out, "fig6.csv")), newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_h", "r_mm", "z_mm", "J"])
            for h, f in frames:
                for (r, z), J in zip(f["xy"], f["J"]):
                    w.writerow([h, f"{r:.9g}", f"{z:.9g}", f"{J:.9g}"])


SCENE = Cylinder()
