"""Linear and nonlinear solvers (docs/theory.md §8); they know nothing of gels.

A linear solver factorises a matrix on a set of free dofs and solves with it:
:class:`DirectSolver` (NGSolve's sparse direct solvers) or :class:`KrylovSolver` (GMRES with a
preconditioner that the system builds: ``system.preconditioner()``). The nonlinear solver
(:class:`NewtonSolver`) takes a linear solver and solves R(x) = 0 for a *system* that offers

- ``x``: the iterate (an NGSolve BaseVector, updated in place; the initial guess on entry),
- ``begin_solve()`` -> the size of the residual's terms (its round-off scale),
- ``residual(x, out)``, ``linearization(x)`` -> the assembled matrix, ``freedofs``,
- ``free_norm(r)``, ``balance_norm(r)`` (the relative imbalance of the rows that must
  balance, e.g. mass rows, each group relative to its own size),
- ``update_norm(du)`` (max norm in the units of the tolerance), ``where(du=None)`` (text),
- optionally ``polish(solve)``: after convergence, satisfy to round-off the rows that must
  hold exactly (a global constraint of one dof, e.g. zero net axial force); ``solve(r)`` is
  the last matrix's inverse applied to ``r`` (a correction that leaves the other rows as
  balanced as they were).
"""
import math
import os

import numpy as np

from ._blas import blas_threads

#: the stability check's dense symmetric eigenproblem: up to this many dofs (~10 s, 130 MB)
EIGEN_MAX_DOFS = 4000


class NewtonFailure(RuntimeError):
    """A nonlinear solve that did not converge (the caller rejects the step)."""


def symmetric_spectrum(mat, dofs, vectors=False):
    """Eigenvalues (ascending; with ``vectors``, also the eigenvectors as columns) of the
    symmetric part of an assembled NGSolve matrix on the rows and columns ``dofs`` (an index
    array), by a dense eigensolver; None above :data:`EIGEN_MAX_DOFS` dofs."""
    import scipy.sparse as sp
    if len(dofs) > EIGEN_MAX_DOFS:
        return None
    rows, cols, vals = mat.COO()
    n = mat.height
    dense = sp.csr_matrix((np.asarray(vals), (np.asarray(rows), np.asarray(cols))),
                          shape=(n, n))[dofs][:, dofs].toarray()
    dense = 0.5 * (dense + dense.T)
    return np.linalg.eigh(dense) if vectors else np.linalg.eigvalsh(dense)


#: the direct solver's "umfpack" takes LAPACK's banded LU for a matrix whose band, after
#: reverse Cuthill–McKee, is at most this wide (1D meshes: P2×P1 with NaCl has width 8):
#: 2404 dofs factorised in 0.13 against UMFPACK's 1.5 ms (benchmarks/RESULTS.md)
BANDED_MAX_WIDTH = 40


def _free_block(mat, freedofs):
    """The free rows and columns of an assembled NGSolve matrix in its CSR: (the positions of
    their entries in its values, their rows and columns among the free dofs, the free dofs),
    entries in CSR order."""
    _, cols, rowptr = (np.asarray(a) for a in mat.CSR())
    free = np.array(list(freedofs), dtype=bool)
    rows = np.repeat(np.arange(mat.height), np.diff(rowptr.astype(np.int64)))
    cols = cols.astype(np.int64)
    local = np.cumsum(free) - 1                      # a free dof's index among the free
    entries = np.nonzero(free[rows] & free[cols])[0]
    return entries, local[rows[entries]], local[cols[entries]], np.nonzero(free)[0]


def _most_per_row(block):
    """The most free entries in a free row of :func:`_free_block`'s ``block``."""
    return int(np.bincount(block[1]).max(initial=0))


def _scatter(x, free, out):
    """out = x on the free dofs, 0 on the fixed ones (as NGSolve's inverse leaves them)."""
    values = out.FV().NumPy()
    values[:] = 0.0
    values[free] = x


class BandedLU:
    """LU with partial pivoting (LAPACK dgbtrf/dgbtrs) of an assembled NGSolve matrix on its
    free dofs, renumbered by reverse Cuthill–McKee; set up once per sparsity pattern, then
    :meth:`factor` copies the values into the band. :attr:`width` is the band's half-width
    (the larger of the lower and upper)."""

    def __init__(self, mat, freedofs, block=None):
        import scipy.sparse as sp
        from scipy.sparse.csgraph import reverse_cuthill_mckee
        self.entries, i, j, free = block or _free_block(mat, freedofs)
        self.n = n = len(free)
        pattern = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        self.perm = reverse_cuthill_mckee(pattern + pattern.T, symmetric_mode=True)
        at = np.empty(n, np.int64)
        at[self.perm] = np.arange(n)
        i, j = at[i], at[j]
        self.kl = int(max((i - j).max(initial=0), 0))
        self.ku = int(max((j - i).max(initial=0), 0))
        self.width = max(self.kl, self.ku)
        # dgbtrf's storage: a[i, j] at ab[kl + ku + i − j, j], kl more rows for the fill-in
        self.shape = (2 * self.kl + self.ku + 1, n)
        self.flat = (self.kl + self.ku + i - j) * n + j
        self.free = free[self.perm]                       # the band's rows as dofs
        self._lu = self._piv = None

    def factor(self, mat):
        from scipy.linalg.lapack import dgbtrf
        ab = np.zeros(self.shape)
        ab.flat[self.flat] = np.asarray(mat.CSR()[0])[self.entries]
        # a zero pivot (info > 0) leaves a non-finite solution, which Newton rejects
        self._lu, self._piv, _ = dgbtrf(ab, self.kl, self.ku, overwrite_ab=1)

    def solve(self, rhs, out):
        from scipy.linalg.lapack import dgbtrs
        x, _ = dgbtrs(self._lu, self.kl, self.ku, rhs.FV().NumPy()[self.free], self._piv)
        _scatter(x, self.free, out)


class SparseLU:
    """UMFPACK's LU (:mod:`ngsgel._umfpack`) of an assembled NGSolve matrix on its free dofs:
    set up once per sparsity pattern (the free rows' CSR and the symbolic analysis at the
    first :meth:`factor`), then each :meth:`factor` copies the values and factorises them;
    solves without iterative refinement. None of it where the library is not found
    (:meth:`create`)."""

    def __init__(self, lib, mat, freedofs, block=None):
        from ._umfpack import Factorization
        self.entries, i, j, self.free = block or _free_block(mat, freedofs)
        counts = np.bincount(i, minlength=len(self.free))
        self.lu = Factorization(lib, np.concatenate([[0], np.cumsum(counts)]), j)

    @classmethod
    def create(cls, mat, freedofs, block=None):
        from ._umfpack import library
        lib = library()
        return None if lib is None else cls(lib, mat, freedofs, block)

    def factor(self, mat):
        self.lu.factor(np.asarray(mat.CSR()[0])[self.entries])

    def solve(self, rhs, out):
        _scatter(self.lu.solve(rhs.FV().NumPy()[self.free]), self.free, out)


class DirectSolver:
    """A sparse direct solver of NGSolve: ``inverse`` = "umfpack" (safe for the non-symmetric
    systems of the implicit mobility) or "sparsecholesky" (symmetric systems only: silently
    wrong otherwise). "umfpack" factorises a matrix of a narrow band (1D meshes,
    :data:`BANDED_MAX_WIDTH`) with LAPACK's banded LU instead (:class:`BandedLU`), as
    general and faster there, and any other matrix with NGSolve's UMFPACK called directly
    (:class:`SparseLU`, ``own_umfpack``: one symbolic analysis per sparsity pattern, solves
    unrefined; NGSolve's ``Inverse`` where that library is not found). ``blas_threads``:
    threads of the BLAS the factorisation calls (1: fronts of gel matrices are far too small
    to share, see ``ngsgel._blas``)."""
    name = "direct"

    def __init__(self, inverse="umfpack", blas_threads=1, own_umfpack=True):
        if inverse not in ("umfpack", "sparsecholesky", "pardiso", "mumps", "masterinverse"):
            raise ValueError(f"inverse must be an NGSolve direct solver such as 'umfpack', "
                             f"got {inverse!r}")
        self.inverse, self.blas_threads = inverse, blas_threads
        self.own_umfpack = own_umfpack
        self.factorizations = 0
        self._inv = None
        self._own = {}             # sparsity pattern -> (matrix, its BandedLU, SparseLU or None)

    def like(self):
        """A new solver of the same kind (for a solve that must not touch this one's factors)."""
        return DirectSolver(self.inverse, self.blas_threads, self.own_umfpack)

    def _own_lu(self, mat, freedofs):
        """The pattern's :class:`BandedLU` (a narrow band) or :class:`SparseLU` where
        "umfpack" takes them, else None (NGSolve's ``Inverse``)."""
        from ngsolve.la import ParallelMatrix
        if self.inverse != "umfpack" or isinstance(mat, ParallelMatrix):
            return None
        key = (id(mat), id(freedofs), freedofs.NumSet(), mat.nze)
        if key not in self._own:         # (mat kept with it: its id is not reused meanwhile)
            block = _free_block(mat, freedofs)
            # a row of k free entries needs a half-width of (k − 1)/2 at least: a wide
            # pattern (2D, 3D) is told without the reordering (0.3 s on the 3D beam)
            lu = None if _most_per_row(block) > 2 * BANDED_MAX_WIDTH + 1 else \
                BandedLU(mat, freedofs, block)
            if lu is None or lu.width > BANDED_MAX_WIDTH:
                lu = SparseLU.create(mat, freedofs, block) if self.own_umfpack else None
            self._own[key] = (mat, lu)
        return self._own[key][1]

    def factor(self, mat, freedofs):
        """Factorise ``mat`` on ``freedofs`` (kept until the next call)."""
        with blas_threads(self.blas_threads):
            self._inv = self._own_lu(mat, freedofs)
            if self._inv is None:
                self._inv = mat.Inverse(freedofs, inverse=self.inverse)
            else:
                self._inv.factor(mat)
        self.factorizations += 1

    def solve(self, rhs, out):
        """out = A⁻¹ rhs with the last factorisation."""
        with blas_threads(self.blas_threads):
            if isinstance(self._inv, (BandedLU, SparseLU)):
                self._inv.solve(rhs, out)
            else:
                out.data = self._inv * rhs


class KrylovSolver:
    """Restarted GMRES, preconditioned from the right (the residual it reduces is the true one,
    on the free rows), for systems too large to factorise or distributed over MPI ranks.
    ``factor`` keeps the matrix and asks the system for its preconditioner at the same state
    (``system.preconditioner()``: an NGSolve operator, e.g. ngsgel's BDDC of a block-diagonal
    approximation, ``GelForms.preconditioner``). ``tol``: the residual reduction each solve
    reaches, else NewtonFailure (the step is rejected), after ``maxit`` iterations in cycles
    of ``restart``. ``factorizations`` counts preconditioner setups, ``iterations`` the
    Krylov iterations, ``last`` those of the latest solve."""
    name = "krylov"
    wants_system = True     # factor() takes the system (see :func:`factor`)

    def __init__(self, tol=1e-8, maxit=400, restart=80):
        if not (0.0 < tol < 1.0):
            raise ValueError(f"tol (the Krylov solver's residual reduction) must lie in (0, 1), "
                             f"got {tol!r}")
        if int(maxit) < 1 or int(restart) < 1:
            raise ValueError(f"maxit and restart must be >= 1, got {maxit!r}, {restart!r}")
        self.tol, self.maxit, self.restart = float(tol), int(maxit), int(restart)
        self.factorizations = self.iterations = self.last = 0
        self._mat = self._pre = self._proj = None

    def like(self):
        return KrylovSolver(self.tol, self.maxit, self.restart)

    def factor(self, mat, freedofs, system=None):
        """Keep ``mat`` and build ``system``'s preconditioner at its current state."""
        from ngsolve import Projector
        if system is None or not hasattr(system, "preconditioner"):
            raise ValueError("the Krylov solver needs the system's preconditioner(): pass the "
                             "system to factor()")
        self._mat, self._pre = mat, system.preconditioner()
        self._proj = Projector(freedofs, True)
        self.factorizations += 1

    def solve(self, rhs, out):
        """out = A⁻¹ rhs to ``tol`` (relative residual on the free rows)."""
        out[:] = 0.0
        its, rel = gmres(self._mat, rhs, out, self._pre, self._proj, tol=self.tol,
                         maxit=self.maxit, restart=self.restart)
        self.iterations += its
        self.last = its
        if not rel <= self.tol:
            raise NewtonFailure(f"GMRES did not converge in {its} iterations (relative residual "
                                f"{rel:.2e}, tolerance {self.tol:g})")


def gmres(A, b, x, pre, proj, tol=1e-8, maxit=400, restart=80):
    """Right-preconditioned restarted GMRES: x += pre·y minimising ||proj(b − A x)|| (proj:
    the projector on the free rows). Returns (iterations, the relative residual reached).
    NGSolve's ``krylovspace.GMRes`` preconditions from the left and stops on the
    preconditioned residual, which with BDDC stalls at a random right-hand side long after
    the true residual has converged (measured: 300 iterations against 60)."""
    tmp, r, w = b.CreateVector(), b.CreateVector(), b.CreateVector()
    tmp.data = proj * b
    bnorm = tmp.Norm()
    if bnorm == 0.0:
        return 0, 0.0
    tmp.data = b - A * x
    r.data = proj * tmp
    r.Cumulate()        # on a distributed mesh every Krylov vector is kept cumulated
    its, rel = 0, r.Norm() / bnorm
    while its < maxit and rel > tol:
        beta = r.Norm()
        V = [r.CreateVector()]
        V[0].data = float(1.0 / beta) * r
        Z = []
        m = min(restart, maxit - its)
        H = np.zeros((m + 1, m))
        g = np.zeros(m + 1)
        g[0] = beta
        cs, sn = np.zeros(m), np.zeros(m)
        for k in range(m):
            Z.append(b.CreateVector())
            Z[k].data = pre * V[k]
            tmp.data = A * Z[k]
            w.data = proj * tmp
            w.Cumulate()
            for i in range(k + 1):            # modified Gram–Schmidt
                H[i, k] = h = w.InnerProduct(V[i])
                w.data -= h * V[i]
            H[k + 1, k] = w.Norm()
            for i in range(k):                # the previous Givens rotations
                H[i, k], H[i + 1, k] = (cs[i] * H[i, k] + sn[i] * H[i + 1, k],
                                        -sn[i] * H[i, k] + cs[i] * H[i + 1, k])
            norm_k = H[k + 1, k]
            d = math.hypot(H[k, k], norm_k)
            cs[k], sn[k] = H[k, k] / d, norm_k / d
            H[k, k], H[k + 1, k] = d, 0.0
            g[k + 1], g[k] = -sn[k] * g[k], cs[k] * g[k]
            its += 1
            if abs(g[k + 1]) <= tol * bnorm or norm_k == 0.0 or k == m - 1:
                break
            V.append(b.CreateVector())
            V[k + 1].data = float(1.0 / norm_k) * w
        n = len(Z)
        y = np.linalg.solve(np.triu(H[:n, :n]), g[:n])
        for i in range(n):
            x.data += float(y[i]) * Z[i]     # a numpy scalar would make an array of Z
        tmp.data = b - A * x                  # the true residual, not the recursion's
        r.data = proj * tmp
        r.Cumulate()
        rel = r.Norm() / bnorm
    return its, rel


def factor(linear, mat, system):
    """``linear.factor`` of ``mat`` on the system's free dofs; a solver that builds its
    preconditioner from the system (``wants_system``) also gets the system, every other keeps
    the plain ``factor(mat, freedofs)`` of the protocol."""
    if getattr(linear, "wants_system", False):
        linear.factor(mat, system.freedofs, system)
    else:
        linear.factor(mat, system.freedofs)


LINEAR_SOLVERS = ("direct", "krylov")


def _move(system, du, alpha):
    """x −= α du for the system's unknown x: its own ``move`` where it keeps the update's
    low digits (:meth:`ngsgel.forms.GelForms.move`)."""
    move = getattr(system, "move", None)
    if move is None:
        system.x.data -= alpha * du
    else:
        move(du, alpha)


def make_linear_solver(value=None, inverse="umfpack"):
    """The linear solver of a run: an instance as it is; "direct" (:class:`DirectSolver` with
    ``inverse``) or "krylov" (:class:`KrylovSolver`); None reads ``NGSGEL_LINEAR_SOLVER``
    (default "direct"; ``ngsgel run --linear-solver`` sets it for every run of the job)."""
    if value is None:
        value = os.environ.get("NGSGEL_LINEAR_SOLVER", "direct").strip().lower()
    if not isinstance(value, str):
        return value
    if value not in LINEAR_SOLVERS:
        raise ValueError(f"linear_solver must be one of {', '.join(LINEAR_SOLVERS)} (or a solver "
                         f"instance; NGSGEL_LINEAR_SOLVER likewise), got {value!r}")
    return DirectSolver(inverse) if value == "direct" else KrylovSolver()


#: chord iterations begin on the previous solve's factorisation while the system's
#: ``matrix_scale()`` (e.g. the step's Δt) is within this factor of its value there
#: (benchmarks/jacobian.md)
KEEP_RATIO = 2.0
JACOBIANS = ("fresh", "reuse", "keep")


class NewtonSolver:
    """Damped Newton (``jacobian="fresh"``: a new matrix at every iteration) or chord
    iterations (``"reuse"``: a solve's first factorisation kept while the iterations contract
    by 4x or more; ``"keep"``: the same across solves, while the system's optional
    ``matrix_scale()`` stays within ``keep_ratio`` of the value it was factorised at) on a
    nonlinear system. A solve that fails on a kept factorisation is redone from its initial
    guess with a fresh one.

    Damping: the update is shortened until the state is admissible (a finite residual) and
    ||R|| decreases — on the residual, since a saddle point (min in u, max in μ) rules out a
    line search on an energy. Convergence (:meth:`converged`): the update, or the error left
    after it, below ``tol`` in the system's update norm, and the balance rows below
    ``tol`` × the residual scale; or ||R|| at its round-off floor (1e-12 of that scale).
    """

    def __init__(self, linear_solver=None, *, tol=1e-9, maxit=25, jacobian="fresh",
                 keep_ratio=KEEP_RATIO):
        if jacobian not in JACOBIANS:
            raise ValueError(f"jacobian must be 'fresh' (Newton), 'reuse' (chord iterations "
                             f"on a solve's factorisation while they contract) or 'keep' "
                             f"(reuse, the factorisation kept across solves), got {jacobian!r}")
        self.linear = linear_solver or DirectSolver()
        self.tol, self.maxit, self.jacobian = tol, maxit, jacobian
        self.keep_ratio = keep_ratio
        self.damped = 0            # damping halvings of the last solve
        self.kept = 0              # solves that began on the previous solve's factorisation
        self._res = self._du = None
        self._kept_scale = None    # matrix_scale() of the factorisation held (None: none)

    @property
    def factorizations(self):
        return self.linear.factorizations

    def solve(self, system):
        """Solve ``system`` for ``system.x``; returns the iterations. Raises NewtonFailure
        (NaN, divergence, no admissible update, no convergence in ``maxit``)."""
        if self._res is None or len(self._res) != len(system.x):
            self._res, self._du = system.x.CreateVector(), system.x.CreateVector()
            self._kept_scale = None
        scale = getattr(system, "matrix_scale", lambda: 1.0)()
        keep = (self.jacobian == "keep" and self._kept_scale is not None and
                self._kept_scale / self.keep_ratio <= scale <= self._kept_scale * self.keep_ratio)
        if keep:
            start = system.x.CreateVector()
            start.data = system.x
            try:
                its = self._solve(system, refresh=False, scale=scale)
                self.kept += 1
                return its
            except NewtonFailure:
                system.x.data = start
        self._kept_scale = None
        return self._solve(system, refresh=True, scale=scale)

    def _solve(self, system, refresh, scale):
        """Newton from ``system.x``; ``refresh=False`` begins on the factorisation held;
        ``scale``: the system's matrix_scale() during this solve."""
        res, du = self._res, self._du
        rscale = system.begin_solve()
        floor = 1e-12 * rscale
        system.residual(system.x, res)
        rnorm = system.free_norm(res)
        if not math.isfinite(rnorm):
            raise NewtonFailure("residual of the initial guess is not finite: J <= 1 or a "
                                f"negative concentration at some integration point "
                                f"({system.where()})")
        self.damped, dprev, own = 0, None, refresh
        for it in range(1, self.maxit + 1):
            if refresh:
                factor(self.linear, system.linearization(system.x), system)
                self._kept_scale, own = scale, True
            self.linear.solve(res, du)
            dmax = system.update_norm(du)
            if not math.isfinite(dmax):
                raise NewtonFailure(f"Newton update is not finite (iteration {it})")
            alpha, new, noise = self._damped_update(system, du, dmax, rnorm, floor, it)
            if noise:
                return self._polished(system, it)
            rnorm = new
            theta = dmax / dprev if (alpha == 1.0 and dprev) else 1.0
            if alpha == 1.0 and self.converged(system, res, dmax, theta, trusted=own):
                return self._polished(system, it)
            dprev = dmax if alpha == 1.0 else None
            # the matrix is kept while chord iterations contract fast; a damped update or a
            # slow contraction (θ > 1/4: more iterations than a fresh factorisation costs)
            # refreshes it at the current iterate
            refresh = self.jacobian == "fresh" or alpha < 1.0 or (it > 1 and theta > 0.25)
            if dmax > 1e4:
                raise NewtonFailure(f"Newton diverged (update {dmax:.3g} at iteration {it}; "
                                    f"{system.where()})")
        raise NewtonFailure(f"Newton did not converge in {self.maxit} iterations "
                            f"(last update {dmax:.3g}, tolerance {self.tol:g}; "
                            f"{system.where()})")

    def _polished(self, system, its):
        polish = getattr(system, "polish", None)
        if polish is not None:
            polish(self._correction)
        return its

    def _correction(self, rhs):
        """The held factorisation's solution of K du = rhs."""
        du = rhs.CreateVector()
        self.linear.solve(rhs, du)
        return du

    def _damped_update(self, system, du, dmax, rnorm, floor, it):
        """x -= α du with the first α = 1, 1/2, … that gives an admissible state and a
        decreasing ||R||. Returns (α, new ||R||, noise): ``noise`` when the full update only
        adds round-off at the residual's floor (then the state is kept, not the update)."""
        res = self._res
        imbalance = system.balance_norm(res)                 # before the update
        alpha = 1.0
        for _ in range(16):
            _move(system, du, alpha)
            system.residual(system.x, res)
            new = system.free_norm(res)
            if alpha == 1.0 and math.isfinite(new) and new > (1 - 1e-4) * rnorm and (
                    rnorm <= floor or (dmax < 1e3 * self.tol and new < 10 * rnorm)):
                if imbalance > self.tol and system.balance_norm(res) < 0.5 * imbalance:
                    # ||R|| is the large rows' round-off, yet the update balances a trace
                    # species' rows, which ||R|| cannot see
                    return alpha, new, False
                # at the round-off floor ||R|| cannot decrease any more: the update is noise
                # along a nearly singular direction (seen at tiny Δt on coarse meshes)
                _move(system, du, -1.0)
                return alpha, new, True
            if math.isfinite(new) and (new <= (1 - 1e-4 * alpha) * rnorm or alpha < 1e-3
                                       or dmax * alpha < self.tol):
                return alpha, new, False
            _move(system, du, -alpha)
            alpha *= 0.5
            self.damped += 1
        raise NewtonFailure(f"no admissible Newton update at iteration {it} (J <= 1 or a "
                            f"negative concentration for every damping factor; "
                            f"{system.where(du)})")

    def converged(self, system, res, dmax, theta, trusted=True):
        """The update dmax, or the error left after it, is below ``tol``, and the balance rows
        are below ``tol`` × scale. ``trusted=False`` (a matrix factorised in an earlier solve):
        only the error left counts, since a small update on a stale matrix may leave an error
        of many times its size.

        Full Newton steps converge quadratically, |du_{k+1}| ≈ K |du_k|² with
        K = |du_k|/|du_{k−1}|², so the error left is ≈ θ²|du_k|, θ = |du_k|/|du_{k−1}|; once
        θ < 0.1 shows that regime, the bound is θ²|du_k| (or the linear θ/(1 − θ)|du_k|, if
        smaller). Chord iterations converge linearly: θ/(1 − θ)|du_k| once θ < 1/2.
        The mass rows must also balance to ``tol`` of their size (``balance_norm``, relative):
        at large Δt their residual is ~ Δt L/h² times the μ error left, and every unbalanced
        row is an amount created or lost."""
        if self.jacobian != "fresh":
            left = dmax * theta / (1 - theta) if theta < 0.5 else math.inf
        else:
            left = dmax * min(theta / (1 - theta), theta * theta) if theta < 0.1 else math.inf
        return ((dmax < self.tol and trusted) or left < self.tol) and \
            system.balance_norm(res) <= max(self.tol, 1e-12)
