"""Reference solver A: the laterally confined 1D column (paper Sec. 5.3, Eqs. 55–58).

numpy/scipy only.  The constitutive law is *not* written here: every concentration,
osmotic pressure and mobility comes from :mod:`ngsgel.material`.

Problem (dimensionless, docs/theory.md §1): dry coordinate Z in [0, 1], F = diag(λf, λf, λz).
Z = 0 is fixed and impermeable, Z = 1 traction free and permeable (μ_k = μ̄_k of the new
bath for t > 0).  With no body force and a free top, σ_zz = 0 everywhere, so the
mechanics is local: in every cell J solves

    Π(J, μ) = NΩ (λz² − 1)/J,      λz = J/λf²                          (Eq. 56)

Mass balance of species k (solvent first, then the solutes in ``model.names`` order):

    ∂C_k/∂t + ∂Flux_k/∂Z = 0,   Flux_k = −Σ_l L_kl(C) λz⁻² ∂μ_l/∂Z       (Eqs. 57–58)

Discretisation (method of lines, cell-centred finite volumes on a graded grid):

* unknowns per cell i: μ_k − μ̄_k (k = 0 … n, cell values, relative to the new bath so
  that differences carry no round-off of |μ̄|) and J_i.  The local mechanics is an
  algebraic equation per cell: the system is a DAE, together with the zero-current
  constraint hidden in the singular ∂C/∂μ (see :func:`charge_row`);
* interior face i+1/2: L from ``material.onsager_coefficients`` at the arithmetic mean of
  the neighbouring cells' nominal concentrations, 1/λz² at the mean of their λz, ∂μ/∂Z by
  the difference quotient over the distance between the cell centres;
* top face Z = 1: the same with the half-cell distance to the Dirichlet value μ̄ and the
  mean of the last cell's state and the boundary state (μ̄, J_b); J_b is the equilibrium J
  of the new bath (the boundary point is stress free and at μ̄, so its local mechanics gives
  exactly the homogeneous-equilibrium J);
* bottom face Z = 0: zero flux.

The homogeneous equilibrium with the new bath is an exact discrete steady state.  The grid
(:func:`graded_nodes`) is uniform in the lower half of the cells and geometrically graded in
the upper half toward the permeable face, ``grading`` = largest/smallest cell (default 1e4:
the smallest cell ~1e-6 at 200 cells resolves the ion boundary layer √(d t)/λz from
t ~ 1e-7 on); it is a fixed map of a uniform grid, so doubling ``n_cells`` halves every
cell and refinement studies are clean.  Measured: second order in space (errors ÷ 4 per
doubling), second order in time per step (BDF2; with error-per-step control the global
error scales as rtol^(2/3)).

Time integration: :func:`integrate` — variable-step BDF2 after one backward-Euler start
step of size ``first_step`` at the bath jump, simplified Newton on the whole residual with
a block-banded Jacobian from complex-step differentiation with a column colouring (one
batched residual evaluation per Jacobian, exact to round-off), LAPACK band LU, local error
control on the nominal concentrations of all species (this includes J through C1 = J − 1),
dense (quadratic) output at requested times.  The boundary influx is time-integrated with
the same BDF weights as the cell amounts, so that amount(t) − amount(0) = ∫ influx dt holds
to the Newton tolerance (discrete conservation).

The generic pieces (:class:`BandedProblem`, :func:`integrate`, :func:`charge_row`) are
shared with :mod:`ngsgel.reference.radial`.
"""
from dataclasses import dataclass, field
import time as _time

import numpy as np
from scipy.linalg import lapack as _lapack

from .. import material
from ..equilibrium import solve_equilibrium


# ----------------------------------------------------------------------------------------
# grids
# ----------------------------------------------------------------------------------------
def graded_nodes(n_cells, grading, fraction=0.5):
    """Nodes 0 = Z_0 < … < Z_n = 1: uniform, then graded geometrically toward Z = 1.

    A fixed map of a uniform ξ grid: the cell-size density is h(ξ) ∝ g^{−max(0, 1 − (1−ξ)/f)}
    with g = ``grading`` (ratio of the largest to the smallest cell) and f = ``fraction``
    (share of the cells in the geometric layer at Z = 1): uniform cells for ξ < 1 − f, then
    sizes shrinking by the constant ratio g^{1/(f n)} per cell toward the permeable face.
    Doubling ``n_cells`` halves every cell, so refinement studies are clean.
    """
    if not (isinstance(n_cells, (int, np.integer)) and n_cells >= 2):
        raise ValueError(f"n_cells must be an integer >= 2, got {n_cells!r}")
    if not grading >= 1.0:
        raise ValueError(f"grading (largest/smallest cell) must be >= 1, got {grading!r}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction (share of graded cells) must be in (0, 1], got {fraction!r}")
    xi = np.linspace(0.0, 1.0, int(n_cells) + 1)
    a = np.log(grading)
    if a < 1e-12:
        return xi
    f = fraction
    # I(ξ) = ∫_0^ξ h: ξ on the uniform part, then (1 − f) + f/a (e^{−a} ... ) on the layer
    u = 1.0 - xi
    layer = (1.0 - f) + f / a * (np.exp(-a) * (np.exp(a) - np.exp(a * np.minimum(u, f) / f)))
    I = np.where(xi <= 1.0 - f, xi, layer)
    Z = I / ((1.0 - f) + f / a * (1.0 - np.exp(-a)))
    Z[0], Z[-1] = 0.0, 1.0
    return Z


def charge_row(model):
    """Species index (solvent = 0) whose mass balance is replaced by the charge balance.

    Electroneutrality makes Σ_m z_m C_m = −z_f C_f identically, so the combination
    Σ_m z_m (mass balance of m) has no accumulation: it is the algebraic constraint
    div(current) = 0 that fixes the gauge of the electrochemical potentials (shifting every
    μ_m by z_m δ changes no concentration: ∂C/∂μ is singular).  Written with the
    accumulation it is a difference of huge numbers at small Δt (∝ h C/Δt) and leaves the
    gauge undetermined at round-off level; so the first ion's row is replaced by
    Σ_m z_m (flux part of row m), without accumulation — an invertible row transformation
    of the same discrete equations.  None for a model without ions.
    """
    for m, z in enumerate(model.z):
        if z != 0:
            return 1 + m
    return None


def apply_charge_row(model, M, G, row, offset=0):
    """Replace species row ``row`` of (M, G) (arrays (..., N, nb), species columns starting at
    ``offset``) by the charge balance: M_row = 0, G_row = Σ_m z_m G_m.  In place."""
    if row is None:
        return
    comb = 0.0
    for m, z in enumerate(model.z):
        if z != 0:
            comb = comb + z * G[..., offset + 1 + m]
    G[..., offset + row] = comb
    M[..., offset + row] = 0.0


# ----------------------------------------------------------------------------------------
# generic DAE integrator:  d/dt M(x) + G(x) = 0   (BDF2, Newton, coloured complex-step Jacobian)
# ----------------------------------------------------------------------------------------
def require_paper_model(model):
    """The finite-volume references implement THEORY's model as the paper has it: monovalent
    ions and strong groups (φ in closed form) and the "current" mobility law."""
    if not model.closed_form or model.mobility_law != "current":
        raise ValueError("the finite-volume reference solvers need monovalent ions, strong "
                         "fixed groups and mobility_law='current' (got closed_form = "
                         f"{model.closed_form}, mobility_law = {model.mobility_law!r})")


class BandedProblem:
    """Interface of a semi-discrete problem  d/dt M(x) + G(x) = 0  for :func:`integrate`.

    The unknown is an array x of shape (N, nb) (N blocks of nb unknowns); every residual
    row block k depends only on the blocks j with |j − k| <= ``bandwidth``.  ``evaluate``
    must accept a leading batch axis (x of shape (..., N, nb)) and complex values (the
    Jacobian is formed by complex-step differentiation, so only analytic operations).

    evaluate(x)        -> (M, G, influx): M, G of shape (..., N, nb) (M = 0 on algebraic
                          rows), influx (..., n_species): boundary influx (amount per time)
    observed(x)        -> (N, ny) quantities for the local error estimate (real x)
    outputs(x)         -> dict name -> float or 1-D array (real x), interpolated to t_out
    update_norm(dx, x) -> float, Newton convergence measure
    admissible(x)      -> bool (e.g. J > 1 everywhere)
    """
    bandwidth = 1


def _bdf_coeffs(h, h_prev):
    """Variable-step BDF2 weights: y'(t_{n+1}) ≈ c0 y_{n+1} + c1 y_n + c2 y_{n−1}."""
    H = h + h_prev
    return 1.0 / h + 1.0 / H, -H / (h * h_prev), h / (h_prev * H)


class _BandedJacobian:
    """Complex-step Jacobian of a block-banded residual with a block colouring of period
    2w+1 (all colours in one batched evaluation), stored in LAPACK band format and
    factorised by dgbtrf (LU with partial pivoting)."""

    def __init__(self, N, nb, w):
        self.N, self.nb, self.w = N, nb, w
        self.P = P = min(2 * w + 1, N)
        self.kl = self.ku = min((w + 1) * nb - 1, N * nb - 1)
        k, j, a, v = np.meshgrid(np.arange(N), np.arange(-w, w + 1), np.arange(nb),
                                 np.arange(nb), indexing="ij")
        j = k + j
        keep = (j >= 0) & (j < N)
        k, j, a, v = k[keep], j[keep], a[keep], v[keep]
        rows, cols = k * nb + a, j * nb + v
        self.bidx, self.kk, self.aa = (j % P) * nb + v, k, a
        self.brow = self.kl + self.ku + rows - cols
        self.bcol = cols
        self.n = N * nb
        self.seed = np.zeros((P * nb, N, nb), complex)
        for c in range(P):
            for vv in range(nb):
                self.seed[c * nb + vv, c::P, vv] = 1.0

    def evaluate(self, fun, x, eps=1e-30):
        """Residual (real, shaped like x) and the LU factors of the Jacobian (None if singular)."""
        R = fun(x[None, :, :] + 1j * eps * self.seed)
        r = R[0].real.copy()
        D = R.imag / eps
        ab = np.zeros((2 * self.kl + self.ku + 1, self.n))
        ab[self.brow, self.bcol] = D[self.bidx, self.kk, self.aa]
        if not np.all(np.isfinite(ab)):
            return r, None
        lu, piv, info = _lapack.dgbtrf(ab, self.kl, self.ku)
        if info != 0:
            return r, None
        return r, (lu, piv)

    def solve(self, factors, b):
        lu, piv = factors
        x, _ = _lapack.dgbtrs(lu, self.kl, self.ku, b, piv)
        return x


class StepFailure(RuntimeError):
    """The integrator could not continue (step-size underflow or too many steps)."""


@dataclass
class Stats:
    """Integrator statistics."""
    steps: int = 0
    rejected_error: int = 0
    rejected_newton: int = 0
    newton_iterations: int = 0
    jacobians: int = 0
    wall_time: float = 0.0
    h_min: float = np.inf
    h_max: float = 0.0


def integrate(problem, x0, t_end, *, rtol=1e-4, atol=1e-8, first_step=1e-8, t_out=None,
              max_growth=2.0, newton_tol=1e-10, newton_maxit=20, max_steps=100000,
              keep_steps=False):
    """Integrate d/dt M(x) + G(x) = 0 from t = 0 (state ``x0``) to ``t_end``.

    Variable-step BDF2 started by one implicit-Euler step of size ``first_step`` (the second
    step has the same size; from the third on the error control decides).  Local error
    estimate |y'''| h (h + h_prev) / (6 c0) — the leading term of the variable-step BDF2
    local error, c0 = 1/h + 1/(h + h_prev) — with y'''/6 from the third divided difference
    of the observed quantities over the last four states; max norm weighted by
    atol + rtol·|y|; step factor 0.9·err^(−1/3) in [0.2, ``max_growth``] (BDF2 is
    zero-stable for ratios < 1 + √2).  Simplified Newton: Jacobian and LU at the predictor,
    re-formed when the contraction θ is poor; converged when θ/(1 − θ)·|dx| < ``newton_tol``.
    A failed Newton (no convergence, non-finite values, inadmissible state) retries the step
    4× smaller.

    Returns (t, outputs, Q, stats, steps, x_end): ``outputs`` at ``t_out`` (quadratic
    interpolation over the last three accepted states) or at every accepted step when
    ``t_out`` is None, as a dict of arrays; ``Q`` the time-integrated boundary influx of each
    species at the same times, accumulated with the same BDF weights as the amounts (so
    amount(t) − amount(0) = Q(t) to the Newton tolerance); with ``keep_steps`` also the
    accepted-step history (t, outputs).
    """
    wall0 = _time.perf_counter()
    x0 = np.array(x0, float)
    N, nb = x0.shape
    jac = _BandedJacobian(N, nb, problem.bandwidth)
    stats = Stats()
    if t_out is not None:
        t_out = np.sort(np.atleast_1d(np.asarray(t_out, float)))
        if t_out.size and (t_out[0] < 0 or t_out[-1] > t_end * (1 + 1e-14)):
            raise ValueError(f"t_out must lie in [0, t_end = {t_end:g}]")

    M0, _, F0 = problem.evaluate(x0)
    ts, xs, Ms = [0.0], [x0], [M0]
    Ys = [problem.observed(x0)]
    Qs = [np.zeros(np.shape(F0))]
    template = problem.outputs(x0)
    Os = [_flatten(template)]
    out_t, out_vals, out_Q = [], [], []
    i_out = 0

    def emit(t_hi):
        nonlocal i_out
        if t_out is None:
            out_t.append(ts[-1]); out_vals.append(Os[-1]); out_Q.append(Qs[-1])
            return
        while i_out < t_out.size and t_out[i_out] <= t_hi * (1 + 1e-14):
            m = min(len(ts), 3)
            wts = _lagrange_weights(ts[-m:], t_out[i_out])
            out_t.append(t_out[i_out])
            out_vals.append(sum(w * o for w, o in zip(wts, Os[-m:])))
            out_Q.append(sum(w * q for w, q in zip(wts, Qs[-m:])))
            i_out += 1

    emit(0.0)
    steps_t, steps_o = [0.0], [Os[0]]
    t, h, n_acc = 0.0, float(first_step), 0
    while t < t_end * (1 - 1e-14):
        if stats.steps + stats.rejected_error + stats.rejected_newton > max_steps:
            raise StepFailure(f"more than {max_steps} steps at t = {t:.6g}")
        if t + h > t_end * (1 - 1e-12):
            h = t_end - t
        if n_acc == 0:
            c = (1.0 / h, -1.0 / h, 0.0)
            Mhist = -Ms[-1] / h
        else:
            c = _bdf_coeffs(h, ts[-1] - ts[-2])
            Mhist = c[1] * Ms[-1] + c[2] * Ms[-2]
        c0 = c[0]
        m = min(len(ts), 3)            # predictor: extrapolation through ≤ 3 accepted states
        wts = _lagrange_weights(ts[-m:], t + h)
        xp = sum(w * xx for w, xx in zip(wts, xs[-m:]))
        if not problem.admissible(xp):
            xp = xs[-1].copy()

        def fun(X):
            M, G, _ = problem.evaluate(X)
            return c0 * M + Mhist + G

        x, ok = _newton(fun, jac, xp, problem, stats, newton_tol, newton_maxit)
        if not ok and m > 1:           # retry from the last accepted state
            x, ok = _newton(fun, jac, xs[-1].copy(), problem, stats, newton_tol, newton_maxit)
        if not ok:
            stats.rejected_newton += 1
            h *= 0.25
            if h < 1e-14 * max(t, 1e-290):
                raise StepFailure(f"step size underflow at t = {t:.6g} (h = {h:.3g})")
            continue

        Y = problem.observed(x)
        err = 0.0
        if n_acc >= 2:
            dd3 = _divided_difference3(ts[-3:] + [t + h], Ys[-3:] + [Y])
            lte = np.abs(dd3) * h * (h + ts[-1] - ts[-2]) / c0
            err = float(np.max(lte / (atol + rtol * np.maximum(np.abs(Y), np.abs(Ys[-1])))))
        if err > 1.0:
            stats.rejected_error += 1
            h *= max(0.2, 0.9 * err ** (-1.0 / 3.0))
            continue

        stats.steps += 1
        stats.h_min, stats.h_max = min(stats.h_min, h), max(stats.h_max, h)
        Mx, _, F = problem.evaluate(x)
        F = np.asarray(F, float)
        Q = Qs[-1] + h * F if n_acc == 0 else (F - c[1] * Qs[-1] - c[2] * Qs[-2]) / c0
        t = t + h
        ts.append(t); xs.append(x); Ms.append(Mx); Ys.append(Y); Qs.append(Q)
        Os.append(_flatten(problem.outputs(x)))
        for lst in (ts, xs, Ms, Ys, Qs, Os):
            if len(lst) > 4:
                del lst[0]
        n_acc += 1
        emit(t)
        if keep_steps:
            steps_t.append(t); steps_o.append(Os[-1])
        if n_acc == 1:
            grow = 1.0
        elif err > 0.0:
            grow = min(max_growth, max(0.2, 0.9 * err ** (-1.0 / 3.0)))
        else:
            grow = max_growth
        h *= grow

    stats.wall_time = _time.perf_counter() - wall0
    outputs = _unflatten(np.asarray(out_vals), template)
    steps = None
    if keep_steps:
        steps = (np.asarray(steps_t), _unflatten(np.asarray(steps_o), template))
    return np.asarray(out_t), outputs, np.asarray(out_Q), stats, steps, xs[-1]


def _newton(fun, jac, x, problem, stats, tol, maxit):
    """Simplified Newton from x; returns (x, converged)."""
    x = x.copy()
    factors, norm_prev, fresh = None, None, False
    for _ in range(maxit):
        with np.errstate(all="ignore"):
            if factors is None:
                r, factors = jac.evaluate(fun, x)
                stats.jacobians += 1
                fresh = True
                if factors is None:
                    return x, False
            else:
                r = fun(x)
                fresh = False
            stats.newton_iterations += 1
            if not np.all(np.isfinite(r)):
                return x, False
            dx = jac.solve(factors, -r.ravel()).reshape(x.shape)
        if not np.all(np.isfinite(dx)):
            return x, False
        x = x + dx
        if not problem.admissible(x):
            return x, False
        nrm = problem.update_norm(dx, x)
        if nrm < 1e-3 * tol:
            return x, True
        if norm_prev is not None:
            theta = nrm / norm_prev
            if theta < 1.0 and theta / (1.0 - theta) * nrm < tol:
                return x, True
            if theta > 0.5:
                if fresh:
                    if theta >= 1.0:
                        return x, False
                else:                    # slow contraction with an old Jacobian: refresh
                    factors = None
        norm_prev = nrm
    return x, False


def _lagrange_weights(tt, tq):
    w = []
    for i, ti in enumerate(tt):
        p = 1.0
        for j, tj in enumerate(tt):
            if j != i:
                p *= (tq - tj) / (ti - tj)
        w.append(p)
    return w


def _divided_difference3(tt, ys):
    d = list(ys)
    for level in range(1, 4):
        d = [(d[i + 1] - d[i]) / (tt[i + level] - tt[i]) for i in range(len(d) - 1)]
    return d[0]


def _flatten(out):
    return np.concatenate([np.atleast_1d(np.asarray(v, float)).ravel() for v in out.values()])


def _unflatten(vals, template):
    res, i = {}, 0
    vals = np.atleast_2d(vals)
    for k, v in template.items():
        n = np.atleast_1d(np.asarray(v)).size
        res[k] = vals[:, i] if np.ndim(v) == 0 else vals[:, i:i + n]
        i += n
    return res


# ----------------------------------------------------------------------------------------
# the confined column
# ----------------------------------------------------------------------------------------
class Confined1DProblem(BandedProblem):
    """Semi-discrete confined column; block i = (μ_0 − μ̄_0, …, μ_n − μ̄_n, J) of cell i.

    Rows of block i: mass balance of each species (the first ion's row replaced by the
    charge balance, :func:`charge_row`), then the local mechanics (Π − Π_mech)/NΩ = 0.
    """
    bandwidth = 1

    def __init__(self, model, bath1_state, J_boundary, lambda_f, nodes):
        require_paper_model(model)
        self.model = model
        self.ns = 1 + model.n_solutes
        self.nb = self.ns + 1
        self.lf2 = float(lambda_f) ** 2
        self.Z = np.asarray(nodes, float)
        self.h = np.diff(self.Z)
        self.Zc = 0.5 * (self.Z[1:] + self.Z[:-1])
        self.dZ = np.diff(self.Zc)                  # centre-to-centre distances
        self.dZb = 1.0 - self.Zc[-1]                # half cell to the top face
        self.mu_b = np.asarray(bath1_state.mu, float)
        self.J_b = float(J_boundary)
        self.C_b = [float(v) for v in
                    material.nominal_concentrations(self.J_b, list(self.mu_b), model)]
        self.lz_b = self.J_b / self.lf2
        self.qrow = charge_row(model)

    def state(self, x):
        """(μ list, J, C list) of the cells."""
        mu = [x[..., k] + self.mu_b[k] for k in range(self.ns)]
        J = x[..., self.ns]
        return mu, J, material.nominal_concentrations(J, mu, self.model)

    def evaluate(self, x):
        ns, model = self.ns, self.model
        mu, J, C = self.state(x)
        lz = J / self.lf2
        w = [x[..., k] for k in range(ns)]          # μ − μ̄
        dtype = np.result_type(x, float)
        # interior faces
        Cf = [0.5 * (Ck[..., 1:] + Ck[..., :-1]) for Ck in C]
        gf = 1.0 / (0.5 * (lz[..., 1:] + lz[..., :-1])) ** 2
        dmu = [(wk[..., 1:] - wk[..., :-1]) / self.dZ for wk in w]
        L = material.onsager_coefficients(Cf, model)
        # top face: half cell to the Dirichlet value; state = mean of last cell and boundary
        Cb = [0.5 * (Ck[..., -1] + cb) for Ck, cb in zip(C, self.C_b)]
        gb = 1.0 / (0.5 * (lz[..., -1] + self.lz_b)) ** 2
        dmub = [-wk[..., -1] / self.dZb for wk in w]
        Lb = material.onsager_coefficients(Cb, model)
        M = np.zeros(x.shape, dtype)
        G = np.zeros(x.shape, dtype)
        Fb = np.zeros(x.shape[:-2] + (ns,), dtype)
        for k in range(ns):
            Fi = -gf * sum(L[k][l] * dmu[l] for l in range(ns))
            Fb[..., k] = -gb * sum(Lb[k][l] * dmub[l] for l in range(ns))
            G[..., :-1, k] += Fi                    # F_{i+1/2} − F_{i−1/2}
            G[..., 1:, k] -= Fi
            G[..., -1, k] += Fb[..., k]
            M[..., k] = self.h * C[k]
        G[..., ns] = (material.osmotic_pressure(J, mu, model)
                      - model.N_Omega * (lz * lz - 1.0) / J) / model.N_Omega
        apply_charge_row(model, M, G, self.qrow)
        return M, G, -Fb

    def observed(self, x):
        return np.stack([np.asarray(c, float) for c in self.state(x)[2]], axis=-1)

    def outputs(self, x):
        _, J, C = self.state(x)
        out = {"u_top_abs": float(np.sum(self.h * (J / self.lf2 - 1.0)))}
        for k in range(self.ns):
            out[f"amount{k}"] = float(np.sum(self.h * C[k]))
        return out

    def update_norm(self, dx, x):
        return max(float(np.max(np.abs(dx[:, :self.ns]))),
                   float(np.max(np.abs(dx[:, self.ns]) / x[:, self.ns])))

    def admissible(self, x):
        return bool(np.all(np.isfinite(x)) and np.all(x[:, self.ns] > 1.0))


@dataclass
class Confined1DResult:
    """Output of :func:`solve_confined1d` (dimensionless: lengths / L0, time / (L0²/D1)).

    t            output times
    u_top        free-end displacement from the initial equilibrium, ∫(λz − 1)dZ − (λz0 − 1)
    amounts      dict species -> ∫ C_k dZ (nominal amount per dry cross-section, 1/Ω units)
    influx       dict species -> ∫_0^t (influx through Z = 1) dt (BDF weights of the scheme)
    u_inf        λz∞ − λz0 from :func:`ngsgel.solve_equilibrium` with the new bath
    lambda_z0, lambda_z_inf
    nodes        the dry grid
    stats        integrator statistics (steps, rejections, Newton iterations, wall time)
    state        final unknowns (n_cells, n_species + 1): μ_k − μ̄_k (new bath), J per cell
    steps        with keep_steps: {"t", "u_top"} at every accepted step
    """
    t: np.ndarray
    u_top: np.ndarray
    amounts: dict
    influx: dict
    u_inf: float
    lambda_z0: float
    lambda_z_inf: float
    nodes: np.ndarray
    stats: Stats
    state: np.ndarray = None
    names: tuple = ()
    steps: dict = field(default=None)

    @property
    def max_swell(self):
        """max over t of u_top (> 0: the gel first swells although it ends shrunk)."""
        return float(np.max(self.u_top))


def solve_confined1d(model, bath0, bath1, lambda_f=2.0, n_cells=200, grading=1e4,
                     t_end=1e6, rtol=1e-5, atol=1e-8, t_out=None, first_step=1e-8,
                     newton_tol=1e-10, keep_steps=False):
    """Transient confined-column swelling after the bath switches from ``bath0`` to ``bath1``.

    The gel starts in homogeneous equilibrium with ``bath0`` (``solve_equilibrium(...,
    'confined1d', lambda_f=...)``); at t = 0+ the top face sees ``bath1``.  ``t_out``:
    output times (default: every accepted step); ``grading``: largest/smallest cell ratio
    (smallest cells at the permeable face); ``rtol``/``atol``: local error tolerances on the
    nominal concentrations.  Returns a :class:`Confined1DResult`.  Scheme: module docstring.
    """
    s1 = model.bath_state(bath1)
    eq0 = solve_equilibrium(model, bath0, "confined1d", lambda_f=lambda_f)
    eq1 = solve_equilibrium(model, s1, "confined1d", lambda_f=lambda_f)
    nodes = graded_nodes(n_cells, grading)
    prob = Confined1DProblem(model, s1, eq1.J, lambda_f, nodes)
    x0 = np.empty((n_cells, prob.nb))
    x0[:, :prob.ns] = np.asarray(eq0.mu, float) - prob.mu_b
    x0[:, prob.ns] = eq0.J
    t, out, Q, stats, steps, xend = integrate(prob, x0, t_end, rtol=rtol, atol=atol,
                                              first_step=first_step, t_out=t_out,
                                              newton_tol=newton_tol, keep_steps=keep_steps)
    names = ("solvent",) + tuple(model.names)
    lz0 = eq0.free_stretch
    res = Confined1DResult(
        t=t, u_top=out["u_top_abs"] - (lz0 - 1.0),
        amounts={n: out[f"amount{k}"] for k, n in enumerate(names)},
        influx={n: Q[:, k] for k, n in enumerate(names)},
        u_inf=eq1.free_stretch - lz0, lambda_z0=lz0, lambda_z_inf=eq1.free_stretch,
        nodes=nodes, stats=stats, state=xend, names=names)
    if keep_steps:
        ts, so = steps
        res.steps = {"t": ts, "u_top": so["u_top_abs"] - (lz0 - 1.0)}
    return res
