"""Memory and time per step over a long run (issue 23, point 3: "memory does not grow over a
10⁵-step run").

One tiny run, many steps: the Table 1 gel laterally confined on 8 cells (1D), 50 → 60 mM NaCl
at t = 0+, a fixed Δt = 1e-3 (no step-size control: every step the same work), series.csv and
a checkpoint every 25 steps as ``ngsgel run`` writes them. At each mark (1e3, 1e4, 1e5 steps
by default) it records the resident memory (VmRSS), its growth per step since step 100 (after
the first factorisations), the wall time per step over the last tenth of the steps before the
mark, the checkpoint's size and the time of one checkpoint write. Writes benchmarks/memory.csv
and the table in benchmarks/memory.md.

Run: python benchmarks/memory.py [--steps 1000,10000,100000] [--out DIR] [--smoke]
(``--smoke``: marks at 150, 300 and 450 steps, into a temporary folder unless ``--out`` is
given).
"""
import argparse
import os
import tempfile
import time

import numpy as np

from _report import markdown_table, study_folder, write_csv
import ngsgel as g
from ngsgel import geometries as geo
from ngsgel.inputs import table1_model
from ngsgel.observers import Observer

HERE = os.path.dirname(os.path.abspath(__file__))
DT = 1e-3
BASE = 100          # the step whose memory is the baseline of the growth


def rss_bytes():
    """This process's resident memory now (/proc/self/status VmRSS)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


class Marks(Observer):
    """Records memory and time at the marks; the step times in a preallocated array (its
    own memory does not grow)."""
    key = "memory_marks"

    def __init__(self, marks, n):
        self.marks = sorted(marks)
        self.clock = np.zeros(n + 2)
        self.base = None
        self.rows = []

    def accepted(self, sim):
        self.clock[sim.stepper.stats.accepted] = time.perf_counter()

    def step_done(self, sim):             # (a checkpoint can be written once the step is done)
        n = sim.stepper.stats.accepted
        if n == BASE:
            self.base = rss_bytes()
        if n in self.marks:
            rss = rss_bytes()
            lo = max(1, n - max(n // 10, 10))
            t0 = time.perf_counter()
            sim.write_checkpoint()
            write_s = time.perf_counter() - t0
            self.rows.append({
                "steps": n, "rss_MB": rss / 1e6, "rss_growth_MB": (rss - self.base) / 1e6,
                "bytes_per_step": (rss - self.base) / (n - BASE),
                "ms_per_step": 1e3 * (self.clock[n] - self.clock[lo]) / (n - lo),
                "checkpoint_kB": os.path.getsize(os.path.join(sim.out, "checkpoint.npz")) / 1e3,
                "checkpoint_write_ms": 1e3 * write_s,
                "series_kB": os.path.getsize(os.path.join(sim.out, "series.csv")) / 1e3})
            r = self.rows[-1]
            print(f"{n:7d} steps: RSS {r['rss_MB']:8.1f} MB (+{r['bytes_per_step']:7.1f} B/step), "
                  f"{r['ms_per_step']:6.2f} ms/step, checkpoint {r['checkpoint_kB']:9.1f} kB "
                  f"written in {r['checkpoint_write_ms']:7.1f} ms", flush=True)


def measure(marks, folder, checkpoint_every=25):
    n = max(marks)
    watch = Marks(marks, n)
    sim = g.Simulation(geo.interval(1.0, 8), table1_model(1e-2), "confined1d",
                       {"bottom": "fix", "top": "permeable"},
                       g.Protocol.step(g.salt_bath(50.0), g.salt_bath(60.0)), out=folder,
                       fixed_dt=DT, observers=[watch], name="memory")
    t0 = time.perf_counter()
    sim.run(n * DT, checkpoint_every=checkpoint_every, checkpoint_seconds=0)
    assert sim.stepper.stats.accepted == n, sim.stepper.stats.accepted
    return watch.rows, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="1000,10000,100000", help="the marks (comma-separated)")
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="marks at 150, 300, 450 steps, a "
                    "temporary folder")
    ap.add_argument("--note", default="", help="a line added below the table")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    marks = [150, 300, 450] if args.smoke else [int(float(s)) for s in args.steps.split(",")]
    if min(marks) <= BASE:
        ap.error(f"--steps must all exceed {BASE} (the baseline step)")
    with tempfile.TemporaryDirectory() as run_folder:
        rows, wall = measure(marks, run_folder)
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, "memory.csv"), rows)
    table = [(r["steps"], f"{r['rss_MB']:.1f}", f"{r['rss_growth_MB']:.2f}",
              f"{r['bytes_per_step']:.0f}", f"{r['ms_per_step']:.2f}",
              f"{r['checkpoint_kB']:.1f}", f"{r['checkpoint_write_ms']:.1f}",
              f"{r['series_kB']:.0f}") for r in rows]
    lines = markdown_table(["steps", "RSS [MB]", f"RSS growth since step {BASE} [MB]",
                            "growth [B/step]", "time [ms/step]", "checkpoint [kB]",
                            "checkpoint write [ms]", "series.csv [kB]"], table)
    with open(os.path.join(out, "memory.md"), "w") as f:
        f.write("# Memory and time per step over a long run (benchmarks/memory.py)\n\n"
                f"Table 1 gel, 8 cells (1D), fixed Δt = {DT:g}, series.csv and a checkpoint "
                f"every 25 steps; one process on this machine (2 cores), {max(marks)} steps in "
                f"{wall:.0f} s. Time per step: the last tenth of the steps before the mark; "
                "written by `python benchmarks/memory.py`.\n\n" + "\n".join(lines) + "\n"
                + (f"\n{args.note}\n" if args.note else ""))
    print(f"wrote {out}/memory.csv, memory.md")


if __name__ == "__main__":
    main()
