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


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """Each joint's position in the rest pose (all rotations zero), shape (n_joints, 3)."""
    pos = np.zeros((skeleton.n_joints, 3))
    for j, p in enumerate(skeleton.parents):
        pos[j] = skeleton.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos
