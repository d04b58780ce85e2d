"""Stopping on a signal, one way everywhere: SIGINT (Ctrl-C) and SIGTERM unwind the running code
as an exception (``KeyboardInterrupt``, :class:`Terminated`), so temporary files are removed and
worker processes stopped on the way out, and the handlers replaced are put back afterwards.

* :func:`install` sets a handler (main thread only: elsewhere Python cannot set handlers),
  leaving alone a signal that is ignored (``nohup``) or handled outside Python.
* :func:`uninterrupted` marks code that must not stop half-way (creating, committing or
  removing a temporary file): a handler set by :func:`install` waits until the block ends.
* :func:`terminating` turns SIGTERM into :class:`Terminated` (the command line exits 143).
* :func:`never_lost`: a signal whose exception landed where it cannot propagate (a C callback,
  a ``__del__``, which only print "Exception ignored") is delivered again.
* :func:`ignored_by_children`: processes started in the block ignore the stop signals until
  they set their own handlers.

Examples
--------
>>> import os
>>> try:
...     with terminating():
...         with uninterrupted():
...             os.kill(os.getpid(), signal.SIGTERM)
...             print("finished first")
... except Terminated:
...     print("then stopped")
finished first
then stopped
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from types import FrameType
from typing import Any

Handler = Callable[[int, "FrameType | None"], Any]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a command, a batch and its workers."""
CLEANUP_SIGNALS = (*STOP_SIGNALS, *(s for s in (getattr(signal, "SIGHUP", None),) if s is not None))
"""The signals before which temporary files are removed (a closed terminal's SIGHUP too)."""

REDELIVERY = 0.02
"""Seconds before a signal whose exception was lost is delivered again."""

_held = threading.local()  # .depth: nesting of uninterrupted() blocks; .pending: signals that waited


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C (temporary files are removed on the way), exit 143."""


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@dataclass(eq=False)
class Installed:
    """The handler :func:`install` set, and the ones it replaced (by signal)."""

    handler: Handler
    previous: dict[int, Any]

    def restore(self) -> None:
        """Put the replaced handlers back where ours is still the one set."""
        if not _in_main_thread():
            return
        for signum, previous in self.previous.items():
            if signal.getsignal(signum) is self.handler:
                signal.signal(signum, previous)
        self.previous.clear()


def install(handler: Handler, signums: Iterable[int] = STOP_SIGNALS, *, over_ignored: bool = False) -> Installed:
    """Set ``handler`` for each of ``signums`` that Python handles and that is not ignored (or
    also where ignored, with ``over_ignored``); it waits while :func:`uninterrupted` code runs.
    In a thread other than the main one, nothing."""

    def waiting(signum: int, frame: FrameType | None) -> Any:
        if getattr(_held, "depth", 0):
            _held.pending.append(signum)
            return None
        return handler(signum, frame)

    installed = Installed(waiting, {})
    if not _in_main_thread():
        return installed
    for signum in signums:
        previous = signal.getsignal(signum)
        if previous is None or (previous is signal.SIG_IGN and not over_ignored):
            continue  # ignored (nohup) or set outside Python: left alone
        installed.previous[signum] = previous
        signal.signal(signum, waiting)
    return installed


@contextlib.contextmanager
def handling(handler: Handler, signums: Iterable[int] = STOP_SIGNALS) -> Iterator[Installed]:
    """:func:`install` for the block; the replaced handlers are put back on leaving it."""
    installed = install(handler, signums)
    try:
        yield installed
    finally:
        installed.restore()


@contextlib.contextmanager
def uninterrupted() -> Iterator[None]:
    """A signal whose handler :func:`install` set, arriving in the block, takes effect when it ends."""
    depth = getattr(_held, "depth", 0)
    if not depth:
        _held.pending = []
    _held.depth = depth + 1
    try:
        yield
    finally:
        _held.depth = depth
        if not depth:
            for signum in dict.fromkeys(_held.pending):
                signal.raise_signal(signum)  # to the handler set now (or the default action)


def redeliver(signum: int) -> None:
    """Deliver ``signum`` to the main thread again shortly (:data:`REDELIVERY` seconds)."""
    threading.Timer(REDELIVERY, _thread.interrupt_main, (signum,)).start()


def die_of(signum: int) -> None:
    """End the process by ``signum``'s default action, as if no handler had been set."""
    signal.signal(signum, signal.SIG_DFL)
    signal.pthread_kill(threading.get_ident(), signum)  # to this thread: it takes effect before the call returns
    raise SystemExit(128 + signum)  # pragma: no cover  (only if the signal is blocked)


@contextlib.contextmanager
def terminating() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` in the block (main thread only)."""

    def terminate(signum: int, frame: FrameType | None) -> None:
        raise Terminated

    with handling(terminate, (signal.SIGTERM,)):
        yield


@contextlib.contextmanager
def never_lost() -> Iterator[None]:
    """In the main thread: the exception a SIGINT or SIGTERM handler raises can land where it
    cannot propagate (a C callback such as Numba's cache loader, a ``__del__``), which only
    prints "Exception ignored" and carries on; such a signal is delivered again instead."""
    handlers: dict[int, Handler] = {s: h for s in STOP_SIGNALS if callable(h := signal.getsignal(s))}
    if not _in_main_thread() or not handlers:
        yield
        return
    raised: dict[type, int] = {}  # exception type -> the signal whose handler raised it

    def deliver(signum: int, frame: FrameType | None) -> None:
        try:
            handlers[signum](signum, frame)
        except BaseException as exc:
            raised[type(exc)] = signum
            raise

    def unraisable(report: Any) -> None:
        signum = raised.get(type(report.exc_value))
        if signum is None:
            previous_hook(report)
        else:
            redeliver(signum)

    previous_hook = sys.unraisablehook
    sys.unraisablehook = unraisable
    try:
        with handling(deliver, handlers):
            yield
    finally:
        sys.unraisablehook = previous_hook


@contextlib.contextmanager
def ignored_by_children() -> Iterator[None]:
    """Ignore SIGINT and SIGTERM in processes started inside the block, which inherit the
    disposition; in this process they are held (blocked) meanwhile and delivered on leaving."""
    handlers = [signal.getsignal(s) for s in STOP_SIGNALS]
    if (not _in_main_thread() or not hasattr(signal, "pthread_sigmask")
            or None in handlers):  # (None: a handler set outside Python, which could not be put back)
        yield
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    try:
        yield
    finally:
        for signum, handler in zip(STOP_SIGNALS, handlers):
            signal.signal(signum, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def unblock_stop_signals() -> None:
    """Let the stop signals through again in a process started inside :func:`ignored_by_children`."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
