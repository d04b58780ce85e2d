"""Foot contact clean-up: IK, contacts, pinning on real walks, every entry point the same."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import cmu_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.feet import FootCleanup, find_legs, two_bone_ik
from motionstyle.fk import forward_kinematics
from motionstyle.rotations import quat_apply, quat_between, quat_multiply, quat_to_rotvec_deg


def styled(source, reference, **settings):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(**settings, timing="keep").fit(source, reference).transform(source)


def legs_after_ik(hip, knee, ankle, target, pole=None):
    turn_hip, turn_knee = two_bone_ik(hip, knee, ankle, target, pole)
    new_knee = hip + quat_apply(turn_hip, knee - hip)
    new_ankle = new_knee + quat_apply(quat_multiply(turn_knee, turn_hip), ankle - knee)
    return new_knee, new_ankle


def random_legs(n, seed):
    rng = np.random.default_rng(seed)
    hip = rng.normal(size=(n, 3))
    knee = hip + rng.normal(size=(n, 3))
    ankle = knee + rng.normal(size=(n, 3))
    return hip, knee, ankle


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_ik_reaches_a_reachable_target_and_keeps_the_knee_a_hinge():
    hip, knee, ankle = random_legs(500, seed=1)
    thigh, shin = np.linalg.norm(knee - hip, axis=1), np.linalg.norm(ankle - knee, axis=1)
    rng = np.random.default_rng(2)
    direction = rng.normal(size=(500, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    reach = np.abs(thigh - shin) + rng.uniform(0.05, 0.95, 500) * (thigh + shin - np.abs(thigh - shin))
    target = hip + reach[:, None] * direction
    new_knee, new_ankle = legs_after_ik(hip, knee, ankle, target)
    assert np.abs(new_ankle - target).max() < 1e-6
    assert np.allclose(np.linalg.norm(new_knee - hip, axis=1), thigh)  # bones keep their lengths
    # the leg bends in its own plane, which turns only with the leg's swing onto the target
    swing = quat_between(ankle - hip, target - hip)
    before = quat_apply(swing, unit(np.cross(knee - hip, ankle - knee)))
    after = unit(np.cross(new_knee - hip, new_ankle - new_knee))
    assert np.abs(after - before).max() < 1e-6


def knee_front(hip, knee, ankle, forward):
    """How far the knee lies in front of the hip-ankle line."""
    line = unit(ankle - hip)
    across = knee - hip - np.sum((knee - hip) * line, axis=-1, keepdims=True) * line
    return float(np.sum(across * forward))


def test_ik_keeps_the_knee_a_hinge_whatever_the_pole():
    """The shin turns about the knee's own hinge axis, carried along by the thigh: the knee's
    plane normal after the IK is the thigh's turn of the one before (for a knee bent 10° or more:
    nearer straight its plane is mostly noise, and a leg is not spun about itself to keep it)."""
    hip, knee, ankle = random_legs(500, seed=5)
    thigh, shin = np.linalg.norm(knee - hip, axis=1), np.linalg.norm(ankle - knee, axis=1)
    rng = np.random.default_rng(6)
    direction = unit(rng.normal(size=(500, 3)))
    reach = np.abs(thigh - shin) + rng.uniform(0.05, 0.95, 500) * (thigh + shin - np.abs(thigh - shin))
    target, pole = hip + reach[:, None] * direction, unit(rng.normal(size=(500, 3)))
    turn_hip, turn_knee = two_bone_ik(hip, knee, ankle, target, pole)
    new_knee = hip + quat_apply(turn_hip, knee - hip)
    new_ankle = new_knee + quat_apply(quat_multiply(turn_knee, turn_hip), ankle - knee)
    assert np.abs(new_ankle - target).max() < 1e-6
    bent = np.linalg.norm(np.cross(unit(knee - hip), unit(ankle - knee)), axis=1) >= np.sin(np.radians(10.0))
    assert bent.mean() > 0.9
    hinge = quat_apply(turn_hip, unit(np.cross(knee - hip, ankle - knee)))
    after = unit(np.cross(new_knee - hip, new_ankle - new_knee))
    assert np.abs(np.cross(hinge, after))[bent].max() < 1e-6  # the same axis (a knee mirrored to the front: reversed)
    # a target at the ankle leaves a knee bent in its pole's plane as it is
    front = unit(knee - hip - np.sum((knee - hip) * unit(ankle - hip), axis=1, keepdims=True) * unit(ankle - hip))
    turn_hip, turn_knee = two_bone_ik(hip, knee, ankle, ankle, front)
    assert np.abs(np.abs(turn_hip[:, 3]) - 1).max() < 1e-9 and np.abs(np.abs(turn_knee[:, 3]) - 1).max() < 1e-9


def test_ik_does_not_spin_a_nearly_straight_leg_about_itself():
    """A knee within a degree of straight, its own plane at right angles to its pole's: the leg the
    IK shortens a little is turned about its hip-ankle line by a fraction of that right angle."""
    hip, ankle = np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 0.0]])
    knee = np.array([[0.008, 0.5, 0.0]])  # bent sideways by under a degree
    target = np.array([[0.0, 0.02, 0.0]])
    turn_hip, _ = two_bone_ik(hip, knee, ankle, target, np.array([0.0, 0.0, 1.0]))
    about_line = abs(quat_to_rotvec_deg(turn_hip)[0, 1])  # the turn about the hip-ankle line (y), degrees
    assert about_line < 25.0


def test_ik_bends_a_straight_or_overstretched_knee_towards_its_pole():
    hip, ankle, forward = np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 0.0]]), np.array([0.0, 0.0, 1.0])
    for behind in (0.0, 0.01, 0.1):  # the styled knee on the line or behind it
        knee = np.array([[0.0, 0.5, -behind]])
        for target in ([0.0, 0.3, 0.1], [0.0, 0.1, -0.05]):
            new_knee, new_ankle = legs_after_ik(hip, knee, ankle, np.array([target]), forward)
            assert np.abs(new_ankle - target).max() < 1e-9
            assert knee_front(hip, new_knee, new_ankle, forward) > 0.1
    # without a pole, a knee behind the line stays behind (its own plane)
    new_knee, new_ankle = legs_after_ik(hip, np.array([[0.0, 0.5, -0.05]]), ankle, np.array([[0.0, 0.3, 0.1]]))
    assert knee_front(hip, new_knee, new_ankle, forward) < 0


def test_ik_stretches_straight_towards_an_unreachable_target():
    hip, knee, ankle = random_legs(200, seed=3)
    length = np.linalg.norm(knee - hip, axis=1) + np.linalg.norm(ankle - knee, axis=1)
    target = hip + 3.0 * length[:, None] * np.array([0.0, -1.0, 0.0])
    _, new_ankle = legs_after_ik(hip, knee, ankle, target)
    assert np.allclose(np.linalg.norm(new_ankle - hip, axis=1), length, rtol=1e-6)
    pointing = (new_ankle - hip) / np.linalg.norm(new_ankle - hip, axis=1, keepdims=True)
    assert np.allclose(pointing, [0.0, -1.0, 0.0], atol=1e-5)


def test_legs_are_found_from_the_hierarchy_on_several_rigs(neutral_walk):
    bandai_legs = find_legs(neutral_walk.skeleton)
    names = neutral_walk.skeleton.names
    assert [(names[leg.thigh], names[leg.shin], names[leg.foot]) for leg in bandai_legs] == [
        ("UpperLeg_L", "LowerLeg_L", "Foot_L"), ("UpperLeg_R", "LowerLeg_R", "Foot_R")]
    cmu = cmu_skeleton()  # LHipJoint above the thigh: the two long bones are thigh and shin
    assert [cmu.names[leg.thigh] for leg in find_legs(cmu)] == ["LeftUpLeg", "RightUpLeg"]
    demo = ms.demo_walk().skeleton
    assert [demo.names[leg.foot] for leg in find_legs(demo)] == ["LeftFoot", "RightFoot"]


def test_a_clip_without_contacts_is_unchanged():
    skeleton = cmu_skeleton()
    clip = random_motion(skeleton, n_frames=150, seed=4, scale=25)
    rows = np.array(clip.channels)
    rows[:, 0] = np.arange(150) * 400.0 * clip.frame_time  # the whole body flies: no foot is ever still
    clip = clip.with_channels(rows)
    reference = random_motion(skeleton, n_frames=150, seed=5, scale=35)
    assert not FootCleanup().fit(clip).contacts(clip).any()
    kept, off = styled(clip, reference), styled(clip, reference, feet="off")
    assert np.array_equal(kept.channels, off.channels)


def test_planted_feet_stay_planted_after_a_transfer_along_the_inputs_path(neutral_walk):
    """``feet="ik"``: during every input contact the styled foot moves exactly as the input's
    (1e-3 units), but where the leg is nearly stretched: there the soft reach leaves it short by
    a bounded amount."""
    cleanup = FootCleanup(plant="ik").fit(neutral_walk)
    contacts = cleanup.contacts(neutral_walk)
    out = styled(neutral_walk, ms.read_bvh(bandai("walk_sad_001")), feet="ik")  # (legs that reach: see the pelvis test)
    kinematics = cleanup._kinematics()
    (_, _, before), _ = cleanup._points(kinematics, np.asarray(neutral_walk.channels))
    (_, _, after), _ = cleanup._points(kinematics, np.asarray(out.channels))
    checked = exact = 0
    for k, leg in enumerate(cleanup.legs_):
        foot = kinematics.slot[leg.foot]
        held = np.flatnonzero(contacts[:, k])
        runs = np.split(held, np.flatnonzero(np.diff(held) > 1) + 1)
        for run in runs:
            if run.size < 4:
                continue
            run = run[1:]  # the pin is full from the frame after touch-down
            moved_in = before[run, foot] - before[run[0], foot]
            moved_out = after[run, foot] - after[run[0], foot]
            error = np.abs(moved_out - moved_in).max(axis=1)
            hip, knee = after[run, kinematics.slot[leg.thigh]], after[run, kinematics.slot[leg.shin]]
            length = np.linalg.norm(knee - hip, axis=1) + np.linalg.norm(after[run, foot] - knee, axis=1)
            assert np.all(error <= 0.37 * cleanup.soft_reach * length + 1e-3)
            exact += int(np.sum(error < 1e-3))
            checked += run.size
    assert checked > 100 and exact > 0.25 * checked


def test_a_standing_clip_keeps_its_feet_within_1e_3(neutral_walk):
    rows = np.repeat(np.asarray(neutral_walk.channels)[15:16], 120, axis=0)
    skeleton = neutral_walk.skeleton
    for name in ("Spine", "Chest", "UpperArm_L", "UpperArm_R", "Head"):  # the upper body sways
        rows[:, skeleton.rotation_index[skeleton.index(name)]] += 8.0 * np.sin(np.arange(120) / 9.0)[:, None]
    standing = neutral_walk.with_channels(rows)
    out = styled(standing, ms.read_bvh(bandai("walk_proud_001")), root="tilt")
    cleanup = FootCleanup().fit(standing)
    assert cleanup.contacts(standing)[:, 0].all()
    _, points = cleanup._points(cleanup._kinematics(), np.asarray(out.channels))
    planted = points[:, 0]  # the left foot stands on the ground in frame 15
    assert np.abs(planted - planted[0]).max() < 1e-3


@pytest.mark.parametrize("style", ["proud", "tired", "old", "sad"])
def test_sliding_comes_back_to_the_inputs_and_nothing_goes_under_the_floor(style, neutral_walk):
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    cleanup = FootCleanup().fit(neutral_walk)
    contacts = cleanup.contacts(neutral_walk)
    sliding_in, floor_in = cleanup.measure(neutral_walk, contacts)
    sliding_raw, _ = cleanup.measure(styled(neutral_walk, reference, feet="off"), contacts)
    sliding, floor = cleanup.measure(styled(neutral_walk, reference), contacts)
    assert sliding_raw > 4 * sliding_in  # the map alone slides
    assert sliding <= 1.2 * sliding_in
    assert floor <= floor_in + 1e-6


def knee_bend_jerk(motion):
    """Per leg, the 99th percentile of |second difference| of the knee's bend (degrees/frame²),
    from forward kinematics: a knee that pops shows here, whatever its Euler channels do."""
    points, names = forward_kinematics(motion).positions, motion.skeleton.names
    jerks = []
    for side in "LR":
        hip, knee, ankle = (points[:, names.index(f"{joint}_{side}")] for joint in ("UpperLeg", "LowerLeg", "Foot"))
        thigh, shin = unit(knee - hip), unit(ankle - knee)
        bend = np.degrees(np.arccos(np.clip(np.sum(thigh * shin, axis=-1), -1.0, 1.0)))
        jerks.append(np.percentile(np.abs(np.diff(bend, 2)), 99))
    return max(jerks)


@pytest.mark.parametrize("style", ["angry", "old"])
def test_a_foot_settles_onto_its_pin_at_touch_down_without_yanking_the_knee_straight(style, neutral_walk):
    # the styled foot is still in the air when the input's touches down: pulled onto the ground
    # at once, the knee straightened by ~19 degrees for a frame (1.55x the jerkier source's pops)
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    sources = max(knee_bend_jerk(neutral_walk), knee_bend_jerk(reference))
    assert knee_bend_jerk(styled(neutral_walk, reference, feet="ik")) <= 1.1 * sources


@pytest.mark.parametrize("style", ["not-confident", "chimpira"])
def test_a_leg_the_pin_held_straight_bends_back_smoothly_at_lift_off(style, neutral_walk):
    # late in a stance the pin holds the leg straight while the styled body moves on; blending
    # the pin's target out snapped the knee from ~9 to ~33 degrees in a frame (1.41x, 1.26x)
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    sources = max(knee_bend_jerk(neutral_walk), knee_bend_jerk(reference))
    assert knee_bend_jerk(styled(neutral_walk, reference, feet="ik")) <= 1.1 * sources


def test_along_the_inputs_path_the_pelvis_is_lowered_only_when_a_leg_cannot_reach(neutral_walk):
    skeleton = neutral_walk.skeleton
    pelvis = skeleton.position_index[skeleton.index("Hips")]
    along_the_path = {"feet": "ik", "root": "keep"}
    reachable = styled(neutral_walk, ms.read_bvh(bandai("walk_old_001")), **along_the_path)  # legs that reach
    assert np.array_equal(reachable.channels[:, pelvis], neutral_walk.channels[:, pelvis])
    out = styled(neutral_walk, ms.read_bvh(bandai("walk_tired_001")), **along_the_path)  # a longer stride
    drop = neutral_walk.channels[:, pelvis[1]] - out.channels[:, pelvis[1]]
    assert drop.max() > 1.0
    assert drop.max() <= 0.05 * FootCleanup().fit(neutral_walk).body_height_ + 1e-9
    assert np.array_equal(out.channels[:, pelvis[[0, 2]]], neutral_walk.channels[:, pelvis[[0, 2]]])


def test_parts_apply_one_clean_up_that_looks_at_the_input(neutral_walk):
    proud, tired = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("walk_tired_001"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        parts = ms.PartsTransfer([ms.StyleTransfer("upper-body", root="tilt", timing="keep"),
                                  ms.StyleTransfer("lower-body", timing="keep")])
        both = parts.fit(neutral_walk, [proud, tired]).transform(neutral_walk)
        raw = ms.PartsTransfer([ms.StyleTransfer("upper-body", root="tilt", feet="off",
                                                 timing="keep"),
                                ms.StyleTransfer("lower-body", feet="off",
                                                 timing="keep")]).fit(neutral_walk, [proud, tired])
    mapped = np.array(raw.transform(neutral_walk).channels)
    (cleanup,) = [part.feet_ for part in parts.parts_ if part.feet_ is not None]  # fitted once, for all parts
    cleanup.cleaner()(np.asarray(neutral_walk.channels), mapped)
    assert np.array_equal(both.channels, mapped)


def test_stream_file_and_memory_give_the_same_clean_up_with_no_latency(neutral_walk, tmp_path):
    from motionstyle.pipeline import transfer_file
    from motionstyle.stream import StyleStream

    reference = ms.read_bvh(bandai("walk_sad_001"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        transfer = ms.StyleTransfer(space="euler",
                                    timing="keep").fit(neutral_walk, reference)
        whole = transfer.transform(neutral_walk)
        raw = ms.StyleTransfer(space="euler", feet="off",
                               timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
        parts = [(ms.StyleTransfer(space="euler", timing="keep"), ms.BvhSource(bandai("walk_sad_001")))]
        transfer_file(bandai("walk_normal_001"), parts, tmp_path / "out.bvh")
    assert not np.array_equal(whole.channels, raw.channels)  # the clean-up did something
    stream = StyleStream(transfer, neutral_walk.skeleton)
    live = np.array([stream.process(frame) for frame in neutral_walk.channels])  # frame in, frame out
    assert np.array_equal(live, whole.channels)
    assert np.allclose(ms.read_bvh(tmp_path / "out.bvh").channels, whole.channels, atol=1e-4)


def test_bad_clean_up_settings_are_refused_before_reading():
    with pytest.raises(ms.SettingsError, match="feet must be one of root, ik, off, got 'pin'"):
        ms.StyleTransfer(feet="pin", timing="keep").check_params()
    with pytest.raises(ms.SettingsError, match="target must be one of styled, input, got 'mean'"):
        FootCleanup(target="mean").check_params()


def test_a_skeleton_without_legs_has_no_contacts_and_is_left_alone(tmp_path, capsys):
    from make_fixtures import chain_skeleton

    clip, reference = random_motion(chain_skeleton(4), seed=1), random_motion(chain_skeleton(4), seed=2)
    cleanup = FootCleanup().fit(clip)
    assert cleanup.legs_ == [] and cleanup.contacts(clip).shape == (clip.n_frames, 0)
    assert cleanup.measure(clip, cleanup.contacts(clip)) == (0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        from motionstyle.evaluate import evaluate

        scores = evaluate(clip, reference, styled(clip, reference))
    assert scores.foot_sliding is None and scores.floor_penetration_before is None  # not measurable: no legs
    assert scores.to_dict()["summary"]["foot_sliding"] is None
    out = tmp_path / "styled.bvh"
    ms.write_bvh(styled(clip, reference), out)
    paths = [tmp_path / "clip.bvh", tmp_path / "reference.bvh", out]
    ms.write_bvh(clip, paths[0])
    ms.write_bvh(reference, paths[1])
    assert main(["evaluate", *map(str, paths)]) == 0
    table = capsys.readouterr().out.split("  posture ")[0]  # the posture table after it has its own n/a
    rows = [line for line in table.splitlines() if line.strip().startswith(("(input)", "styled"))]
    assert len(rows) == 2 and all(line.split()[-2:] == ["n/a", "n/a"] for line in rows)


def test_a_clip_turned_z_up_over_a_y_up_rest_pose_gets_its_real_height(neutral_walk):
    """The root rotated 90° about X: the rest pose is Y-up, the motion Z-up."""
    rows = np.array(neutral_walk.channels)
    skeleton = neutral_walk.skeleton
    root = skeleton.index("joint_Root")
    rows[:, skeleton.rotation_index[root]] = 0.0
    order = skeleton.rotation_order(root)
    rows[:, skeleton.rotation_index[root][order.index("X")]] = 90.0
    turned = neutral_walk.with_channels(rows)
    upright, lying = FootCleanup().fit(neutral_walk), FootCleanup().fit(turned)
    assert lying.up_.tolist() in ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    assert lying.body_height_ > 0.7 * upright.body_height_
    assert np.array_equal(lying.contacts(turned), upright.contacts(neutral_walk))


def test_an_output_written_with_root_positions_only_is_measured_with_its_own_channels(tmp_path, neutral_walk):
    from motionstyle.evaluate import evaluate

    proud = ms.read_bvh(bandai("walk_proud_001"))
    out = styled(neutral_walk, proud)
    ms.write_bvh(out, tmp_path / "portable.bvh", positions="root")
    portable = ms.read_bvh(tmp_path / "portable.bvh")
    assert portable.skeleton.channels != out.skeleton.channels
    faithful, folded = evaluate(neutral_walk, proud, out), evaluate(neutral_walk, proud, portable)
    # both are ~3e-6 cm/s (the feet planted): alike to a hundred-thousandth of a cm/s, or to 1e-6 of a real slide
    assert folded.foot_sliding == pytest.approx(faithful.foot_sliding, rel=1e-6, abs=1e-5)
    assert folded.floor_penetration == pytest.approx(faithful.floor_penetration, abs=1e-6)


def test_jitter_is_compared_per_second_whatever_the_frame_rates(neutral_walk):
    """Slerp upsampling keeps the mean acceleration per second²: input and output at 120 fps
    against a 30 fps reference must score as at 30 fps (per frame they scored up to 16x apart)."""
    from motionstyle.evaluate import evaluate

    proud = ms.read_bvh(bandai("walk_proud_001"))
    out = styled(neutral_walk, proud, feet="off")
    same = evaluate(neutral_walk, proud, out).jitter_vs_sources
    faster = evaluate(neutral_walk.resample(120), proud, out.resample(120)).jitter_vs_sources
    assert np.abs(np.log(faster / same)).max() < np.log(1.5)


def test_feet_stay_planted_at_120_frames_per_second(neutral_walk):
    fast = neutral_walk.resample(120)
    cleanup = FootCleanup().fit(fast)
    contacts = cleanup.contacts(fast)
    sliding_in = cleanup.measure(fast, contacts)[0]
    for style in ("proud", "old"):
        sliding = cleanup.measure(styled(fast, ms.read_bvh(bandai(f"walk_{style}_001"))), contacts)[0]
        assert sliding <= 1.2 * sliding_in, style
