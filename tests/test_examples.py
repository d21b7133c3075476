"""Issue 10: every example and notebook runs (short setting, ``--fast`` / NGSGEL_FAST=1) and
gives the physics it promises; the notebooks' webgui pages draw in a real headless Chromium.

Numbers measured with the fast settings (shared 2-core machine, wall times in brackets):
constrained (4 s) max swell 0.264 L0, u_top → u∞ = −0.36746 L0 within 1e-5 relative;
no_cross_diffusion (6 s) without drag max swell 0, minimum −2.09 L0; axon (12 s) stretch
2.00025 → 2.69732, centre Na+ 50.1 → peak 84.1 → 82.41 mM; cylinder (15 s) V/V_dry 48.86 →
43.59 (2 h at 0.2 M, equilibrium 31.6) → 45.46 (2 h at 0.05 M); beam (21 s) left bend
−0.96 W at t ≈ 46, right bend 6.99 W at t ≈ 3500; own_geometry (15 s) conservation defects
≤ 2.3e-10 relative, final state within 3.5e-8 of solve_equilibrium; notebooks 21 s
(axon) and 50 s (beam).
The webgui snapshots (``ngsgel.webgui.Snapshots``, an observer) are also checked directly,
with a checkpoint and resume, on a 1D column (2 s).
"""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation, SimulationInterrupted
from ngsgel.webgui import Snapshots

EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


def run_example(name, out):
    """``python examples/NAME.py --fast --out OUT`` from a folder outside the checkout; the
    script prints its results as JSON."""
    r = subprocess.run([sys.executable, os.path.join(EXAMPLES, f"{name}.py"), "--fast",
                        "--out", str(out)], capture_output=True, text=True, timeout=300,
                       cwd=str(out.parent), env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


@pytest.mark.slow
def test_constrained(tmp_path):
    res = run_example("constrained", tmp_path / "out")
    assert res["u_inf"] == pytest.approx(-0.36746, abs=1e-5)       # homogeneous equilibrium
    assert res["max_swell"] > 0.2                                  # swells first (Fig. 9a)
    assert abs(res["u_top_final"] - res["u_inf"]) < 1e-4 * abs(res["u_inf"])
    assert (tmp_path / "out" / "series.csv").exists() and (tmp_path / "out" / "u_top.png").exists()


@pytest.mark.slow
def test_no_cross_diffusion(tmp_path):
    res = run_example("no_cross_diffusion", tmp_path / "out")
    x, nx = res["cross"], res["no_cross"]
    assert x["max_swell"] > 0.2 and nx["max_swell"] < 1e-3         # only the drag swells it
    assert nx["min_u"] < nx["u_inf"] - 0.5                         # ...without: overshoot
    for r in (x, nx):                                              # same end state
        assert abs(r["u_top_final"] - r["u_inf"]) < 1e-4 * abs(r["u_inf"])


@pytest.mark.slow
def test_axon(tmp_path):
    res = run_example("axon", tmp_path / "out")
    assert abs(res["stretch_initial"] - 2.0003) < 1e-4 and abs(res["lambda0"] - 2.0003) < 1e-4
    assert abs(res["stretch_final"] - res["lambda_inf"]) < 1e-4
    assert abs(res["lambda_inf"] - 2.6973) < 1e-4
    assert abs(res["C_Na_center_initial"] - 50.1) < 0.05
    assert abs(res["C_Na_center_final"] - 82.4) < 0.05
    assert res["C_Na_center_peak"] > res["C_Na_center_final"] + 1.0   # overshoot (Fig. 4)
    assert (tmp_path / "out" / "vtk" / "axon.pvd").exists()


@pytest.mark.slow
def test_cylinder(tmp_path):
    res = run_example("cylinder", tmp_path / "out")
    J_low, J_high = res["J_equilibrium_low"], res["J_equilibrium_high"]
    assert res["volume_ratio_initial"] == pytest.approx(J_low, rel=1e-9)
    after_high, after_low = res["volume_ratio_end_of_each_bath"]
    assert J_high < after_high < J_low - 2.0            # shrinks, part of the way in 2 h
    assert after_high + 0.5 < after_low < J_low         # swells back, part of the way
    assert (tmp_path / "out" / "vtk" / "cylinder_axisymmetric.pvd").exists()


@pytest.mark.slow
def test_beam(tmp_path):
    res = run_example("beam", tmp_path / "out")
    assert res["u2_left"] < -1e-2                       # bends left first (slow ions) ...
    assert res["u2_right"] > 0.1                        # ... then right
    assert res["t_left"] < res["t_right"]
    assert (tmp_path / "out" / "vtk" / "beam.pvd").exists()


@pytest.mark.slow
def test_own_geometry(tmp_path):
    """User geometry with its own boundary names and a neutral third species: the amount
    change of every species equals the inflow through the permeable face, and the final
    state is the homogeneous equilibrium with the last bath."""
    out = tmp_path / "out"
    res = run_example("own_geometry", out)
    with open(out / "checks.json") as f:
        assert json.load(f) == res
    for name, defect in res["conservation_max_rel"].items():
        assert defect < 1e-9, name
    for name, defect in res["equilibrium_rel"].items():
        assert defect < 1e-6, name
    assert res["J_final"] < res["J_initial"] - 1.0      # the impermeable solute deswells it
    # glucose entered: its nominal concentration is that of the equilibrium (≫ the 1 mM start)
    assert res["glucose_in_gel_mM_nominal"] > 1000.0
    import csv
    with open(out / "series.csv") as f:
        cols = next(csv.reader(f))
    assert {"amount_Glc", "inflow_Glc", "pole_z"} <= set(cols)
    assert (out / "vtk" / "hollow_sphere.pvd").exists()


def test_calcium_exchange(tmp_path):
    """Divalent counter-ions (φ as a field): 5 mM CaCl2 halves a polyanion bead swollen in
    10 mM NaCl; every species is conserved, the end state is the equilibrium's, and the
    Donnan enrichment of Ca²⁺ is the square of Na⁺'s."""
    out = tmp_path / "out"
    res = run_example("calcium_exchange", out)
    with open(out / "checks.json") as f:
        assert json.load(f) == res
    for name, defect in res["conservation_max_rel"].items():
        assert defect < 1e-8, name
    for name, defect in res["equilibrium_rel"].items():
        assert defect < 1e-6, name
    assert res["J_initial"] == pytest.approx(res["J_equilibrium_Na"], rel=1e-10)
    assert res["J_final"] < 0.55 * res["J_initial"]
    assert res["enrichment_Ca"] == pytest.approx(res["enrichment_Na"] ** 2, rel=1e-10)
    import csv
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["volume"]) == pytest.approx(
        res["J_final"] * float(rows[0]["volume"]) / res["J_initial"], rel=1e-9)


def test_neutral_gel(tmp_path):
    """A neutral rod (no species) with a free axial stretch, three mobility laws: each starts
    at μ̄1 = −0.01 kT's free swelling and ends at pure solvent's, zero axial force throughout,
    and "reference" > "constant" > "current" while it swells."""
    out = tmp_path / "out"
    res = run_example("neutral_gel", out)
    with open(out / "checks.json") as f:
        assert json.load(f) == res
    for law, r in res.items():
        assert r["a_final"] == pytest.approx(r["free_stretch"], rel=1e-8), law
        assert r["lambda_z_final"] == pytest.approx(r["free_stretch"], rel=1e-8), law
        assert r["max_abs_axial_force"] < 1e-11, law
        assert (out / law / "series.csv").exists()
    assert res["reference"]["a_t10"] > res["constant"]["a_t10"] > res["current"]["a_t10"]


# ---- webgui snapshots ---------------------------------------------------------------------
def test_snapshots_observer(tmp_path):
    """Snapshots land on their times (t = 0 included), copy the state exactly, and a run
    interrupted and resumed from its checkpoint gives the same snapshots as one run."""
    from ngsgel import salt_bath, scenes
    from ngsgel.inputs import table1_model
    scene = scenes.get("constrained")
    mesh, kin, bcs, _, _ = scene.mesh(scene.resolve("fast", {"model": "1d", "n_cells": 10}))
    times = [0.0, 1e-3, 1e-2, 0.1]

    def make(out):
        sim = Simulation(mesh, table1_model(1e-2, True), kin, bcs,
                         Protocol.step(salt_bath(200.0), salt_bath(600.0)), out=out,
                         dt0=1e-6, rtol=1e-3)
        return sim, sim.add_observer(Snapshots(times, lambda s: s.fields["J"]))

    sim, snaps = make(None)
    sim.run(0.1)
    assert snaps.frame_times == times                   # the steps landed on every time
    u, J = snaps.frame(len(snaps) - 1)
    assert np.array_equal(u.vec.FV().NumPy(), sim.u.vec.FV().NumPy())
    lo, hi = snaps.range()
    assert lo < hi and J.vec.FV().NumPy().max() <= hi
    u_t, J_t = snaps.multidim()
    assert len(u_t.vecs) == len(J_t.vecs) == len(times)

    cut, cut_snaps = make(str(tmp_path))
    with pytest.raises(SimulationInterrupted):
        cut.run(0.1, max_steps=20)
    assert 1 < len(cut_snaps) < len(times)
    again, resumed = make(str(tmp_path))
    again.run(0.1, resume=True)
    assert resumed.frame_times == times
    for k in range(len(times)):
        for a, b in zip(resumed.frame(k), snaps.frame(k)):
            assert np.array_equal(a.vec.FV().NumPy(), b.vec.FV().NumPy())


# ---- notebooks ----------------------------------------------------------------------------
def execute_notebook(name, out, monkeypatch):
    """Run the jupytext notebook examples/NAME.py in a Jupyter kernel (nbclient), headless."""
    import jupytext
    import nbformat
    from nbclient import NotebookClient
    nb = jupytext.read(os.path.join(EXAMPLES, f"{name}.py"))
    monkeypatch.setenv("NGSGEL_FAST", "1")
    monkeypatch.setenv("NGSGEL_OUT", str(out))
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": EXAMPLES}}).execute()
    nbformat.write(nb, str(out / f"{name}.ipynb"))
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                     for o in c.get("outputs", []))
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", []))
    return text, images


def chromium_screenshot(html, png, tmp_path):
    """Load ``html`` in headless Chromium (software WebGL) and save a screenshot."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing: .ci/run installs Debian's chromium")
        pytest.skip("chromium not installed (CI installs it: apt-get install chromium)")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
           f"--user-data-dir={tmp_path / 'chromium-profile'}", f"--screenshot={png}",
           "--window-size=800,600", "--virtual-time-budget=5000", f"file://{html}"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and os.path.exists(png), r.stderr[-2000:]


def drawn_fraction(png):
    """Fraction of strongly coloured pixels below the colour bar (webgl canvas content: the
    colour-mapped gel; the page itself is white, the labels and mesh lines are grey)."""
    from PIL import Image
    a = np.asarray(Image.open(png).convert("RGB")).astype(float)[80:]
    saturation = a.max(axis=2) - a.min(axis=2)
    return float(np.mean(saturation > 80))


@pytest.mark.slow
@pytest.mark.parametrize("name, pages, frames", [
    ("axon_notebook", ("axon_t1.html", "axon_movie.html"), 11),
    ("beam_notebook", ("beam_last.html", "beam_movie.html"), 12)])
def test_notebook(name, pages, frames, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    text, images = execute_notebook(name, out, monkeypatch)
    assert images >= 1                                  # the matplotlib probe plot
    assert text.count("frames at t =") == 1
    assert len(text.split("frames at t =")[1].split(",")) == frames
    for page in pages:
        html = out / page
        content = html.read_text()
        assert "<script src=" not in content            # nothing loaded from the network
        assert "multidim_data" in content or "movie" not in page
        png = str(tmp_path / (page + ".png"))
        chromium_screenshot(str(html), png, tmp_path)
        assert drawn_fraction(png) > 0.03, page         # a drawn, coloured gel
