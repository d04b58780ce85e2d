"""Forward kinematics: one core (:class:`motionstyle.fk.Chain`) for clips, the clean-up and the rig."""

from __future__ import annotations

import numpy as np

import motionstyle as ms
from motionstyle.fk import Chain, forward_kinematics
from motionstyle.rotations import euler_to_quat, quat_apply, quat_multiply


def numpy_pose(motion: ms.Motion) -> tuple[np.ndarray, np.ndarray]:
    """Positions (joints, then End Sites) and world rotations composed joint by joint in NumPy."""
    skel, n = motion.skeleton, motion.n_frames
    ends = [j for j in range(skel.n_joints) if skel.end_sites[j] is not None]
    positions, world = np.zeros((n, skel.n_joints + len(ends), 3)), np.zeros((n, skel.n_joints, 4))
    for j in range(skel.n_joints):
        local = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        if skel.has_rotation(j):
            local = euler_to_quat(motion.channels[:, skel.rotation_index[j]], (skel.rotation_order(j),))
        columns = skel.position_xyz(j)
        translation = motion.channels[:, columns] if columns.size else np.tile(skel.offsets[j], (n, 1))
        parent = skel.parents[j]
        if parent < 0:
            world[:, j], positions[:, j] = local, translation
        else:
            world[:, j] = quat_multiply(world[:, parent], local)
            positions[:, j] = positions[:, parent] + quat_apply(world[:, parent], translation)
    for k, j in enumerate(ends):
        positions[:, skel.n_joints + k] = positions[:, j] + quat_apply(world[:, j], np.asarray(skel.end_sites[j]))
    return positions, world


def test_forward_kinematics_gives_the_bits_of_the_numpy_composition(neutral_walk):
    for motion in (neutral_walk, neutral_walk[:1], ms.demo_walk()):
        positions, world = numpy_pose(motion)
        pose = forward_kinematics(motion)
        assert np.array_equal(pose.positions.view(np.int64), positions.view(np.int64))
        assert np.array_equal(pose.rotations.view(np.int64), world.view(np.int64))


def test_a_path_starts_in_the_frame_of_the_joint_above_it(neutral_walk):
    skel = neutral_walk.skeleton
    leg = skel.index("RightUpLeg") if "RightUpLeg" in skel.names else skel.children[0][-1]
    path = [leg]
    while skel.children[path[-1]]:
        path.append(skel.children[path[-1]][0])
    _, world, position = Chain(skel, path).world(neutral_walk.channels, libm=True)
    pose = forward_kinematics(neutral_walk)
    above = skel.parents[leg]
    to_above = pose.rotations[:, above] * [-1.0, -1.0, -1.0, 1.0]
    expected = quat_apply(to_above[:, None], pose.positions[:, path] - pose.positions[:, above, None])
    np.testing.assert_allclose(position, expected, atol=1e-9 * np.ptp(pose.positions))
    np.testing.assert_allclose(np.abs(np.sum(world * quat_multiply(to_above[:, None], pose.rotations[:, path]), -1)),
                               1.0, atol=1e-12)


def test_kinematics_of_a_block_run_on_all_cores_give_the_bits_of_short_blocks(neutral_walk):
    from motionstyle.kernels import PARALLEL_FRAMES

    rows = np.tile(np.asarray(neutral_walk.channels), (2 * PARALLEL_FRAMES // neutral_walk.n_frames + 1, 1))
    kinematics = Chain.to(neutral_walk.skeleton, range(neutral_walk.skeleton.n_joints))
    for libm in (False, True):
        whole = kinematics.world(rows, libm)
        pieces = [kinematics.world(rows[s:s + 50], libm) for s in range(0, rows.shape[0], 50)]
        for block, parts in zip(whole, zip(*pieces)):
            assert np.array_equal(block, np.concatenate(parts))
