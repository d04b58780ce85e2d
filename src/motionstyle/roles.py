"""Joint roles: which joint of a humanoid skeleton is the pelvis, the left forearm, the right toe...

so that the joints of two rigs with other names can be paired (:func:`match_joints`).

How roles are found
-------------------
The body parts come from the hierarchy (:class:`~motionstyle.groups.BodyGroups`: root
chain, spine, head, arms and legs with their sides); each part's main chain (its joints from
the body out to the tip, past side branches such as fingers) then gives positions along it,
and names only refine them. A joint's role therefore always agrees with its place: a joint in
a leg never gets an arm role.

* Root chain: the joint named as a pelvis (``Hips``, ``hip``, ``Pelvis``) or else the last
  rotating one is ``pelvis``; a joint above it is ``root`` (``joint_Root``, ``Bip01``); joints
  below it (3ds Max Biped's ``Bip01 Spine``) continue the spine.
* Spine: the joint the arms hang from is ``chest``, unless it is named as a neck (Biped's
  arms hang from ``Bip01 Neck``: the joint below is then the chest); the joints below the
  chest, from the pelvis up, are ``spine``, ``spine1``, ``spine2``, ``spine3``. A rig with one
  spine joint and a rig with three thus share ``spine`` and ``chest``.
* Head: the first joint named ``Head`` (else the last of the chain) is ``head``, the joints
  between the chest and it ``neck``, ``neck1``, ``neck2``; end joints (``HeadTop_End``) get none.
* Arms (``clavicle``, ``upper_arm``, ``forearm``, ``hand``) and legs (``hip``, ``thigh``,
  ``shin``, ``foot``, ``toe``), each prefixed by the side (``left_forearm``): one joint of the
  limb's chain is placed by its name (a hand or foot first: ``Hand``, ``Wrist``, ``Foot``,
  ``Ankle``; else a forearm or shin, an upper arm or thigh, a clavicle or hip bone), the others
  follow along the chain; with no name known, the two longest consecutive bones of the rest
  pose are the upper arm and forearm (thigh and shin). ``LeftShoulder`` is thus the clavicle
  when an upper arm, forearm and hand follow it (CMU, Mixamo) and the upper arm when only a
  forearm and a hand do (Aalto-style rigs). Twist and roll helpers, end joints and fingers
  get no role.

Names are read without namespaces and rig prefixes (``mixamorig:``, ``Bip01``,
``Character1_``), separators or case, and with sides spelt any way (``Left``, ``L``, ``.L``,
``_l``, the ``l`` of ASF's ``lfemur``): :func:`normalize_name`.

Examples
--------
>>> import motionstyle as ms
>>> roles = JointRoles.from_skeleton(ms.demo_walk().skeleton)
>>> roles.role_of["Hips"], roles.role_of["LeftShoulder"], roles.role_of["RightToeBase"]
('pelvis', 'left_clavicle', 'right_toe')
>>> roles.joint_of["chest"], roles.joint_of["left_forearm"]
('Chest', 'LeftForeArm')
>>> normalize_name("Bip01 L Thigh"), normalize_name("Bip01_L_Thigh"), normalize_name("mixamorig:LeftArm")
('leftthigh', 'leftthigh', 'leftarm')
"""

from __future__ import annotations

import json
import re
import sys
import weakref
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from os import PathLike
from pathlib import Path

import numpy as np

from .errors import InputError, SkeletonError, did_you_mean, printable
from .fk import rest_positions
from .groups import BodyGroups, main_chain
from .skeleton import Skeleton

SIDES = ("left", "right")
ARM_PARTS = ("clavicle", "upper_arm", "forearm", "hand")
"""An arm's joints from the chest out (the clavicle may be missing)."""
LEG_PARTS = ("hip", "thigh", "shin", "foot", "toe")
"""A leg's joints from the pelvis out; ``hip`` is a bone from the pelvis to the hip joint
(CMU's ``LHipJoint``, Poser's ``lButtock``), which most rigs do not have."""
ROLES = (
    "root", "pelvis", "spine", "spine1", "spine2", "spine3", "chest", "neck", "neck1", "neck2", "head",
    *(f"{side}_{part}" for side in SIDES for part in ARM_PARTS + LEG_PARTS),
)
"""The canonical humanoid roles, body first, then each side's arm and leg."""

_SPINE_ROLES = ("spine", "spine1", "spine2", "spine3")
_NECK_ROLES = ("neck", "neck1", "neck2")
_NAMESPACE = re.compile(r"[:|]")
_SEPARATOR = re.compile(r"[\s_.\-]+")
_PREFIX = re.compile(r"(bip|biped|character|mixamorig)\d*|def", re.I)
_CAMEL = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_SIDE_WORDS = {"left": "left", "l": "left", "lft": "left", "right": "right", "r": "right", "rt": "right",
               "rgt": "right"}
_HELPER_WORDS = {"twist", "roll", "end", "nub"}
_PELVIS_NAMES = {"hips", "hip", "pelvis"}
_NECK_NAMES = {"neck", "neck1", "neck2", "lowerneck", "upperneck"}
_ARM_NAMES = {
    "clavicle": {"clavicle", "collar", "collarbone", "clav", "scapula"},
    "upper_arm": {"upperarm", "uparm", "humerus", "arm", "shldr", "shldrbend"},
    "forearm": {"forearm", "lowerarm", "loarm", "lowarm", "radius", "ulna", "elbow", "forearmbend"},
    "hand": {"hand", "wrist"},
}
_LEG_NAMES = {
    "hip": {"hip", "hipjoint", "buttock"},
    "thigh": {"thigh", "upleg", "upperleg", "femur", "thighbend"},
    "shin": {"leg", "lowerleg", "loleg", "lowleg", "shin", "calf", "tibia", "knee", "shinbend"},
    "foot": {"foot", "ankle"},
    "toe": {"toe", "toes", "toebase", "toe0", "ball"},
}


def _words(name: str) -> list[str]:
    """Lower-case words of a joint name, without namespace and rig prefix."""
    parts = [p for p in _SEPARATOR.split(_NAMESPACE.split(name)[-1]) if p]
    while len(parts) > 1 and _PREFIX.fullmatch(parts[0]):
        parts.pop(0)
    return [w.lower() for part in parts for w in _CAMEL.findall(part)]


def _side_and_core(name: str) -> tuple[str | None, str]:
    """The side a name spells (or None) and the rest of its words, joined."""
    words = _words(name)
    side, core = None, []
    for k, word in enumerate(words):
        next_is_number = k + 1 < len(words) and words[k + 1].isdigit()  # Xsens' L5 is a vertebra
        if word in _SIDE_WORDS and not next_is_number:
            side = side or _SIDE_WORDS[word]
        else:
            core.append(word)
    return side, "".join(core)


def normalize_name(name: str) -> str:
    """A joint name without namespace, rig prefix, separators and case, its side (if any)
    written ``left``/``right`` in front: names that differ only in spelling compare equal.

    Examples
    --------
    >>> [normalize_name(n) for n in ("UpperArm_L", "upper_arm.L", "Character1_LeftUpperArm", "L5")]
    ['leftupperarm', 'leftupperarm', 'leftupperarm', 'l5']
    """
    side, core = _side_and_core(name)
    return (side or "") + core


def _is_helper(name: str) -> bool:
    """Twist and roll helpers and end joints (``LeftForeArmRoll``, ``HeadTop_End``, ``Toe0Nub``)."""
    return bool(set(_words(name)) & _HELPER_WORDS)


def _part(name: str, table: dict[str, set[str]]) -> str | None:
    """The limb part a name spells (``lShldr`` -> ``upper_arm``; ASF's ``lfemur`` -> ``thigh``)."""
    core = _side_and_core(name)[1]
    for candidate in (core, core[1:] if core[:1] in ("l", "r") else None):
        for part, names in table.items():
            if candidate in names:
                return part
    return None


@dataclass(frozen=True, eq=False)
class JointRoles:
    """The role (one of :data:`ROLES`) of the joints of one skeleton that have one.

    Attributes
    ----------
    skeleton : Skeleton
    role_of : dict of str to str
        Joint name to role, in file order; joints without a role (fingers, helpers) are absent.
    """

    skeleton: Skeleton
    role_of: dict[str, str]

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton) -> JointRoles:
        """The roles of ``skeleton`` (found once per skeleton, which is immutable)."""
        found = _FOUND.get(skeleton)
        if found is None:
            found = _FOUND[skeleton] = cls(skeleton, _find_roles(skeleton))
        return found

    @cached_property
    def joint_of(self) -> dict[str, str]:
        """Role to joint name."""
        return {role: name for name, role in self.role_of.items()}


_FOUND: weakref.WeakKeyDictionary[Skeleton, JointRoles] = weakref.WeakKeyDictionary()


def _find_roles(skeleton: Skeleton) -> dict[str, str]:
    """Joint name to role (see the module docstring), in file order."""
    groups, names = BodyGroups.from_skeleton(skeleton).groups, skeleton.names
    cores = [_side_and_core(name)[1] for name in names]
    roles: dict[int, str] = {}
    root = list(groups["root"])  # a chain: file order is chain order
    named = [k for k, j in enumerate(root) if cores[j] in _PELVIS_NAMES]
    rotating = [k for k, j in enumerate(root) if skeleton.has_rotation(j)]
    at = named[0] if named else rotating[-1] if rotating else len(root) - 1
    if not named and not skeleton.children[root[at]]:
        return {}  # a lone joint (a marker, a prop) is no body
    roles[root[at]] = "pelvis"
    if at > 0:
        roles[root[0]] = "root"
    spine = root[at + 1:] + list(groups["spine"])
    starts = [c for c in skeleton.children[spine[-1]] if c in groups["head"]] if spine else []
    head = main_chain(skeleton, max(starts, key=lambda c: len(skeleton.subtree(c)))) if starts else []
    necks = [k for k, j in enumerate(spine) if cores[j] in _NECK_NAMES | {"head"}]
    if not head and necks:  # no arms: the spine runs on into the neck and head
        spine, head = spine[:necks[0]], spine[necks[0]:]
    elif len(spine) > 1 and necks and necks[-1] == len(spine) - 1:  # Biped's arms hang from the neck
        spine, head = spine[:-1], spine[-1:] + head
    if spine:
        roles[spine[-1]] = "chest"
        roles.update(zip(spine[:-1], _SPINE_ROLES))
    links = [j for j in head if not _is_helper(names[j])]
    named = [k for k, j in enumerate(links) if cores[j] == "head"]
    if named:
        top = named[0]
    else:  # the last joint, unless it is a neck (a rig without a head joint)
        top = len(links) - 1 if links and cores[links[-1]] not in _NECK_NAMES else len(links)
    roles.update(zip(links[:top], _NECK_ROLES))
    if top < len(links):
        roles[links[top]] = "head"
    rest = rest_positions(skeleton)
    for side in SIDES:
        for kind, parts, table in (("arm", ARM_PARTS, _ARM_NAMES), ("leg", LEG_PARTS, _LEG_NAMES)):
            limb = groups[f"{side}-{kind}"]  # one limb's subtree: its first joint comes first
            chain = [j for j in main_chain(skeleton, limb[0]) if not _is_helper(names[j])] if limb else []
            if chain:
                for j, part in _limb_parts(skeleton, rest, chain, parts, table).items():
                    roles[j] = f"{side}_{part}"
    return {names[j]: roles[j] for j in sorted(roles)}


def _limb_parts(skeleton: Skeleton, rest: np.ndarray, chain: list[int], parts: tuple[str, ...],
                table: dict[str, set[str]]) -> dict[int, str]:
    """Part of each joint of a limb chain: one joint placed by name (a hand or foot first),
    else the two longest consecutive bones taken as ``parts[1]`` and ``parts[2]``."""
    spelt = [_part(skeleton.names[j], table) for j in chain]
    anchor = None  # index in the chain of parts[3], the hand or foot
    for wanted in (3, 2, 1, 0, 4):
        if parts[wanted:wanted + 1] and parts[wanted] in spelt:
            anchor = spelt.index(parts[wanted]) + 3 - wanted
            break
    if anchor is None:
        end = skeleton.end_sites[chain[-1]]
        tips = [rest[j] for j in chain[1:]] + [rest[chain[-1]] + (0.0 if end is None else end)]
        bones = np.linalg.norm(np.asarray(tips) - rest[chain], axis=1)
        anchor = int(np.argmax(bones[:-1] + bones[1:])) + 2 if len(chain) > 1 else 2
    return {j: parts[k - anchor + 3] for k, j in enumerate(chain) if 0 <= k - anchor + 3 < len(parts)}


@dataclass(frozen=True, eq=False)
class JointMatch(Mapping[str, str]):
    """Input joints paired with reference joints: a mapping from input joint name to reference
    joint name, in the input's file order.

    Attributes
    ----------
    input_roles, reference_roles : JointRoles
    pairs : dict of str to str
        Input joint name to reference joint name.
    how : dict of str to str
        How each pair was found: ``"map"`` (the user's joint map), ``"name"`` (same name),
        ``"normalized"`` (same :func:`normalize_name`) or ``"role"``.
    """

    input_roles: JointRoles
    reference_roles: JointRoles
    pairs: dict[str, str]
    how: dict[str, str]

    def __getitem__(self, name: str) -> str:
        return self.pairs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.pairs)

    def __len__(self) -> int:
        return len(self.pairs)

    @property
    def unmatched(self) -> dict[str, str | None]:
        """The input joints without a partner, each with its role (None if it has none)."""
        return {n: self.input_roles.role_of.get(n) for n in self.input_roles.skeleton.names if n not in self.pairs}

    @cached_property
    def in_segments(self) -> dict[str, str | None]:
        """The input joints without a partner that the pairs still cover, each with its role:
        a joint between two paired joints of one chain (CMU's ``LHipJoint`` between ``Hips``
        and ``LeftUpLeg``, a third spine joint, ``Neck1``), whose rotation the segment's
        composed rotation takes in, and a joint without a role below a paired one (fingers,
        thumbs, helpers), which keeps its own."""
        skeleton = self.input_roles.skeleton
        paired = [n in self.pairs for n in skeleton.names]
        below = [False] * skeleton.n_joints  # a paired joint somewhere below
        for j in reversed(range(skeleton.n_joints)):
            p = skeleton.parents[j]
            if p >= 0 and (paired[j] or below[j]):
                below[p] = True
        above = [False] * skeleton.n_joints  # a paired joint somewhere above
        for j, p in enumerate(skeleton.parents):
            above[j] = p >= 0 and (paired[p] or above[p])
        roles = self.input_roles.role_of
        return {n: roles.get(n) for j, n in enumerate(skeleton.names)
                if not paired[j] and above[j] and (below[j] or n not in roles)}

    def coverage(self, joints: Iterable[str] | None = None) -> float:
        """Fraction of ``joints`` (input joint names; default: those with a body role, all but
        ``root``) that have a partner or lie in a segment the pairs cover (:attr:`in_segments`);
        1.0 for none."""
        body = [n for n, role in self.input_roles.role_of.items() if role != "root"]
        chosen = list(body if joints is None else joints)
        covered = self.pairs.keys() | self.in_segments.keys()
        return sum(n in covered for n in chosen) / len(chosen) if chosen else 1.0


def match_joints(input_skeleton: Skeleton, reference_skeleton: Skeleton,
                 joint_map: Mapping[str, str] | None = None) -> JointMatch:
    """Pair each input joint with a reference joint: by the user's ``joint_map`` (input name to
    reference name; an empty name leaves the input joint unpaired), then by the same name, by
    the same :func:`normalize_name`, then by the same role. Apart from the map, two joints
    are paired only if their roles agree (or neither has one), and each reference joint once.

    Raises
    ------
    SkeletonError
        If the map names a joint that is missing from its skeleton, or one reference joint twice.

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk().skeleton
    >>> match = match_joints(walk, walk)
    >>> match["LeftArm"], match.how["LeftArm"], match.coverage()
    ('LeftArm', 'name', 1.0)
    """
    ours, theirs = JointRoles.from_skeleton(input_skeleton), JointRoles.from_skeleton(reference_skeleton)
    pairs, how = {}, {}
    user = _checked_map(joint_map or {}, input_skeleton, reference_skeleton,
                        f"joint map {getattr(joint_map, 'source', '')}".strip())
    for name, partner in user.items():
        if partner:
            pairs[name], how[name] = partner, "map"
    used = set(pairs.values())

    def pair(name: str, partner: str, found: str) -> None:
        pairs[name], how[name] = partner, found
        used.add(partner)

    def free() -> list[str]:
        return [n for n in input_skeleton.names if n not in user and n not in pairs]

    def agree(name: str, partner: str) -> bool:
        return partner not in used and ours.role_of.get(name) == theirs.role_of.get(partner)

    for name in free():
        if name in reference_skeleton and agree(name, name):
            pair(name, name, "name")
    spelt: dict[str, list[str]] = {}
    for partner in reference_skeleton.names:
        if partner not in used:
            spelt.setdefault(normalize_name(partner), []).append(partner)
    mine: dict[str, list[str]] = {}
    for name in free():
        mine.setdefault(normalize_name(name), []).append(name)
    for key, names in mine.items():
        if len(names) == 1 and len(spelt.get(key, ())) == 1 and agree(names[0], spelt[key][0]):
            pair(names[0], spelt[key][0], "normalized")
    for name in free():
        role = ours.role_of.get(name)
        by_role = theirs.joint_of.get(role) if role is not None else None
        if by_role is not None and by_role not in used:
            pair(name, by_role, "role")
    order = {n: k for k, n in enumerate(input_skeleton.names)}
    ordered = sorted(pairs, key=order.__getitem__)
    return JointMatch(ours, theirs, {n: pairs[n] for n in ordered}, {n: how[n] for n in ordered})


def _checked_map(joint_map: Mapping[str, str], input_skeleton: Skeleton | None,
                 reference_skeleton: Skeleton | None, where: str) -> dict[str, str]:
    """``joint_map`` as a dict after checking its names against the skeletons given."""
    seen: dict[str, str] = {}
    for name, partner in joint_map.items():
        if input_skeleton is not None and name not in input_skeleton:
            raise SkeletonError(printable(f"{where}: no joint {name!r} in the input skeleton"
                                          f"{did_you_mean(name, input_skeleton.names)}"))
        if reference_skeleton is not None and partner and partner not in reference_skeleton:
            raise SkeletonError(printable(f"{where}: no joint {partner!r} in the reference skeleton"
                                          f"{did_you_mean(partner, reference_skeleton.names)}"))
        if partner and partner in seen:
            raise SkeletonError(printable(f"{where}: {seen[partner]!r} and {name!r} both map to {partner!r}"))
        if partner:
            seen[partner] = name
    return dict(joint_map)


def read_joint_map(path: str | PathLike[str], input_skeleton: Skeleton | None = None,
                   reference_skeleton: Skeleton | None = None) -> dict[str, str]:
    """A joint map (input joint name to reference joint name; ``""`` leaves a joint unpaired)
    from a ``.toml`` file (``"LeftArm" = "UpperArm_L"`` lines) or a ``.json`` object, its names
    checked against the skeletons given.

    Raises
    ------
    InputError
        If the file cannot be read or is not such a map (the message names the file).
    SkeletonError
        If it names a joint missing from a skeleton given (the message names file and joint).

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "map.json"
    >>> _ = path.write_text(json.dumps({"LeftArm": "UpperArm_L"}))
    >>> read_joint_map(path)
    {'LeftArm': 'UpperArm_L'}
    """
    where = printable(str(path))
    suffix = Path(path).suffix.lower()
    if suffix not in (".toml", ".json"):
        raise InputError(f"{where}: a joint map is a .toml or .json file")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{where}: cannot read the joint map: not UTF-8 text") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read the joint map: {exc.strerror or exc}") from None
    if suffix == ".toml" and sys.version_info < (3, 11):
        raise InputError(f"{where}: TOML joint maps need Python 3.11 or later; write it as .json")
    try:
        if suffix == ".json":
            data = json.loads(text, object_pairs_hook=_unique_keys)
        else:
            import tomllib

            data = tomllib.loads(text)
    except ValueError as exc:  # json.JSONDecodeError and tomllib.TOMLDecodeError are ValueErrors
        raise InputError(printable(f"{where}: not valid {suffix[1:].upper()}: {exc}")) from None
    except RecursionError:  # both parsers recurse per nesting level; a map is one flat table
        raise InputError(f"{where}: not valid {suffix[1:].upper()}: nested too deeply "
                         "(a joint map is one flat table)") from None
    if not isinstance(data, dict):
        raise InputError(f"{where}: a joint map is a table of input joint names to reference joint names")
    bad = next((k for k, v in data.items() if not isinstance(v, str)), None)
    if bad is not None:
        raise InputError(printable(f"{where}: joint {bad!r} must map to a joint name (a string), "
                                   f"not {type(data[bad]).__name__}"))
    return JointMap(_checked_map(data, input_skeleton, reference_skeleton, where), where)


class JointMap(dict):
    """A joint map read from a file: the dict, and the file it came from (for messages)."""

    def __init__(self, pairs: Mapping[str, str], source: str) -> None:
        super().__init__(pairs)
        self.source = source


def _unique_keys(pairs: list[tuple[str, object]]) -> dict[str, object]:
    """A JSON object that names a joint twice is refused (json keeps the last silently)."""
    seen: dict[str, object] = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"joint {key!r} is mapped twice")
        seen[key] = value
    return seen
