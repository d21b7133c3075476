"""Issue 22: a free axial stretch (long_cylinder, generalized_plane_strain), the solvent
mobility laws, and the swelling scene (film, long cylinder, sphere) of a neutral gel.

- long cylinder: λz is one global unknown; at equilibrium it is the free-swelling stretch
  (1e-10), and the net axial force (its residual row) vanishes at every step;
- a 2D section in generalized plane strain follows the 1D long cylinder;
- every mobility law conserves the solvent, never raises the grand potential and ends at the
  equilibrium; "reference" (C I) swells faster than "current" (C Cg⁻¹), "constant" (J Cg⁻¹)
  faster than "current" too, by about J/(J − 1);
- the swelling scene's files read back.
``pytest -s`` prints the numbers.
"""
import csv
import json

import numpy as np
import pytest

import ngsgel as g
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.geometries import interval, quarter_disk
from ngsgel.protocol import Protocol
from ngsgel.scenes import get
from ngsgel.simulation import Simulation

HONG = dict(N_Omega=1e-3, chi=0.4)          # Hong et al. 2008's neutral gel


def neutral(law="current", N_Omega=1e-3):
    return g.Model(g.Gel(N_Omega=N_Omega, chi=0.4, D1=1e-9), (), mobility_law=law)


def baths(model, mu_before=-0.01):
    return g.Bath({}, {"IS": model.scales.conc_to_mM(-mu_before)}), g.Bath({})


def long_cylinder(model, t_end, cells=60, **kw):
    mesh = interval(1.0, cells, 50.0)
    edge = mesh(1.0)
    sim = Simulation(mesh, model, "long_cylinder", {"bottom": "fix", "top": "permeable"},
                     Protocol.step(*baths(model)), dt0=1e-6,
                     probes={"a": lambda s: 1.0 + s.u(edge)}, **kw)
    sim.run(t_end, land_at=[0.1, 1.0, 10.0])
    return sim


def test_long_cylinder_axial_stretch_and_force():
    model = neutral()
    sim = long_cylinder(model, 1e7, rtol=1e-5, newton_tol=1e-12)
    eq0, eq1 = (solve_equilibrium(model, b, "long_cylinder") for b in baths(model))
    lz = sim.series("lambda_z")
    N = sim.series("axial_force")
    # the scale of the axial force's terms: ∫ NΩ λz R dR
    scale = model.N_Omega * lz.max() * 0.5
    print(f"\nlong cylinder: λz {lz[0]:.10f} -> {lz[-1]:.12f} (free swelling "
          f"{eq1.free_stretch:.12f}), max |axial force| / scale {np.abs(N).max() / scale:.2e}")
    assert lz[0] == pytest.approx(eq0.free_stretch, rel=1e-12)
    assert eq1.stretches == pytest.approx((eq1.free_stretch,) * 3, rel=1e-14)
    assert abs(lz[-1] - eq1.free_stretch) < 1e-10
    assert abs(sim.series("a")[-1] - eq1.free_stretch) < 1e-10
    # zero to round-off at every step (the w row polished after each solve: 1.7e-14 measured;
    # the Newton tolerance alone leaves 2e-12)
    assert np.abs(N).max() < 1e-13 * scale
    # the swollen shell pulls the core along: λz leads the radius while the gel swells
    i = int(np.argmin(np.abs(sim.series("t") - 1.0)))
    assert lz[i] > sim.series("a")[i]


#: a and λz of the long cylinder at NΩ = 0.01 (neutral(N_Omega=1e-2), bath −0.01 -> 0 kT) at
#: t = 0.1, 1, 10: ngsgel.reference.swelling.solve_long_cylinder, Richardson extrapolation of
#: 800/1600 cells at rtol 1e-10 (errors ~1e-10; 1600 cells alone are within 1.3e-7)
LONG_CYLINDER_NO_0_01 = {"t": (0.1, 1.0, 10.0),
                         "a": (1.5808611316, 1.6032749013, 1.6761941274),
                         "lambda_z": (1.5821197679, 1.6064810038, 1.6799905651)}


def test_generalized_plane_strain_section_follows_the_1d_long_cylinder():
    """The quarter disk in generalized plane strain against the 1D long cylinder and the
    converged finite-volume reference (NΩ = 0.01, where the section stays axisymmetric).

    Both errors are the discretisation's (benchmarks/swelling.md): the time error is set by
    the absolute tolerances (the default atol_mu = 1e-4 is 1 % of this bath step; rtol then
    does not matter), the 2D space error converges at order 2 under uniform refinement, and
    it lives in the interior where the swelling front is at t = 1–10, so the quad layers
    must stop growing at the arc's element size. Measured on this mesh (5.3k dofs): 2D vs
    reference ≤ 6.3e-5, 2D vs 1D ≤ 5.5e-5, 1D vs reference ≤ 8.9e-6."""
    model = neutral(N_Omega=1e-2)
    tol = dict(rtol=1e-5, atol_u=1e-6, atol_mu=1e-6)
    ref = long_cylinder(model, 10.0, cells=200, **tol)
    mesh = quarter_disk(1.0, maxh=0.1, boundary_maxh=0.05,
                        boundary_layer=[0.001 * 1.26 ** k for k in range(17)])
    edge = mesh(1.0, 0.0)
    sim = Simulation(mesh, model, "generalized_plane_strain",
                     {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"},
                     Protocol.step(*baths(model)), dt0=1e-6, jacobian="reuse",
                     probes={"a": lambda s: 1.0 + s.u(edge)[0]}, **tol)
    sim.run(10.0, land_at=[0.1, 1.0, 10.0])
    assert sim.rows[0]["lambda_z"] == pytest.approx(ref.rows[0]["lambda_z"], rel=1e-13)
    worst = {"2d-1d": 0.0, "2d-ref": 0.0, "1d-ref": 0.0}
    for k, t in enumerate(LONG_CYLINDER_NO_0_01["t"]):
        # the steps land on t: equal times, not the nearest rows
        i, j = (int(np.flatnonzero(np.isclose(s.series("t"), t, rtol=1e-12, atol=0.0))[0])
                for s in (sim, ref))
        for col in ("a", "lambda_z"):
            v2, v1, v = sim.series(col)[i], ref.series(col)[j], LONG_CYLINDER_NO_0_01[col][k]
            for key, d in (("2d-1d", v2 / v1), ("2d-ref", v2 / v), ("1d-ref", v1 / v)):
                worst[key] = max(worst[key], abs(d - 1.0))
    print("\ngeneralized plane strain: max rel. differences "
          + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert worst["2d-1d"] < 7e-5 and worst["2d-ref"] < 7e-5
    assert worst["1d-ref"] < 1.2e-5
    assert np.abs(sim.series("axial_force")).max() < 1e-9 * model.N_Omega


@pytest.mark.parametrize("law", ["current", "constant", "reference"])
@pytest.mark.parametrize("ions", [False, True])
def test_mobility_law_conserves_dissipates_and_equilibrates(law, ions):
    if ions:        # a charged gel in NaCl: the ion terms of each law too
        gel = g.Gel(N_Omega=1e-2, chi=0.4, C_f_mM=100.0, z_f=-1, D1=1e-9)
        model = g.Model(gel, g.nacl(1e-10, 1e-10), mobility_law=law)
        before, after = g.salt_bath(50.0), g.salt_bath(200.0)
    else:
        model = neutral(law)
        before, after = baths(model)
    mesh = interval(1.0, 40, 20.0)
    sim = Simulation(mesh, model, "spherical", {"bottom": "fix", "top": "permeable"},
                     Protocol.step(before, after), dt0=1e-6)
    sim.run(1e4 if ions else 1e6)
    eq = solve_equilibrium(model, after, "spherical")
    names = ["solvent"] + list(model.names)
    cons = max(float(np.abs(sim.series(f"amount_{n}") - sim.series(f"amount_{n}")[0]
                            - sim.series(f"inflow_{n}")).max()
                     / np.abs(sim.series(f"amount_{n}") - sim.series(f"amount_{n}")[0]).max())
               for n in names)
    G = sim.series("grand_potential")
    J_end = sim.rows[-1]["volume"] / sim.dry_volume
    print(f"\n{law} (ions {ions}): conservation {cons:.2e}, max rise of G "
          f"{np.diff(G).max():.2e} of {G.max() - G.min():.2e}, J_end/J_eq - 1 "
          f"{J_end / eq.J - 1:.2e}")
    assert cons < 1e-8
    assert np.diff(G).max() <= 1e-12 * np.abs(G).max()       # round-off of the integral
    assert J_end == pytest.approx(eq.J, rel=1e-8)


def test_mobility_laws_order():
    """At a time the neutral sphere is still swelling: reference (C I, no Cg⁻¹ < I) fastest,
    then constant (C1 -> J), then current."""
    V = {}
    for law in ("current", "constant", "reference"):
        model = neutral(law)
        sim = Simulation(interval(1.0, 40, 20.0), model, "spherical",
                         {"bottom": "fix", "top": "permeable"}, Protocol.step(*baths(model)),
                         dt0=1e-6, rtol=1e-5)
        sim.run(10.0, land_at=[10.0])
        V[law] = sim.rows[-1]["volume"] - sim.rows[0]["volume"]
    print(f"\nswelling by t = 10: {V}")
    assert V["reference"] > 2.0 * V["current"]
    assert V["current"] < V["constant"] < 1.5 * V["current"]


@pytest.mark.parametrize("shape, column", [("film", "H"), ("long_cylinder", "a"),
                                           ("sphere", "a")])
def test_swelling_scene_outputs(shape, column, tmp_path):
    scene = get("swelling")
    p = scene.resolve("fast", {"shape": shape})
    scene.run(p, str(tmp_path), quiet=True)
    rows = list(csv.DictReader(open(tmp_path / "series.csv")))
    s = json.load(open(tmp_path / "summary.json"))
    first = list(rows[0])[:3]
    assert first == ["t", "V", column]
    assert ("lambda_z" in rows[0]) == (shape == "long_cylinder")
    V = np.array([float(r["V"]) for r in rows])
    assert V[0] == pytest.approx(s["equilibrium_before"]["J"], rel=1e-10)
    assert V[-1] == pytest.approx(s["V_final"], rel=1e-10)
    assert abs(s["rel_distance_to_equilibrium"]) < 2e-6
    stretch = np.array([float(r[column]) for r in rows])
    eq_after = s["equilibrium_after"]["stretches"]
    assert stretch[-1] == pytest.approx(eq_after[2 if shape == "film" else 0], rel=1e-5)
    if shape == "film":        # the film swells only in thickness: V = λf² H
        assert V == pytest.approx(p["lambda_f"] ** 2 * stretch, rel=1e-9)
    if shape == "long_cylinder":
        lz = np.array([float(r["lambda_z"]) for r in rows])
        assert lz[-1] == pytest.approx(eq_after[2], rel=1e-5)
        # Newton's tolerance (1e-9), with chord iterations at the fast preset
        assert s["max_abs_axial_force"] < 1e-8 * p["N_Omega"]


def scene_errors(shape, case, law, columns):
    """Max relative error of the swelling scene's ``columns`` (defaults, steps landing on the
    reference's times up to t = 100) against ngsgel.reference.swelling's converged values."""
    from ngsgel.reference.swelling import reference_values
    ref = reference_values(case, law)
    T = ref["t"][ref["t"] <= 100.0]
    scene = get("swelling")
    p = scene.resolve("paper", {"shape": shape, "mobility_law": law, "t_end": 100.0})
    sim = scene.simulate(p, land_at=list(T))
    t = sim.series("t")
    worst = 0.0
    for col in columns:
        fem = np.array([sim.series(col)[np.argmin(np.abs(t - x))] for x in T])
        err = np.abs(fem / ref[col][:T.size] - 1.0)
        print(f"\n{shape} ({law}) {col} vs reference: {np.array2string(err, precision=2)}")
        worst = max(worst, err.max())
    return worst


@pytest.mark.parametrize("law", ["current", "constant"])
def test_swelling_film_against_the_finite_volume_reference(law):
    """The swelling scene's film (defaults) against the reference's converged values
    (ngsgel.reference.swelling.REFERENCE_VALUES, 3200/6400 cells extrapolated, ~1e-12): H to
    1e-4 relative (measured 5e-5 at t = 100; the `fine` preset 3e-6, benchmarks/swelling.md)."""
    assert scene_errors("film", "film_lf1", law, ["H"]) < 1e-4


@pytest.mark.parametrize("law", ["current", "constant"])
def test_swelling_long_cylinder_against_the_converged_reference(law):
    """The swelling scene's long cylinder (defaults) against the reference's converged values
    (ngsgel.reference.swelling.REFERENCE_VALUES, 800/1600 cells extrapolated, ~1e-9): a and
    λz to 2e-4 relative (measured 1.2e-4 at t = 100; the `fine` preset 7e-6)."""
    assert scene_errors("long_cylinder", "long_cylinder", law, ["a", "lambda_z"]) < 2e-4


def test_axial_force_polish_keeps_the_mass_balance():
    """A soft charged long cylinder swelling to J = 183 (NΩ 5.4e-4, 1523 mM of fixed charge,
    11.4 -> 28.6 mM NaCl, issue 23's stress sample): zeroing the net axial force after each
    solve moved w alone (w -= R_w / K_ww), and the mass rows by K_iw δw: 1.1e-8 of the solvent
    created or lost by t = 1e3. The correction through the factorised matrix keeps them
    balanced: measured 1.2e-12 (solvent), 8e-10 (ions), the force at 1e-16."""
    from ngsgel.inputs import TABLE1_D1
    gel = g.Gel(N_Omega=5.4e-4, chi=0.128, C_f_mM=1523.0, z_f=+1, D1=TABLE1_D1)
    model = g.Model(gel, g.nacl(0.029 * TABLE1_D1, 0.029 * TABLE1_D1), L0=1e-3)
    sim = Simulation(interval(1.0, 16, 100.0), model, "long_cylinder",
                     {"bottom": "fix", "top": "permeable"},
                     Protocol.step(g.salt_bath(11.44), g.salt_bath(28.6)), rtol=1e-4,
                     atol_u=1e-4, atol_mu=1e-2, dt0=1e-6, newton_tol=1e-9)
    sim.run(1e3)
    for k, tol in (("solvent", 1e-10), ("Na", 3e-9), ("Cl", 3e-9)):
        a, q = sim.series(f"amount_{k}"), sim.series(f"inflow_{k}")
        assert np.max(np.abs(a - a[0] - q)) < tol * np.max(np.abs(a)), k
    assert sim.series("volume")[-1] / sim.dry_volume > 150
    assert np.abs(sim.series("axial_force")).max() < 1e-14
