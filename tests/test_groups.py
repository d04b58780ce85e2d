"""Body-part groups found from the hierarchy on Bandai, CMU, Mixamo and unnamed skeletons."""

from __future__ import annotations

import dataclasses

import pytest
from make_fixtures import cmu_skeleton, mixamo_skeleton

import motionstyle as ms
from motionstyle.groups import BodyGroups, name_side


def names(groups: BodyGroups, group: str) -> set[str]:
    return {groups.skeleton.names[j] for j in groups.groups[group]}


def test_bandai_groups(neutral_walk):
    g = BodyGroups.from_skeleton(neutral_walk.skeleton)
    assert names(g, "root") == {"joint_Root", "Hips"}
    assert names(g, "spine") == {"Spine", "Chest"}
    assert names(g, "head") == {"Neck", "Head"}
    assert names(g, "left-arm") == {"Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L"}
    assert names(g, "right-leg") == {"UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"}
    assert names(g, "lower-body") == names(g, "left-leg") | names(g, "right-leg")
    assert names(g, "upper-body") == names(g, "spine") | names(g, "head") | names(g, "left-arm") | names(g, "right-arm")


def test_cmu_groups():
    g = BodyGroups.from_skeleton(cmu_skeleton())
    assert names(g, "root") == {"Hips"}
    assert names(g, "left-leg") == {"LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"}
    assert names(g, "spine") == {"LowerBack", "Spine", "Spine1"}
    assert names(g, "head") == {"Neck", "Neck1", "Head"}
    assert names(g, "right-arm") == {
        "RightShoulder", "RightArm", "RightForeArm", "RightHand", "RightFingerBase", "RThumb"
    }


def test_mixamo_groups():
    g = BodyGroups.from_skeleton(mixamo_skeleton())
    assert names(g, "spine") == {"mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2"}
    assert names(g, "left-leg") == {f"mixamorig:Left{n}" for n in ("UpLeg", "Leg", "Foot", "ToeBase")}
    assert names(g, "left-arm") == {f"mixamorig:Left{n}" for n in ("Shoulder", "Arm", "ForeArm", "Hand")}


def test_sides_from_offsets_when_names_say_nothing():
    skel = mixamo_skeleton()
    anonymous = dataclasses.replace(skel, names=tuple(f"J{i}" for i in range(skel.n_joints)))
    named = BodyGroups.from_skeleton(skel)
    unnamed = BodyGroups.from_skeleton(anonymous)
    for group in ("left-arm", "right-arm", "left-leg", "right-leg", "head"):
        assert unnamed.groups[group] == named.groups[group]


@pytest.mark.parametrize(
    "name, side",
    [("UpperLeg_L", "left"), ("Shoulder_R", "right"), ("LeftUpLeg", "left"), ("mixamorig:RightHand", "right"),
     ("LHipJoint", "left"), ("RThumb", "right"), ("lShldr", "left"), ("rThigh", "right"), ("Head", None),
     ("LowerBack", None), ("Spine1", None), ("Left_Right", None)],
)
def test_name_side(name, side):
    assert name_side(name) == side


def test_select_names_and_groups_and_errors():
    g = BodyGroups.from_skeleton(mixamo_skeleton())
    chosen = g.select("head,mixamorig:LeftHand")
    assert {g.skeleton.names[j] for j in chosen} == {"mixamorig:Neck", "mixamorig:Head", "mixamorig:LeftHand"}
    with pytest.raises(ms.SkeletonError, match="'Tail' is neither a joint"):
        g.select("Tail")
    with pytest.raises(ms.SkeletonError, match="no joints selected"):
        g.select(" , ")
