"""BVH reading and writing: exact round trips on real files, odd-but-valid text, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DATA, all_bandai_files, bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.io.bvh import parse_bvh

MINIMAL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Leg
  {
    OFFSET 0 -10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 4 5 6 7 8 9
10 11 12 13 14 15 16 17 18
"""


def parse(text: str) -> ms.Motion:
    return parse_bvh(text.encode("utf-8"), path="test.bvh")


@pytest.mark.parametrize("path", all_bandai_files() or [DATA / "missing.bvh"], ids=lambda p: p.name)
def test_round_trip_is_exact_on_every_real_file(path, tmp_path):
    if not path.exists():
        pytest.skip(f"real test data not found in {DATA}")
    original = ms.read_bvh(path)
    out = tmp_path / "out.bvh"
    ms.write_bvh(original, out)
    again = ms.read_bvh(out)
    assert np.array_equal(again.channels, original.channels)
    assert np.array_equal(np.signbit(again.channels), np.signbit(original.channels))
    assert again.frame_time_text == original.frame_time_text == "0.0333333"
    source = path.read_bytes()
    written = out.read_bytes()
    assert written[: source.index(b"MOTION")] == source[: source.index(b"MOTION")]


def test_real_file_shape_and_values(neutral_walk):
    skel = neutral_walk.skeleton
    assert neutral_walk.channels.shape == (195, 22 * 6)
    assert skel.names[:3] == ("joint_Root", "Hips", "Spine")
    assert all(skel.rotation_order(j) == "ZXY" for j in range(skel.n_joints))
    # first data line of the file: "0 0 0 0 0 -0 -1.71443 90.2704 -407.123 86.4939 ..."
    first = bandai("walk_normal_001").read_text().split("Frame Time:")[1].splitlines()[1].split()
    assert np.array_equal(neutral_walk.channels[0], np.array(first, dtype=float))
    assert np.signbit(neutral_walk.channels[0, 5])  # the literal "-0"
    assert neutral_walk.frame_time == pytest.approx(1 / 30, rel=1e-5)


def test_short_real_take_reads(tmp_path):
    motion = ms.read_bvh(bandai("walk_normal_002"))
    assert motion.n_frames == 31


def test_minimal_file_parses_hierarchy_channels_and_end_site():
    motion = parse(MINIMAL)
    skel = motion.skeleton
    assert skel.names == ("Hips", "Leg")
    assert list(skel.parents) == [-1, 0]
    assert skel.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    assert np.array_equal(skel.end_sites[1], [0, -5, 0])
    assert skel.end_sites[0] is None
    assert np.array_equal(motion.channels, np.arange(1, 19, dtype=float).reshape(2, 9))
    assert motion.frame_time_text == "0.0333333"


@pytest.mark.parametrize(
    "transform",
    [
        lambda t: t.replace("\n", "\r\n"),
        lambda t: t.replace(" ", "\t"),
        lambda t: t.replace(" ", "   "),
        lambda t: t.replace("\n1 2", "\n   1 2").replace("18\n", "18   \n\n\n"),
        lambda t: "\ufeff" + t,
        lambda t: t.replace("Leg", "mixamorig:LeftUpLeg"),
    ],
    ids=["crlf", "tabs", "runs-of-spaces", "leading-trailing-blank", "bom", "mixamo-colon"],
)
def test_irregular_but_valid_text_reads_the_same_values(transform):
    motion = parse(transform(MINIMAL))
    assert np.array_equal(motion.channels, np.arange(1, 19, dtype=float).reshape(2, 9))
    assert motion.n_frames == 2


def test_crlf_file_is_written_back_with_crlf(tmp_path):
    motion = parse(MINIMAL.replace("\n", "\r\n"))
    ms.write_bvh(motion, tmp_path / "o.bvh")
    data = (tmp_path / "o.bvh").read_bytes()
    assert data.count(b"\r\n") == data.count(b"\n")


def test_position_channels_below_root_and_three_channel_root():
    text = MINIMAL.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 6 Xrotation Yrotation Zrotation Xposition Yposition Zposition",
    ).replace(
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
        "CHANNELS 3 Xposition Yposition Zposition",
    )
    motion = parse(text)
    skel = motion.skeleton
    assert skel.rotation_order(0) == "" and not skel.has_rotation(0)
    assert skel.rotation_order(1) == "XYZ"
    assert list(skel.position_index[1]) == [6, 7, 8]


@pytest.mark.parametrize("order", ORDERS)
def test_every_rotation_order_round_trips(order, tmp_path):
    motion = random_motion(chain_skeleton(4, order), n_frames=50, seed=3)
    ms.write_bvh(motion, tmp_path / "o.bvh")
    again = ms.read_bvh(tmp_path / "o.bvh")
    assert again.skeleton.rotation_order(2) == order
    assert np.array_equal(again.channels, motion.channels)
    assert again.skeleton.names == motion.skeleton.names


def test_write_refuses_to_overwrite_without_flag(tmp_path):
    motion = parse(MINIMAL)
    out = tmp_path / "o.bvh"
    out.write_text("keep me")
    with pytest.raises(ms.OutputError, match="already exists"):
        ms.write_bvh(motion, out)
    assert out.read_text() == "keep me"
    ms.write_bvh(motion, out, overwrite=True)
    assert ms.read_bvh(out).n_frames == 2
    assert [p.name for p in tmp_path.iterdir()] == ["o.bvh"]  # no temporary file left


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: "", r"empty file"),
        (lambda t: t.replace("HIERARCHY", "HIERARCH"), r"test.bvh:1:1: not a BVH file"),
        (lambda t: t.split("MOTION")[0], r"no MOTION section"),
        (lambda t: t.replace("Frames: 2", "Frame: 2"), r"test.bvh:17: expected 'Frames: <count>'"),
        (lambda t: t.replace("Frame Time: 0.0333333", "Frame Time: -1"), r":18: Frame Time: must be positive"),
        (lambda t: t.replace("Frame Time: 0.0333333", "Frame Time: 0"), r":18: Frame Time: must be positive"),
        (lambda t: t.replace("Frames: 2", "Frames: 0"), r":17: Frames: 0"),
        (lambda t: t.replace("CHANNELS 3 Z", "CHANNELS 4 Z"),
         r"test.bvh:9:14: CHANNELS needs 0, 3 or 6 names, got 4"),
        (lambda t: t.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation"),
         r":9:14: CHANNELS says 3 but lists 2"),
        (lambda t: t.replace("Xrotation Yrotation\n    End", "Wrotation Yrotation\n    End"),
         r":9:26: unknown channel 'Wrotation'"),
        (lambda t: t.replace("JOINT Leg", "JOINT Hips"), r":6:9: duplicate joint name 'Hips' \(first at line 2\)"),
        (lambda t: t.replace("    }\n  }\n}", "    }\n  }"),
         r"unexpected end of hierarchy, expected '}' closing joint 'Hips'"),
        (lambda t: t.replace("OFFSET 0 -10 0", "OFFSET 0 x 0"), r":8:14: expected a number, got 'x'"),
        (lambda t: t.replace("7 8 9\n", "7 8\n"), r"test.bvh:19: frame 1 has 8 values, expected 9"),
        (lambda t: t.replace("7 8 9\n", "7 8 9 10\n"), r"test.bvh:19: frame 1 has 10 values, expected 9"),
        (lambda t: t.replace("16 17 18", "16 x7 18"), r"test.bvh:20:22: frame 2: 'x7' is not a number"),
        (lambda t: t.replace("16 17 18", "16 nan 18"), r"test.bvh:20:22: frame 2: non-finite value 'nan'"),
        (lambda t: t.replace("Frames: 2", "Frames: 3"), r"test.bvh:21: 'Frames: 3' declared but the file has 2 frames"),
        (lambda t: t.replace("Frames: 2", "Frames: 999999999999"),
         r"'Frames: 999999999999' declared but the file has 2"),
        (lambda t: t + "1 2 3 4 5 6 7 8 9\n", r"test.bvh:21: more data than 'Frames: 2' declares"),
        (lambda t: t + "END OF FILE\n", r"test.bvh:21: more data than 'Frames: 2' declares"),
    ],
    ids=["empty", "no-hierarchy", "no-motion", "no-frames", "negative-frame-time", "zero-frame-time",
         "zero-frames", "channel-count", "channel-list-short", "unknown-channel", "duplicate-name",
         "unbalanced", "bad-offset", "short-row", "long-row", "non-numeric", "nan", "too-few-frames",
         "huge-frame-count", "too-many-frames", "trailing-garbage"],
)
def test_malformed_files_raise_bvh_error_with_location(edit, message):
    with pytest.raises(ms.BvhError, match=message):
        parse(edit(MINIMAL))


def test_missing_file_is_a_bvh_error(tmp_path):
    with pytest.raises(ms.BvhError, match="cannot read"):
        ms.read_bvh(tmp_path / "nope.bvh")
