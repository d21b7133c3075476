"""Bath histories: piecewise-constant sequences of baths (docs/theory.md §7).

Times are in the scene's dimensionless time D1 t / L0² (``model.scales.time_from_h`` and
friends convert). ``initial`` is the bath the gel is equilibrated with before t = 0; each
(time, bath) pair switches the bath at that time (the new bath acts on (time, next time]).
"""
import numbers

import numpy as np

from .inputs import Bath, _finite


def _bath(what, bath):
    if not isinstance(bath, Bath):
        raise TypeError(f"{what} must be a Bath, got {type(bath).__name__}")
    return bath


class Protocol:
    def __init__(self, initial, changes=()):
        self.initial = _bath("the initial bath", initial)
        try:
            items = list(changes)
        except TypeError:
            raise TypeError(f"changes must be an iterable of (time, bath) pairs, got "
                            f"{type(changes).__name__}") from None
        pairs = []
        for item in items:
            if not (isinstance(item, (tuple, list)) and len(item) == 2):
                raise TypeError(f"a bath change must be a (time, bath) pair, got {item!r}")
            t = _finite("bath change time", item[0], nonnegative=True)
            pairs.append((t, _bath(f"the bath of the change at t = {t:g}", item[1])))
        changes = sorted(pairs, key=lambda tb: tb[0])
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
        if isinstance(count, (bool, np.bool_)) or not isinstance(count, numbers.Integral) \
                or count < 1:
            raise ValueError(f"cycle count must be an integer >= 1, got {count!r}")
        duration_first = _finite("duration_first", duration_first, positive=True)
        duration_second = _finite("duration_second", duration_second, positive=True)
        changes, t = [], 0.0
        for _ in range(int(count)):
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
