"""What the stabilising network viscosity costs in accuracy (issue 23; docs/theory.md §9).

The viscosity (``Simulation._stabilize``) is engaged only where steps stall. Its effect on a
history is measured here where none stalls: the cylinder after a 50 -> 500 mM jump on the
scene's default mesh (the stress grid's last cylinder case), with the viscosity forced from
each bath change at tau = f (t - t_ref), against the same run without it. Per f: steps,
Newton iterations, the largest difference of the volume history from the unstabilised one at
their common (landing) times relative to the volume, the energy the viscosity dissipated and
the wall time. Writes stabilization.csv, plots/stabilization.png (the volume's difference
over time) and the table in stabilization.md.
Run: python benchmarks/stabilization.py [--out DIR] [--smoke]
(``--smoke``: the grid's coarse cylinder section at its default baths, into a temporary folder
unless ``--out`` is given).
"""
import argparse
import contextlib
import os
import time

import numpy as np

from _report import markdown_table, study_folder, write_csv
import ngsgel.simulation as simulation
from ngsgel.studies import stress

HERE = os.path.dirname(os.path.abspath(__file__))


@contextlib.contextmanager
def forced_viscosity(fraction):
    """Runs made inside have the viscosity from each bath change on (one record per segment,
    as ``_stabilize`` makes it), with tau = ``fraction`` (t - t_ref); yields the records."""
    records = {}
    original = (simulation.Simulation._stabilization_at, simulation.STABILIZE_TIME)

    def at(sim, t):
        k = sim.protocol.segment_at(t)
        t_ref = sim.protocol.jump_times[k - 1] if k > 0 else 0.0
        return records.setdefault(k, {"t": t_ref, "segment": k, "t_ref": t_ref, "tau_min": 0.0,
                                      "dissipated": 0.0, "G_start": None, "G_drop": 0.0})
    simulation.Simulation._stabilization_at, simulation.STABILIZE_TIME = at, fraction
    try:
        yield records
    finally:
        simulation.Simulation._stabilization_at, simulation.STABILIZE_TIME = original


def run(case, fraction):
    """(t, volume, the run's row) of the cylinder ``case`` with the viscosity forced at
    ``fraction`` (0: none, the run as it is)."""
    w0 = time.perf_counter()
    with (forced_viscosity(fraction) if fraction else contextlib.nullcontext({})) as records:
        sim, _ = stress._cylinder(case, 3600.0)
    t = np.array([r["t"] for r in sim.rows])
    v = np.array([r["volume"] for r in sim.rows])
    row = {"fraction": fraction, "steps": sim.stats.accepted,
           "newton": sim.stats.newton_iterations,
           "stalls_stabilized": len(sim.summary["stabilizations"]) if not fraction else 0,
           "dissipated": float(sum(r["dissipated"] for r in records.values())),
           "wall_s": time.perf_counter() - w0}
    return t, v, row


def volume_shift(t, v, t0, v0):
    """max |v - v0| / |v0| at the times both histories have (their landings), and how many."""
    common, i, j = np.intersect1d(t, t0, return_indices=True)
    keep = common > 0
    return float(np.max(np.abs(v[i] - v0[j])[keep] / np.abs(v0[j][keep]))), int(keep.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="the coarse section, a temporary folder")
    ap.add_argument("--fractions", default="1e-3,1e-2",
                    help="tau / (t - t_ref) of the forced viscosity, comma-separated")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    case = stress.CYL_CASES[0] if args.smoke else stress.CYL_CASES[-1]
    t0, v0, base = run(case, 0.0)
    rows = [dict(base, volume_shift=0.0, common_times=len(t0))]
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for f in (float(x) for x in args.fractions.split(",")):
        t, v, row = run(case, f)
        shift, n = volume_shift(t, v, t0, v0)
        rows.append(dict(row, volume_shift=shift, common_times=n))
        keep = t > 0
        ax.loglog(t[keep], np.abs(v[keep] - np.interp(t[keep], t0, v0)) / v[keep] + 1e-16,
                  label=f"tau = {f:g} (t - t_ref)")
        print(f"tau = {f:g} (t - t_ref): {row['steps']} steps, volume moved by {shift:.3g} "
              f"at {n} common times, dissipated {row['dissipated']:.3g}", flush=True)
    os.makedirs(os.path.join(out, "plots"), exist_ok=True)
    ax.set(xlabel="t [L0²/D1]", ylabel="|V − V(no viscosity)| / V (interpolated)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "plots", "stabilization.png"), dpi=120)
    rows = write_csv(os.path.join(out, "stabilization.csv"), rows, ".4g")
    lines = markdown_table(
        ["tau / (t - t_ref)", "steps", "Newton its", "volume moved (max rel.)",
         "common times", "dissipated", "wall [s]"],
        [(r["fraction"], r["steps"], r["newton"], r["volume_shift"], r["common_times"],
          r["dissipated"], r["wall_s"]) for r in rows])
    where = "the coarse section at its default baths" if args.smoke else \
        "the scene's default mesh after a 50 -> 500 mM jump"
    with open(os.path.join(out, "stabilization.md"), "w") as f:
        f.write("# The stabilising viscosity forced where no step stalls "
                "(benchmarks/stabilization.py)\n\n"
                f"Cylinder, axisymmetric, {where}; the viscosity on from each bath change at "
                "tau = f (t - t_ref); the volume history against the run without it (f = 0), "
                "at their common times. One process on this machine (2 cores); written by "
                "`python benchmarks/stabilization.py`.\n\n" + "\n".join(lines)
                + "\n\n![stabilization](plots/stabilization.png)\n")
    print(f"wrote {out}/stabilization.csv, stabilization.md")


if __name__ == "__main__":
    main()
