"""Adaptive BDF time stepping with local error control (knows nothing of gels).

The problem object provides ``x`` (the unknown), ``x_old`` and ``x_older`` (states n and
n−1, NGSolve BaseVectors), ``n_blocks``, ``block_norm(vec, k)``,
``solve(dt, order, omega)`` (raises one of ``failures`` when it cannot converge) and
``set_boundary(t)`` (Dirichlet data of the step that ends at t).

Scheme: backward Euler for the first two steps after a jump (the first carries the
instantaneous response to the new boundary data and must not be extrapolated), then
variable-step BDF2 (L-stable, one solve per step). Error estimate (Milne device): the
difference between the solution and the polynomial predictor through the last order+1
states, scaled by the ratio of the method's and the predictor's error constants; measured
blockwise as max-norm / (atol_k + rtol · max-norm(x − x_ref)), x_ref the state at the last jump.
Steps land exactly on event times (jumps, outputs) and restart at ``dt0`` after a jump.
"""
from dataclasses import dataclass
import math
import time as _time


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
    wall: float = 0.0
    last_failure: str = ""


def bdf_coefficients(order, dt, dt_prev):
    """(c_old, c_older, β Δt) of x_{n+1} − c_old x_n − c_older x_{n−1} = β Δt f(x_{n+1})."""
    if order == 1:
        return 1.0, 0.0, dt
    w = dt / dt_prev
    return (1 + w) ** 2 / (1 + 2 * w), -w * w / (1 + 2 * w), dt * (1 + w) / (1 + 2 * w)


class Stepper:
    def __init__(self, problem, *, rtol=1e-3, atol=(1e-5, 1e-4), dt0=1e-8, dt_min=1e-14,
                 dt_max=math.inf, growth=4.0, max_retries=12, fixed_dt=None, failures=(),
                 safety=0.9, max_order=2):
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
        self.stats = StepStats()
        x = problem.x
        self._older2 = x.CreateVector()   # state n−2 (quadratic predictor)
        self._pred = x.CreateVector()
        self._ref = x.CreateVector()
        self._err = x.CreateVector()
        self._tmp = x.CreateVector()
        self._loop = (0.0, self.fixed_dt or dt0, [], False)
        self._in_accept = False

    # ----------------------------------------------------------------------------------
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
        for k in range(p.n_blocks):
            scale = self.atol[k] + self.rtol * p.block_norm(self._tmp, k)
            worst = max(worst, p.block_norm(self._err, k) / scale)
        return worst

    # ----------------------------------------------------------------------------------
    def run(self, t_end, *, jumps=(), outputs=(), on_accept=None, on_jump=None, t0=0.0,
            progress=None, after_accept=None, resume=False):
        """Integrate from t0 to t_end. ``on_accept(t, info)`` after every accepted step (it
        may return True to stop), ``on_jump(t)`` when a jump time is reached,
        ``after_accept(stepper)`` once the step is complete (next Δt chosen: the state a
        checkpoint needs; True stops). ``resume``: continue from the state of
        :meth:`load_state` instead of starting at t0 (the same step sequence follows)."""
        p, st = self.p, self.stats
        if resume:
            t, dt, hist, post_jump = self.loop_state()
            t0 = t
        else:
            t, dt = t0, self.fixed_dt or self.dt0
            hist = []            # accepted step sizes since the last jump (newest last)
        if not resume:
            self.check_span(t0, t_end)
        events = sorted({float(e) for e in list(jumps) + list(outputs) + [t_end]
                         if t0 < e <= t_end})
        jump_set = {float(j) for j in jumps}
        if not resume:
            post_jump = t0 in jump_set
            p.x_older.data = p.x_old
            self._older2.data = p.x_old
            self._ref.data = p.x_old
            if post_jump and on_jump:
                on_jump(t0)
        self._loop = (t, dt, list(hist), post_jump)
        start = _time.perf_counter()
        while t < t_end * (1 - 1e-14):
            next_event = next(e for e in events if e > t * (1 + 1e-14))
            remaining = next_event - t
            dt_try = min(dt, self.dt_max)
            if remaining <= 1.05 * dt_try:
                dt_try = remaining           # land on the event, no sliver step before it
            elif remaining < 2 * dt_try:
                dt_try = 0.5 * remaining
            t_new = next_event if dt_try == remaining else t + dt_try
            # states usable for extrapolation (the state at a jump time is not: the first
            # step after it is discontinuous); BDF2 needs 3 of them for its error estimate
            n_states = max(1, min(3, len(hist) + (0 if post_jump else 1)))
            order = max(1, min(self.max_order, n_states - 1))
            h1 = hist[-1] if hist else 0.0
            h2 = hist[-2] if len(hist) >= 2 else 0.0
            self._predict(n_states if self.fixed_dt is None else 1, dt_try, h1, h2)
            p.x.data = self._pred
            p.set_boundary(t_new)
            omega = dt_try / h1 if order == 2 else 1.0
            try:
                its = self._solve(dt_try, order, omega, t_new, guess_is_pred=n_states > 1)
            except self.failures as err:
                st.rejected_newton += 1
                st.last_failure = f"t = {t:.6g}, dt = {dt_try:.3g}: {err}"
                if self.fixed_dt is not None:
                    raise TimeStepError(f"fixed step dt = {dt_try:g} failed at t = {t:.6g}: {err}")
                dt = dt_try / 4
                self._check_dt(dt, t, err)
                if st.rejected_newton > self.max_retries * (1 + st.accepted):
                    raise TimeStepError(f"too many rejected steps ({st.rejected_newton}) by "
                                        f"t = {t:.6g}; last: {st.last_failure}")
                continue
            st.newton_iterations += its
            err_est = None
            usable = len(hist) + (0 if post_jump else 1)   # predictor order = usable − 1
            if self.fixed_dt is None and usable - 1 >= order:
                beta = bdf_coefficients(order, dt_try, h1 or dt_try)[2] / dt_try
                err_est = self.error_norm(self._error_factor(order, dt_try, h1, h2, beta))
                if err_est > 1.0:
                    st.rejected_error += 1
                    dt = dt_try * max(0.2, self.safety * err_est ** (-1.0 / (order + 1)))
                    self._check_dt(dt, t, f"error estimate {err_est:.3g} > 1")
                    continue
            # accept
            self._in_accept = True
            coeffs = bdf_coefficients(order, dt_try, h1 or dt_try)
            self._older2.data = p.x_older
            p.x_older.data = p.x_old
            p.x_old.data = p.x
            t = t_new
            hist.append(dt_try)
            st.accepted += 1
            st.dt_min_used = min(st.dt_min_used, dt_try)
            st.dt_max_used = max(st.dt_max_used, dt_try)
            stop = False
            if on_accept:
                stop = on_accept(t, {"dt": dt_try, "newton": its, "err": err_est,
                                     "order": order, "coefficients": coeffs}) is True
            if progress:
                progress(t, t_end, dt_try, its)
            if stop:            # the caller has what it needs (e.g. equilibrium reached)
                self._loop = (t, dt, list(hist), post_jump)
                self._in_accept = False
                break
            if self.fixed_dt is not None:
                dt = self.fixed_dt
            elif err_est is None:
                dt = dt_try * 2
            else:
                dt = dt_try * min(self.growth, max(0.2, self.safety * max(err_est, 1e-12)
                                                   ** (-1.0 / (order + 1))))
            if any(abs(t - j) <= 1e-12 * max(1.0, abs(j)) for j in jump_set):
                if on_jump:
                    on_jump(t)
                self._ref.data = p.x_old
                hist, post_jump = [], True
                dt = self.fixed_dt or self.dt0
            self._loop = (t, dt, list(hist), post_jump)
            self._in_accept = False
            if after_accept is not None and after_accept(self) is True:
                break
        st.wall += _time.perf_counter() - start
        return st

    def check_span(self, t0, t_end):
        """The run t0 → t_end must be possible with these steps (ValueError otherwise)."""
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > t0):
            raise ValueError(f"t_end must be a finite number > t0 = {t0:g}, got {t_end!r}")
        first = self.fixed_dt or self.dt0
        if first > t_end - t0:
            raise ValueError(f"the first step {'fixed_dt' if self.fixed_dt else 'dt0'} = "
                             f"{first:g} exceeds the run length t_end - t0 = {t_end - t0:g}")

    # ----------------------------------------------------------------------------------
    # checkpoint / resume: everything the loop carries from one step to the next
    def loop_state(self):
        """(t, dt, step sizes since the last jump, post_jump) after the last complete step."""
        return self._loop

    def consistent(self):
        """False while an accepted step is being stored (a checkpoint must wait)."""
        return not self._in_accept

    def state_dict(self):
        """The stepper's state as plain data: loop variables, statistics and the vectors
        x, x_old, x_older, x_{n−2} (predictor) and x_ref (error scale), as numpy copies."""
        import numpy as np
        from dataclasses import asdict
        t, dt, hist, post_jump = self._loop
        p = self.p
        vecs = {"x": p.x, "x_old": p.x_old, "x_older": p.x_older, "older2": self._older2,
                "ref": self._ref}
        return {"t": t, "dt": dt, "hist": list(hist), "post_jump": bool(post_jump),
                "stats": asdict(self.stats),
                "vectors": {k: np.array(v.FV().NumPy(), copy=True) for k, v in vecs.items()}}

    def load_state(self, state):
        """Restore :meth:`state_dict` (then ``run(..., resume=True)``)."""
        p = self.p
        vecs = {"x": p.x, "x_old": p.x_old, "x_older": p.x_older, "older2": self._older2,
                "ref": self._ref}
        for k, v in vecs.items():
            a = state["vectors"][k]
            if len(a) != len(v):
                raise ValueError(f"checkpoint vector {k} has {len(a)} entries, the problem "
                                 f"{len(v)}: it belongs to another mesh or model")
            v.FV().NumPy()[:] = a
        self.stats = StepStats(**state["stats"])
        self._loop = (float(state["t"]), float(state["dt"]), [float(h) for h in state["hist"]],
                      bool(state["post_jump"]))

    def _solve(self, dt, order, omega, t_new, guess_is_pred):
        p = self.p
        try:
            return p.solve(dt, order, omega)
        except self.failures:
            if not guess_is_pred:
                raise
            p.x.data = p.x_old          # the extrapolated guess may be the problem
            p.set_boundary(t_new)
            return p.solve(dt, order, omega)

    def _check_dt(self, dt, t, why):
        if dt < self.dt_min:
            raise TimeStepError(f"time step fell below dt_min = {self.dt_min:g} at t = {t:.6g} "
                                f"({why}); try a smaller dt0, looser rtol or a finer mesh")
