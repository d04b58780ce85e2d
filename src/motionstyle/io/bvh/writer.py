"""Writing BVH files: the hierarchy as it was read, every value that did not change as the
file it came from spells it, the others with the precision asked for.

Writing reproduces the hierarchy bytes and prints each value as the shortest decimal that
reads back to the same float64, so read → write → read is exact; given the file the rows came
from, every value left unchanged keeps that file's text, spacing and line ends
(:func:`write_bvh_chunks`' ``source``), and ``positions="root"`` writes files that readers
adding position channels to the OFFSET, or refusing them, read right
(:mod:`motionstyle.portable`).
"""

from __future__ import annotations

import itertools
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from typing import BinaryIO

import numpy as np

from ...errors import BvhError, MotionError, OutputError, SettingsError, printable
from ...motion import Motion
from ...options import MAX_DECIMALS, PRECISIONS, check_settings
from ...portable import PortableLayout
from ...skeleton import Skeleton
from ..files import atomic_write
from ..lines import MAX_POSITION, MAX_ROTATION, _within, channel_bounds, format_values, write_frames
from .header import _EOL, _NUMBER, MAX_DEPTH, edit_hierarchy
from .source import BvhSource

Precision = int | str | Sequence[int] | np.ndarray
"""``precision=`` of :func:`write_bvh_chunks`: ``"input"``, ``"shortest"``, decimals, or decimals per channel."""


# ---------------------------------------------------------------------------- writing
def write_bvh(motion: Motion, path: str | os.PathLike[str], *, overwrite: bool = False,
              positions: str = "all", precision: int | str = "shortest") -> None:
    """Write ``motion`` to ``path`` atomically (temporary file in the same folder, then rename).

    The hierarchy is written verbatim if it was read from a file, the ``Frame Time`` literally,
    and each value as the shortest decimal that reads back to the same float64 (so read →
    write → read is exact), or with ``precision`` decimals. ``positions="root"`` writes
    position channels on the roots only, for readers that misread them on other joints (see
    :func:`write_bvh_chunks`).

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    MotionError
        If the clip has no frame, a value is NaN, infinite or beyond what :func:`read_bvh`
        reads (it would make an unreadable file), or, with ``positions="root"``, a joint's
        position channels move.
    """
    write_bvh_chunks(motion, motion.n_frames, [motion.channels], path, overwrite=overwrite, positions=positions,
                     precision=precision)


def write_bvh_chunks(template: Motion, n_frames: int, chunks: Iterable[np.ndarray],
                     path: str | os.PathLike[str], *, overwrite: bool = False, positions: str = "all",
                     source: BvhSource | None = None, precision: Precision = "input") -> None:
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
    precision : "input", "shortest", int or sequence of int, default "input"
        How the values written (all of them, or without ``source`` those that changed) are
        spelled. ``"input"``: with the decimals their channel has in ``source``
        (:meth:`BvhSource.precision`), so a changed value looks like the capture's; without a
        source, as ``"shortest"``. ``"shortest"``: the shortest decimal that reads back to the
        same float64 (exact). A number from 0 to :data:`~motionstyle.options.MAX_DECIMALS`:
        that many decimals, correctly rounded (``f"{value:.{n}f}"``). A sequence: one count
        per channel of ``template`` (-1: shortest).

    Examples
    --------
    Position channels on every joint (Bandai-Namco style): the root's only child (``Leg``)
    moves the root, the constant ones (``Foot``'s) become the OFFSET:

    >>> import tempfile, pathlib
    >>> from motionstyle.io import parse_bvh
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
    check_settings({"positions": positions})
    places = _channel_places(precision, template.skeleton.n_channels, source)
    if source is not None and (source.n_frames, source.skeleton.n_channels) != (n_frames, template.skeleton.n_channels):
        raise MotionError(f"{path}: the source {source.path} has {source.n_frames} frames of "
                          f"{source.skeleton.n_channels} channels, the rows {n_frames} of "
                          f"{template.skeleton.n_channels}")
    if n_frames < 1:  # "Frames: 0" is refused on reading: what is written must read back
        raise MotionError(f"{path}: refusing to write a clip of {n_frames} frames (a BVH file holds one at least)")
    chunks = iter(chunks)
    first = next(chunks, None)  # the portable layout's OFFSETs come from the first frame
    portable = PortableLayout(template.skeleton, first, path) if positions == "root" else None
    skeleton = template.skeleton if portable is None else _portable_skeleton(template.skeleton, portable.skeleton)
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
        spelling = _Spelling(source, np.arange(skeleton.n_channels) if portable is None else portable.columns, places)
        own = source.header
        if (own.frame_time_text, own.newline) == (frame_time, nl) and own.motion_text.endswith((b"\n", b"\r")):
            motion_lines = own.motion_text
    bounds = channel_bounds(skeleton)
    if portable is not None:
        places = places[portable.columns]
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
                write_frames(out, handle, nl, places)
            else:
                spelling.write(out, handle)
            written += rows.shape[0]
        if written != n_frames:
            raise OutputError(f"{path}: {written} frames written, {n_frames} announced")
        if spelling is not None:
            spelling.finish(handle)


def check_precision(precision: Precision, n_channels: int | None = None) -> None:
    """Raise :class:`SettingsError` unless ``precision`` is a ``precision=`` of
    :func:`write_bvh_chunks` (a sequence: of ``n_channels`` counts, if given).

    >>> check_precision(18)
    Traceback (most recent call last):
    ...
    motionstyle.errors.SettingsError: precision must be one of input, shortest or a number of decimals ... got 18
    """
    if isinstance(precision, str) and precision in PRECISIONS:
        return
    places = np.array(precision, dtype=object)
    counts = places.reshape(-1).tolist()
    if (isinstance(precision, str) or places.ndim > 1 or (places.ndim == 1 and n_channels not in (None, places.size))
            or not all(isinstance(p, (int, np.integer)) and not isinstance(p, bool)
                       and (0 if places.ndim == 0 else -1) <= p <= MAX_DECIMALS for p in counts)):
        each = "" if places.ndim == 0 else f" (one for each of {n_channels or 'the'} channels, -1: shortest)"
        raise SettingsError(f"precision must be one of {', '.join(PRECISIONS)} or a number of decimals from 0 to "
                            f"{MAX_DECIMALS}{each}, got {printable(repr(precision), 80)}")


def _channel_places(precision: Precision, n_channels: int, source: BvhSource | None) -> np.ndarray:
    """Each channel's decimals for ``precision`` (see :func:`write_bvh_chunks`), -1 for shortest."""
    check_precision(precision, n_channels)
    if isinstance(precision, str):
        return source.precision() if precision == "input" and source is not None else np.full(n_channels, -1)
    return np.broadcast_to(np.asarray(precision, dtype=np.int64), (n_channels,)).copy()


def _portable_skeleton(original: Skeleton, portable: Skeleton) -> Skeleton:
    """The portable skeleton, with the original's hierarchy text edited to it (if it has one)."""
    if original.hierarchy_text is None:
        return portable
    return replace(portable, hierarchy_text=edit_hierarchy(original, portable.offsets, portable.channels))


_SPLICE_BYTES = 1 << 20  # about this much source text is rewritten at a time


class _Spelling:
    """The source's motion lines, taken in step with the rows written: each line as it was,
    with the values that differ (and the columns not written) replaced (see ``source=``)."""

    def __init__(self, source: BvhSource, columns: np.ndarray, places: np.ndarray) -> None:
        self.source = source
        self.places = places[columns]  # the written columns' decimals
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
        changes = edited[:, self.columns]
        spelled, written = format_values(rows[changes], np.broadcast_to(self.places, changes.shape)[changes])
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
