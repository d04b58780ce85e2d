"""glTF 2.0 export: a clip as a skeleton of nodes with one animation, in metres and Y-up.

:func:`write_gltf` writes binary glTF (GLB) when the file name ends in ``.glb``, else the JSON
form (``.gltf``) with its buffer embedded as a base64 data URI; either through pygltflib, and
atomically (:func:`~motionstyle.io.files.atomic_write`).

Content
-------
* Node 0, named after the file (``walk`` for ``walk.glb``), is the scene's one root node: its
  rotation turns the clip's up axis to glTF's +Y (see *Up axis*), its children are the BVH's
  ROOT joints.
* Node ``j + 1`` is joint ``j`` (file order), named exactly as in the file, with the BVH's
  hierarchy, its OFFSET (in metres) as translation and no rotation: at rest, the BVH rest pose.
* Then one leaf node per End Site, in joint order, named ``<joint>_end`` (as in
  :class:`~motionstyle.fk.Pose`; the nodes line up with its points) with the End Site's
  OFFSET as translation, so that a viewer drawing a bone to each node draws the chains' last
  bones too.
* One animation, named after the file: a ``rotation`` channel for every joint with rotation
  channels (unit quaternions x, y, z, w from its Euler channels read in its channel order, as
  :meth:`~motionstyle.motion.Motion.quaternions`; each one in the hemisphere of the frame
  before, so slerp takes the short way in every loader) and a ``translation`` channel for
  every joint with position channels (its positions in metres, which replace the OFFSET, as in
  :func:`~motionstyle.fk.forward_kinematics`); LINEAR, key times ``frame * frame_time``
  seconds. Keys and values are float32.
* No mesh, skin or material.

Units
-----
glTF lengths are metres. ``unit`` gives the file's unit: ``"m"``, ``"cm"``, ``"mm"``,
``"inch"`` (or ``"in"``) or ``"ft"``. Without it the unit is guessed from the body height:
the largest extent along the up axis of the joints and End Sites in one frame, over up to 256
frames spread across the clip. The guess is the unit in which that height is a person's
1 to 2.5 m:

====== ===============================
unit   body height in the file's units
====== ===============================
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
:func:`~motionstyle.fk.up_axis` finds it from the data (feet to head). Node 0 turns it to +Y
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
>>> write_gltf(ms.demo_walk(), path.with_suffix(".gltf"), unit="m", up="z").note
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
from ..fk import forward_kinematics, up_axis
from ..motion import Motion
from ..options import __version__
from .files import atomic_write

UNITS = {"m": 1.0, "ft": 0.3048, "inch": 0.0254, "cm": 0.01, "mm": 0.001}
"""Metres per file unit, for each ``unit`` :func:`write_gltf` takes (also ``"in"`` for inch)."""
HUMAN_HEIGHT = (1.0, 2.5)
"""The body heights, in metres, that make a guessed unit sure."""
_S = math.sqrt(0.5)
UP_ROTATIONS = {"+x": (0.0, 0.0, _S, _S), "-x": (0.0, 0.0, -_S, _S), "+y": (0.0, 0.0, 0.0, 1.0),
                "-y": (1.0, 0.0, 0.0, 0.0), "+z": (-_S, 0.0, 0.0, _S), "-z": (_S, 0.0, 0.0, _S)}
"""Node 0's rotation (x, y, z, w) for each up axis: it turns that axis to +Y."""
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_HEIGHT_FRAMES = 256


@dataclass(frozen=True)
class GltfExport:
    """What :func:`write_gltf` wrote: the scale and up axis it used, and why.

    Attributes
    ----------
    unit : str
        The file's unit, a key of :data:`UNITS`.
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
    """

    unit: str
    scale: float
    guessed: bool
    sure: bool
    up: str
    up_guessed: bool
    height: float
    note: str


def write_gltf(motion: Motion, path: str | os.PathLike[str], *, unit: str | None = None, up: str | None = None,
               overwrite: bool = False) -> GltfExport:
    """Write ``motion`` as glTF 2.0: GLB for a ``.glb`` name, else ``.gltf`` with the buffer
    embedded (see the module for the content and the unit and up rules).

    Parameters
    ----------
    unit : str, optional
        The file's unit (a key of :data:`UNITS`, or ``"in"``); guessed from the body height
        when omitted.
    up : str, optional
        The clip's up axis, ``"x"``, ``"y"`` or ``"z"`` with an optional sign; found from the
        data when omitted.
    overwrite : bool
        Replace an existing file.

    Raises
    ------
    SettingsError
        For an unknown ``unit`` or ``up``.
    MotionError
        If the clip has no frames, or a value is NaN, infinite or beyond float32.
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    """
    target = Path(path)
    unit, up = _unit(unit), _up(up)
    _check_values(motion, target)
    up_guessed, guessed = up is None, unit is None
    if up is None:
        up = _axis_name(up_axis(motion))
    up_note = "found from the data" if up_guessed else "given" if up == "+y" else "given, turned to +Y"
    file_height = _height(motion, "xyz".index(up[1]))
    sure, unit_note = True, f"unit {unit} given"
    if unit is None:
        unit, sure = _guess_unit(file_height)
        low, high = HUMAN_HEIGHT
        human = f"{low:g} to {high:g} m"
        unit_note = f"unit {unit} guessed from the body height, {file_height:.4g} file units " + (
            f"({low / UNITS[unit]:.3g} to {high / UNITS[unit]:.3g} is {human} in {unit})" if sure
            else f"({human} in no unit; {unit}, the nearest, gives {file_height * UNITS[unit]:.3g} m: unsure)")
    scale = UNITS[unit]
    gltf = _document(motion, target.stem, scale, UP_ROTATIONS[up])
    if target.suffix.lower() == ".glb":
        data = b"".join(gltf.save_to_bytes())
    else:
        gltf.convert_buffers(pygltflib.BufferFormat.DATAURI)
        data = gltf.gltf_to_json().encode("utf-8")
    with atomic_write(target, overwrite=overwrite) as handle:
        handle.write(data)
    return GltfExport(unit, scale, guessed, sure, up, up_guessed, file_height * scale,
                      f"{unit_note}; up {up.upper()} {up_note}")


def _unit(unit: str | None) -> str | None:
    if unit is None:
        return None
    name = {"in": "inch"}.get(unit.strip().lower(), unit.strip().lower())
    if name not in UNITS:
        raise SettingsError(f"unknown unit {unit!r}: choose one of {', '.join(UNITS)} (or in)")
    return name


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


def _check_values(motion: Motion, path: Path) -> None:
    skel = motion.skeleton
    if motion.n_frames == 0:
        raise MotionError(f"{path}: no frames to write (a glTF animation needs one at least)")
    ends = [end for end in skel.end_sites if end is not None]
    duration = np.array([(motion.n_frames - 1) * motion.frame_time])
    for values in (motion.channels, skel.offsets, *ends, duration):
        if not (np.abs(values) <= _FLOAT32_MAX).all():  # also false for NaN
            raise MotionError(f"{path}: refusing to write NaN, infinite or huge values (glTF stores float32)")


def _height(motion: Motion, axis: int) -> float:
    """The largest extent along ``axis`` of the joints and End Sites in one frame."""
    step = -(-motion.n_frames // _HEIGHT_FRAMES)  # at most that many frames
    points = forward_kinematics(motion[::step]).positions[..., axis]
    return float(np.ptp(points, axis=1).max())


def _guess_unit(height: float) -> tuple[str, bool]:
    """The unit that makes ``height`` 1 to 2.5 m, or the one nearest by ratio; whether it does."""
    if not height > 0:
        return "m", False
    low, high = HUMAN_HEIGHT

    def miss(unit: str) -> float:
        metres = height * UNITS[unit]
        return max(math.log(low / metres), math.log(metres / high), 0.0)

    best = min(UNITS, key=miss)
    return best, miss(best) == 0.0


def _document(motion: Motion, name: str, scale: float, top_rotation: tuple[float, ...]) -> pygltflib.GLTF2:
    """The glTF document of ``motion``: nodes, animation, accessors and the binary blob."""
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

    def accessor(values: np.ndarray) -> int:
        data = np.ascontiguousarray(values, dtype="<f4")
        flat = data.reshape(len(data), -1)
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes))
        blob.extend(data.tobytes())
        gltf.accessors.append(pygltflib.Accessor(
            bufferView=len(gltf.bufferViews) - 1, componentType=pygltflib.FLOAT, count=len(data),
            type={1: pygltflib.SCALAR, 3: pygltflib.VEC3, 4: pygltflib.VEC4}[flat.shape[1]],
            min=flat.min(axis=0).tolist(), max=flat.max(axis=0).tolist()))
        return len(gltf.accessors) - 1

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
        for kind, joints, values in (("rotation", rotating, quats), ("translation", placed, positions)):
            for k, j in enumerate(joints):
                target = pygltflib.AnimationChannelTarget(node=j + 1, path=kind)
                animation.channels.append(pygltflib.AnimationChannel(sampler=len(animation.samplers), target=target))
                animation.samplers.append(pygltflib.AnimationSampler(
                    input=times, output=accessor(values[:, k]), interpolation=pygltflib.ANIM_LINEAR))
        gltf.animations.append(animation)
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    gltf.set_binary_blob(bytes(blob))
    return gltf
