"""Safe output files: write to a temporary file in the target folder, then move it into place.

* The temporary is ``.NAME.PID-HOST-RANDOM.tmp`` beside the target (``NAME`` shortened if the
  whole would exceed the file system's name limit), created ``0600``; it gets the target's
  mode (and owner, where permitted) if it replaces one, else ``0666 & ~umask``.
* Without ``overwrite`` the temporary is hard-linked into place, which fails if the target
  appeared meanwhile: of two writers of the same new file, exactly one succeeds.
* An exception, Ctrl-C (SIGINT), SIGTERM or SIGHUP while writing removes the temporary (the
  signal then has its usual effect); temporaries left by processes that died otherwise
  (SIGKILL, a power cut) are removed by the next write into that folder.
* An existing target that is not a regular file (a device, a FIFO, a socket) is never
  replaced, even with ``overwrite``.
* A full disk, a file-size limit, a read-only file system, a name too long, a symlink loop:
  an :class:`~motionstyle.errors.OutputError` naming the output and the reason.
* :data:`STDOUT` (``-o -`` on the command line) is written to a temporary file first too, and
  copied to standard output once complete: a failure sends nothing down the pipe.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import shutil
import socket
import stat
import sys
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

from .. import signals
from ..errors import OutputError

# write errors that are about the output whoever raised them (the body of atomic_write included)
_FULL = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS}
_TEMPORARY = re.compile(r"\..*\.(?P<pid>[0-9]+)-(?P<host>[0-9a-f]{6})-[0-9a-z]{8}\.tmp")
_HOST = hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:6]


class Stdio(os.PathLike):
    """Standard input or output where a path is expected (``-`` on the command line).

    Readers open it as ``/dev/stdin`` (POSIX systems), :func:`atomic_write` writes it to
    standard output, and messages name it ``<stdin>`` or ``<stdout>``.

    >>> print(STDIN, STDOUT.name, repr(STDOUT.suffix))
    <stdin> stdout ''
    """

    suffix = ""

    def __init__(self, name: str) -> None:
        self.name = self.stem = name

    def __fspath__(self) -> str:
        return f"/dev/{self.name}"

    def __str__(self) -> str:
        return f"<{self.name}>"

    def __repr__(self) -> str:
        return f"Stdio({self.name!r})"


STDIN, STDOUT = Stdio("stdin"), Stdio("stdout")


def check_output_path(
    output: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str]] = (),
    *,
    overwrite: bool = False,
) -> Path:
    """Refuse an output that is one of the inputs (also via symlinks or ``./``), that exists,
    that is not a regular file, or whose name or path the system refuses.

    Raises
    ------
    OutputError
        If ``output`` resolves to an input file, exists and ``overwrite`` is false, exists and
        is not a regular file, is a symlink loop, has a name too long for its folder, or its
        folder does not exist.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_path(folder / "styled.bvh").name
    'styled.bvh'
    >>> _ = (folder / "styled.bvh").write_text("taken")
    >>> check_output_path(folder / "styled.bvh")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    motionstyle.errors.OutputError: ...styled.bvh: already exists (use --force, or overwrite=True, to overwrite)
    >>> check_output_path(folder / "styled.bvh", overwrite=True).name
    'styled.bvh'
    >>> check_output_path(folder / "walk.bvh", [folder / "walk.bvh"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    motionstyle.errors.OutputError: ...walk.bvh: refusing to write over the input file ...walk.bvh
    >>> check_output_path("/dev/null", overwrite=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    motionstyle.errors.OutputError: /dev/null: exists and is not a regular file (a character device); ...
    >>> check_output_path(STDOUT, [folder / "walk.bvh"])  # standard output: nothing to check
    Stdio('stdout')
    """
    if isinstance(output, Stdio):
        return output  # type: ignore[return-value]
    out = Path(output)
    resolved = _resolve(out)
    for source in inputs:
        src = Path(source)
        try:
            same = resolved == src.resolve() or os.path.samefile(out, src)
        except (OSError, RuntimeError):  # an input that cannot be resolved or read: its reader says why
            same = False
        if same:
            raise OutputError(f"{out}: refusing to write over the input file {src}")
    existing = _existing(out)
    _check_name(out)
    if existing is not None and not overwrite:
        raise OutputError(f"{out}: already exists (use --force, or overwrite=True, to overwrite)")
    if not out.parent.is_dir():  # said now, as the writer would say it after all the work
        code = errno.ENOTDIR if out.parent.exists() else errno.ENOENT
        raise OutputError(f"{out}: cannot write: {os.strerror(code)}")
    return out


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], *, overwrite: bool = False) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; move it to ``path`` on success.

    A crash, an exception or a signal leaves ``path`` as it was (absent or untouched) and
    removes the temporary file, so no reader ever sees a partial output (see the module).
    ``handle.name`` is the temporary's path, for writers that need one.

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false (also when it appears while writing),
        exists and is not a regular file, or cannot be written (full disk, file too large,
        read-only file system, a name too long, a symlink loop, no such folder).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(folder / "notes.txt") as handle:
    ...     _ = handle.write(b"first")
    >>> try:
    ...     with atomic_write(folder / "notes.txt", overwrite=True) as handle:
    ...         _ = handle.write(b"half a")
    ...         raise RuntimeError("crash while writing")
    ... except RuntimeError:
    ...     pass
    >>> (folder / "notes.txt").read_bytes(), [p.name for p in folder.iterdir()]
    (b'first', ['notes.txt'])
    >>> with atomic_write(folder / "notes.txt") as handle:  # doctest: +ELLIPSIS
    ...     pass
    Traceback (most recent call last):
        ...
    motionstyle.errors.OutputError: ...notes.txt: already exists (use --force, or overwrite=True, to overwrite)
    """
    if isinstance(path, Stdio):
        try:
            with _to_stdout() as handle:
                yield handle
        except OSError as exc:  # the spool filled the disk or passed the file-size limit
            if exc.errno in _FULL:
                raise OutputError(f"{path}: cannot write: {_reason(exc)}") from None
            raise
        return
    target = Path(path)
    existing = _existing(target)
    if existing is not None and not overwrite:
        raise OutputError(f"{target}: already exists (use --force, or overwrite=True, to overwrite)")
    folder = target.parent if str(target.parent) else Path(".")
    _check_name(target)
    _remove_stale(folder)
    tmp: str | None = None
    done = False
    try:
        with signals.uninterrupted():  # created inside the try: an interrupt right after still removes it
            tmp, handle = _create_temporary(folder, target)
        try:
            yield handle
            done = True
            handle.flush()
            os.fsync(handle.fileno())
        finally:
            if done:
                handle.close()
            else:
                with contextlib.suppress(OSError):
                    handle.close()
        with signals.uninterrupted():
            _adopt_mode(tmp, existing)
            _commit(tmp, target, overwrite)
    except BaseException as exc:
        if tmp is not None:
            with signals.uninterrupted(), contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(exc, OSError) and (done or exc.errno in _FULL):
            raise OutputError(f"{target}: cannot write: {_reason(exc)}") from None
        raise
    finally:
        if tmp is not None:
            with signals.uninterrupted():
                _release(tmp)


@contextlib.contextmanager
def _to_stdout() -> Iterator[BinaryIO]:
    """A temporary file copied to standard output once the block completes without an exception."""
    with tempfile.NamedTemporaryFile(prefix=".motionstyle-stdout-") as spool:
        yield spool  # type: ignore[misc]
        spool.flush()
        spool.seek(0)
        sys.stdout.flush()
        shutil.copyfileobj(spool, sys.stdout.buffer, 1 << 20)
        sys.stdout.buffer.flush()


def _reason(exc: OSError) -> str:
    if exc.strerror:
        return exc.strerror
    return os.strerror(exc.errno) if exc.errno is not None else str(exc) or type(exc).__name__


def _resolve(out: Path) -> Path:
    try:
        return out.resolve()
    except RuntimeError:  # Python < 3.13: a symlink loop
        raise OutputError(f"{out}: cannot write: Too many levels of symbolic links") from None
    except OSError as exc:
        raise OutputError(f"{out}: cannot write: {_reason(exc)}") from None


def _existing(target: Path) -> os.stat_result | None:
    """The status of the file at ``target`` (through symlinks), None if there is none; an
    :class:`OutputError` if it is not a regular file or cannot be looked at."""
    try:
        status = os.stat(target)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENOTDIR:
            raise OutputError(f"{target}: cannot write: a part of the path is not a folder") from None
        raise OutputError(f"{target}: cannot write: {_reason(exc)}") from None
    if stat.S_ISDIR(status.st_mode):
        raise OutputError(f"{target}: is a directory")
    if not stat.S_ISREG(status.st_mode):
        kind = _kind(status.st_mode)
        raise OutputError(f"{target}: exists and is not a regular file ({kind}); refusing to replace it")
    return status


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _check_name(target: Path) -> None:
    folder = target.parent if str(target.parent) else Path(".")
    size, most = len(os.fsencode(target.name)), _name_max(folder)
    if size > most:
        raise OutputError(f"{target}: cannot write: File name too long ({size} bytes; this file system takes {most})")


# ------------------------------------------------------------------------ temporaries
_LIVE: set[str] = set()  # temporaries this process is writing
_CLEANED: set[str] = set()  # folders whose stale temporaries were removed by this process
_LOCK = threading.RLock()
_handlers: signals.Installed | None = None  # ours while temporaries are live (main thread only)


def _create_temporary(folder: Path, target: Path) -> tuple[str, BinaryIO]:
    name = os.fsencode(target.name)
    suffix = f".{os.getpid()}-{_HOST}-{'0' * 8}.tmp".encode()
    room = max(1, _name_max(folder) - len(suffix) - 1)
    if len(name) > room:  # keep the temporary's name within the limit, cut on a character boundary
        name = name[:room].decode("utf-8", "ignore").encode() or b"x"
    prefix = b"." + name
    for _ in range(100):
        random = "".join(secrets.choice("0123456789abcdefghijklmnopqrstuvwxyz") for _ in range(8))
        tmp = os.fsdecode(os.path.join(os.fsencode(folder), prefix + f".{os.getpid()}-{_HOST}-{random}.tmp".encode()))
        with _LOCK:
            _LIVE.add(tmp)  # before it exists: a cleaner in another thread must never take it for stale
            _install_handlers()
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
        except FileExistsError:
            _release(tmp)
            continue
        except OSError as exc:
            _release(tmp)
            if exc.errno == errno.ENOTDIR:
                raise OutputError(f"{target}: cannot write: {folder} is not a folder") from None
            raise OutputError(f"{target}: cannot write: {_reason(exc)}") from None
        try:
            os.close(fd)
            return tmp, open(tmp, "wb")  # handle.name is the temporary path (for external writers)
        except BaseException as exc:  # an interrupt too: the file just made must not stay behind
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            _release(tmp)
            if isinstance(exc, OSError):
                raise OutputError(f"{target}: cannot write: {_reason(exc)}") from None
            raise
    raise OutputError(f"{target}: cannot write: no free temporary name")  # pragma: no cover


def _adopt_mode(tmp: str, existing: os.stat_result | None) -> None:
    """The replaced file's mode and, where permitted, owner and group; else 0666 & ~umask."""
    if existing is None:
        os.chmod(tmp, 0o666 & ~_umask())
        return
    if hasattr(os, "chown"):
        with contextlib.suppress(OSError):
            os.chown(tmp, existing.st_uid, existing.st_gid)
        if os.stat(tmp).st_gid != existing.st_gid:  # not our uid to give: try the group alone
            with contextlib.suppress(OSError):
                os.chown(tmp, -1, existing.st_gid)
    os.chmod(tmp, stat.S_IMODE(existing.st_mode))


def _commit(tmp: str, target: Path, overwrite: bool) -> None:
    """Move the complete temporary into place: replace with ``overwrite``, else link (which
    fails if the target appeared while writing) and unlink."""
    if overwrite:
        os.replace(tmp, target)
    else:
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise OutputError(f"{target}: already exists (use --force, or overwrite=True, to overwrite)") from None
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK,
                                 errno.ENOSYS, errno.EACCES):
                raise
            # no hard links here (FAT, some network file systems): the best that is left
            if os.path.lexists(target):
                raise OutputError(f"{target}: already exists (use --force, or overwrite=True, to overwrite)") from None
            os.replace(tmp, target)
        else:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    with contextlib.suppress(OSError):  # make the new name durable
        fd = os.open(target.parent if str(target.parent) else ".", os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _release(tmp: str) -> None:
    with _LOCK:
        _LIVE.discard(tmp)
        if not _LIVE:
            _restore_handlers()


def _install_handlers() -> None:
    """While temporaries are live, SIGTERM, SIGHUP and SIGINT remove them first (main thread
    only: elsewhere Python cannot set handlers, and the next write cleans up instead)."""
    global _handlers
    if _handlers is None and threading.current_thread() is threading.main_thread():
        _handlers = signals.install(_on_signal, signals.CLEANUP_SIGNALS)


def _restore_handlers() -> None:
    global _handlers
    if _handlers is not None and threading.current_thread() is threading.main_thread():
        _handlers.restore()
        _handlers = None


def _on_signal(signum: int, frame: Any) -> None:
    previous = _handlers.previous.get(signum) if _handlers is not None else None
    if callable(previous):  # e.g. KeyboardInterrupt for SIGINT: atomic_write removes the temporary as it unwinds
        previous(signum, frame)
        return
    with _LOCK:
        for tmp in list(_LIVE):
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        _LIVE.clear()
    signals.die_of(signum)  # as without us


def _remove_stale(folder: Path) -> None:
    """Remove temporaries in ``folder`` left by dead processes of this host (once per folder)."""
    key = os.path.abspath(folder)
    with _LOCK:
        if key in _CLEANED:
            return
        _CLEANED.add(key)
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        match = _TEMPORARY.fullmatch(entry.name)
        if match is None or match["host"] != _HOST:
            continue
        pid = int(match["pid"])
        if pid != os.getpid() and not _alive(pid):  # this process's own are live, or its to remove
            with contextlib.suppress(OSError):
                if entry.is_file(follow_symlinks=False):
                    os.unlink(entry.path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # another user's process (or no way to tell): keep its files
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
