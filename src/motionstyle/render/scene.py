"""Clips made ready to draw: world positions in a Y-up frame, bones, left/right sides, the
head, the ground level and the figure's height (what the cameras frame); and the look the
preview and the browser viewer share (colours, lens, framing, floor)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError
from ..feet import find_legs
from ..fk import forward_kinematics
from ..groups import BodyGroups
from ..motion import Motion
from ..root import up_axis

LEFT, RIGHT, CENTRE = 0, 1, 2
Colour = tuple[int, int, int]

# the look the preview and the viewer share
COLOURS: dict[int, Colour] = {LEFT: (52, 120, 246), RIGHT: (232, 65, 60), CENTRE: (70, 70, 78)}
BACKGROUND, GRID, TEXT = (247, 247, 244), (196, 196, 188), (30, 30, 30)
SHADOWS = ((236, 236, 231), (226, 226, 220), (196, 196, 190))
"""The pelvis' shadow, outside and inside, and a foot's on the floor (it fades as the foot rises)."""
FOCAL = 2.4
"""The cameras' lens: focal length over half the panel."""
FILL = 0.65
"""The tallest figure's height over the panel height."""
GRID_CELLS, NEAR = 6, 0.2
"""The floor grid's half-width in cells of half a figure height; the near plane, in camera distances."""
HEAD_RADIUS = 0.055
"""The head's radius over the figure's size (its largest extent, along any axis)."""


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
    names : tuple of str
        Point names: the joints, then End Sites named ``"<joint>_end"``.
    head : ndarray of shape (n_frames, 3), or None
        Centre of the head (a ball of radius ``head_radius``) per frame; None without a head group.
    head_radius : float
    head_joint : int
        The joint that turns the head (the head group's deepest), -1 without a head.
    feet : tuple of tuple of int
        Each leg's foot points (:func:`motionstyle.feet.find_legs`): the foot joint, the toes
        and the last toe's End Site.
    ground : float
        The floor's height: the feet's lowest points' 5th percentile over the clip.
    height : float
        The figure's vertical extent (head included), 95th percentile over the frames.
    """

    positions: np.ndarray
    bones: np.ndarray
    sides: np.ndarray
    root: np.ndarray
    fps: float
    names: tuple[str, ...]
    head: np.ndarray | None
    head_radius: float
    head_joint: int
    feet: tuple[tuple[int, ...], ...]
    ground: float
    height: float

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]


def blend(colour: Colour, other: Colour, t: float) -> Colour:
    """``colour`` moved a fraction ``t`` of the way to ``other``.

    Examples
    --------
    >>> blend((0, 0, 0), (255, 255, 255), 0.5)
    (128, 128, 128)
    """
    return tuple(int(round(c + (o - c) * t)) for c, o in zip(colour, other))  # type: ignore[return-value]


GRID_SHADES = tuple(blend(GRID, BACKGROUND, level / 5) for level in range(4))
"""The floor grid's colours, from near the figure to the grid's edge."""


def prepare_scenes(motions: list[Motion], up: str | None = None) -> list[ClipScene]:
    """FK and a common Y-up frame for each clip; ``up`` is ``"x"``, ``"y"``, ``"z"`` (or with a
    sign, ``"-z"``) or None (found from the first clip's data, :func:`motionstyle.root.up_axis`).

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
    >>> 160 < scenes[0].height < 200  # cm, head included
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


def figure_height(scenes: list[ClipScene]) -> float:
    """The tallest figure's height (file units, 1 if nothing stands up): every panel frames it
    alike, so the figures keep their relative sizes."""
    return max(scene.height for scene in scenes) or 1.0


def figure_shapes(scene: ClipScene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bones (pairs of points) and joints (points) to draw, and which of the scene's bones
    these are: those on a bone and not inside the head ball (the tip of a skull the ball draws)."""
    inside = np.zeros(len(scene.names), bool)
    if scene.head is not None:
        distance = np.median(np.linalg.norm(scene.positions - scene.head[:, None], axis=-1), axis=0)
        inside = distance <= scene.head_radius * (1 + 1e-6)
    shown = np.flatnonzero(~inside[scene.bones].all(axis=1))
    bones = scene.bones[shown]
    joints = np.unique(bones)
    return bones, joints[~inside[joints]], shown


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
    bones = np.array([(pose.parents[p], p) for p in range(len(pose.names)) if pose.parents[p] >= 0],
                     dtype=np.intp).reshape(-1, 2)
    # a "bone" whose length changes is a translation (a static dummy root to the moving
    # pelvis, say), not a limb: drawing it would sweep a line across the floor
    lengths = np.linalg.norm(positions[:, bones[:, 1]] - positions[:, bones[:, 0]], axis=-1)
    rigid = np.ptp(lengths, axis=0) <= 1e-3 * np.maximum(1.0, lengths.mean(axis=0))
    bones = bones[rigid]
    figure = positions[:, np.unique(bones)] if bones.size else positions  # not a dummy root left behind
    # the head's size follows the figure's largest extent (its height standing, lying or upside down)
    radius = HEAD_RADIUS * _percentile(np.ptp(figure, axis=1).max(axis=-1), 95)
    head, head_joint = _head(positions, pose.parents, pose.names, list(groups["head"]), radius)
    feet = []
    for leg in find_legs(skel):
        points = (leg.foot, *leg.toes)
        end = f"{pose.names[points[-1]]}_end"
        feet.append(points + ((pose.names.index(end),) if end in pose.names else ()))
    lowest, top = figure[..., 1].min(axis=1), figure[..., 1].max(axis=1)
    if head is not None:
        top = np.maximum(top, head[:, 1] + radius)
    pelvis = groups["root"][-1]
    return ClipScene(positions, bones, sides, positions[:, pelvis], motion.fps, pose.names, head, radius,
                     head_joint, tuple(feet), _percentile(lowest, 5), _percentile(top - lowest, 95))


def _percentile(values: np.ndarray, q: float) -> float:
    """``np.percentile`` of a clip's per-frame values, 0 for a clip without frames."""
    return float(np.percentile(values, q)) if values.size else 0.0


def _head(positions: np.ndarray, parents: np.ndarray, names: tuple[str, ...], head: list[int],
          radius: float) -> tuple[np.ndarray | None, int]:
    """Where the head ball sits, and the joint that turns it: the ball touches the head chain's
    top point along its last bone, inside that bone when it is long enough to be the skull (the
    top of the head), else above it (a ``Head`` joint at the chin)."""
    if not head:
        return None, -1
    depth = {j: 0 for j in head}
    for j in head:  # the deepest head joint: most ancestors in the chain
        p = int(parents[j])
        while p >= 0:
            depth[j] += 1
            p = int(parents[p])
    joint = max(head, key=lambda j: depth[j])
    top = joint
    if f"{names[joint]}_end" in names:  # an End Site of zero length (Bandai-Namco's) adds nothing
        end = names.index(f"{names[joint]}_end")
        top = end if np.abs(positions[:, end] - positions[:, joint]).max() > 0 else joint
    base = int(parents[top])
    if base < 0:
        return None, -1
    bone = positions[:, top] - positions[:, base]
    length = np.linalg.norm(bone, axis=-1, keepdims=True)
    direction = bone / np.maximum(length, 1e-300)
    inward = float(np.median(length)) >= radius
    return positions[:, top] + (-radius if inward else radius) * direction, joint
