"""The rows of a run (one per accepted step) in a compact table: one float64 per value.

A run keeps its whole history (figures, stop conditions and the summary read it), so its
memory grows with the steps: as a list of dicts that was ~1.3 kB per row, here it is 8 bytes
per column (~110 B for a 1D run's 14 columns; the array doubles when full, so at most twice
that). Rows read back as dicts, so ``rows[-1]["t"]``, ``rows[k:]``, ``len(rows)`` and
iteration work as on a list (benchmarks/memory.md).
"""
import numpy as np


class Rows:
    """Rows with the same columns: the first row's keys, in order. Integer values (the
    first row's ints, e.g. Newton iterations) read back as ints."""

    def __init__(self, columns=(), ints=(), data=None):
        self.columns = list(columns)
        self.ints = [c for c in self.columns if c in set(ints)]
        self._n = 0
        self._data = np.empty((0, len(self.columns)))
        if data is not None:
            data = np.array(data, float).reshape(-1, len(self.columns))
            self._n, self._data = len(data), data

    # -------------------------------------------------------------------- building
    def append(self, row):
        if not self.columns:
            self.columns = list(row)
            self.ints = [c for c, v in row.items() if isinstance(v, (int, np.integer))
                         and not isinstance(v, bool)]
            self._data = np.empty((16, len(self.columns)))
        elif list(row) != self.columns:
            raise ValueError(f"a row with the columns {list(row)} among rows with the columns "
                             f"{self.columns}")
        if self._n == len(self._data):
            grown = np.empty((2 * self._n, len(self.columns)))
            grown[:self._n] = self._data[:self._n]
            self._data = grown
        self._data[self._n] = [row[c] for c in self.columns]
        self._n += 1

    @property
    def array(self):
        """The values, (rows, columns) float64 (a view)."""
        return self._data[:self._n]

    def column(self, name):
        """One column as a numpy array (ints for an integer column)."""
        values = self.array[:, self.columns.index(name)].copy()
        return values.astype(np.int64) if name in self.ints else values

    def copy(self):
        return Rows(self.columns, self.ints, self.array.copy())

    # -------------------------------------------------------------------- as a list
    def _row(self, k):
        values = self._data[k].tolist()
        row = dict(zip(self.columns, values))
        for c in self.ints:
            row[c] = int(row[c])
        return row

    def __len__(self):
        return self._n

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self._row(i) for i in range(*k.indices(self._n))]
        if k < 0:
            k += self._n
        if not 0 <= k < self._n:
            raise IndexError(f"row {k} of {self._n}")
        return self._row(k)

    def __iter__(self):
        return (self._row(i) for i in range(self._n))

    def __eq__(self, other):
        if isinstance(other, (Rows, list)):
            return list(self) == list(other)
        return NotImplemented

    def __repr__(self):
        return f"Rows({self._n} rows of {self.columns})"
