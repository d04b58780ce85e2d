"""Acclaim ASF skeletons and AMC motions (the CMU motion capture database's format), read as BVH.

An ASF file gives the skeleton at rest in world coordinates: each bone a unit ``direction``, a
``length`` and an ``axis`` (Euler angles and their order) that sets the bone's own frame C, in
which the AMC file turns it. :func:`read_asf_amc` turns the clip into the BVH convention the rest
of the package works in — at zero rotation every joint's frame is world-aligned and the rest pose
is the OFFSETs — so forward kinematics, style transfer and :func:`~motionstyle.io.write_bvh` take
it as they take a BVH file.

Conventions
-----------
* **Joints.** One BVH joint per bone, at the bone's start (its parent bone's end), plus the root:
  in depth-first order of ``:hierarchy``, children in the order listed. A joint's OFFSET is its
  parent bone's ``direction · length`` (zero under the root; ``direction`` is normalised), the
  root's OFFSET its ``position``; a bone without children ends in an End Site at its own
  ``direction · length``.
* **Acclaim Euler angles** turn in the order listed, each about a fixed axis of the frame:
  ``axis 10 20 30 XYZ`` (angles about x, y and z) and ``dof rx ry rz`` both mean R = Rz · Ry · Rx
  for column vectors, the x turn applied first. A bone whose AMC rotation is M turns by
  C · M · C⁻¹ in its parent's frame (its world rotation is the product of these from the root
  down: the parent's C cancels), which is its BVH rotation, written as ``Zrotation Yrotation
  Xrotation`` (intrinsic ``"ZYX"``, R = Rz · Ry · Rx): for a bone whose axis is zero and whose
  dofs are ``rx ry rz`` the channels are its AMC values, reversed, up to the choice among
  equivalent triples: each frame's is the one nearest the previous frame's (no 360° jumps, no
  180° flips), the first frame's the one nearest zero.
* **The root** is read as a bone whose frame C is ``orientation`` (angles about x, y and z, turned
  in the ``axis`` order) and whose AMC values come in the ``order`` given: its rotation is
  C · M · C⁻¹ and its position ``position`` + C · T, T its ``tx ty tz`` values (the root's motion
  is expressed in its frame, as a bone's is). CMU and Vicon files write zeros there, where every
  reading of the format agrees. It has the channels ``Xposition Yposition Zposition Zrotation
  Yrotation Xrotation`` whatever its ``order`` lists (absent values are zero).
* **Other bones** get ``Zrotation Yrotation Xrotation`` if they have a rotation dof, and before
  them ``Xposition Yposition Zposition`` if they have a translation dof (``tx``, ``ty``, ``tz``:
  the position is the OFFSET + C · T, in the parent's frame); a bone without dofs gets no
  channels. ``dof l`` (bone stretch) is refused; ``limits``, ``id``, ``bodymass`` and ``cofmass``
  are checked and ignored.
* **Units.** Angles become degrees: the ASF's ``axis`` and ``orientation`` are in its
  ``:units angle`` (``deg`` unless it says ``rad``), the AMC values in the unit its
  ``:DEGREES`` or ``:RADIANS`` line names, else the ASF's. Lengths stay in file units:
  ``:units length`` declares what they are multiples of (the format's own example is 2.54 for
  data in centimetres against inches; CMU files say 0.45, so a CMU value / 0.45 is inches). Bone
  lengths, ``position`` and root translations share that one unit, so the clip is consistent
  as it stands; the multiplier is kept in :attr:`AsfSkeleton.length` and not applied.
* **Rate.** AMC files store none: ``frame_time`` is an argument, 1/120 s (CMU's capture rate)
  by default.

``:version``, ``:name``, ``:documentation`` and ``:skin`` are read past. Every problem in either
file is a :class:`~motionstyle.errors.BvhError` naming the file, the line and (for an AMC value
that is not a number) the column.

Examples
--------
>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> _ = (folder / "arm.asf").write_text(
...     ":root\\n order TX TY TZ RX RY RZ\\n axis XYZ\\n position 0 0 0\\n orientation 0 0 0\\n"
...     ":bonedata\\n begin\\n  name arm\\n  direction 1 0 0\\n  length 2\\n  axis 0 0 90 XYZ\\n"
...     "  dof rx\\n end\\n:hierarchy\\n begin\\n  root arm\\n end\\n")
>>> _ = (folder / "raise.amc").write_text(":FULLY-SPECIFIED\\n:DEGREES\\n1\\nroot 0 0 0 0 0 0\\narm 0\\n"
...                                        "2\\nroot 0 0 0 0 0 0\\narm 90\\n")
>>> clip = read_asf_amc(folder / "raise.amc", folder / "arm.asf")
>>> clip, clip.skeleton.channels[1], clip.skeleton.end_sites[1].tolist()
(Motion(2 frames at 120 fps, 2 joints, 9 channels), ('Zrotation', 'Yrotation', 'Xrotation'), [2.0, 0.0, 0.0])

The arm's axis frame is turned 90° about z, so its ``rx`` turns it about the world's y axis,
and its end swings from +x to -z:

>>> from motionstyle.fk import forward_kinematics
>>> (forward_kinematics(clip).positions[:, -1].round(9) + 0.0).tolist()
[[2.0, 0.0, 0.0], [0.0, 0.0, -2.0]]
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import BvhError, printable
from ..motion import Motion
from ..rotations import euler_to_quat, quat_conjugate, quat_multiply, quat_to_euler_near, unwrap_deg
from ..skeleton import Skeleton, name_problem
from .lines import MAX_POSITION, parse_motion_lines

CMU_FRAME_TIME = 1.0 / 120.0
"""Seconds per frame of the CMU database's clips, the default: AMC files store no rate."""

_ROOT = "root"  # the root's name in :hierarchy and in AMC files
_ROTATION = ("Zrotation", "Yrotation", "Xrotation")
_POSITION = ("Xposition", "Yposition", "Zposition")
_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
_SECTIONS = (":version", ":name", ":units", ":documentation", ":root", ":bonedata", ":hierarchy", ":skin")
_BONE_FIELDS = ("id", "name", "direction", "length", "axis", "dof", "limits", "bodymass", "cofmass")
_ASF_PUNCTUATION = str.maketrans("(),", "   ")  # whitespace in ASF files, as the format defines


@dataclass(frozen=True, eq=False)
class AsfSkeleton:
    """An ASF file read: the BVH skeleton it becomes and what reading its AMC clips needs.

    Attributes
    ----------
    skeleton : Skeleton
        The root, then one joint per bone (see the module for OFFSETs, End Sites and channels).
    dofs : tuple of tuple of str
        Each joint's AMC values in the order an AMC line lists them, lower case (``"tx"`` ...
        ``"rz"``): the root's ``order``, a bone's ``dof``; empty for a bone without dofs.
    axes : ndarray of shape (n_joints, 4)
        Each joint's frame C as a quaternion, scalar last (x, y, z, w).
    angle : str
        ``"deg"`` or ``"rad"``: the ASF's ``:units angle``, also the AMC values' unless the AMC
        file names its own.
    length : float
        The ``:units length`` multiplier as written (1 if absent); not applied (see the module).
    path : str
        The file read.
    """

    skeleton: Skeleton
    dofs: tuple[tuple[str, ...], ...]
    axes: np.ndarray
    angle: str
    length: float
    path: str


def read_asf_amc(amc_path: str | os.PathLike[str], asf_path: str | os.PathLike[str], *,
                 frame_time: float = CMU_FRAME_TIME) -> Motion:
    """The AMC clip at ``amc_path`` on the ASF skeleton at ``asf_path``, as a BVH-equivalent Motion.

    Parameters
    ----------
    amc_path, asf_path : str or PathLike
        The motion and the skeleton of its subject.
    frame_time : float, default 1/120
        Seconds per frame, which AMC files do not store.

    Returns
    -------
    Motion
        The :func:`read_asf` skeleton, its channels in degrees and the ASF's length units,
        one row per AMC frame (see the module for the conventions).

    Raises
    ------
    BvhError
        If either file cannot be read or is not valid: naming the file and the line.
    MotionError
        If ``frame_time`` is not a positive number of seconds.
    """
    return read_amc(amc_path, read_asf(asf_path), frame_time=frame_time)


def read_asf(path: str | os.PathLike[str]) -> AsfSkeleton:
    """Read an ASF skeleton (the BVH :class:`~motionstyle.skeleton.Skeleton` it becomes, with the
    dofs and axis frames :func:`read_amc` needs), to read several clips of one subject.

    Raises
    ------
    BvhError
        If the file cannot be read or is not a valid ASF file: naming the file and the line.
    """
    return _AsfParser(path).parse()


def read_amc(path: str | os.PathLike[str], asf: AsfSkeleton, *, frame_time: float = CMU_FRAME_TIME) -> Motion:
    """The AMC clip at ``path`` on a skeleton from :func:`read_asf`, as for :func:`read_asf_amc`.

    Every frame is a frame number (one more than the last) followed by a line ``bone values...``
    for every bone with dofs, in any order, each with one number per dof. A clip that lists the
    same bones in the same order in every frame, one space between values (as CMU's do), is read
    a block of lines per bone; any other goes line by line, with the same result.

    Raises
    ------
    BvhError
        If the file cannot be read or is not valid: a bone missing from a frame, listed twice,
        unknown or without dofs, the wrong number of values, a value that is not a finite
        number, a frame number out of sequence, or no frame at all; naming the file and line.
    """
    lines = _read_lines(path, MAX_AMC_BYTES)
    angle, start = _amc_header(lines, asf.angle, path)
    values = _regular_values(lines[start:], asf)
    if values is None:
        values = _line_values(lines, start, asf, path)
    return Motion(asf.skeleton, _channels(asf, values, angle), frame_time)


# ---------------------------------------------------------------------------- ASF
@dataclass
class _Bone:
    name: str
    line: int
    vector: np.ndarray  # direction · length, at rest
    axis_deg: np.ndarray  # the frame's angles about x, y and z, in the file's angle unit
    axis_order: str  # the order they turn in, e.g. "XYZ"
    dofs: tuple[str, ...]


class _AsfParser:
    """One pass over an ASF file's lines, section by section."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = path
        self.lines = _read_lines(path, MAX_ASF_BYTES)
        self.lineno = 0
        self.angle, self.length = "deg", 1.0
        self.root = _Bone(_ROOT, 0, np.zeros(3), np.zeros(3), "XYZ", ())
        self.position = np.zeros(3)
        self.bones: dict[str, _Bone] = {}
        self.draft: dict[str, Any] | None = None  # the bone between its begin and end, field by field
        self.children: dict[str, list[str]] = {}
        self.parent_line: dict[str, int] = {}  # each child, and the hierarchy line giving its parent
        self.hierarchy = "absent"  # "open" after its begin, "closed" after its end
        self.sections: dict[str, Callable[[list[str]], None]] = {
            ":units": self._units, ":root": self._root, ":bonedata": self._bonedata, ":hierarchy": self._hierarchy}

    def error(self, reason: str, line: int | None = None) -> BvhError:
        return BvhError(reason, self.path, self.lineno if line is None else line)

    def parse(self) -> AsfSkeleton:
        section = ""
        seen: dict[str, int] = {}
        for lineno, raw in enumerate(self.lines, 1):
            self.lineno = lineno
            tokens = raw.split("#", 1)[0].translate(_ASF_PUNCTUATION).split()
            if not tokens:
                continue
            if tokens[0].startswith(":"):
                section = tokens[0].lower()
                if section not in _SECTIONS:
                    raise self.error(f"unknown section '{_shown(tokens[0])}' (expected one of {', '.join(_SECTIONS)})")
                if section in seen:
                    raise self.error(f"second {section} section (the first is at line {seen[section]})")
                seen[section] = self.lineno
                continue
            if not section:
                raise self.error(f"expected a section such as ':root' or ':bonedata', got '{_shown(tokens[0])}'")
            if section in self.sections:  # the others hold free text, read past
                self.sections[section](tokens)
        end = len(self.lines)  # the last line, empty if the file ends with a line end
        if self.draft is not None:
            raise self.error(f"the bone begun at line {self.draft['line']} has no 'end'", end)
        for required in (":root", ":bonedata", ":hierarchy"):
            if required not in seen:
                raise self.error(f"no {required} section", end)
        if self.hierarchy != "closed":
            raise self.error("the :hierarchy section has no 'end'", end)
        return self._skeleton()

    # ------------------------------------------------------------------ sections
    def _units(self, tokens: list[str]) -> None:
        key = tokens[0].lower()
        if key not in ("mass", "length", "angle"):
            raise self.error(f"unknown unit '{_shown(tokens[0])}' (expected mass, length or angle)")
        self._count(tokens, 1)
        if key == "angle":
            if tokens[1].lower() not in ("deg", "rad"):
                raise self.error(f"angle unit must be 'deg' or 'rad', got '{_shown(tokens[1])}'")
            self.angle = tokens[1].lower()
            return
        value = self.number(tokens[1], f"units {key}")
        if not value > 0:
            raise self.error(f"units {key} must be positive, got {tokens[1]}")
        if key == "length":
            self.length = value

    def _root(self, tokens: list[str]) -> None:
        key = tokens[0].lower()
        if key == "order":
            self.root.dofs = self.dofs(tokens[1:], "root order")
        elif key == "axis":
            self._count(tokens, 1)
            self.root.axis_order = self.axis_order(tokens[1], "root axis")
        elif key == "position":
            self._count(tokens, 3)
            self.position = np.array(self.numbers(tokens[1:], "root position"))
        elif key == "orientation":
            self._count(tokens, 3)
            self.root.axis_deg = np.array(self.numbers(tokens[1:], "root orientation"))
        else:
            raise self.error(f"unknown root field '{_shown(tokens[0])}' (expected order, axis, position, orientation)")

    def _bonedata(self, tokens: list[str]) -> None:
        key = tokens[0].lower()
        if key == "begin":
            if self.draft is not None:
                raise self.error(f"'begin' inside the bone begun at line {self.draft['line']}")
            self.draft = {"line": self.lineno}
            return
        bone = self.draft
        if bone is None:
            raise self.error(f"'{_shown(tokens[0])}' outside a bone's 'begin' ... 'end'")
        if key == "end":
            self._end_bone(bone)
        elif "limits" in bone and _is_number(tokens[0]):  # limits go on: a (min max) pair per dof and line
            bone["limits"] += len(self.numbers(tokens, "limits", finite=False))
        elif key not in _BONE_FIELDS:
            raise self.error(f"unknown bone field '{_shown(tokens[0])}' (expected one of {', '.join(_BONE_FIELDS)})")
        elif key in bone:
            raise self.error(f"second '{key}' in this bone")
        elif key == "name":
            self._count(tokens, 1)
            if tokens[1] == _ROOT:
                raise self.error(f"the name '{_ROOT}' is the root's")
            if tokens[1] in self.bones:
                raise self.error(f"a bone named '{_shown(tokens[1])}' is defined at line {self.bones[tokens[1]].line}")
            problem = name_problem(tokens[1])
            if problem:
                raise self.error(f"bone name '{_shown(tokens[1])}' {problem}")
            bone["name"], bone["name_line"] = tokens[1], self.lineno
        elif key == "direction":
            self._count(tokens, 3)
            direction = np.array(self.numbers(tokens[1:], "direction"))
            largest = np.abs(direction).max()
            if not largest > 0:
                raise self.error("direction must be a nonzero vector")
            direction /= largest  # first, so that the norm cannot overflow
            bone["direction"] = direction / np.linalg.norm(direction)
        elif key == "length":
            self._count(tokens, 1)
            bone["length"] = self.number(tokens[1], "length")
            if bone["length"] < 0:
                raise self.error(f"length must not be negative, got {tokens[1]}")
        elif key == "axis":
            self._count(tokens, 4)
            bone["axis"] = (np.array(self.numbers(tokens[1:4], "axis")), self.axis_order(tokens[4], "axis"))
        elif key == "dof":
            if "l" in (t.lower() for t in tokens[1:]):
                raise self.error("dof 'l' (bone stretch) is not supported")
            bone["dof"] = self.dofs(tokens[1:], "dof")
        elif key == "limits":
            bone["limits"] = len(self.numbers(tokens[1:], "limits", finite=False))
        else:  # id, bodymass, cofmass: read past
            bone[key] = tokens[1:]

    def _end_bone(self, bone: dict[str, Any]) -> None:
        for field in ("name", "direction", "length"):
            if field not in bone:
                raise self.error(f"the bone begun at line {bone['line']} has no '{field}'")
        dofs = bone.get("dof", ())
        if bone.get("limits", 2 * len(dofs)) != 2 * len(dofs):
            raise self.error(f"the limits give {bone['limits']} numbers; the bone's {len(dofs)} dofs need "
                             f"{2 * len(dofs)} (a min and a max each)")
        angles, order = bone.get("axis", (np.zeros(3), "XYZ"))
        self.bones[bone["name"]] = _Bone(bone["name"], bone["name_line"], bone["direction"] * bone["length"],
                                         angles, order, dofs)
        self.draft = None

    def _hierarchy(self, tokens: list[str]) -> None:
        key = tokens[0].lower()
        if self.hierarchy == "absent":
            if key != "begin":
                raise self.error(f"expected 'begin' to open the hierarchy, got '{_shown(tokens[0])}'")
            self.hierarchy = "open"
            return
        if self.hierarchy == "closed":
            raise self.error(f"'{_shown(tokens[0])}' after the hierarchy's 'end'")
        if key == "end":
            self.hierarchy = "closed"
            return
        for name in tokens:
            if name != _ROOT and name not in self.bones:
                raise self.error(f"unknown bone '{_shown(name)}' (not in :bonedata above)")
        parent, children = tokens[0], tokens[1:]
        if not children:
            raise self.error(f"bone '{_shown(parent)}' is listed without children")
        for child in children:
            if child == _ROOT:
                raise self.error("the root cannot be a child")
            if child in self.parent_line:
                raise self.error(f"bone '{_shown(child)}' already has a parent (at line {self.parent_line[child]})")
            self.parent_line[child] = self.lineno
        self.children.setdefault(parent, []).extend(children)

    # ------------------------------------------------------------------ the skeleton
    def _skeleton(self) -> AsfSkeleton:
        order: list[_Bone] = []
        parents: list[int] = []
        stack = [(self.root, -1)]
        while stack:  # depth first, children in the order listed
            bone, parent = stack.pop()
            order.append(bone)
            parents.append(parent)
            stack.extend((self.bones[c], len(order) - 1) for c in reversed(self.children.get(bone.name, [])))
        reached = {bone.name for bone in order}
        for bone in self.bones.values():
            if bone.name not in reached:
                raise self.error(f"bone '{_shown(bone.name)}' is not attached to the root in :hierarchy", bone.line)
        offsets = [self.position] + [order[p].vector for p in parents[1:]]
        has_children = set(parents)
        channels, ends = [], []
        for j, bone in enumerate(order):
            moves = j == 0 or any(d[0] == "t" for d in bone.dofs)
            turns = j == 0 or any(d[0] == "r" for d in bone.dofs)
            channels.append((_POSITION if moves else ()) + (_ROTATION if turns else ()))
            ends.append(None if j == 0 or j in has_children else bone.vector)
        unit = 1.0 if self.angle == "deg" else 180.0 / math.pi
        in_order = np.array([b.axis_deg[["XYZ".index(a) for a in b.axis_order]] for b in order]) * unit
        axes = _acclaim_quat(in_order[None], tuple(b.axis_order for b in order))[0]
        axes.flags.writeable = False
        skeleton = Skeleton(tuple(b.name for b in order), np.array(parents), np.array(offsets),
                            tuple(channels), tuple(ends))
        return AsfSkeleton(skeleton, tuple(b.dofs for b in order), axes, self.angle, self.length, str(self.path))

    # ------------------------------------------------------------------ tokens
    def _count(self, tokens: list[str], n: int) -> None:
        if len(tokens) - 1 != n:
            raise self.error(f"'{tokens[0]}' needs {n} value{'s' if n > 1 else ''}, got {len(tokens) - 1}")

    def number(self, token: str, what: str, finite: bool = True) -> float:
        """``token`` as a number; ``finite``: a finite one within ±:data:`~motionstyle.io.bvh.MAX_POSITION`."""
        if not _is_number(token) or (finite and not math.isfinite(float(token))):
            raise self.error(f"{what}: expected a {'finite ' if finite else ''}number, got '{_shown(token)}'")
        if finite and abs(float(token)) > MAX_POSITION:
            raise self.error(f"{what}: '{_shown(token)}' is out of range (beyond ±{MAX_POSITION:,.0f})")
        return float(token)

    def numbers(self, tokens: list[str], what: str, finite: bool = True) -> list[float]:
        return [self.number(t, what, finite) for t in tokens]

    def axis_order(self, token: str, what: str) -> str:
        if sorted(token.upper()) != ["X", "Y", "Z"]:
            raise self.error(f"{what}: the order must be a permutation of XYZ, got '{_shown(token)}'")
        return token.upper()

    def dofs(self, tokens: list[str], what: str) -> tuple[str, ...]:
        dofs = tuple(t.lower() for t in tokens)
        for k, dof in enumerate(dofs):
            if dof not in _DOFS:
                raise self.error(f"{what}: unknown dof '{_shown(tokens[k])}' (expected {' '.join(_DOFS)})")
            if dof in dofs[:k]:
                raise self.error(f"{what} lists '{tokens[k]}' twice")
        return dofs


# ---------------------------------------------------------------------------- AMC
def _amc_header(lines: list[str], angle: str, path: str | os.PathLike[str]) -> tuple[str, int]:
    """The AMC values' angle unit and the index of the first line after the header."""
    for index, raw in enumerate(lines):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        keyword = tokens[0].upper()
        if not keyword.startswith(":"):
            return angle, index
        if keyword in (":DEGREES", ":RADIANS"):
            angle = "deg" if keyword == ":DEGREES" else "rad"
        elif keyword != ":FULLY-SPECIFIED":
            raise BvhError(f"unknown keyword '{_shown(tokens[0])}' (expected :FULLY-SPECIFIED, :DEGREES or :RADIANS)",
                           path, index + 1)
    return angle, len(lines)


def _regular_values(body: list[str], asf: AsfSkeleton) -> list[np.ndarray] | None:
    """Each joint's AMC values (n_frames, n_dofs) if every frame lists the same bones in the same
    order, one space between values and nothing else on the lines; else None (then
    :func:`_line_values` reads the clip, or says what is wrong with it)."""
    end = len(body)
    while end and not body[end - 1]:
        end -= 1
    wanted = {name: j for j, name in enumerate(asf.skeleton.names) if asf.dofs[j]}
    period = len(wanted) + 1
    text = "\n".join(body[:end])
    if not end or end % period or not text.isascii() or any(m in text for m in ("#", "\t", "  ", "\n\n", " \n", "\n ")):
        return None
    numbers = body[:end:period]
    if not "".join(numbers).isdigit() or max(map(len, numbers)) > 18:
        return None
    if not (np.diff(np.array(numbers).astype(np.int64)) == 1).all():
        return None
    n_frames = len(numbers)
    values = [np.zeros((n_frames, 0))] * len(asf.dofs)
    for slot in range(1, period):
        name = body[slot].split(" ", 1)[0]
        j = wanted.pop(name, None)
        block = "\n" + "\n".join(body[slot:end:period])
        if j is None or block.count(f"\n{name} ") != n_frames:  # every line names the bone
            return None
        try:
            values[j] = parse_motion_lines(block.replace(f"\n{name} ", "\n")[1:].encode(), len(asf.dofs[j]))
        except BvhError:
            return None
        if values[j].shape[0] != n_frames:
            return None
    return values


def _line_values(lines: list[str], start: int, asf: AsfSkeleton, path: str | os.PathLike[str]) -> list[np.ndarray]:
    """Each joint's AMC values (n_frames, n_dofs), read line by line from ``lines[start:]``,
    checking everything and naming the line of the first problem."""
    wanted = {name: j for j, name in enumerate(asf.skeleton.names) if asf.dofs[j]}
    rows: list[list[list[float]]] = [[] for _ in asf.dofs]
    stamp = [0] * len(asf.dofs)  # the frame (counted from 1) each joint was last listed in
    listed_at = [0] * len(asf.dofs)  # and on which line
    frames, count, frame_line, number = 0, 0, 0, 0
    for lineno, raw in enumerate(lines[start:], start + 1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        head = tokens[0]
        if head.isdigit() and head.isascii():
            if len(tokens) > 1:
                raise BvhError(f"a frame number stands alone on its line, got {len(tokens) - 1} more values",
                               path, lineno)
            if len(head) > 18:
                raise BvhError(f"frame number '{_shown(head)}' is too large", path, lineno)
            if frames:
                _check_frame(count, len(wanted), stamp, frames, asf, number, frame_line, path)
                if int(head) != number + 1:
                    raise BvhError(f"frame number {head} follows frame {number}, expected {number + 1}", path, lineno)
            frames, count, frame_line, number = frames + 1, 0, lineno, int(head)
            continue
        if not frames:
            raise BvhError(f"expected a frame number, got '{_shown(head)}'", path, lineno)
        j = wanted.get(head)
        if j is None:
            if head in asf.skeleton and len(tokens) == 1:  # a bone without dofs, listed without values
                continue
            reason = "has no dofs" if head in asf.skeleton else "is not in the skeleton"
            raise BvhError(f"frame {number}: bone '{_shown(head)}' {reason} of {asf.path}", path, lineno)
        if stamp[j] == frames:
            raise BvhError(f"frame {number}: bone '{_shown(head)}' listed twice (first at line {listed_at[j]})",
                           path, lineno)
        dofs = asf.dofs[j]
        if len(tokens) - 1 != len(dofs):
            raise BvhError(f"frame {number}: bone '{_shown(head)}' needs {len(dofs)} values ({' '.join(dofs)}), "
                           f"got {len(tokens) - 1}", path, lineno)
        rows[j].append(_amc_values(raw, tokens, lineno, number, path))
        stamp[j], listed_at[j] = frames, lineno
        count += 1
    if not frames:
        raise BvhError("no frames: expected a frame number followed by a line for each bone", path, len(lines))
    _check_frame(count, len(wanted), stamp, frames, asf, number, frame_line, path)
    return [np.array(r, dtype=np.float64).reshape(frames, len(asf.dofs[j])) for j, r in enumerate(rows)]


def _amc_values(raw: str, tokens: list[str], lineno: int, frame: int, path: str | os.PathLike[str]) -> list[float]:
    """The numbers after the bone name (``tokens[0]``), each a plain decimal within
    ±:data:`~motionstyle.io.bvh.MAX_POSITION` (what the block reader takes); else the first one
    that is not, with its column."""
    values = tokens[1:]
    try:
        numbers = [float(t) for t in values]
    except ValueError:
        numbers = []
    if len(numbers) == len(values) and all(-MAX_POSITION <= v <= MAX_POSITION for v in numbers) and (
            raw.isascii() and "_" not in raw or not any(map(_refusal, values))):  # the per-token test if needed
        return numbers
    bad = next(k for k, token in enumerate(values) if _refusal(token))
    column = raw.index(tokens[0]) + len(tokens[0])
    for token in values[:bad]:
        column = raw.index(token, column) + len(token)
    column = raw.index(values[bad], column)
    raise BvhError(f"frame {frame}, bone '{_shown(tokens[0])}': '{_shown(values[bad])}' {_refusal(values[bad])}",
                   path, lineno, column + 1)


def _refusal(token: str) -> str:
    """Why an AMC value is refused; empty if it is not."""
    if not _is_number(token) or not math.isfinite(float(token)):
        return "is not a finite number"
    if abs(float(token)) > MAX_POSITION:
        return f"is out of range (beyond ±{MAX_POSITION:,.0f})"
    return ""


def _check_frame(count: int, wanted: int, stamp: list[int], frames: int, asf: AsfSkeleton, number: int,
                 line: int, path: str | os.PathLike[str]) -> None:
    if count == wanted:
        return
    missing = [asf.skeleton.names[j] for j, dofs in enumerate(asf.dofs) if dofs and stamp[j] != frames]
    raise BvhError(f"frame {number} has no line for bone '{_shown(missing[0])}'"
                   f"{f' (nor {len(missing) - 1} more)' if len(missing) > 1 else ''}", path, line)


# ---------------------------------------------------------------------------- conversion
def _channels(asf: AsfSkeleton, values: list[np.ndarray], angle: str) -> np.ndarray:
    """BVH channel rows from each joint's AMC values (n_frames, n_dofs), angles in ``angle``."""
    skel = asf.skeleton
    n_frames = values[0].shape[0]  # the root's
    unit = 1.0 if angle == "deg" else 180.0 / math.pi
    rows = np.zeros((n_frames, skel.n_channels), order="F")
    turning = [j for j in range(skel.n_joints) if skel.has_rotation(j)]
    angles = np.zeros((n_frames, len(turning), 3))
    orders = []
    for k, j in enumerate(turning):
        dofs = asf.dofs[j]
        picked = [i for i, d in enumerate(dofs) if d[0] == "r"]
        axes = "".join(dofs[i][1] for i in picked).upper()
        orders.append(axes + "".join(a for a in "XYZ" if a not in axes))  # the absent axes turn by zero, last
        angles[:, k, : len(picked)] = values[j][:, picked] * unit
    frames_c = asf.axes[turning]
    motion = _acclaim_quat(angles, tuple(orders))
    local = quat_multiply(quat_multiply(frames_c, motion), quat_conjugate(frames_c))
    rows[:, skel.rotation_index[turning].ravel()] = _continuous_euler(local, ("ZYX",) * len(turning)).reshape(
        n_frames, -1)
    for j in range(skel.n_joints):
        if skel.position_index[j, 0] < 0:
            continue
        shift = np.zeros((n_frames, 4))
        for i, dof in enumerate(asf.dofs[j]):
            if dof[0] == "t":
                shift[:, "xyz".index(dof[1])] = values[j][:, i]
        turned = quat_multiply(quat_multiply(asf.axes[j], shift), quat_conjugate(asf.axes[j]))[:, :3]
        rows[:, skel.position_index[j]] = skel.offsets[j] + turned
    return rows


def _acclaim_quat(angles_deg: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    """Quaternions of Acclaim Euler angles, (n_frames, n_joints, 3) in each joint's order -> (n_frames, n_joints, 4).

    The axis listed first turns first, about the fixed frame: ``XYZ`` with [x, y, z] is
    R = Rz · Ry · Rx, the intrinsic ``ZYX`` with [z, y, x]: the reversed order and angles.
    """
    return euler_to_quat(angles_deg[..., ::-1], tuple(order[::-1] for order in orders))


def _continuous_euler(quats: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    """Euler angles (n_frames, n_joints, 3) of ``quats``, each frame the equivalent triple nearest
    the previous frame's, the first frame's nearest zero.

    Every frame has two triples up to whole turns, (a, b, c) and (a+180°, 180°−b, c+180°). Which
    of them lies nearer the previous frame's does not depend on the choice made there (both
    distances swap with it), so the choice is a running parity of the frames where the other
    lies nearer — a cumulative sum, no loop over frames — and whole turns are then unwrapped.
    """
    angles = quat_to_euler_near(quats, orders, np.zeros(quats.shape[:-1] + (3,)))
    other = angles * [1.0, -1.0, 1.0] + 180.0

    def gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.sum((np.remainder(a - b + 180.0, 360.0) - 180.0) ** 2, axis=-1)

    swap = gap(other[1:], angles[:-1]) < gap(angles[1:], angles[:-1])
    flipped = np.zeros(angles.shape[:-1], dtype=bool)
    flipped[1:] = np.cumsum(swap, axis=0) % 2 == 1
    return unwrap_deg(np.where(flipped[..., None], other, angles))


# ---------------------------------------------------------------------------- text
MAX_LINE_BYTES = 64 << 10
"""Longest ASF or AMC line read, in bytes (a real one holds a bone and a few numbers)."""
MAX_ASF_BYTES = 16 << 20
"""Largest ASF file read (a real skeleton is a few kilobytes)."""
MAX_AMC_BYTES = 256 << 20
"""Largest AMC file read (about 20 minutes of a CMU clip at 120 fps; a CMU take is a few MiB)."""
_READ_BLOCK = 1 << 20


def _read_lines(path: str | os.PathLike[str], limit: int) -> list[str]:
    """The file's lines (UTF-8, else Latin-1), line ends LF, CRLF or CR, read a block at a
    time: a NUL byte, a line longer than :data:`MAX_LINE_BYTES` or a file larger than ``limit``
    bytes is refused as soon as it is read (memory stays bounded whatever the file is)."""
    blocks: list[bytes] = []
    size, lines_before, carry = 0, 0, b""  # bytes read, line ends before ``carry``, the unfinished line
    try:
        with open(path, "rb") as handle:
            while block := handle.read(_READ_BLOCK):
                size += len(block)
                if size > limit:
                    raise BvhError(f"larger than {limit >> 20} MiB, more than this reader takes", path)
                nul = block.find(b"\0")
                if nul >= 0:
                    raise BvhError("a NUL byte: this is binary data, not an ASF or AMC text file", path,
                                   lines_before + _line_ends(carry + block[:nul]) + 1)
                tail = carry + block
                rest = _longest_line(tail, path, lines_before)
                lines_before += _line_ends(tail[:rest])
                carry = tail[rest:]
                blocks.append(block)
    except BvhError:
        raise
    except OSError as exc:
        raise BvhError(f"cannot read: {exc.strerror or type(exc).__name__}", path) from None
    except (TypeError, ValueError) as exc:  # not a path, or a NUL in it
        raise BvhError(f"cannot read: {exc}", printable(repr(path))) from None
    data = b"".join(blocks)
    del blocks
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    del data
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text.split("\n")


def _longest_line(data: bytes, path: str | os.PathLike[str], lines_before: int) -> int:
    """Where the last line of ``data`` (beginning a line) starts; raises if a line is longer
    than :data:`MAX_LINE_BYTES` (looking a window at a time, not at every line)."""
    pos = 0
    while len(data) - pos > MAX_LINE_BYTES:
        window = pos + MAX_LINE_BYTES + 1
        end = max(data.rfind(b"\n", pos, window), data.rfind(b"\r", pos, window))
        if end < 0:
            raise BvhError(f"a line longer than {MAX_LINE_BYTES >> 10} KiB", path,
                           lines_before + _line_ends(data[:pos]) + 1)
        pos = end + 1
    return max(data.rfind(b"\n", pos), data.rfind(b"\r", pos), pos - 1) + 1


def _line_ends(data: bytes) -> int:
    """Line ends in ``data`` (LF, CRLF or CR; a CRLF cut between blocks counts twice, which
    only an error message's line number can show)."""
    return data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n")


def _is_number(token: str) -> bool:
    """Whether ``token`` is a plain decimal (``-1.5``, ``2e-3``, ``inf`` for limits), which
    ``float`` reads: not ``1_0`` nor digits of other scripts."""
    if "_" in token or not token.isascii():
        return False
    try:
        return not math.isnan(float(token))
    except ValueError:
        return False


def _shown(token: str, limit: int = 40) -> str:
    """A token as a message shows it: cut to ``limit`` characters, control characters escaped."""
    return printable(token, limit)
