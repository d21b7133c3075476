"""A cheap forward model of ``ngsgel fit kinetics`` (``--scene sphere``): a gel sphere, 1D
(kinematics "spherical"), under the cylinder's bath cycle.

Not a paper benchmark and not a runnable scene (no ``run``, not listed by ``ngsgel list``):
:mod:`ngsgel.calibration` calls its :meth:`Sphere.simulate` and reads
``sim.series("t_h")`` and ``sim.series("volume_ratio")``.
"""
from ..inputs import TABLE1_PREPARED_J
from ..simulation import Simulation
from .. import geometries as geo
from ._base import Scene, Setting
from .cylinder import SCENE as CYLINDER


class Sphere(Scene):
    """A gel sphere under the cylinder's bath protocol (those settings, the gel constants and
    the diffusivities are the cylinder's own), as-prepared diameter ``diameter_mm``. The gel
    constants are settings so that an equilibrium fit can be carried over
    (``ngsgel fit kinetics --scene sphere --gel fit.json``)."""
    name = "sphere"
    title = "gel sphere under cyclic ionic strength (1D spherical; forward model of 'fit kinetics')"
    settings = {
        **{k: CYLINDER.settings[k] for k in (
            "N_Omega", "chi", "C_f_mM", "cycles", "c_low", "c_high", "hours_high",
            "hours_low", "diameter_mm", "D1", "D_ion", "cross_diffusion", "mobility_law")},
        "prepared_J": Setting(TABLE1_PREPARED_J, "", "as-prepared J w.r.t. dry", low=1.0,
                              high=1e6),
        "cells": Setting(20, "", "cells of the radial mesh", low=2, high=2000),
        "grading": Setting(20.0, "", "largest / smallest cell (smallest at the surface)",
                           low=1.0, high=1e4),
        "rtol": Setting(3e-3, "", "relative time-error tolerance", low=1e-10, high=0.5),
        "atol_u": Setting(1e-4, "mm", "absolute displacement tolerance", low=1e-14, high=1.0),
        "atol_mu": Setting(1e-4, "kT", "absolute chemical-potential tolerance", low=1e-14,
                           high=1.0),
        "dt0_s": Setting(0.02, "s", "first step after each bath change", low=1e-12, high=1e4),
    }
    presets = {"fast": {"cycles": 1}, "paper": {"cells": 60, "grading": 50.0, "rtol": 1e-3}}
    default_preset = "fast"

    def simulate(self, p, out=None, vtk=False, quiet=True, control=None, summary=True):
        """One run to the end of the last low-salt segment; series ``t_h``, ``volume_ratio``
        (V / V_dry). Lengths in mm (L0 = 1 mm)."""
        model = CYLINDER.model(p)          # Table 1 gel with p's constants, NaCl of D_ion
        sc = model.scales
        prot = CYLINDER.protocol(p, sc)
        R = 0.5 * p["diameter_mm"] / p["prepared_J"] ** (1.0 / 3.0)       # dry radius, mm
        sim = Simulation(geo.interval(R, p["cells"], p["grading"]), model, "spherical",
                         {"bottom": "fix", "top": "permeable"}, prot, out=out, vtk=vtk,
                         quiet=quiet, time_unit=("t_h", sc.time_to_h), rtol=p["rtol"],
                         atol_u=p["atol_u"], atol_mu=p["atol_mu"],
                         dt0=sc.time_from_s(p["dt0_s"]), name="sphere", summary=summary)
        dry_volume = sim.dry_volume
        sim.probes["volume_ratio"] = lambda s: s.values["volume"] / dry_volume
        sim.run(prot.jump_times[-1] + sc.time_from_h(p["hours_low"]), control=control)
        return sim


SCENE = Sphere()
