"""Independent reference solvers (ngsgel.reference): planar confined column and radial disk.

Checks (issue 3 item 8; issues 4, 5): exact discrete equilibrium, long-time limit against the
equilibrium solver, discrete conservation, temporal and spatial convergence, the
anomalous swelling of paper Fig. 9/10, the Terzaghi solution of a gel without ions, and the
axon of paper Sec. 5.1 (Figs. 3–4).  The measured numbers are printed (pytest -s).
"""
import ast
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from ngsgel import Bath, Gel, Model, Species, nacl, salt_bath, table1_gel, solve_equilibrium
from ngsgel.curves import extremum
from ngsgel.reference import (solve_confined1d, solve_radial, confined_neutral_diffusivity,
                              terzaghi_displacement)

REF_DIR = pathlib.Path(__file__).resolve().parents[1] / "ngsgel" / "reference"
T_OUT = np.concatenate([[0.0], np.logspace(-8, 6, 281)])


def _table1(d, cross=True):
    D1 = 4.69e-8
    return Model(table1_gel(D1=D1), nacl(D_Na=d * D1, D_Cl=d * D1), cross_diffusion=cross)


def _axon(cross=True):
    gel = Gel(N_Omega=0.01, chi=0.1, C_f_mM=200, z_f=-1, D1=5e-8)
    sp = [Species("Na", 1, 5e-10), Species("K", 1, 5e-10), Species("Cl", -1, 5e-10)]
    return Model(gel, sp, cross_diffusion=cross)


AXON_BATH0 = Bath({"Na": 10, "K": 100, "Cl": 110}, {"IS": 402.7})
AXON_BATH1 = Bath({"Na": 10, "K": 100, "Cl": 110})


def conservation_error(res):
    """Per species: max_t |amount(t) − amount(t0) − ∫_t0^t influx| / max_t |amount − amount(t0)|."""
    errs = {}
    for k in res.amounts:
        dM = res.amounts[k] - res.amounts[k][0]
        dQ = res.influx[k] - res.influx[k][0]
        errs[k] = float(np.max(np.abs(dM - dQ)) / np.max(np.abs(dM)))
    return errs


peak = extremum   # the parabola-refined extremum of a sampled curve


# --------------------------------------------------------------------------------------
def test_no_ngsolve_in_reference():
    """No module of ngsgel/reference imports NGSolve, and the solvers run without it."""
    for f in REF_DIR.glob("*.py"):
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n.split(".")[0] in ("ngsolve", "netgen") for n in names), f
    code = ("import sys; sys.modules['ngsolve'] = None; sys.modules['netgen'] = None\n"
            "from ngsgel import Model, table1_gel, nacl, salt_bath\n"
            "from ngsgel.reference import solve_confined1d\n"
            "r = solve_confined1d(Model(table1_gel(), nacl()), salt_bath(100), salt_bath(110),"
            " n_cells=20, t_end=1e-2)\n"
            "assert 'ngsolve' not in sys.modules or sys.modules['ngsolve'] is None\n"
            "print(r.u_top[-1])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


# --------------------------------------------------------------------------------------
# A) confined column
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def jump200():
    """c = 200 mM -> 600 mM, d = 1e-2, with and without cross-diffusion (paper Fig. 9a)."""
    m = _table1(1e-2)
    return {cross: solve_confined1d(m.with_(cross_diffusion=cross), salt_bath(200),
                                    salt_bath(600), lambda_f=2.0)
            for cross in (True, False)}


def test_confined_equilibrium_is_discrete_steady_state():
    m = _table1(1e-2)
    r = solve_confined1d(m, salt_bath(100), salt_bath(100), n_cells=50, t_end=1e4)
    assert abs(r.lambda_z0 - 4.679) < 1e-3                  # docs/theory.md §8
    assert np.max(np.abs(r.u_top)) < 1e-12
    assert np.max(np.abs(r.state[:, :3])) < 1e-12          # μ − μ̄
    assert r.stats.rejected_newton == 0


@pytest.mark.slow
def test_confined_long_time_limit_and_conservation(jump200):
    for cross, r in jump200.items():
        rel = abs(r.u_top[-1] - r.u_inf) / abs(r.u_inf)
        cons = conservation_error(r)
        print(f"\n[1D 200mM d=1e-2 cross={cross}] u_inf={r.u_inf:.6f} rel.err(u_end)={rel:.2e} "
              f"conservation={cons} steps={r.stats.steps} wall={r.stats.wall_time:.2f}s")
        assert rel < 1e-4
        assert max(cons.values()) < 1e-8
        assert not np.any(np.isnan(r.u_top))


@pytest.mark.slow
def test_confined_anomalous_swelling_200mM(jump200):
    """Paper Fig. 9a/10: at 200 mM and d = 1e-2 the gel swells first, then shrinks;
    without cross-diffusion it only shrinks (and overshoots its final shrinkage)."""
    rc, rn = jump200[True], jump200[False]
    tpk, upk = peak(rc.t, rc.u_top)
    tmin, umin = peak(rn.t, rn.u_top, "min")
    print(f"\n[1D 200mM] cross: max_swell={rc.max_swell:.5f} at t={tpk:.4g}, u_inf={rc.u_inf:.5f}; "
          f"no cross: max_swell={rn.max_swell:.2e}, min u={umin:.5f} at t={tmin:.4g}")
    assert rc.max_swell > 1e-3
    assert rc.u_inf < 0 and rc.u_top[-1] < 0
    assert rn.max_swell <= 1e-3
    assert umin < rn.u_inf          # overshoot of the final shrinkage, then re-swelling


def test_confined_10mM_shrinks_monotonically():
    r = solve_confined1d(_table1(1e-2), salt_bath(10), salt_bath(30), n_cells=100)
    rise = np.max(r.u_top - np.minimum.accumulate(r.u_top))     # largest re-swelling
    print(f"\n[1D 10mM d=1e-2] max_swell={r.max_swell:.2e} largest rise={rise:.2e} "
          f"u_inf={r.u_inf:.5f}")
    assert r.max_swell <= 1e-3
    assert rise <= 1e-4 * abs(r.u_inf)
    assert abs(r.u_top[-1] - r.u_inf) < 1e-4 * abs(r.u_inf)


def _orders(values):
    d = np.abs(np.diff(values))
    return d, np.log2(d[:-1] / d[1:])


@pytest.mark.slow
def test_confined_temporal_convergence():
    m = _table1(1e-2)
    runs = [solve_confined1d(m, salt_bath(200), salt_bath(600), n_cells=100, rtol=tol,
                             t_out=T_OUT) for tol in (8e-5, 4e-5, 2e-5, 1e-5)]
    ms = [r.max_swell for r in runs]
    d, p = _orders(ms)
    sup = [np.max(np.abs(a.u_top - b.u_top)) for a, b in zip(runs, runs[1:])]
    psup = np.log2(np.array(sup[:-1]) / np.array(sup[1:]))
    print(f"\n[1D time] max_swell={ms} diffs={d} orders(in rtol)={p}; "
          f"sup|du| diffs={sup} orders={psup}; steps={[r.stats.steps for r in runs]}")
    assert np.all(d[1:] < d[:-1]) and np.all(np.diff(sup) < 0)


@pytest.mark.slow
def test_confined_spatial_convergence():
    m = _table1(1e-2)
    runs = [solve_confined1d(m, salt_bath(200), salt_bath(600), n_cells=n, rtol=2e-6,
                             t_out=T_OUT) for n in (50, 100, 200)]
    ms = [r.max_swell for r in runs]
    d, p = _orders(ms)
    sup = [np.max(np.abs(a.u_top - b.u_top)) for a, b in zip(runs, runs[1:])]
    psup = np.log2(sup[0] / sup[1])
    print(f"\n[1D space] max_swell={ms} diffs={d} order={p}; sup|du| diffs={sup} order={psup:.2f}")
    assert d[1] < d[0] / 2.5 and sup[1] < sup[0] / 2.5          # second order (4×)


def test_confined_neutral_gel_terzaghi():
    """C_f = 0, no solute (Model with species=()), small osmotic change of the bath:
    u_top/u∞ follows Terzaghi's series with D_eff = C1 (dΠ_mech/dJ − ∂Π/∂J|_μ)/λz²."""
    lf = 1.5
    m = Model(Gel(N_Omega=0.01, chi=0.4, C_f_mM=0.0), ())
    b0, b1 = Bath({}, {"IS": 1.0}), Bath({})
    e0 = solve_equilibrium(m, b0, "confined1d", lambda_f=lf)
    e1 = solve_equilibrium(m, b1, "confined1d", lambda_f=lf)
    D0 = confined_neutral_diffusivity(m, e0.J, e0.mu, lf)
    D1 = confined_neutral_diffusivity(m, e1.J, e1.mu, lf)
    # the analytic form of the docstring
    J, chi, NO = e0.J, m.chi, m.N_Omega
    D_an = (J - 1) * (NO * (1 / lf ** 4 + 1 / J ** 2) + 1 / (J * J * (J - 1)) - 2 * chi / J ** 3) \
        / (J / lf ** 2) ** 2
    assert abs(D_an - D0) < 1e-6 * D0
    D = 0.5 * (D0 + D1)
    t = np.logspace(-5, 1.5, 200) / D
    r = solve_confined1d(m, b0, b1, lambda_f=lf, t_out=t, t_end=t[-1], rtol=1e-8)
    U = terzaghi_displacement(r.t, D)
    err = np.max(np.abs(r.u_top / r.u_inf - U))
    print(f"\n[Terzaghi] D_eff={D:.6g} (J0: {D0:.6g}, J_inf: {D1:.6g}) u_inf={r.u_inf:.4g} "
          f"max|u/u_inf - U|={err:.2e} wall={r.stats.wall_time:.2f}s")
    assert err < 1e-2
    assert abs(r.u_top[-1] / r.u_inf - 1) < 1e-4
    assert max(conservation_error(r).values()) < 1e-8


@pytest.mark.slow
def test_confined_neutral_solute():
    """A single neutral permeable solute (z = 0): the equilibrium does not depend on it
    (u∞ = 0), yet the transient moves: with cross-diffusion the entering solute drags solvent
    in (transient swelling), without it the osmotic suction only shrinks the gel first."""
    res = {}
    for cross in (True, False):
        m = Model(Gel(N_Omega=0.01, chi=0.4, C_f_mM=0.0), (Species("Glc", 0, 1e-9),),
                  cross_diffusion=cross)
        r = res[cross] = solve_confined1d(m, Bath({"Glc": 10.0}), Bath({"Glc": 1000.0}),
                                          lambda_f=1.5, n_cells=100)
        print(f"\n[neutral solute cross={cross}] u_inf={r.u_inf:.2e} max u={r.u_top.max():.4f} "
              f"min u={r.u_top.min():.4f} end={r.u_top[-1]:.2e} "
              f"conservation={conservation_error(r)}")
        assert abs(r.u_inf) < 1e-10
        assert abs(r.u_top[-1]) < 1e-8
        assert max(conservation_error(r).values()) < 1e-8
    assert res[True].u_top.max() > 1e-2 and res[False].u_top.min() < -1e-2


# --------------------------------------------------------------------------------------
# B) radial disk: the axon
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def axon():
    return {cross: solve_radial(_axon(cross), AXON_BATH0, AXON_BATH1)
            for cross in (True, False)}


def test_radial_equilibrium_is_discrete_steady_state():
    r = solve_radial(_axon(), AXON_BATH1, AXON_BATH1, n_cells=30, t_end=1e3)
    assert np.max(np.abs(r.stretch - r.stretch_inf)) < 1e-12
    assert np.max(np.abs(r.state[:, 1:])) < 1e-12


@pytest.mark.slow
def test_radial_axon_stretch_and_conservation(axon):
    for cross, r in axon.items():
        cons = conservation_error(r)
        print(f"\n[axon cross={cross}] stretch0={r.stretch[0]:.6f} end={r.stretch[-1]:.6f} "
              f"(equilibrium {r.stretch_inf:.6f}) conservation={cons} steps={r.stats.steps} "
              f"wall={r.stats.wall_time:.2f}s")
        assert abs(r.stretch[0] - 2.0003) < 1e-4
        assert abs(r.stretch[-1] - 2.6973) < 1e-4
        assert abs(r.stretch[-1] - r.stretch_inf) < 1e-8
        # the disk swells monotonically (paper Sec. 5.1), up to the time-integration error
        # (a late overshoot of 2e-7 at rtol = 1e-5, 7e-9 at rtol = 1e-7)
        assert np.max(np.maximum.accumulate(r.stretch) - r.stretch) < 1e-6
        assert max(cons.values()) < 1e-8
        for sp, mM in (("Na", 82.4), ("Cl", 706.5)):
            assert abs(r.C_center_mM[sp][-1] - mM) < 0.05


@pytest.mark.slow
def test_radial_axon_centre_overshoot(axon):
    """Paper Fig. 4: with cross-diffusion the centre Na+ and Cl− overshoot their final values."""
    rc, rn = axon[True], axon[False]
    lines = []
    for sp in ("Na", "Cl"):
        fin = rc.C_center_mM[sp][-1]
        tpk, cpk = peak(rc.t, rc.C_center_mM[sp])
        tno, cno = peak(rn.t, rn.C_center_mM[sp], "min")
        lines.append(f"{sp}: start {rc.C_center_mM[sp][0]:.3f} final {fin:.3f} mM; cross: peak "
                     f"{cpk:.3f} at t={tpk:.4g}; no cross: max {np.max(rn.C_center_mM[sp]):.4f},"
                     f" dip {cno:.3f} at t={tno:.4g}")
        assert cpk > fin * (1 + 1e-2)
        assert np.max(rn.C_center_mM[sp]) < fin * (1 + 1e-4)
    print("\n[axon centre] " + "; ".join(lines))
