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
# # Axon swelling (paper benchmark 1) in Jupyter
#
# A plane-strain quarter disk of dry radius R0 (the axon's cross-section) is equilibrated
# with Na⁺/K⁺/Cl⁻ plus 402.7 mM of an impermeable solute; at t = 0⁺ the solute is removed
# and the axon swells from stretch 2.0003 to 2.6973. We run it with the public API, keep
# snapshots of the displacement and of the Na⁺ concentration (an observer of the run), and
# show them in `ngsolve.webgui` on the deformed mesh with a time slider ("Multidim" in the
# controls).
#
# Environment: `NGSGEL_FAST=1` for the short CI setting, `NGSGEL_OUT` for the output folder.

# %%
import os

from ngsolve.webgui import Draw

import ngsgel as g
from ngsgel import scenes
from ngsgel.protocol import Protocol
from ngsgel.scenes.axon import axon_baths, axon_model
from ngsgel.simulation import Simulation

FAST = os.environ.get("NGSGEL_FAST") == "1"
OUT = os.environ.get("NGSGEL_OUT", os.path.join("results", "notebooks", "axon"))
os.makedirs(OUT, exist_ok=True)

# %% [markdown]
# The scene (with its `fast` preset for CI) gives the mesh, the kinematics and the boundary
# conditions: boundary layers under the permeable arc "outer"; "xsym" and "ysym" are the
# symmetry edges.

# %%
scene = scenes.get("axon")
p = scene.resolve("fast" if FAST else "paper")
mesh, kinematics, bcs, centre, edge = scene.mesh(p)
model = axon_model(p["d"])
before, after = axon_baths()
print(mesh.ne, "elements; boundaries", set(mesh.GetBoundaries()))

# %% [markdown]
# The simulation, with a probe (the stretch r(R0)/R0, a callable of the simulation;
# `s.at(*edge)` is the dry-body point (R0, 0), also on a mesh distributed over MPI ranks) and an
# observer, `ngsgel.webgui.Snapshots`: at the given times (the steps land on them) it keeps
# a copy of the displacement and of the true Na⁺ concentration (mM, P1) for webgui.

# %%
from ngsgel.webgui import Snapshots, standalone_html

times = [0.0, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0]
sim = Simulation(mesh, model, kinematics, bcs, Protocol.step(before, after), rtol=p["rtol"],
                 dt0=p["dt0"], probes={"stretch": lambda s: 1 + s.at(*edge)(s.u)[0]},
                 out=OUT, vtk=True, vtk_times=times, name="axon")
na_mM = model.scales.conc_to_mM(sim.fields["c"][1])             # true Na⁺ concentration
snapshot = sim.add_observer(Snapshots(times, na_mM))
sim.run(t_end=300.0)
t, lam = sim.series("t"), sim.series("stretch")
lam_inf = g.solve_equilibrium(model, after, "plane_strain").free_stretch
print(f"{len(t) - 1} steps; stretch {lam[0]:.4f} -> {lam[-1]:.4f} (equilibrium {lam_inf:.4f})")

# %% [markdown]
# Probes with matplotlib: the stretch r(R0)/R0 against time.

# %%
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(5.5, 3.5))
ax.semilogx(t[1:], lam[1:], label="FEM")
ax.axhline(lam_inf, ls=":", color="0.4", label=f"λ∞ = {lam_inf:.4f}")
ax.set_xlabel("D1 t / R0²")
ax.set_ylabel("r(R0) / R0")
ax.legend()
plt.show()

# %% [markdown]
# The deformed mesh coloured by the true Na⁺ concentration at t = 1 (the swelling front is
# half-way in), then all snapshots in one scene: the "Multidim" slider in the controls
# steps through them (`animate=True` plays them). Each scene is also written to a
# standalone HTML page that needs no internet (`ngsgel.webgui.standalone_html`).

# %%
u1, c1 = snapshot.frame(snapshot.frame_times.index(1.0))
view = Draw(c1, sim.mesh, "c_Na [mM]", deformation=u1)
standalone_html(view, os.path.join(OUT, "axon_t1.html"))

u_t, c_t = snapshot.multidim()
lo, hi = snapshot.range()
movie = Draw(c_t, sim.mesh, "c_Na [mM]", deformation=u_t, interpolate_multidim=True, min=lo,
             max=hi, settings={"Multidim": {"t": 0, "speed": 1, "animate": False}})
standalone_html(movie, os.path.join(OUT, "axon_movie.html"))
print("frames at t =", [f"{t:.3g}" for t in snapshot.frame_times])
