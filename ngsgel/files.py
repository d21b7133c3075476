"""Writing a run's files so that no fault corrupts them (issue 23, point 3).

- :func:`atomic_file` / :func:`atomic_write`: a whole file through a temporary beside it and a
  rename, so that a reader, or a run killed mid-write, sees the old file or the new one, never
  a part of one. A write that fails removes its temporary and raises :class:`OutputError`.
- :class:`OutputError`: a file could not be written (full disk, the file-size limit of
  ``ulimit -f``, permissions); the message names the file and the OS error.
- :class:`FolderLock`: one live run per output folder, an exclusive ``flock`` on
  ``DIR/.ngsgel.lock`` held for the run's life. The kernel drops it when the process dies, so a
  killed run leaves no stale lock; taking it removes the temporaries a killed run left.
- :func:`fault`: a testing hook. ``NGSGEL_FAULT=EXT:N`` (e.g. ``csv:40``, ``vtu:3``,
  ``npz:2``) SIGKILLs this process in the middle of its N-th write of a file ending in
  ``.EXT`` (a whole file, or a row appended to series.csv): half of the write is on disk, the
  temporary not yet renamed. tests/test_faults.py kills runs so and resumes them.
"""
import contextlib
import errno
import fcntl
import os
import re
import signal

from .distributed import output

LOCK_NAME = ".ngsgel.lock"
_TEMPORARY = re.compile(r"\.tmp(\d+)(\.npz)?$")     # (.npz: the temporaries of older versions)


class OutputError(RuntimeError):
    """A file of the run could not be written; ``path``: the file, ``errno``: the OS error."""

    def __init__(self, path, err):
        self.path, self.errno = path, getattr(err, "errno", None)
        name = errno.errorcode.get(self.errno, "")
        why = getattr(err, "strerror", None) or str(err)
        super().__init__(f"cannot write {path}: {why}" + (f" ({name})" if name else ""))


class FolderInUse(ValueError):
    """Another live run holds the output folder's lock."""


def temporary(path):
    """The temporary that an atomic write of ``path`` by this process goes through."""
    return f"{path}.tmp{os.getpid()}"


@contextlib.contextmanager
def atomic_file(path, mode="w", **open_kw):
    """``with atomic_file(path) as f:`` write ``f``; at the end of the block ``path`` is
    replaced by what was written, at once. ``os.devnull`` (``ngsgel.distributed.output``
    of a job's file on the ranks > 0 of a distributed session): written there, as it is.
    Errors: :class:`OutputError`."""
    if path == os.devnull:
        with open(path, mode, **open_kw) as f:
            yield f
        return
    tmp = temporary(path)
    try:
        with open(tmp, mode, **open_kw) as f:
            yield f
        fault(path, tmp)
        os.replace(tmp, path)
    except OSError as err:
        _remove(tmp)
        raise OutputError(path, err) from err
    except BaseException:
        _remove(tmp)
        raise


def atomic_write(path, text):
    """Write ``text`` to ``path`` atomically (:func:`atomic_file`)."""
    with atomic_file(path) as f:
        f.write(text)


def save_figure(fig, path, **kw):
    """``fig.savefig(path, **kw)``, atomically (a figure is rewritten whole when a job
    resumes); by rank 0 of a distributed session."""
    with atomic_file(output(path), "wb") as f:
        fig.savefig(f, format=os.path.splitext(path)[1][1:], **kw)


def _remove(path):
    with contextlib.suppress(OSError):
        os.remove(path)


# ------------------------------------------------------------------------------ faults
_WRITES = {}        # extension -> writes so far in this process (the hook's count)


def fault(path, written, start=0):
    """The testing hook (module doc): if ``NGSGEL_FAULT`` asks for this write of ``path``,
    cut ``written`` (the file just written and flushed, from byte ``start`` on) to half of
    what this write added and SIGKILL this process."""
    spec = os.environ.get("NGSGEL_FAULT")
    if not spec:
        return
    ext = os.path.splitext(path)[1][1:]
    _WRITES[ext] = _WRITES.get(ext, 0) + 1
    where, _, n = spec.partition(":")
    if where == ext and _WRITES[ext] == int(n):
        size = os.path.getsize(written)
        os.truncate(written, start + (size - start) // 2)
        os.kill(os.getpid(), signal.SIGKILL)


# ------------------------------------------------------------------------------ the lock
_HELD = {}          # real path of a folder -> [lock file descriptor, depth], this process's


class FolderLock:
    """``with FolderLock(folder):`` this process is the only live run writing ``folder``
    (reentrant: a job and its main run take it both). ``enabled=False``: a no-op (the
    ranks > 0 of a distributed run, which write no folder of their own).
    :class:`FolderInUse` (a ValueError) when another live process holds it."""

    def __init__(self, folder, enabled=True):
        self.folder, self.enabled = folder, enabled and bool(folder)

    def __enter__(self):
        if self.enabled:
            _acquire(self.folder)
        return self

    def __exit__(self, *exc):
        if self.enabled:
            _release(self.folder)
        return False


def _acquire(folder):
    key = os.path.realpath(folder)
    if key in _HELD:
        _HELD[key][1] += 1
        return
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, LOCK_NAME)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise FolderInUse(f"output folder {folder} is in use by a live run (process "
                              f"{holder} holds {path}): wait for it to end, or write to "
                              "another folder") from None
        # its last holder may have removed the file between our open and our lock
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _HELD[key] = [fd, 1]
    remove_stale_temporaries(folder)


def _release(folder):
    key = os.path.realpath(folder)
    entry = _HELD[key]
    entry[1] -= 1
    if entry[1] == 0:
        del _HELD[key]
        _remove(os.path.join(folder, LOCK_NAME))     # while still holding it (see _acquire)
        os.close(entry[0])


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder):
    """Remove the temporaries of atomic writes (:func:`temporary`) in ``folder`` and its
    ``vtk/`` whose process is dead (a run killed mid-write). Returns their paths."""
    removed = []
    for sub in (folder, os.path.join(folder, "vtk")):
        if not os.path.isdir(sub):
            continue
        for name in os.listdir(sub):
            m = _TEMPORARY.search(name)
            if m and not _alive(int(m.group(1))):
                _remove(os.path.join(sub, name))
                removed.append(os.path.join(sub, name))
    return removed
