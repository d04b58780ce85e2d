"""ASF/AMC reading: hand-derived joint positions, units, the root's order and frame, clear errors, BVH round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

import motionstyle as ms
from motionstyle.fk import forward_kinematics
from motionstyle.io.asf import read_amc, read_asf, read_asf_amc

# A root and a chain upper -> lower -> hand, with a still thumb beside the hand. At rest (all
# directions in world coordinates): upper runs from the root along +x for 2, lower from there
# along +y for 3, hand along +z for 1, thumb along +x for 0.5. The axis frames are chosen so that
# a bone's rx turns it about another world axis: upper's frame is turned 90° about z (its x is
# world +y), lower's 90° about y (its x is world -z); hand's frame is the world's.
ASF = """\
# a hand-made skeleton
:version 1.10
:name tiny
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  Free text: begin, end and numbers here are not read.
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name upper
    direction 1 0 0
    length 2
    axis 0 0 90 XYZ
    dof rx ry rz
    limits (-180.0 180.0)
           (-90 90)
           (-inf inf)
  end
  begin
    id 2
    name lower
    direction 0 2 0
    length 3
    axis 0 90 0 XYZ
    dof rx
    limits (-10 170)
  end
  begin
    id 3
    name hand
    direction 0 0 1
    length 1
    axis 0 0 0 XYZ
    dof rz ry
  end
  begin
    id 4
    name thumb
    direction 1 0 0
    length 0.5
    axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root upper
    upper lower
    lower hand thumb
  end
"""

AMC = """\
# six frames, one turn each
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
upper 0 0 0
lower 0
hand 0 0
2
root 0 0 0 0 0 0
upper 90 0 0
lower 0
hand 0 0
3
root 0 0 0 0 0 0
upper 0 0 0
lower 90
hand 0 0
4
root 0 0 0 0 0 0
upper 90 0 0
lower 90
hand 0 0
5
root 0 0 0 0 0 0
upper 0 0 0
lower 0
hand 90 90
6
root 0 0 0 0 0 90
upper 0 0 0
lower 0
hand 0 0
"""

# World positions of root, upper, lower, hand, thumb (joints sit at their bone's start), then the
# End Sites of hand and thumb, derived by hand with Rx, Ry, Rz right-handed turns:
EXPECTED = np.array([
    # 1: no turn; everything moved by the root's translation (1, 2, 3)
    [[1, 2, 3], [1, 2, 3], [3, 2, 3], [3, 5, 3], [3, 5, 3], [3, 5, 4], [3.5, 5, 3]],
    # 2: upper rx 90 about its x = world +y, i.e. Ry(90) (x -> -z, z -> x) on the whole chain:
    #    upper (2,0,0) -> (0,0,-2); lower (0,3,0) stays; hand (0,0,1) -> (1,0,0); thumb -> (0,0,-0.5)
    [[0, 0, 0], [0, 0, 0], [0, 0, -2], [0, 3, -2], [0, 3, -2], [1, 3, -2], [0, 3, -2.5]],
    # 3: lower rx 90 about its x = world -z, i.e. Rz(-90) (y -> x, x -> -y) below upper's end:
    #    lower (0,3,0) -> (3,0,0); hand (0,0,1) stays; thumb (0.5,0,0) -> (0,-0.5,0)
    [[0, 0, 0], [0, 0, 0], [2, 0, 0], [5, 0, 0], [5, 0, 0], [5, 0, 1], [5, -0.5, 0]],
    # 4: both: lower turns by Rz(-90) inside upper's Ry(90): lower (0,3,0) -> (3,0,0) -> (0,0,-3);
    #    hand (0,0,1) -> (0,0,1) -> (1,0,0); thumb (0.5,0,0) -> (0,-0.5,0) -> (0,-0.5,0)
    [[0, 0, 0], [0, 0, 0], [0, 0, -2], [0, 0, -5], [0, 0, -5], [1, 0, -5], [0, -0.5, -5]],
    # 5: hand "dof rz ry" = 90 90: rz first ((0,0,1) stays), then ry ((0,0,1) -> (1,0,0)); the
    #    other order would give (0,1,0)
    [[0, 0, 0], [0, 0, 0], [2, 0, 0], [2, 3, 0], [2, 3, 0], [3, 3, 0], [2.5, 3, 0]],
    # 6: root rz 90: Rz(90) (x -> y, y -> -x) on everything: upper -> (0,2,0), lower -> (-3,0,0)
    [[0, 0, 0], [0, 0, 0], [0, 2, 0], [-3, 2, 0], [-3, 2, 0], [-3, 2, 1], [-3, 2.5, 0]],
], dtype=float)


def write(tmp_path, asf: str = ASF, amc: str = AMC, name: str = "clip"):
    asf_path, amc_path = tmp_path / f"{name}.asf", tmp_path / f"{name}.amc"
    asf_path.write_text(asf)
    amc_path.write_text(amc)
    return amc_path, asf_path


def positions(motion: ms.Motion) -> np.ndarray:
    return forward_kinematics(motion).positions


def line_of(text: str, fragment: str | None) -> int:
    """1-based number of the line where ``fragment`` (which must occur once) starts, after its leading line ends;
    ``None``: the last line (empty after a final line end)."""
    if fragment is None:
        return text.count("\n") + 1
    assert text.count(fragment) == 1, fragment
    return text[: text.index(fragment) + len(fragment) - len(fragment.lstrip("\n"))].count("\n") + 1


def test_hand_derived_positions(tmp_path):
    motion = read_asf_amc(*write(tmp_path))
    assert motion.n_frames == 6 and motion.frame_time == pytest.approx(1 / 120)
    np.testing.assert_allclose(positions(motion), EXPECTED, atol=1e-9)


def test_skeleton_offsets_channels_and_end_sites(tmp_path):
    skel = read_asf_amc(*write(tmp_path)).skeleton
    assert skel.names == ("root", "upper", "lower", "hand", "thumb")
    assert skel.parents.tolist() == [-1, 0, 1, 2, 2]
    # a joint sits at its bone's start: its OFFSET is the parent bone's direction (normalised) · length
    np.testing.assert_allclose(skel.offsets, [[0, 0, 0], [0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 3, 0]])
    rotation = ("Zrotation", "Yrotation", "Xrotation")
    assert skel.channels == (("Xposition", "Yposition", "Zposition") + rotation, rotation, rotation, rotation, ())
    assert [None if e is None else e.tolist() for e in skel.end_sites] == [None, None, None, [0, 0, 1], [0.5, 0, 0]]


def test_a_bone_whose_axis_is_zero_keeps_its_amc_values(tmp_path):
    # dof rx ry rz turns by Rz Ry Rx, as the channels Zrotation Yrotation Xrotation do
    asf = ASF.replace("dof rz ry", "dof rx ry rz")
    amc = AMC.replace("hand 0 0\n", "hand 0 0 0\n").replace("hand 90 90", "hand 10 -20 30")
    motion = read_asf_amc(*write(tmp_path, asf, amc))
    np.testing.assert_allclose(motion.rotations("hand")[4], [30, -20, 10], atol=1e-9)
    np.testing.assert_allclose(motion.rotations("root")[5], [90, 0, 0], atol=1e-9)


def test_read_asf_reads_many_clips_of_one_subject(tmp_path):
    amc_path, asf_path = write(tmp_path)
    asf = read_asf(asf_path)
    assert asf.angle == "deg" and asf.length == 0.45 and asf.path == str(asf_path)
    assert asf.dofs == (("tx", "ty", "tz", "rx", "ry", "rz"), ("rx", "ry", "rz"), ("rx",), ("rz", "ry"), ())
    np.testing.assert_allclose(asf.axes[1], [0, 0, math.sqrt(0.5), math.sqrt(0.5)])  # 90° about z
    clip = read_amc(str(amc_path), asf, frame_time=1 / 60)
    assert clip.frame_time == 1 / 60
    assert np.array_equal(clip.channels, read_asf_amc(str(amc_path), str(asf_path)).channels)


def radians(text: str) -> str:
    return text.replace(" 90", f" {math.pi / 2!r}")


@pytest.mark.parametrize(
    "asf, amc",
    [
        (ASF.replace("angle deg", "angle rad").replace(" 90 ", f" {math.pi / 2!r} "),
         radians(AMC).replace(":DEGREES", ":RADIANS")),
        (ASF.replace("angle deg", "angle rad").replace(" 90 ", f" {math.pi / 2!r} "),
         radians(AMC).replace(":DEGREES\n", "")),  # no unit line: the ASF's
        (ASF, radians(AMC).replace(":DEGREES", ":RADIANS")),
        (ASF, AMC.replace(":DEGREES\n", "")),
    ],
    ids=["both-radians", "amc-takes-the-asf-unit", "asf-degrees-amc-radians", "both-degrees-by-default"],
)
def test_radians_become_degrees(tmp_path, asf, amc):
    motion = read_asf_amc(*write(tmp_path, asf, amc))
    np.testing.assert_allclose(positions(motion), EXPECTED, atol=1e-9)


def test_root_order_and_orientation(tmp_path):
    # The root's values come in its order (RY RX first, no RZ), and its motion is expressed in its
    # frame C = Rz(90) (orientation 0 0 90): its rotation is C M C^-1 and its position C T.
    asf = ASF.replace("order TX TY TZ RX RY RZ", "order RY RX TX TY TZ").replace(
        "orientation 0 0 0", "orientation 0 0 90")
    amc = "1\nroot 90 90 1 0 0\nupper 0 0 0\nlower 0\nhand 0 0\n"
    motion = read_asf_amc(*write(tmp_path, asf, amc))
    # M = Rx(90) Ry(90) (ry first). Conjugated by Rz(90), x turns into y and y into -x, so the root
    # turns by Ry(90) Rx(-90): Rx(-90) takes y -> -z, z -> y; then Ry(90) takes x -> -z, z -> x.
    # Root at C (1,0,0) = (0,1,0); upper (2,0,0) -> (2,0,0) -> (0,0,-2); lower (0,3,0) -> (0,0,-3)
    # -> (-3,0,0); hand (0,0,1) -> (0,1,0) -> (0,1,0); thumb (0.5,0,0) -> (0,0,-0.5).
    expected = [[0, 1, 0], [0, 1, 0], [0, 1, -2], [-3, 1, -2], [-3, 1, -2], [-3, 2, -2], [-3, 1, -2.5]]
    np.testing.assert_allclose(positions(motion)[0], expected, atol=1e-9)


def test_root_position_and_a_translating_bone(tmp_path):
    # The root's position is its rest place; a bone's tx ty tz move its start in its own frame.
    asf = ASF.replace("position 0 0 0", "position 10 0 0").replace("dof rx\n    limits (-10 170)",
                                                                      "dof tx ty\n    limits (-1 1) (-2 2)")
    amc = "1\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower 1 2\nhand 0 0\n"
    motion = read_asf_amc(*write(tmp_path, asf, amc))
    assert motion.skeleton.channels[2] == ("Xposition", "Yposition", "Zposition")
    # lower's frame is Ry(90): its x is world -z, its y world y, so (1, 2) moves it by (0, 2, -1)
    expected = [[10, 0, 0], [10, 0, 0], [12, 2, -1], [12, 5, -1], [12, 5, -1], [12, 5, 0], [12.5, 5, -1]]
    np.testing.assert_allclose(positions(motion)[0], expected, atol=1e-9)


def test_irregular_clips_read_as_the_regular_one(tmp_path):
    # comments, blank lines, tabs, another bone order per frame and a still bone listed without
    # values go line by line; the result is the block reader's, bit for bit
    regular = read_asf_amc(*write(tmp_path))
    lines = AMC.splitlines()
    lines[lines.index("2") + 1 : lines.index("2") + 5] = ["hand 0 0  # comment", "", "lower\t0", "thumb",
                                                          "root 0 0 0 0 0 0", "upper 90 0 0"]
    irregular = read_asf_amc(*write(tmp_path, amc="\r\n".join(lines) + "\r\n", name="irregular"))
    assert np.array_equal(irregular.channels, regular.channels)


def test_angles_stay_continuous_through_turns_and_flips(tmp_path):
    # The root turns by rx = rz = t (R = Rz(t) Rx(t), channels Z Y X = t 0 t) for two turns in 10° steps, and
    # upper about its x (world y) by t / 2. From t = 135° on, (t - 180, 180, t - 180) is the triple nearer zero,
    # and past 180° the angles wrap: the triple nearest the previous frame's is written, so no channel jumps.
    steps = np.arange(5.0, 725.0, 10.0)
    frame = "{}\nroot 0 0 0 {t} 0 {t}\nupper {half} 0 0\nlower 0\nhand 0 0\n"
    frames = "".join(frame.format(i, t=t, half=t / 2) for i, t in enumerate(steps, 1))
    motion = read_asf_amc(*write(tmp_path, amc=frames))
    np.testing.assert_allclose(motion.rotations("root"), np.stack([steps, 0 * steps, steps], axis=1), atol=1e-9)
    assert np.abs(np.diff(motion.rotations("upper"), axis=0)).max() < 10.5
    # and upper still turns where the AMC says: its end goes round by Ry(t / 2) inside the root's turn
    half = np.radians(steps / 2)
    upper_end = np.stack([2 * np.cos(half), 0 * half, -2 * np.sin(half)], axis=1)
    expected = np.einsum("fab,fb->fa", root_turn(np.radians(steps)), upper_end)
    np.testing.assert_allclose(positions(motion)[:, 2], expected, atol=1e-9)


def root_turn(t: np.ndarray) -> np.ndarray:
    """Rz(t) Rx(t) as (n, 3, 3) matrices."""
    c, s, one, zero = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    rz = np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], 1)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, c, -s], -1), np.stack([zero, s, c], -1)], 1)
    return rz @ rx


def test_bvh_round_trip_gives_the_same_pose(tmp_path):
    motion = read_asf_amc(*write(tmp_path))
    path = tmp_path / "clip.bvh"
    ms.write_bvh(motion, path)
    again = ms.read_bvh(path)
    assert again.skeleton == motion.skeleton and np.array_equal(again.channels, motion.channels)
    np.testing.assert_allclose(positions(again), positions(motion), atol=1e-12)


def asf_edit(old: str, new: str):
    return lambda asf, amc: (asf.replace(old, new, 1), amc)


def amc_edit(old: str, new: str):
    return lambda asf, amc: (asf, amc.replace(old, new, 1))


# (edit, file the error names, the fragment on the line it names (None: the end of the file), message)
ERRORS = [
    (amc_edit("2\nroot 0 0 0 0 0 0\nupper 90 0 0\nlower 0\n", "2\nroot 0 0 0 0 0 0\nupper 90 0 0\n"), "amc",
     "\n2\n", "frame 2 has no line for bone 'lower'"),
    (amc_edit("upper 90 0 0", "upper 90 0"), "amc", "upper 90 0\nlower 0",
     r"bone 'upper' needs 3 values \(rx ry rz\), got 2"),
    (amc_edit("lower 90", "elbow 90"), "amc", "elbow", "frame 3: bone 'elbow' is not in the skeleton"),
    (amc_edit("lower 90", "thumb 90"), "amc", "thumb 90", "frame 3: bone 'thumb' has no dofs of"),
    (amc_edit("upper 90 0 0", "upper 90 x 0"), "amc", "upper 90 x", "frame 2, bone 'upper': 'x' is not a finite"),
    (amc_edit("upper 90 0 0", "upper 90 nan 0"), "amc", "upper 90 nan", "'nan' is not a finite number"),
    (amc_edit("upper 90 0 0", "upper 90 1_0 0"), "amc", "upper 90 1_0", "'1_0' is not a finite number"),
    (amc_edit("upper 90 0 0", "upper 90 0 2e9"), "amc", "upper 90 0 2e9", r"'2e9' is out of range \(beyond"),
    (amc_edit("hand 0 0\n2\n", "hand 0 0\nupper 1 1 1\n2\n"), "amc", "upper 1 1 1",
     r"frame 1: bone 'upper' listed twice \(first at line 6\)"),
    (amc_edit("\n3\n", "\n7\n"), "amc", "\n7\n", "frame number 7 follows frame 2, expected 3"),
    (amc_edit("\n3\n", "\n3 0\n"), "amc", "\n3 0\n", "a frame number stands alone on its line"),
    (amc_edit(":DEGREES\n1\n", ":DEGREES\nroot 0 0 0 0 0 0\n1\n"), "amc", "\nroot 0 0 0 0 0 0\n1\n",
     "expected a frame number, got 'root'"),
    (amc_edit(":DEGREES", ":GRADIANS"), "amc", ":GRADIANS", "unknown keyword ':GRADIANS'"),
    (lambda asf, amc: (asf, ":DEGREES\n"), "amc", None, "no frames"),
    (asf_edit(":hierarchy\n  begin\n    root upper\n    upper lower\n    lower hand thumb\n  end\n", ""), "asf",
     None, "no :hierarchy section"),
    (asf_edit("dof rz ry", "dof rz rw"), "asf", "dof rz rw", r"dof: unknown dof 'rw' \(expected tx ty tz rx ry rz\)"),
    (asf_edit("dof rz ry", "dof rz l"), "asf", "dof rz l", r"dof 'l' \(bone stretch\) is not supported"),
    (asf_edit("dof rz ry", "dof rz rz"), "asf", "dof rz rz", "dof lists 'rz' twice"),
    (asf_edit("order TX TY TZ RX RY RZ", "order TX TY TW"), "asf", "order TX", "root order: unknown dof 'TW'"),
    (asf_edit("lower hand thumb", "lower hand finger"), "asf", "lower hand finger", "unknown bone 'finger'"),
    (asf_edit("lower hand thumb", "lower hand"), "asf", "name thumb", "bone 'thumb' is not attached to the root"),
    (asf_edit("lower hand thumb", "lower hand thumb\n    hand thumb"), "asf", "\n    hand thumb",
     "bone 'thumb' already has a parent"),
    (asf_edit("root upper", "root upper\n    upper root"), "asf", "upper root", "the root cannot be a child"),
    (asf_edit("name thumb", "name hand"), "asf", "name hand\n    direction 1",
     "a bone named 'hand' is defined at line 38"),
    (asf_edit("name thumb", "name root"), "asf", "name root", "the name 'root' is the root's"),
    (asf_edit("direction 0 2 0", "direction 0 two 0"), "asf", "direction 0 two", "direction: expected a finite number"),
    (asf_edit("direction 0 2 0", "direction 0 0 0"), "asf", "direction 0 0 0", "direction must be a nonzero vector"),
    (asf_edit("direction 0 2 0", "direction 0 2"), "asf", "direction 0 2", "'direction' needs 3 values, got 2"),
    (asf_edit("length 3", "length -3"), "asf", "length -3", "length must not be negative"),
    (asf_edit("length 3", "length 3e9"), "asf", "length 3e9", r"length: '3e9' is out of range \(beyond"),
    (asf_edit("axis 0 90 0 XYZ", "axis 0 90 0 XXZ"), "asf", "axis 0 90 0 XXZ", "the order must be a permutation"),
    (asf_edit("limits (-10 170)", "limits (-10 170) (0 1)"), "asf", "\n  end\n  begin\n    id 3",
     "the limits give 4 numbers"),
    (asf_edit("limits (-10 170)", "limits (-10 lots)"), "asf", "limits (-10 lots)", "limits: expected a number"),
    (asf_edit("    length 0.5\n", ""), "asf", "\n  end\n:hierarchy", "the bone begun at line 44 has no 'length'"),
    (asf_edit("    id 4\n", "    colour red\n"), "asf", "colour red", "unknown bone field 'colour'"),
    (asf_edit("angle deg", "angle grad"), "asf", "angle grad", "angle unit must be 'deg' or 'rad'"),
    (asf_edit("mass 1.0", "volume 1.0"), "asf", "volume", "unknown unit 'volume'"),
    (asf_edit("length 0.45", "length 0"), "asf", "length 0\n  angle", "units length must be positive"),
    (asf_edit(":units", ":colours"), "asf", ":colours", "unknown section ':colours'"),
    (asf_edit(":version 1.10", ":units"), "asf", "\n:units\n  mass", "second :units section"),
    (asf_edit("  begin\n    id 1\n", "    id 1\n"), "asf", "id 1", "'id' outside a bone's 'begin'"),
    (asf_edit("# a hand-made skeleton", "tiny"), "asf", "tiny\n:version", "expected a section such as ':root'"),
    (asf_edit("    upper lower\n", "    upper\n"), "asf", "\n    upper\n", "bone 'upper' is listed without children"),
    (lambda asf, amc: (asf.rsplit("  end", 1)[0], amc), "asf", None, "the :hierarchy section has no 'end'"),
]


@pytest.mark.parametrize("edit, which, fragment, message", ERRORS, ids=[e[3][:40] for e in ERRORS])
def test_errors_name_the_file_and_line(tmp_path, edit, which, fragment, message):
    asf, amc = edit(ASF, AMC)
    paths = dict(zip(("amc", "asf"), write(tmp_path, asf, amc)))
    text = asf if which == "asf" else amc
    line = line_of(text, fragment)
    with pytest.raises(ms.BvhError, match=message) as caught:
        read_asf_amc(paths["amc"], paths["asf"])
    assert caught.value.path == str(paths[which]) and caught.value.line == line
    assert str(caught.value).startswith(f"{paths[which]}:{line}:")


def test_a_bad_number_names_its_column(tmp_path):
    with pytest.raises(ms.BvhError) as caught:
        read_asf_amc(*write(tmp_path, amc=AMC.replace("upper 90 0 0", "upper 90 0 zero")))
    assert (caught.value.line, caught.value.column) == (line_of(AMC, "upper 90 0 0\nlower 0\n"), 12)


def test_missing_files(tmp_path):
    amc_path, asf_path = write(tmp_path)
    with pytest.raises(ms.BvhError, match="cannot read"):
        read_asf_amc(amc_path, tmp_path / "none.asf")
    with pytest.raises(ms.BvhError, match="none.amc: cannot read"):
        read_asf_amc(tmp_path / "none.amc", asf_path)


def test_cli_converts_an_amc_clip_to_the_equivalent_bvh(tmp_path):
    import subprocess
    import sys

    amc_path, asf_path = write(tmp_path)
    out = tmp_path / "clip.bvh"
    command = [sys.executable, "-m", "motionstyle", "convert", str(amc_path), "--asf", str(asf_path), "-o", str(out),
               "--fps", "60"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    converted, direct = ms.read_bvh(out), read_asf_amc(amc_path, asf_path)
    assert converted.frame_time == pytest.approx(1 / 60)
    assert np.allclose(positions(converted), positions(direct), atol=1e-5)
    broken = tmp_path / "broken.amc"
    broken.write_text(amc_path.read_text().replace("lower 90", "elbow 90"))
    done = subprocess.run([*command[:4], str(broken), "--asf", str(asf_path), "-o", str(tmp_path / "other.bvh")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "broken.amc" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "other.bvh").exists()
