"""Inputs in SI, their validation messages and the unit conversions (THEORY.md §1)."""
import math

import numpy as np
import pytest
import ngsgel as g

from ngsgel import (AVOGADRO, Bath, Gel, Model, Scales, Species, nacl, salt_bath,
                    table1_gel)
from ngsgel.units import BOLTZMANN

NAN, INF = float("nan"), float("inf")


@pytest.fixture
def model():
    return Model(table1_gel(), nacl())


# ------------------------------------------------------------------------------- units
def test_one_millimolar_is_6e_minus5():
    s = Scales(Omega=1e-28)
    assert s.conc_from_mM(1.0) == pytest.approx(6.02214076e-5, rel=1e-15)
    assert s.conc_to_mM(6.02214076e-5) == pytest.approx(1.0, rel=1e-15)
    assert AVOGADRO == 6.02214076e23
    assert s.conc_from_number_density(6.02214076e23) == pytest.approx(6.02214076e-5, rel=1e-15)
    # a different molecular volume scales linearly
    assert Scales(Omega=3e-29).conc_from_mM(200.0) == pytest.approx(200 * 6.02214076e23 * 3e-29,
                                                                   rel=1e-15)


def test_time_length_stress_round_trips():
    s = Scales(Omega=1e-28, T=300.0, L0=5e-3, D1=4.69e-8)
    assert s.time_scale_s == pytest.approx(25e-6 / 4.69e-8, rel=1e-15)   # L0²/D1 = 533 s
    for t_s in (1e-3, 1.0, 3600.0, 86400.0 * 3):
        assert s.time_to_s(s.time_from_s(t_s)) == pytest.approx(t_s, rel=1e-15)
    assert s.time_from_s(533.0490405117271) == pytest.approx(1.0, rel=1e-12)
    assert s.time_from_h(24.0) == pytest.approx(86400.0 / s.time_scale_s, rel=1e-15)
    assert s.time_to_h(s.time_from_h(23.85)) == pytest.approx(23.85, rel=1e-15)
    assert s.length_to_m(s.length_from_m(2.5e-3)) == pytest.approx(2.5e-3, rel=1e-15)
    assert s.length_from_m(5e-3) == pytest.approx(1.0, rel=1e-15)
    assert s.stress_scale_Pa == pytest.approx(BOLTZMANN * 300.0 / 1e-28, rel=1e-15)  # 41.4 MPa
    assert s.stress_to_Pa(1e-3) == pytest.approx(41419.47, rel=1e-6)
    assert s.diffusivity_from_SI(5e-10) == pytest.approx(5e-10 / 4.69e-8, rel=1e-15)


@pytest.mark.parametrize("name", ("Omega", "T", "L0", "D1"))
@pytest.mark.parametrize("bad", (0.0, -1e-3, NAN, INF, "1e-3", None))
def test_scales_reject_non_positive(name, bad):
    with pytest.raises(ValueError, match=rf"{name} must be a finite number > 0, got "):
        Scales(**{name: bad})


def test_scales_L0_messages():
    with pytest.raises(ValueError, match=r"^L0 must be a finite number > 0, got 0$"):
        Scales(L0=0)
    with pytest.raises(ValueError, match=r"^L0 must be a finite number > 0, got -1e-06$"):
        Scales(L0=-1e-6)
    with pytest.raises(ValueError, match=r"L0 must be a finite number > 0"):
        Model(table1_gel(), nacl(), L0=0.0)


# ----------------------------------------------------------------- gels, species, models
def test_table1_gel_dimensionless_constants(model):
    g = table1_gel()
    assert g.N_Omega == pytest.approx(1.75e-3, rel=1e-15)
    assert g.chi == 0.206 and g.z_f == +1 and g.D1 == 4.69e-8
    assert model.C_f == pytest.approx(0.0967, rel=1e-14)          # ΩC_f of Table 1
    assert g.C_f_mM == pytest.approx(9.67e26 / 6.02214076e23, rel=1e-15)   # ≈ 1605.7 mM
    assert model.names == ("Na", "Cl") and model.z == (1, -1)
    assert model.d == pytest.approx((5e-10 / 4.69e-8,) * 2, rel=1e-15)
    assert model.scales.L0 == 1e-3 and model.cross_diffusion is True
    assert model.with_(cross_diffusion=False).cross_diffusion is False
    assert model.with_(L0=5e-3).scales.L0 == 5e-3


@pytest.mark.parametrize("bad", (NAN, INF, -INF))
def test_chi_must_be_finite(bad):
    with pytest.raises(ValueError, match=r"chi \(Flory-Huggins parameter\) must be a finite "
                                         r"number, got (nan|inf|-inf)"):
        Gel(N_Omega=1e-3, chi=bad)


@pytest.mark.parametrize("bad, msg", [(NAN, "must be a finite number, got nan"),
                                      (INF, "must be a finite number, got inf"),
                                      (0.0, "must be > 0, got 0.0"),
                                      (-1e-3, "must be > 0, got -0.001")])
def test_N_Omega_finite_positive(bad, msg):
    with pytest.raises(ValueError, match=r"N_Omega \(chain density N times Omega\) " + msg):
        Gel(N_Omega=bad, chi=0.1)


@pytest.mark.parametrize("bad", (0, 2, -2, 0.5))
def test_z_f_must_be_plus_minus_one(bad):
    with pytest.raises(ValueError, match=r"z_f \(sign of the fixed charge\) must be -1 or \+1, "
                                         rf"got {bad}"):
        Gel(N_Omega=1e-3, chi=0.1, C_f_mM=10.0, z_f=bad)


def test_negative_fixed_charge_and_other_gel_fields():
    with pytest.raises(ValueError, match=r"C_f_mM \(nominal fixed charge, mM\) must be >= 0"):
        Gel(N_Omega=1e-3, chi=0.1, C_f_mM=-1.0)
    with pytest.raises(ValueError, match=r"D1 \(solvent diffusivity, m\^2/s\) must be > 0"):
        Gel(N_Omega=1e-3, chi=0.1, D1=0.0)
    with pytest.raises(ValueError, match=r"T \(temperature, K\) must be > 0"):
        Gel(N_Omega=1e-3, chi=0.1, T=-300.0)
    with pytest.raises(ValueError, match=r"N \(chains per m\^3\) must be > 0"):
        Gel.from_number_densities(N=0.0, C_f=1e26, chi=0.2, z_f=1)


@pytest.mark.parametrize("bad", (0.0, -5e-10, NAN, INF))
def test_species_diffusivity_positive(bad):
    with pytest.raises(ValueError, match=r"diffusivity D of species 'Na' \[m\^2/s\] must be "):
        Species("Na", +1, bad)


@pytest.mark.parametrize("bad", (4, -4, 7, 1.5, True))
def test_species_valence(bad):
    with pytest.raises(ValueError, match=r"valence z of species 'X' must be an integer from "
                                         rf"-3 to \+3, got {bad}"):
        Species("X", bad, 1e-9)


@pytest.mark.parametrize("z", (-3, -2, 2, 3))
def test_species_multivalent_accepted(z):
    assert Species("X", z, 1e-9).z == z


def test_proton_valence():
    with pytest.raises(ValueError, match=r"valence z of species 'H' \(the proton\) must be \+1"):
        Species("H", 2, 1e-9)


def test_weak_groups_need_pKa_and_proton():
    with pytest.raises(ValueError, match=r"pKa \(of the weak fixed groups\) is needed"):
        Gel(N_Omega=0.01, chi=0.3, ionizable_mM=100.0)
    with pytest.raises(ValueError, match=r"pKa \(of the weak fixed groups\) must be in \[-2, 16\]"):
        Gel(N_Omega=0.01, chi=0.3, ionizable_mM=100.0, pKa=20.0)
    with pytest.raises(ValueError, match=r"ionizable_mM \(weak fixed groups, mM\) must be >= 0"):
        Gel(N_Omega=0.01, chi=0.3, ionizable_mM=-1.0, pKa=4.0)
    gel = Gel(N_Omega=0.01, chi=0.3, ionizable_mM=100.0, pKa=4.0)
    with pytest.raises(ValueError, match=r"the species need a 'H'"):
        Model(gel, (Species("Na", 1, 1e-9), Species("Cl", -1, 1e-9)))


def test_hydroxide_tied_to_proton():
    """OH⁻ next to H⁺ is tied by water's ionic product: not a field; its bath must obey Kw."""
    gel = Gel(N_Omega=0.01, chi=0.3, ionizable_mM=100.0, pKa=4.0)
    m = Model(gel, (Species("H", 1, 1e-9), Species("OH", -1, 1e-9), Species("Na", 1, 1e-9),
                    Species("Cl", -1, 1e-9)))
    assert m.names == ("H", "Na", "Cl") and [t[0] for t in m.tied] == ["OH"]
    assert not m.closed_form
    with pytest.raises(ValueError, match=r"bath concentration of 'OH' must be > 0 mM, got none"):
        m.bath_state(g.ph_bath(7.0, 10.0))
    with pytest.raises(ValueError, match=r"bath has c_H c_OH = 2e-08 mM\^2; water's ionic "
                                         r"product Kw = 1e-08 mM\^2"):
        m.bath_state(Bath({"H": 1e-4, "OH": 2e-4, "Na": 10.0001, "Cl": 10.0}))
    b = g.ph_bath(12.0, 10.0, hydroxide=True)
    assert b.solutes["OH"] == pytest.approx(10.0) and b.solutes["Na"] == pytest.approx(20.0 - 1e-9)
    st = m.bath_state(b)
    # μ̄1 counts the tied OH⁻ with every other solute (van 't Hoff)
    assert st.mu[0] == pytest.approx(-m.scales.conc_from_mM(sum(b.solutes.values())), rel=1e-12)


def test_one_sign_of_charge_refused():
    with pytest.raises(ValueError, match=r"electroneutrality needs charges of both signs"):
        Model(Gel(N_Omega=0.01, chi=0.3), (Species("Ca", 2, 1e-9), Species("Na", 1, 1e-9)))


def test_ph_bath():
    b = g.ph_bath(3.0, 100.0)
    assert b.solutes == {"H": 1.0, "Na": 100.0, "Cl": 101.0}
    with pytest.raises(ValueError, match=r"pH of the bath must be in \[0, 14\]"):
        g.ph_bath(15.0, 100.0)
    with pytest.raises(ValueError, match=r"salt_mM \(bath salt concentration, mM\) must be > 0"):
        g.ph_bath(7.0, 0.0)


def test_species_name():
    with pytest.raises(ValueError, match=r"species name must be a non-empty string"):
        Species("  ", 1, 1e-9)


def test_duplicate_species_names():
    sp = (Species("Na", 1, 1e-9), Species("Cl", -1, 1e-9), Species("Na", 1, 2e-9))
    with pytest.raises(ValueError, match=r"species list has duplicate names: \['Na'\]"):
        Model(table1_gel(), sp)


def test_charged_gel_needs_counter_ion():
    with pytest.raises(ValueError, match=r"a charged gel needs a mobile counter-ion: no species "
                                         r"has a valence of sign -1"):
        Model(table1_gel(), (Species("Na", 1, 1e-9), Species("Glc", 0, 1e-9)))


def test_cross_diffusion_switch_must_be_bool():
    with pytest.raises(ValueError, match=r"cross_diffusion must be True or False, got 1"):
        Model(table1_gel(), nacl(), cross_diffusion=1)


# ------------------------------------------------------------------------------- baths
@pytest.mark.parametrize("na, cl, shown", [(10.0, 5.0, r"\+5"), (5.0, 10.0, r"-5"),
                                           (100.0, 99.9, r"\+0\.1")])
def test_bath_must_be_electroneutral_when_made(na, cl, shown):
    with pytest.raises(ValueError, match=rf"bath is not electroneutral: sum z\*c = {shown} mM"):
        Bath({"Na": na, "Cl": cl})
    with pytest.raises(ValueError, match=r"not electroneutral: sum z\*c = \+10 mM"):
        Bath({"Na": 10.0, "K": 10.0, "Cl": 10.0})


def test_bath_electroneutral_to_rounding(model):
    """Rounding-level imbalance (1e-12 relative) is accepted; 1e-8 is not."""
    st = model.bath_state(Bath({"Na": 100.0, "Cl": 100.0 * (1 + 1e-12)}))
    assert st.c[0] == pytest.approx(6.02214076e-3, rel=1e-15)
    with pytest.raises(ValueError, match=r"not electroneutral"):
        Bath({"Na": 100.0, "Cl": 100.0 * (1 + 1e-8)})


def test_bath_valences_of_unknown_solutes():
    with pytest.raises(ValueError, match=r"valence of bath solute 'Xy' is unknown: pass "
                                         r"Bath\(\.\.\., valences=\{'Xy': z\}\)"):
        Bath({"Na": 1.0, "Xy": 1.0})
    with pytest.raises(ValueError, match=r"not electroneutral: sum z\*c = \+2 mM"):
        Bath({"Na": 1.0, "Xy": 1.0}, valences={"Xy": +1})
    b = Bath({"Na": 1.0, "Xy": 1.0}, valences={"Xy": -1})
    assert b.valence("Xy") == -1 and b.scaled(2.0).valence("Xy") == -1


def test_bath_and_model_valences_agree():
    m = Model(table1_gel(), nacl() + (Species("Xy", 0, 1e-10),))
    with pytest.raises(ValueError, match=r"species 'Xy' has valence \+0 in the model but -1 "
                                         r"in the bath"):
        m.bath_state(Bath({"Na": 2.0, "Cl": 1.0, "Xy": 1.0}, valences={"Xy": -1}))


@pytest.mark.parametrize("bad", (-1.0, -1e-12))
def test_negative_concentration(bad):
    # a mobile solute's range is c > 0 (its potential is ln c), an impermeable one's c >= 0
    with pytest.raises(ValueError, match=r"bath concentration of 'Na' \[mM\] must be > 0, "
                                         rf"got {bad:g}: .*ln c"):
        Bath({"Na": bad, "Cl": 1.0})
    with pytest.raises(ValueError, match=r"bath concentration of 'IS' \[mM\] must be >= 0"):
        Bath({"Na": 1.0, "Cl": 1.0}, {"IS": bad})


@pytest.mark.parametrize("bad", (NAN, INF))
def test_non_finite_concentration(bad):
    with pytest.raises(ValueError, match=r"bath concentration of 'Cl' \[mM\] must be a finite"):
        Bath({"Na": 1.0, "Cl": bad})


def test_zero_concentration_is_refused_alike_by_bath_and_salt_bath():
    """A mobile solute's potential is ln c: zero is refused when the bath is made, by both
    spellings; an impermeable solute may be 0."""
    msg = r"bath concentration of 'Na' \[mM\] must be > 0, got 0: .*ln c"
    with pytest.raises(ValueError, match=msg):
        Bath({"Na": 0.0, "Cl": 0.0})
    with pytest.raises(ValueError, match=msg):
        salt_bath(0.0)
    assert Bath({"Na": 1.0, "Cl": 1.0}, {"IS": 0.0}).impermeable == {"IS": 0.0}


def test_missing_concentration_of_model_species(model):
    with pytest.raises(ValueError, match=r"bath concentration of 'Na' must be > 0 mM, got "
                                         r"none.*1e-6 mM"):
        model.bath_state(Bath({}))


def test_unknown_species_in_bath(model):
    with pytest.raises(ValueError, match=r"bath has unknown species \['K'\]; the model's mobile "
                                         r"species are \['Na', 'Cl'\]"):
        model.bath_state(Bath({"Na": 1.0, "Cl": 2.0, "K": 1.0}))


def test_bath_structure_errors():
    with pytest.raises(ValueError, match=r"bath lists \['Na'\] as both mobile and impermeable"):
        Bath({"Na": 1.0, "Cl": 1.0}, {"Na": 1.0})
    with pytest.raises(ValueError, match=r"Bath.solutes must be a dict name -> mM, got list"):
        Bath([("Na", 1.0)])


def test_bath_helpers():
    b = salt_bath(50.0)
    assert b.solutes == {"Na": 50.0, "Cl": 50.0} and b.impermeable == {}
    assert salt_bath(5.0, cation="K").solutes == {"K": 5.0, "Cl": 5.0}
    b3 = Bath({"Na": 10.0, "K": 100.0, "Cl": 110.0}, {"IS": 402.7}).scaled(3.0)
    assert b3.solutes == pytest.approx({"Na": 30.0, "K": 300.0, "Cl": 330.0}, rel=1e-15)
    assert b3.impermeable == pytest.approx({"IS": 1208.1}, rel=1e-15)
    na, cl = nacl()
    assert (na.name, na.z, na.D, cl.name, cl.z, cl.D) == ("Na", 1, 5e-10, "Cl", -1, 5e-10)


def test_numpy_float64_inputs_are_accepted(model):
    """numpy float64 scalars (common when parameters come from arrays) are valid numbers."""
    g = Gel(N_Omega=np.float64(1.75e-3), chi=np.float64(0.206))
    assert g.N_Omega == 1.75e-3
    st = model.bath_state(Bath({"Na": np.float64(10.0), "Cl": np.float64(10.0)}))
    assert st.c[0] == pytest.approx(6.02214076e-4, rel=1e-15)
