"""Motion lines one at a time, for the live protocol: parse a line, format a frame, fast.

The file reader and writer (:mod:`motionstyle.io.bvh`) go through polars' CSV reader and
writer, whose fixed cost of a few hundred microseconds to a millisecond per call is nothing
for a file but most of the time of one live frame. Here lines are read by a compiled parser
(one line in about 2 microseconds, a block at under 2 microseconds a frame, no fixed cost per
call) that takes only plainly good lines, the file reader's grammar, and converts each value
correctly rounded (Clinger's exact fast path, else Eisel-Lemire), so the bits equal Python's
``float`` and polars'; a line it does not take (a bad one, or a value beyond its reach, such as
20 significant digits) goes to the file reader's own parser, so a line is accepted, or refused
with the same message, exactly as in a file. Frames are formatted by a compiled shortest
round-trip formatter (Schubfach: the fewest digits that read back to the same float64) laid
out as polars' cast to text lays them out, so a line written here equals the file writer's
line byte for byte, in about 2 microseconds a frame and with no fixed cost per call; only a
frame holding NaN or infinity goes through polars itself.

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
>>> parse_line(b"   \\n", 3) is None  # a blank line is no frame
True
"""

from __future__ import annotations

import functools
import math
import os
from typing import Any

import numpy as np
import polars as pl
from numba import njit

from ..errors import BvhError
from ..progress import watch_compiles
from ..skeleton import Skeleton
from .bvh import MAX_POSITION, _check_line_lengths, _diagnose_rows, channel_bounds, max_line_bytes, parse_motion_lines

_NEWLINE = "\n"
watch_compiles()


def parse_line(line: bytes, n_channels: int, lineno: int = 1,
               path: str | os.PathLike[str] | None = None, frame: int = 1, *,
               skeleton: Skeleton | None = None) -> np.ndarray | None:
    """The values of one motion line, or None if it is blank.

    Accepts exactly what :func:`~motionstyle.io.bvh.parse_motion_lines` accepts for that
    line, with the same float64 bits, and refuses the rest with its message. The compiled
    parser takes a regular line; one it does not (a bad line, more than 19 significant digits,
    a value outside the compiled conversion's reach) is read or refused by the file reader's
    line-by-line parser, and only a line holding a CR goes to the file reader whole (its CSV
    reader takes a CR inside a line for a blank).

    Parameters
    ----------
    line : bytes
        One line, with or without its line end (``\\n`` or ``\\r\\n``).
    n_channels : int
        Values the line must have.
    lineno, path, frame : optional
        Line number, file or peer name and frame number for the error message.
    skeleton : Skeleton, optional
        Whose channels the values are, for their bounds (:func:`~motionstyle.io.bvh.channel_bounds`;
        without it :data:`~motionstyle.io.bvh.MAX_POSITION` for all).

    Returns
    -------
    numpy.ndarray or None
        Shape (n_channels,), float64.

    Raises
    ------
    BvhError
        For the wrong number of values, a value that is not a plain decimal number, is not
        finite or is out of range, a line longer than :func:`~motionstyle.io.bvh.max_line_bytes`
        or a line break inside the line.

    Examples
    --------
    >>> parse_line(b"1 2 x", 3, lineno=7, path="<stdin>")
    Traceback (most recent call last):
    ...
    motionstyle.errors.BvhError: <stdin>:7:5: frame 1: 'x' is not a number
    """
    bounds = _bounds(n_channels, skeleton)
    values = np.empty(n_channels)
    rows = _parse_rows(line, bounds, max_line_bytes(n_channels), values)
    if rows == 1:
        return values
    if rows == 0:
        return None
    if b"\r" in line:  # the CSV reader reads a CR inside a line as the line-by-line parser does not
        found = parse_motion_lines(line, n_channels, lineno, path, first_frame=frame - 1, skeleton=skeleton)
    else:
        _check_line_lengths(line, n_channels, lineno, path)
        found = _diagnose_rows(line, n_channels, lineno, path, math.inf, frame - 1, bounds, skeleton)
    if found.shape[0] > 1:
        raise BvhError(f"frame {frame}: a line break inside the line", path, lineno)
    return found[0] if found.shape[0] else None


def parse_lines(data: bytes, n_channels: int, first_line: int = 1,
                path: str | os.PathLike[str] | None = None, first_frame: int = 0, *,
                skeleton: Skeleton | None = None) -> np.ndarray:
    """Complete motion lines as rows of shape (n_frames, n_channels): the rows, bits and
    errors of :func:`~motionstyle.io.bvh.parse_motion_lines`, without its fixed cost.

    The compiled parser reads regular lines (LF or CRLF line ends); anything it does not
    take goes to :func:`~motionstyle.io.bvh.parse_motion_lines` whole, which reads it or
    names the first bad line.

    Examples
    --------
    >>> parse_lines(b"1 2\\r\\n\\n-3e2 .5\\n", 2)
    array([[   1. ,    2. ],
           [-300. ,    0.5]])
    """
    bounds = _bounds(n_channels, skeleton)
    values = np.empty((data.count(b"\n") + 1) * n_channels)
    rows = _parse_rows(data, bounds, max_line_bytes(n_channels), values)
    if rows >= 0:
        return values[: rows * n_channels].reshape(rows, n_channels)
    return parse_motion_lines(data, n_channels, first_line, path, first_frame=first_frame, skeleton=skeleton)


@functools.lru_cache(maxsize=16)
def _bounds(n_channels: int, skeleton: Skeleton | None) -> np.ndarray:
    """Each channel's largest magnitude (skeletons compare by identity: one entry each)."""
    if skeleton is None:
        bounds = np.full(n_channels, MAX_POSITION)
        bounds.flags.writeable = False
        return bounds
    return channel_bounds(skeleton)


def format_line(values: np.ndarray) -> bytes:
    """One frame as a motion line ending in ``\\n``: each value the shortest decimal that
    reads back to the same float64, as :func:`~motionstyle.io.bvh.write_frames` writes it.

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


def format_block(rows: np.ndarray) -> bytes:
    """Rows of shape (n_frames, n_channels) as consecutive motion lines in one ``bytes``
    (what :func:`format_lines` joined gives, without a ``bytes`` per line)."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    buffer = np.empty(rows.size * _VALUE_BYTES + rows.shape[0], np.uint8)
    end = _format_rows(rows.view(np.uint64), _POWERS, buffer)
    return buffer[:end].tobytes() if end >= 0 else _polars_block(rows)


def _polars_block(rows: np.ndarray) -> bytes:
    """:func:`format_block` by polars' cast to text (which also spells NaN and infinity)."""
    n_frames, n_channels = rows.shape
    if n_frames == 0 or n_channels == 0:
        return _NEWLINE.encode() * n_frames
    text = pl.Series(np.ascontiguousarray(rows).reshape(-1), dtype=pl.Float64).cast(pl.String)
    lines = text.reshape((n_frames, n_channels)).arr.join(" ")
    return (_NEWLINE.join(lines.to_list()) + _NEWLINE).encode()


# ---------------------------------------------------------------------------- shortest digits
_VALUE_BYTES = 25  # "-" + 17 digits + "." + "e-324", and the separator after it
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
_DIGIT_LIMITS = np.array([10**i for i in range(17)], np.uint64)  # the smallest number of i + 1 digits


@njit(cache=True, inline="always")
def _mul_high(a: Any, b: Any) -> Any:
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _MASK_32, a >> _U(32)
    b_lo, b_hi = b & _MASK_32, b >> _U(32)
    lo_lo, hi_lo, lo_hi = a_lo * b_lo, a_hi * b_lo, a_lo * b_hi
    cross = (lo_lo >> _U(32)) + (hi_lo & _MASK_32) + lo_hi
    return (hi_lo >> _U(32)) + (cross >> _U(32)) + a_hi * b_hi


@njit(cache=True, inline="always")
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
    """Write the finite double with these bits at ``buffer[pos:]`` as polars spells it; the end."""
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
def _format_rows(bits: np.ndarray, powers: np.ndarray, buffer: np.ndarray) -> int:
    """Motion lines for rows of float64 (given by their bits, uint64) into ``buffer``: their
    length, or -1 if a value is not finite."""
    pos = 0
    for i in range(bits.shape[0]):
        for j in range(bits.shape[1]):
            value = bits[i, j]
            if value & _EXPONENT == _EXPONENT:  # NaN or infinity
                return -1
            if j:
                buffer[pos] = 32
                pos += 1
            pos = _put_value(value, powers, _DIGIT_LIMITS, buffer, pos)
        buffer[pos] = 10
        pos += 1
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
def _parse_rows(data: Any, bounds: np.ndarray, limit: int, out: np.ndarray) -> int:
    """Motion lines into ``out`` (flat, room for ``out.size // len(bounds)`` rows): how many rows,
    or -1 if a line is not plainly good (then the caller asks the file reader).

    Good: lines end in LF, CRLF or, last, CR alone; values are split by blanks, each a plain
    decimal (``[+-]?(digits[.digits?]|.digits)([eE][+-]?digits)?``) of at most 19 significant
    digits within its channel's bound, exactly ``len(bounds)`` a line and at most ``limit``
    bytes a line; blank lines give no row. Values are correctly rounded: exact (Clinger's fast
    path) for at most 2**53 and |exponent| <= 22, else Eisel-Lemire."""
    n = len(data)
    n_channels = bounds.shape[0]
    rows = 0
    i = 0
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
                if i + 1 < n and data[i + 1] != 10:
                    return -1  # a CR alone inside: the file reader numbers the lines
                end = i
                i += 1
                break
            if count == n_channels or base + count >= out.size:
                return -1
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
                            return -1
                        w = w * _U(10) + _U(c - 48)
                    if point:
                        exponent -= 1
                elif c == 46 and not point:
                    point = True
                else:
                    break
                i += 1
            if not seen:
                return -1
            if i < n and (data[i] == 101 or data[i] == 69):
                i += 1
                sign = 1
                if i < n and (data[i] == 43 or data[i] == 45):
                    sign = -1 if data[i] == 45 else 1
                    i += 1
                if i == n or not 48 <= data[i] <= 57:
                    return -1
                e = 0
                while i < n and 48 <= data[i] <= 57:
                    if e < 100_000:
                        e = e * 10 + (data[i] - 48)
                    i += 1
                exponent += sign * e
            if i < n and not (_blank(data[i]) or data[i] == 10 or data[i] == 13):
                return -1
            if w == _U(0):
                value = 0.0
            elif -22 <= exponent <= 22 and w <= _U(1 << 53):
                value = float(w) * _EXACT_POWERS[exponent] if exponent >= 0 else float(w) / _EXACT_POWERS[-exponent]
            elif _POWER_MIN <= exponent <= _POWER_MAX:
                value = _eisel_lemire(w, exponent)
                if value < 0.0:
                    return -1
            else:
                return -1
            if not value <= bounds[count]:
                return -1
            out[base + count] = -value if negative else value
            count += 1
        if (i if end < 0 else end) - start > limit:
            return -1
        if count:
            if count != n_channels:
                return -1
            rows += 1
        i += 1
    return rows
