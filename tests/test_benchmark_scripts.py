"""The benchmark scripts (benchmarks/jacobian.py, linear3d.py, cylinder_mobility.py, mpi.py,
peer.py, memory.py, assembly.py, krylov.py, stabilization.py) in their smoke mode: the CSV they
write holds the rows of the table they write, and the numbers obey what the scripts measure
(chord iterations: the same answer in fewer factorisations; the direct and the iterative
solver: the same Newton update where GMRES converges; ngsgel and FEniCS: the same run; a long
run: a checkpoint that does not grow)."""
import csv
import os
import shutil
import subprocess
import sys

import pytest

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")

pytestmark = pytest.mark.slow


def _run(script, out, *args):
    r = subprocess.run([sys.executable, os.path.join(BENCH, script), "--smoke", "--out",
                        str(out), *args], capture_output=True, text=True, timeout=600,
                       cwd=BENCH, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr[-3000:]
    with open(out / script.replace(".py", ".csv")) as f:
        rows = list(csv.DictReader(f))
    return rows, (out / script.replace(".py", ".md")).read_text()


def test_jacobian_script_csv_and_table(tmp_path):
    rows, md = _run("jacobian.py", tmp_path, "--repeats", "1", "--scenes", "constrained")
    assert [r["jacobian"] for r in rows] == ["fresh", "reuse", "keep"]
    fresh, reuse, keep = ({k: float(v) if k not in ("scene", "jacobian", "shown") else v
                           for k, v in r.items()} for r in rows)
    assert fresh["factorizations"] == fresh["newton"]             # Newton: one per iteration
    assert reuse["factorizations"] < 0.6 * fresh["factorizations"]
    assert keep["factorizations"] < reuse["factorizations"]       # kept across steps
    assert abs(reuse["value"] - fresh["value"]) < 1e-6 * abs(fresh["value"])
    for r in (fresh, reuse, keep):       # the table is the CSV
        line = (f"| constrained | {r['jacobian']} | {r['cpu_s']:.2f} | {int(r['steps'])} | "
                f"{int(r['newton'])} | {int(r['factorizations'])} |")
        assert line in md, line


def test_memory_script_csv_and_table(tmp_path):
    """benchmarks/memory.py --smoke: a row per mark; the checkpoint does not grow with the
    steps (its rows are appended to checkpoint.rows), series.csv grows by the same bytes per
    step; the table is the CSV."""
    rows, md = _run("memory.py", tmp_path)
    assert [int(r["steps"]) for r in rows] == [150, 300, 450]
    r = [{k: float(v) for k, v in row.items()} for row in rows]
    # (150 rows in it would add 13 kB; the metadata's digits vary by a few bytes)
    assert max(x["checkpoint_kB"] for x in r) - min(x["checkpoint_kB"] for x in r) < 0.5
    per_step = [(b["series_kB"] - a["series_kB"]) / 150 for a, b in zip(r, r[1:])]
    assert 0.1 < per_step[0] < 0.3 and abs(per_step[1] - per_step[0]) < 0.02 * per_step[0]
    assert all(0 < x["ms_per_step"] < 100 and x["rss_MB"] > 10 for x in r)
    for x in r:
        line = (f"| {int(x['steps'])} | {x['rss_MB']:.1f} | {x['rss_growth_MB']:.2f} | "
                f"{x['bytes_per_step']:.0f} | {x['ms_per_step']:.2f} | {x['checkpoint_kB']:.1f} |")
        assert line in md, line


def test_linear3d_script_csv_and_table(tmp_path):
    rows, md = _run("linear3d.py", tmp_path)
    (r,) = rows
    assert int(r["dofs"]) > 1000 and r["converged"] == "True"
    assert float(r["rel_diff"]) < 1e-6        # GMRES reached UMFPACK's update
    assert f"| {r['dofs']} | {float(r['assemble_s']):.3f} | {float(r['umfpack_s']):.3f} |" in md


def test_cylinder_mobility_script_csv_and_table(tmp_path):
    """benchmarks/cylinder_mobility.py --smoke: a row per law and bath (current, reference),
    the table is the CSV, and "reference" (C I) is closer to equilibrium than "current"
    (C Cg⁻¹) at both ends."""
    rows, md = _run("cylinder_mobility.py", tmp_path)
    assert [(r["mobility_law"], r["bath"]) for r in rows] == [
        (law, bath) for law in ("current", "reference") for bath in ("0.2 M", "0.05 M")]
    rem = {(r["mobility_law"], r["bath"]): float(r["remaining"]) for r in rows}
    for bath in ("0.2 M", "0.05 M"):
        assert 0 < rem[("reference", bath)] < rem[("current", bath)] < 1
    for r in rows:
        line = (f"| {r['mobility_law']} | {r['bath']} | {float(r['t_h']):.2f} | "
                f"{float(r['V']):.4f} | {float(r['J_eq']):.4f} | {float(r['remaining']):.2e} |")
        assert line in md, line


MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install 'ngsgel[mpi]')")
def test_mpi_script_csv_and_table(tmp_path):
    """benchmarks/mpi.py --smoke: the smallest beam at 1 and 3 ranks with both solvers (the
    same system and the same Krylov answer on both, within GMRES's tolerance of the direct
    one), and each solver alone at two sizes for the memory model; the tables are the CSVs."""
    rows, md = _run("mpi.py", tmp_path)
    assert [int(r["ranks"]) for r in rows] == [1, 3]
    assert len({r["dofs"] for r in rows}) == 1 and int(rows[0]["dofs"]) > 1000
    assert rows[0]["krylov_its"] == rows[1]["krylov_its"]
    for r in rows:
        # 1e-8 on the residual; the update's condition (~1e2 here) leaves 3.6e-7 measured
        assert int(r["krylov_its"]) < 100 and float(r["krylov_rel_diff"]) < 2e-6
        line = (f"| {r['dofs']} | {r['ranks']} | {float(r['assemble_s']):.3f} | "
                f"{float(r['residual_s']):.3f} | {float(r['krylov_setup_s']):.2f} | "
                f"{float(r['krylov_solve_s']):.2f} | {r['krylov_its']} | "
                f"{float(r['krylov_rel_diff']):.1e} | "
                f"{float(r['direct_setup_s']) + float(r['direct_solve_s']):.2f} | "
                f"{float(r['krylov_rss_rank0_mib']):.0f} | "
                f"{float(r['krylov_rss_other_max_mib']):.0f} | "
                f"{float(r['direct_rss_rank0_mib']):.0f} |")
        assert line in md, line
    assert float(rows[1]["krylov_rss_other_max_mib"]) > 0.0    # the other ranks' memory measured
    with open(tmp_path / "mpi_memory.csv") as f:
        mem = list(csv.DictReader(f))
    assert [(m["solver"], m["k"]) for m in mem] == \
        [("direct", "2"), ("direct", "3"), ("krylov", "2"), ("krylov", "3")]
    for m in mem:
        assert float(m["peak_mib"]) > 100.0
        t = float(m["assemble_s"]) + float(m["setup_s"]) + float(m["solve_s"])
        assert float(m["newton_iteration_s"]) == pytest.approx(t, rel=1e-12)
        its = m["iterations"] if m["solver"] == "krylov" else ""
        line = (f"| {m['solver']} | {m['dofs']} | {float(m['assemble_s']):.2f} | "
                f"{float(m['setup_s']):.2f} | {float(m['solve_s']):.2f} | "
                f"{float(m['newton_iteration_s']):.2f} | {its} | "
                f"{float(m['peak_mib']) / 1024:.2f} |")
        assert line in md, line
    assert mem[0]["dofs"] == rows[0]["dofs"]              # k = 2 is the scaling rows' system
    sys.path.insert(0, BENCH)
    from mpi import dofs_of                  # the size of a row stopped for its memory
    assert [dofs_of(int(m["k"])) for m in mem] == [int(m["dofs"]) for m in mem]
    assert int(mem[2]["iterations"]) == int(rows[0]["krylov_its"])
    for solver in ("direct", "krylov"):
        largest = max(int(m["dofs"]) for m in mem if m["solver"] == solver)
        assert f"- **{solver}**: the largest size that ran: {largest} dofs" in md
    assert (tmp_path / "plots" / "mpi.png").stat().st_size > 0
    # a size stopped by the memory watchdog: listed as not fitting, outside the memory law
    import mpi
    rows_back = mpi.read_csv(tmp_path / "mpi.csv", mpi.SCALING_INT)
    mem_back = mpi.read_csv(tmp_path / "mpi_memory.csv", mpi.MEMORY_INT)
    stopped = dict(mem_back[1], k=4, dofs=dofs_of(4), assemble_s=0.0, setup_s=0.0,
                   solve_s=0.0, newton_iteration_s=0.0, peak_mib=mpi.WATCH_GIB * 1024)
    merged = mpi.merge_rows(mem_back, [stopped])
    assert [(m["solver"], m["k"]) for m in merged] == \
        [("direct", 2), ("direct", 3), ("direct", 4), ("krylov", 2), ("krylov", 3)]
    lines, models = mpi.report(rows_back, merged)
    assert f"| direct | {dofs_of(4)} |  |  |  |  |  | > {mpi.WATCH_GIB} (stopped) |" in lines
    assert models["direct"]["largest"] == int(mem[1]["dofs"])
    assert models["direct"]["stopped"] == dofs_of(4)
    assert any(f"{dofs_of(4)} dofs passed {mpi.WATCH_GIB} GiB and was stopped" in l
               for l in lines)
    assert mpi.parse_limit(["direct:5,6", "krylov:7"]) == {"direct": [5, 6], "krylov": [7]}


def test_peer_script_csv_and_table(tmp_path):
    """benchmarks/peer.py: ngsgel on one thread and with the TaskManager give the same run; where
    dolfin is importable (the system Python), FEniCS's run of the same problem agrees to 1e-8
    at every step; every table row is its CSV row."""
    rows, md = _run("peer.py", tmp_path)
    by = {r["code"]: r for r in rows}
    one, tm = by["ngsgel, one thread"], by["ngsgel, TaskManager"]
    assert one["ndof"] == tm["ndof"] and one["newton_iterations"] == tm["newton_iterations"]
    v1, v0 = float(one["final_volume"]), float(one["lambda0"]) ** 2
    assert v1 > 1.001 * v0                      # the bath's solvent swells the gel
    assert abs(float(tm["final_volume"]) / v1 - 1) < 1e-12
    fe = by.get("FEniCS, one thread")
    if fe is None:
        assert "FEniCS (dolfin) was not importable" in md
    else:
        assert abs(float(fe["lambda0"]) / float(one["lambda0"]) - 1) < 1e-12
        for r in (one, tm):
            assert float(r["max_rel_diff_u_corner"]) < 1e-8
            assert float(r["max_rel_diff_volume"]) < 1e-8
        ratio = (f"| {one['ndof']} | ngsgel, one thread | "
                 f"{float(one['jacobian_ms']) / float(fe['jacobian_ms']):.2f} |")
        assert ratio in md, ratio
    for r in rows:
        line = (f"| {r['ndof']} | {r['code']} | {float(r['jacobian_ms']):.1f} | "
                f"{float(r['residual_ms']):.1f} | {float(r['lu_ms']):.1f} | "
                f"{float(r['run_s']):.2f} | {r['newton_iterations']} |")
        assert line in md, line
    assert (tmp_path / "plots" / "peer.png").stat().st_size > 1000


def test_assembly_script_csv_and_table(tmp_path):
    """benchmarks/assembly.py: every table row is its CSV row; every variant was timed, and
    GelForms' own row (its matrix and residual) is among them."""
    rows, md = _run("assembly.py", tmp_path)
    forms = [r["form"] for r in rows]
    assert "GelForms (matrix; residual as a load vector)" in forms
    assert "energy (Variation), symbolic derivatives" in forms
    for r in rows:
        assert float(r["jacobian_ms"]) > 0 and float(r["residual_ms"]) > 0
        line = (f"| {r['ndof']} | {r['form']} | {float(r['jacobian_ms']):.1f} | "
                f"{float(r['residual_ms']):.1f} |")
        assert line in md, line
    assert (tmp_path / "plots" / "assembly.png").stat().st_size > 1000


def test_krylov_script_csv_and_table(tmp_path):
    """benchmarks/krylov.py --smoke: the 12k-dof cylinder; the Krylov solver reaches UMFPACK's
    update, and the table is the CSV."""
    rows, md = _run("krylov.py", tmp_path)
    (r,) = rows
    assert int(r["dofs"]) > 10000
    assert 0 < int(r["gmres_its"]) < 120
    assert float(r["rel_diff"]) < 1e-6
    assert float(r["umfpack_peak_MiB"]) > 100 and float(r["krylov_peak_MiB"]) > 100
    line = (f"| {r['dofs']} | {float(r['assemble_s']):.2f} | {float(r['umfpack_s']):.2f} | "
            f"{float(r['umfpack_peak_MiB']):.0f} | {float(r['krylov_setup_s']):.2f} |")
    assert line in md, line
    assert not list(tmp_path.glob("du_*.npy"))


def test_stabilization_script_csv_and_table(tmp_path):
    """benchmarks/stabilization.py --smoke: the viscosity forced from the bath changes on the
    coarse cylinder section (where no step stalls) dissipates and moves the volume history,
    to first order in its relaxation time (tenfold τ: ~tenfold shift), and by less than 1e-3
    at τ = 1e-2 (t − t_ref); the table is the CSV."""
    rows, md = _run("stabilization.py", tmp_path)
    r = [{k: float(v) for k, v in row.items()} for row in rows]
    assert [x["fraction"] for x in r] == [0.0, 1e-3, 1e-2]
    none, small, large = r
    assert none["stalls_stabilized"] == 0 and none["dissipated"] == 0.0
    assert small["dissipated"] > 0 and large["dissipated"] > small["dissipated"]
    assert large["common_times"] >= 5
    assert 0 < large["volume_shift"] < 1e-3
    assert 5 < large["volume_shift"] / small["volume_shift"] < 20
    for row in rows:
        line = (f"| {float(row['fraction'])} | {row['steps']} | {row['newton']} | "
                f"{float(row['volume_shift'])} | {row['common_times']} | "
                f"{float(row['dissipated'])} | {float(row['wall_s'])} |")
        assert line in md, line
    assert (tmp_path / "plots" / "stabilization.png").stat().st_size > 5_000
