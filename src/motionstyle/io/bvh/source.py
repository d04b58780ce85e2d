"""Reading BVH files: whole (:func:`read_bvh`), in chunks (:func:`iter_bvh_frames`), or as a
re-readable :class:`BvhSource`.

Every input is read once, front to back, so pipes work, and memory is bounded whatever the
file holds (:func:`~motionstyle.io.lines.max_line_bytes`): the motion section goes through the
compiled line codec (:mod:`motionstyle.io.lines`, correctly rounded) a block of up to 16 MiB
at a time, checked against ``Frames:``.
"""

from __future__ import annotations

import io
import itertools
import os
import stat
import tempfile
import weakref
from collections.abc import Callable, Iterable, Iterator
from typing import Any, BinaryIO

import numpy as np

from ...errors import BvhError, printable
from ...motion import Motion, take_rows
from ...options import MAX_DECIMALS
from ...skeleton import Skeleton
from ..lines import _count_line_ends, _long_line, max_line_bytes, parse_motion_lines
from .header import _HEADER_BLOCK, BvhHeader, _read, _read_header_from, _reason

_BLOCK_MIN, _BLOCK_MAX = 1 << 20, 16 << 20  # bytes of motion lines parsed at a time


def _block_bytes(chunk_frames: int, n_channels: int) -> int:
    return min(_BLOCK_MAX, max(_BLOCK_MIN, chunk_frames * n_channels * 10))


def read_bvh(path: str | os.PathLike[str]) -> Motion:
    """Read a BVH file.

    The file is read once, front to back, so pipes and process substitutions work too; memory
    is the motion plus one block of text, whatever the file holds (see ``docs/robustness.md``).

    Parameters
    ----------
    path : str or PathLike
        The file.

    Returns
    -------
    Motion
        Skeleton (hierarchy text kept verbatim), channels of shape (n_frames, n_channels)
        in degrees and file units, frame time.

    Raises
    ------
    BvhError
        If the file cannot be read or is not valid BVH; the message names file, line, column.
    """
    with _open(path) as handle:
        return _read_all(handle, path, size=_fstat(handle, path).st_size)[1]


def read_bvh_from(handle: BinaryIO, path: str | os.PathLike[str], head: bytes = b"") -> Motion:
    """Read a BVH file from an open binary ``handle`` (``head``: bytes already read from it)."""
    return _read_all(_Prefixed(head, handle) if head else handle, path)[1]


def parse_bvh(data: bytes, path: str | os.PathLike[str] | None = None) -> Motion:
    """Parse BVH content already in memory (``path`` only names it in errors)."""
    return _read_all(io.BytesIO(data), path, size=len(data))[1]


def read_bvh_header(path: str | os.PathLike[str], block: int = _HEADER_BLOCK) -> BvhHeader:
    """Read and check only the header of a BVH file (hierarchy, ``Frames:``, ``Frame Time:``)."""
    with _open(path) as handle:
        return _read_header_from(handle, path, block)[0]


def iter_bvh_frames(path: str | os.PathLike[str], chunk_frames: int = 65536,
                    header: BvhHeader | None = None) -> Iterator[np.ndarray]:
    """The motion rows of a BVH file in chunks of about ``chunk_frames`` frames' worth of text
    (10 bytes a value), 1 to 16 MiB of it.

    Memory stays proportional to the chunk, whatever the file size or its lines hold; every
    chunk is checked as :func:`read_bvh` checks the whole file, and the
    total against ``Frames:``. Without ``header``, the file is read once (a pipe works); with
    a ``header`` from :func:`read_bvh_header`, it must be a regular file (read again).
    """
    with _open(path) as handle:
        if header is None:
            header, head = _read_header_from(handle, path)
        else:
            if not stat.S_ISREG(_fstat(handle, path).st_mode):
                raise BvhError("not a regular file, so it cannot be read a second time", path)
            handle.seek(header.data_start)
            head = b""
        yield from _iter_rows(handle, header, head, path, _block_bytes(chunk_frames, header.skeleton.n_channels))


class BvhSource:
    """A BVH file as a :class:`~motionstyle.motion.ClipSource`: its motion rows in chunks, as
    often as fitting and writing need them.

    A file of at most ``cache_bytes`` is read once and kept in memory; a larger one is read
    again for each pass, chunk by chunk, so memory stays proportional to ``chunk_frames``.
    A file that changes between passes (replaced, or modified in place: its device, inode,
    size, modification or change time differ) is a :class:`BvhError`, never a mix of two
    files. A pipe, FIFO or device is read once: kept in memory if its motion fits
    ``cache_bytes``, else spooled to an anonymous temporary file. Nothing is read before the first use.

    Parameters
    ----------
    path : str or PathLike
    chunk_frames : int, default 16384
        Frames per chunk: exactly, for a file kept in memory; else about that many frames'
        worth of text (10 bytes a value), 1 to 16 MiB of it.
    cache_bytes : int, default 1 GiB
        Largest file kept in memory after its first read: its motion takes 8 bytes a value
        (about as much as its text, for values written with 5 or 6 digits). A one-hour take at
        120 fps (341 MB) is so read once instead of at every pass: the transfer 1.5x faster.
    progress : callable, optional
        ``progress(done, total)`` after each chunk: frames read over all passes so far, out of
        ``passes × n_frames`` (``passes`` is what the caller expects, at least the passes begun;
        a :meth:`head` is no pass).

    Examples
    --------
    >>> import motionstyle as ms, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "walk.bvh"
    >>> ms.write_bvh(ms.demo_walk(), path)
    >>> source = BvhSource(path)
    >>> sum(rows.shape[0] for rows in source.chunks()) == source.n_frames
    True
    """

    def __init__(self, path: str | os.PathLike[str], *, chunk_frames: int = 16384, cache_bytes: int = 1 << 30,
                 progress: Callable[[int, int], None] | None = None) -> None:
        self.path = path
        self.chunk_frames = chunk_frames
        self.cache_bytes = cache_bytes
        self.progress = progress
        self.passes = 1
        self._header: BvhHeader | None = None
        self._motion: Motion | None = None
        self._identity: tuple[int, ...] | None = None
        self._spool: BinaryIO | None = None
        self._passes_begun = 0
        self._done = 0
        self._precision: np.ndarray | None = None

    @property
    def header(self) -> BvhHeader:
        """The file's header (read and checked on first use)."""
        if self._header is None:
            self._load()
        assert self._header is not None
        return self._header

    @property
    def skeleton(self) -> Skeleton:
        """The file's hierarchy."""
        return self.header.skeleton

    @property
    def n_frames(self) -> int:
        """Frames declared by the header (checked against the data on every pass)."""
        return self.header.frames

    @property
    def frame_time(self) -> float:
        """Seconds per frame, from the header."""
        return float(self.header.frame_time_text)

    def chunks(self) -> Iterator[np.ndarray]:
        """The motion rows, chunk by chunk, from the first frame."""
        self._passes_begun += 1
        total = max(self.passes, self._passes_begun) * self.n_frames
        for rows in self._rows():
            self._done += rows.shape[0]
            if self.progress is not None:
                self.progress(self._done, total)
            yield rows

    def head(self, n_frames: int) -> np.ndarray:
        """The first ``n_frames`` motion rows (all of a shorter file): a look at the clip's
        start, not a pass (:attr:`progress` does not count it)."""
        return take_rows(self._rows(), n_frames, self.skeleton.n_channels)

    def precision(self) -> np.ndarray:
        """Each channel's precision in the file: the most decimals its values are written with
        (digits after the point, less the exponent), or -1 where they are whole numbers only
        or have more than :data:`~motionstyle.options.MAX_DECIMALS` (then the shortest
        round-trip decimal stands in). Noted on the first complete read; if none was made,
        the file is read once for it. Shape (n_channels,), int64.

        >>> import motionstyle as ms, tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "two.bvh"
        >>> _ = path.write_bytes(b"HIERARCHY\\nROOT Hips\\n{ OFFSET 0 0 0 CHANNELS 3 Zrotation Xrotation Yrotation\\n"
        ...                      b"End Site { OFFSET 0 1 0 } }\\nMOTION\\nFrames: 2\\nFrame Time: 0.04\\n"
        ...                      b"0 1.5 2.000\\n3 4.25 5.1e-2\\n")
        >>> BvhSource(path).precision()
        array([-1,  2,  3])
        """
        if self._precision is None:
            for _ in self._rows():
                pass
        assert self._precision is not None
        return self._precision.copy()

    def _note_precision(self, decimals: np.ndarray) -> None:
        if self._precision is None:
            self._precision = np.where((decimals > 0) & (decimals <= MAX_DECIMALS), decimals, -1)

    def _load(self) -> None:
        with _open(self.path) as handle:
            status = _fstat(handle, self.path)
            if not stat.S_ISREG(status.st_mode):
                self._read_once(handle)
                return
            self._identity = _identity(status)
            if status.st_size <= self.cache_bytes:
                self._header, self._motion = _read_all(handle, self.path, self._note_precision, status.st_size)
            else:
                self._header = _read_header_from(handle, self.path)[0]
            self._check_unchanged(handle)

    def motion_text(self) -> Iterator[tuple[bytes, int]]:
        """The motion lines as the file has them, in blocks of complete lines (about 1 MiB),
        each with the number of its first line (a pipe's text comes from its temporary copy)."""
        header = self.header
        n_channels = header.skeleton.n_channels
        if self._spool is not None:
            reader = _PRead(self._spool.fileno(), header.data_start)
            yield from _line_blocks(reader, b"", self.path, _BLOCK_MIN, n_channels, header.data_line)
            return
        with _open(self.path) as handle:
            self._check_unchanged(handle)
            handle.seek(header.data_start)
            yield from _line_blocks(handle, b"", self.path, _BLOCK_MIN, n_channels, header.data_line)
            self._check_unchanged(handle)

    def _read_once(self, handle: BinaryIO) -> None:
        """A pipe or device: parse it while copying it to an anonymous temporary file (kept for
        :meth:`motion_text`, and for the rows unless they are small enough to keep)."""
        spool = tempfile.TemporaryFile()
        weakref.finalize(self, spool.close)
        tee = _Tee(handle, spool, self.path)
        header, head = _read_header_from(tee, self.path)
        n_channels = header.skeleton.n_channels
        blocks = _iter_rows(tee, header, head, self.path, _block_bytes(self.chunk_frames, n_channels),
                            self._note_precision)
        kept: list[np.ndarray] = []
        motion: Motion | None = None
        for rows in blocks:
            kept.append(rows)
            if len(kept) == 2 and header.frames * n_channels * 8 <= self.cache_bytes:  # the declared motion fits
                motion = _motion(header, itertools.chain(kept, blocks), header.frames)  # as a file's
                break
            if tee.written > self.cache_bytes:  # too large to keep: read to the end, for the spool
                kept = []
                for _ in blocks:
                    pass
                break
        else:
            motion = _motion(header, kept)
        self._header, self._spool, self._motion = header, spool, motion

    def _rows(self) -> Iterator[np.ndarray]:
        header = self.header
        if self._motion is not None:
            return self._motion.chunks(self.chunk_frames)
        block = _block_bytes(self.chunk_frames, header.skeleton.n_channels)
        if self._spool is not None:
            return _iter_rows(_PRead(self._spool.fileno(), header.data_start), header, b"", self.path, block,
                              self._note_precision)
        return self._read_pass(block)

    def _read_pass(self, block: int) -> Iterator[np.ndarray]:
        with _open(self.path) as handle:
            self._check_unchanged(handle)
            handle.seek(self.header.data_start)
            yield from _iter_rows(handle, self.header, b"", self.path, block, self._note_precision)
            self._check_unchanged(handle)

    def _check_unchanged(self, handle: BinaryIO) -> None:
        if _identity(_fstat(handle, self.path)) != self._identity:
            raise BvhError("the file changed while it was being read (replaced or modified between passes); "
                           "run again once it is complete", self.path)


def _identity(status: os.stat_result) -> tuple[int, ...]:
    return status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns, status.st_ctime_ns


def _open(path: str | os.PathLike[str]) -> BinaryIO:
    try:
        return open(path, "rb")
    except OSError as exc:
        raise BvhError(f"cannot read: {_reason(exc)}", path) from None
    except (TypeError, ValueError) as exc:  # not a path, or a NUL in it
        raise BvhError(f"cannot read: {exc}", printable(repr(path))) from None


def _fstat(handle: BinaryIO, path: str | os.PathLike[str] | None) -> os.stat_result:
    try:
        return os.fstat(handle.fileno())
    except OSError as exc:
        raise BvhError(f"cannot read: {_reason(exc)}", path) from None


class _Prefixed:
    """A stream that returns ``head`` before the rest of ``handle``."""

    def __init__(self, head: bytes, handle: BinaryIO) -> None:
        self.head, self.handle = head, handle

    def read(self, size: int) -> bytes:
        if self.head:
            out, self.head = self.head[:size], self.head[size:]
            return out
        return self.handle.read(size)


class _Tee:
    """A stream that copies what is read from ``handle`` to ``spool``."""

    def __init__(self, handle: BinaryIO, spool: BinaryIO, path: str | os.PathLike[str]) -> None:
        self.handle, self.spool, self.path, self.written = handle, spool, path, 0

    def read(self, size: int) -> bytes:
        data = _read(self.handle, size, self.path)
        try:
            self.spool.write(data)
            self.spool.flush()
        except OSError as exc:
            raise BvhError(f"not a regular file, and it cannot be copied to a temporary file ({_reason(exc)})",
                           self.path) from None
        self.written += len(data)
        return data


class _PRead:
    """Reads from a file descriptor at an offset of its own (passes do not share a position)."""

    def __init__(self, fd: int, offset: int) -> None:
        self.fd, self.offset = fd, offset

    def read(self, size: int) -> bytes:
        data = os.pread(self.fd, size, self.offset)
        self.offset += len(data)
        return data


def _read_all(handle: Any, path: str | os.PathLike[str] | None, noted: Callable[[np.ndarray], None] | None = None,
              size: int | None = None) -> tuple[BvhHeader, Motion]:
    """The header and the whole motion. Given the file's ``size`` in bytes, when its text spans
    several blocks and its declared frames would take at most twice its size (8 bytes a value,
    as a capture's values take in text), each block of rows is copied into the motion as it is
    parsed: memory of the motion and a block, not twice the motion. Otherwise (a declaration
    the text cannot hold is found out at its end) the blocks are kept and joined."""
    header, head = _read_header_from(handle, path)
    blocks = _iter_rows(handle, header, head, path, _BLOCK_MAX, noted)
    if size is None or size <= _BLOCK_MAX or header.frames * header.skeleton.n_channels * 8 > 2 * size:
        return header, _motion(header, list(blocks))
    return header, _motion(header, blocks, header.frames)


def _motion(header: BvhHeader, blocks: Iterable[np.ndarray], n_frames: int | None = None) -> Motion:
    """The motion of consecutive blocks of rows: one block as it is, several copied into one
    column-major array; with ``n_frames`` (``Frames:``, which the blocks add up to or a
    :class:`BvhError` ends), each as it arrives and let go of once copied."""
    if n_frames is None:
        kept = list(blocks)
        if len(kept) == 1:
            kept[0].flags.writeable = False
            return header.empty_motion().with_channels(kept[0])
        n_frames, blocks = sum(b.shape[0] for b in kept), kept
    rows = np.empty((n_frames, header.skeleton.n_channels), order="F")
    start = 0
    for block in blocks:
        rows[start : start + block.shape[0]] = block
        start += block.shape[0]
        del block  # not kept while the next one is parsed
    rows.flags.writeable = False
    return header.empty_motion().with_channels(rows)


def _last_line_end(data: bytes) -> int:
    """Offset just after the last complete line (0 if none); a CR at the very end is not a line
    end yet, since an LF may follow in the next block."""
    lf = data.rfind(b"\n")
    cr = data.rfind(b"\r", lf + 1, len(data) - 1)
    return max(lf, cr) + 1


def _iter_rows(handle: Any, header: BvhHeader, head: bytes, path: str | os.PathLike[str] | None,
               block: int, noted: Callable[[np.ndarray], None] | None = None) -> Iterator[np.ndarray]:
    """The motion rows of ``head`` and the rest of ``handle``, a block of text at a time, checked
    against ``Frames:``; at the end, ``noted`` gets the most decimals of each column."""
    n_channels = header.skeleton.n_channels
    line, done, chunk = header.data_line, 0, b""
    decimals = np.zeros(n_channels, np.int64)
    for chunk, line in _line_blocks(handle, head, path, block, n_channels, header.data_line):
        if not chunk.isspace():
            rows = parse_motion_lines(chunk, n_channels, line, path, header.frames - done, done,
                                      skeleton=header.skeleton, decimals=decimals)
            done += rows.shape[0]
            yield rows
            del rows  # not kept while the next block is parsed
    if done != header.frames:  # named at the line after the last one (counted only then)
        raise BvhError(f"'Frames: {header.frames}' declared but the file has {done} frames", path,
                       line + _count_line_ends(chunk))
    if noted is not None:
        noted(decimals)


def _line_blocks(handle: Any, head: bytes, path: str | os.PathLike[str] | None, block: int, n_channels: int,
                 first_line: int) -> Iterator[tuple[bytes, int]]:
    """Complete motion lines of ``head`` and the rest of ``handle`` (about ``block`` bytes at a
    time), each block with the number of its first line; a line longer than
    :func:`max_line_bytes` is refused as soon as that many bytes of it are read."""
    limit = max_line_bytes(n_channels)
    line = first_line
    parts: list[bytes] = []  # the unfinished line: no line end in it, but perhaps a last CR
    pending = 0

    def pieces() -> Iterator[bytes]:
        if head:
            yield head
        while more := _read(handle, block, path):
            yield more

    def complete(chunk: bytes) -> tuple[bytes, int]:
        nonlocal line
        first, line = line, line + _count_line_ends(chunk)
        return chunk, first

    for more in pieces():
        if parts and parts[-1].endswith(b"\r") and not more.startswith(b"\n"):
            yield complete(b"".join(parts))  # that CR ended a line
            parts, pending = [], 0
        cut = _last_line_end(more)
        if cut:
            chunk = b"".join((*parts, memoryview(more)[:cut])) if parts or cut < len(more) else more
            parts, pending = ([more[cut:]] if cut < len(more) else []), len(more) - cut
            yield complete(chunk)
        else:
            parts.append(more)
            pending += len(more)
        if pending > limit + 1:
            raise _long_line(line, n_channels, limit, path)
    if parts:
        yield complete(b"".join(parts))
