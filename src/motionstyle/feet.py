"""Foot contact clean-up: where the input plants a foot, the styled clip keeps it planted.

A style map changes every leg joint's rotation a little, and those changes add up at the
foot: a walk that does not slide starts sliding. :class:`FootCleanup` finds the input's
ground contacts and, during each, pins the styled foot with two-bone IK on thigh–shin–foot:

* **Legs** are found from the hierarchy (:mod:`motionstyle.groups`): in each leg chain the
  thigh and shin are the two consecutive bones with the largest total length, the foot the
  joint below them, toes the joints further down. No names are used.
* **Contacts** are detected on the *input*, frame after frame (causally, no lookahead): a foot
  point (the foot joint, the toes, the toe's End Site) touches when it is within ``height`` body
  heights of its ground level (its 5th-percentile height over the clip along the up axis) and
  its horizontal speed is below ``speed`` body heights per second; a contact starts after
  ``min_contact`` seconds of touching and ends when no point stays within twice those limits
  (hysteresis).
* **Pinning**: the foot joint is moved onto a target with analytic two-bone IK that keeps the
  styled knee's bending plane (a knee near straight bends the way the input's knees bend,
  never backwards) and approaches full stretch smoothly (soft IK); the foot's world rotation
  is the input's (flat on the ground, turned by the styled heading with ``target="styled"``),
  the toes bend as the input's.
  The target follows the input's foot over the contact, shifted sideways to where the styled
  foot touched down (``target="styled"``, the default: the style's stance is kept) or not
  shifted (``target="input"``: the input's footprints). The pin starts where the styled foot
  already is and blends out over ``blend`` seconds, so nothing pops; the pelvis is lowered only
  when a leg cannot reach.
* The output keeps its channels: only the legs' rotations and the pelvis position change.

Everything is causal, so files (block by block), clips in memory and the live stream (one
frame at a time, no added latency) give the same clean-up.

Examples
--------
>>> import motionstyle as ms
>>> walk = ms.demo_walk()
>>> cleanup = FootCleanup().fit(walk)
>>> [walk.skeleton.names[leg.foot] for leg in cleanup.legs_]
['LeftFoot', 'RightFoot']
>>> contacts = cleanup.contacts(walk)
>>> contacts.shape, bool(contacts.any())
((120, 2), True)
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SkeletonError
from .fk import Chain
from .groups import BodyGroups, main_chain
from .motion import ClipSource, Motion
from .options import check_settings
from .root import RootPath, along, body_height, posed_extents, up_axis
from .rotations import order_axes, quat_apply
from .skeleton import Skeleton

STANDING_SPEED = 0.05
"""Body heights per second below which a clip's root stays in place (a gesture, not a walk)."""


@dataclass(frozen=True)
class Leg:
    """One leg's joints (indices in the skeleton)."""

    thigh: int
    shin: int
    foot: int
    toes: tuple[int, ...]


def find_legs(skeleton: Skeleton) -> list[Leg]:
    """The legs of ``skeleton`` (left first), each a chain whose thigh and shin bones are the two
    consecutive bones of largest total length; legs without rotation channels are skipped."""
    groups = BodyGroups.from_skeleton(skeleton).groups
    legs = []
    for side in ("left-leg", "right-leg"):
        # the leg's first joint in file order is its top (BVH lists parents first)
        chain = main_chain(skeleton, groups[side][0]) if groups[side] else []
        if len(chain) < 3:
            continue
        lengths = np.linalg.norm(skeleton.offsets[chain[1:]], axis=1)
        k = int(np.argmax(lengths[:-1] + lengths[1:]))
        leg = Leg(chain[k], chain[k + 1], chain[k + 2], tuple(chain[k + 3:]))
        if all(skeleton.has_rotation(j) for j in (leg.thigh, leg.shin, leg.foot)):
            legs.append(leg)
    return legs


def _horizontal_speed(points: np.ndarray, before: np.ndarray, up: np.ndarray, frame_time: float) -> np.ndarray:
    """Horizontal speed of points (n, ...) frame to frame, ``before`` the frame preceding the block."""
    moved = points - np.concatenate([before, points[:-1]])
    moved -= along(moved, up)[..., None] * up
    return np.linalg.norm(moved, axis=-1) / frame_time


class FootCleanup:
    """Keep the input's planted feet planted in a styled clip (see the module docstring).

    Parameters
    ----------
    plant : {"root", "ik"}, default "root"
        How a foot the input plants is kept planted. ``"root"``: the styled leg rotations are
        kept and the root moves so that the planted foot's lowest point stays where it landed
        and on the floor (the stride, and with it the walking speed, become the styled legs';
        the path's direction and the heading stay the input's); IK takes only what a double
        support leaves beyond ``tolerance``. ``"ik"``: the root keeps the input's path and
        two-bone IK pins the legs (the input's stride: for a performance that must hit marks).
    target : {"styled", "input"}, default "styled"
        With ``plant="ik"``: where a pinned foot stays: where the styled foot touched down (the
        style's stance), or the input's own footprint.
    up : array-like of shape (3,), optional
        World up axis; found from the input when omitted.
    height : float, default 0.02
        Contact height above a foot point's ground level, in body heights.
    speed : float, default 0.15
        Contact horizontal speed, in body heights per second.
    blend_in, blend : float, default 0 and 0.2
        Seconds over which a pin blends in and out. With ``target="styled"`` the pin starts
        where the styled foot already is, so it needs no blend in (any blend lets the foot slide:
        measured at 120 frames/s, 8.3 cm/s against the input's 6.2 with 0.03 s); lifting off
        blends over 0.2 s (0.1 s swung the thigh back within three frames at 30 fps: 1.4x the
        jerkier source's jitter on the not-confident walk, 1.1x with 0.2 s). ``target="input"``
        needs a blend in (0.1 s) to avoid a jump.
    min_contact : float, default 0.05
        Seconds a foot must touch before a contact starts.
    max_drop : float, default 0.05
        How far the pelvis may be lowered for a leg that cannot reach its target, in body
        heights; beyond it the leg stretches towards the target.
    soft_reach : float, default 0.02
        The last share of a leg's length that the IK approaches smoothly (soft IK, up to 0.5):
        a leg stretched towards a far target straightens gradually instead of snapping
        straight, its ankle short of the target by at most 0.37 of this share (on the walks
        the knees' bend changes, 99th percentile of the second differences, 16.2 -> 13.7
        deg/frame², against 9.5 before the clean-up).
    settle : float, default 0.1
        Seconds over which a foot still above its pin's height at touch-down (the styled step
        lands later than the input's) settles onto it; its horizontal pin holds at once, so it
        does not slide. Pulled down at once, the leg was yanked straight for a frame: on the
        angry and old walks the knee's bend changed by up to 1.55x the jerkier source's
        (99th percentile of its second differences), 0.96x and 0.72x with 0.1 s.
    overlap : float, default 0.15
        With ``plant="root"``: seconds over which a newer contact takes the root over from the
        older one in double support (the root never jumps).
    coast : float, default 0.1
        With ``plant="root"``: time constant, seconds, of the root's extra velocity when no foot
        is planted (a flight phase: the root coasts, then moves as the input's).
    tolerance : float, default 0.0005
        With ``plant="root"``: how far (body heights) a planted foot may be from its anchor
        after the root moved before IK corrects the leg (double support, a standing clip whose
        styled legs do not span the two footprints); the correction blends in up to twice it,
        so a planted foot stays within 0.001 body heights. Larger values keep more of the
        styled legs in double support and let the feet slide that much.

    Attributes
    ----------
    legs_ : list of Leg
    up_ : ndarray of shape (3,)
    body_height_ : float
        The body's extent along ``up_``, file units: the rest pose's, or the clip's own (median
        over frames) where that is larger (a clip turned Z-up over a Y-up rest pose).
    knee_poles_ : ndarray of shape (n_legs, 3)
        The way each knee bends, a unit direction in its thigh's frame (found from the input's
        bent knees): the IK never bends a knee the other way.
    ground_ : ndarray of shape (n_legs, n_points)
        Each foot point's ground level (height along ``up_``).
    floor_ : bool
        Whether the input stands on a floor (its feet touch in at least 10% of the frames);
        only then are free feet lifted out of it.
    plant_ : {"root", "ik"}
        How the feet are planted: ``plant``, but ``"ik"`` for an input whose root stays in place
        (slower than :data:`STANDING_SPEED`: a wave, a bye), where a root following the styled
        legs only sways them and the IK keeps both footprints still.
    frame_time_ : float
    """

    def __init__(self, *, plant: str = "root", target: str = "styled", up: np.ndarray | list[float] | None = None,
                 height: float = 0.02, speed: float = 0.15, blend_in: float = 0.0, blend: float = 0.2,
                 min_contact: float = 0.05, max_drop: float = 0.05, soft_reach: float = 0.02,
                 settle: float = 0.1, overlap: float = 0.15, coast: float = 0.1, tolerance: float = 0.0005) -> None:
        self.plant = plant
        self.target = target
        self.up = up
        self.height = height
        self.speed = speed
        self.blend_in = blend_in
        self.blend = blend
        self.max_drop = max_drop
        self.min_contact = min_contact
        self.soft_reach = soft_reach
        self.settle = settle
        self.overlap = overlap
        self.coast = coast
        self.tolerance = tolerance

    def check_params(self) -> None:
        """Raise :class:`SettingsError` for a bad setting."""
        check_settings({name: getattr(self, name) for name in (
            "plant", "target", "height", "speed", "blend_in", "blend", "min_contact", "max_drop", "soft_reach",
            "settle", "overlap", "coast", "tolerance")})

    def fit(self, source: Motion | ClipSource) -> FootCleanup:
        """Find the legs, the up axis, the body height, each foot point's ground level and
        whether the clip stands on a floor (one pass over ``source``)."""
        self.check_params()
        skeleton = source.skeleton
        self.skeleton_, self.frame_time_ = skeleton, float(source.frame_time)
        self.legs_ = find_legs(skeleton)
        heights, speeds, poles = [], [], np.zeros((len(self.legs_), 3))
        up = None if self.up is None else np.asarray(self.up, dtype=np.float64) / np.linalg.norm(self.up)
        whole, last, extents = Chain.to(skeleton, range(skeleton.n_joints)), None, []
        root: RootPath | None = None
        for rows in source.chunks():
            if up is None:
                up = up_axis(Motion(skeleton, rows, source.frame_time))
            root = root or RootPath(skeleton, up)
            root.add(rows)
            _, world, position = whole.world(rows)
            extents.append(posed_extents(position, up))
            if self.legs_:
                points = self._foot_points(whole, world, position)
                poles += self._knee_sides(whole, world, position)
                heights.append(along(points, up))
                speeds.append(_horizontal_speed(points, points[:1] if last is None else last, up, self.frame_time_))
                last = points[-1:]
        self.up_ = np.array([0.0, 1.0, 0.0]) if up is None else up
        size = np.linalg.norm(poles, axis=1, keepdims=True)
        self.knee_poles_ = np.where(size > 0, poles / np.where(size > 0, size, 1.0), 0.0)
        self.body_height_ = body_height(skeleton, self.up_, np.concatenate(extents) if extents else None)
        duration = max(((root.n_frames if root else 0) - 1) * self.frame_time_, 1e-300)
        speed_of_root = (root.length if root else 0.0) / duration / max(self.body_height_, 1e-300)
        self.plant_ = "ik" if self.plant == "root" and speed_of_root < STANDING_SPEED else self.plant
        if heights:
            height, speed = np.concatenate(heights), np.concatenate(speeds)
            self.ground_ = np.percentile(height, 5.0, axis=0)
            touching = ((height - self.ground_ < self.height * self.body_height_)
                        & (speed < self.speed * self.body_height_)).any(axis=-1)
            self.floor_ = bool(touching.any(axis=-1).mean() >= 0.1)
        else:
            self.ground_, self.floor_ = np.zeros((len(self.legs_), 0)), False
        return self

    def _kinematics(self) -> Chain:
        joints = [j for leg in self.legs_ for j in (leg.thigh, leg.shin, leg.foot, *leg.toes)]
        return Chain.to(self.skeleton_, joints)

    def _points(self, kinematics: Chain, rows: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """The kinematics of ``rows`` and each leg's foot points' world positions (n, legs, points, 3)."""
        local, world, position = kinematics.world(rows)
        return (local, world, position), self._foot_points(kinematics, world, position)

    def _knee_sides(self, kinematics: Chain, world: np.ndarray, position: np.ndarray) -> np.ndarray:
        """Each leg's knee offset across the hip–ankle line, in the thigh's frame, summed over
        the frames (n_legs, 3): the way the knees bend, weighted by how much they bend."""
        sides = []
        for leg in self.legs_:
            hip, knee, ankle = (position[:, kinematics.slot[j]] for j in (leg.thigh, leg.shin, leg.foot))
            line = ankle - hip
            line /= np.maximum(np.linalg.norm(line, axis=1, keepdims=True), 1e-300)
            across = (knee - hip) - np.sum((knee - hip) * line, axis=1, keepdims=True) * line
            inverse = world[:, kinematics.slot[leg.thigh]] * np.array([-1.0, -1.0, -1.0, 1.0])
            sides.append(quat_apply(inverse, across).sum(axis=0))
        return np.array(sides).reshape(-1, 3)

    def _foot_points(self, kinematics: Chain, world: np.ndarray, position: np.ndarray) -> np.ndarray:
        """Each leg's foot, toes and toe End Site, (n, legs, points, 3), from world kinematics
        (the points of :meth:`_point_plan`, which the compiled clean-up reads)."""
        points, tips, is_tip = self._point_plan(kinematics)
        return position[:, points] + np.where(is_tip[..., None], quat_apply(world[:, points], tips), 0.0)

    def _on(self, skeleton: Skeleton) -> FootCleanup:
        """This fitted clean-up for clips of ``skeleton``: its own joints, perhaps with other
        channels (an output written with ``positions="root"``)."""
        if skeleton.channels == self.skeleton_.channels:
            return self
        if skeleton.names != self.skeleton_.names:
            raise SkeletonError("the clip to measure must have the clean-up's joints")
        moved = copy.copy(self)
        moved.skeleton_ = skeleton
        return moved

    def contacts(self, source: Motion | ClipSource) -> np.ndarray:
        """The ground contacts of ``source`` (the input's, or a clip of its joints), (n_frames,
        n_legs) booleans, as the clean-up detects them."""
        tracker = FootCleaner(self._on(source.skeleton), detect_only=True)
        return np.concatenate([tracker(rows, np.array(rows)) for rows in source.chunks()])

    def _point_plan(self, kinematics: Chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each leg's foot points as kinematics slots, End Site offsets and End Site flags,
        padded to one count with the last point."""
        per_leg = []
        for leg in self.legs_:
            found: list[tuple[int, np.ndarray | None]] = [(kinematics.slot[j], None) for j in (leg.foot, *leg.toes)]
            last = (leg.toes or (leg.foot,))[-1]
            if self.skeleton_.end_sites[last] is not None:
                found.append((kinematics.slot[last], self.skeleton_.end_sites[last]))
            per_leg.append(found)
        most = max([len(found) for found in per_leg] + [1])
        per_leg = [found + found[-1:] * (most - len(found)) for found in per_leg]
        points = np.array([[s for s, _ in found] for found in per_leg], dtype=np.int64).reshape(-1, most)
        tips = np.array([[np.zeros(3) if e is None else e for _, e in found] for found in per_leg],
                        dtype=np.float64).reshape(-1, most, 3)
        is_tip = np.array([[e is not None for _, e in found] for found in per_leg], dtype=np.bool_).reshape(-1, most)
        return points, tips, is_tip

    def measure(self, motion: Motion, contacts: np.ndarray) -> tuple[float, float]:
        """Foot sliding and floor penetration of ``motion`` (this clean-up's skeleton), in file
        units: the mean horizontal speed (per second) of each foot's lowest point over the
        frames where ``contacts`` (n_frames, n_legs) holds, and the deepest any foot point goes
        below its ground level. Contacts are the input's: where the feet should be planted."""
        if not self.legs_ or motion.n_frames < 2:
            return 0.0, 0.0
        points = self._points(self._on(motion.skeleton)._kinematics(), np.asarray(motion.channels))[1]
        heights = along(points, self.up_) - self.ground_
        speed = _horizontal_speed(points, points[:1], self.up_, motion.frame_time)[1:]  # (n - 1, legs, points)
        lowest = np.argmin(heights[1:], axis=-1)
        speed = np.take_along_axis(speed, lowest[..., None], axis=-1)[..., 0]
        held = contacts[1:]
        sliding = float(speed[held].mean()) if held.any() else 0.0
        return sliding, float(max(0.0, -heights.min()))

    def cleaner(self) -> FootCleaner:
        """A fresh :class:`FootCleaner` for one clip."""
        return FootCleaner(self)


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
                pole: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (Δhip, Δknee) that bring the ankle onto ``target``: Δhip turns the thigh
    about the hip, then Δknee the shin about the moved knee. The knee stays a hinge: the leg
    turns about its hip–ankle line onto the bending plane (a knee bent by less than 10° only in
    part), re-bends in it and swings onto the target by the shortest arc. The plane is the
    knee's own, a knee bent backwards mirrored to the front, tilted towards ``pole`` (the way
    the knee bends, a world direction) for a knee near straight whose reach the IK changes, so
    it never folds backwards; a target at the ankle leaves a knee bent in its pole's plane as
    it is. An unreachable target gets a straight leg pointing at it.
    Positions (n, 3); returns two (n, 4) quaternions (the clean-up's own solver, compiled)."""
    from .feet_kernels import two_bone  # compiled on first use

    return two_bone(hip, knee, ankle, target, pole)


class FootCleaner:
    """A fitted :class:`FootCleanup` applied to one clip's consecutive blocks (a single frame
    included), carrying the contact state from block to block; the work is compiled
    (:mod:`motionstyle.feet_kernels`), so every block size gives the same bits."""

    def __init__(self, cleanup: FootCleanup, *, detect_only: bool = False) -> None:
        from .feet_kernels import CleanupPlan, CleanupSettings, new_state

        self.cleanup = cleanup
        if not cleanup.legs_:
            return
        kin, skeleton, n_legs = cleanup._kinematics(), cleanup.skeleton_, len(cleanup.legs_)
        slot = kin.slot
        placed = [j for j in BodyGroups.from_skeleton(skeleton).groups["root"]
                  if skeleton.position_xyz(j).size]
        pelvis = placed[-1] if placed else None
        pelvis_columns = np.full(3, -1, dtype=np.int64)
        pelvis_parent = -1
        if pelvis is not None:
            pelvis_columns = np.asarray(skeleton.position_xyz(pelvis), dtype=np.int64)
            pelvis_parent = slot.get(int(skeleton.parents[pelvis]), -1)
        legs = np.array([[slot[leg.thigh], slot[leg.shin], slot[leg.foot], slot[int(skeleton.parents[leg.thigh])],
                          slot[int(skeleton.parents[leg.shin])], slot[int(skeleton.parents[leg.foot])]]
                         for leg in cleanup.legs_], dtype=np.int64).reshape(-1, 6)
        joints = [(leg.thigh, leg.shin, leg.foot) for leg in cleanup.legs_]
        leg_columns = np.array([[skeleton.rotation_index[j] for j in three] for three in joints],
                               dtype=np.int64).reshape(-1, 3, 3)
        leg_axes = order_axes(tuple(skeleton.rotation_order(j) for three in joints for j in three)).reshape(-1, 3, 3)
        bending = [[t for t in leg.toes if skeleton.has_rotation(t)] for leg in cleanup.legs_]
        width = max([len(b) for b in bending] + [1])
        toes = np.full((n_legs, width), -1, dtype=np.int64)
        toe_columns = np.zeros((n_legs, width, 3), dtype=np.int64)
        toe_axes = np.zeros((n_legs, width, 3), dtype=np.int64)
        for k, bent in enumerate(bending):
            for t, toe in enumerate(bent):
                toes[k, t], toe_columns[k, t] = slot[toe], skeleton.rotation_index[toe]
                toe_axes[k, t] = order_axes((skeleton.rotation_order(toe),))[0]
        points, tips, is_tip = cleanup._point_plan(kin)
        moved = np.array([_descends(skeleton, j, pelvis) for j in kin.path], dtype=np.bool_)
        plan = CleanupPlan(kin.rotation_columns, kin.axes, kin.translation_columns, kin.offsets, kin.parents,
                           legs, leg_columns, leg_axes, toes, toe_columns, toe_axes, points, tips, is_tip,
                           np.ascontiguousarray(cleanup.ground_, dtype=np.float64).reshape(n_legs, -1),
                           np.ascontiguousarray(cleanup.up_, dtype=np.float64), cleanup.knee_poles_,
                           pelvis_columns, pelvis_parent, moved)
        h, frame_time = cleanup.body_height_, cleanup.frame_time_

        def per_frame(seconds: float) -> float:
            return 1.0 if seconds <= 0 else min(1.0, frame_time / seconds)

        self._settings = CleanupSettings(
            height=cleanup.height * h, speed=cleanup.speed * h, frame_time=frame_time,
            rise=per_frame(cleanup.blend_in), fall=per_frame(cleanup.blend), settle=per_frame(cleanup.settle),
            max_drop=cleanup.max_drop * h, release=0.05 * h * frame_time,  # released at 5% of h per second
            styled_target=cleanup.target == "styled", floor=bool(cleanup.floor_), soft_floor=0.02 * h,
            detect_only=detect_only,
            soft_reach=float(cleanup.soft_reach), confirm=max(1, int(round(cleanup.min_contact / frame_time))),
            follow_root=cleanup.plant_ == "root" and pelvis is not None, overlap=per_frame(cleanup.overlap),
            coast=float(np.exp(-frame_time / cleanup.coast)) if cleanup.coast > 0 else 0.0,
            tolerance=cleanup.tolerance * h)
        self._plan = plan
        # the same plan on the columns it reads only (rows gathered once, column-major: the
        # kinematics read joint by joint, each column over the frames)
        self._columns = np.unique(np.concatenate([np.ravel(getattr(plan, k)) for k in _COLUMN_FIELDS]))
        self._columns = self._columns[self._columns >= 0]
        where = np.full(skeleton.n_channels, -1, dtype=np.int64)
        where[self._columns] = np.arange(self._columns.size)
        compact: dict[str, Any] = {k: np.where(getattr(plan, k) >= 0, where[getattr(plan, k)], -1)
                                   for k in _COLUMN_FIELDS}
        self._compact = plan._replace(**compact)
        self._state = new_state(n_legs, points.shape[1])

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Pin the feet of the styled block ``out`` during the input block ``rows``' contacts (in
        place); returns the input's contacts, (n_frames, n_legs) booleans."""
        from .feet_kernels import clean  # compiled on first use
        from .kernels import gather_columns

        if not self.cleanup.legs_:
            return np.zeros((rows.shape[0], 0), dtype=bool)
        if rows.shape[0] == 1:  # a live frame: no gathering
            return clean(rows, out, self._plan, self._settings, self._state)
        styled = np.asfortranarray(out[:, self._columns])
        read = gather_columns(rows, self._columns, np.empty(styled.shape, order="F"))
        contacts = clean(read, styled, self._compact, self._settings, self._state)
        out[:, self._columns] = styled
        return contacts


_COLUMN_FIELDS = ("rotation_columns", "translation_columns", "leg_columns", "toe_columns", "pelvis_columns")
"""The fields of a :class:`~motionstyle.feet_kernels.CleanupPlan` that hold channel columns (-1: none)."""


def _descends(skeleton: Skeleton, joint: int, ancestor: int | None) -> bool:
    """Whether ``joint`` is ``ancestor`` or below it."""
    while ancestor is not None and joint >= 0:
        if joint == ancestor:
            return True
        joint = int(skeleton.parents[joint])
    return False
