"""Independent runs in parallel: a job's companion curves in worker processes (stoppable as one
job), and the runs of a parameter study over worker processes or MPI ranks.

:class:`Workers` submits calls ``fn(*args, control=...)`` that take a
:class:`ngsgel.simulation.RunControl`; they run in a pool of worker processes
(:func:`_context`), or (with no worker processes) in this process when their results are asked
for (the same order, the same numbers). Workers ignore SIGINT/SIGTERM: the parent catches
them and raises a shared stop flag that every running simulation polls after each step
(:attr:`RunControl.stop_flag`), so that each one checkpoints and stops as it would alone, and
the job resumes as a whole.
"""
import collections
import dataclasses
import multiprocessing
import os
import signal
import sys
import threading

from ._cores import is_root, mark_shared, mpi_comm        # noqa: F401 (the API is here)
from .simulation import SimulationInterrupted

_STOP = None        # the stop flag, in a worker

#: what the worker processes' fork server imports once, before it forks each worker
PRELOAD = ["ngsgel.parallel", "ngsgel.scenes"]


def _context():
    """Worker processes forked from this one where that is safe (Linux, no other thread, no
    MPI session): they start at once with ngsgel and NGSolve imported; else forked from a
    fork server that imports them once (a fresh single-threaded process). A spawned worker
    would import them anew: ~0.8 s of CPU each, beside the parent's own run."""
    if (sys.platform.startswith("linux") and threading.active_count() == 1
            and "mpi4py" not in sys.modules):
        return multiprocessing.get_context("fork")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def map_runs(fn, jobs, workers=1, on_result=None):
    """``[fn(job) for job in jobs]``, in order, for the independent runs of a study: over the
    MPI ranks when started by ``mpirun -np N`` (job i on rank i mod N; every rank gets the
    whole list), else in a pool of ``workers`` processes (1: in this process).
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
        with _context().Pool(workers, initializer=mark_shared) as pool:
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


class _Task:
    """A call: run by a worker (its ``result``) or by this process (its ``value`` or
    ``error``), whichever takes it first; without workers, when its result is asked for."""

    def __init__(self, task):
        self.task, self.result, self.ran_here = task, None, False
        self.value = self.error = None

    def run_here(self):
        fn, args, control = self.task
        self.ran_here = True
        try:
            self.value = fn(*args, control=control)
        except BaseException as err:     # noqa: B036 - re-raised by results()
            self.error = err
        return self.error

    def get(self):
        if self.result is not None:
            return self.result.get()
        if not self.ran_here:
            self.run_here()
        if self.error is not None:
            raise self.error
        return self.value


class Workers:
    """``with Workers(control, processes) as w: h = w.submit(fn, *args); ... w.results([h, ...])``.

    ``results`` returns the calls' values in order, or raises the first failure in that
    order after every running call has stopped (a signal stops them all, checkpointed)."""

    def __init__(self, control, processes):
        self.control, self.n = control, int(processes)
        self._pool = self._stop = self._starter = self._failed = None
        self._signal, self._previous = 0, {}
        # calls not begun: the workers take them from the front and, once it asks for the
        # results, this process from the back
        self._queue = collections.deque()
        self._lock, self._busy = threading.RLock(), 0
        if self.n > 0:
            ctx = _context()
            self._stop = ctx.Value("i", 0)
            if ctx.get_start_method() == "fork":
                self._start(ctx)
            else:
                # beside this process's own work: the fork server imports ngsgel before its
                # first fork (~0.6 s the job's own run need not wait for)
                self._starter = threading.Thread(target=self._start, args=(ctx,), daemon=True)
                self._starter.start()

    def _start(self, ctx):
        try:
            pool = ctx.Pool(self.n, initializer=_init_worker, initargs=(self._stop,))
        except BaseException as err:     # noqa: B036 - raised again by results()
            self._failed = err
            return
        with self._lock:
            self._pool = pool
            self._feed()

    def _feed(self, _=None):
        """Keep every worker busy with a call (one each, so that this process can still
        take those left); called again as each call ends, in the pool's result thread,
        which must never raise (it would die, and the pool's join wait for ever)."""
        with self._lock:
            if _ is not None:
                self._busy -= 1
            while self._pool is not None and self._busy < self.n and self._queue:
                task = self._queue[0]
                try:
                    task.result = self._pool.apply_async(
                        _call, (task.task,), callback=self._feed, error_callback=self._feed)
                except ValueError:           # the pool is closing: the job stops
                    return
                self._queue.popleft()
                self._busy += 1

    def _started(self):
        """The pool, once it has started (its failure to start raised here)."""
        if self._starter is not None:
            self._starter.join()
        if self._failed is not None:
            raise self._failed
        return self._pool

    def submit(self, fn, *args):
        """Run ``fn(*args, control=...)`` in a worker or, without workers, in this process
        when its result is asked for; this process also takes the calls that no worker has
        begun when it asks for the results (the last submitted first)."""
        task = _Task((fn, args, self.control))
        if self.n == 0:
            return task
        with self._lock:
            self._queue.append(task)
            self._feed()
        return task

    def _drop_queue(self):
        """Begin no more calls (none is fed to a pool that closes, from its result thread)."""
        with self._lock:
            self._queue.clear()

    def stop(self, signum):
        """Stop every run after its current step (checkpointed), as a signal would."""
        if self._stop is not None and not self._stop.value:
            self._stop.value = int(signum)

    def results(self, handles):
        if self.n == 0:
            return [h.get() for h in handles]
        self._started()
        failure = None
        while failure is None and not self._signal:     # the calls no worker has taken
            with self._lock:
                task = self._queue.pop() if self._queue else None
            if task is None:
                break
            failure = task.run_here()
        if failure is not None or self._signal:
            self._drop_queue()
        if failure is not None:
            self.stop(signal.SIGTERM)        # the job stops: so do the other runs
        values = []
        for h in handles:               # wait for all: each checkpoints before it stops
            if h.result is None and not h.ran_here:
                continue                # never begun: the job stopped first
            try:
                values.append(h.get())
            except BaseException as err:     # noqa: B036 - the first one is re-raised
                failure = failure or err
                self.stop(signal.SIGTERM)
        if failure is not None:
            raise failure
        if self._signal:                # a signal while this process was between runs
            raise _interrupted(self._signal)
        return values

    def _handler(self, signum, frame):
        if self._signal:                # a second signal: stop at once
            raise KeyboardInterrupt
        self._signal = signum
        self.stop(signum)

    def __enter__(self):
        # the parent's simulations install their own handlers while they run; between them
        # (figures, references) a signal stops the workers and then this job
        if self.n > 0 and self.control.handle_signals:
            self._previous = {s: signal.signal(s, self._handler)
                              for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, kind, err, tb):
        if self.n > 0:
            if err is not None:             # the job stops: the runs checkpoint and stop
                self.stop(getattr(err, "signum", None) or signal.SIGTERM)
            if self._starter is not None:
                self._starter.join()
            self._drop_queue()
            if self._pool is not None:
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
