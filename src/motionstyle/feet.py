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
  styled knee's bending plane; the foot's world rotation is the input's (flat on the ground,
  turned by the styled heading with ``target="styled"``), the toes bend as the input's.
  The target follows the input's foot over the contact, shifted sideways to where the styled
  foot touched down (``target="styled"``, the default: the style's stance is kept) or not
  shifted (``target="input"``: the input's footprints). The pin blends in and out over
  ``blend`` seconds so nothing pops; the pelvis is lowered only when a leg cannot reach.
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

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .errors import SettingsError
from .fk import body_height, up_axis
from .groups import BodyGroups
from .motion import ClipSource, Motion
from .rotations import (
    cross,
    quat_apply,
    quat_between,
    quat_conjugate,
    quat_multiply,
    quat_to_rotvec_deg,
    rotvec_deg_to_quat,
    swing_twist,
)
from .skeleton import Skeleton

FEET_TARGETS = ("styled", "input")
"""Where a pinned foot stays: where the styled foot touched down, or the input's footprint."""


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
        chain = _chain(skeleton, groups[side])
        if len(chain) < 3:
            continue
        lengths = np.linalg.norm(skeleton.offsets[chain[1:]], axis=1)
        k = int(np.argmax(lengths[:-1] + lengths[1:]))
        leg = Leg(chain[k], chain[k + 1], chain[k + 2], tuple(chain[k + 3:]))
        if all(skeleton.has_rotation(j) for j in (leg.thigh, leg.shin, leg.foot)):
            legs.append(leg)
    return legs


def _chain(skeleton: Skeleton, joints: tuple[int, ...]) -> list[int]:
    """The longest parent-to-child path through ``joints`` (a leg's subtree)."""
    if not joints:
        return []
    inside = set(joints)
    top = next(j for j in joints if skeleton.parents[j] not in inside)
    path = [top]
    while True:
        kids = [c for c in skeleton.children[path[-1]] if c in inside]
        if not kids:
            return path
        path.append(max(kids, key=lambda c: len(skeleton.subtree(c))))


class _Kinematics:
    """World rotations and positions of the joints on the paths from the root to some joints,
    for a block of channel rows (vectorised over frames)."""

    def __init__(self, skeleton: Skeleton, joints: Iterable[int]) -> None:
        needed: set[int] = set()
        for j in joints:
            while j >= 0 and j not in needed:
                needed.add(j)
                j = int(skeleton.parents[j])
        self.skeleton = skeleton
        self.path = sorted(needed)  # BVH file order lists parents first
        self.slot = {j: k for k, j in enumerate(self.path)}
        none = np.full(3, -1, dtype=np.int64)
        self._rotation_columns = np.array([skeleton.rotation_index[j] if skeleton.has_rotation(j) else none
                                           for j in self.path], dtype=np.int64).reshape(-1, 3)
        self._axes = np.array([["XYZ".index(a) for a in (skeleton.rotation_order(j) or "XYZ")] for j in self.path],
                              dtype=np.int64).reshape(-1, 3)
        columns = [_translation_columns(skeleton, j) for j in self.path]
        self._translation_columns = np.array([none if c is None else c for c in columns], dtype=np.int64).reshape(-1, 3)
        self._offsets = np.ascontiguousarray(skeleton.offsets[self.path], dtype=np.float64).reshape(-1, 3)
        self._parents = np.array([self.slot.get(int(skeleton.parents[j]), -1) for j in self.path], dtype=np.int64)

    def world(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(local, world) quaternions (n, P, 4) and world positions (n, P, 3) of ``self.path``."""
        from .kernels import chain_world  # compiled on first use

        return chain_world(rows, self._rotation_columns, self._axes, self._translation_columns, self._offsets,
                           self._parents)


def _along(vectors: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Components of ``vectors`` (..., 3) along ``axis``, element by element (``@`` goes through
    BLAS, whose rounding depends on the block size: a live frame must give a whole clip's bits)."""
    return vectors[..., 0] * axis[0] + vectors[..., 1] * axis[1] + vectors[..., 2] * axis[2]


def _horizontal_speed(points: np.ndarray, before: np.ndarray, up: np.ndarray, frame_time: float) -> np.ndarray:
    """Horizontal speed of points (n, ...) frame to frame, ``before`` the frame preceding the block."""
    moved = points - np.concatenate([before, points[:-1]])
    moved -= _along(moved, up)[..., None] * up
    return np.linalg.norm(moved, axis=-1) / frame_time


def _translation_columns(skeleton: Skeleton, j: int) -> np.ndarray | None:
    """Columns of joint ``j``'s X, Y, Z position channels, or None if it has not all three."""
    axes = skeleton.position_axes(j)
    if len(axes) != 3:
        return None
    columns = skeleton.channel_starts[j] + np.array(
        [i for i, c in enumerate(skeleton.channels[j]) if c.lower().endswith("position")])
    return columns[np.argsort([ord(a) for a in axes])]


class FootCleanup:
    """Keep the input's planted feet planted in a styled clip (see the module docstring).

    Parameters
    ----------
    target : {"styled", "input"}, default "styled"
        Where a pinned foot stays: where the styled foot touched down (the style's stance,
        chosen by ``benchmarks/quality.py``), or the input's own footprint.
    up : array-like of shape (3,), optional
        World up axis; found from the input when omitted.
    height : float, default 0.02
        Contact height above a foot point's ground level, in body heights.
    speed : float, default 0.15
        Contact horizontal speed, in body heights per second.
    blend_in, blend : float, default 0.03 and 0.1
        Seconds over which a pin blends in and out. The styled foot touches down near its
        target, so blending in fast keeps it from sliding; lifting off blends slower.
    min_contact : float, default 0.05
        Seconds a foot must touch before a contact starts.
    max_drop : float, default 0.05
        How far the pelvis may be lowered for a leg that cannot reach its target, in body
        heights; beyond it the leg stretches straight towards the target.

    Attributes
    ----------
    legs_ : list of Leg
    up_ : ndarray of shape (3,)
    body_height_ : float
        The rest pose's extent along ``up_``, file units.
    ground_ : ndarray of shape (n_legs, n_points)
        Each foot point's ground level (height along ``up_``).
    floor_ : bool
        Whether the input stands on a floor (its feet touch in at least 10% of the frames);
        only then are free feet lifted out of it.
    frame_time_ : float
    """

    def __init__(self, *, target: str = "styled", up: np.ndarray | list[float] | None = None,
                 height: float = 0.02, speed: float = 0.15, blend_in: float = 0.03, blend: float = 0.1,
                 min_contact: float = 0.05, max_drop: float = 0.05) -> None:
        self.target = target
        self.up = up
        self.height = height
        self.speed = speed
        self.blend_in = blend_in
        self.blend = blend
        self.max_drop = max_drop
        self.min_contact = min_contact

    def check_params(self) -> None:
        """Raise :class:`SettingsError` for a bad setting."""
        if self.target not in FEET_TARGETS:
            raise SettingsError(f"unknown foot target {self.target!r}; choose from {', '.join(FEET_TARGETS)}")
        for name in ("height", "speed", "blend_in", "blend", "min_contact", "max_drop"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise SettingsError(f"{name} must be a non-negative number, got {value!r}")

    def fit(self, source: Motion | ClipSource) -> FootCleanup:
        """Find the legs, the up axis, the body height, each foot point's ground level and
        whether the clip stands on a floor (one pass over ``source``)."""
        self.check_params()
        skeleton = source.skeleton
        self.skeleton_, self.frame_time_ = skeleton, float(source.frame_time)
        self.legs_ = find_legs(skeleton)
        heights, speeds = [], []
        up = None if self.up is None else np.asarray(self.up, dtype=np.float64) / np.linalg.norm(self.up)
        kinematics, last = self._kinematics(), None
        for rows in source.chunks():
            if up is None:
                up = up_axis(Motion(skeleton, rows, source.frame_time))
            if self.legs_:
                points = self._points(kinematics, rows)[1]
                heights.append(_along(points, up))
                speeds.append(_horizontal_speed(points, points[:1] if last is None else last, up, self.frame_time_))
                last = points[-1:]
        self.up_ = np.array([0.0, 1.0, 0.0]) if up is None else up
        self.body_height_ = body_height(skeleton, self.up_)
        if heights:
            height, speed = np.concatenate(heights), np.concatenate(speeds)
            self.ground_ = np.percentile(height, 5.0, axis=0)
            touching = ((height - self.ground_ < self.height * self.body_height_)
                        & (speed < self.speed * self.body_height_)).any(axis=-1)
            self.floor_ = bool(touching.any(axis=-1).mean() >= 0.1)
        else:
            self.ground_, self.floor_ = np.zeros((len(self.legs_), 0)), False
        return self

    def _kinematics(self) -> _Kinematics:
        joints = [j for leg in self.legs_ for j in (leg.thigh, leg.shin, leg.foot, *leg.toes)]
        return _Kinematics(self.skeleton_, joints)

    def _points(self, kinematics: _Kinematics, rows: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """The kinematics of ``rows`` and each leg's foot points' world positions (n, legs, points, 3)."""
        local, world, position = kinematics.world(rows)
        return (local, world, position), self._foot_points(kinematics, world, position)

    def _foot_points(self, kinematics: _Kinematics, world: np.ndarray, position: np.ndarray) -> np.ndarray:
        """Each leg's foot, toes and toe End Site, (n, legs, points, 3), from world kinematics."""
        per_leg = []
        for leg in self.legs_:
            slot = kinematics.slot[(leg.toes or (leg.foot,))[-1]]
            end = self.skeleton_.end_sites[kinematics.path[slot]]
            found = [position[:, kinematics.slot[j]] for j in (leg.foot, *leg.toes)]
            if end is not None:
                found.append(position[:, slot] + quat_apply(world[:, slot], end))
            per_leg.append(found)
        most = max(len(found) for found in per_leg)  # legs padded to the same count with their last point
        return np.stack([np.stack(found + found[-1:] * (most - len(found)), axis=1) for found in per_leg], axis=1)

    def contacts(self, source: Motion | ClipSource) -> np.ndarray:
        """The input's ground contacts, (n_frames, n_legs) booleans, as the clean-up detects them."""
        tracker = FootCleaner(self)
        return np.concatenate([tracker.detect(rows)[0] for rows in source.chunks()])

    def measure(self, motion: Motion, contacts: np.ndarray) -> tuple[float, float]:
        """Foot sliding and floor penetration of ``motion`` (this clean-up's skeleton), in file
        units: the mean horizontal speed (per second) of each foot's lowest point over the
        frames where ``contacts`` (n_frames, n_legs) holds, and the deepest any foot point goes
        below its ground level. Contacts are the input's: where the feet should be planted."""
        if not self.legs_ or motion.n_frames < 2:
            return 0.0, 0.0
        points = self._points(self._kinematics(), np.asarray(motion.channels))[1]
        heights = _along(points, self.up_) - self.ground_
        speed = _horizontal_speed(points, points[:1], self.up_, motion.frame_time)[1:]  # (n - 1, legs, points)
        lowest = np.argmin(heights[1:], axis=-1)
        speed = np.take_along_axis(speed, lowest[..., None], axis=-1)[..., 0]
        held = contacts[1:]
        sliding = float(speed[held].mean()) if held.any() else 0.0
        return sliding, float(max(0.0, -heights.min()))

    def cleaner(self) -> FootCleaner:
        """A fresh :class:`FootCleaner` for one clip."""
        return FootCleaner(self)


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray,
                target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (Δhip, Δknee) that bring the ankle onto ``target``: Δhip turns the thigh
    about the hip, then Δknee the shin about the moved knee, keeping the plane through hip, knee
    and target (the knee points where it pointed). An unreachable target gets a straight leg
    pointing at it. Positions (..., 3); returns two (..., 4) quaternions."""
    thigh, shin = np.linalg.norm(knee - hip, axis=-1), np.linalg.norm(ankle - knee, axis=-1)
    reach = target - hip
    distance = np.linalg.norm(reach, axis=-1)
    d = np.clip(distance, np.abs(thigh - shin) + 1e-9 * (thigh + shin), (thigh + shin) * (1.0 - 1e-12))
    u = reach / np.maximum(distance, 1e-12)[..., None]
    normal = cross(knee - hip, reach)
    fallback = cross(knee - hip, ankle - hip)
    normal = np.where((np.linalg.norm(normal, axis=-1) > 1e-9 * thigh * distance)[..., None], normal, fallback)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1), 1e-300)[..., None]
    cos_a = np.clip((thigh**2 + d**2 - shin**2) / (2.0 * thigh * d), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    new_knee = hip + thigh[..., None] * (cos_a[..., None] * u + sin_a[..., None] * cross(u, normal))
    turn_hip = quat_between(knee - hip, new_knee - hip)
    moved_ankle = new_knee + quat_apply(turn_hip, ankle - knee)
    turn_knee = quat_between(moved_ankle - new_knee, target - new_knee)
    return turn_hip, turn_knee


def _slerp_frames(start: np.ndarray, end: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """``start · exp(t · log(start⁻¹ · end))`` with a fraction per frame: (n, ..., 4), t (n,)."""
    delta = quat_to_rotvec_deg(quat_multiply(quat_conjugate(start), end))
    shape = (-1,) + (1,) * (delta.ndim - 1)
    return quat_multiply(start, rotvec_deg_to_quat(delta * fraction.reshape(shape)))


class FootCleaner:
    """A fitted :class:`FootCleanup` applied to one clip's consecutive blocks (a single frame
    included), carrying the contact state from block to block."""

    def __init__(self, cleanup: FootCleanup) -> None:
        self.cleanup = cleanup
        self.kinematics = cleanup._kinematics()
        n_legs = len(cleanup.legs_)
        self._state = np.zeros((n_legs, 4))
        self._state[:, 3] = 1.0  # fresh: a foot on the ground at the first frame is pinned at once
        self._last: np.ndarray | None = None  # the previous frame's foot points
        self._shift = np.zeros((n_legs, 3))  # the latest contact's horizontal target shift
        self._heading = np.tile([0.0, 0.0, 0.0, 1.0], (n_legs, 1))  # and the foot's heading change
        self._previous: list[tuple[np.ndarray, np.ndarray]] | None = None  # the last frame's offsets
        self._drop = 0.0
        skeleton = cleanup.skeleton_
        placed = [j for j in BodyGroups.from_skeleton(skeleton).groups["root"]
                  if _translation_columns(skeleton, j) is not None]
        self._pelvis = placed[-1] if placed else None
        self._confirm = max(1, int(round(cleanup.min_contact / cleanup.frame_time_)))
        self._rise, self._fall = (1.0 if seconds <= 0 else min(1.0, cleanup.frame_time_ / seconds)
                                  for seconds in (cleanup.blend_in, cleanup.blend))

    def detect(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """Contacts of the input block ``rows``: (in contact, weight, onset) as
        :func:`motionstyle.kernels.track_contacts` gives them, and the block's kinematics."""
        from .kernels import track_contacts  # compiled on first use

        c = self.cleanup
        kin, points = c._points(self.kinematics, rows)
        heights = _along(points, c.up_) - c.ground_
        speed = _horizontal_speed(points, points[:1] if self._last is None else self._last, c.up_, c.frame_time_)
        self._last = points[-1:]
        h, v = c.height * c.body_height_, c.speed * c.body_height_
        enter = np.any((heights < h) & (speed < v), axis=-1)
        stay = np.any((heights < 2.0 * h) & (speed < 2.0 * v), axis=-1)
        active, weight, onset = track_contacts(enter, stay, self._confirm, self._rise, self._fall, self._state)
        return active, weight, onset, kin

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> None:
        """Pin the feet of the styled block ``out`` during the input block ``rows``' contacts (in place)."""
        c = self.cleanup
        if not c.legs_:
            return
        _, weight, onset, (in_local, in_world, in_pos) = self.detect(rows)
        kin = self.kinematics
        out_local, out_world, out_pos = kin.world(out)
        shifts, turns = self._offsets(out_pos, out_world, in_pos, in_world)
        weight = weight * weight * (3.0 - 2.0 * weight)  # smoothstep: no kink where a blend starts
        targets, headings = [], []
        for k, leg in enumerate(c.legs_):
            started = onset[:, k] >= 0
            at = np.maximum(onset[:, k], 0)
            shift = np.where(started[:, None], shifts[k][at], self._shift[k])
            heading = np.where(started[:, None], turns[k][at], self._heading[k])
            self._shift[k], self._heading[k] = shift[-1], heading[-1]
            targets.append(in_pos[:, kin.slot[leg.foot]] + shift)
            headings.append(quat_multiply(heading, in_world[:, kin.slot[leg.foot]]))
        drop = self._lower_pelvis(out_pos, targets, weight)
        lowered = out_pos - drop[:, None, None] * c.up_
        heights = _along(c._foot_points(kin, out_world, lowered), c.up_) - c.ground_
        # (n, legs): how far a free foot went under the floor, if the input stands on one
        depth = np.maximum(-heights.min(axis=-1), 0.0) if c.floor_ else np.zeros_like(weight)
        for k, leg in enumerate(c.legs_):
            frames = np.flatnonzero((weight[:, k] > 0) | (depth[:, k] > 0))
            if frames.size:
                self._pin(leg, frames, weight[frames, k], depth[frames, k], targets[k][frames], headings[k][frames],
                          (out_local[frames], out_world[frames], lowered[frames]), in_local[frames], out)
        if self._pelvis is not None and np.any(drop > 0):
            self._write_drop(drop, out_world, out)

    def _offsets(self, out_pos: np.ndarray, out_world: np.ndarray, in_pos: np.ndarray,
                 in_world: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per leg and frame, the horizontal shift and heading turn from the input's foot to the
        styled foot *one frame earlier*: a contact starting at frame t pins the foot where the
        styled foot was at t - 1, moved as the input's moved, so touching down adds no slide.
        With ``target="input"`` both are zero: the foot goes onto the input's footprint."""
        c, n = self.cleanup, out_pos.shape[0]
        shifts, turns = [], []
        for k, leg in enumerate(c.legs_):
            if c.target == "input":
                shifts.append(np.zeros((n, 3)))
                turns.append(np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
                continue
            foot = self.kinematics.slot[leg.foot]
            shift = out_pos[:, foot] - in_pos[:, foot]
            shift -= _along(shift, c.up_)[:, None] * c.up_
            turn = swing_twist(quat_multiply(out_world[:, foot], quat_conjugate(in_world[:, foot])), c.up_)[0]
            if self._previous is None:  # a clip's first frame has no earlier frame: its own
                self._previous = [(shift[0], turn[0]) for _ in c.legs_]
            earlier_shift, earlier_turn = self._previous[k]
            shifts.append(np.concatenate([earlier_shift[None], shift[:-1]]))
            turns.append(np.concatenate([earlier_turn[None], turn[:-1]]))
            self._previous[k] = (shift[-1], turn[-1])
        return shifts, turns

    def _lower_pelvis(self, out_pos: np.ndarray, targets: list[np.ndarray], weight: np.ndarray) -> np.ndarray:
        """How far to lower the pelvis each frame so that every pinned leg reaches its target:
        at once when needed, released gradually (causal)."""
        from .kernels import hold_down  # compiled on first use

        c, kin = self.cleanup, self.kinematics
        need = np.zeros(out_pos.shape[0])
        if self._pelvis is None:
            return need
        for k, leg in enumerate(c.legs_):
            hip, knee, ankle = (out_pos[:, kin.slot[j]] for j in (leg.thigh, leg.shin, leg.foot))
            reach = 0.999 * (np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1))
            gap = targets[k] - hip
            along = _along(gap, c.up_)
            across = np.linalg.norm(gap - along[:, None] * c.up_, axis=-1)
            lower = -np.sqrt(np.maximum(reach**2 - across**2, 0.0)) - along
            need = np.maximum(need, weight[:, k] * np.clip(lower, 0.0, c.max_drop * c.body_height_))
        release = 0.05 * c.body_height_ * c.frame_time_  # 5% of the body height per second
        drop = hold_down(need, self._drop, release)
        self._drop = float(drop[-1])
        return drop

    def _pin(self, leg: Leg, frames: np.ndarray, weight: np.ndarray, depth: np.ndarray, target: np.ndarray,
             heading: np.ndarray, styled: tuple[np.ndarray, np.ndarray, np.ndarray], in_local: np.ndarray,
             out: np.ndarray) -> None:
        """Two-bone IK of one leg on the given frames into ``out``: the foot goes from where the
        styled foot is (lifted by ``depth`` out of the floor) to its pinned ``target`` and
        ``heading`` as ``weight`` goes from 0 to 1; the toes bend from the styled to the input's."""
        from .kernels import euler_near, order_axes  # compiled on first use

        kin, skeleton, up = self.kinematics, self.cleanup.skeleton_, self.cleanup.up_
        local, world, position = styled  # positions with the pelvis already lowered
        slot = kin.slot
        hip, knee, ankle = (position[:, slot[j]] for j in (leg.thigh, leg.shin, leg.foot))
        free = ankle + depth[:, None] * up
        goal = free + weight[:, None] * (target - free)
        turn_hip, turn_knee = two_bone_ik(hip, knee, ankle, goal)
        parent = {j: slot[int(skeleton.parents[j])] for j in (leg.thigh, leg.shin, leg.foot)}
        both = quat_multiply(turn_knee, turn_hip)
        facing = _slerp_frames(world[:, slot[leg.foot]], heading, weight)
        new_local = {
            leg.thigh: quat_multiply(quat_conjugate(world[:, parent[leg.thigh]]),
                                     quat_multiply(turn_hip, world[:, slot[leg.thigh]])),
            leg.shin: quat_multiply(quat_conjugate(quat_multiply(turn_hip, world[:, parent[leg.shin]])),
                                    quat_multiply(both, world[:, slot[leg.shin]])),
            leg.foot: quat_multiply(quat_conjugate(quat_multiply(both, world[:, parent[leg.foot]])), facing),
        }
        toes = [toe for toe in leg.toes if skeleton.has_rotation(toe)]
        if toes:
            bent = _slerp_frames(local[:, [slot[t] for t in toes]], in_local[:, [slot[t] for t in toes]], weight)
            new_local.update({toe: bent[:, k] for k, toe in enumerate(toes)})
        joints = list(new_local)
        columns = np.array([skeleton.rotation_index[j] for j in joints]).reshape(-1, 3)
        near = out[frames[:, None, None], columns[None]]
        axes = order_axes(tuple(skeleton.rotation_order(j) for j in joints))
        out[frames[:, None, None], columns[None]] = euler_near(np.stack([new_local[j] for j in joints], axis=1),
                                                                axes, near)

    def _write_drop(self, drop: np.ndarray, world: np.ndarray, out: np.ndarray) -> None:
        """Lower the pelvis' position channels by ``drop`` along the up axis."""
        skeleton, pelvis = self.cleanup.skeleton_, self._pelvis
        assert pelvis is not None
        columns = _translation_columns(skeleton, pelvis)
        parent = int(skeleton.parents[pelvis])
        up = self.cleanup.up_
        local_up = np.tile(up, (out.shape[0], 1)) if parent < 0 else quat_apply(
            quat_conjugate(world[:, self.kinematics.slot[parent]]), up)
        out[:, columns] -= drop[:, None] * local_up
