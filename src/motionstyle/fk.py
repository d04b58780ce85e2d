"""Forward kinematics with BVH semantics: world positions of joints and End Sites.

Each joint's local rotation is its Euler channels read as the intrinsic sequence of the
channel order (SciPy's upper-case ``from_euler`` sequence; computed in closed form as
:func:`motionstyle.rotations.euler_to_quat` does); its local translation is its position channels
when it has them (they replace the OFFSET, as MotionBuilder-style files that write positions on
every joint expect), else its OFFSET. World rotation and position follow parent first.
:class:`Chain` runs it on any path of joints, in the compiled core
:func:`motionstyle.kernels.chain_world`: :func:`forward_kinematics` on a whole clip, the foot
clean-up on its legs, the rig alignment on the bones between paired joints.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .groups import BodyGroups, rest_positions
from .motion import Motion
from .rotations import order_axes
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
    chain = Chain(skel, range(skel.n_joints), end_sites=True)
    _, world, positions = chain.world(motion.channels, libm=True)
    ends = chain.path_ends
    parents = np.concatenate([skel.parents, np.array(ends, dtype=np.intp)])
    names = skel.names + tuple(f"{skel.names[j]}_end" for j in ends)
    return Pose(positions, parents, names, np.ascontiguousarray(world[:, :skel.n_joints]))


class Chain:
    """Forward kinematics of a path of joints, parents before children: each joint's world
    rotation and position in the frame of the joint above the path (the world for a path from
    the root), for blocks of channel rows.

    Parameters
    ----------
    skeleton : Skeleton
    path : iterable of int
        The joints, each one's parent earlier in the path or outside it (then it starts a chain).
    end_sites : bool, default False
        Also the End Sites of the path's joints, as points after the joints (``path_ends``:
        their joints).
    """

    def __init__(self, skeleton: Skeleton, path: Iterable[int], end_sites: bool = False) -> None:
        self.skeleton, self.path = skeleton, [int(j) for j in path]
        self.slot = {j: k for k, j in enumerate(self.path)}
        self.path_ends = [j for j in self.path if skeleton.end_sites[j] is not None] if end_sites else []
        none = np.full(3, -1, dtype=np.int64)
        joints, ends = self.path, self.path_ends
        self.rotation_columns = np.array([skeleton.rotation_index[j] if skeleton.has_rotation(j) else none
                                          for j in joints] + [none] * len(ends), dtype=np.int64).reshape(-1, 3)
        self.axes = order_axes(tuple(skeleton.rotation_order(j) or "XYZ" for j in joints) + ("XYZ",) * len(ends))
        self.translation_columns = np.array([skeleton.position_xyz(j) if skeleton.position_xyz(j).size else none
                                             for j in joints] + [none] * len(ends), dtype=np.int64).reshape(-1, 3)
        self.offsets = np.ascontiguousarray(np.array([skeleton.offsets[j] for j in joints]
                                                     + [skeleton.end_sites[j] for j in ends], dtype=np.float64)
                                            .reshape(-1, 3))
        self.parents = np.array([self.slot.get(int(skeleton.parents[j]), -1) for j in joints]
                                + [self.slot[j] for j in ends], dtype=np.int64)

    @classmethod
    def to(cls, skeleton: Skeleton, joints: Iterable[int]) -> Chain:
        """The paths from the root to ``joints``, in file order (parents first)."""
        needed: set[int] = set()
        for j in joints:
            while j >= 0 and j not in needed:
                needed.add(j)
                j = int(skeleton.parents[j])
        return cls(skeleton, sorted(needed))

    def world(self, rows: np.ndarray, libm: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local and world quaternions (n, P, 4) and world positions (n, P, 3) of the path's
        points for channel rows (n, n_channels); the local rotations with the polynomial sines
        of the kernels, or with ``libm`` libm's (those of
        :func:`motionstyle.rotations.euler_to_quat`)."""
        from .kernels import chain_world  # compiled on first use

        return chain_world(rows, self.rotation_columns, self.axes, self.translation_columns, self.offsets,
                           self.parents, libm)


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
