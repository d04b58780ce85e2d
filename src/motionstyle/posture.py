"""The world posture of a body, from forward kinematics, in figures that mean the same on any rig.

Joints are found by role (:class:`~motionstyle.roles.JointRoles`), so a body with three spine
joints and one with two, or with and without collars, compare bone for bone. All from world
positions, so a rig's rest pose, joint frames, rotation orders and units do not enter:

``directions``
    Unit world direction of each role segment (:data:`SEGMENTS`: pelvis→chest, chest→head,
    collar, upper arm, forearm, thigh, shin, foot, per side), whatever joints lie between.
``shoulder_twist``
    Angle (degrees) about the up axis from the hip line (right thigh to left thigh) to the
    shoulder line (right upper arm to left): the chest turned against the pelvis.
``trunk_lean``
    Angle (degrees) of the trunk (pelvis to the middle of the shoulders) from the up axis,
    forward positive; forward is the hip line turned about the up axis (left × up).
``knee_backwards``
    Per leg and frame, a knee bent more than :data:`KNEE_BENT_DEG` whose knee lies behind the
    line from hip to ankle.
``leg_crossing``
    How far the left ankle lies right of the right ankle along the hip line, in body heights
    (the median extent of the posed body along the up axis; 0 when the feet are not crossed).

:func:`posture_problems` compares two postures of the same motion (a reference on its own rig
and the same reference aligned onto another) and names what differs beyond a tolerance;
:func:`content_mismatch` notes an input and a reference that show different content (one
travels, the other stands).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .fk import forward_kinematics
from .motion import ClipSource, Motion
from .roles import SIDES, JointRoles
from .root import root_speed, up_axis

SEGMENTS: tuple[tuple[str, str, str], ...] = (
    ("spine", "pelvis", "chest"),
    ("neck", "chest", "head"),
    *((f"{side} {name}", f"{side}_{a}", f"{side}_{b}") for side in SIDES for name, a, b in (
        ("collar", "clavicle", "upper_arm"), ("upper arm", "upper_arm", "forearm"), ("forearm", "forearm", "hand"),
        ("thigh", "thigh", "shin"), ("shin", "shin", "foot"), ("foot", "foot", "toe"))),
)
"""Segment name, role it starts at, role it ends at."""
KNEE_BENT_DEG = 15.0
"""A knee bent less than this has no bending side to speak of."""
CROSSED = 0.02
"""Feet crossed by more than this fraction of the body height count as crossed legs."""
UNSURE_KNEE = 0.2
"""Sources whose knee bends backwards in more than this share of frames show no bending side
(generated or unusual clips): a styled knee is then not judged by it (:func:`broken_body`)."""
CROSSED_OVER = 0.1
"""Feet crossed by more than this fraction of the body height are legs crossed over, not a narrow
step (a proud walk's feet cross by up to 4%): what a styled body must not show unless its
sources do (:func:`broken_body`)."""


@dataclass(frozen=True, eq=False)
class Posture:
    """Posture figures of a clip, per frame (see the module docstring).

    Attributes
    ----------
    segments : tuple of str
        Names of the segments the body has (of :data:`SEGMENTS`).
    directions : ndarray of shape (n_frames, n_segments, 3)
    shoulder_twist, trunk_lean : ndarray of shape (n_frames,) or None
        Degrees; None without arms or legs to tell.
    knee_backwards : ndarray of shape (n_frames, 2) of bool, or None
    leg_crossing : ndarray of shape (n_frames,) or None
        Body heights.
    """

    segments: tuple[str, ...]
    directions: np.ndarray
    shoulder_twist: np.ndarray | None
    trunk_lean: np.ndarray | None
    knee_backwards: np.ndarray | None
    leg_crossing: np.ndarray | None

    def summary(self) -> dict[str, Any]:
        """Means over frames: ``shoulder_twist``, ``trunk_lean`` (degrees), ``knees_backwards``
        (fraction of leg-frames), ``crossed_legs`` (fraction of frames) and ``leg_crossing``
        (the largest, body heights); None where the body cannot tell."""
        def mean(x: np.ndarray | None) -> float | None:
            return None if x is None or not x.size else float(np.mean(x))

        return {
            "shoulder_twist": mean(self.shoulder_twist),
            "trunk_lean": mean(self.trunk_lean),
            "knees_backwards": mean(self.knee_backwards),
            "crossed_legs": mean(None if self.leg_crossing is None else self.leg_crossing > CROSSED),
            "leg_crossing": None if self.leg_crossing is None or not self.leg_crossing.size
            else float(self.leg_crossing.max()),
        }


def measure_posture(motion: Motion, up: np.ndarray | None = None, max_frames: int | None = None) -> Posture:
    """The :class:`Posture` of ``motion`` (every ``n_frames // max_frames``-th frame if given),
    ``up`` the world up axis (default :func:`~motionstyle.root.up_axis`).

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk()
    >>> figures = measure_posture(walk).summary()
    >>> figures["knees_backwards"], figures["crossed_legs"], abs(figures["shoulder_twist"]) < 10
    (0.0, 0.0, True)
    """
    up = up_axis(motion) if up is None else np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    step = max(1, -(-motion.n_frames // max_frames)) if max_frames else 1
    points = forward_kinematics(motion if step == 1 else motion.with_channels(motion.channels[::step])).positions
    joint_of = JointRoles.from_skeleton(motion.skeleton).joint_of
    index = {role: motion.skeleton.index(name) for role, name in joint_of.items()}

    def at(role: str) -> np.ndarray:
        return points[:, index[role]]

    found = [(name, a, b) for name, a, b in SEGMENTS if a in index and b in index]
    vectors = np.stack([at(b) - at(a) for _, a, b in found], axis=1) if found else np.zeros((len(points), 0, 3))
    directions = vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-300)
    twist = lean = knees = crossing = None
    if {"left_thigh", "right_thigh", "pelvis"} <= index.keys():
        hips = _horizontal(at("left_thigh") - at("right_thigh"), up)
        left = hips / np.maximum(np.linalg.norm(hips, axis=-1, keepdims=True), 1e-300)
        forward = np.cross(left, up)
        if {"left_upper_arm", "right_upper_arm"} <= index.keys():
            shoulders = _horizontal(at("left_upper_arm") - at("right_upper_arm"), up)
            twist = np.degrees(np.arctan2(np.cross(hips, shoulders) @ up, np.sum(hips * shoulders, axis=-1)))
            trunk = 0.5 * (at("left_upper_arm") + at("right_upper_arm")) - at("pelvis")
            lean = np.degrees(np.arctan2(np.sum(trunk * forward, axis=-1), trunk @ up))
        legs = [(f"{s}_thigh", f"{s}_shin", f"{s}_foot") for s in SIDES]
        if all(role in index for leg in legs for role in leg):
            knees = np.stack([_knee_backwards(at(t), at(k), at(f), forward) for t, k, f in legs], axis=1)
            height = max(float(np.median(np.ptp(points @ up, axis=1))), 1e-300)  # as posed: rest poses may lie flat
            crossing = np.maximum(0.0, -np.sum((at("left_foot") - at("right_foot")) * left, axis=-1)) / height
    return Posture(tuple(name for name, _, _ in found), directions, twist, lean, knees, crossing)


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - (v @ up)[..., None] * up


def _knee_backwards(thigh: np.ndarray, knee: np.ndarray, ankle: np.ndarray, forward: np.ndarray) -> np.ndarray:
    upper, lower = knee - thigh, ankle - knee
    cosine = np.sum(upper * lower, axis=-1) / np.maximum(
        np.linalg.norm(upper, axis=-1) * np.linalg.norm(lower, axis=-1), 1e-300)
    line = ankle - thigh
    along = np.sum(upper * line, axis=-1) / np.maximum(np.sum(line * line, axis=-1), 1e-300)
    out_of_line = upper - along[:, None] * line  # from the hip-ankle line to the knee
    return (cosine < np.cos(np.radians(KNEE_BENT_DEG))) & (np.sum(out_of_line * forward, axis=-1) < 0.0)


TOLERANCES = {"segment_deg": 20.0, "twist_deg": 15.0, "lean_deg": 10.0, "knees": 0.1, "crossed": 0.1}
"""How far an aligned reference may stray from the reference (:func:`posture_problems`): the
mean angle between a segment's directions, the mean difference of shoulder twist and trunk
lean (degrees), and the fraction of knees bent backwards and of crossed legs beyond the
reference's own."""


def posture_problems(aligned: Posture, reference: Posture, tolerances: dict[str, float] | None = None) -> list[str]:
    """What differs between two postures of one motion beyond ``tolerances`` (default
    :data:`TOLERANCES`), one phrase each (``"left thigh 32° off"``); empty if nothing does.
    Both must have as many frames.

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = measure_posture(ms.demo_walk())
    >>> posture_problems(walk, walk)
    []
    """
    limits = {**TOLERANCES, **(tolerances or {})}
    problems = []
    ours = {name: k for k, name in enumerate(aligned.segments)}
    for k, name in enumerate(reference.segments):
        if name in ours:
            cosine = np.sum(aligned.directions[:, ours[name]] * reference.directions[:, k], axis=-1)
            off = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))).mean())
            if off > limits["segment_deg"]:
                problems.append(f"{name} {off:.0f}° off")
    for label, a, b in (("shoulders turned against the hips", aligned.shoulder_twist, reference.shoulder_twist),
                        ("trunk lean", aligned.trunk_lean, reference.trunk_lean)):
        if a is not None and b is not None:
            gap = float(np.abs((a - b + 180.0) % 360.0 - 180.0).mean())
            if gap > limits["twist_deg" if "shoulders" in label else "lean_deg"]:
                problems.append(f"{label} {float(a.mean()):.0f}° instead of {float(b.mean()):.0f}°")
    if aligned.knee_backwards is not None and reference.knee_backwards is not None:
        for side, a, b in zip(SIDES, aligned.knee_backwards.T, reference.knee_backwards.T):
            if a.mean() > b.mean() + limits["knees"]:
                problems.append(f"{side} knee bent backwards in {a.mean():.0%} of frames (reference {b.mean():.0%})")
    if aligned.leg_crossing is not None and reference.leg_crossing is not None:
        a, b = aligned.leg_crossing > CROSSED, reference.leg_crossing > CROSSED
        if a.mean() > b.mean() + limits["crossed"]:
            problems.append(f"legs crossed in {a.mean():.0%} of frames (reference {b.mean():.0%}), "
                            f"by up to {aligned.leg_crossing.max():.0%} of the body height")
    return problems


def broken_body(styled: Posture, sources: list[Posture], tolerance: float = TOLERANCES["knees"]) -> list[str]:
    """What a styled body shows that none of its ``sources`` (the input, the reference) does, one
    phrase each: knees bent backwards or legs crossed in a share of frames more than
    ``tolerance`` above the larger of the sources' shares (knees only where the sources bend
    them one way: :data:`UNSURE_KNEE`). A style changes how a body moves; a
    knee that folds the wrong way or legs crossed over (beyond :data:`CROSSED_OVER`) are a broken
    body, not a style.

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = measure_posture(ms.demo_walk())
    >>> broken_body(walk, [walk])
    []
    """
    problems = []
    if styled.knee_backwards is not None:
        known = [p.knee_backwards for p in sources if p.knee_backwards is not None]
        for k, side in enumerate(SIDES):
            share, most = float(styled.knee_backwards[:, k].mean()), max((float(b[:, k].mean()) for b in known),
                                                                          default=0.0)
            if most <= UNSURE_KNEE and share > most + tolerance:  # sources whose knee has a bending side
                problems.append(f"the {side} knee bent backwards in {share:.0%} of frames (sources up to {most:.0%})")
    if styled.leg_crossing is not None:
        share = float((styled.leg_crossing > CROSSED_OVER).mean())
        most = max((float((p.leg_crossing > CROSSED_OVER).mean()) for p in sources if p.leg_crossing is not None),
                   default=0.0)
        if share > most + tolerance:
            problems.append(f"legs crossed in {share:.0%} of frames (sources up to {most:.0%}), by up to "
                            f"{styled.leg_crossing.max():.0%} of the body height")
    return problems


LOCOMOTION, STANDING = 0.3, 0.05
"""Root speeds (body heights per second) of a clip that travels and of one that stands: apart
enough that a clip between the two (a short walk, a stepping gesture) is neither (the shared
walks: 0.14–1.4, their byes: 0.01–0.12; see :func:`~motionstyle.root.root_speed`)."""


def different_content(clips: Sequence[ClipSource], labels: Sequence[str], up: Any) -> str:
    """How the clips differ when one travels (root speed ≥ LOCOMOTION) and another stands
    (≤ STANDING), ``"the X's root travels at ... body heights/s, the Y's at ..."``; "" if none
    does. A walking style on a standing gesture, or the reverse, makes no sense joint by joint."""
    axis = None if up is None else np.asarray(up, dtype=np.float64)
    speeds = [(speed, label) for clip, label in zip(clips, labels)
              if (speed := root_speed(clip.skeleton, clip.chunks(), clip.frame_time, axis)) is not None]
    if not speeds:
        return ""
    (fast, moving), (slow, still) = max(speeds), min(speeds)
    if fast >= LOCOMOTION and slow <= STANDING:
        return (f"{moving}'s root travels at {fast:.2f} body heights/s, {still}'s at {slow:.2f} (a locomotion "
                f"against a standing clip)")
    return ""


def content_mismatch(source: ClipSource, reference: ClipSource, up: Any) -> list[str]:
    """A note when the input and the reference show different content (:func:`different_content`)."""
    found = different_content((source, reference), ("the input", "the reference"), up)
    return [f"the input and the reference show different content: {found}; its style will not fit, joint by "
            "joint"] if found else []
