"""BVH reader and writer that keep a file as it was.

Reading keeps the hierarchy text verbatim, every channel in file order and spelling, the
literal ``Frame Time`` and the line ending; the motion section goes through polars' CSV
parser (C speed, correctly rounded) in one call. Writing reproduces the hierarchy text and
prints each value as the shortest decimal that reads back to the same float64, so
read → write → read is exact. Malformed input raises :class:`BvhError` naming file, line
and (where it applies) column.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from ..errors import BvhError, MotionError, OutputError
from ..motion import Motion
from ..skeleton import VALID_CHANNELS, Skeleton
from .files import atomic_write

_BOM = b"\xef\xbb\xbf"
_MOTION_LINE = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE)
_TOKEN = re.compile(r"[{}]|[^\s{}]+")


# ---------------------------------------------------------------------------- reading
def read_bvh(path: str | os.PathLike[str]) -> Motion:
    """Read a BVH file.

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
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise BvhError(f"cannot read: {exc.strerror}", path) from None
    return parse_bvh(data, path=path)


def parse_bvh(data: bytes, path: str | os.PathLike[str] | None = None) -> Motion:
    """Parse BVH content already in memory (``path`` only names it in errors)."""
    header = _parse_header(data, path)
    rows = parse_motion_lines(data[header.data_start:], header.skeleton.n_channels, header.data_line,
                       path, header.frames)
    _check_frame_count(rows.shape[0], header, data.count(b"\n") + 1, path)
    rows.flags.writeable = False
    return header.empty_motion().with_channels(rows)


@dataclass(frozen=True)
class BvhHeader:
    """Everything before the first motion line: skeleton, declared frames, timing, layout."""

    skeleton: Skeleton
    frames: int
    frame_time_text: str
    newline: str
    data_start: int  # byte offset of the first motion line (after any BOM)
    data_line: int  # its line number

    def empty_motion(self) -> Motion:
        """A zero-frame Motion with this header's skeleton and timing."""
        rows = np.zeros((0, self.skeleton.n_channels))
        return Motion(self.skeleton, rows, float(self.frame_time_text), self.frame_time_text, self.newline)


def _parse_header(data: bytes, path: str | os.PathLike[str] | None) -> BvhHeader:
    bom = len(_BOM) if data.startswith(_BOM) else 0
    match = _MOTION_LINE.search(data, bom)
    if match is None:
        if not data[bom:].strip():
            raise BvhError("empty file", path)
        _parse_hierarchy(_decode(data[bom:]), path)  # reports hierarchy errors first
        raise BvhError("no MOTION section after the hierarchy", path, data.count(b"\n") + 1)
    head = data[bom : match.start()]
    skeleton = _parse_hierarchy(_decode(head), path)
    motion_line = head.count(b"\n") + 1
    frames, frame_time_text, data_start, data_line = _parse_motion_header(data, match.end(), motion_line, path)
    newline = "\r\n" if head.endswith(b"\r\n") else "\n"
    return BvhHeader(skeleton, frames, frame_time_text, newline, data_start, data_line)


def _check_frame_count(count: int, header: BvhHeader, last_line: int, path) -> None:
    if count != header.frames:
        raise BvhError(f"'Frames: {header.frames}' declared but the file has {count} frames", path, last_line)


def read_bvh_header(path: str | os.PathLike[str], block: int = 1 << 20) -> BvhHeader:
    """Read and check only the header of a BVH file (hierarchy, ``Frames:``, ``Frame Time:``)."""
    try:
        with open(path, "rb") as handle:
            data = b""
            while more := handle.read(block):
                data += more
                motion = _MOTION_LINE.search(data)
                if motion is not None and data.count(b"\n", motion.end()) >= 3:
                    break
    except OSError as exc:
        raise BvhError(f"cannot read: {exc.strerror}", path) from None
    return _parse_header(data, path)


def iter_bvh_frames(path: str | os.PathLike[str], chunk_frames: int = 65536,
                    header: BvhHeader | None = None) -> Iterator[np.ndarray]:
    """The motion rows of a BVH file in chunks of about ``chunk_frames`` frames.

    Memory stays proportional to the chunk, whatever the file size; every chunk is checked
    as :func:`read_bvh` checks the whole file, and the total against ``Frames:``.
    """
    header = header or read_bvh_header(path)
    n_channels = header.skeleton.n_channels
    block = max(1 << 16, chunk_frames * n_channels * 10)
    line, done, carry = header.data_line, 0, b""
    try:
        with open(path, "rb") as handle:
            handle.seek(header.data_start)
            while True:
                more = handle.read(block)
                data = carry + more
                cut = data.rfind(b"\n") + 1 if more else len(data)
                chunk, carry = data[:cut], data[cut:]
                if chunk.strip():
                    rows = parse_motion_lines(chunk, n_channels, line, path, header.frames - done, done)
                    done += rows.shape[0]
                    yield rows
                line += chunk.count(b"\n")
                if not more:
                    break
    except OSError as exc:
        raise BvhError(f"cannot read: {exc.strerror}", path) from None
    _check_frame_count(done, header, line, path)


class BvhSource:
    """A BVH file as a :class:`~motionstyle.motion.ClipSource`: its motion rows in chunks, as
    often as fitting and writing need them.

    A file of at most ``cache_bytes`` is read once and kept in memory; a larger one is read
    again for each pass, chunk by chunk, so memory stays proportional to ``chunk_frames``.
    Nothing is read before the first use.

    Parameters
    ----------
    path : str or PathLike
    chunk_frames : int, default 16384
        Frames per chunk.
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
        self._passes_begun = 0
        self._done = 0

    @property
    def header(self) -> BvhHeader:
        """The file's header (read and checked on first use)."""
        if self._header is None:
            self._header = read_bvh_header(self.path)
        return self._header

    @property
    def skeleton(self) -> Skeleton:
        """The file's hierarchy."""
        return self.header.skeleton

    @property
    def n_frames(self) -> int:
        """Frames declared by the header (checked against the data on every pass)."""
        return self.header.frames

    def chunks(self) -> Iterator[np.ndarray]:
        """The motion rows, chunk by chunk, from the first frame."""
        self._passes_begun += 1
        total = max(self.passes, self._passes_begun) * self.n_frames
        for rows in self._rows():
            self._done += rows.shape[0]
            if self.progress is not None:
                self.progress(self._done, total)
            yield rows

    def _rows(self) -> Iterator[np.ndarray]:
        if self._motion is not None:
            return self._motion.chunks(self.chunk_frames)
        try:
            small = os.stat(self.path).st_size <= self.cache_bytes
        except OSError as exc:
            raise BvhError(f"cannot read: {exc.strerror}", self.path) from None
        if small:
            self._motion = read_bvh(self.path)
            return self._motion.chunks(self.chunk_frames)
        return iter_bvh_frames(self.path, self.chunk_frames, self.header)


def _decode(raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


class _Tokens:
    """Hierarchy tokens with their line and column, consumed front to back."""

    def __init__(self, text: str, path: str | os.PathLike[str] | None) -> None:
        self.path = path
        self.items: list[tuple[str, int, int]] = [
            (m.group(), lineno, m.start() + 1)
            for lineno, line in enumerate(text.splitlines(), start=1)
            for m in _TOKEN.finditer(line)
        ]
        self.pos = 0
        self.last_line = max(1, text.count("\n") + 1)

    def error(self, reason: str, token: tuple[str, int, int] | None = None) -> BvhError:
        if token is None:
            return BvhError(reason, self.path, self.last_line)
        return BvhError(reason, self.path, token[1], token[2])

    def peek(self) -> tuple[str, int, int] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self, what: str) -> tuple[str, int, int]:
        token = self.peek()
        if token is None:
            raise self.error(f"unexpected end of hierarchy, expected {what}")
        self.pos += 1
        return token

    def expect(self, word: str) -> tuple[str, int, int]:
        token = self.next(f"'{word}'")
        if token[0].upper() != word.upper():
            raise self.error(f"expected '{word}', got '{token[0]}'", token)
        return token

    def rest_of_line(self, line: int) -> list[tuple[str, int, int]]:
        out = []
        while (token := self.peek()) is not None and token[1] == line and token[0] not in "{}":
            out.append(token)
            self.pos += 1
        return out

    def number(self) -> float:
        token = self.next("a number")
        try:
            value = float(token[0])
        except ValueError:
            raise self.error(f"expected a number, got '{token[0]}'", token) from None
        if not math.isfinite(value):
            raise self.error(f"non-finite number '{token[0]}'", token)
        return value


def _parse_hierarchy(text: str, path: str | os.PathLike[str] | None) -> Skeleton:
    tokens = _Tokens(text, path)
    first = tokens.peek()
    if first is None or first[0].upper() != "HIERARCHY":
        raise tokens.error("not a BVH file: expected 'HIERARCHY' at the start", first)
    tokens.pos += 1
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[np.ndarray | None] = []
    seen: dict[str, int] = {}

    def offset3() -> tuple[float, float, float]:
        tokens.expect("OFFSET")
        return (tokens.number(), tokens.number(), tokens.number())

    def joint(keyword: tuple[str, int, int], parent: int) -> None:
        name_tokens = tokens.rest_of_line(keyword[1])
        if not name_tokens:
            raise tokens.error(f"{keyword[0]} needs a joint name", keyword)
        name = " ".join(t[0] for t in name_tokens)
        if name in seen:
            raise tokens.error(f"duplicate joint name '{name}' (first at line {seen[name]})", name_tokens[0])
        seen[name] = keyword[1]
        index = len(names)
        names.append(name)
        parents.append(parent)
        end_sites.append(None)
        tokens.expect("{")
        offsets.append(offset3())
        chan_token = tokens.peek()
        if chan_token is None or chan_token[0].upper() != "CHANNELS":
            raise tokens.error(f"joint '{name}': expected CHANNELS after OFFSET", chan_token)
        tokens.pos += 1
        channels.append(_channel_list(tokens, chan_token, name))
        while True:
            token = tokens.next(f"'}}' closing joint '{name}' (opened at line {keyword[1]})")
            word = token[0].upper()
            if word == "}":
                return
            if word == "JOINT":
                joint(token, index)
            elif word == "END":
                tokens.expect("Site")
                if end_sites[index] is not None:
                    raise tokens.error(f"joint '{name}' has a second End Site", token)
                tokens.expect("{")
                end_sites[index] = np.array(offset3())
                tokens.expect("}")
            else:
                raise tokens.error(f"unexpected '{token[0]}' in joint '{name}'", token)

    while (token := tokens.peek()) is not None:
        tokens.pos += 1
        if token[0].upper() != "ROOT":
            raise tokens.error(f"expected 'ROOT' or 'MOTION', got '{token[0]}'", token)
        joint(token, -1)
    if not names:
        raise tokens.error("the hierarchy has no ROOT joint")
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), tuple(channels),
                    tuple(end_sites), hierarchy_text=text)


def _channel_list(tokens: _Tokens, keyword: tuple[str, int, int], joint: str) -> tuple[str, ...]:
    items = tokens.rest_of_line(keyword[1])
    if not items:
        raise tokens.error("CHANNELS needs a count", keyword)
    count_token, names = items[0], items[1:]
    if not re.fullmatch(r"[0-9]{1,9}", count_token[0]):
        raise tokens.error(f"CHANNELS count must be a whole number, got '{count_token[0]}'", count_token)
    count = int(count_token[0])
    if count not in (0, 3, 6):
        raise tokens.error(f"CHANNELS needs 0, 3 or 6 names, got {count}", count_token)
    if len(names) != count:
        raise tokens.error(f"CHANNELS says {count} but lists {len(names)} names", count_token)
    kinds = []
    for name in names:
        kind = name[0].lower()
        if name[0].lower() not in VALID_CHANNELS:
            raise tokens.error(f"unknown channel '{name[0]}' in joint '{joint}'", name)
        if kind in kinds:
            raise tokens.error(f"channel '{name[0]}' listed twice in joint '{joint}'", name)
        kinds.append(kind)
    n_rot = sum(k.endswith("rotation") for k in kinds)
    if n_rot not in (0, 3):
        raise tokens.error(f"joint '{joint}' needs 0 or 3 rotation channels, got {n_rot}", keyword)
    return tuple(name[0] for name in names)


_FRAMES = re.compile(rb"[ \t]*Frames:[ \t]*(\S*)[ \t]*\r?(?:\n|$)")
_FRAME_TIME = re.compile(rb"[ \t]*Frame[ \t]+Time:[ \t]*(\S*)[ \t]*\r?(?:\n|$)")


def _parse_motion_header(
    data: bytes, pos: int, motion_line: int, path: str | os.PathLike[str] | None
) -> tuple[int, str, int, int]:
    """Parse ``Frames:`` and ``Frame Time:``; return frames, literal frame time, data offset and line."""
    pos = data.find(b"\n", pos) + 1 if data.find(b"\n", pos) >= 0 else len(data)
    line = motion_line + 1
    match = _FRAMES.match(data, pos)
    if match is None:
        raise BvhError("expected 'Frames: <count>' after MOTION", path, line)
    text = match.group(1).decode("latin-1")
    if not re.fullmatch(r"[0-9]{1,15}", text):
        raise BvhError(f"Frames: needs a whole number, got '{text[:40]}'", path, line)
    frames = int(text)
    if frames == 0:
        raise BvhError("Frames: 0: the file has no motion", path, line)
    pos, line = match.end(), line + 1
    match = _FRAME_TIME.match(data, pos)
    if match is None:
        raise BvhError("expected 'Frame Time: <seconds>' after Frames:", path, line)
    frame_time_text = match.group(1).decode("latin-1")
    try:
        frame_time = float(frame_time_text)
    except ValueError:
        raise BvhError(f"Frame Time: needs a number, got '{frame_time_text}'", path, line) from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BvhError(f"Frame Time: must be positive, got '{frame_time_text}'", path, line)
    return frames, frame_time_text, match.end(), line + 1


def parse_motion_lines(
    data: bytes, n_channels: int, first_line: int = 1, path: str | os.PathLike[str] | None = None,
    limit: int | None = None, first_frame: int = 0,
) -> np.ndarray:
    """Motion lines (complete lines of ``n_channels`` numbers) as a float64 array.

    The fast path is one polars CSV call; anything irregular is normalised or diagnosed.
    ``first_line`` and ``first_frame`` number the lines and frames in error messages.

    Raises
    ------
    BvhError
        For a line with the wrong count, a non-numeric or non-finite value, or more than
        ``limit`` rows.
    """
    most = math.inf if limit is None else limit
    values = _read_table(data, n_channels)
    if values is None and (normalised := _normalise_whitespace(data)) is not data:
        values = _read_table(normalised, n_channels)
    if values is None or values.shape[0] > most or not np.isfinite(values).all():
        values = _diagnose_rows(data, n_channels, first_line, path, most, first_frame)
    return values


def _read_table(data: bytes, n_channels: int) -> np.ndarray | None:
    """Rows of exactly ``n_channels`` single-space separated numbers (a trailing space on the
    lines is allowed), or None if the data does not have that shape."""
    if n_channels == 0 or not data.strip():
        return None
    schema: dict[str, type[pl.DataType]] = {f"c{i}": pl.Float64 for i in range(n_channels)}
    first_line = data[: data.find(b"\n")].rstrip(b"\r")
    trailing = first_line.endswith(b" ")
    if trailing:  # "1 2 3 \n": polars sees one more, empty, field
        schema["trailing"] = pl.String
    try:
        table = pl.read_csv(data, separator=" ", has_header=False, schema=schema, quote_char=None)
    except (pl.exceptions.PolarsError, ValueError):
        return None
    if trailing:
        if table["trailing"].null_count() != table.height:
            return None
        table = table.drop("trailing")
    if any(count for count in table.null_count().row(0)):
        return None
    return table.to_numpy()


def _normalise_whitespace(data: bytes) -> bytes:
    """Tabs, runs of blanks, CR line ends and blank lines reduced to single spaces and LF."""
    if not re.search(rb"[\t\r]|  |^ |\n\n", data, re.MULTILINE):
        return data
    data = re.sub(rb"[ \t]+", b" ", data.replace(b"\r\n", b"\n").replace(b"\r", b"\n"))
    return re.sub(rb"\n[ \n]*", b"\n", data).lstrip(b" \n")


def _diagnose_rows(
    data: bytes, n_channels: int, first_line: int, path: str | os.PathLike[str] | None, limit: float,
    first_frame: int,
) -> np.ndarray:
    """Slow line-by-line parse: return the rows, or raise naming the first bad line."""
    rows: list[list[float]] = []
    for lineno, line in enumerate(data.splitlines(), start=first_line):
        tokens = line.split()
        if not tokens:
            continue
        frame = first_frame + len(rows) + 1
        if len(rows) == limit:
            raise BvhError(f"more data than 'Frames: {first_frame + limit}' declares", path, lineno)
        if len(tokens) != n_channels:
            raise BvhError(f"frame {frame} has {len(tokens)} values, expected {n_channels}", path, lineno)
        row = []
        column = 0
        for token in tokens:
            column = line.index(token, column) + 1
            try:
                value = float(token)
            except ValueError:
                value = math.nan
                bad = f"'{token.decode('latin-1')}' is not a number"
            else:
                bad = f"non-finite value '{token.decode('latin-1')}'"
            if not math.isfinite(value):
                raise BvhError(f"frame {frame}: {bad}", path, lineno, column)
            row.append(value)
            column += len(token) - 1
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(len(rows), n_channels)


# ---------------------------------------------------------------------------- writing
def write_bvh(motion: Motion, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write ``motion`` to ``path`` atomically (temporary file in the same folder, then rename).

    The hierarchy is written verbatim if it was read from a file, the ``Frame Time`` literally,
    and each value as the shortest decimal that reads back to the same float64.

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    MotionError
        If a value is NaN or infinite (it would make an unreadable file).
    """
    write_bvh_chunks(motion, motion.n_frames, [motion.channels], path, overwrite=overwrite)


def write_bvh_chunks(template: Motion, n_frames: int, chunks: Iterable[np.ndarray],
                     path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write a BVH file whose motion rows arrive in chunks (skeleton and timing of ``template``).

    Like :func:`write_bvh`, atomic: if the chunks stop early, raise, or do not add up to
    ``n_frames``, nothing is left at ``path``.
    """
    nl = template.newline
    frame_time = template.frame_time_text or repr(template.frame_time)
    header = template.skeleton.to_hierarchy_text(nl)
    if not header.endswith(("\n", "\r")):
        header += nl
    header += f"MOTION{nl}Frames: {n_frames}{nl}Frame Time: {frame_time}{nl}"
    with atomic_write(path, overwrite=overwrite) as handle:
        handle.write(header.encode("utf-8"))
        written = 0
        for rows in chunks:
            if not np.isfinite(rows).all():
                raise MotionError(f"{path}: refusing to write NaN or infinite values")
            write_frames(rows, handle, nl)
            written += rows.shape[0]
        if written != n_frames:
            raise OutputError(f"{path}: {written} frames written, {n_frames} announced")


def write_frames(values: np.ndarray, handle, newline: str = "\n") -> None:
    """Write rows of ``values`` as BVH motion lines (shortest round-trip decimals) to a binary handle."""
    if values.shape[0] == 0 or values.shape[1] == 0:
        handle.write(newline.encode() * values.shape[0])
        return
    table = pl.DataFrame({f"c{i}": values[:, i] for i in range(values.shape[1])})
    table.write_csv(handle, separator=" ", include_header=False, quote_style="never",
                    line_terminator=newline)
