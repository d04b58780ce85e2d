"""Where a clip goes and how it stands: the world up axis, the root's horizontal path and
speed, the body's height, from forward kinematics (:mod:`motionstyle.fk`) and the body groups.

Examples
--------
>>> import motionstyle as ms
>>> walk = ms.demo_walk()
>>> up_axis(walk).tolist(), round(body_height(walk.skeleton, up_axis(walk)), 1) > 0
([0.0, 1.0, 0.0], True)
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .fk import forward_kinematics, rest_positions
from .groups import BodyGroups
from .motion import Motion
from .skeleton import Skeleton

UP_AXIS_FRAMES = 4096
"""Frames a clip's up axis is found from when only its start is looked at (a clip in memory's
first chunk, whatever the source)."""


def up_axis(motion: Motion) -> np.ndarray:
    """The world up direction, a signed unit axis such as ``[0, 1, 0]``, found from the data:
    the mean direction from the feet (leg groups' lowest points) to the head (head group),
    snapped to the nearest axis. Falls back to +Y for a skeleton without legs or head.

    Examples
    --------
    >>> import motionstyle as ms
    >>> up_axis(ms.demo_walk()).tolist()  # the demo skeleton is Y-up
    [0.0, 1.0, 0.0]
    """
    groups = BodyGroups.from_skeleton(motion.skeleton).groups
    head, legs = list(groups["head"]), list(groups["lower-body"])
    if not head or not legs:
        return np.array([0.0, 1.0, 0.0])
    step = max(1, motion.n_frames // 256)  # an average direction: 256 frames across the clip suffice
    pose = forward_kinematics(motion if step == 1 else motion.with_channels(motion.channels[::step]))
    direction = (pose.positions[:, head].mean(axis=1) - pose.positions[:, legs].mean(axis=1)).mean(axis=0)
    axis = int(np.argmax(np.abs(direction)))
    up = np.zeros(3)
    up[axis] = np.sign(direction[axis]) or 1.0
    return up


class RootPath:
    """The root's horizontal path, taken in block by block: its length, start and end (file
    units), from the position channels of the root chain's last joint that has them (``Hips``
    under a static ``joint_Root``; :func:`root_position_columns`). ``up`` is a unit vector."""

    def __init__(self, skeleton: Skeleton, up: np.ndarray) -> None:
        self.columns = root_position_columns(skeleton)
        self.up = np.asarray(up, dtype=np.float64)
        self.length, self.n_frames = 0.0, 0
        self.start: np.ndarray | None = None
        self.end: np.ndarray | None = None

    def add(self, rows: np.ndarray) -> None:
        """The clip's next block of channel rows."""
        self.n_frames += rows.shape[0]
        if self.columns is None or not rows.shape[0]:
            return
        track = rows[:, self.columns]
        track = track - np.outer(track @ self.up, self.up)
        joined = track if self.end is None else np.vstack([self.end, track])
        self.length += float(np.linalg.norm(np.diff(joined, axis=0), axis=1).sum())
        self.start = track[0] if self.start is None else self.start
        self.end = track[-1:]


def root_speed(skeleton: Skeleton, chunks: Iterable[np.ndarray], frame_time: float,
               up: np.ndarray | None = None, per_body_height: bool = True) -> float | None:
    """The root's mean horizontal speed in body heights per second (the shared walks 0.14–1.4,
    their standing byes 0.01–0.12), or with ``per_body_height=False`` in file units per second,
    chunk by chunk (:class:`RootPath`); None if the root chain has no position channels or the
    clip has fewer than two frames. The body height is :func:`body_height` with the first
    chunk's poses, ``up`` found from the first chunk when omitted (one pass)."""
    if root_position_columns(skeleton) is None:
        return None
    path: RootPath | None = None
    extents = None
    for rows in chunks:
        if path is None:
            axis = np.abs(up if up is not None else up_axis(Motion(skeleton, rows, frame_time)))
            path = RootPath(skeleton, np.eye(3)[int(np.argmax(axis))])
            if per_body_height and len(rows):
                extents = posed_extents(forward_kinematics(Motion(skeleton, rows[::max(1, len(rows) // 256)],
                                                                  frame_time)).positions, path.up)
        path.add(rows)
    if path is None or path.n_frames < 2:
        return None
    speed = path.length / ((path.n_frames - 1) * frame_time)
    if not per_body_height:
        return speed
    extent = body_height(skeleton, path.up, extents)
    return speed / extent if extent > 0 else None


def root_position_columns(skeleton: Skeleton) -> np.ndarray | None:
    """The X, Y, Z channel columns of the root chain's last joint with position channels (what
    carries a clip along its path: ``Hips`` under a static ``joint_Root``), or None."""
    placed = [j for j in BodyGroups.from_skeleton(skeleton).groups["root"] if skeleton.position_xyz(j).size]
    return skeleton.position_xyz(placed[-1]) if placed else None


def root_path(motion: Motion, up: np.ndarray) -> tuple[float, np.ndarray] | None:
    """The root's horizontal path: its length and its end point less its start (file units),
    or None without root position channels."""
    path = RootPath(motion.skeleton, up)
    path.add(np.asarray(motion.channels))
    if path.start is None or path.end is None:
        return None
    return path.length, path.end[0] - path.start


def body_height(skeleton: Skeleton, up: np.ndarray, posed: np.ndarray | None = None) -> float:
    """The body's extent along ``up``, in file units: the length that thresholds on heights and
    speeds are expressed in. The rest pose's (joints and End Sites), or with ``posed`` (each
    posed frame's extent: :func:`posed_extents`) the larger of it and their median, as a rest
    pose may lie another way up than the clip stands (one built from a first pose; the
    Bandai-Namco rest is 100 cm tall, its actors 137)."""
    points = rest_positions(skeleton)
    ends = [points[j] + e for j, e in enumerate(skeleton.end_sites) if e is not None]
    rest = float(np.ptp(np.vstack([points, *ends]) @ (np.asarray(up, float) / np.linalg.norm(up))))
    return rest if posed is None or not len(posed) else max(rest, float(np.median(posed)))


def posed_extents(positions: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Each frame's extent along ``up`` of the joints' world ``positions`` (n_frames, n_joints, 3),
    file units: how tall the body stands as posed (for :func:`body_height`)."""
    return np.ptp(along(positions, np.asarray(up, dtype=np.float64) / np.linalg.norm(up)), axis=1)


def along(vectors: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Components of ``vectors`` (..., 3) along ``axis``, element by element (``@`` goes through
    BLAS, whose rounding depends on the block size: a live frame must give a whole clip's bits)."""
    return vectors[..., 0] * axis[0] + vectors[..., 1] * axis[1] + vectors[..., 2] * axis[2]
