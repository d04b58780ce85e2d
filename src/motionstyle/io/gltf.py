"""glTF 2.0 export: a clip as a skeleton of nodes with one animation, in metres and Y-up.

:func:`write_gltf` writes binary glTF (GLB) when the file name ends in ``.glb``, else the JSON
form (``.gltf``) with its buffer embedded as a base64 data URI; either through pygltflib, and
atomically (:func:`~motionstyle.io.files.atomic_write`).

Content
-------
* Node 0, named after the file (``walk`` for ``walk.glb``), is the skeleton's root node: its
  rotation turns the clip's up axis to glTF's +Y (see *Up axis*), its children are the BVH's
  ROOT joints.
* Node ``j + 1`` is joint ``j`` (file order), named exactly as in the file, with the BVH's
  hierarchy, its OFFSET (in metres) as translation and no rotation: at rest, the BVH rest pose.
* Then one leaf node per End Site, in joint order, named ``<joint>_end`` (as in
  :class:`~motionstyle.fk.Pose`; the nodes line up with its points) with the End Site's
  OFFSET as translation, so that a viewer drawing a bone to each node draws the chains' last
  bones too.
* One skin, named after the file: its joints are the BVH's joints (nodes 1 to ``n_joints``, in
  file order), its skeleton root the BVH's ROOT joint (node 0 if there are several), and its
  inverse bind matrices those of the rest pose (each joint's node at rest, in the scene: node
  0's rotation, then the joint's rest position). Blender imports it as an armature.
* Unless ``mesh=False``: a body, a mesh bound to the skin, on a node of its own at the scene's
  root (named ``<file>_body``; glTF ignores a skinned mesh node's transform, and it has
  none). It is a capsule per bone (8 sides) from each joint to each child joint or End Site
  whose place in the joint's frame does not move (no position channels, or constant ones: the
  bone from a ``joint_Root`` on the floor to the moving ``Hips`` is not drawn), a ball at a
  joint where no bone starts (a head, a hand or toes whose End Site lies on the joint), each
  vertex weighted 1.0 to the bone's joint (``JOINTS_0`` unsigned bytes, or shorts beyond 256
  joints; ``WEIGHTS_0`` floats), one grey material, no normals (viewers shade it flat).
  Capsules are ``min(0.2 * length, 0.035 * height)`` thick in radius, the head's
  ``min(0.4 * length, 0.05 * height)`` (from a leaf of the head group) or its ball
  ``0.06 * height``, other balls ``0.025 * height`` at most, where height is the body height
  below.
* One animation, named after the file: a ``rotation`` channel for every joint with rotation
  channels (unit quaternions x, y, z, w from its Euler channels read in its channel order, as
  :meth:`~motionstyle.motion.Motion.quaternions`; each one in the hemisphere of the frame
  before, so slerp takes the short way in every loader) and a ``translation`` channel for
  every joint with position channels (its positions in metres, which replace the OFFSET, as in
  :func:`~motionstyle.fk.forward_kinematics`); LINEAR, key times ``frame * frame_time``
  seconds. Keys and values are float32.
* Every buffer view starts on a 4-byte boundary; the mesh's have their targets (vertex
  attributes, indices), the others none.

Units
-----
glTF lengths are metres. ``unit`` gives the file's unit: a name of
:data:`~motionstyle.options.LENGTH_UNITS` (``"m"``, ``"cm"``, ``"mm"``, ``"inch"`` or
``"in"``, ``"ft"``, ``"cmu"``: the CMU database's 1/0.45 inch) or a number of metres per
file unit (``0.056444`` for CMU). Without it the unit is guessed from the body height: the
largest extent along the up axis of the joints and End Sites in one frame, over up to 256
frames spread across the clip. The guess is the unit in which that height is a person's 1 to
2.5 m; ``cmu`` only for a CMU rig (one with joints named ``LHipJoint``, ``RHipJoint`` and
``LowerBack``, in any case, as CMU's ASF files and their BVH conversions have), and then
before the others:

====== ===============================
unit   body height in the file's units
====== ===============================
cmu    17.7 to 44.3 (a CMU rig only)
m      1 to 2.5
ft     3.28 to 8.2
inch   39.4 to 98.4
cm     100 to 250
mm     1000 to 2500
====== ===============================

A height in none of these ranges (a child-sized or rescaled figure, an odd unit)
gets the unit whose metres come nearest the range, by ratio: the result's ``sure`` is then
false and its ``note`` says so.

Up axis
-------
``up`` gives the clip's up axis (``"y"``, ``"+z"``, ``"-x"``, ...); without it
:func:`~motionstyle.root.up_axis` finds it from the data (feet to head). Node 0 turns it to +Y
with a proper rotation, so a right-handed clip stays one: +Z by -90 degrees about X, that is
(x, y, z) -> (x, z, -y); -Z by +90 degrees about X; -Y by 180
degrees about X; +X by +90 and -X by -90 degrees about Z. The joints' data are not changed.

Examples
--------
>>> import motionstyle as ms, tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "walk.glb"
>>> export = write_gltf(ms.demo_walk(), path)
>>> export.unit, export.scale, export.guessed, export.up, round(export.height, 2)
('cm', 0.01, True, '+y', 1.71)
>>> print(export.note)
unit cm guessed from the body height, 171.3 file units (100 to 250 is 1 to 2.5 m in cm); up +Y found from the data
>>> write_gltf(ms.demo_walk(), path.with_suffix(".gltf"), unit="m", up="z", mesh=False).note
'unit m given; up +Z given, turned to +Y'
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib

from ..errors import MotionError, SettingsError
from ..fk import forward_kinematics, rest_positions
from ..groups import BodyGroups
from ..motion import Motion
from ..options import LENGTH_UNITS, __version__, length_unit
from ..root import up_axis
from ..rotations import quat_apply, quat_between
from ..skeleton import Skeleton
from .files import atomic_write

UNITS = LENGTH_UNITS
"""Metres per file unit, for each unit name :func:`write_gltf` takes (also ``"in"`` for inch)."""
HUMAN_HEIGHT = (1.0, 2.5)
"""The body heights, in metres, that make a guessed unit sure."""
CMU_JOINTS = frozenset({"lhipjoint", "rhipjoint", "lowerback"})
"""Joint names (lower case) that mark a CMU rig, whose unit may be guessed as ``cmu``."""
_GUESSED = ("m", "ft", "inch", "cm", "mm")
_S = math.sqrt(0.5)
UP_ROTATIONS = {"+x": (0.0, 0.0, _S, _S), "-x": (0.0, 0.0, -_S, _S), "+y": (0.0, 0.0, 0.0, 1.0),
                "-y": (1.0, 0.0, 0.0, 0.0), "+z": (-_S, 0.0, 0.0, _S), "-z": (_S, 0.0, 0.0, _S)}
"""Node 0's rotation (x, y, z, w) for each up axis: it turns that axis to +Y."""
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_HEIGHT_FRAMES = 256
_SIDES = 8  # of a capsule
_RIGID = 1e-3  # a bone whose far end moves less than this many body heights in its joint's frame is drawn
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_COMPONENTS = {np.dtype("<f4"): pygltflib.FLOAT, np.dtype("u1"): pygltflib.UNSIGNED_BYTE,
               np.dtype("<u2"): pygltflib.UNSIGNED_SHORT, np.dtype("<u4"): pygltflib.UNSIGNED_INT}
_TYPES = {1: pygltflib.SCALAR, 3: pygltflib.VEC3, 4: pygltflib.VEC4, 16: pygltflib.MAT4}


@dataclass(frozen=True)
class GltfExport:
    """What :func:`write_gltf` wrote: the scale and up axis it used, and why.

    Attributes
    ----------
    unit : str
        The file's unit: a key of :data:`UNITS`, or ``"<number> m"`` for a number given.
    scale : float
        Metres per file unit: every length was multiplied by it.
    guessed : bool
        Whether the unit was guessed from the body height (no ``unit`` given).
    sure : bool
        False if the guessed unit does not make the body 1 to 2.5 m tall (then check it).
    up : str
        The clip's up axis (``"+y"``, ``"-z"``, ...), turned to +Y by node 0.
    up_guessed : bool
        Whether the up axis was found from the data (no ``up`` given).
    height : float
        The body height in metres, as written.
    note : str
        One line saying how the unit and the up axis were chosen.
    mesh : bool
        Whether a body mesh was written (not with ``mesh=False``, nor for a skeleton with
        nothing to draw).
    """

    unit: str
    scale: float
    guessed: bool
    sure: bool
    up: str
    up_guessed: bool
    height: float
    note: str
    mesh: bool = False


def write_gltf(motion: Motion, path: str | os.PathLike[str], *, unit: str | float | None = None,
               up: str | None = None, mesh: bool = True, overwrite: bool = False) -> GltfExport:
    """Write ``motion`` as glTF 2.0: GLB for a ``.glb`` name, else ``.gltf`` with the buffer
    embedded (see the module for the content and the unit and up rules).

    Parameters
    ----------
    unit : str or float, optional
        The file's unit (a key of :data:`UNITS`, or ``"in"``), or metres per file unit (a
        positive number, or its text); guessed from the body height when omitted.
    up : str, optional
        The clip's up axis, ``"x"``, ``"y"`` or ``"z"`` with an optional sign; found from the
        data when omitted.
    mesh : bool
        Write a body (a capsule per bone) bound to the skin; without it, the skinned skeleton
        alone.
    overwrite : bool
        Replace an existing file.

    Raises
    ------
    SettingsError
        For an unknown ``unit`` or ``up``.
    MotionError
        If the clip has no frames, or a value is NaN, infinite or beyond float32 (in metres).
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    """
    target = Path(path)
    given, up = _unit(unit), _up(up)
    _check_values(motion, target, 1.0 if given is None else given[1])
    up_guessed, guessed = up is None, given is None
    if up is None:
        up = _axis_name(up_axis(motion))
    up_note = "found from the data" if up_guessed else "given" if up == "+y" else "given, turned to +Y"
    file_height = _height(motion, "xyz".index(up[1]))
    sure = True
    if given is None:
        cmu = is_cmu_rig(motion.skeleton)
        name, sure = _guess_unit(file_height, cmu)
        scale = UNITS[name]
        _check_values(motion, target, scale)
        low, high = HUMAN_HEIGHT
        human = f"{low:g} to {high:g} m"
        rig = " of a CMU rig" if cmu else ""
        unit_note = f"unit {name} guessed from the body height{rig}, {file_height:.4g} file units " + (
            f"({low / scale:.3g} to {high / scale:.3g} is {human} in {name})" if sure
            else f"({human} in no unit; {name}, the nearest, gives {file_height * scale:.3g} m: unsure)")
    else:
        name, scale = given
        unit_note = f"unit {name} given"
    gltf, body = _document(motion, target.stem, scale, UP_ROTATIONS[up], file_height if mesh else None)
    if target.suffix.lower() == ".glb":
        data = b"".join(gltf.save_to_bytes())
    else:
        gltf.convert_buffers(pygltflib.BufferFormat.DATAURI)
        data = gltf.gltf_to_json().encode("utf-8")
    with atomic_write(target, overwrite=overwrite) as handle:
        handle.write(data)
    return GltfExport(name, scale, guessed, sure, up, up_guessed, file_height * scale,
                      f"{unit_note}; up {up.upper()} {up_note}", body)


def check_gltf_settings(unit: str | float | None = None, up: str | None = None) -> None:
    """Refuse a ``unit`` or ``up`` that :func:`write_gltf` would refuse, before any work.

    Raises
    ------
    SettingsError
        For an unknown ``unit`` or ``up``, as :func:`write_gltf`.
    """
    _unit(unit)
    _up(up)


def is_cmu_rig(skeleton: Skeleton) -> bool:
    """Whether ``skeleton`` has the joints that mark a CMU rig (:data:`CMU_JOINTS`, any case)."""
    return CMU_JOINTS <= {name.lower() for name in skeleton.names}


def _unit(unit: str | float | None) -> tuple[str, float] | None:
    if unit is None:
        return None
    try:
        return length_unit(unit if isinstance(unit, str) else repr(float(unit)))
    except ValueError as exc:
        raise SettingsError(str(exc)) from None


def _up(up: str | None) -> str | None:
    if up is None:
        return None
    name = up.strip().lower()
    name = f"+{name}" if len(name) == 1 else name
    if name not in UP_ROTATIONS:
        raise SettingsError(f"unknown up axis {up!r}: choose x, y or z, with a sign if need be (-z)")
    return name


def _axis_name(direction: np.ndarray) -> str:
    axis = int(np.argmax(np.abs(direction)))
    return ("+" if direction[axis] > 0 else "-") + "xyz"[axis]


def _check_values(motion: Motion, path: Path, scale: float) -> None:
    """Refuse an empty clip, and values that are not finite float32 numbers, lengths in metres."""
    skel = motion.skeleton
    if motion.n_frames == 0:
        raise MotionError(f"{path}: no frames to write (a glTF animation needs one at least)")
    ends = [end for end in skel.end_sites if end is not None]
    duration = np.array([(motion.n_frames - 1) * motion.frame_time])
    angles = motion.channels[:, skel.rotation_index[skel.rotation_index >= 0]]
    lengths = [motion.channels[:, skel.position_index[skel.position_index >= 0]], skel.offsets, *ends]
    for values, factor in ((angles, 1.0), (duration, 1.0), *((v, scale) for v in lengths)):
        if not (np.abs(values) <= _FLOAT32_MAX / factor).all():  # also false for NaN
            raise MotionError(f"{path}: refusing to write NaN, infinite or huge values (glTF stores float32)")


def _height(motion: Motion, axis: int) -> float:
    """The largest extent along ``axis`` of the joints and End Sites in one frame."""
    step = -(-motion.n_frames // _HEIGHT_FRAMES)  # at most that many frames
    points = forward_kinematics(motion[::step]).positions[..., axis]
    return float(np.ptp(points, axis=1).max())


def _guess_unit(height: float, cmu: bool = False) -> tuple[str, bool]:
    """The unit that makes ``height`` 1 to 2.5 m (``cmu`` first for a CMU rig), or the one
    nearest by ratio; whether it does."""
    if not height > 0:
        return "m", False
    low, high = HUMAN_HEIGHT

    def miss(unit: str) -> float:
        metres = height * UNITS[unit]
        return max(math.log(low / metres), math.log(metres / high), 0.0)

    best = min(("cmu", *_GUESSED) if cmu else _GUESSED, key=miss)
    return best, miss(best) == 0.0


def _capsule() -> tuple[np.ndarray, np.ndarray]:
    """A capsule along +Z: vertices as (x, y, a, b), meaning (r x, r y, a L + b r) for a
    capsule of radius r and length L between its caps' centres, and triangles (outward,
    counter-clockwise seen from outside)."""
    k = _SIDES
    angle = 2 * np.pi * np.arange(k) / k
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    c = math.sqrt(0.5)
    rings = [(c, 0.0, -c), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (c, 1.0, c)]  # (radius, a, b), bottom to top
    vertices = [np.array([[0.0, 0.0, 0.0, -1.0]])]
    vertices += [np.column_stack([ring * size, np.full(k, a), np.full(k, b)]) for size, a, b in rings]
    vertices.append(np.array([[0.0, 0.0, 1.0, 1.0]]))
    top = 1 + k * len(rings)
    i, n = np.arange(k), (np.arange(k) + 1) % k
    faces = [np.column_stack([np.zeros(k, int), 1 + n, 1 + i])]  # bottom cap, seen from below
    for band in range(len(rings) - 1):
        lo, hi = 1 + band * k, 1 + (band + 1) * k
        faces += [np.column_stack([lo + i, lo + n, hi + n]), np.column_stack([lo + i, hi + n, hi + i])]
    faces.append(np.column_stack([np.full(k, top), top - k + i, top - k + n]))
    return np.vstack(vertices), np.vstack(faces)


def _bones(motion: Motion, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's parts: for each, its joint, the vector to its far end in the joint's frame
    (file units; zero for a ball) and its radius (see the module)."""
    skel = motion.skeleton
    joints, vectors, radii = [], [], []
    for c in range(skel.n_joints):
        p = int(skel.parents[c])
        columns = skel.position_xyz(c)
        if p < 0:
            continue
        if columns.size:
            place = motion.channels[:, columns]
            if np.ptp(place, axis=0).max() > _RIGID * height:
                continue
            vector = place.mean(axis=0)
        else:
            vector = skel.offsets[c]
        joints.append(p)
        vectors.append(vector)
    joints += [j for j, end in enumerate(skel.end_sites) if end is not None]
    vectors += [end for end in skel.end_sites if end is not None]
    lengths = np.linalg.norm(np.reshape(vectors, (-1, 3)), axis=1)
    drawn = lengths > _RIGID * height
    starts = np.array(joints, dtype=np.intp)[drawn]
    vectors_drawn = np.reshape(vectors, (-1, 3))[drawn]
    head = set(BodyGroups.from_skeleton(skel).groups["head"])
    head_leaf = np.isin(starts, [j for j in head if not skel.children[j]])
    radii = np.where(head_leaf, np.minimum(0.4 * lengths[drawn], 0.05 * height),
                     np.minimum(0.2 * lengths[drawn], 0.035 * height))
    # a ball where no bone starts: the head's leaves, hands, toes (not a root left out above)
    starting = dict(zip(starts.tolist(), radii.tolist()))  # a radius of a bone at each joint where one starts
    balls, ball_radii = [], []
    for j in range(skel.n_joints):
        p = int(skel.parents[j])
        if p < 0 or j in starting or (j not in head and p not in starting):
            continue
        balls.append(j)
        ball_radii.append(0.06 * height if j in head else min(0.025 * height, 1.2 * starting[p]))
    starts = np.concatenate([starts, np.array(balls, dtype=np.intp)])
    vectors_all = np.vstack([vectors_drawn, np.zeros((len(balls), 3))])
    return starts, vectors_all, np.concatenate([radii, ball_radii])


def _body(motion: Motion, height: float, scale: float, top: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """The body mesh in the scene's frame (metres, Y-up) at rest: vertices (V, 3), their joints
    (V,) and triangles (T, 3); None if there is nothing to draw."""
    if not height > 0:
        return None
    starts, vectors, radii = _bones(motion, height)
    if not len(starts):
        return None
    template, faces = _capsule()
    lengths = np.linalg.norm(vectors, axis=1)
    local = np.stack([radii[:, None] * template[:, 0], radii[:, None] * template[:, 1],
                      lengths[:, None] * template[:, 2] + radii[:, None] * template[:, 3]], axis=-1)
    directions = np.where(lengths[:, None] > 0, vectors, [0.0, 0.0, 1.0])
    turn = quat_between(np.broadcast_to([0.0, 0.0, 1.0], directions.shape), directions)
    rest = rest_positions(motion.skeleton)[starts]
    vertices = (rest[:, None] + quat_apply(turn[:, None], local)) * scale
    vertices = quat_apply(top, vertices.reshape(-1, 3))
    triangles = (faces[None] + len(template) * np.arange(len(starts))[:, None, None]).reshape(-1, 3)
    return vertices, np.repeat(starts, len(template)), triangles


def _document(motion: Motion, name: str, scale: float, top_rotation: tuple[float, ...],
              height: float | None) -> tuple[pygltflib.GLTF2, bool]:
    """The glTF document of ``motion``: nodes, skin, body (if ``height`` is given), animation,
    accessors and the binary blob; whether it has a body."""
    skel = motion.skeleton
    n = skel.n_joints
    ends = [(j, end) for j, end in enumerate(skel.end_sites) if end is not None]
    end_node = {j: n + 1 + k for k, (j, _) in enumerate(ends)}
    roots = [int(j) + 1 for j in np.flatnonzero(skel.parents < 0)]
    nodes = [pygltflib.Node(name=name, rotation=list(top_rotation), children=roots)]
    nodes += [pygltflib.Node(name=skel.names[j], translation=(skel.offsets[j] * scale).tolist(),
                             children=[c + 1 for c in skel.children[j]] + ([end_node[j]] if j in end_node else []))
              for j in range(n)]
    nodes += [pygltflib.Node(name=f"{skel.names[j]}_end", translation=(end * scale).tolist()) for j, end in ends]
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator=f"motionstyle {__version__}"), scene=0,
                           scenes=[pygltflib.Scene(nodes=[0])], nodes=nodes)
    blob = bytearray()

    def accessor(values: np.ndarray, dtype: str = "<f4", bounds: bool = True, target: int | None = None) -> int:
        data = np.ascontiguousarray(values, dtype=dtype)
        flat = data.reshape(len(data), -1)
        blob.extend(bytes(-len(blob) % 4))  # every view on a 4-byte boundary
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes,
                                                     target=target))
        blob.extend(data.tobytes())
        gltf.accessors.append(pygltflib.Accessor(
            bufferView=len(gltf.bufferViews) - 1, componentType=_COMPONENTS[data.dtype], count=len(data),
            type=_TYPES[flat.shape[1]],
            min=flat.min(axis=0).tolist() if bounds else None, max=flat.max(axis=0).tolist() if bounds else None))
        return len(gltf.accessors) - 1

    top = np.array(top_rotation)
    # the skin: joint j's node at rest is node 0's rotation R, then its rest position p: its
    # inverse is [R^T, -p] (column-major in the file)
    inverse_bind = np.zeros((n, 4, 4))
    inverse_bind[:, :3, :3] = quat_apply(top, np.eye(3))  # rows R e_i: R^T
    inverse_bind[:, :3, 3] = -rest_positions(skel) * scale
    inverse_bind[:, 3, 3] = 1.0
    gltf.skins.append(pygltflib.Skin(name=name, joints=list(range(1, n + 1)),
                                     skeleton=roots[0] if len(roots) == 1 else 0,
                                     inverseBindMatrices=accessor(inverse_bind.transpose(0, 2, 1), bounds=False)))
    body = None if height is None else _body(motion, height, scale, top)
    if body is not None:
        vertices, joints, triangles = body
        weights = np.zeros((len(vertices), 4))
        weights[:, 0] = 1.0
        bone = np.zeros((len(vertices), 4), dtype=np.intp)
        bone[:, 0] = joints
        attributes = pygltflib.Attributes(
            POSITION=accessor(vertices, target=_ARRAY_BUFFER),
            JOINTS_0=accessor(bone, "u1" if n <= 256 else "<u2", bounds=False, target=_ARRAY_BUFFER),
            WEIGHTS_0=accessor(weights, bounds=False, target=_ARRAY_BUFFER))
        indices = accessor(triangles.reshape(-1), "<u2" if len(vertices) <= 65535 else "<u4", bounds=False,
                           target=_ELEMENT_ARRAY_BUFFER)
        gltf.materials.append(pygltflib.Material(name="body", pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
            baseColorFactor=[0.8, 0.8, 0.8, 1.0], metallicFactor=0.0, roughnessFactor=0.9)))
        gltf.meshes.append(pygltflib.Mesh(name=f"{name}_body", primitives=[pygltflib.Primitive(
            attributes=attributes, indices=indices, material=0, mode=pygltflib.TRIANGLES)]))
        gltf.nodes.append(pygltflib.Node(name=f"{name}_body", mesh=0, skin=0))
        gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)

    rotating = [j for j in range(n) if skel.has_rotation(j)]
    placed = [j for j in range(n) if skel.position_index[j, 0] >= 0]
    if rotating or placed:
        times = accessor(np.arange(motion.n_frames) * motion.frame_time)
        animation = pygltflib.Animation(name=name)
        quats = motion.quaternions(rotating)
        flips = np.sum(quats[1:] * quats[:-1], axis=-1) < 0  # to the hemisphere of the frame before
        quats[1:] *= np.cumprod(np.where(flips, -1.0, 1.0), axis=0)[..., None]
        columns = np.array([skel.position_index[j][np.argsort([ord(a) for a in skel.position_axes(j)])]
                            for j in placed], dtype=np.intp).reshape(-1, 3)  # X, Y, Z
        positions = motion.channels[:, columns] * scale
        for kind, joints_, values in (("rotation", rotating, quats), ("translation", placed, positions)):
            for k, j in enumerate(joints_):
                target = pygltflib.AnimationChannelTarget(node=j + 1, path=kind)
                animation.channels.append(pygltflib.AnimationChannel(sampler=len(animation.samplers), target=target))
                animation.samplers.append(pygltflib.AnimationSampler(
                    input=times, output=accessor(values[:, k]), interpolation=pygltflib.ANIM_LINEAR))
        gltf.animations.append(animation)
    blob.extend(bytes(-len(blob) % 4))
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    gltf.set_binary_blob(bytes(blob))
    return gltf, body is not None
