"""The command line as a user types it: outputs, columns, numbers and one-line errors."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import ngsgel as g
from ngsgel import Model, table1_gel, nacl, salt_bath, solve_equilibrium


def ngsgel(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ngsgel", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_equilibrium_curve_csv_and_png(tmp_path):
    r = ngsgel("equilibrium", "--n", "13", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "equilibrium"
    rows = list(csv.DictReader(open(out / "equilibrium.csv")))
    assert list(rows[0]) == ["I_mM", "J", "J_prepared"]
    I = np.array([float(r["I_mM"]) for r in rows])
    J = np.array([float(r["J"]) for r in rows])
    Jp = np.array([float(r["J_prepared"]) for r in rows])
    assert I[0] == pytest.approx(1.0) and I[-1] == pytest.approx(1000.0)
    assert np.all(np.diff(J) < 0)                          # salt deswells the gel
    np.testing.assert_allclose(Jp, J / 3.215, rtol=1e-9)
    model = Model(table1_gel(), nacl())
    k = int(np.argmin(abs(I - 1000.0)))
    assert J[k] == pytest.approx(solve_equilibrium(model, salt_bath(I[k])).J, rel=1e-9)
    assert J[k] == pytest.approx(25.68, abs=0.005)          # docs/theory.md §8
    assert (out / "equilibrium.png").stat().st_size > 10_000


def test_out_option(tmp_path):
    r = ngsgel("equilibrium", "--n", "3", "--out", "here", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "here" / "equilibrium.csv").exists()


def test_list_names_scenes_and_units(tmp_path):
    r = ngsgel("list", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "constrained:" in r.stdout and "c_ion = 200.0 mM" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["run", "nosuchscene"], "unknown scene 'nosuchscene'"),
    (["run", "constrained", "--set", "c_ion=-5"], "c_ion = -5.0 is outside the allowed range"),
    (["run", "constrained", "--set", "colour=blue"], "has no setting 'colour'"),
    (["run", "constrained", "--set", "d"], "--set expects key=value"),
    (["run", "constrained", "--preset", "huge"], "preset must be one of"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, message):
    r = ngsgel(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_run_constrained_fast(tmp_path):
    r = ngsgel("run", "constrained", "--preset", "fast", "--quiet", "--no-vtk", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "constrained"
    rows = list(csv.DictReader(open(out / "series.csv")))
    assert {"t", "u_top"} <= set(rows[0])
    s = json.load(open(out / "summary.json"))
    assert s["status"] == "finished"
    # runs to equilibrium: |u_top - u_inf| < 1e-4 |u_inf|
    assert abs(float(rows[-1]["u_top"]) - s["u_inf"]) < 1e-4 * abs(s["u_inf"])
    model = Model(table1_gel(), nacl())
    from ngsgel.kinematics import Confined1D
    eq = solve_equilibrium(model, salt_bath(200.0), Confined1D(2.0))
    assert s["lambda_z0"] == pytest.approx(eq.stretches[2], rel=1e-12)
    eq1 = solve_equilibrium(model, salt_bath(600.0), Confined1D(2.0))
    assert s["u_inf"] == pytest.approx(eq1.stretches[2] - eq.stretches[2], rel=1e-12)
    assert s["nonmonotonic"] and s["max_swell"] > 0.1          # swells first at 200 mM, d = 1e-2


def test_equilibrium_bath_json(tmp_path):
    """``--gel`` + ``--bath`` (Ca²⁺): equilibrium.json read back against the solver."""
    r = ngsgel("equilibrium", "--gel", "N_Omega=0.01,chi=0.3,C_f_mM=300,z_f=-1",
               "--bath", "Na=10,Ca=5,Cl=20", "--out", "eq", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = json.load(open(tmp_path / "eq" / "equilibrium.json"))
    gel = g.Gel(N_Omega=0.01, chi=0.3, C_f_mM=300.0, z_f=-1, D1=g.table1_gel().D1)
    model = g.Model(gel, [g.Species("Na", 1, 1e-9), g.Species("Ca", 2, 1e-9),
                          g.Species("Cl", -1, 1e-9)])
    eq = solve_equilibrium(model, g.Bath({"Na": 10.0, "Ca": 5.0, "Cl": 20.0}))
    assert d["J"] == pytest.approx(eq.J, rel=1e-12)
    assert d["phi"] == pytest.approx(eq.phi, rel=1e-12)
    assert d["c_Ca_mM"] == pytest.approx(eq.true_mM(model)["Ca"], rel=1e-12)


def test_equilibrium_ph_sweep_csv(tmp_path):
    """``--ph``: equilibrium_ph.csv read back against the solver; swelling rises with pH."""
    r = ngsgel("equilibrium", "--gel", "N_Omega=0.01,chi=0.3,C_f_mM=0,z_f=-1,"
               "ionizable_mM=500,pKa=4.5", "--ph", "2:12:6", "--salt", "10", "--out", "eq",
               cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(tmp_path / "eq" / "equilibrium_ph.csv")))
    assert [float(r["pH"]) for r in rows] == pytest.approx([2, 4, 6, 8, 10, 12])
    gel = g.Gel(N_Omega=0.01, chi=0.3, z_f=-1, ionizable_mM=500.0, pKa=4.5,
                D1=g.table1_gel().D1)
    model = g.Model(gel, [g.Species("H", 1, 1e-9), g.Species("Na", 1, 1e-9),
                          g.Species("Cl", -1, 1e-9)])
    J = [float(r["J"]) for r in rows]
    for row in rows:
        eq = solve_equilibrium(model, g.ph_bath(float(row["pH"]), 10.0))
        assert float(row["J"]) == pytest.approx(eq.J, rel=1e-10)
        assert float(row["pH_inside"]) == pytest.approx(float(row["pH"]) + eq.phi / np.log(10),
                                                        abs=1e-9)
    assert np.all(np.diff(J) > 0)


def test_equilibrium_bad_gel_constant(tmp_path):
    r = ngsgel("equilibrium", "--gel", "foo=1", "--bath", "Na=1,Cl=1", cwd=tmp_path)
    assert r.returncode == 2
    assert "--gel: unknown gel constant(s) ['foo']" in r.stderr
