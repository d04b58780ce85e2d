"""Safe output files: write to a temporary file in the target folder, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

from ..errors import OutputError


def check_output_path(
    output: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str]] = (),
    *,
    overwrite: bool = False,
) -> Path:
    """Refuse an output that is one of the inputs (also via symlinks or ``./``) or that exists.

    Raises
    ------
    OutputError
        If ``output`` resolves to an input file, or exists and ``overwrite`` is false.
    """
    out = Path(output)
    resolved = out.resolve()
    for source in inputs:
        src = Path(source)
        if resolved == src.resolve() or (out.exists() and src.exists() and os.path.samefile(out, src)):
            raise OutputError(f"{out}: refusing to write over the input file {src}")
    if out.is_dir():
        raise OutputError(f"{out}: is a directory")
    if out.exists() and not overwrite:
        raise OutputError(f"{out}: already exists (use --force to overwrite)")
    return out


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], *, overwrite: bool = False) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; rename it to ``path`` on success.

    A crash or exception leaves ``path`` as it was (absent or untouched) and removes the
    temporary file, so no reader ever sees a partial output.
    """
    target = Path(path)
    if target.exists() and not overwrite:
        raise OutputError(f"{target}: already exists (use --force to overwrite)")
    folder = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: {exc.strerror}") from None
    os.close(fd)
    try:
        with open(tmp_name, "wb") as handle:  # handle.name is the temporary path (for external writers)
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, 0o666 & ~_umask())
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
