"""Thread count of the BLAS that NGSolve's UMFPACK calls (OpenBLAS in the pip wheels).

Measured here (2 cores): factorising a ~2e3-dof gel matrix takes 11 ms with one OpenBLAS
thread and 50–230 ms with the default two (threads spinning on fronts far too small to
share, worst when the other core is busy). The setting is process-wide, hence a context
manager that restores it.
"""
import contextlib
import ctypes

_PAIRS = None


def _pairs():
    """(get, set) functions of every OpenBLAS loaded in this process (found once)."""
    global _PAIRS
    if _PAIRS is None:
        pairs = []
        try:
            with open("/proc/self/maps") as f:
                paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln and ".so" in ln})
            for path in paths:
                lib = ctypes.CDLL(path)
                for get, put in (("openblas_get_num_threads", "openblas_set_num_threads"),
                                 ("scipy_openblas_get_num_threads64_",
                                  "scipy_openblas_set_num_threads64_")):
                    if hasattr(lib, get) and hasattr(lib, put):
                        pairs.append((getattr(lib, get), getattr(lib, put)))
        except OSError:      # no /proc (not Linux) or no OpenBLAS: nothing to set
            pairs = []
        _PAIRS = pairs
    return _PAIRS


@contextlib.contextmanager
def blas_threads(n=1):
    """Run the body with ``n`` BLAS threads (None: leave as is), then restore."""
    pairs = _pairs() if n else []
    old = [get() for get, _ in pairs]
    for _, put in pairs:
        put(int(n))
    try:
        yield
    finally:
        for (_, put), k in zip(pairs, old):
            put(k)


single_blas_thread = blas_threads
