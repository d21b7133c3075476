"""Elementary functions that work on floats, numpy arrays and NGSolve CoefficientFunctions.

The material model (``ngsgel.material``) is written once against this module, so the same
expressions feed the NGSolve weak forms and the numpy/scipy equilibrium and reference solvers.
"""
import numpy as np

try:  # NGSolve is a hard dependency of the package, but the physics must not need a mesh
    import ngsolve as _ng
    _CF = _ng.CoefficientFunction
except ImportError:  # pragma: no cover - only hit when ngsolve is absent
    _ng, _CF = None, ()


def is_cf(x):
    """True if ``x`` is an NGSolve CoefficientFunction (symbolic), False for numbers/arrays."""
    return bool(_CF) and isinstance(x, _CF)


def _pick(x, npfun, ngname):
    return getattr(_ng, ngname)(x) if is_cf(x) else npfun(x)


def log(x):
    return _pick(x, np.log, "log")


def exp(x):
    return _pick(x, np.exp, "exp")


def sqrt(x):
    return _pick(x, np.sqrt, "sqrt")


def log1p(x):
    """ln(1 + x); exact for small x in numpy (NGSolve has no log1p: ln(1 + x) there)."""
    return _ng.log(1.0 + x) if is_cf(x) else np.log1p(x)


def _as_cf(m):
    """An NGSolve CF of a number or a numpy matrix (kept as a matrix CF)."""
    if is_cf(m):
        return m
    a = np.asarray(m, float)
    if a.ndim == 0:
        return _ng.CF(float(a))
    return _ng.CF(tuple(a.ravel()), dims=a.shape)


def quad(g, minv, h):
    """The bilinear form g·M⁻¹h of two gradients with the metric ``minv`` (= Cg⁻¹ or its block).

    ``minv`` may be a scalar (1D), a numpy matrix or an NGSolve matrix CoefficientFunction.
    """
    if is_cf(g) or is_cf(h) or is_cf(minv):
        minv = _as_cf(minv)
        if minv.dim == 1:
            return minv * _ng.InnerProduct(g, h)
        return _ng.InnerProduct(minv * g, h)
    g, h, minv = np.asarray(g, float), np.asarray(h, float), np.asarray(minv, float)
    if minv.ndim == 0:
        return minv * np.dot(g, h)
    return g @ minv @ h
