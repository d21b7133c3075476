"""Conditions that end a run before its t_end, with a measure of how near they are.

A stop condition is a callable ``cond(sim) -> bool`` asked after every accepted step; its
optional ``progress(sim) -> (fraction, text)`` is what the progress line shows, so that it
tells how far the run is from what actually ends it (an equilibrium test), not t / t_end.
"""
import math


def log_progress(distance, start, goal):
    """Fraction of the way from ``start`` to ``goal`` that a decaying ``distance`` has come,
    on a log scale (the approach to equilibrium is exponential in time)."""
    if not (distance > goal):
        return 1.0
    if not (start > goal) or not (distance > 0):
        return 0.0
    return max(0.0, min(1.0, math.log(start / distance) / math.log(start / goal)))


class Near:
    """Stop when every watched quantity is within its tolerance of its target on the last
    ``rows`` rows: ``targets`` = {series column: (target, tolerance, relative)}; relative
    tolerances are fractions of |target|. ``still``: also the last change of the first column
    below this fraction of its tolerance."""

    def __init__(self, targets, rows=1, still=None):
        self.targets = dict(targets)
        self.rows, self.still = rows, still
        self._first = next(iter(self.targets))
        self._start = {}

    def _tol(self, name):
        target, tol, rel = self.targets[name]
        return tol * abs(target) if rel else tol

    def _distance(self, row, name):
        return abs(row[name] - self.targets[name][0])

    def __call__(self, sim):
        rows = sim.rows
        if len(rows) < self.rows + (2 if self.still is not None else 0):
            return False
        if any(self._distance(r, n) >= self._tol(n) for r in rows[-self.rows:]
               for n in self.targets):
            return False
        if self.still is not None:
            a, b = rows[-2][self._first], rows[-1][self._first]
            return abs(b - a) < self.still * self._tol(self._first)
        return True

    def progress(self, sim):
        row = sim.rows[-1]
        worst, text = 1.0, ""
        for name in self.targets:
            d = self._distance(row, name)
            start = self._start.setdefault(name, max(self._distance(sim.rows[0], name), d))
            frac = log_progress(d, start, self._tol(name))
            if frac <= worst:
                worst, text = frac, f"|{name} - target| = {d:.3g} (stops below {self._tol(name):.3g})"
        return worst, text
