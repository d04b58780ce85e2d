"""Motion as a value: slicing, resampling, joining, joints by name, honest timing; Skeleton equality."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion, wrap_deg
from scipy.spatial.transform import Rotation, Slerp

import motionstyle as ms
from motionstyle.rotations import euler_to_quat


def rotating(skeleton: ms.Skeleton) -> list[int]:
    return [j for j in range(skeleton.n_joints) if skeleton.has_rotation(j)]


def orders(skeleton: ms.Skeleton, joints: list[int]) -> tuple[str, ...]:
    return tuple(skeleton.rotation_order(j) for j in joints)


def position_only_skeleton() -> ms.Skeleton:
    """A root with positions only, then a rotating joint."""
    return ms.Skeleton(("Root", "Arm"), np.array([-1, 0]), np.zeros((2, 3)),
                       (("Xposition", "Yposition", "Zposition"), ("Zrotation", "Xrotation", "Yrotation")),
                       (None, np.array([0.0, 1.0, 0.0])))


# ---------------------------------------------------------------------------- timing tells the truth
def test_replaced_frame_time_is_what_the_file_says(neutral_walk, tmp_path):
    assert neutral_walk.frame_time_text == "0.0333333"
    fast = dataclasses.replace(neutral_walk, frame_time=1 / 60)
    assert fast.frame_time_text is None
    ms.write_bvh(fast, tmp_path / "fast.bvh")
    again = ms.read_bvh(tmp_path / "fast.bvh")
    assert again.frame_time == 1 / 60
    assert round(again.fps) == 60


def test_unchanged_frame_time_keeps_its_literal(neutral_walk, tmp_path):
    same = dataclasses.replace(neutral_walk, frame_time=float("0.0333333"))
    assert same.frame_time_text == "0.0333333"
    assert ms.Motion(neutral_walk.skeleton, neutral_walk.channels, 1 / 30, "0.0333333").frame_time_text is None
    assert ms.Motion(neutral_walk.skeleton, neutral_walk.channels, 0.5, "not a number").frame_time_text is None
    ms.write_bvh(same, tmp_path / "same.bvh")
    assert b"Frame Time: 0.0333333\n" in (tmp_path / "same.bvh").read_bytes()


def test_with_channels_of_another_length_keeps_the_rate_and_the_file_counts_its_frames(neutral_walk, tmp_path):
    short = neutral_walk.with_channels(neutral_walk.channels[:40])
    assert short.frame_time == neutral_walk.frame_time and short.frame_time_text == "0.0333333"
    ms.write_bvh(short, tmp_path / "short.bvh")
    again = ms.read_bvh(tmp_path / "short.bvh")
    assert again.n_frames == 40 and again.frame_time == neutral_walk.frame_time
    assert np.array_equal(again.channels, neutral_walk.channels[:40])


@pytest.mark.parametrize("frame_time", [0.0, -1.0, float("nan"), float("inf"), "fast"])
def test_bad_frame_time_is_a_motion_error(frame_time):
    walk = ms.demo_walk(seconds=0.5)
    with pytest.raises(ms.MotionError, match="frame time"):
        dataclasses.replace(walk, frame_time=frame_time)


# ---------------------------------------------------------------------------- a sequence of frames
def test_len_repr_and_slices(neutral_walk):
    assert len(neutral_walk) == 195
    assert repr(neutral_walk) == "Motion(195 frames at 30 fps, 22 joints, 132 channels)"
    part = neutral_walk[10:20]
    assert isinstance(part, ms.Motion) and len(part) == 10
    assert np.array_equal(part.channels, neutral_walk.channels[10:20])
    assert part.frame_time == neutral_walk.frame_time and part.frame_time_text == "0.0333333"
    assert part.skeleton is neutral_walk.skeleton and not part.channels.flags.writeable
    assert np.array_equal(neutral_walk[-30:].channels, neutral_walk.channels[165:])
    assert np.array_equal(neutral_walk[-30:-10].channels, neutral_walk.channels[165:185])
    assert len(neutral_walk[190:400]) == 5 and len(neutral_walk[50:50]) == 0


@pytest.mark.parametrize("step", [2, 3, -1, -2])
def test_stepped_slice_multiplies_the_frame_time(neutral_walk, step, tmp_path):
    part = neutral_walk[::step]
    assert np.array_equal(part.channels, neutral_walk.channels[::step])
    assert part.frame_time == neutral_walk.frame_time * abs(step)
    ms.write_bvh(part, tmp_path / "part.bvh")
    assert ms.read_bvh(tmp_path / "part.bvh").frame_time == pytest.approx(neutral_walk.frame_time * abs(step))


def test_int_index_is_a_one_frame_motion(neutral_walk):
    assert repr(neutral_walk[0]) == "Motion(1 frame at 30 fps, 22 joints, 132 channels)"
    assert np.array_equal(neutral_walk[-1].channels, neutral_walk.channels[-1:])
    assert np.array_equal(neutral_walk[np.int64(7)].channels, neutral_walk.channels[7:8])
    with pytest.raises(IndexError, match="frame 195 out of range"):
        neutral_walk[195]
    with pytest.raises(IndexError):
        neutral_walk[-196]
    with pytest.raises(TypeError, match="integers or slices"):
        neutral_walk["Hips"]
    with pytest.raises(ValueError, match="step"):
        neutral_walk[::0]


# ---------------------------------------------------------------------------- resampling
def scipy_resampled(motion: ms.Motion, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference: every joint's rotations by SciPy's Slerp, positions by np.interp, at i / fps."""
    skel = motion.skeleton
    times = np.arange(motion.n_frames) * motion.frame_time
    new = np.arange(int(np.floor(times[-1] * fps + 1e-9)) + 1) / fps
    out = np.empty((len(new), skel.n_channels))
    for c in range(skel.n_channels):
        out[:, c] = np.interp(new, times, motion.channels[:, c])
    quats = np.empty((len(new), skel.n_joints, 4))
    for j in rotating(skel):
        track = Rotation.from_euler(skel.rotation_order(j), motion.channels[:, skel.rotation_index[j]], degrees=True)
        quats[:, j] = Slerp(times, track)(new).as_quat()
    return out, quats


@pytest.mark.parametrize("fps", [60, 24, 45.5, 7])
def test_resample_slerps_rotations_and_interpolates_positions(neutral_walk, fps):
    out = neutral_walk.resample(fps)
    assert out.frame_time == 1 / fps and out.frame_time_text is None
    expected, quats = scipy_resampled(neutral_walk, fps)
    assert out.n_frames == len(expected)
    assert (out.n_frames - 1) / fps <= (neutral_walk.n_frames - 1) * neutral_walk.frame_time  # no extrapolation
    assert np.array_equal(out.channels[0], neutral_walk.channels[0])  # first frame kept
    positions = out.skeleton.position_index[out.skeleton.position_index[:, 0] >= 0]
    assert np.allclose(out.channels[:, positions], expected[:, positions], rtol=0, atol=1e-9)
    joints = rotating(out.skeleton)
    got = out.quaternions(joints)
    dots = np.abs(np.sum(got * quats[:, joints], axis=-1))
    assert np.all(dots > 1 - 1e-12)  # the same rotations as SciPy's Slerp


def test_resample_keeps_euler_curves_in_the_files_branch():
    skel = chain_skeleton(3, "ZXY")
    clip = random_motion(skel, n_frames=120, seed=2, scale=40.0)
    values = clip.channels.copy()
    cols = skel.rotation_index[rotating(skel)].ravel()
    values[:, cols] = wrap_deg(values[:, cols] + 170.0)  # stored in [-180, 180): the curves wrap
    values[:, skel.rotation_index[1, 1]] += 120.0  # a middle angle past 90°: the other Euler branch
    motion = clip.with_channels(values)
    out = motion.resample(90)
    old, new = motion.rotations(), out.rotations()
    assert np.array_equal(new[::3], old)  # 30 -> 90 fps: every third frame is an original one
    assert np.abs(np.diff(old, axis=0)).max() > 300  # the input wraps ...
    between = np.concatenate([new[1::3], new[2::3]], axis=1)
    assert np.abs(between - np.concatenate([old[:-1], old[:-1]], axis=1)).max() < 90  # ... the new frames follow it


def test_resample_to_the_same_rate_and_back_is_exact():
    walk = ms.demo_walk()
    assert np.array_equal(walk.resample(walk.fps).channels, walk.channels)
    up = walk.resample(60)
    assert up.n_frames == 2 * walk.n_frames - 1
    assert np.array_equal(up.channels[::2], walk.channels)
    assert np.array_equal(np.signbit(up.channels[::2]), np.signbit(walk.channels))
    assert np.array_equal(up.resample(30).channels, walk.channels)


@pytest.mark.parametrize("order", ORDERS)
def test_resample_midpoint_is_the_half_rotation_in_every_order(order):
    skel = chain_skeleton(2, order)
    motion = random_motion(skel, n_frames=20, seed=5, scale=60.0)
    out = motion.resample(60)
    q0, q1, mid = motion.quaternions()[:-1], motion.quaternions()[1:], out.quaternions()[1::2]
    r0, r1, rm = (Rotation.from_quat(q.reshape(-1, 4)) for q in (q0, q1, mid))
    assert np.allclose((r0.inv() * rm).magnitude(), (rm.inv() * r1).magnitude(), atol=1e-9)
    assert np.allclose((r0.inv() * rm).magnitude() * 2, (r0.inv() * r1).magnitude(), atol=1e-9)


def test_resample_short_clips_and_bad_rates():
    walk = ms.demo_walk()
    assert walk[:1].resample(120).n_frames == 1
    empty = walk[:0].resample(10)
    assert empty.n_frames == 0 and empty.frame_time == 0.1
    for fps in (0, -30, float("nan"), float("inf"), "fast"):
        with pytest.raises(ms.MotionError, match="fps"):
            walk.resample(fps)


# ---------------------------------------------------------------------------- joining
def test_concat_joins_clips_of_one_skeleton(neutral_walk):
    again = ms.read_bvh(bandai("walk_normal_001"))  # another Skeleton object, equal by value
    joined = ms.Motion.concat([neutral_walk, again[:50], neutral_walk[100:]])
    assert len(joined) == 195 + 50 + 95
    assert np.array_equal(joined.channels, np.vstack([neutral_walk.channels, again.channels[:50],
                                                      neutral_walk.channels[100:]]))
    assert joined.frame_time_text == "0.0333333" and joined.skeleton is neutral_walk.skeleton


def test_concat_refuses_other_skeletons_and_rates(neutral_walk):
    with pytest.raises(ms.MotionError, match="frame time"):
        ms.Motion.concat([neutral_walk, neutral_walk[::2]])
    with pytest.raises(ms.MotionError, match="skeleton"):
        ms.Motion.concat([neutral_walk, ms.demo_walk()])
    moved = dataclasses.replace(neutral_walk.skeleton, offsets=neutral_walk.skeleton.offsets + 1.0)
    with pytest.raises(ms.MotionError, match="motion 2 has another skeleton"):
        ms.Motion.concat([neutral_walk, neutral_walk[:0], dataclasses.replace(neutral_walk, skeleton=moved)])
    with pytest.raises(ms.MotionError, match="at least one"):
        ms.Motion.concat([])


# ---------------------------------------------------------------------------- joints by name
def test_rotations_by_name_and_index(neutral_walk):
    skel = neutral_walk.skeleton
    hips = skel.index("Hips")
    columns = skel.channel_starts[hips] + np.array([3, 4, 5])  # Zrotation Xrotation Yrotation
    assert np.array_equal(neutral_walk.rotations("Hips"), neutral_walk.channels[:, columns])
    assert np.array_equal(neutral_walk.rotations(hips), neutral_walk.rotations("Hips"))
    both = neutral_walk.rotations(["Hips", skel.index("Head")])
    assert both.shape == (195, 2, 3)
    assert np.array_equal(both[:, 1], neutral_walk.rotations("Head"))
    assert np.array_equal(neutral_walk.rotations(), neutral_walk.rotations_deg())
    assert np.array_equal(neutral_walk.rotations_deg(["Hips"]), both[:, :1])
    with pytest.raises(ms.SkeletonError, match="no joint named 'Tail'"):
        neutral_walk.rotations("Tail")
    with pytest.raises(ms.SkeletonError, match="no joint 22"):
        neutral_walk.rotations(22)


def test_quaternions_by_name_and_index(neutral_walk):
    skel = neutral_walk.skeleton
    joints = rotating(skel)
    quats = neutral_walk.quaternions()
    assert quats.shape == (195, 22, 4)
    assert np.allclose(quats, euler_to_quat(neutral_walk.rotations(), orders(skel, joints)), rtol=0, atol=1e-15)
    assert np.allclose(np.linalg.norm(quats, axis=-1), 1.0)
    assert np.array_equal(neutral_walk.quaternions("UpperArm_L"), quats[:, skel.index("UpperArm_L")])
    assert neutral_walk.quaternions([0, "Hips"]).shape == (195, 2, 4)


def test_joint_without_rotations_is_a_motion_error():
    motion = ms.Motion(position_only_skeleton(), np.zeros((3, 6)), 0.1)
    assert motion.rotations().shape == (3, 1, 3)  # default: the joints with rotations
    with pytest.raises(ms.MotionError, match="joint 'Root' has no rotation channels"):
        motion.quaternions("Root")


def test_quaternion_convention_is_scalar_last():
    values = np.zeros((1, 6))
    values[0, 3] = 90.0  # Zrotation of "Arm"
    quat = ms.Motion(position_only_skeleton(), values, 0.1).quaternions("Arm")
    assert np.allclose(quat, [[0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]])


# ---------------------------------------------------------------------------- skeleton equality
def test_skeletons_compare_by_value(neutral_walk):
    skel = neutral_walk.skeleton
    again = ms.read_bvh(bandai("walk_normal_001")).skeleton
    assert again is not skel and again == skel and hash(again) == hash(skel)
    assert {skel: 1}[again] == 1
    assert dataclasses.replace(skel, hierarchy_text=None) == skel  # the text is only how it was written
    offsets = skel.offsets.copy()
    offsets[3, 1] += 1e-9
    channels = list(skel.channels)
    channels[2] = tuple(c.upper() for c in channels[2])
    ends = list(skel.end_sites)
    first_end = next(j for j, e in enumerate(ends) if e is not None)
    moved_end, dropped_end = list(ends), list(ends)
    moved_end[first_end] = ends[first_end] + 1.0
    dropped_end[first_end] = None
    for other in (dataclasses.replace(skel, offsets=offsets), dataclasses.replace(skel, channels=tuple(channels)),
                  dataclasses.replace(skel, end_sites=tuple(moved_end)),
                  dataclasses.replace(skel, end_sites=tuple(dropped_end)),
                  dataclasses.replace(skel, names=skel.names[:-1] + ("Other",))):
        assert other != skel
    assert skel != ms.demo_walk().skeleton and skel != "skeleton"
    assert repr(skel) == "Skeleton(22 joints, 132 channels, root 'joint_Root')"

