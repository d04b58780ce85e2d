"""Live style transfer: one frame at a time, offline-fitted or with statistics learned on the fly.

:class:`StyleStream` applies a fitted :class:`~motionstyle.transfer.StyleTransfer` or
:class:`~motionstyle.transfer.PartsTransfer` to single frames through the same
:class:`~motionstyle.transfer.Restyler` as the whole-clip ``transform``, so every setting that
works on files works live, and a clip streamed frame by frame gives identical bits.
:class:`OnlineStyleStream` needs no input clip in advance (a live performer): it fits on its
first frames and then follows the input's statistics as frames arrive.
:func:`run_line_stream` connects either to BVH motion lines on a binary pipe or socket.
"""

from __future__ import annotations

import io
import socket
import warnings
from collections.abc import Callable
from dataclasses import replace
from typing import BinaryIO

import numpy as np

from .errors import MotionStyleWarning, NotFittedError, StreamError
from .io.bvh import parse_motion_lines, write_frames
from .maps import MAPS
from .motion import Motion
from .skeleton import Skeleton
from .stats import Gaussians
from .transfer import FittedMap, PartsTransfer, Reference, Restyler, StyleTransfer


class StyleStream:
    """Apply a fitted transfer frame by frame.

    Parameters
    ----------
    transfer : StyleTransfer or PartsTransfer
        A fitted transfer (the map is computed offline, Kilias & Mousas Sec. 4), with any
        method, space, root mode and strength.
    skeleton : Skeleton, optional
        The skeleton of the incoming frames (channel layout); default: the fitted input's.

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> stream = ms.StyleStream(ms.StyleTransfer().fit(neutral, proud))
    >>> styled_first = stream.process(neutral.channels[0])
    >>> styled_first.shape == (neutral.skeleton.n_channels,)
    True
    """

    def __init__(self, transfer: StyleTransfer | PartsTransfer, skeleton: Skeleton | None = None) -> None:
        self.transfer = transfer
        self._restyle = transfer.restyler(skeleton)
        self.skeleton = self._restyle.skeleton

    def reset(self) -> None:
        """Forget the previous frames (start a new take)."""
        self._restyle.reset()

    def process(self, frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Styled copy of one frame of shape (n_channels,) (written into ``out`` if given).

        Raises
        ------
        StreamError
            For a frame of the wrong shape.
        """
        frame = _check_frame(frame, self.skeleton.n_channels)
        return self._restyle.frame(frame, np.empty_like(frame) if out is None else out)


class OnlineStyleStream:
    """Style transfer for a live input whose statistics are not known in advance.

    The first ``warmup`` frames pass through unchanged; on the last of them the transfer is
    fitted (anchors and statistics of the input from those frames). From then on the input's
    mean and covariance in each fitted space follow the frames with exponential forgetting:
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
        in place. Default ``StyleTransfer()``.
    warmup : int, default 60
    forgetting : float, default 0.999
    refit_every : int, default 10

    Attributes
    ----------
    transfer_ : StyleTransfer
        The fitted clone, once warm-up is over.
    n_seen_ : int
        Frames processed since the last :meth:`reset`.
    """

    def __init__(self, reference: Reference, skeleton: Skeleton, transfer: StyleTransfer | None = None, *,
                 warmup: int = 60, forgetting: float = 0.999, refit_every: int = 10) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise StreamError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if warmup < 2 or refit_every < 1:
            raise StreamError("warmup must be at least 2 frames and refit_every at least 1")
        self.transfer = transfer or StyleTransfer()
        self.transfer.check_params()
        self.reference = reference
        self.skeleton = skeleton
        self.warmup, self.forgetting, self.refit_every = warmup, forgetting, refit_every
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
        frame = _check_frame(frame, self.skeleton.n_channels)
        out = np.empty_like(frame) if out is None else out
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
        return self._restyle.frame(frame, out)

    def _start(self) -> None:
        warm = Motion(self.skeleton, self._buffer, frame_time=1.0)  # timing plays no part in fitting
        self.transfer_ = self.transfer.clone().fit(warm, self.reference)
        self._running = [_RunningGaussians(m, warm, self.forgetting) for m in self.transfer_.maps_]
        self._restyle = self.transfer_.restyler(self.skeleton)
        self._restyle(self._buffer, np.empty_like(self._buffer))  # carry the unwrapping on from warm-up

    def _refit(self) -> None:
        settings = self.transfer_
        maps = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MotionStyleWarning)  # warned once, at the first fit
            for running in self._running:
                fitted = running.fitted
                matrix, offset = MAPS[settings.method](running.gaussians(), fitted.reference, settings.min_variance)
                maps.append(replace(fitted, matrix=matrix, offset=offset))
        self._restyle.replace_maps(maps)  # type: ignore[union-attr]


class _RunningGaussians:
    """Exponentially forgetting running mean and covariance of one map's input samples, one
    frame at a time (``n_frames`` counts the frames, not their weights)."""

    def __init__(self, fitted: FittedMap, warm: Motion, forgetting: float) -> None:
        self.fitted, self.forgetting = fitted, forgetting
        self._columns = fitted.layout.flat
        self._unwrap = fitted.unwrapper()
        self._unwrap(warm.channels[:, self._columns])
        self._count = fitted.source.n_frames
        self._weight = float(self._count)
        self._mean = fitted.source.mean.copy()
        self._m2 = fitted.source.cov * self._weight

    def update(self, rows: np.ndarray) -> None:
        near = self._unwrap(rows[:, self._columns]).reshape(-1, len(self.fitted.layout.names), 3)
        u = self.fitted.source_space.encode(near)[0]
        self._count += rows.shape[0]
        self._weight = self.forgetting * self._weight + 1.0
        delta = u - self._mean
        self._mean += delta / self._weight
        self._m2 *= self.forgetting
        self._m2 += delta[:, :, None] * (u - self._mean)[:, None, :]

    def gaussians(self) -> Gaussians:
        return Gaussians(self.fitted.source.names, self._mean.copy(), self._m2 / self._weight, self._count)


def _check_frame(frame: np.ndarray, n_channels: int) -> np.ndarray:
    frame = np.asarray(frame, dtype=np.float64)
    if frame.shape != (n_channels,):
        raise StreamError(f"a frame needs {n_channels} values, got shape {frame.shape}")
    return frame


AnyStream = StyleStream | OnlineStyleStream


# ---------------------------------------------------------------------------- line protocol
def run_line_stream(stream: AnyStream, source: BinaryIO, sink: BinaryIO,
                    name: str = "<stdin>") -> int:
    """Read BVH motion lines from ``source``, write styled lines to ``sink``, flushed per frame.

    Whatever input is already waiting is parsed and formatted in one block (polars), but
    every frame still goes through ``stream.process`` in order and is flushed on its own, so
    a live sender sees each styled frame as soon as its line is complete. Blank lines are
    skipped. Returns the number of frames written.

    Raises
    ------
    BvhError
        For a line with the wrong number of values or a non-numeric or non-finite value.
    """
    n_channels = stream.skeleton.n_channels
    read = source.read1 if hasattr(source, "read1") else source.readline
    pending, line, count = b"", 1, 0
    while True:
        data = read(1 << 16)
        pending += data
        cut = pending.rfind(b"\n") + 1 if data else len(pending)
        block, pending = pending[:cut], pending[cut:]
        if block.strip():
            frames = parse_motion_lines(block, n_channels, line, name, first_frame=count)
            styled = np.empty_like(frames)
            for i in range(frames.shape[0]):
                stream.process(frames[i], styled[i])
            text = io.BytesIO()
            write_frames(styled, text)
            for out_line in text.getvalue().splitlines(keepends=True):
                sink.write(out_line)
                sink.flush()
            count += frames.shape[0]
        line += block.count(b"\n")
        if not data:
            return count


def serve_tcp(make_stream: Callable[[], AnyStream], host: str, port: int,
              on_ready: Callable[[tuple[str, int]], None] | None = None,
              max_connections: int | None = None) -> None:
    """Serve the line protocol on TCP: each connection sends motion lines and receives the
    styled lines back; connections are served one after another, each with a fresh stream."""
    with socket.create_server((host, port)) as server:
        if on_ready is not None:
            on_ready(server.getsockname()[:2])
        served = 0
        while max_connections is None or served < max_connections:
            conn, peer = server.accept()
            with conn, conn.makefile("rb") as reader, conn.makefile("wb") as writer:
                try:
                    run_line_stream(make_stream(), reader, writer, name=f"{peer[0]}:{peer[1]}")
                except (BrokenPipeError, ConnectionResetError):
                    pass
            served += 1
