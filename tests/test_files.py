"""Every figure's data file holds the state that produced it (issue 17, point 8): fig9.csv and
fig9.json against the companion runs' series, fig4.csv against the axon's series and summary,
deformed.csv against the beam's series, phase.csv and phase_summary.json against the rows of
the phase diagram, run.json against the resolved settings."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _series(folder):
    rows = _csv(folder / "series.csv")
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _run(scene, out, *sets):
    cmd = [sys.executable, "-m", "ngsgel", "run", scene, "--preset", "fast", "--out", str(out),
           "--quiet", "--no-vtk"]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "summary.json").read_text())


def test_fig9_files_are_the_companion_runs(tmp_path):
    from ngsgel.scenes.constrained import FIG9_CASES, SCENE
    summary = _run("constrained", tmp_path, "figures=true")
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["settings"] == SCENE.resolve("fast", {"figures": "true"})
    rows = _csv(tmp_path / "fig9.csv")
    table = json.loads((tmp_path / "fig9.json").read_text())
    assert summary["fig9"] == table and len(table) == 2 * len(FIG9_CASES)
    # the fast preset's own case (200 mM, d = 1e-2, cross-diffusion) is the main run
    folders = {e["folder"] for e in table}
    assert len(folders) == len(table) and [e["folder"] for e in table
                                           if e["c_ion_mM"] == 200.0 and e["d"] == 1e-2
                                           and e["cross_diffusion"]] == ["."]
    assert not (tmp_path / "runs" / "fig9_200mM_d0.01_cross").exists()
    for entry in table:
        key = (f"fig9_{entry['c_ion_mM']:g}mM_d{entry['d']:g}_"
               f"{'cross' if entry['cross_diffusion'] else 'nocross'}")
        assert entry["folder"] in (".", f"runs/{key}")
        s = _series(tmp_path / entry["folder"])
        mine = [r for r in rows if float(r["c_ion_mM"]) == entry["c_ion_mM"]
                and float(r["d"]) == entry["d"]
                and int(r["cross_diffusion"]) == int(entry["cross_diffusion"])]
        t = np.array([float(r["t"]) for r in mine])
        u = np.array([float(r["u_top"]) for r in mine])
        np.testing.assert_allclose(t, s["t"], rtol=1e-11)
        np.testing.assert_allclose(u, s["u_top"], rtol=1e-11, atol=1e-14)
        assert entry["max_swell"] == pytest.approx(s["u_top"].max(), rel=1e-11)
        comp = json.loads((tmp_path / entry["folder"] / "summary.json").read_text())
        assert entry["steps"] == comp["steps_accepted"] == len(s["t"]) - 1
        assert entry["newton_iterations"] == comp["newton_iterations"]


def test_fig4_file_is_the_two_axon_runs(tmp_path):
    summary = _run("axon", tmp_path, "figures=true")
    rows = _csv(tmp_path / "fig4.csv")
    for case, folder in (("cross", tmp_path), ("no_cross", tmp_path / "runs" / "no_cross")):
        s = _series(folder)
        fem = [r for r in rows if r["case"] == case and r["solver"] == "fem"]
        np.testing.assert_allclose([float(r["t"]) for r in fem], s["t"], rtol=1e-11)
        for n in ("Na", "Cl"):
            np.testing.assert_allclose([float(r[f"C_{n}_center_mM"]) for r in fem],
                                       s[f"C_{n}_center"], rtol=1e-11)
            assert summary["fig4"][case]["fem"][f"C_{n}_center_final"] == \
                pytest.approx(s[f"C_{n}_center"][-1], rel=1e-11)
        fd = [r for r in rows if r["case"] == case and r["solver"] == "fd"]
        for n in ("Na", "Cl"):
            c = np.array([float(r[f"C_{n}_center_mM"]) for r in fd])
            assert summary["fig4"][case]["fd"][f"C_{n}_center_final"] == \
                pytest.approx(c[-1], rel=1e-11)
            assert summary["fig4"][case]["fd"][f"C_{n}_center_peak"] >= c.max() * (1 - 1e-9)


def test_deformed_file_is_the_extreme_bends(tmp_path):
    summary = _run("beam", tmp_path)
    s = _series(tmp_path)
    rows = _csv(tmp_path / "deformed.csv")
    for moment, pick in (("left", np.argmin), ("right", np.argmax)):
        mine = [r for r in rows if r["moment"] == moment]
        if not mine:
            continue
        i = int(pick(s["u2_over_W"]))
        assert [float(r["t"]) for r in mine] == pytest.approx([s["t"][i]] * len(mine),
                                                              rel=1e-11)
        assert float(mine[0]["u2_over_W"]) == pytest.approx(s["u2_over_W"][i], rel=1e-11)
        # the probed corner (Y = 0, Z = L) is a sample point: its deformed y is u2 there
        y = np.array([float(r["y_over_W"]) for r in mine])
        u2 = s["u2_over_W"][i]
        assert np.min(np.abs(y - u2)) <= 1e-9 + 1e-7 * abs(u2)
        assert all(np.isfinite(float(r["J"])) and float(r["J"]) > 1.0 for r in mine)
    assert {r["moment"] for r in rows} == {"left", "right"}


def test_phase_files_are_the_rows(tmp_path):
    from ngsgel.scenes.constrained import PHASE_COLUMNS, phase_diagram
    rows, summary = phase_diagram(str(tmp_path), n_salt=2, n_d=2, workers=1)
    back = _csv(tmp_path / "phase.csv")
    assert len(back) == len(rows) == 8 and list(back[0]) == PHASE_COLUMNS
    for b, r in zip(back, rows):
        for k in PHASE_COLUMNS:
            if isinstance(r[k], float):
                assert float(b[k]) == pytest.approx(r[k], rel=1e-7, nan_ok=True), k
            else:
                assert b[k] == str(r[k]), k
    assert json.loads((tmp_path / "phase_summary.json").read_text()) == \
        json.loads(json.dumps(summary))
    assert (tmp_path / "phase.png").stat().st_size > 10_000


def test_fig6_file_is_the_snapshots(tmp_path):
    """fig6.csv = the Fig. 6 snapshot frames the run took; its first frame is the swollen
    homogeneous state: J = 48.8636 everywhere (docs/theory.md §8), r up to the dry radius
    times J^(1/3)."""
    from ngsgel.scenes.cylinder import SCENE
    p = SCENE.resolve("fast")
    sim = SCENE.simulate(p, out=str(tmp_path))
    SCENE.fig6(sim, str(tmp_path))
    frames = sim.observer("fig6").frames
    rows = _csv(tmp_path / "fig6.csv")
    assert sorted({float(r["t_h"]) for r in rows}) == pytest.approx(sorted(frames))
    for h, f in frames.items():
        mine = [r for r in rows if float(r["t_h"]) == pytest.approx(h)]
        xy = np.array([[float(r["r_mm"]), float(r["z_mm"])] for r in mine])
        J = np.array([float(r["J"]) for r in mine])
        np.testing.assert_allclose(xy, f["xy"], rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(J, f["J"], rtol=1e-8)
    first = [float(r["J"]) for r in rows if float(r["t_h"]) == 0.0]
    assert first == pytest.approx([48.8636] * len(first), abs=5e-5)
    R_dry, _ = SCENE.dry_size(p)
    r0 = max(float(r["r_mm"]) for r in rows if float(r["t_h"]) == 0.0)
    assert r0 == pytest.approx(R_dry * 48.8636 ** (1 / 3), rel=1e-5)


def test_equilibrium_file_is_the_swelling_curve(tmp_path):
    from ngsgel.equilibrium import swelling_curve, write_fig5
    from ngsgel.inputs import TABLE1_PREPARED_J, Model, nacl, table1_gel
    salts, Js = write_fig5(str(tmp_path), n=7)
    rows = _csv(tmp_path / "equilibrium.csv")
    I = np.array([float(r["I_mM"]) for r in rows])
    J = np.array([float(r["J"]) for r in rows])
    np.testing.assert_allclose(I, salts, rtol=1e-9)
    np.testing.assert_allclose(J, swelling_curve(Model(table1_gel(), nacl()), I), rtol=1e-9)
    np.testing.assert_allclose([float(r["J_prepared"]) for r in rows], J / TABLE1_PREPARED_J,
                               rtol=1e-9)
