"""Multivalent ions and weak fixed groups in the transient (issue 21): φ as an L2 field of the
step, weak acid groups in equilibrium with the gel's H⁺ (docs/theory.md §4b).

For a pH jump (3 → 7 on a weak polyacid) and a Ca²⁺ exchange (Na⁺ → Na⁺ + Ca²⁺ on a strong
polyanion), in 1D (confined film) and 2D (plane-strain quarter disk): every species is
conserved (the proton with its bound part) to 1e-8 of its change, the grand potential never
increases, and the long-time limit is the equilibrium solver's to 1e-6. The closed form of
φ (monovalent, strong groups) and the φ field agree: pointwise to round-off, in a transient to
the discretisation of electroneutrality. The equilibria themselves are checked against an
independent solver in tests/test_chemistry_reference.py. ``pytest -s`` prints the numbers.
"""
import csv
import json

import numpy as np
import pytest

import ngsgel as g
from ngsgel import material
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.geometries import interval, quarter_disk
from ngsgel.inputs import TABLE1_D1
from ngsgel.kinematics import Confined1D
from ngsgel.protocol import Protocol
from ngsgel.simulation import Simulation
from ngsgel.vtk import read_pvd, read_vtu

D1 = 4.69e-8
LF = 1.5


def acid_model():
    gel = g.Gel(N_Omega=0.01, chi=0.3, ionizable_mM=500.0, pKa=4.5, z_f=-1, D1=D1)
    return g.Model(gel, (g.Species("H", 1, D1), g.Species("Na", 1, 0.1 * D1),
                         g.Species("Cl", -1, 0.1 * D1)))


def hydroxide_model():
    gel = g.Gel(N_Omega=0.01, chi=0.3, ionizable_mM=500.0, pKa=4.5, z_f=-1, D1=D1)
    return g.Model(gel, (g.Species("H", 1, D1), g.Species("Na", 1, 0.1 * D1),
                         g.Species("Cl", -1, 0.1 * D1), g.Species("OH", -1, 0.5 * D1)))


def calcium_model():
    gel = g.Gel(N_Omega=0.01, chi=0.3, C_f_mM=300.0, z_f=-1, D1=D1)
    return g.Model(gel, (g.Species("Na", 1, 0.1 * D1), g.Species("Ca", 2, 0.05 * D1),
                         g.Species("Cl", -1, 0.1 * D1)))


CASES = {
    # OH⁻ tied to H⁺ (water's ionic product): the H balance conserves H⁺ + bound H − OH⁻
    "oh": (hydroxide_model, g.ph_bath(12.0, 10.0, hydroxide=True),
           g.ph_bath(4.0, 10.0, hydroxide=True), 1e5),
    "ph": (acid_model, g.ph_bath(3.0, 100.0), g.ph_bath(7.0, 100.0), 1e6),
    "ca": (calcium_model, g.Bath({"Na": 10.0, "Ca": 1e-3, "Cl": 10.002}),
           g.Bath({"Na": 10.0, "Ca": 5.0, "Cl": 20.0}), 1e5),
}


def simulate(case, geometry, model=None):
    make, before, after, t_end = CASES[case]
    model = model or make()
    if geometry == "1d":
        sim = Simulation(interval(1.0, 30, 20.0), model, Confined1D(LF),
                         {"bottom": "fix", "top": "permeable"}, Protocol.step(before, after),
                         dt0=1e-6)
        eq = solve_equilibrium(model, after, "confined1d", lambda_f=LF)
    else:
        sim = Simulation(quarter_disk(1.0, maxh=0.3, boundary_maxh=0.15), model,
                         "plane_strain", {"outer": "permeable", "xsym": "fix_y",
                                          "ysym": "fix_x"},
                         Protocol.step(before, after), dt0=1e-6)
        eq = solve_equilibrium(model, after, "plane_strain")
    sim.run(t_end)
    return sim, eq


@pytest.mark.parametrize("case, geometry", [("ph", "1d"), ("ph", "2d"), ("ca", "1d"),
                                            ("ca", "2d"), ("oh", "1d")])
def test_conservation_dissipation_and_limit(case, geometry):
    sim, eq = simulate(case, geometry)
    assert sim.forms.has_phi
    names = ["solvent"] + list(sim.model.names)
    cons = {}
    for n in names:
        A = sim.series(f"amount_{n}")
        dA = A - A[0]
        cons[n] = float(np.abs(dA - sim.series(f"inflow_{n}")).max() / np.abs(dA).max())
    G = sim.series("grand_potential")
    rise = float(np.diff(G).max())
    dry = sim.dry_volume
    J_end = sim.rows[-1]["volume"] / dry
    amounts_end = [sim.rows[-1][f"amount_{n}"] / dry for n in names]
    print(f"\n{case} {geometry}: conservation {cons}, max rise of G {rise:.2e} "
          f"(range {G.max() - G.min():.3e}), J_end / J_eq - 1 = {J_end / eq.J - 1:.2e}")
    assert max(cons.values()) < 1e-8
    assert rise <= 1e-12 * (G.max() - G.min())
    assert J_end == pytest.approx(eq.J, rel=1e-6)
    # every amount, the proton's bound part included, at the equilibrium's nominal amounts
    assert amounts_end == pytest.approx(list(eq.C), rel=1e-6)
    J0 = sim.rows[0]["volume"] / dry
    if case == "ph":            # dissociation at pH 7 swells the polyacid
        assert J_end > J0 * 1.02
    elif case == "oh":          # protonation at pH 4 shrinks it
        assert J_end < J0 * 0.95
    else:                       # Ca²⁺ replaces two Na⁺: fewer counter-ions, the gel shrinks
        assert J_end < J0 * 0.97


def test_closed_form_and_field_agree_pointwise():
    model = g.table1_model(1.0)
    field = model.with_(electroneutrality="field")
    assert model.closed_form and not field.closed_form
    J = np.array([1.5, 3.0, 30.0, 3e3])
    for salt in (1.0, 50.0, 1000.0):
        mu = list(model.bath_state(g.salt_bath(salt)).mu)
        I1 = 3.0 * J ** (2.0 / 3.0)
        a, b = material.electric_potential(J, mu, model), material.electric_potential(J, mu, field)
        assert np.max(np.abs(a - b) / np.abs(a)) < 1e-13
        # Π is a difference of terms of size |μ1| and Σ c: round-off relative to those
        a, b = material.osmotic_pressure(J, mu, model), material.osmotic_pressure(J, mu, field)
        terms = abs(mu[0]) + 1.0 / J + sum(material.true_concentrations(J, mu, model)[1:])
        assert np.max(np.abs(a - b) / terms) < 1e-14
        a, b = material.grand_energy(I1, J, mu, model), material.grand_energy(I1, J, mu, field)
        assert np.max(np.abs(a - b) / np.abs(a)) < 1e-13
        Ca = material.nominal_concentrations(J, mu, model)
        Cb = material.nominal_concentrations(J, mu, field)
        assert max(np.max(np.abs(x - y) / x) for x, y in zip(Ca, Cb)) < 1e-13


def test_closed_form_and_field_agree_in_a_transient():
    """The same monovalent salt jump with φ eliminated and with φ as an L2 field: the field
    holds electroneutrality in L2 of order 1 per element, not at every point, so the two
    differ by that discretisation, and both end at the same equilibrium."""
    model = g.table1_model(0.1)
    runs = {}
    for key, m in (("closed", model), ("field", model.with_(electroneutrality="field"))):
        sim = Simulation(interval(1.0, 30, 20.0), m, Confined1D(LF),
                         {"bottom": "fix", "top": "permeable"},
                         Protocol.step(g.salt_bath(50.0), g.salt_bath(200.0)), dt0=1e-6)
        sim.run(1e4, land_at=[1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0])
        runs[key] = sim
    a, b = runs["closed"], runs["field"]
    assert not a.forms.has_phi and b.forms.has_phi
    ta, tb = a.series("t"), b.series("t")
    diffs = []
    for t in (1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0):
        va = a.series("volume")[np.argmin(np.abs(ta - t))]
        vb = b.series("volume")[np.argmin(np.abs(tb - t))]
        diffs.append(abs(va / vb - 1.0))
    end = abs(a.rows[-1]["volume"] / b.rows[-1]["volume"] - 1.0)
    print(f"\nclosed form vs field: volume differs by at most {max(diffs):.2e} at the landing "
          f"times, {end:.2e} at the end")
    assert max(diffs) < 1e-3
    assert end < 1e-9


def test_ph_scene_outputs(tmp_path):
    """``ngsgel run ph --preset fast``: series.csv and summary.json read back against the
    equilibria they reach; a coarse 2D run's VTK pH and α against the state it ends in."""
    from ngsgel.scenes import get
    scene = get("ph")
    p = scene.resolve("fast", {"hours_high": 6.0, "hours_low": 6.0})
    scene.run(p, str(tmp_path / "radial"), vtk=True, quiet=True)
    rows = list(csv.DictReader(open(tmp_path / "radial" / "series.csv")))
    V = np.array([float(r["volume_ratio"]) for r in rows])
    s = json.load(open(tmp_path / "radial" / "summary.json"))
    assert s["status"] == "finished"
    model = scene.model(p)
    for key, pH in (("low", p["pH_low"]), ("high", p["pH_high"])):
        eq = solve_equilibrium(model, g.ph_bath(pH, p["salt_mM"], hydroxide=True),
                               "plane_strain")
        assert s[f"equilibrium_{key}"]["J"] == pytest.approx(eq.J, rel=1e-12)
        # inside the gel pH is lower than the bath's by the Donnan potential (φ < 0)
        assert s[f"equilibrium_{key}"]["pH_inside"] < pH
    assert V[0] == pytest.approx(s["equilibrium_low"]["J"], rel=1e-9)
    assert abs(s["rel_distance_to_equilibrium_end_high"]) < 1e-4
    assert abs(s["rel_distance_to_equilibrium_end_low"]) < 1e-6
    assert s["volume_ratio_max"] == pytest.approx(V.max(), rel=1e-10)
    alpha = np.array([float(r["alpha_center"]) for r in rows])
    assert alpha[0] == pytest.approx(s["equilibrium_low"]["alpha"], rel=1e-8)
    # no overshoot at the protonation front (a graded coarse mesh gives 0.99998 for 0.99529)
    assert alpha.max() == pytest.approx(s["equilibrium_high"]["alpha"], rel=1e-3)

    q = scene.resolve("fast", {"model": "2d", "maxh": 0.3, "boundary_maxh": 0.15,
                               "hours_high": 0.5, "hours_low": 1.0})
    s2 = scene.run(q, str(tmp_path / "disk"), vtk=True, quiet=True)
    assert abs(s2["rel_distance_to_equilibrium_end_low"]) < 1e-8
    frames = read_pvd(str(tmp_path / "disk" / "vtk" / "ph.pvd"))
    assert frames[-1][0] == pytest.approx(1.5)
    data = read_vtu(frames[-1][1])["point_data"]
    eq_low = s2["equilibrium_low"]
    assert np.max(np.abs(data["pH"] - eq_low["pH_inside"])) < 1e-6
    assert np.max(np.abs(data["alpha"] - eq_low["alpha"])) < 1e-6
    assert np.max(np.abs(data["phi"] - eq_low["phi"])) < 1e-6
    # OH⁻ is tied to H⁺ by water's ionic product at every point, inside the gel too
    kw = scene.model(q).scales.conc_from_mM(1e-4) ** 2
    assert np.max(np.abs(data["c_H"] * data["c_OH"] / kw - 1.0)) < 1e-9


def test_trace_species_is_conserved_on_its_own_scale():
    """Weak acid groups at pH 9 (τ = 1830 mM, pKa 4.5) in 129 -> 1445 mM NaCl, a sphere:
    H⁺ (bound and free) is ~1e-6 of the solvent's load. Newton's mass balance is judged per
    species, relative to that species' own storage load: judged on the solvent's scale, with
    the round-off exit taken on ||R|| alone, H⁺ was lost at 5.9e-7 of its amount by t = 1e5
    (issue 23's sample, case 7); now to round-off."""
    D1 = TABLE1_D1
    gel = g.Gel(N_Omega=0.0125, chi=0.508, z_f=-1, D1=D1, ionizable_mM=1830.0, pKa=4.5)
    species = [g.Species("H", 1, 0.2 * D1), g.Species("Na", 1, 0.124 * D1),
               g.Species("Cl", -1, 0.124 * D1)]
    model = g.Model(gel, species, L0=1e-3, mobility_law="constant")
    before, after = g.ph_bath(9.15, 129.0), g.ph_bath(9.15, 11.2 * 129.0)
    sim = Simulation(interval(1.0, 20, 100.0), model, "spherical",
                     {"bottom": "fix", "top": "permeable"}, Protocol.step(before, after),
                     rtol=1e-4, atol_u=1e-4, atol_mu=1e-2, dt0=8e-3, newton_tol=1e-9)
    sim.run(1e5)
    for k in ("solvent", "H", "Na", "Cl"):
        a, q = sim.series(f"amount_{k}"), sim.series(f"inflow_{k}")
        assert np.max(np.abs(a - a[0] - q)) < 1e-9 * np.max(np.abs(a)), k
    H = sim.series("amount_H")
    assert H.max() < 1e-5 * sim.series("amount_solvent").min()      # a trace species
    eq = solve_equilibrium(model, after, "spherical")
    assert sim.series("volume")[-1] / sim.dry_volume == pytest.approx(eq.J, rel=1e-6)
