"""Body-part groups found from the hierarchy, so they work on any humanoid naming scheme.

How the groups are found
------------------------
* ``root``: the chain from the ROOT joint down to the first joint with several children
  (the pelvis); on the Bandai-Namco skeleton that is ``joint_Root`` and ``Hips``.
* Of the pelvis' children, the one with the largest subtree starts the ``upper-body``; the
  others are legs (``lower-body``).
* ``spine``: from the upper body's first joint down to the first joint with several children
  (the chest), inclusive. The chest's children with a side are arms, the rest ``head``.
* Sides come from the name (``Left``/``Right``, ``L``/``R`` as a word or prefix:
  ``UpperLeg_L``, ``LeftUpLeg``, ``mixamorig:LeftArm``, ``LHipJoint``, ``lShldr``); for
  unnamed sides, from the rest pose: up is the direction from the pelvis to the chest,
  forward the feet's horizontal direction (the legs' tips minus their tops, the part along
  the line between the legs taken out, so spread legs do not count), and left = up × forward
  (a Y-up skeleton facing +Z has its left at +X), whatever the up axis and facing. A
  subtree is on the side its centre lies on, seen from its parent. Without feet to tell
  forward, the side where the two subtrees lie furthest apart is used, positive as left.
  Rest poses that are not a standing body (rigs whose joint frames follow the bones, as the
  Bandai-Namco one, lie along X at rest) give meaningless axes: their names decide.
"""

from __future__ import annotations

import re
import weakref
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from .errors import SkeletonError, did_you_mean, printable
from .fk import rest_positions
from .options import GROUP_NAMES
from .skeleton import Skeleton

_WORD = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")


def name_side(name: str) -> str | None:
    """``"left"``, ``"right"`` or None, from a joint name's words.

    Examples
    --------
    >>> [name_side(n) for n in ("UpperLeg_L", "mixamorig:RightArm", "LHipJoint", "lShldr", "Spine")]
    ['left', 'right', 'left', 'left', None]
    """
    words = {w.lower() for w in _WORD.findall(name.split(":")[-1])}
    left = bool(words & {"left", "l", "lft"})
    right = bool(words & {"right", "r", "rt", "rgt"})
    return "left" if left and not right else "right" if right and not left else None


@dataclass(frozen=True)
class BodyGroups:
    """Named groups of joint indices of one skeleton (see the module docstring).

    Attributes
    ----------
    skeleton : Skeleton
    groups : dict of str to tuple of int
        Joint indices of each group in :data:`GROUP_NAMES`, in file order; a group the
        hierarchy does not have (no arms, say) is empty.

    Examples
    --------
    >>> import motionstyle as ms
    >>> skeleton = ms.demo_walk().skeleton
    >>> groups = ms.BodyGroups.from_skeleton(skeleton)
    >>> [skeleton.names[j] for j in groups.groups["left-arm"]]
    ['LeftShoulder', 'LeftArm', 'LeftForeArm', 'LeftHand']
    >>> [skeleton.names[j] for j in groups.select("head, RightHand")], groups.pelvis
    (['Neck', 'Head', 'RightHand'], 'Hips')
    """

    skeleton: Skeleton
    groups: dict[str, tuple[int, ...]]
    rest_up: np.ndarray | None = field(default=None, compare=False, repr=False)
    """Unit up direction of the rest pose (pelvis to chest), None without an upper body."""
    rest_forward: np.ndarray | None = field(default=None, compare=False, repr=False)
    """Unit horizontal direction the feet point to in the rest pose, None without feet to tell."""

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton) -> BodyGroups:
        """The groups of ``skeleton`` (found once per skeleton, which is immutable)."""
        found = _FOUND.get(skeleton)
        if found is None:
            found = _FOUND[skeleton] = cls._find(skeleton)
        return found

    @classmethod
    def _find(cls, skeleton: Skeleton) -> BodyGroups:
        kids = skeleton.children
        rest = rest_positions(skeleton)
        root = int(np.flatnonzero(skeleton.parents < 0)[0])
        chain = _single_child_chain(skeleton, root)
        if not kids[chain[-1]]:  # a plain chain has no pelvis: only the ROOT is the root
            chain = [root]
        pelvis = chain[-1]
        branches = sorted(kids[pelvis], key=lambda j: len(skeleton.subtree(j)), reverse=True)
        groups: dict[str, list[int]] = {name: [] for name in GROUP_NAMES}
        groups["all"] = list(range(skeleton.n_joints))
        groups["root"] = chain
        up = forward = left = None
        if branches:
            upper, legs = branches[0], branches[1:]
            groups["upper-body"] = skeleton.subtree(upper)
            for leg in legs:
                groups["lower-body"] += skeleton.subtree(leg)
            spine = _single_child_chain(skeleton, upper)
            groups["spine"] = spine
            up, forward = _rest_axes(skeleton, rest, pelvis, spine[-1], legs)
            left = None if up is None or forward is None else np.cross(up, forward)
            for leg, side in _sides(skeleton, legs, rest, left).items():
                groups[f"{side}-leg"] += skeleton.subtree(leg)
            limbs = list(kids[spine[-1]])
            sides = _sides(skeleton, limbs, rest, left)
            for limb in limbs:
                if limb in sides:
                    groups[f"{sides[limb]}-arm"] += skeleton.subtree(limb)
                else:
                    groups["head"] += skeleton.subtree(limb)
        return cls(skeleton, {k: tuple(sorted(v)) for k, v in groups.items()}, up, forward)

    def select(self, spec: str | Iterable[str]) -> list[int]:
        """Joint indices named by ``spec``: group names and/or joint names, comma separated.

        Raises
        ------
        SkeletonError
            For a name that is neither a group nor a joint of this skeleton.
        """
        items = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
        chosen: set[int] = set()
        for item in filter(None, items):
            if item in self.groups:
                chosen.update(self.groups[item])
            elif item in self.skeleton:
                chosen.add(self.skeleton.index(item))
            else:
                raise SkeletonError(
                    f"{printable(repr(item))} is neither a joint of this skeleton nor a group "
                    f"({', '.join(GROUP_NAMES)}){did_you_mean(item, [*GROUP_NAMES, *self.skeleton.names])}"
                )
        if not chosen:
            raise SkeletonError("no joints selected")
        return sorted(chosen)

    @property
    def pelvis(self) -> str | None:
        """The last joint with rotations in the root chain (``Hips`` under a static
        ``joint_Root``), or None if the root chain has no rotation channels."""
        rotating = [j for j in self.groups["root"] if self.skeleton.has_rotation(j)]
        return self.skeleton.names[rotating[-1]] if rotating else None


_FOUND: weakref.WeakKeyDictionary[Skeleton, BodyGroups] = weakref.WeakKeyDictionary()


def _single_child_chain(skeleton: Skeleton, start: int) -> list[int]:
    chain = [start]
    while len(skeleton.children[chain[-1]]) == 1:
        chain.append(skeleton.children[chain[-1]][0])
    return chain


def main_chain(skeleton: Skeleton, start: int) -> list[int]:
    """``start`` and, joint after joint, the child with the largest subtree (the first such in
    file order): a limb's bones from its root to its tip, past side branches such as fingers."""
    chain = [start]
    while skeleton.children[chain[-1]]:
        chain.append(max(skeleton.children[chain[-1]], key=lambda c: len(skeleton.subtree(c))))
    return chain


def _rest_axes(skeleton: Skeleton, rest: np.ndarray, pelvis: int, chest: int,
               legs: list[int]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Unit up and forward directions of the rest pose (see the module docstring), or None."""
    size = float(np.ptp(rest, axis=0).max()) if len(rest) > 1 else 0.0
    up = rest[chest] - rest[pelvis]
    if not np.linalg.norm(up) > 1e-6 * size:
        return None, None
    up = up / np.linalg.norm(up)
    if not legs:
        return up, None
    tips, centres = [], []
    for leg in legs:
        chain = main_chain(skeleton, leg)
        end = skeleton.end_sites[chain[-1]]
        tips.append(rest[chain[-1]] + (0.0 if end is None else end) - rest[leg])
        centres.append(rest[skeleton.subtree(leg)].mean(axis=0))
    flat = np.eye(3) - np.outer(up, up)  # projection onto the horizontal plane
    forward = flat @ np.sum(tips, axis=0)
    if len(legs) > 1:  # spread legs add a sideways part: the line between the legs carries it
        between = (np.asarray(centres) - np.mean(centres, axis=0)) @ flat
        lateral = np.linalg.svd(between, full_matrices=False)[2][0]  # (legs, 3): no (legs, legs) U
        forward -= (forward @ lateral) * lateral
    if not np.linalg.norm(forward) > 1e-3 * size:
        return up, None
    return up, forward / np.linalg.norm(forward)


def _sides(skeleton: Skeleton, joints: list[int], rest: np.ndarray, left: np.ndarray | None) -> dict[int, str]:
    """Side of each of ``joints`` that has one: by name, else by rest-pose position along
    ``left`` (seen from the joints' parent; a centre near the middle has no side), else
    along the axis where the subtrees lie furthest apart, positive as left."""
    by_name = {j: s for j in joints if (s := name_side(skeleton.names[j])) is not None}
    if by_name or len(joints) < 2:
        return by_name
    centres = np.array([rest[skeleton.subtree(j)].mean(axis=0) for j in joints])
    if left is not None:
        across = (centres - rest[skeleton.parents[joints[0]]]) @ left
        far = np.abs(across).max()
        if not far > 1e-9:
            return {}
        sided = {}
        if across.max() > 0.25 * far:
            sided[joints[int(np.argmax(across))]] = "left"
        if across.min() < -0.25 * far:
            sided[joints[int(np.argmin(across))]] = "right"
        return sided
    spread = centres.max(axis=0) - centres.min(axis=0)
    axis = int(np.argmax(spread))
    if spread[axis] <= 1e-9:
        return {}
    return {joints[int(np.argmax(centres[:, axis]))]: "left", joints[int(np.argmin(centres[:, axis]))]: "right"}
