"""ngsgel bench: the error norm, and the quick constrained ladder against the scipy solver."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from ngsgel.studies import bench


def test_error_norm_of_a_known_offset():
    """An FEM-like curve sampled on few log-spaced steps (and t = 0) and a dense reference,
    both linear in log t, 0.03 apart: the norm is that offset over the scale (PCHIP in log t
    is exact there); a curve that stopped early is held at its last value."""
    times = bench.log_times(1e-4, 1e2, 40)
    t_ref = np.logspace(-4, 2, 2000)
    ref = bench.Outcome(t=t_ref, y=np.log(t_ref))        # linear in log t: PCHIP is exact
    t = np.concatenate([[0.0], np.logspace(-4, 2, 13)])
    run = bench.Outcome(t=t, y=np.where(t > 0, np.log(np.maximum(t, 1e-300)), -9.0)
                        + 0.03)
    assert bench.curve_error(run, ref, times, 2.0) == pytest.approx(0.015, rel=1e-9)
    stopped = bench.Outcome(t=t[t <= 1.0], y=np.log(np.maximum(t[t <= 1.0], 1e-300)))
    # held at log(1) = 0 while the reference reaches log(100)
    assert bench.curve_error(stopped, ref, times, 1.0) == pytest.approx(np.log(100.0), rel=1e-9)


def test_the_ladders_run_interleaved():
    """FEM and scipy cases alternate (each ladder in its own order, the shorter spread over
    the longer): a drift of the machine's speed then falls on both."""
    fem, mol = list(range(7)), ["a", "b", "c"]
    order = bench.interleaved(fem, mol)
    assert sorted(map(str, order)) == sorted(map(str, fem + mol))
    assert [i for i in order if i in fem] == fem and [i for i in order if i in mol] == mol
    gaps = np.diff([order.index(m) for m in mol])
    assert order.index("a") < 4 and gaps.min() >= 2 and gaps.max() <= 3
    assert bench.interleaved(mol, fem) == bench.interleaved(fem, mol)
    assert bench.interleaved(fem, []) == fem


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    rows = bench.bench(["constrained"], str(out), quick=True, repeats=1)
    return out, rows


@pytest.mark.slow
def test_quick_constrained_ladder_converges_to_the_scipy_solver(quick):
    out, rows = quick
    fem = [r for r in rows if r["solver"] == "ngsgel implicit"]
    mol = [r for r in rows if r["solver"] == "scipy MOL"]
    e = [r["error_ref"] for r in fem]
    assert all(b < a for a, b in zip(e, e[1:]))       # finer mesh + tolerance: closer
    assert e[0] > 3 * e[-1]
    # two independent discretisations of docs/theory.md §1 agree to 0.5 % of |u_inf| (paper)
    (default,) = [r for r in fem if r["default"]]
    assert default["setting"].startswith("120 cells") and default["error_ref"] < 5e-3
    # the phenomenon: the anomalous peak within 1 % of the independent solver (issue 19)
    assert default["peak_err_ref"] < 1e-2 and default["peak_t_err_ref"] < 2e-2
    assert mol[0]["error_ref"] < 1e-2
    assert default["newton"] / default["steps"] <= 4.0
    with open(out / "bench.csv") as f:
        assert list(next(csv.reader(f))) == bench.COLUMNS
    # the files hold the rows that produced them (floats to 6 digits)
    for back, r in zip(bench.read_csv(str(out / "bench.csv")), rows, strict=True):
        for k in ("dofs", "assembly", "steps", "rejected", "newton", "default", "solver",
                  "setting"):
            assert back[k] == r[k], k
        for k in ("wall_s", "cpu_s", "error_ref", "peak_err", "peak_t_err", "peak_err_ref",
                  "peak_t_err_ref"):
            assert back[k] == pytest.approx(r[k], rel=5e-6, nan_ok=True), k
    meta = json.loads((out / "bench.json").read_text())
    assert meta["scenes"]["constrained"]["monotone"] == json.loads(json.dumps(bench.monotone(rows)))
    assert (out / "constrained.png").stat().st_size > 10_000
    md = out / "R.md"
    bench.results_md(str(out), str(md))
    text = md.read_text()
    # NGSolve's assembly: the suite's cache holds no compiled forms (conftest.py)
    assert {r["assembly"] for r in rows} == {"NGSolve", "scipy"}
    assert "| ngsgel implicit | 120 cells g 50, atol_u 3e-05\\|u∞\\| ★ | 604 | NGSolve |" in text
    assert "## Default presets against the targets (issue 19)" in text


def test_a_speed_ratio_target_holds_only_at_every_error_of_the_ladder():
    """The equal-error ratio to the scipy solver must be within the target at every point of
    the ladder in the reference's error range, not only at the best one."""
    def row(solver, setting, error, cpu):
        return {"scene": "constrained", "solver": solver, "setting": setting, "error": error,
                "error_ref": error, "cpu_s": cpu, "default": False}
    mol = [row("scipy MOL", f"m{k}", e, c) for k, (e, c) in enumerate([(1e-2, 1.0),
                                                                        (1e-4, 100.0)])]
    fem = [row("ngsgel implicit", "coarse", 1e-2, 0.3), row("ngsgel implicit", "fine", 1e-3, 7.0)]
    text = "\n".join(bench._md_targets(mol + fem, {}))
    # 0.3 at 1 % and 0.7 at 0.1 % (MOL interpolated to 10 s there): not ≤ 0.5 everywhere
    assert ("| constrained | ≤ 0.5× scipy MOL CPU at equal error | 0.30 at 1 %, 0.70 at 0.1 % "
            "| no |") in text
    fem[1]["cpu_s"] = 4.0
    text = "\n".join(bench._md_targets(mol + fem, {}))
    assert "0.30 at 1 %, 0.40 at 0.1 % | yes |" in text


def test_main_job_timing_runs_the_job_and_is_reported():
    """The bench times the README's main job in fresh processes; its row in the targets'
    table gives the median and every wall time measured."""
    job = bench.main_job_timing(repeats=2, extra=("--preset", "fast", "--set", "figures=false"))
    assert len(job["walls"]) == 2 and all(0.5 < w < 120 for w in job["walls"])
    assert job["median_s"] == pytest.approx(np.median(job["walls"]))
    text = "\n".join(bench._md_targets([], {"main_job": job}))
    # bench.json holds it as bench() writes it, and the report made from the file is the same
    back = json.loads(json.dumps({"main_job": job}, indent=2, default=float))
    assert back["main_job"] == job
    assert "\n".join(bench._md_targets([], back)) == text
    walls = ", ".join(f"{w:.2f}" for w in job["walls"])
    assert (f"| constrained | main job ≤ 5 s wall | `ngsgel run constrained --quiet --preset "
            f"fast --set figures=false` in a fresh process, median of 2: "
            f"{job['median_s']:.2f} s ({walls}) |") in text


def test_profile_of_a_default_run_finds_ngsgel_s_own_kernels():
    """The profile's parts are ngsgel's own calls (whichever assembly and solver serve them):
    each part of the constrained default run (pointwise or NGSolve assembly, banded LU) takes
    a share, the shares and 'other' add up to the profiled time, and the report's row is the
    dict's (also read back from bench.json as bench() writes it)."""
    p = bench.profile_default("constrained")
    names = [g[0].replace(" ", "_") for g in bench.PROFILE_GROUPS]
    shares = [p[f"frac_{n}"] for n in names]
    assert all(0.0 < f < 1.0 for f in shares), dict(zip(names, shares))
    assert sum(shares) + p["frac_other"] == pytest.approx(1.0, abs=1e-12)
    assert p["frac_kernels"] == pytest.approx(sum(shares), abs=1e-12)
    assert p["steps"] > 100 and p["newton_per_step"] > 1.0
    back = json.loads(json.dumps({"constrained": p}, default=float))
    text = "\n".join(bench._md_profiles(back))
    assert text == "\n".join(bench._md_profiles({"constrained": p}))
    cells = " | ".join(f"{100 * f:.1f} %" for f in shares + [p["frac_other"]])
    assert f"| {cells} | **{100 * p['frac_kernels']:.1f} %** |" in text


def test_cli_unknown_scene_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ngsgel", "bench", "nosuch", "--out", "b"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "ngsgel bench: error: bench: unknown scene 'nosuch'; scenes are "
        "['axon', 'beam', 'constrained', 'constrained_fig9b', 'cylinder']"]


def test_cases_are_timed_warm_after_a_cold_run():
    """bench.timed: the cold run (a mesh's one-time costs) is run and its outcome kept, but
    not timed; then 3 warm runs and their median, or one warm run where it takes
    ``repeat_below`` or more."""
    import time
    from types import SimpleNamespace
    from ngsgel.studies.bench import timed

    def runs(cold_s, warm_s):
        calls = []

        def run():
            spin = cold_s if not calls else warm_s
            calls.append(len(calls))
            t0 = time.process_time()
            while time.process_time() - t0 < spin:
                pass
            return SimpleNamespace(index=calls[-1])
        return run, calls
    run, calls = runs(0.3, 0.03)
    o = timed(run, repeat_below=1.0, repeats=3)
    assert len(calls) == 4 and o.index == 0
    assert 0.03 <= o.cpu_s < 0.15 and o.wall_s >= o.cpu_s * 0.5
    run, calls = runs(0.3, 0.03)
    o = timed(run, repeat_below=0.02, repeats=3)
    assert len(calls) == 2 and o.index == 0 and 0.03 <= o.cpu_s < 0.15
