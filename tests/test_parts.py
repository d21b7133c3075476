"""The parts on their own: the stepper on scalar ODEs, Newton on small algebraic systems,
the forms against their energy, the observers (docs/architecture.md)."""
import math
import os

import ngsolve as ng
import numpy as np
import pytest

from ngsgel import geometries as geo
from ngsgel.solvers import DirectSolver, NewtonFailure, NewtonSolver
from ngsgel.stepper import Step, Stepper, bdf_coefficients

from conftest import column_simulation


# ---------------------------------------------------------------------------- stepper
class Decay:
    """y' = −k (y − g(t)) with g = 0 before and sin(t) after t = 0, solved exactly per
    step: the stepper's only knowledge of it is the problem protocol."""

    n_blocks = 1

    def __init__(self, k=2.0, y0=1.0, fail_above=math.inf):
        self.k, self.fail_above = k, fail_above
        self.x, self.x_old, self.x_older = (ng.BaseVector(1) for _ in range(3))
        for v in (self.x, self.x_old, self.x_older):
            v[:] = y0
        self.t_new, self.solves = 0.0, 0

    def block_norms(self, vec):
        return [abs(vec[0])]

    def set_boundary(self, t):
        self.t_new = t

    def solve(self, step):
        if step.dt > self.fail_above:
            raise NewtonFailure("step too long for this test problem")
        c_old, c_older, bdt = step.coefficients
        rhs = c_old * self.x_old[0] + c_older * self.x_older[0]
        self.x[0] = (rhs + bdt * self.k * math.sin(self.t_new)) / (1 + bdt * self.k)
        self.solves += 1
        return 1


def exact_decay(t, k=2.0, y0=1.0):
    # y' = −k(y − sin t): y = A e^{−kt} + (k² sin t − k cos t)/(1 + k²)
    A = y0 + k / (1 + k * k)
    return A * math.exp(-k * t) + (k * k * math.sin(t) - k * math.cos(t)) / (1 + k * k)


def _fixed_step_error(order, dt):
    p = Decay()
    Stepper(p, fixed_dt=dt, max_order=order, rtol=1.0).run(1.0)
    return abs(p.x_old[0] - exact_decay(1.0))


@pytest.mark.parametrize("order", [1, 2])
def test_stepper_convergence_order(order):
    """Fixed steps: the error at t = 1 falls as Δt^order (BDF2 after its two Euler starts:
    their O(Δt²) local errors keep the global error O(Δt²))."""
    dts = [0.02, 0.01, 0.005]
    errs = [_fixed_step_error(order, dt) for dt in dts]
    rates = [math.log2(e0 / e1) for e0, e1 in zip(errs, errs[1:])]
    assert rates == pytest.approx([order, order], abs=0.08)


def test_bdf_coefficients_are_consistent():
    """Exact for linear functions (x = t: 1 − c_old − c_older = 0 and the slope), both orders
    and any step ratio; β matches the variable-step BDF2 formula."""
    for order, dt, dt_prev in [(1, 0.3, 0.3), (2, 0.3, 0.1), (2, 0.1, 0.4)]:
        c_old, c_older, bdt = bdf_coefficients(order, dt, dt_prev)
        assert c_old + c_older == pytest.approx(1.0, rel=1e-15)
        # x(t) = t: x_{n+1} − c_old x_n − c_older x_{n−1} = βΔt · 1
        assert dt - c_older * (-dt_prev) == pytest.approx(bdt, rel=1e-14)
        # x(t) = t² (order 2 only): exact derivative 2 t_{n+1} at t_{n+1} = 0
        if order == 2:
            assert 0 - c_old * dt * dt - c_older * (dt + dt_prev) ** 2 == \
                pytest.approx(bdt * 0.0, abs=1e-15)
    assert Step.make(2, 0.2, 0.1).extrapolation == pytest.approx((3.0, -2.0))


def test_stepper_error_control_meets_tolerance():
    """Adaptive steps control the local error per step, so for BDF2 the step count grows as
    rtol^(−1/3) and the global error falls as rtol^(2/3) (10^(2/3) = 4.6 per decade)."""
    errs, steps = [], []
    for rtol in (1e-4, 1e-5, 1e-6):
        p = Decay()
        st = Stepper(p, rtol=rtol, atol=(rtol,), dt0=1e-4).run(3.0)
        errs.append(abs(p.x_old[0] - exact_decay(3.0)))
        steps.append(st.accepted)
    for e0, e1 in zip(errs, errs[1:]):
        assert math.log10(e0 / e1) == pytest.approx(2 / 3, abs=0.1)
    for n0, n1 in zip(steps, steps[1:]):
        assert math.log10(n1 / n0) == pytest.approx(1 / 3, abs=0.1)
    assert errs[-1] < 3e-5


def test_stepper_rejects_and_recovers():
    """Solves that fail above Δt = 0.05 are rejected (Δt/4) and the run still reaches t_end
    with the same accuracy; landings are hit exactly."""
    p = Decay(fail_above=0.05)
    seen = []
    st = Stepper(p, rtol=1e-4, atol=(1e-4,), dt0=1e-3, failures=(NewtonFailure,)).run(
        2.0, landings=[0.5, 1.25], on_accept=lambda t, info: seen.append(t))
    assert st.rejected_newton > 0 and st.dt_max_used <= 0.05
    assert abs(p.x_old[0] - exact_decay(2.0)) < 1e-3
    assert 0.5 in seen and 1.25 in seen and seen[-1] == 2.0


class Snap(Decay):
    """Decay whose solves all fail beyond t = 0.5 until ``rescue`` changes the problem (as a
    regularisation would); ``rescuable=False``: it never does."""

    def __init__(self, rescuable=True, retry=True):
        super().__init__(k=1.0)
        self.rescuable, self.retry, self.rescued_at, self.dt_after = rescuable, retry, [], None

    def solve(self, step):
        if self.t_new > 0.5 and not self.rescued_at:
            raise NewtonFailure("no solution beyond t = 0.5 without the rescue")
        if self.rescued_at and self.dt_after is None:
            self.dt_after = step.dt
        return super().solve(step)

    def rescue(self, t):
        if not self.rescuable:
            return False
        self.rescued_at.append(t)
        return self.retry


def test_stepper_asks_the_problem_to_rescue_a_stall_before_giving_up():
    """Every step beyond t = 0.5 fails: the steps shrink until they stall; the stepper asks
    ``rescue(t)`` once, retries (at the failed Δt, or at the step the rescue returns), and
    reaches t_end as accurately as a run that never failed (3.6e-4 at rtol 1e-5). A problem
    that cannot be rescued stops with the stall's message."""
    from ngsgel.stepper import TimeStepError
    p = Snap()
    st = Stepper(p, rtol=1e-5, atol=(1e-5,), dt0=1e-3, failures=(NewtonFailure,)).run(2.0)
    assert st.rescues == 1 and len(p.rescued_at) == 1
    from ngsgel.stepper import RESCUE_AFTER
    assert 0.49 < p.rescued_at[0] <= 0.5 and st.rejected_newton > RESCUE_AFTER
    plain = Decay(k=1.0)
    Stepper(plain, rtol=1e-5, atol=(1e-5,), dt0=1e-3, failures=(NewtonFailure,)).run(2.0)
    exact = exact_decay(2.0, k=1.0)
    assert abs(p.x_old[0] - exact) < 1.2 * abs(plain.x_old[0] - exact) < 5e-4
    with pytest.raises(TimeStepError, match="no progress at t = 0.5|dt_min"):
        Stepper(Snap(rescuable=False), rtol=1e-5, atol=(1e-5,), dt0=1e-3,
                failures=(NewtonFailure,)).run(2.0)
    # True: the failed Δt again (far below 1e-6 of t by then); a step returned: that one
    assert p.dt_after < 1e-6 * 0.5
    q = Snap(retry=1e-3)
    st = Stepper(q, rtol=1e-5, atol=(1e-5,), dt0=1e-3, failures=(NewtonFailure,)).run(2.0)
    assert st.rescues == 1 and q.dt_after == 1e-3
    assert abs(q.x_old[0] - exact) < 1.2 * abs(plain.x_old[0] - exact)


def test_stepper_error_rejection():
    """A first step far too long for rtol is rejected by the error estimate, not accepted."""
    p = Decay(k=50.0)
    st = Stepper(p, rtol=1e-6, atol=(1e-8,), dt0=1e-5, growth=50.0).run(0.2)
    assert st.rejected_error > 0
    assert abs(p.x_old[0] - exact_decay(0.2, k=50.0)) < 1e-4


# ----------------------------------------------------------------------------- Newton
class Algebraic:
    """R(x) = 0 for a small dense system, as a nonlinear system for NewtonSolver."""

    def __init__(self, residual, jacobian, x0, admissible=lambda x: True):
        self.R, self.dR, self.ok = residual, jacobian, admissible
        self.x = ng.BaseVector(len(x0))
        self.x.FV().NumPy()[:] = x0
        self.freedofs = ng.BitArray(len(x0))
        self.freedofs.Set()

    def begin_solve(self):
        return 1.0

    def residual(self, vec, out, assemble_history=False):
        x = vec.FV().NumPy()
        out.FV().NumPy()[:] = self.R(x) if self.ok(x) else np.nan

    def linearization(self, vec):
        A = self.dR(vec.FV().NumPy())
        n = len(A)
        m = ng.Matrix(n, n)
        for i in range(n):
            for j in range(n):
                m[i, j] = A[i, j]
        return m

    def free_norm(self, vec, idx=None):
        return float(np.max(np.abs(vec.FV().NumPy())))

    balance_norm = free_norm
    update_norm = free_norm

    def where(self, du=None):
        return "test system"


class DenseSolver:
    """The linear-solver interface on a numpy matrix (any object with factor/solve works)."""
    factorizations = 0

    def factor(self, mat, freedofs):
        self.A = np.array([[mat[i, j] for j in range(mat.w)] for i in range(mat.h)])
        self.factorizations += 1

    def solve(self, rhs, out):
        out.FV().NumPy()[:] = np.linalg.solve(self.A, rhs.FV().NumPy())


def _rosen_like():
    # R = (x² + y² − 4, x − y): root (√2, √2)
    return (lambda v: np.array([v[0] ** 2 + v[1] ** 2 - 4.0, v[0] - v[1]]),
            lambda v: np.array([[2 * v[0], 2 * v[1]], [1.0, -1.0]]))


def test_newton_converges_quadratically():
    R, dR = _rosen_like()
    sys_ = Algebraic(R, dR, [3.0, 1.0])
    newton = NewtonSolver(DenseSolver(), tol=1e-12, maxit=20)
    its = newton.solve(sys_)
    assert sys_.x.FV().NumPy() == pytest.approx([math.sqrt(2)] * 2, rel=1e-14)
    assert its <= 7 and newton.factorizations == its


def test_newton_chord_iterations_reuse_the_factorisation():
    R, dR = _rosen_like()
    sys_ = Algebraic(R, dR, [1.5, 1.4])
    newton = NewtonSolver(DenseSolver(), tol=1e-12, maxit=40, jacobian="reuse")
    its = newton.solve(sys_)
    assert sys_.x.FV().NumPy() == pytest.approx([math.sqrt(2)] * 2, rel=1e-12)
    assert newton.factorizations < its


def test_newton_keep_carries_the_factorisation_across_solves():
    """jacobian=keep: a sequence of nearby problems (the root moves with a parameter, as a
    time step's does with t) is solved to the tolerance on one factorisation while the
    system's matrix_scale stays within keep_ratio, and refactorised once it leaves it or
    once the chord iterations contract too slowly."""
    shift = [0.0]
    R = lambda v: np.array([v[0] ** 2 + v[1] ** 2 - 4.0 - shift[0], v[0] - v[1]])
    dR = lambda v: np.array([[2 * v[0], 2 * v[1]], [1.0, -1.0]])
    sys_ = Algebraic(R, dR, [1.5, 1.4])
    scale = [1.0]
    sys_.matrix_scale = lambda: scale[0]
    newton = NewtonSolver(DenseSolver(), tol=1e-12, maxit=60, jacobian="keep", keep_ratio=2.0)
    for k in range(6):
        shift[0] = 0.01 * k
        newton.solve(sys_)
        root = math.sqrt((4.0 + shift[0]) / 2)
        assert sys_.x.FV().NumPy() == pytest.approx([root] * 2, rel=1e-11)
    assert newton.factorizations == 1 and newton.kept == 5
    scale[0] = 2.5                        # beyond keep_ratio of the factorised scale
    newton.solve(sys_)
    assert newton.factorizations == 2 and newton.kept == 5
    shift[0] = 60.0                       # far away: the kept matrix contracts too slowly
    newton.solve(sys_)                    # and is refreshed on the way
    assert sys_.x.FV().NumPy() == pytest.approx([math.sqrt(32.0)] * 2, rel=1e-11)
    assert newton.factorizations > 2


def test_newton_damps_where_full_steps_diverge():
    """atan(x) = 0 from x0 = 1.5: undamped Newton diverges (|x| grows every step); halving
    the update until |R| decreases converges to 0."""
    R = lambda v: np.array([math.atan(v[0])])
    dR = lambda v: np.array([[1.0 / (1.0 + v[0] ** 2)]])
    sys_ = Algebraic(R, dR, [1.5])
    newton = NewtonSolver(DenseSolver(), tol=1e-13)
    newton.solve(sys_)
    assert abs(sys_.x.FV().NumPy()[0]) < 1e-13
    assert newton.damped > 0


def test_newton_keeps_the_state_admissible():
    """ln x = ln 2 from x0 = 10, the residual finite only for x > 0 (as J > 1 in the gel):
    the full first update would reach x = −6.1; it is halved into the admissible set."""
    R = lambda v: np.array([math.log(v[0]) - math.log(2.0)])
    dR = lambda v: np.array([[1.0 / v[0]]])
    sys_ = Algebraic(R, dR, [10.0], admissible=lambda v: v[0] > 0)
    newton = NewtonSolver(DenseSolver(), tol=1e-13)
    newton.solve(sys_)
    assert sys_.x.FV().NumPy()[0] == pytest.approx(2.0, rel=1e-14)
    assert newton.damped > 0


def test_newton_failure_is_reported():
    R = lambda v: np.array([v[0] ** 2 + 1.0])            # no real root
    dR = lambda v: np.array([[2 * v[0]]])
    with pytest.raises(NewtonFailure, match="did not converge|no admissible|diverged"):
        NewtonSolver(DenseSolver(), tol=1e-10, maxit=15).solve(Algebraic(R, dR, [0.5]))


def test_direct_solver_counts_factorizations():
    m = geo.interval(1.0, 4)
    fes = ng.H1(m, order=1, dirichlet="bottom")
    u, v = fes.TnT()
    a = ng.BilinearForm(ng.grad(u) * ng.grad(v) * ng.dx).Assemble()
    f = ng.LinearForm(v * ng.dx).Assemble()
    ls = DirectSolver("umfpack")
    ls.factor(a.mat, fes.FreeDofs())
    x = f.vec.CreateVector()
    ls.solve(f.vec, x)
    assert ls.factorizations == 1
    # −u'' = 1, u(0) = 0, u'(1) = 0: u(1) = 1/2, exact at the nodes for P1
    assert x.FV().NumPy()[-1] == pytest.approx(0.5, rel=1e-12)


# ------------------------------------------------------------------------------ forms
def _forms(kinematics, mobility):
    from ngsgel.equilibrium import solve_equilibrium
    from ngsgel.forms import GelForms
    from ngsgel.inputs import salt_bath, table1_model
    model = table1_model(1e-2)
    if kinematics == "confined1d":
        mesh, bcs = geo.interval(1.0, 6), {"bottom": "fix", "top": "permeable"}
    else:
        mesh = geo.quarter_disk(1.0, maxh=0.5)
        bcs = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}
    forms = GelForms(mesh, model, kinematics, bcs, mobility=mobility)
    forms.set_homogeneous(solve_equilibrium(model, salt_bath(50.0), forms.kin))
    return forms, model


def test_newton_updates_keep_the_digits_the_stored_potentials_cannot():
    """``GelForms.move`` adds an update in two-sum arithmetic: 100 updates of 3e-17, each
    below half an ulp of μ_Cl ≈ −5.8 (4.4e-16), move the unknown's potentials relative to the
    bath by their sum, −3e-15, where plain additions leave the stored state as it is; setting
    the unknown otherwise drops the kept digits."""
    forms, _ = _forms("confined1d", "implicit")
    x = forms.gf.vec
    r = forms.X.Range(forms.n_mu)                            # μ_Cl
    stored = x.FV().NumPy().copy()
    assert np.all(np.abs(stored[r.start:r.stop]) > 4.0)
    rel0 = forms.relative_to_bath(x).FV().NumPy().copy()
    du = x.CreateVector()
    du[:] = 0.0
    du.FV().NumPy()[r.start:r.stop] = 3e-17
    plain = x.CreateVector()
    plain.data = x
    for _ in range(100):
        plain.data -= du
        forms.move(du)
    assert np.array_equal(plain.FV().NumPy(), stored)
    rel = forms.relative_to_bath(x).FV().NumPy()
    np.testing.assert_allclose(rel[r.start:r.stop] - rel0[r.start:r.stop], -3e-15, rtol=1e-6)
    forms.move(du, -100.0)                                  # and back
    np.testing.assert_allclose(forms.relative_to_bath(x).FV().NumPy(), rel0, rtol=0,
                               atol=1e-30)
    for _ in range(10):
        forms.move(du)
    copy = x.CreateVector()
    copy.data = x
    stored_only = forms.relative_to_bath(copy).FV().NumPy().copy()
    assert not np.array_equal(forms.relative_to_bath(x).FV().NumPy(), stored_only)
    forms.begin_solve()                        # the next solve begins on the stored state
    np.testing.assert_array_equal(forms.relative_to_bath(x).FV().NumPy(), stored_only)
    for _ in range(10):
        forms.move(du)
    x.data = forms.gf_old.vec                  # set to another state: the digits go
    x.FV().NumPy()[r.start] += 1e-3
    expected = rel0.copy()
    expected[r.start] = (stored[r.start] + 1e-3) - forms.bath_mu[forms.n_mu - 1].Get()
    np.testing.assert_array_equal(forms.relative_to_bath(x).FV().NumPy(), expected)

def _directional_check(forms, energy, beta_dt):
    """R(x)·d against (Π(x + h d) − Π(x − h d))/2h at a perturbed state, d on the free dofs;
    Π = energy(x) + history·x (the history term is linear in μ)."""
    forms.set_step((1.0, 0.0, beta_dt))
    rng = np.random.default_rng(3)
    x = forms.x
    x.FV().NumPy()[:] += 1e-3 * rng.standard_normal(len(x)) * \
        np.array([forms.freedofs[i] for i in range(len(x))])
    res = x.CreateVector()
    forms.begin_solve()
    forms.residual(x, res)
    d = x.CreateVector()
    d.FV().NumPy()[:] = rng.standard_normal(len(x)) * \
        np.array([forms.freedofs[i] for i in range(len(x))])
    h, values = 1e-5, []
    for s in (h, -h):
        x.data += s * d
        values.append(energy(x) + ng.InnerProduct(forms.history.vec, x))
        x.data -= s * d
    fd = (values[0] - values[1]) / (2 * h)
    assert fd == pytest.approx(ng.InnerProduct(res, d), rel=1e-6)


@pytest.mark.parametrize("kinematics", ["confined1d", "plane_strain"])
def test_forms_residual_is_the_derivative_of_the_energy(kinematics):
    """Undrained limit (βΔt = 0, implicit mobility): the residual is the gradient of
    ∫ Ŵ(F, μ) dV + Σ μ_k Ĉ_k (docs/theory.md §6), Ŵ built here from material.grand_energy."""
    from ngsgel import material
    forms, model = _forms(kinematics, "implicit")
    trial = forms.X.TrialFunction()
    I1, J = forms.kin.invariants(trial[0])
    W = ng.BilinearForm(forms.X)
    W += ng.Variation(material.grand_energy(I1, J, list(trial[1:]), model) * forms.w * forms.dx)
    _directional_check(forms, W.Energy, 0.0)


@pytest.mark.parametrize("kinematics", ["confined1d", "plane_strain"])
def test_lagged_step_is_the_derivative_of_its_potential(kinematics):
    """Lagged mobility: the step form is the full incremental potential Ŵ − βΔt Φ (a pure
    Variation), so its residual is the derivative of its own energy, flux term included."""
    forms, _ = _forms(kinematics, "lagged")
    _directional_check(forms, lambda x: forms.a.Energy(forms.relative_to_bath(x)), 0.3)


def _state_forms(case, mobility="implicit"):
    """GelForms at a perturbed homogeneous state: the charged gel (plane strain, axisymmetric,
    3D, 1D confined, radial and spherical), weak acid groups with OH⁻ (φ a field), a free
    axial stretch (w) on a 2D section and on the 1D long cylinder."""
    import ngsgel as g
    from ngsgel.equilibrium import solve_equilibrium
    from ngsgel.forms import GelForms
    from ngsgel.inputs import salt_bath, table1_model
    model, bath = table1_model(1e-2), salt_bath(50.0)
    disk = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}
    kin, bcs = case, disk
    if case in ("plane_strain", "axisymmetric"):
        mesh = geo.quarter_disk(1.0, maxh=0.5)
    elif case == "layers":                    # quadrilateral layers at the arc, triangles inside
        mesh = geo.quarter_disk(1.0, maxh=0.5, boundary_layer=[0.02, 0.05])
        kin = "plane_strain"
    elif case == "3d":
        mesh = geo.column(0.25, 1.0, maxh=0.5)
        bcs = {"top": "permeable", "bottom": "fix_z", "left": "fix_x", "front": "fix_y"}
    elif case in ("confined1d", "radial", "spherical"):     # 1D: the charged gel
        mesh = geo.interval(1.0, 8, 5.0)
        bcs = {"bottom": "fix", "top": "permeable"}
    elif case == "ph":
        gel = g.Gel(N_Omega=0.01, chi=0.3, ionizable_mM=500.0, pKa=4.5, z_f=-1, D1=1e-9)
        model = g.Model(gel, (g.Species("H", 1, 1e-9), g.Species("Na", 1, 1e-10),
                              g.Species("Cl", -1, 1e-10), g.Species("OH", -1, 5e-10)))
        bath = g.ph_bath(6.0, 10.0, hydroxide=True)
        mesh, kin = geo.quarter_disk(1.0, maxh=0.5), "plane_strain"
    else:                                     # a free axial stretch: neutral gel
        model = g.Model(g.Gel(N_Omega=1e-3, chi=0.4, D1=1e-9), ())
        bath = g.Bath({}, {"IS": 5.0})
        if case == "long_cylinder":
            mesh, bcs = geo.interval(1.0, 6), {"bottom": "fix", "top": "permeable"}
        else:
            mesh = geo.quarter_disk(1.0, maxh=0.5)
    forms = GelForms(mesh, model, kin, bcs, mobility=mobility)
    forms.set_homogeneous(solve_equilibrium(model, model.bath_state(bath), forms.kin))
    forms.set_step((1.0, 0.0, 0.3))
    x = forms.x
    free = np.array([forms.freedofs[i] for i in range(len(x))])
    x.FV().NumPy()[:] += 1e-3 * np.random.default_rng(5).standard_normal(len(x)) * free
    forms.begin_solve()
    return forms, free


#: the cases whose residual is a load vector (lagged mobility on a 2D/3D mesh)
LOAD_CASES = ["plane_strain", "axisymmetric", "3d", "ph", "generalized_plane_strain"]


@pytest.mark.parametrize("case", LOAD_CASES)
def test_residual_form_is_the_step_forms_gradient(case):
    """The residual load vector (the energy differentiated by Diff at a state) equals Apply of
    the step form's Variation to round-off (of the terms' size, the history load's), every
    block included."""
    forms, _ = _state_forms(case, "lagged")
    assert forms.res_form is not None
    x = forms.x
    res, ref = x.CreateVector(), x.CreateVector()
    forms.residual(x, res)
    forms.a.Apply(forms.relative_to_bath(x), ref)
    ref.data += forms.history.vec
    r, q = res.FV().NumPy(), ref.FV().NumPy()
    terms = np.abs(forms.history.vec.FV().NumPy()).max()
    assert np.abs(q).max() > 1e-6 * terms
    assert np.abs(r - q).max() < 1e-13 * terms


@pytest.mark.parametrize("case,mobility", [(c, "implicit") for c in LOAD_CASES]
                         + [("long_cylinder", "implicit"), ("plane_strain", "lagged"),
                            ("3d", "lagged")])
def test_newton_matrix_is_the_residuals_derivative(case, mobility):
    """K d = (R(x + h d) − R(x − h d)) / 2h on the free rows (the matrix of the symbolic
    derivatives GelForms builds its integrators with)."""
    forms, free = _state_forms(case, mobility)
    x = forms.x
    K = forms.linearization(x)
    d = x.CreateVector()
    d.FV().NumPy()[:] = np.random.default_rng(6).standard_normal(len(x)) * free
    Kd, rp, rm = x.CreateVector(), x.CreateVector(), x.CreateVector()
    Kd.data = K * d
    h = 1e-6
    x.data += h * d
    forms.residual(x, rp)
    x.data -= 2 * h * d
    forms.residual(x, rm)
    x.data += h * d
    fd = (rp.FV().NumPy() - rm.FV().NumPy()) / (2 * h)
    kd = Kd.FV().NumPy()
    assert np.abs(fd - kd)[free].max() < 1e-6 * np.abs(kd)[free].max()


@pytest.mark.parametrize("stretches", [(0.5, 0.5), (-1.0, 1.0)])
def test_residual_is_not_finite_outside_the_admissible_states(stretches):
    """J <= 1 (J = 0.25, and J = −1: an inverted body) has no energy: the residual is not
    finite there, as Newton's damping needs, though the energy's derivative alone would be."""
    forms, _ = _state_forms("plane_strain", "lagged")
    forms.gf.components[0].Set(ng.CF(((stretches[0] - 1) * ng.x, (stretches[1] - 1) * ng.y)))
    res = forms.x.CreateVector()
    forms.residual(forms.x, res)
    assert not np.isfinite(res.FV().NumPy()).all()


# -------------------------------------------------------------------------- observers
class Recorder:
    """Every hook call, in order (an Observer by duck typing: the hooks are the interface)."""
    key = "recorder"

    def __init__(self):
        self.calls, self.accepted_t = [], []

    def landings(self, sim):
        return [0.05]

    def start(self, sim, resumed=False):
        self.calls.append(("start", resumed))

    def accepted(self, sim):
        self.accepted_t.append(sim.t)

    def step_done(self, sim):
        self.calls.append(("step_done",))

    def finish(self, sim, status):
        self.calls.append(("finish", status))

    def state_dict(self):
        return {"accepted_t": np.array(self.accepted_t)}

    def load_state(self, state):
        self.accepted_t = list(state["accepted_t"])


def _column(tmp_path, observers):
    return column_simulation(tmp_path, observers=observers)


def test_observers_hooks_landings_and_files(tmp_path):
    """Hooks in order, the observer's landing hit exactly, and the files written equal the
    state: series.csv = sim.rows, summary.json = sim.summary."""
    import csv
    import json
    rec = Recorder()
    sim = _column(tmp_path, [rec])
    sim.run(0.2)
    assert rec.calls[0] == ("start", False) and rec.calls[-1] == ("finish", "finished")
    assert 0.05 in rec.accepted_t and rec.accepted_t == [r["t"] for r in sim.rows[1:]]
    with open(tmp_path / "series.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == sim.columns
    for row, mem in zip(rows, sim.rows, strict=True):
        for c in sim.columns:
            assert float(row[c]) == pytest.approx(mem[c], rel=1e-11, abs=1e-300)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps_accepted"] == sim.stats.accepted == len(sim.rows) - 1
    assert summary["newton_iterations"] == sim.stats.newton_iterations
    assert summary["status"] == "finished"
    # which assembly served, and why not the pointwise one where it did not
    assert summary["assembly_skipped"] == sim.forms.pointwise_skipped
    assert summary["assembly"] == ("pointwise" if sim.forms.pointwise_skipped is None
                                   else "ngsolve")


def test_observer_state_is_part_of_the_checkpoint(tmp_path):
    """A run stopped by max_steps and resumed gives the observer back its state and the same
    rows as an uninterrupted run."""
    from ngsgel.simulation import SimulationInterrupted
    full = _column(tmp_path / "full", [Recorder()])
    full.run(0.2)
    first = _column(tmp_path / "cut", [Recorder()])
    with pytest.raises(SimulationInterrupted, match="max_steps"):
        first.run(0.2, max_steps=4)
    rec = Recorder()
    again = _column(tmp_path / "cut", [rec])
    again.run(0.2, resume=True)
    assert rec.calls[0] == ("start", True)
    assert rec.accepted_t == [r["t"] for r in full.rows[1:]]
    assert [r["t"] for r in again.rows] == [r["t"] for r in full.rows]
    assert again.rows[-1]["grand_potential"] == full.rows[-1]["grand_potential"]


def test_compile_mode_from_the_environment_and_without_a_compiler(monkeypatch):
    """NGSGEL_COMPILE sets the default; a bad value names the variable and its values; "real"
    without NGSolve's compiler wrapper falls back to Compile() with a warning."""
    from ngsgel import forms
    monkeypatch.delenv("NGSGEL_COMPILE", raising=False)
    assert forms.compile_mode() == "auto"
    monkeypatch.setenv("NGSGEL_COMPILE", "0")
    assert forms.compile_mode() is False
    monkeypatch.setenv("NGSGEL_COMPILE", "1")
    assert forms.compile_mode() is True
    monkeypatch.setenv("NGSGEL_COMPILE", "fast")
    with pytest.raises(ValueError, match="NGSGEL_COMPILE must be 'auto', 'real', '1' or '0'"):
        forms.compile_mode()
    with pytest.raises(ValueError, match="compile must be 'auto', True, False or 'real'"):
        forms.compile_mode("yes")
    monkeypatch.setattr(forms, "_find_compiler", lambda: False)
    with pytest.warns(RuntimeWarning, match="needs NGSolve's compiler wrapper ngscxx"):
        assert forms.compile_mode("real") is True


# ------------------------------------------------------------ assembly at the points
POINTWISE_CASES = [("plane_strain", "implicit"), ("axisymmetric", "implicit"),
                   ("3d", "implicit"), ("ph", "implicit"), ("plane_strain", "lagged"),
                   ("3d", "lagged"), ("layers", "implicit"), ("confined1d", "implicit"),
                   ("radial", "implicit"), ("spherical", "lagged")]


def _matrix_times(K, d):
    return (K * d).Evaluate().FV().NumPy().copy()


@pytest.mark.parametrize("case,mobility", POINTWISE_CASES)
def test_pointwise_assembly_is_the_step_forms(case, mobility):
    """ngsgel.pointwise (the integrand's derivatives at the integration points, scattered by
    the proxies' point values) gives NGSolve's residual and Newton matrix of the same step to
    round-off: charged gel in plane strain, axisymmetric and 3D, weak acid groups with φ a
    field, implicit and lagged mobility, a mesh of quadrilaterals and triangles, 1D meshes
    (confined, and radial with its weight and hoop stretch u/R) (interpreted
    here: realcompile changes only how the same CoefficientFunctions are evaluated)."""
    from ngsgel.pointwise import PointwiseAssembly, applicable
    forms, free = _state_forms(case, mobility)
    assert applicable(forms) is None
    types = {el.type for el in forms.mesh.Elements(ng.VOL)}
    assert len(types) == (2 if case == "layers" else 1)
    pw = PointwiseAssembly(forms)
    pw.build(lambda cf: cf.Compile())
    # 1D elements (9-10 dofs) take Kₑ with the whole Bₑ, the 2D/3D ones field block by block
    assert [("dense" in g) for g in pw.groups] == [forms.mesh.dim == 1] * len(pw.groups)
    for group in pw.groups:
        # the displacement's block through its scalar basis, and only it taken symmetric;
        # the potentials (one P1 basis) as one block
        first = group["blocks"][0]
        assert first.get("symmetric", False) == ("S" in first) == (forms.mesh.dim > 1)
        merged = [b for b in group["blocks"] if "S" in b and not b.get("symmetric")]
        assert len(merged) == (forms.n_mu > 1)
        if merged:
            assert merged[0]["c"].shape[0] >= forms.n_mu
    x = forms.x
    d = x.CreateVector()
    d.FV().NumPy()[:] = np.random.default_rng(7).standard_normal(len(x))

    def agree():
        ref = forms._gradient(x).FV().NumPy().copy()
        res = pw.gradient(forms.relative_to_bath(x), x.CreateVector()).FV().NumPy()
        assert np.abs(ref).max() > 0.1
        assert np.abs(res - ref).max() < 1e-14 * np.abs(ref).max()
        K = forms.linearization(x)
        Kd = _matrix_times(K, d)
        pw.matrix(forms.relative_to_bath(x), K)
        assert np.abs(_matrix_times(K, d) - Kd).max() < 1e-14 * np.abs(Kd).max()
        return res

    before = agree()
    # the diagnostics and the history load from the parts at the points: NGSolve's integrals
    # and assembly, on states that differ (old and older perturbed unlike the unknown)
    rng = np.random.default_rng(11)
    for gf in (forms.gf_old, forms.gf_older):
        gf.vec.FV().NumPy()[:] += 1e-3 * rng.standard_normal(len(x)) * free
    forms.set_step((1.7, -0.4, 0.3))
    mu_bar = [b.Get() + 0.3 for b in forms.bath_mu]
    forms._pointwise = None     # (a structure this machine compiled takes it by default)
    expected = forms.diagnostics(mu_bar)
    forms._assemble_history()
    load = forms.history.vec.FV().NumPy().copy()
    forms._pointwise = pw
    for _ in range(2):          # the old states' amounts evaluated, then kept
        got = forms.diagnostics(mu_bar)
        for key, value in expected.items():
            assert np.allclose(got[key], value, rtol=1e-13, atol=0.0), key
        forms._assemble_history()
        assert np.abs(forms.history.vec.FV().NumPy() - load).max() < 1e-14 * np.abs(load).max()
        forms.diagnostics(mu_bar)
    assert len(forms._kept_amounts) == 3
    forms._pointwise = None
    if mobility == "lagged":
        # the lagged dissipation's Hessian is re-evaluated with the step's β Δt and with
        # the state of the mobilities (here no longer homogeneous)
        forms.set_step((1.0, 0.0, 0.7))
        after_dt = agree()
        old = forms.gf_old.vec.FV().NumPy()
        old[:] += 1e-2 * np.random.default_rng(9).standard_normal(len(old)) * free
        forms.set_step((1.0, 0.0, 0.7))
        after_mob = agree()
        assert np.abs(after_dt - before).max() > 1e-6 * np.abs(before).max()
        assert np.abs(after_mob - after_dt).max() > 1e-9 * np.abs(before).max()   # ≫ round-off


def test_realcompile_forms_assemble_pointwise(monkeypatch, tmp_path):
    """compile='real' GelForms take the pointwise residual and matrix (realcompile replaced
    by Compile() here: it needs a C++ compiler and minutes): the same residual and matrix as
    the default forms at the same state, a non-finite residual at an inverted body, and the
    cases it does not serve (a global axial stretch) keep NGSolve's assembly and say why."""
    from ngsgel import forms as forms_module
    ref, free = _state_forms("plane_strain", "implicit")
    monkeypatch.setattr(forms_module, "compile_mode", lambda value=None: "real")
    # its forms' marks (compiled here by Compile(), not realcompile) in a cache of its own:
    # in the suite's, a later run of the same structure would take them as compiled
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(forms_module.GelForms, "_realcompile",
                        staticmethod(lambda cf, maxderiv=2: cf.Compile()))
    pw, _ = _state_forms("plane_strain", "implicit")
    assert pw._pointwise is not None and pw.pointwise_skipped is None
    assert ref._pointwise is None
    x = ref.x
    pw.x.data = x
    r_ref, r_pw = x.CreateVector(), x.CreateVector()
    ref.residual(x, r_ref)
    pw.residual(x, r_pw)
    a, b = r_ref.FV().NumPy(), r_pw.FV().NumPy()
    terms = np.abs(ref.history.vec.FV().NumPy()).max()    # rows are differences of these
    assert np.abs(a).max() > 1e-6 * terms
    assert np.abs(a - b).max() < 1e-13 * terms
    d = x.CreateVector()
    d.FV().NumPy()[:] = np.random.default_rng(8).standard_normal(len(x)) * free
    for _ in range(2):                   # the first call allocates, the second is pointwise
        Kd_ref, Kd_pw = _matrix_times(ref.linearization(x), d), _matrix_times(pw.linearization(x), d)
        assert np.abs(Kd_ref - Kd_pw).max() < 1e-14 * np.abs(Kd_ref).max()
    # with threads: NGSolve's TaskManager around the pointwise evaluations only (not the
    # Newton solve), the same residual and matrix
    pw.threads = ref.threads = True
    assert ref.newton_threads and not pw.newton_threads
    r_threads = x.CreateVector()
    pw.residual(x, r_threads)
    assert np.abs(r_threads.FV().NumPy() - b).max() < 1e-15 * terms
    assert np.abs(_matrix_times(pw.linearization(x), d) - Kd_pw).max() < 1e-15 * np.abs(Kd_pw).max()
    pw.gf.components[0].Set(ng.CF((-2 * ng.x, 0 * ng.y)))      # J = −1: inverted
    pw.residual(pw.x, r_pw)
    assert not np.isfinite(r_pw.FV().NumPy()).all()
    one_d, _ = _state_forms("long_cylinder", "implicit")
    assert one_d._pointwise is None and "global axial stretch" in one_d.pointwise_skipped


def test_compiled_point_forms_are_shared_where_mesh_structure_and_constants_agree(monkeypatch, tmp_path):
    """One built pointwise assembly serves every GelForms of the process on the same mesh
    with the same structure and the same constants in its code (ngsgel.pointwise.shared: a
    figure's companion runs in one process compile once): forms with other constants that
    are Parameters (D_ion, the bath, cross-diffusion on or off) share it and each gets its
    own residual and matrix
    (NGSolve's to round-off, used in turn); a lateral stretch 2e-7 apart (the same tree as
    printed: 6 digits) or another mesh builds its own."""
    import collections
    from ngsgel import forms as forms_module, pointwise
    from ngsgel.equilibrium import solve_equilibrium
    from ngsgel.inputs import salt_bath, table1_model
    from ngsgel.kinematics import Confined1D
    monkeypatch.setattr(forms_module, "compile_mode", lambda value=None: value or "real")
    # its forms' marks (compiled here by Compile(), not realcompile) in a cache of its own:
    # in the suite's, a later run of the same structure would take them as compiled
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(forms_module.GelForms, "_realcompile",
                        staticmethod(lambda cf, maxderiv=2: cf.Compile()))
    monkeypatch.setattr(pointwise, "_kept", collections.deque(maxlen=pointwise.KEPT))

    def forms(d, c_mM, lam=2.0, cells=8, compile=None, cross=True):
        model, kin = table1_model(d, cross_diffusion=cross), Confined1D(lam)
        f = forms_module.GelForms(geo.interval(1.0, cells, 5.0), model, kin,
                                  {"bottom": "fix", "top": "permeable"}, compile=compile)
        f.set_homogeneous(solve_equilibrium(model, model.bath_state(salt_bath(c_mM)), kin))
        f.set_step((1.0, 0.0, 0.3))
        x = f.x.FV().NumPy()
        f.free = np.array([f.freedofs[i] for i in range(len(x))])
        x[:] += 1e-3 * np.random.default_rng(5).standard_normal(len(x)) * f.free
        return f

    a, b, c = forms(1e-2, 50.0), forms(0.3, 300.0), forms(0.3, 300.0, cross=False)
    assert a._pointwise is not None and b._pointwise is a._pointwise
    assert c._pointwise is a._pointwise
    near, finer = forms(1e-2, 50.0, lam=2.0 + 2e-7), forms(1e-2, 50.0, cells=9)
    assert near._pointwise.fingerprint == a._pointwise.fingerprint
    assert near._pointwise is not a._pointwise and finer._pointwise is not a._pointwise
    refs = {id(a): forms(1e-2, 50.0, compile=True), id(b): forms(0.3, 300.0, compile=True),
            id(c): forms(0.3, 300.0, compile=True, cross=False)}
    d = a.x.CreateVector()
    d.FV().NumPy()[:] = np.random.default_rng(8).standard_normal(len(d)) * a.free
    for f in (a, b, c, a):
        ref = refs[id(f)]
        assert ref._pointwise is None
        r, r_ref = f.x.CreateVector(), ref.x.CreateVector()
        f.begin_solve(), ref.begin_solve()
        f.residual(f.x, r)
        ref.residual(ref.x, r_ref)
        scale = np.abs(ref.history.vec.FV().NumPy()).max()
        assert np.abs(r.FV().NumPy() - r_ref.FV().NumPy()).max() < 1e-13 * scale
        Kd, Kd_ref = _matrix_times(f.linearization(f.x), d), _matrix_times(
            ref.linearization(ref.x), d)
        assert np.abs(Kd - Kd_ref).max() < 1e-13 * np.abs(Kd_ref).max()


def test_a_narrow_band_is_factorised_by_lapack_and_solves_as_umfpack():
    """The direct solver takes LAPACK's banded LU for the 1D forms (band width 8 after
    reverse Cuthill–McKee) and gives UMFPACK's solution, 0 on the fixed dofs; a 2D mesh
    whose band is wide keeps NGSolve's UMFPACK."""
    from ngsgel.solvers import BANDED_MAX_WIDTH, BandedLU
    for case in ("confined1d", "radial"):
        forms, free = _state_forms(case)
        K = forms.linearization(forms.x)
        direct = DirectSolver()
        direct.factor(K, forms.freedofs)
        assert isinstance(direct._inv, BandedLU) and direct._inv.width <= 8
        rhs = forms.x.CreateVector()
        rhs.FV().NumPy()[:] = np.random.default_rng(3).standard_normal(len(rhs))
        a, b = rhs.CreateVector(), rhs.CreateVector()
        direct.solve(rhs, a)
        b.data = K.Inverse(forms.freedofs, inverse="umfpack") * rhs
        a, b = a.FV().NumPy(), b.FV().NumPy()
        assert np.abs(a - b).max() < 1e-10 * np.abs(b).max() and np.all(a[free == 0] == 0)
    from ngsgel.forms import GelForms
    from ngsgel.inputs import table1_model
    wide = GelForms(geo.quarter_disk(1.0, maxh=0.1), table1_model(1e-2), "plane_strain",
                    {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"})
    K = wide.linearization(wide.x)
    assert BandedLU(K, wide.freedofs).width > BANDED_MAX_WIDTH
    assert DirectSolver(own_umfpack=False)._own_lu(K, wide.freedofs) is None
    # a row of k free entries needs a half-width of (k − 1)/2, whatever the ordering: the
    # solver skips the reordering of patterns with rows of more than 2·40 + 1 (3D)
    from ngsgel.solvers import _free_block, _most_per_row
    most = _most_per_row(_free_block(K, wide.freedofs))
    assert BandedLU(K, wide.freedofs).width >= (most - 1) / 2 > 8
    forms3, _ = _state_forms("3d")
    K3 = forms3.linearization(forms3.x)
    assert _most_per_row(_free_block(K3, forms3.freedofs)) > 2 * BANDED_MAX_WIDTH + 1
    assert BandedLU(K3, forms3.freedofs).width > BANDED_MAX_WIDTH
    assert type(DirectSolver()._own_lu(K3, forms3.freedofs)).__name__ == "SparseLU"
    for case in ("confined1d", "radial"):
        forms, _ = _state_forms(case)
        K1 = forms.linearization(forms.x)
        most = _most_per_row(_free_block(K1, forms.freedofs))
        assert most <= 2 * BANDED_MAX_WIDTH + 1
        assert BandedLU(K1, forms.freedofs).width >= (most - 1) / 2


def test_umfpack_called_directly_keeps_its_analysis_and_solves_as_ngsolve():
    """A wide band takes UMFPACK through ctypes (SparseLU): the solution of NGSolve's UMFPACK
    (which refines it; SparseLU does not) to 1e-9, 0 on the fixed dofs, the symbolic
    analysis of the first matrix reused for a second matrix of the pattern (other values),
    which solves as fresh; a singular matrix solves to non-finite values (Newton rejects
    them)."""
    from ngsgel._umfpack import library
    from ngsgel.equilibrium import solve_equilibrium
    from ngsgel.forms import GelForms
    from ngsgel.inputs import salt_bath, table1_model
    from ngsgel.solvers import SparseLU
    assert library() is not None             # the wheels link UMFPACK into NGSolve's libngla
    model = table1_model(1e-2)
    forms = GelForms(geo.quarter_disk(1.0, maxh=0.2), model, "plane_strain",
                     {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"})
    forms.set_homogeneous(solve_equilibrium(model, model.bath_state(salt_bath(50.0)),
                                            forms.kin))
    forms.set_step((1.0, 0.0, 0.3))
    free = np.array(list(forms.freedofs))
    rng = np.random.default_rng(4)
    direct = DirectSolver()
    rhs = forms.x.CreateVector()
    rhs.FV().NumPy()[:] = rng.standard_normal(len(rhs))
    symbolic = None
    for shift in (0.0, 1e-2):
        forms.x.FV().NumPy()[:] += shift * rng.standard_normal(len(free)) * free
        K = forms.linearization(forms.x)
        direct.factor(K, forms.freedofs)
        assert isinstance(direct._inv, SparseLU)
        if symbolic is None:
            symbolic = direct._inv.lu._symbolic.value
        assert direct._inv.lu._symbolic.value == symbolic      # the same analysis
        a, b = rhs.CreateVector(), rhs.CreateVector()
        direct.solve(rhs, a)
        b.data = K.Inverse(forms.freedofs, inverse="umfpack") * rhs
        a, b = a.FV().NumPy(), b.FV().NumPy()
        assert np.abs(a - b).max() < 1e-9 * np.abs(b).max() and np.all(a[~free] == 0)
    K.AsVector().FV().NumPy()[:] = 0.0
    direct.factor(K, forms.freedofs)
    out = rhs.CreateVector()
    direct.solve(rhs, out)
    assert not np.all(np.isfinite(out.FV().NumPy()))


def test_auto_takes_the_pointwise_forms_where_this_machine_compiled_them(tmp_path, monkeypatch):
    """compile="auto" (the default): NGSolve's assembly until a compile='real' run has marked
    the model structure as compiled in the cache folder; then the pointwise forms, for other
    values of the constants too (the residual the default forms'; its other forms those of
    the compile='real' run), and a structure not compiled (lagged mobility here) keeps
    NGSolve's assembly."""
    from ngsgel import forms as forms_module
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(forms_module, "_find_compiler", lambda: True)
    monkeypatch.setattr(forms_module.GelForms, "_realcompile",
                        staticmethod(lambda cf, maxderiv=2: cf.Compile()))
    mesh = geo.quarter_disk(1.0, maxh=0.5)
    bcs = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}

    def forms(model, compile, mobility="implicit"):
        return forms_module.GelForms(mesh, model, "plane_strain", bcs, mobility=mobility,
                                     compile=compile)

    from ngsgel.inputs import table1_model
    first, other = table1_model(1e-2), table1_model(3e-1)
    before = forms(first, "auto")
    assert before._pointwise is None and "not compiled" in before.pointwise_skipped
    assert forms(first, "real")._pointwise is not None          # compiles and marks
    assert len(list((tmp_path / "forms").iterdir())) == 1
    after, ref = forms(other, "auto"), forms(other, True)
    assert after._pointwise is not None and after.pointwise_skipped is None
    # the other forms as the compile='real' run's (whose objects that run kept)
    assert isinstance(after.cf_model, forms_module.ParameterModel)
    assert after.cf_model.chi.Get() == other.chi and after._compile == "real"
    for f in (after, ref):
        f.gf.components[0].Set(ng.CF((0.3 * ng.x, 0.2 * ng.y)))
        f.gf.components[1].Set(-0.01 * ng.x)
        f.set_step((1.0, 0.0, 0.3))
    r_after, r_ref = after.x.CreateVector(), ref.x.CreateVector()
    after.residual(after.x, r_after)
    ref.residual(ref.x, r_ref)
    a, b = r_ref.FV().NumPy(), r_after.FV().NumPy()
    assert np.abs(a).max() > 1e-3 and np.abs(a - b).max() < 1e-13 * np.abs(a).max()
    assert "not compiled" in forms(other, "auto", "lagged").pointwise_skipped


def test_realcompiled_code_is_the_same_for_every_value_of_the_constants(monkeypatch, tmp_path):
    """With compile='real' the integrands hold the material constants as Parameters
    (forms.ParameterModel): two models that differ in every constant (NΩ, χ, τ, pKa, the
    diffusivities; C_f for the charged gel) give the same expression trees, so one compiled
    code serves both (a Parameter prints without its value, a constant with it: with numbers
    the trees differ). The values are the model's: a Parameter holds each constant."""
    import ngsgel as g
    from ngsgel import forms as forms_module
    from ngsgel.inputs import table1_gel
    monkeypatch.setattr(forms_module, "compile_mode", lambda value=None: value)
    # its forms' marks (compiled here by Compile(), not realcompile) in a cache of its own:
    # in the suite's, a later run of the same structure would take them as compiled
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(forms_module.GelForms, "_realcompile",
                        staticmethod(lambda cf, maxderiv=2: cf))
    mesh = geo.quarter_disk(1.0, maxh=0.5)
    bcs = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}

    def ph(chi, N_Omega, tau, pKa, D):
        gel = g.Gel(N_Omega=N_Omega, chi=chi, ionizable_mM=tau, pKa=pKa, z_f=-1, D1=1e-9)
        return g.Model(gel, (g.Species("H", 1, 9.3e-9 * D), g.Species("Na", 1, 1e-10 * D),
                             g.Species("Cl", -1, 2e-10 * D), g.Species("OH", -1, 5e-10 * D)))

    def charged(C_f, D):
        gel = table1_gel()
        gel = g.Gel(N_Omega=gel.N_Omega, chi=gel.chi, C_f_mM=C_f, z_f=-1, D1=gel.D1)
        return g.Model(gel, (g.Species("Na", 1, 1e-10 * D), g.Species("Cl", -1, 2e-10 * D)))

    def trees(model, mobility, compile):
        forms = forms_module.GelForms(mesh, model, "plane_strain", bcs, mobility=mobility,
                                      compile=compile)
        if compile == "real":
            assert forms._pointwise is not None
            for name in ("N_Omega", "chi", "C_f", "tau", "Ka"):
                if getattr(model, name) is not None:
                    assert getattr(forms.cf_model, name).Get() == getattr(model, name)
            assert [d.Get() for d in forms.cf_model.d] == list(model.d)
            parts = [forms._pointwise.g_tree, forms._pointwise.H_tree, forms._pointwise.A_tree]
        else:
            parts = list(forms._integrands(forms.X.TrialFunction(), forms.X.TestFunction()))
            parts = [parts[0] if parts[2] is None else parts[0] + parts[2], parts[1]]
        return [str(cf) for cf in parts + forms.state_cf(forms.gf_old)["C"] if cf is not None]

    pairs = [(ph(0.3, 0.01, 500.0, 4.5, 1.0), ph(0.35, 0.02, 400.0, 5.0, 2.0), "lagged"),
             (charged(120.0, 1.0), charged(80.0, 3.0), "implicit")]
    for a, b, mobility in pairs:
        assert trees(a, mobility, "real") == trees(b, mobility, "real")
        numbers_a, numbers_b = trees(a, mobility, True), trees(b, mobility, True)
        assert numbers_a[0] != numbers_b[0]         # the integrand's literals


def test_compiled_objects_serve_the_same_code_later_in_a_process(tmp_path, monkeypatch):
    """NGSolve numbers the addresses in realcompiled code on over the process's earlier
    realcompiles; ngsgel._compiler renumbers them, so that the same CoefficientFunction's
    code, compiled after others, is the kept object (one object here, not one per compile),
    and each compiled copy reads its own Parameters and GridFunctions (real compiler)."""
    from ngsgel import _compiler
    if _compiler._real_tools() is None or _compiler._cxx() is None:
        pytest.skip("no NGSolve compiler (ngscxx) here")
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", os.environ["PATH"])
    assert _compiler.use_cached_compiler()
    mesh = geo.quarter_disk(1.0, maxh=0.5)
    V = ng.H1(mesh, order=1)
    other = ng.GridFunction(V)
    other.Set(1.0)
    (ng.sin(other) * ng.x).Compile(realcompile=True, wait=True)    # the numbers go on
    point = mesh(0.5, 0.25)
    for value in (2.0, 3.0, 5.0):
        p, q, gf = ng.Parameter(value), ng.Parameter(10 * value), ng.GridFunction(V)
        gf.Set(value)
        cf = (p * ng.x + q * ng.y + gf * gf).Compile(realcompile=True, wait=True)
        assert cf(point) == pytest.approx(0.5 * value + 2.5 * value + value ** 2, rel=1e-13)
    assert len(os.listdir(tmp_path / "cache" / "objects")) == 2


def test_compiler_wrappers_keep_the_generated_objects(tmp_path, monkeypatch):
    """ngsgel._compiler's ngscxx compiles a generated file once and copies it in a later run,
    compiles the address file (no #include) with the plain compiler, and ngsld links with
    NGSolve's link arguments, all without the wheel's scripts (stand-ins here that log their
    calls)."""
    import subprocess
    import sys
    from ngsgel import _compiler
    log = tmp_path / "calls.log"
    stand_in = ("#!{py}\nimport sys\nopen({log!r}, 'a').write({name!r} + ' ' + ' '.join("
                "sys.argv[1:]) + '\\n')\nargs = sys.argv[1:]\nif '-o' in args:\n"
                "    open(args[args.index('-o') + 1], 'w').write({name!r} + ':' + "
                "open(args[args.index('-c') + 1]).read() if '-c' in args else 'linked')\n")
    tools = []
    for name in ("real-ngscxx", "real-ngsld", "c++"):
        path = tmp_path / name
        path.write_text(stand_in.format(py=sys.executable, log=str(log), name=name))
        path.chmod(0o755)
        tools.append(str(path))
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", os.environ["PATH"])
    monkeypatch.setattr(_compiler, "_real_tools", lambda: tools[:2])
    monkeypatch.setattr(_compiler, "_cxx", lambda: tools[2])
    assert _compiler.use_cached_compiler()
    assert os.environ["PATH"].split(os.pathsep)[0] == str(tmp_path / "cache" / "bin")

    def compile_in(folder, code):
        folder.mkdir()
        (folder / "code_0.cpp").write_text(code)
        subprocess.run(["ngscxx", "-c", "code_0.cpp", "-o", "code_0.o"], cwd=folder, check=True)
        return (folder / "code_0.o").read_text()

    generated = "#include<coefficient.hpp>\nvoid f() {}\n"
    first = compile_in(tmp_path / "run1", generated)
    assert first == "real-ngscxx:" + generated
    assert compile_in(tmp_path / "run2", generated) == first          # copied, not compiled
    assert log.read_text().count("real-ngscxx") == 1
    compile_in(tmp_path / "run3", generated + "// changed\n")          # another source
    assert log.read_text().count("real-ngscxx") == 2
    assert compile_in(tmp_path / "run4", "void * p = 0;\n").startswith("c++:")
    subprocess.run(["ngsld", "-shared", "code_0.o", "-o", "library.so"], cwd=tmp_path / "run4",
                   check=True)
    import ngsolve.config
    link = log.read_text().splitlines()[-1]
    assert link == " ".join(["c++"] + ngsolve.config.get_link_lib_args().split()
                            + ["-shared", "code_0.o", "-o", "library.so"])
    assert "real-ngsld" not in log.read_text()


def test_compiler_without_a_cache_folder_uses_the_wheels_scripts(tmp_path, monkeypatch):
    """Where the cache folder cannot be made (here: a file is in its place), the wheel's own
    ngscxx and ngsld serve, found beside the interpreter, without caching."""
    import sys
    from ngsgel import _compiler
    blocked = tmp_path / "cache"
    blocked.write_text("a file, not a folder")
    monkeypatch.setenv("NGSGEL_CACHE_DIR", str(blocked))
    monkeypatch.setenv("PATH", os.environ["PATH"])
    tools = [tmp_path / "ngscxx", tmp_path / "ngsld"]
    for tool in tools:
        tool.write_text("#!/bin/sh\n")
    monkeypatch.setattr(_compiler, "_real_tools", lambda: [str(t) for t in tools])
    monkeypatch.setattr(_compiler, "_cxx", lambda: "c++")
    assert _compiler.use_cached_compiler()
    path = os.environ["PATH"].split(os.pathsep)
    assert path[0] == os.path.dirname(os.path.abspath(sys.executable))
    assert not any(p.startswith(str(blocked)) for p in path)
