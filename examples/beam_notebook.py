# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A gel beam bends when one face meets saltier water (paper benchmark 4) in Jupyter
#
# Plane-strain section (width W = L0, length 10 W) of the Table 1 gel; only the right face
# touches the bath, whose NaCl rises from 0.2 M to 0.24 M at t = 0⁺. With slow ions the
# beam bends left (ions drag solvent in at the right face), then right (solvent leaves),
# then straightens. The simulation is the one of `beam.py` beside this notebook.
#
# Environment: `NGSGEL_FAST=1` for the short CI setting, `NGSGEL_OUT` for the output folder.

# %%
import os

import matplotlib.pyplot as plt
from ngsolve.webgui import Draw

from beam import beam_simulation
from ngsgel.webgui import Snapshots, standalone_html

FAST = os.environ.get("NGSGEL_FAST") == "1"
OUT = os.environ.get("NGSGEL_OUT", os.path.join("results", "notebooks", "beam"))
os.makedirs(OUT, exist_ok=True)

times = [0.0, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 3e3, 1e4]
sim = beam_simulation(d=1e-2, fast=FAST, out=OUT, vtk_times=times)
print(sim.mesh.ne, "elements; boundaries", sorted(set(sim.mesh.GetBoundaries())),
      "points", sorted(set(sim.mesh.GetBBoundaries()) - {""}))

# %% [markdown]
# An observer keeps snapshots of the displacement and of the true Na⁺ concentration (mM)
# at the times above; the run stops once the beam, after its right bend, is on its way back
# (fast) or straight.

# %%
snapshot = sim.add_observer(Snapshots(times, sim.model.scales.conc_to_mM(sim.fields["c"][1])))


def turned_back(s):
    u2 = s.series("u2")
    right = u2[u2.argmin():].max()
    return u2.min() < -1e-3 and right > 1e-3 and u2[-1] < (0.9 * right if FAST else 1e-4)


sim.run(t_end=1e6, stop_when=turned_back)
t, u2 = sim.series("t"), sim.series("u2")
print(f"{len(t) - 1} steps to t = {t[-1]:.4g}; left bend u2 = {u2.min():.4f} W at "
      f"t = {t[u2.argmin()]:.3g}, right bend {u2[u2.argmin():].max():.3f} W")

# %%
fig, ax = plt.subplots(figsize=(5.5, 3.5))
ax.semilogx(t[1:], u2[1:])
ax.axhline(0, color="0.6", lw=0.8)
ax.set_xlabel("D1 t / W²")
ax.set_ylabel("u2 / W")
ax.set_title("top-left corner: left, then right")
plt.show()

# %% [markdown]
# The beam at its last snapshot, deformed, coloured by the Na⁺ concentration; then all
# snapshots with the time slider ("Multidim" in the controls). Both also as standalone HTML.

# %%
u_last, c_last = snapshot.frame(len(snapshot) - 1)
scene = Draw(c_last, sim.mesh, "c_Na [mM]", deformation=u_last)
standalone_html(scene, os.path.join(OUT, "beam_last.html"))

u_t, c_t = snapshot.multidim()
lo, hi = snapshot.range()
movie = Draw(c_t, sim.mesh, "c_Na [mM]", deformation=u_t, interpolate_multidim=True, min=lo,
             max=hi, settings={"Multidim": {"t": 0, "speed": 1, "animate": False}})
standalone_html(movie, os.path.join(OUT, "beam_movie.html"))
print("frames at t =", [f"{x:.3g}" for x in snapshot.frame_times])
