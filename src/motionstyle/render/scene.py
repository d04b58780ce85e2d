"""Clips made ready to draw: world positions in a Y-up frame, bones, left/right colours."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError
from ..fk import forward_kinematics, up_axis
from ..groups import BodyGroups
from ..motion import Motion

LEFT, RIGHT, CENTRE = 0, 1, 2


@dataclass(frozen=True, eq=False)
class ClipScene:
    """One clip ready to draw.

    Attributes
    ----------
    positions : ndarray of shape (n_frames, n_points, 3)
        Joint and End Site positions, rotated so that +Y is up (file units).
    bones : ndarray of shape (n_bones, 2)
        Point index pairs (parent, child).
    sides : ndarray of shape (n_points,)
        ``LEFT``, ``RIGHT`` or ``CENTRE`` per point, for colouring.
    root : ndarray of shape (n_frames, 3)
        The root chain's last joint (the pelvis) per frame, for the camera to follow.
    fps : float
    """

    positions: np.ndarray
    bones: np.ndarray
    sides: np.ndarray
    root: np.ndarray
    fps: float

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]


def prepare_scenes(motions: list[Motion], up: str | None = None) -> list[ClipScene]:
    """FK and a common Y-up frame for each clip; ``up`` is ``"x"``, ``"y"``, ``"z"`` or None
    (found from the first clip's data).

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> scenes = prepare_scenes([neutral, proud])
    >>> [scene.n_frames for scene in scenes], scenes[0].positions.shape, scenes[0].bones.shape
    ([120, 150], (120, 26, 3), (25, 2))
    >>> hand = neutral.skeleton.index("LeftHand")
    >>> int(scenes[0].sides[hand]) == LEFT
    True
    >>> prepare_scenes([neutral], up="w")
    Traceback (most recent call last):
        ...
    motionstyle.errors.SettingsError: up axis must be x, y or z, got 'w'
    """
    if up is None:
        up_vector = up_axis(motions[0])
    else:
        axes = {"x": 0, "y": 1, "z": 2}
        if up.lower().lstrip("+-") not in axes:
            raise SettingsError(f"up axis must be x, y or z, got {up!r}")
        up_vector = np.zeros(3)
        up_vector[axes[up.lower().lstrip("+-")]] = -1.0 if up.startswith("-") else 1.0
    to_y_up = _rotation_to_y_up(up_vector)
    return [_scene(m, to_y_up) for m in motions]


def _rotation_to_y_up(up: np.ndarray) -> np.ndarray:
    """A proper rotation (permutation with signs) taking ``up`` to +Y."""
    axis = int(np.argmax(np.abs(up)))
    sign = np.sign(up[axis])
    if axis == 1:
        return np.diag([1.0, sign, sign])
    if axis == 2:  # Z-up: (x, y, z) -> (x, z, -y)
        return np.array([[1.0, 0, 0], [0, 0, sign], [0, -sign, 0]])
    return np.array([[0, sign, 0], [-sign, 0, 0], [0, 0, 1.0]])  # X-up


def _scene(motion: Motion, to_y_up: np.ndarray) -> ClipScene:
    pose = forward_kinematics(motion)
    positions = pose.positions @ to_y_up.T
    skel = motion.skeleton
    groups = BodyGroups.from_skeleton(skel).groups
    sides = np.full(len(pose.names), CENTRE)
    for group, side in (("left-arm", LEFT), ("left-leg", LEFT), ("right-arm", RIGHT), ("right-leg", RIGHT)):
        sides[list(groups[group])] = side
    for point in range(skel.n_joints, len(pose.names)):
        sides[point] = sides[pose.parents[point]]
    bones = np.array([(pose.parents[p], p) for p in range(len(pose.names)) if pose.parents[p] >= 0], dtype=np.intp)
    # a "bone" whose length changes is a translation (a static dummy root to the moving
    # pelvis, say), not a limb: drawing it would sweep a line across the floor
    lengths = np.linalg.norm(positions[:, bones[:, 1]] - positions[:, bones[:, 0]], axis=-1)
    rigid = np.ptp(lengths, axis=0) <= 1e-3 * np.maximum(1.0, lengths.mean(axis=0))
    pelvis = groups["root"][-1]
    return ClipScene(positions, bones[rigid].reshape(-1, 2), sides, positions[:, pelvis], motion.fps)
