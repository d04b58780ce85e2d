"""Joint roles on the naming schemes of common rigs, sides of unnamed rigs facing any way, and
pairing joints across rigs (names, spellings, roles, user maps)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from make_fixtures import cmu_skeleton, tree_skeleton
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.groups import BodyGroups
from motionstyle.io import parse_bvh
from motionstyle.roles import ROLES, JointRoles, match_joints, normalize_name, read_joint_map

# Rest-pose bone of each part (Y-up, facing +Z, left at +X; x is mirrored for the right side).
ARM_BONES = {"clavicle": (3, 8, 0), "upper_arm": (5, 0, 0), "forearm": (25, 0, 0), "hand": (22, 0, 0), None: (4, 0, 0)}
LEG_BONES = {"hip": (2, -2, 0), "thigh": (3, -3, 0), "shin": (0, -40, 0), "foot": (0, -40, 0), "toe": (0, -5, 12),
             None: (0, 0, 4)}
SIDE_WORDS = {"left": {"Side": "Left", "S": "L", "s": "l"}, "right": {"Side": "Right", "S": "R", "s": "r"}}


def humanoid(scheme: dict) -> tuple[ms.Skeleton, dict[str, str | None]]:
    """A T-pose skeleton in a naming scheme, and the role each joint should get.

    ``scheme``: ``root`` (a name or None), ``pelvis``, ``spine`` and ``head`` (lists of
    (name, role) from the pelvis up), ``arm`` and ``leg`` (lists of (name template, part) from
    the body out; ``{Side}``, ``{S}``, ``{s}`` spell the side), and optionally ``arms_on`` and
    ``legs_on``: the joints the limbs hang from (default the last spine joint and the pelvis).
    """
    spec, roles = [], {}
    if scheme.get("root"):
        spec.append((scheme["root"], None, (0, 0, 0)))
        roles[scheme["root"]] = "root"
    spec.append((scheme["pelvis"], scheme.get("root"), (0, 100, 0)))
    roles[scheme["pelvis"]] = "pelvis"
    parent = scheme["pelvis"]
    chain = []
    for name, role in scheme["spine"] + scheme["head"]:
        chain.append((name, parent, (0, 10, 0)))
        roles[name] = role
        parent = name
    arms_on = scheme.get("arms_on", scheme["spine"][-1][0])
    legs_on = scheme.get("legs_on", scheme["pelvis"])
    limbs = []
    for side, words in SIDE_WORDS.items():
        for kind, bones, on in (("arm", ARM_BONES, arms_on), ("leg", LEG_BONES, legs_on)):
            parent, mirror = on, np.array([1 if side == "left" else -1, 1, 1])
            for template, part in scheme[kind]:
                name = template.format(**words)
                bone = bones[part]
                if kind == "arm" and part == "upper_arm" and parent == on:  # no clavicle: from the chest
                    bone = np.add(ARM_BONES["clavicle"], bone)
                if kind == "leg" and part == "thigh" and parent == on:  # no hip bone: from the pelvis
                    bone = np.add(LEG_BONES["hip"], bone)
                limbs.append((name, parent, tuple(mirror * bone)))
                roles[name] = f"{side}_{part}" if part else None
                parent = name
    # depth-first file order: each joint right after the joints before it in its own chain
    rows = spec + chain + limbs
    order: list[tuple] = []

    def emit(name: str | None) -> None:
        for row in rows:
            if row[1] == name:
                order.append(row)
                emit(row[0])

    emit(None)
    return tree_skeleton(order), roles


CMU = dict(pelvis="Hips", spine=[("LowerBack", "spine"), ("Spine", "spine1"), ("Spine1", "chest")],
           head=[("Neck", "neck"), ("Neck1", "neck1"), ("Head", "head")],
           arm=[("{Side}Shoulder", "clavicle"), ("{Side}Arm", "upper_arm"), ("{Side}ForeArm", "forearm"),
                ("{Side}Hand", "hand"), ("{Side}FingerBase", None), ("{Side}HandIndex1", None)],
           leg=[("{S}HipJoint", "hip"), ("{Side}UpLeg", "thigh"), ("{Side}Leg", "shin"), ("{Side}Foot", "foot"),
                ("{Side}ToeBase", "toe")])
BANDAI_LIMBS = dict(arm=[("Shoulder_{S}", "clavicle"), ("UpperArm_{S}", "upper_arm"), ("LowerArm_{S}", "forearm"),
                         ("Hand_{S}", "hand")],
                    leg=[("UpperLeg_{S}", "thigh"), ("LowerLeg_{S}", "shin"), ("Foot_{S}", "foot"),
                         ("Toes_{S}", "toe")])
CMU_LEG = [("{Side}UpLeg", "thigh"), ("{Side}Leg", "shin"), ("{Side}Foot", "foot"), ("{Side}ToeBase", "toe")]
SHORT_BODY = dict(pelvis="Hips", spine=[("Spine", "spine"), ("Spine1", "chest")],
                  head=[("Neck", "neck"), ("Head", "head")])


def biped(sep: str) -> dict:
    """3ds Max Biped names with ``sep`` between the words (Blender turns the spaces into ``_``)."""
    def b(*words: str) -> str:
        return sep.join(("Bip01",) + words)

    return dict(root="Bip01", pelvis=b("Pelvis"), spine=[(b("Spine"), "spine"), (b("Spine1"), "chest")],
                head=[(b("Neck"), "neck"), (b("Head"), "head"), (b("HeadNub"), None)],
                arms_on=b("Neck"), legs_on=b("Spine"),
                arm=[(b("{S}", "Clavicle"), "clavicle"), (b("{S}", "UpperArm"), "upper_arm"),
                     (b("{S}", "Forearm"), "forearm"), (b("{S}", "Hand"), "hand"), (b("{S}", "Finger0"), None)],
                leg=[(b("{S}", "Thigh"), "thigh"), (b("{S}", "Calf"), "shin"), (b("{S}", "Foot"), "foot"),
                     (b("{S}", "Toe0"), "toe"), (b("{S}", "Toe0Nub"), None)])


SCHEMES = {
    "cmu-bvh": CMU,
    "cmu-asf": dict(pelvis="root", spine=[("lowerback", "spine"), ("upperback", "spine1"), ("thorax", "chest")],
                    head=[("lowerneck", "neck"), ("upperneck", "neck1"), ("head", "head")],
                    arm=[("{s}clavicle", "clavicle"), ("{s}humerus", "upper_arm"), ("{s}radius", "forearm"),
                         ("{s}wrist", "hand"), ("{s}hand", None), ("{s}fingers", None)],
                    leg=[("{s}hipjoint", "hip"), ("{s}femur", "thigh"), ("{s}tibia", "shin"), ("{s}foot", "foot"),
                         ("{s}toes", "toe")]),
    "mixamo": dict(pelvis="mixamorig:Hips",
                   spine=[("mixamorig:Spine", "spine"), ("mixamorig:Spine1", "spine1"), ("mixamorig:Spine2", "chest")],
                   head=[("mixamorig:Neck", "neck"), ("mixamorig:Head", "head"), ("mixamorig:HeadTop_End", None)],
                   arm=[("mixamorig:{Side}Shoulder", "clavicle"), ("mixamorig:{Side}Arm", "upper_arm"),
                        ("mixamorig:{Side}ForeArm", "forearm"), ("mixamorig:{Side}Hand", "hand"),
                        ("mixamorig:{Side}HandIndex1", None)],
                   leg=[(f"mixamorig:{name}", part) for name, part in CMU_LEG] + [("mixamorig:{Side}Toe_End", None)]),
    "bandai-namco": dict(root="joint_Root", pelvis="Hips", spine=[("Spine", "spine"), ("Chest", "chest")],
                         head=[("Neck", "neck"), ("Head", "head")], **BANDAI_LIMBS),
    "aalto": dict(SHORT_BODY, leg=CMU_LEG,
                  arm=[("{Side}Shoulder", "upper_arm"), ("{Side}ForeArm", "forearm"), ("{Side}Hand", "hand")]),
    "vicon": dict(SHORT_BODY,
                  arm=[("{Side}Collar", "clavicle"), ("{Side}Shoulder", "upper_arm"), ("{Side}Elbow", "forearm"),
                       ("{Side}Wrist", "hand")],
                  leg=[("{Side}Hip", "thigh"), ("{Side}Knee", "shin"), ("{Side}Ankle", "foot"), ("{Side}Toe", "toe")]),
    "daz-poser": dict(pelvis="hip", spine=[("abdomen", "spine"), ("chest", "chest")],
                      head=[("neck", "neck"), ("head", "head")],
                      arm=[("{s}Collar", "clavicle"), ("{s}Shldr", "upper_arm"), ("{s}ForeArm", "forearm"),
                           ("{s}Hand", "hand")],
                      leg=[("{s}Buttock", "hip"), ("{s}Thigh", "thigh"), ("{s}Shin", "shin"), ("{s}Foot", "foot")]),
    "3ds-max-biped": biped(" "),
    "blender-biped": biped("_"),
    "xsens": dict(pelvis="Pelvis", spine=[("L5", "spine"), ("L3", "spine1"), ("T12", "spine2"), ("T8", "chest")],
                  head=[("Neck", "neck"), ("Head", "head")],
                  arm=[("{Side}Shoulder", "clavicle"), ("{Side}UpperArm", "upper_arm"), ("{Side}ForeArm", "forearm"),
                       ("{Side}Hand", "hand")],
                  leg=[("{Side}UpperLeg", "thigh"), ("{Side}LowerLeg", "shin"), ("{Side}Foot", "foot"),
                       ("{Side}Toe", "toe")]),
    "blender-dot-sides": dict(pelvis="hips", spine=[("spine", "spine"), ("chest", "chest")],
                              head=[("neck", "neck"), ("head", "head")],
                              arm=[("shoulder.{S}", "clavicle"), ("upper_arm.{S}", "upper_arm"),
                                   ("forearm.{S}", "forearm"), ("hand.{S}", "hand")],
                              leg=[("thigh.{S}", "thigh"), ("shin.{S}", "shin"), ("foot.{S}", "foot"),
                                   ("toe.{S}", "toe")]),
    "unreal-underscore-l": dict(pelvis="pelvis",
                                spine=[("spine_01", "spine"), ("spine_02", "spine1"), ("spine_03", "chest")],
                                head=[("neck_01", "neck"), ("head", "head")],
                                arm=[("clavicle_{s}", "clavicle"), ("upperarm_{s}", "upper_arm"),
                                     ("upperarm_twist_01_{s}", None), ("lowerarm_{s}", "forearm"),
                                     ("hand_{s}", "hand")],
                                leg=[("thigh_{s}", "thigh"), ("calf_{s}", "shin"), ("foot_{s}", "foot"),
                                     ("ball_{s}", "toe")]),
    "motionbuilder-prefix": dict(pelvis="Character1_Hips",
                                 spine=[("Character1_Spine", "spine"), ("Character1_Spine1", "chest")],
                                 head=[("Character1_Neck", "neck"), ("Character1_Head", "head")],
                                 arm=[("Character1_{Side}Shoulder", "clavicle"), ("Character1_{Side}Arm", "upper_arm"),
                                      ("Character1_{Side}ForeArm", "forearm"), ("Character1_{Side}Hand", "hand")],
                                 leg=[(f"Character1_{name}", part) for name, part in CMU_LEG]),
}


def expected(roles: dict[str, str | None]) -> dict[str, str]:
    return {name: role for name, role in roles.items() if role is not None}


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_roles_of_each_naming_scheme(scheme):
    skeleton, roles = humanoid(SCHEMES[scheme])
    assert JointRoles.from_skeleton(skeleton).role_of == expected(roles)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_roles_agree_with_the_topology(scheme):
    """A joint in a leg gets a leg role of its side, in an arm an arm role, never the other."""
    skeleton, _ = humanoid(SCHEMES[scheme])
    groups = BodyGroups.from_skeleton(skeleton).groups
    found = JointRoles.from_skeleton(skeleton)
    assert set(found.role_of.values()) <= set(ROLES)
    for side in ("left", "right"):
        for kind, parts in (("arm", {"clavicle", "upper_arm", "forearm", "hand"}),
                            ("leg", {"hip", "thigh", "shin", "foot", "toe"})):
            members = {skeleton.names[j] for j in groups[f"{side}-{kind}"]}
            limb_roles = {f"{side}_{p}" for p in parts}
            assert {n for n, r in found.role_of.items() if r in limb_roles} <= members
            assert all(found.role_of.get(n) in limb_roles | {None} for n in members)


def test_roles_from_a_bvh_text_with_spaces_in_names():
    skeleton, roles = humanoid(SCHEMES["3ds-max-biped"])
    text = (skeleton.to_hierarchy_text() + "MOTION\nFrames: 1\nFrame Time: 0.0333333\n"
            + " ".join(["0"] * skeleton.n_channels) + "\n")
    read = parse_bvh(text.encode()).skeleton
    assert read.names == skeleton.names and "Bip01 L Thigh" in read
    assert JointRoles.from_skeleton(read).role_of == expected(roles)


def test_twist_helpers_and_end_joints_get_no_role():
    scheme = dict(SCHEMES["daz-poser"], arm=[("{s}Collar", "clavicle"), ("{s}ShldrBend", "upper_arm"),
                                             ("{s}ShldrTwist", None), ("{s}ForearmBend", "forearm"),
                                             ("{s}ForearmTwist", None), ("{s}Hand", "hand")])
    skeleton, roles = humanoid(scheme)
    assert JointRoles.from_skeleton(skeleton).role_of == expected(roles)


def test_shoulder_is_the_clavicle_or_the_upper_arm_by_the_chain():
    cmu, _ = humanoid(SCHEMES["cmu-bvh"])
    aalto, _ = humanoid(SCHEMES["aalto"])
    assert JointRoles.from_skeleton(cmu).role_of["LeftShoulder"] == "left_clavicle"
    assert JointRoles.from_skeleton(aalto).role_of["LeftShoulder"] == "left_upper_arm"
    match = match_joints(aalto, cmu)
    assert match["LeftShoulder"] == "LeftArm" and match.how["LeftShoulder"] == "role"
    assert match["LeftForeArm"] == "LeftForeArm" and "LeftShoulder" not in match.pairs.values()


def test_the_repository_fixtures_and_the_real_data(neutral_walk):
    cmu = JointRoles.from_skeleton(cmu_skeleton())
    assert cmu.joint_of["left_hip"] == "LHipJoint" and cmu.joint_of["chest"] == "Spine1"
    bandai = JointRoles.from_skeleton(neutral_walk.skeleton)
    assert bandai.role_of["joint_Root"] == "root" and bandai.role_of["Shoulder_L"] == "left_clavicle"
    assert len(bandai.role_of) == neutral_walk.skeleton.n_joints
    assert JointRoles.from_skeleton(neutral_walk.skeleton) is bandai  # found once per skeleton


# ---------------------------------------------------------------------------- sides
def turned(skeleton: ms.Skeleton, matrix: np.ndarray, anonymous: bool = True) -> ms.Skeleton:
    """The skeleton with every offset turned by ``matrix``, joints renamed J0, J1, ..."""
    ends = tuple(None if e is None else matrix @ e for e in skeleton.end_sites)
    names = tuple(f"J{j}" for j in range(skeleton.n_joints)) if anonymous else skeleton.names
    return dataclasses.replace(skeleton, names=names, offsets=skeleton.offsets @ matrix.T, end_sites=ends,
                               hierarchy_text=None)


FACINGS = {  # rotation from the Y-up, +Z facing rig; its up and forward afterwards
    "y-up +z": (np.eye(3), (0, 1, 0), (0, 0, 1)),
    "y-up -z": (Rotation.from_euler("y", 180, degrees=True).as_matrix(), (0, 1, 0), (0, 0, -1)),
    "y-up +x": (Rotation.from_euler("y", 90, degrees=True).as_matrix(), (0, 1, 0), (1, 0, 0)),
    "y-up -x": (Rotation.from_euler("y", -90, degrees=True).as_matrix(), (0, 1, 0), (-1, 0, 0)),
    "z-up -y": (Rotation.from_euler("x", 90, degrees=True).as_matrix(), (0, 0, 1), (0, -1, 0)),
    "z-up +y": (Rotation.from_euler("xz", [90, 180], degrees=True).as_matrix(), (0, 0, 1), (0, 1, 0)),
    "z-up +x": (Rotation.from_euler("xz", [90, 90], degrees=True).as_matrix(), (0, 0, 1), (1, 0, 0)),
}


@pytest.mark.parametrize("facing", list(FACINGS))
@pytest.mark.parametrize("scheme", ["cmu-bvh", "bandai-namco", "xsens"])
def test_sides_of_unnamed_rigs_facing_any_way(scheme, facing):
    matrix, up, forward = FACINGS[facing]
    named, _ = humanoid(SCHEMES[scheme])
    unnamed = turned(named, matrix)
    groups = BodyGroups.from_skeleton(unnamed)
    np.testing.assert_allclose(groups.rest_up, up, atol=1e-12)
    np.testing.assert_allclose(groups.rest_forward, forward, atol=1e-12)
    assert groups.groups == BodyGroups.from_skeleton(named).groups
    by_index = {named.index(n): r for n, r in JointRoles.from_skeleton(named).role_of.items()}
    assert {unnamed.index(n): r for n, r in JointRoles.from_skeleton(unnamed).role_of.items()} == by_index


def test_spread_legs_do_not_turn_forward():
    skeleton, _ = humanoid(CMU)
    offsets = np.array(skeleton.offsets)
    for name, angle in (("LeftUpLeg", 30), ("RightUpLeg", -30)):
        turn = Rotation.from_euler("z", angle, degrees=True)
        for j in skeleton.subtree(skeleton.index(name))[1:]:
            offsets[j] = turn.apply(offsets[j])
    legs = turned(dataclasses.replace(skeleton, offsets=offsets), np.eye(3))
    groups = BodyGroups.from_skeleton(legs)
    np.testing.assert_allclose(groups.rest_forward, (0, 0, 1), atol=1e-12)
    assert groups.groups == BodyGroups.from_skeleton(skeleton).groups


# ---------------------------------------------------------------------------- names and pairs
@pytest.mark.parametrize("a, b", [("Bip01 L Thigh", "Bip01_L_Thigh"), ("mixamorig:LeftArm", "LeftArm"),
                                  ("thigh.L", "Thigh_L"), ("Character1_LeftHand", "LeftHand"),
                                  ("UpperArm_L", "LeftUpperArm"), ("hand_l", "LHand")])
def test_spellings_that_normalize_alike(a, b):
    assert normalize_name(a) == normalize_name(b)


@pytest.mark.parametrize("a, b", [("LeftArm", "RightArm"), ("L5", "L3"), ("Spine", "Spine1"),
                                  ("LeftArm", "LeftForeArm")])
def test_spellings_that_differ(a, b):
    assert normalize_name(a) != normalize_name(b)


def test_exact_names_then_spellings_then_roles(neutral_walk):
    cmu, _ = humanoid(CMU)
    match = match_joints(neutral_walk.skeleton, cmu)
    assert match.how["Hips"] == "name" and match.how["Hand_L"] == "normalized" and match.how["UpperArm_L"] == "role"
    assert match["Spine"] == "LowerBack" and match["Chest"] == "Spine1"  # not CMU's Spine, the second spine joint
    assert match["UpperLeg_R"] == "RightUpLeg" and match["Toes_L"] == "LeftToeBase"
    assert match.unmatched == {"joint_Root": "root"} and match.coverage() == 1.0
    roles_in, roles_ref = match.input_roles.role_of, match.reference_roles.role_of
    assert all(roles_in[a] == roles_ref[b] for a, b in match.items())
    assert match.coverage(["joint_Root", "Hips"]) == 0.5 and match.coverage([]) == 1.0


def test_same_names_with_other_roles_are_not_paired():
    """The chains of two rigs disagree about what ``LeftShoulder`` is: names do not decide."""
    cmu, _ = humanoid(CMU)
    aalto, _ = humanoid(SCHEMES["aalto"])
    match = match_joints(cmu, aalto)
    assert "LeftShoulder" not in match and match.unmatched["LeftShoulder"] == "left_clavicle"
    assert match["LeftArm"] == "LeftShoulder"


def test_unnamed_joints_pair_by_name_only_without_roles():
    skeleton, _ = humanoid(CMU)
    match = match_joints(skeleton, skeleton)
    assert match["LeftHandIndex1"] == "LeftHandIndex1" and match.coverage(skeleton.names) == 1.0


def test_the_user_map_overrides_everything(neutral_walk):
    cmu, _ = humanoid(CMU)
    match = match_joints(neutral_walk.skeleton, cmu, {"Spine": "Spine", "Chest": "", "joint_Root": "Hips"})
    assert match["Spine"] == "Spine" and match.how["Spine"] == "map" and match["joint_Root"] == "Hips"
    assert "Chest" not in match and "Hips" not in match  # unpaired on request; CMU's Hips is taken
    assert match["Neck"] == "Neck"


@pytest.mark.parametrize("joint_map, message", [
    ({"Tail": "Hips"}, "joint map: no joint 'Tail' in the input skeleton"),
    ({"Hips": "Tail"}, "joint map: no joint 'Tail' in the reference skeleton"),
    ({"Hips": "Hips", "Spine": "Hips"}, "'Hips' and 'Spine' both map to 'Hips'"),
])
def test_bad_user_maps(neutral_walk, joint_map, message):
    with pytest.raises(ms.SkeletonError, match=message):
        match_joints(neutral_walk.skeleton, cmu_skeleton(), joint_map)


def test_read_joint_maps(tmp_path, neutral_walk):
    toml = tmp_path / "map.toml"
    toml.write_text('"mixamorig:LeftArm" = "UpperArm_L"\nHips = "Hips"\nTail = ""\n')
    assert read_joint_map(toml) == {"mixamorig:LeftArm": "UpperArm_L", "Hips": "Hips", "Tail": ""}
    js = tmp_path / "map.json"
    js.write_text(json.dumps({"Spine": "LowerBack"}))
    assert read_joint_map(js, neutral_walk.skeleton, cmu_skeleton()) == {"Spine": "LowerBack"}


@pytest.mark.parametrize("name, text, error, message", [
    ("map.toml", "Hips = ", ms.InputError, r"map\.toml: not valid TOML"),
    ("map.json", "{", ms.InputError, r"map\.json: not valid JSON"),
    ("map.json", "[1, 2]", ms.InputError, r"map\.json: a joint map is a table"),
    ("map.toml", "Hips = 3", ms.InputError, r"map\.toml: joint 'Hips' must map to a joint name \(a string\), not int"),
    ("map.yaml", "Hips: Hips", ms.InputError, r"map\.yaml: a joint map is a \.toml or \.json file"),
    ("map.toml", 'Tail = "Hips"', ms.SkeletonError, r"map\.toml: no joint 'Tail' in the input skeleton"),
    ("map.toml", 'Hips = "Pelvis"', ms.SkeletonError, r"map\.toml: no joint 'Pelvis' in the reference skeleton"),
])
def test_joint_map_errors_name_the_file(tmp_path, neutral_walk, name, text, error, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(error, match=message):
        read_joint_map(path, neutral_walk.skeleton, cmu_skeleton())


def test_a_missing_joint_map_file(tmp_path):
    with pytest.raises(ms.InputError, match=r"missing\.json: cannot read the joint map"):
        read_joint_map(tmp_path / "missing.json")


def test_a_json_map_naming_a_joint_twice_is_refused_and_map_errors_name_the_file(tmp_path, neutral_walk):
    twice = tmp_path / "twice.json"
    twice.write_text('{"UpperArm_L": "LeftArm", "UpperArm_L": "RightArm"}')
    with pytest.raises(ms.InputError, match=r"twice\.json: not valid JSON: joint 'UpperArm_L' is mapped twice"):
        read_joint_map(twice)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('"NoSuch" = "Hips"\n')
    joint_map = read_joint_map(unknown)
    with pytest.raises(ms.SkeletonError, match=r"joint map .*unknown\.toml: no joint 'NoSuch' in the input skeleton"):
        match_joints(neutral_walk.skeleton, neutral_walk.skeleton, joint_map)
    with pytest.raises(ms.InputError, match=r"folder\.json: cannot read the joint map: Is a directory"):
        (tmp_path / "folder.json").mkdir()
        read_joint_map(tmp_path / "folder.json")
