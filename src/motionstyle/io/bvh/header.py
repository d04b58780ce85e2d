"""The header of a BVH file: the hierarchy, ``MOTION``, ``Frames:`` and ``Frame Time:``.

The hierarchy text is kept verbatim (its bytes, whatever the encoding), every channel in file
order and spelling, the literal ``Frame Time`` and the line ending. A header is read front to
back from any stream, in bounded memory (:data:`MAX_HEADER_BYTES`, :data:`MAX_DEPTH`), and
malformed input raises :class:`BvhError` naming file, line and column.

Examples
--------
>>> import io
>>> header, rest = _read_header_from(io.BytesIO(b"HIERARCHY\\nROOT Hips\\n{ OFFSET 0 0 0 CHANNELS 0 }\\n"
...                                             b"MOTION\\nFrames: 1\\nFrame Time: 0.04\\n\\n"), "walk.bvh")
>>> header.skeleton.names, header.frames, header.frame_time_text, header.data_line
(('Hips',), 1, '0.04', 7)
>>> _read_header_from(io.BytesIO(b"HIERARCHY\\nROOT Hips\\n{ OFFSET 0 x 0"), "walk.bvh")
Traceback (most recent call last):
...
motionstyle.errors.BvhError: walk.bvh:3:12: expected a number, got 'x'
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from ...errors import BvhError
from ...motion import Motion, frame_time_problem
from ...skeleton import VALID_CHANNELS, Skeleton, _fmt3, name_problem
from ..lines import MAX_POSITION, _count_line_ends, _shown

_BOM = b"\xef\xbb\xbf"


MAX_DEPTH = 256
"""Deepest joint nesting read (a real skeleton has 10 to 30 levels)."""
MAX_HEADER_BYTES = 64 << 20
"""Longest header (hierarchy, ``MOTION``, ``Frames:``, ``Frame Time:``) read, in bytes."""
_HEADER_BLOCK = 1 << 20


_NUMBER_CHARS = 64  # longest number token read in the hierarchy, as a motion line allows a value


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


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _read(handle: BinaryIO, size: int, path: str | os.PathLike[str] | None) -> bytes:
    try:
        return handle.read(size)
    except OSError as exc:
        raise BvhError(f"cannot read: {_reason(exc)}", path) from None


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


def parse_hierarchy(text: str, path: str | os.PathLike[str] | None = None) -> Skeleton:
    """The skeleton of a BVH hierarchy text (``HIERARCHY`` up to, without, ``MOTION``), with the
    checks a file's hierarchy gets (:class:`BvhError` naming ``path``, line and problem)."""
    return _parse_hierarchy(text, text, path)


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
    if re.fullmatch(r"[0-9]{16,}", text):
        raise BvhError(f"Frames: {_shown(text)} is more frames than a file can hold (at most 15 digits)", path, line)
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


def edit_hierarchy(skeleton: Skeleton, offsets: np.ndarray, channels: tuple[tuple[str, ...], ...]) -> str:
    """The skeleton's hierarchy text with the OFFSET numbers and CHANNELS lists that differ
    from ``offsets`` (shape (n_joints, 3)) and ``channels`` rewritten, every other character as it was."""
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
