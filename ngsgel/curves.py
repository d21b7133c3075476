"""Small helpers on sampled time series (probe curves)."""
import numpy as np


def extremum(t, y, kind="max", flat=1e-9):
    """(t, y) of the extremum of a sampled curve, refined by a parabola in log t through the
    sample and its two neighbours (the samples are the adaptive steps, dense near extrema).
    A curve that never leaves its first value by more than ``flat`` (relative) has no
    extremum: the first sample is returned, not the position of rounding noise."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    i = int(np.argmax(y) if kind == "max" else np.argmin(y))
    if abs(y[i] - y[0]) <= flat * max(abs(y[0]), np.finfo(float).tiny):
        return float(t[0]), float(y[0])
    if 0 < i < len(t) - 1 and t[i - 1] > 0:
        x = np.log(t[i - 1:i + 2])
        a, b, c = np.polyfit(x, y[i - 1:i + 2], 2)
        if a != 0:
            xs = -b / (2 * a)
            if x[0] <= xs <= x[2]:
                return float(np.exp(xs)), float(c - b * b / (4 * a))
    return float(t[i]), float(y[i])
