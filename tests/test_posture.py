"""Posture by forward kinematics, and styles across capture rigs judged by it.

The rigs are the shared walks rewritten (:mod:`rerig`) so that each carries the traits of
another capture rig, with the same world motion: position channels that differ from the
OFFSETs (as Bandai-Namco's), a CMU-style rig (hip joints with a constant 10° roll between
the pelvis and the thighs, three spine joints against two, ``Neck1``, fingers, 120 fps) and
an Aalto-style rig (an A-pose rest, collars, no toes, 100 fps), all with other joint frames.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from conftest import bandai
from rerig import AALTO_STYLE, CMU_STYLE, aalto_style, cmu_style, positions_apart, world_rotations
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.evaluate import evaluate
from motionstyle.fk import forward_kinematics
from motionstyle.posture import broken_body, measure_posture, posture_problems
from motionstyle.root import root_speed, up_axis

RIGS = ("bandai", "apart", "cmu", "aalto")
LEGS_AND_TRUNK = ("spine", "neck", "left thigh", "left shin", "left foot", "right thigh", "right shin", "right foot")


def on_rig(rig: str, clip: ms.Motion, pose: ms.Motion) -> ms.Motion:
    if rig == "apart":
        return positions_apart(clip)
    if rig == "cmu":
        return cmu_style(clip, pose)
    if rig == "aalto":
        return aalto_style(clip, pose)
    return clip


@pytest.fixture(scope="module")
def clips() -> dict[str, tuple[ms.Motion, ms.Motion]]:
    """Each rig's (neutral walk, proud walk), the first rest taken from the neutral walk."""
    neutral = ms.read_bvh(bandai("walk_normal_001"))[:100]
    proud = ms.read_bvh(bandai("walk_proud_001"))[:150]
    return {rig: (on_rig(rig, neutral, neutral), on_rig(rig, proud, neutral)) for rig in RIGS}


def styled(source: ms.Motion, reference: ms.Motion, **settings) -> ms.Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(**settings, timing="keep").fit(source, reference).transform(source)


@pytest.fixture(scope="module")
def outputs(clips) -> dict[tuple[str, str], ms.Motion]:
    """The neutral walk of each rig styled with the proud walk of each rig."""
    return {(a, b): styled(clips[a][0], clips[b][1]) for a, b in itertools.product(RIGS, RIGS)}


def at_rate(motion: ms.Motion, frame_time: float) -> ms.Motion:
    """``motion`` at ``frame_time``, as a transfer resamples a reference clip."""
    return motion if abs(motion.frame_time / frame_time - 1.0) <= 0.01 else motion.resample(1.0 / frame_time)


def at_30_fps(motion: ms.Motion) -> ms.Motion:
    return motion if abs(motion.frame_time - 1 / 30) < 1e-4 else motion.resample(30)


def segment_gaps(a: ms.Motion, b: ms.Motion) -> dict[str, float]:
    """Mean angle (degrees) between the world directions of each body segment of two clips of
    one motion, whatever their rigs and frame rates."""
    pa, pb = measure_posture(at_30_fps(a)), measure_posture(at_30_fps(b))
    n = min(len(pa.directions), len(pb.directions))
    ours = {name: k for k, name in enumerate(pa.segments)}
    return {name: float(np.degrees(np.arccos(np.clip(np.sum(pa.directions[:n, ours[name]] * pb.directions[:n, k],
                                                             axis=-1), -1.0, 1.0))).mean())
            for k, name in enumerate(pb.segments) if name in ours}


def thigh_flips(motion: ms.Motion) -> float:
    """The largest turn (degrees) of a thigh about its own bone from one frame to the next."""
    skel = motion.skeleton
    world = world_rotations(motion)
    worst = 0.0
    for name in ("UpperLeg_L", "UpperLeg_R"):
        j = next(skel.index(n) for n in (name, CMU_STYLE[name], AALTO_STYLE[name]) if n in skel)
        turn = Rotation.from_quat(world[:-1, j]).inv() * Rotation.from_quat(world[1:, j])
        bone = skel.offsets[skel.children[j][0]]
        twist = np.degrees(np.abs(turn.as_rotvec() @ (bone / np.linalg.norm(bone))))
        worst = max(worst, float(twist.max()))
    return worst


# ---------------------------------------------------------------------------- the rigs
@pytest.mark.parametrize("rig", ["apart", "cmu", "aalto"])
def test_each_rig_draws_the_original_motion(rig, clips):
    original, rigged = clips["bandai"][0], clips[rig][0]
    names = {"apart": {}, "cmu": CMU_STYLE, "aalto": AALTO_STYLE}[rig]
    pairs = [(j, rigged.skeleton.index(names.get(n, n))) for j, n in enumerate(original.skeleton.names)
             if names.get(n, n) in rigged.skeleton]
    assert len(pairs) >= 19
    a, b = forward_kinematics(original).positions, forward_kinematics(rigged).positions
    every = {"apart": (1, 1), "cmu": (1, 4), "aalto": (3, 10)}[rig]  # frames at the same times (30, 120, 100 fps)
    a, b = a[::every[0]][:, [i for i, _ in pairs]], b[::every[1]][:, [k for _, k in pairs]]
    n = min(len(a), len(b))
    height = np.ptp(a[0, :, 1])
    np.testing.assert_allclose(b[:n], a[:n], rtol=0, atol=1e-5 * height)  # 1e-5: the frame time as written


def test_the_rigs_have_their_traits(clips):
    cmu, aalto, apart = clips["cmu"][0], clips["aalto"][0], clips["apart"][0]
    assert {"LHipJoint", "Spine", "Neck1", "LThumb"} <= set(cmu.skeleton.names) and round(1 / cmu.frame_time) == 120
    hip = cmu.skeleton.index("LHipJoint")
    np.testing.assert_allclose(np.degrees(Rotation.from_euler("ZYX", cmu.channels[:, cmu.skeleton.rotation_index[hip]],
                                                              degrees=True).magnitude()), 10.0)
    assert "Toes_L" not in aalto.skeleton and "LeftCollar" in aalto.skeleton and round(1 / aalto.frame_time) == 100
    arm = aalto.skeleton.offsets[aalto.skeleton.index("LeftElbow")]
    assert 40 < np.degrees(np.arctan2(-arm[1], np.hypot(arm[0], arm[2]))) < 50  # an A-pose
    j = apart.skeleton.index("UpperArm_L")
    assert not np.allclose(apart.skeleton.offsets[j], apart.channels[0, apart.skeleton.position_xyz(j)], atol=1.0)


# ---------------------------------------------------------------------------- the posture
def test_posture_figures_of_one_motion_agree_on_every_rig(clips):
    figures = [measure_posture(at_30_fps(clips[rig][1])).summary() for rig in RIGS]
    for other in figures[1:]:
        for key in ("shoulder_twist", "trunk_lean"):
            assert other[key] == pytest.approx(figures[0][key], abs=0.1)
        assert other["knees_backwards"] == figures[0]["knees_backwards"] == 0.0
    assert posture_problems(measure_posture(clips["cmu"][1]), measure_posture(clips["cmu"][1])) == []


def test_a_twisted_fit_is_refused_naming_the_bones(tmp_path, clips):
    """A joint map that swaps the legs aligns without error, but the reference played on the
    input's rig no longer walks as it does on its own: exit 2, the bones named."""
    source, reference = clips["bandai"][0], clips["cmu"][1]
    ms.write_bvh(source, tmp_path / "walk.bvh")
    ms.write_bvh(reference, tmp_path / "proud.bvh")
    swap = {"UpperLeg": "UpLeg", "LowerLeg": "Leg", "Foot": "Foot", "Toes": "ToeBase"}
    lines = [f'"{part}_{side}" = "{other}{name}"\n' for part, name in swap.items()
             for side, other in (("L", "Right"), ("R", "Left"))]
    (tmp_path / "map.toml").write_text("".join(lines))
    args = ["transfer", str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"), "-o",
            str(tmp_path / "out.bvh")]
    assert main([*args, "--map", str(tmp_path / "map.toml")]) == 2
    assert not (tmp_path / "out.bvh").exists()
    assert main(args) == 0


def test_the_refusal_message(clips, capsys, tmp_path):
    source, reference = clips["bandai"][0], clips["cmu"][1]
    ms.write_bvh(source, tmp_path / "walk.bvh")
    ms.write_bvh(reference, tmp_path / "proud.bvh")
    (tmp_path / "map.toml").write_text('"UpperLeg_L" = "RightUpLeg"\n"UpperLeg_R" = "LeftUpLeg"\n'
                                       '"LowerLeg_L" = "RightLeg"\n"LowerLeg_R" = "LeftLeg"\n')
    main(["transfer", str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"), "-o",
          str(tmp_path / "out.bvh"), "--map", str(tmp_path / "map.toml")])
    err = capsys.readouterr().err
    assert "does not keep its posture" in err and "thigh" in err and "Traceback" not in err


# ---------------------------------------------------------------------------- styles across rigs
@pytest.mark.parametrize(("ours", "theirs"), [(a, b) for a, b in itertools.product(RIGS, RIGS) if a != b])
def test_a_style_from_another_rig_gives_the_same_body(ours, theirs, clips, outputs):
    """The proud walk of another rig gives, by forward kinematics, the body the proud walk of
    the input's own rig gives: legs and trunk within 5°, arms within 20° (the forearms' and
    hands' roll, which no bend shows, is the styles' own when the rigs differ by less than
    40°); no knee bent backwards, no legs crossed deeper than in the clips, shoulders and
    trunk between the input's and the reference's."""
    assert_the_same_body(outputs[ours, theirs], ours, theirs, clips, outputs)


@pytest.mark.parametrize(("ours", "theirs"), [(a, b) for a, b in itertools.product(RIGS, RIGS) if a != b])
def test_a_style_model_of_another_rig_gives_the_body_its_clip_gives(ours, theirs, clips, outputs):
    """A model of the proud walk on another rig is aligned by its statistics as the clip is by
    its frames: the map is the clip's to round-off (without the foot clean-up, whose contacts
    such a difference can move, the rows too), and with the defaults the body is as sound. A
    clip at another frame rate is resampled to the input's, so the model is fitted on it so."""
    source = clips[ours][0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        model = ms.fit_style_model([at_rate(clips[theirs][1], source.frame_time)])
    np.testing.assert_allclose(styled(source, model, feet="off").channels,
                               styled(source, clips[theirs][1], feet="off").channels, rtol=0, atol=1e-3)
    assert_the_same_body(styled(source, model), ours, theirs, clips, outputs)


def assert_the_same_body(output: ms.Motion, ours: str, theirs: str, clips, outputs) -> None:
    """What a style of another rig must give (see the test above)."""
    same_rig = outputs[ours, ours]
    gaps = segment_gaps(output, same_rig)
    assert max(gaps[name] for name in LEGS_AND_TRUNK if name in gaps) < 5.0, gaps
    assert max(gaps.values()) < 20.0, gaps
    figures = measure_posture(at_30_fps(output)).summary()
    source, reference = (measure_posture(at_30_fps(c)).summary() for c in (clips[ours][0], clips[theirs][1]))
    assert figures["knees_backwards"] == 0.0
    # the legs keep their world rotation under the pelvis's swing (motionstyle.sway.LegsUnderPelvis):
    # on the CMU-style input the feet cross 0.065 body heights, 0.063 before (the refusal is at 0.1)
    assert figures["leg_crossing"] <= 1.5 * max(source["leg_crossing"], reference["leg_crossing"]) + 0.015
    for key in ("shoulder_twist", "trunk_lean"):
        low, high = sorted((source[key], reference[key]))
        assert low - 1.0 <= figures[key] <= high + 1.0, (key, figures[key], low, high)
    assert thigh_flips(output) < 20.0


@pytest.mark.parametrize("feet", ["root", "ik"])
@pytest.mark.parametrize("theirs", ["bandai", "cmu"])
def test_knees_bend_forwards_on_an_a_pose_rig(feet, theirs, clips, outputs):
    """On the A-pose rig with its own joint frames both foot clean-ups keep every knee bending
    the input's way, and no thigh flips about its bone from one frame to the next."""
    output = outputs["aalto", theirs] if feet == "root" else styled(clips["aalto"][0], clips[theirs][1], feet=feet)
    posture = measure_posture(output)
    assert posture.knee_backwards is not None and not posture.knee_backwards.any()
    assert thigh_flips(output) < 20.0


def test_evaluate_reports_the_posture(clips, outputs, tmp_path, capsys):
    """The figures the self-check compares, for output, input and reference, each on its own rig."""
    source, reference = clips["bandai"][0], clips["bandai"][1]
    output = outputs["bandai", "bandai"]
    summary = evaluate(source, reference, output).summary()
    up = up_axis(source)
    assert summary["posture"] == measure_posture(output, up).summary()
    assert summary["posture_before"] == measure_posture(source, up).summary()
    assert summary["posture_reference"] == measure_posture(reference).summary()
    for name, clip in (("in.bvh", source), ("ref.bvh", reference), ("out.bvh", output)):
        ms.write_bvh(clip, tmp_path / name)
    assert main(["evaluate", *(str(tmp_path / n) for n in ("in.bvh", "ref.bvh", "out.bvh"))]) == 0
    text = capsys.readouterr().out
    assert "knees back" in text and "(reference)" in text
    line = next(row for row in text.splitlines() if row.strip().startswith("out.bvh") and "%" in row)
    assert f"{summary['posture']['shoulder_twist']:.2f}" in line


def test_evaluate_aligns_a_reference_of_another_rig(clips, outputs):
    """Against the proud walk of the CMU-style rig, the walk styled with it scores as the walk
    styled on the input's own rig scores against its own proud walk (by names alone, three joints
    in the wrong frames, it scored 8x further)."""
    source = clips["bandai"][0]
    across = evaluate(source, clips["cmu"][1], outputs["bandai", "cmu"]).summary()
    same = evaluate(source, clips["bandai"][1], outputs["bandai", "bandai"]).summary()
    assert len(evaluate(source, clips["cmu"][1], outputs["bandai", "cmu"]).joints) >= 20
    assert across["style_distance"] < 1.5 * same["style_distance"]
    assert across["style_distance"] < 0.5 * across["style_distance_before"]
    assert across["posture_reference"] == measure_posture(clips["cmu"][1]).summary()


@pytest.mark.parametrize("rig", ["apart", "cmu", "aalto"])
def test_the_root_speed_in_body_heights_is_the_same_on_every_rig(rig, clips):
    """The content check's speed divides by the body's height: the rest pose's was 100 cm on
    Bandai-Namco's rig, 25 on the CMU-style one (a rest from a first pose), so one walk went 1.25
    body heights/s on one rig and 4.96 on the other; the posed body is as tall on all."""
    def speed(clip: ms.Motion) -> float:
        found = root_speed(clip.skeleton, clip.chunks(), clip.frame_time)
        assert found is not None
        return found

    assert speed(clips[rig][0]) == pytest.approx(speed(clips["bandai"][0]), rel=0.05)


def test_evaluate_measures_a_joint_both_sources_hold_still_against_a_still_joint(clips, outputs):
    """The CMU-style input's ``LHipJoint`` holds a constant roll in input and reference; the output
    moves it (the legs under the pelvis's roll). Against round-off its jitter ratio was 4e13."""
    found = evaluate(clips["cmu"][0], clips["cmu"][1], outputs["cmu", "cmu"])
    k = found.joints.index("LHipJoint")
    assert 1.0 < found.jitter_ratio[k] < 100.0 and found.jitter_vs_sources[k] < 100.0


def _bent_backwards(walk: ms.Motion, knee: str) -> ms.Motion:
    """``walk`` with ``knee``'s rotation mirrored across the leg's plane: it folds the other way."""
    values = np.array(walk.channels)
    start = walk.skeleton.channel_starts[walk.skeleton.index(knee)]
    columns = [start + k for k, c in enumerate(walk.skeleton.channels[walk.skeleton.index(knee)])
               if c.endswith("rotation")]
    values[:, columns] = -values[:, columns]
    return walk.with_channels(values)


def test_a_styled_body_that_breaks_where_its_sources_do_not_is_named(neutral_walk):
    ours = measure_posture(neutral_walk)
    broken = measure_posture(_bent_backwards(neutral_walk, "LowerLeg_L"))
    assert broken_body(ours, [ours]) == []
    found = broken_body(broken, [ours])
    assert len(found) == 1 and found[0].startswith("the left knee bent backwards in")
    assert broken_body(broken, [ours, broken]) == []  # a source that folds so: its style


@pytest.mark.parametrize("content", ["walk", "bye", "walk-left"])
def test_every_shared_style_gives_an_unbroken_body_by_default(content):
    source = ms.read_bvh(bandai(f"{content}_normal_001"))
    for style in ("angry", "proud", "sad", "giant", "chimpira"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ms.MotionStyleWarning)
            ms.StyleTransfer().fit(source, ms.read_bvh(bandai(f"{content}_{style}_001")))  # raises if broken
