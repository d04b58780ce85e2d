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


def insert_joint(motion: ms.Motion, joint: str, name: str, twist_deg: np.ndarray, fraction: float = 0.5) -> ms.Motion:
    """``motion`` with a joint ``name`` inserted above ``joint``, at ``fraction`` of its bone,
    turning by ``twist_deg`` (one angle per frame) about the bone; ``joint`` turns back by as
    much, so the world motion is the same (CMU's ``LHipJoint``, a third spine joint)."""
    skel = motion.skeleton
    j = skel.index(joint)
    axis = skel.offsets[j] / np.linalg.norm(skel.offsets[j])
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
