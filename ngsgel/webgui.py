"""webgui helpers: standalone HTML that works without internet, and snapshots for a time slider.

``ngsolve.webgui.Draw(..., filename="x.html")`` (and ``scene.GenerateHTML``) writes a page
that loads the webgui JavaScript (three.js viewer) from a CDN: offline it stays blank. The
pip package ``webgui-jupyter-widgets`` (LGPL, on PyPI; in ngsgel's ``test`` and ``jupyter``
extras) ships the same viewer as one file, ``webgui_jupyter_widgets/js/webgui.js``;
:func:`standalone_html` writes the page with that file inlined (~0.8 MB), so it opens from
disk in any browser with WebGL, with no network.
"""
import re

import numpy as np

from .observers import Timed

_CDN_TAG = re.compile(r'<script src="[^"]*webgui[^"]*\.js"></script>')


def standalone_html(scene, filename):
    """Write the ``WebGLScene`` returned by ``ngsolve.webgui.Draw`` to ``filename`` with the
    webgui JavaScript inlined; returns ``filename``."""
    from webgui_jupyter_widgets.js import code
    html = scene.GenerateHTML()
    html, n = _CDN_TAG.subn(lambda _: "<script>\n" + code + "\n</script>", html, count=1)
    if n != 1:
        raise RuntimeError("webgui HTML template changed: no <script src=...webgui...js> tag "
                           "to replace (ngsolve version?)")
    with open(filename, "w") as f:
        f.write(html)
    return filename


class Snapshots(Timed):
    """Copies of the displacement and of one scalar field at given times, for webgui.

    An observer (:class:`ngsgel.observers.Timed`): add it with ``Simulation(...,
    observers=[snaps])`` or ``snaps = sim.add_observer(Snapshots(times, field))``. It copies
    the state at every time of ``times`` (dimensionless; 0: the initial state; the steps land
    on them unless ``land=False``). ``field``: a CoefficientFunction of the simulation's
    state, or a callable(sim) -> CF built at the first snapshot, e.g.
    ``lambda sim: sim.model.scales.conc_to_mM(sim.fields["c"][1])`` (true Na+ in mM); it is
    interpolated to P1. ``frame_times``: the times of the snapshots taken (a run stopped
    early takes fewer than asked); ``frame(k)`` gives (u, f) GridFunctions of snapshot k,
    ``multidim()`` all snapshots as multidim GridFunctions (webgui's time slider),
    ``range()`` the field's (min, max) over them. A resumed run keeps the snapshots of its
    checkpoint.
    """
    key = "snapshots"

    def __init__(self, times, field, land=True, key=None):
        super().__init__(times, land)
        self.field, self.key = field, key or self.key
        self.V = self.Q = None
        self.frame_times, self._u, self._f = [], [], []   # of the snapshots taken

    def start(self, sim, resumed=False):
        import ngsolve as ng
        self.V, self.Q = sim.u.space, ng.H1(sim.mesh, order=1)
        self._gf = ng.GridFunction(self.Q)
        self._cf = self.field if isinstance(self.field, ng.CoefficientFunction) else None
        super().start(sim, resumed)

    def act(self, sim):
        if self._cf is None:
            self._cf = self.field(sim)
        self._gf.Interpolate(self._cf)
        self._u.append(np.array(sim.u.vec.FV().NumPy()))
        self._f.append(np.array(self._gf.vec.FV().NumPy()))
        self.frame_times.append(float(sim.t))

    def __len__(self):
        return len(self.frame_times)

    def frame(self, k):
        import ngsolve as ng
        u, f = ng.GridFunction(self.V), ng.GridFunction(self.Q)
        u.vec.FV().NumPy()[:] = self._u[k]
        f.vec.FV().NumPy()[:] = self._f[k]
        return u, f

    def multidim(self):
        import ngsolve as ng
        u, f = ng.GridFunction(self.V, multidim=0), ng.GridFunction(self.Q, multidim=0)
        for k in range(len(self)):
            a, b = self.frame(k)
            u.AddMultiDimComponent(a.vec)
            f.AddMultiDimComponent(b.vec)
        return u, f

    def range(self):
        """(min, max) of the field over all snapshots (a common colour scale)."""
        return float(min(f.min() for f in self._f)), float(max(f.max() for f in self._f))

    def state_dict(self):
        return {"next": self._next, "frame_times": list(self.frame_times),
                "u": np.array(self._u), "f": np.array(self._f)}

    def load_state(self, state):
        self._next = int(state["next"])
        self.frame_times = [float(t) for t in state["frame_times"]]
        n = len(self.frame_times)
        self._u = [np.array(a) for a in state["u"]] if n else []
        self._f = [np.array(a) for a in state["f"]] if n else []
