"""Motion lines: the one codec of the BVH motion section, for files and live frames alike.

Lines are read by a compiled parser (a block at under 2 microseconds a frame, one line in
about 2 microseconds, no fixed cost per call) that takes plainly good lines and converts each
value correctly rounded (Clinger's exact fast path, else Eisel-Lemire), so the bits equal
Python's ``float``; a line it does not take (a bad one, or a value beyond its reach, such as
20 significant digits) goes to a line-by-line parser that reads it with ``float`` or refuses
it naming file, line, column and problem, so a line is accepted, or refused with the same
message, whether it comes in a file, a block or alone. While reading, the parser notes the
most decimals each column is written with (:func:`parse_motion_lines`' ``decimals``).

Values are written by a compiled formatter: the shortest decimal that reads back to the same
float64 (Schubfach), laid out as ``1.0``, ``0.00001``, ``1e-7``, ``3e+20``, or a fixed number
of decimals correctly rounded, as ``f"{value:.{n}f}"`` writes it (:func:`format_block`'s
``decimals``).

Examples
--------
>>> import numpy as np
>>> frame = parse_line(b"1 -0.5 2.25e-3\\n", 3)
>>> frame
array([ 1.     , -0.5    ,  0.00225])
>>> format_line(frame)
b'1.0 -0.5 0.00225\\n'
>>> format_lines(np.array([[1.0, 2.0], [0.1, -0.0]]))
[b'1.0 2.0\\n', b'0.1 -0.0\\n']
>>> format_block(np.array([[1.0, 2.0], [0.1, -0.0]]))
b'1.0 2.0\\n0.1 -0.0\\n'
>>> format_block(np.array([[1.0, 2.0], [0.1, -0.0]]), decimals=np.array([3, -1]))
b'1.000 2.0\\n0.100 -0.0\\n'
>>> parse_line(b"   \\n", 3) is None  # a blank line is no frame
True
"""

from __future__ import annotations

import array
import functools
import math
import os
import re
from typing import Any, BinaryIO

import numpy as np
from numba import njit

from ..errors import BvhError
from ..options import MAX_DECIMALS
from ..progress import watch_compiles
from ..skeleton import ROTATION_CHANNELS, Skeleton

watch_compiles()

MAX_ROTATION = 1e6
"""Largest rotation value read, in degrees (either sign)."""
MAX_POSITION = 1e9
"""Largest position or offset value read, in file units (either sign)."""


def max_line_bytes(n_channels: int) -> int:
    """Longest motion line read for ``n_channels`` values: 64 bytes a value, plus 4 KiB.

    A longer line is refused before it is parsed, so memory stays bounded whatever a line holds.

    >>> max_line_bytes(96)
    10240
    """
    return 64 * n_channels + 4096


@functools.lru_cache(maxsize=16)
def channel_bounds(skeleton: Skeleton) -> np.ndarray:
    """Largest magnitude read for each channel: :data:`MAX_ROTATION` degrees for rotations,
    :data:`MAX_POSITION` file units for positions (read-only; skeletons compare by identity)."""
    bounds = np.full(skeleton.n_channels, MAX_POSITION)
    rotations = skeleton.rotation_index
    bounds[rotations[rotations >= 0]] = MAX_ROTATION
    bounds.flags.writeable = False
    return bounds


@functools.lru_cache(maxsize=16)
def _bounds(n_channels: int, skeleton: Skeleton | None) -> np.ndarray:
    """The bounds of ``skeleton``'s channels, or :data:`MAX_POSITION` for every one of ``n_channels``."""
    if skeleton is not None:
        return channel_bounds(skeleton)
    bounds = np.full(n_channels, MAX_POSITION)
    bounds.flags.writeable = False
    return bounds


def _shown(token: str, limit: int = 40) -> str:
    """A token as it appears in a message: cut to ``limit`` characters."""
    return token if len(token) <= limit else f"{token[:limit]}... ({len(token)} characters)"


def _shown_bytes(token: bytes, limit: int = 40) -> str:
    text = token[: limit + 1].decode("utf-8", "backslashreplace")
    return text if len(token) <= limit else f"{text[:limit]}... ({len(token)} bytes)"


def _channel_name(skeleton: Skeleton | None, column: int) -> str:
    """``" (Xrotation of joint 'Hips', beyond ±1,000,000 degrees)"``, for a message."""
    if skeleton is None:
        return f" (beyond ±{MAX_POSITION:,.0f})"
    joint = int(np.searchsorted(skeleton.channel_starts, column, side="right")) - 1
    channel = skeleton.channels[joint][column - skeleton.channel_starts[joint]]
    rotation = channel.lower() in ROTATION_CHANNELS
    bound = f"±{MAX_ROTATION:,.0f} degrees" if rotation else f"±{MAX_POSITION:,.0f} units"
    return f" ({channel} of joint '{_shown(skeleton.names[joint])}', beyond {bound})"


def _count_line_ends(data: bytes | bytearray, start: int = 0, end: int | None = None) -> int:
    """Line ends in ``data[start:end]``: LF, CRLF and a lone CR each count once (nothing else)."""
    end = len(data) if end is None else end
    count = data.count(b"\n", start, end)
    if data.find(b"\r", start, end) >= 0:
        count += data.count(b"\r", start, end) - data.count(b"\r\n", start, end)
    return count


def _long_line(line: int, n_channels: int, limit: int, path) -> BvhError:
    return BvhError(f"line longer than {limit} bytes, more than {n_channels} values can need", path, line)


def _check_line_lengths(data: bytes, n_channels: int, first_line: int, path) -> None:
    """Refuse a line longer than :func:`max_line_bytes` (jumping a window at a time)."""
    limit = max_line_bytes(n_channels)
    pos, end = 0, len(data)
    while end - pos > limit:
        stop = pos + limit + 1
        found = data.rfind(b"\n", pos, stop)
        if found < 0:
            found = data.rfind(b"\r", pos, stop)
            if found < 0:
                raise _long_line(first_line + _count_line_ends(data, 0, pos), n_channels, limit, path)
        pos = found + 1


def _within(values: np.ndarray, bounds: np.ndarray) -> bool:
    """Whether every value is finite and within its channel's bound (NaN fails both tests)."""
    if values.shape[0] == 0:
        return True
    return bool((values.max(axis=0) <= bounds).all() and (values.min(axis=0) >= -bounds).all())


# ---------------------------------------------------------------------------- parsing
def parse_motion_lines(
    data: bytes, n_channels: int, first_line: int = 1, path: str | os.PathLike[str] | None = None,
    limit: int | None = None, first_frame: int = 0, *, skeleton: Skeleton | None = None,
    decimals: np.ndarray | None = None,
) -> np.ndarray:
    """Motion lines (complete lines of ``n_channels`` numbers) as a float64 array.

    Lines end in LF, CRLF or CR; values are split by spaces, tabs, vertical tabs and form feeds;
    blank lines are skipped. ``first_line`` and ``first_frame`` number the lines and frames in
    error messages. Numbers are plain decimals (``-1.5``, ``2e-3``; not ``1_0``, ``0x1`` or
    ``nan``), each within its channel's bound (:func:`channel_bounds` of ``skeleton``; without
    one, :data:`MAX_POSITION`), read correctly rounded.

    Parameters
    ----------
    decimals : ndarray of shape (n_channels,), dtype int64, optional
        Raised in place to the most decimals seen in each column: the digits after the point,
        less the exponent (``12.50`` has 2, ``5.1e-06`` has 7, ``3e2`` has 0).

    Raises
    ------
    BvhError
        For a line with the wrong count, a non-numeric, non-finite or out-of-range value, a
        line longer than :func:`max_line_bytes`, or more than ``limit`` rows.

    Examples
    --------
    >>> seen = np.zeros(2, dtype=np.int64)
    >>> parse_motion_lines(b"1 2.50\\r\\n\\n-3e2 .5\\n", 2, decimals=seen)
    array([[   1. ,    2.5],
           [-300. ,    0.5]])
    >>> seen
    array([0, 2])
    """
    most = math.inf if limit is None else limit
    _check_line_lengths(data, n_channels, first_line, path)
    bounds = _bounds(n_channels, skeleton)
    seen = np.zeros(n_channels, np.int64) if decimals is None else decimals
    values = np.empty((_count_line_ends(data) + 1) * n_channels)
    rows = pos = counted = 0
    line = first_line
    while True:  # the compiled parser up to a line it does not take, that line by float, and on
        got, stop = _parse_rows(data, pos, bounds, max_line_bytes(n_channels), values[rows * n_channels :], seen)
        rows += got
        if stop == len(data) or rows > most:
            break
        end = data.find(b"\n", stop) + 1 or len(data)
        line += _count_line_ends(data, counted, stop)
        counted = stop
        found = _diagnose_rows(data[stop:end], n_channels, line, path, most - rows, first_frame + rows, bounds,
                               skeleton, seen)
        values[rows * n_channels : (rows + found.shape[0]) * n_channels] = found.ravel()
        rows += found.shape[0]
        pos = end
    if rows > most:  # names the first line beyond the count
        _diagnose_rows(data, n_channels, first_line, path, most, first_frame, bounds, skeleton)
    return values[: rows * n_channels].reshape(rows, n_channels)


def parse_lines(data: bytes, n_channels: int, first_line: int = 1,
                path: str | os.PathLike[str] | None = None, first_frame: int = 0, *,
                skeleton: Skeleton | None = None) -> np.ndarray:
    """Complete motion lines as rows of shape (n_frames, n_channels), however many:
    :func:`parse_motion_lines` without a frame limit.

    Examples
    --------
    >>> parse_lines(b"1 2\\r\\n\\n-3e2 .5\\n", 2)
    array([[   1. ,    2. ],
           [-300. ,    0.5]])
    """
    return parse_motion_lines(data, n_channels, first_line, path, first_frame=first_frame, skeleton=skeleton)


def parse_line(line: bytes, n_channels: int, lineno: int = 1,
               path: str | os.PathLike[str] | None = None, frame: int = 1, *,
               skeleton: Skeleton | None = None) -> np.ndarray | None:
    """The values of one motion line, or None if it is blank.

    Accepts exactly what :func:`parse_motion_lines` accepts for that line, with the same
    float64 bits, and refuses the rest with its message.

    Parameters
    ----------
    line : bytes
        One line, with or without its line end (``\\n`` or ``\\r\\n``).
    n_channels : int
        Values the line must have.
    lineno, path, frame : optional
        Line number, file or peer name and frame number for the error message.
    skeleton : Skeleton, optional
        Whose channels the values are, for their bounds (:func:`channel_bounds`; without it
        :data:`MAX_POSITION` for all).

    Returns
    -------
    numpy.ndarray or None
        Shape (n_channels,), float64.

    Raises
    ------
    BvhError
        For the wrong number of values, a value that is not a plain decimal number, is not
        finite or is out of range, a line longer than :func:`max_line_bytes` or a line break
        inside the line.

    Examples
    --------
    >>> parse_line(b"1 2 x", 3, lineno=7, path="<stdin>")
    Traceback (most recent call last):
    ...
    motionstyle.errors.BvhError: <stdin>:7:5: frame 1: 'x' is not a number
    """
    values = np.empty(n_channels)
    rows, stop = _parse_rows(line, 0, _bounds(n_channels, skeleton), max_line_bytes(n_channels), values,
                             np.zeros(n_channels, np.int64))
    if stop == len(line):
        return values if rows else None
    found = parse_motion_lines(line, n_channels, lineno, path, first_frame=frame - 1, skeleton=skeleton)
    if found.shape[0] > 1:
        raise BvhError(f"frame {frame}: a line break inside the line", path, lineno)
    return found[0] if found.shape[0] else None


_NUMBER_BYTES = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = re.compile(rb"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_DATA_LINE = re.compile(rb"\r\n?|\n|[^\r\n]+")
_EXPONENT_DIGITS = 7  # an exponent of more digits counts as 10**7 (decimals beyond MAX_DECIMALS either way)


def _diagnose_rows(
    data: bytes, n_channels: int, first_line: int, path: str | os.PathLike[str] | None, limit: float,
    first_frame: int, bounds: np.ndarray, skeleton: Skeleton | None = None, decimals: np.ndarray | None = None,
) -> np.ndarray:
    """Line-by-line parse: return the rows (their decimals noted in ``decimals``), or raise
    naming the first bad line (lines are scanned lazily and values kept as float64, so memory
    stays a small multiple of ``data``)."""
    values = array.array("d")
    most = bounds.tolist()
    count = 0
    lineno = first_line
    for match in _DATA_LINE.finditer(data):
        line = match.group()
        if line[0] in b"\r\n":
            lineno += 1
            continue
        tokens = line.split()
        if not tokens:
            continue
        frame = first_frame + count + 1
        if count == limit:
            raise BvhError(f"more data than 'Frames: {first_frame + int(limit)}' declares", path, lineno)
        if len(tokens) != n_channels:
            raise BvhError(f"frame {frame} has {len(tokens)} values, expected {n_channels}", path, lineno)
        column = 0
        for index, token in enumerate(tokens):
            column = line.index(token, column) + 1
            if _NON_FINITE.fullmatch(token):
                raise BvhError(f"frame {frame}: non-finite value '{_shown_bytes(token)}'", path, lineno, column)
            if not _NUMBER_BYTES.fullmatch(token):
                raise BvhError(f"frame {frame}: '{_shown_bytes(token)}' is not a number", path, lineno, column)
            value = float(token)
            if not math.isfinite(value):
                raise BvhError(f"frame {frame}: non-finite value '{_shown_bytes(token)}'", path, lineno, column)
            if abs(value) > most[index]:
                raise BvhError(f"frame {frame}: value '{_shown_bytes(token)}' is out of range"
                               f"{_channel_name(skeleton, index)}", path, lineno, column)
            values.append(value)
            if decimals is not None:
                decimals[index] = max(decimals[index], _decimals_of(token))
            column += len(token) - 1
        count += 1
    if count == 0:
        return np.zeros((0, n_channels))
    return np.frombuffer(values, dtype=np.float64).reshape(count, n_channels).copy()


def _decimals_of(token: bytes) -> int:
    """The decimals a plain decimal number is written with: digits after the point, less the exponent."""
    mantissa, _, exponent = token.lower().partition(b"e")
    point = mantissa.find(b".")
    digits = exponent.lstrip(b"+-").lstrip(b"0")
    shift = int(digits or b"0") if len(digits) <= _EXPONENT_DIGITS else 10**_EXPONENT_DIGITS
    return max(0, (len(mantissa) - point - 1 if point >= 0 else 0) - (-shift if exponent[:1] == b"-" else shift))


# ---------------------------------------------------------------------------- formatting
_SHORTEST = -1  # in a decimals array: the shortest round-trip decimal
_TEXT_BYTES = 1 << 22  # about this much text is formatted at a time


def format_line(values: np.ndarray) -> bytes:
    """One frame as a motion line ending in ``\\n``: each value the shortest decimal that
    reads back to the same float64, as :func:`write_frames` writes it.

    Examples
    --------
    >>> format_line(np.array([12.5, 1e-05, 1e-07, 3e+20]))
    b'12.5 0.00001 1e-7 3e+20\\n'
    """
    return format_block(np.asarray(values, dtype=np.float64).reshape(1, -1))


def format_lines(rows: np.ndarray) -> list[bytes]:
    """Rows of shape (n_frames, n_channels) as motion lines, one ``bytes`` a line.

    Examples
    --------
    >>> format_lines(np.zeros((2, 0)))
    [b'\\n', b'\\n']
    """
    return format_block(rows).splitlines(keepends=True)


def format_block(rows: np.ndarray, newline: str = "\n", decimals: np.ndarray | None = None) -> bytes:
    """Rows of shape (n_frames, n_channels) as consecutive motion lines in one ``bytes``
    (what :func:`format_lines` joined gives, without a ``bytes`` per line).

    Parameters
    ----------
    newline : str
        The line end.
    decimals : ndarray of shape (n_channels,), optional
        Each column's decimals (``f"{value:.{n}f}"``, correctly rounded; at most
        :data:`~motionstyle.options.MAX_DECIMALS`), or -1 for the shortest decimal that reads back to the same
        float64; without it, the shortest everywhere. NaN and infinity are ``NaN``, ``inf``
        and ``-inf``.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    places = _shortest_columns(rows.shape[1]) if decimals is None else _checked_decimals(decimals, rows.shape[1])
    eol = np.frombuffer(newline.encode(), np.uint8)
    buffer = np.empty(rows.size * _VALUE_BYTES + rows.shape[0] * eol.size, np.uint8)
    end = _format_rows(rows.view(np.uint64), places, eol, _POWERS, buffer)
    return buffer[:end].tobytes()


def write_frames(values: np.ndarray, handle: BinaryIO, newline: str = "\n",
                 decimals: np.ndarray | None = None) -> None:
    """Write rows of ``values`` as BVH motion lines (:func:`format_block`) to a binary handle,
    a few MiB of text at a time."""
    step = max(1, _TEXT_BYTES // (_VALUE_BYTES * max(1, values.shape[1])))
    for start in range(0, values.shape[0], step):
        handle.write(format_block(values[start : start + step], newline, decimals))


def format_values(values: np.ndarray, decimals: np.ndarray) -> tuple[bytes, np.ndarray]:
    """Values (flat) written one after another, each with its own ``decimals`` (as in
    :func:`format_block`): the text and each value's length in it.

    >>> format_values(np.array([0.5, -2.0, 1 / 3]), np.array([-1, 0, 2]))
    (b'0.5-20.33', array([3, 2, 4]))
    """
    values = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    places = np.ascontiguousarray(decimals, dtype=np.int64).reshape(-1)
    buffer = np.empty(values.size * _VALUE_BYTES, np.uint8)
    lengths = np.empty(values.size, np.intp)
    end = _format_values(values.view(np.uint64), places, _POWERS, buffer, lengths)
    return buffer[:end].tobytes(), lengths


@functools.lru_cache(maxsize=16)
def _shortest_columns(n_channels: int) -> np.ndarray:
    places = np.full(n_channels, _SHORTEST, np.int64)
    places.flags.writeable = False
    return places


def _checked_decimals(decimals: np.ndarray, n_channels: int) -> np.ndarray:
    places = np.asarray(decimals, dtype=np.int64)
    if places.shape != (n_channels,) or ((places < _SHORTEST) | (places > MAX_DECIMALS)).any():
        raise ValueError(f"decimals must be {n_channels} counts from 0 to {MAX_DECIMALS} or -1, got {decimals!r}")
    view = places.view()  # read-only, as the shortest's: one compiled signature
    view.flags.writeable = False
    return view


# ---------------------------------------------------------------------------- shortest digits
_VALUE_BYTES = 40  # "-", 19 digits, ".", 17 decimals (a shortest one: 17 digits, ".", "e-324"), a separator
_K_MIN, _K_MAX = -324, 292  # decimal exponents of the 126-bit powers of ten
_U = np.uint64
_MASK_63 = _U((1 << 63) - 1)
_MASK_32 = _U(0xFFFFFFFF)
_EXPONENT = _U(0x7FF << 52)
_C_MIN = 1 << 52  # the implicit bit of a normal double's significand
_Q_MIN = -1074  # binary exponent of the smallest subnormal


def _flog2pow10(e: int) -> int:
    """floor(e * log2(10)) for |e| <= 5456."""
    return (e * 913124641741) >> 38


def _powers_of_ten() -> np.ndarray:
    """For each k in [_K_MIN, _K_MAX], g = floor(10**-k / 2**r) + 1 with 2**125 <= g < 2**126,
    as (g >> 63, g mod 2**63): the one table Schubfach needs (exact, from Python integers)."""
    table = np.empty((_K_MAX - _K_MIN + 1, 2), np.uint64)
    for k in range(_K_MIN, _K_MAX + 1):
        r = _flog2pow10(-k) - 125
        num, den = (10 ** -k, 1) if k <= 0 else (1, 10 ** k)
        num, den = (num, den << r) if r >= 0 else (num << -r, den)
        g = num // den + 1
        table[k - _K_MIN] = (g >> 63, g & ((1 << 63) - 1))
    table.flags.writeable = False
    return table


_POWERS = _powers_of_ten()
_DIGIT_LIMITS = np.array([10**i for i in range(20)], np.uint64)  # the smallest number of i + 1 digits


@njit(cache=True)
def _mul_high(a: Any, b: Any) -> Any:
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _MASK_32, a >> _U(32)
    b_lo, b_hi = b & _MASK_32, b >> _U(32)
    lo_lo, hi_lo, lo_hi = a_lo * b_lo, a_hi * b_lo, a_lo * b_hi
    cross = (lo_lo >> _U(32)) + (hi_lo & _MASK_32) + lo_hi
    return (hi_lo >> _U(32)) + (cross >> _U(32)) + a_hi * b_hi


@njit(cache=True)
def _round_to_odd(g1: Any, g0: Any, cp: Any) -> Any:
    """floor(g * cp / 2**127) with its lowest bit set if anything was cut off."""
    x1 = _mul_high(g0, cp)
    y1 = _mul_high(g1, cp)
    z = ((g1 * cp) >> _U(1)) + x1
    return np.int64((y1 + (z >> _U(63))) | (((z & _MASK_63) + _MASK_63) >> _U(63)))


@njit(cache=True, inline="always")
def _shortest(bits: Any, powers: np.ndarray) -> tuple[int, int]:
    """(digits, exponent) of the shortest decimal, closest of those (ties to even digits), in
    the rounding interval of the positive finite double with these bits (R. Giulietti,
    "The Schubfach way to render doubles", 2020; without Java's two-digit minimum)."""
    t = np.int64(bits & _U(_C_MIN - 1))
    bq = np.int64(bits >> _U(52))
    if bq == 0:
        q, c = _Q_MIN, t
    else:
        mq = 1 - _Q_MIN - bq
        c = _C_MIN | t
        if 0 < mq < 53 and (c >> mq) << mq == c:  # an integer below 2**53: its own digits
            return c >> mq, 0
        q = -mq
    out = c & 1
    cb = c << 2
    cbr = cb + 2
    if c != _C_MIN or q == _Q_MIN:
        cbl = cb - 2
        k = (q * 661971961083) >> 41  # floor(q * log10(2))
    else:  # at a power of two the interval below is half as wide
        cbl = cb - 1
        k = (q * 661971961083 - 274743187321) >> 41  # floor(q * log10(2) + log10(3/4))
    h = q + ((-k * 913124641741) >> 38) + 2
    g1, g0 = powers[k - _K_MIN, 0], powers[k - _K_MIN, 1]
    vb = _round_to_odd(g1, g0, _U(cb << h))
    vbl = _round_to_odd(g1, g0, _U(cbl << h))
    vbr = _round_to_odd(g1, g0, _U(cbr << h))
    s = vb >> 2
    sp10 = 10 * np.int64(_mul_high(_U(s), _U(1844674407370955168)))  # 10 * (s // 10)
    tp10 = sp10 + 10
    upin = vbl + out <= sp10 << 2
    wpin = (tp10 << 2) + out <= vbr
    if upin != wpin:
        return (sp10 if upin else tp10), k
    t1 = s + 1
    uin = vbl + out <= s << 2
    win = (t1 << 2) + out <= vbr
    if uin != win:
        return (s if uin else t1), k
    cmp = vb - ((s + t1) << 1)
    return (s if cmp < 0 or (cmp == 0 and (s & 1) == 0) else t1), k


@njit(cache=True, inline="always")
def _put_digits(u: Any, n: int, buffer: np.ndarray, pos: int) -> None:
    """The ``n`` decimal digits of ``u`` (uint64: no sign fix-ups) at ``buffer[pos:]``."""
    for i in range(n - 1, -1, -1):
        q = u // _U(10)
        buffer[pos + i] = _U(48) + u - q * _U(10)
        u = q


@njit(cache=True, inline="always")
def _put_value(bits: Any, powers: np.ndarray, powers_of_ten: np.ndarray, buffer: np.ndarray, pos: int) -> int:
    """Write the double with these bits at ``buffer[pos:]``, shortest; the end."""
    if bits & _EXPONENT == _EXPONENT:
        return _put_non_finite(bits, buffer, pos)
    if bits >> _U(63):
        buffer[pos] = 45  # -
        pos += 1
        bits &= _MASK_63
    if bits == 0:
        buffer[pos], buffer[pos + 1], buffer[pos + 2] = 48, 46, 48  # 0.0
        return pos + 3
    digits, e = _shortest(bits, powers)
    f = _U(digits)
    while f % _U(10) == _U(0):
        f //= _U(10)
        e += 1
    n = 17
    while n > 1 and f < powers_of_ten[n - 1]:  # most values have 15 to 17 digits
        n -= 1
    point = n + e  # digits before the decimal point
    if 0 <= e and point <= 16:  # 1200.0
        _put_digits(f, n, buffer, pos)
        pos += n
        for _ in range(e):
            buffer[pos] = 48
            pos += 1
        buffer[pos], buffer[pos + 1] = 46, 48
        return pos + 2
    if 0 < point <= 16:  # 12.34
        _put_digits(f, n, buffer, pos + 1)
        for i in range(point):
            buffer[pos + i] = buffer[pos + i + 1]
        buffer[pos + point] = 46
        return pos + n + 1
    if -5 < point <= 0:  # 0.001234
        buffer[pos], buffer[pos + 1] = 48, 46
        pos += 2
        for _ in range(-point):
            buffer[pos] = 48
            pos += 1
        _put_digits(f, n, buffer, pos)
        return pos + n
    _put_digits(f, n, buffer, pos + 1)  # 1.234e+20, 1e-7
    buffer[pos] = buffer[pos + 1]
    if n == 1:
        pos += 1
    else:
        buffer[pos + 1] = 46
        pos += n + 1
    exponent = point - 1
    buffer[pos] = 101  # e
    buffer[pos + 1] = 45 if exponent < 0 else 43
    exponent = abs(exponent)
    width = 1 if exponent < 10 else 2 if exponent < 100 else 3
    _put_digits(_U(exponent), width, buffer, pos + 2)
    return pos + 2 + width


@njit(cache=True)
def _put_non_finite(bits: Any, buffer: np.ndarray, pos: int) -> int:
    """``NaN``, ``inf`` or ``-inf`` at ``buffer[pos:]``; the end."""
    if bits & _U(_C_MIN - 1):
        buffer[pos], buffer[pos + 1], buffer[pos + 2] = 78, 97, 78  # NaN
        return pos + 3
    if bits >> _U(63):
        buffer[pos] = 45  # -
        pos += 1
    buffer[pos], buffer[pos + 1], buffer[pos + 2] = 105, 110, 102  # inf
    return pos + 3


@njit(cache=True, inline="always")
def _put_fixed(bits: Any, places: int, powers: np.ndarray, buffer: np.ndarray, pos: int) -> int:
    """Write the double with these bits at ``buffer[pos:]`` with ``places`` decimals, correctly
    rounded (ties to even) as ``f"{value:.{places}f}"``, for a finite value below 2**63 in
    magnitude. The end."""
    if bits >> _U(63):
        buffer[pos] = 45  # -
        pos += 1
        bits &= _MASK_63
    biased = np.int64(bits >> _U(52))
    m = bits & _U(_C_MIN - 1)
    if biased:
        m |= _U(_C_MIN)
    shift = 1075 - biased if biased else 1074  # value = m / 2**shift
    scale = _DIGIT_LIMITS[places]
    if shift <= 0:
        whole, part = m << _U(-shift), _U(0)
    else:
        whole = m >> _U(shift) if shift < 64 else _U(0)
        fraction = m & ((_U(1) << _U(shift)) - _U(1)) if shift < 64 else m
        hi, lo = _mul_high(fraction, scale), fraction * scale  # fraction * 10**places, 128 bits
        if shift < 64:
            part = (hi << _U(64 - shift)) | (lo >> _U(shift))
            rest_hi, rest_lo = _U(0), lo & ((_U(1) << _U(shift)) - _U(1))
            half_hi, half_lo = _U(0), _U(1) << _U(shift - 1)
        elif shift < 128:
            part = hi >> _U(shift - 64)
            rest_hi, rest_lo = hi & ((_U(1) << _U(shift - 64)) - _U(1)), lo
            half_hi, half_lo = (_U(1) << _U(shift - 65), _U(0)) if shift > 64 else (_U(0), _U(1) << _U(63))
        else:  # below 2**-11 of a unit in the last place (fraction * 10**places < 2**117)
            part, rest_hi, rest_lo, half_hi, half_lo = _U(0), _U(0), _U(0), _U(1), _U(0)
        odd = (part if places else whole) & _U(1)
        if rest_hi > half_hi or (rest_hi == half_hi and (rest_lo > half_lo or (rest_lo == half_lo and odd))):
            part += _U(1)
            if part == scale:
                whole += _U(1)
                part = _U(0)
    n = 1
    while n < 20 and whole >= _DIGIT_LIMITS[n]:
        n += 1
    _put_digits(whole, n, buffer, pos)
    pos += n
    if places:
        buffer[pos] = 46  # .
        _put_digits(part, places, buffer, pos + 1)
        pos += places + 1
    return pos


@njit(cache=True, inline="always")
def _put(bits: Any, places: int, powers: np.ndarray, buffer: np.ndarray, pos: int) -> int:
    """One value, shortest (``places`` < 0) or with ``places`` decimals; the end."""
    if places < 0 or bits & _EXPONENT == _EXPONENT or (bits & _MASK_63) >> _U(52) >= _U(1023 + 63):
        return _put_value(bits, powers, _DIGIT_LIMITS, buffer, pos)
    return _put_fixed(bits, places, powers, buffer, pos)


@njit(cache=True)
def _format_rows(bits: np.ndarray, places: np.ndarray, eol: np.ndarray, powers: np.ndarray,
                 buffer: np.ndarray) -> int:
    """Motion lines for rows of float64 (given by their bits, uint64), column ``j`` with
    ``places[j]`` decimals, into ``buffer``: their length."""
    pos = 0
    for i in range(bits.shape[0]):
        for j in range(bits.shape[1]):
            if j:
                buffer[pos] = 32
                pos += 1
            pos = _put(bits[i, j], places[j], powers, buffer, pos)
        for c in eol:
            buffer[pos] = c
            pos += 1
    return pos


@njit(cache=True)
def _format_values(bits: np.ndarray, places: np.ndarray, powers: np.ndarray, buffer: np.ndarray,
                   lengths: np.ndarray) -> int:
    """Values (their bits) one after another into ``buffer``, each with its ``places``, and
    each one's length into ``lengths``: the length of all."""
    pos = 0
    for i in range(bits.shape[0]):
        end = _put(bits[i], places[i], powers, buffer, pos)
        lengths[i] = end - pos
        pos = end
    return pos


# ---------------------------------------------------------------------------- reading numbers
_POWER_MIN, _POWER_MAX = -342, 308  # decimal exponents of the 128-bit powers of five
_MAX_DIGITS = 19  # significant digits that fit a uint64
_EXACT_POWERS = np.array([float(10**i) for i in range(23)])  # the powers of ten a double holds exactly
_MASK_9 = _U(0x1FF)  # the bits below the 53 + 2 that decide rounding, in the high word
_ALL_ONES = _U(0xFFFFFFFFFFFFFFFF)


def _powers_of_five() -> np.ndarray:
    """For each q in [_POWER_MIN, _POWER_MAX], 5**q scaled to [2**127, 2**128) as (high, low)
    64-bit words, rounded as fast_float's table of Eisel-Lemire is (truncated for q >= 0, from
    the quotient plus one for q < 0; exact, from Python integers)."""
    table = np.empty((_POWER_MAX - _POWER_MIN + 1, 2), np.uint64)
    for q in range(_POWER_MIN, _POWER_MAX + 1):
        if q >= 0:
            c = 5**q
            c = c << (128 - c.bit_length()) if c.bit_length() <= 128 else c >> (c.bit_length() - 128)
        else:
            power = 5**-q
            z = (power - 1).bit_length()  # the smallest z with 2**z >= power
            c = (1 << (z + 127 if q >= -27 else 2 * z + 128)) // power + 1
            c >>= max(0, c.bit_length() - 128)
        table[q - _POWER_MIN] = (c >> 64, c & ((1 << 64) - 1))
    table.flags.writeable = False
    return table


_FIVES = _powers_of_five()


@njit(cache=True, inline="always")
def _leading_zeros(w: Any) -> int:
    """Leading zero bits of a nonzero uint64."""
    n = 0
    for width in (32, 16, 8, 4, 2, 1):
        if w >> _U(64 - width) == _U(0):
            w <<= _U(width)
            n += width
    return n


@njit(cache=True, inline="always")
def _eisel_lemire(w: Any, q: int) -> float:
    """w * 10**q correctly rounded, for 0 < w < 2**64 and q in [_POWER_MIN, _POWER_MAX], or -1.0
    where the 128-bit product cannot decide (the caller falls back) or the result is subnormal
    or infinite (D. Lemire, "Number parsing at a gigabyte per second", 2021)."""
    lz = _leading_zeros(w)
    w <<= _U(lz)
    high, low = _FIVES[q - _POWER_MIN, 0], _FIVES[q - _POWER_MIN, 1]
    lo = w * high
    hi = _mul_high(w, high)
    if hi & _MASK_9 == _MASK_9:  # the bits that decide may be carried into: take the next word
        more = _mul_high(w, low)
        lo += more
        if more > lo:
            hi += _U(1)
    if lo == _ALL_ONES and (q < -27 or q > 55):
        return -1.0
    upper = np.int64(hi >> _U(63))
    shift = _U(upper + 9)
    mantissa = hi >> shift
    power2 = ((217706 * q) >> 16) + 63 + upper - lz + 1023  # biased binary exponent
    if power2 <= 0:
        return -1.0
    if lo <= _U(1) and -4 <= q <= 23 and mantissa & _U(3) == _U(1) and mantissa << shift == hi:
        mantissa &= ~_U(1)  # exactly halfway: round to even, down
    mantissa += mantissa & _U(1)
    mantissa >>= _U(1)
    if mantissa >= _U(1 << 53):
        mantissa = _U(1 << 52)
        power2 += 1
    if power2 >= 2047:
        return -1.0
    return math.ldexp(float(mantissa), power2 - 1075)


@njit(cache=True, inline="always")
def _blank(c: Any) -> bool:
    """Space, tab, vertical tab or form feed: what splits values within a line."""
    return c == 32 or c == 9 or c == 11 or c == 12


@njit(cache=True)
def _parse_rows(data: Any, i: int, bounds: np.ndarray, limit: int, out: np.ndarray,
                decimals: np.ndarray) -> tuple[int, int]:
    """Motion lines from ``data[i:]`` into ``out`` (flat, room for ``out.size // len(bounds)``
    rows), up to the first line that is not plainly good (or has no room): how many rows, and
    where that line starts (``len(data)`` if none). ``decimals`` is raised to the most decimals
    of each column's values.

    Good: lines end in LF, CRLF or CR; values are split by blanks, each a plain decimal
    (``[+-]?(digits[.digits?]|.digits)([eE][+-]?digits)?``) of at most 19 significant digits
    within its channel's bound, exactly ``len(bounds)`` a line and at most ``limit`` bytes a
    line; blank lines give no row. Values are correctly rounded: exact (Clinger's fast path)
    for at most 2**53 and |exponent| <= 22, else Eisel-Lemire."""
    n = len(data)
    n_channels = bounds.shape[0]
    rows = 0
    while i < n:
        start = i
        end = -1  # where the line's bytes end (before a CR line end)
        count = 0
        base = rows * n_channels
        while True:
            while i < n and _blank(data[i]):
                i += 1
            if i == n or data[i] == 10:
                break
            if data[i] == 13:
                end = i
                if i + 1 < n and data[i + 1] == 10:
                    i += 1
                break
            if count == n_channels or base + count >= out.size:
                return rows, start
            negative = data[i] == 45
            if data[i] == 43 or data[i] == 45:
                i += 1
            w = _U(0)
            digits = 0
            exponent = 0
            seen = False
            point = False
            while i < n:
                c = data[i]
                if 48 <= c <= 57:
                    seen = True
                    if w != _U(0) or c != 48:
                        digits += 1
                        if digits > _MAX_DIGITS:
                            return rows, start
                        w = w * _U(10) + _U(c - 48)
                    if point:
                        exponent -= 1
                elif c == 46 and not point:
                    point = True
                else:
                    break
                i += 1
            if not seen:
                return rows, start
            if i < n and (data[i] == 101 or data[i] == 69):
                i += 1
                sign = 1
                if i < n and (data[i] == 43 or data[i] == 45):
                    sign = -1 if data[i] == 45 else 1
                    i += 1
                if i == n or not 48 <= data[i] <= 57:
                    return rows, start
                e = 0
                while i < n and 48 <= data[i] <= 57:
                    if e < 100_000:
                        e = e * 10 + (data[i] - 48)
                    i += 1
                exponent += sign * e
            if i < n and not (_blank(data[i]) or data[i] == 10 or data[i] == 13):
                return rows, start
            if w == _U(0):
                value = 0.0
            elif -22 <= exponent <= 22 and w <= _U(1 << 53):
                value = float(w) * _EXACT_POWERS[exponent] if exponent >= 0 else float(w) / _EXACT_POWERS[-exponent]
            elif _POWER_MIN <= exponent <= _POWER_MAX:
                value = _eisel_lemire(w, exponent)
                if value < 0.0:
                    return rows, start
            else:
                return rows, start
            if not value <= bounds[count]:
                return rows, start
            out[base + count] = -value if negative else value
            if -exponent > decimals[count]:
                decimals[count] = -exponent
            count += 1
        if (i if end < 0 else end) - start > limit:
            return rows, start
        if count:
            if count != n_channels:
                return rows, start
            rows += 1
        i += 1
    return rows, n
