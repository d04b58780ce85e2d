"""glTF export: a valid document, the positions of our forward kinematics in a real loader
(three.js in Node), metres and Y-up, clean errors."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion, tree_skeleton, wrap_deg

import motionstyle as ms
from motionstyle.fk import forward_kinematics
from motionstyle.io.gltf import UNITS, write_gltf

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "gltf_positions.mjs"
THREE = ROOT / "tools" / "js" / "node_modules" / "three" / "package.json"
INSTALL = "npm ci --prefix tools/js"
WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
TO_Y_UP = {"+y": lambda p: p, "+z": lambda p: p[..., [0, 2, 1]] * [1.0, 1.0, -1.0]}  # (x, y, z) -> (x, z, -y)


def z_up_walk(n_frames: int = 40) -> ms.Motion:
    """A generated Z-up figure in cm (feet at 3, head at 167), swaying as it moves along +X."""
    skeleton = tree_skeleton([
        ("Hips", None, (0, 0, 0)),
        ("LeftUpLeg", "Hips", (10, 0, -5)), ("LeftLeg", "LeftUpLeg", (0, 0, -45)), ("LeftFoot", "LeftLeg", (0, 0, -42)),
        ("RightUpLeg", "Hips", (-10, 0, -5)), ("RightLeg", "RightUpLeg", (0, 0, -45)),
        ("RightFoot", "RightLeg", (0, 0, -42)),
        ("Spine", "Hips", (0, 0, 15)), ("Chest", "Spine", (0, 0, 20)), ("Neck", "Chest", (0, 0, 25)),
        ("Head", "Neck", (0, 0, 12)),
        ("LeftArm", "Chest", (18, 0, 20)), ("LeftHand", "LeftArm", (45, 0, 0)),
        ("RightArm", "Chest", (-18, 0, 20)), ("RightHand", "RightArm", (-45, 0, 0)),
    ])
    t = np.arange(n_frames) / 30.0
    rng = np.random.default_rng(1)
    values = 6.0 * np.sin(2 * np.pi * t[:, None] + rng.uniform(0, 6, skeleton.n_channels))
    values[:, skeleton.position_index[0]] = np.stack([40 * t, 0 * t, 95 + np.sin(4 * np.pi * t)], axis=1)
    return ms.Motion(skeleton, values, 1 / 30)


def odd_channels() -> ms.Motion:
    """A chain in every rotation order, its root's channels interleaved, positions in Z, X, Y
    order; angles wrapped into [-180, 180), so that the quaternions flip sign on the way."""
    skeleton = chain_skeleton(6, ORDERS)
    root = ("Zposition", "Yrotation", "Xposition", "Xrotation", "Yposition", "Zrotation")
    motion = random_motion(dataclasses.replace(skeleton, channels=(root, *skeleton.channels[1:])), 60, scale=60.0)
    values = motion.channels.copy()
    values[:, motion.skeleton.rotation_index] = wrap_deg(values[:, motion.skeleton.rotation_index])
    return motion.with_channels(values)


def scaled(motion: ms.Motion, factor: float) -> ms.Motion:
    """``motion`` with every length times ``factor`` (the same clip in another unit)."""
    skel = motion.skeleton
    skeleton = dataclasses.replace(skel, offsets=skel.offsets * factor, hierarchy_text=None,
                                   end_sites=tuple(None if e is None else e * factor for e in skel.end_sites))
    values = motion.channels.copy()
    placed = skel.position_index[skel.position_index[:, 0] >= 0]
    values[:, placed] *= factor
    return ms.Motion(skeleton, values, motion.frame_time)


def accessor(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    """An accessor's values, shape (count, width), from the GLB blob or the data URI."""
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    blob = gltf.get_data_from_buffer_uri(gltf.buffers[view.buffer].uri)
    width = WIDTH[acc.type]
    assert acc.componentType == pygltflib.FLOAT and view.byteLength == acc.count * width * 4
    return np.frombuffer(blob, "<f4", acc.count * width, view.byteOffset + acc.byteOffset).reshape(acc.count, width)


def node_parents(gltf: pygltflib.GLTF2) -> list[int]:
    parents = [-1] * len(gltf.nodes)
    for i, node in enumerate(gltf.nodes):
        for child in node.children:
            assert parents[child] == -1, f"node {child} has two parents"
            parents[child] = i
    return parents


# ---------------------------------------------------------------------------- the document
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_the_document_holds_the_skeleton_and_the_animation(suffix, tmp_path):
    walk = ms.demo_walk()
    skel = walk.skeleton
    export = write_gltf(walk, tmp_path / f"walk{suffix}")
    gltf = pygltflib.GLTF2().load(str(tmp_path / f"walk{suffix}"))
    assert (suffix == ".glb") == (gltf.buffers[0].uri is None)
    assert gltf.scene == 0 and gltf.scenes[0].nodes == [0] and gltf.asset.version == "2.0"
    ends = [j for j, end in enumerate(skel.end_sites) if end is not None]
    names = [node.name for node in gltf.nodes]
    assert names == ["walk", *skel.names, *(f"{skel.names[j]}_end" for j in ends)]
    assert node_parents(gltf) == [-1, *(skel.parents + 1).tolist(), *(j + 1 for j in ends)]
    assert np.allclose([node.translation for node in gltf.nodes[1:]],
                       np.vstack([skel.offsets, *(skel.end_sites[j] for j in ends)]) * 0.01, atol=1e-12)
    assert gltf.nodes[0].rotation == [0.0, 0.0, 0.0, 1.0] and export.up == "+y"

    (animation,) = gltf.animations
    rotating = [j for j in range(skel.n_joints) if skel.has_rotation(j)]
    targets = [(channel.target.node, channel.target.path) for channel in animation.channels]
    assert targets == [(j + 1, "rotation") for j in rotating] + [(1, "translation")]  # only Hips has positions
    for index, acc in enumerate(gltf.accessors):
        values = accessor(gltf, index)
        assert acc.count == walk.n_frames and acc.min == values.min(axis=0).tolist()
        assert acc.max == values.max(axis=0).tolist()
    (times,) = {sampler.input for sampler in animation.samplers}
    assert np.array_equal(accessor(gltf, times)[:, 0], (np.arange(walk.n_frames) * walk.frame_time).astype("f4"))
    assert {sampler.interpolation for sampler in animation.samplers} == {"LINEAR"}
    quats = np.stack([accessor(gltf, s.output) for s, c in zip(animation.samplers, animation.channels)
                      if c.target.path == "rotation"], axis=1)
    assert np.allclose(np.linalg.norm(quats, axis=-1), 1.0, atol=1e-6)
    assert (np.sum(quats[1:] * quats[:-1], axis=-1) > 0).all()  # one hemisphere from frame to frame
    expected = walk.quaternions(rotating)
    assert np.allclose(np.abs(np.sum(quats * expected, axis=-1)), 1.0, atol=1e-6)  # the same rotations
    hips = accessor(gltf, animation.samplers[-1].output)
    assert np.allclose(hips, walk.channels[:, skel.position_index[0]] * 0.01, atol=1e-6)


def test_translations_follow_the_position_channels_whatever_their_order(tmp_path):
    motion = odd_channels()
    write_gltf(motion, tmp_path / "odd.glb", unit="m")
    gltf = pygltflib.GLTF2().load(str(tmp_path / "odd.glb"))
    (animation,) = gltf.animations
    (root,) = [s.output for s, c in zip(animation.samplers, animation.channels) if c.target.path == "translation"]
    assert np.allclose(accessor(gltf, root), forward_kinematics(motion).positions[:, 0], rtol=1e-6, atol=0)
    quats = np.stack([accessor(gltf, s.output) for s, c in zip(animation.samplers, animation.channels)
                      if c.target.path == "rotation"], axis=1)
    assert np.allclose(np.abs(np.sum(quats * motion.quaternions(), axis=-1)), 1.0, atol=1e-6)
    assert (np.sum(quats[1:] * quats[:-1], axis=-1) > 0).all()
    assert (np.sum(motion.quaternions()[1:] * motion.quaternions()[:-1], axis=-1) < 0).any()  # flips were needed


def test_glb_and_gltf_hold_the_same_document(tmp_path):
    write_gltf(ms.demo_walk(), tmp_path / "walk.glb")
    write_gltf(ms.demo_walk(), tmp_path / "walk.gltf")
    glb, text = (pygltflib.GLTF2().load(str(tmp_path / name)) for name in ("walk.glb", "walk.gltf"))
    assert text.buffers[0].uri.startswith("data:application/octet-stream;base64,")
    assert glb.binary_blob() == text.get_data_from_buffer_uri(text.buffers[0].uri)
    text.buffers[0].uri = None
    assert glb.to_json() == text.to_json()


# ---------------------------------------------------------------------------- a real loader
def three_positions(path: Path, times: np.ndarray) -> tuple[list[str], np.ndarray]:
    """World positions of every node (times, nodes, 3) as three.js's GLTFLoader and
    AnimationMixer give them; skips without Node.js or three.js."""
    node = shutil.which("node")
    if node is None:
        pytest.skip(f"Node.js not found: install it (Debian: apt-get install nodejs npm), then run `{INSTALL}`")
    if not THREE.exists():
        pytest.skip(f"three.js not installed in {THREE.parents[2]}: run `{INSTALL}` (.ci/run does)")
    got = subprocess.run([node, str(SCRIPT), str(path), ",".join(map(repr, times.tolist()))],
                         capture_output=True, text=True, timeout=120)
    assert got.returncode == 0, got.stderr
    out = json.loads(got.stdout)
    return out["names"], np.array(out["positions"])


def clip(name: str) -> ms.Motion:
    if name == "demo":
        return ms.demo_walk()
    if name == "z-up":
        return z_up_walk()
    if name == "odd-channels":
        return odd_channels()
    return ms.read_bvh(bandai(name))


@pytest.mark.parametrize(("name", "suffix"), [("demo", ".glb"), ("demo", ".gltf"), ("z-up", ".glb"),
                                              ("odd-channels", ".glb"), ("walk_normal_001", ".glb"),
                                              ("walk-left_proud_001", ".glb")])
def test_three_js_plays_the_positions_of_our_forward_kinematics(name, suffix, tmp_path):
    motion = clip(name)
    path = tmp_path / f"clip{suffix}"
    export = write_gltf(motion, path, unit="cm")
    times = np.arange(motion.n_frames) * motion.frame_time
    names, positions = three_positions(path, times)
    pose = forward_kinematics(motion)
    assert names == ["clip", *pose.names]
    expected = TO_Y_UP[export.up](pose.positions * export.scale)
    assert np.abs(positions[:, 0]).max() == 0.0
    error = np.abs(positions[:, 1:] - expected).max()
    assert error < 1e-4, f"{name}: three.js is {error:.2g} m off"


# ---------------------------------------------------------------------------- metres and Y-up
def test_a_z_up_clip_comes_out_y_up_in_metres(tmp_path):
    motion = z_up_walk()
    export = write_gltf(motion, tmp_path / "zup.glb")
    assert (export.up, export.up_guessed, export.unit, export.guessed) == ("+z", True, "cm", True)
    assert "up +Z found from the data" in export.note and export.height == pytest.approx(1.64, abs=0.02)
    gltf = pygltflib.GLTF2().load(str(tmp_path / "zup.glb"))
    from scipy.spatial.transform import Rotation

    top = Rotation.from_quat(gltf.nodes[0].rotation)
    points = forward_kinematics(motion).positions * export.scale
    world = top.apply(points.reshape(-1, 3)).reshape(points.shape)
    head, feet = motion.skeleton.index("Head"), [motion.skeleton.index(f"{s}Foot") for s in ("Left", "Right")]
    assert (world[:, head, 1] > 1.5).all() and (world[:, feet, 1] < 0.2).all()  # the head is up, in metres
    assert np.abs(world[..., 1] - world[:, :1, 1]).max() < 1.0  # height is Y: the walk along X stays level


def test_the_up_axis_can_be_given(tmp_path):
    motion = z_up_walk()
    export = write_gltf(motion, tmp_path / "zup.glb", up="Z")
    assert (export.up, export.up_guessed) == ("+z", False) and export.note.endswith("up +Z given, turned to +Y")
    assert pygltflib.GLTF2().load(str(tmp_path / "zup.glb")).nodes[0].rotation == pytest.approx(
        [-np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    assert write_gltf(motion, tmp_path / "down.glb", up="-y").up == "-y"


@pytest.mark.parametrize(("factor", "unit"), [(1.0, "cm"), (0.01, "m"), (10.0, "mm"), (1 / 2.54, "inch"),
                                              (1 / 30.48, "ft")])
def test_the_unit_is_guessed_from_the_body_height(factor, unit, tmp_path):
    motion = scaled(ms.demo_walk(), factor)
    export = write_gltf(motion, tmp_path / "walk.glb")
    assert (export.unit, export.scale, export.guessed, export.sure) == (unit, UNITS[unit], True, True)
    assert export.height == pytest.approx(1.713, abs=1e-3)
    gltf = pygltflib.GLTF2().load(str(tmp_path / "walk.glb"))
    assert gltf.nodes[1].translation == pytest.approx([0.0, 0.95, 0.0])  # the Hips' OFFSET in metres
    hips = accessor(gltf, gltf.animations[0].samplers[-1].output)
    assert hips[:, 1].max() == pytest.approx(0.95, abs=0.02)  # its position channels too


def test_a_height_no_unit_fits_is_guessed_unsure_and_the_unit_can_be_given(tmp_path):
    odd = scaled(ms.demo_walk(), 30 / 171.3)  # 30 units tall: 1 to 2.5 m in no unit
    export = write_gltf(odd, tmp_path / "odd.glb")
    assert (export.unit, export.guessed, export.sure) == ("inch", True, False) and "unsure" in export.note
    given = write_gltf(odd, tmp_path / "given.glb", unit=" In ")
    assert (given.unit, given.scale, given.guessed, given.sure) == ("inch", 0.0254, False, True)
    assert given.note.startswith("unit inch given")
    assert write_gltf(ms.demo_walk(), tmp_path / "m.glb", unit="m").height == pytest.approx(171.3, abs=0.1)
    point = ms.Skeleton(("Root",), np.array([-1]), np.zeros((1, 3)), (("Xposition", "Yposition", "Zposition"),),
                        (None,))
    flat = write_gltf(ms.Motion(point, np.zeros((3, 3)), 0.5), tmp_path / "point.glb")
    assert (flat.unit, flat.sure, flat.height) == ("m", False, 0.0) and flat.note.startswith(
        "unit m guessed from the body height, 0 file units (1 to 2.5 m in no unit; m, the nearest, gives 0 m: unsure)")


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e39])
def test_non_finite_values_are_refused(bad, tmp_path):
    values = ms.demo_walk().channels.copy()
    values[3, 1] = bad
    with pytest.raises(ms.MotionError, match="refusing to write NaN, infinite or huge values"):
        write_gltf(ms.demo_walk().with_channels(values), tmp_path / "walk.glb")
    assert not list(tmp_path.iterdir())


def test_no_frames_is_refused(tmp_path):
    with pytest.raises(ms.MotionError, match="no frames"):
        write_gltf(ms.demo_walk()[:0], tmp_path / "walk.glb")


def test_a_missing_folder_gives_the_bvh_writers_error(tmp_path):
    walk = ms.demo_walk()
    with pytest.raises(ms.OutputError) as gltf_error:
        write_gltf(walk, tmp_path / "missing" / "walk.glb")
    with pytest.raises(ms.OutputError) as bvh_error:
        ms.write_bvh(walk, tmp_path / "missing" / "walk.bvh")
    assert str(gltf_error.value) == str(bvh_error.value).replace("walk.bvh", "walk.glb")
    assert str(gltf_error.value).endswith("cannot write: No such file or directory")


def test_an_existing_file_needs_overwrite(tmp_path):
    path = tmp_path / "walk.glb"
    path.write_bytes(b"taken")
    with pytest.raises(ms.OutputError, match="already exists"):
        write_gltf(ms.demo_walk(), path)
    assert path.read_bytes() == b"taken"
    write_gltf(ms.demo_walk(), path, overwrite=True)
    assert path.read_bytes()[:4] == b"glTF"


@pytest.mark.parametrize(("setting", "value"), [("unit", "furlong"), ("up", "w"), ("up", "++y")])
def test_unknown_settings_are_refused(setting, value, tmp_path):
    with pytest.raises(ms.SettingsError, match=f"unknown {setting}"):
        write_gltf(ms.demo_walk(), tmp_path / "walk.glb", **{setting: value})


def run_cli(*args: str) -> subprocess.CompletedProcess:
    import sys

    return subprocess.run([sys.executable, "-m", "motionstyle", *args], capture_output=True, text=True)


def test_cli_exports_and_transfers_to_glb(tmp_path):
    neutral, proud = ms.demo_clips()
    ms.write_bvh(neutral, tmp_path / "walk.bvh")
    ms.write_bvh(proud, tmp_path / "proud.bvh")
    done = run_cli("export", str(tmp_path / "walk.bvh"), "-o", str(tmp_path / "walk.glb"), "--unit", "cm")
    assert done.returncode == 0 and "unit cm" in done.stderr
    exported = pygltflib.GLTF2().load(str(tmp_path / "walk.glb"))
    assert [n.name for n in exported.nodes[1:neutral.skeleton.n_joints + 1]] == list(neutral.skeleton.names)
    done = run_cli("transfer", str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"),
                   "-o", str(tmp_path / "styled.glb"))
    assert done.returncode == 0, done.stderr
    styled = pygltflib.GLTF2().load(str(tmp_path / "styled.glb"))
    assert len(styled.animations) == 1 and len(styled.nodes) == len(exported.nodes)


def test_cli_refuses_an_unknown_export_format_before_reading(tmp_path):
    done = run_cli("export", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "walk.fbx"))
    assert done.returncode == 2 and "cannot export to '.fbx'" in done.stderr and "Traceback" not in done.stderr
