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


def _phase(out, *launcher, extra=()):
    cmd = [*launcher, sys.executable, "-m", "ngsgel", "phase-diagram", "--n-salt", "2",
           "--n-d", "2", "--out", str(out), "--quiet", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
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
            "mpirun -np 2 only run, phase-diagram, stress run") in r.stderr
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
