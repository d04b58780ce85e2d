"""Measure a transfer: style reached, content kept, feet planted, motion smooth.

All angles in degrees. Per joint (the joints with rotations present in all three clips that
move in at least one of them):

``style_distance``
    2-Wasserstein distance between the output's and the reference's per-joint Gaussians of
    rotation vectors about the reference's mean rotation (order- and gimbal-lock-free); the
    root chain's rotations without their heading (the turn about the up axis is the path, not
    the style).
``style_distance_before``
    The same for the input: how far the style had to go.
``content_change``
    Mean geodesic angle between output and input rotations, frame by frame.
``jitter_ratio``
    Mean angular acceleration of the output over the input's (1 = as smooth as the input).
``jitter_vs_sources``
    The output's mean angular acceleration over the larger of the input's and the reference's:
    above 1, the joint is jerkier than both clips it comes from (the summary names the worst).
    Both ratios take a joint's sources as at least :data:`STILL_SHARE` of the input's median
    joint acceleration: a joint both hold still has no jitter of its own to compare with.

And overall, from forward kinematics, with the ground contacts the foot clean-up detects on the
input (:class:`motionstyle.feet.FootCleanup`; where the feet should be planted):
``foot_sliding`` (mean horizontal speed, file units per second, of each foot's lowest point
during the input's contacts) and ``floor_penetration`` (deepest a foot point goes below the
input's ground level, file units), for the output and the input (``*_before``); None where
they cannot be measured (no legs found; no contact for the sliding). ``path_length`` (of the
output) and ``path_length_before`` (of the input): the root's horizontal path, file units;
``end_shift``: how far the output ends from where the input ends, relative to their starts
(the root-following foot clean-up changes both: the styled stride sets the speed).

And the posture (:mod:`motionstyle.posture`, the figures the transfer's self-check compares) of
the output, the input and the reference, each on its own rig: ``shoulder_twist`` and
``trunk_lean`` (degrees), ``knees_backwards`` (share of leg-frames), ``crossed_legs`` (share
of frames) and ``leg_crossing`` (deepest, body heights).

The tempo of input, reference and output (:func:`motionstyle.timing.gait`): ``cadence`` (cycle
frequency, Hz), ``root_speed`` (file units per second) and ``stance`` (share of a stride a foot
is planted), None where not measurable. An output of another length than the input (retimed,
``timing=``) is compared time-normalised: resampled to the input's frame count for the content
change, and for the feet the input's contacts stretched to its length where its own feet are
planted too (stretched alone, they fell a frame or two off the output's at each end, and a
phase warp moves them within the stride: a retimed walk with planted feet measured up to
6.7 cm/s of sliding); its jitter is its own (per second²).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import SkeletonError
from .feet import FootCleanup
from .groups import BodyGroups
from .motion import Motion
from .posture import measure_posture
from .rig import RigRest, align_reference, same_rig
from .roles import match_joints
from .root import root_path, up_axis
from .rotations import euler_to_quat, log_map_deg, mean_rotation, swing_twist
from .spaces import quote
from .stats import Gaussians, gaussian_w2
from .timing import gait, nearest_frames, time_normalised

STILL_SHARE = 0.01
"""A joint accelerating less than this share of the input's median joint is still: the jitter
ratios take it as accelerating that much (a constant joint's round-off gave ratios of 1e13)."""
POSTURE_FRAMES = 600
"""The posture is measured on at most this many frames of each clip (evenly spaced)."""


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Per-joint and overall measures of one transfer (see the module docstring)."""

    joints: tuple[str, ...]
    style_distance: np.ndarray
    style_distance_before: np.ndarray
    content_change: np.ndarray
    jitter_ratio: np.ndarray
    jitter_vs_sources: np.ndarray
    foot_sliding: float | None
    foot_sliding_before: float | None
    floor_penetration: float | None
    floor_penetration_before: float | None
    path_length: float | None = None
    path_length_before: float | None = None
    end_shift: float | None = None
    posture: dict[str, float | None] = field(default_factory=dict)
    posture_before: dict[str, float | None] = field(default_factory=dict)
    posture_reference: dict[str, float | None] = field(default_factory=dict)
    tempo: dict[str, dict[str, float | None]] | None = None
    """``{"input": ..., "reference": ..., "output": ...}``, each ``{"cadence", "root_speed", "stance"}``."""

    def summary(self) -> dict[str, Any]:
        """Overall figures: means over joints, foot sliding of output and input.

        When no joint moves in any of the three clips there is nothing to compare: the
        distances are 0, the jitter ratio 1 and the worst joint ``None``.
        """
        if not self.joints:
            worst_value, worst_joint = None, None
            distance = distance_before = change = 0.0
            jitter = 1.0
        else:
            worst = int(np.argmax(self.jitter_vs_sources))
            worst_value, worst_joint = float(self.jitter_vs_sources[worst]), self.joints[worst]
            distance = float(self.style_distance.mean())
            distance_before = float(self.style_distance_before.mean())
            change = float(self.content_change.mean())
            jitter = float(np.exp(np.log(np.maximum(self.jitter_ratio, 1e-12)).mean()))
        return {
            "style_distance": distance,
            "style_distance_before": distance_before,
            "content_change": change,
            "jitter_ratio": jitter,
            "worst_jitter_vs_sources": worst_value,
            "worst_jitter_joint": worst_joint,
            "foot_sliding": self.foot_sliding,
            "foot_sliding_before": self.foot_sliding_before,
            "floor_penetration": self.floor_penetration,
            "floor_penetration_before": self.floor_penetration_before,
            "path_length": self.path_length,
            "path_length_before": self.path_length_before,
            "end_shift": self.end_shift,
            "posture": dict(self.posture),
            "posture_before": dict(self.posture_before),
            "posture_reference": dict(self.posture_reference),
        } | self._tempo_summary()

    def _tempo_summary(self) -> dict[str, float | None]:
        """``cadence``, ``root_speed``, ``stance`` of the output, ``*_before`` of the input and
        ``*_reference`` of the reference."""
        if self.tempo is None:
            return {}
        return {f"{measure}{suffix}": self.tempo[clip][measure] for clip, suffix in
                (("output", ""), ("input", "_before"), ("reference", "_reference"))
                for measure in ("cadence", "root_speed", "stance")}

    def to_dict(self) -> dict:
        """JSON-ready dict: ``summary`` and ``joints`` (one dict per joint)."""
        return {
            "summary": self.summary(),
            "joints": [
                {"joint": n, "style_distance": float(a), "style_distance_before": float(b),
                 "content_change": float(c), "jitter_ratio": float(d), "jitter_vs_sources": float(e)}
                for n, a, b, c, d, e in zip(self.joints, self.style_distance, self.style_distance_before,
                                            self.content_change, self.jitter_ratio, self.jitter_vs_sources)
            ],
        }


def evaluate(input_motion: Motion, reference: Motion, output: Motion) -> Evaluation:
    """Evaluate ``output`` (a restyled ``input_motion``) against the style ``reference``.

    A reference of another rig is compared as the transfer sees it: matched and aligned onto
    the input's rig (:func:`motionstyle.rig.align_reference`); its posture is its own rig's.

    The arguments come in the order used everywhere (library and CLI): input, reference, output.

    Raises
    ------
    SkeletonError
        If input and output differ in skeleton, or no joint is shared with the reference.
        (An output of another length is compared time-normalised, see the module docstring.)

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> styled = ms.StyleTransfer().fit(neutral, proud).transform(neutral)
    >>> scores = evaluate(neutral, proud, styled)  # input, reference, output
    >>> len(scores.joints), scores.joints[:3]
    (21, ('Hips', 'Spine', 'Chest'))
    >>> summary = scores.summary()
    >>> before, after = summary["style_distance_before"], summary["style_distance"]
    >>> round(before), bool(after < 0.25 * before)
    (6, True)
    """
    skel = input_motion.skeleton
    if output.skeleton.names != skel.names:
        lacks = [n for n in skel.names if n not in output.skeleton]
        others = [n for n in output.skeleton.names if n not in skel]
        detail = "; ".join(part for part in (lacks and f"it lacks {quote(lacks)}",
                                             others and f"it has others {quote(others)}") if part)
        raise SkeletonError(f"the output must have the input's skeleton: {detail or 'its joints are in another order'}")
    if output.n_frames < 2 <= input_motion.n_frames:
        raise SkeletonError(f"the output has {output.n_frames} frame(s); a restyled clip has at least two")
    own_reference = reference  # its posture is measured on its own rig
    reference = _on_rig_of(input_motion, reference)
    ref_skel = reference.skeleton
    tempo = {name: _tempo(clip) for name, clip in (("input", input_motion), ("reference", own_reference),
                                                     ("output", output))}
    timed, output = output, time_normalised(output, input_motion.n_frames)  # phase for phase
    names = [n for j, n in enumerate(skel.names) if skel.has_rotation(j)
             and n in ref_skel and ref_skel.has_rotation(ref_skel.index(n))]
    if not names:
        raise SkeletonError("the reference shares no joint with the input")
    q_in, q_out, q_ref = (_heading_free(m, _quats(m, names), names) for m in (input_motion, output, reference))
    moving = [k for k in range(len(names))
              if max(_spread(q[:, k]) for q in (q_in, q_out, q_ref)) > 1e-6]
    names = [names[k] for k in moving]
    q_in, q_out, q_ref = q_in[:, moving], q_out[:, moving], q_ref[:, moving]
    # the output as it plays, for its own measures
    q_timed = q_out if timed is output else _heading_free(timed, _quats(timed, names), names)
    anchor = mean_rotation(q_ref)
    ref_stats, out_stats, in_stats = (
        Gaussians.from_samples(log_map_deg(anchor, q), tuple(names)) for q in (q_ref, q_timed, q_in))
    style = gaussian_w2(out_stats.mean, out_stats.cov, ref_stats.mean, ref_stats.cov)
    before = gaussian_w2(in_stats.mean, in_stats.cov, ref_stats.mean, ref_stats.cov)
    change = _angle_between(q_in, q_out).mean(axis=0)
    # per second², so that clips at other frame rates compare
    acceleration_in = _angular_acceleration(q_in) / input_motion.frame_time**2
    acceleration_out = _angular_acceleration(q_timed) / timed.frame_time**2
    acceleration_ref = _angular_acceleration(q_ref) / reference.frame_time**2
    # a joint both sources hold still (CMU's LHipJoint) is measured against a still joint's share of
    # the body's typical acceleration, not against round-off
    still = max(STILL_SHARE * float(np.median(acceleration_in)), 1e-12) if acceleration_in.size else 1e-12
    jitter = acceleration_out / np.maximum(acceleration_in, still)
    sources = acceleration_out / np.maximum(np.maximum(acceleration_in, acceleration_ref), still)
    feet = FootCleanup(up=up_axis(input_motion)).fit(input_motion)
    contacts = feet.contacts(input_motion)
    stretched = contacts[nearest_frames(input_motion.n_frames, timed.n_frames)]
    if timed.n_frames != input_motion.n_frames:
        # retimed: the input's contacts, stretched, fall a frame or two off the output's own at each end
        # (and a phase warp moves them within the stride); a foot counts where both have it planted
        stretched &= feet.contacts(timed)
    measured: list[float | None] = [*feet.measure(timed, stretched), *feet.measure(input_motion, contacts)]
    if not feet.legs_:
        measured = [None] * 4
    elif not contacts.any():
        measured[0] = measured[2] = None
    sliding, penetration, sliding_before, penetration_before = measured
    up = up_axis(input_motion)
    path_out, path_in = root_path(timed, up), root_path(input_motion, up)
    path = (None, None, None) if path_out is None or path_in is None else (
        path_out[0], path_in[0], float(np.linalg.norm(path_out[1] - path_in[1])))
    postures = [measure_posture(clip, up if clip is not own_reference else None, max_frames=POSTURE_FRAMES).summary()
                for clip in (timed, input_motion, own_reference)]
    return Evaluation(tuple(names), style, before, change, jitter, sources,
                      sliding, sliding_before, penetration, penetration_before, path_length=path[0],
                      path_length_before=path[1], end_shift=path[2], posture=postures[0], posture_before=postures[1],
                      posture_reference=postures[2], tempo=tempo)


def _heading_free(motion: Motion, quats: np.ndarray, names: list[str]) -> np.ndarray:
    """``quats`` (n_frames, n_joints, 4) with the root chain's joints turned back to no heading
    (their twist about the clip's up axis taken off): the heading is where a clip walks, not
    its style (takes walking opposite ways compare as the same walk)."""
    root = {motion.skeleton.names[j] for j in BodyGroups.from_skeleton(motion.skeleton).groups["root"]}
    rows = [k for k, name in enumerate(names) if name in root]
    if rows:
        quats = quats.copy()
        quats[:, rows] = swing_twist(quats[:, rows], up_axis(motion))[1]
    return quats


def _tempo(motion: Motion) -> dict[str, float | None]:
    measured = gait(motion)
    return {"cadence": measured["cadence"], "root_speed": measured["speed"], "stance": measured["stance"]}


def _on_rig_of(input_motion: Motion, reference: Motion) -> Motion:
    """``reference`` on the input's rig, as the transfer aligns it (joints matched by name,
    spelling or role; rotations in the input's rest frames), when its joints have other names
    or its rest pose differs by 1° or more; else ``reference`` itself."""
    skel = input_motion.skeleton
    if reference.skeleton == skel:
        return reference
    match = match_joints(skel, reference.skeleton)
    if not match:
        return reference
    if same_rig(skel, reference.skeleton, match):
        return reference
    return align_reference(reference, skel, match, RigRest.of_clip(input_motion))


def _quats(motion: Motion, names: list[str]) -> np.ndarray:
    skel = motion.skeleton
    joints = [skel.index(n) for n in names]
    return euler_to_quat(motion.channels[:, skel.rotation_index[joints]],
                         tuple(skel.rotation_order(j) for j in joints))


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle (degrees) between rotations a and b, shape (n_frames, n_joints)."""
    rel = Rotation.from_quat(a.reshape(-1, 4)).inv() * Rotation.from_quat(b.reshape(-1, 4))
    return np.degrees(rel.magnitude()).reshape(a.shape[:-1])


def _spread(quats: np.ndarray) -> float:
    return float(np.ptp(quats, axis=0).max()) if quats.shape[0] > 1 else 0.0


def _angular_acceleration(quats: np.ndarray) -> np.ndarray:
    """Mean |ω[i+1] − ω[i]| per joint, ω the rotation vector between consecutive frames."""
    if quats.shape[0] < 3:
        return np.zeros(quats.shape[1])
    a = Rotation.from_quat(quats[:-1].reshape(-1, 4))
    b = Rotation.from_quat(quats[1:].reshape(-1, 4))
    omega = (a.inv() * b).as_rotvec(degrees=True).reshape(quats.shape[0] - 1, quats.shape[1], 3)
    return np.linalg.norm(np.diff(omega, axis=0), axis=-1).mean(axis=0)
