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
    motionstyle.errors.OutputError: ...styled.bvh: already exists (use --force to overwrite)
    >>> check_output_path(folder / "styled.bvh", overwrite=True).name
    'styled.bvh'
    >>> check_output_path(folder / "walk.bvh", [folder / "walk.bvh"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    motionstyle.errors.OutputError: ...walk.bvh: refusing to write over the input file ...walk.bvh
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

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or its folder cannot be written.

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
    motionstyle.errors.OutputError: ...notes.txt: already exists (use --force to overwrite)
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
