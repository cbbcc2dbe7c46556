"""Writing files so that a failed write never loses the old file: write to a temporary
file in the same folder, flush it to disk, then rename it into place (``os.replace`` is
atomic on POSIX and Windows within one file system)."""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from .errors import InputError


def check_writable_folder(folder: str | Path, what: str = "output folder") -> Path:
    """``folder`` as a Path, created if missing, or an :class:`InputError` saying why it
    cannot hold files (it is a file, it is not writable, it cannot be created)."""
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise InputError(f"{what} {str(path)!r} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r} cannot be created: {exc.strerror or exc}") \
            from None
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".flexctrl-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r} is not writable: {exc.strerror or exc}") \
            from None
    return path


#: When this process started writing (stale temporary files are older than this).
_STARTED = time.time()


def _temp_pattern(name: str) -> re.Pattern:
    """Our temporary names for target ``name``: ``.NAME.<pid>.<random>.part`` (and the
    former ``.NAME.<random>.part``)."""
    return re.compile(rf"\.{re.escape(name)}\.(?:(\d+)\.)?[A-Za-z0-9_]{{8}}\.part")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_temporaries(folder: Path, name: str) -> None:
    """Remove temporary files a killed writer of ``folder/name`` left (kill -9 during a
    save): only regular files of our own naming, whose writer (the pid in the name) is
    gone - or, for names without a pid (flexctrl's former naming), older than this
    process."""
    pattern = _temp_pattern(name)
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match is None:
            continue
        pid = match.group(1)
        if pid is not None and (int(pid) == os.getpid() or _alive(int(pid))):
            continue
        with contextlib.suppress(OSError):
            info = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(info.st_mode) and (pid is not None or info.st_mtime < _STARTED):
                os.unlink(entry.path)


def resolve_target(target: str | Path, what: str = "output file") -> Path:
    """The file a write to ``target`` replaces: ``target`` itself, or, through a symbolic
    link, the file it points to (so the link stays a link). An :class:`InputError` naming
    it if that exists and is not a regular file (a device such as /dev/null, a FIFO, a
    socket, a folder): an atomic write would replace the node by a file."""
    target = Path(target)
    real = Path(os.path.realpath(target)) if target.is_symlink() else target
    try:
        info = os.stat(real)
    except FileNotFoundError:
        return real
    except OSError as exc:
        raise InputError(f"{what} {str(target)!r} cannot be examined: "
                         f"{exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        kind = ("a folder" if stat.S_ISDIR(info.st_mode)
                else "a character device" if stat.S_ISCHR(info.st_mode)
                else "a block device" if stat.S_ISBLK(info.st_mode)
                else "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode)
                else "a socket" if stat.S_ISSOCK(info.st_mode) else "not a regular file")
        through = f" (through the link to {str(real)!r})" if real != target else ""
        raise InputError(f"{what} {str(target)!r}{through} exists and is {kind}, not a "
                         f"regular file: flexctrl writes only regular files")
    return real


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path in ``target``'s folder to write to; on success it is renamed onto
    ``target`` (keeping an existing file's permissions), on any error it is removed and
    ``target`` is left as it was.

    A symbolic link is written through (the temporary file beside the file it points
    to), and a target that exists and is not a regular file (a device, a FIFO, a
    folder) is refused with an :class:`InputError` before anything is written.
    Temporary files a killed writer left for the same target are removed.

    Example::

        with atomic_path("run.npz") as tmp:
            np.savez(tmp, ...)
    """
    target = resolve_target(target)
    folder = target.parent if str(target.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(folder, target.name)
    fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.{os.getpid()}.",
                                suffix=".part")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        try:
            mode = target.stat().st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        resolve_target(target)  # still a regular file (or absent) just before the rename
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_atomically(target: str | Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(file)`` on a temporary binary file and rename it onto ``target``;
    returns ``target`` as a Path."""
    target = Path(target)
    with atomic_path(target) as tmp, open(tmp, "wb") as f:
        write(f)
    return target


def write_text_atomically(target: str | Path, text: str) -> Path:
    """``target.write_text(text)``, atomically."""
    return write_atomically(target, lambda f: f.write(text.encode()))
