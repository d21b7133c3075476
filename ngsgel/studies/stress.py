"""Numerical stability stress suite (issue 9): ``ngsgel stress [--out DIR] [--quick]``.

A sparse design around the Table 1 gel on the 1D confined scene (one factor at a time:
salt 1 mM – 1 M, d = D_ion/D1 1e-4 – 1, bath jump ratio 0.1× – 10×, χ 0 – 0.6, NΩ 1e-4 – 0.1,
first step 1e-8 – 1 in L0²/D1; plus corners that combine the hard ends) and a few points of
the axisymmetric cylinder on a very coarse section. Every case runs long enough to
equilibrate and records: outcome, message, steps, rejections, Newton iterations, the
conservation error max_k max_t |amount_k − amount_k(0) − inflow_k| / max |amount_k|, the
largest rise of the grand potential within a constant bath (relative to max |G|), the distance
of the final state from ``solve_equilibrium`` (volume ratio relative, μ in kT) and non-finite
values.

``ngsgel stress --sample N --seed S`` (issue 23) runs instead a Latin hypercube over those
factors and the fixed charge, the mesh, the kinematics (1D confined, radial, spherical, long
cylinder, plane strain, axisymmetric, 3D), the ions (NaCl, Na2SO4, CaCl2, weak acid groups)
and the mobility law (:func:`sample`); ``--case I`` one case of it, ``--report`` the summary
of a stopped study from its stress.csv.

Outcomes: ``ok`` (finished; equilibrium to 1e-4, conservation to 1e-8, G never rises beyond
1e-10 max |G|), ``error`` (stopped with an error message naming the cause), ``inaccurate``
(finished, a check failed), ``nan`` (a non-finite value was recorded), ``timeout`` (the
case's wall-time cap, not a solver verdict), ``unstable`` (an error whose state the stability
check finds mechanically unstable: the physics has no smooth path on, not a solver failure).
"""
import csv
import dataclasses
import math
import os
import time

import numpy as np

EQ_TOL, CONS_TOL, DISS_TOL = 1e-4, 1e-8, 1e-10
BASE = {"c_ion": 200.0, "d": 1e-2, "ratio": 3.0, "chi": None, "N_Omega": None, "dt0": 1e-8}
LEVELS = {"c_ion": [1.0, 10.0, 100.0, 1000.0], "d": [1e-4, 1e-3, 0.1, 1.0],
          "ratio": [0.1, 0.3, 1.0, 10.0], "chi": [0.0, 0.3, 0.5, 0.6],
          "N_Omega": [1e-4, 1e-3, 1e-2, 0.1], "dt0": [1e-6, 1e-3, 1e-1, 1.0]}
CORNERS = [dict(c_ion=1.0, d=1e-4, ratio=10.0), dict(c_ion=1000.0, d=1.0, ratio=0.1),
           dict(c_ion=1.0, ratio=0.1, chi=0.6), dict(c_ion=1.0, N_Omega=1e-4, ratio=10.0),
           dict(c_ion=1000.0, chi=0.6, N_Omega=0.1, ratio=10.0),
           dict(c_ion=1.0, ratio=10.0, dt0=1.0), dict(c_ion=1000.0, ratio=0.1, d=1e-4, dt0=1.0)]
# the cylinder on a very coarse section (tests/test_cylinder.py), one long bath each way
CYL_COARSE = {"maxh": 1.2, "boundary_maxh": 0.6, "layers": 3, "layer0": 0.004,
              "layer_growth": 4.0, "cycles": 1, "hours_high": 20000.0, "hours_low": 20000.0}
CYL_CASES = [dict(), dict(c_low=50.0, c_high=500.0), dict(c_low=1.0, c_high=10.0),
             dict(D_ion=5e-12), dict(dt0_s=1e3),
             # the 10x jump on the scene's default mesh (why: benchmarks/stress.md)
             dict(c_low=50.0, c_high=500.0, maxh=0.8, boundary_maxh=0.25, layers=8,
                  layer_growth=2.0)]
# 3D points: the confined column as hexahedra (the 1D nodes extruded, roller side walls),
# the base case and the two hardest 1D corners
CASES_3D = [dict(), CORNERS[0], CORNERS[6]]
# the paper's whole chemistry (issue 21) on the same 1D confined column: weak acid and base
# groups across pH jumps (with OH⁻ tied to H⁺), divalent and trivalent ions
CHEM_CASES = {
    "pH 3->7": dict(groups="acid", before=(3.0, 100.0), after=(7.0, 100.0)),
    "pH 7->3": dict(groups="acid", before=(7.0, 100.0), after=(3.0, 100.0)),
    "pH 2->12 OH": dict(groups="acid", before=(2.0, 10.0), after=(12.0, 10.0), oh=True),
    "pH 12->2 OH": dict(groups="acid", before=(12.0, 10.0), after=(2.0, 10.0), oh=True),
    "base pH 9->5": dict(groups="base", before=(9.0, 100.0), after=(5.0, 100.0), oh=True),
    "Ca 0->5 mM": dict(ions="Ca"),
    "Na2SO4 10->100": dict(ions="SO4"),
    "La 0->1 mM": dict(ions="La"),
}
QUICK = ["base", "c_ion=1", "d=0.0001", "ratio=10", "chi=0.6", "N_Omega=0.1", "dt0=1",
         "corner 1", "3d base", "cylinder base", "chem Ca 0->5 mM"]
COLUMNS = ["case", "scene", "factor", "value", "outcome", "message", "t_reached", "steps",
           "rejected_error", "rejected_newton", "newton_iterations", "stabilized",
           "assembly", "conservation", "dissipation", "eq_volume", "eq_mu", "J_eq", "nonfinite",
           "wall_s"]
ONE_D = ("confined1d", "radial", "spherical", "long_cylinder")


def design(quick=False):
    """The cases: (name, scene, factor, value, overrides)."""
    cases = [("base", "constrained", "base", "", {})]
    for factor, levels in LEVELS.items():
        cases += [(f"{factor}={v:g}", "constrained", factor, f"{v:g}", {factor: v})
                  for v in levels]
    cases += [(f"corner {i + 1}", "constrained", "corner",
               " ".join(f"{k}={v:g}" for k, v in c.items()), c) for i, c in enumerate(CORNERS)]
    cases += [(f"3d {n}", "constrained3d", "3d", n, c)
              for n, c in zip(["base", "corner 1", "corner 7"], CASES_3D)]
    names = ["base", "ratio 10x", "low salt", "slow ions", "dt0 1e3 s",
             "ratio 10x default mesh"]
    cases += [(f"cylinder {n}", "cylinder", "cylinder", n,
               c) for n, c in zip(names, CYL_CASES)]
    cases += [(f"chem {n}", "chemistry", "chemistry", n, c) for n, c in CHEM_CASES.items()]
    if quick:
        cases = [c for c in cases if c[0] in QUICK]
    return cases


# ------------------------------------------------------------------ randomised sample (issue 23)
# continuous factors: name -> (low, high, log-uniform)
SAMPLE_FACTORS = {"c_ion": (1.0, 1000.0, True), "d": (1e-4, 1.0, True),
                  "ratio": (0.05, 20.0, True), "chi": (0.0, 0.6, False),
                  "N_Omega": (1e-4, 0.1, True), "C_f_mM": (0.0, 2000.0, False),
                  "dt0": (1e-8, 1.0, True), "resolution": (0.0, 1.0, False),
                  "pH": (3.0, 10.0, False)}
# discrete factors: each option takes an equal share of the hypercube's strata
SAMPLE_CHOICES = {"kinematics": ("confined1d", "radial", "spherical", "long_cylinder",
                                 "plane_strain", "axisymmetric", "3d"),
                  "ions": ("NaCl", "CaCl2", "Na2SO4", "weak acid"),
                  "mobility_law": ("current", "constant", "reference")}
SAMPLE_COLUMNS = list(SAMPLE_FACTORS) + list(SAMPLE_CHOICES)


def sample(n, seed):
    """``n`` cases of a Latin hypercube (scipy.stats.qmc, ``seed``) over
    :data:`SAMPLE_FACTORS` and :data:`SAMPLE_CHOICES`; values rounded to 4 digits (the
    case's row shows them exactly; pH acts on weak-acid cases only). Case i of (n, seed) is reproducible alone:
    ``ngsgel stress --sample n --seed seed --case i``."""
    from scipy.stats import qmc
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"--sample (number of cases) must be an integer >= 1, got {n!r}")
    names = list(SAMPLE_FACTORS) + list(SAMPLE_CHOICES)
    u = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
    cases = []
    for i, row in enumerate(u):
        q = {}
        for (k, (lo, hi, log)), x in zip(SAMPLE_FACTORS.items(), row):
            v = math.exp(math.log(lo) + x * math.log(hi / lo)) if log else lo + x * (hi - lo)
            q[k] = float(f"{v:.4g}")
        for (k, opts), x in zip(SAMPLE_CHOICES.items(), row[len(SAMPLE_FACTORS):]):
            q[k] = opts[min(int(x * len(opts)), len(opts) - 1)]
        label = " ".join(f"{k}={q[k]:g}" if isinstance(q[k], float) else f"{k}={q[k]}"
                         for k in names if k != "pH" or q["ions"] == "weak acid")
        cases.append((f"sample {i}", "sample", q["kinematics"], label, q))
    return cases


def _sample_problem(q):
    """(model, bath before, bath after) of a sample case: a gel of (NΩ, χ, fixed charge)
    with the case's ions (NaCl or Na2SO4 with a positive gel, CaCl2 with a negative one,
    weak acid groups of τ = C_f, pKa 4.5, with H⁺ and NaCl at the case's pH), the salt
    multiplied by ``ratio`` at t = 0, diffusivities d·D1 (H⁺ 0.2 D1), the case's mobility law."""
    from ..inputs import Gel, Species, Model, Bath, ph_bath, salt_bath, TABLE1_D1
    D1, d, c = TABLE1_D1, q["d"], q["c_ion"]
    net = dict(N_Omega=q["N_Omega"], chi=q["chi"], D1=D1)
    ions = q["ions"]
    if ions == "weak acid":
        gel = Gel(**net, z_f=-1, ionizable_mM=q["C_f_mM"], pKa=4.5)
        species = [Species("H", 1, 0.2 * D1), Species("Na", 1, d * D1),
                   Species("Cl", -1, d * D1)]
        baths = [ph_bath(q["pH"], s) for s in (c, q["ratio"] * c)]
    elif ions == "CaCl2":
        gel = Gel(**net, C_f_mM=q["C_f_mM"], z_f=-1)
        species = [Species("Ca", 2, d * D1), Species("Cl", -1, d * D1)]
        baths = [Bath({"Ca": s, "Cl": 2 * s}) for s in (c, q["ratio"] * c)]
    elif ions == "Na2SO4":
        gel = Gel(**net, C_f_mM=q["C_f_mM"], z_f=+1)
        species = [Species("Na", 1, d * D1), Species("SO4", -2, d * D1)]
        baths = [Bath({"Na": 2 * s, "SO4": s}) for s in (c, q["ratio"] * c)]
    else:
        gel = Gel(**net, C_f_mM=q["C_f_mM"], z_f=+1)
        species = [Species("Na", 1, d * D1), Species("Cl", -1, d * D1)]
        baths = [salt_bath(s) for s in (c, q["ratio"] * c)]
    return Model(gel, species, L0=1e-3, mobility_law=q["mobility_law"]), baths[0], baths[1]


def _sample_body(q):
    """(mesh, kinematics, boundary conditions, equilibrium kinematics) of a sample case, from
    its coarsest (``resolution`` 0) to the scenes' default meshes (1): the confined column
    (λf = 2) in 1D or as hexahedra with roller walls (λf = 2 keeps it laterally stretched:
    held at its dry width, a column swollen to J ≈ 3 wrinkles, the confined gel's surface
    instability), a free disk (radial, plane strain), a
    free sphere, a free long cylinder (axial stretch), or the quarter section [0, 1]² of a
    free long body (plane strain) or a short cylinder (axisymmetric) with symmetry rollers at
    X = 0 and Y = 0; cells graded toward the bath."""
    from .. import geometries as geo
    from ..kinematics import Confined1D
    kin, res = q["kinematics"], q["resolution"]
    n1 = int(round(10 + 50 * res))          # 1D and the column: 10 .. 60 cells
    if kin == "confined1d":
        return (geo.interval(1.0, n1, 100.0), Confined1D(2.0),
                {"bottom": "fix", "top": "permeable"}, Confined1D(2.0))
    if kin == "3d":         # 10 .. 30 cells: the constrained scene's fast mesh at most
        n3 = int(round(10 + 20 * res))
        mesh = geo.column_structured(0.25, geo.interval_nodes(1.0, n3, 100.0), 1)
        bcs = {"bottom": "fix_z", "top": "permeable", "back": "fix_x", "front": "fix_x",
               "left": "fix_y", "right": "fix_y"}
        return mesh, "3d", bcs, Confined1D(2.0)     # the walls hold the initial λf = 2
    if kin in ("radial", "spherical", "long_cylinder"):
        return (geo.interval(1.0, n1, 100.0), kin, {"bottom": "fix", "top": "permeable"}, kin)
    n2 = int(round(3 + 7 * res))            # 2D: 3 .. 10 cells a side
    mesh = geo.square_structured(n2, 20.0)
    return mesh, kin, {"left": "fix_x", "bottom": "fix_y", "right": "permeable",
                       "top": "permeable"}, kin


#: how a sample case's forms are compiled, by its kinematics: the 2D ones on compiled forms
#: (compile="real": ~1 min per model structure on its first case, kept; before the case's
#: wall cap starts, not after it): sample 128 (838 dofs) 2.2x faster (benchmarks/stress.md);
#: the others "auto" (1D cases take seconds; a 3D structure's first compile takes ~16 min,
#: longer than its cases)
SAMPLE_COMPILE = {"plane_strain": "real", "axisymmetric": "real"}


def _sample_run(q, cap):
    """A sample case to :func:`stationary` (:func:`_run_to_stationary`); the target: the
    final equilibrium (homogeneous in every body of :func:`_sample_body`). Time tolerance
    rtol 1e-4 (the scenes' own are 1e-4 – 1e-3; the checks do not depend on it); the forms
    compiled as :data:`SAMPLE_COMPILE` says."""
    model, before, after = _sample_problem(q)
    return _run_to_stationary(model, before, after, _sample_body(q), q["d"], q["dt0"], cap,
                              rtol=1e-4, compile=SAMPLE_COMPILE.get(q["kinematics"], "auto"))


# ----------------------------------------------------------------------------------------
def _control(cap):
    """The wall-time cap of a case; no signals, no checkpoints (nothing to resume)."""
    from ..simulation import RunControl
    return RunControl(max_wall=cap, handle_signals=False, checkpoint_every=0)


def _confined_model(q):
    """The Table 1 gel (χ, NΩ overridden where the case sets them) with NaCl of d·D1."""
    from ..inputs import Model, table1_gel, nacl, TABLE1_D1
    gel = table1_gel()
    gel = dataclasses.replace(gel, **{k: q[k] for k in ("chi", "N_Omega") if q[k] is not None})
    return Model(gel, nacl(q["d"] * TABLE1_D1, q["d"] * TABLE1_D1), L0=1e-3)


def _confined(case, cap, dim=1):
    """Table 1 gel between walls (λf = 2) on the constrained scene's fast mesh (30 cells
    graded 100) and time tolerances, Newton to 1e-9 (conservation to 1e-8 needs it), run to
    t = 1e8 L0²/D1 (many ion diffusion times even at d = 1e-4) or until :func:`stationary`.
    ``dim`` 3: the scene's structured column (0.25 × 0.25 × 1, one cell across, the 1D nodes
    along Z, roller side walls)."""
    from ..inputs import salt_bath
    q = dict(BASE, **case)
    return _column_run(_confined_model(q), salt_bath(q["c_ion"]),
                       salt_bath(q["ratio"] * q["c_ion"]), q["d"], q["dt0"], cap,
                       {"model": "1d" if dim == 1 else "3d", "mesh3d": "structured",
                        "width": 0.25, "n_lateral": 1})


def _column_run(model, before, after, d, dt0, cap, scene_settings=None):
    """A bath change on the constrained scene's column (λf = 2, its fast mesh), to
    :func:`stationary` after an ion diffusion time 1/d; the target: the final equilibrium."""
    from ..kinematics import Confined1D
    from ..scenes.constrained import SCENE
    p = SCENE.resolve("fast", {"lambda_f": 2.0, **(scene_settings or {})})
    mesh, fem_kin, bcs, _, _ = SCENE.mesh(p)
    return _run_to_stationary(model, before, after, (mesh, fem_kin, bcs,
                                                     Confined1D(p["lambda_f"])),
                              d, dt0, cap, rtol=1e-6)


def _run_to_stationary(model, before, after, body, d, dt0, cap, rtol, compile="auto"):
    """The bath ``before`` → ``after`` at t = 0 on ``body`` = (mesh, kinematics, boundary
    conditions, equilibrium kinematics), to :func:`stationary` after an ion diffusion time
    1/d (a wall cap of ``cap`` s), Newton to 1e-9 (conservation to 1e-8 needs it); the forms
    compiled as ``compile`` says (:class:`ngsgel.simulation.Simulation`); returns
    (sim, [(t, the final equilibrium)])."""
    from ..protocol import Protocol
    from ..simulation import Simulation
    from ..equilibrium import solve_equilibrium
    mesh, kin, bcs, eq_kin = body
    eq0, eq1 = solve_equilibrium(model, before, eq_kin), solve_equilibrium(model, after, eq_kin)
    u_inf = max(abs(a - b) for a, b in zip(eq1.stretches, eq0.stretches))
    sim = Simulation(mesh, model, kin, bcs, Protocol.step(before, after), rtol=rtol,
                     atol_u=3e-4 * u_inf if u_inf > 1e-12 else 1e-5, atol_mu=1e-2,
                     dt0=dt0, newton_tol=1e-9, equilibrium=eq_kin, name="stress",
                     compile=compile)
    sim.run(1e8, stop_when=lambda s: s.t > max(1.0, 1.0 / d) and stationary(s),
            control=_control(cap))
    return sim, [(sim.t, eq1)]


def _chemistry_problem(case):
    """(model, bath before, bath after, d) of a chemistry case: the Table 1 gel's network
    (NΩ, χ) with weak groups (τ = 500 mM, pKa 4.5 acid or 9 base) and H⁺, or strong groups
    with Ca²⁺, SO₄²⁻ or La³⁺; ions of d = 1e-2 (H⁺ 0.2, OH⁻ 0.1)."""
    from ..inputs import Gel, Species, Model, Bath, ph_bath, table1_gel, TABLE1_D1
    D1, d = TABLE1_D1, 1e-2
    net = table1_gel()
    if "groups" in case:
        acid = case["groups"] == "acid"
        gel = Gel(N_Omega=net.N_Omega, chi=net.chi, z_f=-1 if acid else +1, D1=D1,
                  ionizable_mM=500.0, pKa=4.5 if acid else 9.0)
        species = [Species("H", 1, 0.2 * D1), Species("Na", 1, d * D1),
                   Species("Cl", -1, d * D1)]
        oh = case.get("oh", False)
        if oh:
            species.append(Species("OH", -1, 0.1 * D1))
        baths = [ph_bath(*case[k], hydroxide=oh) for k in ("before", "after")]
        return Model(gel, species), baths[0], baths[1], d
    ion = case["ions"]
    if ion == "SO4":            # the Table 1 gel (positive) in Na2SO4
        species = [Species("Na", 1, d * D1), Species("SO4", -2, d * D1)]
        return (Model(table1_gel(), species), Bath({"Na": 20.0, "SO4": 10.0}),
                Bath({"Na": 200.0, "SO4": 100.0}), d)
    z = {"Ca": 2, "La": 3}[ion]
    c = {"Ca": 5.0, "La": 1.0}[ion]
    gel = Gel(N_Omega=net.N_Omega, chi=net.chi, C_f_mM=net.C_f_mM, z_f=-1, D1=D1)
    species = [Species("Na", 1, d * D1), Species(ion, z, d * D1), Species("Cl", -1, d * D1)]
    trace = 1e-4
    return (Model(gel, species), Bath({"Na": 50.0, ion: trace, "Cl": 50.0 + z * trace}),
            Bath({"Na": 50.0, ion: c, "Cl": 50.0 + z * c}), d)


def _chemistry(case, cap):
    """A chemistry case on the column of :func:`_confined`."""
    model, before, after, d = _chemistry_problem(case)
    return _column_run(model, before, after, d, 1e-8, cap)


def stationary(sim):
    """Stop once the state no longer changes: the volume moved less than 1e-7 of itself (at
    Δt ≫ the relaxation times its steps scatter by ~1e-8, the Newton tolerance's share) and
    the amount of every species less than 1e-5 of itself (its potential by ~1e-5 kT, a tenth
    of what the equilibrium check allows) over a
    step at least t/4 long, twice in a row, after
    one ion diffusion time over the dry length (t > max(1, 1/d): earlier, small steps change
    little; decided without the equilibrium solver, which then judges the final state). The
    amounts count: H⁺ bound to weak groups at high pH relaxes long after the volume has
    settled (its effective diffusivity is D_H over the groups' buffer capacity). Integrating
    on to t = 1e8 instead accumulates a conservation drift that grows with Δt
    (benchmarks/stress.md): the flux rows' round-off, ~ε |μ| Δt L/h² of the storage, passes
    1e-8 at Δt ~ 1e6 on the graded meshes."""
    rows = sim.rows
    if len(rows) < 4:
        return False
    tol = {k: 1e-5 for k in rows[-1] if k.startswith("amount_")}
    tol["volume"] = 1e-7
    return all(abs(rows[i][k] - rows[i - 1][k]) < eps * abs(rows[i][k]) and
               rows[i]["dt"] >= 0.25 * rows[i]["t"] for k, eps in tol.items() for i in (-1, -2))


def _cylinder(case, cap, out=None, control=None):
    """The cylinder case's run and its equilibrium targets (``out``, ``control``: a test's
    folder and run control instead of none and the wall-time cap)."""
    from ..scenes.cylinder import SCENE
    from ..inputs import salt_bath
    from ..equilibrium import solve_equilibrium
    p = SCENE.resolve("paper", dict(CYL_COARSE, **case))
    model = SCENE.model(p)
    # with the Fig. 6 snapshots: the steps land on their times, as in the scene's own runs
    sim = SCENE.simulate(p, "axisymmetric", out=out, control=control or _control(cap))
    t_jump = sim.protocol.jump_times[1]
    return sim, [(t_jump, solve_equilibrium(model, salt_bath(p["c_high"]))),
                 (sim.t, solve_equilibrium(model, salt_bath(p["c_low"])))]


def _conservation(cols, names):
    """max_k max_t |amount_k − amount_k(0) − inflow_k| / max |amount_k|."""
    cons = 0.0
    for k in names:
        a, q = cols[f"amount_{k}"], cols[f"inflow_{k}"]
        cons = max(cons, float(np.max(np.abs(a - a[0] - q)) / np.max(np.abs(a))))
    return cons


def _dissipation(t, G, changes):
    """Largest rise of G within one bath, relative to max |G|: the step from row i−1 to row i
    is within one bath unless a change of it (``Simulation.bath_changes``: a jump at s = e, a
    ramp from s to e) begins in [t_{i−1}, t_i) or goes on after t_{i−1}."""
    same = np.array([not any(t[i - 1] <= s < t[i] or (t[i - 1] < e and s < t[i])
                             for s, e in changes) for i in range(1, len(t))], bool)
    rise = np.diff(G)[same] if len(t) > 1 else np.zeros(0)
    return float(max(rise.max(initial=0.0), 0.0) / max(np.abs(G).max(), 1e-300))


def _mu_distance(sim):
    """Max-norm distance (kT) of every μ dof from the acting bath's value, the electric gauge
    direction removed."""
    f = sim.forms
    mu_bar = sim.bath_mu_at(sim.t)
    diff = f.gf.vec.CreateVector()
    d, x = diff.FV().NumPy(), f.gf.vec.FV().NumPy()
    d[:] = 0.0
    for k in range(f.n_mu):
        r = f.X.Range(1 + k)
        d[r.start:r.stop] = x[r.start:r.stop] - mu_bar[k]
    return float(max(f.block_norms(diff)[1:]))


def checks(sim, targets):
    """Conservation, dissipation, equilibrium and finiteness numbers of a run."""
    rows = sim.rows
    cols = {k: np.array([r[k] for r in rows], float) for k in rows[0]}
    nonfinite = int(sum(np.count_nonzero(~np.isfinite(v)) for v in cols.values()))
    cons = _conservation(cols, ["solvent"] + list(sim.model.names))
    t = cols["t"]
    diss = _dissipation(t, cols["grand_potential"], sim.bath_changes())
    dry = sim.dry_volume
    eq_vol, J_eq = 0.0, targets[-1][1].J
    for t_target, eq in targets:
        i = int(np.argmin(np.abs(t - t_target)))
        if abs(t[i] - t_target) > 1e-9 * max(1.0, t_target):
            return cons, diss, math.inf, math.inf, J_eq, nonfinite     # never got there
        eq_vol = max(eq_vol, abs(cols["volume"][i] / dry - eq.J) / eq.J)
    return cons, diss, eq_vol, _mu_distance(sim), J_eq, nonfinite


def _verdict(row, sim, targets):
    """Fill in the checks of a finished run; its outcome."""
    cons, diss, eq_vol, eq_mu, J_eq, nonfinite = checks(sim, targets)
    row.update(conservation=cons, dissipation=diss, eq_volume=eq_vol, eq_mu=eq_mu,
               J_eq=J_eq, nonfinite=nonfinite)
    bad = [n for n, v, tol in (("equilibrium (volume)", eq_vol, EQ_TOL),
                               ("equilibrium (mu)", eq_mu, EQ_TOL),
                               ("conservation", cons, CONS_TOL),
                               ("dissipation", diss, DISS_TOL)) if not v <= tol]
    st = sim.stats
    row.update(t_reached=sim.t, steps=st.accepted, rejected_error=st.rejected_error,
               rejected_newton=st.rejected_newton, newton_iterations=st.newton_iterations)
    if nonfinite:
        return "nan"
    if bad and all(b.startswith("equilibrium") for b in bad):
        found = _target_stability(sim, targets[-1][1])
        if found is not None and found[0] > 0:
            row["message"] = (f"the homogeneous equilibrium of the last bath (J = "
                              f"{targets[-1][1].J:.6g}) is MECHANICALLY UNSTABLE on this mesh: "
                              f"{found[0]} negative stiffness mode(s), {found[1]}; the run ends "
                              f"at a stationary state away from it (volume error {eq_vol:.3g})")
            return "unstable"
    if bad:
        row["message"] = "fails: " + ", ".join(bad)
        return "inaccurate"
    return "ok"


def _target_stability(sim, eq):
    """``GelForms.stability`` of the homogeneous equilibrium ``eq`` on the run's mesh, at a
    backward-Euler step of the run's last Δt (its state is overwritten: the run is over)."""
    from ..stepper import Step
    f, dt = sim.forms, sim.rows[-1]["dt"] or 1.0
    f.set_homogeneous(eq)
    step = Step.make(1, dt, dt)
    f.set_step(step.coefficients, step.extrapolation)
    f.begin_solve()
    return f.stability(f.gf.vec)


def run_case(case, cap=60.0):
    """One case -> a row of stress.csv."""
    from ..simulation import SimulationError, SimulationInterrupted
    name, scene, factor, value, overrides = case
    row = {"case": name, "scene": scene, "factor": factor, "value": value, "message": ""}
    if scene == "sample":
        row.update({k: overrides[k] for k in SAMPLE_COLUMNS
                    if k != "pH" or overrides["ions"] == "weak acid"})
    w0 = time.perf_counter()
    sim = summary = None
    try:
        if scene == "constrained3d":
            sim, targets = _confined(overrides, cap, dim=3)
        else:
            runner = {"constrained": _confined, "cylinder": _cylinder,
                      "chemistry": _chemistry, "sample": _sample_run}[scene]
            sim, targets = runner(overrides, cap)
        outcome = "finished"
        summary = sim.summary
    except SimulationInterrupted as err:
        outcome, row["message"], summary = "timeout", str(err), getattr(err, "summary", None)
    except (SimulationError, ValueError) as err:
        outcome, row["message"], summary = "error", str(err), getattr(err, "summary", None)
        if getattr(err, "unstable_modes", None):
            outcome = "unstable"
    # failed steps that the network's viscosity got past (Simulation._stabilize)
    row["stabilized"] = len((summary or {}).get("stabilizations") or [])
    row["assembly"] = (summary or {}).get("assembly", "")
    row["wall_s"] = time.perf_counter() - w0
    if outcome == "finished":
        outcome = _verdict(row, sim, targets)
    elif "NaN" in row["message"] or "nan" in row["message"].split():
        outcome = "nan"
    row["outcome"] = outcome
    return row


def _run_case(args):
    return run_case(*args)


def stress(out=None, quick=False, workers=1, cap=60.0, cap_cylinder=240.0, quiet=True,
           sample_n=None, seed=1, case=None):
    """Run the design (or ``sample_n`` cases of :func:`sample` with ``seed``; ``case``: only
    that one); write stress.csv, stress.png and stress_summary.json into ``out`` (a sample
    also stress_report.md). Caps: ``cap`` per 1D case, ``cap_cylinder`` per 2D/3D one."""
    if sample_n is not None:
        cases = sample(sample_n, seed)
        if case is not None:
            if not (isinstance(case, int) and 0 <= case < sample_n):
                raise ValueError(f"--case must be an integer in [0, {sample_n - 1}] (a case "
                                 f"of the sample), got {case!r}")
            cases = [cases[case]]
        jobs = [(c, cap if c[2] in ONE_D else cap_cylinder) for c in cases]
    else:
        cases = design(quick)
        jobs = [(c, cap if c[1] in ("constrained", "chemistry") else cap_cylinder)
                for c in cases]
    from ..parallel import is_root, map_runs
    t0 = time.perf_counter()
    partial = _RowWriter(out if is_root() else None, sample_n is not None)

    def tell(i, r):
        partial.write(r)
        if not quiet:
            print(f"{r['case']:>24}: {r['outcome']:<10} {r.get('steps', '')} steps, "
                  f"{r['wall_s']:.1f} s {r['message'][:100]}", flush=True)
    rows = map_runs(_run_case, jobs, workers, on_result=tell)   # processes, or the MPI ranks
    summary = summarize(rows, time.perf_counter() - t0)
    if sample_n is not None:
        summary.update(seed=seed, sample=sample_n, by_factor=by_factor(rows),
                       worst_cases=worst_cases(rows, sample_n, seed))
    if out and is_root():                            # under MPI, rank 0 writes the files
        write_outputs(rows, summary, out)
    return rows, summary


_NUMBERS = {"t_reached", "conservation", "dissipation", "eq_volume", "eq_mu", "J_eq",
            "wall_s"} | set(SAMPLE_FACTORS)
_INTEGERS = {"steps", "rejected_error", "rejected_newton", "newton_iterations", "nonfinite",
             "stabilized"}


def read_rows(out):
    """The rows of ``out``/stress.csv as :func:`run_case` made them (to 6 digits; a case that
    did not finish has no checks)."""
    path = os.path.join(out, "stress.csv")
    if not os.path.exists(path):
        raise ValueError(f"--report needs the stress.csv of a study in --out: {path} is missing")
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({k: (float(v) if k in _NUMBERS else int(v) if k in _INTEGERS else v)
                         for k, v in r.items() if v != "" or k == "message"})
    return rows


def report(out, sample_n=None, seed=1):
    """Rebuild stress_summary.json, the report and the heat map from ``out``/stress.csv (e.g.
    of a study stopped early: its rows are written as the cases finish); the wall time is
    the cases' sum. Returns (rows, summary)."""
    rows = read_rows(out)
    summary = summarize(rows, sum(r["wall_s"] for r in rows))
    if sample_n is not None:
        summary.update(seed=seed, sample=sample_n, by_factor=by_factor(rows),
                       worst_cases=worst_cases(rows, sample_n, seed))
    write_outputs(rows, summary, out)
    return rows, summary


class _RowWriter:
    """stress.csv written row by row as the cases finish, so that a study stopped early keeps
    every case done (the finished study rewrites it with the summary's files)."""

    def __init__(self, out, sampled):
        self.path, self.columns = None, _columns(sampled)
        if out:
            os.makedirs(out, exist_ok=True)
            self.path = os.path.join(out, "stress.csv")
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)

    def write(self, row):
        if self.path:
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=self.columns).writerow(_csv_row(row, self.columns))


def _columns(sampled):
    return COLUMNS + (SAMPLE_COLUMNS if sampled else [])


def _csv_row(r, columns):
    return {k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in columns}


def write_outputs(rows, summary, out):
    """stress.csv (a row per case, floats to 6 digits; a sample's factors too), stress.png,
    stress_summary.json; a sample's stress_report.md."""
    from ..observers import write_json
    os.makedirs(out, exist_ok=True)
    sampled = "by_factor" in summary
    writer = _RowWriter(out, sampled)
    for r in rows:
        writer.write(r)
    if sampled:
        plot_sample(rows, summary, os.path.join(out, "stress.png"))
        write_report(rows, summary, os.path.join(out, "stress_report.md"))
    else:
        plot(rows, os.path.join(out, "stress.png"))
    write_json(os.path.join(out, "stress_summary.json"), summary)


def summarize(rows, wall):
    counts = {}
    for r in rows:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    done = [r for r in rows if r["outcome"] in ("ok", "inaccurate")]
    worst = {}
    for k in ("conservation", "dissipation", "eq_volume", "eq_mu"):
        if done:
            r = max(done, key=lambda r: r[k])
            worst[k] = {"case": r["case"], "value": r[k]}
    slow = max(rows, key=lambda r: r["wall_s"])
    return {"cases": len(rows), "counts": counts, "wall_s": wall, "worst": worst,
            "stabilized": sum(1 for r in rows if r.get("stabilized")),
            # cases by the assembly that served them (SAMPLE_COMPILE; "": none built)
            "assembly": {a: sum(1 for r in rows if r.get("assembly", "") == a)
                         for a in sorted({r.get("assembly", "") for r in rows})},
            "slowest": {"case": slow["case"], "wall_s": slow["wall_s"]},
            "not_ok": [{"case": r["case"], "outcome": r["outcome"], "message": r["message"]}
                       for r in rows if r["outcome"] != "ok"]}


def _bins(factor):
    """Four equal bins of a continuous factor's range (in log where it is sampled so), or the
    options of a discrete one: [(label, test(value))]."""
    if factor in SAMPLE_CHOICES:
        return [(o, lambda v, o=o: v == o) for o in SAMPLE_CHOICES[factor]]
    lo, hi, log = SAMPLE_FACTORS[factor]
    f = (lambda v: math.log(v / lo) / math.log(hi / lo)) if log else \
        (lambda v: (v - lo) / (hi - lo))
    edges = [lo * (hi / lo) ** (i / 4) if log else lo + (hi - lo) * i / 4 for i in range(5)]
    return [(f"{edges[i]:.3g}-{edges[i + 1]:.3g}",
             lambda v, i=i: min(int(f(v) * 4), 3) == i) for i in range(4)]


def by_factor(rows):
    """{factor: [(bin label, {outcome: count})]} of the sample's rows (pH: weak-acid cases)."""
    out = {}
    for factor in list(SAMPLE_FACTORS) + list(SAMPLE_CHOICES):
        have = [r for r in rows if factor in r]      # pH: in weak-acid rows only
        out[factor] = []
        for label, test in _bins(factor):
            counts = {}
            for r in have:
                if test(r[factor]):
                    counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
            out[factor].append([label, counts])
    return out


def reproduce(case_name, n, seed):
    """The one-line command that runs one case of a sample alone."""
    return f"ngsgel stress --sample {n} --seed {seed} --case {case_name.split()[-1]}"


def worst_cases(rows, n, seed, k=3):
    """Every case not ok, and the ``k`` worst of each check among the others, each with
    the command that reproduces it."""
    listed = [dict(case=r["case"], why=r["outcome"], value=r["message"]) for r in rows
              if r["outcome"] != "ok"]
    done = [r for r in rows if r["outcome"] in ("ok", "inaccurate")]
    for key in ("conservation", "dissipation", "eq_volume", "eq_mu", "wall_s"):
        for r in sorted(done, key=lambda r: -r[key])[:k]:
            listed.append(dict(case=r["case"], why=key, value=r[key]))
    for w in listed:
        w["command"] = reproduce(w["case"], n, seed)
    return listed


def write_report(rows, summary, path):
    """stress_report.md of a sample: the counts, the outcomes per factor, the worst cases."""
    lines = [f"# Stress sample: {summary['cases']} cases, seed {summary['seed']}", "",
             "| outcome | cases |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in sorted(summary["counts"].items())]
    lines += ["", f"Cases whose stalled steps a network viscosity got past (`stabilized`): "
              f"{summary.get('stabilized', 0)}. Cases by assembly: " + ", ".join(
                  f"{a or 'none'} {n}" for a, n in summary.get("assembly", {}).items()) + "."]
    lines += ["", "| factor | bin | " + " | ".join(COLOURS) + " |",
              "|---|---|" + "---|" * len(COLOURS)]
    for factor, bins in summary["by_factor"].items():
        for label, counts in bins:
            lines.append(f"| {factor} | {label} | " + " | ".join(
                str(counts.get(o, 0)) for o in COLOURS) + " |")
    lines += ["", "| case | why | value | command |", "|---|---|---|---|"]
    for w in summary["worst_cases"]:
        v = f"{w['value']:.3g}" if isinstance(w["value"], float) else \
            str(w["value"]).replace("|", "/")[:160]
        lines.append(f"| {w['case']} | {w['why']} | {v} | `{w['command']}` |")
    from ..files import atomic_write
    atomic_write(path, "\n".join(lines) + "\n")


def plot_sample(rows, summary, path):
    """Heat map of the sample: one row per factor, one cell per bin, coloured by the share of
    cases that are ok (text: ok / cases)."""
    from ..plotting import plt
    from ..files import save_figure
    factors = summary["by_factor"]
    width = max(len(b) for b in factors.values())
    fig, ax = plt.subplots(figsize=(1.5 * width + 2.0, 0.5 * len(factors) + 1.4))
    cmap = plt.get_cmap("RdYlGn")
    for i, (factor, bins) in enumerate(factors.items()):
        for j, (label, counts) in enumerate(bins):
            n = sum(counts.values())
            ok = counts.get("ok", 0)
            ax.add_patch(plt.Rectangle((j, i), 0.96, 0.92,
                                       color=cmap(ok / n) if n else "#dddddd"))
            ax.text(j + 0.48, i + 0.46, f"{label}\n{ok}/{n}", ha="center", va="center",
                    fontsize=6)
    ax.set_xlim(0, width)
    ax.set_ylim(len(factors), 0)
    ax.set_yticks([i + 0.46 for i in range(len(factors))], list(factors))
    ax.set_xticks([])
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary["counts"].items()))
    ax.set_title(f"stress sample ({summary['cases']} cases, seed {summary['seed']}): "
                 f"ok / cases per factor bin ({counts})", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)
    plt.close(fig)


COLOURS = {"ok": "#4daf4a", "error": "#ff7f00", "inaccurate": "#e41a1c", "nan": "#000000",
           "timeout": "#984ea3", "unstable": "#377eb8"}


def plot(rows, path):
    """Outcome map: one row per factor, one cell per level (text: value and steps)."""
    from ..plotting import plt
    from ..files import save_figure
    from matplotlib.patches import Patch
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    width = max(sum(r["factor"] == f for r in rows) for f in factors)
    fig, ax = plt.subplots(figsize=(2.0 * width + 1.5, 0.62 * len(factors) + 1.2))
    for i, f in enumerate(factors):
        for j, r in enumerate(x for x in rows if x["factor"] == f):
            ax.add_patch(plt.Rectangle((j, i), 0.96, 0.92, color=COLOURS[r["outcome"]]))
            label = r["value"] or r["case"]
            steps = f"\n{r['steps']} steps" if "steps" in r else f"\n{r['outcome']}"
            ax.text(j + 0.48, i + 0.46, label.replace(" ", "\n", 2) + steps, ha="center",
                    va="center", fontsize=6, color="white")
    ax.set_xlim(0, width)
    ax.set_ylim(len(factors), 0)
    ax.set_yticks([i + 0.46 for i in range(len(factors))], factors)
    ax.set_xticks([])
    ax.legend(handles=[Patch(color=c, label=k) for k, c in COLOURS.items()], ncol=5,
              loc="upper center", bbox_to_anchor=(0.5, -0.02), fontsize=7, frameon=False)
    ax.set_title("stress suite: outcome per case (1D confined: one factor at a time around "
                 "Table 1, 200 mM, d = 1e-2, 3x)", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)
    plt.close(fig)
