"""Live style transfer: one frame at a time, offline-fitted or with statistics learned on the fly.

:class:`StyleStream` applies a fitted :class:`~motionstyle.transfer.StyleTransfer` to single
frames with the same floating-point operations as the whole-clip
:meth:`~motionstyle.transfer.StyleTransfer.transform`, so a clip streamed frame by frame gives
identical bits. :class:`OnlineStyleStream` needs no input clip in advance (a live performer):
it estimates the input's statistics as frames arrive and refits the map as it goes.
:func:`run_line_stream` connects either to BVH motion lines on a binary pipe or socket.
"""

from __future__ import annotations

import io
import socket
import warnings
from collections.abc import Callable
from typing import BinaryIO

import numpy as np

from .errors import MotionStyleError, MotionStyleWarning, NotFittedError, SettingsError
from .io.bvh import parse_motion_lines, write_frames
from .rotations import first_turns
from .skeleton import Skeleton
from .stats import JointStats
from .transfer import StyleTransfer, joint_columns, resolve_strength


class _FrameKernel:
    """Per-frame unwrap + affine map into preallocated buffers (shared by both streams).

    Every view is made once here, so processing a frame allocates no Python object: no
    garbage-collector pauses on the live path.
    """

    def __init__(self, skeleton: Skeleton, joints: tuple[str, ...]) -> None:
        self.columns = joint_columns(skeleton, joints)
        self.flat = self.columns.ravel()
        self.n_channels = skeleton.n_channels
        n = self.flat.size
        self._x, self._step, self._prev, self._turns = (np.empty(n) for _ in range(4))
        self._u = np.empty((n // 3, 3))
        self._u_flat = self._u.reshape(-1)
        self._u_axes = [self._u[:, k : k + 1] for k in range(3)]
        self._y = np.empty((n // 3, 3))
        self._y_flat = self._y.reshape(-1)
        self._t = np.empty((n // 3, 3))
        self.started = False

    def set_map(self, matrix: np.ndarray, offset: np.ndarray) -> None:
        self._m = [np.ascontiguousarray(matrix[:, :, k]) for k in range(3)]
        self._offset = np.ascontiguousarray(offset)

    def unwrap(self, frame: np.ndarray, start: np.ndarray | None) -> np.ndarray:
        """Unwrapped angles of the fitted joints, shape (n_joints, 3) (a reused buffer)."""
        x, step, u = self._x, self._step, self._u_flat
        np.take(frame, self.flat, out=x)
        if not self.started:
            self._turns[:] = first_turns(x, start)
            self.started = True
        else:
            np.subtract(x, self._prev, out=step)
            np.divide(step, 360.0, out=step)
            step += 0.5
            np.floor(step, out=step)
            self._turns += step
        self._prev[:] = x
        np.multiply(self._turns, 360.0, out=u)
        np.subtract(x, u, out=u)
        return self._u

    def apply(self, frame: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out = frame`` with the fitted joints replaced by the map of the unwrapped angles."""
        y, t, (u0, u1, u2), (m0, m1, m2) = self._y, self._t, self._u_axes, self._m
        np.multiply(u0, m0, out=y)
        y += self._offset
        np.multiply(u1, m1, out=t)
        y += t
        np.multiply(u2, m2, out=t)
        y += t
        out[...] = frame
        out[self.flat] = self._y_flat
        return out

    def check(self, frame: np.ndarray) -> np.ndarray:
        frame = np.asarray(frame, dtype=np.float64)
        if frame.shape != (self.n_channels,):
            raise MotionStyleError(f"a frame needs {self.n_channels} values, got shape {frame.shape}")
        return frame


class StyleStream:
    """Apply a fitted :class:`StyleTransfer` frame by frame.

    Parameters
    ----------
    transfer : StyleTransfer
        A fitted transfer (the map is computed offline, Kilias & Mousas Sec. 4).
    skeleton : Skeleton
        The skeleton of the incoming frames (channel layout).

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> stream = ms.StyleStream(ms.StyleTransfer(space="euler").fit(neutral, proud), neutral.skeleton)
    >>> styled_first = stream.process(neutral.channels[0])
    >>> styled_first.shape == (neutral.skeleton.n_channels,)
    True
    """

    def __init__(self, transfer: StyleTransfer, skeleton: Skeleton) -> None:
        if not hasattr(transfer, "matrix_"):
            raise NotFittedError("StyleStream needs a fitted StyleTransfer")
        _check_streamable(transfer, transfer.strength_)
        self.transfer = transfer
        self.skeleton = skeleton
        self._kernel = _FrameKernel(skeleton, transfer.joints_)
        self._kernel.set_map(transfer.matrix_, transfer.offset_)
        self._start = transfer.source_start_.ravel()

    @property
    def columns(self) -> np.ndarray:
        """Channel columns this stream changes (the fitted joints' rotations)."""
        return self._kernel.flat

    def reset(self) -> None:
        """Forget the previous frame (start a new take)."""
        self._kernel.started = False

    def process(self, frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Styled copy of one frame of shape (n_channels,) (written into ``out`` if given)."""
        frame = self._kernel.check(frame)
        out = np.empty_like(frame) if out is None else out
        self._kernel.unwrap(frame, self._start)
        return self._kernel.apply(frame, out)


class OnlineStyleStream:
    """Style transfer for a live input whose statistics are not known in advance.

    The input's mean and covariance are estimated as frames arrive with exponential
    forgetting: frame i has weight ``forgetting ** (age)``, so with ``forgetting=1`` the
    estimate is the exact running (ddof=0) statistic of all frames so far and the map
    converges to the offline one; with ``forgetting<1`` it follows a performer whose
    movement changes, with an effective memory of about ``1 / (1 - forgetting)`` frames.
    During the first ``warmup`` frames the input passes through unchanged while the
    statistics gather; then the map is refitted every ``refit_every`` frames.

    Parameters
    ----------
    reference : JointStats
        The reference style's statistics, in the incoming skeleton's rotation orders.
    skeleton : Skeleton
        Layout of the incoming frames.
    transfer : StyleTransfer, optional
        Supplies the settings (joints, method, min_variance); must use ``space="euler"``;
        default ``StyleTransfer(space="euler")``.
    warmup : int, default 60
    forgetting : float, default 0.999
    refit_every : int, default 10
    """

    def __init__(self, reference: JointStats, skeleton: Skeleton, transfer: StyleTransfer | None = None, *,
                 warmup: int = 60, forgetting: float = 0.999, refit_every: int = 10) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise MotionStyleError("forgetting must be in (0, 1]")
        if warmup < 2 or refit_every < 1:
            raise MotionStyleError("warmup must be at least 2 frames and refit_every at least 1")
        self.transfer = transfer or StyleTransfer(space="euler")
        names = [n for n in self.transfer.select_joints(skeleton) if n in reference.names]
        if not names:
            raise MotionStyleError("the stream and the reference have no selected joint in common")
        _check_streamable(self.transfer, resolve_strength(self.transfer.strength, tuple(names), skeleton))
        self.reference = reference.subset(names)
        self.skeleton = skeleton
        self.warmup, self.forgetting, self.refit_every = warmup, forgetting, refit_every
        self._kernel = _FrameKernel(skeleton, tuple(names))
        self.reset()

    @property
    def columns(self) -> np.ndarray:
        """Channel columns this stream changes (the selected joints' rotations)."""
        return self._kernel.flat

    def reset(self) -> None:
        """Forget everything seen so far."""
        self._kernel.started = False
        n = len(self.reference.names)
        self.n_seen_ = 0
        self._weight = 0.0
        self._mean = np.zeros((n, 3))
        self._m2 = np.zeros((n, 3, 3))
        self._first: np.ndarray | None = None

    def source_stats(self) -> JointStats:
        """The current estimate of the input's statistics."""
        if self.n_seen_ == 0:
            raise NotFittedError("no frame seen yet")
        cov = self._m2 / self._weight
        return JointStats(self.reference.names, self.reference.orders, self._mean.copy(), cov,
                          self.n_seen_, self._first, np.zeros(len(self.reference.names)))

    def process(self, frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Update the statistics with one frame and return it styled (unchanged in warm-up)."""
        frame = self._kernel.check(frame)
        out = np.empty_like(frame) if out is None else out
        self._update(self._kernel.unwrap(frame, None))
        if self.n_seen_ < self.warmup:
            out[...] = frame
            return out
        if (self.n_seen_ - self.warmup) % self.refit_every == 0:
            with warnings.catch_warnings():
                if self.n_seen_ > self.warmup:  # warn about degenerate joints once, not per refit
                    warnings.simplefilter("ignore", MotionStyleWarning)
                self.transfer.fit_stats(self.source_stats(), self.reference)
            self._kernel.set_map(self.transfer.matrix_, self.transfer.offset_)
        return self._kernel.apply(frame, out)

    def _update(self, u: np.ndarray) -> None:
        if self._first is None:
            self._first = u.copy()
        self.n_seen_ += 1
        self._weight = self.forgetting * self._weight + 1.0
        delta = u - self._mean
        self._mean += delta / self._weight
        self._m2 *= self.forgetting
        self._m2 += delta[:, :, None] * (u - self._mean)[:, None, :]


def _check_streamable(transfer: StyleTransfer, strength: np.ndarray) -> None:
    if transfer.space != "euler" or transfer.root == "tilt" or np.any(strength < 1):
        raise SettingsError("live streaming applies space='euler' maps at full strength with root "
                            "'keep' or 'full'; use transform() or `motionstyle transfer` for the others")


# ---------------------------------------------------------------------------- line protocol
def run_line_stream(stream: StyleStream | OnlineStyleStream, source: BinaryIO, sink: BinaryIO,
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


def serve_tcp(make_stream: Callable[[], StyleStream | OnlineStyleStream], host: str, port: int,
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
