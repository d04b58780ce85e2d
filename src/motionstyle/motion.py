"""Motion: a skeleton plus every frame's channel values exactly as read (degrees, file units)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from .errors import MotionError
from .skeleton import Skeleton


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
        Seconds per frame.
    frame_time_text : str or None
        The ``Frame Time:`` value exactly as written in the source file, so that writing
        keeps it literally; ``None`` formats ``frame_time``.
    newline : str
        Line ending used when writing (``"\\n"`` or ``"\\r\\n"``, as in the source file).

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk(seconds=2.0, fps=30)
    >>> walk.n_frames, round(walk.fps)
    (60, 30)
    >>> walk.rotations_deg().shape  # frames, joints with rotations, angles in channel order
    (60, 21, 3)
    >>> [len(block) for block in walk.chunks(25)]
    [25, 25, 10]
    >>> walk.channels.flags.writeable
    False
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
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise MotionError(f"frame time must be positive, got {self.frame_time}")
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

    def rotations_deg(self, joints: np.ndarray | list[int] | None = None) -> np.ndarray:
        """Euler angles of the given joints (default: all with rotations) in their channel order.

        Returns
        -------
        ndarray of shape (n_frames, n_joints, 3)
            Degrees, as stored (not unwrapped), a new array.
        """
        if joints is None:
            joints = [j for j in range(self.skeleton.n_joints) if self.skeleton.has_rotation(j)]
        index = self.skeleton.rotation_index[np.asarray(joints, dtype=np.intp)]
        if np.any(index < 0):
            raise MotionError("a requested joint has no rotation channels")
        return self.channels[:, index]

    def with_channels(self, channels: np.ndarray) -> Motion:
        """A new Motion with the same skeleton and timing and new channel values."""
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

    def chunks(self) -> Iterator[np.ndarray]:
        """Blocks of shape (n_frames, n_channels), in order, from the first frame."""
        ...
