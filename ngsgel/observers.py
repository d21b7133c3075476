"""Observers of a simulation: each owns its files and its state (docs/architecture.md).

A :class:`ngsgel.simulation.Simulation` tells its observers when a run starts (fresh, or
resumed from a checkpoint), after every accepted step, once the step is complete (the state a
checkpoint needs), and when the run ends. Each observer's state is part of the checkpoint
(:meth:`Observer.state_dict`), so a resumed run continues every output where it stopped.

- :class:`SeriesWriter`: ``series.csv``, one row per accepted step.
- :class:`VTKWriter`: ``vtk/NAME_NNNNN.vtu`` frames (on a distributed mesh ``.pvtu`` over a
  piece per rank) and ``vtk/NAME.pvd``.
- :class:`Checkpointer`: ``checkpoint.npz``.
- :class:`SummaryWriter`: ``summary.json``.
- :class:`Progress`: one updating line on a terminal, a line every few seconds in a log.
- :class:`Timed`: the base of observers that act at given times (snapshots for figures).
"""
import contextlib
import csv
import glob
import io
import json
import math
import os
import re
import sys
import time as _time

import numpy as np

from .distributed import writes_files
from .files import OutputError, atomic_file, atomic_write, fault
from .vtk import FrameWriter, write_pvd, write_pvtu


class Observer:
    """Told about a simulation's run; owns its files and its state."""

    #: name of the observer's state in a checkpoint (unique among a simulation's observers)
    key = None

    def landings(self, sim):
        """Times the steps must land on exactly (default none)."""
        return ()

    def start(self, sim, resumed=False):
        """A run begins: fresh (after the record of t = 0) or resumed from a checkpoint."""

    def accepted(self, sim):
        """After each accepted step: ``sim.t``, ``sim.rows[-1]`` and the state are the new ones."""

    def step_done(self, sim):
        """The step is complete (the stepper has chosen the next Δt)."""

    def finish(self, sim, status):
        """The run ended: status "finished", "interrupted" or "failed"."""

    def state_dict(self):
        return {}

    def load_state(self, state):
        pass


class Timed(Observer):
    """An observer that acts (:meth:`act`) at given times: on the state at t = 0 if 0 is one
    of them, then at the first accepted step at or after each time (``land=True``: the steps
    land on them exactly)."""

    def __init__(self, times=(), land=False):
        self.times = sorted(float(t) for t in times)
        self.land = land
        self._next = 0

    def landings(self, sim):
        return [t for t in self.times if t > 0] if self.land else ()

    def act(self, sim):
        raise NotImplementedError

    def _due(self, t):
        due = False
        while self._next < len(self.times) and t >= self.times[self._next] * (1 - 1e-12):
            self._next += 1
            due = True
        return due

    def start(self, sim, resumed=False):
        if not resumed and self._due(sim.t):
            self.act(sim)

    def accepted(self, sim):
        if self._due(sim.t):
            self.act(sim)

    def state_dict(self):
        return {"next": self._next}

    def load_state(self, state):
        self._next = int(state["next"])


# ------------------------------------------------------------------------------ files
class SeriesWriter(Observer):
    """``series.csv`` in the simulation's folder: the header and one row per accepted step
    (the simulation's :attr:`rows`), each on disk as it comes. A resumed run rewrites the rows
    of its checkpoint (dropping any written after it), atomically. A row is appended whole
    or not at all: a write that fails (a full disk) cuts the file back to the rows before it
    and raises :class:`ngsgel.files.OutputError`."""
    key = "series"
    filename = "series.csv"

    def __init__(self):
        self._file = None

    def start(self, sim, resumed=False):
        if not sim.forms.reduce.root:       # rank 0 writes a distributed run's files
            return
        os.makedirs(sim.out, exist_ok=True)
        self._path = os.path.join(sim.out, self.filename)
        self._line = io.StringIO()
        self._csv = csv.writer(self._line)
        with atomic_file(self._path, newline="") as f:
            f.write(self._format(sim.columns))
            for row in sim.rows:
                f.write(self._format([_cell(row[c]) for c in sim.columns]))
        self._size = os.path.getsize(self._path)      # the end of the last whole row
        try:
            self._file = open(self._path, "ab", buffering=0)
        except OSError as err:
            raise OutputError(self._path, err) from err

    def _format(self, cells):
        self._line.seek(0)
        self._line.truncate()
        self._csv.writerow(cells)
        return self._line.getvalue()

    def accepted(self, sim):
        if self._file is None:
            return
        row = sim.rows[-1]
        data = self._format([_cell(row[c]) for c in sim.columns]).encode()
        try:
            view = memoryview(data)
            while view:                     # (a file-size limit first writes a part)
                view = view[self._file.write(view):]
        except OSError as err:
            with contextlib.suppress(OSError):
                self._file.truncate(self._size)
            raise OutputError(self._path, err) from err
        fault(self._path, self._path, self._size)       # the testing hook (ngsgel.files)
        self._size += len(data)

    def finish(self, sim, status):
        if self._file is not None:
            self._file.close()
            self._file = None


def _cell(value):
    return f"{value:.12g}" if isinstance(value, float) else value


class VTKWriter(Timed):
    """VTK frames of the state: ``vtk/NAME_NNNNN.vtu`` and the series ``vtk/NAME.pvd``.

    times: the output times (dimensionless), or "auto": log-spaced in every bath segment
    (``per_decade`` per decade from 10·dt0 after its start to its end) — written at the first
    accepted step at or after each (``land=True``: the steps land on them). Frames are also
    written at t = 0 and at the end of a finished run. fields: name -> CF (default:
    :meth:`Simulation.output_fields`); order: 2 (quadratic cells) or 1. ``time``: converts
    the dimensionless time to the .pvd's time stamps (the unit of the series' time column).
    """
    key = "vtk"

    def __init__(self, times="auto", land=False, order=2, fields=None, time=None,
                 per_decade=2, name=None):
        super().__init__((), land)
        self._auto = isinstance(times, str)
        if self._auto and times != "auto":
            raise ValueError(f"VTK times must be a list of times or 'auto', got {times!r}")
        if not self._auto:
            self.times = sorted(float(t) for t in times)
        self.order, self.fields, self.time, self.per_decade = order, fields, time, per_decade
        self.name = name
        self.entries = []        # (stamp, file) of every frame, resumed sessions included
        self._t_last = None
        self._writer = None

    def landings(self, sim):
        if self._auto:
            self.times = auto_times(sim.protocol.jump_times, sim.t_end, sim.stepper.dt0,
                                    self.per_decade)
        return super().landings(sim)

    def _folder(self, sim):
        return os.path.join(sim.out, "vtk")

    def start(self, sim, resumed=False):
        self.name = self.name or sim.name
        os.makedirs(self._folder(sim), exist_ok=True)
        if not resumed:
            self.entries, self._t_last = [], None
            self.act(sim)
            self._due(sim.t)          # the frame of t = 0 serves every time up to it

    def act(self, sim):
        red = sim.forms.reduce
        if self._writer is None:
            fields = self.fields or sim.output_fields()
            self._spec = [(n, 1 if cf.dim == 1 else 3, "Float64") for n, cf in fields.items()]
            self._pieces = [r for r, ne in enumerate(red.allgather(sim.mesh.ne)) if ne > 0]
            if sim.mesh.ne > 0:
                self._writer = FrameWriter(sim.mesh, fields,
                                           displacement=sim.forms.state_cf()["u"],
                                           order=self.order)
            else:                   # rank 0 of a distributed mesh: no elements, no piece
                self._writer = False
        base = f"{self.name}_{len(self.entries):05d}"
        stamp = self.time(sim.t) if self.time else sim.t
        folder = self._folder(sim)
        if not red.parallel:
            name = f"{base}.vtu"
            if red.root:            # (a serial mesh in a distributed session: rank 0 writes)
                self._writer.write(os.path.join(folder, name), stamp)
        else:                       # a piece per rank with elements, the .pvtu from rank 0
            name = f"{base}.pvtu"
            if self._writer:
                self._writer.write(os.path.join(folder, f"{base}_p{red.rank}.vtu"), stamp)
            if red.root:
                write_pvtu(os.path.join(folder, name),
                           [f"{base}_p{r}.vtu" for r in self._pieces], self._spec,
                           [("element", 1, "Int64")], stamp)
        self.entries.append((float(stamp), name))
        self._t_last = sim.t
        if red.root:
            write_pvd(os.path.join(folder, f"{self.name}.pvd"), self.entries)

    def finish(self, sim, status):
        if status == "finished" and self._t_last != sim.t:
            self.act(sim)
        # frames of an earlier session written after its last checkpoint (a run killed hard)
        red = sim.forms.reduce
        # this rank's files: its pieces (or serial frames), and rank 0's .pvtu
        ends = [rf"_p{red.rank}\.vtu"] if red.parallel else [r"\.vtu"]
        ends += [r"\.pvtu"] if red.parallel and red.root else []
        mine = re.compile(rf"{re.escape(self.name)}_(\d+)({'|'.join(ends)})$")
        for path in glob.glob(os.path.join(self._folder(sim), f"{self.name}_*")):
            m = mine.match(os.path.basename(path))
            if m and int(m.group(1)) >= len(self.entries):
                os.remove(path)
        if red.root:
            write_pvd(os.path.join(self._folder(sim), f"{self.name}.pvd"), self.entries)

    def state_dict(self):
        return {"next": self._next, "entries": [list(e) for e in self.entries],
                "t_last": self._t_last, "times": self.times, "name": self.name}

    def load_state(self, state):
        self._next = int(state["next"])
        self.entries = [(float(t), f) for t, f in state["entries"]]
        self._t_last = state["t_last"]
        self.times = [float(t) for t in state["times"]]
        self.name = state["name"]


def auto_times(jumps, t_end, dt0, per_decade=2):
    """Output times log-spaced in every bath segment: from 10·dt0 after its start to its end,
    ``per_decade`` per decade (the kinetics after a jump span many decades of time)."""
    starts = sorted({0.0} | {float(j) for j in jumps if 0 <= j < t_end})
    times = []
    for a, b in zip(starts, starts[1:] + [float(t_end)]):
        first = min(10.0 * dt0, 0.5 * (b - a))
        n = max(2, int(math.ceil(per_decade * math.log10((b - a) / first))) + 1)
        times += list(a + np.logspace(math.log10(first), math.log10(b - a), n))
    return sorted(set(times))


class Checkpointer(Observer):
    """``checkpoint.npz``: every part's state (:meth:`Simulation.checkpoint_state`), written
    every ``every`` accepted steps, after ``seconds`` of wall time and at the end."""
    key = "checkpointer"

    def __init__(self, every=25, seconds=30.0):
        self.every, self.seconds = int(every or 0), seconds
        self._wall = None

    def start(self, sim, resumed=False):
        self._wall = _time.perf_counter()

    def step_done(self, sim):
        now = _time.perf_counter()
        # the ranks of a distributed run write their parts after the same step: rank 0's clock
        late = sim.forms.reduce.bcast(bool(self.seconds and now - self._wall > self.seconds))
        if (self.every and sim.stepper.stats.accepted % self.every == 0) or late:
            sim.write_checkpoint()
            self._wall = now

    def finish(self, sim, status):
        sim.write_checkpoint(finished=status == "finished")


class SummaryWriter(Observer):
    """``summary.json``: the simulation's summary when the run ends."""
    key = "summary"

    def finish(self, sim, status):
        if sim.forms.reduce.root:
            write_json(os.path.join(sim.out, "summary.json"), sim.summary)


def write_json(path, data):
    """JSON (numbers as floats), atomically (not on the ranks > 0 of a distributed session,
    ``ngsgel.distributed.writes_files``)."""
    if not writes_files():
        return
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    atomic_write(path, json.dumps(data, indent=2, default=float))


# ------------------------------------------------------------------------------ progress
class Progress(Observer):
    """Progress toward what ends the run (:meth:`Simulation.progress`): on a terminal one
    line updated in place, in a pipe or a log file one line every ``interval`` seconds (no
    carriage returns)."""
    key = "progress"

    def __init__(self, stream=None, interval=5.0):
        self.stream = stream or sys.stderr
        self.interval = interval
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -math.inf
        self._shown = False

    def _line(self, sim):
        frac, text = sim.progress()
        row = sim.rows[-1] if sim.rows else {}
        return (f"{sim.name}: {100 * frac:5.1f} %  {text}  (step {sim.stepper.stats.accepted}, "
                f"dt = {row.get('dt', 0.0):.2e}, Newton {row.get('newton', 0)})")

    def accepted(self, sim):
        now = _time.perf_counter()
        if now - self._last < (0.2 if self.tty else self.interval):
            return
        self._last = now
        self._print(sim)

    def _print(self, sim):
        line = self._line(sim)
        if self.tty:
            self.stream.write("\r" + line.ljust(100)[:160])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._shown = True

    def finish(self, sim, status):
        if sim.rows:
            self._print(sim)
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()
