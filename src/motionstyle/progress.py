"""Progress bars for the CLI (rich), shown only when stderr is an interactive terminal."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator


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
