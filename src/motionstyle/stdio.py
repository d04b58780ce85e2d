"""The program's standard streams when they fail: a full disk or a file-size limit behind
standard output, or a descriptor closed before the program started (``>&-``, ``2>&-``).

A failed write to standard output becomes an :class:`~motionstyle.errors.OutputError` naming
``<stdout>`` (the CLI's one-line error and exit status 2); one to standard error is dropped,
as there is nowhere left to say it. A broken pipe is not an error: the reader left.

Examples
--------
What works is untouched:

>>> with guarded_stdio():
...     print("wrote walk_proud.bvh")
wrote walk_proud.bvh
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .errors import OutputError

_OnError = Callable[[BaseException], int]


class _GuardedStream:
    """A standard stream whose write errors go to ``on_error`` (a broken pipe still raises
    :class:`BrokenPipeError`: the reader left, which is not an error)."""

    def __init__(self, stream: Any, on_error: _OnError) -> None:
        self._stream, self._on_error = stream, on_error

    def write(self, data: Any) -> int:
        try:
            return self._stream.write(data)
        except BrokenPipeError:
            raise
        except (OSError, ValueError) as exc:  # ValueError: written after the stream was closed
            return self._on_error(exc)

    def writelines(self, lines: Iterable[Any]) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except (OSError, ValueError) as exc:
            self._on_error(exc)

    @property
    def buffer(self) -> _GuardedStream:
        return _GuardedStream(self._stream.buffer, self._on_error)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


class _ClosedStream:
    """Standard output or error that was closed when the program started (``>&-``)."""

    def __init__(self, name: str, on_error: _OnError) -> None:
        self.name, self._on_error = name, on_error

    def write(self, data: Any) -> int:
        return self._on_error(OSError(errno.EBADF, "standard output is closed"))

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False

    @property
    def buffer(self) -> _ClosedStream:
        return self


def _occupy_closed_descriptors() -> set[int]:
    """Open ``/dev/null`` on standard descriptors 0-2 that are closed, so that no file opened
    later takes their number (and prints land in it); return the ones that were closed."""
    closed = set()
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            closed.add(fd)
    for fd in sorted(closed):
        null = os.open(os.devnull, os.O_RDONLY if fd == 0 else os.O_WRONLY)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)
    return closed


def _silence(fd: int) -> None:
    """Send what standard output or error still buffers to ``/dev/null``: once it failed,
    nothing more goes there, and the interpreter's flush at exit must not fail again."""
    with contextlib.suppress(OSError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)


@contextlib.contextmanager
def guarded_stdio() -> Iterator[None]:
    """While the block runs, a write to standard output that fails (a full disk, a file-size
    limit, a closed descriptor) raises :class:`~motionstyle.errors.OutputError` naming
    ``<stdout>``, and one to standard error that fails is dropped (there is nowhere left to say
    it). Descriptors 0-2 that are closed are first opened on ``/dev/null``. The caller flushes
    standard output before the block ends, to hear of a failure.
    """

    def stdout_failed(exc: BaseException) -> int:
        _silence(1)
        reason = (exc.strerror or str(exc)) if isinstance(exc, OSError) else "standard output is closed"
        raise OutputError(f"<stdout>: cannot write: {reason}") from None

    def stderr_failed(exc: BaseException) -> int:
        _silence(2)
        return 0

    closed = _occupy_closed_descriptors()
    saved = sys.stdout, sys.stderr
    sys.stdout = (_ClosedStream("<stdout>", stdout_failed) if 1 in closed or sys.stdout is None
                  else _GuardedStream(sys.stdout, stdout_failed))
    sys.stderr = (_ClosedStream("<stderr>", stderr_failed) if 2 in closed or sys.stderr is None
                  else _GuardedStream(sys.stderr, stderr_failed))
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved
