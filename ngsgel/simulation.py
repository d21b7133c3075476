"""A gel simulation: problem + bath protocol + adaptive stepper + probes + output files.

Output folder (``out``): ``series.csv`` (one row per accepted step: t, dt, Newton its,
volume, amounts and cumulative inflow of each species, grand potential, scene probes),
``summary.json`` and ``vtk/`` (.pvd + .vtu). Rows are flushed as they are computed, so a run
that fails keeps everything written up to the last accepted step.

Failure behaviour: a run stopped by the solver (status "failed"), by SIGINT/SIGTERM or by
``max_steps`` (status "interrupted") keeps series.csv, summary.json and VTK up to the last
accepted step, and ``checkpoint.npz``: every vector and loop variable the next step needs
(written every ``checkpoint_every`` accepted steps, at the end and on interruption).
``run(..., resume=True)`` (``ngsgel run SCENE --resume DIR``) continues from it with the same
step sequence as an uninterrupted run. Options of runs started deep inside a scene:
:func:`run_options`.
"""
from contextlib import contextmanager
import csv
import json
import math
import os
import signal
import sys
import threading
import time as _time

import numpy as np

import ngsolve as ng

from .equilibrium import solve_equilibrium
from .fem import GelProblem, NewtonFailure
from ._blas import blas_threads
from .stepper import Stepper, TimeStepError


class SimulationError(RuntimeError):
    """A run that stopped; its outputs up to the last accepted step are on disk."""


class SimulationInterrupted(SimulationError):
    """A run stopped by a signal or ``max_steps``; ``checkpoint.npz`` lets it resume.
    ``signum``: the signal (None for max_steps)."""

    def __init__(self, message, signum=None):
        super().__init__(message)
        self.signum = signum


CHECKPOINT = "checkpoint.npz"
CHECKPOINT_VERSION = 1
_RUN_OPTIONS = {"checkpoint_every": 25, "checkpoint_seconds": 30.0, "resume": False,
                "max_steps": None, "max_wall": None, "handle_signals": True}


@contextmanager
def run_options(**options):
    """Defaults of every ``Simulation.run`` inside the block (runs that a scene starts):
    checkpoint_every (accepted steps, 0: only at the end and on interruption),
    checkpoint_seconds (also after this much wall time), resume (continue from
    ``out/checkpoint.npz``; "if-present": only runs that have one, the others start afresh,
    e.g. the figure runs of a scene), max_steps (stop, as interrupted, after this many accepted steps
    in this session), max_wall (the same after this many seconds of wall time),
    handle_signals (SIGINT/SIGTERM stop after the current step)."""
    unknown = set(options) - set(_RUN_OPTIONS)
    if unknown:
        raise ValueError(f"unknown run options {sorted(unknown)}; they are {sorted(_RUN_OPTIONS)}")
    saved = dict(_RUN_OPTIONS)
    _RUN_OPTIONS.update(options)
    try:
        yield
    finally:
        _RUN_OPTIONS.clear()
        _RUN_OPTIONS.update(saved)


class _StepperAdapter:
    """What ``Stepper`` needs from a ``GelProblem`` (the stepper knows nothing of gels)."""

    def __init__(self, sim):
        self.sim, self.p = sim, sim.problem
        self.x, self.x_old, self.x_older = self.p.gf.vec, self.p.gf_old.vec, self.p.gf_older.vec
        self.n_blocks = 1 + self.p.n_mu
        self.continuation_steps = 0
        self.diagnostics = None
        self._mu_from = self._mu_target = list(sim.bath_mu_after(-1.0))

    def block_norms(self, vec):
        return self.p.block_norms(vec)

    def solve(self, dt, order, omega):
        """Newton for the step; if it fails across a bath jump, continuation: reach the new
        boundary values in 2, 4, … 16 sub-solves at the same Δt (the discrete step is the
        same, only Newton's path changes)."""
        p = self.p
        p.set_step(dt, order, omega)
        start = p.gf.vec.CreateVector()
        start.data = p.gf.vec
        try:
            return p.newton()
        except NewtonFailure:
            if self._mu_target == self._mu_from:
                raise
        lo, hi = self._mu_from, self._mu_target
        its_total, err = 0, None
        for n in (2, 4, 8, 16):
            p.gf.vec.data = start
            try:
                for s in [(i + 1) / n for i in range(n)]:
                    p.set_bath([a + s * (b - a) for a, b in zip(lo, hi)])
                    its_total += p.newton()
                self.continuation_steps += n
                return its_total
            except NewtonFailure as e:
                err = e
        p.set_bath(hi)
        raise NewtonFailure(f"{err} (also with continuation of the bath values in up to 16 "
                            "sub-solves)")

    def energy(self):
        """Grand potential of the current iterate with the bath of the step (a Lyapunov
        functional while the bath is constant)."""
        self.diagnostics = self.p.diagnostics(self._mu_target)   # reused by the row
        return self.diagnostics["grand_potential"]

    def set_boundary(self, t):
        """Bath values of the step ending at t (``_mu_from``: those of the last accepted state)."""
        self.p.keep_fixed(self.x_old)
        self._mu_target = list(self.sim.bath_mu_after(self.sim._t_last_jump_before(t)))
        self.p.set_bath(self._mu_target)


class Simulation:
    """Transient swelling of a gel body.

    mesh, model, kinematics, bcs: as for ``GelProblem``; protocol: ``ngsgel.Protocol``.
    probes: name -> callable(sim) -> float, evaluated after every accepted step.
    kinematics_kw: extra arguments of the homogeneous equilibrium (e.g. ``lambda_f``).
    energy_rtol: a BDF2 step that raises the grand potential by more than this fraction of
    |G| is redone with backward Euler (``ngsgel.stepper``); None switches the check off.
    jacobian: "fresh" (Newton: assemble and factorise at every iteration) or "reuse" (chord
    iterations on the step's first factorisation while they contract by 4x or more; one
    factorisation per step where the factorisation dominates, as in 3D).
    """

    def __init__(self, mesh, model, kinematics, bcs, protocol, *, probes=None, out=None,
                 vtk=False, vtk_deformed=True, vtk_subdivision=1, mobility="implicit",
                 inverse="umfpack", rtol=1e-3, atol_u=1e-5, atol_mu=1e-4, dt0=1e-8,
                 dt_min=1e-14, dt_max=math.inf, growth=4.0, fixed_dt=None, quiet=True,
                 newton_tol=1e-9, kinematics_kw=None, equilibrium=None, name="run",
                 intorder=None, max_order=2, energy_rtol=1e-12, jacobian="fresh"):
        from .kinematics import make_kinematics
        self.name = name
        self.model, self.protocol = model, protocol
        kin = make_kinematics(kinematics, **(kinematics_kw or {}))
        self.problem = GelProblem(mesh, model, kin, bcs, mobility=mobility, inverse=inverse,
                                  newton_tol=newton_tol, intorder=intorder, jacobian=jacobian)
        self.mesh = mesh
        self.baths = {id(b): model.bath_state(b) for b in protocol.baths()}   # validates all
        # initial homogeneous state; ``equilibrium`` may name other kinematics than the FEM's
        # (e.g. a 3D column between walls held at the laterally confined state)
        self.eq0 = solve_equilibrium(model, self.baths[id(protocol.initial)],
                                     make_kinematics(equilibrium) if equilibrium else kin)
        self.problem.set_homogeneous(self.eq0)
        self.probes = dict(probes or {})
        self.out = out
        self.vtk_on, self.vtk_deformed, self.vtk_subdivision = vtk, vtk_deformed, vtk_subdivision
        self.quiet = quiet
        self._adapter = _StepperAdapter(self)
        self.stepper = Stepper(self._adapter, rtol=rtol, atol=(atol_u, atol_mu), dt0=dt0,
                               dt_min=dt_min, dt_max=dt_max, growth=growth, fixed_dt=fixed_dt,
                               failures=(NewtonFailure,), max_order=max_order,
                               energy_rtol=energy_rtol)
        self.rows, self.columns = [], []
        self.t = 0.0
        self._cum_inflow = [0.0] * self.problem.n_mu
        self._cum_inflow_prev = [0.0] * self.problem.n_mu
        self._B0 = None
        self._csv = None
        self._vtk = None
        self._vtk_deformation = None     # u on top of the mesh's own deformation (if any)
        self.equilibrium_defect = self.check_initial_equilibrium()

    # --------------------------------------------------------------------------------
    def bath_mu_after(self, t):
        return self.baths[id(self.protocol.bath_after(t))].mu

    def _t_last_jump_before(self, t):
        """The bath acting on a step that ends at t is the one switched on before t."""
        last = -1.0
        for tj in self.protocol.jump_times:
            if tj < t * (1 - 1e-13) or (t == 0 and tj == 0):
                last = tj
        return last

    def check_initial_equilibrium(self):
        """One Newton update from the homogeneous state with the initial bath: it must vanish."""
        p = self.problem
        p.set_step(1.0)
        p.set_bath(self.bath_mu_after(-1.0))
        res = p.gf.vec.CreateVector()
        p.residual(p.gf.vec, res)
        inv = p.factorization(p.gf.vec)
        du = res.CreateVector()
        with blas_threads(p.blas_threads):
            du.data = inv * res
        p.gf_du.vec.data = du
        defect = max(p._block_max(p.gf_du, k) for k in range(1 + p.n_mu))
        if not defect < 1e-8:
            raise ValueError(
                f"the initial homogeneous equilibrium is not a discrete equilibrium (Newton update "
                f"{defect:.3g}): a displacement condition conflicts with free swelling (fixed "
                "faces must lie on coordinate planes through the origin)")
        return defect

    # --------------------------------------------------------------------------------
    def standard_values(self, diagnostics=None):
        """Volume, amounts, cumulative inflows and grand potential of the current state
        (``diagnostics``: ``GelProblem.diagnostics`` of it, if the stepper has just computed them)."""
        d = diagnostics or self.problem.diagnostics(
            self.bath_mu_after(self._t_last_jump_before(self.t)))
        vals = {"volume": d["volume"]}
        names = ["solvent"] + list(self.model.names)
        for n, A in zip(names, d["amounts"]):
            vals[f"amount_{n}"] = A
        # what the bath supplied: the flux rows at the permeable dofs plus the change of the
        # amount carried by their hat functions (together: the reaction of the mass equations)
        B = d["boundary_amounts"]
        if self._B0 is None:
            self._B0 = B
        for n, q, b, b0 in zip(names, self._cum_inflow, B, self._B0):
            vals[f"inflow_{n}"] = q + b - b0
        vals["grand_potential"] = d["grand_potential"]
        return vals

    def _record(self, t, info):
        self.t = t
        row = {"t": t, "dt": info.get("dt", 0.0), "newton": info.get("newton", 0)}
        fresh = self._adapter.diagnostics if info.get("energy") is not None else None
        self.standard_values_cache = self.standard_values(fresh)   # probes may use them
        row.update(self.standard_values_cache)
        for name, fn in self.probes.items():
            row[name] = float(fn(self))
        self.rows.append(row)
        if not self.columns:
            self.columns = list(row)
            self._open_csv()
        elif self._csv:
            self._write_row(row)
            self._csv_file.flush()

    def _open_csv(self):
        """(Re)write series.csv: the header and every row so far (a resumed run rewrites
        the rows of its checkpoint, dropping any written after it)."""
        if not self.out:
            return
        os.makedirs(self.out, exist_ok=True)
        self._csv_file = open(os.path.join(self.out, "series.csv"), "w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(self.columns)
        for row in self.rows:
            self._write_row(row)
        self._csv_file.flush()

    def _write_row(self, row):
        self._csv.writerow([f"{row[c]:.12g}" if isinstance(row[c], float) else row[c]
                            for c in self.columns])

    def _on_accept(self, t, info):
        self._adapter._mu_from = self._adapter._mu_target
        # cumulative inflow: rate at the new state times dt (backward Euler)
        # cumulative inflow Q obeys the scheme's own recursion, so that amount(t) − amount(0)
        # equals Q(t) exactly when every step converged
        rates = self.problem.boundary_inflow()
        c_old, c_older, beta_dt = info["coefficients"]
        new = [c_old * q + c_older * q1 + beta_dt * r
               for q, q1, r in zip(self._cum_inflow, self._cum_inflow_prev, rates)]
        self._cum_inflow_prev, self._cum_inflow = self._cum_inflow, new
        self._record(t, info)
        if any(abs(t - to) <= 1e-12 * max(1, to) for to in self._t_out):
            if self._vtk_active:
                self.write_vtk(t)
            if self._on_output is not None:
                self._on_output(self, t)
        if self._stop_when is not None and self._stop_when(self):
            if self._vtk_active:
                self.write_vtk(t)
            return True
        return False

    def _progress(self, t, t_end, dt, its):
        if not self.quiet:
            print(f"\r{self.name}: t = {t:.4g} / {t_end:.4g}  dt = {dt:.2e}  newton = {its}   ",
                  end="", file=sys.stderr, flush=True)

    # --------------------------------------------------------------------------------
    def vtk_fields(self):
        p = self.problem
        st = p.state_cf(p.gf)
        names = ["solvent"] + list(self.model.names)
        coefs = [st["u"], st["J"], st["phi"], st["Pi"]]
        labels = ["u", "J", "phi", "Pi"]
        for n, m, C, c in zip(names, st["mu"], st["C"], st["c"]):
            coefs += [m, C, c]
            labels += [f"mu_{n}", f"C_{n}", f"c_{n}"]
        return coefs, labels

    def write_vtk(self, t):
        if self.mesh.dim == 1:
            return
        if self._vtk is None:
            coefs, labels = self.vtk_fields()
            os.makedirs(os.path.join(self.out, "vtk"), exist_ok=True)
            # a resumed run writes its own numbered series; vtk/NAME.pvd lists both
            base = self.name + (f"_resume{self._resumes}" if self._resumes else "")
            self._vtk = ng.VTKOutput(self.mesh, coefs=coefs, names=labels,
                                     filename=os.path.join(self.out, "vtk", base),
                                     subdivision=self.vtk_subdivision)
            self._vtk_base, self._vtk_count = base, 0
        # a curved mesh may carry its geometry as a deformation (geometries.revolve_section):
        # the deformed output adds the displacement to it, and the geometry is restored
        base = self.mesh.deformation
        if self.vtk_deformed:
            self.mesh.SetDeformation(self._deformed(base))
        try:
            self._vtk.Do(time=t)
            f = self._vtk_base + (f"_step{self._vtk_count:05d}" if self._vtk_count else "")
            self._vtk_count += 1
            self._vtk_entries.append((t, f + ".vtu"))
            if self._resumes:
                self._write_pvd()
        finally:
            if self.vtk_deformed:
                if base is None:
                    self.mesh.UnsetDeformation()
                else:
                    self.mesh.SetDeformation(base)

    def _deformed(self, base):
        """The displacement as a mesh deformation, on top of the mesh's own (``base``)."""
        u = self.problem.gf.components[0]
        if base is None:
            return u
        if self._vtk_deformation is None:
            if base.space.ndof != u.space.ndof:
                raise ValueError("the mesh's deformation and the displacement live in different "
                                 f"spaces ({base.space.ndof} and {u.space.ndof} dofs)")
            self._vtk_deformation = ng.GridFunction(base.space)
        self._vtk_deformation.vec.data = base.vec + u.vec
        return self._vtk_deformation

    def _write_pvd(self):
        """vtk/NAME.pvd over every VTK file of the run, the sessions before a resume too."""
        lines = [f'<DataSet timestep="{t:.17g}" file="{f}"/>' for t, f in self._vtk_entries]
        with open(os.path.join(self.out, "vtk", self.name + ".pvd"), "w") as fh:
            fh.write('<?xml version="1.0"?>\n<VTKFile type ="Collection" version="1.0" '
                     'byte_order="LittleEndian">\n<Collection>\n' + "\n".join(lines) +
                     "\n</Collection>\n</VTKFile>\n")

    # --------------------------------------------------------------------------------
    def run(self, t_end, t_out=(), stop_when=None, on_output=None, *, resume=None,
            checkpoint_every=None, max_steps=None, handle_signals=None):
        """Integrate to ``t_end`` (dimensionless); VTK at ``t_out`` (and t = 0, t_end).

        ``stop_when(sim) -> bool`` is asked after every accepted step (e.g. "equilibrium
        reached"); the run ends there with status 'finished'. ``on_output(sim, t)`` is called
        at t = 0 and at every output time (snapshots for figures).

        ``resume``: continue from ``out/checkpoint.npz`` (the run must be built with the same
        settings); ``checkpoint_every``, ``max_steps``, ``handle_signals``: see
        :func:`run_options` (their defaults). A signal or max_steps raises
        :class:`SimulationInterrupted`, a solver failure :class:`SimulationError`; both
        after writing the outputs and the checkpoint."""
        opt = dict(_RUN_OPTIONS)
        if not (resume or opt["resume"]):
            self.stepper.check_span(0.0, t_end)     # before any output is written
        for k, v in (("resume", resume), ("checkpoint_every", checkpoint_every),
                     ("max_steps", max_steps), ("handle_signals", handle_signals)):
            if v is not None:
                opt[k] = v
        self._ckpt_every, self._ckpt_seconds = int(opt["checkpoint_every"] or 0), \
            opt["checkpoint_seconds"]
        self._max_steps, self._max_wall = opt["max_steps"], opt["max_wall"]
        self._stop_when, self._on_output = stop_when, on_output
        self._t_out = sorted(set(float(t) for t in t_out) | {float(t_end)})
        self._t_end = float(t_end)
        self._signal, self._session_steps = None, 0
        self._stop_reason = None
        finished_before = False
        if opt["resume"] == "if-present":    # run_options of a resumed scene: runs without
            opt["resume"] = bool(self.out) and os.path.exists(   # a checkpoint start afresh
                os.path.join(self.out, CHECKPOINT))
        self._vtk, self._vtk_entries, self._resumes = None, [], 0
        self._vtk_active = bool(self.vtk_on and self.out and self.mesh.dim > 1)
        if opt["resume"]:
            finished_before = self.load_checkpoint()
            self._open_csv()
        else:
            if self._vtk_active:
                self.write_vtk(0.0)
            self._record(0.0, {})
            if on_output is not None:
                on_output(self, 0.0)
        wall0 = self._ckpt_wall = self._wall0 = _time.perf_counter()
        status, message, failure = "finished", "", None
        handlers = self._install_signals() if opt["handle_signals"] else {}
        try:
            if not finished_before:
                self.stepper.run(t_end, jumps=self.protocol.jump_times, outputs=self._t_out,
                                 on_accept=self._on_accept, progress=self._progress,
                                 after_accept=self._after_accept, resume=bool(opt["resume"]))
            if self._stop_reason:
                status, message = "interrupted", self._stop_reason
        except TimeStepError as err:
            status, message, failure = "failed", str(err), err
        except KeyboardInterrupt as err:      # a second signal: stop at once
            status, message, failure = "interrupted", "interrupted during a step", err
        except BaseException as err:
            status, message, failure = "failed", f"{type(err).__name__}: {err}", err
            raise
        finally:
            for sig, h in handlers.items():
                signal.signal(sig, h)
            if not self.quiet:
                print(file=sys.stderr)
            self.wall = _time.perf_counter() - wall0
            if self._csv:
                self._csv_file.close()
                self._csv = None
            self.summary = self.make_summary(status, message)
            if self.out:
                self.write_checkpoint(finished=status == "finished")
                with open(os.path.join(self.out, "summary.json"), "w") as f:
                    json.dump(self.summary, f, indent=2, default=float)
        kept = f"; outputs kept in {self.out}" if self.out else ""
        where = f"{self.name} stopped at t = {self.t:.6g} (last accepted step{kept})"
        if status == "failed":
            raise SimulationError(f"{where}: {message}") from failure
        if status == "interrupted":
            hint = f"; resume with --resume {self.out}" if self.out else ""
            raise SimulationInterrupted(f"{where}: {message}{hint}",
                                        self._signal) from failure
        return self

    # --------------------------------------------------------------------------------
    def _install_signals(self):
        """SIGINT/SIGTERM set a flag: the run stops after the current step (a second one
        interrupts the step). Only in the main thread (Python's rule)."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        handlers = {}

        def handler(signum, frame):
            if self._signal is not None:
                raise KeyboardInterrupt
            self._signal = signum

        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, handler)
        return handlers

    def _after_accept(self, stepper):
        """After a complete step: periodic checkpoint; stop on a signal or max_steps."""
        self._session_steps += 1
        if self._signal is not None:
            self._stop_reason = f"interrupted by {signal.Signals(self._signal).name}"
        elif self._max_steps is not None and self._session_steps >= self._max_steps:
            self._stop_reason = f"stopped after {self._session_steps} steps (max_steps)"
        now = _time.perf_counter()
        if self._max_wall is not None and now - self._wall0 > self._max_wall:
            self._stop_reason = f"stopped at the wall-time cap of {self._max_wall:g} s (max_wall)"
        if self._stop_reason:
            return True
        if self.out and ((self._ckpt_every and stepper.stats.accepted % self._ckpt_every == 0)
                         or (self._ckpt_seconds and now - self._ckpt_wall > self._ckpt_seconds)):
            self.write_checkpoint()
            self._ckpt_wall = now
        return False

    def checkpoint_state(self):
        """Everything the next step needs, as plain data (see :meth:`write_checkpoint`)."""
        st = self.stepper.state_dict()
        vectors = st.pop("vectors")
        meta = {"version": CHECKPOINT_VERSION, "name": self.name, "ndof": self.problem.ndof,
                "t": self.t, "stepper": st, "columns": self.columns, "rows": self.rows,
                "cum_inflow": self._cum_inflow, "cum_inflow_prev": self._cum_inflow_prev,
                "B0": self._B0, "mu_from": self._adapter._mu_from,
                "mu_target": self._adapter._mu_target,
                "continuation_steps": self._adapter.continuation_steps,
                "vtk_entries": self._vtk_entries, "resumes": self._resumes}
        return meta, vectors

    def write_checkpoint(self, finished=False):
        """``out/checkpoint.npz``: the stepper's vectors (x, x_old, x_older, x_{n−2}, x_ref)
        and, as JSON (floats round-trip exactly), its loop state and statistics, the rows so
        far, the cumulative inflows and the bath values. Atomic (written aside, renamed).
        Skipped (the previous one stays) while a step is being stored."""
        if not self.out or not self.stepper.consistent():
            return False
        meta, vectors = self.checkpoint_state()
        meta["finished"] = bool(finished)
        path = os.path.join(self.out, CHECKPOINT)
        tmp = path + ".tmp.npz"
        np.savez(tmp, meta=np.array(json.dumps(meta)), **vectors)
        os.replace(tmp, path)
        return True

    def load_checkpoint(self, path=None):
        """Restore ``out/checkpoint.npz``; returns whether that run had finished."""
        path = path or os.path.join(self.out or ".", CHECKPOINT)
        if not os.path.exists(path):
            raise FileNotFoundError(f"no checkpoint to resume from: {path} does not exist")
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            vectors = {k: np.array(data[k]) for k in data.files if k != "meta"}
        if meta.get("version") != CHECKPOINT_VERSION or meta["ndof"] != self.problem.ndof:
            raise ValueError(f"checkpoint {path} does not fit this run (version "
                             f"{meta.get('version')}, {meta['ndof']} dofs, this run "
                             f"{self.problem.ndof}): resume with the settings it was made with")
        self.stepper.load_state(dict(meta["stepper"], vectors=vectors))
        p = self.problem
        self.t = meta["t"]
        self.columns, self.rows = meta["columns"], meta["rows"]
        self._cum_inflow, self._cum_inflow_prev = meta["cum_inflow"], meta["cum_inflow_prev"]
        self._B0 = meta["B0"]
        a = self._adapter
        a._mu_from, a._mu_target = meta["mu_from"], meta["mu_target"]
        a.continuation_steps = meta["continuation_steps"]
        # VTK files written after the checkpoint (a run killed hard) are left out of the .pvd
        self._vtk_entries = [tuple(e) for e in meta["vtk_entries"] if e[0] <= self.t]
        self._resumes = meta["resumes"] + 1
        p.set_bath(a._mu_target)
        # the state the last row was computed from: the accepted state x_old
        p.gf.vec.data = p.gf_old.vec
        self.standard_values_cache = {k: v for k, v in self.rows[-1].items()
                                      if k not in ("t", "dt", "newton")}
        return bool(meta.get("finished"))

    def series(self, name):
        import numpy as np
        return np.array([r[name] for r in self.rows])

    def make_summary(self, status, message=""):
        st = self.stepper.stats
        m = self.model
        return {
            "status": status, "message": message, "name": self.name,
            "t_reached": self.t,
            "kinematics": self.problem.kin.name, "mobility": self.problem.mobility,
            "cross_diffusion": m.cross_diffusion,
            "species": [{"name": s.name, "z": s.z, "D_m2_s": s.D} for s in m.species],
            "gel": {"N_Omega": m.N_Omega, "chi": m.chi, "C_f_mM": m.gel.C_f_mM, "z_f": m.z_f,
                    "D1_m2_s": m.gel.D1, "Omega_m3": m.gel.Omega, "T_K": m.gel.T},
            "L0_m": m.scales.L0, "time_scale_s": m.scales.time_scale_s,
            "mesh": {"dim": self.mesh.dim, "elements": self.mesh.ne, "vertices": self.mesh.nv},
            "ndof": self.problem.ndof,
            "steps_accepted": st.accepted, "steps_rejected_error": st.rejected_error,
            "steps_rejected_newton": st.rejected_newton, "newton_iterations": st.newton_iterations,
            "factorizations": self.problem.factorizations,
            "dt_min_used": st.dt_min_used if st.accepted else None,
            "dt_max_used": st.dt_max_used, "wall_s": getattr(self, "wall", None),
            "initial_equilibrium_defect": self.equilibrium_defect,
            "initial_J": self.eq0.J,
            "resumes": getattr(self, "_resumes", 0),
            "final": self.rows[-1] if self.rows else None,
        }
