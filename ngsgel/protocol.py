"""Bath histories: piecewise-constant sequences of baths (docs/theory.md §7).

Times are in the scene's dimensionless time D1 t / L0² (``model.scales.time_from_h`` and
friends convert). ``initial`` is the bath the gel is equilibrated with before t = 0; each
(time, bath) pair switches the bath at that time (the new bath acts on (time, next time]).
"""
import math


class Protocol:
    def __init__(self, initial, changes=()):
        self.initial = initial
        changes = sorted(((float(t), b) for t, b in changes), key=lambda tb: tb[0])
        for t, _ in changes:
            if not (math.isfinite(t) and t >= 0):
                raise ValueError(f"bath change time must be finite and >= 0, got {t!r}")
        times = [t for t, _ in changes]
        if len(set(times)) != len(times):
            raise ValueError(f"two bath changes at the same time: {times}")
        self.changes = changes

    @classmethod
    def step(cls, before, after, t=0.0):
        """Equilibrium with ``before``, then ``after`` from ``t`` (default t = 0+)."""
        return cls(before, [(t, after)])

    @classmethod
    def cycle(cls, initial, first, second, duration_first, duration_second, count):
        """Start equilibrated with ``initial``; from t = 0 alternate ``first`` for
        ``duration_first`` and ``second`` for ``duration_second``, ``count`` times."""
        if not (isinstance(count, int) and count >= 1):
            raise ValueError(f"cycle count must be an integer >= 1, got {count!r}")
        for name, d in (("duration_first", duration_first), ("duration_second", duration_second)):
            if not (math.isfinite(d) and d > 0):
                raise ValueError(f"{name} must be > 0, got {d!r}")
        changes, t = [], 0.0
        for _ in range(count):
            changes.append((t, first))
            t += duration_first
            changes.append((t, second))
            t += duration_second
        return cls(initial, changes)

    @property
    def jump_times(self):
        return [t for t, _ in self.changes]

    def segment_at(self, t):
        """Which bath acts at time t: the index into :meth:`baths` of the bath of the step
        that ends at t — that of the last change before t (0: the initial bath). At t = 0 a
        change at 0 counts: the state at t = 0 is where the first step starts, under its bath.
        The one answer to "which bath acts at t" (steps, records and checks all ask it)."""
        index = 0
        for i, (tc, _) in enumerate(self.changes):
            if tc < t * (1 - 1e-13) or (t == 0 and tc == 0):
                index = i + 1
        return index

    def bath_at(self, t):
        """The bath acting at time t (:meth:`segment_at`)."""
        return self.baths()[self.segment_at(t)]

    def baths(self):
        """The initial bath, then the bath of every change, in time order."""
        return [self.initial] + [b for _, b in self.changes]
