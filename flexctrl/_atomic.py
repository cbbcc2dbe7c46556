"""Writing files so that a failed write never loses the old file: write to a temporary
file in the same folder, flush it to disk, then rename it into place (``os.replace`` is
atomic on POSIX and Windows within one file system)."""

from __future__ import annotations

import contextlib
import os
import tempfile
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


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path in ``target``'s folder to write to; on success it is renamed onto
    ``target`` (keeping an existing file's permissions), on any error it is removed and
    ``target`` is left as it was.

    Example::

        with atomic_path("run.npz") as tmp:
            np.savez(tmp, ...)
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".part")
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
