"""Issue 9: failure behaviour (checkpoint, resume, signals), bad inputs, and a selection of
the stress grid (ngsgel.studies.stress; the full grid: benchmarks/stress.md)."""
import csv
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import ngsgel as g
from ngsgel.studies import stress
from ngsgel.geometries import interval
from ngsgel.kinematics import Confined1D
from ngsgel.protocol import Protocol
from ngsgel.scenes.constrained import SCENE
from ngsgel.simulation import RunControl, Simulation, SimulationError, SimulationInterrupted
from ngsgel.stepper import Stepper


def ngsgel(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ngsgel", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def read_series(folder):
    with open(folder / "series.csv") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def assert_same_series(a, b):
    """Every column of two series.csv equal to 1e-8 (relative to the column's size), on the
    same step sequence."""
    (ha, A), (hb, B) = a, b
    assert ha == hb and A.shape == B.shape
    scale = np.maximum(np.abs(A).max(axis=0), 1e-300)
    assert np.all(np.abs(A - B) <= 1e-8 * scale)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    r = ngsgel("run", "constrained", "--preset", "fast", "--quiet", "--no-vtk", "--out",
               str(out), cwd=out)
    assert r.returncode == 0, r.stderr
    return read_series(out)


@pytest.mark.slow
@pytest.mark.parametrize("k", [1, 2, 40])
def test_resume_after_max_steps_equals_uninterrupted(uninterrupted, tmp_path, k):
    """Stopped after k steps (k = 1, 2: inside the backward-Euler start after the jump), then
    `ngsgel run constrained --resume DIR`: the same series.csv, to the last digit."""
    p = SCENE.resolve("fast")
    with pytest.raises(SimulationInterrupted, match=f"stopped after {k} steps"):
        SCENE.run(p, str(tmp_path), vtk=False,
                  control=RunControl(max_steps=k, checkpoint_every=7))
    (tmp_path / "run.json").write_text(json.dumps({"scene": "constrained", "preset": "fast",
                                                   "settings": p}))
    s = json.load(open(tmp_path / "summary.json"))
    assert s["status"] == "interrupted" and s["steps_accepted"] == k
    assert len(read_series(tmp_path)[1]) == k + 1
    r = ngsgel("run", "constrained", "--resume", str(tmp_path), "--quiet", "--no-vtk",
               cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    resumed = read_series(tmp_path)
    assert_same_series(resumed, uninterrupted)
    assert np.array_equal(resumed[1], uninterrupted[1])          # bit for bit, in fact
    s = json.load(open(tmp_path / "summary.json"))
    assert s["status"] == "finished" and s["resumes"] == 1 and s["settled"]


@pytest.mark.slow
def test_sigterm_leaves_valid_outputs_and_resumes(uninterrupted, tmp_path):
    """SIGTERM mid-run: exit code 143, valid series/summary up to the last accepted step,
    a checkpoint; --resume finishes with the uninterrupted series."""
    cmd = [sys.executable, "-m", "ngsgel", "run", "constrained", "--preset", "fast", "--quiet",
           "--no-vtk", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    series = tmp_path / "series.csv"
    t0 = time.time()
    while time.time() - t0 < 120:
        if series.exists() and sum(1 for _ in open(series)) >= 6:
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM" in err and len(err.strip().splitlines()) == 1
    assert "--resume" in err and "Traceback" not in err
    s = json.load(open(tmp_path / "summary.json"))
    header, data = read_series(tmp_path)
    assert s["status"] == "interrupted" and np.all(np.isfinite(data))
    assert len(data) == s["steps_accepted"] + 1 < len(uninterrupted[1])
    assert data[-1, 0] == pytest.approx(s["t_reached"], rel=1e-11)
    assert (tmp_path / "checkpoint.npz").exists()
    r = ngsgel("run", "constrained", "--resume", str(tmp_path), "--quiet", "--no-vtk",
               cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert_same_series(read_series(tmp_path), uninterrupted)


def _failing(out, maxit):
    model = g.Model(g.table1_gel(D1=4.69e-8), g.nacl(4.69e-10, 4.69e-10))
    sim = Simulation(interval(1.0, 20, 100.0), model, Confined1D(2.0),
                     {"bottom": "fix", "top": "permeable"},
                     Protocol.step(g.salt_bath(200), g.salt_bath(600), t=5.0), out=str(out),
                     fixed_dt=1.0)
    sim.newton.maxit = maxit
    return sim


def test_solver_failure_leaves_a_checkpoint_to_resume_from(tmp_path):
    """A Newton failure at the jump (t = 5, one iteration allowed): status failed, outputs
    and checkpoint at t = 5; resumed with the default Newton, the run equals one that never
    failed."""
    with pytest.raises(SimulationError, match="Newton did not converge") as info:
        _failing(tmp_path / "a", 1).run(10.0)
    assert not isinstance(info.value, SimulationInterrupted)
    assert json.load(open(tmp_path / "a" / "summary.json"))["status"] == "failed"
    resumed = _failing(tmp_path / "a", 25).run(10.0, resume=True)
    assert resumed.summary["status"] == "finished" and resumed.t == pytest.approx(10.0)
    _failing(tmp_path / "b", 25).run(10.0)
    assert_same_series(read_series(tmp_path / "a"), read_series(tmp_path / "b"))


# ----------------------------------------------------------------------------------------
# bad inputs: one line, exit code 2 (more cases in tests/test_cli.py, tests/test_inputs.py)
@pytest.mark.parametrize("args, message", [
    (["run", "constrained", "--set", "rtol=0"], "rtol = 0.0 is outside the allowed range"),
    (["run", "constrained", "--set", "t_end=1e-3", "--set", "dt0=0.1"],
     "the first step dt0 = 0.1 exceeds the run length"),
    (["run", "constrained", "--resume", "nowhere"], "no run.json there"),
    (["stress", "--cap", "0"], "--cap must be > 0 s"),
    (["stress", "--case", "3"], "--case I needs --sample N"),
    (["stress", "--sample", "0"], "--sample (number of cases) must be an integer >= 1"),
    (["stress", "--sample", "5", "--case", "5"], "--case must be an integer in [0, 4]"),
    (["stress", "--report", "--out", "empty"], "--report needs the stress.csv of a study"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, message):
    r = ngsgel(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_resume_of_another_scene_is_refused(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"scene": "axon", "preset": "fast",
                                                   "settings": {}}))
    r = ngsgel("run", "constrained", "--resume", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 2 and "holds a run of scene 'axon'" in r.stderr


@pytest.mark.parametrize("kw, message", [
    (dict(rtol=0.0), "rtol must be a finite number > 0"),
    (dict(rtol=-1e-3), "rtol must be a finite number > 0"),
    (dict(dt0=math.nan), "dt0 must be a finite number > 0"),
    (dict(dt0=1e-16), "dt0 = 1e-16 is below dt_min"),
])
def test_api_impossible_tolerances(kw, message):
    class P:
        x = x_old = x_older = g.Model   # never touched: the checks come first
        n_blocks = 2
    with pytest.raises(ValueError, match=message):
        Stepper(P(), **kw)


def test_api_first_step_longer_than_the_run():
    model = g.Model(g.table1_gel(), g.nacl())
    sim = Simulation(interval(1.0, 4), model, Confined1D(2.0), {"bottom": "fix",
                     "top": "permeable"}, Protocol.step(g.salt_bath(10), g.salt_bath(20)),
                     dt0=1.0)
    with pytest.raises(ValueError, match="dt0 = 1 exceeds the run length t_end - t0 = 0.5"):
        sim.run(0.5)
    assert sim.rows == []                 # nothing was written or recorded


# ----------------------------------------------------------------------------------------
# a selection of the stress grid (the hard ends of each factor)
# (corners 1 and 7 and the cylinder cases: G rose within a bath before the stepper redid such
# BDF2 steps with backward Euler; low salt lost 2e-8 of the solvent before Newton also
# required the mass rows to balance)
SELECTION = ["c_ion=1", "c_ion=1000", "d=0.0001", "ratio=0.1", "ratio=10", "chi=0.6",
             "N_Omega=0.0001", "dt0=1", "corner 1", "corner 5", "corner 7", "3d corner 1",
             "cylinder low salt", "cylinder slow ions",
             # issue 21's chemistry (pH 7->3 and the OH⁻ pH cases, 10–35 s each, run in `ngsgel stress`)
             "chem pH 3->7", "chem Ca 0->5 mM", "chem Na2SO4 10->100", "chem La 0->1 mM"]
SLOW = {"corner 5", "3d corner 1", "cylinder low salt", "cylinder slow ions"}   # > 3 s each


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in SELECTION])
def test_stress_case(name):
    case = next(c for c in stress.design() if c[0] == name)
    r = stress.run_case(case, cap=120.0)
    print(f"\n{name}: {r}")
    assert r["outcome"] == "ok", r["message"]
    assert r["eq_volume"] < stress.EQ_TOL and r["eq_mu"] < stress.EQ_TOL
    assert r["conservation"] < stress.CONS_TOL and r["dissipation"] <= stress.DISS_TOL
    assert r["nonfinite"] == 0


@pytest.mark.slow
def test_the_coarse_section_stall_is_a_fold_that_the_network_viscosity_gets_past(tmp_path):
    """50 -> 500 mM on the very coarse cylinder section: every step beyond t = 6.6437 fails,
    down to Δt = 7e-9, at a state with no negative stiffness mode (a fold of the step: Newton
    contracts by θ = 1/2 there). The network's viscosity is engaged there, once
    (``Simulation._stabilize``), the run reaches its equilibria and passes every check, and
    the viscosity dissipates a small share of the fall of G (before, the run stopped
    with "no progress at t = 6.64"). The stabilisation is part of the run's state: stopped 5
    steps after it and resumed from the checkpoint, the run gives the uninterrupted series;
    summary.json and the checkpoint hold its record."""
    from ngsgel import simulation
    from ngsgel.simulation import CHECKPOINT, read_checkpoint
    case = dict(c_low=50.0, c_high=500.0)
    # the checks of the stress case (a generous wall cap: the run, not the cap, must end it)
    sim, targets = stress._cylinder(case, 900.0, out=str(tmp_path / "whole"))
    row = {}
    assert stress._verdict(row, sim, targets) == "ok", row
    assert row["eq_volume"] < stress.EQ_TOL and row["conservation"] < stress.CONS_TOL
    assert row["dissipation"] <= stress.DISS_TOL
    whole = json.loads((tmp_path / "whole" / "summary.json").read_text())
    (rec,) = whole["stabilizations"]
    assert rec["t"] == pytest.approx(6.6437, abs=1e-3) and rec["negative_modes"] == 0
    assert rec["tau"] == pytest.approx(simulation.STABILIZE_TIME * rec["t"], rel=1e-12)
    # a viscous stress of relaxation time τ dissipates ~τ/(t − t_ref) of what a smooth
    # motion releases: at most STABILIZE_TIME of the fall of G (1.2e-3 at 1e-2)
    assert 0.0 < rec["dissipated"] < simulation.STABILIZE_TIME * rec["G_drop"]
    # stopped after the stabilisation and resumed
    t = np.genfromtxt(tmp_path / "whole" / "series.csv", delimiter=",", names=True)["t"]
    n_on = int(np.sum(t[1:] <= rec["t"]))          # the accepted steps before it
    with pytest.raises(SimulationInterrupted):
        stress._cylinder(case, 900.0, out=str(tmp_path / "part"),
                         control=RunControl(max_steps=n_on + 5))
    part = json.loads((tmp_path / "part" / "summary.json").read_text())
    assert part["stabilizations"][0]["t"] == rec["t"]
    meta, _ = read_checkpoint(tmp_path / "part" / CHECKPOINT)
    assert meta["stabilizations"] == part["stabilizations"]
    with pytest.raises(SimulationInterrupted):       # 30 steps on: the snap and after it
        stress._cylinder(case, 900.0, out=str(tmp_path / "part"),
                         control=RunControl(resume=True, max_steps=30))
    a, b = (np.genfromtxt(tmp_path / d / "series.csv", delimiter=",", names=True)
            for d in ("part", "whole"))
    assert a.dtype.names == b.dtype.names and len(a) == n_on + 36 < len(b)
    for name in a.dtype.names:
        if "wall" not in name and "cpu" not in name:
            np.testing.assert_allclose(a[name], b[:len(a)][name], rtol=1e-12, atol=0.0,
                                       err_msg=name)
    resumed = json.loads((tmp_path / "part" / "summary.json").read_text())
    assert resumed["stabilizations"][0]["dissipated"] > part["stabilizations"][0]["dissipated"]


def test_stress_outputs_read_back(tmp_path):
    """stress.csv and stress_summary.json hold the rows and summary that produced them."""
    import csv
    import json
    rows = [stress.run_case(next(c for c in stress.design() if c[0] == n), cap=120.0)
            for n in ("c_ion=1000", "dt0=1")]
    summary = stress.summarize(rows, 1.5)
    stress.write_outputs(rows, summary, str(tmp_path))
    with open(tmp_path / "stress.csv") as f:
        back = list(csv.DictReader(f))
    assert len(back) == len(rows) and list(back[0]) == stress.COLUMNS
    for b, r in zip(back, rows):
        for k in stress.COLUMNS:
            if isinstance(r.get(k), float):
                assert float(b[k]) == pytest.approx(r[k], rel=5e-6, abs=1e-300), k
            else:
                assert b[k] == str(r.get(k, "")), k
    assert json.loads((tmp_path / "stress_summary.json").read_text()) == \
        json.loads(json.dumps(summary))
    assert (tmp_path / "stress.png").stat().st_size > 5_000


# ----------------------------------------------------------------------------------------
# the randomised sample (issue 23; the full run of 300 cases: benchmarks/stress.md)
def test_sample_is_a_latin_hypercube():
    """Every continuous factor has one case in each of the n strata of its (log) range, up to
    the 4-digit rounding at a stratum's edge; every option of a discrete factor has an equal
    share (±1); the same seed gives the same cases, another seed others."""
    n = 40
    cases = stress.sample(n, 3)
    assert len(cases) == n and cases == stress.sample(n, 3) and cases != stress.sample(n, 4)
    for k, (lo, hi, log) in stress.SAMPLE_FACTORS.items():
        v = np.array([c[4][k] for c in cases])
        assert lo * (1 - 5e-3) <= v.min() and v.max() <= hi * (1 + 5e-3), k
        x = np.log(v / lo) / np.log(hi / lo) if log else (v - lo) / (hi - lo)
        counts = np.bincount(np.clip((x * n).astype(int), 0, n - 1), minlength=n)
        assert counts.max() <= 2 and np.count_nonzero(counts == 0) <= 1, (k, counts)
    for k, options in stress.SAMPLE_CHOICES.items():
        shares = [sum(c[4][k] == o for c in cases) for o in options]
        assert max(shares) - min(shares) <= 1, (k, shares)
    assert {c[2] for c in cases} == set(stress.SAMPLE_CHOICES["kinematics"])


def test_sample_case_command_and_its_files(tmp_path):
    """``ngsgel stress --sample 300 --seed 1 --case 9`` (a radial case, ~1 s) runs that case
    alone; stress.csv, stress_summary.json and stress_report.md hold its row: its factors as
    sampled, the outcome, the per-factor counts and the command that reproduces it."""
    import csv
    r = ngsgel("stress", "--sample", "300", "--seed", "1", "--case", "9", "--out", "s",
               "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    q = stress.sample(300, 1)[9][4]
    with open(tmp_path / "s" / "stress.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and list(rows[0]) == stress.COLUMNS + stress.SAMPLE_COLUMNS
    row = rows[0]
    assert row["case"] == "sample 9" and row["outcome"] == "ok", row["message"]
    for k in stress.SAMPLE_COLUMNS:
        if k == "pH" and q["ions"] != "weak acid":
            assert row[k] == ""                 # pH acts on weak groups only
        else:
            assert (float(row[k]) == pytest.approx(q[k], rel=1e-6) if isinstance(q[k], float)
                    else row[k] == q[k]), k
    assert float(row["conservation"]) < stress.CONS_TOL
    assert float(row["eq_volume"]) < stress.EQ_TOL and float(row["eq_mu"]) < stress.EQ_TOL
    summary = json.loads((tmp_path / "s" / "stress_summary.json").read_text())
    assert summary["counts"] == {"ok": 1} and summary["seed"] == 1 and summary["sample"] == 300
    for factor, bins in summary["by_factor"].items():
        assert sum(sum(c.values()) for _, c in bins) == (0 if factor == "pH" and
                                                         q["ions"] != "weak acid" else 1)
    command = "ngsgel stress --sample 300 --seed 1 --case 9"
    assert {w["command"] for w in summary["worst_cases"]} == {command}
    cons = next(w for w in summary["worst_cases"] if w["why"] == "conservation")
    assert cons["value"] == pytest.approx(float(row["conservation"]), rel=1e-5)
    report = (tmp_path / "s" / "stress_report.md").read_text()
    assert "| ok | 1 |" in report and f"`{command}`" in report
    # the assembly that served it (a 1D case: "auto", compiled only where marked here)
    assert row["assembly"] in ("pointwise", "ngsolve")
    assert summary["assembly"] == {row["assembly"]: 1}
    assert f"Cases by assembly: {row['assembly']} 1." in report
    assert f"| kinematics | {q['kinematics']} | 1 | 0 | 0 | 0 | 0 |" in report
    assert (tmp_path / "s" / "stress.png").stat().st_size > 5_000
    # a study stopped early keeps its rows; --report rebuilds the rest from them
    for name in ("stress_summary.json", "stress_report.md", "stress.png"):
        (tmp_path / "s" / name).unlink()
    r = ngsgel("stress", "--sample", "300", "--seed", "1", "--report", "--out", "s",
               "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "s" / "stress_summary.json").read_text())
    assert again["wall_s"] == pytest.approx(float(row["wall_s"]), rel=1e-5)   # the cases' sum

    def same(a, b):         # the CSV keeps 6 digits (rounding to 5 here could differ)
        if isinstance(a, float):
            return a == pytest.approx(b, rel=1e-5)
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a if k != "wall_s")
        if isinstance(a, list):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
        return a == b
    assert same(again, summary)
    assert (tmp_path / "s" / "stress_report.md").read_text() == report


def test_a_long_run_at_large_steps_keeps_its_ions_beyond_the_stored_digits():
    """Sample 163 (a long cylinder of a Na₂SO₄ gel swollen 126-fold, Δt up to 2e5 L0²/D1 on
    cells graded 100): one ulp of the stored potentials moves the ions' mass rows by 1e-8 –
    1e-6 of their storage there, so Newton could not balance them, and 2.9e-8 of the Na⁺ was
    lost over the run (for any Newton tolerance). With Newton's updates kept in compensated
    arithmetic (``GelForms.move``): 1.7e-10."""
    row = stress.run_case(stress.sample(300, 1)[163], cap=120.0)
    assert row["outcome"] == "ok" and row["t_reached"] > 1e5
    assert row["conservation"] < 1e-9 and row["J_eq"] > 100.0
