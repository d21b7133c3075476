"""Command line: ``ngsgel equilibrium | run | list | bench ...`` (every command takes ``--out DIR``)."""
import argparse
import csv
import os
import sys

import numpy as np


def _outdir(path):
    os.makedirs(path, exist_ok=True)
    return path


def _pairs(text, what):
    """'a=1,b=2' -> {'a': 1.0, 'b': 2.0} (values as numbers), errors naming ``what``."""
    out = {}
    for item in filter(None, (t.strip() for t in (text or "").split(","))):
        if "=" not in item:
            raise ValueError(f"{what} expects NAME=VALUE[,NAME=VALUE...], got {item!r}")
        k, v = (t.strip() for t in item.split("=", 1))
        try:
            out[k] = float(v)
        except ValueError:
            raise ValueError(f"{what}: {k} must be a number, got {v!r}") from None
    return out


def _ph_sweep(text):
    """'LO:HI:N' -> (LO, HI, N): N pH values from LO to HI (the bath checks their range)."""
    parts = text.split(":")
    try:
        lo, hi, n = (float(v) for v in parts)
    except ValueError:
        raise ValueError(f"--ph expects LO:HI:N (three numbers), got {text!r}") from None
    if not (n.is_integer() and n >= 1):
        raise ValueError(f"--ph LO:HI:N needs N an integer >= 1, got {text!r}")
    return lo, hi, int(n)


def _chemistry_equilibrium(args, out):
    """``--gel`` / ``--bath`` / ``--ph``: one bath (equilibrium.json) or a pH sweep in NaCl
    (equilibrium_ph.csv) of a gel given by its constants (Table 1's where not given)."""
    import dataclasses
    from .inputs import Gel, Species, Model, Bath, KNOWN_VALENCES, ph_bath, table1_gel
    from .equilibrium import solve_equilibrium
    from .observers import write_json
    gel_kw = _pairs(args.gel, "--gel")
    fields = {f.name for f in dataclasses.fields(Gel)}
    bad = sorted(set(gel_kw) - fields)
    if bad:
        raise ValueError(f"--gel: unknown gel constant(s) {bad}; they are {sorted(fields)}")
    if "z_f" in gel_kw and gel_kw["z_f"].is_integer():     # else Gel names z_f's range
        gel_kw["z_f"] = int(gel_kw["z_f"])
    gel = dataclasses.replace(table1_gel(), **gel_kw)

    def state(model, bath):
        eq = solve_equilibrium(model, bath, "3d")
        row = {"J": eq.J, "stretch": eq.free_stretch, "phi": eq.phi, "Pi": eq.Pi}
        row.update({f"c_{n}_mM": v for n, v in eq.true_mM(model).items() if n != "solvent"})
        if model.has_weak_groups:
            row["alpha"] = eq.alpha(model)
            row["pH_inside"] = float(-np.log10(eq.true_mM(model)["H"] / 1000.0))
        return row

    if args.ph:
        lo, hi, n = _ph_sweep(args.ph)
        species = [Species(k, KNOWN_VALENCES[k], 1e-9) for k in ("H", "Na", "Cl")]
        model = Model(gel, species)
        rows = [dict(pH=pH, **state(model, ph_bath(pH, args.salt)))
                for pH in np.linspace(lo, hi, n)]
        path = os.path.join(out, "equilibrium_ph.csv")
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(list(rows[0]))
            for r in rows:
                w.writerow([f"{v:.12g}" for v in r.values()])
        if not args.quiet:
            print(f"wrote {path}: J from {rows[0]['J']:.4g} (pH {lo:g}) to {rows[-1]['J']:.4g} "
                  f"(pH {hi:g}) in {args.salt:g} mM NaCl")
        return 0
    bath = Bath(_pairs(args.bath, "--bath"))
    species = [Species(k, bath.valence(k), 1e-9) for k in bath.solutes]
    row = state(Model(gel, species), bath)
    path = os.path.join(out, "equilibrium.json")
    write_json(path, {"gel": dataclasses.asdict(gel), "bath_mM": bath.solutes, **row})
    if not args.quiet:
        print(f"wrote {path}: J = {row['J']:.6g}, phi = {row['phi']:.6g} kT/e")
    return 0


def cmd_equilibrium(args):
    """Paper Fig. 5: equilibrium J (w.r.t. dry) of the Table 1 gel in NaCl, 1 mM to 1 M; with
    ``--bath`` or ``--ph``, any gel (``--gel``) in any bath."""
    from .equilibrium import write_fig5
    out = _outdir(args.out or os.path.join("results", "equilibrium"))
    if args.bath or args.ph:
        return _chemistry_equilibrium(args, out)
    if args.gel:
        raise ValueError("--gel needs --bath or --ph (the Fig. 5 curve is the Table 1 gel's)")
    salts, Js = write_fig5(out, c_min=args.c_min, c_max=args.c_max, n=args.n,
                           prepared_J=args.prepared_J)
    if not args.quiet:
        print(f"wrote {out}/equilibrium.csv and {out}/equilibrium.png: J from {Js[0]:.4g} "
              f"({salts[0]:g} mM) to {Js[-1]:.4g} ({salts[-1]:g} mM)")
    return 0


def _parse_sets(pairs):
    out = {}
    for item in pairs or []:
        if "=" not in item:
            raise ValueError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _resume_params(scene, args):
    """Settings of the run in ``args.resume`` (its run.json), ``--set`` applied on top."""
    import json
    path = os.path.join(args.resume, "run.json")
    if not os.path.exists(path):
        raise FileNotFoundError(f"--resume {args.resume}: no run.json there (not an output "
                                "folder of 'ngsgel run')")
    with open(path) as f:
        saved = json.load(f)
    if saved["scene"] != scene.name:
        raise ValueError(f"--resume {args.resume} holds a run of scene '{saved['scene']}', "
                         f"not '{scene.name}'")
    if args.preset and args.preset != saved["preset"]:
        raise ValueError(f"--resume {args.resume} was run with preset '{saved['preset']}', "
                         f"not '{args.preset}'")
    if args.out and os.path.abspath(args.out) != os.path.abspath(args.resume):
        raise ValueError("--resume DIR continues in DIR: do not also give another --out")
    settings = {k: v for k, v in saved["settings"].items() if k != "preset"}
    settings.update(_parse_sets(args.set))
    return scene.resolve(saved["preset"], settings), args.resume


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 1, got {text!r}")
    return value


def cmd_run(args):
    """Run one scene (a paper benchmark) and write its series, summary, figures and VTK.
    ``--resume DIR`` continues an interrupted run from DIR/checkpoint.npz."""
    from . import scenes
    from .observers import write_json
    from .simulation import RunControl, SimulationInterrupted
    from .distributed import activate, writes_files
    from .files import FolderLock
    scene = scenes.get(args.scene)
    if args.compile is not None:      # the environment carries it to the worker processes
        os.environ["NGSGEL_COMPILE"] = args.compile
    if getattr(args, "linear_solver", None) is not None:
        os.environ["NGSGEL_LINEAR_SOLVER"] = args.linear_solver
    # under mpirun -np N: the scene's 2D/3D meshes distributed over the ranks, rank 0 writes
    comm = activate()
    workers = 1 if comm is not None else args.workers
    out = args.resume or _outdir(args.out or os.path.join("results", scene.name))
    # the folder is this run's until it ends (rank 0 holds the lock): a second run is refused
    # before it reads or writes anything there
    with FolderLock(out, enabled=writes_files() and os.path.isdir(out)):
        if args.resume:
            params, out = _resume_params(scene, args)
        else:
            params = scene.resolve(args.preset, _parse_sets(args.set))
            write_json(os.path.join(out, "run.json"),
                       {"scene": scene.name, "preset": params["preset"], "settings": params})
        import time
        start = time.perf_counter()
        try:
            summary = scene.run(params, out, vtk=not args.no_vtk, quiet=args.quiet,
                                control=RunControl(resume=bool(args.resume),
                                                   workers=workers, max_steps=args.max_steps))
        except SimulationInterrupted as err:
            print(f"ngsgel run: interrupted: {err}", file=sys.stderr)
            return 128 + err.signum if err.signum else 1
    if not args.quiet and (comm is None or comm.rank == 0):
        # the job (main run, companion runs, figures) in this session; the main run's own
        # numbers over all its sessions are in summary.json
        print(f"{scene.name}: wrote {out}/ in {time.perf_counter() - start:.1f} s (main run: "
              f"{summary.get('steps_accepted', 0)} steps, "
              f"{summary.get('newton_iterations', 0)} Newton iterations, "
              f"{summary.get('wall_s', 0.0):.1f} s)")
    return 0


def cmd_phase_diagram(args):
    """Paper Fig. 10 (benchmark 3): swell-first vs monotonic over salt and D_ion/D1."""
    from .scenes.constrained import phase_diagram
    out = _outdir(args.out or os.path.join("results", "phase-diagram"))
    phase_diagram(out, args.preset, _parse_sets(args.set), n_salt=args.n_salt, n_d=args.n_d,
                  workers=args.workers, quiet=args.quiet)
    return 0


def cmd_fit(args):
    """Calibration (paper Sec. 5.2): gel constants from J(I), diffusivities from V(t). Under
    mpirun a kinetic fit's forward runs of one Jacobian spread over the ranks; rank 0 writes."""
    from . import calibration as cal
    from .observers import write_json
    from .parallel import is_root
    out = _outdir(args.out or os.path.join("results", f"fit-{args.kind}"))
    sets = _parse_sets(args.set)
    if args.kind == "equilibrium":
        I, J = cal.equilibrium_data(args.data, args.prepared_J, args.water_content)
        gel = cal.make_gel(cal.parse_gel_sets(sets))
        result = cal.fit_equilibrium(I, J, args.fit or "N_Omega,chi,C_f_mM", gel)
        if is_root():
            cal.equilibrium_figure(result, os.path.join(out, "fit.png"), gel)
    else:
        t, V = cal.kinetic_data(args.data, args.prepared_J, args.water_content)
        if args.gel:
            sets = {**cal.gel_settings(args.gel), **sets}
        preset, settings = cal.forward_settings(args.scene, args.preset, sets)
        forward = cal.VolumeHistory(args.scene, preset, settings)
        result = cal.fit_kinetics(t, V, forward, args.fit or "D1,D_ion", fd_step=args.fd_step,
                                  max_runs=args.max_runs, quiet=args.quiet)
        if is_root():
            cal.kinetics_figure(result, os.path.join(out, "fit.png"))
    if not is_root():
        return 0
    write_json(os.path.join(out, "fit.json"), result)
    if not args.quiet:
        print(f"fit {args.kind} ({args.data}):\n" + cal.report(result))
        print(f"wrote {out}/fit.json and {out}/fit.png")
    return 0


def cmd_stress(args):
    """Numerical stability stress suite (ngsgel.studies.stress): outcome of every case of a
    sparse grid; stress.csv, stress.png, stress_summary.json."""
    from .studies.stress import stress
    if not (args.cap > 0):
        raise ValueError(f"--cap must be > 0 s, got {args.cap!r}")
    if args.case is not None and args.sample is None:
        raise ValueError("--case I needs --sample N (the sample that case I belongs to)")
    out = _outdir(args.out or os.path.join("results", "stress"))
    if args.report:
        from .studies.stress import report
        rows, summary = report(out, args.sample, args.seed)
    else:
        rows, summary = stress(out, quick=args.quick, workers=args.workers, cap=args.cap,
                               cap_cylinder=4 * args.cap, quiet=args.quiet,
                               sample_n=args.sample, seed=args.seed, case=args.case)
    from .parallel import is_root
    if not args.quiet and is_root():
        counts = ", ".join(f"{k}: {v}" for k, v in sorted(summary["counts"].items()))
        print(f"stress: {len(rows)} cases ({counts}) in {summary['wall_s']:.0f} s -> "
              f"{out}/stress.csv, stress.png")
        for r in summary["not_ok"]:
            print(f"  {r['case']}: {r['outcome']}: {r['message']}")
    return 0


def cmd_bench(args):
    """Work-precision benchmarks (ngsgel.studies.bench): CPU time against error per scene."""
    from .parallel import is_root
    from .studies import bench
    out = _outdir(args.out or os.path.join("results", "bench"))
    if not args.results_only:
        bench.bench(args.scenes or None, out, quick=args.quick, profile=args.profile,
                    quiet=args.quiet)
    if args.results_md and is_root():
        bench.results_md(out, args.results_md)
        if not args.quiet:
            print(f"wrote {args.results_md}")
    return 0


def cmd_list(args):
    """Name the scenes and their settings with units and defaults."""
    from . import scenes
    for name in scenes.names():
        print(scenes.get(name).describe())
        print()
    return 0


def build_parser():
    from .inputs import TABLE1_PREPARED_J
    p = argparse.ArgumentParser(
        prog="ngsgel", description="Kinetics of polyelectrolyte gels (Zhang, Dehghany & Hu "
        "2020) on NGSolve. Every command takes --out DIR; 'ngsgel list' shows the scenes.")
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("equilibrium", help="equilibrium swelling curve J(I) of the Table 1 gel")
    e.add_argument("--out", help="output folder (default results/equilibrium/)")
    e.add_argument("--c-min", type=float, default=1.0, help="lowest salt [mM] (default 1)")
    e.add_argument("--c-max", type=float, default=1000.0, help="highest salt [mM] (default 1000)")
    e.add_argument("--n", type=int, default=61, help="number of salts (default 61)")
    e.add_argument("--prepared-J", type=float, default=TABLE1_PREPARED_J,
                   help=f"J of the as-prepared state w.r.t. dry (default {TABLE1_PREPARED_J}, "
                        "paper Sec. 5.2)")
    e.add_argument("--gel", help="gel constants NAME=VALUE,... (Gel fields: N_Omega, chi, "
                   "C_f_mM, z_f, ionizable_mM, pKa, ...; Table 1's where not given)")
    e.add_argument("--bath", help="one bath, mobile solutes in mM: e.g. Na=100,Ca=5,Cl=110 "
                   "(electroneutral); writes equilibrium.json")
    e.add_argument("--ph", help="pH sweep LO:HI:N in NaCl (--salt) with H+ as a species; "
                   "writes equilibrium_ph.csv (J, phi, alpha, pH inside)")
    e.add_argument("--salt", type=float, default=100.0, help="NaCl of the pH sweep [mM]")
    e.add_argument("--quiet", action="store_true", help="no progress output")
    e.set_defaults(func=cmd_equilibrium)
    r = sub.add_parser("run", help="run a scene (paper benchmark); see 'ngsgel list'")
    r.add_argument("scene")
    r.add_argument("--preset", help="fast (coarse, for tests) or paper (converged, default)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a setting (repeatable); 'ngsgel list' shows them")
    r.add_argument("--out", help="output folder (default results/SCENE/)")
    r.add_argument("--no-vtk", action="store_true", help="skip the VTK series")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--resume", metavar="DIR", help="continue the interrupted or failed run "
                   "in DIR from its checkpoint.npz (same settings; --set overrides them; a run "
                   "killed before its first checkpoint starts afresh)")
    r.add_argument("--workers", type=_positive_int, metavar="N", help="processes for the "
                   "figures' companion runs (default: one per core; 1: one after another "
                   "in this process; the results are the same)")
    r.add_argument("--max-steps", type=_positive_int, metavar="N", help="stop each run after "
                   "N accepted steps in this session, as interrupted (checkpoint written; "
                   "continue with --resume)")
    r.add_argument("--compile", choices=("auto", "1", "0", "real"), help="how the forms' "
                   "integrands are compiled: real C++ code via NGSolve's ngscxx with the "
                   "residual and matrix assembled at the integration points (serial "
                   "meshes: 2-6x faster per call, after 0.5-3 min of compiling in a model "
                   "structure's first run; the objects are kept in NGSGEL_CACHE_DIR, "
                   "default ~/.cache/ngsgel, for every later run and parameter value); auto "
                   "(default) that code where this machine has compiled it, else 1; 1 "
                   "Compile(); 0 not at all; the environment's NGSGEL_COMPILE sets the "
                   "default")
    r.add_argument("--linear-solver", choices=("direct", "krylov"), help="Newton's linear "
                   "solver: direct (UMFPACK; default) or krylov (GMRES with BDDC of a "
                   "fixed-stress block preconditioner: meshes too large to factorise, "
                   "distributed runs; 2D/3D meshes with φ in closed form); the environment's "
                   "NGSGEL_LINEAR_SOLVER sets the default")
    r.set_defaults(func=cmd_run)
    ph = sub.add_parser("phase-diagram", help="paper Fig. 10 (constrained scene): swells "
                        "first or shrinks only, over salt and D_ion/D1 (phase.csv, phase.png)",
                        description="Paper Fig. 10: runs the constrained scene on a grid of "
                        "initial salts (10-300 mM, log-spaced) and D_ion/D1 (1e-3-1), with and "
                        "without cross-diffusion, and flags each run 'swells first' when the "
                        "free end rises by more than 1e-3 L0. Writes phase.csv, phase.png "
                        "(with the boundary between the regions) and phase_summary.json.")
    ph.add_argument("--out", help="output folder (default results/phase-diagram/)")
    ph.add_argument("--preset", help="constrained preset of every run (default fast: the same "
                    "flags as paper at every grid point)")
    ph.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a constrained setting for every run (repeatable)")
    ph.add_argument("--n-salt", type=int, default=8,
                    help="salts on the grid, log-spaced in 10-300 mM (default 8)")
    ph.add_argument("--n-d", type=int, default=6,
                    help="D_ion/D1 values on the grid, log-spaced in 1e-3-1 (default 6)")
    ph.add_argument("--workers", type=int, default=2,
                    help="parallel processes (default 2)")
    ph.add_argument("--quiet", action="store_true", help="no progress output")
    ph.set_defaults(func=cmd_phase_diagram)
    lst = sub.add_parser("list", help="the scenes, their settings, units and defaults")
    lst.set_defaults(func=cmd_list)
    bp = sub.add_parser("bench", help="work-precision benchmarks: CPU time against error "
                        "per scene (bench.csv, SCENE.png)")
    bp.add_argument("scenes", nargs="*", metavar="SCENE", help="scenes (default: all)")
    bp.add_argument("--out", help="output folder (default results/bench/)")
    bp.add_argument("--quick", action="store_true", help="a smaller ladder per scene")
    bp.add_argument("--profile", action="store_true",
                    help="also cProfile the default run of every scene")
    bp.add_argument("--results-md", metavar="PATH",
                    help="write the markdown report (table, plots, profile) to PATH")
    bp.add_argument("--results-only", action="store_true",
                    help="only rewrite --results-md from the bench.csv/bench.json in --out")
    bp.add_argument("--quiet", action="store_true", help="no progress output")
    bp.set_defaults(func=cmd_bench)
    so = sub.add_parser("stress", help="numerical stability stress suite (1D confined grid, "
                        "axisymmetric cylinder points)")
    so.add_argument("--out", help="output folder (default results/stress/)")
    so.add_argument("--quick", action="store_true", help="an 11-case selection (~1.5 min)")
    so.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    so.add_argument("--cap", type=float, default=60.0,
                    help="wall-time cap per 1D case in s (cylinder: 4x; default 60)")
    so.add_argument("--sample", type=int, default=None, metavar="N",
                    help="instead of the grid: N cases of a Latin hypercube over salt, d, "
                    "jump, chi, N_Omega, fixed charge, first step, mesh, kinematics, ions and "
                    "mobility law (its 2D cases on compiled forms: ~1 min of compiling per "
                    "model structure on first use, kept)")
    so.add_argument("--seed", type=int, default=1, help="the sample's seed (default 1)")
    so.add_argument("--case", type=int, default=None, metavar="I",
                    help="with --sample: run only case I of that sample")
    so.add_argument("--report", action="store_true",
                    help="only rebuild the summary, report and heat map from the stress.csv "
                    "in --out (e.g. of a study stopped early; with --sample N --seed S for "
                    "a sample's)")
    so.add_argument("--quiet", action="store_true", help="no progress output")
    so.set_defaults(func=cmd_stress)
    fp = sub.add_parser("fit", help="fit gel parameters to swelling data (paper Sec. 5.2)")
    fsub = fp.add_subparsers(dest="kind", required=True)
    for kind, cols, params in (
            ("equilibrium", "I_mM and J (or J_prepared)", "N_Omega,chi,C_f_mM"),
            ("kinetics", "t_h and volume_ratio (or volume_ratio_prepared)", "D1,D_ion")):
        f = fsub.add_parser(kind, help=f"fit {params} to a CSV with columns {cols}")
        f.add_argument("data", help=f"CSV file with columns {cols}")
        f.add_argument("--fit", help=f"comma-separated parameters to fit (default {params})")
        conv = f.add_mutually_exclusive_group()
        conv.add_argument("--prepared-J", type=float,
                          help="J of the as-prepared state w.r.t. dry, for *_prepared columns")
        conv.add_argument("--water-content", type=float,
                          help="water volume fraction of the as-prepared gel (J = 1/(1 - w))")
        f.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="fixed values / start values (equilibrium: gel constants; "
                            "kinetics: forward-model settings)")
        f.add_argument("--out", help=f"output folder (default results/fit-{kind}/)")
        f.add_argument("--quiet", action="store_true", help="no progress output")
        if kind == "kinetics":
            f.add_argument("--scene", default="cylinder",
                           help="forward model: a scene or 'sphere' (1D, cheap); default cylinder")
            f.add_argument("--preset", help="scene preset (default: fast with the coarse "
                                            "settings of ngsgel.calibration.COARSE)")
            f.add_argument("--gel", help="fit.json of 'fit equilibrium' for N_Omega, chi, C_f_mM")
            f.add_argument("--fd-step", type=float, default=0.05,
                           help="finite-difference step in ln D (default 0.05)")
            f.add_argument("--max-runs", type=int, default=60,
                           help="limit on forward-model runs (default 60)")
        f.set_defaults(func=cmd_fit)
    return p


#: the commands that run under ``mpirun -np N``: a scene on a distributed mesh (run), or
#: parameter studies whose runs spread over the ranks (ngsgel.parallel)
MPI_COMMANDS = ("run", "phase-diagram", "stress", "bench", "fit")


def _check_mpi(command):
    """Under an MPI launcher with several ranks, only a scene's run (distributed) and the
    parameter studies (their runs spread over the ranks) run; any other command would run N
    times into one folder."""
    from .parallel import mpi_comm
    comm = mpi_comm()
    if comm is not None and command not in MPI_COMMANDS:
        raise ValueError(f"'{command}' does not run distributed yet; under mpirun -np "
                         f"{comm.size} only {', '.join(MPI_COMMANDS)} run (run '{command}' "
                         "without mpirun)")


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        try:
            _check_mpi(args.command)
            return args.func(args)
        except (ValueError, FileNotFoundError) as err:   # bad input: one line, exit code 2
            _stop(args, f"ngsgel {args.command}: error: {err}", 2)
            return 2
        except (RuntimeError, OSError) as err:   # a run that stopped (outputs so far are
            # kept), or a file that could not be written (it names it)
            _stop(args, f"ngsgel {args.command}: failed: {err}", 1)
            return 1
    except BaseException:
        _stop(args, None, 1)
        raise


def _stop(args, message, code):
    """Report an error; in a distributed run, end every rank (MPI_Abort with ``code``): the
    error may have reached only some of them, and the others would wait in a collective."""
    from .distributed import active
    comm = active()
    if message is not None:
        prefix = f"[rank {comm.rank}] " if comm is not None and comm.rank > 0 else ""
        print(prefix + message, file=sys.stderr, flush=True)
    if comm is not None:
        if message is None:
            import traceback
            traceback.print_exc()
        sys.stderr.flush()
        comm.Abort(code)


if __name__ == "__main__":
    sys.exit(main())
