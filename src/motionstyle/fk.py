"""Forward kinematics with BVH semantics: world positions of joints and End Sites.

Each joint's local rotation is its Euler channels read as the intrinsic sequence of the
channel order (SciPy's upper-case ``from_euler`` sequence; computed in closed form by
:func:`motionstyle.rotations.euler_to_quat`); its local translation is its position channels when it
has them (they replace the OFFSET, as MotionBuilder-style files that write positions on every
joint expect), else its OFFSET. World rotation and position follow parent first.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .groups import BodyGroups, rest_positions
from .motion import Motion
from .rotations import euler_to_quat, quat_apply, quat_multiply
from .skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Pose:
    """World positions of every joint and End Site over a clip.

    Attributes
    ----------
    positions : ndarray of shape (n_frames, n_points, 3)
        Joints first (file order), then End Sites, in file units.
    parents : ndarray of shape (n_points,)
        Parent point of each point (-1 for roots): the bones are (parent, point) pairs.
    names : tuple of str
        Joint names, End Sites named ``"<joint>_end"``.
    rotations : ndarray of shape (n_frames, n_joints, 4)
        Each joint's world rotation, a unit quaternion (x, y, z, w): the product of its own and
        its ancestors' local rotations, parent first. An End Site turns with its joint.
    """

    positions: np.ndarray
    parents: np.ndarray
    names: tuple[str, ...]
    rotations: np.ndarray


def forward_kinematics(motion: Motion) -> Pose:
    """World positions of ``motion``'s joints and End Sites for every frame.

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk()
    >>> pose = forward_kinematics(walk)
    >>> pose.positions.shape  # 120 frames, 21 joints + 5 End Sites
    (120, 26, 3)
    >>> pose.names[-1], pose.names[pose.parents[-1]]
    ('RightToeBase_end', 'RightToeBase')
    """
    skel = motion.skeleton
    n_frames, n_joints = motion.n_frames, skel.n_joints
    ends = [j for j in range(n_joints) if skel.end_sites[j] is not None]
    positions = np.zeros((n_frames, n_joints + len(ends), 3))
    turning = [j for j in range(n_joints) if skel.rotation_order(j)]
    local = np.zeros((n_frames, n_joints, 4))
    local[..., 3] = 1.0
    if turning:
        angles = motion.channels[:, skel.rotation_index[np.asarray(turning, dtype=np.intp)]]
        local[:, turning] = euler_to_quat(angles, tuple(skel.rotation_order(j) for j in turning))
    world = np.empty_like(local)
    for j in range(n_joints):
        translation = _translation(motion, j)
        parent = skel.parents[j]
        if parent < 0:
            world[:, j] = local[:, j]
            positions[:, j] = translation
        else:
            world[:, j] = quat_multiply(world[:, parent], local[:, j])
            positions[:, j] = positions[:, parent] + quat_apply(world[:, parent], translation)
    for k, j in enumerate(ends):
        positions[:, n_joints + k] = positions[:, j] + quat_apply(world[:, j], np.asarray(skel.end_sites[j]))
    parents = np.concatenate([skel.parents, np.array(ends, dtype=np.intp)])
    names = skel.names + tuple(f"{skel.names[j]}_end" for j in ends)
    return Pose(positions, parents, names, world)


def _translation(motion: Motion, j: int) -> np.ndarray:
    columns = motion.skeleton.position_xyz(j)
    return motion.channels[:, columns] if columns.size else np.tile(motion.skeleton.offsets[j], (motion.n_frames, 1))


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
               up: np.ndarray | None = None) -> float | None:
    """The root's mean horizontal speed in body heights per second (a walk: about 0.2–0.8; a
    standing gesture: below 0.05), chunk by chunk (:class:`RootPath`); None if the root chain
    has no position channels or the clip has fewer than two frames. The body height is the rest
    pose's extent along ``up`` (found from the first chunk when omitted: one pass)."""
    if root_position_columns(skeleton) is None:
        return None
    path: RootPath | None = None
    for rows in chunks:
        if path is None:
            axis = np.abs(up if up is not None else up_axis(Motion(skeleton, rows, frame_time)))
            path = RootPath(skeleton, np.eye(3)[int(np.argmax(axis))])
        path.add(rows)
    if path is None or path.n_frames < 2 or not (extent := body_height(skeleton, path.up)) > 0:
        return None
    return path.length / ((path.n_frames - 1) * frame_time) / float(extent)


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


def body_height(skeleton: Skeleton, up: np.ndarray) -> float:
    """The rest pose's extent along ``up`` (joints and End Sites), in file units: the length
    that thresholds on heights and speeds are expressed in."""
    points = rest_positions(skeleton)
    ends = [points[j] + e for j, e in enumerate(skeleton.end_sites) if e is not None]
    return float(np.ptp(np.vstack([points, *ends]) @ (np.asarray(up, float) / np.linalg.norm(up))))
