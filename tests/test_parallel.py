"""Companion runs in worker processes (ngsgel.parallel): the same numbers as one after another
in this process, failures and signals passed on, every worker's run stoppable (issue 19)."""
import json
import multiprocessing
import os
import signal
import time

import numpy as np
import pytest

from conftest import column_simulation
from ngsgel.parallel import Workers, worker_processes
from ngsgel.simulation import RunControl, SimulationInterrupted


def square_or_fail(x, control):
    if x < 0:
        raise ValueError(f"x = {x} must be >= 0")
    return {"x2": x * x, "handles_signals": control.handle_signals,
            "has_flag": control.stop_flag is not None}


def slow_square(x, control):
    time.sleep(0.3)
    return square_or_fail(x, control)


RAN_HERE = []


def logged_square_or_fail(x, control):
    RAN_HERE.append(x)
    return square_or_fail(x, control)


def column_run(out, control):
    sim = column_simulation(out)
    sim.run(1e3, control=control)
    return sim.series("t")


def test_worker_processes_per_cores_and_runs():
    assert worker_processes(1, 8) == 0               # 1: in this process
    assert worker_processes(4, 2) == 2               # at most one per run
    assert worker_processes(3, 8) == 3
    assert worker_processes(None, 8) == (0 if (os.cpu_count() or 1) == 1
                                         else min(os.cpu_count(), 8))


@pytest.mark.parametrize("processes", [0, 2])
def test_workers_keep_the_order_and_pass_failures(processes):
    control = RunControl()
    with Workers(control, processes) as w:
        out = w.results([w.submit(square_or_fail, x) for x in (3, 1, 2)])
    assert [r["x2"] for r in out] == [9, 1, 4]
    # in a worker the parent handles the signals and stops the run through the shared flag;
    # the parent runs the call no worker has begun when it asks for the results
    assert all(r["handles_signals"] != r["has_flag"] for r in out)
    assert sum(r["has_flag"] for r in out) == (2 if processes else 0)
    with pytest.raises(ValueError, match="x = -1 must be >= 0"):
        with Workers(control, processes) as w:
            w.results([w.submit(square_or_fail, x) for x in (2, -1, 5)])


def test_stop_flag_interrupts_a_run_as_its_signal(tmp_path):
    """A set stop flag stops a simulation after its current step, checkpointed, as SIGTERM
    would; resumed, it ends where the uninterrupted run ends."""
    flag = multiprocessing.get_context("spawn").Value("i", int(signal.SIGTERM))
    with pytest.raises(SimulationInterrupted, match="interrupted by SIGTERM") as err:
        column_run(tmp_path / "a", RunControl(handle_signals=False, stop_flag=flag))
    assert err.value.signum == signal.SIGTERM
    assert os.path.exists(tmp_path / "a" / "checkpoint.npz")
    resumed = column_run(tmp_path / "a", RunControl(resume=True))
    full = column_run(tmp_path / "b", RunControl())
    assert len(full) > 5 and np.array_equal(resumed, full)


def test_signal_to_the_parent_stops_the_workers(tmp_path):
    """SIGTERM to the parent while it waits for its workers: each worker's run checkpoints and
    stops, the parent raises SimulationInterrupted with the signal."""
    control = RunControl()
    with pytest.raises(SimulationInterrupted) as err:
        with Workers(control, 2) as w:
            runs = [w.submit(column_run, str(tmp_path / f"r{k}")) for k in range(2)]
            os.kill(os.getpid(), signal.SIGTERM)      # caught: sets the workers' stop flag
            w.results(runs)
    assert err.value.signum == signal.SIGTERM
    for k in range(2):      # each run either stopped (checkpointed) or never began
        summary = tmp_path / f"r{k}" / "summary.json"
        if summary.exists():
            assert json.loads(summary.read_text())["status"] == "interrupted"
            assert (tmp_path / f"r{k}" / "checkpoint.npz").exists()


@pytest.mark.slow
def test_this_process_takes_the_calls_no_worker_has_begun():
    """As it asks for the results, this process runs the calls that no worker has begun (the
    last submitted first); the values keep the submitted order; a failure here skips this
    process's other calls and is raised once the workers' calls are done."""
    control = RunControl()
    with Workers(control, 2) as w:      # the workers busy with the first two
        out = w.results([w.submit(slow_square, x) for x in (1, 2, 3)])
    assert [r["x2"] for r in out] == [1, 4, 9]
    assert [r["has_flag"] for r in out] == [True, True, False]
    RAN_HERE.clear()
    with pytest.raises(ValueError, match="x = -1 must be >= 0"):
        with Workers(control, 2) as w:
            w.results([w.submit(slow_square, x) for x in (7, 8)]
                      + [w.submit(logged_square_or_fail, x) for x in (5, -1, 2)])
    assert RAN_HERE == [2, -1]


def test_a_job_that_fails_with_calls_queued_stops_at_once():
    """The job's own run fails while the workers run calls and more wait: the pool begins no
    more of them and the job ends with the failure (a call fed to the closing pool from its
    result thread killed that thread, and the pool's join waited for ever)."""
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="the main run failed"):
        with Workers(RunControl(), 2) as w:
            [w.submit(slow_square, x) for x in range(6)]
            raise RuntimeError("the main run failed")
    assert time.perf_counter() - start < 5.0


def test_constrained_companions_in_workers_equal_in_process(tmp_path):
    """Fig. 9's eight runs in two worker processes give byte-identical fig9.csv, series and
    the same fig9.json as one after another in this process."""
    from ngsgel.scenes import get
    scene = get("constrained")
    p = scene.resolve("fast", {"figures": True, "n_cells": 16})
    for k, workers in enumerate((1, 2)):
        scene.run(p, str(tmp_path / f"w{workers}"), control=RunControl(workers=workers))
    a, b = tmp_path / "w1", tmp_path / "w2"
    for name in ("fig9.csv", "series.csv", "runs/fig9_100mM_d0.001_cross/series.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert json.loads((a / "fig9.json").read_text()) == json.loads((b / "fig9.json").read_text())
    rows = json.loads((b / "fig9.json").read_text())
    assert len(rows) == 8 and all(r["steps"] > 10 for r in rows)


def test_cli_workers_must_be_positive(tmp_path):
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "constrained", "--workers", "0",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert "--workers must be an integer >= 1, got '0'" in r.stderr


def test_worker_processes_assemble_on_one_thread(monkeypatch):
    """A 3D body assembles with NGSolve's TaskManager, except in a process that shares the
    cores with sibling runs (a worker of ngsgel.parallel, an MPI rank): measured on
    `ngsgel stress --quick` under mpiexec -np 2, 42.7 s with two threads per rank, 24.6 s
    with one (serial: 28.3 s), the same rows."""
    from ngsgel import geometries as geo
    from ngsgel.forms import GelForms
    from ngsgel.inputs import table1_model
    from ngsgel.parallel import mark_shared
    mesh = geo.column_structured(0.25, geo.interval_nodes(1.0, 2, 1.0), 1)
    bcs = {"bottom": "fix_z", "top": "permeable", "back": "fix_x", "front": "fix_x",
           "left": "fix_y", "right": "fix_y"}
    monkeypatch.delenv("NGSGEL_SHARED_CORES", raising=False)
    assert GelForms(mesh, table1_model(1e-2), "3d", bcs).threads
    mark_shared()
    assert not GelForms(mesh, table1_model(1e-2), "3d", bcs).threads
    monkeypatch.delenv("NGSGEL_SHARED_CORES")
