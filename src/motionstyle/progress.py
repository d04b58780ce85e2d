"""Progress for the CLI: bars (rich), shown only when stderr is an interactive terminal, and a
notice when a new install's first run compiles the kernels (Numba; about half a minute, once)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator

from .errors import MotionStyleWarning


@contextlib.contextmanager
def progress_bar(description: str) -> Iterator[Callable[[int, int], None]]:
    """A ``progress(done, total)`` callback drawing a rich bar on stderr (a no-op when stderr
    is not a terminal, so pipes and logs stay clean).

    Examples
    --------
    With stderr redirected to a buffer (not a terminal), nothing is drawn:

    >>> import contextlib, io
    >>> with contextlib.redirect_stderr(io.StringIO()) as err, progress_bar("restyling walk.bvh") as progress:
    ...     progress(50, 100)
    >>> err.getvalue()
    ''
    """
    if not sys.stderr.isatty():
        yield lambda done, total: None
        return
    from rich.progress import (
        BarColumn,
        Progress,
        TaskProgressColumn,
        TimeRemainingColumn,
    )

    with Progress("[progress.description]{task.description}", BarColumn(), TaskProgressColumn(),
                  TimeRemainingColumn(), transient=True, console=_stderr_console()) as bar:
        task = bar.add_task(description, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True)


_first_compile: list[Callable[[], None]] = []
"""The notice :func:`on_first_compile` set, until it is given."""
_watching: list[bool] = []


def on_first_compile(notice: Callable[[], None] | None) -> None:
    """Have ``notice()`` called once, when this process first compiles one of motionstyle's
    kernels: on a new install's first run Numba compiles them (about half a minute), then
    caches them. ``None`` removes the notice.

    Examples
    --------
    >>> on_first_compile(lambda: print("compiling…"))
    >>> on_first_compile(None)
    """
    _first_compile[:] = [] if notice is None else [notice]


def watch_compiles() -> None:
    """Called by each module of compiled kernels as it loads (Numba is loaded then), before
    its kernels are defined: from now on, Numba starting to compile a motionstyle function
    gives :func:`on_first_compile`'s notice. Loading a cached kernel compiles nothing and
    says nothing. Where Numba finds no writable cache folder (an installed package's and the
    home folder's read-only), the kernels are cached in the temporary folder, said once."""
    if _watching:
        return
    from numba.core import event

    _find_cache_folder()

    class FirstCompile(event.Listener):
        def on_start(self, event: event.Event) -> None:
            dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if _first_compile and module.startswith("motionstyle"):
                _first_compile.pop()()

        def on_end(self, event: event.Event) -> None:
            pass

    event.register("numba:compile", FirstCompile())
    _watching.append(True)


def _cache_probe() -> None:
    """A function of this package that Numba is asked to cache, to see whether it can."""


def _find_cache_folder() -> None:
    from numba import config, njit

    try:
        njit(cache=True)(_cache_probe)
    except RuntimeError:  # Numba's "cannot cache function ...: no locator available"
        folder = os.path.join(tempfile.gettempdir(), "motionstyle-kernels")
        config.CACHE_DIR = folder  # type: ignore[attr-defined]  # read by Numba as each kernel is defined
        warnings.warn(f"no writable folder for the compiled kernels' cache next to the package or in the home "
                      f"folder: caching them in {folder}", MotionStyleWarning, stacklevel=2)
