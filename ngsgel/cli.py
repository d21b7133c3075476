"""Command line: ``ngsgel equilibrium | run | list ...`` (every command takes ``--out DIR``)."""
import argparse
import csv
import os
import sys

import numpy as np


def _outdir(path):
    os.makedirs(path, exist_ok=True)
    return path


def cmd_equilibrium(args):
    """Paper Fig. 5: equilibrium J (w.r.t. dry) of the Table 1 gel in NaCl, 1 mM to 1 M."""
    from .inputs import Model, table1_gel, nacl, salt_bath
    from .equilibrium import solve_equilibrium
    from .plotting import plt

    out = _outdir(args.out or os.path.join("results", "equilibrium"))
    model = Model(table1_gel(), nacl())
    salts = np.logspace(np.log10(args.c_min), np.log10(args.c_max), args.n)
    Js = np.array([solve_equilibrium(model, salt_bath(c), "3d").J for c in salts])
    J_prep = args.prepared_J
    csv_path = os.path.join(out, "equilibrium.csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["I_mM", "J", "J_prepared"])
        for c, J in zip(salts, Js):
            w.writerow([f"{c:.10g}", f"{J:.10g}", f"{J / J_prep:.10g}"])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(salts, Js, "-", color="C0", label="equilibrium J (Table 1 gel, NaCl)")
    ax.axhline(J_prep, color="0.4", ls="--", lw=1, label=f"as prepared, J = {J_prep:g}")
    for c in (50.0, 200.0):
        Jc = solve_equilibrium(model, salt_bath(c), "3d").J
        ax.plot([c], [Jc], "o", color="C1")
        ax.annotate(f"J({c:g} mM) = {Jc:.2f}", (c, Jc), textcoords="offset points",
                    xytext=(6, 6), fontsize=8)
    ax.set_xlabel("ionic strength I [mM]")
    ax.set_ylabel("swelling ratio J = V / V_dry")
    ax.set_title("Equilibrium swelling (paper Fig. 5)")
    ax.set_ylim(0, None)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png_path = os.path.join(out, "equilibrium.png")
    fig.savefig(png_path, dpi=130)
    if not args.quiet:
        print(f"wrote {csv_path} and {png_path}: J from {Js[0]:.4g} ({salts[0]:g} mM) "
              f"to {Js[-1]:.4g} ({salts[-1]:g} mM)")
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="ngsgel", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("equilibrium", help="equilibrium swelling curve J(I) of the Table 1 gel")
    e.add_argument("--out", help="output folder (default results/equilibrium/)")
    e.add_argument("--c-min", type=float, default=1.0, help="lowest salt [mM] (default 1)")
    e.add_argument("--c-max", type=float, default=1000.0, help="highest salt [mM] (default 1000)")
    e.add_argument("--n", type=int, default=61, help="number of salts (default 61)")
    e.add_argument("--prepared-J", type=float, default=3.215,
                   help="J of the as-prepared state w.r.t. dry (default 3.215, paper Sec. 5.2)")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=cmd_equilibrium)
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:   # bad input: one line, exit code 2
        print(f"ngsgel {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
