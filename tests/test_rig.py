"""Rest-pose alignment between rigs: a re-rigged clip (other rest pose, names, rotation orders,
extra joints) aligned back onto the original skeleton moves exactly like the original."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import bandai
from rerig import insert_joint, rerig, world_rotations

import motionstyle as ms
from motionstyle.evaluate import evaluate
from motionstyle.fk import forward_kinematics
from motionstyle.rig import RigAlignment, RigRest, align_reference, same_rig
from motionstyle.roles import JointRoles, match_joints

# Bandai-Namco names to CMU-style ones (the Bandai rest pose has every bone along ±X)
CMU_NAMES = {"joint_Root": "Root", "Chest": "Spine1", "Shoulder_L": "LeftShoulder", "UpperArm_L": "LeftArm",
             "LowerArm_L": "LeftForeArm", "Hand_L": "LeftHand", "UpperLeg_L": "LeftUpLeg", "LowerLeg_L": "LeftLeg",
             "Foot_L": "LeftFoot", "Toes_L": "LeftToeBase"}
CMU_NAMES.update({k.replace("_L", "_R"): v.replace("Left", "Right") for k, v in CMU_NAMES.items() if "_L" in k})
# an A-pose (arms 45° down), a spine lean and spread legs, about axes across the bones
BANDAI_BENDS = {"UpperArm_L": (0, 0, -45), "UpperArm_R": (0, 0, 45), "Spine": (0, 0, 10), "UpperLeg_L": (0, 8, 0),
                "UpperLeg_R": (0, -8, 0)}
ORDERS = {"Hips": "XYZ", "Spine": "YZX", "Chest": "XZY", "LowerArm_L": "ZYX", "UpperLeg_R": "YXZ", "Head": "XYZ"}


def height(motion: ms.Motion) -> float:
    return float(np.ptp(forward_kinematics(motion[:1]).positions[0], axis=0).max())


def assert_same_world_motion(a: ms.Motion, b: ms.Motion, tolerance: float, frames: bool = True) -> None:
    """Same joint and End Site positions (within ``tolerance`` body heights), joint for joint in
    file order, and if ``frames``, the same world rotations (another rig's differ by G)."""
    np.testing.assert_allclose(forward_kinematics(b).positions, forward_kinematics(a).positions,
                               rtol=0, atol=tolerance * height(a))
    if frames:
        dots = np.abs(np.sum(world_rotations(a) * world_rotations(b), axis=-1))
        np.testing.assert_allclose(dots, 1.0, rtol=0, atol=tolerance)


@pytest.fixture(scope="module")
def demo() -> ms.Motion:
    return ms.demo_walk()


@pytest.fixture(scope="module")
def a_pose_demo(demo) -> ms.Motion:
    """The demo walk in an A-pose, leaning sideways, legs spread, Mixamo names, YXZ channels.
    Every turn is across the bones it moves (feet still point forward): a turn about a bone
    is a twist, which no rest pose shows (see the next test)."""
    return rerig(demo, bend={"LeftArm": (0, 0, -45), "RightArm": (0, 0, 45), "Spine": (0, 0, 8),
                             "LeftUpLeg": (0, 0, 10), "LeftFoot": (0, 0, -10), "RightUpLeg": (0, 0, -10),
                             "RightFoot": (0, 0, 10)},
                 rename=lambda n: f"mixamorig:{n}", orders="YXZ")


def test_a_rerigged_clip_has_the_same_world_motion(demo, a_pose_demo):
    assert a_pose_demo.skeleton.names[5] == "mixamorig:LeftShoulder"
    assert not np.allclose(a_pose_demo.skeleton.offsets, demo.skeleton.offsets)
    assert_same_world_motion(demo, a_pose_demo, 1e-12, frames=False)


def test_aligned_back_it_moves_as_the_original(demo, a_pose_demo):
    match = match_joints(demo.skeleton, a_pose_demo.skeleton)
    assert match.coverage(demo.skeleton.names) == 1.0
    back = align_reference(a_pose_demo, demo.skeleton, match)
    assert back.skeleton is demo.skeleton and back.frame_time == demo.frame_time
    assert_same_world_motion(demo, back, 1e-9)
    np.testing.assert_allclose(back.channels, demo.channels, rtol=0, atol=1e-7)  # same rotation orders: same numbers


def test_a_twist_in_the_rest_pose_moves_frames_not_positions(demo):
    """A forward lean turns the clavicles about their own bones: the alignment cannot see that
    twist, so their frames differ by it, but every joint and End Site stays in place."""
    leaning = rerig(demo, bend={"Spine": (12, 0, 0)}, orders="XYZ")
    back = align_reference(leaning, demo.skeleton, match_joints(demo.skeleton, leaning.skeleton))
    assert_same_world_motion(demo, back, 1e-9, frames=False)
    clavicle = demo.skeleton.index("LeftShoulder")
    dots = np.abs(np.sum(world_rotations(demo)[:, clavicle] * world_rotations(back)[:, clavicle], axis=-1))
    np.testing.assert_allclose(dots, np.cos(np.radians(6.0)), atol=1e-9)  # off by the 12° lean


def test_the_direction_convention():
    """G turns the input's rest directions onto the reference's: an arm hanging down on the
    reference and lifted 90° there is an arm at rest on a rig whose arm points sideways."""
    def arm(direction) -> ms.Skeleton:
        return ms.Skeleton(("Shoulder", "Elbow"), np.array([-1, 0]), np.array([[0.0, 0, 0], direction]),
                           (("Zrotation", "Xrotation", "Yrotation"),) * 2, (None, np.array(direction) * 0.5))

    down, side = arm([0.0, -10.0, 0.0]), arm([10.0, 0.0, 0.0])
    lifted = ms.Motion(down, np.array([[90.0, 0, 0, 0, 0, 0]]), 1 / 30)
    align = RigAlignment().fit(side, down, {"Shoulder": "Shoulder", "Elbow": "Elbow"})
    np.testing.assert_allclose(align.G_[0], [0, 0, -np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)  # -90° about Z
    np.testing.assert_allclose(align.transform(lifted.channels), 0.0, atol=1e-12)
    np.testing.assert_allclose(align.G_[1], align.G_[0])  # the leaf takes its parent's


def test_extra_reference_joints_are_composed_in(demo, a_pose_demo):
    """CMU-style hip bones and a third spine joint that twist along their bones: the input has
    no such joints, their rotations go into the next paired joint's."""
    twist = 25.0 * np.sin(np.linspace(0.0, 9.0, demo.n_frames))
    extra = insert_joint(insert_joint(a_pose_demo, "mixamorig:LeftUpLeg", "mixamorig:LHipJoint", twist),
                         "mixamorig:Chest", "mixamorig:Spine1", -twist, 0.3)
    roles = JointRoles.from_skeleton(extra.skeleton).role_of
    assert roles["mixamorig:LHipJoint"] == "left_hip" and roles["mixamorig:Spine1"] == "spine1"
    match = match_joints(demo.skeleton, extra.skeleton)
    assert match.coverage(demo.skeleton.names) == 1.0 and match["Chest"] == "mixamorig:Chest"
    assert_same_world_motion(demo, align_reference(extra, demo.skeleton, match), 1e-9)


def test_missing_reference_joints_stay_at_rest(demo):
    """An input joint without partner keeps zero rotations; the joints below it still get
    their world rotations."""
    match = {n: n for n in demo.skeleton.names if n != "LeftForeArm"}
    back = align_reference(demo, demo.skeleton, match)
    forearm = demo.skeleton.rotation_index[demo.skeleton.index("LeftForeArm")]
    assert not back.channels[:, forearm].any()
    hand = demo.skeleton.index("LeftHand")
    np.testing.assert_allclose(world_rotations(back)[:, hand], world_rotations(demo)[:, hand], atol=1e-12)


def test_same_rig_costs_nothing_and_copies_bits(demo):
    pairs = {n: n for n in demo.skeleton.names}
    align = RigAlignment().fit(demo.skeleton, demo.skeleton, pairs)
    assert align.identity_ and np.array_equal(align.G_, np.tile([0.0, 0, 0, 1], (demo.skeleton.n_joints, 1)))
    assert align.transform(demo.channels) is demo.channels
    renamed = rerig(demo, rename=lambda n: n.lower())
    match = match_joints(demo.skeleton, renamed.skeleton)
    other = RigAlignment().fit(demo.skeleton, renamed.skeleton, match)
    assert not other.identity_ and np.array_equal(other.transform(renamed.channels), renamed.channels)


def test_chunks_give_the_rows_of_the_whole_clip(demo, a_pose_demo):
    align = RigAlignment().fit(demo.skeleton, a_pose_demo.skeleton, match_joints(demo.skeleton, a_pose_demo.skeleton))
    whole = align.transform(a_pose_demo.channels)
    assert np.array_equal(np.concatenate([align.transform(rows) for rows in a_pose_demo.chunks(7)]), whole)
    assert np.array_equal(align.transform(a_pose_demo.channels[5:6]), whole[5:6])


def test_triples_are_written_near_the_given_angles(demo, a_pose_demo):
    align = RigAlignment().fit(demo.skeleton, a_pose_demo.skeleton, match_joints(demo.skeleton, a_pose_demo.skeleton))
    rotations = demo.skeleton.rotation_index.ravel()
    turned = np.array(demo.channels)
    turned[:, rotations] += 360.0
    np.testing.assert_allclose(align.transform(a_pose_demo.channels, near=turned), turned, rtol=0, atol=1e-7)
    np.testing.assert_allclose(align.transform(a_pose_demo.channels, near=turned[0]), turned, rtol=0, atol=1e-7)


def test_errors(demo):
    align = RigAlignment()
    with pytest.raises(ms.NotFittedError):
        align.transform(demo.channels)
    with pytest.raises(ms.SkeletonError, match="no joint 'Tail' in the input skeleton"):
        align.fit(demo.skeleton, demo.skeleton, {"Tail": "Hips"})
    with pytest.raises(ms.SkeletonError, match="no joint 'Tail' in the reference skeleton"):
        align.fit(demo.skeleton, demo.skeleton, {"Hips": "Tail"})
    align.fit(demo.skeleton, demo.skeleton, {"Hips": "Hips"})
    with pytest.raises(ms.MotionError, match=r"reference rows must have shape \(n_frames, 66\)"):
        align.transform(demo.channels[:, :10])


# ---------------------------------------------------------------------------- real data
@pytest.fixture(scope="module")
def real_walk() -> ms.Motion:
    return ms.read_bvh(bandai("walk_normal_001"))


@pytest.fixture(scope="module")
def rerigged_walk(real_walk) -> ms.Motion:
    return rerig(real_walk, bend=BANDAI_BENDS, rename=CMU_NAMES, orders=ORDERS)


def test_the_real_walk_rerigged_moves_the_same(real_walk, rerigged_walk):
    assert "LeftUpLeg" in rerigged_walk.skeleton and rerigged_walk.skeleton.rotation_order(1) == "XYZ"
    assert_same_world_motion(real_walk, rerigged_walk, 1e-12, frames=False)


def test_the_real_walk_matches_by_role_and_aligns_back(real_walk, rerigged_walk):
    match = match_joints(real_walk.skeleton, rerigged_walk.skeleton)
    assert match.coverage() == 1.0 and match.coverage(real_walk.skeleton.names) == 1.0
    assert match["Chest"] == "Spine1" and match.how["UpperArm_L"] == "role"
    align = RigAlignment().fit(real_walk.skeleton, rerigged_walk.skeleton, match)
    angles = np.degrees(2 * np.arccos(np.clip(align.G_[:, 3], -1, 1)))
    assert angles[real_walk.skeleton.index("Hips")] == 0.0
    np.testing.assert_allclose(angles[real_walk.skeleton.index("UpperArm_L")], 35.0, atol=1e-9)  # arm -45°, lean +10°
    back = align_reference(rerigged_walk, real_walk.skeleton, match, RigRest.of_clip(real_walk))
    assert_same_world_motion(real_walk, back, 1e-9)


# ---------------------------------------------------------------------------- transfers across rigs
@pytest.mark.parametrize("space", ["rotvec"])  # Euler numbers depend on the frames: see the README's limits
def test_a_reference_on_another_rig_gives_the_same_styled_pose(space, real_walk):
    """proud on Bandai, and the same proud re-rigged (A-pose, lean, CMU names, XYZ): same output."""
    proud = ms.read_bvh(bandai("walk_proud_001"))
    other_rig = rerig(proud, bend=BANDAI_BENDS, rename=CMU_NAMES, orders=ORDERS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        same = ms.StyleTransfer(space=space, timing="keep").fit(real_walk, proud).transform(real_walk)
        with pytest.warns(ms.MotionStyleWarning, match=r"another rig: 20 of 20 selected joints matched"):
            across = ms.StyleTransfer(space=space, timing="keep").fit(real_walk, other_rig).transform(real_walk)
    height = np.ptp(forward_kinematics(real_walk).positions[0, :, 1])
    gap = np.abs(forward_kinematics(across).positions - forward_kinematics(same).positions).max()
    assert gap < 0.01 * height


def test_a_joint_map_file_pairs_what_names_and_roles_cannot(tmp_path, real_walk):
    from motionstyle.cli import main

    proud = ms.read_bvh(bandai("walk_proud_001"))
    scrambled = rerig(proud, rename=lambda n: f"bone{proud.skeleton.index(n)}")  # names that say nothing
    ms.write_bvh(scrambled, tmp_path / "proud.bvh")
    ms.write_bvh(real_walk, tmp_path / "walk.bvh")
    joint_map = tmp_path / "map.toml"
    joint_map.write_text("".join(f'"{n}" = "bone{k}"\n' for k, n in enumerate(real_walk.skeleton.names)))
    out = tmp_path / "out.bvh"
    args = ["transfer", "--timing", "keep",
            str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"), "-o", str(out)]
    assert main([*args, "--map", str(joint_map)]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        direct = ms.StyleTransfer(timing="keep").fit(real_walk, proud).transform(real_walk)
    assert np.allclose(ms.read_bvh(out).channels, direct.channels, atol=1e-4)
    joint_map.write_text('"Hips" = "Pelvis"\n')
    assert main([*args, "--map", str(joint_map), "--force"]) == 2  # a joint the reference lacks


def test_takes_of_one_rig_by_other_actors_raise_no_rig_warning():
    """walk_normal_002's right shin is 0.04 cm off proud_001's: aligned, but not worth a warning."""
    source, reference = ms.read_bvh(bandai("walk_normal_002")), ms.read_bvh(bandai("walk_proud_001"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ms.StyleTransfer(timing="keep").fit(source, reference)
    assert not [w for w in caught if "another rig" in str(w.message)]


def test_the_rolls_no_rest_pose_shows_are_read_from_the_clips(real_walk):
    """The proud walk on a CMU-style rig whose joint frames are its first pose's (turned about
    the bones by up to 179° against Bandai-Namco's): aligned back with both clips' rests, the
    spine, thighs, shins, feet and upper arms turn in the world as the Bandai-Namco take's do."""
    from rerig import cmu_style

    proud = ms.read_bvh(bandai("walk_proud_001"))
    other = cmu_style(proud, real_walk)
    match = match_joints(real_walk.skeleton, other.skeleton)
    back = align_reference(other, real_walk.skeleton, match, RigRest.of_clip(real_walk)).resample(30)
    n = min(back.n_frames, proud.n_frames)
    ours, theirs = world_rotations(back)[:n], world_rotations(proud)[:n]
    for name in ("Spine", "Chest", "UpperLeg_L", "LowerLeg_R", "Foot_L", "UpperArm_R"):
        j = real_walk.skeleton.index(name)
        angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(ours[:, j] * theirs[:, j], axis=-1)), 0, 1)))
        assert np.median(angle) < 5.0, (name, np.median(angle))


def test_takes_of_one_rig_by_other_actors_are_used_as_they_are():
    """The bye takes' offsets differ by up to 3 cm (another actor's calibration): the same rig. Its
    hands, held turned through the whole wave, are the style, not a roll of the rig's rest."""
    source, reference = ms.read_bvh(bandai("bye_normal_001")), ms.read_bvh(bandai("bye_proud_001"))
    assert np.abs(source.skeleton.offsets - reference.skeleton.offsets).max() > 1.0
    assert same_rig(source.skeleton, reference.skeleton, match_joints(source.skeleton, reference.skeleton))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ms.MotionStyleWarning)
        out = ms.StyleTransfer(root="keep", feet="off", jitter="off", timing="keep").fit(source, reference
                                                                                        ).transform(source)
    assert not [w for w in caught if "another rig" in str(w.message)]
    result = evaluate(source, reference, out)
    hands = [k for k, name in enumerate(result.joints) if name.startswith("Hand")]
    assert result.style_distance[hands].max() < 3.0  # was 42° (the style's turn read as the rig's)
