"""Independent runs in parallel: a job's companion curves in worker processes (stoppable as one
job), and the runs of a parameter study over worker processes or MPI ranks.

:class:`Workers` submits calls ``fn(*args, control=...)`` that take a
:class:`ngsgel.simulation.RunControl`; they run in a pool of spawned processes, or (with no
worker processes) in this process when their results are asked for (the same order, the same
numbers). Workers ignore SIGINT/SIGTERM: the parent catches them and raises a shared stop
flag that every running simulation polls after each step (:attr:`RunControl.stop_flag`), so
that each one checkpoints and stops as it would alone, and the job resumes as a whole.
"""
import dataclasses
import multiprocessing
import os
import signal

from ._cores import is_root, mark_shared, mpi_comm        # noqa: F401 (the API is here)
from .simulation import SimulationInterrupted

_STOP = None        # the stop flag, in a worker
def map_runs(fn, jobs, workers=1, on_result=None):
    """``[fn(job) for job in jobs]``, in order, for the independent runs of a study: over the
    MPI ranks when started by ``mpirun -np N`` (job i on rank i mod N; every rank gets the
    whole list), else in a pool of ``workers`` spawned processes (1: in this process).
    ``fn`` must be importable (a module-level function); the results are the same in all
    three (each run is deterministic). ``on_result(i, result)``: told of each result as it
    is in (in order; not under MPI), e.g. to write it before the study ends."""
    jobs = list(jobs)
    comm = mpi_comm()
    if comm is not None:
        mine = [(i, fn(jobs[i])) for i in range(comm.rank, len(jobs), comm.size)]
        out = [None] * len(jobs)
        for part in comm.allgather(mine):
            for i, r in part:
                out[i] = r
        return out
    tell = on_result or (lambda i, r: None)
    out = []
    if workers > 1:
        with multiprocessing.get_context("spawn").Pool(workers, initializer=mark_shared) as pool:
            for r in pool.imap(fn, jobs, chunksize=1):
                tell(len(out), r)
                out.append(r)
        return out
    for j in jobs:
        out.append(fn(j))
        tell(len(out) - 1, out[-1])
    return out


def worker_processes(workers, n_runs):
    """Processes for ``n_runs`` runs beside this one: ``workers`` (None: one per core), at
    most one per run; 0 (in this process) when ``workers`` or the cores are 1."""
    n = workers or os.cpu_count() or 1
    return 0 if n <= 1 else min(n, n_runs)


def _init_worker(stop):
    global _STOP
    _STOP = stop
    mark_shared()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _call(task):
    fn, args, control = task
    if _STOP.value:      # stopped before this run began: nothing of it is written
        raise _interrupted(_STOP.value)
    return fn(*args, control=dataclasses.replace(control, handle_signals=False,
                                                 stop_flag=_STOP))


def _interrupted(signum):
    name = signal.Signals(signum).name
    err = SimulationInterrupted(f"interrupted by {name}", signum)
    err.stop = f"interrupted by {name}"
    return err


class _Deferred:
    """A call run in this process when its result is asked for."""

    def __init__(self, fn, args, control):
        self.fn, self.args, self.control = fn, args, control

    def get(self):
        return self.fn(*self.args, control=self.control)


class Workers:
    """``with Workers(control, processes) as w: h = w.submit(fn, *args); ... w.results([h, ...])``.

    ``results`` returns the calls' values in order, or raises the first failure in that
    order after every running call has stopped (a signal stops them all, checkpointed)."""

    def __init__(self, control, processes):
        self.control, self.n = control, int(processes)
        self._pool = self._stop = None
        self._signal, self._previous = 0, {}
        if self.n > 0:
            ctx = multiprocessing.get_context("spawn")
            self._stop = ctx.Value("i", 0)
            self._pool = ctx.Pool(self.n, initializer=_init_worker, initargs=(self._stop,))

    def submit(self, fn, *args):
        if self._pool is None:
            return _Deferred(fn, args, self.control)
        return self._pool.apply_async(_call, ((fn, args, self.control),))

    def stop(self, signum):
        """Stop every run after its current step (checkpointed), as a signal would."""
        if self._stop is not None and not self._stop.value:
            self._stop.value = int(signum)

    def results(self, handles):
        if self._pool is None:
            return [h.get() for h in handles]
        out, failure = [], None
        for h in handles:               # wait for all: each checkpoints before it stops
            try:
                out.append(h.get())
            except BaseException as err:     # noqa: B036 - the first one is re-raised
                failure = failure or err
                self.stop(signal.SIGTERM)    # the job stops: so do the other runs
        if failure is not None:
            raise failure
        if self._signal:                # a signal while this process was between runs
            raise _interrupted(self._signal)
        return out

    def _handler(self, signum, frame):
        if self._signal:                # a second signal: stop at once
            raise KeyboardInterrupt
        self._signal = signum
        self.stop(signum)

    def __enter__(self):
        # the parent's simulations install their own handlers while they run; between them
        # (figures, references) a signal stops the workers and then this job
        if self._pool is not None and self.control.handle_signals:
            self._previous = {s: signal.signal(s, self._handler)
                              for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, kind, err, tb):
        if self._pool is not None:
            if err is not None:             # the job stops: the runs checkpoint and stop
                self.stop(getattr(err, "signum", None) or signal.SIGTERM)
            self._pool.close()
            self._pool.join()
            self._pool = None
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous = {}
        return False


class RunSeries:
    """What a figure needs of a finished :class:`ngsgel.simulation.Simulation` (its rows and
    cost), small enough to come back from a worker process."""

    def __init__(self, sim):
        self.rows = sim.rows.copy()
        self.stats = sim.stats
        self.factorizations = sim.factorizations

    def series(self, name):
        """A column of the rows as a numpy array (as ``Simulation.series``)."""
        return self.rows.column(name)


def scene_run(scene, settings, folder, quiet, name, control):
    """A companion run of scene ``scene`` (its ``simulate``) into ``folder``: its RunSeries."""
    from .scenes import get
    return RunSeries(get(scene).simulate(settings, out=folder, quiet=quiet, control=control,
                                         name=name))
