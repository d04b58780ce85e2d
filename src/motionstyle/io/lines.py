"""Motion lines one at a time, for the live protocol: parse a line, format a frame, fast.

The file reader and writer (:mod:`motionstyle.io.bvh`) go through polars' CSV reader and
writer, whose fixed cost of a few hundred microseconds to a millisecond per call is nothing
for a file but most of the time of one live frame. Here one line is split on ASCII
whitespace and each value read by Python's ``float`` (correctly rounded, as polars is) and
range-checked; anything that path does not take goes to the file reader's parser, so a line
is accepted, or refused with the same message, exactly as in a file. One frame is formatted
by casting its values to text in polars, the same shortest round-trip formatting the file
writer uses, so a line written here equals the file's line byte for byte;
:func:`format_lines` formats a block of frames in one cast (a few microseconds a frame).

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
>>> parse_line(b"   \\n", 3) is None  # a blank line is no frame
True
"""

from __future__ import annotations

import os

import numpy as np
import polars as pl

from ..errors import BvhError
from ..skeleton import Skeleton
from .bvh import MAX_POSITION, channel_bounds, max_line_bytes, parse_motion_lines

_NEWLINE = "\n"


def parse_line(line: bytes, n_channels: int, lineno: int = 1,
               path: str | os.PathLike[str] | None = None, frame: int = 1, *,
               skeleton: Skeleton | None = None) -> np.ndarray | None:
    """The values of one motion line, or None if it is blank.

    Accepts exactly what :func:`~motionstyle.io.bvh.parse_motion_lines` accepts for that
    line, and refuses the rest with its message: a line the fast path (split, ``float``,
    range check) does not take is handed to it.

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
    tokens = line.split()
    if not tokens:
        return None
    if len(tokens) == n_channels and b"_" not in line and len(line) <= max_line_bytes(n_channels):
        # (float() also reads 1_000, which files may not hold)
        try:
            values = np.fromiter(map(float, tokens), np.float64, n_channels)
        except ValueError:
            pass
        else:
            body = line.rstrip(b"\r\n")
            bounds = MAX_POSITION if skeleton is None else channel_bounds(skeleton)
            if (np.abs(values) <= bounds).all() and (  # NaN and inf fail it
                    b"\r" not in body and b"\n" not in body):
                return values
    rows = parse_motion_lines(line, n_channels, lineno, path, first_frame=frame - 1, skeleton=skeleton)
    if rows.shape[0] > 1:
        raise BvhError(f"frame {frame}: a line break inside the line", path, lineno)
    return rows[0] if rows.shape[0] else None


def format_line(values: np.ndarray) -> bytes:
    """One frame as a motion line ending in ``\\n``: each value the shortest decimal that
    reads back to the same float64, as :func:`~motionstyle.io.bvh.write_frames` writes it.

    Examples
    --------
    >>> format_line(np.array([12.5, 1e-05, 1e-07, 3e+20]))
    b'12.5 0.00001 1e-7 3e+20\\n'
    """
    text = pl.Series(values, dtype=pl.Float64).cast(pl.String).to_list()
    return (" ".join(text) + _NEWLINE).encode()


def format_lines(rows: np.ndarray) -> list[bytes]:
    """Rows of shape (n_frames, n_channels) as motion lines, one polars cast for the block.

    Examples
    --------
    >>> format_lines(np.zeros((2, 0)))
    [b'\\n', b'\\n']
    """
    n_frames, n_channels = rows.shape
    if n_frames == 0 or n_channels == 0:
        return [_NEWLINE.encode()] * n_frames
    text = pl.Series(np.ascontiguousarray(rows).reshape(-1), dtype=pl.Float64).cast(pl.String)
    lines = text.reshape((n_frames, n_channels)).arr.join(" ") + _NEWLINE
    return lines.cast(pl.Binary).to_list()
