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


def _parse_sets(pairs):
    out = {}
    for item in pairs or []:
        if "=" not in item:
            raise ValueError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def cmd_run(args):
    """Run one scene (a paper benchmark) and write its series, summary, figures and VTK."""
    from . import scenes
    scene = scenes.get(args.scene)
    params = scene.resolve(args.preset, _parse_sets(args.set))
    out = _outdir(args.out or os.path.join("results", scene.name))
    summary = scene.run(params, out, vtk=not args.no_vtk, quiet=args.quiet)
    if not args.quiet:
        keys = [k for k in ("wall_s", "steps_accepted", "newton_iterations") if k in summary]
        print(f"{scene.name}: wrote {out}/ (" + ", ".join(f"{k} = {summary[k]:.4g}"
                                                          for k in keys) + ")")
    return 0


def cmd_phase_diagram(args):
    """Paper Fig. 10 (benchmark 3): swell-first vs monotonic over salt and D_ion/D1."""
    from .scenes.constrained import phase_diagram
    out = _outdir(args.out or os.path.join("results", "phase-diagram"))
    phase_diagram(out, args.preset, _parse_sets(args.set), n_salt=args.n_salt, n_d=args.n_d,
                  workers=args.workers, quiet=args.quiet)
    return 0


def cmd_list(args):
    """Name the scenes and their settings with units and defaults."""
    from . import scenes
    for name in scenes.names():
        print(scenes.get(name).describe())
        print()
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
    r = sub.add_parser("run", help="run a scene (paper benchmark); see 'ngsgel list'")
    r.add_argument("scene")
    r.add_argument("--preset", help="fast (coarse, for tests) or paper (converged, default)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a setting (repeatable); 'ngsgel list' shows them")
    r.add_argument("--out", help="output folder (default results/SCENE/)")
    r.add_argument("--no-vtk", action="store_true", help="skip the VTK series")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_run)
    ph = sub.add_parser("phase-diagram", help="paper Fig. 10 (constrained scene)")
    ph.add_argument("--out", help="output folder (default results/phase-diagram/)")
    ph.add_argument("--preset")
    ph.add_argument("--set", action="append", metavar="KEY=VALUE")
    ph.add_argument("--n-salt", type=int, default=8)
    ph.add_argument("--n-d", type=int, default=6)
    ph.add_argument("--workers", type=int, default=2)
    ph.add_argument("--quiet", action="store_true")
    ph.set_defaults(func=cmd_phase_diagram)
    lst = sub.add_parser("list", help="the scenes, their settings, units and defaults")
    lst.set_defaults(func=cmd_list)
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:   # bad input: one line, exit code 2
        print(f"ngsgel {args.command}: error: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:     # a run that stopped (outputs so far are kept)
        print(f"ngsgel {args.command}: failed: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
