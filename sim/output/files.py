"""Atomic writes: a file appears under its final name only once it is complete.

Every file is first written under a temporary name in its final directory (``TEMP_NAME``:
``.NAME.XXXXXXXX.tmp``, for meshes with the format's extension after it) and then renamed into
place. Temporary files get the permissions an ordinary ``open`` would give (0666 less the umask),
not ``mkstemp``'s 0600, so the renamed file honours the umask.
"""
from __future__ import annotations

import errno
import json
import os
import re
import tempfile
import threading

TEMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")
"""The names ``temp_path_for`` makes (``tempfile.mkstemp`` puts 8 characters before ``.tmp``; a mesh
writer appends its format's extension); ``sim.runner`` removes only files of this form."""

_umask_lock = threading.Lock()


def umask() -> int:
    """The process's umask, read without changing it where Linux tells it (/proc), else set and
    restored under a lock."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        old = os.umask(0o022)
        os.umask(old)
    return old


def temp_path_for(path: str) -> str:
    """A fresh temporary name in the same directory (so the final rename is atomic), created empty
    with mode 0666 less the umask."""
    d, base = os.path.split(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=".tmp", dir=d)
    try:
        os.fchmod(fd, 0o666 & ~umask())
    finally:
        os.close(fd)
    return tmp


def commit(tmp: str, path: str) -> None:
    os.replace(tmp, path)


def remove_quietly(*paths: str) -> None:
    """Remove files that may or may not exist (temporary files after a failed write)."""
    for p in paths:
        try:
            os.remove(p)
        except FileNotFoundError:
            pass
        except OSError:
            pass


def write_json(path: str, data) -> None:
    tmp = temp_path_for(path)
    try:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


FULL_BYTES = 1 << 20
"""A file system with less than this left after a library's write is taken to be full (the write
failed)."""


def check_written(tmp: str, path: str, expect_data: bool = True, writer: str = "the writer") -> None:
    """For writers that do not report a failed write (OpenVDB, USD's crate files): on a full disk
    or past the file size limit (ulimit -f) they leave a truncated file and return. The two causes
    are tested for directly: a file that reached the size limit, a file system left (nearly) full.
    Either raises OSError (EFBIG, ENOSPC) naming ``path``; so does an empty file where data was
    written (EIO)."""
    import resource

    size = os.path.getsize(tmp)
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if limit != resource.RLIM_INFINITY and size >= limit:
        raise OSError(errno.EFBIG, f"{os.strerror(errno.EFBIG)}; the file size limit (ulimit -f) is {limit} bytes",
                      path)
    st = os.statvfs(os.path.dirname(os.path.abspath(tmp)))
    free = (st.f_bfree if os.geteuid() == 0 else st.f_bavail) * st.f_frsize
    if free < FULL_BYTES:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)
    if expect_data and size == 0:
        raise OSError(errno.EIO, f"{writer} wrote an empty file", path)


def temp_path_with_extension(path: str) -> str:
    """A fresh temporary name as ``temp_path_for`` makes, with ``path``'s extension after it (for
    writers that choose the format by the extension: USD); the name is reserved by an empty file."""
    base = temp_path_for(path)
    tmp = base + os.path.splitext(path)[1]
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        os.close(fd)
    finally:
        remove_quietly(base)
    return tmp


def write_text(path: str, text: str) -> None:
    """``text`` (UTF-8) into ``path`` atomically (OSError on a failed write, the temporary removed)."""
    tmp = temp_path_for(path)
    try:
        try:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as e:
            if e.filename is None:  # a failed write names no file: name the one being written
                raise OSError(e.errno, e.strerror, path) from None
            raise
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise
