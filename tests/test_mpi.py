"""Parameter studies over MPI ranks (issue 20, item 2): ``mpiexec -np N ngsgel phase-diagram``
spreads its runs over the ranks with rows identical to the serial run, rank 0 writes the files
and records the ranks; a command that does not run distributed is refused with a clear error
(``ngsgel run`` on a distributed mesh: tests/test_distributed.py).
mpiexec is the one of the MPI from PyPI (the test extra), next to this Python."""
import csv
import json
import os
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
RUN_TIME = ("wall_s", "cpu_s")


def _cli(out, *launcher, args):
    cmd = [*launcher, sys.executable, "-m", "ngsgel", *args, "--out", str(out), "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=out.parent)
    assert r.returncode == 0, r.stderr[-3000:]


def _phase(out, *launcher, extra=()):
    _cli(out, *launcher, args=("phase-diagram", "--n-salt", "2", "--n-d", "2", *extra))
    with open(out / "phase.csv") as f:
        rows = [{k: v for k, v in row.items() if k not in RUN_TIME} for row in csv.DictReader(f)]
    return rows, json.loads((out / "phase_summary.json").read_text())


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
def test_phase_diagram_over_ranks_equals_serial(tmp_path):
    serial, s1 = _phase(tmp_path / "serial", extra=("--workers", "1"))
    assert len(serial) == 8 and s1["mpi_ranks"] == 1
    for n in (2, 3):                      # 3: oversubscribed on 2 cores
        rows, summary = _phase(tmp_path / f"np{n}", MPIEXEC, "-np", str(n))
        assert rows == serial, n          # every number of every run, as text
        assert summary["mpi_ranks"] == n and summary["runs"] == 8
        assert summary["nonmonotonic_with_cross"] == s1["nonmonotonic_with_cross"]


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
def test_command_that_does_not_run_distributed_is_refused(tmp_path):
    r = subprocess.run([MPIEXEC, "-np", "2", sys.executable, "-m", "ngsgel", "equilibrium",
                        "--n", "3", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert ("ngsgel equilibrium: error: 'equilibrium' does not run distributed yet; under "
            "mpirun -np 2 only run, phase-diagram, stress, bench, fit run") in r.stderr
    assert not (tmp_path / "o").exists()


def test_mpi_launch_without_mpi4py_is_a_clear_error(monkeypatch):
    """What a user without the extra sees under mpirun (the launcher's variables set, the
    import of mpi4py failing)."""
    import builtins
    from ngsgel import parallel
    monkeypatch.setenv("PMI_SIZE", "2")
    real_import = builtins.__import__

    def no_mpi4py(name, *args, **kw):
        if name.startswith("mpi4py"):
            raise ImportError(name)
        return real_import(name, *args, **kw)
    monkeypatch.setattr(builtins, "__import__", no_mpi4py)
    with pytest.raises(RuntimeError, match=r'mpi4py is not installed: pip install "ngsgel\[mpi\]"'):
        parallel.mpi_comm()
    monkeypatch.setenv("PMI_SIZE", "1")           # one rank: a plain serial run
    assert parallel.mpi_comm() is None and parallel.is_root()


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
def test_bench_over_ranks_equals_serial(tmp_path):
    """`mpiexec -np 2 ngsgel bench constrained --quick`: the ladder's cases spread over the
    ranks; every column but the timings, and every probe curve, as the serial bench's."""
    import numpy as np
    args = ("bench", "constrained", "--quick")
    _cli(tmp_path / "serial", args=args)
    _cli(tmp_path / "np2", MPIEXEC, "-np", "2", args=args)
    rows, curves = {}, {}
    for name in ("serial", "np2"):
        with open(tmp_path / name / "bench.csv") as f:
            rows[name] = [{k: v for k, v in r.items() if k not in RUN_TIME}
                          for r in csv.DictReader(f)]
        curves[name] = dict(np.load(tmp_path / name / "constrained_curves.npz"))
        meta = json.loads((tmp_path / name / "bench.json").read_text())
        assert meta["mpi_ranks"] == (2 if name == "np2" else 1)
    assert len(rows["serial"]) >= 4 and rows["np2"] == rows["serial"]
    assert curves["np2"].keys() == curves["serial"].keys()
    for k, v in curves["serial"].items():
        assert np.array_equal(curves["np2"][k], v), k


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
def test_kinetic_fit_over_ranks_equals_serial(tmp_path):
    """`mpiexec -np 2 ngsgel fit kinetics`: the forward runs of each finite-difference
    Jacobian (two columns here) spread over the ranks; fit.json is the serial one but for the
    wall times (the same estimates, errors, residuals and number of forward runs)."""
    import numpy as np
    from ngsgel import calibration
    coarse = {"cells": 8, "hours_high": 4.0, "hours_low": 4.0, "rtol": 1e-2}
    th, V = calibration.VolumeHistory("sphere", "fast", coarse)({})
    t = np.linspace(0.0, 8.0, 33)
    Vd = np.interp(t, th, V) * (1.0 + 5e-4 * np.random.default_rng(0).standard_normal(len(t)))
    data = tmp_path / "cycle.csv"
    data.write_text("t_h,volume_ratio\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, Vd)))
    sets = [a for k, v in {**coarse, "D1": 7.0e-8, "D_ion": 3e-10}.items()
            for a in ("--set", f"{k}={v}")]
    args = ("fit", "kinetics", str(data), "--scene", "sphere", *sets)
    _cli(tmp_path / "serial", args=args)
    _cli(tmp_path / "np2", MPIEXEC, "-np", "2", args=args)
    fits = {}
    for name in ("serial", "np2"):
        fits[name] = json.loads((tmp_path / name / "fit.json").read_text())
        assert (tmp_path / name / "fit.png").stat().st_size > 10_000
    for k in ("wall_s", "forward_wall_s"):
        assert fits["np2"].pop(k) > 0 and fits["serial"].pop(k) > 0
    assert fits["np2"] == fits["serial"]
    assert fits["serial"]["forward_runs"] >= 5
    # and it is a fit: the truth (the sphere's D1, D_ion) within 3 stderr and 5 % (measured
    # 0.04 and 1.0 stderr)
    for name, true in (("D1", 4.69e-8), ("D_ion", 5e-10)):
        value, err = fits["serial"][name]["value"], fits["serial"][name]["stderr"]
        assert abs(value - true) < min(3 * err, 0.05 * true), (name, value, err)
