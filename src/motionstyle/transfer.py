"""The estimators: :class:`StyleTransfer` (one style) and :class:`PartsTransfer` (a style per body part).

For each selected joint, the frames of a clip are samples of a 3-D Gaussian in a sample space
(:mod:`motionstyle.spaces`); an affine map per joint (:mod:`motionstyle.maps`) sends the
input's Gaussian onto the reference's (Kilias & Mousas 2017, Eq. 2, or the default
minimum-displacement map), and is applied frame by frame::

    read ──> unwrap ──> space.encode ──> x' = A x + b ──> space.decode ──> (slerp by strength) ──> write

There is one fitting path: :meth:`StyleTransfer.fit` takes a :class:`~motionstyle.motion.Motion`
or any re-readable :class:`~motionstyle.motion.ClipSource` (a BVH file read in bounded memory
is :class:`~motionstyle.io.BvhSource`), so clips in memory, long files and the live stream's
offline fit all run the same code, with the same checks and warnings.
The fitted maps are applied by the engine of :mod:`motionstyle.restyle` (``restyler``); the
``strength`` setting is read by :mod:`motionstyle.strength`.

Conventions where the paper is silent
-------------------------------------
* Settings are checked before any data is read (:meth:`StyleTransfer.check_params`).
* Euler angles are unwrapped along time before any statistic; a clip transformed later is
  moved by whole turns so that its first frame lies within 180° of the fitted input's first
  frame (the branch the map was fitted on).
* Input variances below ``min_variance`` are raised to it before ``Λ_in^-½``: a joint that does
  not move in the input stays at the reference's mean pose instead of producing inf/NaN. A
  joint that never moves in the reference is held at the reference's mean. Both are warned.
* Reference rotations in another rotation order than the input's are re-expressed in the
  input's order (same rotations, other Euler numbers); output is always in the input's order.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from .bands import SLOW_BAND_SLACK, FastBand
from .errors import MotionStyleWarning, NotFittedError, SettingsError, SkeletonError
from .feet import FootCleanup
from .groups import BodyGroups
from .maps import MAPS, bound_jitter
from .model import StyleModel, align_model, model_poses
from .motion import ClipSource, Motion, first_rows
from .options import DEFAULT_METHOD, DEFAULT_SPACE, DEFAULT_TIMING, check_settings
from .posture import broken_body, content_mismatch, measure_posture
from .restyle import FittedMap, Jerks, Restyler, layout_for
from .rig import (
    NOTED_TURN_DEG,
    SAME_REST_DEG,
    STEADY_DEG,
    TURN_DEG,
    AlignedClip,
    RigAlignment,
    RigRest,
    check_aligned_posture,
    same_rig,
)
from .roles import JointMatch, JointRoles, match_joints
from .root import UP_AXIS_FRAMES, up_axis
from .skeleton import Skeleton
from .spaces import JointLayout, RotvecSpace, TiltSpace, make_space, quote
from .stats import Gaussians
from .strength import parse_strength, resolve_strength
from .sway import LegsUnderPelvis, PelvisSway, sway_spread
from .timing import Retimer, TimeMap

Reference = Motion | ClipSource | StyleModel
"""What ``fit`` takes as the style: a clip (in memory or a file source) or a saved style model."""


_E = TypeVar("_E", bound="_Estimator")


def _check_clip(value: object, name: str, model: bool = False) -> None:
    """Refuse an argument that is not a clip (or, with ``model``, a style model), naming it."""
    if (hasattr(value, "skeleton") and hasattr(value, "chunks")) or (model and isinstance(value, StyleModel)):
        return  # a Motion, a BvhSource or any other ClipSource
    kinds = "a Motion, a ClipSource or a StyleModel" if model else "a Motion or a ClipSource"
    raise SettingsError(f"{name} must be {kinds} (read_bvh, BvhSource{', load_style_model' if model else ''}), "
                        f"got {type(value).__name__}")


def _check_coverage(match: JointMatch, names: list[str], min_coverage: float, available: set[str]) -> None:
    """Refuse a match covering fewer than ``min_coverage`` of the selected joints (a joint covered:
    its partner has rotations there, in the ``available`` joints, or it lies in a segment the pairs
    cover), naming the joints without a partner and every remedy."""
    covered_names = available | match.in_segments.keys()
    covered = sum(n in covered_names for n in names) / len(names) if names else 1.0
    if covered >= min_coverage:
        return
    lost = [n for n in names if n not in covered_names]
    listed = ", ".join(f"{n} ({match.unmatched.get(n) or 'no role'})" if n not in match
                       else f"{n} (its partner {match[n]} has no rotations there)" for n in lost)
    raise SkeletonError(
        f"only {covered:.0%} of the selected joints have a counterpart in the reference (at least "
        f"{min_coverage:.0%} needed); unmatched: {listed}. Name the pairs in a joint map (--map FILE, lines "
        "\"InputJoint\" = \"ReferenceJoint\"), leave those joints out (--joints), or accept less "
        f"(--min-coverage {max(0.0, covered - 0.005):.2f})")


RATE_TOLERANCE = 0.01
"""Frame times this close (relative) are one frame rate (files round them: 0.0333333, 0.0333), and
per-frame accelerations differ by twice as much at most."""


def _at_frame_time(reference: Reference, frame_time: float, notes: list[str]) -> Reference:
    """A reference clip at the input's ``frame_time``: resampled (slerp) where its rate differs,
    as the jitter bound compares accelerations per frame, which a 120 fps clip has about 16x
    smaller than a 30 fps one (the style then read as still); a style model whose clips' rate
    differs is noted (its statistics are per frame of them)."""
    if reference.frame_time is None or abs(reference.frame_time / frame_time - 1.0) <= RATE_TOLERANCE:
        return reference
    rates = f"{1.0 / reference.frame_time:.4g} fps, the input's {1.0 / frame_time:.4g}"
    if isinstance(reference, StyleModel):
        notes.append(f"the style model's clips are at {rates}: its jitter statistics are per frame of its clips, so "
                     "the jitter bound misjudges the style's; fit it from clips at the input's frame rate (resampled "
                     "to it: Motion.resample)")
        return reference
    clip = reference if isinstance(reference, Motion) else Motion(
        reference.skeleton, np.concatenate(list(reference.chunks())), reference.frame_time)
    notes.append(f"the reference is at {rates}: resampled to the input's for its statistics")
    return clip.resample(1.0 / frame_time)


def _check_model_coverage(model: StyleModel, names: list[str], min_coverage: float) -> None:
    """Refuse a style model holding fewer than ``min_coverage`` of the selected joints (by
    name: a model keeps no skeleton to match roles on), naming them and every remedy."""
    lost = [n for n in names if n not in model.joints]
    covered = 1.0 - len(lost) / len(names) if names else 1.0
    if covered < min_coverage:
        raise SkeletonError(
            f"only {covered:.0%} of the selected joints are in the style model (at least {min_coverage:.0%} "
            f"needed); not in it: {', '.join(lost)}. Fit the model from clips of the input's rig, or use such a "
            "clip as the style (a clip of another rig is matched and aligned), leave those joints out (--joints), "
            f"or accept less (--min-coverage {max(0.0, covered - 0.005):.2f})")


def _check_styled_body(transfer: _Estimator, source: ClipSource, reference: Reference, feet: str,
                       max_frames: int = 600, min_frames: int = 30) -> None:
    """Refuse a ``transfer`` whose styled input (its first ``max_frames`` frames) bends a knee
    backwards or crosses the legs where neither the input nor the reference does
    (:func:`motionstyle.posture.broken_body`), naming the legs and the remedies. An input of
    fewer than ``min_frames`` frames (a live stream's short warm-up) is not judged: one frame in
    three is no share to speak of."""
    def head(clip: ClipSource) -> Motion:
        return Motion(clip.skeleton, first_rows(clip, max_frames), clip.frame_time)

    if JointRoles.from_skeleton(source.skeleton).joint_of.keys().isdisjoint({"left_shin", "right_shin"}):
        return  # no legs to break
    first = head(source)
    if first.n_frames < min_frames:
        return
    up = up_axis(first)
    sources = [measure_posture(first, up)]
    if not isinstance(reference, StyleModel):
        sources.append(measure_posture(head(reference)))
    styled = first.with_channels(np.concatenate(list(StyledClip(first, transfer).chunks())))
    problems = broken_body(measure_posture(styled, up), sources)
    if problems:
        unplanted = "" if feet == "off" else ", keep the feet as the map leaves them (--feet off)"
        raise SkeletonError("the styled body would break: " + "; ".join(problems) + ". Leave the legs out "
                            f"(--joints upper-body){unplanted}, or pair the joints in a joint map (--map FILE)")


def _fit_timing(timing: str, up: Any, styled: ClipSource, reference: Reference,
                notes: list[str]) -> tuple[Retimer | None, TimeMap | None]:
    """The retimer fitted on the reference's cycles and the time map of the ``styled`` input
    (its cycles as the output will have them), or None, None with ``timing="keep"`` or a style
    model without cycles; notes what to warn about."""
    if timing == "keep":
        return None, None
    if isinstance(reference, StyleModel) and reference.cycles is None:  # saved without cycle statistics
        notes.append(f"the timing is kept: {reference.cycles_reason}")
        return None, None
    retimer = Retimer(timing, up=up)
    retimer.fit(reference.cycles if isinstance(reference, StyleModel) else reference)
    plan, reason = retimer.time_map(styled)
    if reason:
        notes.append(reason)
    return retimer, plan


_NO_STRENGTH = ("strength 0 on every selected joint: no joint would change, and a clip's timing is not transferred "
                "without its style; give a strength above 0 somewhere")


def _retimes(timing: str, reference: Reference, up: Any) -> bool:
    """Whether a fit with ``timing`` and ``reference`` looks for the restyled input's cycles:
    not with ``"keep"``, nor with a reference without cycles (a style model saved without
    them, or a clip in which none are found: nothing would retime the input)."""
    if timing == "keep":
        return False
    if isinstance(reference, StyleModel):
        return reference.cycles is not None
    return Retimer(timing, up=up).fit(reference).reference_ is not None


class StyledClip:
    """A clip restyled by a fitted transfer, read as blocks of rows (a :class:`ClipSource`):
    each pass restyles the source's blocks afresh (not retimed)."""

    def __init__(self, source: ClipSource, transfer: _Estimator) -> None:
        self.source, self.transfer = source, transfer

    @property
    def skeleton(self) -> Skeleton:
        return self.source.skeleton

    @property
    def frame_time(self) -> float:
        return self.source.frame_time

    def chunks(self) -> Iterator[np.ndarray]:
        restyle = self.transfer.restyler(self.source.skeleton)
        for rows in self.source.chunks():
            yield restyle(rows, np.array(rows, order="F"))


class _Estimator:
    """Settings as keyword arguments (scikit-learn's ``get_params``/``set_params`` contract)."""

    _params: tuple[str, ...] = ()

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The settings, as keyword arguments of the constructor; with ``deep``, also those of
        the estimators they hold, as ``parts__0__joints`` (scikit-learn's nesting)."""
        params = {name: getattr(self, name) for name in self._params}
        if deep:
            for name, value in list(params.items()):
                for k, inner in enumerate(value if isinstance(value, (list, tuple)) else ()):
                    if isinstance(inner, _Estimator):
                        params |= {f"{name}__{k}__{key}": v for key, v in inner.get_params(deep=True).items()}
        return params

    def set_params(self: _E, **params: Any) -> _E:
        """Change settings (nested ones as ``parts__0__joints``); returns ``self``. Takes effect
        at the next ``fit``."""
        nested = {key: value for key, value in params.items() if "__" in key}
        unknown = sorted(set(params) - set(nested) - set(self._params))
        if unknown:
            raise SettingsError(f"unknown setting {unknown[0]!r} for {type(self).__name__}; "
                                f"choose from {', '.join(self._params)}")
        for name, value in params.items():
            if name not in nested:
                setattr(self, name, value)
        for key, value in nested.items():
            name, index, inner = key.split("__", 2) if key.count("__") >= 2 else (key, "", "")
            held = getattr(self, name, None) if name in self._params else None
            if not (isinstance(held, (list, tuple)) and index.isdigit() and int(index) < len(held)
                    and isinstance(held[int(index)], _Estimator)):
                raise SettingsError(f"unknown setting {key!r} for {type(self).__name__}")
            held[int(index)].set_params(**{inner: value})
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.get_params(deep=False).items())})"

    def clone(self: _E) -> _E:
        """An unfitted copy with the same settings, sharing nothing with this one (held
        estimators cloned, other settings such as a joint map copied), as scikit-learn's
        ``clone``."""
        def copied(value: Any) -> Any:
            if isinstance(value, _Estimator):
                return value.clone()
            if isinstance(value, (list, tuple)) and any(isinstance(v, _Estimator) for v in value):
                return type(value)(copied(v) for v in value)
            return copy.deepcopy(value)

        return type(self)(**{name: copied(value) for name, value in self.get_params(deep=False).items()})

    def fit(self: _E, source: Motion | ClipSource, reference: Any) -> _E:
        """Learn the map; see :meth:`StyleTransfer.fit`."""
        raise NotImplementedError

    def restyler(self, skeleton: Skeleton | None = None) -> Restyler:
        """A :class:`Restyler` applying this fitted transfer to clips of ``skeleton``."""
        raise NotImplementedError

    def retiming(self) -> tuple[Retimer, TimeMap | None] | None:
        """The fitted :class:`~motionstyle.timing.Retimer` and the fitted input's time map
        (None: its timing is kept), or None when nothing is retimed (``timing="keep"``)."""
        raise NotImplementedError

    def _retimed(self, styled: Motion, motion: Motion) -> Motion:
        """``styled`` (restyled ``motion``) retimed by its own cycles (see ``timing``)."""
        timing = self.retiming()
        if timing is None:
            return styled
        retimer, _ = timing
        plan, _ = retimer.time_map(styled)
        if plan is None:
            return styled
        return styled.with_channels(np.vstack(list(retimer.transform_chunks(styled.chunks(), plan, styled.skeleton))))

    def transform(self, motion: Motion) -> Motion:
        """A new Motion with the fitted joints' rotations styled; all other channels as read.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        SkeletonError
            If ``motion`` lacks a fitted joint or has another rotation order for it.
        """
        _check_clip(motion, "motion")
        restyle = self.restyler(motion.skeleton)
        out = np.empty(motion.channels.shape, order="F")  # each block copied in by the restyler
        start = 0
        for rows in motion.chunks():
            restyle(rows, out[start : start + rows.shape[0]])
            start += rows.shape[0]
        out.flags.writeable = False  # handed over to the new Motion without another copy
        return self._retimed(motion.with_channels(out), motion)

    def transform_chunks(self, chunks: Iterable[np.ndarray], skeleton: Skeleton | None = None) -> Iterator[np.ndarray]:
        """Transform a clip that arrives as consecutive blocks of channel rows (bounded memory).

        Unwrapping carries over from block to block, so the result equals :meth:`transform`
        of the whole clip, bit for bit. With a ``timing``, the blocks must be the fitted input's:
        they are retimed by its time map (:meth:`retiming`), and the rows yielded add up to its
        ``n_out`` frames.
        """
        restyle = self.restyler(skeleton)
        styled = (restyle(rows, np.array(rows, order="F")) for rows in chunks)
        timing = self.retiming()
        if timing is None:
            yield from styled
        else:
            yield from timing[0].transform_chunks(styled, timing[1], restyle.skeleton)

    def fit_transform(self, source: Motion, reference: Any) -> Motion:
        """``fit(source, reference).transform(source)``."""
        return self.fit(source, reference).transform(source)


class StyleTransfer(_Estimator):
    """Transfer the style of a reference clip onto an input clip, per joint.

    Parameters
    ----------
    joints : str or list of str, default "all"
        Joint names and/or groups (``upper-body``, ``lower-body``, ``spine``, ``head``,
        ``left-arm``, ``right-arm``, ``left-leg``, ``right-leg``, ``all``), comma separated.
        Every channel of a joint not selected is returned exactly as read.
    method : {"paper", "mk", "diagonal"}, default "mk"
        The map between the Gaussians (see :mod:`motionstyle.maps`): ``paper`` is Kilias &
        Mousas Eq. 2, ``mk`` the minimum-displacement Monge–Kantorovich map, ``diagonal``
        per-channel mean/std matching.
    space : {"euler", "rotvec"}, default "rotvec"
        Samples the statistics are taken on (see :mod:`motionstyle.spaces`): ``euler`` the
        file's own channels (unwrapped), as in the paper; ``rotvec`` rotation vectors about
        each joint's mean rotation, which do not depend on the rotation order or gimbal lock.
    strength : float, str or dict, default 1.0
        How far to go from the input (0) to the full transfer (1), blended on the rotation
        (slerp). Per group or joint as ``"upper-body=1,lower-body=0.4"`` or a dict; joints not
        named get 1.
    root : {"keep", "tilt", "full"}, optional
        The root chain's rotation (``joint_Root``/``Hips``...); without it, ``tilt`` when the
        selected joints include the legs, else ``keep`` (:meth:`root_mode`). ``keep`` it; ``tilt``
        transfers only the pelvis tilt (the swing away from the up axis: a sad walk's hunch, a
        proud one's lean back), keeping the heading and so the direction of the path (where the
        pelvis cannot be tilted, no rotation channels or a style model without tilt statistics,
        it is kept, with a warning); ``full`` transfers the whole rotation, heading included.
        The default by the style benchmark (README, Quality: walks recognised 43% with the tilt,
        14% without).
        Root positions are kept, but for the foot clean-up (``feet``), which moves the root
        under the styled legs (``root``) or lowers the pelvis where a leg cannot reach (``ik``).
    up : array-like of shape (3,), optional
        World up axis for ``root="tilt"``; found from each clip's first chunk when omitted.
    min_variance : float, default 1e-6
        Floor (deg²) for the input's variances before dividing by their square root.
    jitter : {"band", "bound", "off"}, default "band"
        Where the input barely moves, its covariance is mostly capture noise, and a map that
        scales it up scales the noise up (a head shaking at 6x its input's jitter). ``band``:
        each joint's samples are split along time into a slow and a fast band
        (:mod:`motionstyle.bands`), and each band's map is shrunk only where it would be jerkier
        than the sources' same band, so the slow posture swings keep the map and the shake is
        bounded; ``bound``: the whole map shrunk so that no joint gets jerkier than the jerkier
        of its two sources (:func:`motionstyle.maps.bound_jitter`), at a cost in style; ``off``:
        the plain map, which matches the reference's covariance exactly. Measured in the README.
    joint_map : dict of str to str, optional
        Input joint name to reference joint name, overriding the matching (an empty name leaves
        the input joint unmatched). Without it, joints are matched by name, then by name with
        prefixes, separators and case ignored, then by role (:mod:`motionstyle.roles`), never
        across roles; a reference of another rig is expressed in the input rig's rest frames
        (:mod:`motionstyle.rig`) before its statistics.
    min_coverage : float, default 0.8
        The share of the selected input joints that must find a counterpart in a reference
        clip; below it ``fit`` refuses, listing the unmatched roles.
    feet : {"root", "ik", "off"}, default "root"
        Where the input plants a foot, the styled foot stays planted (during the input's ground
        contacts, see :mod:`motionstyle.feet`; only when the transfer changes the legs or the
        root). ``root``: the styled legs are kept and the root moves under them (the stride and
        the speed become the style's; path direction and heading stay the input's); ``ik``: the
        root keeps the input's path and two-bone IK pins the legs (a performance that must hit
        its marks); ``off``: the mapped rotations as they are.
    timing : {"cadence", "phase", "keep"}, optional
        The style's tempo (:mod:`motionstyle.timing`); without it, ``cadence`` when the selected
        joints include the legs, else ``keep`` (:meth:`timing_mode`). ``cadence`` resamples the styled clip in
        time so that its cycles (strides from the feet's contacts, or the dominant period of a
        gesture) take the reference's frequency; ``phase`` also warps each stride so that its
        stance and swing take the reference's proportions; ``keep`` keeps the input's timing.
        The frame time stays the input's; the frame count changes (``time_map_.n_out``). A clip
        without a clear cycle, or whose reference has none, keeps its timing (warned).

    Attributes
    ----------
    joints_ : tuple of str
        The joints the body map was fitted for (selected, in both clips, with rotations).
    rotation_orders_ : tuple of str
        The input's rotation order of each fitted joint.
    source_space_, reference_space_ : SampleSpace
        The fitted sample spaces of the input and the reference on ``joints_``.
    source_stats_, reference_stats_ : Gaussians
        The Gaussians of the input and the reference on ``joints_``.
    matrix_ : ndarray of shape (n_joints, 3, 3)
    offset_ : ndarray of shape (n_joints, 3)
        The fitted map ``x' = matrix_[j] @ x + offset_[j]`` on the samples.
    strength_ : ndarray of shape (n_joints,)
        Strength of each fitted joint.
    root_ : str
        What the fit did with the root's rotation (:meth:`root_mode`).
    tilt_ : FittedMap or None
        The pelvis map in the tilt space when ``root="tilt"``.
    sway_ : PelvisSway or None
        With the tilt, the pelvis's turn within each stride scaled to the reference's
        (:mod:`motionstyle.sway`; None for a style model saved without it).
    legs_under_pelvis_ : LegsUnderPelvis or None
        With the tilt, the legs kept under the tilt map's swing of the pelvis within each
        stride (:class:`~motionstyle.sway.LegsUnderPelvis`).
    maps_ : list of FittedMap
        Every fitted map, applied in order (body, then pelvis tilt).
    joint_match_ : JointMatch
        How the input's joints were paired with a reference clip's (absent for a style model,
        whose joints are matched by name).
    feet_ : FootCleanup or None
        The foot clean-up fitted on the input, applied after the maps; None with ``feet="off"``
        or when the transfer changes neither the legs nor the root.
    skeleton_ : Skeleton
        The fitted input's skeleton.
    retimer_ : Retimer or None
        The reference's cycle statistics (None with ``timing="keep"`` or none known).
    time_map_ : TimeMap or None
        Where each output frame samples the fitted input restyled (None: its timing is kept);
        its cycles are found on the restyled clip, as the output will have them.

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> styled = ms.StyleTransfer(joints="upper-body", timing="keep").fit(neutral, proud).transform(neutral)
    >>> styled.n_frames == neutral.n_frames
    True
    """

    _params = ("joints", "method", "space", "strength", "root", "up", "min_variance", "jitter", "feet", "joint_map",
               "min_coverage", "timing")

    def __init__(
        self,
        joints: str | list[str] = "all",
        *,
        method: str = DEFAULT_METHOD,
        space: str = DEFAULT_SPACE,
        strength: float | str | dict = 1.0,
        root: str | None = None,
        up: np.ndarray | list[float] | None = None,
        min_variance: float = 1e-6,
        jitter: str = "band",
        feet: str = "root",
        joint_map: Mapping[str, str] | None = None,
        min_coverage: float = 0.8,
        timing: str | None = None,
    ) -> None:
        self.joints = joints
        self.method = method
        self.space = space
        self.strength = strength
        self.root = root
        self.up = up
        self.min_variance = min_variance
        self.jitter = jitter
        self.feet = feet
        self.joint_map = joint_map
        self.min_coverage = min_coverage
        self.timing = timing

    def check_params(self) -> None:
        """Check every setting that can be checked without data.

        Raises
        ------
        SettingsError
            For a setting :data:`~motionstyle.options.PARAMETERS` refuses (an unknown method,
            a strength out of [0, 1], ...), a bad up axis, joint map or joints.
        """
        params = self.get_params(deep=False)
        check_settings({name: value for name, value in params.items() if name != "up"})  # a vector: below
        if self.up is not None:
            try:
                up = np.asarray(self.up, dtype=np.float64)
            except (TypeError, ValueError):
                raise SettingsError(f"up must be a non-zero 3-vector, got {self.up!r}") from None
            if up.shape != (3,) or not np.isfinite(up).all() or not np.any(up):
                raise SettingsError(f"up must be a non-zero 3-vector, got {self.up!r}")
        if self.joint_map is not None and not (isinstance(self.joint_map, Mapping) and all(
                isinstance(k, str) and isinstance(v, str) for k, v in self.joint_map.items())):
            raise SettingsError("joint_map must map input joint names to reference joint names (strings)")
        if not isinstance(self.joints, (str, list, tuple)) or not self.joints:
            raise SettingsError(f"joints must be a name, group or list of them, got {self.joints!r}")
        if parse_strength(self.strength) == 0.0:  # per group, known once the skeleton is (fit)
            raise SettingsError(_NO_STRENGTH)

    # ------------------------------------------------------------------ fitting
    def fit(self, source: Motion | ClipSource, reference: Reference) -> StyleTransfer:
        """Learn the map from ``source``'s distributions to ``reference``'s.

        Parameters
        ----------
        source : Motion or ClipSource
            The clip to restyle (its statistics are the input's); a
            :class:`~motionstyle.io.BvhSource` reads a file in bounded memory.
        reference : Motion, ClipSource or StyleModel
            The clip with the wanted style, or a saved style model.

        Raises
        ------
        SettingsError
            For a bad setting, before any data is read.
        SkeletonError
            Unknown joint or group, or no selected joint with rotations in both clips.
        StatisticsError
            A clip without frames.
        """
        self.check_params()
        _check_clip(source, "source")
        _check_clip(reference, "reference", model=True)
        skeleton = source.skeleton
        names, notes = self._selection(skeleton)
        reference = _at_frame_time(reference, source.frame_time, notes)
        original = reference
        inside: set[str] = set()  # joints a covered segment takes in: noted apart
        if isinstance(reference, StyleModel) and reference.skeleton is None:
            available = set(reference.joints)
            _check_model_coverage(reference, names, self.min_coverage)
            notes.append("the style model keeps no rig (it was saved by an earlier version): it is taken to be of "
                         "the input's rig; fit it again to have that checked")
        else:
            reference, available = self._aligned(skeleton, names, reference, notes, source)
            inside = set(self.joint_match_.in_segments)
        missing = [n for n in names if n not in available and n not in inside]
        if missing:
            notes.append(f"joints left unchanged, not in the reference {quote(missing)}")
        names = [n for n in names if n in available]
        if not names:
            raise SkeletonError("the input and the reference have no selected joint in common")
        strength = resolve_strength(self.strength, tuple(names), skeleton)
        body = self._fit_map(JointLayout.of(skeleton, names), source, reference, self.space, strength, notes)
        maps = [body]
        self.tilt_, self.sway_, self.legs_under_pelvis_ = None, None, None
        self.root_ = self.root_mode(skeleton)
        if self.root_ == "tilt":
            try:
                self.tilt_ = self._fit_tilt(skeleton, source, reference, notes)
                maps.append(self.tilt_)
                self.legs_under_pelvis_ = LegsUnderPelvis.design(self.tilt_.layout.names[0], source.frame_time)
                self.sway_ = self._fit_sway(source, reference, notes)
            except SkeletonError as exc:  # the pelvis keeps the input's rotation: said, not refused
                notes.append(f"the root's rotation is left as it is (root='tilt' cannot tilt it): {exc}")
        self.maps_, self.skeleton_ = maps, skeleton
        self.feet_ = self._fit_feet(source, maps)
        self.joints_, self.rotation_orders_ = body.layout.names, body.layout.orders
        self.source_space_, self.reference_space_ = body.source_space, body.reference_space
        self.source_stats_, self.reference_stats_ = body.source, body.reference
        self.matrix_, self.offset_, self.strength_ = body.matrix, body.offset, body.strength
        if not isinstance(original, StyleModel):
            notes += content_mismatch(source, original, self.up)
        self.retimer_, self.time_map_ = _fit_timing(self.timing_mode(skeleton), self.up, StyledClip(source, self),
                                                    original, notes)
        _check_styled_body(self, source, original, self.feet)
        for note in notes:
            warnings.warn(note, MotionStyleWarning, stacklevel=2)
        return self

    def retiming(self) -> tuple[Retimer, TimeMap | None] | None:
        if not hasattr(self, "maps_"):
            raise NotFittedError(f"call fit(source, reference) before using this {type(self).__name__}")
        return None if self.retimer_ is None else (self.retimer_, self.time_map_)

    def _aligned(self, skeleton: Skeleton, names: list[str], reference: Reference,
                 notes: list[str], source: ClipSource) -> tuple[Reference, set[str]]:
        """``reference`` on the input's rig: its joints matched to the input's (by name, then
        role, or ``joint_map``) and its rotations expressed in the input's rest frames, on the
        bones the input's own clip holds (the reference itself when it is the same rig with
        the same names), and the input joints it has rotations for. A style model is aligned
        by its statistics (:func:`~motionstyle.model.align_model`), its posture checked on
        its :func:`~motionstyle.model.model_poses`.

        Raises
        ------
        SkeletonError
            If fewer than ``min_coverage`` of the selected joints find a counterpart (a joint
            inside a segment the pairs cover counts as found), if the aligned reference,
            played on the input's rig as the transfer writes it, does not keep the reference's
            posture (:func:`motionstyle.posture.posture_problems`), or for a style model of
            another rig that cannot be aligned (saved without its rig's rest, in the Euler
            space, or with moving joints the input's rig has none for).
        """
        model = reference if isinstance(reference, StyleModel) else None
        ref = reference.skeleton if model is None else model.skeleton
        matched = self._matched(skeleton, reference)
        if ref is None or matched is None:
            raise SkeletonError("the style model keeps no rig to align (it was saved by an earlier version)")
        match, same = matched
        self.joint_match_ = match
        available = {n for n in match if (match[n] in model.joints if model is not None
                                          else ref.has_rotation(ref.index(match[n])))}
        _check_coverage(match, names, self.min_coverage, available)
        if same:
            return reference, available  # the same joints in the same rest pose: nothing to re-express
        if model is not None and model.aligned_from is not None:
            raise SkeletonError("this style model was aligned onto another rig (align_model): align the model it was "
                                "made from")
        if model is not None and model.rest is None:
            raise SkeletonError("the style model needs aligning onto the input's rig (another rig, or joints paired "
                                "by a joint map), but it was saved by an earlier version, without its rig's rest pose: "
                                "fit it again (motionstyle fit), or use its clips as the style")
        if model is not None and self.space != RotvecSpace.name:
            raise SkeletonError(f"space={self.space!r} cannot take a style model of another rig (its Euler statistics "
                                "are about the other rig's axes): use the default space 'rotvec', which across rigs "
                                "is the one to use")
        renamed = [n for n in names if n in match and match[n] != n]
        other = reference.rest if isinstance(reference, StyleModel) else RigRest.of_clip(reference, STEADY_DEG)
        alignment = RigAlignment().fit(skeleton, ref, match, RigRest.of_clip(source), other)
        turned = alignment.largest_turn_deg
        by_role = sum(match.how.get(n) == "role" for n in names)
        if renamed or turned >= SAME_REST_DEG:
            notes.append(f"a reference of another rig: {sum(n in match for n in names)} of {len(names)} selected "
                         f"joints matched ({len(renamed)} of other names, {by_role} by role), rotations expressed in "
                         f"the input's rest frames (its joint frames turned by up to {turned:.0f}° against the "
                         "reference's: other rest poses or axis conventions)")
        kept = [n for n in names if match.in_segments.get(n)]
        if kept:
            groups = BodyGroups.from_skeleton(skeleton).groups
            hips = [n for n in kept if skeleton.index(n) in groups["lower-body"]
                    and skeleton.parents[skeleton.index(n)] in groups["root"]]
            rolled = (f"; with root='tilt' the legs' first joints below the pelvis {quote(hips)} still take the "
                      "pelvis's roll within each stride" if hips and self.root_mode(skeleton) == "tilt" else "")
            notes.append(f"joints without a partner inside segments the reference covers keep the input's rotations "
                         f"{quote(kept)}{rolled}")
        unsure = {n: turn for n, turn in alignment.kept_turns_.items() if n in names}
        if unsure:
            listed = quote(f"{n} {turn:.0f}°" for n, turn in unsure.items())
            notes.append(f"joints whose frames no bone shows on both rigs (a leaf, a straight limb) differ between the "
                         f"two clips' mean poses by {NOTED_TURN_DEG:.0f}–{TURN_DEG:.0f}°, read as the styles' "
                         f"difference {listed}: where the rigs' frames differ there, they come out turned by up to as "
                         "much (a reference of the input's rig avoids it)")
        extras = [n for n in names if n in match.in_segments and not match.in_segments[n]]
        if extras:
            notes.append(f"{len(extras)} joints without a role and without a partner (fingers, thumbs, helpers below "
                         "paired joints) keep the input's rotations")
        if not isinstance(reference, StyleModel):
            check_aligned_posture(reference, alignment)
            return AlignedClip(reference, alignment), available
        check_aligned_posture(model_poses(reference), alignment)
        aligned, found = align_model(reference, alignment)
        notes += found
        return aligned, set(aligned.joints)

    def _matched(self, skeleton: Skeleton, reference: Reference) -> tuple[JointMatch, bool] | None:
        """The reference's joints matched to those of ``skeleton`` (:func:`~motionstyle.roles.match_joints`
        with ``joint_map``) and whether it is of that rig (:func:`~motionstyle.rig.same_rig`: used
        as it is, else aligned); None for a style model that keeps no rig."""
        rig = reference.skeleton
        if rig is None:
            return None
        match = match_joints(skeleton, rig, self.joint_map)
        return match, same_rig(skeleton, rig, match)

    def _fit_map(self, layout: JointLayout, source: ClipSource, reference: Reference, space: str,
                 strength: np.ndarray, notes: list[str], up: np.ndarray | None = None) -> FittedMap:
        """Fit one map: both spaces, both Gaussians, the affine map; notes what to warn about."""
        names, orders = layout.names, layout.orders
        clip = layout.angle_blocks(source)
        source_space = make_space(space, orders, up).fit([clip])
        band = FastBand.design(source.frame_time)
        banded = self.jitter == "band"  # the bands' statistics only where they are used
        source_stats, source_acceleration, source_bands = source_space.statistics([clip], names,
                                                                                  [band] if banded else None)
        reference_acceleration, reference_bands = None, None
        if isinstance(reference, StyleModel):
            reference_space, reference_stats = reference.fitted(space, names, orders, up)
            reference_acceleration = reference.jerk(space, names)
            reference_bands = reference.band_jerks(space, names)
            if reference_acceleration is None and self.jitter != "off":
                notes.append("the style model has no acceleration statistics (it was saved by an earlier version): "
                             "the jitter bound keeps each joint within the input's own jitter; fit the model again "
                             "for the reference's")
            elif reference_bands is None and self.jitter == "band":
                notes.append("the style model has no statistics of its fast band (it was saved by an earlier "
                             "version): the jitter is bounded on the whole map (jitter='bound'); fit the model "
                             "again to bound the fast band only")
        else:
            ref_layout = JointLayout.of(reference.skeleton, names)
            ref_up = None if up is None else _clip_up(reference, self.up)
            if up is not None and ref_up is not None and not np.array_equal(up, ref_up):
                raise SkeletonError(f"root='tilt': the input's up axis is {up.tolist()}, the reference's "
                                    f"{ref_up.tolist()}; set up= (--up) to the axis both use")
            ref_clip = ref_layout.angle_blocks(reference, orders)
            reference_space = make_space(space, orders, ref_up).fit([ref_clip])
            reference_stats, reference_acceleration, reference_bands = reference_space.statistics(
                [ref_clip], names, [FastBand.design(reference.frame_time)] if banded else None)
        found = source_space.warnings(names, "input") + reference_space.warnings(names, "reference")
        notes += [f"joints {w}" for w in found]
        notes += _degenerate(source_stats, reference_stats, self.min_variance, source_space.dimensions)
        jerks = Jerks(source_acceleration, reference_acceleration, source_bands, reference_bands)
        matrix, offset, fast_excess = self.fit_affine(source_stats, reference_stats, jerks)
        return FittedMap(layout, source_space, reference_space, source_stats, reference_stats, matrix, offset,
                         strength, jerks, fast_excess, band)

    def fit_affine(self, source: Gaussians, reference: Gaussians, jerks: Jerks | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The affine map (matrix (J, 3, 3), offset (J, 3)) of this transfer's ``method`` between
        two Gaussians, and the fast band's excess (J, 3, 3) or None.

        Where the mapped input would be jerkier than both sources
        (:func:`motionstyle.maps.bound_jitter`; needs the input's accelerations),
        ``jitter="bound"`` shrinks the whole matrix; ``jitter="band"`` bounds each band by the
        sources' accelerations in that band: the slow band (posture, the cycle's swings) keeps
        the whole map unless the map would make it jerkier than both sources' slow bands (by
        more than :data:`~motionstyle.bands.SLOW_BAND_SLACK`: a styled swing's own pace), and the
        fast band (noise, tremor) is shrunk within the sources' fast bands. The returned matrix
        is then the slow band's, the excess what the fast band's bound takes off it.
        """
        matrix, offset = MAPS[self.method](source, reference, self.min_variance)
        if self.jitter == "off" or jerks is None or jerks.source is None:
            return matrix, offset, None
        fast_excess = None
        if self.jitter == "band" and jerks.source_bands is not None and jerks.reference_bands is not None:
            (slow_in, fast_in), (slow_ref, fast_ref) = jerks.source_bands, jerks.reference_bands
            bounded = bound_jitter(matrix, slow_in, slow_ref, self.min_variance, SLOW_BAND_SLACK)
            fast_excess = bounded - bound_jitter(matrix, fast_in, fast_ref, self.min_variance)
        else:
            bounded = bound_jitter(matrix, jerks.source, jerks.reference, self.min_variance)
        return bounded, reference.mean - np.einsum("jab,jb->ja", bounded, source.mean), fast_excess

    def _fit_feet(self, source: ClipSource, maps: list[FittedMap]) -> FootCleanup | None:
        """The foot clean-up, fitted on the input, if feet are kept and a map moves the legs."""
        if not self.cleans_feet(source.skeleton, [n for m in maps for n in m.layout.names]):
            return None
        cleanup = FootCleanup(plant=self.feet, up=self.up).fit(source)
        return cleanup if cleanup.legs_ else None

    def cleans_feet(self, skeleton: Skeleton, joints: Sequence[str] | None = None) -> bool:
        """Whether this transfer fits a foot clean-up on clips of ``skeleton``: with
        ``feet`` not ``"off"``, if it changes a leg or root joint (of ``joints``, default: those the
        settings select)."""
        if self.feet == "off":
            return False
        groups = BodyGroups.from_skeleton(skeleton).groups
        moving = {skeleton.names[j] for j in (*groups["lower-body"], *groups["root"])}
        return bool(moving.intersection(self.select_joints(skeleton) if joints is None else joints))

    def _fit_tilt(self, skeleton: Skeleton, source: ClipSource, reference: Reference, notes: list[str]) -> FittedMap:
        pelvis = pelvis_joint(skeleton)
        if isinstance(reference, StyleModel):
            if reference.pelvis is None:
                raise SkeletonError(reference.tilt_reason or "the style model has no pelvis tilt")
            if reference.pelvis != pelvis:
                raise SkeletonError(f"root='tilt': the reference's pelvis is {reference.pelvis!r}, "
                                    f"the input's {pelvis!r}")
        elif pelvis_joint(reference.skeleton) != pelvis:
            raise SkeletonError(f"root='tilt': the reference's pelvis is {pelvis_joint(reference.skeleton)!r}, "
                                f"the input's {pelvis!r}")
        up = _clip_up(source, self.up)
        self.up_ = up
        strength = resolve_strength(self.strength, (pelvis,), skeleton)
        return self._fit_map(JointLayout.of(skeleton, [pelvis]), source, reference, TiltSpace.name, strength,
                             notes, up)

    def _fit_sway(self, source: ClipSource, reference: Reference, notes: list[str]) -> PelvisSway | None:
        """The pelvis's sway scaled to the reference's (with the tilt: :mod:`motionstyle.sway`)."""
        pelvis = pelvis_joint(source.skeleton)
        if isinstance(reference, StyleModel):
            if reference.sway is None:
                notes.append("the style model has no pelvis sway (it was saved by an earlier version): the pelvis "
                             "keeps the input's turn within each stride; fit the model again for the reference's")
                return None
            spread = reference.sway
        else:
            spread = sway_spread(reference, pelvis, self.up_)
        return PelvisSway.fit(source, pelvis, self.up_, spread)

    def _selection(self, skeleton: Skeleton) -> tuple[list[str], list[str]]:
        """The joints the settings select in ``skeleton`` (root chain only with ``root="full"``,
        joints without rotation channels or with strength 0 dropped), and notes for warnings."""
        groups = BodyGroups.from_skeleton(skeleton)
        chosen = groups.select(self.joints)
        notes = []
        if self.root != "full":
            root = set(groups.groups["root"])
            items = self.joints.split(",") if isinstance(self.joints, str) else self.joints
            explicit = [n.strip() for n in items if n.strip() in skeleton and skeleton.index(n.strip()) in root]
            if explicit:
                notes.append(f"joints left unchanged, root joints need root='full' {quote(explicit)}")
            chosen = [j for j in chosen if j not in root]
        names = [skeleton.names[j] for j in chosen if skeleton.has_rotation(j)]
        if not names:
            raise SkeletonError("no selected joint has rotation channels")
        strength = resolve_strength(self.strength, tuple(names), skeleton)
        names = [n for n, value in zip(names, strength) if value > 0]
        if not names:
            raise SettingsError(_NO_STRENGTH)
        return names, notes

    def select_joints(self, skeleton: Skeleton) -> list[str]:
        """Names of the joints this transfer's settings select in ``skeleton`` (the pelvis too
        with ``root="tilt"``), whether or not a reference has them."""
        self.check_params()
        names = self._selection(skeleton)[0]
        pelvis = BodyGroups.from_skeleton(skeleton).pelvis
        return names + ([pelvis] if self.root_mode(skeleton) == "tilt" and pelvis is not None else [])

    def fit_passes(self, skeleton: Skeleton, reference: Reference) -> int:
        """How many times :meth:`fit` reads every frame of an input of ``skeleton`` styled
        with ``reference``: what a progress bar counts (a look at the first frames is no pass).
        Two for the map (anchors, statistics); with the tilt two more and one for the sway; one
        for the foot clean-up's ground; one for the content check against a reference clip; one
        for the input's rest when the reference is of another rig; two for the restyled input's
        cycles when the timing changes and the reference has cycles (found here, for a clip)."""
        model = reference if isinstance(reference, StyleModel) else None
        tilt = self.root_mode(skeleton) == "tilt" and not (model is not None and model.pelvis is None)
        sway = tilt and not (model is not None and model.sway is None)
        matched = self._matched(skeleton, reference)
        aligns = matched is not None and not matched[1]
        return (2 + 2 * tilt + sway + self.cleans_feet(skeleton) + (model is None) + aligns
                + 2 * _retimes(self.timing_mode(skeleton), reference, self.up))

    def timing_mode(self, skeleton: Skeleton) -> str:
        """How clips of ``skeleton`` are retimed: ``timing``, or without it (the default)
        :data:`~motionstyle.options.DEFAULT_TIMING` when the selected joints include the legs
        (the whole body takes the style's tempo) and ``"keep"`` otherwise (an upper-body style
        leaves the legs, and so the clip's timing, as they are)."""
        if self.timing is not None:
            return self.timing
        return DEFAULT_TIMING if self.selects_legs(skeleton) else "keep"

    def selects_legs(self, skeleton: Skeleton) -> bool:
        """Whether the selected joints include a leg joint of ``skeleton`` (what sets the
        default root and timing modes, and which part owns them)."""
        groups = BodyGroups.from_skeleton(skeleton)
        return bool(set(groups.groups["lower-body"]).intersection(groups.select(self.joints)))

    def root_mode(self, skeleton: Skeleton) -> str:
        """What happens to the root's rotation on clips of ``skeleton``: ``root``, or without it
        (the default) ``"tilt"`` when the selected joints include the legs (the pelvis carries
        the legs' style: a sad walk's hunch) and ``"keep"`` otherwise (an upper-body style
        leaves the legs as they are)."""
        if self.root is not None:
            return self.root
        return "tilt" if self.selects_legs(skeleton) and BodyGroups.from_skeleton(skeleton).pelvis else "keep"

    # ------------------------------------------------------------------ applying
    def restyler(self, skeleton: Skeleton | None = None) -> Restyler:
        """A :class:`Restyler` applying this fitted transfer to clips of ``skeleton``
        (default: the fitted input's).

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        SkeletonError
            If ``skeleton`` lacks a fitted joint or has another rotation order for it.
        """
        if not hasattr(self, "maps_"):
            raise NotFittedError(f"call fit(source, reference) before using this {type(self).__name__}")
        skeleton = skeleton or self.skeleton_
        return Restyler([(m, layout_for(m, skeleton)) for m in self.maps_], skeleton, self.feet_, self.sway_,
                        self.legs_under_pelvis_)


class PartsTransfer(_Estimator):
    """A style per body part, in one pass: like scikit-learn's ``ColumnTransformer``.

    Parameters
    ----------
    parts : list of StyleTransfer
        Each part's ``joints`` selects its joints; the parts must not overlap. At most one
        part may set the root to ``"full"``; of several that tilt it (the default), the one
        selecting the legs does (:meth:`root_owner`).
    timing_from : int, optional
        The part (index) whose ``timing`` and reference set the tempo of the whole body; by
        default the first part that selects a leg joint (else the first part). The parts
        themselves are fitted with ``timing="keep"``; the whole restyled clip is retimed.

    Attributes
    ----------
    parts_ : list of StyleTransfer
        Each part fitted (with ``timing="keep"``).
    timing_part_ : int
        The part whose timing and reference retime the whole body.
    retimer_, time_map_
        As :class:`StyleTransfer`'s, for the whole restyled clip.

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> parts = ms.PartsTransfer([ms.StyleTransfer("upper-body"), ms.StyleTransfer("lower-body", strength=0.5)])
    >>> styled = parts.fit(neutral, [proud, proud]).transform(neutral)
    >>> [len(p.joints_) > 0 for p in parts.parts_]
    [True, True]
    """

    _params = ("parts", "timing_from")

    def __init__(self, parts: Sequence[StyleTransfer], timing_from: int | None = None) -> None:
        self.parts = parts
        self.timing_from = timing_from

    def check_params(self) -> None:
        """Check every part's settings and that at most one part owns the root.

        Raises
        ------
        SettingsError
        """
        if not self.parts or not all(isinstance(p, StyleTransfer) for p in self.parts):
            raise SettingsError("parts must be a non-empty list of StyleTransfer")
        for part in self.parts:
            part.check_params()
        owners = [k + 1 for k, p in enumerate(self.parts) if p.root not in (None, "keep")]
        if len(owners) > 1 and any(self.parts[k - 1].root != "tilt" for k in owners):
            raise SettingsError(f"style parts {' and '.join(map(str, owners))} both set the root "
                                f"(root={self.parts[owners[0] - 1].root!r}); only one part may own it")
        if self.timing_from is not None and not (isinstance(self.timing_from, int) and not isinstance(
                self.timing_from, bool) and 0 <= self.timing_from < len(self.parts)):
            raise SettingsError(f"timing_from must be the index of a part (0 to {len(self.parts) - 1}), "
                                f"got {self.timing_from!r}")

    def timed_part(self, skeleton: Skeleton) -> int:
        """The index of the part whose timing retimes the whole body (see ``timing_from``)."""
        if self.timing_from is not None:
            return self.timing_from
        return next((k for k, p in enumerate(self.parts) if p.selects_legs(skeleton)), 0)

    def root_owner(self, skeleton: Skeleton) -> int | None:
        """The part (index) whose ``root`` setting applies: the only one that sets it, or, when
        several tilt the pelvis (the default), the first that selects a leg joint (the legs'
        style carries the pelvis), else the first; None if no part sets the root."""
        owners = [k for k, p in enumerate(self.parts) if p.root_mode(skeleton) != "keep"]
        if len(owners) <= 1:
            return owners[0] if owners else None
        return next((k for k in owners if self.parts[k].selects_legs(skeleton)), owners[0])

    def check_overlap(self, skeleton: Skeleton) -> None:
        """Raise :class:`SettingsError` if two parts select the same joint of ``skeleton``."""
        seen: dict[str, int] = {}
        owner = self.root_owner(skeleton)
        for k, part in enumerate(self.parts):
            if k != owner and part.root_mode(skeleton) == "tilt":  # the owner tilts the pelvis, this part not
                part = part.clone().set_params(root="keep")
            for name in part.select_joints(skeleton):
                if name in seen:
                    raise SettingsError(f"joint {name!r} is selected by style parts {seen[name] + 1} and {k + 1}")
                seen[name] = k

    def fit(self, source: Motion | ClipSource, references: Sequence[Reference]) -> PartsTransfer:
        """Fit each part on ``source`` with its own reference (one per part, in order).

        Raises
        ------
        SettingsError
            For a bad setting (before any data is read), a reference count that is not one
            per part, or parts that overlap.
        """
        self.check_params()
        if len(references) != len(self.parts):
            raise SettingsError(f"{len(self.parts)} parts need {len(self.parts)} references, got {len(references)}")
        self.check_overlap(source.skeleton)
        self.timing_part_ = self.timed_part(source.skeleton)
        self.parts_: list[StyleTransfer] = [settings.fit(source, ref) for settings, ref in
                                            zip(self._part_settings(source.skeleton), references)]
        notes: list[str] = []
        self.retimer_, self.time_map_ = _fit_timing(self._timing_mode(source.skeleton),
                                                    self.parts[self.timing_part_].up, StyledClip(source, self),
                                                    references[self.timing_part_], notes)
        for note in notes:
            warnings.warn(note, MotionStyleWarning, stacklevel=2)
        return self

    def fit_passes(self, skeleton: Skeleton, references: Sequence[Reference]) -> int:
        """How many times :meth:`fit` reads every frame of an input of ``skeleton`` (see
        :meth:`StyleTransfer.fit_passes`): each part's, then the whole body's timing."""
        timed = self.timed_part(skeleton)
        return (sum(part.fit_passes(skeleton, ref) for part, ref in zip(self._part_settings(skeleton), references))
                + 2 * _retimes(self._timing_mode(skeleton), references[timed], self.parts[timed].up))

    def _part_settings(self, skeleton: Skeleton) -> list[StyleTransfer]:
        """Each part as it is fitted on clips of ``skeleton``: the input's timing (one timing for
        the whole body, after), the pelvis tilted by its owner alone, one foot clean-up (the
        first part's that cleans)."""
        owner, cleans = self.root_owner(skeleton), False
        settings = []
        for k, part in enumerate(self.parts):
            fitted = part.clone().set_params(timing="keep")
            if k != owner and fitted.root_mode(skeleton) != "keep":
                fitted.set_params(root="keep")
            if cleans:
                fitted.set_params(feet="off")
            cleans = cleans or fitted.cleans_feet(skeleton)
            settings.append(fitted)
        return settings

    def _timing_mode(self, skeleton: Skeleton) -> str:
        """The whole body's timing: as asked of the part named by ``timing_from``, otherwise the
        timed part's as it would be alone."""
        timed = self.parts[self.timed_part(skeleton)]
        return (timed.timing or DEFAULT_TIMING) if self.timing_from is not None else timed.timing_mode(skeleton)

    def retiming(self) -> tuple[Retimer, TimeMap | None] | None:
        if not hasattr(self, "parts_"):
            raise NotFittedError("call fit(source, references) before using this PartsTransfer")
        return None if self.retimer_ is None else (self.retimer_, self.time_map_)

    def restyler(self, skeleton: Skeleton | None = None) -> Restyler:
        """A :class:`Restyler` applying every fitted part (see :meth:`StyleTransfer.restyler`)."""
        if not hasattr(self, "parts_"):
            raise NotFittedError("call fit(source, references) before using this PartsTransfer")
        skeleton = skeleton or self.parts_[0].skeleton_
        steps = [(m, layout_for(m, skeleton)) for part in self.parts_ for m in part.maps_]
        feet = next((part.feet_ for part in self.parts_ if part.feet_ is not None), None)
        sway = next((part.sway_ for part in self.parts_ if part.sway_ is not None), None)
        legs = next((part.legs_under_pelvis_ for part in self.parts_ if part.legs_under_pelvis_ is not None), None)
        return Restyler(steps, skeleton, feet, sway, legs)


def pelvis_joint(skeleton: Skeleton) -> str:
    """The pelvis (see :attr:`BodyGroups.pelvis`) for ``root="tilt"``.

    Raises
    ------
    SkeletonError
        If the root chain has no rotation channels.
    """
    pelvis = BodyGroups.from_skeleton(skeleton).pelvis
    if pelvis is None:
        raise SkeletonError("root='tilt': the root chain has no rotation channels")
    return pelvis


def _clip_up(clip: ClipSource, up: Any) -> np.ndarray:
    """``up`` if set, else the up axis found from the clip's first :data:`UP_AXIS_FRAMES` frames."""
    if up is not None:
        axis = np.asarray(up, dtype=np.float64)
        return axis / np.linalg.norm(axis)
    first = first_rows(clip, UP_AXIS_FRAMES)
    if first.shape[0] == 0:
        return np.array([0.0, 1.0, 0.0])
    return up_axis(Motion(clip.skeleton, first, clip.frame_time))


def _degenerate(source: Gaussians, reference: Gaussians, min_variance: float, dimensions: int) -> list[str]:
    """Notes on joints that barely move along one of the ``dimensions`` axes they can move along."""
    lam_in, _ = source.eigen()
    lam_ref, _ = reference.eigen()
    names = np.array(source.names)
    low_in, low_ref = lam_in[:, dimensions - 1] < min_variance, lam_ref[:, dimensions - 1] < min_variance
    both, still_in, still_ref = names[low_in & low_ref], names[low_in & ~low_ref], names[low_ref & ~low_in]
    notes = []
    if both.size:  # (fingers and helpers that never move: one note, not two lists)
        notes.append(f"joints barely move along some axis in the input and the reference (variance < "
                     f"{min_variance:g} deg²); the output holds the reference's mean there {quote(both)}")
    if still_in.size:
        notes.append(f"joints barely move along some axis in the input (variance < {min_variance:g} deg²);"
                     f" along it they take the reference's mean {quote(still_in)}")
    if still_ref.size:
        notes.append(f"joints barely move along some axis in the reference; the output holds the"
                     f" reference's mean there {quote(still_ref)}")
    return notes
