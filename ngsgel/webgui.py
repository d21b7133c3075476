"""webgui helpers: standalone HTML that works without internet, and snapshots for a time slider.

``ngsolve.webgui.Draw(..., filename="x.html")`` (and ``scene.GenerateHTML``) writes a page
that loads the webgui JavaScript (three.js viewer) from a CDN: offline it stays blank. The
pip package ``webgui-jupyter-widgets`` (LGPL, on PyPI; in ngsgel's ``test`` and ``jupyter``
extras) ships the same viewer as one file, ``webgui_jupyter_widgets/js/webgui.js``;
:func:`standalone_html` writes the page with that file inlined (~0.8 MB), so it opens from
disk in any browser with WebGL, with no network.
"""
import re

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


class Snapshots:
    """Copies of the displacement and of one scalar field at chosen times, for webgui.

    ``sim.run(..., on_output=snaps)`` calls it at t = 0 and at every output time; ``field``
    is a CoefficientFunction of the simulation's state (e.g. a concentration in mM),
    interpolated to P1. ``frame(k)`` gives (u, f) GridFunctions of snapshot k,
    ``multidim()`` all snapshots as multidim GridFunctions (webgui's time slider).
    """

    def __init__(self, sim, field):
        import ngsolve as ng
        self.sim, self.field = sim, field
        self.V = sim.problem.gf.components[0].space
        self.Q = ng.H1(sim.mesh, order=1)
        self._f = ng.GridFunction(self.Q)
        self.times, self._u, self._c = [], [], []

    def __call__(self, sim, t):
        u = sim.problem.gf.components[0].vec
        self._f.Interpolate(self.field)
        for store, vec in ((self._u, u), (self._c, self._f.vec)):
            store.append(vec.CreateVector())
            store[-1].data = vec
        self.times.append(t)

    def frame(self, k):
        import ngsolve as ng
        u, f = ng.GridFunction(self.V), ng.GridFunction(self.Q)
        u.vec.data, f.vec.data = self._u[k], self._c[k]
        return u, f

    def multidim(self):
        import ngsolve as ng
        u, f = ng.GridFunction(self.V, multidim=0), ng.GridFunction(self.Q, multidim=0)
        for a, b in zip(self._u, self._c):
            u.AddMultiDimComponent(a)
            f.AddMultiDimComponent(b)
        return u, f

    def range(self):
        return min(min(c) for c in self._c), max(max(c) for c in self._c)
