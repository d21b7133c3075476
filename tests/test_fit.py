"""Calibration (issue 11, paper Sec. 5.2): fits recover known parameters from synthetic data
made by ngsgel, with honest uncertainties; data that cannot determine a parameter say so."""
import csv
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from ngsgel import calibration, table1_gel
from ngsgel.inputs import TABLE1_D1

TRUE = table1_gel()                                   # docs/theory.md §8: the Table 1 gel
NAMES = ("N_Omega", "chi", "C_f_mM")
SALTS = np.logspace(0.0, 3.0, 12)                     # 1 mM … 1 M, as paper Fig. 5
START = calibration.make_gel({"N_Omega": 5e-3, "chi": 0.4, "C_f_mM": 500.0})  # far from truth


def ngsgel(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ngsgel", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def write_csv(path, header, *cols):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*cols):
            w.writerow([f"{v:.12g}" for v in row])
    return str(path)


@pytest.fixture(scope="module")
def J_true():
    return calibration.equilibrium_J(SALTS, TRUE)


# ------------------------------------------------------------------------------- equilibrium
def test_equilibrium_model_is_the_stated_curve():
    """The forward model is the §8 equilibrium: J(10, 50, 200, 1000 mM) of the Table 1 gel."""
    J = calibration.equilibrium_J([10.0, 50.0, 200.0, 1000.0], TRUE)
    np.testing.assert_allclose(J, [101.9, 48.86, 31.63, 25.68], rtol=1e-3)


def test_noise_free_data_recovered_to_1e_6(J_true):
    t0 = time.perf_counter()
    r = calibration.fit_equilibrium(SALTS, J_true, NAMES, START)
    wall = time.perf_counter() - t0
    for n in NAMES:
        assert r[n]["value"] == pytest.approx(getattr(TRUE, n), rel=1e-6), n
    assert r["residuals"]["rms"] < 1e-9
    assert wall < 5.0


def test_two_percent_noise_recovered_within_two_stderr(J_true):
    """Issue acceptance: Table 1 values + 2 % noise (seed 0) -> within 2 standard errors, < 5 s."""
    rng = np.random.default_rng(0)
    J = J_true * (1.0 + 0.02 * rng.standard_normal(len(SALTS)))
    t0 = time.perf_counter()
    r = calibration.fit_equilibrium(SALTS, J, NAMES, START)
    wall = time.perf_counter() - t0
    for n in NAMES:
        v, s = r[n]["value"], r[n]["stderr"]
        assert 0 < s < 0.2 * abs(v), n                       # a real, finite uncertainty
        assert abs(v - getattr(TRUE, n)) < 2.0 * s, (n, v, s)
    assert r["residuals"]["rms"] == pytest.approx(0.02, rel=0.5)   # the noise put in
    C = np.array(r["correlation"]["matrix"])
    np.testing.assert_allclose(C, C.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(C), 1.0, atol=1e-12)
    assert wall < 5.0


@pytest.mark.slow
def test_standard_errors_match_the_scatter_over_noise_draws(J_true):
    """The reported stderr is the spread of the estimates: over 20 noise draws the empirical
    standard deviation of ln NΩ, χ, ln C_f agrees with the mean reported one to 40 %, and
    at least 80 % of the estimates lie within 2 stderr (95 % expected)."""
    rng = np.random.default_rng(1)
    est, se, inside = [], [], 0
    for _ in range(20):
        J = J_true * (1.0 + 0.02 * rng.standard_normal(len(SALTS)))
        r = calibration.fit_equilibrium(SALTS, J, NAMES, TRUE)
        est.append([math.log(r["N_Omega"]["value"]), r["chi"]["value"],
                    math.log(r["C_f_mM"]["value"])])
        se.append([r["N_Omega"]["stderr"] / r["N_Omega"]["value"], r["chi"]["stderr"],
                   r["C_f_mM"]["stderr"] / r["C_f_mM"]["value"]])
        inside += sum(abs(r[n]["value"] - getattr(TRUE, n)) < 2 * r[n]["stderr"] for n in NAMES)
    ratio = np.std(est, axis=0, ddof=1) / np.mean(se, axis=0)
    assert np.all(abs(ratio - 1.0) < 0.4), ratio
    assert inside >= 0.8 * 60


def test_subset_fit_keeps_the_others_fixed(J_true):
    r = calibration.fit_equilibrium(SALTS, J_true, ("chi",),
                                    calibration.make_gel({"chi": 0.5}))
    assert r["chi"]["value"] == pytest.approx(TRUE.chi, rel=1e-8)
    assert "N_Omega" not in r and r["fixed"]["N_Omega"] == TRUE.N_Omega


def test_cli_prepared_column_and_outputs(tmp_path, J_true):
    """J_prepared with --water-content 0.689 (J_prep = 1/0.311 = 3.215) equals J w.r.t. dry."""
    data = write_csv(tmp_path / "sun2015.csv", ["I_mM", "J_prepared"], SALTS,
                     J_true * (1 - 0.689))
    r = ngsgel("fit", "equilibrium", data, "--water-content", "0.689", "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    res = json.load(open(tmp_path / "o" / "fit.json"))
    for n in NAMES:
        assert res[n]["value"] == pytest.approx(getattr(TRUE, n), rel=1e-6)
        assert set(res[n]) == {"value", "stderr"}
    assert {"correlation", "residuals", "data"} <= set(res)
    np.testing.assert_allclose(res["data"]["J"], J_true, rtol=1e-10)
    assert (tmp_path / "o" / "fit.png").stat().st_size > 10_000
    assert "N_Omega" in r.stdout and "correlation" in r.stdout


# ------------------------------------------------------------------- what cannot be fitted
FLAT_NOISE = 1.0 + 0.01 * np.random.default_rng(3).standard_normal(8)


@pytest.mark.parametrize("rows, args, message", [
    ([(10, 20), (50, 30), (200, 40), (1000, 50)], [],
     "J is not monotone decreasing in I (rank correlation +1.00"),
    ([(1, 30), (10, 60), (100, 35), (1000, 25)], [], "C_f_mM (which sets that decrease) cannot"),
    ([(50, 48), (200, 31), (50, 49), (200, 32)], [],
     "under-determined: 2 distinct ionic strength(s) for 3 parameters (N_Omega, chi, C_f_mM)"),
    ([(100, 40), (100 * (1 + 1e-9), 39)], ["--fit", "N_Omega,chi"],
     "cannot fit N_Omega, chi separately: the Jacobian is singular"),
    # an uncharged gel: J does not depend on salt, only one combination of NΩ and χ is seen
    (list(zip(np.logspace(0, 3, 8), 40 * FLAT_NOISE)),
     ["--fit", "N_Omega,chi", "--set", "C_f_mM=0"], "cannot fit N_Omega, chi separately"),
    # only high salt, where J hardly changes: NΩ, χ, C_f trade off against each other
    pytest.param(list(zip(np.linspace(400, 1000, 6), [28.2, 25.9, 26.5, 26.3, 25.3, 25.9])),
                 [], "correlation", marks=pytest.mark.slow),
    ([(50, 48), (200, 31)], ["--fit", "N_Omega,colour"], "--fit must list distinct parameters"),
    ([(50, 48), (200, 31)], ["--set", "colour=3"], "unknown gel parameter 'colour'"),
    ([(50, 0.5), (200, 31)], [], "J (w.r.t. the dry gel) must be > 1 in every row"),
])
def test_unfittable_data_one_line_exit_2(tmp_path, rows, args, message):
    data = write_csv(tmp_path / "d.csv", ["I_mM", "J"], *zip(*rows))
    r = ngsgel("fit", "equilibrium", data, *args, cwd=tmp_path)
    assert r.returncode == 2, r.stdout
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("content, args, message", [
    (None, [], "data file 'd.csv' does not exist"),
    ("salt,J\n50,48\n", [], "needs a column I_mM"),
    ("I_mM,J\n50,abc\n", [], "row 2, column J: 'abc' is not a number"),
    ("I_mM,J_prepared\n50,15\n200,10\n10,30\n", [], "give --prepared-J or --water-content"),
    ("I_mM,J\n50,48\n200,31\n10,100\n", ["--prepared-J", "3.215"], "already w.r.t. the dry"),
    ("I_mM,J_prepared\n50,15\n200,10\n10,30\n", ["--water-content", "1.2"],
     "water content must be in [0, 1)"),
])
def test_bad_files_one_line_exit_2(tmp_path, content, args, message):
    if content is not None:
        (tmp_path / "d.csv").write_text(content)
    r = ngsgel("fit", "equilibrium", "d.csv", *args, cwd=tmp_path)
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------------------------- kinetics
@pytest.mark.slow
def test_kinetics_recovers_D1_and_D_ion_on_the_sphere(tmp_path):
    """One 24 h + 24 h cycle (0.05 M -> 0.2 M -> 0.05 M) of the 1D sphere forward model with
    the paper's D1 = 4.69e-8, D_ion = 5e-10 m²/s, 0.2 % noise; the fit starts at 1.5 D1 and
    0.6 D_ion and recovers both within 5 %. D1 and D_ion are separately identifiable here
    (|correlation| < 0.9, measured −0.71 noise free): D_ion sets the ion (Donnan) relaxation,
    D1 the solvent one."""
    truth = calibration.VolumeHistory("sphere")
    th, V = truth({})
    t = np.linspace(0.0, 48.0, 49)
    Vd = np.interp(t, th, V) * (1.0 + 0.002 * np.random.default_rng(0).standard_normal(len(t)))
    data = write_csv(tmp_path / "cycle.csv", ["t_h", "volume_ratio"], t, Vd)
    t0 = time.perf_counter()
    r = ngsgel("fit", "kinetics", data, "--scene", "sphere", "--set", "D1=7.035e-8",
               "--set", "D_ion=3e-10", "--out", "k", "--quiet", cwd=tmp_path)
    wall = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    res = json.load(open(tmp_path / "k" / "fit.json"))
    for n, true in (("D1", TABLE1_D1), ("D_ion", 5e-10)):
        v, s = res[n]["value"], res[n]["stderr"]
        assert v == pytest.approx(true, rel=0.05), n
        assert 0 < s < 0.05 * v and abs(v - true) < 3 * s, (n, v, s)
    corr = res["correlation"]["matrix"][0][1]
    assert abs(corr) < 0.9
    assert res["residuals"]["rms"] == pytest.approx(0.002, rel=0.5)
    assert res["forward_runs"] <= 30 and wall < 120
    assert (tmp_path / "k" / "fit.png").stat().st_size > 10_000


def test_kinetics_data_must_lie_in_the_protocol_and_determine_the_fit():
    forward = calibration.VolumeHistory("sphere")
    with pytest.raises(calibration.NotIdentifiable, match="under-determined: 2 distinct time"):
        calibration.fit_kinetics([0.0, 1.0, 1.0], [48.9, 47.0, 47.1], forward)
    assert forward.runs == 0
    with pytest.raises(ValueError, match=r"data reach t = 100 h .* ends at 48 h"):
        calibration.fit_kinetics([0.0, 10.0, 100.0], [48.9, 40.0, 45.0], forward)
    with pytest.raises(ValueError, match="--fit must list distinct parameters of"):
        calibration.fit_kinetics([0.0, 10.0, 20.0], [48.9, 40.0, 45.0], forward,
                                 ("D1", "cross_diffusion"))
