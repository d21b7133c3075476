"""What every scene shares: typed settings with units, presets, parsing of ``--set k=v``, and
the :class:`Job` that runs it into a folder (main run, companion runs, figures, summary)."""
import contextlib
from dataclasses import dataclass
import csv
import numbers
import os

import numpy as np

from ..distributed import output, writes_files
from ..files import FolderLock, OutputError, atomic_file
from ..observers import write_json
from ..solvers import JACOBIANS
from ..units import is_finite_number
from ..simulation import RunControl, SimulationError, SimulationInterrupted


@dataclass(frozen=True)
class Setting:
    default: object
    unit: str
    help: str
    choices: tuple = ()
    low: float = None       # allowed range (inclusive), checked for numbers
    high: float = None

    def allowed(self):
        """What the setting takes, for messages: its type and range or choices."""
        kind = type(self.default)
        if self.choices:
            return f"one of {list(self.choices)}"
        if kind is bool:
            return "true or false (1/0, yes/no, on/off)"
        if kind in (int, float):
            what = "an integer" if kind is int else "a number"
            return f"{what} in [{self.low}, {self.high}] {self.unit}".rstrip()
        return "a string"

    def parse(self, name, text):
        """Convert a command-line string to this setting's type and check it."""
        kind = type(self.default)
        try:
            if kind is bool:
                if str(text).lower() in ("1", "true", "yes", "on"):
                    value = True
                elif str(text).lower() in ("0", "false", "no", "off"):
                    value = False
                else:
                    raise ValueError
            elif kind is int:
                value = int(text)
            elif kind is float:
                value = float(text)
            else:
                value = str(text)
        except ValueError:
            raise ValueError(f"setting {name} must be {self.allowed()}, got {text!r}") from None
        return self.check(name, value)

    def check(self, name, value):
        """``value`` as this setting's type (an int for an int, a float for a float, True or
        False), checked against the choices and the range."""
        kind = type(self.default)
        if kind is bool:
            ok = isinstance(value, (bool, np.bool_))
        elif kind is str:
            ok = isinstance(value, str)
        else:       # a number; an int setting also takes integral floats (4.0 from a script)
            ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            if ok and kind is int and not isinstance(value, numbers.Integral):
                ok = not is_finite_number(value) or float(value).is_integer()
        if not ok:
            raise ValueError(f"setting {name} must be {self.allowed()}, got {value!r}")
        if kind in (int, float) and not (
                is_finite_number(value) and (self.low is None or value >= self.low)
                and (self.high is None or value <= self.high)):
            raise ValueError(f"setting {name} = {value!r} is outside the allowed range "
                             f"[{self.low}, {self.high}] {self.unit}".rstrip())
        value = kind(value)
        if self.choices and value not in self.choices:
            raise ValueError(f"setting {name} must be {self.allowed()}, got {value!r}")
        return value


def write_series(sim, out, first):
    """series.csv of a run: the scene's columns ``first``, then the simulation's own."""
    cols = list(first) + [c for c in sim.columns if c not in first]
    with atomic_file(output(os.path.join(out, "series.csv")), newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in sim.rows:
            w.writerow([f"{float(r[c]):.12g}" for c in cols])


def jacobian_setting(default):
    """The Newton-matrix setting of a scene (``ngsgel.solvers.NewtonSolver``)."""
    return Setting(default, "", "Newton's matrix: fresh (factorise every iteration), reuse "
                   "(chord iterations on one factorisation per step while they contract by "
                   "4x or more) or keep (reuse, the factorisation kept across steps while "
                   "dt changes by less than 2x)", choices=JACOBIANS)


class Scene:
    """A paper benchmark: geometry + parameters + probes + figures, in one short file."""
    name = ""
    title = ""
    settings = {}
    presets = {"fast": {}, "paper": {}}
    default_preset = "paper"

    def resolve(self, preset=None, overrides=None):
        """Settings = defaults ← preset ← overrides (strings from --set or typed values)."""
        preset = self.default_preset if preset is None else preset
        if not isinstance(preset, str) or preset not in self.presets:
            raise ValueError(f"preset must be one of {sorted(self.presets)}, got {preset!r}")
        values = {k: s.default for k, s in self.settings.items()}
        values.update(self.presets[preset])
        for key, value in (overrides or {}).items():
            if key not in self.settings:
                raise ValueError(f"scene '{self.name}' has no setting {key!r}; its settings are "
                                 f"{sorted(self.settings)}")
            s = self.settings[key]
            values[key] = s.parse(key, value) if isinstance(value, str) else s.check(key, value)
        values["preset"] = preset
        return values

    def run(self, params, out, *, vtk=True, quiet=True, control=None):  # pragma: no cover
        """Run into the folder ``out``: series.csv, summary.json, figures (and their data
        files), VTK; ``control``: a :class:`ngsgel.simulation.RunControl` (resume, caps)."""
        raise NotImplementedError

    def describe(self):
        lines = [f"{self.name}: {self.title}"]
        for k, s in self.settings.items():
            extra = f" (one of {list(s.choices)})" if s.choices else ""
            lines.append(f"    {k} = {s.default!r} {s.unit}  {s.help}{extra}")
        for p, v in self.presets.items():
            lines.append(f"    preset {p}: {v or 'defaults'}")
        return "\n".join(lines)


class Job:
    """One run of a scene into ``out``: the main simulation writes there; every companion run
    (the other curves of a figure) into ``out/runs/KEY/`` with its own series.csv, summary.json
    and checkpoint, so that an interrupted job resumes each of them where it stopped.

    ``summary.json`` says "finished" only once every output is written: :meth:`finish` writes
    it; a job stopped on the way (``with job:``) writes it with status "interrupted" or
    "failed", the message, and the command that resumes it. ``with job:`` also locks ``out``
    (:class:`ngsgel.files.FolderLock`) for the job's life.
    """

    def __init__(self, scene, out, control=None, quiet=True):
        self.scene, self.out = scene, out
        self.control = control or RunControl()
        self.quiet = quiet
        self.summary = {}

    def folder(self, key):
        """The folder of companion run ``key``."""
        return os.path.join(self.out, "runs", key)

    def workers(self, n_runs):
        """Worker processes for ``n_runs`` companion runs beside the main run
        (``ngsgel.parallel.Workers``): ``control.workers`` (None: one per core); with 1 the
        runs follow the main run in this process."""
        from ..parallel import Workers, worker_processes
        return Workers(self.control, worker_processes(self.control.workers, n_runs))

    def finish(self, summary):
        """Every output is written: summary.json with status "finished"."""
        self.summary = dict(summary, status="finished")
        write_json(os.path.join(self.out, "summary.json"), self.summary)
        return self.summary

    def __enter__(self):
        self._lock = FolderLock(self.out, enabled=writes_files())
        self._lock.__enter__()
        return self

    def __exit__(self, kind, err, tb):
        try:
            return self._stopped(err)
        finally:
            self._lock.__exit__(kind, err, tb)

    def _stopped(self, err):
        if err is None or not isinstance(err, SimulationError):
            return False
        status = "interrupted" if isinstance(err, SimulationInterrupted) else "failed"
        resume = f"ngsgel run {self.scene.name} --resume {self.out}"
        message = err.stop or str(err)
        # the numbers of the run that stopped (a companion's, if one stopped), then the job's
        with contextlib.suppress(OutputError):     # a full disk: the run's error says so
            write_json(os.path.join(self.out, "summary.json"),
                       {**(err.summary or {}), **self.summary, "status": status,
                        "message": message,
                        "resume": f"{resume} (outputs not yet written are completed)"})
        if status == "interrupted":     # the job resumes, not the companion run alone
            new = SimulationInterrupted(f"{message}; resume with {resume}", err.signum)
            new.stop, new.summary = err.stop, err.summary
            raise new from err
        return False
