"""The discrete gel: spaces, fields and the forms of one time step (docs/theory.md §6–7).

One time step is the stationary point of the incremental potential
    Π_n(u, μ) = ∫_B0 [ Ŵ(F, μ) + Σ_k μ_k (c_old C_k^n + c_older C_k^{n−1}) − β Δt Φ(Grad μ) ] w dV
(w = r for axisymmetry, w = R or R² for the radial kinematics), written with NGSolve's
``Variation`` on the compound space u ∈ H1 order 2 (vector in 2D/3D) × μ_k ∈ H1 order 1 (the
solvent and every mobile solute), so that Newton's matrix is the automatic linearisation.
The time-discretisation coefficients (c_old, c_older, β Δt) come from the stepper
(:func:`ngsgel.stepper.bdf_coefficients`), every equation from ``ngsgel.material``.

``mobility="lagged"`` takes the mobilities of Φ at a known state (a pure, symmetric energy);
``"implicit"`` at the new state: the energy without Φ plus the residual term
−β Δt B(Grad μ, Grad s) of :func:`ngsgel.material.mobility_form` (non-symmetric Jacobian).

:class:`GelForms` is the nonlinear system a :class:`ngsgel.solvers.NewtonSolver` solves
(residual, linearisation, norms) and knows nothing of time stepping or linear solvers.
"""
import collections
import contextlib
import math
import os
import warnings

import numpy as np
import ngsolve as ng
from ngsolve import BilinearForm, GridFunction, FESpace, H1, VectorH1, Variation, dx

from . import material, boundary, pointwise
from ._cores import shares_cores
from .distributed import Reduction, master_mask
from .kinematics import make_kinematics
from ._compiler import use_cached_compiler, compiled_forms, is_compiled, mark_compiled

_ELEMENT_TYPES = (ng.ET.SEGM, ng.ET.TRIG, ng.ET.QUAD, ng.ET.TET, ng.ET.PRISM, ng.ET.PYRAMID,
                  ng.ET.HEX)


COMPILE_MODES = ("auto", True, False, "real")


def compile_mode(value=None):
    """The compile mode of :class:`GelForms` (``compile``): None reads ``NGSGEL_COMPILE``
    (default "auto"); "real" needs NGSolve's compiler wrapper ``ngscxx`` (looked for on PATH
    and beside the Python interpreter, whose folder is then put on PATH) and becomes True
    without it."""
    if value is None:
        env = os.environ.get("NGSGEL_COMPILE", "auto").strip().lower()
        choices = {"auto": "auto", "real": "real", "1": True, "true": True, "0": False,
                   "false": False}
        if env not in choices:
            raise ValueError(f"NGSGEL_COMPILE must be 'auto', 'real', '1' or '0', got {env!r}")
        value = choices[env]
    if value not in COMPILE_MODES:
        raise ValueError(f"compile must be 'auto', True, False or 'real', got {value!r}")
    if value == "real" and not _find_compiler():
        warnings.warn("compile='real' needs NGSolve's compiler wrapper ngscxx (and a C++ "
                      "compiler), found neither on PATH nor beside the Python interpreter: "
                      "compiling with Compile() instead", RuntimeWarning, stacklevel=3)
        return True
    return value


def _find_compiler():
    """NGSolve's compiler wrappers, with compiled objects kept between runs (found on PATH or
    beside the interpreter: :func:`ngsgel._compiler.use_cached_compiler`)."""
    return use_cached_compiler()


class ParameterModel:
    """A model as realcompiled forms see it: its material constants (NΩ, χ, C_f, τ, Ka, the
    diffusivity ratios d_m, the tied species' d and ln K, and cross-diffusion as 1 or 0) as
    ``ng.Parameter``, everything else the model's own. NGSolve's generated code reads a
    Parameter through the process's address file, not as a literal, so a model structure
    compiles once and its objects (:mod:`ngsgel._compiler`) serve every value of the
    constants: a parameter study compiles nothing after its first case."""

    _SCALARS = ("N_Omega", "chi", "C_f", "tau", "Ka")

    def __init__(self, model):
        self.model = model
        for name in self._SCALARS:
            value = getattr(model, name)
            setattr(self, name, None if value is None else ng.Parameter(value))
        self.d = tuple(ng.Parameter(d) for d in model.d)
        self.tied = tuple((name, z, ng.Parameter(d), ng.Parameter(ln_K))
                          for name, z, d, ln_K in model.tied)
        # 1 or 0 (material.mobility_form): the runs with and without cross-diffusion of a
        # figure share one code (one compile per process, not two)
        self.cross_diffusion = ng.Parameter(float(model.cross_diffusion))

    def __getattr__(self, name):
        return getattr(self.model, name)

    @classmethod
    def _constants(cls, m):
        """The constants of a model, or of a ParameterModel (its Parameters), in one order."""
        kappa = m.cross_diffusion
        return [v for v in (getattr(m, name) for name in cls._SCALARS) if v is not None] \
            + list(m.d) + [v for _, _, d, ln_K in m.tied for v in (d, ln_K)] \
            + [kappa if isinstance(kappa, ng.Parameter) else float(kappa)]

    def assign(self, model):
        """Take the constants of ``model`` (of this one's structure)."""
        for p, v in zip(self._constants(self), self._constants(model)):
            p.Set(v)


@contextlib.contextmanager
def _symbolic_derivatives():
    """Integrators built in this context keep the symbolic derivatives of their integrand by
    each proxy (NGSolve's ``symbolic_integrator_uses_diff``): a Variation's Hessian then takes
    one evaluation of the gradient per component instead of the energy's per pair of
    components (the same matrix; 2.2x faster for the lagged neutral gel, benchmarks/peer.md,
    1.3x for the charged gel's energy, assembly.md). Only the construction
    is switched: the energy, nonlinear and linear-form integrators of GelForms do not read
    the flag when they are assembled (linear BilinearForm integrators would, and GelForms
    assembles none), and the user's own forms keep NGSolve's default."""
    flags = ng.ngsglobals
    before = flags.symbolic_integrator_uses_diff
    flags.symbolic_integrator_uses_diff = True
    try:
        yield
    finally:
        flags.symbolic_integrator_uses_diff = before


def _measure(pts):
    """Area or volume of a convex cell (triangle, quad, tet, hex) from its vertices."""
    from scipy.spatial import ConvexHull
    return float(ConvexHull(pts).volume)


class GelForms:
    """Fields and forms of one gel body.

    mesh: netgen/NGSolve mesh of the dry body (dimensionless coordinates, length / L0).
    model: ``ngsgel.Model``. kinematics: a name of ``ngsgel.kinematics.KINEMATICS`` or a
    Kinematics. bcs: boundary name -> condition (``ngsgel.boundary``). intorder: quadrature
    order of every integral (default 2·order_u; one explicit rule per element type, shared by
    the forms and every reported integral, so that the discrete balances hold exactly).
    compile: how the integrands are compiled: True (``Compile()``), False (not at all),
    "real" (``Compile(realcompile=True)``: C++ code built by NGSolve's ``ngscxx``, and the
    residual and matrix assembled at the integration points, :mod:`ngsgel.pointwise`, where
    it serves the mesh: 2-6x faster per call, after 0.5-3 min of compiling in the first run
    of a model structure; :mod:`ngsgel._compiler` keeps the compiled objects, which serve
    every value of the material constants) or "auto" (the pointwise assembly where this
    machine compiled the model structure before, else True). None: the environment's
    ``NGSGEL_COMPILE`` ("auto", "real", "1" or "0"), else "auto". "real" falls back to
    ``Compile()``, with a warning, where no compiler is found.
    """

    def __init__(self, mesh, model, kinematics, bcs, *, order_u=2, order_mu=1,
                 mobility="implicit", intorder=None, compile=None, threads=None):
        if mobility not in ("lagged", "implicit"):
            raise ValueError(f"mobility must be 'lagged' or 'implicit', got {mobility!r}")
        self.mesh, self.model = mesh, model
        self.kin = make_kinematics(kinematics)
        if self.kin.mesh_dim != mesh.dim:
            raise ValueError(f"kinematics '{self.kin.name}' needs a {self.kin.mesh_dim}D mesh, "
                             f"got a {mesh.dim}D mesh")
        self.mobility, self._mode = mobility, compile_mode(compile)
        #: how the forms are compiled ("auto": as "real" where the pointwise assembly serves)
        self._compile = True if self._mode == "auto" else self._mode
        #: reductions over the ranks of a distributed mesh (serially the identity)
        self.reduce = Reduction(mesh)
        if self.reduce.parallel and self.kin.global_stretch:
            raise ValueError(f"kinematics '{self.kin.name}' (a global axial stretch) does not "
                             "run on a distributed mesh yet: run it without mpirun")
        self.permeable, fixed, fixed_bb = boundary.parse(bcs, mesh)
        self.n_mu = 1 + model.n_solutes
        #: φ is a field (an L2 block after the potentials) where it has no closed form
        self.has_phi = not model.closed_form
        self.field_names = (["u", "mu_solvent"] + [f"mu_{n}" for n in model.names]
                            + (["phi"] if self.has_phi else []))
        self._spaces(order_u, order_mu, fixed, fixed_bb)
        self.gf = GridFunction(self.X)        # state n+1 (the unknown)
        self.gf_old = GridFunction(self.X)    # state n
        self.gf_older = GridFunction(self.X)  # state n−1 (BDF2)
        self.gf_mob = GridFunction(self.X)    # state of the lagged mobilities
        self.c_old, self.c_older = ng.Parameter(1.0), ng.Parameter(0.0)
        self.beta_dt = ng.Parameter(1.0)
        self.bath_mu = [ng.Parameter(0.0) for _ in range(self.n_mu)]
        self.w = self.kin.weight(mesh)
        q = self.intorder = 2 * order_u if intorder is None else int(intorder)
        self._rules = {et: ng.IntegrationRule(et, q) for et in _ELEMENT_TYPES}
        self.dx = dx(intrules=self._rules)
        # with realcompile, the step's residual and matrix at the integration points
        # (ngsgel.pointwise: 3-5x faster per call); the Variation then serves the
        # energy, the matrix's pattern and the other paths, and is not compiled to C++
        self._pointwise, self.pointwise_skipped = self._pointwise_assembly(self._mode)
        if self._pointwise is not None:
            # "auto" with the compiled structure: its other forms are those of the
            # compile='real' run that compiled it (their objects are kept as well)
            self._compile = "real"
        # NGSolve's TaskManager pays only where an assembly takes far longer than its entry
        # cost (3D P2, large 2D meshes; benchmarks/RESULTS.md), and not in a process that
        # shares the cores with other runs; None: decide so. The pointwise assembly takes
        # it around its evaluations only (1.6-1.8x faster there, ~0.1 ms a call)
        self.threads = ((mesh.dim == 3 or mesh.ne > 3000) and not shares_cores()) \
            if threads is None else bool(threads)
        #: the model the integrands are written in (its constants Parameters where compiled
        #: to C++, so that the code does not change with them)
        self.cf_model = ParameterModel(model) if self._compile == "real" else model
        with _symbolic_derivatives():
            self.a = self._step_form()
            # the residual as a load vector pays where the Variation holds Φ(Grad μ) (lagged
            # mobility) on a 2D/3D mesh: 1.8-3.3x faster than Apply there; Apply is faster
            # for the implicit forms and in 1D (docs/theory.md §6)
            self.res_form = (self._residual_form() if mobility == "lagged" and mesh.dim > 1
                             and self.pointwise_skipped is not None else None)
            self._masks = self._boundary_masks()
            self.history = self._history_form()
            self.flux_form = self._flux_form()
        self._diag_mu = [ng.Parameter(0.0) for _ in range(self.n_mu)]
        self._diag_cf = None
        self._diag_mu_values = [0.0] * self.n_mu
        self._phi_bnd_points = None
        # (state, its C_k w at the pointwise points): the latest states' diagnostics, for the
        # history loads of the steps that follow (the old and the older state)
        self._kept_amounts = collections.deque(maxlen=3)
        self._res = self.gf.vec.CreateVector()
        self._rel_vec = None
        # the low digits of Newton's iterate (:meth:`move`) and the stored state they belong to
        self._low = self._low_of = None
        self._pre = None          # the Krylov preconditioner's form and BDDC (on demand)
        self._has_matrix = False  # the step form's matrix is allocated
        #: η of the network's stabilising viscosity (:meth:`set_viscosity`; 0: none)
        self.viscosity = self.viscous_power = 0.0
        self._viscous = None      # its constant matrix (on demand)

    # ---------------------------------------------------------------------- construction
    def _spaces(self, order_u, order_mu, fixed, fixed_bb):
        mesh = self.mesh
        if mesh.dim == 1:
            U = H1(mesh, order=order_u, dirichlet=boundary.regex(fixed[0]))
        else:
            kw = {f"dirichlet{'xyz'[c]}": boundary.regex(fixed[c]) for c in range(mesh.dim)}
            kw.update({f"dirichlet{'xyz'[c]}_bbnd": boundary.regex(fixed_bb[c])
                       for c in range(mesh.dim) if fixed_bb[c]})
            U = VectorH1(mesh, order=order_u, **kw)
        self.M = H1(mesh, order=order_mu, dirichlet=boundary.regex(self.permeable))
        # φ enters no gradient: electroneutrality holds per element, in L2 of μ's order
        extra = [ng.L2(mesh, order=order_mu)] if self.has_phi else []
        # λz = 1 + w of long bodies: one global dof, its equation zero net axial force
        extra += [ng.NumberSpace(mesh)] if self.kin.global_stretch else []
        self.X = FESpace([U] + [self.M] * self.n_mu + extra)
        self.freedofs = self._freedofs()
        free = np.array([self.freedofs[i] for i in range(self.X.ndof)], dtype=bool)
        self._free_idx, self._fixed_idx = np.nonzero(free)[0], np.nonzero(~free)[0]
        # Euclidean norms over the ranks count each dof once, at its master rank
        master = master_mask(self.X)
        self._free_norm_idx = self._free_idx[master[self._free_idx]]
        # each species' mass rows (at their master ranks when distributed): balanced apart
        idx = self._free_norm_idx if self.reduce.parallel else self._free_idx
        self._species_rows = [idx[(idx >= self.X.Range(1 + k).start)
                                  & (idx < self.X.Range(1 + k).stop)] for k in range(self.n_mu)]
        self._species_loads = None
        self._cumulated = None

    def _c(self, cf):
        """``cf`` compiled as the forms' mode says."""
        if self._compile == "real":
            return self._realcompile(cf)
        return cf.Compile() if self._compile else cf

    def _interpreted(self, cf):
        """``cf`` with ``Compile()`` (not at all with compile=0), in every other mode."""
        return cf.Compile() if self._compile else cf

    @staticmethod
    def _realcompile(cf, maxderiv=2):
        """``cf`` as C++ code (NGSolve's ``ngscxx``) that evaluates its derivatives up to
        ``maxderiv`` (NGSolve's AD of the integrators takes 2)."""
        return cf.Compile(realcompile=True, maxderiv=maxderiv, wait=True)

    def _pointwise_assembly(self, mode):
        """(the pointwise assembly or None, why not or None). "real" compiles it (minutes in
        a model structure's first run: the objects and the structure's fingerprint are
        kept, :mod:`ngsgel._compiler`); "auto" takes it where this machine has compiled
        the structure before, and NGSolve's assembly otherwise."""
        if mode not in ("real", "auto"):
            return None, "needs compile='real' or 'auto'"
        not_compiled = "not compiled on this machine yet (compile='real' compiles it once)"
        why = pointwise.applicable(self)
        if why is None and mode == "auto" and not (compiled_forms() and _find_compiler()):
            why = not_compiled
        if why is not None:
            return None, why
        assembly = pointwise.PointwiseAssembly(self)
        fingerprint = assembly.fingerprint
        if mode == "auto" and not is_compiled(fingerprint):
            return None, not_compiled
        # the pointwise derivatives are symbolic: their code needs no AD (maxderiv=0)
        assembly = pointwise.shared(assembly, lambda cf: self._realcompile(cf, maxderiv=0))
        mark_compiled(fingerprint)
        return assembly, None

    def _integrands(self, fields, tests, model=None, leaves=None):
        """The step's integrands at ``fields`` (the trial functions, or a state's components),
        weighted by w: the energy Ŵ; the implicit flux term −β Δt B(Grad μ, Grad s) in the
        test functions ``tests`` (None when lagged); the lagged dissipation −β Δt Φ(Grad μ),
        quadratic in Grad μ with the mobilities of a known state (None when implicit). The
        step's energy is the sum of the first and the last; the constants ``model``'s
        (default: ``cf_model``); the bath's μ̄_k, β Δt and the state of the lagged mobilities
        those of ``leaves`` (``bath_mu``, ``beta_dt``, ``gf_mob``; default: these forms')."""
        model, kin = (self.cf_model if model is None else model), self.kin
        leaves = self if leaves is None else leaves
        u, dmu, phi, w = self._split(fields)
        # the step forms take the potentials relative to the bath's, μ_k − μ̄_k
        # (:meth:`relative_to_bath`): Grad μ of nearly uniform potentials near ln c ~ −10 then
        # loses no digits, and neither do the flux rows (~ε |μ| Δt L/h² of the storage
        # otherwise, an amount lost per step at Δt ≫ the diffusion time)
        mu = [d + ref for d, ref in zip(dmu, leaves.bath_mu)]
        I1, J = self._invariants(fields)
        grads = [kin.grad(d) for d in dmu]
        energy = material.grand_energy(I1, J, mu, model, phi)
        if self.mobility == "lagged":
            st = self.state_cf(leaves.gf_mob, model)
            lagged = -leaves.beta_dt * material.dissipation_potential(
                grads, st["C_mob_weights"], st["Minv"], model, C_tied=st["C_tied"])
            return energy * self.w, None, lagged * self.w
        s = [kin.grad(si) for si in self._split(tests)[1]]
        C = material.mobility_weights(J, material.mobile_concentrations(J, mu, model, phi), model)
        C_tied = material.tied_concentrations(J, mu, model, phi) if model.tied else None
        Minv = material.mobility_metric(kin.metric_inv(self._kin_arg(u, w)), model)
        flux = material.mobility_form(grads, s, C, Minv, model, C_tied=C_tied)
        return energy * self.w, -leaves.beta_dt * flux * self.w, None

    def _invariants(self, fields):
        """(I1, J) of ``fields`` (the trial functions, or a state's components)."""
        u, _, _, w = self._split(fields)
        return self.kin.invariants(self._kin_arg(u, w))

    def _step_integrands(self, fields, tests):
        """(the step's energy Ŵ − β Δt Φ (lagged) or Ŵ, the implicit flux term or None) of
        :meth:`_integrands`."""
        energy, flux, lagged = self._integrands(fields, tests)
        return (energy if lagged is None else energy + lagged), flux

    def _step_form(self):
        """Π_n without its history term: Ŵ − β Δt Φ (lagged), or Ŵ and the flux residual; its
        linearisation is Newton's matrix (``Energy`` the incremental potential)."""
        energy, flux = self._step_integrands(self.X.TrialFunction(), self.X.TestFunction())
        c = self._interpreted if self.pointwise_skipped is None else self._c
        a = BilinearForm(self.X, symmetric=False)
        a += Variation(c(energy) * self.dx)
        if flux is not None:
            a += c(flux) * self.dx
        return a

    def _residual_form(self):
        """The gradient of the step form at the state ``self._arg`` as a load vector: the
        energy's derivative taken symbolically (``Diff`` in the direction of each test
        function), the flux term as it is. The same integrands as :meth:`_step_form`;
        ``Apply`` of the ``Variation`` differentiates the energy by AD once per proxy
        component, which costs most where Φ(Grad μ) is part of it (benchmarks/peer.md)."""
        self._arg = GridFunction(self.X)      # the state the form is assembled at
        fields, tests = list(self._arg.components), list(self.X.TestFunction())
        energy, flux = self._step_integrands(fields, tests)
        gradient = sum(energy.Diff(f, t) for f, t in zip(fields, tests))
        # the derivative alone is finite where the energy is not (an inverted element: ln J
        # differentiates to 1/J), and Newton's damping rejects a state by a non-finite
        # residual: 0·Ŵ s1 adds Ŵ's NaN to the solvent rows (the zero a Parameter, which
        # NGSolve does not fold away; on the whole integrand it would double the cost)
        guard = ng.Parameter(0.0) * energy * self._split(tests)[1][0]
        f = ng.LinearForm(self.X)
        f += self._c(gradient + guard + (0.0 if flux is None else flux)) * self.dx
        return f

    def _history_form(self):
        """The history term Σ μ_k (c_old C_k^n + c_older C_k^{n−1}) of Π_n is linear in μ: its
        gradient is a load vector, assembled once per solve instead of being carried (with its
        zero Hessian) through every linearisation (half the assembly time). Interpreted
        (``Compile()``) in every mode: a realcompiled integrand costs 2.5 s of the forms'
        setup (NGSolve compiles more code for the linear form's integrator as it is added),
        and the load is assembled once per step."""
        C_old = self.state_cf(self.gf_old)["C"]
        C_older = self.state_cf(self.gf_older)["C"]
        tests = self._split(self.X.TestFunction())[1]
        load = sum((self.c_old * C_old[k] + self.c_older * C_older[k]) * tests[k]
                   for k in range(self.n_mu))
        f = ng.LinearForm(self.X)
        f += self._interpreted(load * self.w) * self.dx
        return f

    def _assemble_history(self):
        """The history load (:meth:`_history_form`) into ``history.vec``; with the pointwise
        assembly from the amounts C_k w at the points of the old states
        (:meth:`_point_amounts`: kept from their diagnostics), one sparse product instead
        of an assembly (0.78 -> 0.04 ms on 480 cells)."""
        if self._pointwise is None:
            self.history.Assemble()
            return
        c_old, c_older = self.c_old.Get(), self.c_older.Get()
        load = c_old * self._point_amounts(self.gf_old.vec)
        if c_older != 0.0:
            load += c_older * self._point_amounts(self.gf_older.vec)
        self._pointwise.load(load, self.history.vec)

    def _point_amounts(self, vec):
        """C_k w of the state ``vec`` at the pointwise assembly's points (points, species):
        those its diagnostics computed, where it is one of the states kept, else evaluated."""
        values = vec.FV().NumPy()
        for state, amounts in self._kept_amounts:
            if np.array_equal(state, values):
                return amounts
        return self._point_diagnostics(vec, self._diag_mu_values)[:, 1:1 + self.n_mu]

    def _point_diagnostics(self, vec, mu_bar):
        """:meth:`_diagnostic_parts` × w of the state ``vec`` at the pointwise assembly's
        points (points, parts); its amounts kept for the history loads of the next steps."""
        values = self._pointwise.diagnostics(vec, mu_bar, self)
        state = vec.FV().NumPy()
        if not any(np.array_equal(kept, state) for kept, _ in self._kept_amounts):
            self._kept_amounts.append((state.copy(), values[:, 1:1 + self.n_mu]))
        return values

    def _flux_form(self):
        """B(Grad μ, Grad s) with the step's mobilities, whose rows at the permeable dofs are the
        inflow rates (the reaction of the mass equations)."""
        src = self.gf_mob if self.mobility == "lagged" else self.gf
        st_src = self.state_cf(src)
        # Grad μ of the state relative to the bath (:meth:`relative_to_bath`), as the step forms
        self._relative = GridFunction(self.X)
        grads = [self.kin.grad(d) for d in self._split(self._relative.components)[1]]
        tests = [self.kin.grad(s) for s in self._split(self.X.TestFunction())[1]]
        f = BilinearForm(self.X, symmetric=False, nonassemble=True)
        # only the elements at the bath add to its dofs' rows: one Apply over the whole
        # mesh per step cost ~10 % of a 1D run
        at_bath = dx(intrules=self._rules, definedonelements=self._elements_at_bath())
        f += material.mobility_form(grads, tests, st_src["C_mob_weights"], st_src["Minv"],
                                    self.cf_model, C_tied=st_src["C_tied"]) * self.w * at_bath
        return f

    def _elements_at_bath(self):
        """The volume elements that touch a permeable face, where its hat function φ_Γ
        (:meth:`_boundary_masks`) is not zero (a BitArray)."""
        share = np.asarray(ng.Integrate(self._phi_bnd * dx, self.mesh, element_wise=True))
        near = ng.BitArray(self.mesh.ne)
        near.Clear()
        for i in np.nonzero(share > 0.0)[0]:
            near.Set(int(i))
        return near

    def _freedofs(self):
        free = self.X.FreeDofs()
        # no permeable face and ions present: fix the electric gauge (μ_m + z_m δ is a null
        # direction of the closed problem) by pinning the counter-ion potential at one vertex
        if not self.permeable and any(z != 0 for z in self.model.z):
            if self.reduce.parallel:
                raise ValueError("a body with ions and no permeable face does not run on a "
                                 "distributed mesh yet (its electric gauge is pinned at one "
                                 "dof): run it without mpirun")
            k = 2 + next(m for m, z in enumerate(self.model.z) if z != 0)   # blocks: u, μ1, μ_m
            free = ng.BitArray(free)
            free.Clear(self.X.Range(k).start)
        return free

    def _boundary_masks(self):
        """Dirichlet μ dofs of each species (global indices) and their indicator vectors."""
        M = self.M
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

    # ---------------------------------------------------------------------- state
    def _split(self, fields):
        """(u, [μ1, μ_2, …], φ or None, w or None) of a compound trial/test function or a
        GridFunction's components (w: the axial stretch's global unknown, λz = 1 + w)."""
        fields = list(fields)
        phi = fields[self._phi_block] if self.has_phi else None
        w = fields[self._w_block] if self.kin.global_stretch else None
        return fields[0], fields[1:1 + self.n_mu], phi, w

    @property
    def _phi_block(self):
        """Index of φ's block in the compound space (after u and the potentials)."""
        return 1 + self.n_mu

    @property
    def _w_block(self):
        """Index of the axial stretch's block (after φ's, where there is one)."""
        return 1 + self.n_mu + self.has_phi

    def _kin_arg(self, u, w):
        """What the kinematics takes: u, or (u, w) with a free axial stretch."""
        return (u, w) if self.kin.global_stretch else u

    def axial_force(self):
        """Net axial force ∫ P_zz w dV of the unknown state (per radian where w = R): the row of
        the global unknown w in the step's residual, zero at a converged step (its scale:
        ∫ NΩ λz w dV). None without a free axial stretch."""
        if not self.kin.global_stretch:
            return None
        r = self.X.Range(self._w_block)
        return float(self._gradient(self.gf.vec).FV().NumPy()[r.start])

    def polish(self, solve, sweeps=3):
        """Zero net axial force to round-off (a converged Newton solve leaves it at ~ the
        tolerance): Newton corrections for the w row alone, x -= K⁻¹ e_w R_w with the last
        factorisation (``solve``), while |R_w| decreases. The other rows stay as balanced as
        they were: a correction of w alone (w -= R_w / K_ww) moved the mass rows by K_iw δw,
        an amount of ~1e-9 per step created or lost in a long body swollen 100-fold (issue
        23's stress sample). Nothing without a free stretch."""
        if not self.kin.global_stretch:
            return
        r = self.X.Range(self._w_block).start
        x = self.gf.vec
        rhs = x.CreateVector()
        force = self.axial_force()
        for _ in range(sweeps):
            if force == 0.0:
                return
            rhs[:] = 0.0
            rhs[r] = force
            du = solve(rhs)
            self.move(du)
            new = self.axial_force()
            if not abs(new) < abs(force):      # at round-off: keep the better state
                self.move(du, -1.0)
                return
            force = new

    def lambda_z(self):
        """The free axial stretch λz = 1 + w of the unknown state (None without one)."""
        if not self.kin.global_stretch:
            return None
        r = self.X.Range(self._w_block)
        return 1.0 + float(self.gf.vec.FV().NumPy()[r.start])

    def state_cf(self, gf=None, model=None):
        """Derived fields of a state as CoefficientFunctions: u, μ, I1, J, C_k (amounts, the
        bound protons included), C_mobile (free), c_k (free, true), φ, Π, Cg⁻¹, Grad μ and,
        with weak groups, α (charged fraction) and pH (default: the unknown state; the
        constants ``model``'s, default ``cf_model``)."""
        gf = self.gf if gf is None else gf
        u, mu, phi, w = self._split(gf.components)
        arg = self._kin_arg(u, w)
        I1, J = self.kin.invariants(arg)
        m = self.cf_model if model is None else model
        C = material.nominal_concentrations(J, mu, m, phi)
        C_mob = material.mobile_concentrations(J, mu, m, phi)
        st = {"u": u, "mu": mu, "I1": I1, "J": J, "C": C, "C_mobile": C_mob,
              "c": [Ck / J for Ck in C_mob],
              "phi": material.electric_potential(J, mu, m, phi),
              "Pi": material.osmotic_pressure(J, mu, m, phi),
              "Minv": material.mobility_metric(self.kin.metric_inv(arg), m),
              "C_mob_weights": material.mobility_weights(J, C_mob, m),
              "grads": [self.kin.grad(mk) for mk in mu],
              "C_tied": material.tied_concentrations(J, mu, m, phi) if m.tied else None,
              "phi_field": phi,
              "lambda_z": None if w is None else 1.0 + w}
        if m.has_weak_groups:
            st["alpha"] = material.dissociation_degree(mu[1 + m.i_H], phi, m)
        if m.has_weak_groups or m.tied:
            # c_H in mol/L: dimensionless c / (Ω N_A) is mol/m³ = mM
            st["pH"] = -ng.log(st["c"][1 + m.i_H] / m.scales.conc_from_mM(1000.0)) / np.log(10.0)
        return st

    def set_bath(self, mu_bar, gf=None):
        """Set μ_k = μ̄_k on the permeable faces of ``gf`` (default: the unknown), dofs only
        (``GridFunction.Set(..., BND)`` would zero the interior)."""
        gf = self.gf if gf is None else gf
        values = gf.vec.FV().NumPy()
        for k, value in enumerate(mu_bar):
            self.bath_mu[k].Set(value)
            values[self._bnd_dofs[k]] = value

    def set_homogeneous(self, eq):
        """Homogeneous state of an ``Equilibrium`` in every state: u = (λ − 1) X, μ = its values."""
        for gf in (self.gf, self.gf_old, self.gf_older, self.gf_mob):
            gf.components[0].Set(self.kin.reference_displacement(eq.stretches))
            for k, value in enumerate(eq.mu):
                gf.components[1 + k].Set(value)
            if self.has_phi:
                gf.components[self._phi_block].Set(eq.phi)
            if self.kin.global_stretch:
                gf.components[self._w_block].Set(eq.stretches[2] - 1.0)
            self.set_bath(eq.mu, gf)

    def set_step(self, coefficients, extrapolation=(1.0, 0.0)):
        """The step's time discretisation: ``coefficients`` (c_old, c_older, β Δt) of
        C^{n+1} − c_old C^n − c_older C^{n−1} = β Δt Div(L Grad μ); the lagged mobilities at
        e_old x_n + e_older x_{n−1} (``extrapolation``), or at x_n where that extrapolation
        leaves the admissible set (J <= 1 somewhere)."""
        c_old, c_older, beta_dt = coefficients
        self.c_old.Set(c_old)
        self.c_older.Set(c_older)
        self.beta_dt.Set(beta_dt)
        if self.mobility != "lagged":
            return
        e_old, e_older = extrapolation
        if e_older == 0.0 and e_old == 1.0:
            self.gf_mob.vec.data = self.gf_old.vec
            return
        self.gf_mob.vec.data = e_old * self.gf_old.vec + e_older * self.gf_older.vec
        J = self.state_cf(self.gf_mob)["J"]
        if ng.Integrate(ng.IfPos(J - 1.0 - 1e-12, 0.0, 1.0), self.mesh) > 0:
            self.gf_mob.vec.data = self.gf_old.vec

    def keep_fixed(self, source):
        """Copy the fixed (Dirichlet, gauge) dofs of ``source`` into the unknown: a predictor
        must not move them (extrapolated round-off would translate the body)."""
        x = self.gf.vec.FV().NumPy()
        x[self._fixed_idx] = source.FV().NumPy()[self._fixed_idx]

    # ---------------------------------------------------------------------- nonlinear system
    @property
    def x(self):
        """The unknown (state n+1), updated in place by the nonlinear solver."""
        return self.gf.vec

    @property
    def newton_threads(self):
        """Whether Newton's solve runs inside NGSolve's TaskManager: NGSolve's assembly with
        :attr:`threads`; the pointwise assembly takes the threads for its evaluations only
        (numpy and UMFPACK run slower beside the TaskManager's spinning threads: the peer's
        Jacobian 27 against 18 ms, the LU 107 against 86 ms)."""
        return self.threads and self._pointwise is None

    def matrix_scale(self):
        """β Δt: the step's matrix changes with it (a kept factorisation is checked on it)."""
        return self.beta_dt.Get()

    def begin_solve(self):
        """Assemble the step's history load; return the size of the residual's terms (the
        storage load ∫ C_k s_i): rows are differences of terms of that size, so ||R|| below
        ~1e-12 of it is round-off. A solve begins on the stored state: the low digits of an
        earlier solve's updates (:meth:`move`) are dropped, so that a run resumed from its
        checkpoint (which stores the state alone) repeats the uninterrupted run bit for bit."""
        self._low = self._low_of = None
        self._assemble_history()
        h = self.history.vec
        self._species_loads = [self.free_norm(h, rows) for rows in self._species_rows]
        return self.free_norm(h)

    def residual(self, vec, out, assemble_history=False):
        """out = R(vec): the gradient of the step's incremental potential (with the implicit
        flux terms), the history load included (assembled by :meth:`begin_solve`)."""
        if assemble_history:
            self._assemble_history()
        out.data = self._gradient(vec) + self.history.vec
        if self.viscosity:
            vis, bdt = self._viscous, self.beta_dt.Get()
            v, Kv = vis["v"], vis["Kv"]
            v.data = vec - self.c_old.Get() * self.gf_old.vec - self.c_older.Get() * self.gf_older.vec
            Kv.data = vis["K"] * v
            out.data += (self.viscosity / bdt) * Kv
            #: the viscosity's dissipation rate η vᵀ K_v v at ``vec`` (v = its rate)
            self.viscous_power = self.viscosity * v.InnerProduct(Kv) / (bdt * bdt)

    def set_viscosity(self, eta):
        """Add (η ≥ 0) or remove (0) a viscous stress of the network, η Grad v with v the
        displacement rate of the step: the incremental potential gains
        η/(2 β Δt) |Grad(u − c_old u_n − c_older u_{n−1})|² (the hoop term too). It turns a
        snap-through (a fold where the step has no solution near the last state) into a fast
        but resolvable transient, on the relaxation time η/NΩ; with Δt ≫ that time it is a
        negligible load (docs/theory.md §9)."""
        if not (math.isfinite(eta) and eta >= 0.0):
            raise ValueError(f"viscosity must be a finite number >= 0, got {eta!r}")
        self.viscosity = float(eta)
        if eta and self._viscous is None:
            # the Hessian of ½ I1 is the constant quadratic form |Grad v|² (+ hoop, + axial)
            I1, _ = self._invariants(self.X.TrialFunction())
            k = BilinearForm(self.X, symmetric=False)
            k += Variation(0.5 * I1 * self.w * self.dx)
            zero = self.gf.vec.CreateVector()
            zero[:] = 0.0
            k.AssembleLinearization(zero)
            self._viscous = {"form": k, "K": k.mat, "v": self.gf.vec.CreateVector(),
                             "Kv": self.gf.vec.CreateVector()}

    def _gradient(self, vec):
        """The step form's gradient at ``vec`` (the residual without the history load)."""
        if self._pointwise is not None:
            return self._pointwise.gradient(self.relative_to_bath(vec), self._res, self)
        if self.res_form is None:
            self.a.Apply(self.relative_to_bath(vec), self._res)
            return self._res
        self._arg.vec.data = self.relative_to_bath(vec)
        self.res_form.Assemble()
        return self.res_form.vec

    def relative_to_bath(self, vec, low_digits=True):
        """A state with its potentials relative to the bath's, μ_k − μ̄_k (the values of
        :meth:`set_bath`), as the step forms take it (a work vector, valid until the next
        call); for the unknown, with the low digits of Newton's updates (:meth:`move`) unless
        ``low_digits`` is False."""
        if self._rel_vec is None:
            self._rel_vec = vec.CreateVector()
        out = self._rel_vec
        out.data = vec
        values = out.FV().NumPy()
        for k in range(self.n_mu):
            r = self.X.Range(1 + k)
            values[r.start:r.stop] -= self.bath_mu[k].Get()
        if low_digits and vec is self.gf.vec:
            low = self._low_digits()
            if low is not None:
                values += low
        return out

    def move(self, du, alpha=1.0):
        """x −= α du for the unknown x, in compensated (two-sum) arithmetic: the sum's rounding
        error is kept (:meth:`relative_to_bath` adds it). A potential is stored absolute
        (|μ| ~ 10 near ln c), so one ulp of it is ~2e-15 kT, and the flux rows of a step of
        Δt D/h² ~ 1e10 see ~1e-5 of the storage per ulp: the mass balance could not be solved
        below ~1e-7 (issue 23's stress sample: 1.6e-8 – 2.2e-7 of an ion lost over a run).
        The kept digits serve the solve that made them and what is computed from its result
        (the inflow): the next solve (:meth:`begin_solve`), or setting the unknown otherwise,
        drops them. On a distributed mesh a plain update (NGSolve's vectors keep their parallel
        status there)."""
        if self.reduce.parallel:
            self.gf.vec.data -= alpha * du
            return
        x = self.gf.vec.FV().NumPy()
        low = self._low_digits()
        b = -alpha * du.FV().NumPy() + (0.0 if low is None else low)
        s = x + b
        bb = s - x
        self._low = (x - (s - bb)) + (b - bb)
        x[:] = s
        self._low_of = s.copy()

    def _low_digits(self):
        """The kept low digits of the unknown, or None where it was set since :meth:`move`."""
        if self._low is None:
            return None
        if not np.array_equal(self.gf.vec.FV().NumPy(), self._low_of):
            self._low = self._low_of = None
        return self._low

    def linearization(self, vec):
        """Newton's matrix at ``vec`` (assembled; factorise it on :attr:`freedofs`)."""
        if self._pointwise is not None and self._has_matrix:
            return self._with_viscosity(self._pointwise.matrix(self.relative_to_bath(vec),
                                                               self.a.mat, self))
        self.a.AssembleLinearization(self.relative_to_bath(vec))   # (first: the pattern)
        self._has_matrix = True
        return self._with_viscosity(self.a.mat)

    def _with_viscosity(self, mat):
        """``mat`` + η/(β Δt) K_v (:meth:`set_viscosity`): both forms' matrices have the
        space's element graph, so their value arrays add entry by entry."""
        if self.viscosity:
            mat.AsVector().data += (self.viscosity / self.beta_dt.Get()) * \
                self._viscous["K"].AsVector()
        return mat

    def preconditioner(self, vec=None):
        """An approximate inverse of Newton's matrix at ``vec`` (default: the unknown), for a
        Krylov solver (:class:`ngsgel.solvers.KrylovSolver`): NGSolve's BDDC of the
        block-diagonal matrix of :meth:`_preconditioner_form` (docs/theory.md §6b). Parallel
        on a distributed mesh; built anew at every call (one assembly of that form)."""
        if self._pre is None:
            if self.has_phi or self.kin.global_stretch or self.mesh.dim == 1:
                raise ValueError(
                    "linear_solver='krylov' needs a 2D or 3D mesh, φ in closed form (monovalent "
                    "ions, no weak groups) and no global axial stretch; got "
                    f"{self.mesh.dim}D, φ {'a field' if self.has_phi else 'closed form'}, "
                    f"kinematics '{self.kin.name}': use the direct solver")
            with _symbolic_derivatives():
                form = self._preconditioner_form()
            self._pre = (form, ng.Preconditioner(form, "bddc"))
        form, bddc = self._pre
        self._pre_state.vec.data = self.relative_to_bath(self.x if vec is None else vec)
        form.AssembleLinearization(self._pre_state.vec)
        return bddc.mat

    def _preconditioner_form(self):
        """A Variation whose Hessian at the state ``_pre_state`` is block-diagonal: the step
        matrix's displacement block K_uu = ∂²Ŵ/∂u² (the potentials frozen), and for the
        potentials an approximation of the Schur complement K_μμ − K_μu K_uu⁻¹ K_uμ,
            ∂²Ŵ/∂μ² − β Δt L − c cᵀ / w'',
        the capacity, the flux term with its mobilities frozen, and the fixed-stress term of
        poroelasticity (Kim, Tchelepi & Juanes 2011; Mikelić & Wheeler 2013): the coupling of
        the potentials to a local dilation F → (1 + s) F, c_k = ∂C_k/∂s, over its stiffness
        w'' = ∂²Ŵ/∂s² at fixed μ. Its potential blocks are negative like the step matrix's;
        BDDC treats each block on its own."""
        model, kin = self.cf_model, self.kin
        self._pre_state = GridFunction(self.X)
        u, dmu, _, _ = self._split(self.X.TrialFunction())
        u0, dmu0, _, _ = self._split(self._pre_state.components)
        mu = [d + ref for d, ref in zip(dmu, self.bath_mu)]
        mu0 = [d + ref for d, ref in zip(dmu0, self.bath_mu)]
        I1, J = kin.invariants(u)
        I1_0, J0 = kin.invariants(u0)
        energy = (material.grand_energy(I1, J, mu0, model)
                  + material.grand_energy(I1_0, J0, mu, model))
        C = material.mobility_weights(J0, material.mobile_concentrations(J0, mu0, model), model)
        Minv = material.mobility_metric(kin.metric_inv(u0), model)
        energy = energy - self.beta_dt * material.dissipation_potential(
            [kin.grad(d) for d in dmu], C, Minv, model)
        s = ng.Parameter(0.0)
        I1_s, J_s = kin.dilated_invariants(u0, s)
        stiffness = material.grand_energy(I1_s, J_s, mu0, model).Diff(s).Diff(s)
        coupling = sum(Ck.Diff(s) * (d - d0) for Ck, d, d0 in
                       zip(material.nominal_concentrations(J_s, mu0, model), dmu, dmu0))
        energy = energy - ng.IfPos(stiffness, 0.5 * coupling * coupling / stiffness, 0.0)
        a = BilinearForm(self.X, symmetric=False)
        # (built on demand: "auto" compiles nothing that its compile='real' run may not have)
        a += Variation((self._c(energy * self.w) if self._mode != "auto"
                        else self._interpreted(energy * self.w)) * self.dx)
        return a

    def boundary_layer_thickness(self):
        """The thinnest element at the bath (touching a permeable face), in L0: its measure
        over its longest edge to the power dim − 1 (the width across a graded layer)."""
        at_bath = set(int(d) for d in self._bnd_dofs[0] - self.X.Range(1).start)
        mesh, dim, thinnest = self.mesh, self.mesh.dim, np.inf
        for el in mesh.Elements(ng.VOL):
            if not at_bath.intersection(self.M.GetDofNrs(el)):
                continue
            pts = np.array([mesh[v].point for v in el.vertices])[:, :dim]
            if dim == 1:
                thinnest = min(thinnest, float(np.ptp(pts)))
                continue
            edge = max(np.linalg.norm(np.subtract(*(mesh[v].point for v in mesh[e].vertices)))
                       for e in el.edges)
            thinnest = min(thinnest, _measure(pts) / edge ** (dim - 1))
        return -float(self.reduce.max(-thinnest))

    def stability(self, vec):
        """Is ``vec`` a stable state of the step's incremental potential (docs/theory.md §9)?
        That potential is a saddle, a minimum in u and a maximum in μ (and φ), so its matrix
        has as many negative eigenvalues as free μ and φ dofs (Sylvester's law of inertia:
        those of the μ block −C, plus those of the stiffness the step sees, the Schur
        complement A + B C⁻¹ Bᵀ). One more is a mechanical instability: a displacement mode
        that lowers the potential, e.g. the creasing or wrinkling of a surface layer that
        swells against the body it is bonded to. Returns (extra negative eigenvalues, where
        the mode is largest, as text), or None where the check does not run (a distributed
        mesh; more than ``solvers.EIGEN_MAX_DOFS`` free dofs)."""
        from .solvers import symmetric_spectrum
        if self.reduce.parallel:
            return None
        # the gel's own stiffness: without a stabilising viscosity (:meth:`set_viscosity`)
        eta, self.viscosity = self.viscosity, 0.0
        try:
            mat = self.linearization(vec)
        finally:
            self.viscosity = eta
        free = self._free_idx
        mech = (free >= self.X.Range(0).start) & (free < self.X.Range(0).stop)
        if self.kin.global_stretch:
            w = self.X.Range(self._w_block)
            mech |= (free >= w.start) & (free < w.stop)
        values = symmetric_spectrum(mat, free)
        if values is None:
            return None
        extra = int(np.sum(values < 0)) - int(np.sum(~mech))
        if extra <= 0:
            return 0, ""
        # the mode: A's lowest eigenvector (A + B C⁻¹ Bᵀ ≥ A, so A is indefinite too)
        _, vecs = symmetric_spectrum(mat, free[mech], vectors=True)
        mode = GridFunction(self.X)
        mode.vec[:] = 0.0
        mode.vec.FV().NumPy()[free[mech]] = vecs[:, 0]
        u = mode.components[0]
        share = np.array(ng.Integrate(ng.InnerProduct(u, u), self.mesh, element_wise=True))
        i = int(np.argmax(share))
        return extra, f"largest in element {i} near {self._centre(i)} of the dry mesh"

    def _centre(self, i):
        """The centre of volume element ``i`` of the dry mesh, as text "(x, y)"."""
        el = self.mesh[ng.ElementId(ng.VOL, i)]
        pts = np.array([self.mesh[v].point for v in el.vertices])
        return "(" + ", ".join(f"{c:.4g}" for c in pts.mean(axis=0)) + ")"

    def free_norm(self, vec, idx=None):
        """Euclidean norm over the free rows (``idx``: a subset of them, e.g. the mass rows);
        on a distributed mesh over all ranks (the vector made consistent, each dof counted
        at its master rank)."""
        if not self.reduce.parallel:
            v = vec.FV().NumPy()[self._free_idx if idx is None else idx]
            with np.errstate(over="ignore"):      # a diverging iterate: inf, which Newton rejects
                return float(np.sqrt(np.dot(v, v)))
        if self._cumulated is None:
            self._cumulated = vec.CreateVector()
        c = self._cumulated
        c.data = vec
        c.Cumulate()
        v = c.FV().NumPy()[self._free_norm_idx if idx is None else idx]
        return float(np.sqrt(self.reduce.sum(float(np.dot(v, v)))))

    def balance_norm(self, res):
        """Imbalance of the residual's mass rows, each species relative to its own storage
        load (:meth:`begin_solve`): every unbalanced row is an amount of that species created
        or lost, and a trace species (H⁺ at high pH: 1e-6 of the solvent's load) would
        otherwise pass on the solvent's scale."""
        return max((self.free_norm(res, rows) / load
                    for rows, load in zip(self._species_rows, self._species_loads) if load > 0),
                   default=0.0)

    def update_norm(self, du):
        """Max-norm of an update (u in L0, μ in kT, φ in kT/e), the electric gauge direction
        removed."""
        return self.reduce.max(float(max(np.abs(b).max(initial=0.0)
                                         for b in self._gauge_free_blocks(du, with_phi=True))))

    def max_norm(self, vec):
        """Max-norm of a consistent vector (a state, an update) over every dof and rank."""
        return self.reduce.max(float(np.abs(vec.FV().NumPy()).max(initial=0.0)))

    def where(self, du=None):
        """Where the iterate is worst: the element of smallest J (after subtracting the update
        ``du``, if given), as text for error messages (over all ranks)."""
        value, text = self._worst_element(du)
        if self.reduce.parallel:
            value, text = min(self.reduce.allgather((value, text)))
        return text or "location unavailable"

    def _worst_element(self, du):
        """(smallest J, its description) on this rank's elements; (inf, "") without any."""
        try:
            if du is not None:
                self.gf.vec.data -= du
            g = GridFunction(ng.L2(self.mesh, order=0))
            g.Set(self.state_cf(self.gf)["J"])
            if du is not None:
                self.gf.vec.data += du
            v = g.vec.FV().NumPy()
            if v.size == 0:
                return np.inf, ""
            bad = ~np.isfinite(v)
            i = int(np.argmax(bad)) if bad.any() else int(np.argmin(v))
            rank = f" on rank {self.reduce.rank}" if self.reduce.parallel else ""
            return (-np.inf if bad.any() else float(v[i])), \
                f"smallest J = {v[i]:.4g} in element {i}{rank} near {self._centre(i)} of the " \
                "dry mesh"
        except Exception:      # diagnostics must never hide the original failure
            return np.inf, ""

    def _gauge_free_blocks(self, vec, with_phi=False):
        """Blocks of a compound vector (u, μ1, μ_2, …, and φ if ``with_phi``) as numpy arrays,
        with the electric gauge direction μ_m += z_m δ (φ += δ) removed from the solute blocks.

        That direction moves no concentration; at small Δt it is set only by the Δt-weighted
        current, so its round-off (up to ~1e-6 on coarse far-field elements) would otherwise
        stall Newton's update test and the time-error estimate."""
        v = vec.FV().NumPy()
        r = [self.X.Range(k) for k in range(1 + self.n_mu)]
        blocks = [v[r[k].start:r[k].stop] for k in range(1 + self.n_mu)]
        if self.kin.global_stretch:      # w = λz − 1 is a displacement gradient: u's block
            p = self.X.Range(self._w_block)
            blocks[0] = np.concatenate([blocks[0], v[p.start:p.stop]])
        z = np.array(self.model.z, float)
        zz = float(z @ z)
        if zz > 0:
            ions = np.array(blocks[2:])
            # the gauge moves φ by δ too; φ lives on other dofs, so remove it by its mean
            # shift (the δ of the solute blocks), which is exact for a pure gauge update
            delta = z @ ions / zz
            ions = ions - np.outer(z, delta)
            blocks[2:] = list(ions)
            if self.has_phi and with_phi:      # a φ field exists only with ions (zz > 0)
                p = self.X.Range(self._phi_block)
                mean = (self.reduce.sum(float(delta.sum())) /
                        max(self.reduce.sum(delta.size), 1)) if self.reduce.parallel \
                    else float(np.mean(delta))
                blocks.append(v[p.start:p.stop] - mean)
        return blocks

    def block_norms(self, vec):
        """Max-norm of every block (0 = u, 1 = μ1, 2.. = solutes, gauge-free) of a vector.

        The max norm, not an RMS: errors live in boundary layers a few elements wide, which a
        mesh-wide RMS would dilute."""
        return [self.reduce.max(float(np.abs(b).max(initial=0.0)))
                for b in self._gauge_free_blocks(vec)]

    # ---------------------------------------------------------------------- integrals
    def integrate(self, cf):
        """∫_B0 cf w dV on the reference body, in the quadrature of the weak form (so that
        amounts obey the discrete balance exactly)."""
        # the symbolic form of Integrate gives this rank's part (the plain one sums the ranks)
        return self.reduce.sum(ng.Integrate(cf * self.w * self.dx, self.mesh))

    def boundary_inflow(self):
        """Rate of inflow of each species through the permeable faces, from the flux
        residual at the Dirichlet dofs (consistent with the discrete balance)."""
        self._relative.vec.data = self.relative_to_bath(self.gf.vec)
        self.flux_form.Apply(self.gf.vec, self._res)
        return [ng.InnerProduct(m, self._res) for m in self._masks]

    def _diagnostic_parts(self, gf, model, mu_bar):
        """(J, [C_k], the grand potential density W − Σ μ̄_k C_k) of the state ``gf`` with the
        constants of ``model`` and the bath's potentials ``mu_bar`` (Parameters)."""
        st = self.state_cf(gf, model)
        G = material.grand_potential_density(st["I1"], st["J"], st["mu"], mu_bar, model,
                                             st["phi_field"])
        return st["J"], st["C"], G

    def diagnostics(self, mu_bar):
        """Volume ∫ J w dV (per radian for axisymmetry), amounts ∫ C_k, boundary-hat amounts
        B_k = ∫ C_k φ_Γ (φ_Γ: the P1 function that is 1 at the permeable dofs, the amount its
        hat functions carry, part of what the bath supplies) and the grand potential
        ∫ (W − Σ μ̄_k C_k) of the unknown state, in one integration of a compiled vector
        CoefficientFunction (built once)."""
        n = self.n_mu
        self._diag_mu_values = [float(m) for m in mu_bar]
        if self._pointwise is not None:
            # the same parts at the points (compiled with the step's forms), summed with the
            # quadrature weights
            values = self._point_diagnostics(self.gf.vec, mu_bar)
            weights = self._pointwise.point_weights
            if self._phi_bnd_points is None:
                self._phi_bnd_points = self._pointwise.at_points(self._phi_bnd)[:, 0]
            v = (weights @ values).tolist()
            boundary = ((weights * self._phi_bnd_points) @ values[:, 1:1 + n]).tolist()
            return {"volume": v[0], "amounts": v[1:1 + n], "boundary_amounts": boundary,
                    "grand_potential": v[1 + n]}
        if self._diag_cf is None:
            J, C, G = self._diagnostic_parts(self.gf, self.cf_model, self._diag_mu)
            parts = [J] + C + [Ck * self._phi_bnd for Ck in C] + [G]
            self._diag_cf = (ng.CoefficientFunction(tuple(parts)) * self.w).Compile()
        for par, value in zip(self._diag_mu, mu_bar):
            par.Set(value)
        # the vector form of Integrate takes an order, not dx's rules: the same rule of order
        # self.intorder for every element type (checked against the scalar integrals). Passed
        # by position: with order= as a keyword NGSolve 6.2.2608 keeps ~400 B per call (a
        # leak of 0.4 GB over 10⁶ steps, benchmarks/memory.md)
        v = ng.Integrate(self._diag_cf, self.mesh, ng.VOL, self.intorder)
        return {"volume": v[0], "amounts": list(v[1:1 + n]),
                "boundary_amounts": list(v[1 + n:1 + 2 * n]), "grand_potential": v[1 + 2 * n]}

    @property
    def ndof(self):
        """Dofs of the compound space (of this rank's part on a distributed mesh)."""
        return self.X.ndof

    @property
    def ndof_global(self):
        """Dofs of the whole problem (over all ranks of a distributed mesh)."""
        return self.X.ndofglobal if self.reduce.parallel else self.X.ndof
