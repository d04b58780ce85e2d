"""NumPy export: the documented layout, an exact read back, the CLI command, clean errors."""

from __future__ import annotations

import pickle
import zipfile

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.fk import forward_kinematics
from motionstyle.io.npz import motion_arrays, read_npz, write_npz
from motionstyle.rotations import euler_to_quat

LAYOUT = {"format", "format_version", "channels", "channel_names", "channel_joints", "frame_time",
          "frame_time_text", "joint_names", "parents", "offsets", "rotation_orders", "has_end_site", "end_sites",
          "quaternions", "positions", "end_positions"}


def position_only_root() -> ms.Motion:
    skel = ms.Skeleton(("Root", "Arm"), np.array([-1, 0]), np.array([[0.0, 0, 0], [1.0, 2, 3]]),
                       (("Xposition", "Yposition", "Zposition"), ("Yrotation", "Xrotation", "Zrotation")),
                       (None, np.array([0.0, 1.0, 0.0])))
    values = np.zeros((2, 6))
    values[:, 3] = [0.0, 90.0]  # Yrotation of "Arm"
    return ms.Motion(skel, values, 0.125)


def test_export_of_a_real_file_has_the_documented_layout(neutral_walk, tmp_path):
    write_npz(neutral_walk, tmp_path / "walk.npz")
    with np.load(tmp_path / "walk.npz", allow_pickle=False) as data:
        assert set(data.files) == LAYOUT
        arrays = {key: data[key] for key in data.files}
    skel = neutral_walk.skeleton
    assert str(arrays["format"]) == "motionstyle.motion" and int(arrays["format_version"]) == 1
    assert np.array_equal(arrays["channels"], neutral_walk.channels)
    assert arrays["channel_names"].tolist() == [c for chans in skel.channels for c in chans]
    assert arrays["channel_joints"].tolist() == [j for j, chans in enumerate(skel.channels) for _ in chans]
    assert arrays["joint_names"].tolist() == list(skel.names)
    assert arrays["parents"].tolist() == skel.parents.tolist()
    assert np.array_equal(arrays["offsets"], skel.offsets)
    assert float(arrays["frame_time"]) == neutral_walk.frame_time and str(arrays["frame_time_text"]) == "0.0333333"
    assert arrays["rotation_orders"].tolist() == ["ZXY"] * 22
    assert arrays["has_end_site"].sum() == 5 and arrays["end_positions"].shape == (195, 5, 3)
    quats = euler_to_quat(neutral_walk.rotations(), ("ZXY",) * 22)
    assert np.array_equal(arrays["quaternions"], quats)
    pose = forward_kinematics(neutral_walk)
    assert np.array_equal(arrays["positions"], pose.positions[:, :22])
    assert np.array_equal(arrays["end_positions"], pose.positions[:, 22:])


def test_quaternions_are_scalar_last_and_identity_without_rotation_channels():
    arrays = motion_arrays(position_only_root())
    assert np.array_equal(arrays["quaternions"][:, 0], [[0, 0, 0, 1], [0, 0, 0, 1]])
    assert np.allclose(arrays["quaternions"][1, 1], [0, np.sqrt(0.5), 0, np.sqrt(0.5)])
    assert arrays["rotation_orders"].tolist() == ["", "YXZ"]
    assert np.allclose(arrays["positions"][1], [[0, 0, 0], [1, 2, 3]])
    assert np.allclose(arrays["end_positions"][1], [[1, 3, 3]])  # the End Site is not turned by a Y rotation


def test_read_back_is_exact_and_writes_the_same_bvh(neutral_walk, tmp_path):
    write_npz(neutral_walk, tmp_path / "walk.npz")
    clip = read_npz(tmp_path / "walk.npz")
    assert np.array_equal(clip.channels, neutral_walk.channels)
    assert np.array_equal(np.signbit(clip.channels), np.signbit(neutral_walk.channels))  # "-0" stays -0
    skel, original = clip.skeleton, neutral_walk.skeleton
    assert skel == original
    assert skel.names == original.names and skel.channels == original.channels
    assert np.array_equal(skel.parents, original.parents) and np.array_equal(skel.offsets, original.offsets)
    assert all((a is None) == (b is None) and (a is None or np.array_equal(a, b))
               for a, b in zip(skel.end_sites, original.end_sites))
    assert clip.frame_time == neutral_walk.frame_time and clip.frame_time_text == "0.0333333"
    ms.write_bvh(clip, tmp_path / "walk.bvh")
    again = ms.read_bvh(tmp_path / "walk.bvh")
    assert np.array_equal(again.channels, neutral_walk.channels) and again.skeleton == original
    assert again.frame_time_text == "0.0333333"


@pytest.mark.parametrize("order", ORDERS)
def test_round_trip_in_every_order_and_a_code_made_clip(order, tmp_path):
    motion = random_motion(chain_skeleton(4, order), n_frames=30, seed=1)
    write_npz(motion, tmp_path / "clip.npz")
    clip = read_npz(tmp_path / "clip.npz")
    assert np.array_equal(clip.channels, motion.channels) and clip.skeleton == motion.skeleton
    assert clip.frame_time == 1 / 30 and clip.frame_time_text is None
    other = position_only_root()
    write_npz(other, tmp_path / "other.npz")
    assert read_npz(tmp_path / "other.npz").skeleton == other.skeleton


def test_write_is_atomic_and_refuses_an_existing_file(tmp_path):
    walk = ms.demo_walk(seconds=1.0)
    out = tmp_path / "walk.npz"
    out.write_bytes(b"keep me")
    with pytest.raises(ms.OutputError, match="already exists"):
        write_npz(walk, out)
    assert out.read_bytes() == b"keep me"
    write_npz(walk, out, overwrite=True)
    assert read_npz(out).n_frames == 30
    assert [p.name for p in tmp_path.iterdir()] == ["walk.npz"]  # no temporary file left
    values = walk.channels.copy()
    values[3, 4] = np.nan
    with pytest.raises(ms.MotionError, match="refusing to write NaN"):
        write_npz(walk.with_channels(values), tmp_path / "nan.npz")
    assert not (tmp_path / "nan.npz").exists()


# ---------------------------------------------------------------------------- foreign and corrupt files
def our_arrays() -> dict[str, np.ndarray]:
    return motion_arrays(ms.demo_walk(seconds=0.5))


def save(path, **arrays) -> None:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)


def save_npy(path, array: np.ndarray) -> None:
    with open(path, "wb") as handle:
        np.save(handle, array)


def truncated(path) -> None:
    save(path, **our_arrays())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def bad_member(path) -> None:
    """A well-formed zip whose 'channels' entry is not a .npy array."""
    save(path, **our_arrays())
    with zipfile.ZipFile(path) as old:
        members = {name: old.read(name) for name in old.namelist()}
    members["channels.npy"] = b"\x93NUMPY garbage"
    with zipfile.ZipFile(path, "w") as new:
        for name, data in members.items():
            new.writestr(name, data)


def edited(**changes):
    def make(path) -> None:
        arrays = our_arrays()
        arrays.update(changes)
        save(path, **{k: v for k, v in arrays.items() if v is not None})
    return make


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_text("HIERARCHY\nROOT Hips\n"), r"walk\.npz: not an \.npz file"),
        (lambda p: p.write_bytes(pickle.dumps({"channels": [1, 2]})), r"not an \.npz file"),
        (lambda p: save_npy(p, np.zeros(3)), r"not an \.npz file"),
        (lambda p: save(p, x=np.zeros(3), y=np.ones(2)), r"walk\.npz: not a motionstyle motion file"),
        (truncated, r"walk\.npz: corrupt \.npz file"),
        (bad_member, r"walk\.npz: corrupt \.npz file"),
        (edited(channels=np.array([object()], dtype=object)), r"corrupt \.npz file \(Object arrays"),
        (edited(format_version=np.array(2)), r"format version 2; this motionstyle reads version 1"),
        (edited(parents=None), r"walk\.npz: missing entries: parents"),
        (edited(channels=np.zeros((15, 5))), r"walk\.npz: channels must have shape \(n_frames, 66\)"),
        (edited(channels=np.full((15, 66), np.nan)), r"entry 'channels' holds NaN"),
        (edited(frame_time=np.array(-1.0)), r"walk\.npz: frame time must be positive"),
        (edited(joint_names=np.arange(21)), r"entry 'joint_names' has dtype int64"),
        (edited(offsets=np.zeros((20, 3))), r"joint entries do not fit 21 joints"),
        (edited(channel_joints=np.zeros(66, dtype=np.int64)[::-1] + np.arange(66)[::-1] % 2),
         r"channel_joints must be joint indices in file order"),
        (edited(parents=np.arange(21)), r"walk\.npz: every parent must come before its child"),
        (edited(channel_names=np.array(["Wrotation"] * 66)), r"invalid channels"),
    ],
    ids=["text", "pickle", "npy", "foreign-npz", "truncated", "bad-member", "object-array", "version",
         "missing-entry", "channel-count", "nan", "frame-time", "names-dtype", "offsets-shape",
         "channel-joints-order", "parents", "channel-names"],
)
def test_foreign_or_corrupt_files_are_a_motion_error_naming_the_file(make, message, tmp_path):
    path = tmp_path / "walk.npz"
    make(path)
    with pytest.raises(ms.MotionError, match=message):
        read_npz(path)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(ms.MotionError, match="nope.npz: cannot read: no such file"):
        read_npz(tmp_path / "nope.npz")
    with pytest.raises(ms.MotionError, match="cannot read"):
        read_npz(tmp_path)


# ---------------------------------------------------------------------------- the command
def test_export_command(tmp_path, capsys):
    src = bandai("walk_normal_001")
    out = tmp_path / "walk.npz"
    assert main(["export", str(src), "-o", str(out)]) == 0
    assert "195 frames, 22 joints, 132 channels" in capsys.readouterr().err
    clip = read_npz(out)
    assert np.array_equal(clip.channels, ms.read_bvh(src).channels)
    before = out.read_bytes()
    assert main(["export", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already exists (use --force, or overwrite=True, to overwrite)" in err
    assert out.read_bytes() == before
    assert main(["export", str(bandai("walk_normal_002")), "-o", str(out), "--force"]) == 0
    assert read_npz(out).n_frames == 31


def test_export_command_user_errors_are_one_line(tmp_path, capsys):
    bvh = tmp_path / "walk.bvh"
    ms.write_bvh(ms.demo_walk(seconds=0.5), bvh)
    assert main(["export", str(bvh), "-o", str(bvh), "--force"]) == 2  # the input itself, and no export format
    assert "cannot export to '.bvh'; use .glb, .gltf or .npz" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionstyle: error:") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x.npz").exists()
