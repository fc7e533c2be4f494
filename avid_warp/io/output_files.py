"""Output files kept safe: checks before a run, free space, space reservation, write errors.

Shared by every sink that writes a file (the HDF5 recorder, the USD stage): the file's folder is
checked before the run (missing, read-only), an existing file is never replaced without the caller's
consent, a write failure becomes an ``OutputError`` naming the file, the row and the rows kept, and a
file whose write failed inside HDF5 is never touched again (see ``never_release``).
"""

import errno
import os
import re
import shutil

def require_h5py():
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - h5py is a declared dependency
        raise ImportError("the HDF5 recorder needs h5py: pip install h5py") from exc
    return h5py


class OutputError(OSError):
    """Writing an output file failed (disk full, file-size limit, I/O error...): an ``OSError`` with
    the system's ``errno`` and ``strerror``, ``filename`` (the file), ``row`` (the output row being
    written, None outside a row), ``rows_kept`` (complete rows in the file) and ``intact`` (False when
    HDF5 itself failed mid-write: the file may then be unreadable)."""

    def __init__(self, code, strerror, filename, *, what, row=None, t=None, rows_kept=0, intact=True):
        super().__init__(code, strerror, filename)
        self.what, self.row, self.t, self.rows_kept, self.intact = what, row, t, rows_kept, intact

    def __str__(self):
        where = self.what if self.row is None else f"{self.what} {self.row} (t = {self.t:.6g} s)"
        text = f"writing {where} of {self.filename!r} failed: [Errno {self.errno}] {self.strerror}"
        if self.row is not None:
            text += f"; {self.rows_kept} complete row(s) before it"
        if not self.intact:
            text += "; HDF5 failed inside its own write, so the file may be unreadable"
        return text


_KNOWN_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO)


def os_error(exc):
    """(errno, strerror) of an OSError, or of the error text h5py (RuntimeError with HDF5's "errno = N")
    or pxr (Tf.ErrorException naming the system's message) raise."""
    if isinstance(exc, OSError) and exc.errno is not None:
        return exc.errno, exc.strerror or os.strerror(exc.errno)
    text = str(exc)
    found = re.search(r"errno = (\d+)", text)
    if found:
        code = int(found.group(1))
        return code, os.strerror(code)
    for code in _KNOWN_ERRNOS:
        if os.strerror(code) in text:
            return code, os.strerror(code)
    first = next((line.strip() for line in text.splitlines() if line.strip()), "no message")
    return errno.EIO, f"{type(exc).__name__}: {first[:300]}"


def partial_path(path):
    """Where a run writes while the earlier file at ``path`` is kept: run.h5 -> run.partial.h5."""
    stem, ext = os.path.splitext(os.fspath(path))
    return f"{stem}.partial{ext}"


def check_output_path(path, *, what="path", overwrite=False, force="overwrite=True"):
    """Check an output file before anything is written; returns its absolute path.

    ValueError: the folder is missing or not writable (read-only file system, permissions), or ``path``
    is a folder. FileExistsError: ``path`` exists and ``overwrite`` is False (``force`` names the switch
    that allows it in the message). ``what`` names the argument in the messages.
    """
    full = os.path.abspath(os.fspath(path))
    folder = os.path.dirname(full)
    if not os.path.isdir(folder):
        raise ValueError(f"{what}: folder does not exist: {folder!r}")
    if os.path.isdir(full):
        raise ValueError(f"{what} is a folder, not a file: {full!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{what}: folder is not writable (read-only file system or permissions): {folder!r}")
    if os.path.lexists(full) and not overwrite:
        raise FileExistsError(errno.EEXIST, f"{what} exists: {full!r}; pass {force} to replace it (the old "
                                            f"file is kept until the new run completes)", full)
    return full


def same_file(a, b):
    """Whether paths ``a`` and ``b`` name one file (symbolic and hard links included)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def remove_stale(path):
    """Unlink a leftover of an earlier run (a reader holding it keeps its copy); never truncate it."""
    if os.path.lexists(path):
        os.remove(path)



def format_bytes(n):
    """``n`` bytes as text: 512 B, 3.4 MiB, 1.2 GiB."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024.0 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" or n >= 999.5 else f"{n:.3g} {unit}"  # 1020 KiB, not 1.02e+03
        n /= 1024.0
    return f"{n:.3g} TiB"  # pragma: no cover


def check_free_space(path, need, *, what="path"):
    """OSError (ENOSPC) with the numbers when ``need`` bytes will not fit on ``path``'s file system."""
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    free = shutil.disk_usage(folder).free
    if need > free:
        raise OSError(errno.ENOSPC, f"{what}: the output needs about {format_bytes(need)} but only "
                                    f"{format_bytes(free)} are free on the file system of {folder!r}", folder)
    return free


def reserve_space(fd, start, end):
    """Allocate the bytes [start, end) of file ``fd`` (posix_fallocate); False where the file system
    cannot (the reservation is then skipped); OSError (ENOSPC, EFBIG, ...) when the space is not there."""
    if end <= start:
        return True
    if not hasattr(os, "posix_fallocate"):  # e.g. macOS
        return False
    try:
        os.posix_fallocate(fd, start, end - start)
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL, errno.ENODEV):
            return False
        raise
    return True


# HDF5 objects of files whose write failed inside the library. HDF5 frees part of a dataset when its
# close fails (the flush of its chunk cache) but keeps the dataset's id, and closes that id again when
# the library shuts down at process exit: a use after free, the segmentation fault seen on a full disk.
# So after such a failure nothing of the file is ever closed by Python: every dataset was kept open
# since the file was made (transient ids of it close without a flush then), and the file and those
# datasets are kept alive for good, leaving the only close to HDF5's own shutdown.
_BROKEN_FILES = []


def never_release(objects):
    """Keep h5py objects alive until the process ends (past interpreter shutdown: a reference is leaked)."""
    import ctypes

    for obj in objects:
        if obj is not None:
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
            _BROKEN_FILES.append(obj)


__all__ = ["OutputError", "check_output_path", "check_free_space", "format_bytes", "partial_path", "os_error",
           "remove_stale", "reserve_space", "same_file", "never_release", "require_h5py"]
