"""`--positions root`: BVH files that readers adding position channels to the OFFSET (three.js,
fairmotion, PyMO) or refusing them (pybvh) place exactly where our reading of the original does."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.fk import forward_kinematics
from motionstyle.io import BvhSource, write_bvh_chunks

SIX = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")


def additive_positions(motion: ms.Motion) -> np.ndarray:
    """World joint positions as three.js, fairmotion and PyMO read BVH: a joint's translation is
    its OFFSET plus its position channels (BVH semantics: the channels replace the OFFSET)."""
    skel = motion.skeleton
    n = motion.n_frames
    world: list[Rotation] = []
    points = np.zeros((n, skel.n_joints, 3))
    for j in range(skel.n_joints):
        order = skel.rotation_order(j)
        local = Rotation.from_euler(order, motion.channels[:, skel.rotation_index[j]], degrees=True) if order \
            else Rotation.identity(n)
        moved = {c.lower()[0]: motion.channels[:, skel.channel_starts[j] + i]
                 for i, c in enumerate(skel.channels[j]) if c.lower().endswith("position")}
        translation = skel.offsets[j] + np.stack([moved.get(axis, np.zeros(n)) for axis in "xyz"], axis=1)
        parent = skel.parents[j]
        world.append(local if parent < 0 else world[parent] * local)
        points[:, j] = translation if parent < 0 else points[:, parent] + world[parent].apply(translation)
    return points


def body_size(motion: ms.Motion) -> float:
    return float(np.ptp(forward_kinematics(motion[:1]).positions[0], axis=0).max())


def pelvis_under_a_moving_root(n_frames: int = 90) -> ms.Motion:
    """Position channels on every joint: a rotating root with an OFFSET, a walking pelvis below it,
    legs and a spine whose (constant) positions differ from their OFFSETs."""
    names = ("Root", "Pelvis", "Leg_L", "Foot_L", "Leg_R", "Foot_R", "Spine", "Head")
    parents = np.array([-1, 0, 1, 2, 1, 4, 1, 6])
    offsets = np.array([[5, 5, 5], [0, 90, 0], [9, -5, 0], [0, -40, 0], [-9, -5, 0], [0, -40, 0], [0, 10, 0],
                        [0, 30, 0]], float)
    ends = tuple(np.array([0.0, -5.0, 10.0]) if name.startswith("Foot") else
                 np.array([0.0, 10.0, 0.0]) if name == "Head" else None for name in names)
    skel = ms.Skeleton(names, parents, offsets, (SIX,) * len(names), ends)
    rows = random_motion(skel, n_frames, seed=3).channels.copy()
    t = np.linspace(0, 3, n_frames)
    rows[:, 0:3] = [1.0, 2.0, 3.0]  # the root: still, but turned (its random rotation)
    rows[:, 6:9] = np.stack([20 * t, 88 + 2 * np.sin(5 * t), 3 * np.cos(t)], axis=1)  # the pelvis walks
    for j in range(2, len(names)):  # constant positions, a little off the OFFSETs
        rows[:, skel.channel_starts[j] : skel.channel_starts[j] + 3] = offsets[j] + [0.25, -0.5, 0.125]
    return ms.Motion(skel, rows, 1 / 30)


def test_bandai_file_is_placed_alike_by_us_by_an_additive_reader_and_by_pybvh(tmp_path):
    pybvh = pytest.importorskip("pybvh", reason="pybvh is in the test extra")
    original = ms.read_bvh(bandai("walk_normal_001"))
    out = tmp_path / "portable.bvh"
    ms.write_bvh(original, out, positions="root")
    portable = ms.read_bvh(out)
    skel = portable.skeleton
    assert skel.channels[0] == SIX and all(c == SIX[3:] for c in skel.channels[1:])
    ours, written = forward_kinematics(original).positions, forward_kinematics(portable).positions
    n = skel.n_joints
    # every joint from the pelvis down, and every End Site, where the original puts them
    np.testing.assert_allclose(written[:, 1:], ours[:, 1:], rtol=0, atol=1e-9 * body_size(original))
    # the root (joint_Root, which has no body of its own) follows the pelvis at the pelvis' OFFSET
    np.testing.assert_allclose(written[:, 0], ours[:, 1] - skel.offsets[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(additive_positions(portable), written[:, :n], rtol=0, atol=1e-9)
    theirs = pybvh.read_bvh_file(out, world_up="+y").joint_positions()
    np.testing.assert_allclose(theirs, written[:, :n], rtol=0, atol=1e-6)  # pybvh rounds offsets to 6 decimals
    assert np.abs(additive_positions(original) - ours[:, :n]).max() > 100  # what the option is for
    # the hierarchy is edited where it changes, and the rest of the text is kept
    before, after = original.skeleton.hierarchy_text.splitlines(), skel.hierarchy_text.splitlines()
    assert len(before) == len(after)
    changed = [(a.strip(), b.strip()) for a, b in zip(before, after) if a != b]
    assert all(a.split()[0] == b.split()[0] in ("OFFSET", "CHANNELS") for a, b in changed)
    assert ("CHANNELS 6 " + " ".join(SIX), "CHANNELS 3 Zrotation Xrotation Yrotation") in changed


def test_a_rotating_root_with_an_offset_and_a_walking_pelvis(tmp_path):
    pybvh = pytest.importorskip("pybvh", reason="pybvh is in the test extra")
    ms.write_bvh(pelvis_under_a_moving_root(), tmp_path / "all.bvh")
    original = ms.read_bvh(tmp_path / "all.bvh")  # with its hierarchy text, which the portable file edits
    for name, clip in (("text", original), ("built", pelvis_under_a_moving_root())):
        out = tmp_path / f"{name}.bvh"
        ms.write_bvh(clip, out, positions="root")
        portable = ms.read_bvh(out)
        assert portable.skeleton.offsets[0].tolist() == [0, 0, 0]  # the root's positions alone place it
        np.testing.assert_allclose(portable.skeleton.offsets[2], original.skeleton.offsets[2] + [0.25, -0.5, 0.125])
        ours, written = forward_kinematics(original).positions, forward_kinematics(portable).positions
        np.testing.assert_allclose(written[:, 1:], ours[:, 1:], rtol=0, atol=1e-9)
        n = portable.skeleton.n_joints
        np.testing.assert_allclose(additive_positions(portable), written[:, :n], rtol=0, atol=1e-9)
        theirs = pybvh.read_bvh_file(out, world_up="+y").joint_positions()
        np.testing.assert_allclose(theirs, written[:, :n], rtol=0, atol=1e-5)


def test_a_file_without_positions_below_the_root_is_written_as_it_is(tmp_path):
    clip = random_motion(chain_skeleton(6), 50, seed=1)
    ms.write_bvh(clip, tmp_path / "all.bvh")
    ms.write_bvh(clip, tmp_path / "root.bvh", positions="root")
    assert (tmp_path / "root.bvh").read_bytes() == (tmp_path / "all.bvh").read_bytes()


@pytest.mark.parametrize("chunk", [1, 7, 90])
def test_chunks_of_any_size_from_any_source_give_the_same_bytes(tmp_path, chunk):
    clip = pelvis_under_a_moving_root()
    ms.write_bvh(clip, tmp_path / "all.bvh")
    ms.write_bvh(clip, tmp_path / "whole.bvh", positions="root")
    source = BvhSource(tmp_path / "all.bvh", chunk_frames=chunk, cache_bytes=0)  # read again, chunk by chunk
    write_bvh_chunks(source.header.empty_motion(), source.n_frames, source.chunks(), tmp_path / "chunks.bvh",
                     positions="root")
    assert (tmp_path / "chunks.bvh").read_bytes() == (tmp_path / "whole.bvh").read_bytes()


def test_positions_that_move_are_refused_naming_the_joint_and_nothing_is_written(tmp_path):
    clip = pelvis_under_a_moving_root()
    rows = clip.channels.copy()
    spine = clip.skeleton.channel_starts[clip.skeleton.index("Spine")]
    rows[60:, spine + 1] += 0.75  # a stretching spine, from frame 61
    stretchy = clip.with_channels(rows)
    with pytest.raises(ms.MotionError, match=r"joint 'Spine' into its OFFSET: they move 0\.75 units away from "
                       r"frame 1's \(at frame 61\), more than .* keep them with --positions all"):
        write_bvh_chunks(stretchy, stretchy.n_frames, stretchy.chunks(16), tmp_path / "out.bvh", positions="root")
    assert list(tmp_path.iterdir()) == []  # the first chunks were written to a temporary file, now gone
    rows[60:, spine + 1] = rows[0, spine + 1] + 1e-7 * body_size(clip)  # within 1e-6 of the body's size: folded
    ms.write_bvh(clip.with_channels(rows), tmp_path / "out.bvh", positions="root")
    with pytest.raises(ms.SettingsError, match="positions must be one of all, root"):
        ms.write_bvh(clip, tmp_path / "other.bvh", positions="roots")


def test_a_moving_joint_is_a_one_line_error_from_the_command_line(tmp_path):
    clip = pelvis_under_a_moving_root()
    rows = clip.channels.copy()
    rows[:, clip.skeleton.channel_starts[clip.skeleton.index("Head")]] += np.linspace(0, 3, clip.n_frames)
    ms.write_bvh(clip.with_channels(rows), tmp_path / "stretchy.bvh")
    ms.write_bvh(clip, tmp_path / "ref.bvh")
    proc = subprocess.run([sys.executable, "-m", "motionstyle", "transfer", str(tmp_path / "stretchy.bvh"), "--style",
                           str(tmp_path / "ref.bvh"), "--positions", "root", "--feet", "off", "--timing", "keep", "-o",
                           str(tmp_path / "out.bvh")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("motionstyle: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "joint 'Head'" in proc.stderr and "units away from frame 1's" in proc.stderr
    assert not (tmp_path / "out.bvh").exists()


def test_transfer_writes_a_portable_file_of_the_same_motion(tmp_path, capsys):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    for positions in ("all", "root"):
        assert main(["transfer", str(src), "--style", str(ref), "--joints", "upper-body", "--positions", positions,
                     "-o", str(tmp_path / f"{positions}.bvh")]) == 0
    faithful, portable = ms.read_bvh(tmp_path / "all.bvh"), ms.read_bvh(tmp_path / "root.bvh")
    assert portable.skeleton.n_channels == 6 + 3 * (portable.skeleton.n_joints - 1)
    ours, written = forward_kinematics(faithful).positions, forward_kinematics(portable).positions
    np.testing.assert_allclose(written[:, 1:], ours[:, 1:], rtol=0, atol=1e-9 * body_size(faithful))
    assert main(["transfer", str(src), "--style", str(ref), "--positions", "root", "-o", str(tmp_path / "a.glb")]) == 2
    assert "--positions root is for BVH output" in capsys.readouterr().err
