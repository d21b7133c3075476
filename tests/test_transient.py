"""Transient solver, acceptance points of issue 3 (fast versions; benchmarks/transient_checks.py
runs the same checks at higher resolution and writes benchmarks/transient_checks.md).

1. a run started at equilibrium stays put;             5. measured orders in Δt and h;
2. conservation (permeable and closed box);            6. neutral gel vs linear analytics
3. the grand potential never increases;                   (Terzaghi column, free sphere);
4. the long-time limit is the equilibrium solver's;    7. no NaN; impossible steps fail clearly.

Tests marked ``xfail(strict=True)`` document defects of ngsgel found while writing these
checks (each reason names the cause; the report of the verification has the reproductions
and the proposed fixes).  The numbers are printed (``pytest -s``).
"""
import csv
import json
import math
import os

import numpy as np
import ngsolve as ng
import pytest

import ngsgel as g
from ngsgel.boundary import regex
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.geometries import interval, quarter_disk
from ngsgel.kinematics import Confined1D
from ngsgel.observers import Observer
from ngsgel.protocol import Protocol
from ngsgel.reference import analytic
from ngsgel.simulation import Simulation, SimulationError

D1 = 4.69e-8
LF = 2.0                     # lateral stretch of the confined column
BCS_1D = {"bottom": "fix", "top": "permeable"}
BCS_DISK = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}
CLOSED_1D = {"bottom": "fix"}
CLOSED_DISK = {"xsym": "fix_y", "ysym": "fix_x"}


# ---------------------------------------------------------------------------------------
# models and meshes
def ionic_model(d=0.01):
    """Table 1 gel with Na+/Cl−, D_ion = d·D1."""
    return g.Model(g.table1_gel(D1=D1), g.nacl(d * D1, d * D1))


def neutral_model():
    """A neutral gel (C_f = 0, no mobile solute): only the solvent moves."""
    return g.Model(g.Gel(N_Omega=0.01, chi=0.4, C_f_mM=0.0), [])


def neutral_baths(c_is):
    """Pure solvent, then an impermeable solute of c_is mM: only μ̄1 changes (by −Ω c)."""
    return g.Bath({}), g.Bath({}, {"IS": c_is})


def column(n=20, grading=100.0):
    return interval(1.0, n, grading)


def disk(maxh=0.3, boundary_maxh=0.15):
    return quarter_disk(1.0, maxh=maxh, boundary_maxh=boundary_maxh)


def u_top(sim):
    return sim.u(sim.mesh(1.0))


class Watch(Observer):
    """Calls ``fn(sim)`` on the state at the start of a run and after every accepted step."""

    def __init__(self, fn, key):
        self.fn, self.key = fn, key

    def start(self, sim, resumed=False):
        self.fn(sim)

    def accepted(self, sim):
        self.fn(sim)


def set_state(forms, vec):
    """Every state of ``forms`` (unknown, n, n−1, lagged mobilities) = ``vec``: the way to
    start a Simulation from a given (non-equilibrium) state."""
    for gf in (forms.gf, forms.gf_old, forms.gf_older, forms.gf_mob):
        gf.vec.data = vec


def assert_finite(sim):
    """Every recorded value of every column is finite (acceptance point 7)."""
    for row in sim.rows:
        for k, v in row.items():
            assert math.isfinite(v), f"{k} = {v} at t = {row['t']}"


# ---------------------------------------------------------------------------------------
# discrete balances evaluated with the FEM's own forms (so with its own quadrature)
def _rows(p, vec, c_old, c_older, beta_dt):
    """Residual of ``p.a`` (GelForms: the step form without the history load) at ``vec``
    with the step coefficients replaced (then restored)."""
    saved = (p.c_old.Get(), p.c_older.Get(), p.beta_dt.Get())
    p.c_old.Set(c_old)
    p.c_older.Set(c_older)
    p.beta_dt.Set(beta_dt)
    r = vec.CreateVector()
    p.a.Apply(p.relative_to_bath(vec), r)
    p.c_old.Set(saved[0])
    p.c_older.Set(saved[1])
    p.beta_dt.Set(saved[2])
    return r.FV().NumPy().copy()


def form_amounts(p, vec):
    """∫ C_k w dV in the quadrature of the weak form: with no history and no flux term the
    μ_k rows are −∫ C_k s_i w, and the P1 hat functions s_i sum to one."""
    r0 = _rows(p, vec, 0.0, 0.0, 0.0)
    return np.array([-r0[p.X.Range(1 + k).start:p.X.Range(1 + k).stop].sum()
                     for k in range(p.n_mu)])


def boundary_dofs(p):
    """Global indices of the permeable (Dirichlet) μ dofs of every species."""
    bits = p.M.GetDofs(p.mesh.Boundaries(regex(p.permeable)))
    local = np.array([i for i in range(p.M.ndof) if bits[i]], dtype=int)
    return [local + p.X.Range(1 + k).start for k in range(p.n_mu)]


def form_boundary_layer(p, vec):
    """∫ C_k φ w dV, φ = Σ of the hat functions of the permeable (Dirichlet) μ dofs."""
    r0 = _rows(p, vec, 0.0, 0.0, 0.0)
    return np.array([-r0[idx].sum() for idx in boundary_dofs(p)])


def form_flux_rate(p, vec):
    """Σ over the permeable dofs of the flux rows, −J_k·Grad s_i, in the form's quadrature."""
    r0 = _rows(p, vec, 0.0, 0.0, 0.0)
    r1 = _rows(p, vec, 0.0, 0.0, 1.0)
    return np.array([-(r1 - r0)[idx].sum() for idx in boundary_dofs(p)])


class DiscreteBalance(Observer):
    """Records, after every accepted step, the amounts and the cumulative inflow computed
    consistently with the discrete scheme: the inflow increment of a step is the reaction of
    the mass equations at the permeable dofs, −Σ_bnd R_i = Σ_bnd ∫(C − Ĉ) s_i + βΔt Σ_bnd F_i,
    i.e. the flux rows *plus* the change of the amount carried by the boundary hat functions.
    The flux part obeys the scheme's recursion Q ← c_old Q + c_older Q_prev + βΔt·rate, with
    the coefficients (c_old, c_older, βΔt) of the accepted step (the forms' parameters, as
    the step's last solve left them)."""
    key = "discrete_balance"

    def __init__(self, sim):
        self.p = p = sim.forms
        self.t = [0.0]
        self.A = [form_amounts(p, p.gf.vec)]
        self.B0 = form_boundary_layer(p, p.gf.vec)
        self.Qf = np.zeros(p.n_mu)
        self.Qf_prev = np.zeros(p.n_mu)
        self.Q = [np.zeros(p.n_mu)]
        sim.add_observer(self)

    def accepted(self, sim):
        p = self.p
        c_old, c_older, beta_dt = p.c_old.Get(), p.c_older.Get(), p.beta_dt.Get()
        rate = form_flux_rate(p, p.gf.vec)
        self.Qf, self.Qf_prev = c_old * self.Qf + c_older * self.Qf_prev + beta_dt * rate, \
            self.Qf
        self.t.append(sim.t)
        self.A.append(form_amounts(p, p.gf.vec))
        self.Q.append(self.Qf + form_boundary_layer(p, p.gf.vec) - self.B0)

    def errors(self):
        """Per species max_t |A − A0 − Q| relative to max_t |A − A0| and to A0."""
        A, Q = np.array(self.A), np.array(self.Q)
        dA = A - A[0]
        err = np.abs(dA - Q).max(axis=0)
        return err / np.abs(dA).max(axis=0), err / np.abs(A[0])


def conservation_from_columns(sim):
    """Per species max_t |amount − amount(0) − inflow| / max_t |amount − amount(0)|,
    from the Simulation's own columns."""
    out = {}
    for name in ["solvent"] + list(sim.model.names):
        dA = sim.series(f"amount_{name}") - sim.series(f"amount_{name}")[0]
        out[name] = float(np.abs(dA - sim.series(f"inflow_{name}")).max() / np.abs(dA).max())
    return out


# ---------------------------------------------------------------------------------------
# 1. a run that starts at equilibrium stays put
def _stay_put(case, t_end):
    model = ionic_model()
    bath = g.salt_bath(200)
    if case == "1d":
        mesh, kin, bcs = column(), Confined1D(LF), BCS_1D
    else:
        mesh, kin, bcs = disk(), "plane_strain", BCS_DISK
    sim = Simulation(mesh, model, kin, bcs, Protocol.step(bath, g.salt_bath(200)), dt0=1e-8)
    p = sim.forms
    x0 = p.gf.vec.CreateVector()
    x0.data = p.gf.vec
    mu_bar = sim.bath_mu_at(0.0)       # the bath after the change at t = 0
    dev = {"u": [], "mu_solvent": [], "mu_ions_gauge_free": [], "mu_ions_raw": []}

    def deviation(s):
        d = x0.CreateVector()
        d.data = p.gf.vec - x0
        v = p.gf.vec.FV().NumPy()
        norms = p.block_norms(d)
        dev["u"].append(norms[0])
        dev["mu_solvent"].append(norms[1])
        dev["mu_ions_gauge_free"].append(max(norms[2:1 + p.n_mu]))
        raw = 0.0
        for k in range(1, p.n_mu):
            r = p.X.Range(1 + k)
            raw = max(raw, float(np.abs(v[r.start:r.stop] - mu_bar[k]).max()))
        dev["mu_ions_raw"].append(raw)

    sim.add_observer(Watch(deviation, "deviation"))
    sim.run(t_end)
    assert_finite(sim)
    out = {k: max(v) for k, v in dev.items()}
    print(f"\nstay put {case} to t = {t_end:g}, {len(sim.rows) - 1} steps:",
          {k: f"{v:.2e}" for k, v in out.items()})
    return out, len(sim.rows) - 1


@pytest.mark.parametrize("case", ["1d", "plane_strain"])
def test_stays_put_moderate_times(case):
    """Up to t = 10 (≈ 20 steps, Δt from 1e-8 to ~1): u, μ1 and the physical (gauge-free)
    ion potentials stay at the initial state to 1e-10."""
    dev, steps = _stay_put(case, 10.0)
    assert steps >= 15
    assert dev["u"] < 1e-10
    assert dev["mu_solvent"] < 1e-10
    assert dev["mu_ions_gauge_free"] < 1e-10


@pytest.mark.parametrize("case", ["1d", "plane_strain"])
def test_stays_put_long_run(case):
    dev, steps = _stay_put(case, 1e6)
    assert steps >= 25
    assert dev["u"] < 1e-10
    assert dev["mu_solvent"] < 1e-10
    assert dev["mu_ions_gauge_free"] < 1e-10


@pytest.mark.xfail(strict=True, reason=(
    "electric gauge: at Δt ~ 1e-8 the direction μ_m += z_m δ (no concentration change) has "
    "stiffness ~Δt·d·C (singular value 3e-13), so Newton's first update turns the round-off "
    "residual (3e-18) into μ_Na, μ_Cl offsets of ~3e-6 (1D) / ~5e-7 (disk); they relax later"))
@pytest.mark.parametrize("case", ["1d", "plane_strain"])
def test_stays_put_raw_ion_potentials(case):
    dev, _ = _stay_put(case, 10.0)
    assert dev["mu_ions_raw"] < 1e-10


# ---------------------------------------------------------------------------------------
# 2. conservation
def _permeable_run(case, t_end):
    model = ionic_model()
    if case == "1d":
        sim = Simulation(column(), model, Confined1D(LF), BCS_1D,
                         Protocol.step(g.salt_bath(200), g.salt_bath(600)), dt0=1e-6)
    else:   # a moderate jump in 2D: 3x salt inverts elements with intorder 2 (see the end)
        sim = Simulation(disk(), model, case, BCS_DISK,
                         Protocol.step(g.salt_bath(200), g.salt_bath(250)), dt0=1e-6)
    bal = DiscreteBalance(sim)
    sim.run(t_end)
    assert_finite(sim)
    return sim, bal


@pytest.mark.parametrize("case,t_end", [("1d", 100.0), ("axisymmetric", 3.0)])
def test_conservation_discrete_balance(case, t_end):
    """The scheme conserves every species: amount(t) − amount(0) equals the time-integrated
    reaction at the permeable dofs to 1e-8 relative (measured ~1e-12), both evaluated with
    the weak form's own quadrature."""
    sim, bal = _permeable_run(case, t_end)
    rel_change, rel_amount = bal.errors()
    print(f"\nconservation {case}: rel. to max change {rel_change}, rel. to amount {rel_amount}")
    assert np.all(rel_change < 1e-8)


@pytest.mark.parametrize("case,t_end", [("1d", 100.0), ("axisymmetric", 3.0)])
def test_conservation_reported_columns(case, t_end):
    sim, _ = _permeable_run(case, t_end)
    err = conservation_from_columns(sim)
    print(f"\nconservation from series columns {case}: {err}")
    assert max(err.values()) < 1e-8


def _closed_box(case, model, baths, t_perm=1e-2, t_end=100.0):
    """Drive a closed box: run with a permeable face for t_perm, then hand the (non-uniform)
    state to a Simulation without permeable face. The API has no way to start from a given
    state, so the state vector is copied into the second one's forms (same mesh, same
    spaces; :func:`set_state`)."""
    if case == "1d":
        mesh, kin, bcs, closed = column(), Confined1D(LF), BCS_1D, CLOSED_1D
    else:
        mesh, kin, bcs, closed = disk(), case, BCS_DISK, CLOSED_DISK
    prot = Protocol.step(*baths)
    s1 = Simulation(mesh, model, kin, bcs, prot, dt0=1e-6)
    s1.run(t_perm)
    s2 = Simulation(mesh, model, kin, closed, prot, dt0=1e-6)
    p = s2.forms
    set_state(p, s1.forms.gf.vec)
    A = [form_amounts(p, p.gf.vec)]
    s2.add_observer(Watch(lambda s: A.append(form_amounts(p, p.gf.vec)), "form_amounts"))
    s2.run(t_end)
    assert_finite(s2)
    A = np.array(A)
    nu = p.X.Range(0).stop
    moved = float(np.abs(p.gf.vec.FV().NumPy()[:nu] - s1.forms.gf.vec.FV().NumPy()[:nu]).max())
    return s2, A, moved


@pytest.mark.parametrize("case", ["1d", "axisymmetric"])
def test_closed_box_neutral_conserves(case):
    """A closed box (no permeable face) driven by a non-equilibrium initial state keeps its
    solvent amount to 1e-10 relative (in the weak form's quadrature)."""
    s2, A, moved = _closed_box(case, neutral_model(), neutral_baths(50.0))
    drift = np.abs(A - A[0]).max(axis=0) / np.abs(A[0])
    print(f"\nclosed box {case}: displacement moved {moved:.2e}, relative amount drift {drift}")
    assert moved > 1e-4          # the box did evolve
    assert np.all(drift < 1e-10)
    assert np.all(s2.series("inflow_solvent") == 0.0)


def test_closed_box_reported_amounts():
    s2, _, _ = _closed_box("axisymmetric", neutral_model(), neutral_baths(50.0))
    A = s2.series("amount_solvent")
    assert np.abs(A - A[0]).max() / abs(A[0]) < 1e-10


@pytest.mark.parametrize("case", ["1d", "plane_strain"])
def test_closed_box_with_ions_conserves(case):
    """The same with Na+/Cl−: the electric gauge is pinned at one vertex of the first ion's
    block (pinning the solvent block instead, as the code once did, left the matrix singular
    and made Simulation() reject the initial state); every species is kept to 1e-10."""
    s2, A, moved = _closed_box(case, ionic_model(), (g.salt_bath(200), g.salt_bath(250)))
    drift = np.abs(A - A[0]).max(axis=0) / np.abs(A[0])
    print(f"\nclosed box with ions {case}: displacement moved {moved:.2e}, relative drift {drift}")
    assert moved > 1e-4
    assert np.all(drift < 1e-10)


# ---------------------------------------------------------------------------------------
# 3. dissipation
@pytest.mark.parametrize("case,order,rtol", [
    ("1d", 1, 1e-3), ("1d", 2, 1e-3), ("1d", 2, 1e-4),
    ("plane_strain", 2, 1e-4), ("1d", 2, 1e-2)])
def test_grand_potential_never_increases(case, order, rtol):
    """G = free energy − bath work decreases at every accepted step (to 1e-12 |G|).

    BE never lets G rise. BDF2 alone is not energy-diminishing: at rtol = 1e-3 it can step
    over the equilibrium at the large late steps (within its tolerance) and G then rises by a
    few 1e-12 |G| (benchmarks/transient_checks.md). The stepper redoes such a step with BE
    (``energy_rtol``), so no rise is left; the test also shows the rise without that check
    where there is one to remove (rtol 1e-2)."""
    def simulate(**kw):
        model = ionic_model()
        if case == "1d":
            sim = Simulation(column(), model, Confined1D(LF), BCS_1D,
                             Protocol.step(g.salt_bath(200), g.salt_bath(600)), dt0=1e-8,
                             rtol=rtol, max_order=order, **kw)
        else:
            sim = Simulation(disk(), model, case, BCS_DISK,
                             Protocol.step(g.salt_bath(200), g.salt_bath(250)), dt0=1e-6,
                             rtol=rtol, max_order=order, **kw)
        sim.run(1e5)
        assert_finite(sim)
        G = sim.series("grand_potential")
        return sim, G, np.diff(G).max() / np.abs(G).max()

    sim, G, rise = simulate()
    print(f"\ngrand potential {case} order {order} rtol {rtol:g}: {len(G) - 1} steps, "
          f"decrease {G[0] - G[-1]:.4g}, max rise / |G| = {rise:.2e}, BE fallbacks "
          f"{sim.stats.energy_fallbacks}")
    assert G[-1] < G[0]
    assert rise < 1e-12
    if rtol == 1e-2:
        _, _, rise_plain = simulate(energy_rtol=None)
        print(f"without the energy check: max rise / |G| = {rise_plain:.2e}")
        assert sim.stats.energy_fallbacks > 0 and rise_plain > 1e-12


# ---------------------------------------------------------------------------------------
# 4. long-time limit
def test_long_time_limit_1d():
    model = ionic_model()
    b0, b1 = g.salt_bath(200), g.salt_bath(600)
    sim = Simulation(column(), model, Confined1D(LF), BCS_1D, Protocol.step(b0, b1),
                     probes={"u_top": u_top}, dt0=1e-8)
    sim.run(1e6)
    assert_finite(sim)
    e0 = solve_equilibrium(model, b0, Confined1D(LF))
    e1 = solve_equilibrium(model, b1, Confined1D(LF))
    u = sim.series("u_top")
    change = e1.free_stretch - e0.free_stretch
    err_u = abs(u[-1] - (e1.free_stretch - 1.0)) / abs(change)
    err_V = abs(sim.series("volume")[-1] / (e1.J * 1.0) - 1.0)
    p = sim.forms
    err_mu = max(float(np.abs(p.gf.components[1 + k].vec.FV().NumPy() - e1.mu[k]).max())
                 for k in range(p.n_mu))
    print(f"\nlong time 1d: u_top error / change = {err_u:.2e}, volume rel. error {err_V:.2e}, "
          f"max |mu - mu_bar| = {err_mu:.2e}")
    assert abs(u[0] - (e0.free_stretch - 1.0)) < 1e-12
    assert err_u < 1e-4
    assert err_V < 1e-4
    assert err_mu < 1e-8


def test_long_time_limit_plane_strain():
    model = ionic_model()
    b0, b1 = g.salt_bath(200), g.salt_bath(250)
    mesh = disk()
    sim = Simulation(mesh, model, "plane_strain", BCS_DISK, Protocol.step(b0, b1), dt0=1e-6)
    sim.run(1e6)
    assert_finite(sim)
    dry = sim.dry_volume
    e0 = solve_equilibrium(model, b0, "plane_strain")
    e1 = solve_equilibrium(model, b1, "plane_strain")
    V = sim.series("volume")
    err = abs(V[-1] / (e1.J * dry) - 1.0)
    print(f"\nlong time plane strain: V0/(J0 V_dry) - 1 = {V[0] / (e0.J * dry) - 1:.1e}, "
          f"V_end/(J_inf V_dry) - 1 = {err:.2e} (change {V[-1] / V[0] - 1:.3f})")
    assert abs(V[0] / (e0.J * dry) - 1.0) < 1e-12
    assert err < 1e-4


# ---------------------------------------------------------------------------------------
# 5. measured convergence
def slopes(h_or_n, err):
    """Least-squares slope of log err against log of the step count (or 1/h)."""
    return -np.polyfit(np.log(h_or_n), np.log(err), 1)[0]


def time_convergence(make, baths, t1, T, Ns, n_ref):
    """Run ``make(protocol, **kw)`` (a Simulation) adaptively (tight tolerance) to t1, then
    from that state with fixed Δt = (T − t1)/N to T, with BE and BDF2 (two BE start steps);
    errors (max norm per block) against BDF2 with n_ref steps. Starting after the initial
    layer keeps it smooth in time.

    The fixed-step runs are Simulations under the constant bath ``baths[1]`` (no change at
    t = 0, so the first step is not a post-jump one) started from the state at t1 (copied in,
    :func:`set_state`) and run for T − t1: the problem is autonomous there."""
    sim = make(Protocol.step(*baths))
    sim.run(t1)
    x1 = sim.forms.gf.vec.CreateVector()
    x1.data = sim.forms.gf.vec

    def run(N, order):
        s = make(Protocol(baths[1]), fixed_dt=(T - t1) / N, max_order=order)
        set_state(s.forms, x1)
        s.run(T - t1)
        assert s.stats.accepted == N
        v = s.forms.gf.vec.CreateVector()
        v.data = s.forms.gf.vec
        return s.forms, v

    p, ref = run(n_ref, 2)
    errs = {}
    for order in (1, 2):
        e = []
        for N in Ns:
            _, d = run(N, order)
            d.data -= ref
            e.append(p.block_norms(d))
        errs[order] = np.array(e)
    return errs


def test_time_convergence_orders():
    model = neutral_model()
    mesh = column(20, 10.0)

    def make(protocol, **kw):
        return Simulation(mesh, model, Confined1D(LF), BCS_1D, protocol, rtol=1e-6,
                          atol_u=1e-10, atol_mu=1e-10, dt0=1e-8, newton_tol=1e-12, **kw)

    Ns = [4, 8, 16, 32]
    errs = time_convergence(make, neutral_baths(20.0), 5.0, 80.0, Ns, 512)
    for order, e in errs.items():
        s = [slopes(Ns, e[:, k]) for k in range(e.shape[1])]
        print(f"\nΔt study, {'BE' if order == 1 else 'BDF2'}: errors u {e[:, 0]}, mu1 {e[:, 1]}; "
              f"slopes u {s[0]:.2f}, mu1 {s[1]:.2f}")
        for k in range(e.shape[1]):
            assert abs(s[k] - order) < 0.15


def space_convergence(model, baths, T, N, ns, n_ref, intorder=2):
    """Uniform columns of n cells, the same fixed Δt = T/N (BDF2) for every mesh so the
    time error cancels; L2 errors of every field (6-point Gauss on 256 cells) and of u_top
    against n_ref cells."""
    gx, gw = np.polynomial.legendre.leggauss(6)
    edges = np.linspace(0.0, 1.0, 257)
    X = (0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * np.diff(edges)[:, None] * gx).ravel()
    W = (0.5 * np.diff(edges)[:, None] * gw).ravel()

    def run(n):
        sim = Simulation(interval(1.0, n), model, Confined1D(LF), BCS_1D, Protocol.step(*baths),
                         fixed_dt=T / N, newton_tol=1e-12, intorder=intorder)
        sim.run(T)
        assert_finite(sim)
        mp = sim.mesh(X)
        return [np.asarray(c(mp)).ravel() for c in sim.forms.gf.components], u_top(sim)

    ref, ref_top = run(n_ref)
    rows = []
    for n in ns:
        f, top = run(n)
        rows.append([np.sqrt(np.sum(W * (a - b) ** 2)) for a, b in zip(f, ref)]
                    + [abs(top - ref_top)])
    return np.array(rows)


def test_space_convergence_orders():
    """u (P2) and μ1 (P1) both converge with order 2 in L2, u_top too: in the column the
    stretch is slaved to μ1 (σ_zz = 0), so the O(h²) error of μ1 sets that of u' and u."""
    ns = [4, 8, 16, 32]
    e = space_convergence(neutral_model(), neutral_baths(20.0), 30.0, 100, ns, 256)
    s = [slopes(ns, e[:, k]) for k in range(e.shape[1])]
    print(f"\nh study (neutral column): L2 u {e[:, 0]}, L2 mu1 {e[:, 1]}, u_top {e[:, 2]}; "
          f"slopes {np.round(s, 2)}")
    assert s[0] > 1.8 and s[1] > 1.8 and s[2] > 1.8


# ---------------------------------------------------------------------------------------
# 6. neutral gel against the linear analytic solutions
def test_neutral_column_terzaghi():
    model = neutral_model()
    b0, b1 = neutral_baths(1.0)
    sim = Simulation(column(40, 100.0), model, Confined1D(LF), BCS_1D, Protocol.step(b0, b1),
                     probes={"u_top": u_top}, rtol=1e-4, atol_u=1e-9, atol_mu=1e-9, dt0=1e-8)
    e0 = solve_equilibrium(model, b0, Confined1D(LF))
    e1 = solve_equilibrium(model, b1, Confined1D(LF))
    D = analytic.confined_diffusivity(model, e1.free_stretch, LF)
    sim.run(5.0 / D)
    assert_finite(sim)
    t = sim.series("t")
    u = sim.series("u_top") - sim.series("u_top")[0]
    ua = analytic.confined_displacement(t, model, e0.free_stretch, e1.free_stretch, LF)
    change = e1.free_stretch - e0.free_stretch
    err = np.abs(u - ua).max() / abs(change)
    print(f"\nTerzaghi: D_eff = {D:.6g}, u_inf = {change:.4g}, max |u - u_lin| / |u_inf| = {err:.2e}")
    # the derived D_eff agrees with the reference package's own expression
    from ngsgel.reference import confined_neutral_diffusivity
    assert abs(confined_neutral_diffusivity(model, e1.J, e1.mu, LF) / D - 1) < 1e-8
    assert err < 0.01


def test_neutral_sphere_time_constant():
    """Free sphere (axisymmetric quarter disk): the late-time decay rate of V − V∞ equals the
    exact linear poroelastic rate β1² D/a² within 2 %; Tanaka–Fillmore's π² D/a² is ~46 %
    faster for this gel (η = 4G/M = 1.32)."""
    model = neutral_model()
    b0, b1 = neutral_baths(5.0)
    e1 = solve_equilibrium(model, b1, "axisymmetric")
    sp = analytic.sphere_poroelastic(model, e1.J)
    tau = sp.tau_exact
    mesh = disk(0.25, 0.125)
    sim = Simulation(mesh, model, "axisymmetric",
                     {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"},
                     Protocol.step(b0, b1), rtol=1e-4, atol_u=1e-9, atol_mu=1e-9, dt0=1e-6,
                     dt_max=tau / 20)
    sim.run(7 * tau)
    assert_finite(sim)
    t, V = sim.series("t"), sim.series("volume")
    dev = V - e1.J * sim.dry_volume
    sel = (t > 3 * tau) & (t <= 7 * tau)
    rate = -np.polyfit(t[sel], np.log(np.abs(dev[sel])), 1)[0]
    print(f"\nsphere: eta = {sp.eta:.4f}, nu = {sp.nu:.4f}, beta1 = {sp.beta1:.6f}; rate FEM "
          f"{rate:.6g}, exact {sp.rate_exact:.6g} ({rate / sp.rate_exact - 1:+.2%}), "
          f"Tanaka-Fillmore {sp.rate_tf:.6g} ({rate / sp.rate_tf - 1:+.2%})")
    assert abs(rate / sp.rate_exact - 1) < 0.02
    assert abs(rate / sp.rate_tf - 1) > 0.2


def test_sphere_eigenvalue_equation():
    """β² sin β = η (sin β − β cos β): η → 0 gives π (Tanaka–Fillmore); the roots solve it."""
    assert abs(analytic.sphere_eigenvalues(1e-10, 1)[0] - math.pi) < 1e-8
    for eta in (0.3, 4 / 3, 2.5):
        for b in analytic.sphere_eigenvalues(eta, 3):
            assert abs((b * b - eta) * math.sin(b) + eta * b * math.cos(b)) < 1e-10


# ---------------------------------------------------------------------------------------
# 7. impossible steps
def _read_outputs(out):
    with open(os.path.join(out, "series.csv")) as f:
        rows = list(csv.reader(f))
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    return rows, summary


@pytest.mark.parametrize("mode", ["fixed_dt_newton_maxit_1", "dt_min_too_large"])
def test_impossible_step_fails_clearly(mode, tmp_path):
    model = ionic_model()
    out = str(tmp_path / mode)
    kw = dict(fixed_dt=1.0, newton_maxit=1) if mode.startswith("fixed") else \
        dict(dt0=1e-2, dt_min=1e-2, rtol=1e-6)
    sim = Simulation(column(), model, Confined1D(LF), BCS_1D,
                     Protocol.step(g.salt_bath(200), g.salt_bath(600), t=5.0), out=out, **kw)
    with pytest.raises(SimulationError) as info:
        sim.run(20.0)
    msg = str(info.value)
    print(f"\n{mode}: {msg}")
    assert "t = 5" in msg
    assert ("Newton did not converge" in msg) if mode.startswith("fixed") else ("dt_min" in msg)
    rows, summary = _read_outputs(out)
    assert rows[0][:3] == ["t", "dt", "newton"]
    data = np.array(rows[1:], float)
    assert np.all(np.isfinite(data))
    assert len(data) == len(sim.rows) and len(data) >= 6       # t = 0 .. 5 at least
    assert data[-1, 0] == pytest.approx(sim.t) and sim.t >= 5.0 - 1e-12
    assert summary["status"] == "failed" and summary["t_reached"] == pytest.approx(sim.t)
    assert "t = 5" in summary["message"]


def min_at_points(cf, mesh, order):
    """Minimum of a scalar CoefficientFunction over the points of an order-``order`` rule
    on every triangle (not only those of the weak form)."""
    ir = ng.IntegrationRule(ng.TRIG, order)
    worst = math.inf
    for el in mesh.Elements(ng.VOL):
        trafo = mesh.GetTrafo(el)          # keep the transformation alive while evaluating
        for ip in ir:
            worst = min(worst, cf(trafo(ip)))
    return worst


def _disk_large_jump(intorder):
    """3× salt on the plane-strain disk (200 → 600 mM), to t = 1. With intorder 2 Newton from
    the old state fails at the first step and the adapter's continuation of the bath values
    takes it; with the full quadrature (intorder None) Newton converges directly."""
    sim = Simulation(disk(), ionic_model(), "plane_strain", BCS_DISK,
                     Protocol.step(g.salt_bath(200), g.salt_bath(600)), dt0=1e-6,
                     intorder=intorder)
    bal = DiscreteBalance(sim)
    sim.run(1.0)
    J_min = min_at_points(sim.fields["J"], sim.mesh, 8)
    print(f"\n3x salt on the disk, intorder {intorder}: {len(sim.rows) - 1} steps, continuation "
          f"sub-solves {sim.summary['continuation_steps']}, min J (order-8 points) at t = 1: "
          f"{J_min:.3f}, conservation {bal.errors()[0]}")
    return sim, bal, J_min


def test_disk_large_salt_jump_full_quadrature():
    sim, bal, J_min = _disk_large_jump(None)
    assert_finite(sim)
    assert J_min > 1.0
    assert np.all(bal.errors()[0] < 1e-8)


def test_disk_large_salt_jump_reduced_quadrature_inverts():
    """Why the default quadrature is the full 2·order_u: with intorder = 2 (3 points per
    triangle for P2 displacements) the 3× jump leaves states that are inverted between the
    quadrature points (measured J = −0.95 at order-8 points at t = 1, J >= 7.5 at its own)."""
    sim, _, J_min = _disk_large_jump(2)
    assert J_min < 1.0
