"""UMFPACK as NGSolve links it, called directly (ctypes), for what NGSolve's ``Inverse`` does
not offer: the symbolic analysis kept for every matrix of a sparsity pattern, and solves
without iterative refinement.

``mat.Inverse(freedofs, inverse="umfpack")`` runs UMFPACK's symbolic analysis (the fill-
reducing ordering) and its numeric factorisation for every matrix, and its solves refine
iteratively (two steps by default: two more solves and products with the matrix each).
Measured here on the 3D beam's Newton matrix (16.6k free dofs, 2.7M entries): analysis and
factorisation 502 ms, the factorisation alone 246 ms; a solve 76 ms refined, 9 ms not. Newton
corrects a solve's round-off at its next iteration, so refining it buys nothing there.

:func:`library` finds the UMFPACK that this process has loaded with NGSolve (the wheels link
it into ``libngla``), or None, and the callers keep NGSolve's ``Inverse`` then.
"""
import ctypes

import numpy as np

#: UMFPACK's array sizes and the entries used here (umfpack.h)
CONTROL, INFO = 20, 90
IRSTEP = 7                   # Control[UMFPACK_IRSTEP]: iterative refinement steps (default 2)
SYSTEM_Aat = 2               # solve Aᵀ x = b (the CSR arrays of A are the CSC arrays of Aᵀ)
OUT_OF_MEMORY = -1

_LIB = False                 # not looked up yet


def library():
    """The loaded library that exports UMFPACK's long-index functions (found once), or None."""
    global _LIB
    if _LIB is False:
        _LIB = None
        try:
            import ngsolve  # noqa: F401  (loads NGSolve's libraries)
            with open("/proc/self/maps") as f:
                paths = sorted({ln.split()[-1] for ln in f if ".so" in ln
                                and ("ngla" in ln or "umfpack" in ln)})
        except OSError:      # no /proc (not Linux): NGSolve's Inverse
            paths = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            if all(hasattr(lib, f"umfpack_dl_{name}") for name in
                   ("defaults", "symbolic", "numeric", "solve", "free_symbolic",
                    "free_numeric")):
                for name in ("symbolic", "numeric", "solve"):
                    getattr(lib, f"umfpack_dl_{name}").restype = ctypes.c_int64
                _LIB = lib
                break
    return _LIB


def _p(array):
    return array.ctypes.data_as(ctypes.c_void_p)


class Factorization:
    """The LU factors of square sparse matrices of one pattern (CSR ``rowptr``, ``cols``:
    int64, sorted columns): :meth:`factor` takes the values (the symbolic analysis at the
    first call), :meth:`solve` solves with the latest factors."""

    def __init__(self, lib, rowptr, cols, refine=0):
        self.lib, self.n = lib, len(rowptr) - 1
        self.rowptr = np.ascontiguousarray(rowptr, dtype=np.int64)
        self.cols = np.ascontiguousarray(cols, dtype=np.int64)
        self.control, self.info = np.zeros(CONTROL), np.zeros(INFO)
        lib.umfpack_dl_defaults(_p(self.control))
        self.control[IRSTEP] = refine
        self._symbolic, self._numeric = ctypes.c_void_p(), ctypes.c_void_p()
        self._values = None

    def _check(self, status, what):
        if status == OUT_OF_MEMORY:
            raise MemoryError(f"UMFPACK ran out of memory in its {what} ({self.n} unknowns)")
        if status < 0:
            raise RuntimeError(f"UMFPACK's {what} failed (status {status}, {self.n} unknowns)")

    def factor(self, values):
        """Factorise the matrix of these values (float64, in the pattern's order). A singular
        matrix factorises with a warning and solves to non-finite values (Newton rejects
        them)."""
        self._values = np.ascontiguousarray(values, dtype=np.float64)
        lib, n = self.lib, ctypes.c_int64(self.n)
        args = (_p(self.rowptr), _p(self.cols), _p(self._values))
        if not self._symbolic:
            self._check(lib.umfpack_dl_symbolic(n, n, *args, ctypes.byref(self._symbolic),
                                                _p(self.control), _p(self.info)),
                        "symbolic analysis")
        self._free_numeric()
        self._check(lib.umfpack_dl_numeric(*args, self._symbolic, ctypes.byref(self._numeric),
                                           _p(self.control), _p(self.info)),
                    "numeric factorisation")

    def solve(self, rhs):
        """A⁻¹ rhs (float64 arrays of the pattern's size)."""
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        x = np.empty(self.n)
        self._check(self.lib.umfpack_dl_solve(
            ctypes.c_int64(SYSTEM_Aat), _p(self.rowptr), _p(self.cols), _p(self._values),
            _p(x), _p(b), self._numeric, _p(self.control), _p(self.info)), "solve")
        return x

    def _free_numeric(self):
        if self._numeric:
            self.lib.umfpack_dl_free_numeric(ctypes.byref(self._numeric))
            self._numeric = ctypes.c_void_p()

    def __del__(self):
        try:
            self._free_numeric()
            if self._symbolic:
                self.lib.umfpack_dl_free_symbolic(ctypes.byref(self._symbolic))
                self._symbolic = ctypes.c_void_p()
        except Exception:    # interpreter shutdown: the library may be gone already
            pass
