"""The step's residual and Newton matrix assembled at the integration points (compile="real").

NGSolve's energy integrators differentiate the step integrand by automatic differentiation,
element by element and once per pair of proxy components; this module differentiates it once,
symbolically, and evaluates every derivative at every integration point of the mesh in one
compiled pass (the way generated element kernels do):

- the integrand Ŵ − β Δt Φ (lagged) or Ŵ with the implicit flux term (:meth:`GelForms._integrands`,
  the one source of the equations) is written in *variables* q = (u, Grad u, μ_k, Grad μ_k, φ)
  of the state and the test functions;
- g = ∂/∂q of it (the energy by the state's variables, the flux term by the tests': it is
  linear in them) and H = ∂g/∂q (by the state's) are CoefficientFunctions of the state,
  compiled to C++ and evaluated at all points of the mesh in one call (``MapToAllElements``
  on the forms' own rule);
- the lagged dissipation −β Δt Φ(Grad μ) is quadratic in Grad μ with the mobilities of a known
  state: its Hessian A (per point) is evaluated once per step, where that state or β Δt
  has changed, and adds A Grad μ to g and A to H (the state's Grad u then enters neither
  code: the residual 4.3 -> 3.5 ms for the lagged neutral gel of benchmarks/peer.md);
- with Bₑ the values of the proxies q(φⱼ) at an element's points (from NGSolve's
  ``IntegrationRuleSpace``, once per mesh) and w the quadrature weights, the residual is
  Σₑ Bₑᵀ w g (one sparse matrix acting on g) and the matrix Σₑ Bₑᵀ w H Bₑ, field block by
  field block, scattered into the step form's sparse matrix in place.

The same residual and matrix as the ``Variation`` (tests/test_parts.py). With realcompile,
per call on 9-11k dofs in plane strain, 3-4x (neutral gel) and 5-5.5x (charged gel, NaCl)
faster than the ``Compile()`` forms (benchmarks/peer.md). Interpreted (``Compile()``), the
symbolic Hessian is slower than NGSolve's AD, so this is the realcompile path only. The
material constants enter as Parameters (:class:`ngsgel.forms.ParameterModel`): one compiled
code per model structure, whatever the values (:attr:`PointwiseAssembly.fingerprint`).
"""
import collections
import functools
import hashlib

import numpy as np
import ngsolve as ng
import scipy.sparse as sp
from ngsolve.comp import IntegrationRuleSpace

from ._cores import task_manager

#: Bₑ's size above which the forms keep NGSolve's assembly (doubles: 8 bytes each)
MAX_POINT_VALUES = 5e7
#: elements of at most this many dofs take Kₑ = Bₑᵀ w H Bₑ with the whole Bₑ (P2×P1 in 1D, 9
#: dofs with NaCl: 2.0 -> 0.3 ms per matrix on 480 cells); larger ones field block by field
#: block, which skips the blocks' zeros (P2 triangles: 21 dofs, 15 proxy components)
DENSE_MAX_DOFS = 16


def _kronecker(Bk, dim, mesh_dim):
    """A vector H1 field's proxies (dim values, then the dim × mesh_dim gradient row by row)
    as the same scalar basis in each component, on the component's own element dofs (its
    dofs component after component): (the components (dim, 1 + mesh_dim): value and
    gradient of each, S (elements, points, 1 + mesh_dim, scalar dofs)); None for a scalar
    field or another layout. Its blocks of Kₑ then take products with S alone: a third of
    the work for a 3D displacement (benchmarks/RESULTS.md)."""
    if dim < 2 or Bk.shape[2] != dim * (1 + mesh_dim) or Bk.shape[3] % dim:
        return None
    nds = Bk.shape[3] // dim
    comps = np.array([[i] + [dim + i * mesh_dim + j for j in range(mesh_dim)]
                      for i in range(dim)])
    S = np.ascontiguousarray(Bk[:, :, comps[0], :nds])
    rebuilt = np.zeros_like(Bk)
    for i in range(dim):
        rebuilt[:, :, comps[i], i * nds:(i + 1) * nds] = S
    return (comps, S) if np.array_equal(rebuilt, Bk) else None


def _H_block(H, ca, cb):
    """H[:, :, ca, cb] (elements, points, len(ca), len(cb)) in one gather."""
    ne, nq, n = H.shape[:3]
    ca, cb = np.arange(n)[ca], np.arange(n)[cb]
    return H.reshape(ne, nq, n * n)[:, :, (ca[:, None] * n + cb[None, :]).ravel()].reshape(
        ne, nq, len(ca), len(cb))


def _element_block(K, H, a, b):
    """K[:, j_a, j_b] = Σ_q B_aᵀ w H_ab B_b for the fields' blocks ``a`` and ``b`` (dicts:
    components ``c``, dofs ``j`` and either B, Bᵀw or, for a vector field, the scalar basis
    S and its (w S)ᵀ: :func:`_kronecker`); H (elements, points, n, n)."""
    ne, nq = H.shape[:2]
    jb = b["j"].stop - b["j"].start
    if "S" not in b:
        Bb, right = b["B"], lambda Hab: (Hab @ Bb).reshape(ne, -1, jb)
        cb = b["c"]
    else:
        # Σ_s H[(·), (k, s)] S[s, b]: the rows (·) against each component k's scalar basis
        S, cb = b["S"], b["c"].ravel()
        R = S.shape[2]
        right = lambda Hab: (Hab.reshape(ne, nq, -1, R) @ S).reshape(ne, -1, jb)
    if "S" not in a:
        K[:, a["j"], b["j"]] = a["BT_w"] @ right(_H_block(H, a["c"], cb))
        return
    SwT, nds = a["SwT"], a["SwT"].shape[1]
    for i, ci in enumerate(a["c"]):          # the rows of component i: its scalar basis
        rows = slice(a["j"].start + i * nds, a["j"].start + (i + 1) * nds)
        K[:, rows, b["j"]] = SwT @ right(_H_block(H, ci, cb))


def _same_basis_merged(blocks):
    """Consecutive scalar fields' blocks of one basis (the potentials μ_k, all P1) as one
    block of that scalar basis S, laid out as a vector field's (:func:`_kronecker`): one
    product per pair of blocks instead of one per pair of fields (9 -> 1 for NaCl)."""
    merged, run = [], []

    def close():
        if len(run) > 1:
            merged.append({"c": np.array([np.arange(b["c"].start, b["c"].stop) for b in run]),
                           "j": slice(run[0]["j"].start, run[-1]["j"].stop),
                           "S": run[0]["B"], "SwT": run[0]["BT_w"]})
        else:
            merged.extend(run)
        run.clear()
    for block in blocks:
        if not ("B" in block and run and block["j"].start == run[-1]["j"].stop
                and np.array_equal(block["B"], run[0]["B"])):
            close()
        (run if "B" in block else merged).append(block)
    close()
    return merged


def _symmetric_block(K, H, a):
    """K[:, j_a, j_a] = Σ_q B_aᵀ w H_aa B_a for a vector field's block (the scalar basis S,
    :func:`_kronecker`) whose H_aa is symmetric: the strips of component i against the
    components l ≥ i, the rest their transposes (the displacement's: its rows are the
    energy's alone, ∂²Ŵ/∂q_a², the flux term having the potentials' tests only). 2/3 of the
    work in 3D, 3/4 in 2D."""
    ne, nq = H.shape[:2]
    S, SwT = a["S"], a["SwT"]
    R, nds = S.shape[2], SwT.shape[1]
    comps = a["c"]                                   # (components, R)
    dim, j0 = len(comps), a["j"].start
    end = j0 + dim * nds
    for i in range(dim):
        H_il = _H_block(H, comps[i], comps[i:].ravel())
        right = (H_il.reshape(ne, nq, -1, R) @ S).reshape(ne, nq * R, (dim - i) * nds)
        strip = SwT @ right                          # rows of i, columns of l ≥ i
        r0 = j0 + i * nds
        K[:, r0:r0 + nds, r0:end] = strip
        K[:, r0 + nds:end, r0:r0 + nds] = strip[:, :, nds:].transpose(0, 2, 1)


class _Field(ng.CoefficientFunction):
    """A variable standing for a field in the integrand: its value is ``value``, and
    ``Grad(field)`` (``grad`` for a scalar) gives the variable ``gradient``."""

    def __init__(self, value, gradient=None):
        super().__init__(value)
        self.gradient = gradient

    def Operator(self, name):
        if self.gradient is not None and name in ("Grad", "grad"):
            if name == "grad" and len(self.gradient.dims) > 1:
                return self.gradient.trans
            return self.gradient
        raise KeyError(f"{name} of a pointwise field")


def _flat(cf):
    """The components of a scalar, vector or matrix CoefficientFunction, row by row."""
    if not cf.dims or cf.dim == 1:
        return [cf if not cf.dims else cf[0]]
    flat = cf.Reshape((cf.dim,)) if len(cf.dims) > 1 else cf
    return [flat[i] for i in range(cf.dim)]


def _variable(shape, value=None):
    """A variable of ``shape``: the given state quantity, or a constant placeholder of ones
    (for the tests: the integrand is linear in them. A zero constant would not do: NGSolve
    differentiates a zero variable to zero)."""
    if value is None:
        n = int(np.prod(shape)) if shape else 1
        value = ng.CF((1.0,) * n, dims=shape) if shape else ng.CF(1.0)
    elif shape and len(shape) == 1:
        value = ng.CF(tuple(value[i] for i in range(shape[0])))   # a component GF is no node
    return value.MakeVariable()


def _has_gradient(space):
    """H1 fields enter the integrand with their gradient, L2 ones (φ) by value only."""
    return not isinstance(space, ng.L2)


def _n_components(field, space, mesh_dim):
    """How many proxy components a field (a GridFunction component or a proxy of ``space``)
    has: its value's, and its gradient's (``space.dim`` is 1 for a VectorH1)."""
    return field.dim * (1 + _has_gradient(space) * mesh_dim)


def applicable(forms):
    """Why the pointwise assembly cannot serve ``forms``, or None where it can."""
    if forms.reduce.parallel:
        return "a distributed mesh"
    if forms.kin.global_stretch:
        return "a global axial stretch (a dof of every element)"
    if forms.intorder % 2:
        return "an odd integration order (NGSolve's IntegrationRuleSpace takes even ones)"
    X, mesh = forms.X, forms.mesh
    n = sum(_n_components(f, c, mesh.dim) for f, c in zip(X.TrialFunction(), X.components))
    count, per_element = {}, {}          # elements of each type; its points × its dofs
    for el in mesh.Elements(ng.VOL):
        if el.type not in count:
            count[el.type] = 0
            per_element[el.type] = (len(ng.IntegrationRule(el.type, forms.intorder).points)
                                    * len(X.GetDofNrs(el)))
        count[el.type] += 1
    if sum(count[t] * per_element[t] for t in count) * n > MAX_POINT_VALUES:
        return "a mesh whose point values exceed the budget (MAX_POINT_VALUES)"
    return None


#: built assemblies kept in this process (the latest ones)
KEPT = 4
_kept = collections.deque(maxlen=KEPT)


def shared(assembly, compile):
    """An assembly of this process that serves ``assembly``'s forms as well (the same
    structure, mesh and constants: e.g. the next of a figure's companion runs in a worker,
    :meth:`PointwiseAssembly.serves`), else ``assembly`` built with ``compile``: a compile
    costs ~0.2 s of the compiler and the linker in every run."""
    for kept in reversed(_kept):
        if kept.serves(assembly):
            _kept.remove(kept)
            _kept.append(kept)
            return kept
    assembly.build(compile)
    _kept.append(assembly)
    return assembly


class PointwiseAssembly:
    """Residual and matrix of a :class:`ngsgel.forms.GelForms` step at its integration points.

    Its expression trees are built here; :meth:`build` compiles them (realcompile) and
    sets up, once per mesh, the point values of the proxies (Bₑ, ne × points × components ×
    element dofs), the quadrature weights and (on the first :meth:`matrix`) where each
    element entry goes in the step form's sparse matrix.
    """

    def __init__(self, forms):
        from .forms import ParameterModel
        X = forms.X
        self._forms = forms
        self.state = ng.GridFunction(X)
        # its own leaves (the constants, μ̄_k, β Δt, the lagged mobilities' state), set from
        # the forms it serves at every call (:meth:`_sync`): one compiled code then serves
        # every forms of the same mesh and structure in the process (:func:`shared`)
        self.params = ParameterModel(forms.model)
        self.bath_mu = [ng.Parameter(0.0) for _ in forms.bath_mu]
        self.beta_dt = ng.Parameter(0.0)
        self.gf_mob = ng.GridFunction(X) if forms.mobility == "lagged" else None
        fields, tests, state_vars, test_vars, proxies = [], [], [], [], []
        self._field_comps = []                 # each field's range of proxy components
        self._field_dims = []                  # each H1 field's components (0: L2)
        grad_var = {}                          # field → the index of its gradient's variable
        value_var = {}                         # field → the index of its value's variable
        for k, (comp, trial) in enumerate(zip(self.state.components, X.TrialFunction())):
            shape = tuple(comp.dims) if comp.dim > 1 else ()
            value = _variable(shape, comp)
            has_grad = _has_gradient(comp.space)
            grad = ng.Grad(comp).MakeVariable() if has_grad else None
            t_value = _variable(shape)
            t_grad = _variable(tuple(grad.dims)) if has_grad else None
            value_var[k] = len(state_vars)
            if has_grad:
                grad_var[k] = len(state_vars) + 1
            fields.append(_Field(value, grad))
            tests.append(_Field(t_value, t_grad))
            state_vars += [value] + ([grad] if has_grad else [])
            test_vars += [t_value] + ([t_grad] if has_grad else [])
            proxies += [trial] + ([ng.Grad(trial)] if has_grad else [])
            self._field_dims.append(comp.dim if has_grad else 0)
            start = self._field_comps[-1][1] if self._field_comps else 0
            self._field_comps.append((start, start + _n_components(comp, comp.space,
                                                                   forms.mesh.dim)))
        # the constants as Parameters: one code serves every value of them
        energy, flux, lagged = forms._integrands(fields, tests, self.params, leaves=self)
        g, columns = [], []
        for sv, tv in zip(state_vars, test_vars):
            d = energy.Diff(sv)
            columns.append(np.arange(len(g), len(g) + len(_flat(d))))
            g += _flat(d + flux.Diff(tv) if flux is not None else d)
        self.n = len(g)
        H = [h for gi in g for sv in state_vars for h in _flat(gi.Diff(sv))]
        # Ŵ itself rides along: the derivatives are finite where Ŵ is not (an inverted
        # element: ln J differentiates to 1/J), and Newton's damping rejects such a state
        # by a non-finite residual. So do J w and the potentials μ_k − μ̄_k: with Ŵ and
        # the amounts C_k w = −∂Ŵ/∂μ_k (columns of g) they are the diagnostics
        # (:meth:`diagnostics`), which then need no code of their own
        self.value_columns = [columns[value_var[1 + k]][0] for k in range(forms.n_mu)]
        extra = [forms._invariants(fields)[1] * forms.w] + [state_vars[value_var[1 + k]]
                                                             for k in range(forms.n_mu)]
        self.g_tree, self.H_tree = ng.CF(tuple(g) + (energy,) + tuple(extra)), ng.CF(tuple(H))
        #: the columns of g's values at the points: g, Ŵ, J w, μ_k − μ̄_k
        self.n_out = self.n + 2 + forms.n_mu
        self.A_tree = self.quad_columns = None
        if lagged is not None:
            # the potentials' gradients: the variables of the lagged dissipation
            potentials = [grad_var[k] for k in range(1, 1 + forms.n_mu)]
            grads = [state_vars[i] for i in potentials]
            self.quad_columns = np.concatenate([columns[i] for i in potentials])
            self.A_tree = ng.CF(tuple(a for gv in grads for d in _flat(lagged.Diff(gv))
                                      for hv in grads for a in _flat(d.Diff(hv))))
        self._proxies = proxies
        self.g_cf = self.H_cf = self.A_cf = None
        self._A = self._A_key = None
        self._positions = {}
        self._synced = None        # the forms whose constants the Parameters hold

    @functools.cached_property
    def fingerprint(self):
        """What the generated code depends on: the trees of g and A (H is derived from g
        here; a Parameter prints without its value), this module, NGSolve's version and the
        compiler wrapper that keeps the objects (:mod:`ngsgel._compiler`)."""
        from ._compiler import _WRAPPER
        with open(__file__, "rb") as f:
            source = f.read()
        text = ((str(self.g_tree) + str(self.A_tree) + _WRAPPER).encode()
                + source
                + ng.__version__.encode())
        return hashlib.sha256(text).hexdigest()

    def build(self, compile):
        """Compile g and H with ``compile`` and set up the point values (once)."""
        X, mesh = self._forms.X, self._forms.mesh
        self.g_cf, self.H_cf = compile(self.g_tree), compile(self.H_tree)
        if self.A_tree is not None:
            self.A_cf = compile(self.A_tree)
        self.points, rules = self._rules()
        # the points of every element in one array (element by element, in the rule's order)
        self.mip = mesh.MapToAllElements(rules, ng.VOL)
        self._point_values(X, mesh, self._proxies, rules)

    def _rules(self):
        """(the IntegrationRuleSpace of the forms' points, its rule per element type)."""
        mesh, q = self._forms.mesh, self._forms.intorder
        points = IntegrationRuleSpace(mesh, order=q // 2)
        rules = points.GetIntegrationRules()
        if mesh.dim == 1:                # the space lists no rule for segments: its own is Gauss's
            rules = {ng.ET.SEGM: ng.IntegrationRule(ng.ET.SEGM, q)}
        for et, rule in rules.items():
            own = ng.IntegrationRule(et, q)
            if [tuple(p) for p in rule.points] != [tuple(p) for p in own.points]:
                raise ValueError(f"IntegrationRuleSpace's rule on {et} is not the forms' rule")
        return points, rules

    def serves(self, other):
        """Whether this built assembly computes what ``other`` (not built, of other forms)
        would: the same structure (fingerprint) and, at a test state, the same values of g
        (and A) at every point; which holds only with the same mesh, spaces and constants
        (the fingerprint prints constants to 6 digits only)."""
        mine, theirs = self._forms, other._forms
        if (other.fingerprint != self.fingerprint or mine.X.ndof != theirs.X.ndof
                or mine.mesh.ne != theirs.mesh.ne
                or (self.A_tree is None) != (other.A_tree is None)):
            return False
        other._test_state()
        self.state.vec.data = other.state.vec
        if other.gf_mob is not None:
            self.gf_mob.vec.data = other.gf_mob.vec
        self._sync(theirs)
        other._sync(theirs)
        points = theirs.mesh.MapToAllElements(other._rules()[1], ng.VOL)
        for kept, new in ((self.g_cf, other.g_tree), (self.A_cf, other.A_tree)):
            if new is None:
                continue
            a, b = np.asarray(kept(self.mip)), np.asarray(new(points))
            if a.shape != b.shape or not np.all(np.isfinite(b)) or not np.allclose(
                    a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max()):
                return False
        self._A = None             # the test state was no state of a step
        return True

    def _test_state(self):
        """A generic admissible state (a dilation by 1.2 with small random potentials) in the
        state (and the lagged mobilities' state)."""
        rng = np.random.default_rng(12)
        dim = self._forms.mesh.dim
        dilation = [0.2 * c for c in (ng.x, ng.y, ng.z)[:dim]]
        for gf in (self.state, self.gf_mob):
            if gf is None:
                continue
            v = gf.vec.FV().NumPy()
            v[:] = 1e-2 * rng.standard_normal(len(v))
            gf.components[0].Set(dilation[0] if dim == 1 else ng.CF(tuple(dilation)))

    def _places(self, X, rows, cols, group_of, local_element, local_point):
        """For each group: the COO entries (point ``rows``, dof ``cols``) in it, and their
        element, point and local dof in its Bₑ."""
        where = []
        for g, group in enumerate(self.groups):
            at = np.nonzero(group_of[rows] == g)[0]
            e = local_element[rows[at]]
            keys, local_of = group["keys"]
            wanted = e * X.ndof + cols[at]
            found = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
            if np.any(keys[found] != wanted):
                raise ValueError("a proxy's value at a point from a dof not of its element")
            where.append((at, e, local_point[rows[at]], local_of[found]))
        return where

    def _point_values(self, X, mesh, proxies, rules):
        """Bₑ (the proxies' values at each element's points, unweighted) and the weights,
        element type by element type (each its own points and element dofs)."""
        irs, v = self.points, self.points.TestFunction()
        dx = ng.dx(intrules=rules)
        weights = ng.LinearForm(irs)
        weights += v * dx
        weights.Assemble()
        w = weights.vec.FV().NumPy().copy()
        els = list(mesh.Elements(ng.VOL))
        types = [el.type for el in els]
        counts = np.array([len(rules[t].points) for t in types], dtype=np.int64)
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])   # each element's first point
        self.n_points = int(counts.sum())
        #: the quadrature weights of the points, in their order (element by element)
        self.point_weights = np.empty(self.n_points)
        field_of = np.zeros(X.ndof, np.int64)
        for k in range(len(self._field_comps)):
            field_of[X.Range(k).start:X.Range(k).stop] = k
        group_of, local_element = np.empty(irs.ndof, np.int64), np.empty(irs.ndof, np.int64)
        local_point = np.empty(irs.ndof, np.int64)
        self.groups = []
        for g, et in enumerate(dict.fromkeys(types)):
            idx = np.array([i for i, t in enumerate(types) if t == et], dtype=np.int64)
            dofs = np.array([X.GetDofNrs(els[i]) for i in idx], dtype=np.int64)
            pts = np.array([irs.GetDofNrs(els[i]) for i in idx], dtype=np.int64)
            ne, nq = pts.shape
            group_of[pts.ravel()] = g
            local_element[pts.ravel()] = np.repeat(np.arange(ne), nq)
            local_point[pts.ravel()] = np.tile(np.arange(nq), ne)
            local_field = field_of[dofs]
            if np.any(local_field != local_field[0]) or np.any(np.diff(local_field[0]) < 0):
                raise ValueError("the element dofs are not ordered field by field")
            rows = first[idx][:, None] + np.arange(nq)
            # the group's points in one run of the values (one element type): a view of them
            run = rows.ravel()
            run = (slice(run[0], run[-1] + 1) if np.array_equal(run, np.arange(run[0],
                                                                              run[-1] + 1))
                   else run)
            self.point_weights[rows] = w[pts]
            self.groups.append({"dofs": dofs, "pts": pts, "rows": rows, "run": run,
                                "B": np.zeros((ne, nq, self.n, dofs.shape[1])),
                                "field": local_field[0]})
        # an element's local index of a dof: (element, dof) keys sorted once per group (a
        # comparison of every entry with every element dof took 16 s on the 3D beam)
        for group in self.groups:
            ne_g, nd = group["dofs"].shape
            keys = (np.arange(ne_g, dtype=np.int64)[:, None] * X.ndof + group["dofs"]).ravel()
            order = np.argsort(keys)
            group["keys"] = (keys[order], np.tile(np.arange(nd), ne_g)[order])
        c, pattern, where = 0, None, None
        for proxy in proxies:
            for component in _flat(proxy):
                form = ng.BilinearForm(trialspace=X, testspace=irs)
                form += component * v * dx
                form.Assemble()
                rows, cols, vals = form.mat.COO()
                rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
                vals = np.asarray(vals) / w[rows]
                # the forms share the (point, dof) pattern of the element graph: its places
                # in the groups' Bₑ are found once
                if pattern is None or not (np.array_equal(rows, pattern[0])
                                           and np.array_equal(cols, pattern[1])):
                    pattern, where = (rows, cols), self._places(X, rows, cols, group_of,
                                                                 local_element, local_point)
                for group, (at, e, q, local) in zip(self.groups, where):
                    # (an assembled matrix's COO holds each (point, dof) once)
                    group["B"][e, q, c, local] = vals[at]
                c += 1
        # each field's block: its proxy components act on its own element dofs only; the
        # residual Σₑ Bₑᵀ w g as one sparse matrix acting on the points' values
        res_rows, res_cols, res_vals = [], [], []
        # the lagged dissipation's variables (Grad μ) at the points from the state,
        # component by component (n_q, points)
        q_rows, q_cols, q_vals = [], [], []
        for group in self.groups:
            del group["keys"]
            B, pts, ne, nq = group.pop("B"), group["pts"], *group["pts"].shape
            if self.quad_columns is not None:
                Bq = B[:, :, self.quad_columns, :]
                at = np.nonzero(Bq)
                q_rows.append(at[2] * self.n_points + group["rows"][at[0], at[1]])
                q_cols.append(group["dofs"][at[0], at[3]])
                q_vals.append(Bq[at])
            group["blocks"] = []
            if group["dofs"].shape[1] <= DENSE_MAX_DOFS:
                # small elements (1D): the whole Bₑ in two batched products, not field block
                # by field block (16 products of tiny matrices for 4 fields)
                group["dense"] = (np.ascontiguousarray(B.reshape(ne * nq, self.n, -1)),
                                  np.ascontiguousarray((B * w[pts][:, :, None, None])
                                                       .transpose(0, 3, 1, 2)
                                                       .reshape(ne, -1, nq * self.n)))
            for k, (c0, c1) in enumerate(self._field_comps):
                j = np.nonzero(group["field"] == k)[0]
                Bk = np.ascontiguousarray(B[:, :, c0:c1, j[0]:j[-1] + 1])
                BkT_w = np.ascontiguousarray((Bk * w[pts][:, :, None, None])
                                             .transpose(0, 3, 1, 2)
                                             .reshape(ne, len(j), nq * (c1 - c0)))
                cs, js = slice(c0, c1), slice(j[0], j[-1] + 1)
                kron = _kronecker(Bk, self._field_dims[k], self._forms.mesh.dim)
                if kron is None:
                    group["blocks"].append({"c": cs, "j": js, "B": Bk, "BT_w": BkT_w})
                else:
                    comps, S = kron
                    SwT = np.ascontiguousarray((S * w[pts][:, :, None, None])
                                               .transpose(0, 3, 1, 2).reshape(ne, S.shape[3], -1))
                    group["blocks"].append({"c": c0 + comps, "j": js, "S": S, "SwT": SwT,
                                            "symmetric": k == 0})
                col = (group["rows"][:, :, None] * self.n_out + c0
                       + np.arange(c1 - c0)[None, None, :]).reshape(ne, 1, nq * (c1 - c0))
                # only the nonzeros: a vector field's dof has no value in the other
                # components (2/3 of the displacement's entries in 3D)
                nz = np.flatnonzero(BkT_w)
                res_rows.append(np.broadcast_to(group["dofs"][:, js, None], BkT_w.shape)
                                .ravel()[nz])
                res_cols.append(np.broadcast_to(col, BkT_w.shape).ravel()[nz])
                res_vals.append(BkT_w.ravel()[nz])
            group["blocks"] = _same_basis_merged(group["blocks"])
        self.residual_map = sp.csr_matrix(
            (np.concatenate(res_vals), (np.concatenate(res_rows), np.concatenate(res_cols))),
            shape=(X.ndof, self.n_points * self.n_out))   # (Ŵ, J w, μ_k: no entries)
        if self.quad_columns is not None:
            self.quad_map = sp.csr_matrix(
                (np.concatenate(q_vals), (np.concatenate(q_rows), np.concatenate(q_cols))),
                shape=(len(self.quad_columns) * self.n_points, X.ndof))

    def _sync(self, forms):
        """The leaves take the values of ``forms`` (None: the forms it was built for)."""
        forms = self._forms if forms is None else forms
        if forms is not self._synced:        # a forms' constants do not change
            self.params.assign(forms.model)
            self._synced = forms
        for mine, theirs in zip(self.bath_mu, forms.bath_mu):
            mine.Set(theirs.Get())
        self.beta_dt.Set(forms.beta_dt.Get())
        return forms

    def _evaluate(self, state_vec, cf, forms):
        """cf at every integration point: (points, components), element by element; on
        NGSolve's threads where the forms take them (:attr:`GelForms.threads`)."""
        self.state.vec.data = state_vec
        return self.at_points(cf, forms.threads)

    def at_points(self, cf, threads=False):
        """``cf`` (of the mesh, or of fields) at every point: (points, components); on
        NGSolve's threads with ``threads``."""
        with task_manager(threads):
            values = cf(self.mip)
        return np.asarray(values).reshape(self.n_points, -1)

    def diagnostics(self, state_vec, mu_bar, forms=None):
        """The diagnostics' parts J w, C_k w, (W − Σ μ̄_k C_k) w of the state ``state_vec``
        (its potentials absolute) at every point, with the bath potentials ``mu_bar``:
        (points, 2 + species). From g's values there: the amounts C_k w = −∂Ŵ/∂μ_k
        (Ŵ = (W − Σ μ_k C_k) w, the grand energy: Eq. 31b–c,
        :func:`ngsgel.material.grand_energy`), J w, and the grand potential density
        (W − Σ μ̄_k C_k) w = Ŵ + Σ (μ_k − μ̄_k) C_k w. Of the stored state, without the low
        digits of Newton's updates: its amounts make the next steps' history loads, which a
        run resumed from its checkpoint (the state alone) must repeat bit for bit."""
        forms = self._sync(forms)
        values = self._evaluate(forms.relative_to_bath(state_vec, low_digits=False),
                                self.g_cf, forms)
        bath = np.array([b.Get() for b in self.bath_mu])
        n, n_mu = self.n, len(bath)
        amounts = -values[:, self.value_columns]
        mu = values[:, n + 2:n + 2 + n_mu] + bath
        G = values[:, n] + ((mu - np.asarray(mu_bar, dtype=float)) * amounts).sum(axis=1)
        return np.column_stack([values[:, n + 1], amounts, G])

    def load(self, amounts, out):
        """out = Σ_k ∫ a_k s_k: the load of point values ``amounts`` (points, species: a_k w at
        each point) on the potentials' test functions (the residual's rows of their values)."""
        values = np.zeros((self.n_points, self.n_out))
        values[:, self.value_columns] = amounts
        out.FV().NumPy()[:] = self.residual_map @ values.ravel()
        return out

    def _lagged_hessian(self, forms):
        """A, the lagged dissipation's Hessian in Grad μ at every point (n_q, n_q, points:
        each entry contiguous over the points): evaluated anew where the forms, the state of
        the mobilities or the step's β Δt has changed."""
        mob = forms.gf_mob.vec.FV().NumPy()
        key = (forms, forms.beta_dt.Get())
        if self._A is None or key != self._A_key[0] or not np.array_equal(mob, self._A_key[1]):
            self.gf_mob.vec.data = forms.gf_mob.vec
            n_q = len(self.quad_columns)
            A = np.asarray(self.A_cf(self.mip)).reshape(self.n_points, n_q, n_q)
            self._A = np.ascontiguousarray(A.transpose(1, 2, 0))
            self._A_key = (key, mob.copy())
        return self._A

    def gradient(self, state_vec, out, forms=None):
        """out = the step form's gradient at ``state_vec`` (potentials relative to the bath)
        for ``forms`` (default: the forms it was built for); NaN where Ŵ is not finite at
        some point."""
        forms = self._sync(forms)
        values = self._evaluate(state_vec, self.g_cf, forms)
        if self.quad_columns is not None:
            grads = (self.quad_map @ state_vec.FV().NumPy()).reshape(-1, self.n_points)
            lagged = np.einsum("ijp,jp->ip", self._lagged_hessian(forms), grads)
            for i, column in enumerate(self.quad_columns):
                values[:, column] += lagged[i]
        res = out.FV().NumPy()
        res[:] = self.residual_map @ values.ravel()
        if not np.isfinite(values[:, self.n]).all():
            res[:] = np.nan
        return out

    def matrix(self, state_vec, mat, forms=None):
        """Write Newton's matrix at ``state_vec`` for ``forms`` (default: the forms it was
        built for) into ``mat`` (the step form's, whose pattern holds every element's
        couplings) and return it."""
        if id(mat) not in self._positions:      # (mat kept with them: its id stays its own)
            self._positions[id(mat)] = (mat, self._csr_positions(
                mat, [group["dofs"] for group in self.groups]))
        positions = self._positions[id(mat)][1]
        forms = self._sync(forms)
        n = self.n
        H_all = self._evaluate(state_vec, self.H_cf, forms)
        if self.quad_columns is not None:
            qc = self.quad_columns
            H_all.reshape(self.n_points, n, n)[:, qc[:, None], qc[None, :]] += \
                self._lagged_hessian(forms).transpose(2, 0, 1)
        parts = []
        for group in self.groups:
            (ne, nq), nde = group["rows"].shape, group["dofs"].shape[1]
            if "dense" in group:                               # Kₑ = Σ_q Bₑᵀ w H Bₑ
                B, BT_w = group["dense"]
                HB = np.matmul(H_all[group["run"]].reshape(ne * nq, n, n), B)
                parts.append((BT_w @ HB.reshape(ne, nq * n, nde)).ravel())
                continue
            H = H_all[group["run"]].reshape(ne, nq, n, n)
            K = np.empty((ne, nde, nde))
            for a in group["blocks"]:                          # K_ab = Σ_q B_aᵀ w H_ab B_b
                for b in group["blocks"]:
                    if a is b and a.get("symmetric"):
                        _symmetric_block(K, H, a)
                    else:
                        _element_block(K, H, a, b)
            parts.append(K.ravel())
        data = np.asarray(mat.CSR()[0])
        data[:] = np.bincount(positions, weights=np.concatenate(parts) if len(parts) > 1
                              else parts[0], minlength=len(data))
        return mat

    @staticmethod
    def _csr_positions(mat, groups):
        """Where each entry (row-major Kₑ) of the elements of each group's ``dofs`` (the
        groups one after another) lies in ``mat``'s CSR values."""
        _, cols, rowptr = (np.asarray(a) for a in mat.CSR())
        N = len(rowptr) - 1
        rows = np.repeat(np.arange(N, dtype=np.int64), np.diff(rowptr.astype(np.int64)))
        keys = rows * N + cols.astype(np.int64)
        order = np.argsort(keys, kind="stable")
        keys = keys[order]
        wanted = np.concatenate([(np.repeat(dofs, dofs.shape[1], axis=1) * N
                                  + np.tile(dofs, (1, dofs.shape[1]))).ravel()
                                 for dofs in groups])
        at = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        if np.any(keys[at] != wanted):
            raise ValueError("the step form's matrix lacks an element coupling")
        return order[at]
