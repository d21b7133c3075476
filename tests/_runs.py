"""What the tests of interrupted runs share (tests/test_resume.py, tests/test_faults.py): the
command of a scene's run, its rows so far, and the comparison of a resumed folder with an
uninterrupted one; and runs of ``ngsgel run`` in processes forked from a server that has
imported ngsgel once (``forked``: ~0.3 s to start instead of ~2 s), to be killed."""
import json
import multiprocessing
import os
import sys

from ngsgel.vtk import read_pvd

RUN_TIME = {"wall_s", "cpu_s", "resumes", "fd_wall_s"}


def command(scene, out, sets):
    """``python -m ngsgel run SCENE --preset fast --out OUT --quiet --set ...``."""
    cmd = [sys.executable, "-m", "ngsgel", "run", scene, "--preset", "fast", "--out", str(out),
           "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    return cmd


def rows(path):
    """The number of lines after the header (-1: no file yet)."""
    try:
        with open(path) as f:
            return sum(1 for _ in f) - 1
    except FileNotFoundError:
        return -1


def files(folder):
    return sorted(os.path.relpath(os.path.join(r, f), folder)
                  for r, _, fs in os.walk(folder) for f in fs)


def without_run_time(value):
    if isinstance(value, dict):
        return {k: without_run_time(v) for k, v in value.items() if k not in RUN_TIME}
    if isinstance(value, list):
        return [without_run_time(v) for v in value]
    return value


def same_outputs(full, other, resumes=1):
    """The folders hold the same files with the same contents: byte for byte, JSON up to
    the run-time fields (``other``'s job resumed ``resumes`` times), the checkpoint files
    (the resume state itself) and run.json (the command line) aside; the .pvd time stamps
    strictly increase. Returns the number of files compared."""
    assert files(full) == files(other)
    for name in files(full):
        a, b = full / name, other / name
        if os.path.basename(name).startswith("checkpoint.") or name == "run.json":
            continue
        if name.endswith(".json"):
            ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
            assert without_run_time(ja) == without_run_time(jb), name
            if name == "summary.json":        # the job's
                assert ja["resumes"] == 0 and jb["resumes"] == resumes, name
                assert jb["wall_s"] > 0 and jb["cpu_s"] > 0
        else:
            assert a.read_bytes() == b.read_bytes(), name
    for pvd in [n for n in files(other) if n.endswith(".pvd")]:
        stamps = [t for t, _ in read_pvd(str(other / pvd))]
        assert all(t1 > t0 for t0, t1 in zip(stamps, stamps[1:])), (pvd, stamps)
    return len(files(full))


# ------------------------------------------------------------------------ forked runs
_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        _CONTEXT = multiprocessing.get_context("forkserver")
        _CONTEXT.set_forkserver_preload(["ngsgel.cli", "ngsgel.scenes.constrained",
                                         "ngsgel.scenes.beam", "matplotlib.pyplot", "_runs"])
    return _CONTEXT


def _main(argv, log, env, fsize):
    """A forked child: ``ngsgel <argv>`` with stdout and stderr to ``log``, ``env`` set
    and the file-size limit ``fsize`` (bytes, as ``ulimit -f``)."""
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.environ.update(env or {})
    if fsize is not None:
        import resource
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    from ngsgel import cli
    sys.exit(cli.main(argv))


def forked(argv, log, env=None, fsize=None):
    """A started process running ``ngsgel <argv>`` (``multiprocessing.Process``: ``pid``,
    ``kill()``, ``join()``, ``exitcode``, -9 when SIGKILLed); its output goes to ``log``."""
    p = _context().Process(target=_main, args=(list(argv), str(log), env, fsize))
    p.start()
    return p


def run_forked(argv, log, env=None, fsize=None, timeout=300):
    """``forked`` to its end: (exit code, its output)."""
    p = forked(argv, log, env, fsize)
    p.join(timeout)
    assert p.exitcode is not None, f"ngsgel {argv} did not end in {timeout} s"
    return p.exitcode, open(log).read()
