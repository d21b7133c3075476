"""Fuzzing (issue 23): property-based tests (hypothesis) of every input entry point.

Each input is either accepted, and then satisfies the documented ranges (an oracle written
from the docstrings and messages, not from the validating code), or rejected with a
ValueError/TypeError whose message names a parameter the oracle finds invalid and its allowed
range. Anything else (another exception type, a numpy warning: run as errors here) is a
traceback and fails the test. The CLI exits 0 or 2 with a one-line message naming the key.

Counts: the default run tries a few hundred inputs per constructor (fewer for the solver and
the CLI), about 15 s in all; ``NGSGEL_FUZZ_EXAMPLES=N`` tries N per constructor and the same
proportion elsewhere (benchmarks/stress.md, "Fuzzing"). ``pytest -s`` prints the table
(entry point, inputs tried, accepted, rejected, seconds) after the last test.
"""
import contextlib
import io
import json
import math
import numbers
import os
import re
import string
import tempfile
import time
import warnings
from collections import defaultdict
from decimal import Decimal
from fractions import Fraction
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

import ngsgel.cli as cli
from ngsgel import (Bath, Gel, Model, Protocol, Species, ph_bath, salt_bath, scenes,
                    solve_equilibrium)
from ngsgel.calibration import GEL_FIELDS, make_gel, parse_gel_sets
from ngsgel.inputs import KNOWN_VALENCES, KW_MM2, MOBILITY_LAWS, PKA_RANGE
from ngsgel.units import AVOGADRO

# test_fuzz_report adds up the counts of the tests above: all of them in one process
pytestmark = pytest.mark.xdist_group("fuzz")

# ------------------------------------------------------------------------ counts, settings
# hypothesis keeps caches (e.g. the constants of the source) under .hypothesis/ in the working
# directory: a temporary folder instead, so that the tests write nothing into the checkout
_HOME = tempfile.TemporaryDirectory(prefix="ngsgel-fuzz-")
set_hypothesis_home_dir(_HOME.name)
#: inputs per constructor in the default run; the other entry points scale with it
DEFAULT = 200
SCALE = int(os.environ.get("NGSGEL_FUZZ_EXAMPLES", DEFAULT)) / DEFAULT
COUNTS = defaultdict(lambda: {"tried": 0, "accepted": 0, "rejected": 0, "seconds": 0.0})
PLANNED = {}


def fuzz(entry, default):
    """hypothesis settings of one entry point: ``default`` examples scaled by
    NGSGEL_FUZZ_EXAMPLES, reproducible (derandomize) and with no example database on disk."""
    n = max(1, round(default * SCALE))
    PLANNED[entry] = PLANNED.get(entry, 0) + n
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


@pytest.fixture(autouse=True)
def _timed():
    """Wall time of each test, to the entry points it tried inputs on."""
    before = {k: v["tried"] for k, v in COUNTS.items()}
    t0 = time.perf_counter()
    yield
    dt = time.perf_counter() - t0
    touched = [k for k, v in COUNTS.items() if v["tried"] != before.get(k, 0)]
    for k in touched:
        COUNTS[k]["seconds"] += dt / len(touched)


def attempt(entry, call):
    """(value, None) if ``call()`` returns, (None, err) for a ValueError/TypeError; any other
    exception, or any warning (raised as an error here), propagates and fails the test."""
    COUNTS[entry]["tried"] += 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            value = call()
        except (ValueError, TypeError) as err:
            COUNTS[entry]["rejected"] += 1
            return None, err
    COUNTS[entry]["accepted"] += 1
    return value, None


def assert_names(err, violations):
    """``err`` names one of the ``violations`` — (text naming the parameter, regex of its
    allowed range) — in its message."""
    msg = str(err)
    assert violations, f"a valid input was rejected: {type(err).__name__}: {msg}"
    assert any(name in msg and re.search(rng, msg) for name, rng in violations), \
        f"{type(err).__name__}: {msg!r} names none of {violations}"


# --------------------------------------------------------------------- the spec predicates
def real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def finite(v):
    """A real number representable as a finite float (a 400-digit integer is not)."""
    if not real(v):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def integer(v):
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


FINITE = r"finite number"
POSITIVE = r"finite number|> 0"
NONNEG = r"finite number|>= 0"

# ------------------------------------------------------------------------------ strategies
#: characters of the random strings: ASCII, separators, control and non-ASCII ones (a fixed
#: alphabet: hypothesis' full unicode table costs seconds to build in a fresh home folder)
ALPHABET = (string.ascii_letters + string.digits + string.punctuation + " \t\n\r\x00\x0b"
            "é٣１\u200b\u2212€")


def text(max_size):
    return st.text(alphabet=ALPHABET, max_size=max_size)


NASTY = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
         1.7976931348623157e308, -1.7976931348623157e308, 1e-300, 1e300, 1.0 + 2 ** -52, -1.0]
WEIRD = st.one_of(
    st.floats(),                                         # nan, ±inf, subnormals, huge
    st.sampled_from(NASTY),
    st.integers(-10 ** 400, 10 ** 400),                  # beyond float range too
    st.integers(-5, 5),
    st.floats(width=32).map(np.float32), st.floats().map(np.float64),
    st.integers(-5, 5).map(np.int64), st.just(np.uint64(2 ** 64 - 1)),
    st.sampled_from([True, False, np.bool_(True), None, "", "1.0", "nan", b"1", [1.0], (1.0,),
                     {}, {"a": 1}, 1j, complex(1, 0), Decimal("1.5"), Decimal("NaN"),
                     Fraction(1, 3), np.array(1.0), np.array([1.0, 2.0]), object]),
    text(6),
)


def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


def mostly(good, bad=WEIRD):
    """``good`` about three times in four, else ``bad`` (hypothesis favours small integers:
    the bad branch is the largest)."""
    return st.integers(0, 3).flatmap(lambda i: good if i < 3 else bad)


EXTREME_POS = st.floats(min_value=5e-324, max_value=1.7976931348623157e308)
GEL_VALID = {
    "N_Omega": st.one_of(log_uniform(1e-6, 1.0), EXTREME_POS),
    "chi": st.one_of(st.floats(-2.0, 2.0), st.floats(allow_nan=False, allow_infinity=False)),
    "C_f_mM": st.one_of(st.just(0.0), log_uniform(1e-3, 1e4), EXTREME_POS),
    "z_f": st.sampled_from([-1, 1, np.int64(-1)]),
    "D1": st.one_of(log_uniform(1e-12, 1e-6), EXTREME_POS),
    "Omega": st.one_of(log_uniform(1e-30, 1e-26), EXTREME_POS),
    "T": st.one_of(st.floats(250.0, 400.0), EXTREME_POS),
    "ionizable_mM": st.one_of(st.just(0.0), log_uniform(1e-3, 1e4)),
    "pKa": st.one_of(st.none(), st.floats(*PKA_RANGE)),
}


def gel_kwargs(valid=GEL_VALID, weird=True):
    """Gel keyword arguments: N_Omega and chi always, the others when hypothesis includes
    them; with ``weird`` a quarter of the values are anything at all."""
    wrap = mostly if weird else (lambda s: s)
    return st.fixed_dictionaries(
        {k: wrap(valid[k]) for k in ("N_Omega", "chi")},
        optional={k: wrap(valid[k]) for k in valid if k not in ("N_Omega", "chi")})


# ----------------------------------------------------------------------------------- Gel
GEL_RULES = {       # field: (valid?, allowed-range regex), from the Gel docstring
    "N_Omega": (lambda v: finite(v) and v > 0, POSITIVE),
    "chi": (finite, FINITE),
    "C_f_mM": (lambda v: finite(v) and v >= 0, NONNEG),
    "z_f": (lambda v: integer(v) and v in (-1, 1), r"-1 or \+1"),
    "D1": (lambda v: finite(v) and v > 0, POSITIVE),
    "Omega": (lambda v: finite(v) and v > 0, POSITIVE),
    "T": (lambda v: finite(v) and v > 0, POSITIVE),
    "ionizable_mM": (lambda v: finite(v) and v >= 0, NONNEG),
    "pKa": (lambda v: v is None or (finite(v) and PKA_RANGE[0] <= v <= PKA_RANGE[1]),
            r"finite number|in \[-2, 16\]"),
}


def gel_violations(kw):
    full = {**{"C_f_mM": 0.0, "z_f": -1, "D1": 1e-8, "Omega": 1e-28, "T": 300.0,
               "ionizable_mM": 0.0, "pKa": None}, **kw}
    out = [(f"{k} (", rng) for k, (ok, rng) in GEL_RULES.items() if not ok(full[k])]
    if GEL_RULES["ionizable_mM"][0](full["ionizable_mM"]) and full["ionizable_mM"] > 0 \
            and full["pKa"] is None:
        out.append(("pKa (", r"is needed with ionizable_mM > 0.*\[-2, 16\]"))
    return out


@fuzz("Gel", DEFAULT)
@given(gel_kwargs())
@example({"N_Omega": 10 ** 400, "chi": 0.3})            # was OverflowError (int -> float)
def test_gel(kw):
    gel, err = attempt("Gel", lambda: Gel(**kw))
    v = gel_violations(kw)
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Gel accepted {v}: {kw}"
    for k, value in kw.items():       # stored as given
        assert getattr(gel, k) is value
    if gel.pKa is not None:
        assert gel.Ka_mM == pytest.approx(1000.0 * 10.0 ** -float(gel.pKa), rel=1e-12)


@fuzz("Gel.from_number_densities", DEFAULT // 2)
@given(N=mostly(log_uniform(1e22, 1e28)), C_f=mostly(st.one_of(st.just(0.0),
                                                                log_uniform(1e23, 1e28))),
       chi=mostly(st.floats(-1, 2)), z_f=mostly(st.sampled_from([-1, 1])),
       Omega=mostly(log_uniform(1e-30, 1e-26)))
@example(N=1e25, C_f=0.0, chi=0.3, z_f=1, Omega="1e-28")   # was TypeError (N * "1e-28")
@example(N=np.uint64(2 ** 64 - 1), C_f=0.0, chi=0.3, z_f=1,
         Omega=np.uint64(2 ** 64 - 1))                     # N * Omega wrapped around (uint64)
def test_gel_from_number_densities(N, C_f, chi, z_f, Omega):
    gel, err = attempt("Gel.from_number_densities",
                       lambda: Gel.from_number_densities(N, C_f, chi, z_f, Omega=Omega))
    v = []
    if not (finite(N) and N > 0):
        v.append(("N (chains per m^3)", POSITIVE))
    if not (finite(C_f) and C_f >= 0):
        v.append(("C_f (fixed charges per m^3)", NONNEG))
    if not (finite(Omega) and Omega > 0):
        v.append(("Omega (", POSITIVE))
    if not v:           # the Gel's own fields, then from the products
        N_Omega = float(N) * float(Omega)
        v = gel_violations({"N_Omega": N_Omega, "chi": chi, "z_f": z_f, "Omega": Omega,
                            "C_f_mM": float(C_f) / AVOGADRO})
    if err is not None:
        return assert_names(err, v)
    assert not v, f"accepted {v}"
    assert gel.N_Omega == pytest.approx(float(N) * float(Omega), rel=1e-15)
    assert gel.C_f_mM == pytest.approx(float(C_f) / AVOGADRO, rel=1e-15)


# ------------------------------------------------------------------------------- Species
NAMES = st.one_of(st.sampled_from(sorted(KNOWN_VALENCES) + ["", " ", "\n", "IS", "X-1"]),
                  text(4))


@fuzz("Species", DEFAULT)
@given(name=mostly(NAMES), z=mostly(st.integers(-4, 4)),
       D=mostly(st.one_of(log_uniform(1e-15, 1e-6), EXTREME_POS)))
@example(name="H", z=np.int64(1), D=np.float32(1e-9))     # numpy scalars are numbers
def test_species(name, z, D):
    s, err = attempt("Species", lambda: Species(name, z, D))
    v = []
    name_ok = isinstance(name, str) and name.strip() != ""
    if not name_ok:
        v.append(("species name", r"non-empty string"))
    if not (integer(z) and -3 <= z <= 3):
        v.append(("valence z of species", r"integer from -3 to \+3"))
    elif name_ok and name == "H" and z != 1:
        v.append(("valence z of species 'H'", r"must be \+1"))
    if not (finite(D) and D > 0):
        v.append(("diffusivity D of species", POSITIVE))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Species accepted {v}"
    assert (s.name, s.z, s.D) == (name, z, D)


# ---------------------------------------------------------------------------------- Bath
CATIONS = {"Na": 1, "K": 1, "H": 1, "Ca": 2, "Mg": 2, "La": 3}
ANIONS = {"Cl": -1, "Br": -1, "SO4": -2, "PO4": -3}


@st.composite
def neutral_baths(draw, lo=1e-3, hi=1000.0, impermeable=True, neutral=True):
    """Electroneutral baths: cations of random concentrations in [lo, hi] mM, anions sharing
    their charge (each in [lo, hi]·|z| range or so), maybe a neutral and an impermeable solute."""
    cats = draw(st.lists(st.sampled_from(sorted(CATIONS)), min_size=1, max_size=3, unique=True))
    ans = draw(st.lists(st.sampled_from(sorted(ANIONS)), min_size=1, max_size=2, unique=True))
    sol = {c: draw(log_uniform(lo, hi)) for c in cats}
    charge = sum(CATIONS[c] * x for c, x in sol.items())
    weights = [draw(st.floats(0.1, 1.0)) for _ in ans]
    for a, w in zip(ans, weights):
        sol[a] = charge * w / sum(weights) / -ANIONS[a]
    if neutral and draw(st.booleans()):
        sol["Glc"] = draw(log_uniform(lo, hi))
    imp = {"IS": draw(log_uniform(lo, hi))} if impermeable and draw(st.booleans()) else {}
    return sol, imp


def conc_dicts():
    keys = st.one_of(st.sampled_from(sorted(KNOWN_VALENCES) + ["IS", "Xy"]), text(3),
                     st.integers(-2, 2), st.none())
    return st.dictionaries(keys, mostly(log_uniform(1e-6, 1e4)), max_size=4)


@fuzz("Bath", DEFAULT)
@given(solutes=mostly(neutral_baths().map(lambda b: b[0]), st.one_of(conc_dicts(), WEIRD)),
       impermeable=mostly(st.one_of(st.just({}), neutral_baths().map(lambda b: b[1])),
                          st.one_of(conc_dicts(), WEIRD)),
       valences=st.one_of(st.just({}), st.dictionaries(st.sampled_from(["Xy", "Na", "IS"]),
                                                       mostly(st.integers(-3, 3)), max_size=2),
                          WEIRD))
@example(solutes={"Ca": 1e308, "Cl": 1e308}, impermeable={}, valences={})  # was accepted
@example(solutes={"Na": -1.0, "Cl": 1.0}, impermeable={}, valences={})     # said ">= 0"
@example(solutes={"Al": 1.0, None: 1.0}, impermeable={"Al": 1.0, None: 1.0},
         valences={})                                   # was TypeError from sorted()
@example(solutes={"Na": 1.0, "Cl": 1.0}, impermeable={},
         valences={"Na": 10 ** 400})                    # was OverflowError (z * c)
def test_bath(solutes, impermeable, valences):
    bath, err = attempt("Bath", lambda: Bath(solutes, impermeable, valences))
    v = [(f"Bath.{g}", r"must be a dict") for g, d in
         (("solutes", solutes), ("impermeable", impermeable), ("valences", valences))
         if not isinstance(d, dict)]
    if not v:
        for n, c in solutes.items():
            if not (finite(c) and c > 0):
                v.append((f"bath concentration of '{n}'", POSITIVE))
        for n, c in impermeable.items():
            if not (finite(c) and c >= 0):
                v.append((f"bath concentration of '{n}'", NONNEG))
        if set(solutes) & set(impermeable):
            v.append(("as both mobile and impermeable", r"both mobile and impermeable"))
    if not v:
        z = {n: valences.get(n, KNOWN_VALENCES.get(n)) for n in solutes}
        bad = [(f"valence of bath solute '{n}'", r"unknown: pass|integer from -3 to \+3")
               for n, zn in z.items() if not (integer(zn) and -3 <= zn <= 3)]
        v += bad
        if not bad:     # exact arithmetic: overflow-free
            charge = sum(Fraction(int(z[n])) * Fraction(float(c)) for n, c in solutes.items())
            scale = sum(abs(Fraction(int(z[n]))) * Fraction(float(c))
                        for n, c in solutes.items()) or Fraction(1)
            rel = abs(charge) / scale
            if 0.5e-9 < rel < 2e-9:       # at the 1e-9 threshold float rounding may decide
                return
            if rel > 1e-9:
                v.append(("not electroneutral", r"must be 0 to within 1e-9 relative"))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Bath accepted {v}: {solutes}"
    for n in bath.solutes:
        assert bath.valence(n) == int(valences.get(n, KNOWN_VALENCES.get(n)))


@fuzz("salt_bath / ph_bath", DEFAULT // 2)
@given(pH=mostly(st.floats(0.0, 14.0)), salt=mostly(log_uniform(1e-6, 5000.0)),
       ions=mostly(st.sampled_from([("Na", "Cl"), ("K", "Br")]), st.sampled_from(
           [("Na", "Na"), ("Xy", "Cl"), (None, "Cl"), ("Ca", "Cl"), ("Na", "SO4"), ("Cl", "Na")])),
       hydroxide=st.booleans(), ph=st.booleans())
@example(pH=0.0, salt=1e-6, ions=("Ca", "Cl"), hydroxide=False, ph=True)   # was accepted
@example(pH=7.0, salt=1.0, ions=("Na", "Na"), hydroxide=False, ph=False)  # "not electroneutral"
def test_salt_and_ph_baths(pH, salt, ions, hydroxide, ph):
    """The bath builders: a 1:1 salt (brought to ``pH``): electroneutral, c_H = 10^-pH M."""
    cation, anion = ions
    call = (lambda: ph_bath(pH, salt, cation, anion, hydroxide)) if ph else (
        lambda: salt_bath(salt, cation, anion))
    bath, err = attempt("salt_bath / ph_bath", call)
    v = []
    if ph and not (finite(pH) and 0 <= pH <= 14):
        v.append(("pH of the bath", r"finite number|in \[0, 14\]"))
    if not (finite(salt) and salt > 0):
        v.append(("salt_mM" if ph else "bath concentration of", POSITIVE))
    if cation == anion:     # a 1:1 salt: two ions of valence +1 and -1
        v.append(("cation and anion of the salt", r"must differ"))
    for role, n, zn in (("cation", cation, 1), ("anion", anion, -1)):
        if KNOWN_VALENCES.get(n, zn) != zn:
            v.append((f"{role} of a 1:1 salt", re.escape(f"valence {zn:+d}")))
        elif n not in KNOWN_VALENCES:
            v.append((f"valence of bath solute '{n}'", r"unknown: pass"))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"accepted {v}"
    assert bath.solutes[cation] >= float(salt) and bath.solutes[anion] >= float(salt)
    charge = sum(bath.valence(n) * Fraction(float(c)) for n, c in bath.solutes.items())
    assert abs(charge) <= Fraction(1, 10 ** 9) * sum(abs(bath.valence(n)) * Fraction(float(c))
                                                     for n, c in bath.solutes.items())
    if ph:
        assert bath.solutes["H"] == pytest.approx(1000.0 * 10.0 ** -float(pH), rel=1e-14)
        if hydroxide:
            assert bath.solutes["H"] * bath.solutes["OH"] == pytest.approx(KW_MM2, rel=1e-14)


# --------------------------------------------------------------------------------- Model
SPECIES_POOL = [Species("Na", 1, 1e-9), Species("K", 1, 2e-9), Species("Cl", -1, 2e-9),
                Species("Ca", 2, 8e-10), Species("SO4", -2, 1e-9), Species("H", 1, 9e-9),
                Species("OH", -1, 5e-9), Species("OH", 1, 5e-9), Species("Glc", 0, 6e-10),
                Species("Na", 1, 1.7e308), Species("Cl", -1, 5e-324)]


P = {(s.name, s.z, s.D): s for s in SPECIES_POOL}
VALID_LISTS = [[P["Na", 1, 1e-9], P["Cl", -1, 2e-9]],
               [P["Na", 1, 1e-9], P["K", 1, 2e-9], P["Cl", -1, 2e-9]],
               [P["Na", 1, 1e-9], P["Cl", -1, 2e-9], P["Glc", 0, 6e-10]],
               [P["H", 1, 9e-9], P["Na", 1, 1e-9], P["Cl", -1, 2e-9]],
               [P["H", 1, 9e-9], P["OH", -1, 5e-9], P["Na", 1, 1e-9], P["Cl", -1, 2e-9]],
               [P["Ca", 2, 8e-10], P["SO4", -2, 1e-9]], []]


def species_lists():
    """Species lists: mostly ones a model takes (for some gels), else random picks from the
    pool (duplicates, a +1 OH, one sign only, extreme D) or not lists of Species at all."""
    item = mostly(st.sampled_from(SPECIES_POOL), st.sampled_from([None, "Na", 1.0, ("Na", 1)]))
    return st.one_of(st.sampled_from(VALID_LISTS), st.sampled_from(VALID_LISTS),
                     st.lists(item, max_size=4), st.sampled_from(
                         [None, 1.0, "NaCl", Species("Na", 1, 1e-9)]))


def model_violations(gel, species, L0, cd, en, law):
    """Identifiers and ranges of the rules of Model (class docstring, Gel, Species) that the
    arguments break; [] if none."""
    v = []
    if not isinstance(gel, Gel):
        v.append(("gel", r"must be a Gel"))
    try:
        species = list(species)
    except TypeError:
        species = None
    if species is None or not all(isinstance(s, Species) for s in species):
        return v + [("species", r"iterable of Species|must be a Species")]
    if not (finite(L0) and L0 > 0):
        v.append(("L0", POSITIVE))
    if not isinstance(cd, bool):
        v.append(("cross_diffusion", r"True or False"))
    if not (isinstance(en, str) and en in ("auto", "field")):
        v.append(("electroneutrality", r"'auto' or 'field'"))
    if not (isinstance(law, str) and law in MOBILITY_LAWS):
        v.append(("mobility_law", r"one of"))
    names = [s.name for s in species]
    if len(set(names)) != len(names):
        v.append(("duplicate names", r"duplicate"))
    if v or not isinstance(gel, Gel):
        return v
    tied = [s for s in species if s.name == "OH" and "H" in names]
    if tied and tied[0].z != -1:
        v.append(("valence z of species 'OH'", r"must be -1"))
    if gel.ionizable_mM > 0 and "H" not in names:
        v.append(("the species need a 'H'", r"z = \+1"))
    ions = [s.z for s in species if s.z != 0]
    charged = (gel.C_f_mM + gel.ionizable_mM) * AVOGADRO * gel.Omega > 0    # in model units
    if charged and not any(z * gel.z_f < 0 for z in ions):
        v.append(("needs a mobile counter-ion", r"sign"))
    pos = any(z > 0 for z in ions) or (gel.z_f > 0 and charged)
    neg = any(z < 0 for z in ions) or (gel.z_f < 0 and charged)
    if ions and not (pos and neg):
        v.append(("charges of both signs", r"both signs"))
    # the dimensionless constants the physics sees (units.Scales) must be finite numbers,
    # and > 0 where 0 would mean something else (a fixed charge may underflow to none)
    cf = gel.C_f_mM * AVOGADRO * gel.Omega
    if not math.isfinite(cf):
        v.append(("C_f_mM (", r"finite number"))
    tau = gel.ionizable_mM * AVOGADRO * gel.Omega
    if not math.isfinite(tau):
        v.append(("ionizable_mM (", r"finite number"))
    if tau > 0:
        ka = 1000.0 * 10.0 ** -float(gel.pKa) * AVOGADRO * gel.Omega
        if not (math.isfinite(ka) and ka > 0):
            v.append(("pKa (", r"finite number|> 0"))
    kw = math.sqrt(KW_MM2) * AVOGADRO * gel.Omega
    if tied and not (math.isfinite(kw) and kw > 0):
        v.append(("Omega (", r"finite number|> 0"))
    for s in species:
        d = s.D / gel.D1
        if not (math.isfinite(d) and d > 0):
            v.append((f"'{s.name}'", r"finite number|> 0"))
    return v


def valid_gel(kw):
    """A Gel of valid fields (weak groups get a pKa)."""
    if kw.get("ionizable_mM", 0.0) > 0 and kw.get("pKa") is None:
        kw = dict(kw, pKa=4.5)
    return Gel(**kw)


GEL_MODERATE = {k: mostly(v.filter(lambda x: x is None or 1e-40 < abs(x) < 1e40 or x == 0),
                          v) for k, v in GEL_VALID.items()}


@fuzz("Model", DEFAULT)
@given(gel=mostly(gel_kwargs(GEL_MODERATE, weird=False).map(valid_gel),
                  st.sampled_from([None, "gel", 1.0, {"N_Omega": 1e-3, "chi": 0.3}])),
       species=species_lists(), L0=mostly(st.just(1e-3)),
       cd=mostly(st.booleans()), en=mostly(st.sampled_from(["auto", "field"])),
       law=mostly(st.sampled_from(MOBILITY_LAWS)))
@example(gel=Gel(N_Omega=1e-3, chi=0.3), species=[Species("Na", 1, 1.7e308),
                                                  Species("Cl", -1, 1e-9)],
         L0=1e-3, cd=True, en="auto", law="current")          # was accepted with d = inf
@example(gel=Gel(N_Omega=1e-3, chi=0.3), species=["Na"], L0=1e-3, cd=True, en="auto",
         law="current")                                        # was AttributeError
@example(gel=Gel(N_Omega=1e-3, chi=0.3), species=[], L0=1e-3, cd=True, en="auto",
         law=np.array(["current", "constant"]))                # was an ambiguous truth value
def test_model(gel, species, L0, cd, en, law):
    model, err = attempt("Model", lambda: Model(gel, species, L0=L0, cross_diffusion=cd,
                                                electroneutrality=en, mobility_law=law))
    v = model_violations(gel, species, L0, cd, en, law)
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Model accepted {v}"
    for value in (model.C_f, model.tau) + model.d + tuple(t[2] for t in model.tied):
        assert math.isfinite(value) and value >= 0
    assert all(d > 0 for d in model.d)
    assert model.C_f == pytest.approx(gel.C_f_mM * AVOGADRO * gel.Omega, rel=1e-15)


# ------------------------------------------------------------------------------ Protocol
BATHS = [Bath({"Na": 100.0, "Cl": 100.0}), Bath({"Na": 10.0, "Cl": 10.0}), Bath({})]
A_BATH = mostly(st.sampled_from(BATHS), st.sampled_from(
    [None, {"Na": 1.0, "Cl": 1.0}, "bath", 1.0]))
TIME = mostly(st.one_of(st.floats(0.0, 1e6), st.just(0.0), st.integers(0, 100),
                        st.floats(0.0, 1e6).map(np.float64)))


def time_violations(t):
    return [] if finite(t) and t >= 0 else [("bath change time", NONNEG)]


def check_protocol(p, initial, changes):
    """The accepted protocol: its changes sorted, each bath acting after its time."""
    assert p.initial is initial
    times = [float(t) for t, _ in changes]
    assert p.jump_times == sorted(times)
    assert p.baths()[0] is initial
    for i, (t, b) in enumerate(p.changes):
        assert any(b is b0 for t0, b0 in changes if float(t0) == t)
        later = p.changes[i + 1][0] if i + 1 < len(p.changes) else 2 * t + 1.0
        if later - t > 1e-9 * max(t, 1.0):
            assert p.bath_at(0.5 * (t + later)) is b


@fuzz("Protocol", DEFAULT)
@given(initial=A_BATH, changes=mostly(st.lists(mostly(st.tuples(TIME, A_BATH), st.sampled_from(
    [None, 1.0, (1.0,), (1.0, BATHS[0], 2.0), "ab"])), max_size=4),
    st.sampled_from([None, 1.0, "x"])))
@example(initial=BATHS[0], changes=[("1.5", BATHS[1])])      # a string time was taken as 1.5
@example(initial=BATHS[0], changes=[(None, BATHS[1])])       # was TypeError from float()
@example(initial=BATHS[0], changes=None)                     # was "'NoneType' not iterable"
def test_protocol(initial, changes):
    p, err = attempt("Protocol", lambda: Protocol(initial, changes))
    v = [] if isinstance(initial, Bath) else [("initial bath", r"must be a Bath")]
    try:
        items = list(changes)
    except TypeError:
        items = None
    if items is None:
        v.append(("changes", r"\(time, bath\) pairs"))
    else:
        for item in items:
            if not (isinstance(item, (tuple, list)) and len(item) == 2):
                v.append(("bath change", r"\(time, bath\) pair"))
                continue
            v += time_violations(item[0])
            if not isinstance(item[1], Bath):
                v.append(("bath of the change at", r"must be a Bath"))
        if not v:
            times = [float(t) for t, _ in items]
            if len(set(times)) != len(times):
                v.append(("two bath changes at the same time", r"same time"))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Protocol accepted {v}"
    check_protocol(p, initial, items)


@fuzz("Protocol.step", DEFAULT // 2)
@given(before=A_BATH, after=A_BATH, t=TIME)
def test_protocol_step(before, after, t):
    p, err = attempt("Protocol.step", lambda: Protocol.step(before, after, t))
    v = [] if isinstance(before, Bath) else [("initial bath", r"must be a Bath")]
    v += time_violations(t)
    if not isinstance(after, Bath):
        v.append(("bath of the change at", r"must be a Bath"))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Protocol.step accepted {v}"
    check_protocol(p, before, [(t, after)])


@fuzz("Protocol.cycle", DEFAULT // 2)
@given(d1=mostly(st.one_of(st.floats(1e-3, 1e3), EXTREME_POS)),
       d2=mostly(st.one_of(st.floats(1e-3, 1e3), EXTREME_POS)),
       count=mostly(st.integers(-1, 6), st.one_of(WEIRD.filter(
           lambda c: not (integer(c) and c > 6)))))
@example(d1="1", d2=1.0, count=1)              # was TypeError from math.isfinite
@example(d1=1.0, d2=1.0, count=np.int64(2))    # was rejected: an integer
@example(d1=1.0, d2=1.0, count=True)           # was accepted as 1
def test_protocol_cycle(d1, d2, count):
    a, b, c = BATHS
    p, err = attempt("Protocol.cycle", lambda: Protocol.cycle(a, b, c, d1, d2, count))
    v = [] if integer(count) and count >= 1 else [("cycle count", r"integer >= 1")]
    v += [(n, POSITIVE) for n, d in (("duration_first", d1), ("duration_second", d2))
          if not (finite(d) and d > 0)]
    if not v:           # the change times, accumulated in floats as documented
        times, t = [], 0.0
        for _ in range(int(count)):
            times.append(t)
            t += float(d1)
            times.append(t)
            t += float(d2)
        if not all(math.isfinite(x) for x in times):
            v.append(("bath change time", FINITE))
        elif len(set(times)) != len(times):
            v.append(("two bath changes at the same time", r"same time"))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"Protocol.cycle accepted {v}"
    assert p.jump_times == times
    assert [bb for _, bb in p.changes] == [b, c] * int(count)


# -------------------------------------------------------------------- solve_equilibrium
KINEMATICS = st.one_of(st.sampled_from([("3d", {}), ("plane_strain", {}),
                                        ("axisymmetric", {})]),
                       st.floats(0.5, 5.0).map(lambda lf: ("confined1d", {"lambda_f": lf})))


def model_for(gel, sol):
    species = [Species(n, KNOWN_VALENCES[n], 1e-9) for n in sol]
    return Model(gel, species)


def check_equilibrium(eq, model, bath, kin, kw):
    """The returned state solves the equilibrium equations, checked from docs/theory.md §3, §8
    directly (not through material.py): Donnan c_m = c̄_m e^{−z φ}, electroneutral,
    Π = μ̄1 − ln(1 − 1/J) − 1/J − χ/J² + Σ c_m balancing the network NΩ(λ² − 1)/J."""
    sc = model.scales
    cbar = np.array([sc.conc_from_mM(bath.solutes[n]) for n in model.names])
    c_imp = sc.conc_from_mM(sum(bath.impermeable.values()))
    J, lam, phi = eq.J, eq.free_stretch, eq.phi
    assert math.isfinite(J) and J > 1 and math.isfinite(phi) and eq.n_roots >= 1
    assert np.prod(eq.stretches) == pytest.approx(J, rel=1e-13)
    fixed = {"3d": 1.0, "axisymmetric": 1.0, "plane_strain": 1.0,
             "confined1d": kw.get("lambda_f", 1.0) ** 2}[kin]
    n_free = {"3d": 3, "axisymmetric": 3, "plane_strain": 2, "confined1d": 1}[kin]
    assert fixed * lam ** n_free == pytest.approx(J, rel=1e-13)
    z = np.array(model.z, float)
    c = np.array(eq.c[1:])
    assert np.all(np.isfinite(c)) and np.all(c > 0)
    # Donnan, μ_m = ln c_m + z_m φ = ln c̄_m, and electroneutrality: φ is solved to
    # 1e-15 max(1, |φ|) and |z φ| stays below ~60 here, so 1e-13 relative
    assert c == pytest.approx(cbar * np.exp(-z * phi), rel=1e-13)
    charge = float(np.sum(z * c)) + model.z_f * model.C_f / J
    assert abs(charge) <= 1e-13 * (float(np.sum(np.abs(z) * c)) + model.C_f / J)
    terms = [-(cbar.sum() + c_imp), -math.log1p(-1.0 / J), -1.0 / J, -model.chi / J ** 2,
             c.sum()]
    Pi = math.fsum(terms)
    network = model.N_Omega * (lam * lam - 1.0) / J
    # the root is found in y = ln(J − 1) to 1e-14 + 1e-15 |y| (|dR/dy| <~ 2 scale): 1e-13
    # scale; and J, returned as a float, is rounded to eps J, which ln(1 − 1/J) turns into
    # eps J/(J − 1) (a collapsed gel, J − 1 ~ 1e-9, keeps only ~7 digits of J − 1)
    tol = 1e-13 * (sum(abs(t) for t in terms) + abs(network) + J / (J - 1.0))
    assert abs(Pi - network) <= tol, (Pi, network, tol)
    assert abs(eq.Pi - Pi) <= tol, (eq.Pi, Pi, tol)


@fuzz("solve_equilibrium", DEFAULT // 4)
@given(gel=st.fixed_dictionaries({
    "N_Omega": log_uniform(1e-4, 0.1), "chi": st.one_of(st.floats(0.0, 0.6), st.floats(0.0, 1.0)),
    "C_f_mM": st.one_of(st.just(0.0), st.floats(0.0, 2000.0)), "z_f": st.sampled_from([-1, 1])}),
    bath=neutral_baths(), kin=KINEMATICS)
def test_solve_equilibrium(gel, bath, kin):
    """Physical gels in electroneutral baths of 1e-3 to 1000 mM: always solved."""
    gel, (sol, imp), (kname, kw) = Gel(**gel), bath, kin
    model, bath = model_for(gel, sol), Bath(sol, imp)
    eq, err = attempt("solve_equilibrium", lambda: solve_equilibrium(model, bath, kname, **kw))
    assert err is None, f"{type(err).__name__}: {err}"
    check_equilibrium(eq, model, bath, kname, kw)


@fuzz("solve_equilibrium (extreme)", DEFAULT // 4)
@given(gel=st.fixed_dictionaries({
    "N_Omega": log_uniform(1e-8, 10.0), "chi": st.floats(-5.0, 5.0),
    "C_f_mM": st.one_of(st.just(0.0), log_uniform(1e-3, 1e5)), "z_f": st.sampled_from([-1, 1])}),
    bath=neutral_baths(1e-6, 5000.0),
    kin=st.one_of(KINEMATICS, log_uniform(0.1, 100.0).map(
        lambda lf: ("confined1d", {"lambda_f": lf}))))
def test_solve_equilibrium_extreme(gel, bath, kin):
    """The scenes' whole setting ranges (NΩ 1e-8-10, χ ±5, C_f to 1e5 mM, salts 1e-6-5000
    mM, λf 0.1-100): solved, or a ValueError that says why."""
    gel, (sol, imp), (kname, kw) = Gel(**gel), bath, kin
    model, bath = model_for(gel, sol), Bath(sol, imp)
    eq, err = attempt("solve_equilibrium (extreme)",
                      lambda: solve_equilibrium(model, bath, kname, **kw))
    if err is not None:
        return assert_names(err, [("no homogeneous equilibrium", r"J in \(1, ")])
    check_equilibrium(eq, model, bath, kname, kw)


GOOD_MODEL = Model(Gel(N_Omega=1e-3, chi=0.3, C_f_mM=100.0), [Species("Na", 1, 1e-9),
                                                               Species("Cl", -1, 1e-9)])


@fuzz("solve_equilibrium (arguments)", DEFAULT // 2)
@given(model=mostly(st.just(GOOD_MODEL), st.sampled_from([None, "model", 1.0])),
       bath=mostly(st.sampled_from(BATHS[:2] + [Bath({"K": 1.0, "Cl": 1.0})]),
                   st.sampled_from([None, {"Na": 1.0, "Cl": 1.0}, "bath"])),
       kin=mostly(st.sampled_from(["3d", "plane_strain", "axisymmetric", "confined1d"]),
                  st.sampled_from(["cylinder", None, 3, "3D"])),
       kw=mostly(st.one_of(st.just({}), st.fixed_dictionaries({"lambda_f": log_uniform(0.5,
                                                                                    5.0)})),
                 st.one_of(st.fixed_dictionaries({"lambda_f": WEIRD}),
                           st.just({"width": 1.0}))),
       J_max=mostly(st.just(1e7), WEIRD))
@example(model=GOOD_MODEL, bath=BATHS[0], kin="confined1d", kw={"lambda_f": "2"},
         J_max=1e7)                                     # was a numpy TypeError (isfinite)
@example(model=GOOD_MODEL, bath=BATHS[0], kin="3d", kw={"lambda_f": 2.0},
         J_max=1e7)                                     # was "Solid3D() takes no arguments"
@example(model=GOOD_MODEL, bath=BATHS[0], kin="3d", kw={}, J_max=math.nan)   # FloatingPointError
def test_solve_equilibrium_arguments(model, bath, kin, kw, J_max):
    eq, err = attempt("solve_equilibrium (arguments)",
                      lambda: solve_equilibrium(model, bath, kin, J_max=J_max, **kw))
    v = []
    if not isinstance(model, Model):
        v.append(("model", r"must be a Model"))
    if not isinstance(bath, Bath):
        v.append(("bath", r"must be a Bath"))
    elif "K" in bath.solutes:
        v.append(("bath has unknown species ['K']", r"mobile species are"))
    if not (isinstance(kin, str) and kin in ("3d", "plane_strain", "axisymmetric",
                                             "confined1d")):
        v.append(("kinematics", r"one of"))
    elif kw and (kin != "confined1d" or set(kw) != {"lambda_f"}):
        v.append((f"kinematics '{kin}' takes no", r"lambda_f|takes no"))
    elif kw and not (finite(kw["lambda_f"]) and kw["lambda_f"] > 0):
        v.append(("lambda_f (lateral stretch)", POSITIVE))
    if not (finite(J_max) and J_max > 1):
        v.append(("J_max", r"finite number|> 1"))
    ref = None
    if not v:           # valid arguments: compare with the solve at the default J_max
        try:
            ref = solve_equilibrium(model, bath, kin, **kw)
        except ValueError as e:     # none there (lambda_f ~ 3000) or an overflow
            assert re.search(r"no homogeneous equilibrium|equations overflow", str(e))
            if err is not None:
                return assert_names(err, [("no homogeneous equilibrium", r"J in \(1, "),
                                          ("equations overflow", r"float range")])
        else:
            if ref.J >= J_max:
                v.append(("no homogeneous equilibrium", r"J in \(1, "))
            if kin == "confined1d" and J_max / kw.get("lambda_f", 2.0) ** 2 > 1e150:
                v.append(("equations overflow", r"float range"))    # λz² > 1e300
    if err is not None:
        return assert_names(err, v)
    assert not v, f"solve_equilibrium accepted {v}"
    if ref is not None:
        assert eq.J == pytest.approx(ref.J, rel=1e-12)
    assert math.isfinite(eq.J) and 1 < eq.J < J_max


# -------------------------------------------------------------------------------- --set
SCENES = {n: scenes.get(n) for n in scenes.names()}


def setting_values(s):
    """Command-line text for a setting ``s``: in range, out of range, garbage."""
    kind = type(s.default)
    good = []
    if kind is bool:
        good = [st.sampled_from(["1", "true", "yes", "on", "0", "false", "no", "off", "TRUE",
                                 "Off"])]
    elif s.choices:
        good = [st.sampled_from(list(s.choices))]
    elif kind is int:
        good = [st.integers(s.low, s.high).map(str)]
    elif kind is float:
        good = [st.floats(s.low, s.high).map(repr),
                log_uniform(max(s.low, 1e-300), s.high).map(lambda x: f"{x:.6g}")
                if s.high > 0 else st.floats(s.low, s.high).map(str)]
    garbage = st.one_of(
        st.sampled_from(["", "nan", "inf", "-inf", "1e999", "-0", "1e-400", "0x10", "1_0",
                         " 12 ", "1,5", "1.5", "1e3", "true", "none", "None", "[]", "٣",
                         "9" * 5000]),
        st.floats().map(repr), st.integers(-10 ** 6, 10 ** 6).map(str), text(8))
    return mostly(st.one_of(*good), garbage) if good else garbage


@st.composite
def set_items(draw, scene):
    """A list of ``--set`` items for ``scene``: valid keys with any value, unknown keys,
    malformed items."""
    keys = sorted(scene.settings)
    out = []
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.integers(0, 9))
        if kind < 7:
            k = draw(st.sampled_from(keys))
            out.append(f"{draw(st.sampled_from(['', ' ']))}{k}="
                       f"{draw(setting_values(scene.settings[k]))}")
        elif kind == 7:
            out.append(f"{draw(text(6))}={draw(text(4))}")
        else:
            out.append(draw(st.one_of(text(8), st.sampled_from(
                ["=", "==", "c_ion", "c_ion==1", "=1", "preset=fast"]))))
    return out


def expected_set(scene, items):
    """The settings (key -> text) of ``items`` by the documented rules, or the violations
    [(name, range)] that must be reported."""
    parsed = {}
    for item in items:
        if "=" not in item:
            return [("--set expects key=value", r"key=value")]
        k, text = (t.strip() for t in item.split("=", 1))
        parsed[k] = text
    v = []
    for k, text in parsed.items():
        if k not in scene.settings:
            v.append((f"has no setting {k!r}", r"its settings are"))
            continue
        if not text_ok(scene.settings[k], text):
            v.append((f"setting {k}", allowed_regex(scene.settings[k])))
    return v or parsed


def text_ok(s, text):
    """Whether ``text`` is a valid value of setting ``s``: of its type, in its range/choices."""
    value = parse_text(s, text)
    if value is None:
        return False
    if s.choices:
        return value in s.choices
    return type(value) is bool or type(value) is str or s.low <= value <= s.high


def parse_text(s, text):
    """A setting's value from text as 'ngsgel list' documents it (None: not of its type)."""
    kind = type(s.default)
    low = text.lower()
    if kind is bool:
        return {"1": True, "true": True, "yes": True, "on": True, "0": False, "false": False,
                "no": False, "off": False}.get(low)
    try:
        return kind(text)
    except ValueError:
        return None


def allowed_regex(s):
    if s.choices:
        return re.escape(f"one of {list(s.choices)}")
    if type(s.default) is bool:
        return r"true or false"
    if type(s.default) in (int, float):
        return re.escape(f"[{s.low}, {s.high}]")
    return r"string"


def check_settings(scene, params, parsed, preset):
    base = scene.resolve(preset)
    for k, s in scene.settings.items():
        value = params[k]
        assert type(value) is type(s.default), (k, value)
        if k in parsed:
            assert value == parse_text(s, parsed[k])
        else:
            assert value == base[k]
        if s.choices:
            assert value in s.choices
        elif type(value) in (int, float):
            assert s.low <= value <= s.high and math.isfinite(value)


@fuzz("--set (resolve)", DEFAULT)
@given(data=st.data())
def test_set_parsing(data):
    """``_parse_sets`` + ``Scene.resolve``, the path of ``ngsgel run SCENE --set k=v``."""
    name = data.draw(st.sampled_from(sorted(SCENES)))
    check_set(name, data.draw(set_items(SCENES[name])))


@pytest.mark.parametrize("name, items", [
    ("constrained", ["c_ion\nx=1"]),   # the unknown key's message ran over two lines
    ("axon", ["IS="]),                 # "setting IS must be float, got ''": no range
    ("constrained", ["n_cells=1e3"]),  # "must be int": no range
    ("beam", ["figures=maybe"]),       # "must be bool": not what it takes
])
def test_set_regressions(name, items):
    check_set(name, items)


def check_set(name, items):
    scene = SCENES[name]
    params, err = attempt("--set (resolve)",
                          lambda: scene.resolve(None, cli._parse_sets(items)))
    expected = expected_set(scene, items)
    if err is not None:
        assert "\n" not in str(err)
        return assert_names(err, expected if isinstance(expected, list) else [])
    assert isinstance(expected, dict), f"accepted {expected}: {items}"
    check_settings(scene, params, expected, scene.default_preset)


TYPED = st.one_of(WEIRD, st.floats(-10, 1e4), st.integers(-5, 200), st.booleans(),
                  st.sampled_from(["reuse", "1d", "current", "film", "2d"]))


def typed_values(s):
    """Typed values a script may pass for setting ``s``: of its type (or a compatible one:
    numpy scalars, an integral float for an int) and in range, else anything (TYPED)."""
    kind = type(s.default)
    if s.choices:
        good = st.sampled_from(list(s.choices))
    elif kind is bool:
        good = st.sampled_from([True, False, np.bool_(False)])
    elif kind is int:
        good = st.integers(s.low, s.high).flatmap(
            lambda i: st.sampled_from([i, float(i), np.int64(i)]))
    else:
        good = st.one_of(st.floats(s.low, s.high), st.floats(s.low, s.high).map(np.float64))
    return mostly(good, TYPED)


@fuzz("resolve (typed values)", DEFAULT)
@given(name=st.sampled_from(sorted(SCENES)), preset=mostly(st.sampled_from(
    [None, "fast", "paper", "fine"]), st.sampled_from(["huge", "", ["fast"], 1, {}])),
    data=st.data())
def test_resolve_typed(name, preset, data):
    """``Scene.resolve`` with typed values (scripts, run.json of --resume): the setting's
    type (an int where an int is due, a float for a float, True/False), range and choices."""
    scene = SCENES[name]
    keys = sorted(scene.settings)
    over = {}
    for _ in range(data.draw(st.integers(0, 3))):
        k = data.draw(mostly(st.sampled_from(keys), text(3)))
        over[k] = data.draw(typed_values(scene.settings[k]) if k in scene.settings else TYPED)
    check_typed(name, preset, over)


@pytest.mark.parametrize("name, preset, over", [
    ("constrained", ["fast"], {}),          # was TypeError: unhashable type 'list'
    ("constrained", "", {}),                # was run as the default preset
    ("constrained", 0, {}),                 # was run as the default preset
    ("constrained", None, {"n_cells": 2.5}),    # was accepted: 2.5 cells
    ("constrained", None, {"c_ion": None}),     # was accepted: None mM
    ("constrained", None, {"figures": 0}),      # was accepted: 0 for True/False
    ("constrained", None, {"c_ion": 10 ** 400}),    # beyond float range
    ("constrained", None, {"n_cells": 12.0, "c_ion": 100, "figures": np.bool_(False)}),
])
def test_resolve_regressions(name, preset, over):
    check_typed(name, preset, over)


def check_typed(name, preset, over):
    scene = SCENES[name]
    params, err = attempt("resolve (typed values)", lambda: scene.resolve(preset, over))
    v = []
    if not (preset is None or preset in tuple(scene.presets)):
        v.append(("preset", r"one of"))
    for k, value in over.items():
        if k not in scene.settings:
            v.append((f"has no setting {k!r}", r"its settings are"))
            continue
        s = scene.settings[k]
        if not (text_ok(s, value) if isinstance(value, str) else typed_ok(s, value)):
            v.append((f"setting {k}", allowed_regex(s)))
    if err is not None:
        return assert_names(err, v)
    assert not v, f"resolve accepted {v}: {over}"
    for k, s in scene.settings.items():
        assert type(params[k]) is type(s.default), (k, params[k])
        if k in over:
            assert params[k] == (parse_text(s, over[k]) if isinstance(over[k], str)
                                 else type(s.default)(over[k]))


def typed_ok(s, value):
    kind = type(s.default)
    if kind is bool:
        return isinstance(value, (bool, np.bool_))
    if kind is str:
        return isinstance(value, str) and (not s.choices or value in s.choices)
    if kind is int:
        if not (integer(value) or finite(value) and float(value).is_integer()):
            return False
    elif not finite(value):
        return False
    return s.low <= value <= s.high


# --------------------------------------------------------------------------- the CLI itself
def run_cli(argv):
    """``ngsgel ARGV`` in this process: (exit code, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except SystemExit as e:            # argparse's own usage errors
            code = e.code
    return code, err.getvalue()


def fake_run(self, params, out, **kw):
    return {}


@fuzz("ngsgel run --set", DEFAULT // 2)
@given(data=st.data())
def test_cli_run_set(data, tmp_path_factory):
    """``ngsgel run SCENE [--preset P] --set k=v ...`` with the scene's run replaced by a stub
    (the settings are what is under test): exit 0 and run.json holding the resolved
    settings, or exit 2 and one line naming the key."""
    name = data.draw(mostly(st.sampled_from(sorted(SCENES)), st.sampled_from(["nosuch", ""])))
    scene = SCENES.get(name)
    items = data.draw(set_items(scene)) if scene else []
    preset = data.draw(st.one_of(st.none(), st.sampled_from(["fast", "paper", "huge"])))
    out = str(tmp_path_factory.mktemp("run"))
    argv = ["run", name, "--out", out, "--quiet", "--no-vtk"] + \
        (["--preset", preset] if preset else []) + [f"--set={i}" for i in items]
    COUNTS["ngsgel run --set"]["tried"] += 1
    with warnings.catch_warnings(), \
            mock.patch.object(type(scene or SCENES["constrained"]), "run", fake_run):
        warnings.simplefilter("error")
        code, stderr = run_cli(argv)
    expected = expected_set(scene, items) if scene else [("unknown scene", r"scenes are")]
    if scene and preset not in (None, *scene.presets):
        expected = [("preset must be one of", r"one of")] + (
            expected if isinstance(expected, list) else [])
    if code == 2:
        COUNTS["ngsgel run --set"]["rejected"] += 1
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("ngsgel run: error: "), stderr
        return assert_names(lines[0], expected if isinstance(expected, list) else [])
    assert code == 0, stderr
    COUNTS["ngsgel run --set"]["accepted"] += 1
    assert isinstance(expected, dict), f"accepted {expected}: {items}"
    with open(os.path.join(out, "run.json")) as f:
        saved = json.load(f)
    assert saved["scene"] == name and saved["preset"] == (preset or scene.default_preset)
    check_settings(scene, saved["settings"], expected, saved["preset"])


GEL_TEXT = st.one_of(st.floats().map(repr), st.sampled_from(
    ["1", "-1", "1.0", "-1.0", "1.5", "inf", "nan", "1e400", "abc", "", "0", "4.5"]))


@st.composite
def pair_text(draw, keys, values):
    items = []
    for _ in range(draw(st.integers(0, 4))):
        if draw(st.integers(0, 9)) == 0:
            items.append(draw(st.sampled_from(["", "x", "=", "==1", "a=b=c"])))
        else:
            items.append(f"{draw(keys)}={draw(values)}")
    return ",".join(items)


def _gel_expect(gel_kw_text):
    """Gel fields of a --gel text by the documented rules, or violations."""
    fields = ("N_Omega", "chi", "C_f_mM", "z_f", "D1", "Omega", "T", "ionizable_mM", "pKa")
    kw = {}
    for item in filter(None, (t.strip() for t in gel_kw_text.split(","))):
        if "=" not in item:
            return [("--gel expects NAME=VALUE", r"NAME=VALUE")]
        k, text = (t.strip() for t in item.split("=", 1))
        try:
            kw[k] = float(text)
        except ValueError:
            return [(f"--gel: {k} must be a number", r"number")]
    bad = sorted(set(kw) - set(fields))
    if bad:
        return [("--gel: unknown gel constant(s)", r"they are")]
    if "z_f" in kw and kw["z_f"].is_integer():
        kw["z_f"] = int(kw["z_f"])
    base = {"N_Omega": 1.75e25 * 1e-28, "chi": 0.206, "C_f_mM": 9.67e26 / AVOGADRO, "z_f": 1,
            "D1": 4.69e-8}
    return gel_violations({**base, **kw}) or {**base, **kw}


@fuzz("ngsgel equilibrium --gel/--bath/--ph", DEFAULT // 4)
@given(gel=st.one_of(st.none(), pair_text(st.sampled_from(
    ["N_Omega", "chi", "C_f_mM", "z_f", "pKa", "ionizable_mM", "colour"]), GEL_TEXT)),
    bath=st.one_of(neutral_baths(1e-3, 1000.0, impermeable=False, neutral=False).map(
        lambda b: ",".join(f"{k}={v!r}" for k, v in b[0].items())),
        pair_text(st.sampled_from(["Na", "Cl", "Ca", "Xy", "H", "OH"]), GEL_TEXT).filter(
            bool)),                 # (an empty --bath is the Fig. 5 curve: not this path)
    ph=st.one_of(st.none(), st.sampled_from(["2:12:3", "1:2", "a:b:c", "3:4:0", "3:4:-1",
                                             "3:4:1.5", "3:4:inf", "-1:5:2", "3:4:1", "::"])))
@example(gel="z_f=inf", bath="Na=1,Cl=1", ph=None)       # was OverflowError
@example(gel="z_f=1.5", bath="Na=1,Cl=1", ph=None)       # was run as z_f = 1
@example(gel=None, bath="Na=1e300,Cl=1e300", ph=None)    # was FloatingPointError
@example(gel=None, bath="", ph="3:4:0")                  # was IndexError
@example(gel=None, bath="", ph="1:2")                    # was "not enough values to unpack"
def test_cli_equilibrium(gel, bath, ph, tmp_path_factory):
    """``ngsgel equilibrium --gel ... --bath ... | --ph LO:HI:N``: exit 0 and the file with
    a finite J > 1, or exit 2 and one line naming the parameter."""
    out = str(tmp_path_factory.mktemp("eq"))
    argv = ["equilibrium", "--out", out, "--quiet"] + ([f"--gel={gel}"] if gel else []) + \
        ([f"--ph={ph}"] if ph else [f"--bath={bath}"])
    entry = "ngsgel equilibrium --gel/--bath/--ph"
    COUNTS[entry]["tried"] += 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code, stderr = run_cli(argv)
    if code == 2:
        COUNTS[entry]["rejected"] += 1
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("ngsgel equilibrium: error: "), stderr
        expected = _gel_expect(gel or "")
        v = expected if isinstance(expected, list) else []
        v += [("--bath", r"NAME=VALUE|number"), ("equilibrium equations overflow", r"float"), ("bath", r"."), ("species", r"."),
              ("counter-ion", r"sign"), ("both signs", r"both signs"), ("--ph", r"LO:HI:N"),
              ("pH of the bath", r"\[0, 14\]"), ("no homogeneous equilibrium", r"J in"),
              ("valence", r"."), ("pKa", r".")]
        return assert_names(lines[0], v)
    assert code == 0, stderr
    COUNTS[entry]["accepted"] += 1
    assert isinstance(_gel_expect(gel or ""), dict), f"accepted --gel {gel}"
    if ph:
        import csv
        rows = list(csv.DictReader(open(os.path.join(out, "equilibrium_ph.csv"))))
        Js = [float(r["J"]) for r in rows]
        assert len(Js) == int(float(ph.split(":")[2])) >= 1
    else:
        Js = [json.load(open(os.path.join(out, "equilibrium.json")))["J"]]
    assert all(math.isfinite(J) and J > 1 for J in Js)


FIT_TEXT = {"N_Omega": ["1e-3", "0.01", "2e-4"], "chi": ["0.3", "-0.5", "1"],
            "C_f_mM": ["0", "100", "2e3"], "z_f": ["1", "-1", "-1.0"], "Omega": ["1e-28", "3e-29"],
            "T": ["300", "310.5"]}


@fuzz("fit equilibrium --set", DEFAULT)
@given(sets=st.fixed_dictionaries({}, optional={
    k: mostly(st.sampled_from(FIT_TEXT.get(k, ["1"])), GEL_TEXT)
    for k in list(GEL_FIELDS) + ["D1", "pKa", "x"]}))
@example(sets={"z_f": "1.0"})               # was "z_f must be a number, got '1.0'"
def test_fit_gel_sets(sets):
    """``ngsgel fit equilibrium --set`` gel constants (parse_gel_sets, then make_gel)."""
    gel, err = attempt("fit equilibrium --set", lambda: make_gel(parse_gel_sets(sets)))
    v = []
    kw = {}
    for k, text in sets.items():
        if k not in GEL_FIELDS:
            v.append((f"unknown gel parameter '{k}'", r"allowed"))
            continue
        try:
            x = float(text)
        except ValueError:
            v.append((f"--set {k} must be a number", r"number"))
            continue
        kw[k] = int(x) if k == "z_f" and x.is_integer() else x
    if not v:
        base = {"N_Omega": 1.75e-3, "chi": 0.206, "C_f_mM": 9.67e26 / AVOGADRO, "z_f": 1}
        v = gel_violations({**base, **kw})
    if err is not None:
        return assert_names(err, v)
    assert not v, f"accepted {v}: {sets}"
    for k, x in kw.items():
        assert getattr(gel, k) == x


# --------------------------------------------------------------------------------- report
def test_fuzz_report():
    """The table of benchmarks/stress.md: every entry point tried its planned number of
    inputs (tracebacks are failures of the tests above: 0 if they passed)."""
    ran = {k: v for k, v in COUNTS.items() if v["tried"]}
    lines = ["| entry point | inputs tried | accepted | rejected (clear error) | tracebacks "
             "| seconds |", "|---|---:|---:|---:|---:|---:|"]
    for k, v in ran.items():
        lines.append(f"| `{k}` | {v['tried']} | {v['accepted']} | {v['rejected']} | 0 | "
                     f"{v['seconds']:.1f} |")
    total = {f: sum(v[f] for v in ran.values()) for f in ("tried", "accepted", "rejected",
                                                          "seconds")}
    lines.append(f"| all | {total['tried']} | {total['accepted']} | {total['rejected']} | 0 "
                 f"| {total['seconds']:.1f} |")
    print("\n" + "\n".join(lines))
    for k, v in ran.items():
        assert v["tried"] >= PLANNED.get(k, 0), (k, v["tried"], PLANNED.get(k))
        assert v["accepted"] + v["rejected"] == v["tried"]
