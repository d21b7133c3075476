"""Adaptive BDF time stepping with local error control (docs/theory.md §9); it knows nothing
of gels.

The problem provides ``x`` (the unknown), ``x_old`` and ``x_older`` (states n and n−1,
NGSolve BaseVectors), ``n_blocks``, ``block_norms(vec)`` (a norm per block),
``solve(step)`` (a :class:`Step`; raises one of ``failures`` when it cannot converge),
``set_boundary(t)`` (Dirichlet data of the step that ends at t), and optionally
``energy()``: a Lyapunov functional of the state that must not increase while the boundary
data are constant (for a gradient flow, its free energy); None for a step whose boundary data
differ from the last state's (no comparison then); and optionally ``rescue(t)``: called when
failed solves stall at t (:data:`RESCUE_AFTER` in a row at negligible steps) or would end the
run (Δt below dt_min, too many rejections): True if it changed the problem so that they may
converge (e.g. a regularisation), or the step to retry with (a float: the time scale the
change acts on), else False; the failed step is then retried at its Δt, or at the step
returned where that is longer (the steps have shrunk far below it while they stalled: there a
solve may meet the round-off of a nearly singular matrix).

Scheme: backward Euler for the first two steps after a jump (the first carries the
instantaneous response to the new boundary data and must not be extrapolated), then
variable-step BDF2 (L-stable, one solve per step). Error estimate (Milne device): the
difference between the solution and the polynomial predictor through the last order+1
states, scaled by the ratio of the method's and the predictor's error constants; measured
blockwise as max-norm / (atol_k + rtol · max-norm(x − x_ref)), x_ref the state at the last jump.
Steps land exactly on event times (jumps, requested landings) and restart at ``dt0`` after a
jump.

BDF2 is not energy-stable: near equilibrium, with Δt far beyond the relaxation times, its
two-step recursion can overshoot and raise the energy slightly (benchmarks/transient_checks.md).
When the problem has ``energy()``, an accepted BDF2 step that raises it by more than
``energy_rtol`` · |energy| is redone with backward Euler at the same Δt (implicit Euler of a
gradient flow dissipates), counted in ``stats.energy_fallbacks``.
"""
from dataclasses import dataclass, field, asdict
import math

import numpy as np


#: failed solves in a row at negligible steps (a stall) after which the problem's ``rescue``
#: is asked for (the run stops after ``max_retries`` of them)
RESCUE_AFTER = 3


class TimeStepError(RuntimeError):
    """The integrator cannot continue (minimum step reached or too many rejections)."""


@dataclass
class StepStats:
    accepted: int = 0
    rejected_error: int = 0
    rejected_newton: int = 0
    newton_iterations: int = 0
    dt_min_used: float = math.inf
    dt_max_used: float = 0.0
    last_failure: str = ""
    energy_fallbacks: int = 0
    rescues: int = 0


def bdf_coefficients(order, dt, dt_prev):
    """(c_old, c_older, β Δt) of x_{n+1} − c_old x_n − c_older x_{n−1} = β Δt f(x_{n+1}):
    backward Euler (order 1) or variable-step BDF2 with ω = Δt/Δt_prev (order 2)."""
    if order == 1:
        return 1.0, 0.0, dt
    w = dt / dt_prev
    return (1 + w) ** 2 / (1 + 2 * w), -w * w / (1 + 2 * w), dt * (1 + w) / (1 + 2 * w)


@dataclass(frozen=True)
class Step:
    """One step as the problem sees it: its size, order, the BDF ``coefficients`` and the
    ``extrapolation`` weights (e_old, e_older) of x_n, x_{n−1} that keep the order of
    quantities taken at a known state (e.g. lagged coefficients): (1, 0) for backward
    Euler, (1 + ω, −ω) for BDF2."""
    dt: float
    order: int
    coefficients: tuple
    extrapolation: tuple = (1.0, 0.0)

    @classmethod
    def make(cls, order, dt, dt_prev):
        if order == 1:
            return cls(dt, 1, bdf_coefficients(1, dt, dt))
        w = dt / dt_prev
        return cls(dt, 2, bdf_coefficients(2, dt, dt_prev), (1 + w, -w))


@dataclass
class _Loop:
    """What the loop carries from one step to the next (a checkpoint's core)."""
    t: float
    dt: float
    hist: list = field(default_factory=list)   # the last (<= 3) step sizes since the last jump
    post_jump: bool = False
    t0: float = 0.0                            # where the run started


class Stepper:
    def __init__(self, problem, *, rtol=1e-3, atol=(1e-5, 1e-4), dt0=1e-8, dt_min=1e-14,
                 dt_max=math.inf, growth=4.0, max_retries=12, fixed_dt=None, failures=(),
                 safety=0.9, max_order=2, energy_rtol=1e-12):
        for name, v in (("rtol", rtol), ("dt0", dt0), ("dt_min", dt_min), ("growth", growth)):
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if growth <= 1:
            raise ValueError(f"growth must be > 1, got {growth!r}")
        if dt0 < dt_min:
            raise ValueError(f"dt0 = {dt0:g} is below dt_min = {dt_min:g}")
        if fixed_dt is not None and not (fixed_dt > 0 and math.isfinite(fixed_dt)):
            raise ValueError(f"fixed_dt must be > 0, got {fixed_dt!r}")
        if max_order not in (1, 2):
            raise ValueError(f"max_order must be 1 (backward Euler) or 2 (BDF2), got {max_order!r}")
        self.p = problem
        self.rtol, self.dt0, self.dt_min, self.dt_max = rtol, dt0, dt_min, dt_max
        nb = problem.n_blocks
        atol = tuple(atol)
        # atol per block, or (first block, every other block)
        self.atol = list(atol) if len(atol) == nb else [atol[0]] + [atol[-1]] * (nb - 1)
        self.growth, self.max_retries, self.fixed_dt = growth, max_retries, fixed_dt
        self.failures, self.safety, self.max_order = tuple(failures), safety, max_order
        # None: no energy check (the problem has no ``energy``, or the caller switched it off)
        self.energy_rtol = energy_rtol if hasattr(problem, "energy") else None
        self._energy = None      # energy of the last accepted state (None after a jump)
        self.stall_ratio, self._stalls = 1e-6, 0
        self.stats = StepStats()
        x = problem.x
        self._older2 = x.CreateVector()   # state n−2 (quadratic predictor)
        self._pred = x.CreateVector()
        self._ref = x.CreateVector()
        self._err = x.CreateVector()
        self._tmp = x.CreateVector()
        self.loop = _Loop(0.0, self.fixed_dt or dt0)
        self._in_accept = False

    # ---------------------------------------------------------------------- estimates
    def _predict(self, n_hist, h, h1, h2):
        """Polynomial extrapolation through the last n_hist states to t_n + h."""
        p = self.p
        if n_hist <= 1:
            self._pred.data = p.x_old
        elif n_hist == 2:
            self._pred.data = p.x_old + (h / h1) * (p.x_old - p.x_older)
        else:   # Lagrange through t_n, t_{n−1} = t_n − h1, t_{n−2} = t_n − h1 − h2
            a = h + h1
            b = h + h1 + h2
            l0 = a * b / (h1 * (h1 + h2))
            l1 = -h * b / (h1 * h2)
            l2 = h * a / ((h1 + h2) * h2)
            self._pred.data = l0 * p.x_old + l1 * p.x_older
            self._pred.data += l2 * self._older2

    @staticmethod
    def _error_factor(order, h, h1, h2, beta):
        """Share of (x − x_pred) that is the method's local error."""
        if order == 1:
            return h / (2 * h + h1)
        e_pred = h * (h + h1) * (h + h1 + h2)
        e_meth = beta * h * h * (h + h1)
        return e_meth / (e_pred + e_meth)

    def error_norm(self, factor):
        p = self.p
        self._err.data = factor * (p.x - self._pred)
        self._tmp.data = p.x - self._ref
        worst = 0.0
        for atol, size, err in zip(self.atol, p.block_norms(self._tmp), p.block_norms(self._err)):
            worst = max(worst, err / (atol + self.rtol * size))
        return worst

    # ---------------------------------------------------------------------- the loop
    def run(self, t_end, *, jumps=(), landings=(), on_accept=None, on_jump=None, t0=0.0,
            after_step=None, resume=False):
        """Integrate from t0 to t_end, landing on the ``jumps`` (boundary data change) and
        ``landings``. ``on_accept(t, info)`` after every accepted step (True stops the run),
        ``on_jump(t)`` when a jump time is reached, ``after_step()`` once the step is complete
        (next Δt chosen: the state a checkpoint needs; True stops). ``resume``: continue from
        the state of :meth:`load_state` (the same step sequence follows)."""
        if resume:
            t0 = self.loop.t0
        else:
            self.check_span(t0, t_end)
        t_from = self.loop.t if resume else t0
        events = sorted({float(e) for e in list(jumps) + list(landings) + [t_end]
                         if t_from < e <= t_end})
        jump_set = {float(j) for j in jumps}
        if not resume:
            self._start(t0, jump_set, on_jump)
        while self.loop.t < t_end * (1 - 1e-14):
            t_new, dt_try = self._propose(events)
            outcome = self._attempt(t_new, dt_try, jump_set, t0)
            if outcome is None:
                continue
            stop = self._accept(t_new, dt_try, outcome, on_accept)
            if stop:        # the caller has what it needs (e.g. equilibrium reached)
                self._in_accept = False
                break
            self._after_accept(t_new, dt_try, outcome, jump_set, on_jump)
            if after_step is not None and after_step() is True:
                break
        return self.stats

    def _start(self, t0, jump_set, on_jump):
        p = self.p
        self.loop = _Loop(t0, self.fixed_dt or self.dt0, [], t0 in jump_set, t0)
        p.x_older.data = p.x_old
        self._older2.data = p.x_old
        self._ref.data = p.x_old
        if self.loop.post_jump and on_jump:
            on_jump(t0)

    def _propose(self, events):
        """The next step's end and size: Δt, shortened to land on the next event without a
        sliver step before it."""
        t, dt = self.loop.t, self.loop.dt
        next_event = next(e for e in events if e > t * (1 + 1e-14))
        remaining = next_event - t
        dt_try = min(dt, self.dt_max)
        if remaining <= 1.05 * dt_try:
            dt_try = remaining
        elif remaining < 2 * dt_try:
            dt_try = 0.5 * remaining
        return (next_event if dt_try == remaining else t + dt_try), dt_try

    def _attempt(self, t_new, dt_try, jump_set, t0):
        """Predict, solve and estimate one step. Returns None when the step is rejected (Δt
        reduced), else (order, Newton iterations, error estimate, energy, h1)."""
        p, st, loop = self.p, self.stats, self.loop
        hist = loop.hist
        self._t_ref = self._last_jump(loop.t, jump_set, t0)
        # states usable for extrapolation (the state at a jump time is not: the first step
        # after it is discontinuous); BDF2 needs 3 of them for its error estimate
        n_states = max(1, min(3, len(hist) + (0 if loop.post_jump else 1)))
        order = max(1, min(self.max_order, n_states - 1))
        h1 = hist[-1] if hist else 0.0
        h2 = hist[-2] if len(hist) >= 2 else 0.0
        self._predict(n_states if self.fixed_dt is None else 1, dt_try, h1, h2)
        p.x.data = self._pred
        p.set_boundary(t_new)
        step = Step.make(order, dt_try, h1)
        try:
            its = self._solve(step, t_new, guess_is_pred=n_states > 1)
        except self.failures as err:
            self._reject_failed(loop.t, dt_try, err, self._t_ref)
            return None
        st.newton_iterations += its
        err_est = None
        usable = len(hist) + (0 if loop.post_jump else 1)   # predictor order = usable − 1
        if self.fixed_dt is None and usable - 1 >= order:
            beta = bdf_coefficients(order, dt_try, h1 or dt_try)[2] / dt_try
            err_est = self.error_norm(self._error_factor(order, dt_try, h1, h2, beta))
            if err_est > 1.0:
                st.rejected_error += 1
                loop.dt = dt_try * max(0.2, self.safety * err_est ** (-1.0 / (order + 1)))
                self._check_dt(loop.dt, loop.t, f"error estimate {err_est:.3g} > 1")
                return None
        energy = None
        if self.energy_rtol is not None:
            energy = p.energy()
            if order == 2 and self._energy is not None and energy is not None and \
                    energy > self._energy + self.energy_rtol * abs(self._energy):
                redone = self._backward_euler_redo(t_new, dt_try)
                if redone is None:
                    return None
                its += redone
                order, energy = 1, p.energy()
        return order, its, err_est, energy, h1

    def _reject_failed(self, t, dt_try, err, t_ref):
        st = self.stats
        st.rejected_newton += 1
        st.last_failure = f"t = {t:.6g}, dt = {dt_try:.3g}: {err}"
        if self.fixed_dt is not None:
            raise TimeStepError(f"fixed step dt = {dt_try:g} failed at t = {t:.6g}: {err}")
        self.loop.dt = dt_try / 4
        try:
            self._check_dt(self.loop.dt, t, err)
            self._check_stall(dt_try, t, t_ref, err)
            if st.rejected_newton > self.max_retries * (1 + st.accepted):
                raise TimeStepError(f"too many rejected steps ({st.rejected_newton}) by "
                                    f"t = {t:.6g}; last: {st.last_failure}")
        except TimeStepError:
            if not self._rescued(t, dt_try):
                raise

    def _rescued(self, t, dt_failed):
        """Ask the problem to ``rescue`` the steps that fail at t; True if it did (the stall
        count restarts, and the failed Δt is tried again, or the step the rescue returned
        where that is longer)."""
        rescue = getattr(self.p, "rescue", None)
        done = False if rescue is None else rescue(t)
        if done is None or done is False:
            return False
        self.stats.rescues += 1
        self._stalls = 0
        retry = 0.0 if done is True else float(done)
        self.loop.dt = max(dt_failed, retry) if math.isfinite(retry) else dt_failed
        return True

    def _backward_euler_redo(self, t_new, dt_try):
        """The BDF2 step raised the energy: backward Euler at the same Δt from the BDF2 state
        (Newton then needs a few iterations). Returns its iterations, or None (rejected)."""
        st = self.stats
        try:
            its = self._solve(Step.make(1, dt_try, dt_try), t_new, guess_is_pred=False)
        except self.failures as err:
            st.rejected_newton += 1
            st.last_failure = (f"t = {self.loop.t:.6g}, dt = {dt_try:.3g} (backward Euler "
                               f"after an energy rise): {err}")
            self.loop.dt = dt_try / 4
            self._check_dt(self.loop.dt, self.loop.t, err)
            return None
        st.newton_iterations += its
        st.energy_fallbacks += 1
        return its

    def _accept(self, t_new, dt_try, outcome, on_accept):
        """Shift the states, count the step and tell the caller; True: stop here."""
        p, st, loop = self.p, self.stats, self.loop
        order, its, err_est, energy, h1 = outcome
        if dt_try >= self.stall_ratio * (t_new - self._t_ref):
            self._stalls = 0          # a step that counts: no stall
        self._in_accept = True
        coeffs = bdf_coefficients(order, dt_try, h1 or dt_try)
        self._older2.data = p.x_older
        p.x_older.data = p.x_old
        p.x_old.data = p.x
        loop.t = t_new
        loop.hist.append(dt_try)
        del loop.hist[:-3]      # only the last three count (_attempt): memory and checkpoints
        st.accepted += 1
        st.dt_min_used = min(st.dt_min_used, dt_try)
        st.dt_max_used = max(st.dt_max_used, dt_try)
        if on_accept is None:
            return False
        return on_accept(t_new, {"dt": dt_try, "newton": its, "err": err_est, "order": order,
                                 "coefficients": coeffs, "energy": energy}) is True

    def _after_accept(self, t, dt_try, outcome, jump_set, on_jump):
        """The next Δt, and the restart at a jump."""
        order, _, err_est, energy, _ = outcome
        loop = self.loop
        if self.fixed_dt is not None:
            loop.dt = self.fixed_dt
        elif err_est is None:
            loop.dt = dt_try * 2
        else:
            loop.dt = dt_try * min(self.growth, max(0.2, self.safety * max(err_est, 1e-12)
                                                    ** (-1.0 / (order + 1))))
        self._energy = energy
        if any(abs(t - j) <= 1e-12 * max(1.0, abs(j)) for j in jump_set):
            self._energy = None       # new boundary data: a new energy
            if on_jump:
                on_jump(t)
            self._ref.data = self.p.x_old
            loop.hist, loop.post_jump = [], True
            loop.dt = self.fixed_dt or self.dt0
        self._in_accept = False

    def check_span(self, t0, t_end):
        """The run t0 → t_end must be possible with these steps (ValueError otherwise)."""
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > t0):
            raise ValueError(f"t_end must be a finite number > t0 = {t0:g}, got {t_end!r}")
        first = self.fixed_dt or self.dt0
        if first > t_end - t0:
            raise ValueError(f"the first step {'fixed_dt' if self.fixed_dt else 'dt0'} = "
                             f"{first:g} exceeds the run length t_end - t0 = {t_end - t0:g}")

    # ---------------------------------------------------------------------- checkpoints
    def consistent(self):
        """False while an accepted step is being stored (a checkpoint must wait)."""
        return not self._in_accept

    def _vectors(self):
        p = self.p
        return {"x": p.x, "x_old": p.x_old, "x_older": p.x_older, "older2": self._older2,
                "ref": self._ref}

    def state_dict(self):
        """The stepper's state as plain data: loop variables, statistics, the last energy and
        the vectors x, x_old, x_older, x_{n−2} (predictor), x_ref (error scale) as numpy copies."""
        loop = self.loop
        return {"t": loop.t, "dt": loop.dt, "hist": list(loop.hist),
                "post_jump": bool(loop.post_jump), "t0": loop.t0, "stats": asdict(self.stats),
                "energy": self._energy, "stalls": self._stalls,
                "vectors": {k: np.array(v.FV().NumPy(), copy=True)
                            for k, v in self._vectors().items()}}

    def load_state(self, state):
        """Restore :meth:`state_dict` (then ``run(..., resume=True)``)."""
        for k, v in self._vectors().items():
            a = state["vectors"][k]
            if len(a) != len(v):
                raise ValueError(f"checkpoint vector {k} has {len(a)} entries, the problem "
                                 f"{len(v)}: it belongs to another mesh or model")
            v.FV().NumPy()[:] = a
        self.stats = StepStats(**state["stats"])
        self._energy = state.get("energy")
        self._stalls = int(state.get("stalls", 0))
        self.loop = _Loop(float(state["t"]), float(state["dt"]),
                          [float(h) for h in state["hist"]], bool(state["post_jump"]),
                          float(state.get("t0", 0.0)))

    # ---------------------------------------------------------------------- helpers
    def _solve(self, step, t_new, guess_is_pred):
        p = self.p
        try:
            return p.solve(step)
        except self.failures:
            if not guess_is_pred:
                raise
            p.x.data = p.x_old          # the extrapolated guess may be the problem
            p.set_boundary(t_new)
            return p.solve(step)

    @staticmethod
    def _last_jump(t, jump_set, t0):
        return max([j for j in jump_set if j <= t] + [t0])

    def _check_stall(self, dt_failed, t, t_ref, why):
        """Stop when solves keep failing at steps that are negligible against the time since
        the last jump (``stall_ratio`` of it): then tiny steps are accepted, the next longer one
        fails, and t never moves (the stress suite's coarse cylinder section after
        a 10× bath jump)."""
        if dt_failed < self.stall_ratio * (t - t_ref):
            self._stalls += 1
        else:
            self._stalls = 0
        # a rescue is asked for early: each failed solve costs up to maxit iterations
        if self._stalls > RESCUE_AFTER and self._rescued(t, dt_failed):
            return
        if self._stalls > self.max_retries:
            raise TimeStepError(
                f"no progress at t = {t:.6g}: {self._stalls} solves in a row failed with steps "
                f"below {self.stall_ratio:g} of the time since the last jump (last: dt = "
                f"{dt_failed:.3g}: {why}). No usable step converges from this state: try a "
                "finer mesh where the boundary data act, a smaller change of them, or a smaller "
                "dt0")

    def _check_dt(self, dt, t, why):
        if dt < self.dt_min:
            raise TimeStepError(f"time step fell below dt_min = {self.dt_min:g} at t = {t:.6g} "
                                f"({why}); try a smaller dt0, looser rtol or a finer mesh")
