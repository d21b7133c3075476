"""Faults (issue 23, point 3): what a run leaves when it is killed, refused, or out of disk,
and what ``--resume`` makes of it.

- SIGKILL in the middle of a series.csv row, a VTK frame, the .pvd, a checkpoint, its rows
  and summary.json (the testing hook NGSGEL_FAULT of ``ngsgel.files``), and at a seeded
  random moment: every file left is whole (or the old one; a half row only at the end of
  series.csv), and ``--resume`` gives the uninterrupted run's folder, byte for byte.
- A truncated checkpoint, one of another version and one of another run with the same dofs
  are refused, naming the file and why (a ValueError; exit code 2 from the CLI).
- A second run into a folder a live run writes is refused; a killed run leaves no lock.
- A full disk (``ulimit -f``) stops the run with one line naming the file and the OS error,
  every row before intact; freed, ``--resume`` completes it.
- Memory per step over a long run is bounded (benchmarks/memory.md).

The ``ngsgel run`` processes are forked from a server that imported ngsgel once
(``_runs.forked``).
"""
import json
import os
import random
import re
import shutil
import signal
import time

import numpy as np
import pytest

import ngsgel as g
import ngsgel.files as files
from ngsgel import cli, geometries as geo
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.observers import Observer
from ngsgel.rows import Rows
from ngsgel.simulation import (CHECKPOINT_VERSION, RunControl, SimulationInterrupted,
                               read_checkpoint)
from ngsgel.vtk import read_pvd, read_vtu

from _runs import forked, rows as count_rows, run_forked, same_outputs
from conftest import column_simulation

SEED = 23
KILLED = -signal.SIGKILL
ONE_D = ("constrained", ["figures=false"])          # 131 steps, no VTK (1D)
# a small plane-strain beam: 43 steps, 11 VTK frames, a checkpoint at step 25 (frame 5)
BEAM = ("beam", ["figures=false", "ny=4", "nz=1", "t_end=1"])


def _run(scene, out, sets):
    return ["run", scene, "--preset", "fast", "--out", str(out), "--quiet"] + \
        [a for s in sets for a in ("--set", s)]


def _resume(scene, out):
    return ["run", scene, "--resume", str(out), "--quiet"]


def _killed(argv, log, where):
    """``ngsgel argv``, SIGKILLed by the hook in the middle of the write ``where``."""
    code, out = run_forked(argv, log, env={"NGSGEL_FAULT": where})
    assert code == KILLED, f"not killed at {where} (exit {code}): {out}"


def _finished(argv, log):
    code, out = run_forked(argv, log)
    assert code == 0, out
    return out


def _lines(path):
    return open(path, newline="").read().split("\r\n")


def _whole_rows(path, reference):
    """The rows of series.csv at ``path`` that are whole: they must be the uninterrupted
    run's first rows, byte for byte, a part of the next one at most after them. Returns
    (rows, the length of the part)."""
    got, ref = _lines(path), _lines(reference)
    *whole, part = got
    assert whole == ref[:len(whole)], "a row differs from the uninterrupted run's"
    assert ref[len(whole)].startswith(part) and len(part) < len(ref[len(whole)])
    return len(whole) - 1, len(part)


def _temporaries(folder):
    return sorted(os.path.relpath(os.path.join(r, f), folder) for r, _, fs in os.walk(folder)
                  for f in fs if re.search(r"\.tmp\d+$", f))


def _checkpoint_rows(folder, reference):
    """Steps of the checkpoint in ``folder``; its rows, formatted as series.csv's, must be
    the uninterrupted run's."""
    meta, _ = read_checkpoint(str(folder / "checkpoint.npz"))
    n, width = meta["rows"], len(meta["columns"])
    data = np.fromfile(folder / "checkpoint.rows", "<f8")[:n * width].reshape(n, width)
    ints = set(meta["int_columns"])
    text = [",".join(str(int(v)) if c in ints else f"{v:.12g}"
                     for c, v in zip(meta["columns"], r)) for r in data]
    assert text == _lines(reference)[1:n + 1]
    return meta["stepper"]["stats"]["accepted"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted runs: {scene: folder}."""
    done = {}
    for scene, sets in (ONE_D, BEAM):
        out = tmp_path_factory.mktemp(f"{scene}_full")
        _finished(_run(scene, out, sets), out.parent / f"{scene}_full.log")
        done[scene] = out
    return done


def test_sigkill_mid_row_checkpoint_and_summary_then_resume(reference, tmp_path):
    """The 1D run killed in series.csv row 39, in its checkpoint at step 75, at a random
    moment, in its checkpoint rows and in summary.json; each time resumed."""
    scene, sets = ONE_D
    full, out = reference[scene], tmp_path / "run"
    ref_csv = full / "series.csv"
    _killed(_run(scene, out, sets), tmp_path / "a.log", "csv:40")
    # the header and the t = 0 row are write 1: rows 0-38 whole, half of row 39
    rows, part = _whole_rows(out / "series.csv", ref_csv)
    assert rows == 39 and part == (len(_lines(ref_csv)[40]) + 2) // 2
    assert _checkpoint_rows(out, ref_csv) == 25 and _temporaries(out) == []
    assert not (out / "summary.json").exists()
    assert (out / files.LOCK_NAME).read_text().strip().isdigit()    # stale, but not held

    _killed(_resume(scene, out), tmp_path / "b.log", "npz:2")   # at 50, then 75
    assert _whole_rows(out / "series.csv", ref_csv) == (76, 0)  # rows 0-75; no half row
    assert _checkpoint_rows(out, ref_csv) == 50                 # the old one, whole
    tmp = _temporaries(out)         # the half-written checkpoint, never renamed
    assert len(tmp) == 1 and re.fullmatch(r"checkpoint\.npz\.tmp\d+", tmp[0]), tmp
    assert 0 < os.path.getsize(out / tmp[0]) < os.path.getsize(out / "checkpoint.npz")

    rng = random.Random(SEED)                   # a moment from outside
    k, delay = rng.randint(80, 120), rng.uniform(0.0, 0.02)
    p = forked(_resume(scene, out), tmp_path / "c.log")
    while p.is_alive() and count_rows(out / "series.csv") < k:
        time.sleep(0.002)
    time.sleep(delay)
    p.kill()
    p.join()
    assert p.exitcode == KILLED, f"the run ended before row {k}: choose earlier moments"
    rows, _ = _whole_rows(out / "series.csv", ref_csv)
    assert rows >= k and _checkpoint_rows(out, ref_csv) in (75, 100)
    # the dead run's, removed by the next one; this run's own, where the kill fell inside
    # its checkpoint at 100 (the moment is wall time: ~5 steps of 1D run in the delay), is
    # removed by the next ones (checked with summary.json's below)
    assert [t for t in _temporaries(out) if not t.endswith(f".tmp{p.pid}")] == []

    _killed(_resume(scene, out), tmp_path / "d.log", "rows:2")    # its second checkpoint
    assert _checkpoint_rows(out, ref_csv) in (100, 125)
    _killed(_resume(scene, out), tmp_path / "e.log", "json:1")    # the job's summary.json
    assert not (out / "summary.json").exists()
    assert [t.rsplit(".tmp", 1)[0] for t in _temporaries(out)] == ["summary.json"]
    meta, _ = read_checkpoint(str(out / "checkpoint.npz"))
    assert meta["finished"] and _checkpoint_rows(out, ref_csv) == 130

    _finished(_resume(scene, out), tmp_path / "f.log")
    # sessions b-f resumed, and a-e each wrote a checkpoint before it died: 5 resumes
    same_outputs(full, out, resumes=5)
    assert _temporaries(out) == [] and not (out / files.LOCK_NAME).exists()


def test_sigkill_mid_vtk_frame_and_pvd_then_resume(reference, tmp_path):
    """The beam killed while writing frame 6 (after the checkpoint at step 25), then while
    writing the .pvd that lists frame 6 again; resumed, the same frames and .pvd."""
    scene, sets = BEAM
    full, out = reference[scene], tmp_path / "run"
    _killed(_run(scene, out, sets), tmp_path / "a.log", "vtu:7")
    vtk, ref_vtk = out / "vtk", full / "vtk"
    written = sorted(f for f in os.listdir(vtk) if f.endswith(".vtu"))
    assert written == [f"beam_{k:05d}.vtu" for k in range(6)]
    for f in written:                           # whole, and the uninterrupted run's
        assert (vtk / f).read_bytes() == (ref_vtk / f).read_bytes()
        assert read_vtu(str(vtk / f))["time"] == read_pvd(str(ref_vtk / "beam.pvd"))[
            int(f[5:10])][0]
    assert [t for t, _ in read_pvd(str(vtk / "beam.pvd"))] == \
        [t for t, _ in read_pvd(str(ref_vtk / "beam.pvd"))][:6]
    assert [os.path.dirname(t) for t in _temporaries(out)] == ["vtk"]

    _killed(_resume(scene, out), tmp_path / "b.log", "pvd:1")    # frame 6 written again
    assert (vtk / "beam_00006.vtu").read_bytes() == (ref_vtk / "beam_00006.vtu").read_bytes()
    assert len(read_pvd(str(vtk / "beam.pvd"))) == 6          # the old .pvd, whole
    assert [t.rsplit(".tmp", 1)[0] for t in _temporaries(out)] == ["vtk/beam.pvd"]

    _finished(_resume(scene, out), tmp_path / "c.log")
    # b died before a checkpoint: the run resumed once (from a's)
    same_outputs(full, out, resumes=1)
    assert len(read_pvd(str(vtk / "beam.pvd"))) == 11 and _temporaries(out) == []


# ------------------------------------------------------------------------------ refused
@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """The folder of a 1D run stopped after 6 steps (its checkpoint written)."""
    base = tmp_path_factory.mktemp("stopped")
    with pytest.raises(SimulationInterrupted, match="stopped after 6 steps"):
        column_simulation(base / "run").run(10.0, control=RunControl(max_steps=6))
    return base / "run"


def _copy(folder, to):
    shutil.copytree(folder, to)
    return to


def test_truncated_checkpoint_is_refused(stopped, tmp_path):
    out = _copy(stopped, tmp_path / "run")
    path = out / "checkpoint.npz"
    os.truncate(path, os.path.getsize(path) // 2)
    with pytest.raises(ValueError, match=rf"checkpoint {re.escape(str(path))} cannot be read "
                       r"\(BadZipFile: .*\): it is truncated or not a checkpoint of ngsgel"):
        column_simulation(out).run(10.0, resume=True)
    out = _copy(stopped, tmp_path / "rows")          # its rows cut: 6 of 7 rows whole
    rows = out / "checkpoint.rows"
    os.truncate(rows, os.path.getsize(rows) - 8)
    with pytest.raises(ValueError, match=r"counts 7 rows, its rows file .*checkpoint.rows "
                       r"holds 6: truncated or of another run"):
        column_simulation(out).run(10.0, resume=True)


def test_checkpoint_of_another_version_or_run_is_refused(stopped, tmp_path):
    out = _copy(stopped, tmp_path / "version")
    path = out / "checkpoint.npz"
    meta, arrays = read_checkpoint(str(path))
    np.savez(path, meta=np.array(json.dumps(dict(meta, version=CHECKPOINT_VERSION - 1))),
             **arrays)
    with pytest.raises(ValueError, match=rf"checkpoint {re.escape(str(path))} is of version "
                       rf"{CHECKPOINT_VERSION - 1}, this ngsgel reads version "
                       rf"{CHECKPOINT_VERSION}: start the run afresh"):
        column_simulation(out).run(10.0, resume=True)
    # the same mesh and dofs: another run name, another diffusivity
    out = _copy(stopped, tmp_path / "foreign")
    sim = column_simulation(out, name="another")
    assert sim.forms.ndof == meta["ndof"]
    with pytest.raises(ValueError, match=rf"checkpoint {re.escape(str(out))}/checkpoint.npz "
                       "is of another run: its name is 'run', this run's 'another': resume "
                       "with the settings it was made with"):
        sim.run(10.0, resume=True)
    D = [table1_model(d).species[0].D for d in (1e-2, 2e-2)]
    sim = g.Simulation(geo.interval(1.0, 8), table1_model(2e-2), "confined1d",
                       {"bottom": "fix", "top": "permeable"},
                       g.Protocol.step(g.salt_bath(50.0), g.salt_bath(60.0)), out=str(out))
    assert sim.forms.ndof == meta["ndof"]
    with pytest.raises(ValueError, match=re.escape(f"is of another run: its model.species[0]."
                                                   f"D is {D[0]!r}, this run's {D[1]!r}")):
        sim.run(10.0, resume=True)


def test_cli_refuses_foreign_and_truncated_checkpoints(reference, tmp_path, capsys):
    """``--resume`` with another salt factor (same dofs), or a truncated checkpoint: one
    line, exit code 2, the folder left as it was."""
    out = _copy(reference["constrained"], tmp_path / "run")
    before = {f: (out / f).read_bytes() for f in os.listdir(out)}
    assert cli.main(_resume("constrained", out) + ["--set", "ratio=2"]) == 2
    err = capsys.readouterr().err
    # the solvent potential of the bath after the jump: 3 x 200 mM, this run's 2 x 200 mM
    mu = [table1_model(1e-2).bath_state(salt_bath(c)).mu[0] for c in (600.0, 400.0)]
    assert err == (f"ngsgel run: error: checkpoint {out}/checkpoint.npz is of another run: "
                   f"its baths[1][0] is {mu[0]!r}, this run's {mu[1]!r}: resume with the "
                   "settings it was made with, or start afresh in another folder\n")
    os.truncate(out / "checkpoint.npz", os.path.getsize(out / "checkpoint.npz") // 2)
    before["checkpoint.npz"] = (out / "checkpoint.npz").read_bytes()
    assert cli.main(_resume("constrained", out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ngsgel run: error: checkpoint {out}/"
                                               "checkpoint.npz cannot be read (BadZipFile")
    assert {f: (out / f).read_bytes() for f in os.listdir(out)} == before


# ------------------------------------------------------------------------------ lock
def test_second_run_into_a_live_folder_is_refused(reference, tmp_path):
    scene, sets = ONE_D
    out = tmp_path / "run"
    first = forked(_run(scene, out, sets), tmp_path / "first.log")
    while first.is_alive() and count_rows(out / "series.csv") < 40:    # past a checkpoint
        time.sleep(0.002)
    os.kill(first.pid, signal.SIGSTOP)          # alive, holding the lock, until killed
    assert first.is_alive()
    assert (out / files.LOCK_NAME).read_text() == f"{first.pid}\n"
    run_json = (out / "run.json").read_bytes()
    refusal = (f"ngsgel run: error: output folder {out} is in use by a live run (process "
               f"{first.pid} holds {out}/{files.LOCK_NAME}): wait for it to end, or write to "
               "another folder\n")
    for argv in (_run(scene, out, ["ratio=2"]), _resume(scene, out)):
        assert run_forked(argv, tmp_path / "second.log") == (2, refusal)
    with pytest.raises(files.FolderInUse, match="is in use by a live run"):
        column_simulation(out).run(10.0)            # the API: the same lock
    assert (out / "run.json").read_bytes() == run_json     # the refused runs wrote nothing
    first.kill()
    first.join()
    assert first.exitcode == KILLED
    _finished(_resume(scene, out), tmp_path / "third.log")     # the kernel dropped the lock
    same_outputs(reference[scene], out)
    assert not (out / files.LOCK_NAME).exists()


def test_folder_lock_is_reentrant_and_released(tmp_path):
    with files.FolderLock(tmp_path):
        with files.FolderLock(tmp_path / "."):        # the job's and its main run's
            assert (tmp_path / files.LOCK_NAME).read_text() == f"{os.getpid()}\n"
        assert (tmp_path / files.LOCK_NAME).exists()
    assert not (tmp_path / files.LOCK_NAME).exists()


# ------------------------------------------------------------------------------ full disk
@pytest.mark.parametrize("limit, file", [(20000, "series.csv"), (12000, "checkpoint.npz")])
def test_full_disk_stops_the_run_rows_intact(reference, tmp_path, limit, file):
    """``ulimit -f``: a row of series.csv passes the limit (the file is cut back to the rows
    before it), or the first checkpoint (~17 kB) does not fit; resumed without the limit:
    the full run."""
    scene, sets = ONE_D
    full, out = reference[scene], tmp_path / "run"
    code, err = run_forked(_run(scene, out, sets), tmp_path / "a.log", fsize=limit)
    path = out / file
    assert code == 1 and len(err.splitlines()) == 1, err
    assert re.fullmatch(rf"ngsgel run: failed: constrained stopped at t = \S+ \(last accepted "
                        rf"step; outputs kept in {out}\): cannot write {path}: File too large "
                        r"\(EFBIG\)\n", err), err
    rows, part = _whole_rows(out / "series.csv", full / "series.csv")
    assert part == 0
    ends = np.cumsum([len(l) + 2 for l in _lines(full / "series.csv")[:-1]])   # of each line
    if file == "series.csv":                    # every row that fits, the next did not
        assert rows == np.searchsorted(ends, limit, side="right") - 1 < 131
        assert _checkpoint_rows(out, full / "series.csv") == 25 * ((rows - 1) // 25)
    else:                                       # the rows up to the first checkpoint
        assert rows == 26 and not path.exists() and ends[rows] < limit
    assert _temporaries(out) == []
    _finished(_resume(scene, out), tmp_path / "b.log")
    same_outputs(full, out, resumes=1 if file == "series.csv" else 0)


# ------------------------------------------------------------------------------ memory
def _rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmRSS:"))


def test_memory_per_step_is_bounded(tmp_path):
    """2000 fixed steps with a checkpoint every 25: the resident memory grows by less than
    300 bytes per step (the rows, 88 B each, and the array's doubling; the list of dicts
    before issue 23 took ~1.3 kB per step), and a late checkpoint costs what an early one
    does (its rows are appended, not rewritten)."""
    marks = {}

    class Marks(Observer):
        key = "marks"

        def step_done(self, sim):
            n = sim.stepper.stats.accepted
            if n in (200, 2000):
                rss, times = _rss(), []
                for _ in range(5):          # the fastest of 5: a late one is not a hiccup
                    t0 = time.perf_counter()
                    sim.write_checkpoint()
                    times.append(time.perf_counter() - t0)
                marks[n] = (rss, min(times))

    # chord iterations: one factorisation per step, at half the cost of Newton's
    sim = column_simulation(tmp_path, fixed_dt=1e-3, jacobian="reuse", observers=[Marks()])
    sim.run(2.0, control=RunControl(checkpoint_every=25, checkpoint_seconds=0))
    assert sim.stats.accepted == 2000 and len(sim.rows) == 2001
    growth = (marks[2000][0] - marks[200][0]) / 1800
    print(f"\nRSS growth {growth:.0f} B/step; checkpoint at 200 steps {1e3 * marks[200][1]:.2f} "
          f"ms, at 2000 {1e3 * marks[2000][1]:.2f} ms")
    assert growth < 300
    assert marks[2000][1] < 3 * marks[200][1] + 2e-3


def test_rows_read_back_as_the_dicts_appended():
    rows, dicts = Rows(), [{"t": 0.1 * k, "newton": k, "u": -k / 3} for k in range(40)]
    for d in dicts:
        rows.append(d)
    assert list(rows) == dicts and rows == dicts and len(rows) == 40
    assert rows[-1] == dicts[-1] and rows[5:8] == dicts[5:8] and rows[-3:] == dicts[-3:]
    assert type(rows[3]["newton"]) is int and rows.column("newton").dtype == np.int64
    assert np.array_equal(rows.column("u"), [d["u"] for d in dicts])
    assert rows.array.shape == (40, 3) and rows.copy() == rows
    with pytest.raises(ValueError, match=r"a row with the columns \['t', 'u'\] among rows "
                       r"with the columns \['t', 'newton', 'u'\]"):
        rows.append({"t": 1.0, "u": 0.0})
    with pytest.raises(IndexError):
        rows[40]
