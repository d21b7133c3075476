"""NGSolve's compiler for ``Compile(realcompile=True)``, found reliably and with its objects kept.

NGSolve compiles each realcompiled CoefficientFunction into two files and links them: a large
one with the generated code, identical from run to run for the same forms, and a small one
that holds this process's object addresses (``compiled_code_pointer``), different in every
process. It runs the wheel's ``ngscxx`` and ``ngsld`` by name from PATH; both are shell
scripts that start ``python3`` (NGSolve's config) on every call, ~0.5 s each.

:func:`use_cached_compiler` puts wrappers of the two first on PATH:

- ``ngscxx`` keeps each object of the generated code in a cache folder, under a hash of the
  source, the arguments and the real script (which holds the flags), and the NGSolve version:
  a later run of the same forms copies the object instead of compiling it (tens of seconds).
  The code names the addresses ``compiled_code_pointerN``, numbered on over the process's
  earlier realcompiles: both files are renumbered from 0 first, so that the same forms have
  the same code in every process (not only as a process's first forms);
- the address file (no ``#include``) is compiled with the plain C++ compiler, in milliseconds,
  its names hidden: each library then reads its own addresses, however many libraries of
  the same code a process loads;
- ``ngsld`` links with NGSolve's link arguments, found once here, without starting Python.

The wrappers run Python without ``site`` (``-S``): they need the standard library only, and
start 10 ms sooner, three times per compile.

A model structure whose pointwise forms compiled is marked by the fingerprint of its
expression trees (:func:`mark_compiled`): ``compile="auto"``, the default, takes the
compiled path where that mark is found.

The cache folder is ``NGSGEL_CACHE_DIR``, else ``$XDG_CACHE_HOME/ngsgel`` or
``~/.cache/ngsgel``. Objects are written to a temporary name and renamed, so that two runs
compiling at once never see a half-written object.
"""
import hashlib
import os
import shutil
import stat
import sys

_WRAPPER = '''#!{python} -S
# written by ngsgel._compiler: NGSolve's {name} with a cache of compiled objects
import hashlib, os, re, shutil, subprocess, sys
REAL, CACHE, CXX = {real!r}, {cache!r}, {cxx!r}
KEY, LINK = {key!r}, {link!r}


def canonical(code):
    """The code with its pointers numbered from 0: NGSolve numbers them on from every
    earlier realcompile of the process, which would make the same forms' code differ."""
    numbers = [int(n) for n in re.findall(rb"compiled_code_pointer(\\d+)", code)]
    if not numbers:
        return code
    first = min(numbers)
    return re.sub(rb"compiled_code_pointer(\\d+)",
                  lambda m: b"compiled_code_pointer%d" % (int(m.group(1)) - first), code)


def compile_object(args):
    src, out = args[args.index("-c") + 1], args[args.index("-o") + 1]
    with open(src, "rb") as f:
        code = canonical(f.read())
    with open(src, "wb") as f:
        f.write(code)
    if b"#include" not in code:
        # the addresses of this process (the same numbers as its code): nothing to cache;
        # hidden, so that another library's pointers of the same names never stand in
        sys.exit(subprocess.call([CXX, "-fPIC", "-fvisibility=hidden", "-c", src, "-o", out]))
    rest = [a for a in args if a not in (src, out)]
    digest = hashlib.sha256(code + repr(rest).encode() + KEY.encode()).hexdigest()
    kept = os.path.join(CACHE, digest + ".o")
    if os.path.exists(kept):
        shutil.copyfile(kept, out)
        return
    rc = subprocess.call([REAL] + args)
    if rc == 0:
        tmp = "%s.%d.tmp" % (kept, os.getpid())
        try:
            shutil.copyfile(out, tmp)
            os.replace(tmp, kept)
        except OSError:                      # a full disk: compiled, just not kept
            pass
    sys.exit(rc)


args = sys.argv[1:]
if {name!r} == "ngsld":
    sys.exit(subprocess.call([CXX] + LINK + args))
if "-c" in args and "-o" in args:
    compile_object(args)
else:
    sys.exit(subprocess.call([REAL] + args))
'''


def cache_dir():
    """The folder of compiled objects (``NGSGEL_CACHE_DIR``, else the user's cache folder)."""
    env = os.environ.get("NGSGEL_CACHE_DIR")
    if env:
        return env
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "ngsgel")


def _forms_dir():
    return os.path.join(cache_dir(), "forms")


def compiled_forms():
    """True where some realcompiled forms are marked in the cache folder (a quick test
    before a fingerprint is computed)."""
    try:
        return bool(os.listdir(_forms_dir()))
    except OSError:
        return False


def is_compiled(fingerprint):
    """True where forms of this fingerprint were compiled here (:func:`mark_compiled`)."""
    return os.path.exists(os.path.join(_forms_dir(), fingerprint))


def mark_compiled(fingerprint):
    """Mark the forms of ``fingerprint`` as compiled (their objects in the cache); a cache
    folder that cannot be written marks nothing."""
    path = os.path.join(_forms_dir(), fingerprint)
    if os.path.exists(path):
        return
    try:
        os.makedirs(_forms_dir(), exist_ok=True)
        _write_atomic(path, "compiled\n")
    except OSError:
        pass


def _write_atomic(path, text, executable=False):
    """Write ``text`` to a temporary name and rename it: a concurrent reader sees the old
    file or the whole new one."""
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write(text)
    if executable:
        os.chmod(tmp, os.stat(tmp).st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    os.replace(tmp, path)


def _interpreter_dir():
    """The folder of this Python (a venv's bin, where the wheel puts ngscxx and ngsld)."""
    return os.path.dirname(os.path.abspath(sys.executable))


def _real_tools():
    """The wheel's ngscxx and ngsld (beside the interpreter or on PATH, never the wrappers
    that :func:`use_cached_compiler` writes), or None."""
    search = [_interpreter_dir()] + [p for p in os.environ.get("PATH", "").split(os.pathsep)
                                     if os.path.abspath(p) != os.path.abspath(_bin_dir())]
    found = [shutil.which(name, path=os.pathsep.join(search)) for name in ("ngscxx", "ngsld")]
    return found if all(found) else None


def _bin_dir():
    return os.path.join(cache_dir(), "bin")


def _cxx():
    """The C++ compiler the wheel's scripts call (a gcc toolset where installed, else c++)."""
    toolset = "/opt/rh/gcc-toolset-14/root/usr/bin/g++"
    return toolset if os.path.exists(toolset) else shutil.which("c++")


def use_cached_compiler():
    """Put the caching ``ngscxx``/``ngsld`` first on PATH (and the interpreter's folder after
    them: the real scripts start its ``python3``); True where a compiler is found, else
    False (then nothing changes)."""
    tools, cxx = _real_tools(), _cxx()
    if tools is None or cxx is None:
        return False
    import ngsolve
    import ngsolve.config as config
    real_cxx, real_ld = tools
    with open(real_cxx, "rb") as f:
        key = hashlib.sha256(f.read() + ngsolve.__version__.encode()).hexdigest()
    objects, bindir = os.path.join(cache_dir(), "objects"), _bin_dir()
    here = _interpreter_dir()
    try:
        os.makedirs(objects, exist_ok=True)
        os.makedirs(bindir, exist_ok=True)
    except OSError:                       # no cache folder: the wheel's scripts, uncached
        os.environ["PATH"] = here + os.pathsep + os.environ.get("PATH", "")
        return True
    link = config.get_link_lib_args().split()
    for name, real in (("ngscxx", real_cxx), ("ngsld", real_ld)):
        text = _WRAPPER.format(python=sys.executable, name=name, real=real, cache=objects,
                               cxx=cxx, key=key, link=link)
        path = os.path.join(bindir, name)
        if not os.path.exists(path) or open(path).read() != text:
            _write_atomic(path, text, executable=True)
    parts = [p for p in os.environ.get("PATH", "").split(os.pathsep) if p not in (bindir, here)]
    os.environ["PATH"] = os.pathsep.join([bindir, here] + parts)
    return True
