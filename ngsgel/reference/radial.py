"""Reference solver B: the radial plane-strain disk — the axon (paper Sec. 5.1, Eqs. 41–47).

numpy/scipy only; the constitutive law comes from :mod:`ngsgel.material` (concentrations,
osmotic pressure, mobilities), nothing is re-derived here.

Problem (dimensionless: R / R0, t / (R0²/D1)): dry disk 0 <= R <= 1, r(R) the current
radius, F = diag(λR, λΘ, 1) with λR = dr/dR, λΘ = r/R, J = λR λΘ.

    P_R = NΩ(λR − 1/λR) − Π J/λR,   P_Θ = NΩ(λΘ − 1/λΘ) − Π J/λΘ,   Π = Π(J, μ)   (Eq. 42)
    dP_R/dR + (P_R − P_Θ)/R = 0   ⇔   d(R P_R)/dR = P_Θ                             (Eq. 45)
    ∂C_k/∂t + (1/R) ∂(R Flux_k)/∂R = 0,  Flux_k = −Σ_l L_kl λR⁻² ∂μ_l/∂R          (Eqs. 46–47)

R = 0: r = 0 and zero flux; R = 1: μ_k = μ̄_k of the new bath (t > 0) and P_R = 0.

Discretisation (method of lines):

* nodes 0 = R_0 < … < R_N = 1, uniform in the inner half of the cells and graded
  geometrically toward R = 1 in the outer half (``graded_nodes``; ``grading`` = largest /
  smallest cell); unknowns r_1 … r_N at the nodes (r_0 = 0) and μ_k − μ̄_k per cell;
* cell i = [R_i, R_{i+1}]: λR = (r_{i+1} − r_i)/(R_{i+1} − R_i), λΘ = (r_{i+1} + r_i)/(R_{i+1}
  + R_i), so that J = λR λΘ = (r_{i+1}² − r_i²)/(R_{i+1}² − R_i²) is exactly the cell's current
  over dry area (C1 = J − 1 then conserves the solvent volume exactly);
* mechanics in weak form: stationarity of Σ_i A_i Ŵ(λR_i, λΘ_i, μ_i) in r_j (A_i =
  (R_{i+1}² − R_i²)/2 per radian), i.e. with the piecewise-linear r:
  Rc_{j−1} P_R,{j−1} + ΔR_{j−1}/2 P_Θ,{j−1} − Rc_j P_R,j + ΔR_j/2 P_Θ,j = 0 at node j < N
  and the same without cell j at R = 1 (traction free naturally) — a finite-volume form of
  d(R P_R)/dR = P_Θ on the dual cell.  The homogeneous stress-free state r = λ0 R is an
  exact discrete equilibrium;
* fluxes at the interior nodes: L (``material.onsager_coefficients``) and λR at the mean of
  the two cells, ∂μ/∂R over the centre-to-centre distance; at R = 1 the half-cell distance
  to μ̄, with the state = mean of the last cell and the boundary state (μ̄, J and λR
  extrapolated linearly from the last two cells); at R = 0 the flux carries the weight R = 0.
* the first ion's mass balance is replaced by the charge balance (zero current), see
  :func:`ngsgel.reference.confined1d.charge_row`.

Time integration: :func:`ngsgel.reference.confined1d.integrate` (variable-step BDF2, local
error control on all nominal concentrations, coloured complex-step Jacobian, band LU).
"""
from dataclasses import dataclass, field

import numpy as np

from .. import material
from ..equilibrium import solve_equilibrium
from .confined1d import (BandedProblem, Stats, apply_charge_row, charge_row, graded_nodes,
                         integrate, require_paper_model)


class RadialProblem(BandedProblem):
    """Semi-discrete disk; block i = (r_{i+1}, μ_0 − μ̄_0, …, μ_n − μ̄_n of cell i).

    Rows of block i: the force balance at node i+1 (divided by R_{i+1} NΩ), then the mass
    balance of each species in cell i (first ion row: charge balance)."""
    bandwidth = 2

    def __init__(self, model, bath1_state, nodes):
        require_paper_model(model)
        self.model = model
        self.ns = 1 + model.n_solutes
        self.nb = self.ns + 1
        R = np.asarray(nodes, float)
        if R.size < 4:
            raise ValueError("the radial solver needs at least 3 cells")
        self.R = R
        self.dR = np.diff(R)
        self.Rc = 0.5 * (R[1:] + R[:-1])
        self.A = 0.5 * (R[1:] ** 2 - R[:-1] ** 2)          # dry area per radian
        self.dRc = np.diff(self.Rc)
        self.dRb = 1.0 - self.Rc[-1]
        self.sext = self.dRb / self.dRc[-1]                 # linear extrapolation to R = 1
        self.mu_b = np.asarray(bath1_state.mu, float)
        self.qrow = charge_row(model)

    def kinematics(self, x):
        r_in = x[..., 0]
        zero = np.zeros(x.shape[:-2] + (1,), dtype=x.dtype)
        r = np.concatenate([zero, r_in], axis=-1)
        lR = (r[..., 1:] - r[..., :-1]) / self.dR
        lT = (r[..., 1:] + r[..., :-1]) / (self.R[1:] + self.R[:-1])
        return r, lR, lT

    def state(self, x):
        _, lR, lT = self.kinematics(x)
        J = lR * lT
        mu = [x[..., 1 + k] + self.mu_b[k] for k in range(self.ns)]
        return lR, lT, J, mu, material.nominal_concentrations(J, mu, self.model)

    def evaluate(self, x):
        ns, model = self.ns, self.model
        lR, lT, J, mu, C = self.state(x)
        dtype = np.result_type(x, float)
        NO = model.N_Omega
        Pi = material.osmotic_pressure(J, mu, model)
        PR = NO * (lR - 1.0 / lR) - Pi * lT
        PT = NO * (lT - 1.0 / lT) - Pi * lR
        M = np.zeros(x.shape, dtype)
        G = np.zeros(x.shape, dtype)
        # force balance at node j = i + 1
        fb = self.Rc * PR + 0.5 * self.dR * PT
        G[..., 0] = fb
        G[..., :-1, 0] += -self.Rc[1:] * PR[..., 1:] + 0.5 * self.dR[1:] * PT[..., 1:]
        G[..., 0] /= self.R[1:] * NO
        # fluxes
        w = [x[..., 1 + k] for k in range(ns)]
        Cf = [0.5 * (Ck[..., 1:] + Ck[..., :-1]) for Ck in C]
        gf = 1.0 / (0.5 * (lR[..., 1:] + lR[..., :-1])) ** 2
        dmu = [(wk[..., 1:] - wk[..., :-1]) / self.dRc for wk in w]
        L = material.onsager_coefficients(Cf, model)
        s = self.sext
        Jb = J[..., -1] + s * (J[..., -1] - J[..., -2])
        lRb = lR[..., -1] + s * (lR[..., -1] - lR[..., -2])
        Cbd = material.nominal_concentrations(Jb, list(self.mu_b), model)
        Cb = [0.5 * (Ck[..., -1] + cb) for Ck, cb in zip(C, Cbd)]
        gb = 1.0 / (0.5 * (lR[..., -1] + lRb)) ** 2
        dmub = [-wk[..., -1] / self.dRb for wk in w]
        Lb = material.onsager_coefficients(Cb, model)
        Fb = np.zeros(x.shape[:-2] + (ns,), dtype)
        Ri = self.R[1:-1]
        for k in range(ns):
            Fi = -gf * sum(L[k][l] * dmu[l] for l in range(ns))
            Fb[..., k] = -gb * sum(Lb[k][l] * dmub[l] for l in range(ns))
            G[..., :-1, 1 + k] += Ri * Fi           # R_{i+1} F_{i+1} − R_i F_i
            G[..., 1:, 1 + k] -= Ri * Fi
            G[..., -1, 1 + k] += Fb[..., k]         # R_N = 1
            M[..., 1 + k] = self.A * C[k]
        apply_charge_row(model, M, G, self.qrow, offset=1)
        return M, G, -Fb

    def observed(self, x):
        return np.stack([np.asarray(c, float) for c in self.state(x)[4]], axis=-1)

    def outputs(self, x):
        lR, lT, J, mu, C = self.state(x)
        out = {"stretch": float(x[-1, 0])}
        q = self.Rc[0] ** 2 / (self.Rc[1] ** 2 - self.Rc[0] ** 2)
        for k in range(self.ns):
            out[f"amount{k}"] = float(2.0 * np.pi * np.sum(self.A * C[k]))
            out[f"cell0_{k}"] = float(C[k][0])
            out[f"centre_{k}"] = float(C[k][0] + q * (C[k][0] - C[k][1]))  # a + bR² fit
        return out

    def update_norm(self, dx, x):
        return max(float(np.max(np.abs(dx[:, 1:]))),
                   float(np.max(np.abs(dx[:, 0]) / np.abs(x[:, 0]))))

    def admissible(self, x):
        if not np.all(np.isfinite(x)):
            return False
        _, lR, lT = self.kinematics(x)
        return bool(np.all(lR > 0) and np.all(lR * lT > 1.0))


@dataclass
class RadialResult:
    """Output of :func:`solve_radial` (dimensionless: R / R0, t / (R0²/D1)).

    t              output times
    stretch        r(R0)/R0, the outer radius over the dry radius
    C_center       dict species -> nominal concentration at R = 0 (1/Ω units; a + bR² fit
                   through the two innermost cells); ``C_center_mM`` the same in mM per dry
                   volume; ``C_center_cell`` the innermost cell's value
    amounts        dict species -> ∫ C_k dA over the dry disk (per unit length, 1/Ω units)
    influx         dict species -> ∫_0^t (influx through R = 1) dt (BDF weights of the scheme)
    stretch0, stretch_inf   homogeneous equilibria with the old and the new bath
    C_inf          dict species -> nominal concentration of the new equilibrium
    """
    t: np.ndarray
    stretch: np.ndarray
    C_center: dict
    C_center_mM: dict
    C_center_cell: dict
    amounts: dict
    influx: dict
    stretch0: float
    stretch_inf: float
    C_inf: dict
    nodes: np.ndarray
    stats: Stats
    state: np.ndarray = None
    names: tuple = ()
    steps: dict = field(default=None)


def solve_radial(model, bath0, bath1, n_cells=100, grading=100.0, t_end=1e4, rtol=1e-5,
                 atol=1e-8, t_out=None, first_step=1e-8, newton_tol=1e-10, keep_steps=False):
    """Transient swelling of a plane-strain disk (dry radius 1) after the bath switches from
    ``bath0`` to ``bath1`` at t = 0+.  Initial state: ``solve_equilibrium(model, bath0,
    'plane_strain')``.  ``grading``: largest (centre) / smallest (rim) cell.  ``t_out``:
    output times (default: every accepted step).  Returns a :class:`RadialResult`.
    """
    s1 = model.bath_state(bath1)
    eq0 = solve_equilibrium(model, bath0, "plane_strain")
    eq1 = solve_equilibrium(model, s1, "plane_strain")
    nodes = graded_nodes(n_cells, grading)
    prob = RadialProblem(model, s1, nodes)
    x0 = np.empty((n_cells, prob.nb))
    x0[:, 0] = eq0.free_stretch * nodes[1:]
    x0[:, 1:] = np.asarray(eq0.mu, float) - prob.mu_b
    t, out, Q, stats, steps, xend = integrate(prob, x0, t_end, rtol=rtol, atol=atol,
                                              first_step=first_step, t_out=t_out,
                                              newton_tol=newton_tol, keep_steps=keep_steps)
    names = ("solvent",) + tuple(model.names)
    to_mM = model.scales.conc_to_mM
    res = RadialResult(
        t=t, stretch=out["stretch"],
        C_center={n: out[f"centre_{k}"] for k, n in enumerate(names)},
        C_center_mM={n: to_mM(out[f"centre_{k}"]) for k, n in enumerate(names)},
        C_center_cell={n: out[f"cell0_{k}"] for k, n in enumerate(names)},
        amounts={n: out[f"amount{k}"] for k, n in enumerate(names)},
        influx={n: 2.0 * np.pi * Q[:, k] for k, n in enumerate(names)},
        stretch0=eq0.free_stretch, stretch_inf=eq1.free_stretch,
        C_inf=dict(zip(names, eq1.C)), nodes=nodes, stats=stats, state=xend, names=names)
    if keep_steps:
        ts, so = steps
        res.steps = {"t": ts, "stretch": so["stretch"]}
    return res
