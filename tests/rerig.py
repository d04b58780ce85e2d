"""The same world motion on another rig, for tests and measurements of the rig alignment.

:func:`rerig` turns parts of the rest pose (T-pose arms to an A-pose, a spine lean, legs
spread), renames joints and changes rotation orders; :func:`insert_joint` splits a bone with
a joint that twists about it. Both rewrite the channels so that forward kinematics draws the
same world motion: with G_j the constant rotation from the old rig's rest frame of joint j
to the new one's, offsets become ``G_parent · offset``, End Sites ``G_j · end``, position
channels ``G_parent · t`` and local rotations ``G_parent · L · G_j⁻¹``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

import motionstyle as ms


def _euler(rotations: Rotation, order: str) -> np.ndarray:
    with warnings.catch_warnings():  # exact gimbal lock: SciPy warns, the triple is still right
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        return rotations.as_euler(order, degrees=True)


def rerig(motion: ms.Motion, bend: Mapping[str, Sequence[float]] | None = None,
          rename: Mapping[str, str] | Callable[[str], str] | None = None,
          orders: str | Mapping[str, str] | None = None) -> ms.Motion:
    """``motion`` on another rig with the same world motion.

    Parameters
    ----------
    bend : joint name to rotation vector (degrees)
        Turns the rest pose of the joint's subtree about the joint (nested bends compose).
        Choose axes across the bones below (say, about the forward axis for arms along X),
        since a twist about a bone cannot be seen in the offsets the alignment reads.
    rename : mapping or function, old name to new name
    orders : a rotation order for every joint, or joint name to order
    """
    skel = motion.skeleton
    n = skel.n_joints
    bends = {skel.index(name): Rotation.from_rotvec(v, degrees=True) for name, v in (bend or {}).items()}
    g = []
    for j, p in enumerate(skel.parents):
        above = g[p] if p >= 0 else Rotation.identity()
        g.append(bends[j] * above if j in bends else above)

    def parent_g(j: int) -> Rotation:
        return g[skel.parents[j]] if skel.parents[j] >= 0 else Rotation.identity()

    new_order = [skel.rotation_order(j) and (orders if isinstance(orders, str) else (orders or {}).get(
        skel.names[j], skel.rotation_order(j))) for j in range(n)]
    channels = tuple(
        tuple(c for c in skel.channels[j] if c.lower().endswith("position"))
        + tuple(f"{axis}rotation" for axis in new_order[j])
        for j in range(n)
    )
    names = tuple(
        (rename(name) if callable(rename) else (rename or {}).get(name, name)) for name in skel.names
    )
    offsets = np.array([parent_g(j).apply(np.array(skel.offsets[j])) for j in range(n)])
    ends = tuple(None if e is None else g[j].apply(e) for j, e in enumerate(skel.end_sites))
    new = ms.Skeleton(names, skel.parents, offsets, channels, ends)
    rows = np.zeros((motion.n_frames, new.n_channels))
    for j in range(n):
        if skel.has_rotation(j):
            angles = motion.channels[:, skel.rotation_index[j]]
            local = Rotation.from_euler(skel.rotation_order(j), angles, degrees=True)
            rows[:, new.rotation_index[j]] = _euler(parent_g(j) * local * g[j].inv(), new_order[j])
        elif not np.allclose((parent_g(j) * g[j].inv()).magnitude(), 0.0):
            raise ValueError(f"{skel.names[j]} has no rotation channels to hold its bend")
        if len(skel.position_axes(j)) == 3:
            rows[:, new.position_xyz(j)] = parent_g(j).apply(np.array(motion.channels[:, skel.position_xyz(j)]))
    return ms.Motion(new, rows, motion.frame_time)


def insert_joint(motion: ms.Motion, joint: str, name: str, twist_deg: np.ndarray | float,
                 fraction: float = 0.5) -> ms.Motion:
    """``motion`` with a joint ``name`` inserted above ``joint``, at ``fraction`` of its bone,
    turning by ``twist_deg`` (one angle per frame, or one for all) about the bone; ``joint``
    turns back by as much, so the world motion is the same (CMU's ``LHipJoint`` with its
    constant roll, a third spine joint)."""
    skel = motion.skeleton
    j = skel.index(joint)
    axis = skel.offsets[j] / np.linalg.norm(skel.offsets[j])
    twist_deg = np.broadcast_to(np.asarray(twist_deg, dtype=np.float64), (motion.n_frames,))
    twist = Rotation.from_rotvec(np.outer(twist_deg, axis), degrees=True)
    order = skel.rotation_order(j)
    at = j  # the new joint takes j's place in file order, j moves one down
    parents = [p + (p >= at) for p in skel.parents]
    parents.insert(at, skel.parents[j])
    parents[at + 1] = at
    offsets = list(skel.offsets)
    offsets[j] = (1.0 - fraction) * skel.offsets[j]
    offsets.insert(at, fraction * skel.offsets[j])
    rotation = tuple(f"{a}rotation" for a in order)
    channels = list(skel.channels)
    channels.insert(at, rotation)
    ends = list(skel.end_sites)
    ends.insert(at, None)
    new = ms.Skeleton(skel.names[:at] + (name,) + skel.names[at:], np.array(parents), np.array(offsets),
                      tuple(channels), tuple(ends))
    columns = skel.channel_starts[j]
    rows = np.concatenate([motion.channels[:, :columns], np.zeros((motion.n_frames, 3)),
                           motion.channels[:, columns:]], axis=1)
    rows[:, new.rotation_index[at]] = _euler(twist, order)
    local = Rotation.from_euler(order, motion.channels[:, skel.rotation_index[j]], degrees=True)
    rows[:, new.rotation_index[at + 1]] = _euler(twist.inv() * local, order)
    return ms.Motion(new, rows, motion.frame_time)


def world_rotations(motion: ms.Motion) -> np.ndarray:
    """Each joint's world rotation per frame as quaternions (x, y, z, w), w ≥ 0: (n_frames, n_joints, 4)."""
    skel = motion.skeleton
    world: list[Rotation] = []
    for j, p in enumerate(skel.parents):
        order = skel.rotation_order(j)
        local = (Rotation.from_euler(order, motion.channels[:, skel.rotation_index[j]], degrees=True) if order
                 else Rotation.identity(motion.n_frames))
        world.append(world[p] * local if p >= 0 else local)
    quats = np.stack([w.as_quat() for w in world], axis=1)
    return np.where(quats[..., 3:] < 0, -quats, quats)


def with_frames(motion: ms.Motion, frames: Sequence[Rotation], rename: Mapping[str, str] | None = None,
                orders: str | None = None) -> ms.Motion:
    """``motion`` on a rig whose joint ``j`` has its rest frame turned by ``frames[j]`` (the G_j of
    the module docstring), the same world motion; ``rename`` and ``orders`` as :func:`rerig`."""
    skel = motion.skeleton
    n = skel.n_joints

    def parent_g(j: int) -> Rotation:
        return frames[skel.parents[j]] if skel.parents[j] >= 0 else Rotation.identity()

    new_order = [skel.rotation_order(j) and (orders or skel.rotation_order(j)) for j in range(n)]
    channels = tuple(tuple(c for c in skel.channels[j] if c.lower().endswith("position"))
                     + tuple(f"{axis}rotation" for axis in new_order[j]) for j in range(n))
    names = tuple((rename or {}).get(name, name) for name in skel.names)
    offsets = np.array([parent_g(j).apply(np.array(skel.offsets[j])) for j in range(n)])
    ends = tuple(None if e is None else frames[j].apply(e) for j, e in enumerate(skel.end_sites))
    new = ms.Skeleton(names, skel.parents, offsets, channels, ends)
    rows = np.zeros((motion.n_frames, new.n_channels))
    for j in range(n):
        angles = motion.channels[:, skel.rotation_index[j]]
        local = Rotation.from_euler(skel.rotation_order(j), angles, degrees=True)
        rows[:, new.rotation_index[j]] = _euler(parent_g(j) * local * frames[j].inv(), new_order[j])
        if len(skel.position_axes(j)) == 3:
            rows[:, new.position_xyz(j)] = parent_g(j).apply(np.array(motion.channels[:, skel.position_xyz(j)]))
    return ms.Motion(new, rows, motion.frame_time)


def posed_rest(motion: ms.Motion, frame: int = 0, bend: Mapping[str, Sequence[float]] | None = None) -> list[Rotation]:
    """Frames for :func:`with_frames` that make ``motion``'s pose at ``frame`` the rest pose
    with world-aligned joint frames (a standing body, arms hanging), each joint's subtree then
    turned by ``bend`` (joint name to world rotation vector, degrees; an A- or T-pose)."""
    skel = motion.skeleton
    world = world_rotations(motion[frame:frame + 1])[0]
    frames = [Rotation.from_quat(q) for q in world]
    for name, v in (bend or {}).items():
        turn = Rotation.from_rotvec(v, degrees=True)
        for j in skel.subtree(skel.index(name)):
            frames[j] = turn * frames[j]
    root = frames[0].inv()  # the rest faces as the root does at rest, not as the take does
    return [root * f for f in frames]


def arm_bend(motion: ms.Motion, frames: Sequence[Rotation], arm: str, down_deg: float) -> tuple[float, float, float]:
    """The world rotation vector (degrees) that turns ``arm``'s rest direction (on the rig of
    ``frames``) to ``down_deg`` below the horizontal, out to its side."""
    skel = motion.skeleton
    j = skel.index(arm)
    child = skel.children[j][0]
    bone = frames[j].apply(np.array(skel.offsets[child]))
    bone /= np.linalg.norm(bone)
    up = np.array([0.0, 1.0, 0.0])
    side = bone - (bone @ up) * up
    side /= np.linalg.norm(side)
    target = np.cos(np.radians(down_deg)) * side - np.sin(np.radians(down_deg)) * up
    axis = np.cross(bone, target)
    angle = np.degrees(np.arccos(np.clip(bone @ target, -1.0, 1.0)))
    return tuple(axis / np.linalg.norm(axis) * angle)


def without_positions(motion: ms.Motion) -> ms.Motion:
    """Position channels only on the root: every other joint's OFFSET becomes the (constant)
    translation its position channels held."""
    skel = motion.skeleton
    offsets = np.array(skel.offsets)
    keep = []
    for j in range(skel.n_joints):
        columns = skel.position_xyz(j)
        if j > 0 and columns.size:
            values = motion.channels[:, columns]
            assert np.ptp(values, axis=0).max() < 1e-6, skel.names[j]
            offsets[j] = values.mean(axis=0)
        keep.append(j == 0 or not columns.size)
    channels = tuple(chans if keep[j] else tuple(c for c in chans if c.lower().endswith("rotation"))
                     for j, chans in enumerate(skel.channels))
    new = ms.Skeleton(skel.names, skel.parents, offsets, channels, skel.end_sites)
    rows = np.zeros((motion.n_frames, new.n_channels))
    for j in range(skel.n_joints):
        rows[:, new.rotation_index[j]] = motion.channels[:, skel.rotation_index[j]]
        if keep[j] and skel.position_xyz(j).size:
            rows[:, new.position_xyz(j)] = motion.channels[:, skel.position_xyz(j)]
    return ms.Motion(new, rows, motion.frame_time)


def positions_apart(motion: ms.Motion, scale: float = 0.6, turn: Sequence[float] = (30.0, 30.0, 0.0)) -> ms.Motion:
    """Every OFFSET of a joint with position channels scaled by ``scale`` and turned by ``turn``
    (a rotation vector, degrees): the position channels, which replace the OFFSETs, still hold
    the bones (the same world motion), the OFFSETs no longer do."""
    skel = motion.skeleton
    rotation = Rotation.from_rotvec(turn, degrees=True)
    offsets = np.array([rotation.apply(np.array(o)) * scale if len(skel.position_axes(j)) == 3 else o
                        for j, o in enumerate(skel.offsets)])
    new = ms.Skeleton(skel.names, skel.parents, offsets, skel.channels, skel.end_sites)
    return ms.Motion(new, np.array(motion.channels), motion.frame_time)


def without_joints(motion: ms.Motion, names: Sequence[str]) -> ms.Motion:
    """``motion`` without the leaf joints ``names`` (no toes): each becomes its parent's End Site."""
    skel = motion.skeleton
    drop = {skel.index(n) for n in names}
    assert all(not skel.children[j] for j in drop), "only leaves"
    keep = [j for j in range(skel.n_joints) if j not in drop]
    renumber = {j: k for k, j in enumerate(keep)}
    ends = list(skel.end_sites)
    for j in drop:
        ends[skel.parents[j]] = np.array(skel.offsets[j])
    new = ms.Skeleton(tuple(skel.names[j] for j in keep),
                      np.array([renumber[skel.parents[j]] if skel.parents[j] >= 0 else -1 for j in keep]),
                      skel.offsets[keep], tuple(skel.channels[j] for j in keep), tuple(ends[j] for j in keep))
    columns = np.concatenate([np.arange(skel.channel_starts[j], skel.channel_starts[j] + len(skel.channels[j]))
                              for j in keep])
    return ms.Motion(new, np.array(motion.channels[:, columns]), motion.frame_time)


def with_leaf(motion: ms.Motion, parent: str, name: str, offset: Sequence[float]) -> ms.Motion:
    """``motion`` with a still joint ``name`` (a finger) added under ``parent``, after its subtree."""
    skel = motion.skeleton
    p = skel.index(parent)
    at = max(skel.subtree(p)) + 1
    parents = [q + (q >= at) for q in skel.parents]
    parents.insert(at, p)
    offsets = list(skel.offsets)
    offsets.insert(at, np.asarray(offset, dtype=np.float64))
    channels = list(skel.channels)
    channels.insert(at, ("Zrotation", "Xrotation", "Yrotation"))
    ends = list(skel.end_sites)
    ends.insert(at, np.asarray(offset, dtype=np.float64) * 0.5)
    new = ms.Skeleton(skel.names[:at] + (name,) + skel.names[at:], np.array(parents), np.array(offsets),
                      tuple(channels), tuple(ends))
    start = skel.channel_starts[at] if at < skel.n_joints else skel.n_channels
    rows = np.concatenate([motion.channels[:, :start], np.zeros((motion.n_frames, 3)), motion.channels[:, start:]],
                          axis=1)
    return ms.Motion(new, rows, motion.frame_time)


def without_root(motion: ms.Motion) -> ms.Motion:
    """``motion`` without its ROOT joint, which must stay at the origin unturned
    (Bandai-Namco's ``joint_Root``): the joints below it become the roots."""
    skel = motion.skeleton
    assert not np.abs(motion.channels[:, :skel.channel_starts[1]]).any() and not np.abs(skel.offsets[0]).any()
    new = ms.Skeleton(skel.names[1:], np.array([p - 1 if p > 0 else -1 for p in skel.parents[1:]]),
                      skel.offsets[1:], skel.channels[1:], skel.end_sites[1:])
    return ms.Motion(new, np.array(motion.channels[:, skel.channel_starts[1]:]), motion.frame_time)


# Bandai-Namco joints as a CMU-style rig and an Aalto-style rig name them
CMU_STYLE = {"Spine": "LowerBack", "Chest": "Spine1", "Shoulder_L": "LeftShoulder", "UpperArm_L": "LeftArm",
             "LowerArm_L": "LeftForeArm", "Hand_L": "LeftHand", "UpperLeg_L": "LeftUpLeg", "LowerLeg_L": "LeftLeg",
             "Foot_L": "LeftFoot", "Toes_L": "LeftToeBase"}
AALTO_STYLE = {"Spine": "Ab", "Shoulder_L": "LeftCollar", "UpperArm_L": "LeftShoulder", "LowerArm_L": "LeftElbow",
               "Hand_L": "LeftWrist", "UpperLeg_L": "LeftHip", "LowerLeg_L": "LeftKnee", "Foot_L": "LeftAnkle"}
for _names in (CMU_STYLE, AALTO_STYLE):
    _names.update({k.replace("_L", "_R"): v.replace("Left", "Right") for k, v in list(_names.items()) if "_L" in k})


def cmu_style(motion: ms.Motion, posed: ms.Motion | None = None) -> ms.Motion:
    """A Bandai-Namco clip on a CMU-style rig: Hips the root, world-aligned frames in a T-pose
    (from the first pose of ``posed``, default ``motion``: give clips one rig with one clip),
    rotations only below the root (ZYX), ``LHipJoint``/``RHipJoint`` with a constant 10° roll
    between the pelvis and the thighs, three spine joints, ``Neck1``, fingers, 120 fps."""
    bare, pose = without_root(motion), without_root(posed or motion)
    frames = posed_rest(pose)
    bend = {arm: arm_bend(pose, frames, arm, 0.0) for arm in ("UpperArm_L", "UpperArm_R")}
    clip = without_positions(with_frames(bare, posed_rest(pose, bend=bend), rename=CMU_STYLE, orders="ZYX"))
    steps = np.linspace(0.0, 6.0, clip.n_frames)
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        clip = insert_joint(clip, f"{side}UpLeg", f"{side[0]}HipJoint", sign * 10.0, fraction=0.0)
    clip = insert_joint(clip, "Spine1", "Spine", 4.0 * np.sin(steps), fraction=0.4)
    clip = insert_joint(clip, "Head", "Neck1", 3.0 * np.cos(steps), fraction=0.5)
    for side in ("Left", "Right"):
        out = clip.skeleton.offsets[clip.skeleton.index(f"{side}Hand")] * 0.15
        clip = with_leaf(clip, f"{side}Hand", f"{side}HandIndex1", out)
        clip = with_leaf(clip, f"{side}Hand", f"{side[0]}Thumb", out * 0.5 + np.array([0.0, 0.0, 1.5]))
    return clip.resample(120)


def aalto_style(motion: ms.Motion, posed: ms.Motion | None = None) -> ms.Motion:
    """A Bandai-Namco clip on an Aalto-style rig: Hips the root, world-aligned frames in an A-pose
    (arms 45° down; from the first pose of ``posed`` as in :func:`cmu_style`), rotations only
    below the root (ZXY), collars, no toes, 100 fps."""
    bare, pose = without_root(motion), without_root(posed or motion)
    frames = posed_rest(pose)
    bend = {arm: arm_bend(pose, frames, arm, 45.0) for arm in ("UpperArm_L", "UpperArm_R")}
    clip = without_positions(with_frames(bare, posed_rest(pose, bend=bend), rename=AALTO_STYLE, orders="ZXY"))
    return without_joints(clip, ["Toes_L", "Toes_R"]).resample(100)
