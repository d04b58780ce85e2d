"""glTF export: a valid document (pygltflib, the Khronos validator and the rules checked
here), a skin whose joints are the BVH's with a body bound to it, the positions of our forward
kinematics in real loaders (three.js in Node and Blender's importer, bones and skinned
vertices), metres and Y-up, the CMU unit, the same file from every entry point, clean errors."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import bandai
from make_fixtures import ORDERS, chain_skeleton, cmu_skeleton, random_motion, tree_skeleton, wrap_deg
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.fk import forward_kinematics
from motionstyle.io.gltf import UNITS, GltfExport, write_gltf

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "gltf_positions.mjs"
VALIDATE = ROOT / "tools" / "gltf_validate.mjs"
BLENDER = ROOT / "tools" / "gltf_blender.py"
THREE = ROOT / "tools" / "js" / "node_modules" / "three" / "package.json"
VALIDATOR = ROOT / "tools" / "js" / "node_modules" / "gltf-validator" / "package.json"
INSTALL = "npm ci --prefix tools/js"
WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {pygltflib.FLOAT: "<f4", pygltflib.UNSIGNED_BYTE: "u1", pygltflib.UNSIGNED_SHORT: "<u2",
          pygltflib.UNSIGNED_INT: "<u4"}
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


def two_roots() -> ms.Motion:
    """Two figures side by side, each a ROOT of its own."""
    skeleton = tree_skeleton([("A", None, (0, 0, 0)), ("A1", "A", (0, 40, 0)), ("A2", "A1", (0, 40, 0)),
                              ("B", None, (60, 0, 0)), ("B1", "B", (0, 40, 0)), ("B2", "B1", (0, 40, 0))])
    return random_motion(skeleton, 30, seed=3)


def cmu_walk(height: float = 30.0, n_frames: int = 40) -> ms.Motion:
    """A clip on CMU's rig in CMU's unit (1/0.45 inch): ``height`` units tall when it stands
    (a CMU subject: about 30), its limbs swinging a little."""
    skeleton = cmu_skeleton()
    factor = height / 69.0  # the fixture's rig is 69 units tall
    skeleton = dataclasses.replace(skeleton, offsets=skeleton.offsets * factor, hierarchy_text=None)
    motion = random_motion(skeleton, n_frames, seed=4, scale=3.0)
    values = motion.channels.copy()
    values[:, skeleton.position_index[0]] = [0.0, 45.0 * factor, 0.0] + np.linspace(0, 1, n_frames)[:, None] * [0, 0, 9]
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
    blob = gltf.binary_blob() if view.buffer == 0 and gltf.buffers[0].uri is None else \
        gltf.get_data_from_buffer_uri(gltf.buffers[view.buffer].uri)
    width, dtype = WIDTH[acc.type], np.dtype(DTYPES[acc.componentType])
    assert view.byteLength == acc.count * width * dtype.itemsize and not view.byteStride
    return np.frombuffer(blob, dtype, acc.count * width, view.byteOffset + acc.byteOffset).reshape(acc.count, width)


def animation_accessors(gltf: pygltflib.GLTF2) -> set[int]:
    return {index for animation in gltf.animations for sampler in animation.samplers
            for index in (sampler.input, sampler.output)}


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
    ends = [j for j, end in enumerate(skel.end_sites) if end is not None]
    body = skel.n_joints + len(ends) + 1
    assert gltf.scene == 0 and gltf.scenes[0].nodes == [0, body] and gltf.asset.version == "2.0"
    names = [node.name for node in gltf.nodes]
    assert names == ["walk", *skel.names, *(f"{skel.names[j]}_end" for j in ends), "walk_body"]
    assert node_parents(gltf) == [-1, *(skel.parents + 1).tolist(), *(j + 1 for j in ends), -1]
    assert np.allclose([node.translation for node in gltf.nodes[1:body]],
                       np.vstack([skel.offsets, *(skel.end_sites[j] for j in ends)]) * 0.01, atol=1e-12)
    assert gltf.nodes[0].rotation == [0.0, 0.0, 0.0, 1.0] and export.up == "+y" and export.mesh

    (animation,) = gltf.animations
    rotating = [j for j in range(skel.n_joints) if skel.has_rotation(j)]
    targets = [(channel.target.node, channel.target.path) for channel in animation.channels]
    assert targets == [(j + 1, "rotation") for j in rotating] + [(1, "translation")]  # only Hips has positions
    for index in animation_accessors(gltf):
        acc, values = gltf.accessors[index], accessor(gltf, index)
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


# ---------------------------------------------------------------------------- the skin and the body
def rest_world(gltf: pygltflib.GLTF2) -> np.ndarray:
    """Every node's world matrix (nodes, 4, 4) from the nodes' translations and rotations."""
    parents = node_parents(gltf)
    world = np.zeros((len(gltf.nodes), 4, 4))
    for i, node in enumerate(gltf.nodes):
        assert parents[i] < i and node.matrix is None and node.scale is None  # parents first; no scales
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(node.rotation or [0, 0, 0, 1]).as_matrix()
        local[:3, 3] = node.translation or [0, 0, 0]
        world[i] = local if parents[i] < 0 else world[parents[i]] @ local
    return world


def body_parts(gltf: pygltflib.GLTF2) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The body's vertices, their joints (rigid weights checked) and its closed parts (vertex
    indices of each connected piece of surface)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    (primitive,) = gltf.meshes[0].primitives
    vertices = accessor(gltf, primitive.attributes.POSITION)
    joints, weights = accessor(gltf, primitive.attributes.JOINTS_0), accessor(gltf, primitive.attributes.WEIGHTS_0)
    assert np.array_equal(weights, np.tile([1.0, 0.0, 0.0, 0.0], (len(vertices), 1)))  # rigid, summing to 1
    assert (joints[:, 1:] == 0).all()
    triangles = accessor(gltf, primitive.indices).reshape(-1, 3).astype(np.intp)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    n = len(vertices)
    _, label = connected_components(coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)))
    # closed and consistently wound: every directed edge once, and its reverse once
    keys = edges[:, 0] * n + edges[:, 1]
    assert len(np.unique(keys)) == len(keys) and np.isin(edges[:, 1] * n + edges[:, 0], keys).all()
    a, b, c = (vertices[triangles[:, k]].astype(float) for k in range(3))
    volume = np.bincount(label[triangles[:, 0]], np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0)
    assert (volume > 0).all(), "a part is wound inside out"
    parts = [np.flatnonzero(label == k) for k in range(label.max() + 1)]
    assert all(len(np.unique(joints[part, 0])) == 1 for part in parts)  # a part moves with one joint
    return vertices, joints[:, 0], parts


def check_skin(gltf: pygltflib.GLTF2, motion: ms.Motion, scale: float, mesh: bool = True) -> None:
    """The glTF rules for skins, meshes and buffers, and a skin whose joints are the BVH's,
    bound in the BVH rest pose; with ``mesh``, a body: a closed part at each bone."""
    skel = motion.skeleton
    n = skel.n_joints
    (skin,) = gltf.skins
    assert skin.joints == list(range(1, n + 1)) and [gltf.nodes[j].name for j in skin.joints] == list(skel.names)
    parents = node_parents(gltf)
    roots = [j + 1 for j in range(n) if skel.parents[j] < 0]
    assert [parents[j] for j in skin.joints] == [p + 1 if p >= 0 else 0 for p in skel.parents]  # one tree
    assert skin.skeleton == (roots[0] if len(roots) == 1 else 0)  # the joints' closest common root
    ibm = gltf.accessors[skin.inverseBindMatrices]
    assert (ibm.type, ibm.componentType, ibm.count) == ("MAT4", pygltflib.FLOAT, n)
    matrices = accessor(gltf, skin.inverseBindMatrices).reshape(n, 4, 4).transpose(0, 2, 1)  # column-major
    world = rest_world(gltf)
    assert np.allclose(matrices @ world[skin.joints], np.eye(4), atol=1e-6)  # bound at rest
    blob_length = gltf.buffers[0].byteLength
    attribute_views, index_views = set(), set()
    if mesh:
        (node,) = [i for i, node in enumerate(gltf.nodes) if node.mesh is not None]
        body = gltf.nodes[node]
        assert body.skin == 0 and parents[node] == -1 and node in gltf.scenes[0].nodes  # not under a joint
        assert body.translation is None and body.rotation is None and body.matrix is None
        (primitive,) = gltf.meshes[body.mesh].primitives
        assert primitive.mode == pygltflib.TRIANGLES and gltf.materials[primitive.material]
        attrs = primitive.attributes
        position = gltf.accessors[attrs.POSITION]
        values = accessor(gltf, attrs.POSITION)
        assert position.min == values.min(axis=0).tolist() and position.max == values.max(axis=0).tolist()
        assert gltf.accessors[attrs.JOINTS_0].componentType == (pygltflib.UNSIGNED_BYTE if n <= 256
                                                                 else pygltflib.UNSIGNED_SHORT)
        assert gltf.accessors[attrs.WEIGHTS_0].componentType == pygltflib.FLOAT
        assert gltf.accessors[primitive.indices].componentType == (pygltflib.UNSIGNED_SHORT if position.count <= 65535
                                                                   else pygltflib.UNSIGNED_INT)
        assert accessor(gltf, primitive.indices).max() < position.count
        attribute_views = {gltf.accessors[a].bufferView for a in (attrs.POSITION, attrs.JOINTS_0, attrs.WEIGHTS_0)}
        index_views = {gltf.accessors[primitive.indices].bufferView}
        vertices, joints, parts = body_parts(gltf)
        assert joints.max() < n
        # each part in its joint's frame (metres, the BVH's axes): a capsule from the joint to a
        # child joint that does not move in that frame or to an End Site (its centre half way),
        # or a ball on a joint where no bone starts (its centre on the joint)
        local = np.einsum("vab,vb->va", matrices[joints], np.column_stack([vertices, np.ones(len(vertices))]))[:, :3]
        found = [(int(joints[part[0]]), 2 * local[part].mean(axis=0) / scale) for part in parts]
        bones = []
        for c in range(n):
            columns = skel.position_xyz(c)
            place = motion.channels[:, columns] if columns.size else skel.offsets[c][None]
            if skel.parents[c] >= 0 and np.ptp(place, axis=0).max() < 1e-9 and np.linalg.norm(place[0]) > 0:
                bones.append((int(skel.parents[c]), place[0]))
        bones += [(j, end) for j, end in enumerate(skel.end_sites) if end is not None and end.any()]
        tolerance = 1e-5 / scale  # 10 micrometres: float32 metres
        for j, end in bones:  # every bone, once
            assert sum(k == j and np.allclose(centre, end, atol=tolerance) for k, centre in found) == 1
        balls = [(k, centre) for k, centre in found
                 if not any(k == j and np.allclose(centre, end, atol=tolerance) for j, end in bones)]
        starts = {j for j, _ in bones}
        assert all(np.allclose(centre, 0, atol=tolerance) and skel.parents[k] >= 0 and k not in starts
                   for k, centre in balls)
        assert len({k for k, _ in balls}) == len(balls) == len(found) - len(bones)
        if "Head" in skel.names:
            assert skel.index("Head") in {k for k, _ in found}  # a head
    else:
        assert not gltf.meshes and gltf.scenes[0].nodes == [0]
    for i, view in enumerate(gltf.bufferViews):
        assert view.byteOffset % 4 == 0 and view.byteOffset + view.byteLength <= blob_length
        assert view.target == (34962 if i in attribute_views else 34963 if i in index_views else None)
    assert blob_length % 4 == 0


def khronos_report(path: Path) -> dict:
    """The Khronos glTF-Validator's report on ``path``; skips without Node.js or the validator."""
    node = shutil.which("node")
    if node is None:
        pytest.skip(f"Node.js not found: install it (Debian: apt-get install nodejs npm), then run `{INSTALL}`")
    if not VALIDATOR.exists():
        pytest.skip(f"gltf-validator not installed in {VALIDATOR.parents[2]}: run `{INSTALL}` (.ci/run does)")
    done = subprocess.run([node, str(VALIDATE), str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize(("name", "suffix", "mesh"), [
    ("demo", ".glb", True), ("demo", ".gltf", True), ("demo", ".glb", False), ("z-up", ".glb", True),
    ("odd-channels", ".glb", True), ("two-roots", ".glb", True), ("cmu", ".glb", True), ("many-joints", ".glb", True),
    ("walk_normal_001", ".glb", True), ("walk_normal_001", ".glb", False)])
def test_the_skin_and_the_body_follow_the_gltf_rules(name, suffix, mesh, tmp_path):
    from pygltflib.validator import validate

    motion = clip(name)
    path = tmp_path / f"clip{suffix}"
    export = write_gltf(motion, path, unit="cm" if name in ("two-roots", "odd-channels", "many-joints") else None,
                        mesh=mesh)
    assert export.mesh == mesh
    gltf = pygltflib.GLTF2().load(str(path))
    check_skin(gltf, motion, export.scale, mesh)
    if name == "many-joints":  # the wide types are the ones checked
        (primitive,) = gltf.meshes[0].primitives
        assert (gltf.accessors[primitive.attributes.JOINTS_0].componentType,
                gltf.accessors[primitive.indices].componentType) == (pygltflib.UNSIGNED_SHORT, pygltflib.UNSIGNED_INT)
    with pytest.warns(UserWarning, match="provisional"):
        assert validate(gltf) == []
    issues = khronos_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"]
    # infos: End Site nodes are empty; without a body nothing uses the skin (it still makes an armature)
    assert {m["code"] for m in issues["messages"]} <= {"NODE_EMPTY", *(() if mesh else ("UNUSED_OBJECT",))}


def test_no_mesh_writes_the_same_skeleton_and_animation(tmp_path):
    walk = ms.demo_walk()
    write_gltf(walk, tmp_path / "walk.glb")
    (tmp_path / "bones").mkdir()
    write_gltf(walk, tmp_path / "bones" / "walk.glb", mesh=False)
    body, bones = (pygltflib.GLTF2().load(str(tmp_path / name)) for name in ("walk.glb", "bones/walk.glb"))
    assert [n.name for n in body.nodes[:-1]] == [n.name for n in bones.nodes]
    assert body.skins[0].joints == bones.skins[0].joints
    assert np.array_equal(accessor(body, body.skins[0].inverseBindMatrices),
                          accessor(bones, bones.skins[0].inverseBindMatrices))
    assert len(bones.binary_blob()) < len(body.binary_blob()) - 8 * 1024
    for b, a in zip(body.animations[0].samplers, bones.animations[0].samplers):
        assert np.array_equal(accessor(body, b.output), accessor(bones, a.output))


# ---------------------------------------------------------------------------- a real loader
def three_js(path: Path, times: np.ndarray) -> dict:
    """What three.js's GLTFLoader and AnimationMixer make of ``path`` at ``times``: every node's
    world position, which nodes are bones, the skinned meshes' bones and world vertices (see
    tools/gltf_positions.mjs); skips without Node.js or three.js."""
    node = shutil.which("node")
    if node is None:
        pytest.skip(f"Node.js not found: install it (Debian: apt-get install nodejs npm), then run `{INSTALL}`")
    if not THREE.exists():
        pytest.skip(f"three.js not installed in {THREE.parents[2]}: run `{INSTALL}` (.ci/run does)")
    got = subprocess.run([node, str(SCRIPT), str(path), ",".join(map(repr, times.tolist()))],
                         capture_output=True, text=True, timeout=120)
    assert got.returncode == 0, got.stderr
    return json.loads(got.stdout)


def clip(name: str) -> ms.Motion:
    if name == "demo":
        return ms.demo_walk()
    if name == "z-up":
        return z_up_walk()
    if name == "odd-channels":
        return odd_channels()
    if name == "two-roots":
        return two_roots()
    if name == "cmu":
        return cmu_walk()
    if name == "many-joints":  # JOINTS_0 beyond bytes, indices beyond shorts: 40 arms of 50 joints
        spec: list = [("Root", None, (0.0, 0.0, 0.0))]
        for arm in range(40):
            angle = 2 * np.pi * arm / 40
            step = (2.0 * np.cos(angle), 1.0, 2.0 * np.sin(angle))
            spec += [(f"A{arm}_{k}", "Root" if k == 0 else f"A{arm}_{k - 1}", step) for k in range(50)]
        return random_motion(tree_skeleton(spec), 8, scale=0.5)
    return ms.read_bvh(bandai(name))


@pytest.mark.parametrize(("name", "suffix", "mesh"), [
    ("demo", ".glb", True), ("demo", ".gltf", True), ("z-up", ".glb", True), ("odd-channels", ".glb", True),
    ("two-roots", ".glb", True), ("walk_normal_001", ".glb", True), ("walk_normal_001", ".glb", False),
    ("walk-left_proud_001", ".glb", True)])
def test_a_gltf_round_trip_through_three_js_gives_the_bvh_world_positions_and_a_skin_of_its_joints(
        name, suffix, mesh, tmp_path):
    motion = clip(name)
    path = tmp_path / f"clip{suffix}"
    export = write_gltf(motion, path, unit="cm", mesh=mesh)
    times = np.arange(motion.n_frames) * motion.frame_time
    three = three_js(path, times)
    pose = forward_kinematics(motion)
    n, n_points = motion.skeleton.n_joints, len(pose.names)
    assert three["names"] == ["clip", *pose.names, *(["clip_body"] if mesh else [])]
    positions = np.array(three["positions"])
    expected = TO_Y_UP[export.up](pose.positions * export.scale)
    assert np.abs(positions[:, 0]).max() == 0.0
    error = np.abs(positions[:, 1:n_points + 1] - expected).max()
    assert error < 1e-4, f"{name}: three.js is {error:.2g} m off"
    # the file's skin: three.js made the BVH's joints, and only them, its bones
    assert three["bones"] == [False, *[True] * n, *[False] * (len(three["names"]) - n - 1)]
    if mesh:
        (skinned,) = three["skinned"]
        assert skinned["node"] == len(three["names"]) - 1 and skinned["bones"] == list(range(1, n + 1))
    else:
        assert three["skinned"] == []


@pytest.mark.parametrize(("name", "suffix"), [("demo", ".glb"), ("demo", ".gltf"), ("z-up", ".glb"),
                                              ("odd-channels", ".glb"), ("two-roots", ".glb"), ("cmu", ".glb"),
                                              ("many-joints", ".glb"), ("walk_normal_001", ".glb"),
                                              ("walk-left_proud_001", ".glb")])
def test_three_js_skins_the_body_as_our_forward_kinematics_moves_the_joints(name, suffix, tmp_path):
    motion = clip(name)
    path = tmp_path / f"clip{suffix}"
    export = write_gltf(motion, path, unit="cm")
    frames = np.linspace(0, motion.n_frames - 1, 5).round().astype(int)
    (skinned,) = three_js(path, frames * motion.frame_time)["skinned"]
    expected = skinned_body(path, motion, export, frames)
    error = np.abs(np.array(skinned["vertices"]) - expected).max()
    assert error < 1e-4, f"{name}: three.js skins the body {error:.2g} m off"
    moved = np.abs(expected - expected[:1]).max()
    assert moved > 100 * error  # the body moves


def skinned_body(path: Path, motion: ms.Motion, export: GltfExport, frames: np.ndarray) -> np.ndarray:
    """The body's vertices in the world at ``frames`` (frames, vertices, 3) as glTF skinning
    places them: each vertex follows its joint's world transform, here from our forward
    kinematics."""
    gltf = pygltflib.GLTF2().load(str(path))
    (primitive,) = gltf.meshes[0].primitives
    vertices = accessor(gltf, primitive.attributes.POSITION).astype(float)
    joints = accessor(gltf, primitive.attributes.JOINTS_0)[:, 0].astype(np.intp)
    n = motion.skeleton.n_joints
    inverse_bind = accessor(gltf, gltf.skins[0].inverseBindMatrices).reshape(n, 4, 4).transpose(0, 2, 1)
    local = np.einsum("vab,vb->va", inverse_bind[joints], np.column_stack([vertices, np.ones(len(vertices))]))
    pose = forward_kinematics(motion)
    turned = Rotation.from_quat(pose.rotations[frames][:, joints].reshape(-1, 4)).apply(
        np.tile(local[:, :3], (len(frames), 1)))
    world = pose.positions[frames][:, joints] * export.scale + turned.reshape(len(frames), -1, 3)
    return TO_Y_UP[export.up](world)


def blender(path: Path, times: np.ndarray, tmp_path: Path) -> dict:
    """What Blender's glTF importer makes of ``path``: objects, armatures, meshes, the bones'
    heads and the meshes' vertices at ``times`` (see tools/gltf_blender.py); skips without
    Blender."""
    program = shutil.which("blender")
    if program is None:
        pytest.skip("Blender not found: install it (Debian: apt-get install blender; .ci/run does)")
    out = tmp_path / "blender.json"
    # Blender's Python takes NumPy (its importer needs it) from the first Python on PATH: ours
    path_env = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    got = subprocess.run([program, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                          str(BLENDER), "--", str(path), ",".join(map(repr, times.tolist())), str(out)],
                         capture_output=True, text=True, timeout=300, env={**os.environ, "PATH": path_env})
    assert got.returncode == 0 and out.exists(), got.stdout[-3000:] + got.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.mark.parametrize(("name", "mesh"), [("demo", True), ("z-up", True), ("two-roots", True), ("cmu", True),
                                            ("walk_normal_001", True), ("walk_normal_001", False)])
def test_blender_imports_an_armature_of_the_bvh_joints_that_moves_as_the_bvh(name, mesh, tmp_path):
    motion = clip(name)
    path = tmp_path / "clip.glb"
    export = write_gltf(motion, path, mesh=mesh)
    frames = np.linspace(0, motion.n_frames - 1, 4).round().astype(int)
    got = blender(path, frames * motion.frame_time, tmp_path)
    skel = motion.skeleton
    (armature,) = got["armatures"]  # one armature, its bones the BVH's joints, in its hierarchy
    assert armature["name"] == "clip" and armature["bones"] == list(skel.names)
    assert armature["parents"] == [skel.names[p] if p >= 0 else None for p in skel.parents]
    objects = {name: (kind, parent, bone) for name, kind, parent, bone in got["objects"]}
    ends = [f"{skel.names[j]}_end" for j, end in enumerate(skel.end_sites) if end is not None]
    assert {end: objects[end] for end in ends} == {
        end: ("EMPTY", "clip", end.removesuffix("_end")) for end in ends}  # End Sites ride on their bones
    assert len(objects) == 1 + len(ends) + mesh
    pose = forward_kinematics(motion)
    expected = TO_Y_UP[export.up](pose.positions[frames][:, :skel.n_joints] * export.scale)
    error = np.abs(np.array(got["heads"][0]) - expected).max()
    assert error < 1e-4, f"{name}: Blender's bones are {error:.2g} m off"
    if mesh:
        (body,) = got["meshes"]
        assert objects[body["name"]] == ("MESH", "clip", None) and body["armature"] == ["clip"]
        assert sorted(body["groups"]) == sorted(skel.names)
        expected = skinned_body(path, motion, export, frames)
        error = np.abs(np.array(body["vertices"]) - expected).max()
        assert error < 1e-4, f"{name}: Blender skins the body {error:.2g} m off"
        assert np.abs(expected - expected[:1]).max() > 100 * error  # the body moves
    else:
        assert got["meshes"] == []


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


@pytest.mark.parametrize(("height", "unit", "sure"), [(30.0, "cmu", True), (24.8, "cmu", True), (40.0, "cmu", True),
                                                      (170.0, "cm", True), (6.0, "ft", True), (10.0, "ft", False)])
def test_a_cmu_rig_is_guessed_in_cmu_units(height, unit, sure, tmp_path):
    motion = cmu_walk(height)
    export = write_gltf(motion, tmp_path / "cmu.glb")
    assert (export.unit, export.scale, export.sure) == (unit, UNITS[unit], sure)
    assert export.note.startswith(f"unit {unit} guessed from the body height of a CMU rig")
    if unit == "cmu":
        assert export.height == pytest.approx(height * 0.0254 / 0.45, rel=0.05)  # a person: 1.4 to 2.3 m
        assert "17.7 to 44.3 is 1 to 2.5 m in cmu" in export.note


def test_only_a_cmu_rig_is_guessed_in_cmu_units(tmp_path):
    motion = cmu_walk(30.0)
    names = tuple(name.replace("HipJoint", "Hip").replace("LowerBack", "Waist") for name in motion.skeleton.names)
    other = ms.Motion(dataclasses.replace(motion.skeleton, names=names), motion.channels, motion.frame_time)
    export = write_gltf(other, tmp_path / "other.glb")
    assert (export.unit, export.sure) == ("inch", False) and "CMU" not in export.note
    lower = ms.Motion(dataclasses.replace(motion.skeleton, names=tuple(n.lower() for n in motion.skeleton.names)),
                      motion.channels, motion.frame_time)
    assert write_gltf(lower, tmp_path / "lower.glb").unit == "cmu"  # CMU's ASF names are lower case


@pytest.mark.parametrize("unit", [0.0254 / 0.45, "0.0564444", " 5.64444E-2 "])
def test_the_unit_can_be_a_number_of_metres_per_file_unit(unit, tmp_path):
    motion = cmu_walk(30.0)
    export = write_gltf(motion, tmp_path / "cmu.glb", unit=unit)
    assert (export.scale, export.guessed, export.sure) == (pytest.approx(0.0564444), False, True)
    assert export.unit == "0.0564444 m" and export.note.startswith("unit 0.0564444 m given")
    gltf = pygltflib.GLTF2().load(str(tmp_path / "cmu.glb"))
    up_leg = motion.skeleton.index("LeftUpLeg")
    assert gltf.nodes[up_leg + 1].translation == pytest.approx(motion.skeleton.offsets[up_leg] * 0.0564444)
    assert export.height == pytest.approx(1.69, abs=0.02)


@pytest.mark.parametrize("unit", ["0", "-0.01", "nan", "inf", -1.0, 0.0, "1/0.45", ""])
def test_a_unit_number_must_be_positive_and_finite(unit, tmp_path):
    with pytest.raises(ms.SettingsError, match="unit"):
        write_gltf(ms.demo_walk(), tmp_path / "walk.glb", unit=unit)
    assert not list(tmp_path.iterdir())


def test_a_unit_that_makes_lengths_beyond_float32_is_refused(tmp_path):
    with pytest.raises(ms.MotionError, match="huge values"):
        write_gltf(ms.demo_walk(), tmp_path / "walk.glb", unit=1e38)  # 171 units: 1.7e40 m
    assert write_gltf(ms.demo_walk(), tmp_path / "walk.glb", unit=1e30).height == pytest.approx(1.713e32, rel=1e-3)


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


def test_cli_takes_a_unit_in_metres_per_file_unit_and_no_mesh(tmp_path):
    motion = cmu_walk(30.0)
    ms.write_bvh(motion, tmp_path / "02_01.bvh")
    done = run_cli("export", str(tmp_path / "02_01.bvh"), "-o", str(tmp_path / "02_01.glb"), "--unit", "0.056444",
                   "--no-mesh")
    assert done.returncode == 0, done.stderr
    assert "unit 0.056444 m given" in done.stderr
    gltf = pygltflib.GLTF2().load(str(tmp_path / "02_01.glb"))
    assert not gltf.meshes and len(gltf.skins) == 1
    up_leg = motion.skeleton.index("LeftUpLeg")
    assert gltf.nodes[up_leg + 1].translation == pytest.approx(motion.skeleton.offsets[up_leg] * 0.056444)
    done = run_cli("export", str(tmp_path / "02_01.bvh"), "-o", str(tmp_path / "guessed.glb"))
    assert done.returncode == 0 and "unit cmu guessed from the body height of a CMU rig" in done.stderr


def test_transfer_to_gltf_takes_the_export_options_and_writes_the_export_file(tmp_path):
    neutral, proud = ms.demo_clips()
    ms.write_bvh(neutral, tmp_path / "walk.bvh")
    ms.write_bvh(proud, tmp_path / "proud.bvh")
    for folder in ("direct", "exported"):
        (tmp_path / folder).mkdir()
    options = ("--unit", "0.01", "--up", "y", "--no-mesh")
    done = run_cli("transfer", str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"),
                   "-o", str(tmp_path / "direct" / "styled.glb"), *options)
    assert done.returncode == 0 and "unit 0.01 m given; up +Y given" in done.stderr, done.stderr
    done = run_cli("transfer", str(tmp_path / "walk.bvh"), "--style", str(tmp_path / "proud.bvh"),
                   "-o", str(tmp_path / "exported" / "styled.bvh"), "--up", "y", "--precision", "shortest")
    assert done.returncode == 0, done.stderr
    done = run_cli("export", str(tmp_path / "exported" / "styled.bvh"), "-o", str(tmp_path / "exported" / "styled.glb"),
                   *options)
    assert done.returncode == 0, done.stderr
    direct = (tmp_path / "direct" / "styled.glb").read_bytes()
    assert direct == (tmp_path / "exported" / "styled.glb").read_bytes()
    assert not pygltflib.GLTF2().load(str(tmp_path / "direct" / "styled.glb")).meshes


@pytest.mark.parametrize(("command", "output", "options", "refused"), [
    ("transfer", "out.bvh", ("--unit", "cm"), "--unit is"),
    ("transfer", "out.bvh", ("--no-mesh",), "--no-mesh is"),
    ("export", "out.npz", ("--unit", "cm", "--no-mesh"), "--unit and --no-mesh are"),
    ("export", "out.npz", ("--up", "z"), "--up is"),
])
def test_gltf_options_are_refused_for_other_outputs(command, output, options, refused, tmp_path):
    ms.write_bvh(ms.demo_walk(), tmp_path / "walk.bvh")
    styles = ("--style", str(tmp_path / "walk.bvh")) if command == "transfer" else ()
    done = run_cli(command, str(tmp_path / "walk.bvh"), *styles, "-o", str(tmp_path / output), *options)
    assert done.returncode == 2 and f"{refused} for .glb/.gltf output" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / output).exists()


@pytest.mark.parametrize(("unit", "message"), [("-1", "must be positive and finite"), ("nan", "must be positive"),
                                               ("furlong", "unknown unit 'furlong'")])
def test_cli_refuses_a_bad_unit_before_reading(unit, message, tmp_path):
    done = run_cli("export", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "walk.glb"), "--unit", unit)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


# ---------------------------------------------------------------------------- every entry point
def test_a_batch_to_gltf_writes_each_file_as_transfer_to_gltf_and_export_do(tmp_path):
    from motionstyle.batch import run_batch
    from motionstyle.pipeline import transfer_file, transfer_to_gltf

    neutral, proud = ms.demo_clips()
    (tmp_path / "takes" / "day1").mkdir(parents=True)
    ms.write_bvh(neutral, tmp_path / "takes" / "day1" / "walk.bvh")
    ms.write_bvh(neutral[:60], tmp_path / "takes" / "short.bvh")
    settings = {"joints": "upper-body", "up": [0.0, 1.0, 0.0]}
    report = run_batch(tmp_path / "takes", [(ms.StyleTransfer(**settings, timing="keep"), proud)], tmp_path / "styled",
                       suffix=".glb", unit="0.01", up="y", mesh=False)
    assert (len(report.done), report.failed, report.return_code) == (2, [], 0)
    assert sorted(p.relative_to(tmp_path / "styled").as_posix() for p in (tmp_path / "styled").rglob("*.*")) == [
        "day1/walk.glb", "short.glb"]
    (tmp_path / "direct").mkdir()
    kept = ms.StyleTransfer(**settings, timing="keep")
    _, written = transfer_to_gltf(tmp_path / "takes" / "day1" / "walk.bvh", [(kept, proud)],
                                  tmp_path / "direct" / "walk.glb", unit="0.01", up="y", mesh=False)
    assert written.note == "unit 0.01 m given; up +Y given"
    transfer_file(tmp_path / "takes" / "day1" / "walk.bvh", [(ms.StyleTransfer(**settings, timing="keep"), proud)],
                  tmp_path / "direct" / "walk.bvh", precision="shortest")
    (tmp_path / "exported").mkdir()
    write_gltf(ms.read_bvh(tmp_path / "direct" / "walk.bvh"), tmp_path / "exported" / "walk.glb", unit="0.01", up="y",
               mesh=False)
    batch = (tmp_path / "styled" / "day1" / "walk.glb").read_bytes()
    assert batch == (tmp_path / "direct" / "walk.glb").read_bytes() == (tmp_path / "exported" / "walk.glb").read_bytes()
    again = run_batch(tmp_path / "takes", [(ms.StyleTransfer(**settings, timing="keep"), proud)], tmp_path / "styled",
                      suffix=".glb")
    assert len(again.skipped) == 2 and not again.done  # resumable: the .glb outputs exist


def test_a_batch_to_gltf_warns_of_an_unsure_unit_guess(tmp_path):
    from motionstyle.batch import run_batch

    neutral, proud = ms.demo_clips()
    (tmp_path / "takes").mkdir()
    ms.write_bvh(scaled(neutral, 0.1), tmp_path / "takes" / "tiny.bvh")  # 17 cm tall in cm
    report = run_batch(tmp_path / "takes", [(ms.StyleTransfer(timing="keep"), scaled(proud, 0.1))], tmp_path / "styled",
                       suffix=".gltf")
    (done,) = report.done
    assert any("unsure" in message for message in done.warnings), done.warnings
    assert json.loads((tmp_path / "styled" / "tiny.gltf").read_text())["skins"]


@pytest.mark.parametrize(("settings", "message"), [
    ({"suffix": ".fbx"}, "suffix must be one of .bvh, .glb, .gltf"),
    ({"unit": "cm"}, "unit, up and mesh are for glTF outputs"),
    ({"mesh": False}, "unit, up and mesh are for glTF outputs"),
    ({"suffix": ".glb", "positions": "root"}, "positions='root' is for BVH outputs"),
    ({"suffix": ".glb", "unit": "furlong"}, "unknown unit 'furlong'"),
    ({"suffix": ".glb", "up": "w"}, "unknown up axis 'w'"),
])
def test_a_batch_refuses_gltf_settings_that_cannot_apply_before_any_file(settings, message, tmp_path):
    from motionstyle.batch import run_batch

    (tmp_path / "takes").mkdir()
    ms.write_bvh(ms.demo_walk(), tmp_path / "takes" / "walk.bvh")
    with pytest.raises(ms.SettingsError, match=message):
        run_batch(tmp_path / "takes", [(ms.StyleTransfer(timing="keep"), ms.demo_walk())], tmp_path / "styled",
                  **settings)
    assert not (tmp_path / "styled").exists()


def test_cli_batch_writes_gltf_with_the_export_options(tmp_path):
    neutral, proud = ms.demo_clips()
    (tmp_path / "takes").mkdir()
    ms.write_bvh(neutral, tmp_path / "takes" / "walk.bvh")
    ms.write_bvh(proud, tmp_path / "proud.bvh")
    done = run_cli("batch", str(tmp_path / "takes"), "--style", str(tmp_path / "proud.bvh"), "-o",
                   str(tmp_path / "styled"), "--format", "glb", "--unit", "cm", "--no-mesh", "--workers", "1")
    assert done.returncode == 0 and "1 restyled" in done.stderr, done.stderr
    gltf = pygltflib.GLTF2().load(str(tmp_path / "styled" / "walk.glb"))
    assert len(gltf.skins) == 1 and not gltf.meshes
    for options, refused in ((("--unit", "cm"), "--unit is"), (("--format", "gltf", "--positions", "root"),
                                                                "--positions root is for BVH output")):
        done = run_cli("batch", str(tmp_path / "takes"), "--style", str(tmp_path / "proud.bvh"), "-o",
                       str(tmp_path / "other"), *options)
        assert done.returncode == 2 and refused in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "other").exists()


def test_a_batch_to_gltf_refuses_two_inputs_with_one_output(tmp_path):
    from motionstyle.batch import plan_batch

    (tmp_path / "takes").mkdir()
    ms.write_bvh(ms.demo_walk(), tmp_path / "takes" / "walk.bvh")
    ms.write_bvh(ms.demo_walk(), tmp_path / "takes" / "walk.BVH")
    assert len(plan_batch(tmp_path / "takes", tmp_path / "styled")) == 2  # as BVH, each keeps its name
    with pytest.raises(ms.OutputError, match=r"walk\.glb: the output of both .*walk\.BVH and .*walk\.bvh"):
        plan_batch(tmp_path / "takes", tmp_path / "styled", ".glb")
