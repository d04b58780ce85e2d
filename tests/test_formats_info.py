"""`motionstyle info`: a BVH clip or a style model, as text or JSON."""

from __future__ import annotations

import json

import pytest
from conftest import bandai
from make_fixtures import cmu_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main


def info_json(capsys, path) -> dict:
    assert main(["info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_of_a_real_clip(capsys):
    path = bandai("walk_normal_001")
    info = info_json(capsys, path)
    clip = ms.read_bvh(path)
    assert info["file"] == str(path) and info["format"] == "bvh"
    assert (info["frames"], info["frame_time"], info["frame_time_text"]) == (195, 0.0333333, "0.0333333")
    assert info["fps"] == pytest.approx(30.0, abs=1e-3) and info["channels"] == 132
    assert [j["name"] for j in info["joints"]] == list(clip.skeleton.names)
    hips, spine = info["joints"][1], info["joints"][2]
    assert info["joints"][0]["parent"] is None and hips["parent"] == "joint_Root" and spine["parent"] == "Hips"
    assert hips["channels"] == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    assert hips["rotation_order"] == "ZXY" and hips["offset"] == [0.0, 93.9241, -3.0] and hips["end_site"] is None
    assert info["joints"][5]["name"] == "Head" and info["joints"][5]["end_site"] == [0.0, 0.0, 0.0]
    assert info["groups"]["left-leg"] == ["UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"]
    groups = ms.BodyGroups.from_skeleton(clip.skeleton).groups
    assert info["groups"] == {g: [clip.skeleton.names[j] for j in members] for g, members in groups.items()
                              if g != "all"}


def test_json_of_a_clip_without_rotations_or_groups(tmp_path, capsys):
    skel = ms.Skeleton(("Marker",), [-1], [[0, 0, 0]], (("Xposition", "Yposition", "Zposition"),), (None,))
    ms.write_bvh(ms.Motion(skel, [[1.0, 2.0, 3.0]], 0.5), tmp_path / "marker.bvh")
    info = info_json(capsys, tmp_path / "marker.bvh")
    assert info["joints"] == [{"name": "Marker", "role": None, "parent": None,
                               "channels": ["Xposition", "Yposition", "Zposition"],
                               "rotation_order": None, "offset": [0.0, 0.0, 0.0], "end_site": None}]
    assert (info["frames"], info["fps"], info["duration"]) == (1, 2.0, 0.5)


def test_a_style_model_as_text_and_json(tmp_path, capsys):
    clips = [random_motion(cmu_skeleton(), 60, seed=k) for k in (1, 2)]
    model = ms.fit_style_model(clips, ["proud_1.bvh", "proud_2.bvh"])
    ms.save_style_model(model, tmp_path / "proud.style")
    assert main(["info", str(tmp_path / "proud.style")]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[0] == f"{tmp_path / 'proud.style'}: style model, 2 clip(s), 120 frames"
    assert text[1] == "  clips: proud_1.bvh, proud_2.bvh"
    assert text[2].startswith("  spaces: euler, rotvec") and "parented" not in text[2]
    assert text[3] == "  rig: kept, with its rest (aligns onto other rigs)"
    assert text[4].startswith("  tempo: ") and text[5] == "29 joints:" and text[6] == "  Hips  order ZXY"
    info = info_json(capsys, tmp_path / "proud.style")
    assert info["format"] == "style model" and info["clips"] == ["proud_1.bvh", "proud_2.bvh"]
    assert info["frames"] == 120 and info["spaces"][:2] == ["euler", "rotvec"] and info["pelvis"] == model.pelvis
    assert info["rig"] is True and info["aligns"] is True
    assert info["joints"][0] == {"name": "Hips", "rotation_order": "ZXY"} and len(info["joints"]) == 29


def test_a_damaged_model_is_one_error_line(tmp_path, capsys):
    (tmp_path / "bad.style").write_bytes(b"PK\x03\x04 not really")
    assert main(["info", str(tmp_path / "bad.style"), "--json"]) == 2
    err = capsys.readouterr()
    assert err.out == "" and err.err.startswith(f"motionstyle: error: {tmp_path / 'bad.style'}: ")


def test_info_names_each_joints_role_on_two_rigs(tmp_path, capsys):
    assert main(["info", str(bandai("walk_normal_001"))]) == 0
    text = capsys.readouterr().out
    assert "Shoulder_L  (left_clavicle)" in text and "UpperLeg_R  (right_thigh)" in text
    cmu = tmp_path / "cmu.bvh"
    ms.write_bvh(random_motion(cmu_skeleton(), n_frames=5), cmu)
    assert main(["info", str(cmu), "--json"]) == 0
    roles = {j["name"]: j["role"] for j in json.loads(capsys.readouterr().out)["joints"]}
    assert roles["LeftShoulder"] == "left_clavicle" and roles["LeftArm"] == "left_upper_arm"
    assert roles["LHipJoint"] == "left_hip" and roles["LeftUpLeg"] == "left_thigh"
