"""BVH reader and writer that keep a file as it was.

Reading keeps the hierarchy text verbatim (its bytes, whatever the encoding), every channel
in file order and spelling, the literal ``Frame Time`` and the line ending; the motion
section goes through the compiled line codec (:mod:`motionstyle.io.lines`, correctly rounded)
a block of up to 16 MiB at a time. Every input is read once, front to back, so pipes work, and memory is
bounded whatever the file holds (:data:`MAX_HEADER_BYTES`, :func:`max_line_bytes`,
:data:`MAX_DEPTH`). Writing reproduces the hierarchy bytes and prints each value as the
shortest decimal that reads back to the same float64, so read → write → read is exact; given
the file the rows came from, every value left unchanged keeps that file's text, spacing and
line ends (:func:`write_bvh_chunks`' ``source``), and ``positions="root"`` writes files that
readers adding position channels to the OFFSET, or refusing them, read right.
Malformed input raises :class:`BvhError` naming file, line and (where it applies) column.
"""

from __future__ import annotations

import io
import itertools
import math
import os
import re
import stat
import tempfile
import weakref
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from ..errors import BvhError, MotionError, OutputError, SettingsError, printable
from ..fk import forward_kinematics
from ..motion import Motion, frame_time_problem
from ..options import POSITION_MODES
from ..rotations import euler_to_quat, quat_apply
from ..skeleton import POSITION_CHANNELS, VALID_CHANNELS, Skeleton, _fmt3, name_problem
from .files import atomic_write
from .lines import (
    MAX_POSITION,
    MAX_ROTATION,
    _count_line_ends,
    _long_line,
    _shown,
    _within,
    channel_bounds,
    format_values,
    max_line_bytes,
    parse_motion_lines,
    write_frames,
)

_BOM = b"\xef\xbb\xbf"


# ---------------------------------------------------------------------------- limits
MAX_DEPTH = 256
"""Deepest joint nesting read (a real skeleton has 10 to 30 levels)."""
MAX_HEADER_BYTES = 64 << 20
"""Longest header (hierarchy, ``MOTION``, ``Frames:``, ``Frame Time:``) read, in bytes."""
_BLOCK_MIN, _BLOCK_MAX = 1 << 20, 16 << 20  # bytes of motion lines parsed at a time
_HEADER_BLOCK = 1 << 20


_NUMBER_CHARS = 64  # longest number token read in the hierarchy, as a motion line allows a value


def _block_bytes(chunk_frames: int, n_channels: int) -> int:
    return min(_BLOCK_MAX, max(_BLOCK_MIN, chunk_frames * n_channels * 10))


# ---------------------------------------------------------------------------- reading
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
        return _read_all(handle, path)[1]


def read_bvh_from(handle: BinaryIO, path: str | os.PathLike[str], head: bytes = b"") -> Motion:
    """Read a BVH file from an open binary ``handle`` (``head``: bytes already read from it)."""
    return _read_all(_Prefixed(head, handle) if head else handle, path)[1]


def parse_bvh(data: bytes, path: str | os.PathLike[str] | None = None) -> Motion:
    """Parse BVH content already in memory (``path`` only names it in errors)."""
    return _read_all(io.BytesIO(data), path)[1]


@dataclass(frozen=True)
class BvhHeader:
    """Everything before the first motion line: skeleton, declared frames, timing, layout."""

    skeleton: Skeleton
    frames: int
    frame_time_text: str
    newline: str
    data_start: int  # byte offset of the first motion line (from the start of the file, BOM included)
    data_line: int  # its line number
    motion_text: bytes = b""  # the MOTION, Frames: and Frame Time: lines as they are in the file

    def empty_motion(self) -> Motion:
        """A zero-frame Motion with this header's skeleton and timing."""
        rows = np.zeros((0, self.skeleton.n_channels))
        return Motion(self.skeleton, rows, float(self.frame_time_text), self.frame_time_text, self.newline)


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
    files. A pipe, FIFO or device is read once: kept in memory, or spooled to an anonymous
    temporary file if larger than ``cache_bytes``. Nothing is read before the first use.

    Parameters
    ----------
    path : str or PathLike
    chunk_frames : int, default 16384
        Frames per chunk: exactly, for a file kept in memory; else about that many frames'
        worth of text (10 bytes a value), 1 to 16 MiB of it.
    cache_bytes : int, default 256 MiB
        Largest file kept in memory after its first read.
    progress : callable, optional
        ``progress(done, total)`` after each chunk: frames read over all passes so far, out of
        ``passes × n_frames`` (``passes`` is what the caller expects, at least the passes begun).

    Examples
    --------
    >>> import motionstyle as ms, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "walk.bvh"
    >>> ms.write_bvh(ms.demo_walk(), path)
    >>> source = BvhSource(path)
    >>> sum(rows.shape[0] for rows in source.chunks()) == source.n_frames
    True
    """

    def __init__(self, path: str | os.PathLike[str], *, chunk_frames: int = 16384, cache_bytes: int = 1 << 28,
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

    def _load(self) -> None:
        with _open(self.path) as handle:
            status = _fstat(handle, self.path)
            if not stat.S_ISREG(status.st_mode):
                self._read_once(handle)
                return
            self._identity = _identity(status)
            if status.st_size <= self.cache_bytes:
                self._header, self._motion = _read_all(handle, self.path)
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
        kept: list[np.ndarray] | None = []
        block = _block_bytes(self.chunk_frames, header.skeleton.n_channels)
        for rows in _iter_rows(tee, header, head, self.path, block):
            if kept is not None:
                kept.append(rows)
                if tee.written > self.cache_bytes:
                    kept = None
        self._header, self._spool = header, spool
        if kept is not None:
            self._motion = _motion(header, kept)

    def _rows(self) -> Iterator[np.ndarray]:
        header = self.header
        if self._motion is not None:
            return self._motion.chunks(self.chunk_frames)
        block = _block_bytes(self.chunk_frames, header.skeleton.n_channels)
        if self._spool is not None:
            return _iter_rows(_PRead(self._spool.fileno(), header.data_start), header, b"", self.path, block)
        return self._read_pass(block)

    def _read_pass(self, block: int) -> Iterator[np.ndarray]:
        with _open(self.path) as handle:
            self._check_unchanged(handle)
            handle.seek(self.header.data_start)
            yield from _iter_rows(handle, self.header, b"", self.path, block)
            self._check_unchanged(handle)

    def _check_unchanged(self, handle: BinaryIO) -> None:
        if _identity(_fstat(handle, self.path)) != self._identity:
            raise BvhError("the file changed while it was being read (replaced or modified between passes); "
                           "run again once it is complete", self.path)


def _identity(status: os.stat_result) -> tuple[int, ...]:
    return status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns, status.st_ctime_ns


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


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


def _read(handle: BinaryIO, size: int, path: str | os.PathLike[str] | None) -> bytes:
    try:
        return handle.read(size)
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


def _read_all(handle: Any, path: str | os.PathLike[str] | None) -> tuple[BvhHeader, Motion]:
    header, head = _read_header_from(handle, path)
    return header, _motion(header, list(_iter_rows(handle, header, head, path, _BLOCK_MAX)))


def _motion(header: BvhHeader, blocks: list[np.ndarray]) -> Motion:
    if len(blocks) == 1:
        rows = blocks[0]
    else:
        rows = np.empty((sum(b.shape[0] for b in blocks), header.skeleton.n_channels), order="F")
        start = 0
        for block in blocks:
            rows[start : start + block.shape[0]] = block
            start += block.shape[0]
    rows.flags.writeable = False
    return header.empty_motion().with_channels(rows)


def _read_header_from(handle: Any, path: str | os.PathLike[str] | None,
                      block: int = _HEADER_BLOCK) -> tuple[BvhHeader, bytes]:
    """Read ``handle`` up to the end of the ``Frame Time:`` line; the header and the bytes read
    beyond it. Refuses a stream that does not start like a BVH file as soon as it has 9 bytes
    of text, and a header longer than :data:`MAX_HEADER_BYTES`."""
    buf = bytearray()
    start = 0
    started = found = False
    motion: tuple[int, int] | None = None
    search = 0
    while True:
        more = _read(handle, block, path)
        final = not more
        buf += more
        if not started:
            start = _BLANKS.match(buf, start or (len(_BOM) if buf.startswith(_BOM) else 0)).end()  # type: ignore[union-attr]
            if len(buf) - start >= 9 or final:
                if bytes(buf[start : start + 9]).upper() != b"HIERARCHY":
                    _parse_header(bytes(buf), path, final)  # raises: not a BVH file
                started = True
        if started and not found:
            motion, search = _find_motion(buf, search, final)
            found = motion is not None
        if found and (final or _header_complete(buf, motion[1])):  # type: ignore[index]
            data = bytes(buf)
            header = _parse_header(data, path, final, motion)
            return header, data[header.data_start :]
        if len(buf) > MAX_HEADER_BYTES:
            data = bytes(buf)
            try:
                _parse_header(data, path, True, motion)
            except BvhError as exc:
                if not exc.reason.startswith(("unexpected end of hierarchy", "no MOTION section")):
                    raise
            raise BvhError(f"the header is longer than {MAX_HEADER_BYTES >> 20} MiB without a complete "
                           "'MOTION', 'Frames:', 'Frame Time:' section", path)
        if final:
            _parse_header(bytes(buf), path, final)  # raises: no MOTION (or a hierarchy error)
            raise BvhError("no MOTION section after the hierarchy", path)  # pragma: no cover


_BLANKS = re.compile(rb"[ \t\v\f\r\n]*")
_EOL = re.compile(rb"\r\n?|\n")


def _find_motion(data: bytes | bytearray, start: int, final: bool) -> tuple[tuple[int, int] | None, int]:
    """The first line holding only ``MOTION`` at or after ``start``: (its start, the end of the
    word and blanks after it), and where to search next if there is none yet."""
    pos = start
    while (i := data.find(b"MOTION", pos)) >= 0:
        pos = i + 1
        a = i
        while a > 0 and data[a - 1] in b" \t":
            a -= 1
        if a > 0 and data[a - 1] not in b"\r\n":
            continue
        b = i + 6
        while b < len(data) and data[b] in b" \t":
            b += 1
        if b == len(data) and not final:
            return None, a  # the line may go on in the next block
        if b == len(data) or data[b] in b"\r\n":
            return (a, b), a
    return None, max(start, len(data) - 64)


def _header_complete(data: bytes | bytearray, pos: int) -> bool:
    """Whether the MOTION, Frames and Frame Time lines after ``pos`` are complete (and a
    CR that ends them cannot be half of a CRLF still to come)."""
    for _ in range(3):
        match = _EOL.search(data, pos)
        if match is None:
            return False
        pos = match.end()
    return pos < len(data)


def _parse_header(data: bytes, path: str | os.PathLike[str] | None, final: bool = True,
                  motion: tuple[int, int] | None = None) -> BvhHeader:
    bom = len(_BOM) if data.startswith(_BOM) else 0
    if motion is None:
        motion = _find_motion(data, bom, final)[0]
    if motion is None:
        if not data[bom:].strip():
            raise BvhError("empty file", path)
        hierarchy = _decode(data[bom:])
        _parse_hierarchy(*hierarchy, path)  # reports hierarchy errors first
        raise BvhError("no MOTION section after the hierarchy", path, _count_line_ends(data) + 1)
    head = data[bom : motion[0]]
    skeleton = _parse_hierarchy(*_decode(head), path)
    motion_line = _count_line_ends(head) + 1
    frames, frame_time_text, data_start, data_line = _parse_motion_header(data, motion[1], motion_line, path)
    newline = "\r\n" if head.endswith(b"\r\n") else "\r" if head.endswith(b"\r") else "\n"
    return BvhHeader(skeleton, frames, frame_time_text, newline, data_start, data_line, data[motion[0] : data_start])


def _check_frame_count(count: int, header: BvhHeader, last_line: int, path) -> None:
    if count != header.frames:
        raise BvhError(f"'Frames: {header.frames}' declared but the file has {count} frames", path, last_line)


def _last_line_end(data: bytes) -> int:
    """Offset just after the last complete line (0 if none); a CR at the very end is not a line
    end yet, since an LF may follow in the next block."""
    lf = data.rfind(b"\n")
    cr = data.rfind(b"\r", lf + 1, len(data) - 1)
    return max(lf, cr) + 1


def _decode(raw: bytes) -> tuple[str, str]:
    """The hierarchy as text to parse (UTF-8, else Latin-1) and as text to write back (the
    same, with bytes that are not UTF-8 kept as surrogates, so they are written as read)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1"), raw.decode("utf-8", "surrogateescape")
    return text, text


_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_TOKEN = re.compile(r"\r\n?|\n|[{}]|[^ \t\v\f\r\n{}]+")


_Token = tuple[str, int, int, int]
_Span = tuple[int, int]  # start and end offsets in a text


class _Tokens:
    """Hierarchy tokens (word, line, column, offset in the text), produced lazily and consumed
    front to back.

    Whitespace is ASCII (space, tab, VT, FF); lines end at LF, CRLF or CR only.
    """

    def __init__(self, text: str, path: str | os.PathLike[str] | None) -> None:
        self.path = path
        self._matches = _TOKEN.finditer(text)
        self.line, self._line_start = 1, 0
        self._next = self._scan()

    def _scan(self) -> _Token | None:
        for match in self._matches:
            word = match.group()
            if word[0] in "\r\n":
                self.line += 1
                self._line_start = match.end()
                continue
            return word, self.line, match.start() - self._line_start + 1, match.start()
        return None

    def error(self, reason: str, token: _Token | None = None) -> BvhError:
        if token is None:
            return BvhError(reason, self.path, self.line)
        return BvhError(reason, self.path, token[1], token[2])

    def peek(self) -> _Token | None:
        return self._next

    def advance(self) -> None:
        self._next = self._scan()

    def next(self, what: str) -> _Token:
        token = self._next
        if token is None:
            raise self.error(f"unexpected end of hierarchy, expected {what}")
        self.advance()
        return token

    def expect(self, word: str) -> _Token:
        token = self.next(f"'{word}'")
        if token[0].upper() != word.upper():
            raise self.error(f"expected '{word}', got '{_shown(token[0])}'", token)
        return token

    def rest_of_line(self, line: int) -> list[_Token]:
        out = []
        while (token := self._next) is not None and token[1] == line and token[0] not in "{}":
            out.append(token)
            self.advance()
        return out

    def number(self) -> tuple[float, _Token]:
        """The next token's value as a number (an offset), and the token."""
        token = self.next("a number")
        if len(token[0]) > _NUMBER_CHARS:  # as a motion line's 64 bytes a value
            raise self.error(f"number '{_shown(token[0])}' is longer than {_NUMBER_CHARS} characters", token)
        if not _NUMBER.fullmatch(token[0]):
            raise self.error(f"expected a number, got '{_shown(token[0])}'", token)
        value = float(token[0])
        if not math.isfinite(value):
            raise self.error(f"non-finite number '{_shown(token[0])}'", token)
        if abs(value) > MAX_POSITION:
            raise self.error(f"offset '{_shown(token[0])}' is out of range (beyond ±{MAX_POSITION:,.0f})", token)
        return value, token


def _parse_hierarchy(text: str, written: str, path: str | os.PathLike[str] | None,
                     spans: list[tuple[_Span, _Span]] | None = None) -> Skeleton:
    """The skeleton of ``text`` (iteratively: nesting is limited by :data:`MAX_DEPTH`, not by
    Python's stack); ``written`` is kept as its hierarchy text. ``spans`` receives, joint by
    joint, where its three OFFSET numbers and its CHANNELS count and names lie in ``text``."""
    tokens = _Tokens(text, path)
    first = tokens.peek()
    if first is None or first[0].upper() != "HIERARCHY":
        raise tokens.error("not a BVH file: expected 'HIERARCHY' at the start", first)
    tokens.advance()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[np.ndarray | None] = []
    seen: dict[str, int] = {}
    open_joints: list[tuple[int, str, int]] = []  # (index, name, line) from the root down

    def span(first: _Token, last: _Token) -> _Span:
        return first[3], last[3] + len(last[0])

    def offset3() -> tuple[tuple[float, float, float], _Span]:
        tokens.expect("OFFSET")
        (x, first), (y, _), (z, last) = tokens.number(), tokens.number(), tokens.number()
        return (x, y, z), span(first, last)

    def begin(keyword: _Token, parent: int) -> None:
        if len(open_joints) >= MAX_DEPTH:
            raise tokens.error(f"joints nested more than {MAX_DEPTH} levels deep", keyword)
        name_tokens = tokens.rest_of_line(keyword[1])
        if not name_tokens:
            raise tokens.error(f"{_shown(keyword[0])} needs a joint name", keyword)
        name = " ".join(t[0] for t in name_tokens)
        problem = name_problem(name)
        if problem:
            raise tokens.error(f"joint name '{_shown(name)}' {problem}", name_tokens[0])
        if name in seen:
            raise tokens.error(f"duplicate joint name '{_shown(name)}' (first at line {seen[name]})", name_tokens[0])
        seen[name] = keyword[1]
        index = len(names)
        names.append(name)
        parents.append(parent)
        end_sites.append(None)
        tokens.expect("{")
        offset, numbers = offset3()
        offsets.append(offset)
        chan_token = tokens.peek()
        if chan_token is None or chan_token[0].upper() != "CHANNELS":
            raise tokens.error(f"joint '{_shown(name)}': expected CHANNELS after OFFSET", chan_token)
        tokens.advance()
        listed, items = _channel_list(tokens, chan_token, name)
        channels.append(listed)
        if spans is not None:
            spans.append((numbers, span(items[0], items[-1])))
        open_joints.append((index, name, keyword[1]))

    while True:
        if not open_joints:
            token = tokens.peek()
            if token is None:
                break
            tokens.advance()
            if token[0] == "MOTION":  # the hierarchy ends at a line of MOTION alone: here more follows it
                raise tokens.error("MOTION must stand alone on its line ('Frames:' and 'Frame Time:' on the "
                                   "lines after it)", token)
            if token[0].upper() != "ROOT":
                raise tokens.error(f"expected 'ROOT' or 'MOTION', got '{_shown(token[0])}'", token)
            begin(token, -1)
            continue
        index, name, opened = open_joints[-1]
        token = tokens.next(f"'}}' closing joint '{_shown(name)}' (opened at line {opened})")
        word = token[0].upper()
        if word == "}":
            open_joints.pop()
        elif word == "JOINT":
            begin(token, index)
        elif word == "END":
            tokens.expect("Site")
            if end_sites[index] is not None:
                raise tokens.error(f"joint '{_shown(name)}' has a second End Site", token)
            tokens.expect("{")
            end_sites[index] = np.array(offset3()[0])
            tokens.expect("}")
        else:
            raise tokens.error(f"unexpected '{_shown(token[0])}' in joint '{_shown(name)}'", token)
    if not names:
        raise tokens.error("the hierarchy has no ROOT joint")
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), tuple(channels),
                    tuple(end_sites), hierarchy_text=written)


def _channel_list(tokens: _Tokens, keyword: _Token, joint: str) -> tuple[tuple[str, ...], list[_Token]]:
    """A joint's channel names, and the tokens of its CHANNELS line after the keyword."""
    items = tokens.rest_of_line(keyword[1])
    if not items:
        raise tokens.error("CHANNELS needs a count", keyword)
    count_token, names = items[0], items[1:]
    if not re.fullmatch(r"[0-9]{1,9}", count_token[0]):
        raise tokens.error(f"CHANNELS count must be a whole number, got '{_shown(count_token[0])}'", count_token)
    count = int(count_token[0])
    if count not in (0, 3, 6):
        raise tokens.error(f"CHANNELS needs 0, 3 or 6 names, got {count}", count_token)
    if len(names) != count:
        raise tokens.error(f"CHANNELS says {count} but lists {len(names)} names", count_token)
    kinds = []
    for name in names:
        kind = name[0].lower()
        if kind not in VALID_CHANNELS:
            raise tokens.error(f"unknown channel '{_shown(name[0])}' in joint '{_shown(joint)}'", name)
        if kind in kinds:
            raise tokens.error(f"channel '{name[0]}' listed twice in joint '{_shown(joint)}'", name)
        kinds.append(kind)
    n_rot = sum(k.endswith("rotation") for k in kinds)
    if n_rot not in (0, 3):
        raise tokens.error(f"joint '{_shown(joint)}' needs 0 or 3 rotation channels, got {n_rot}", keyword)
    return tuple(name[0] for name in names), items


_LINE_END = rb"(?:\r\n|\r|\n|\Z)"
_FRAMES = re.compile(rb"[ \t]*Frames:[ \t]*(\S*)[ \t]*" + _LINE_END)
_FRAME_TIME = re.compile(rb"[ \t]*Frame[ \t]+Time:[ \t]*(\S*)[ \t]*" + _LINE_END)


def _parse_motion_header(
    data: bytes, pos: int, motion_line: int, path: str | os.PathLike[str] | None
) -> tuple[int, str, int, int]:
    """Parse ``Frames:`` and ``Frame Time:`` after the MOTION line (``pos``: its end); return
    frames, literal frame time, data offset and line."""
    match = _EOL.match(data, pos)
    pos = match.end() if match else len(data)
    line = motion_line + 1
    match = _FRAMES.match(data, pos)
    if match is None:
        raise BvhError("expected 'Frames: <count>' after MOTION", path, line)
    text = match.group(1).decode("utf-8", "backslashreplace")
    if not re.fullmatch(r"[0-9]{1,15}", text):
        raise BvhError(f"Frames: needs a whole number, got '{_shown(text)}'", path, line)
    frames = int(text)
    if frames == 0:
        raise BvhError("Frames: 0: the file has no motion", path, line)
    pos, line = match.end(), line + 1
    match = _FRAME_TIME.match(data, pos)
    if match is None:
        raise BvhError("expected 'Frame Time: <seconds>' after Frames:", path, line)
    frame_time_text = match.group(1).decode("utf-8", "backslashreplace")
    if not _NUMBER.fullmatch(frame_time_text):
        raise BvhError(f"Frame Time: needs a number, got '{_shown(frame_time_text)}'", path, line)
    problem = frame_time_problem(float(frame_time_text))
    if problem is not None:
        raise BvhError(f"Frame Time: {problem}, got '{_shown(frame_time_text)}'", path, line)
    return frames, frame_time_text, match.end(), line + 1


def _iter_rows(handle: Any, header: BvhHeader, head: bytes, path: str | os.PathLike[str] | None,
               block: int) -> Iterator[np.ndarray]:
    """The motion rows of ``head`` and the rest of ``handle``, a block of text at a time, checked
    against ``Frames:``."""
    n_channels = header.skeleton.n_channels
    line, done = header.data_line, 0
    for chunk, line in _line_blocks(handle, head, path, block, n_channels, header.data_line):
        if not chunk.isspace():
            rows = parse_motion_lines(chunk, n_channels, line, path, header.frames - done, done,
                                      skeleton=header.skeleton)
            done += rows.shape[0]
            yield rows
        line += _count_line_ends(chunk)
    _check_frame_count(done, header, line, path)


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


# ---------------------------------------------------------------------------- writing
def write_bvh(motion: Motion, path: str | os.PathLike[str], *, overwrite: bool = False,
              positions: str = "all") -> None:
    """Write ``motion`` to ``path`` atomically (temporary file in the same folder, then rename).

    The hierarchy is written verbatim if it was read from a file, the ``Frame Time`` literally,
    and each value as the shortest decimal that reads back to the same float64.
    ``positions="root"`` writes position channels on the roots only, for readers that misread
    them on other joints (see :func:`write_bvh_chunks`).

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    MotionError
        If the clip has no frame, a value is NaN, infinite or beyond what :func:`read_bvh`
        reads (it would make an unreadable file), or, with ``positions="root"``, a joint's
        position channels move.
    """
    write_bvh_chunks(motion, motion.n_frames, [motion.channels], path, overwrite=overwrite, positions=positions)


def write_bvh_chunks(template: Motion, n_frames: int, chunks: Iterable[np.ndarray],
                     path: str | os.PathLike[str], *, overwrite: bool = False, positions: str = "all",
                     source: BvhSource | None = None) -> None:
    """Write a BVH file whose motion rows arrive in chunks (skeleton and timing of ``template``).

    Like :func:`write_bvh`, atomic: if the chunks stop early, raise, or do not add up to
    ``n_frames``, nothing is left at ``path``. Memory is one chunk, whatever the options.

    Parameters
    ----------
    positions : {"all", "root"}, default "all"
        ``"all"`` writes every channel. ``"root"`` writes position channels on the roots only:
        in BVH a joint's position channels replace its OFFSET (see :mod:`motionstyle.fk`), but
        three.js, fairmotion and PyMO add them to it, and pybvh refuses them. Another joint's
        positions in the first frame become its OFFSET; in every frame they must lie within
        1e-6 of the body's size of them, else a :class:`MotionError` names the joint and how
        far it moves. A root's OFFSET becomes 0 0 0 (its positions place it in either reading).
        The only child of a root, if it has positions (the pelvis under Bandai-Namco's
        ``joint_Root``), keeps its OFFSET and its movement goes to the root's positions, turned
        by the root's rotation: every joint from it down keeps its world position, and the
        root follows it.
    source : BvhSource, optional
        The file the rows were made from (its channels, ``n_frames`` frames): a value equal to
        the source's (the same float64) is written as the source spells it, with the source's
        spacing and line ends and its ``MOTION`` lines, so a diff of the two files shows only
        what changed.

    Examples
    --------
    Position channels on every joint (Bandai-Namco style): the root's only child (``Leg``)
    moves the root, the constant ones (``Foot``'s) become the OFFSET:

    >>> import tempfile, pathlib
    >>> six = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    >>> clip = parse_bvh(f"HIERARCHY\\nROOT Hips\\n{{ OFFSET 5 5 5 {six}\\nJOINT Leg\\n{{ OFFSET 0 -9 0 {six}\\n"
    ...                  f"JOINT Foot\\n{{ OFFSET 0 -9 0 {six}\\nEnd Site {{ OFFSET 0 -5 0 }} }} }} }}\\nMOTION\\n"
    ...                  "Frames: 2\\nFrame Time: 0.04\\n1 90 2 0 0 0 0 -10 0 10 0 0 0 -9.5 0 0 0 0\\n"
    ...                  "2 91 2 0 0 0 0 -10 0 20 0 0 0 -9.5 0 0 0 0\\n".encode())
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "portable.bvh"
    >>> write_bvh_chunks(clip, clip.n_frames, clip.chunks(1), path, positions="root")
    >>> print(path.read_text(), end="")
    HIERARCHY
    ROOT Hips
    { OFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    JOINT Leg
    { OFFSET 0 -9 0 CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Foot
    { OFFSET 0 -9.5 0 CHANNELS 3 Zrotation Xrotation Yrotation
    End Site { OFFSET 0 -5 0 } } } }
    MOTION
    Frames: 2
    Frame Time: 0.04
    1.0 89.0 2.0 0.0 0.0 0.0 10.0 0.0 0.0 0.0 0.0 0.0
    2.0 90.0 2.0 0.0 0.0 0.0 20.0 0.0 0.0 0.0 0.0 0.0
    """
    if positions not in POSITION_MODES:
        raise SettingsError(f"positions must be one of {', '.join(POSITION_MODES)}, got {positions!r}")
    if source is not None and (source.n_frames, source.skeleton.n_channels) != (n_frames, template.skeleton.n_channels):
        raise MotionError(f"{path}: the source {source.path} has {source.n_frames} frames of "
                          f"{source.skeleton.n_channels} channels, the rows {n_frames} of "
                          f"{template.skeleton.n_channels}")
    if n_frames < 1:  # "Frames: 0" is refused on reading: what is written must read back
        raise MotionError(f"{path}: refusing to write a clip of {n_frames} frames (a BVH file holds one at least)")
    chunks = iter(chunks)
    first = next(chunks, None)  # the portable layout's OFFSETs come from the first frame
    portable = _Portable(template.skeleton, first, path) if positions == "root" else None
    skeleton = template.skeleton if portable is None else portable.skeleton
    if skeleton.hierarchy_text is None:
        _check_writable(skeleton, path)
    nl = template.newline
    frame_time = template.frame_time_text
    if frame_time is None or not _NUMBER.fullmatch(frame_time):  # only what read_bvh reads back
        frame_time = repr(template.frame_time)
    hierarchy = skeleton.to_hierarchy_text(nl)
    if not hierarchy.endswith(("\n", "\r")):
        hierarchy += nl
    motion_lines = f"MOTION{nl}Frames: {n_frames}{nl}Frame Time: {frame_time}{nl}".encode()
    spelling = None
    if source is not None and skeleton.n_channels:
        spelling = _Spelling(source, np.arange(skeleton.n_channels) if portable is None else portable.columns)
        own = source.header
        if (own.frame_time_text, own.newline) == (frame_time, nl) and own.motion_text.endswith((b"\n", b"\r")):
            motion_lines = own.motion_text
    bounds = channel_bounds(skeleton)
    with atomic_write(path, overwrite=overwrite) as handle:
        handle.write(hierarchy.encode("utf-8", "surrogateescape"))  # bytes not UTF-8 as they were read
        handle.write(motion_lines)
        written = 0
        for rows in () if first is None else itertools.chain([first], chunks):
            if not np.isfinite(rows).all():
                raise MotionError(f"{path}: refusing to write NaN or infinite values")
            out = rows if portable is None else portable.rows(rows)
            if not _within(out, bounds):
                raise MotionError(f"{path}: refusing to write values beyond ±{MAX_ROTATION:g} degrees or "
                                  f"±{MAX_POSITION:g} units (they could not be read back)")
            if spelling is None:
                write_frames(out, handle, nl)
            else:
                spelling.write(out, handle)
            written += rows.shape[0]
        if written != n_frames:
            raise OutputError(f"{path}: {written} frames written, {n_frames} announced")
        if spelling is not None:
            spelling.finish(handle)


class _Portable:
    """``positions="root"``: the skeleton written, its columns, and how each chunk of rows
    becomes them (see :func:`write_bvh_chunks`)."""

    def __init__(self, skeleton: Skeleton, first: np.ndarray | None, path: str | os.PathLike[str]) -> None:
        self.source, self.path, self.done = skeleton, path, 0
        roots = set(np.flatnonzero(skeleton.parents < 0).tolist())
        self.hoists = [(r, skeleton.children[r][0]) for r in sorted(roots) if len(skeleton.children[r]) == 1
                       and skeleton.position_xyz(r).size and skeleton.position_xyz(skeleton.children[r][0]).size]
        hoisted = {child for _, child in self.hoists}
        frame = None if first is None or not first.shape[0] else first[0]
        offsets = skeleton.offsets.copy()
        folds: list[tuple[int, np.ndarray]] = []  # (joint, its X Y Z columns): positions that become the OFFSET
        for j in range(skeleton.n_joints):
            columns = skeleton.position_xyz(j)
            if j in roots and columns.size:
                offsets[j] = 0.0
            elif columns.size and j not in hoisted:
                folds.append((j, columns))
                if frame is not None:
                    offsets[j] = frame[columns]
        self.folds = [j for j, _ in folds]
        self.fold_columns = np.concatenate([c for _, c in folds]) if folds else np.zeros(0, np.intp)
        self.fold_values = offsets[self.folds].ravel()
        self.tolerance = 0.0 if frame is None else 1e-6 * _body_size(skeleton, frame)
        channels = tuple(chans if j in roots else tuple(c for c in chans if c.lower() not in POSITION_CHANNELS)
                         for j, chans in enumerate(skeleton.channels))
        self.columns = np.array([skeleton.channel_starts[j] + i for j, chans in enumerate(skeleton.channels)
                                 for i, c in enumerate(chans) if j in roots or c.lower() not in POSITION_CHANNELS],
                                dtype=np.intp)
        where = np.full(skeleton.n_channels, -1, dtype=np.intp)
        where[self.columns] = np.arange(self.columns.size)
        self.targets = [where[skeleton.position_xyz(root)] for root, _ in self.hoists]
        text = None if skeleton.hierarchy_text is None else _edited_hierarchy(skeleton, offsets, channels)
        self.skeleton = Skeleton(skeleton.names, skeleton.parents, offsets, channels, skeleton.end_sites, text)

    def rows(self, rows: np.ndarray) -> np.ndarray:
        """``rows`` as written: the folded positions checked, the hoisted ones moved to the root."""
        self._check_folds(rows)
        out = rows[:, self.columns]
        skel = self.source
        for (root, child), target in zip(self.hoists, self.targets):
            step = rows[:, skel.position_xyz(child)] - skel.offsets[child]
            if skel.has_rotation(root):
                turn = euler_to_quat(rows[:, skel.rotation_index[root]][:, None], (skel.rotation_order(root),))
                step = quat_apply(turn[:, 0], step)
            out[:, target] = rows[:, skel.position_xyz(root)] + step
        self.done += rows.shape[0]
        return out

    def _check_folds(self, rows: np.ndarray) -> None:
        moved = np.abs(rows[:, self.fold_columns] - self.fold_values)
        if (moved <= self.tolerance).all():
            return
        far = moved.reshape(rows.shape[0], len(self.folds), 3).max(axis=2)
        frame, k = np.unravel_index(int(np.argmax(far)), far.shape)
        name = printable(repr(self.source.names[self.folds[k]]), 60)
        raise MotionError(f"{self.path}: --positions root cannot fold the position channels of joint {name} into "
                          f"its OFFSET: they move {far[frame, k]:.6g} units away from frame 1's (at frame "
                          f"{self.done + frame + 1}), more than {self.tolerance:.3g} (1e-6 of the body's size); "
                          "keep them with --positions all")


def _body_size(skeleton: Skeleton, frame: np.ndarray) -> float:
    """The largest extent of the pose of one frame (joints and End Sites), in file units."""
    points = forward_kinematics(Motion(skeleton, frame[None], 1.0)).positions[0]
    return float(np.ptp(points, axis=0).max())


def _edited_hierarchy(skeleton: Skeleton, offsets: np.ndarray, channels: tuple[tuple[str, ...], ...]) -> str:
    """The skeleton's hierarchy text with the OFFSET numbers and CHANNELS lists that change
    rewritten, and every other character as it was."""
    text = skeleton.hierarchy_text
    assert text is not None
    spans: list[tuple[_Span, _Span]] = []
    _parse_hierarchy(text, text, None, spans)
    edits = []
    for j, (numbers, listed) in enumerate(spans):
        if not np.array_equal(offsets[j], skeleton.offsets[j]):
            edits.append((numbers, _fmt3(offsets[j])))
        if channels[j] != skeleton.channels[j]:
            edits.append((listed, " ".join((str(len(channels[j])), *channels[j]))))
    pieces, done = [], 0
    for (start, end), new in sorted(edits):
        pieces += [text[done:start], new]
        done = end
    return "".join([*pieces, text[done:]])


_SPLICE_BYTES = 1 << 20  # about this much source text is rewritten at a time


class _Spelling:
    """The source's motion lines, taken in step with the rows written: each line as it was,
    with the values that differ (and the columns not written) replaced (see ``source=``)."""

    def __init__(self, source: BvhSource, columns: np.ndarray) -> None:
        self.source = source
        self.n_channels = n = source.skeleton.n_channels
        self.blocks = source.motion_text()
        self.old = _Rows(source._rows())  # the source's values, to tell which ones changed
        self.text = b""  # source text not written yet, and where its values start and end
        self.starts = self.ends = np.zeros(0, dtype=np.intp)
        self.columns = columns
        # a column not written goes with the space before it; those that begin a line, with the space after them
        self.cut_before = np.ones(n, dtype=bool)
        self.cut_before[columns] = False
        dropped = np.flatnonzero(self.cut_before)
        self.lead = int(np.searchsorted(dropped - np.arange(dropped.size), 0, side="right"))
        self.cut_before[: self.lead] = False
        self.rows_at_once = max(1, _SPLICE_BYTES // (8 * n))

    def write(self, rows: np.ndarray, handle: BinaryIO) -> None:
        for start in range(0, rows.shape[0], self.rows_at_once):
            handle.write(self._splice(rows[start : start + self.rows_at_once]))

    def finish(self, handle: BinaryIO) -> None:
        """What follows the last frame (blank lines at most), to the end of the source."""
        handle.write(self.text)
        for block, _ in self.blocks:
            handle.write(block)

    def _splice(self, rows: np.ndarray) -> bytes:
        k, n = rows.shape[0], self.n_channels
        text, starts, ends = self._take(k)
        edited = np.zeros((k, n), dtype=bool)  # the kept values that changed (the sign of zero too)
        edited[:, self.columns] = rows.view(np.int64) != self.old.take(k)[:, self.columns].view(np.int64)
        cut = edited | self.cut_before
        cut_from, cut_to = starts.copy(), ends.copy()
        cut_from[:, self.cut_before] = ends[:, np.flatnonzero(self.cut_before) - 1]
        if self.lead:
            cut[:, 0] = True
            cut_to[:, 0] = starts[:, self.lead]
        # the edits in the order of the text: row by row, column by column
        start, end, inserted = cut_from[cut], cut_to[cut], edited[cut]
        changed = rows[edited[:, self.columns]]
        spelled, written = format_values(changed, np.full(changed.size, -1))
        lengths = np.zeros(start.size, dtype=np.intp)
        lengths[inserted] = written
        # the output: text before the first edit, its new text, text up to the next edit, ...
        kept_from = np.concatenate(([0], end))
        kept_len = np.concatenate((start, [len(text)])) - kept_from
        new_from = len(text) + np.cumsum(lengths) - lengths
        piece_from = np.column_stack((kept_from[:-1], new_from)).ravel()
        piece_len = np.column_stack((kept_len[:-1], lengths)).ravel()
        piece_from, piece_len = np.append(piece_from, kept_from[-1]), np.append(piece_len, kept_len[-1])
        shift = (piece_from - (np.cumsum(piece_len) - piece_len)).astype(np.int32)  # a few MiB: int32 is enough
        index = np.repeat(shift, piece_len)
        index += np.arange(index.size, dtype=np.int32)
        return np.frombuffer(text + spelled, dtype=np.uint8)[index].tobytes()

    def _take(self, n_frames: int) -> tuple[bytes, np.ndarray, np.ndarray]:
        """The source text of the next ``n_frames`` frames, and where their values start and end in it."""
        need = n_frames * self.n_channels
        while self.starts.size < need:
            block = next(self.blocks, None)
            if block is None:
                raise BvhError("the file changed while it was being read; run again once it is complete",
                               self.source.path)
            starts, ends = _value_spans(block[0])
            self.starts = np.concatenate((self.starts, starts + len(self.text)))
            self.ends = np.concatenate((self.ends, ends + len(self.text)))
            self.text += block[0]
        line_end = _EOL.search(self.text, int(self.ends[need - 1]))
        cut = line_end.end() if line_end else len(self.text)
        text, self.text = self.text[:cut], self.text[cut:]
        shape = (n_frames, self.n_channels)
        starts, ends = self.starts[:need].reshape(shape), self.ends[:need].reshape(shape)
        self.starts, self.ends = self.starts[need:] - cut, self.ends[need:] - cut
        return text, starts, ends


def _value_spans(lines: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Where each value of complete motion lines starts and ends: values are separated by
    spaces, tabs and line ends (no other byte up to 32 is in a line that reads)."""
    blank = np.frombuffer(lines, dtype=np.uint8) <= 32
    edges = np.flatnonzero(blank[1:] != blank[:-1]) + 1
    if blank.size and not blank[0]:
        edges = np.concatenate(([0], edges))
    if blank.size and not blank[-1]:
        edges = np.append(edges, blank.size)
    return edges[0::2], edges[1::2]


class _Rows:
    """Rows of blocks, taken a given number at a time."""

    def __init__(self, blocks: Iterator[np.ndarray]) -> None:
        self.blocks, self.pending = blocks, np.zeros((0, 0))

    def take(self, n: int) -> np.ndarray:
        parts, have = [], 0
        while have < n:
            if not self.pending.shape[0]:
                self.pending = next(self.blocks)
            part, self.pending = self.pending[: n - have], self.pending[n - have :]
            parts.append(part)
            have += part.shape[0]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


_WRITABLE_NAME = re.compile(r"[^ \t\v\f\r\n{}\x00-\x1f\x7f-\x9f]+(?: [^ \t\v\f\r\n{}\x00-\x1f\x7f-\x9f]+)*")


def _check_writable(skeleton: Skeleton, path) -> None:
    """A skeleton built in code, checked to read back as it is: names (single spaces, no braces
    or control characters), finite offsets within :data:`MAX_POSITION`, nesting within
    :data:`MAX_DEPTH`."""
    for name in skeleton.names:
        if not _WRITABLE_NAME.fullmatch(name):
            raise MotionError(f"{path}: joint name {printable(repr(name), 60)} cannot be written to BVH "
                              "(it would not read back the same)")
    ends = [e for e in skeleton.end_sites if e is not None]
    offsets = np.concatenate([skeleton.offsets.ravel(), *[np.asarray(e, float).ravel() for e in ends]])
    if not (np.abs(offsets) <= MAX_POSITION).all():
        raise MotionError(f"{path}: offsets must be finite and within ±{MAX_POSITION:,.0f} to be written")
    depth = np.zeros(skeleton.n_joints, dtype=np.intp)
    for j, parent in enumerate(skeleton.parents):
        depth[j] = 1 if parent < 0 else depth[parent] + 1
    if skeleton.n_joints and depth.max() > MAX_DEPTH:
        raise MotionError(f"{path}: joints nested {depth.max()} levels deep; BVH files are read to {MAX_DEPTH}")
