"""A gel simulation: the forms, a Newton solver and the adaptive stepper, driven through a bath
protocol and watched by observers (docs/architecture.md).

Output folder (``out``): ``series.csv`` (one row per accepted step: t, dt, Newton iterations,
volume, amounts and cumulative inflow of each species, grand potential, the probes),
``summary.json``, ``checkpoint.npz`` (its rows in ``checkpoint.rows``) and, with ``vtk=True``,
``vtk/`` (.pvd + .vtu frames).
Rows are written as they are computed, so a run that fails keeps everything written up to
the last accepted step.

Failure behaviour: a run stopped by the solver (status "failed"), by SIGINT/SIGTERM or by
``max_steps``/``max_wall`` (status "interrupted") keeps its outputs up to the last accepted
step and ``checkpoint.npz``, the state of every part (stepper, solver counters, observers).
``run(..., control=RunControl(resume=True))`` (``ngsgel run SCENE --resume DIR``) continues
from it with the same step sequence and the same outputs as an uninterrupted run.

Faults (``ngsgel.files``): every file but series.csv is written whole and atomically, and
series.csv gets whole rows only, so a run killed at any moment (SIGKILL included) resumes to
the uninterrupted result; a write that fails (a full disk) stops the run as "failed" with the
file and the OS error, every row written before intact; a checkpoint that is truncated, of
another version or of another run (:meth:`Simulation.fingerprint`) is refused; a second run
into a folder that a live run writes is refused (:class:`ngsgel.files.FolderLock`).
"""
import contextlib
from dataclasses import asdict, dataclass
import json
import math
import os
import signal
import threading
import time as _time
import zipfile

import numpy as np
import ngsolve as ng

from ._cores import task_manager
from .distributed import Point, master_mask
from .equilibrium import solve_equilibrium
from .files import FolderLock, OutputError, atomic_file, fault
from .forms import GelForms
from .kinematics import make_kinematics
from .rows import Rows
from .solvers import NewtonSolver, NewtonFailure, factor, make_linear_solver
from .stepper import Stepper, TimeStepError
from . import observers as obs


class SimulationError(RuntimeError):
    """A run that stopped; its outputs up to the last accepted step are on disk.
    ``summary``: the run's summary at the stop (steps, Newton iterations, t reached, ...);
    ``stop``: what stopped it and where, without the advice how to resume."""
    summary = None
    stop = ""


class SimulationInterrupted(SimulationError):
    """A run stopped by a signal or ``max_steps``; ``checkpoint.npz`` lets it resume.
    ``signum``: the signal (None for max_steps)."""

    def __init__(self, message, signum=None):
        super().__init__(message)
        self.signum = signum


CHECKPOINT = "checkpoint.npz"
#: the checkpoint's rows, appended at each checkpoint (rows are not rewritten every time: a
#: run of N steps would write O(N²) bytes): raw little-endian float64 records, one value per
#: column; the checkpoint says how many are its own
CHECKPOINT_ROWS = "checkpoint.rows"
CHECKPOINT_VERSION = 3      # 3: the run's fingerprint, the rows in CHECKPOINT_ROWS
#: the relaxation time of the stabilising viscosity (:meth:`Simulation._stabilize`) as a
#: fraction of the time since the bath change, kept as t grows. Forced from the jump on the
#: cylinder's default mesh after a 10x jump (where no step stalls), 1e-2 moves the volume
#: history by 3.5e-4 at most, 1e-3 by 3.5e-5 (benchmarks/stabilization.md): below the
#: scenes' default rtol. A run that stalled goes on through a cascade of snaps (creases at
#: the bath corners), whose steps scale with τ: 1e-2 takes 1.7-1.9x fewer steps than 1e-3
#: (benchmarks/stress.md) and dissipates 1.4x the energy (the snaps' own, nearly
#: independent of τ)
STABILIZE_TIME = 1e-2


@dataclass(frozen=True)
class RunControl:
    """How runs behave beyond their physics, passed down to every run of a scene.

    resume: continue from ``out/checkpoint.npz`` where one exists (runs without one start
    afresh; a finished one is restored, not rerun). checkpoint_every: accepted steps between
    checkpoints (0: only at the end and on interruption); checkpoint_seconds: also after this
    much wall time. max_steps / max_wall: stop, as interrupted, after this many accepted
    steps / seconds in this session. handle_signals: SIGINT/SIGTERM stop after the current step.
    workers: processes for a job's companion runs (None: one per core; 1: in this process).
    stop_flag: a shared integer (``multiprocessing.Value``) that, once set to a signal number,
    stops the run as that signal would (runs in worker processes, ``ngsgel.parallel``).
    """
    resume: bool = False
    checkpoint_every: int = 25
    checkpoint_seconds: float = 30.0
    max_steps: int = None
    max_wall: float = None
    handle_signals: bool = True
    workers: int = None
    stop_flag: object = None


class _Transient:
    """The time-dependent problem the stepper sees (``ngsgel.stepper``): the gel's forms and
    Newton solver, with the bath of each step as Dirichlet data."""

    def __init__(self, forms, solver, bath_mu_at, initial_mu):
        self.forms, self.solver, self.bath_mu_at = forms, solver, bath_mu_at
        self.x, self.x_old, self.x_older = forms.gf.vec, forms.gf_old.vec, forms.gf_older.vec
        self.n_blocks = 1 + forms.n_mu
        self.continuation_steps = 0
        self.furthest = None       # (state, bath) furthest along a failed continuation
        self.unstable_modes = None  # negative stiffness modes found after a failure
        #: callable(t) -> True where the jump before t is now ramped (the step is retried)
        self.ramp_jump = None
        #: callable(t) -> True where the bath of t is inside a ramp
        self.in_ramp = None
        #: callable(t) -> η of the stabilising viscosity of the step ending at t (None: none)
        self.viscosity_at = None
        #: callable(t) -> True where failed solves at t engaged a stabilisation (the stepper's
        #: ``rescue``)
        self.rescue = None
        self.step_t = 0.0
        self.diagnostics = None
        self.mu_from = self.mu_target = list(initial_mu)

    def block_norms(self, vec):
        return self.forms.block_norms(vec)

    def newton(self):
        with task_manager(self.forms.newton_threads):
            return self.solver.solve(self.forms)

    def solve(self, step):
        """Newton for the step; if it fails across a bath jump, continuation: reach the new
        boundary values in 2, 4, … 16 sub-solves at the same Δt (the discrete step is the
        same, only Newton's path changes)."""
        f = self.forms
        f.set_step(step.coefficients, step.extrapolation)
        start = f.gf.vec.CreateVector()
        start.data = f.gf.vec
        self.furthest = None
        try:
            return self.newton()
        except NewtonFailure:
            # within a ramp the bath moves with t: a shorter step, not a continuation at this
            # one, changes it less. The continuation's 2 + 4 + 8 + 16 sub-solves after every
            # rejected step took 3989 factorisations for 119 steps of issue 23's sample 128,
            # which then reached its wall-time cap
            if self.mu_target == self.mu_from or (self.in_ramp is not None
                                                  and self.in_ramp(self.step_t)):
                raise
        try:
            return self._continuation(start)
        except NewtonFailure as err:
            if self.ramp_jump is None or not self.ramp_jump(self.step_t):
                raise
            raise NewtonFailure(f"{err}; the bath change is now spread over time "
                                "(the run's summary, bath_ramps)") from None

    def _continuation(self, start):
        """Reach the step's bath values from those of the last state in 2, 4, … 16 solves."""
        f = self.forms
        lo, hi = self.mu_from, self.mu_target
        its_total, err, reached = 0, None, 0.0     # reached: the furthest fraction solved
        for n in (2, 4, 8, 16):
            f.gf.vec.data = start
            try:
                for s in [(i + 1) / n for i in range(n)]:
                    bath = [a + s * (b - a) for a, b in zip(lo, hi)]
                    f.set_bath(bath)
                    its_total += self.newton()
                    if s > reached:         # kept for the diagnosis should all fail
                        reached, self.furthest = s, (f.gf.vec.CreateVector(), bath)
                        self.furthest[0].data = f.gf.vec
                self.continuation_steps += n
                self.furthest = None
                return its_total
            except NewtonFailure as e:
                err = e
        f.set_bath(hi)
        raise NewtonFailure(f"{err} (also with continuation of the bath values in up to 16 "
                            "sub-solves)")

    def stability_of_last_state(self):
        """Whether the state the failed steps started from (or the furthest that the
        continuation of the bath values reached) is mechanically stable
        (:meth:`ngsgel.forms.GelForms.stability`): (extra negative modes, where, as text, which
        state) or None where the check does not run."""
        f = self.forms
        state, bath = self.furthest or (self.x_old, self.mu_from)
        keep = f.gf.vec.CreateVector()
        keep.data = f.gf.vec
        try:
            f.set_bath(bath)
            f.gf.vec.data = state
            found = f.stability(f.gf.vec)
        except Exception:           # a diagnosis must never hide the failure
            found = None
        finally:
            f.gf.vec.data = keep
            f.set_bath(self.mu_target)
        which = ("the state at the bath values' continuation fraction it reached"
                 if self.furthest else "the last accepted state")
        return None if found is None else (found[0], found[1], which)

    def stability_note(self):
        """After the steps failed: :meth:`stability_of_last_state` as text for the error
        message."""
        found = self.stability_of_last_state()
        if found is None:
            return ""
        extra, text, where = found
        self.unstable_modes = extra
        if not extra:
            return f" The step's problem is stable at {where} (no negative stiffness mode)."
        return (f" MECHANICALLY UNSTABLE at {where}: the step's stiffness has {extra} "
                f"negative mode(s), {text}. A displacement mode lowers the gel's potential, "
                "e.g. a surface layer that swells or shrinks against the body it is bonded to "
                "creases or wrinkles, or the network passes a volume transition: a "
                "bifurcation the model (without surface energy or inertia) cannot follow, and a "
                "finer mesh only shortens the wavelength. A smaller change of the bath may "
                "stay below the critical strain.")

    def energy(self):
        """Grand potential of the current iterate with the bath of the step (a Lyapunov
        functional while the bath is constant); its diagnostics are reused by the row. None
        where the step's bath is not the last state's (a jump, or a step within a ramp,
        :meth:`Simulation.bath_changes`): two states under different baths do not compare."""
        if self.mu_target != self.mu_from:
            return None
        self.diagnostics = self.forms.diagnostics(self.mu_target)
        return self.diagnostics["grand_potential"]

    def set_boundary(self, t):
        """Bath values of the step ending at t (``mu_from``: those of the last accepted state)."""
        self.forms.keep_fixed(self.x_old)
        self.step_t = t
        self.mu_target = list(self.bath_mu_at(t))
        self.forms.set_bath(self.mu_target)
        if self.viscosity_at is not None:
            self.forms.set_viscosity(self.viscosity_at(t))


class Simulation:
    """Transient swelling of a gel body.

    mesh, model, kinematics, bcs: as for :class:`ngsgel.forms.GelForms`; protocol:
    ``ngsgel.Protocol``. probes: name -> callable(sim) -> float, evaluated after every
    accepted step (columns of series.csv). kinematics_kw: extra arguments of the kinematics
    (e.g. ``lambda_f``); equilibrium: other kinematics for the initial homogeneous state (a 3D
    column between walls held at the laterally confined state).
    vtk: write VTK frames (:class:`ngsgel.observers.VTKWriter`) at ``vtk_times`` ("auto":
    log-spaced in every bath segment; ``vtk_land``: the steps land on them). time_unit:
    (column name, converter) of the scene's time column, e.g. ("t_h", scales.time_to_h): a
    series column and the .pvd's time stamps; None: the dimensionless t.
    jacobian: "fresh" (Newton), "reuse" (chord iterations on the solve's first
    factorisation while they contract by 4x or more) or "keep" (reuse across steps,
    :class:`ngsgel.solvers.NewtonSolver`). energy_rtol: a BDF2 step that raises the
    grand potential by more than this fraction of |G| is redone with backward Euler (None: off).
    observers: further :class:`ngsgel.observers.Observer` (e.g. snapshots for figures).
    summary: write summary.json when a run ends (a scene that adds to it writes its own).
    compile: how the forms are compiled (:class:`ngsgel.forms.GelForms`: "auto", True, False,
    "real"; None: the environment's NGSGEL_COMPILE, else "auto").
    linear_solver: "direct" (NGSolve's ``inverse``, default), "krylov" (GMRES + BDDC of a
    block-diagonal fixed-stress approximation, :class:`ngsgel.solvers.KrylovSolver`: for meshes
    too large to factorise, and distributed runs), a solver instance, or None (the
    environment's NGSGEL_LINEAR_SOLVER, else "direct").
    ramp: spread a jump that no step can take over the diffusion time of the thinnest cell at
    the bath (:meth:`_ramp_jump`, summary ``bath_ramps``). stabilize: where failed steps would
    end the run, give the network a small viscosity for the rest of that bath segment
    (:meth:`_stabilize`, summary ``stabilizations``: when, its relaxation time, the stiffness
    modes of the state and the share of the energy it dissipated); False: stop there instead.
    """

    def __init__(self, mesh, model, kinematics, bcs, protocol, *, probes=None, out=None,
                 vtk=False, vtk_times="auto", vtk_land=False, vtk_order=2, time_unit=None,
                 mobility="implicit", inverse="umfpack", linear_solver=None, rtol=1e-3,
                 atol_u=1e-5, atol_mu=1e-4, dt0=1e-8, dt_min=1e-14, dt_max=math.inf,
                 growth=4.0, fixed_dt=None, quiet=True, newton_tol=1e-9, newton_maxit=25,
                 kinematics_kw=None, equilibrium=None, name="run", intorder=None, max_order=2,
                 energy_rtol=1e-12, jacobian="fresh", observers=(), summary=True,
                 compile=None, ramp=True, stabilize=True):
        self.name, self.out, self.quiet = name, out, quiet
        self.model, self.protocol, self.mesh = model, protocol, mesh
        kin = make_kinematics(kinematics, **(kinematics_kw or {}))
        self.forms = GelForms(mesh, model, kin, bcs, mobility=mobility, intorder=intorder,
                              compile=compile)
        self.newton = NewtonSolver(make_linear_solver(linear_solver, inverse), tol=newton_tol,
                                   maxit=newton_maxit, jacobian=jacobian)
        self._baths = [model.bath_state(b) for b in protocol.baths()]   # validates all
        self.eq0 = solve_equilibrium(model, self._baths[0],
                                     make_kinematics(equilibrium) if equilibrium else kin)
        self.forms.set_homogeneous(self.eq0)
        self.probes = {}
        if time_unit is not None:
            column, convert = time_unit
            self.probes[column] = lambda s: convert(s.t)
        self.time_unit = time_unit
        self.probes.update(probes or {})
        self.vtk = dict(times=vtk_times, land=vtk_land, order=vtk_order) if vtk else None
        self.summary_on = summary
        self._user_observers = list(observers)
        self.ramp, self.bath_ramps = bool(ramp), {}
        self._transient = _Transient(self.forms, self.newton, self.bath_mu_at, self._baths[0].mu)
        self._transient.ramp_jump = self._ramp_jump
        self._transient.in_ramp = self._in_ramp
        self.stabilize, self.stabilizations = bool(stabilize), []
        self._transient.rescue = self._stabilize
        self._transient.viscosity_at = self._viscosity_at
        self.stepper = Stepper(self._transient, rtol=rtol, atol=(atol_u, atol_mu), dt0=dt0,
                               dt_min=dt_min, dt_max=dt_max, growth=growth, fixed_dt=fixed_dt,
                               failures=(NewtonFailure,), max_order=max_order,
                               energy_rtol=energy_rtol)
        self.rows = Rows()
        self.t, self.t_end, self.stop_condition = 0.0, None, None
        self.values = {}
        self._inflow = {"cum": [0.0] * self.forms.n_mu, "prev": [0.0] * self.forms.n_mu,
                        "B0": None}
        self._totals = {"wall_s": 0.0, "cpu_s": 0.0, "segments": 0}
        self._fields = None
        self._points = {}
        self.summary = None
        self.observers = []
        self.equilibrium_defect = self.check_initial_equilibrium()

    # ------------------------------------------------------------------------ the state
    @property
    def u(self):
        """The displacement (GridFunction of the current state)."""
        return self.forms.gf.components[0]

    @property
    def fields(self):
        """CoefficientFunctions of the current state (``GelForms.state_cf``: u, mu, J, C, c,
        phi, Pi, ...), built once: evaluate them in probes, e.g. ``sim.fields["C"][1](mp)``."""
        if self._fields is None:
            self._fields = self.forms.state_cf()
        return self._fields

    def at(self, *coords):
        """The dry-body point ``coords`` (a :class:`ngsgel.distributed.Point`, found once):
        ``sim.at(1.0, 0.0)(sim.u)`` is u there, on every rank of a distributed mesh."""
        key = tuple(float(c) for c in coords)
        if key not in self._points:
            self._points[key] = Point(self.mesh, *key)
        return self._points[key]

    @property
    def dry_volume(self):
        """∫ w dV of the dry body (per radian for axisymmetry)."""
        return self.forms.integrate(1.0)

    def output_fields(self):
        """The fields of the VTK output: u, J, φ, Π and μ_k, C_k, c_k of every species."""
        st = self.fields
        names = ["solvent"] + list(self.model.names)
        out = {"u": st["u"], "J": st["J"], "phi": st["phi"], "Pi": st["Pi"]}
        for n, m, C, c in zip(names, st["mu"], st["C"], st["c"]):
            out.update({f"mu_{n}": m, f"C_{n}": C, f"c_{n}": c})
        for (n, *_), C in zip(self.model.tied, st["C_tied"] or ()):
            out[f"c_{n}"] = C / st["J"]
        for extra in ("alpha", "pH"):          # weak fixed groups and protons only
            if extra in st:
                out[extra] = st[extra]
        return out

    def bath_mu_at(self, t):
        """Bath potentials μ̄ acting at time t (:meth:`ngsgel.protocol.Protocol.segment_at`);
        within a ramp (:meth:`_ramp_jump`), those of the bath before, moved linearly in t."""
        k, s = self._ramp_fraction(t)
        mu = self._baths[k].mu
        if s is None:
            return mu
        before = self._baths[k - 1].mu
        return [a + s * (b - a) for a, b in zip(before, mu)]

    def _ramp_fraction(self, t):
        """(the bath segment of t, how far its ramp (:meth:`_ramp_jump`) has got at t, in
        [0, 1), or None outside a ramp)."""
        k = self.protocol.segment_at(t)
        ramp = self.bath_ramps.get(k)
        if ramp is None:
            return k, None
        s = (t - ramp["t"]) / ramp["duration"]
        return k, (max(s, 0.0) if s < 1.0 else None)

    def bath_changes(self):
        """Where the bath changes, [(start, end)] (L0²/D1): a jump as (t, t), a ramped one
        (:meth:`_ramp_jump`) over its ramp. Between them the grand potential must not rise."""
        changes = []
        for k, t in enumerate(self.protocol.jump_times, start=1):
            ramp = self.bath_ramps.get(k)
            changes.append((t, t + ramp["duration"]) if ramp else (t, t))
        return changes

    def _in_ramp(self, t):
        """Is the bath of the step ending at t inside a ramp (:meth:`_ramp_jump`)?"""
        return self._ramp_fraction(t)[1] is not None

    def _ramp_jump(self, t):
        """The jump before the step to t could not be taken even at tiny steps (the mesh
        cannot resolve the boundary layer it starts): spread it linearly over the solvent's
        diffusion time across the thinnest element at the bath (in L0²/D1), or the slowest
        species' if slower. Once per jump; False if already ramped or off (``ramp=False``)."""
        k = self.protocol.segment_at(t)
        if not self.ramp or k == 0 or k in self.bath_ramps:
            return False
        h = self.forms.boundary_layer_thickness()
        duration = h * h / min((1.0,) + tuple(self.model.d))
        self.bath_ramps[k] = {"t": float(self.protocol.jump_times[k - 1]),
                              "duration": float(duration), "h": float(h)}
        return True

    def _stabilize(self, t):
        """Failed steps would end the run at t (the stepper's ``rescue``): give the network a
        viscosity (:meth:`ngsgel.forms.GelForms.set_viscosity`) for the rest of this bath
        segment, once per segment. Its relaxation time τ is :data:`STABILIZE_TIME` of the time
        since the bath change (the transient's own time scale), at least 1e-3 of the diffusion
        time across the thinnest cell at the bath; η = τ NΩ (the network's shear modulus).
        Recorded in :attr:`stabilizations` (the summary's), with the stiffness modes of the
        state it starts from: none at a fold of the step (a snap-through), ≥ 1 at a
        bifurcation (creasing). Returns τ at t, the step the stalled one is retried with (the
        snap's time scale: the steps that stalled may be ~1e-12, where the viscous matrix
        η/(β Δt) K_v leaves Newton at the round-off of a nearly singular system, sample 137
        of benchmarks/stress.md); False when off (``stabilize=False``), already engaged in
        this segment, or on a distributed mesh."""
        step_t = self._transient.step_t
        k = self.protocol.segment_at(step_t)
        if not self.stabilize or self.forms.reduce.parallel or \
                any(rec["segment"] == k for rec in self.stabilizations):
            return False
        t_ref = self.protocol.jump_times[k - 1] if k > 0 else 0.0
        h = self.forms.boundary_layer_thickness()
        tau_min = 1e-3 * h * h / max((1.0,) + tuple(self.model.d))
        found = self._transient.stability_of_last_state()
        G = self.rows[-1].get("grand_potential") if len(self.rows) else None
        rec = {"t": float(t), "segment": int(k), "t_ref": float(t_ref),
               "tau_min": float(tau_min)}
        rec.update(tau=float(_stabilization_time(rec, t)),
                   negative_modes=None if found is None else int(found[0]),
                   dissipated=0.0, G_start=None if G is None else float(G), G_drop=0.0)
        self.stabilizations.append(rec)
        if not self.quiet:
            print(f"  t = {t:.6g}: steps stall; network viscosity with relaxation time "
                  f"{STABILIZE_TIME:g} of the time since the bath change from here to the "
                  "next one", flush=True)
        return rec["tau"]

    def _stabilization_at(self, t):
        """The record (:meth:`_stabilize`) acting on the step ending at t, or None."""
        k = self.protocol.segment_at(t)
        return next((rec for rec in self.stabilizations
                     if rec["segment"] == k and t > rec["t"]), None)

    def _viscosity_at(self, t):
        """η = NΩ τ of the stabilising viscosity for the step ending at t (0: none)."""
        rec = self._stabilization_at(t)
        return 0.0 if rec is None else _stabilization_time(rec, t) * self.model.N_Omega

    def _count_stabilization(self, t, dt):
        """The energy the viscosity dissipated in the step just accepted, and the fall of the
        grand potential since it was engaged (its share of that fall: the summary's)."""
        rec = self._stabilization_at(t)
        if rec is None:
            return
        rec["dissipated"] += dt * self.forms.viscous_power
        G = self.values.get("grand_potential")
        if G is not None and rec["G_start"] is not None:
            rec["G_drop"] = rec["G_start"] - float(G)

    @property
    def columns(self):
        """The names of the rows' values (series.csv's columns), once a row is recorded."""
        return self.rows.columns

    def series(self, name):
        """A column of the rows as a numpy array."""
        return self.rows.column(name)

    @property
    def stats(self):
        return self.stepper.stats

    @property
    def factorizations(self):
        return self.newton.factorizations

    def check_initial_equilibrium(self):
        """One Newton update from the homogeneous state with the initial bath: it must vanish."""
        f = self.forms
        f.set_step((1.0, 0.0, 1.0))
        f.set_bath(self._baths[0].mu)
        res, du = f.gf.vec.CreateVector(), f.gf.vec.CreateVector()
        f.residual(f.gf.vec, res, assemble_history=True)
        like = getattr(self.newton.linear, "like", None)   # not one of the run's factors
        check = like() if like else make_linear_solver("direct")
        factor(check, f.linearization(f.gf.vec), f)
        check.solve(res, du)
        defect = f.max_norm(du)
        if not defect < 1e-8:
            raise ValueError(
                f"the initial homogeneous equilibrium is not a discrete equilibrium (Newton update "
                f"{defect:.3g}): a displacement condition conflicts with free swelling (fixed "
                "faces must lie on coordinate planes through the origin)")
        return defect

    # ------------------------------------------------------------------------ records
    def standard_values(self, diagnostics=None):
        """Volume, amounts, cumulative inflows and grand potential of the current state
        (``diagnostics``: ``GelForms.diagnostics`` of it, if the stepper has just computed them)."""
        d = diagnostics or self.forms.diagnostics(self.bath_mu_at(self.t))
        vals = {"volume": d["volume"]}
        names = ["solvent"] + list(self.model.names)
        for n, A in zip(names, d["amounts"]):
            vals[f"amount_{n}"] = A
        # what the bath supplied: the flux rows at the permeable dofs plus the change of the
        # amount carried by their hat functions (together: the reaction of the mass equations)
        B = d["boundary_amounts"]
        if self._inflow["B0"] is None:
            self._inflow["B0"] = B
        for n, q, b, b0 in zip(names, self._inflow["cum"], B, self._inflow["B0"]):
            vals[f"inflow_{n}"] = q + b - b0
        vals["grand_potential"] = d["grand_potential"]
        if self.forms.kin.global_stretch:          # long bodies: the free axial stretch
            vals["lambda_z"] = self.forms.lambda_z()
            vals["axial_force"] = self.forms.axial_force()
        return vals

    def _record(self, t, info):
        self.t = t
        row = {"t": t, "dt": info.get("dt", 0.0), "newton": info.get("newton", 0)}
        fresh = self._transient.diagnostics if info.get("energy") is not None else None
        self.values = self.standard_values(fresh)        # probes may use them
        row.update(self.values)
        for name, fn in self.probes.items():
            row[name] = float(fn(self))
        self.rows.append(row)

    def _on_accept(self, t, info):
        self._transient.mu_from = self._transient.mu_target
        # the cumulative inflow Q obeys the scheme's own recursion, so that amount(t) −
        # amount(0) equals Q(t) exactly when every step converged
        rates = self.forms.boundary_inflow()
        c_old, c_older, beta_dt = info["coefficients"]
        inflow = self._inflow
        new = [c_old * q + c_older * q1 + beta_dt * r
               for q, q1, r in zip(inflow["cum"], inflow["prev"], rates)]
        inflow["prev"], inflow["cum"] = inflow["cum"], new
        self._record(t, info)
        if self.forms.viscosity:
            self._count_stabilization(t, info["dt"])
        for o in self.observers:
            o.accepted(self)
        return bool(self.stop_condition is not None and self.stop_condition(self))

    def progress(self):
        """(fraction done, text) toward what ends the run: the stop condition's own measure
        (its ``progress(sim)``), or the time toward t_end in the unit of the time column."""
        cond = self.stop_condition
        if cond is not None and hasattr(cond, "progress"):
            frac, text = cond.progress(self)
        else:
            frac, text = self.t / self.t_end, ""
        column, convert = self.time_unit or ("t", lambda t: t)
        now = f"{column} = {convert(self.t):.4g} of {convert(self.t_end):.4g}"
        return min(max(frac, 0.0), 1.0), (text + "; " if text else "") + now

    # ------------------------------------------------------------------------ running
    def observer(self, key):
        """The observer with this ``key`` (e.g. a scene's figure data), or None."""
        return next((o for o in self._user_observers if getattr(o, "key", None) == key), None)

    def add_observer(self, observer):
        """Watch the next runs with ``observer`` (see ``ngsgel.observers``)."""
        self._user_observers.append(observer)
        return observer

    def _make_observers(self, control):
        out = []
        if self.out:
            out.append(obs.SeriesWriter())
            if self.vtk is not None and self.mesh.dim > 1:     # (a distributed mesh is 2D/3D)
                out.append(obs.VTKWriter(**self.vtk, time=self.time_unit[1] if self.time_unit
                                         else None))
        out += self._user_observers
        if self.out:
            out.append(obs.Checkpointer(control.checkpoint_every, control.checkpoint_seconds))
            if self.summary_on:
                out.append(obs.SummaryWriter())
        if not self.quiet and self.forms.reduce.root:
            out.append(obs.Progress())
        keys = [o.key or type(o).__name__ for o in out]
        if len(set(keys)) != len(keys):
            raise ValueError(f"two observers share a key: {keys} (set .key to tell them apart)")
        return out

    def run(self, t_end, stop_when=None, *, land_at=(), control=None, **options):
        """Integrate to ``t_end`` (dimensionless), landing on ``land_at`` and on the times the
        observers ask for. ``stop_when(sim) -> bool`` is asked after every accepted step (e.g.
        "equilibrium reached"; its optional ``progress(sim) -> (fraction, text)`` feeds the
        progress line); the run then ends with status 'finished'.

        control: a :class:`RunControl` (``options`` override its fields, e.g. ``resume=True``,
        ``max_steps=3``). A signal or max_steps raises :class:`SimulationInterrupted`, a
        solver failure :class:`SimulationError`; both after writing the outputs and the
        checkpoint. A file that cannot be written (:class:`ngsgel.files.OutputError`) stops
        the run as failed. ``out`` is locked for the run (:class:`ngsgel.files.FolderLock`:
        another live run there is refused with :class:`ngsgel.files.FolderInUse`)."""
        control = _control(control, options)
        # rank 0 writes a distributed run's shared files, and locks its folder
        with FolderLock(self.out, enabled=self.forms.reduce.root):
            return self._run(t_end, stop_when, land_at, control)

    def _run(self, t_end, stop_when, land_at, control):
        self._fingerprint = json.loads(json.dumps(self.fingerprint()))   # (as stored)
        resume = control.resume and bool(self.out) and os.path.exists(
            os.path.join(self.out, CHECKPOINT))       # rank 0's (all ranks see the same)
        if not resume:
            self.stepper.check_span(0.0, t_end)     # before any output is written
            self._discard_checkpoint()      # an earlier run's: this one replaces its outputs
        self.t_end, self.stop_condition = float(t_end), stop_when
        self.observers = self._make_observers(control)
        finished_before = self._restore() if resume else False
        landings = set(float(t) for t in land_at)
        for o in self.observers:
            landings.update(float(t) for t in o.landings(self))
        if not resume:
            self._record(0.0, {})
        for o in self.observers:
            o.start(self, resumed=resume)
        status, message, failure, signum = self._loop(landings, control, resume,
                                                      finished_before)
        return self._finish(status, message, failure, signum)

    def _loop(self, landings, control, resume, finished_before):
        """Step to the end; (status, message, exception, signal)."""
        self._segment = {"wall": _time.perf_counter(), "cpu": _time.process_time(), "steps": 0}
        self._stop = {"signal": None, "reason": None}
        handlers = _install_signals(self._stop) if control.handle_signals else {}
        status, message, failure = "finished", "", None
        try:
            if not finished_before:
                self.stepper.run(self.t_end, jumps=self.protocol.jump_times,
                                 landings=sorted(landings), on_accept=self._on_accept,
                                 after_step=lambda: self._after_step(control),
                                 resume=resume)
            if self._stop["reason"]:
                status, message = "interrupted", self._stop["reason"]
        except TimeStepError as err:
            status, message, failure = "failed", str(err) + self._transient.stability_note(), err
        except OutputError as err:
            status, message, failure = "failed", str(err), err
        except KeyboardInterrupt as err:      # a second signal: stop at once
            status, message, failure = "interrupted", "interrupted during a step", err
        except BaseException as err:
            status, message, failure = "failed", f"{type(err).__name__}: {err}", err
            self._finish(status, message, failure, None, reraise=False)
            raise
        finally:
            for sig, h in handlers.items():
                signal.signal(sig, h)
        return status, message, failure, self._stop["signal"]

    def _after_step(self, control):
        """After a complete step: observers (checkpoints); stop on a signal or a cap."""
        seg = self._segment
        seg["steps"] += 1
        if self._stop["signal"] is None and control.stop_flag is not None and \
                control.stop_flag.value:
            self._stop["signal"] = control.stop_flag.value
        red = self.forms.reduce
        if red.parallel:        # every rank stops after the same step (a signal reaches
            # the ranks at different moments, wall time differs): the first signal, rank 0's clock
            signals = [s for s in red.allgather(self._stop["signal"]) if s is not None]
            self._stop["signal"] = signals[0] if signals else None
        wall_out = control.max_wall is not None and red.bcast(
            _time.perf_counter() - seg["wall"] > control.max_wall)
        if self._stop["signal"] is not None:
            self._stop["reason"] = f"interrupted by {signal.Signals(self._stop['signal']).name}"
        elif control.max_steps is not None and seg["steps"] >= control.max_steps:
            self._stop["reason"] = f"stopped after {seg['steps']} steps (max_steps)"
        elif wall_out:
            self._stop["reason"] = f"stopped at the wall-time cap of {control.max_wall:g} s (max_wall)"
        if self._stop["reason"]:
            return True
        for o in self.observers:
            o.step_done(self)
        return False

    def _finish(self, status, message, failure, signum, reraise=True):
        self.status = status
        self.summary = self.make_summary(status, message)
        for o in self.observers:
            try:
                o.finish(self, status)
            except OutputError as err:
                # the others still write theirs; the first error is the one reported (on a
                # full disk the later ones are its consequences)
                if status != "failed":
                    status, message, failure = "failed", str(err), err
                    self.status, self.summary = status, self.make_summary(status, message)
        if not reraise:
            return self
        kept = f"; outputs kept in {self.out}" if self.out else ""
        where = f"{self.name} stopped at t = {self.t:.6g} (last accepted step{kept})"
        if status == "failed":
            err = SimulationError(f"{where}: {message}")
        elif status == "interrupted":
            hint = f"; resume with --resume {self.out}" if self.out else ""
            err = SimulationInterrupted(f"{where}: {message}{hint}", signum)
        else:
            return self
        err.stop = f"{where}: {message}"
        err.unstable_modes = self._transient.unstable_modes
        err.summary = self.summary         # the run's numbers so far, for its caller's report
        raise err from failure

    # ------------------------------------------------------------------------ checkpoints
    def totals(self):
        """Wall and CPU seconds over every session of the run (resumed ones included)."""
        t = dict(self._totals)
        seg = getattr(self, "_segment", None)
        if seg is not None:
            t["wall_s"] += _time.perf_counter() - seg["wall"]
            t["cpu_s"] += _time.process_time() - seg["cpu"]
            t["segments"] += 1
        return t

    def checkpoint_state(self):
        """Every part's state as (JSON-able metadata, numpy arrays)."""
        st = self.stepper.state_dict()
        arrays = {f"vec_{k}": v for k, v in st.pop("vectors").items()}
        observer_states = {}
        for o in self.observers:
            observer_states[o.key or type(o).__name__] = _pack(o.state_dict(), arrays,
                                                                f"obs_{o.key}_")
        meta = {"version": CHECKPOINT_VERSION, "name": self.name, "ndof": self.forms.ndof,
                "fingerprint": self._fingerprint,
                "t": self.t, "stepper": st, "columns": self.columns,
                "int_columns": self.rows.ints, "rows": len(self.rows),
                "last_row": self.rows.array[-1].tolist(),
                "inflow": self._inflow, "mu_from": self._transient.mu_from,
                "mu_target": self._transient.mu_target,
                "continuation_steps": self._transient.continuation_steps,
                "bath_ramps": {str(k): v for k, v in self.bath_ramps.items()},
                "stabilizations": self.stabilizations,
                "factorizations": self.newton.linear.factorizations, "totals": self.totals(),
                "krylov_iterations": getattr(self.newton.linear, "iterations", 0),
                "mpi_ranks": self.forms.reduce.size,
                "observers": observer_states}
        return meta, arrays

    def write_checkpoint(self, finished=False):
        """``out/checkpoint.npz`` (JSON metadata, floats round-trip exactly, and the arrays),
        atomic; skipped (the previous one stays) while a step is being stored."""
        if not self.out or not self.stepper.consistent():
            return False
        red = self.forms.reduce
        if not (red.parallel or red.root):     # a serial mesh solved by every rank: rank 0's
            return False
        meta, arrays = self.checkpoint_state()
        meta["finished"] = bool(finished)
        if red.root:
            self._save_rows()           # before the checkpoint that counts them
        with atomic_file(self.checkpoint_path(), "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
        return True

    def _save_rows(self):
        """Append the rows not yet in ``out/checkpoint.rows``, after cutting it to the rows a
        checkpoint counts (a run killed after appending left more, or a part of one)."""
        path = os.path.join(self.out, CHECKPOINT_ROWS)
        saved = getattr(self, "_rows_saved", 0)
        start = saved * 8 * len(self.columns)
        try:
            with open(path, "ab") as f:
                f.truncate(start)
                f.write(np.ascontiguousarray(self.rows.array[saved:], "<f8").tobytes())
        except OSError as err:
            raise OutputError(path, err) from err
        fault(path, path, start)                # the testing hook (ngsgel.files)
        self._rows_saved = len(self.rows)

    def _discard_checkpoint(self):
        """Remove this rank's checkpoint (and rank 0 the rows) of an earlier run here."""
        red = self.forms.reduce
        self._rows_saved = 0
        if self.out and (red.parallel or red.root):
            for path in [self.checkpoint_path()] + ([os.path.join(self.out, CHECKPOINT_ROWS)]
                                                    if red.root else []):
                with contextlib.suppress(FileNotFoundError):
                    os.remove(path)

    def checkpoint_path(self, rank=None):
        """``out/checkpoint.npz``; on a distributed mesh rank r > 0 writes its own part,
        ``out/checkpoint.rank<r>.npz`` (each rank's local vectors)."""
        red = self.forms.reduce
        rank = red.rank if rank is None else rank
        name = CHECKPOINT if rank == 0 else f"checkpoint.rank{rank}.npz"
        return os.path.join(self.out, name)

    def _restore(self, path=None):
        """Restore ``out/checkpoint.npz`` (this rank's part) into every part; returns whether
        that run finished."""
        red = self.forms.reduce
        path = path or (self.checkpoint_path() if red.parallel else
                        os.path.join(self.out, CHECKPOINT))
        if not os.path.exists(path):
            raise ValueError(f"checkpoint {path} is missing: a distributed run resumes with "
                             f"the number of ranks it was started with ({CHECKPOINT} says)")
        meta, arrays = read_checkpoint(path)
        self._check_checkpoint(path, meta)
        if len(set(red.allgather((meta["t"], meta["stepper"]["stats"]["accepted"])))) > 1:
            raise ValueError(f"the ranks' checkpoints in {self.out} are of different steps (a "
                             "run killed while they were written): no consistent state to "
                             "resume from")
        vectors = {k[4:]: v for k, v in arrays.items() if k.startswith("vec_")}
        self.stepper.load_state(dict(meta["stepper"], vectors=vectors))
        self.t = meta["t"]
        self.rows = Rows(meta["columns"], meta["int_columns"],
                         _read_rows(os.path.join(self.out, CHECKPOINT_ROWS), path, meta))
        self._rows_saved = len(self.rows)
        self.values = {k: v for k, v in self.rows[-1].items() if k not in ("t", "dt", "newton")}
        self._inflow = meta["inflow"]
        tr = self._transient
        tr.mu_from, tr.mu_target = meta["mu_from"], meta["mu_target"]
        tr.continuation_steps = meta["continuation_steps"]
        self.bath_ramps = {int(k): v for k, v in meta.get("bath_ramps", {}).items()}
        self.stabilizations = [dict(rec) for rec in meta.get("stabilizations", [])]
        self.newton.linear.factorizations = meta["factorizations"]
        if hasattr(self.newton.linear, "iterations"):
            self.newton.linear.iterations = meta.get("krylov_iterations", 0)
        self._totals = meta["totals"]
        for o in self.observers:
            state = meta["observers"].get(o.key or type(o).__name__)
            if state is not None:
                o.load_state(_unpack(state, arrays))
        self.forms.set_bath(tr.mu_target)
        self.forms.gf.vec.data = self.forms.gf_old.vec   # the state of the last row
        return bool(meta.get("finished"))

    def _check_checkpoint(self, path, meta):
        """Refuse a checkpoint of another version, run or number of ranks, naming why."""
        def refuse(why, hint="resume with the settings it was made with, or start afresh "
                   "in another folder"):
            raise ValueError(f"checkpoint {path} {why}: {hint}")
        if meta.get("version") != CHECKPOINT_VERSION:
            refuse(f"is of version {meta.get('version')}, this ngsgel reads version "
                   f"{CHECKPOINT_VERSION}", "start the run afresh (without --resume)")
        ranks = meta.get("mpi_ranks", 1)
        if ranks != self.forms.reduce.size:
            refuse(f"was written by {ranks} MPI ranks, this run has {self.forms.reduce.size}",
                   f"resume with {ranks} ranks")
        diff = _difference(meta.get("fingerprint", {}), self._fingerprint) or \
            _difference({"ndof on this rank": meta["ndof"]},
                        {"ndof on this rank": self.forms.ndof})
        if diff:
            where, theirs, mine = diff
            refuse(f"is of another run: its {where} is {theirs!r}, this run's {mine!r}")

    def fingerprint(self):
        """What makes two runs the same run, so that a checkpoint resumes only its own: the
        name, the model's constants, the kinematics, the mobility, the mesh and dofs, the
        bath protocol (not the tolerances or t_end, which a resume may change)."""
        m, kin, red = self.model, self.forms.kin, self.forms.reduce
        return {"name": self.name,
                "model": {"gel": asdict(m.gel), "species": [asdict(s) for s in m.all_species],
                          "L0": m.scales.L0, "cross_diffusion": m.cross_diffusion,
                          "electroneutrality": m.electroneutrality,
                          "mobility_law": m.mobility_law},
                "kinematics": {"name": kin.name, **{k: v for k, v in vars(kin).items()
                                                    if isinstance(v, (bool, int, float, str))}},
                "mobility": self.forms.mobility,
                "mesh": {"dim": self.mesh.dim, "elements": red.sum(self.mesh.ne),
                         "vertices": self._vertices_global()},
                "ndof": self.forms.ndof_global,
                "baths": [list(b.mu) for b in self._baths],
                "jumps": [float(t) for t in self.protocol.jump_times]}

    # ------------------------------------------------------------------------ summary
    def _vertices_global(self):
        """Vertices of the whole mesh (a distributed mesh's shared vertices counted once)."""
        if not self.forms.reduce.parallel:
            return self.mesh.nv
        return self.forms.reduce.sum(int(master_mask(ng.H1(self.mesh, order=1)).sum()))

    def make_summary(self, status, message=""):
        st, m, tot = self.stepper.stats, self.model, self.totals()
        return {
            "status": status, "message": message, "name": self.name,
            "t_reached": self.t,
            "kinematics": self.forms.kin.name, "mobility": self.forms.mobility,
            "cross_diffusion": m.cross_diffusion,
            "species": [{"name": s.name, "z": s.z, "D_m2_s": s.D} for s in m.species],
            "gel": {"N_Omega": m.N_Omega, "chi": m.chi, "C_f_mM": m.gel.C_f_mM, "z_f": m.z_f,
                    "D1_m2_s": m.gel.D1, "Omega_m3": m.gel.Omega, "T_K": m.gel.T,
                    **({"ionizable_mM": m.gel.ionizable_mM, "pKa": m.gel.pKa}
                       if m.has_weak_groups else {})},
            **({"electroneutrality": "field"} if self.forms.has_phi else {}),
            "L0_m": m.scales.L0, "time_scale_s": m.scales.time_scale_s,
            "mesh": {"dim": self.mesh.dim, "elements": self.forms.reduce.sum(self.mesh.ne),
                     "vertices": self._vertices_global()},
            "ndof": self.forms.ndof_global, "mpi_ranks": self.forms.reduce.size,
            "steps_accepted": st.accepted, "steps_rejected_error": st.rejected_error,
            "steps_rejected_newton": st.rejected_newton, "newton_iterations": st.newton_iterations,
            "factorizations": self.newton.factorizations,
            "linear_solver": getattr(self.newton.linear, "name", type(self.newton.linear).__name__),
            "krylov_iterations": getattr(self.newton.linear, "iterations", None),
            # the residual and matrix: compiled at the points (ngsgel.pointwise) or NGSolve's
            "assembly": "ngsolve" if self.forms.pointwise_skipped else "pointwise",
            # why not at the points (e.g. a structure not compiled on this machine yet, or
            # whose compiled code predates this version: `--compile real` compiles it once)
            "assembly_skipped": self.forms.pointwise_skipped,
            "energy_fallbacks": st.energy_fallbacks,
            "continuation_steps": self._transient.continuation_steps,
            # jumps spread over time (t, duration in the run's time L0²/D1, h: thinnest element)
            "bath_ramps": [self.bath_ramps[k] for k in sorted(self.bath_ramps)],
            # network viscosity engaged where steps stalled (Simulation._stabilize)
            "stabilizations": [dict(rec) for rec in self.stabilizations],
            "dt_min_used": st.dt_min_used if st.accepted else None,
            "dt_max_used": st.dt_max_used, "wall_s": tot["wall_s"], "cpu_s": tot["cpu_s"],
            "resumes": max(tot["segments"] - 1, 0),
            "initial_equilibrium_defect": self.equilibrium_defect,
            "initial_J": self.eq0.J,
            "final": self.rows[-1] if self.rows else None,
        }


def _stabilization_time(rec, t):
    """τ of a stabilisation record at t: :data:`STABILIZE_TIME` (t − t_ref), at least
    ``tau_min``."""
    return max(STABILIZE_TIME * (t - rec["t_ref"]), rec["tau_min"])


def _difference(a, b, where=""):
    """(where, a's value, b's value) of the first difference between two JSON values (e.g.
    "model.gel.chi"), or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(b) + [k for k in a if k not in b]:
            d = _difference(a.get(k), b.get(k), f"{where}.{k}" if where else k)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            d = _difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    return None if a == b else (where, a, b)


def read_checkpoint(path):
    """(metadata, arrays) of a checkpoint file; a ValueError naming the file where it is
    truncated or not a checkpoint at all."""
    try:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: np.array(data[k]) for k in data.files if k != "meta"}
        if not isinstance(meta, dict) or "stepper" not in meta:
            raise ValueError("no run state in it")
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as err:
        raise ValueError(f"checkpoint {path} cannot be read ({type(err).__name__}: {err}): it "
                         "is truncated or not a checkpoint of ngsgel; start the run afresh "
                         "(without --resume)") from None
    return meta, arrays


def _read_rows(path, checkpoint, meta):
    """The rows a checkpoint counts, from its rows file (CHECKPOINT_ROWS); a ValueError
    naming both files where the file is short or is not the checkpoint's."""
    n, width = meta["rows"], len(meta["columns"])
    try:
        with open(path, "rb") as f:
            data = np.frombuffer(f.read(8 * n * width), "<f8")
    except OSError as err:
        raise ValueError(f"checkpoint {checkpoint}: its rows {path} cannot be read "
                         f"({err.strerror}): start the run afresh (without --resume)") from None
    if len(data) < n * width:
        raise ValueError(f"checkpoint {checkpoint} counts {n} rows, its rows file {path} holds "
                         f"{len(data) // width}: truncated or of another run; start the run "
                         "afresh (without --resume)")
    data = data.reshape(n, width)
    if not np.array_equal(data[-1], np.array(meta["last_row"], float), equal_nan=True):
        raise ValueError(f"the rows in {path} are not those of checkpoint {checkpoint} (row "
                         f"{n - 1} differs): start the run afresh (without --resume)")
    return data


def _control(control, options):
    control = control or RunControl()
    unknown = set(options) - set(RunControl.__dataclass_fields__)
    if unknown:
        raise ValueError(f"unknown run options {sorted(unknown)}; they are "
                         f"{sorted(RunControl.__dataclass_fields__)}")
    return RunControl(**{**control.__dict__, **{k: v for k, v in options.items()
                                                if v is not None}})


def _install_signals(flag):
    """SIGINT/SIGTERM set a flag: the run stops after the current step (a second one
    interrupts the step). Only in the main thread (Python's rule)."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(signum, frame):
        if flag["signal"] is not None:
            raise KeyboardInterrupt
        flag["signal"] = signum

    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def _pack(obj, arrays, prefix):
    """``obj`` with its numpy arrays moved into ``arrays`` (JSON keeps references)."""
    if isinstance(obj, np.ndarray):
        key = f"{prefix}{len(arrays)}"
        arrays[key] = obj
        return {"__array__": key}
    if isinstance(obj, dict):
        return {k: _pack(v, arrays, prefix) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_pack(v, arrays, prefix) for v in obj]
    return obj


def _unpack(obj, arrays):
    if isinstance(obj, dict):
        if set(obj) == {"__array__"}:
            return arrays[obj["__array__"]]
        return {k: _unpack(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_unpack(v, arrays) for v in obj]
    return obj
