"""Shared models for the foundation tests (THEORY.md §2–5, §8)."""
import atexit
import os
import shutil
import tempfile

import pytest

# An xdist worker runs beside the others on the same cores: like a worker of ngsgel.parallel,
# its NGSolve assembly stays on one thread (with TaskManager threads in each of two workers,
# the two 3D cylinder tests took 101 s side by side instead of 38 s). Subprocesses inherit it.
if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1:
    os.environ.setdefault("NGSGEL_SHARED_CORES", "1")

# compile="auto" (the default) takes the realcompiled forms where the user's cache marks
# them as compiled: the suite runs the same code on every machine, with a cache of its own
# (empty, and its marks never reach the user's). Subprocesses inherit it.
_CACHE = tempfile.mkdtemp(prefix="ngsgel-test-cache-")
os.environ["NGSGEL_CACHE_DIR"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)

from ngsgel import Gel, Model, Species, nacl, table1_gel


def axon_gel():
    """THEORY.md §8 axon: NΩ = 0.01, χ = 0.1, C_f = 200 mM nominal, z_f = −1."""
    return Gel(N_Omega=0.01, chi=0.1, C_f_mM=200.0, z_f=-1)


def axon_species():
    # distinct diffusivities so that d_m enters the kinetics tests non-trivially
    return (Species("Na", +1, 1e-10), Species("K", +1, 2e-10), Species("Cl", -1, 3e-10))


def make_model(kind, cross_diffusion=True):
    """Models used across the tests.

    table1   : Table-1 gel (z_f = +1) with Na+/Cl− (2 ions)
    axon     : axon gel (z_f = −1) with Na+, K+, Cl− (3 ions)
    neutral  : axon-like gel with Na+, Cl− and a neutral solute (z = 0)
    uncharged: C_f = 0 gel with Na+/Cl−
    """
    if kind == "table1":
        return Model(table1_gel(), nacl(), cross_diffusion=cross_diffusion)
    if kind == "axon":
        return Model(axon_gel(), axon_species(), cross_diffusion=cross_diffusion)
    if kind == "neutral":
        sp = (Species("Na", +1, 1e-10), Species("Cl", -1, 4e-10), Species("Glc", 0, 2e-10))
        return Model(Gel(N_Omega=0.02, chi=0.3, C_f_mM=500.0, z_f=-1), sp,
                     cross_diffusion=cross_diffusion)
    if kind == "uncharged":
        return Model(Gel(N_Omega=0.005, chi=0.45, C_f_mM=0.0, z_f=-1), nacl(),
                     cross_diffusion=cross_diffusion)
    raise KeyError(kind)


@pytest.fixture
def table1_model():
    return make_model("table1")


@pytest.fixture
def axon_model():
    return make_model("axon")


@pytest.fixture
def model_factory():
    """``model_factory(kind, cross_diffusion=True)``, see :func:`make_model`."""
    return make_model


def read_run(out):
    """(summary.json, {column: array} of series.csv, column order) of a run's folder."""
    import csv
    import json
    import numpy as np
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    series = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    with open(out / "summary.json") as f:
        return json.load(f), series, list(rows[0])


def column_simulation(out, **kw):
    """A cheap 1D run for tests of the machinery: the Table 1 gel laterally confined on 8
    cells, 50 → 60 mM NaCl at t = 0+, loose tolerances; ``kw`` go to ``Simulation``."""
    import ngsgel as g
    from ngsgel import geometries as geo
    from ngsgel.inputs import table1_model
    return g.Simulation(geo.interval(1.0, 8), table1_model(1e-2), "confined1d",
                        {"bottom": "fix", "top": "permeable"},
                        g.Protocol.step(g.salt_bath(50.0), g.salt_bath(60.0)),
                        out=str(out), **{"dt0": 1e-4, "rtol": 1e-2, **kw})
