"""flexctrl's C++ core: two hot paths without their Python glue, built once per machine.

* ``Rk4Core``, the RK4 step of :class:`~flexctrl.sim.plant.PinocchioPlant`: in Python
  most of a control period went to the glue between its four ABA calls (about 20 us
  of 26 for the paper robot); in C++ the same arithmetic around the same Pinocchio ABA
  takes a few microseconds.
* ``StateKernel``, what :class:`~flexctrl.state.RobotState` reads from Pinocchio at one
  state (``computeAllTerms``, the end-tip frame's Jacobian, placement and classical
  acceleration, the centres of mass) in one call, packed into one vector: the same
  library functions, so the same numbers bit for bit.

Both live in ``cpp/native.cpp``. It is compiled against the Pinocchio that is
installed - the one whose ``pin.Model`` objects it receives, so the two always agree -
on first use, with the system's C++ compiler, into a cache folder (``$FLEXCTRL_CACHE``
or ``~/.cache/flexctrl``), keyed by the source and the Python, NumPy and Pinocchio
versions; later processes load it in milliseconds. Where it cannot be built (no
compiler, headers missing) the Python code runs instead and says so once (a
:class:`NativeCoreWarning`); ``FLEXCTRL_NATIVE=0`` turns it off. The build needs
``g++`` (or ``$CXX``) and the Eigen headers of the ``cmeel-eigen`` package, a
dependency of flexctrl.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.metadata
import importlib.util
import os
import shutil
import signal
import stat
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin

from ._atomic import write_text_atomically

MODULE_NAME = "flexctrl_native"
SOURCE = Path(__file__).with_name("cpp") / "native.cpp"
#: compile definitions Pinocchio's CMake targets export to their users
_PINOCCHIO_DEFINES = ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "BOOST_MPL_LIMIT_LIST_SIZE=30",
                      "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                      "BOOST_FUSION_INVOKE_MAX_ARITY=12")


class NativeCoreWarning(UserWarning):
    """The C++ core could not be built or loaded; the Python code runs instead."""


class NativeBuildError(RuntimeError):
    """Why the C++ core could not be built (the compiler's message included)."""


_loaded: ModuleType | None = None
_failure: str | None = None


def enabled() -> bool:
    """Whether the C++ core may be used (``FLEXCTRL_NATIVE`` is not ``0``; ``rebuild``
    retries a build that failed before)."""
    return os.environ.get("FLEXCTRL_NATIVE", "1").strip().lower() not in ("0", "false", "no",
                                                                           "off")


def cache_dir() -> Path:
    """Where built cores are kept."""
    root = os.environ.get("FLEXCTRL_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "flexctrl"


def _prefix() -> Path:
    """The cmeel prefix the installed Pinocchio lives in (headers and libraries)."""
    path = Path(pin.__file__).resolve()
    for parent in path.parents:
        if parent.name == "cmeel.prefix":
            return parent
    raise NativeBuildError(f"cannot find Pinocchio's headers: {path} is not inside a "
                           f"cmeel.prefix (the layout of the 'pin' wheel)")


def _eigen_include(prefix: Path) -> Path:
    for candidate in (prefix / "include" / "eigen3", Path("/usr/include/eigen3")):
        if (candidate / "Eigen" / "Core").is_file():
            return candidate
    raise NativeBuildError("the Eigen headers are missing: pip install cmeel-eigen")


#: compiler flags besides the paths (part of the build key)
_FLAGS = ("-O2", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden",
          *(f"-D{d}" for d in _PINOCCHIO_DEFINES))


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return ""


def build_key() -> str:
    """What a built core depends on: its source and flags, Python, NumPy, Pinocchio and
    eigenpy (whose library has no version in its name), and where they are installed."""
    h = hashlib.sha256(SOURCE.read_bytes())
    for part in (sys.version, sysconfig.get_config_var("EXT_SUFFIX") or "", np.__version__,
                 pin.__version__, _version("eigenpy"), str(_prefix()), *_FLAGS):
        h.update(part.encode())
    return h.hexdigest()[:16]


def compile_command(output: Path) -> list[str]:
    """The compiler call that builds the core into ``output``."""
    prefix = _prefix()
    include = prefix / "include"
    lib = prefix / "lib"
    python_lib = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    if not any(lib.glob(f"lib{python_lib}.so*")):
        raise NativeBuildError(f"lib{python_lib}.so is missing from {lib}")
    given = os.environ.get("CXX")
    cxx = shutil.which(given) if given else shutil.which("g++") or shutil.which("c++")
    if not cxx:
        raise NativeBuildError(f"CXX={given!r} is not a program on this machine" if given
                               else "no C++ compiler (g++ or $CXX) on this machine")
    return [cxx, *_FLAGS, f"-I{include}", f"-I{_eigen_include(prefix)}", f"-I{np.get_include()}",
            f"-I{sysconfig.get_paths()['include']}",
            str(SOURCE), "-o", str(output),
            f"-L{lib}", "-lpinocchio_default", f"-l{python_lib}", "-leigenpy",
            f"-Wl,-rpath,{lib}"]


def _check_private(path: Path) -> None:
    """Refuse a cache folder or library someone else could have written: it must be no
    symbolic link, belong to this user and be writable by no one else (a library is
    code we run); the folder above it must belong to this user or root and be writable
    by no one else unless it is sticky (as /tmp)."""
    for item, strict in ((path, True), (path.parent, False)):
        info = item.lstat()
        mode = info.st_mode
        owner_ok = info.st_uid == os.getuid() or (not strict and info.st_uid == 0)
        others_write = mode & (stat.S_IWGRP | stat.S_IWOTH)
        if stat.S_ISLNK(mode) or not owner_ok or (
                others_write and (strict or not mode & stat.S_ISVTX)):
            raise NativeBuildError(
                f"{item} is not private to this user (owner uid {info.st_uid}, mode "
                f"{stat.filemode(mode)}): flexctrl loads only a core it built itself; "
                f"set FLEXCTRL_CACHE to a folder of your own")


def _compile(command: list[str], tmpdir: Path, timeout: float = 900.0) -> tuple[int, str]:
    """Run the compiler in a process group of its own, its temporary files in ``tmpdir``.
    On any exception here (Ctrl-C, the SIGTERM handler below, the timeout) the whole
    group is stopped (SIGTERM, then SIGKILL after 2 s). A process killed outright
    (SIGKILL) cannot stop it: the compiler then finishes its file and exits, and the next
    build removes what it wrote."""
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, env=env)
    previous = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM's default would end this process and leave the compiler running
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        _, stderr = proc.communicate(timeout=timeout)
    except BaseException:
        _stop_group(proc)
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if proc.stderr is not None:
            proc.stderr.close()
    return proc.returncode, stderr


def _raise_terminated(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _stop_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 2.0), (signal.SIGKILL, None)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _digest(path: Path) -> str:
    """``"<sha256> <size>"`` of a file (what a build records beside its library)."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return f"{h.hexdigest()} {size}"


def _check_library(path: Path) -> str | None:
    """Why the file a compiler wrote is not a shared library (None if it looks like
    one): missing, empty, or without the ELF header."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError as exc:
        return f"it cannot be read ({exc.strerror or exc})"
    if size == 0:
        return "it is empty"
    if sys.platform.startswith("linux") and head != b"\x7fELF":
        return f"it is not a shared library (starts with {head!r}, not an ELF header)"
    return None


def _trusted(target: Path, record: Path) -> bool:
    """Whether ``target`` is the library a build recorded in ``record`` (same SHA-256
    and size): a truncated or altered library is never loaded (loading a truncated one
    kills the process with a bus error)."""
    try:
        return record.read_text().strip() == _digest(target)
    except OSError:
        return False


def build(folder: Path | None = None) -> Path:
    """Compile the core into the cache (once; other processes wait on a lock) and
    return the library's path. Raises :class:`NativeBuildError` with the reason.

    The folder is created private (mode 0700) and must stay so. The compiler writes to
    a temporary name renamed into place and keeps its own temporary files in the cache,
    so a failed or interrupted build leaves no half-written library, and the next build
    removes what an interrupted one left. A failed build is remembered (a ``.failed``
    file with the compiler's message, for the same build key), so later processes fall
    back at once; delete it, or set ``FLEXCTRL_NATIVE=rebuild``, to try again."""
    try:
        import fcntl
    except ImportError:
        raise NativeBuildError(f"building the core is not supported on {sys.platform}") \
            from None
    folder = (cache_dir() if folder is None else Path(folder)) / "native"
    key = build_key()
    target = folder / f"{MODULE_NAME}-{key}{sysconfig.get_config_var('EXT_SUFFIX')}"
    failed = folder / f".{MODULE_NAME}-{key}.failed"
    record = folder / f".{target.name}.sha256"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as exc:
        raise NativeBuildError(f"cannot create the cache folder {folder}: {exc}") from None
    _check_private(folder)
    rebuild = os.environ.get("FLEXCTRL_NATIVE", "").strip().lower() == "rebuild"
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one process compiles, the others wait
        if rebuild:  # asked for: whatever the cache holds
            for stale in (target, record, failed):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()
        if target.is_file() or target.is_symlink():
            try:
                _check_private(target)
                if _trusted(target, record):
                    return target
                print(f"flexctrl: the cached C++ core {target} is not the library that was "
                      f"built (truncated, altered or unrecorded): building it again",
                      file=sys.stderr, flush=True)
            except NativeBuildError:  # e.g. built group-writable: rebuild it privately
                pass
            target.unlink()
        if failed.is_file() and not rebuild:
            raise NativeBuildError(f"{failed.read_text().strip()} (an earlier build; "
                                   f"FLEXCTRL_NATIVE=rebuild or deleting {failed} retries)")
        for stale in (*folder.glob(f".{MODULE_NAME}-*.tmp"), *folder.glob(".build-*")):
            with contextlib.suppress(OSError):  # left by an interrupted build
                shutil.rmtree(stale) if stale.is_dir() else stale.unlink()
        for legacy in folder.glob("flexctrl_rk4_plant-*"):  # the core's former name
            with contextlib.suppress(OSError):
                legacy.unlink()
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
        os.close(fd)
        tmpdir = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
        try:
            command = compile_command(Path(tmp))
            print("flexctrl: building its C++ core once for this machine (about 30 s)...",
                  file=sys.stderr, flush=True)
            started = time.perf_counter()
            returncode, stderr = _compile(command, tmpdir)
            if returncode != 0:
                errors = [line for line in stderr.splitlines() if "error" in line]
                message = "the compiler failed: " + "\n".join(
                    (errors or stderr.splitlines() or ["(no message)"])[:5])
                with contextlib.suppress(OSError):
                    write_text_atomically(failed, message + "\n")
                raise NativeBuildError(message)
            bad = _check_library(Path(tmp))
            if bad is not None:
                message = (f"the compiler {command[0]} exited with status 0 but did not write "
                           f"the library: {bad}")
                with contextlib.suppress(OSError):
                    write_text_atomically(failed, message + "\n")
                raise NativeBuildError(message)
            os.chmod(tmp, 0o700)
            digest = _digest(Path(tmp))
            os.replace(tmp, target)  # atomic: never a half-written library
            write_text_atomically(record, digest + "\n")
            print(f"flexctrl: C++ core built in {time.perf_counter() - started:.0f} s "
                  f"({target})", file=sys.stderr, flush=True)
            with contextlib.suppress(FileNotFoundError):
                failed.unlink()
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            shutil.rmtree(tmpdir, ignore_errors=True)
    return target


def load() -> ModuleType | None:
    """The core's module, building it if needed; None (with one
    :class:`NativeCoreWarning` per process saying why) when it cannot be had."""
    global _loaded, _failure
    if _loaded is not None:
        return _loaded
    if not enabled() or _failure is not None:
        return None
    try:
        path = build()
        loader = importlib.machinery.ExtensionFileLoader(MODULE_NAME, str(path))
        spec = importlib.util.spec_from_file_location(MODULE_NAME, path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except (NativeBuildError, OSError, ImportError, subprocess.SubprocessError) as exc:
        _failure = f"{type(exc).__name__}: {exc}"
        # reported as flexctrl's, not as a line deep inside it
        warnings.warn_explicit(
            f"flexctrl's C++ core is unavailable, the Python code runs instead (same "
            f"results, slower; FLEXCTRL_NATIVE=0 chooses it without this warning): {_failure}",
            NativeCoreWarning, filename="flexctrl", lineno=0, module="flexctrl.native")
        return None
    _loaded = module
    return module


def failure() -> str | None:
    """Why :func:`load` returned None in this process, if it did."""
    return _failure
