"""Live style transfer: one frame at a time, offline-fitted or with statistics learned on the fly.

:class:`StyleStream` applies a fitted :class:`~motionstyle.transfer.StyleTransfer` or
:class:`~motionstyle.transfer.PartsTransfer` to single frames through the same
:class:`~motionstyle.restyle.Restyler` as the whole-clip ``transform``, so every setting that
works on files works live, and a clip streamed frame by frame gives identical bits.
:class:`OnlineStyleStream` needs no input clip in advance (a live performer): it fits on its
first frames and then follows the input's statistics as frames arrive.
:func:`run_line_stream` connects either to BVH motion lines on a binary pipe, and
:class:`LineServer` to many TCP clients at once, each with its own stream.
"""

from __future__ import annotations

import gc
import math
import os
import select
import selectors
import socket
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any, BinaryIO

import numpy as np

from .errors import BvhError, MotionStyleError, MotionStyleWarning, NotFittedError, SettingsError, StreamError
from .io.lines import _channel_name, channel_bounds, format_block, format_line, max_line_bytes, parse_line, parse_lines
from .motion import Motion, frame_time_problem, interpolate_rows
from .options import ONLINE_DEFAULTS, check_settings
from .restyle import FittedMap, Restyler
from .skeleton import Skeleton
from .stats import Accelerations, Gaussians
from .transfer import PartsTransfer, Reference, StyleTransfer

_RETIMED = ("a live stream keeps the input's timing: it writes one styled frame per frame received, and a "
            "retimed one would fall ever further behind or ahead of its input; set timing='keep' (--timing keep), "
            "or restyle a recorded clip (transfer) for the style's tempo")


class StyleStream:
    """Apply a fitted transfer frame by frame.

    Parameters
    ----------
    transfer : StyleTransfer or PartsTransfer
        A fitted transfer (the map is computed offline, Kilias & Mousas Sec. 4), with any
        method, space, root mode and strength, and ``timing="keep"``: a stream writes one
        styled frame per frame received, so it keeps the input's tempo (a retimed stream
        would fall behind or run ahead of its input by ``|1 - k|`` frames per frame).
    skeleton : Skeleton, optional
        The skeleton of the incoming frames (channel layout); default: the fitted input's.

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> stream = ms.StyleStream(ms.StyleTransfer(timing="keep").fit(neutral, proud))
    >>> styled_first = stream.process(neutral.channels[0])
    >>> styled_first.shape == (neutral.skeleton.n_channels,)
    True
    """

    def __init__(self, transfer: StyleTransfer | PartsTransfer, skeleton: Skeleton | None = None) -> None:
        if transfer.retiming() is not None:
            raise SettingsError(_RETIMED)
        self.transfer = transfer
        self._restyle = transfer.restyler(skeleton)
        self.skeleton = self._restyle.skeleton
        self._bounds = channel_bounds(self.skeleton)

    def reset(self) -> None:
        """Forget the previous frames (start a new take)."""
        self._restyle.reset()

    def process(self, frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Styled copy of one frame of shape (n_channels,) (written into ``out`` if given).

        Raises
        ------
        StreamError
            For a frame that is not numbers, of the wrong shape, or with a value that is not
            finite or beyond what a BVH file holds (as the line protocol refuses them).
        """
        frame = _check_frame(frame, self.skeleton, self._bounds)
        return self._frame(frame, np.empty_like(frame) if out is None else out)

    def process_block(self, rows: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Styled copy of consecutive frames of shape (n_frames, n_channels) (written into
        ``out`` if given): the same bits as :meth:`process` frame by frame, in one pass.

        Raises
        ------
        StreamError
            For rows as :meth:`process` refuses a frame.

        Examples
        --------
        >>> import numpy as np, motionstyle as ms
        >>> neutral, proud = ms.demo_clips()
        >>> stream = ms.StyleStream(ms.StyleTransfer(timing="keep").fit(neutral, proud))
        >>> block = stream.process_block(neutral.channels[:10])
        >>> stream.reset()
        >>> np.array_equal(block, [stream.process(frame) for frame in neutral.channels[:10]])
        True
        """
        rows = _check_rows(rows, self.skeleton, self._bounds)
        return self._block(rows, np.empty_like(rows) if out is None else out)

    def _frame(self, frame: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`process` of a frame already checked (the line protocol's)."""
        return self._restyle.frame(frame, out)

    def _block(self, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`process_block` of rows already checked."""
        return self._restyle(rows, out) if rows.shape[0] else out


MIN_WARMUP_SECONDS = 1.0
"""The shortest online warm-up without a warning: a stride of the slowest walks."""
HANDOVER_SECONDS = 0.5
"""How long an online stream's style takes to come in after the warm-up (the styled frames are
blended in from the input's, so nothing jumps)."""


class OnlineStyleStream:
    """Style transfer for a live input whose statistics are not known in advance.

    The first ``warmup`` frames pass through unchanged; on the last of them the transfer is
    fitted (anchors and statistics of the input from those frames), and the style comes in
    over the next :data:`HANDOVER_SECONDS` (each joint's rotation slerped from the input's to
    the styled one, the root followed by the feet from where the input has it). From then on the input's
    mean and covariance in each fitted space, and its jitter (the second moment and mean length
    of the samples' second differences, the jitter bound's budget), follow the frames with
    exponential forgetting:
    frame i has weight ``forgetting ** age`` (the warm-up frames count as one block of weight
    ``warmup``), so with ``forgetting=1`` the estimate is the exact running (ddof=0) statistic
    of all frames and, in Euler space, the map converges to the offline one; with
    ``forgetting<1`` it follows a performer whose movement changes, with a memory of about
    ``1 / (1 - forgetting)`` frames. The map is refitted every ``refit_every`` frames.

    Parameters
    ----------
    reference : Motion, ClipSource or StyleModel
        The wanted style.
    skeleton : Skeleton
        Layout of the incoming frames.
    transfer : StyleTransfer, optional
        The settings (joints, method, space, root, strength...); it is cloned, never fitted
        in place, and must keep the input's timing (``timing="keep"``, as for
        :class:`StyleStream`). Default ``StyleTransfer(timing="keep")``.
    warmup : int, default 60
        From 2 to 100,000 (they are kept until the stream is fitted).
    forgetting : float, default 0.999
    refit_every : int, default 10
    frame_time : float, optional
        Seconds per incoming frame, for what is measured per second (the feet's contacts, the
        root's speed against the reference's); default the reference's frame time (1/30 s for
        a style model).

    Attributes
    ----------
    transfer_ : StyleTransfer
        The fitted clone, once warm-up is over.
    n_seen_ : int
        Frames processed since the last :meth:`reset`.
    """

    def __init__(self, reference: Reference, skeleton: Skeleton, transfer: StyleTransfer | None = None, *,
                 warmup: int = int(ONLINE_DEFAULTS["warmup"]), forgetting: float = ONLINE_DEFAULTS["forgetting"],
                 refit_every: int = int(ONLINE_DEFAULTS["refit_every"]),
                 frame_time: float | None = None) -> None:
        check_settings({"warmup": warmup, "forgetting": forgetting, "refit_every": refit_every}, error=StreamError)
        self.transfer = transfer or StyleTransfer(timing="keep")
        self.transfer.check_params()
        if self.transfer.timing_mode(skeleton) != "keep":
            raise SettingsError(_RETIMED)
        self.reference = reference
        self.skeleton = skeleton
        self._bounds = channel_bounds(skeleton)
        self.warmup, self.forgetting, self.refit_every = warmup, forgetting, refit_every
        if frame_time is None:
            frame_time = getattr(reference, "frame_time", None) or 1 / 30
        problem = frame_time_problem(frame_time) if isinstance(frame_time, (int, float)) else "must be a number"
        if problem:
            raise StreamError(f"frame_time {problem}, got {frame_time!r}")
        self.frame_time = float(frame_time)
        self._handover = max(1.0, HANDOVER_SECONDS / self.frame_time)
        if warmup * self.frame_time < MIN_WARMUP_SECONDS:
            warnings.warn(f"a warm-up of {warmup} frames ({warmup * self.frame_time:.2f} s) is shorter than a "
                          f"stride: the input's statistics from it can turn the styled body far from any pose "
                          f"(a 10-frame warm-up dropped a walk's pelvis 38 cm); give at least "
                          f"{math.ceil(MIN_WARMUP_SECONDS / self.frame_time - 1e-3)} frames (--warmup)",
                          MotionStyleWarning, stacklevel=2)
        self.reset()

    def reset(self) -> None:
        """Forget everything seen so far."""
        self.n_seen_ = 0
        self._buffer = np.empty((self.warmup, self.skeleton.n_channels))
        self._restyle: Restyler | None = None
        self._running: list[_RunningGaussians] = []

    @property
    def maps_(self) -> list[FittedMap]:
        """The maps in use now (refitted every ``refit_every`` frames after warm-up)."""
        if self._restyle is None:
            raise NotFittedError(f"the stream is fitted after {self.warmup} warm-up frames")
        return self._restyle.maps

    def source_stats(self) -> list[Gaussians]:
        """The current estimate of the input's Gaussians, one per fitted map."""
        if self._restyle is None:
            raise NotFittedError(f"the input statistics exist after {self.warmup} warm-up frames")
        return [running.gaussians() for running in self._running]

    def process(self, frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Update the statistics with one frame and return it styled (unchanged in warm-up)."""
        frame = _check_frame(frame, self.skeleton, self._bounds)
        return self._frame(frame, np.empty_like(frame) if out is None else out)

    def _frame(self, frame: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`process` of a frame already checked (the line protocol's)."""
        if self._restyle is None:
            self._buffer[self.n_seen_] = frame
            self.n_seen_ += 1
            out[...] = frame
            if self.n_seen_ == self.warmup:
                self._start()
            return out
        self.n_seen_ += 1
        for running in self._running:
            running.update(frame[None])
        if (self.n_seen_ - self.warmup) % self.refit_every == 0:
            self._refit()
        self._restyle.frame(frame, out)
        coming = (self.n_seen_ - self.warmup) / self._handover
        if coming < 1.0:  # the style comes in: from the input's frame to the styled one
            share = coming * coming * (3.0 - 2.0 * coming)
            out[...] = interpolate_rows(self.skeleton, np.stack([frame, out]), np.zeros(1, np.intp),
                                        np.array([share]))[0]
        return out

    def process_block(self, rows: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`process` for each of consecutive frames of shape (n_frames, n_channels)."""
        rows = _check_rows(rows, self.skeleton, self._bounds)
        return self._block(rows, np.empty_like(rows) if out is None else out)

    def _block(self, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`process_block` of rows already checked."""
        for frame, styled in zip(rows, out):
            self._frame(frame, styled)
        return out

    def _start(self) -> None:
        warm = Motion(self.skeleton, self._buffer, self.frame_time)  # the root's and the feet's speeds need it
        self.transfer_ = self.transfer.clone().fit(warm, self.reference)
        self._running = [_RunningGaussians(m, warm, self.forgetting) for m in self.transfer_.maps_]
        self._restyle = self.transfer_.restyler(self.skeleton)
        self._restyle(self._buffer, np.empty_like(self._buffer))  # carry the unwrapping on from warm-up
        self._restyle.restart_feet()  # the root starts from the input's, where the warm-up frames left it

    def _refit(self) -> None:
        settings = self.transfer_
        maps = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MotionStyleWarning)  # warned once, at the first fit
            for running in self._running:
                fitted = running.fitted
                jerks = fitted.jerks._replace(source=running.accelerations()) if fitted.jerks else None
                matrix, offset, fast_excess = settings.fit_affine(running.gaussians(), fitted.reference, jerks)
                maps.append(replace(fitted, matrix=matrix, offset=offset, fast_excess=fast_excess))
        self._restyle.replace_maps(maps)  # type: ignore[union-attr]


class _RunningGaussians:
    """One map's input statistics followed frame by frame with exponential forgetting: the
    samples' Gaussians and the accelerations of their second differences (the jitter bound's
    input side). Each frame is combined in with weight 1 after the earlier frames' weight is
    multiplied by ``forgetting`` (:meth:`Gaussians.combine`, the pooling of every fit);
    ``n_frames`` counts the frames, not their weights."""

    def __init__(self, fitted: FittedMap, warm: Motion, forgetting: float) -> None:
        self.fitted, self.forgetting = fitted, forgetting
        self._columns = fitted.layout.flat
        self._unwrap = fitted.unwrapper()
        near = self._unwrap(warm.channels[:, self._columns]).reshape(warm.n_frames, -1, 3)
        self._gaussians, self._weight = fitted.source, float(fitted.source.n_frames)
        self._jerk = None if fitted.jerks is None else fitted.jerks.source
        self._jerk_weight = 0.0 if self._jerk is None else float(self._jerk.n_frames)
        self._last = fitted.source_space.encode(near[-2:])  # the two samples before the next frame
        self._still = np.zeros_like(fitted.source.cov)  # the covariance of one sample

    def update(self, rows: np.ndarray) -> None:
        """Take in consecutive frames (n_frames, n_channels), one after another."""
        names = self.fitted.source.names
        near = self._unwrap(rows[:, self._columns]).reshape(-1, len(names), 3)
        for u in self.fitted.source_space.encode(near):  # exponential forgetting: frame after frame
            sample = Gaussians(names, u, self._still, 1)
            self._gaussians = self._gaussians.combine(sample, (self.forgetting * self._weight, 1.0))
            self._weight = self.forgetting * self._weight + 1.0
            if self._last.shape[0] == 2:
                second = u - 2.0 * self._last[1] + self._last[0]
                step = Accelerations(names, second[:, :, None] * second[:, None, :], np.linalg.norm(second, axis=-1), 1)
                self._jerk = step if self._jerk is None else self._jerk.combine(
                    step, (self.forgetting * self._jerk_weight, 1.0))
                self._jerk_weight = self.forgetting * self._jerk_weight + 1.0
            self._last = np.concatenate([self._last[-1:], u[None]])

    def gaussians(self) -> Gaussians:
        return self._gaussians

    def accelerations(self) -> Accelerations | None:
        return self._jerk


def _check_frame(frame: np.ndarray, skeleton: Skeleton, bounds: np.ndarray) -> np.ndarray:
    frame = _as_numbers(frame, "a frame")
    if frame.shape != (skeleton.n_channels,):
        raise StreamError(f"a frame needs {skeleton.n_channels} values, got shape {frame.shape}")
    return _check_values(frame[None], skeleton, bounds)[0]


def _check_rows(rows: np.ndarray, skeleton: Skeleton, bounds: np.ndarray) -> np.ndarray:
    rows = _as_numbers(rows, "a block of frames")
    if rows.ndim != 2 or rows.shape[1] != skeleton.n_channels:
        raise StreamError(f"a block of frames needs shape (n_frames, {skeleton.n_channels}), got {rows.shape}")
    return _check_values(rows, skeleton, bounds)


def _as_numbers(values: Any, what: str) -> np.ndarray:
    if isinstance(values, (str, bytes)):  # NumPy would read "1 2 3" as one string, or fail on it
        raise StreamError(f"{what} must be an array of numbers, got {type(values).__name__}")
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise StreamError(f"{what} must be an array of numbers, got {type(values).__name__}") from None


def _check_values(rows: np.ndarray, skeleton: Skeleton, bounds: np.ndarray) -> np.ndarray:
    """``rows`` if every value is finite and within its channel's bound (``bounds``, the
    skeleton's :func:`~motionstyle.io.bvh.channel_bounds`), as the line protocol and the BVH
    reader take them."""
    within = np.abs(rows) <= bounds  # false for NaN
    if not within.all():
        frame, column = (int(k) for k in np.argwhere(~within)[0])
        raise StreamError(f"frame {frame + 1}: value {float(rows[frame, column]):g} is not finite or out of range"
                          f"{_channel_name(skeleton, column)}")
    return rows


AnyStream = StyleStream | OnlineStyleStream


# ---------------------------------------------------------------------------- line protocol
READ_BYTES = 1 << 16  # one read from a pipe or socket
BLOCK_BYTES = 1 << 20  # most input gathered into one block while more is already waiting
BULK_WAIT_MS = 2  # how long a read that filled its buffer waits for more
BLOCK_LINES = 32  # from this many complete lines on, they are parsed, styled and formatted as one block


class _Reader:
    """One read, then more while more is waiting (up to ``BLOCK_BYTES``): a sender that
    writes in bulk is read in large blocks, a live one line by line. After a read that
    filled the whole buffer (the sender is ahead), more is awaited for up to
    ``BULK_WAIT_MS``, time enough for a bulk writer on a busy machine to refill the pipe.
    A short read that ends a line (a live sender's frame) is returned at once, without
    asking whether more is waiting: one system call a frame, not two."""

    def __init__(self, read: Callable[[int], bytes], fileno: int | None) -> None:
        self._read = read
        self._poll: select.poll | None = None
        self._eof = False
        if fileno is not None and hasattr(select, "poll"):
            try:
                poll = select.poll()
                poll.register(fileno, select.POLLIN)
            except (OSError, ValueError):
                pass
            else:
                self._poll = poll

    def read(self) -> bytes:
        if self._eof:
            return b""
        data = self._read(READ_BYTES)
        if not data or self._poll is None or len(data) < READ_BYTES and data.endswith(b"\n"):
            return data
        parts, size, last = [data], len(data), len(data)
        while size < BLOCK_BYTES and self._poll.poll(BULK_WAIT_MS if last == READ_BYTES else 0):
            more = self._read(READ_BYTES)
            if not more:
                self._eof = True
                break
            parts.append(more)
            size += (last := len(more))
        return data if len(parts) == 1 else b"".join(parts)


def _fileno(handle: object) -> int | None:
    try:
        return handle.fileno()  # type: ignore[attr-defined]
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation is both
        return None


class _LineSession:
    """One connection's side of the line protocol: bytes in, styled lines out, in order.

    Lines end in LF, CRLF or CR, and are read as in a file (same checks, same messages,
    same line numbers). Complete lines are styled as they arrive; many at once go through
    the block path (one compiled parse, ``process_block``, one format, their styled lines
    given as one ``bytes`` for one write), fewer through the single-line path; both are
    :mod:`motionstyle.io.lines` and give the same bytes. A bad line
    raises, or with ``skip`` is passed to ``report`` and dropped; the good lines around it
    are styled either way. Memory is bounded: a line longer than the file reader's limit
    (:func:`~motionstyle.io.bvh.max_line_bytes`) is refused as soon as that many bytes of
    it have arrived, and with ``skip`` the rest of it is dropped as it arrives.
    """

    def __init__(self, stream: AnyStream, name: str, on_error: str,
                 report: Callable[[MotionStyleError], None] | None) -> None:
        check_settings({"on_error": on_error}, error=StreamError)
        self.stream = stream
        self.n_channels = stream.skeleton.n_channels
        self.skeleton = stream.skeleton
        self.name = name
        self.limit = max_line_bytes(self.n_channels)
        self.skip = on_error == "skip"
        self.report = report
        self.frames = 0  # styled frames written
        self.skipped = 0  # bad lines dropped (skip)
        self.line = 1  # number of the next line
        self._pending = b""  # the incomplete last line
        self._discarding = False  # inside an overlong line that is being skipped
        self._after_cr = False  # the last line seen ended in CR: an LF first in the next read is its CRLF
        self._out = np.empty(self.n_channels)

    def feed(self, data: bytes) -> Iterator[bytes]:
        """The styled lines for the lines completed by ``data``; ``b""`` ends the input (an
        unterminated last line counts)."""
        final = not data
        if self._after_cr and data[:1] == b"\n":
            data = data[1:]  # the LF of a CRLF split between two reads
        self._after_cr = False
        if self._discarding:
            end = _first_line_end(data)
            if end < 0:
                return
            self._after_cr = end + 1 == len(data) and data[end] == _CR
            data = data[end + 1 + (data[end : end + 2] == b"\r\n"):]
            self._discarding = False
            self.line += 1
        if self._pending:
            data, self._pending = self._pending + data, b""
        cut = len(data) if final else max(data.rfind(b"\n"), data.rfind(b"\r")) + 1
        if cut:
            self._after_cr = not final and data[cut - 1] == _CR
            yield from self._lines(data if cut == len(data) else data[:cut])
        rest = data[cut:]
        if len(rest) > self.limit:
            self._bad(self._overlong(self.line))
            self._discarding = True
        else:
            self._pending = rest

    def _overlong(self, line: int) -> BvhError:
        return BvhError(f"line longer than {self.limit} bytes, more than {self.n_channels} values can need",
                        self.name, line)

    def _bad(self, exc: MotionStyleError) -> None:
        if not self.skip:
            raise exc
        self.skipped += 1
        if self.report is not None:
            self.report(exc)

    def _lines(self, block: bytes) -> Iterator[bytes]:
        n_lines = block.count(b"\n")
        if n_lines >= BLOCK_LINES and self._regular(block):
            try:
                rows = parse_lines(block, self.n_channels, self.line, self.name, first_frame=self.frames,
                                   skeleton=self.skeleton)
            except BvhError:  # found and reported line by line below, after the good lines before it
                pass
            else:
                styled = self.stream._block(rows, np.empty_like(rows))  # checked by parse_lines
                self.frames += rows.shape[0]
                self.line += n_lines
                yield format_block(styled)
                return
        if (n_lines == 0 or n_lines == 1 and block.endswith(b"\n")) and b"\r" not in block:  # live: one line
            yield from self._line(block[:-1] if n_lines else block)
            return
        lines = block.split(b"\n")
        if block.endswith(b"\n"):
            lines.pop()
        for raw in lines:
            if b"\r" in raw:  # CR ends a line too, as in files; CRLF is one line end
                yield from self._split_at_cr(raw)
            else:
                yield from self._line(raw)

    def _split_at_cr(self, raw: bytes) -> Iterator[bytes]:
        parts = raw.split(b"\r")
        if len(parts) > 1 and not parts[-1]:
            parts.pop()
        for part in parts:
            yield from self._line(part)

    def _line(self, raw: bytes) -> Iterator[bytes]:
        lineno = self.line
        self.line += 1
        if len(raw) > self.limit:
            self._bad(self._overlong(lineno))
            return
        try:
            frame = parse_line(raw, self.n_channels, lineno, self.name, self.frames + 1, skeleton=self.skeleton)
        except BvhError as exc:
            self._bad(exc)
            return
        if frame is None:
            return
        self.stream._frame(frame, self._out)  # checked by parse_line
        self.frames += 1
        yield format_line(self._out)

    @staticmethod
    def _regular(block: bytes) -> bool:
        """Whether the lines end in LF or CRLF only (the block parser counts lines as ``self.line`` does)."""
        return b"\r" not in block or block.count(b"\r") == block.count(b"\r\n")


_CR = ord("\r")


def _first_line_end(data: bytes) -> int:
    """Index of the first LF or CR in ``data``, -1 if none."""
    ends = [i for i in (data.find(b"\n"), data.find(b"\r")) if i >= 0]
    return min(ends) if ends else -1


def run_line_stream(stream: AnyStream, source: BinaryIO, sink: BinaryIO, name: str = "<stdin>", *,
                    on_error: str = "stop", report: Callable[[MotionStyleError], None] | None = None) -> int:
    """Read BVH motion lines from ``source``, write the styled lines to ``sink``, each
    written and flushed as soon as it is styled (lines styled together in one write).

    A line waiting alone goes through the single-line path (:mod:`motionstyle.io.lines`,
    a few microseconds to parse and format); many waiting at once (``cat take.bvh | ...``)
    are parsed, styled (:meth:`StyleStream.process_block`) and formatted as one block. The bytes written are
    the same either way, and equal what :func:`~motionstyle.io.bvh.write_bvh` writes for
    the styled frames. Lines are read as a file's motion lines are (same checks and
    messages); blank lines are skipped. Memory stays bounded whatever ``source`` sends: a
    line longer than :func:`~motionstyle.io.bvh.max_line_bytes` is refused as soon as that
    much of it has arrived.

    Parameters
    ----------
    stream : StyleStream or OnlineStyleStream
    source, sink : binary file objects
        E.g. ``sys.stdin.buffer`` and ``sys.stdout.buffer``.
    name : str
        Names the input in error messages (``<stdin>:12: ...``).
    on_error : {"stop", "skip"}
        ``stop``: raise at the first bad line (after writing the good lines before it).
        ``skip``: pass each bad line's error to ``report`` and go on.
    report : callable, optional
        ``report(error)`` for each line skipped.

    Returns
    -------
    int
        The number of frames written.

    Raises
    ------
    BvhError
        With ``on_error="stop"``, for a line with the wrong number of values, a value that is
        not a number, not finite or out of range, or a line too long.

    Examples
    --------
    >>> import io
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> stream = ms.StyleStream(ms.StyleTransfer(timing="keep").fit(neutral, proud))
    >>> lines = io.BytesIO(format_block(neutral.channels[:3]) + b"1 2 3\\n")
    >>> errors = []
    >>> run_line_stream(stream, lines, io.BytesIO(), on_error="skip", report=errors.append)
    3
    >>> print(errors[0])  # doctest: +ELLIPSIS
    <stdin>:4: frame 4 has 3 values, expected ...
    """
    session = _LineSession(stream, name, on_error, report)
    gc.freeze()  # what exists now lives as long as the stream: collections need not scan it
    reader = _Reader(getattr(source, "read1", source.read), _fileno(source))
    write, flush = sink.write, sink.flush
    while True:
        data = reader.read()
        for line in session.feed(data):
            write(line)
            flush()
        if not data:
            return session.frames


# ---------------------------------------------------------------------------- TCP
def _listen(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (IPv4 or IPv6 as the host resolves)."""
    where = f"{host}:{port}"
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise StreamError(f"cannot listen on {where}: unknown host {host!r} ({exc.strerror})") from None
    except (OverflowError, UnicodeError) as exc:
        raise StreamError(f"cannot listen on {where}: {exc}") from None
    family, address = infos[0][0], infos[0][4]
    try:
        return socket.create_server(address, family=family, backlog=128)
    except OSError as exc:
        raise StreamError(f"cannot listen on {where}: {os.strerror(exc.errno) if exc.errno else exc}") from None


class LineServer:
    """The line protocol on TCP for many clients at once: a thread and a fresh stream per client.

    The socket is bound when the server is made (a busy port fails before any fitting) and
    served by :meth:`serve`. Each client sends motion lines and gets its styled lines back,
    flushed per frame, from its own stream (``make_stream()``). Clients are isolated: a bad
    line (one the file reader would refuse, or too long) gets that client one ``error: ...`` line and
    its connection closed (with ``on_error="skip"`` the error line is sent and the client
    goes on); a client that sends nothing for ``idle_timeout`` seconds, or reads nothing of
    what it is sent for as long, is closed, as is one that takes more than ``line_timeout``
    seconds to finish a line it began (a byte now and then keeps no place); one that hangs up
    is logged. None of it reaches
    the other clients or stops the server. Memory per client is bounded whatever it sends
    (the line limit plus a block of at most 1 MiB of input and its styled lines).

    Parameters
    ----------
    host : str
        Name or address to listen on.
    port : int
        0 picks a free port (see :attr:`address`).
    max_clients : int or None, default 64
        Clients served at once; one more is sent an error line and closed.
    idle_timeout : float, default 300
        Seconds a client may send nothing (or read nothing) before it is closed.
    line_timeout : float, default 10
        Seconds from a line's first byte to its end (a live sender sends a frame at once).
    on_error : {"stop", "skip"}
        What a bad line does to its client's connection: close it, or only report it.
    log : callable, optional
        ``log(message)`` for each client's arrival and departure (done, hung up, idle,
        error) and errors of the server itself; messages start with the client's address.

    Raises
    ------
    StreamError
        If the address cannot be listened on (unknown host, port in use, no permission).

    Examples
    --------
    >>> import socket, threading
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> transfer = ms.StyleTransfer(timing="keep").fit(neutral, proud)
    >>> server = LineServer("127.0.0.1", 0)
    >>> thread = threading.Thread(target=server.serve, args=(lambda: StyleStream(transfer),),
    ...                           kwargs={"max_connections": 1})
    >>> thread.start()
    >>> with socket.create_connection(server.address) as conn, conn.makefile("rb") as replies:
    ...     conn.sendall(format_block(neutral.channels[:2]))
    ...     first = replies.readline()
    >>> thread.join()
    >>> first == format_line(transfer.transform(neutral).channels[0])
    True
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, max_clients: int | None = 64,
                 idle_timeout: float = 300.0, line_timeout: float = 10.0, on_error: str = "stop",
                 log: Callable[[str], None] | None = None) -> None:
        check_settings({"port": port, "on_error": on_error, "max_clients": max_clients, "idle_timeout": idle_timeout,
                        "line_timeout": line_timeout}, error=StreamError)
        self.max_clients, self.idle_timeout, self.line_timeout = max_clients, idle_timeout, line_timeout
        self.on_error = on_error
        self._log = log if log is not None else (lambda message: None)
        self._sock = _listen(host, port)
        self._sock.setblocking(False)
        self.address: tuple[str, int] = self._sock.getsockname()[:2]
        self._wake_r, self._wake_w = socket.socketpair()
        self._closed = threading.Event()
        self._serving = False
        self._lock = threading.Lock()
        self._clients: dict[socket.socket, threading.Thread] = {}

    def __enter__(self) -> LineServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def serve(self, make_stream: Callable[[], AnyStream], max_connections: int | None = None) -> None:
        """Accept clients until :meth:`close` (from another thread), an exception in this
        thread (Ctrl-C, SIGTERM) or, with ``max_connections``, that many clients have come and
        gone. Every client's connection is closed on the way out."""
        with self._lock:
            if self._closed.is_set():
                raise StreamError("the server is closed")
            self._serving = True
        accepted = 0
        try:
            with selectors.DefaultSelector() as selector:
                selector.register(self._sock, selectors.EVENT_READ)
                selector.register(self._wake_r, selectors.EVENT_READ)
                while not self._closed.is_set() and (max_connections is None or accepted < max_connections):
                    if selector.select(timeout=0.5) and not self._closed.is_set():
                        accepted += self._accept(make_stream)
            while not self._closed.is_set() and self._threads():
                self._threads()[0].join(0.5)  # max_connections: let the last clients finish
        finally:
            self._shutdown()

    def close(self) -> None:
        """Stop serving: accept no more clients and close every client's connection."""
        with self._lock:
            self._closed.set()
            serving = self._serving
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        if not serving:
            self._shutdown()

    def _threads(self) -> list[threading.Thread]:
        with self._lock:
            return list(self._clients.values())

    def _accept(self, make_stream: Callable[[], AnyStream]) -> int:
        try:
            conn, peer = self._sock.accept()
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError as exc:  # e.g. out of file descriptors: the server goes on
            self._log(f"cannot accept a client: {exc.strerror or exc}")
            return 0
        name = _peer_name(peer)
        conn.setblocking(True)
        with self._lock:
            busy = self.max_clients is not None and len(self._clients) >= self.max_clients
            if not busy:
                thread = threading.Thread(target=self._client, args=(conn, name, make_stream), daemon=True,
                                          name=f"motionstyle client {name}")
                self._clients[conn] = thread
        if busy:
            self._log(f"{name}: refused, {self.max_clients} clients already")
            _goodbye(conn, f"server busy: {self.max_clients} clients already")
            conn.close()
            return 1
        self._log(f"{name}: connected")
        thread.start()
        return 1

    def _client(self, conn: socket.socket, name: str, make_stream: Callable[[], AnyStream]) -> None:
        session: _LineSession | None = None

        def report(exc: MotionStyleError) -> None:  # on_error="skip": the client hears of it and goes on
            self._log(f"{name}: skipped: {exc}")
            conn.sendall(_error_line(str(exc)))

        def frames() -> str:
            return f"after {session.frames if session is not None else 0} frames"

        sending = line_due = False
        line_began: float | None = None  # when the line not yet ended began to arrive
        farewell = ""  # logged once the client's place is free
        try:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            session = _LineSession(make_stream(), name, self.on_error, report)
            gc.freeze()  # the fitted state is long-lived: collections between frames need not scan it
            reader = _Reader(conn.recv, conn.fileno())
            while True:
                sending = False
                wait = self.idle_timeout
                if line_began is not None:  # the rest of the line is due by the line's deadline
                    wait = min(wait, line_began + self.line_timeout - time.monotonic())
                line_due = wait < self.idle_timeout
                if wait <= 0:
                    raise TimeoutError
                conn.settimeout(wait)
                data = reader.read()
                if self._closed.is_set():
                    return
                sending = True
                conn.settimeout(self.idle_timeout)
                for line in session.feed(data):
                    conn.sendall(line)
                if not data:
                    farewell = f"{name}: done, {session.frames} frames"
                    return
                if data.endswith((b"\n", b"\r")):  # lines end at LF, CRLF or CR, as in a file
                    line_began = None
                elif line_began is None or b"\n" in data or b"\r" in data:
                    line_began = time.monotonic()
        except TimeoutError:
            if sending:
                what = f"not reading for {self.idle_timeout:g} s"
            elif line_due:
                what = f"a line unfinished after {self.line_timeout:g} s"
            else:
                what = f"idle for {self.idle_timeout:g} s"
            farewell = f"{name}: closed, {what} {frames()}"
            _goodbye(conn, what)
        except MotionStyleError as exc:
            farewell = f"{name}: closed: {exc}"
            _goodbye(conn, str(exc))
        except OSError as exc:
            if not self._closed.is_set():
                farewell = f"{name}: hung up {frames()} ({exc.strerror or exc})"
        except Exception:  # a bug, but only this client's: log it, keep serving the others
            farewell = f"{name}: crashed {frames()}:\n{traceback.format_exc().rstrip()}"
        finally:
            conn.close()
            with self._lock:
                self._clients.pop(conn, None)
            if farewell:
                self._log(farewell)

    def _shutdown(self) -> None:
        """Close the listening socket and every client connection (waits at most 0.5 s for
        the client threads, which are daemons)."""
        self._closed.set()
        with self._lock:
            clients = list(self._clients.items())
        for conn, _ in clients:
            try:
                conn.shutdown(socket.SHUT_RDWR)  # wakes a thread blocked on it
            except OSError:
                pass
        deadline = time.monotonic() + 0.5
        for _, thread in clients:
            thread.join(max(0.0, deadline - time.monotonic()))
        for sock in (self._sock, self._wake_r, self._wake_w):
            sock.close()


def _peer_name(peer: tuple) -> str:
    host, port = peer[0], peer[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _error_line(message: str) -> bytes:
    return b"error: " + " ".join(message.split()).encode("utf-8", "replace") + b"\n"


def _goodbye(conn: socket.socket, message: str) -> None:
    """Send one error line, best effort and without blocking, and end the connection so the
    client reads it: no more sending, then what the client still sends is read and dropped
    (for at most a second) so that closing does not reset the connection under the line."""
    try:
        conn.setblocking(False)
        conn.send(_error_line(message))
        conn.shutdown(socket.SHUT_WR)
        conn.settimeout(0.2)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and conn.recv(READ_BYTES):
            pass
    except OSError:
        pass


def serve_tcp(make_stream: Callable[[], AnyStream], host: str, port: int,
              on_ready: Callable[[tuple[str, int]], None] | None = None,
              max_connections: int | None = None, **limits: Any) -> None:
    """Serve the line protocol on TCP until interrupted: :class:`LineServer` ``(host, port,
    **limits)`` then ``serve(make_stream, max_connections)``, calling ``on_ready(address)``
    once the socket listens."""
    with LineServer(host, port, **limits) as server:
        if on_ready is not None:
            on_ready(server.address)
        server.serve(make_stream, max_connections)
