"""Runs on a mesh distributed over MPI ranks (NGSolve's MPI parallelism, docs/mpi.md).

Under ``mpirun -np N ngsgel run SCENE`` (or after :func:`activate` in a script run by mpirun)
every mesh a geometry builder returns is distributed: rank 0 meshes and sends the parts
(``ngmesh.Distribute``), the other ranks receive them; rank 0 keeps no elements. Forms,
vectors and matrices are then NGSolve's parallel ones (assembly on every rank, the direct
solver on the gathered matrix), and every number the stepper and the Newton solver decide
on is reduced over the ranks by a :class:`Reduction`, so that all ranks take the same
steps. Rank 0 writes the files (series.csv, summary.json, .pvd/.pvtu); every rank with
elements writes its own VTK piece and every rank its own checkpoint.

Without MPI (or with one rank) nothing here changes a number: a serial :class:`Reduction`
is the identity.
"""
import os

import numpy as np
import ngsolve as ng

from ._cores import mpi_comm

_ACTIVE = None          # the communicator meshes are distributed over (None: serial)


def activate(comm=None):
    """Distribute the meshes of the scenes over ``comm`` (default MPI_COMM_WORLD under an MPI
    launcher with several ranks); returns it (None: one process, nothing to do). In this
    session only rank 0 writes a job's files (:func:`writes_files`); the other ranks' figures
    are not drawn to disk."""
    global _ACTIVE
    _ACTIVE = comm if comm is not None else mpi_comm()
    if _ACTIVE is not None and _ACTIVE.rank > 0:
        import matplotlib.figure
        matplotlib.figure.Figure.savefig = lambda self, *a, **k: None
    return _ACTIVE


def active():
    """The communicator of distributed runs, or None."""
    return _ACTIVE


def writes_files():
    """True where a job's files are written: everywhere, except on the ranks > 0 of a
    distributed session (they compute the same numbers; rank 0 writes them)."""
    return _ACTIVE is None or _ACTIVE.rank == 0


def output(path):
    """``path`` where this process writes files, else os.devnull (ranks > 0 of a
    distributed session)."""
    return path if writes_files() else os.devnull


def distribute(mesh, comm=None):
    """``mesh`` (an ngsolve.Mesh built on rank 0; for a curved mesh every rank passes its own
    copy, whose geometry the curving projects onto) distributed over ``comm`` (default: the
    active one), its curved geometry kept (the order of ``Curve``, or the mesh's own
    ``recurve(mesh)`` for a deformation-curved one). Serially, and for 1D meshes (a few
    hundred dofs: every rank solves them whole), ``mesh`` itself."""
    comm = comm or _ACTIVE
    if comm is None or comm.size == 1 or mesh.dim == 1:
        return mesh
    from netgen.meshing import Mesh as NetgenMesh
    # a mesh curved before its distribution hangs NGSolve on rank 0: builders leave it
    # straight in a distributed session and say the order in ``curve_order``
    order = comm.bcast(getattr(mesh, "curve_order", None) or mesh.GetCurveOrder()
                       if comm.rank == 0 else None, root=0)
    if not isinstance(order, int):      # GetCurveOrder's type differs between versions
        order = int(order or 0)
    if comm.rank == 0:
        ngmesh = mesh.ngmesh.Distribute(comm)
    else:
        ngmesh = NetgenMesh.Receive(comm)
        if mesh is not None:    # curving projects onto the geometry, which is not sent
            ngmesh.SetGeometry(mesh.ngmesh.GetGeometry())
        elif order > 1:
            raise ValueError("a curved mesh is distributed from every rank's own copy (built "
                             "the same way): pass it on every rank, not None")
    out = ng.Mesh(ngmesh)
    # a picklable callable (e.g. functools.partial of a module function)
    recurve = comm.bcast(getattr(mesh, "recurve", None) if comm.rank == 0 else None, root=0)
    if recurve is not None:
        recurve(out)
    elif order and order > 1:
        out.Curve(order)
    return out


class Reduction:
    """Reductions over the ranks that share a mesh (the identity on a serial one)."""

    def __init__(self, mesh):
        comm = mesh.comm
        self.parallel = comm.size > 1
        self.comm = comm.mpi4py if self.parallel else None
        self.rank = comm.rank
        self.size = comm.size

    @property
    def root(self):
        """True in the process that writes the run's files: rank 0 of a distributed mesh;
        for a serial mesh :func:`writes_files`."""
        return self.rank == 0 if self.parallel else writes_files()

    def max(self, value):
        return value if not self.parallel else self.comm.allreduce(value, op=_mpi().MAX)

    def sum(self, value):
        return value if not self.parallel else self.comm.allreduce(value, op=_mpi().SUM)

    def bcast(self, obj):
        """Rank 0's ``obj`` on every rank (decisions that must agree, e.g. a wall-time cap)."""
        return obj if not self.parallel else self.comm.bcast(obj, root=0)

    def gather(self, obj):
        """[obj of every rank] on rank 0 (None elsewhere); serially [obj]."""
        return [obj] if not self.parallel else self.comm.gather(obj, root=0)

    def allgather(self, obj):
        return [obj] if not self.parallel else self.comm.allgather(obj)


def _mpi():
    from mpi4py import MPI
    return MPI


def master_mask(space):
    """Boolean array over the local dofs of ``space``: True where this rank is the dof's
    master (each global dof counted once in a sum over the ranks); serially all True."""
    pd = space.ParallelDofs()
    if pd is None:
        return np.ones(space.ndof, bool)
    bits = pd.MasterDofs()
    return np.fromiter((bits[i] for i in range(space.ndof)), bool, count=space.ndof)


class Point:
    """A point of the dry body, evaluated on whichever rank holds it: ``Point(mesh, x, y)``;
    ``point(cf)`` is cf's value there on every rank (serially ``cf(mesh(x, y))``)."""

    def __init__(self, mesh, *coords):
        self.coords = tuple(float(c) for c in coords)
        self.mesh = mesh
        self.mp = mesh(*coords)
        self.red = Reduction(mesh)
        found = self.mp.nr >= 0 if self.red.parallel else True
        owners = [r for r, f in enumerate(self.red.allgather(found)) if f]
        if not owners:
            raise ValueError(f"point {self.coords} is not in the mesh")
        self.owner = owners[0]

    def __call__(self, cf):
        if not self.red.parallel:
            return cf(self.mp)
        value = cf(self.mp) if self.red.rank == self.owner else None
        return self.red.comm.bcast(value, root=self.owner)
