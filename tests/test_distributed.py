"""Runs on a distributed mesh (issue 20, item 1): ``mpiexec -np N ngsgel run`` of a 3D scene
gives the serial run's numbers (every series column to 1e-9 relative, the acceptance is 1e-6),
rank 0 writes series.csv / summary.json (``mpi_ranks``) and a .pvtu per frame over the ranks'
pieces, which read back to the serial frame's points and fields; a run stopped after some
steps resumes under MPI with the serial run's rows and frames. np = 3 is oversubscribed on 2 cores
(rank 0 keeps no elements: 3 ranks are the first real split)."""
import csv
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ngsgel.vtk import read_frame, read_pvd

pytestmark = pytest.mark.slow

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
needs_mpi = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
COLUMN = ["--set", "model=3d", "--set", "n_cells=12", "--set", "figures=false",
          "--set", "n_vtk=3", "--preset", "fast"]
RUN_TIME = ("wall_s", "cpu_s")


def _run(out, ranks=1, extra=(), check=True):
    launcher = [MPIEXEC, "-np", str(ranks)] if ranks > 1 else []
    cmd = [*launcher, sys.executable, "-m", "ngsgel", "run", "constrained", *COLUMN,
           "--out", str(out), "--quiet", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if check:
        assert r.returncode == 0, r.stderr[-3000:]
    return r


def _series(out):
    with open(os.path.join(out, "series.csv")) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


def _close(a, b, rtol=1e-9):
    """Largest difference of every column, relative to the column's size."""
    assert a.keys() == b.keys() and len(a["t"]) == len(b["t"])
    return max(float(np.abs(a[c] - b[c]).max() / max(np.abs(a[c]).max(), 1e-300)) for c in a)


def _frame(path):
    """A frame's cells (their points' positions and fields, in cell node order) sorted by
    their centres: the pieces of a distributed mesh hold the same elements in another order,
    and fields derived from Grad u differ between elements at a shared point."""
    f = read_frame(path)
    n = len(f["points"])
    # the electric gauge (μ_m + z_m δ, φ + δ moves no ion) is set by round-off at small Δt:
    # compare μ_m − z_m φ, and φ itself to the acceptance's 1e-6
    data = dict(f["point_data"])
    for ion, z in (("Na", 1), ("Cl", -1)):
        data[f"mu_{ion}"] = data[f"mu_{ion}"] - z * data["phi"]
    f["phi"] = data.pop("phi")
    table = np.hstack([f["points"]] + [np.reshape(v, (n, -1))
                                       for _, v in sorted(data.items())])
    starts = np.concatenate([[0], f["offsets"][:-1]])
    table = np.hstack([table, f["phi"][:, None]])
    cells = [table[f["connectivity"][a:b]] for a, b in zip(starts, f["offsets"])]
    centres = np.array([c[:, :3].mean(axis=0) for c in cells])
    order = np.lexsort(np.round(centres[:, ::-1].T, 9))
    return np.vstack([cells[i] for i in order]), f


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    _run(out)
    return out


def _check_frames(out, serial, ranks):
    """The .pvd's frames are .pvtu over the pieces of the ranks with elements (1 .. N−1),
    equal to the serial run's frames."""
    frames, frames0 = read_pvd(str(out / "vtk" / "constrained.pvd")), \
        read_pvd(str(serial / "vtk" / "constrained.pvd"))
    assert [t for t, _ in frames] == pytest.approx([t for t, _ in frames0[:len(frames)]],
                                                   rel=1e-9)
    assert len(frames) <= len(frames0)
    for (_, p), (_, p0) in zip(frames, frames0):
        assert p.endswith(".pvtu")
        (table, f), (table0, f0) = _frame(p), _frame(p0)
        assert f["pieces"] == ranks - 1 and f["time"] == pytest.approx(f0["time"], rel=1e-9)
        assert f["point_data"].keys() == f0["point_data"].keys()
        assert table.shape == table0.shape
        diff = np.abs(table - table0)
        assert diff[:, :-1].max() < 1e-8 * max(np.abs(table0).max(), 1.0)
        assert diff[:, -1].max() < 1e-6          # φ, with the gauge's round-off
    return len(frames)


@needs_mpi
def test_distributed_run_equals_serial(serial, tmp_path):
    """np = 2: the whole mesh on rank 1, the solver on the matrix gathered to rank 0."""
    out = tmp_path / "np2"
    _run(out, 2)
    diff = _close(_series(serial), _series(out))
    print(f"\nnp = 2: largest relative difference of series.csv {diff:.2e}")
    assert diff < 1e-9
    s0, s = (json.loads((d / "summary.json").read_text()) for d in (serial, out))
    assert s["mpi_ranks"] == 2 and s0["mpi_ranks"] == 1
    assert (s["ndof"], s["mesh"]) == (s0["ndof"], s0["mesh"])      # global counts
    assert s["steps_accepted"] == s0["steps_accepted"]
    assert _check_frames(out, serial, 2) >= 3


@needs_mpi
def test_distributed_krylov_run_equals_serial(serial, tmp_path):
    """np = 3 with the distributed Krylov solver (GMRES + BDDC of the fixed-stress block
    preconditioner, nothing gathered to rank 0): the serial direct run's first rows to 1e-8,
    the same Newton iterations."""
    out = tmp_path / "krylov"
    r = _run(out, 3, extra=("--max-steps", "15", "--linear-solver", "krylov"), check=False)
    assert r.returncode == 1, r.stderr[-3000:]           # interrupted by --max-steps
    a, b = _series(serial), _series(out)
    n = len(b["t"])
    assert n == 16
    diff = _close({c: v[:n] for c, v in a.items()}, b)
    print(f"\nnp = 3, Krylov: largest relative difference of the first {n} rows {diff:.2e}")
    assert diff < 1e-8
    s = json.loads((out / "summary.json").read_text())
    assert s["linear_solver"] == "krylov" and s["mpi_ranks"] == 3
    assert 0 < s["krylov_iterations"] < 120 * s["newton_iterations"]


@needs_mpi
def test_distributed_run_resumes(serial, tmp_path):
    """np = 3 (two parts): stopped after 20 steps, resumed for 40 more (stopped again), its
    61 rows and its frames are the serial run's first ones (the whole run at np = 3 would
    cost 2x the serial one on 2 cores)."""
    out = tmp_path / "resumed"
    r = _run(out, 3, extra=("--max-steps", "20"), check=False)
    assert r.returncode == 1 and "interrupted" in r.stderr, r.stderr[-2000:]
    assert {"checkpoint.npz", "checkpoint.rank1.npz", "checkpoint.rank2.npz"} <= \
        set(os.listdir(out))
    assert len(_series(out)["t"]) == 21          # t = 0 and 20 steps, kept
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    # resuming with other ranks is refused with a clear error
    r = subprocess.run([MPIEXEC, "-np", "2", sys.executable, "-m", "ngsgel", "run",
                        "constrained", "--resume", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "MPI ranks" in r.stderr, r.stderr[-2000:]
    r = subprocess.run([MPIEXEC, "-np", "3", sys.executable, "-m", "ngsgel", "run",
                        "constrained", "--resume", str(out), "--quiet", "--max-steps", "40"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 1 and "interrupted" in r.stderr, r.stderr[-3000:]
    mine, full = _series(out), _series(serial)
    assert len(mine["t"]) == 61
    diff = _close({c: v[:61] for c, v in full.items()}, mine)
    print(f"\nresumed at np = 3: largest relative difference of series.csv {diff:.2e}")
    assert diff < 1e-9
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["resumes"] == 1 and s["mpi_ranks"] == 3
    assert s["steps_accepted"] == 60
    assert _check_frames(out, serial, 3) >= 3


@needs_mpi
def test_distributed_parts_equal_serial(tmp_path):
    """Integrals, point probes, residual norms and the gathered section of a revolved mesh
    (curved again after its distribution) at 3 ranks equal the serial values."""
    script = os.path.join(os.path.dirname(__file__), "distributed_parts.py")
    results = []
    for launcher in ([], [MPIEXEC, "-np", "3"]):
        path = tmp_path / f"parts{len(launcher)}.json"
        r = subprocess.run([*launcher, sys.executable, script, str(path)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        results.append(json.loads(path.read_text()))
    serial, dist = results
    assert (serial["ranks"], dist["ranks"]) == (1, 3) and serial["ndof"] == dist["ndof"]
    # a curved 2D mesh is curved again after distribution, onto the geometry (π/4 to 3e-5,
    # where straight edges would lose 2e-3)
    assert dist["disk_area"] == pytest.approx(np.pi / 4, rel=1e-4)
    for key in ("dry_volume", "disk_area", "residual_norm", "balance_norm"):
        assert dist[key] == pytest.approx(serial[key], rel=1e-10), key
    assert dist["point_u"] == pytest.approx(serial["point_u"], rel=1e-12, abs=1e-14)
    assert dist["block_norms"] == pytest.approx(serial["block_norms"], rel=1e-12)
    # (sorted by position: samples of neighbouring faces at one point are nudged 1e-9 into
    # their own faces, so their order, and values to ~1e-9 |Grad u|, may swap)
    assert np.array(dist["section"]) == pytest.approx(np.array(serial["section"]), abs=1e-8)
    # the revolved mesh is curved again after distribution: its volume is the quarter
    # cylinder's to 8e-4 (order-2 arcs of 45°), where chords would be 2.5e-2 short
    assert dist["dry_volume"] == pytest.approx(0.25 * np.pi * 1.0 * 2.0, rel=1e-3)
