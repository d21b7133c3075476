"""Energy-based u–μ finite elements for PE gels (THEORY.md §6, paper App. C).

One backward-Euler step is the stationary point of the incremental potential
    Π_n(u, μ) = ∫_B0 [ Ŵ(F, μ) + Σ_k μ_k C_k^n − Δt Φ(Grad μ) ] w dV
(w = r for axisymmetry), written with NGSolve's ``Variation`` on the compound space
u ∈ H1 order 2 (vector in 2D/3D) × μ_k ∈ H1 order 1 (solvent and every mobile solute).
``mobility="lagged"`` takes the mobilities of Φ at step n (a pure, symmetric energy);
``mobility="implicit"`` takes them at step n+1 (energy + residual terms, non-symmetric).
This module knows gels and meshes, not time stepping (``ngsgel.stepper``).
"""
import contextlib
import math

import numpy as np
import ngsolve as ng
from ngsolve import BilinearForm, GridFunction, FESpace, H1, VectorH1, Variation, dx

from . import material, boundary
from .kinematics import make_kinematics
from ._blas import blas_threads


class NewtonFailure(RuntimeError):
    """A Newton solve that did not converge (the step is rejected)."""


class GelProblem:
    """Fields, forms and Newton solver of one gel body.

    mesh: netgen/NGSolve mesh of the dry body (dimensionless coordinates, length / L0).
    model: ``ngsgel.Model``. kinematics: "3d", "plane_strain", "axisymmetric", "confined1d"
    (or a Kinematics). bcs: boundary name -> condition (see ``ngsgel.boundary``).
    """

    def __init__(self, mesh, model, kinematics, bcs, *, order_u=2, order_mu=1,
                 mobility="implicit", inverse="umfpack", newton_tol=1e-9, newton_maxit=25,
                 compile=True, intorder=None, blas_threads=1, threads=None, jacobian="fresh"):
        if mobility not in ("lagged", "implicit"):
            raise ValueError(f"mobility must be 'lagged' or 'implicit', got {mobility!r}")
        if jacobian not in ("fresh", "reuse"):
            raise ValueError(f"jacobian must be 'fresh' (Newton) or 'reuse' (chord iterations "
                             f"with one factorisation per step while they contract), got "
                             f"{jacobian!r}")
        self.jacobian = jacobian
        self.factorizations = 0
        self.mesh, self.model = mesh, model
        self.kin = make_kinematics(kinematics)
        if self.kin.mesh_dim != mesh.dim:
            raise ValueError(f"kinematics '{self.kin.name}' needs a {self.kin.mesh_dim}D mesh, "
                             f"got a {mesh.dim}D mesh")
        self.mobility, self.inverse = mobility, inverse
        self.blas_threads = blas_threads     # for the factorisation (see ngsgel._blas)
        # NGSolve's TaskManager for assembly: it costs ~40 ms per entry, worth it only where
        # an assembly takes far longer (3D P2, or large 2D meshes); None: decide by size
        self.threads = (mesh.dim == 3 or mesh.ne > 3000) if threads is None else bool(threads)
        self.newton_tol, self.newton_maxit = newton_tol, newton_maxit
        self.permeable, fixed, fixed_bb = boundary.parse(bcs, mesh)
        self.n_mu = 1 + model.n_solutes
        self.field_names = ["u", "mu_solvent"] + [f"mu_{n}" for n in model.names]

        perm = boundary.regex(self.permeable)
        if mesh.dim == 1:
            U = H1(mesh, order=order_u, dirichlet=boundary.regex(fixed[0]))
        else:
            kw = {f"dirichlet{'xyz'[c]}": boundary.regex(fixed[c]) for c in range(mesh.dim)}
            kw.update({f"dirichlet{'xyz'[c]}_bbnd": boundary.regex(fixed_bb[c])
                       for c in range(mesh.dim) if fixed_bb[c]})
            U = VectorH1(mesh, order=order_u, **kw)
        M = H1(mesh, order=order_mu, dirichlet=perm)
        self.X = FESpace([U] + [M] * self.n_mu)
        self.freedofs = self._freedofs(M)
        free = np.array([self.freedofs[i] for i in range(self.X.ndof)], dtype=bool)
        self._free_idx, self._fixed_idx = np.nonzero(free)[0], np.nonzero(~free)[0]
        self._free_mu_idx = self._free_idx[self._free_idx >= self.X.Range(1).start]

        self.gf = GridFunction(self.X)        # state n+1 (the unknown)
        self.gf_old = GridFunction(self.X)    # state n
        self.gf_older = GridFunction(self.X)  # state n−1 (BDF2)
        self.gf_mob = GridFunction(self.X)    # state of the lagged mobilities (n, or extrapolated)
        # BDF coefficients: C^{n+1} − c_old C^n − c_older C^{n−1} = β Δt Div(L Grad μ)
        self.c_old, self.c_older = ng.Parameter(1.0), ng.Parameter(0.0)
        self.beta_dt = ng.Parameter(1.0)
        self.bath_mu = [ng.Parameter(0.0) for _ in range(self.n_mu)]
        self.w = self.kin.weight(mesh)
        # integration order: NGSolve's default 2·order_u. Order 2 is 25 % cheaper but lets
        # inverted states (J < 0 between its 3 points per triangle) pass after large bath
        # jumps (measured on the disk: J = −1.5 at order-5 points, J >= 7.5 at its own)
        # one explicit rule per element type, shared by the forms and every reported integral
        # (Integrate would otherwise pick its own order and break the discrete balances)
        q = self._q = 2 * order_u if intorder is None else int(intorder)
        self.dx = dx(intrules={et: ng.IntegrationRule(et, q) for et in
                               (ng.ET.SEGM, ng.ET.TRIG, ng.ET.QUAD, ng.ET.TET, ng.ET.PRISM,
                                ng.ET.HEX)})

        trial = self.X.TrialFunction()
        u, mu = trial[0], list(trial[1:])
        C_old = self.state_cf(self.gf_old)["C"]
        C_older = self.state_cf(self.gf_older)["C"]
        st_mob = self.state_cf(self.gf_mob)
        I1, J = self.kin.invariants(u)
        grads = [self.kin.grad(m) for m in mu]
        energy = material.grand_energy(I1, J, mu, model)
        if mobility == "lagged":
            phi = material.dissipation_potential(grads, st_mob["C"], st_mob["Minv"], model)
            energy = energy - self.beta_dt * phi
        a = BilinearForm(self.X, symmetric=False)
        a += Variation(self._c(energy * self.w, compile) * self.dx)
        if mobility == "implicit":
            test = self.X.TestFunction()
            C = material.nominal_concentrations(J, mu, model)
            flux = self._flux_work(C, self.kin.metric_inv(u), grads, list(test[1:]))
            a += self._c(-self.beta_dt * flux * self.w, compile) * self.dx
        self.a = a
        # the history term Σ μ_k (c_old C_k^n + c_older C_k^{n−1}) of Π_n is linear in μ: its
        # gradient is a load vector, assembled once per solve instead of being carried (with
        # its zero Hessian) through every linearisation (half the assembly time)
        tests = list(self.X.TestFunction()[1:])
        load = sum((self.c_old * C_old[k] + self.c_older * C_older[k]) * tests[k]
                   for k in range(self.n_mu))
        self.history = ng.LinearForm(self.X)
        self.history += self._c(load * self.w, compile) * self.dx

        # reaction flux into the body through the permeable faces (for conservation checks)
        test = self.X.TestFunction()
        src = self.gf_mob if mobility == "lagged" else self.gf
        st_src = self.state_cf(src)
        st_new = self.state_cf(self.gf)
        f = BilinearForm(self.X, symmetric=False, nonassemble=True)
        f += self._flux_work(st_src["C"], st_src["Minv"], st_new["grads"],
                             list(test[1:])) * self.w * self.dx
        self.flux_form = f
        self._masks = self._boundary_masks(M)
        self._diag_mu = [ng.Parameter(0.0) for _ in range(self.n_mu)]
        self._diag_cf = None
        self._res = self.gf.vec.CreateVector()
        self._du = self.gf.vec.CreateVector()
        self.gf_du = GridFunction(self.X)

    # ----------------------------------------------------------------------------------
    @staticmethod
    def _c(cf, compile):
        return cf.Compile() if compile else cf

    def _flux_work(self, C, Minv, grads, tests):
        """−Σ_k J_k · Grad s_k with the nominal fluxes of Eqs. 24a–b, in factorised form:
        solvent drag D = C1 Grad μ1 + Σ C_m Grad μ_m, J1 = −Cg⁻¹D, J_m = (C_m/C1) J1 − d_m C_m Cg⁻¹ Grad μ_m
        (the same operators as ``material.dissipation_potential``, far cheaper than Σ_kl L_kl)."""
        from . import _ops
        model = self.model
        ts = [self.kin.grad(s) for s in tests]
        if model.cross_diffusion:
            drag = C[0] * grads[0]
            for m in range(1, self.n_mu):
                drag = drag + C[m] * grads[m]
            weight = ts[0]
            for m in range(1, self.n_mu):
                weight = weight + (C[m] / C[0]) * ts[m]
            total = _ops.quad(drag, Minv, weight)
        else:
            total = C[0] * _ops.quad(grads[0], Minv, ts[0])
        for m in range(1, self.n_mu):
            total = total + model.d[m - 1] * C[m] * _ops.quad(grads[m], Minv, ts[m])
        return total

    def _freedofs(self, M):
        free = self.X.FreeDofs()
        # no permeable face and ions present: fix the electric gauge (μ_m + z_m δ is a null
        # direction of the closed problem) by pinning the counter-ion potential at one vertex
        if not self.permeable and any(z != 0 for z in self.model.z):
            k = 2 + next(m for m, z in enumerate(self.model.z) if z != 0)   # blocks: u, μ1, μ_m
            offset = self.X.Range(k).start
            free = ng.BitArray(free)
            free.Clear(offset)
        return free

    def _boundary_masks(self, M):
        """Dirichlet μ dofs of each species (global indices) and their indicator vectors."""
        import numpy as np
        if self.permeable:
            bits = M.GetDofs(self.mesh.Boundaries(boundary.regex(self.permeable)))
            local = np.array([i for i in range(M.ndof) if bits[i]], dtype=int)
        else:
            local = np.zeros(0, dtype=int)
        self._bnd_dofs = [local + self.X.Range(1 + k).start for k in range(self.n_mu)]
        self._phi_bnd = GridFunction(M)
        self._phi_bnd.vec.FV().NumPy()[local] = 1.0
        masks = []
        for idx in self._bnd_dofs:
            m = self.gf.vec.CreateVector()
            m[:] = 0.0
            m.FV().NumPy()[idx] = 1.0
            masks.append(m)
        return masks

    # ----------------------------------------------------------------------------------
    def state_cf(self, gf):
        """Derived fields of a state as CoefficientFunctions: J, C_k, c_k, φ, Π, Cg⁻¹, Grad μ."""
        u = gf.components[0]
        mu = list(gf.components[1:])
        I1, J = self.kin.invariants(u)
        C = material.nominal_concentrations(J, mu, self.model)
        return {"u": u, "mu": mu, "I1": I1, "J": J, "C": C,
                "c": [Ck / J for Ck in C],
                "phi": material.electric_potential(J, mu, self.model),
                "Pi": material.osmotic_pressure(J, mu, self.model),
                "Minv": self.kin.metric_inv(u),
                "grads": [self.kin.grad(m) for m in mu]}

    def set_bath(self, mu_bar, gf=None):
        """Set μ_k = μ̄_k on the permeable faces of ``gf`` (default: the unknown), dofs only
        (``GridFunction.Set(..., BND)`` would zero the interior)."""
        gf = self.gf if gf is None else gf
        values = gf.vec.FV().NumPy()
        for k, value in enumerate(mu_bar):
            self.bath_mu[k].Set(value)
            values[self._bnd_dofs[k]] = value

    def set_homogeneous(self, eq):
        """Homogeneous state of an ``Equilibrium``: u = (λ − 1) X, μ = its values."""
        for gf in (self.gf, self.gf_old, self.gf_older, self.gf_mob):
            gf.components[0].Set(self.kin.reference_displacement(eq.stretches))
            for k, value in enumerate(eq.mu):
                gf.components[1 + k].Set(value)
            self.set_bath(eq.mu, gf)

    def set_step(self, dt, order=1, omega=1.0):
        """Coefficients of the step: backward Euler (order 1) or variable-step BDF2 (order 2,
        ω = Δt_n/Δt_{n−1}); the lagged mobilities are taken at state n (BE) or at the linear
        extrapolation x_n + ω (x_n − x_{n−1}) (BDF2) so that the step keeps its order."""
        if order == 1:
            self.c_old.Set(1.0)
            self.c_older.Set(0.0)
            self.beta_dt.Set(dt)
            if self.mobility == "lagged":
                self.gf_mob.vec.data = self.gf_old.vec
        else:
            w = omega
            self.c_old.Set((1 + w) ** 2 / (1 + 2 * w))
            self.c_older.Set(-w * w / (1 + 2 * w))
            self.beta_dt.Set(dt * (1 + w) / (1 + 2 * w))
            if self.mobility == "lagged":
                self.gf_mob.vec.data = (1 + w) * self.gf_old.vec - w * self.gf_older.vec
                J = self.state_cf(self.gf_mob)["J"]
                if ng.Integrate(ng.IfPos(J - 1.0 - 1e-12, 0.0, 1.0), self.mesh) > 0:
                    self.gf_mob.vec.data = self.gf_old.vec   # extrapolation left the admissible set

    def newton(self):
        """Solve the step for ``self.gf`` (initial guess in it). Returns the iterations.

        Converged when every block of the update is below ``newton_tol`` in max norm
        (u in L0, μ in kT), or when ||R|| sits at its round-off floor. ``jacobian="reuse"``:
        chord iterations on the first factorisation of the solve (its error estimate is then
        the linear one, θ/(1 − θ)·|du|); counted in ``self.factorizations``. NaN, divergence or a
        non-admissible state (J <= 1 gives NaN through ln(1 − 1/J)) raise NewtonFailure;
        the caller rejects the step.
        """
        with ng.TaskManager() if self.threads else contextlib.nullcontext():
            return self._newton()

    def _newton(self):
        res, du = self._res, self._du
        self.history.Assemble()
        # round-off scale of the residual: its rows are differences of terms of the size of
        # the storage load ∫ C_k s_i, so ||R|| below 1e-12 of that cannot be reduced further
        storage = self._free_norm(self.history.vec)
        floor = 1e-12 * storage
        self.residual(self.gf.vec, res, assemble_history=False)
        rnorm = self._free_norm(res)
        if not math.isfinite(rnorm):
            raise NewtonFailure("residual of the initial guess is not finite: J <= 1 or a "
                                f"negative concentration at some integration point ({self.where()})")
        self.damped = 0
        dprev = None
        refresh = True
        for it in range(1, self.newton_maxit + 1):
            if refresh:
                inv = self.factorization(self.gf.vec)
                self.factorizations += 1
            with blas_threads(self.blas_threads):
                du.data = inv * res
            dmax = self._update_size(du)
            if not math.isfinite(dmax):
                raise NewtonFailure(f"Newton update is not finite (iteration {it})")
            # damping on the residual norm (the saddle structure rules out an energy line
            # search): shorten the update until the state is admissible and ||R|| decreases
            alpha = 1.0
            for _ in range(16):
                self.gf.vec.data -= alpha * du
                self.residual(self.gf.vec, res, assemble_history=False)
                new = self._free_norm(res)
                if alpha == 1.0 and math.isfinite(new) and new > (1 - 1e-4) * rnorm and (
                        rnorm <= floor or (dmax < 1e3 * self.newton_tol and new < 10 * rnorm)):
                    # at the round-off floor: ||R|| cannot decrease any more, the update is
                    # noise along a nearly singular direction (seen at tiny Δt on coarse
                    # meshes: ||R|| ~ 1e-14 while updates of 1e-8 … 5e-6 raise it). Keep the
                    # state, not the update.
                    self.gf.vec.data += du
                    return it
                if math.isfinite(new) and (new <= (1 - 1e-4 * alpha) * rnorm or alpha < 1e-3
                                           or dmax * alpha < self.newton_tol):
                    break
                self.gf.vec.data += alpha * du
                alpha *= 0.5
                self.damped += 1
            else:
                raise NewtonFailure(f"no admissible Newton update at iteration {it} (J <= 1 or "
                                    "a negative concentration for every damping factor; "
                                    f"{self.where(du)})")
            if not math.isfinite(new):
                raise NewtonFailure(f"no admissible Newton update at iteration {it}")
            rnorm = new
            # converged when the update, or the error left after it, is below tolerance.
            # Full steps of exact Newton converge quadratically, |du_{k+1}| ≈ K |du_k|² with
            # K = |du_k|/|du_{k−1}|², so the error left is ≈ θ²|du_k| with θ = |du_k|/|du_{k−1}|;
            # once θ < 0.1 shows that regime, converged when θ²|du_k| (or the linear bound
            # θ/(1 − θ)·|du_k|, if smaller) is below tolerance (measured: 3e-3, 5e-6, then
            # 4e-11 — the third solve only confirmed what the first two had shown)
            # The mass rows must also balance: at large Δt their residual is ~ Δt L/h² times
            # the μ error left, and every unbalanced row is an amount created or lost (seen:
            # 2e-8 of the solvent over a 1e6 s tail after two-iteration steps). Hence also
            # ||R_μ|| <= newton_tol × the storage load (1e-9 at the default tolerance).
            if alpha == 1.0:
                theta = dmax / dprev if dprev else 1.0
                if self.jacobian == "reuse":      # chord iterations converge linearly
                    left = dmax * theta / (1 - theta) if theta < 0.5 else math.inf
                else:
                    left = dmax * min(theta / (1 - theta), theta * theta) if theta < 0.1 \
                        else math.inf
                if (dmax < self.newton_tol or left < self.newton_tol) and \
                        self._free_norm(res, self._free_mu_idx) <= max(self.newton_tol * storage, floor):
                    return it
            dprev = dmax if alpha == 1.0 else None
            # the Jacobian is kept while the chord iterations contract fast; a damped update
            # or a slow contraction (θ > 1/4: more iterations than a fresh factorisation costs)
            # refreshes it at the current iterate
            refresh = self.jacobian != "reuse" or alpha < 1.0 or (it > 1 and theta > 0.25)
            if dmax > 1e4:
                raise NewtonFailure(f"Newton diverged (update {dmax:.3g} at iteration {it}; "
                                    f"{self.where()})")
        raise NewtonFailure(f"Newton did not converge in {self.newton_maxit} iterations "
                            f"(last update {dmax:.3g}, tolerance {self.newton_tol:g}; "
                            f"{self.where()})")

    def factorization(self, vec):
        """The Newton matrix at ``vec``, assembled and factorised on the free dofs."""
        self.a.AssembleLinearization(vec)
        with blas_threads(self.blas_threads):
            return self.a.mat.Inverse(self.freedofs, inverse=self.inverse)

    def residual(self, vec, out, assemble_history=True):
        """out = R(vec): gradient of the step's incremental potential (plus the implicit flux
        terms), the history load included."""
        if assemble_history:
            self.history.Assemble()
        self.a.Apply(vec, out)
        out.data += self.history.vec

    def where(self, du=None):
        """Where the iterate is worst: the element of smallest J (after the update ``du``,
        if given), as text for error messages."""
        try:
            if du is not None:
                self.gf.vec.data -= du
            g = GridFunction(ng.L2(self.mesh, order=0))
            g.Set(self.state_cf(self.gf)["J"])
            if du is not None:
                self.gf.vec.data += du
            v = g.vec.FV().NumPy()
            bad = ~np.isfinite(v)
            i = int(np.argmax(bad)) if bad.any() else int(np.argmin(v))
            el = self.mesh[ng.ElementId(ng.VOL, i)]
            pts = np.array([self.mesh[vert].point for vert in el.vertices])
            centre = ", ".join(f"{c:.4g}" for c in pts.mean(axis=0))
            return f"smallest J = {v[i]:.4g} in element {i} near ({centre}) of the dry mesh"
        except Exception:      # diagnostics must never hide the original failure
            return "location unavailable"

    def _free_norm(self, vec, idx=None):
        v = vec.FV().NumPy()[self._free_idx if idx is None else idx]
        return float(np.sqrt(np.dot(v, v)))

    def _gauge_free_blocks(self, vec):
        """Blocks of a compound vector (u, μ1, μ_2, …) as numpy views/arrays, with the
        electric gauge direction μ_m += z_m δ removed from the solute blocks.

        That direction moves no concentration; at small Δt it is set only by the Δt-weighted
        current, so its round-off (up to ~1e-6 on coarse far-field elements) would otherwise
        stall Newton's update test and the time-error estimate."""
        v = vec.FV().NumPy()
        r = [self.X.Range(k) for k in range(1 + self.n_mu)]
        blocks = [v[r[k].start:r[k].stop] for k in range(1 + self.n_mu)]
        z = np.array(self.model.z, float)
        zz = float(z @ z)
        if zz > 0:
            ions = np.array(blocks[2:])
            ions = ions - np.outer(z, z @ ions / zz)
            blocks[2:] = list(ions)
        return blocks

    def _update_size(self, du):
        """Max-norm of a Newton update (u in L0, μ in kT), gauge direction removed."""
        return float(max(np.abs(b).max(initial=0.0) for b in self._gauge_free_blocks(du)))

    @staticmethod
    def _block_max(gf, k):
        v = gf.components[k].vec
        return max(abs(v.FV().NumPy().max(initial=0.0)), abs(v.FV().NumPy().min(initial=0.0)))

    def block_norm(self, vec, k):
        """Max-norm of block k (0 = u, 1 = μ1, 2.. = solutes, gauge-free) of a compound vector.

        The max norm, not an RMS: errors live in boundary layers a few elements wide, which a
        mesh-wide RMS would dilute."""
        return self.block_norms(vec)[k]

    def block_norms(self, vec):
        """:meth:`block_norm` of every block (one gauge projection for all)."""
        return [float(np.abs(b).max(initial=0.0)) for b in self._gauge_free_blocks(vec)]

    # ----------------------------------------------------------------------------------
    def integrate(self, cf):
        """∫_B0 cf w dV on the reference body, in the quadrature of the weak form (so that
        amounts obey the discrete balance exactly)."""
        return ng.Integrate(cf * self.w * self.dx, self.mesh)

    def keep_fixed(self, source):
        """Copy the fixed (Dirichlet, gauge) dofs of ``source`` into the unknown: a
        predictor must not move them (extrapolated round-off would translate the body)."""
        x = self.gf.vec.FV().NumPy()
        x[self._fixed_idx] = source.FV().NumPy()[self._fixed_idx]

    def boundary_inflow(self):
        """Rate of inflow of each species through the permeable faces, from the flux
        residual at the Dirichlet dofs (consistent with the discrete balance)."""
        self.flux_form.Apply(self.gf.vec, self._res)
        return [ng.InnerProduct(m, self._res) for m in self._masks]

    def grand_potential(self, mu_bar):
        """G = ∫ [W(F, C) − Σ μ̄_k C_k] = ∫ [Ŵ + Σ (μ_k − μ̄_k) C_k]: free energy minus the
        work of the bath; it never increases while the bath is constant."""
        return self.diagnostics(mu_bar)["grand_potential"]

    def diagnostics(self, mu_bar):
        """Volume ∫ J w dV (per radian for axisymmetry), amounts ∫ C_k, boundary-hat amounts
        B_k = ∫ C_k φ_Γ (φ_Γ: the P1 function that is 1 at the permeable dofs, so B_k is the
        amount its hat functions carry, part of what the bath supplies) and the grand
        potential of the unknown state with the bath μ̄, in ONE integration of a compiled
        vector CoefficientFunction (built once; the per-step diagnostics were 8 integrals and
        as many CF trees)."""
        if self._diag_cf is None:
            st = self.state_cf(self.gf)
            W = material.grand_energy(st["I1"], st["J"], st["mu"], self.model)
            for k in range(self.n_mu):
                W = W + (st["mu"][k] - self._diag_mu[k]) * st["C"][k]
            parts = [st["J"]] + st["C"] + [Ck * self._phi_bnd for Ck in st["C"]] + [W]
            self._diag_cf = (ng.CoefficientFunction(tuple(parts)) * self.w).Compile()
        for par, value in zip(self._diag_mu, mu_bar):
            par.Set(value)
        # the vector form of Integrate takes an order, not dx's rules: the same rule of order
        # self._q for every element type (checked against the scalar integrals in the tests)
        v = ng.Integrate(self._diag_cf, self.mesh, order=self._q)
        n = self.n_mu
        return {"volume": v[0], "amounts": list(v[1:1 + n]),
                "boundary_amounts": list(v[1 + n:1 + 2 * n]), "grand_potential": v[1 + 2 * n]}

    @property
    def ndof(self):
        return self.X.ndof
