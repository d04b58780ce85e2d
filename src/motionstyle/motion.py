"""Motion: a skeleton plus every frame's channel values exactly as read (degrees, file units)."""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from .errors import MotionError, SkeletonError
from .rotations import euler_to_quat, slerp_euler
from .skeleton import Skeleton

MIN_FRAME_TIME = 1e-6
"""Shortest frame time a clip may have, in seconds (a million frames per second)."""
MAX_FRAME_TIME = 100.0
"""Longest frame time a clip may have, in seconds (0.01 frames per second)."""


def frame_time_problem(frame_time: float) -> str | None:
    """Why ``frame_time`` (seconds) cannot be a clip's, or ``None`` if it can: it must be a
    finite number from :data:`MIN_FRAME_TIME` to :data:`MAX_FRAME_TIME`; outside that range,
    times and rates overflow or round to zero (float32 key times, frame counts of durations).

    Examples
    --------
    >>> frame_time_problem(0.04) is None
    True
    >>> frame_time_problem(1e-300)
    'must be from 1e-06 to 100 seconds'
    """
    if not math.isfinite(frame_time) or frame_time <= 0:
        return "must be positive"
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        return f"must be from {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} seconds"
    return None


Joint = str | int | np.integer
"""A joint named as in the file (``"Hips"``) or by its index in file order."""
Joints = Joint | Sequence[Joint] | np.ndarray | None
"""One joint, several, or ``None`` for every joint with rotation channels."""


@dataclass(frozen=True, eq=False)
class Motion:
    """An animation clip.

    Parameters
    ----------
    skeleton : Skeleton
        The hierarchy the channels belong to.
    channels : ndarray of shape (n_frames, n_channels)
        Every frame's values in the file's channel order: degrees for rotations, file units
        for positions. Stored read-only as float64 in column-major order, so that each
        channel's frames are contiguous (what the transfer kernel and the writer stream over).
    frame_time : float
        Seconds per frame: the rate, whatever the number of frames.
    frame_time_text : str or None
        The ``Frame Time:`` value exactly as written in the source file, so that writing
        keeps it literally; ``None`` formats ``frame_time``. It is kept only while it reads
        back as ``frame_time``: a Motion made with another frame time (``dataclasses.replace``,
        a stepped slice, :meth:`resample`) drops it, so the file written plays at the new rate.
    newline : str
        Line ending used when writing (``"\\n"`` or ``"\\r\\n"``, as in the source file).

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk(seconds=2.0, fps=30)
    >>> walk
    Motion(60 frames at 30 fps, 21 joints, 66 channels)
    >>> walk.n_frames, round(walk.fps)
    (60, 30)
    >>> walk.rotations_deg().shape  # frames, joints with rotations, angles in channel order
    (60, 21, 3)
    >>> [len(block) for block in walk.chunks(25)]
    [25, 25, 10]
    >>> walk.channels.flags.writeable
    False

    A Motion is a sequence of frames: slices, resampling and joining give new Motions.

    >>> len(walk), walk[10:20], walk[-1]
    (60, Motion(10 frames at 30 fps, 21 joints, 66 channels), Motion(1 frame at 30 fps, 21 joints, 66 channels))
    >>> walk[::2], walk.resample(60)
    (Motion(30 frames at 15 fps, 21 joints, 66 channels), Motion(119 frames at 60 fps, 21 joints, 66 channels))
    >>> Motion.concat([walk, walk[:30]])
    Motion(90 frames at 30 fps, 21 joints, 66 channels)
    >>> walk.rotations("LeftArm").shape, walk.quaternions(["Hips", "LeftArm"]).shape
    ((60, 3), (60, 2, 4))
    """

    skeleton: Skeleton
    channels: np.ndarray
    frame_time: float
    frame_time_text: str | None = None
    newline: str = "\n"

    def __post_init__(self) -> None:
        arr = np.asarray(self.channels, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.skeleton.n_channels:
            raise MotionError(
                f"channels must have shape (n_frames, {self.skeleton.n_channels}), got {arr.shape}"
            )
        try:
            frame_time = float(self.frame_time)
        except (TypeError, ValueError):
            raise MotionError(f"frame time must be a number of seconds, got {self.frame_time!r}") from None
        problem = frame_time_problem(frame_time)
        if problem is not None:
            raise MotionError(f"frame time {problem}, got {self.frame_time}")
        object.__setattr__(self, "frame_time", frame_time)
        if self.frame_time_text is not None and _literal_value(self.frame_time_text) != frame_time:
            object.__setattr__(self, "frame_time_text", None)  # the literal would lie about the rate
        if arr.flags.writeable or not arr.flags.f_contiguous:
            arr = np.array(arr, order="F")
            arr.flags.writeable = False
        object.__setattr__(self, "channels", arr)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return self.channels.shape[0]

    @property
    def fps(self) -> float:
        """Frames per second."""
        return 1.0 / self.frame_time

    def __len__(self) -> int:
        return self.n_frames

    def __repr__(self) -> str:
        frames = f"{self.n_frames} frame{'' if self.n_frames == 1 else 's'}"
        return (f"Motion({frames} at {self.fps:.4g} fps, {self.skeleton.n_joints} joints, "
                f"{self.skeleton.n_channels} channels)")

    def __getitem__(self, key: int | slice) -> Motion:
        """Frames as a new Motion: ``motion[10:20]``, ``motion[-30:]``, ``motion[::2]``, ``motion[5]``.

        A slice keeps the frame time, times the absolute step (``motion[::2]`` plays at half
        the rate; a negative step plays the frames backwards); an integer gives a one-frame
        Motion. Out of range integers raise :class:`IndexError`; slices clip, as for lists.
        """
        if isinstance(key, slice):
            step = 1 if key.step is None else operator.index(key.step)
            if step == 0:
                raise ValueError("slice step cannot be zero")
            return replace(self, channels=self.channels[key], frame_time=self.frame_time * abs(step))
        try:
            index = operator.index(key)
        except TypeError:
            raise TypeError(f"Motion frames are indexed by integers or slices, not {type(key).__name__} "
                            "(joints: motion.rotations(name))") from None
        if not -self.n_frames <= index < self.n_frames:
            raise IndexError(f"frame {index} out of range for a motion of {self.n_frames} frames")
        index %= self.n_frames
        return replace(self, channels=self.channels[index : index + 1])

    @classmethod
    def concat(cls, motions: Iterable[Motion]) -> Motion:
        """The frames of ``motions`` one after another, as one Motion.

        Parameters
        ----------
        motions : iterable of Motion
            At least one; all with equal skeletons (see :class:`~motionstyle.skeleton.Skeleton`)
            and the same frame time. The first one's skeleton, frame time and line ending are kept.

        Raises
        ------
        MotionError
            If there is no motion, or the skeletons or frame times differ.
        """
        clips = list(motions)
        if not clips:
            raise MotionError("concat needs at least one motion")
        first = clips[0]
        for k, clip in enumerate(clips[1:], start=1):
            if clip.skeleton != first.skeleton:
                raise MotionError(f"concat: motion {k} has another skeleton than motion 0 "
                                  "(names, parents, offsets, channels or End Sites differ)")
            if clip.frame_time != first.frame_time:
                raise MotionError(f"concat: motion {k} has frame time {clip.frame_time!r} s, motion 0 "
                                  f"{first.frame_time!r} s (resample one of them first)")
        return replace(first, channels=np.concatenate([clip.channels for clip in clips]))

    # ------------------------------------------------------------------ joints
    def _joint_indices(self, joints: Joints) -> tuple[list[int], bool]:
        """Joint indices for ``joints`` (names and/or indices) and whether one joint was named."""
        skel = self.skeleton
        if joints is None:
            return [j for j in range(skel.n_joints) if skel.has_rotation(j)], False
        single = isinstance(joints, (str, int, np.integer))
        items = [joints] if single else list(joints)  # type: ignore[arg-type]
        out = []
        for item in items:
            if isinstance(item, str):
                out.append(skel.index(item))
            elif isinstance(item, (int, np.integer)) and not isinstance(item, bool):
                if not -skel.n_joints <= item < skel.n_joints:
                    raise SkeletonError(f"no joint {item}: the skeleton has {skel.n_joints} joints")
                out.append(int(item) % skel.n_joints)
            else:
                raise TypeError(f"a joint is a name or an index, not {type(item).__name__}")
        return out, single

    def _rotation_columns(self, joints: list[int]) -> np.ndarray:
        index = self.skeleton.rotation_index[np.asarray(joints, dtype=np.intp)].reshape(-1, 3)
        missing = [self.skeleton.names[j] for j, cols in zip(joints, index) if cols[0] < 0]
        if missing:
            raise MotionError(f"joint {missing[0]!r} has no rotation channels")
        return index

    def rotations_deg(self, joints: Joints = None) -> np.ndarray:
        """Euler angles of the given joints (names or indices; default: all with rotations) in
        their channel order.

        Returns
        -------
        ndarray of shape (n_frames, n_joints, 3)
            Degrees, as stored (not unwrapped), a new array; one joint also gives a joint axis.
        """
        indices, _ = self._joint_indices(joints)
        return self.channels[:, self._rotation_columns(indices)]

    def rotations(self, joints: Joints = None) -> np.ndarray:
        """Euler angles in degrees as stored, in each joint's channel order.

        Parameters
        ----------
        joints : str, int, or sequence of them, optional
            Joint names (``"Hips"``) and/or indices in file order; default: every joint with
            rotation channels.

        Returns
        -------
        ndarray of shape (n_frames, n_joints, 3), or (n_frames, 3) for one joint named alone
            A new array. The angles are in the joint's channel order: ``"ZXY"`` gives [z, x, y].

        Raises
        ------
        SkeletonError
            For an unknown name or an index out of range.
        MotionError
            For a joint without rotation channels.
        """
        indices, single = self._joint_indices(joints)
        angles = self.channels[:, self._rotation_columns(indices)]
        return angles[:, 0] if single else angles

    def quaternions(self, joints: Joints = None) -> np.ndarray:
        """Local rotations as unit quaternions, scalar last (x, y, z, w), as SciPy's ``from_quat``.

        Each joint's Euler channels are read as the intrinsic sequence of its channel order
        (see :mod:`motionstyle.skeleton`). ``joints`` as for :meth:`rotations`.

        Returns
        -------
        ndarray of shape (n_frames, n_joints, 4), or (n_frames, 4) for one joint named alone
        """
        indices, single = self._joint_indices(joints)
        angles = self.channels[:, self._rotation_columns(indices)]
        quats = euler_to_quat(angles, tuple(self.skeleton.rotation_order(j) for j in indices))
        return quats[:, 0] if single else quats

    # ------------------------------------------------------------------ timing
    def resample(self, fps: float) -> Motion:
        """The clip at another frame rate: frame time exactly ``1 / fps``, same duration at most.

        New frame ``i`` lies at ``i / fps`` seconds: the first frame is kept, and frames stop at
        the last original frame (no extrapolation). Rotations are interpolated by slerp (the
        shorter arc between the neighbouring frames' quaternions) and written as the Euler
        triple nearest the original angles (no 360° jumps, no 180° flips); position channels
        linearly. New frames that fall on an original frame copy it bit for bit, so
        ``motion.resample(motion.fps)`` is ``motion``'s channels again.

        Raises
        ------
        MotionError
            If ``fps`` is not a positive finite number.
        """
        try:
            rate = float(fps)
        except (TypeError, ValueError):
            raise MotionError(f"fps must be a number, got {fps!r}") from None
        if not (math.isfinite(rate) and rate > 0):
            raise MotionError(f"fps must be positive, got {fps!r}")
        frame_time, n = 1.0 / rate, self.n_frames
        if n == 0:
            return replace(self, frame_time=frame_time)
        last = (n - 1) * self.frame_time * rate  # the last original frame, in new frames
        n_new = int(math.floor(last + 1e-9 * max(1.0, last))) + 1
        index, fraction = frame_weights(np.arange(n_new) / (self.frame_time * rate), n)  # in original frames
        out = interpolate_rows(self.skeleton, self.channels, index, fraction)
        return replace(self, channels=out, frame_time=frame_time)

    def with_channels(self, channels: np.ndarray) -> Motion:
        """A new Motion with the same skeleton, timing and line ending and new channel values.

        ``channels`` may have any number of frames: the frame time is the rate, not the
        duration, so it stays right for a clip of another length (the BVH writer takes
        ``Frames:`` from the rows). For another rate use :meth:`resample`.
        """
        return replace(self, channels=channels)

    def chunks(self, n_frames: int = 4096) -> Iterator[np.ndarray]:
        """Consecutive read-only blocks of at most ``n_frames`` rows (views, no copy): a
        Motion is a :class:`ClipSource` like a file read in chunks."""
        for start in range(0, self.n_frames, n_frames):
            yield self.channels[start : start + n_frames]


class ClipSource(Protocol):
    """A clip that can be read, as often as needed, as consecutive blocks of channel rows.

    :class:`Motion` is one (in memory); :class:`~motionstyle.io.BvhSource` is a BVH file
    read chunk by chunk in bounded memory. Fitting and transforming take either.
    """

    @property
    def skeleton(self) -> Skeleton:
        """The hierarchy (channel layout) of every row."""
        ...

    @property
    def frame_time(self) -> float:
        """Seconds per frame."""
        ...

    def chunks(self) -> Iterator[np.ndarray]:
        """Blocks of shape (n_frames, n_channels), in order, from the first frame."""
        ...


def take_rows(blocks: Iterable[np.ndarray], n_frames: int, n_channels: int) -> np.ndarray:
    """The first ``n_frames`` rows of consecutive ``blocks`` (all of fewer), reading no block
    more than needed (the blocks' generator is closed), shape (at most n_frames, n_channels)."""
    rows: list[np.ndarray] = []
    taken = 0
    blocks = iter(blocks)
    try:
        for block in blocks:
            rows.append(np.asarray(block[: n_frames - taken]))
            taken += rows[-1].shape[0]
            if taken >= n_frames:
                break
    finally:
        close = getattr(blocks, "close", None)
        if close is not None:
            close()
    return np.concatenate(rows) if rows else np.zeros((0, n_channels))


def first_rows(clip: ClipSource, n_frames: int) -> np.ndarray:
    """The first ``n_frames`` channel rows of ``clip`` (all of a shorter one): a look at a clip's
    start (its up axis, a check of its first seconds), not a pass over it. A source that counts
    its passes for a progress bar (a file's :class:`~motionstyle.io.BvhSource`) reads them by
    its ``head``, which counts none."""
    head = getattr(clip, "head", None)
    if callable(head):
        return np.asarray(head(n_frames))
    return take_rows(clip.chunks(), n_frames, clip.skeleton.n_channels)


def _literal_value(text: object) -> float:
    """The number a ``Frame Time:`` literal reads as (NaN if it reads as none)."""
    if not isinstance(text, str):
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def frame_weights(positions: np.ndarray, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Where fractional frame ``positions`` (in ``[0, n_frames - 1]``) fall: the frame at or
    before each (intp) and the fraction of the way to the next, exactly 0 for a position within
    1e-9 (relative) of a frame, which :func:`interpolate_rows` then copies bit for bit."""
    pos = np.asarray(positions, dtype=np.float64)
    nearest = np.rint(pos)
    on_frame = np.abs(pos - nearest) <= 1e-9 * np.maximum(1.0, pos)
    pos = np.clip(np.where(on_frame, nearest, pos), 0.0, max(n_frames - 1, 0))
    index = np.floor(pos).astype(np.intp)
    return index, pos - index


def interpolate_rows(skeleton: Skeleton, rows: np.ndarray, index: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Channel rows between ``rows[index]`` and ``rows[index + 1]`` by ``fraction`` (from
    :func:`frame_weights`): rotations by slerp (the shorter arc between the two frames'
    quaternions), written as the Euler triple nearest the linear path of the angles (no 360°
    jumps, no 180° flips); position channels linearly; a fraction of 0 copies ``rows[index]``.
    Row by row, so any split of the rows into overlapping blocks gives the same bits."""
    i1 = np.minimum(index + 1, rows.shape[0] - 1)
    c0, c1 = rows[index], rows[i1]
    frac = np.asarray(fraction, dtype=np.float64)[:, None]
    out = c0 + frac * (c1 - c0)
    rotating = [j for j in range(skeleton.n_joints) if skeleton.has_rotation(j)]
    if rotating:
        cols = skeleton.rotation_index[rotating]
        orders = tuple(skeleton.rotation_order(j) for j in rotating)
        start, end = c0[:, cols], c1[:, cols]
        near = start + frac[:, :, None] * (np.remainder(end - start + 180.0, 360.0) - 180.0)
        out[:, cols] = slerp_euler(start, end, orders, frac, near)
    on_frame = frac[:, 0] == 0.0
    out[on_frame] = c0[on_frame]
    return out
