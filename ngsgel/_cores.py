"""Where this process runs: one of several MPI ranks, or a worker beside other run processes
(then its assembly stays on one thread: the cores are taken by its siblings)."""
import contextlib
import os

#: environment variables by which MPI launchers (MPICH/hydra, Open MPI, PMIx) tell a
#: process it is one of several ranks
_MPI_SIZE_VARS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS")


def mpi_comm():
    """MPI_COMM_WORLD when this process is one of several ranks (started by ``mpirun`` /
    ``mpiexec -np N`` with N > 1), else None. mpi4py is imported only then; a launch with
    several ranks and no mpi4py is a clear error (``pip install "ngsgel[mpi]"``)."""
    sizes = [os.environ.get(k) for k in _MPI_SIZE_VARS]
    if not any(v and v.isdigit() and int(v) > 1 for v in sizes):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise RuntimeError("ngsgel was started by an MPI launcher with several ranks, but "
                           "mpi4py is not installed: pip install \"ngsgel[mpi]\" (mpi4py "
                           "and an MPI from PyPI)") from None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


def is_root():
    """True in the process that writes a study's files: rank 0 under MPI, else always."""
    comm = mpi_comm()
    return comm is None or comm.rank == 0


_SHARED = "NGSGEL_SHARED_CORES"     # set in the worker processes of ngsgel.parallel


def mark_shared():
    """This process is one of several that run simulations side by side."""
    os.environ[_SHARED] = "1"


def shares_cores():
    """True in a worker process of a pool or a job, and in an MPI rank (several ranks): its
    NGSolve assembly then runs on one thread (TaskManager threads would oversubscribe)."""
    return os.environ.get(_SHARED) == "1" or mpi_comm() is not None


def task_manager(on):
    """NGSolve's TaskManager (its threads on every core) where ``on``, else nothing."""
    if not on:
        return contextlib.nullcontext()
    import ngsolve
    return ngsolve.TaskManager()
