"""Style models: one or more reference clips pooled into per-joint distributions, saved to disk.

File format (``.style``, version 1)
-----------------------------------
A NumPy ``.npz`` archive, read with ``allow_pickle=False`` (no code can be loaded from it):

``metadata``
    UTF-8 JSON as a uint8 array: ``{"format": "motionstyle.style", "version": 1,
    "joints": [...], "orders": [...], "n_frames": N, "sources": [...]}``.
Metadata ``frame_time`` (optional) is the first clip's seconds per frame: the acceleration
statistics are per frame of it.

``euler_mean`` (J, 3), ``euler_cov`` (J, 3, 3), ``euler_first`` (J, 3), ``euler_gimbal`` (J,)
    Statistics of the unwrapped Euler angles in each joint's ``orders`` (degrees, ddof=0).
``rotvec_mean`` (J, 3), ``rotvec_cov`` (J, 3, 3), ``rotvec_anchor`` (J, 4)
    Statistics of rotation vectors (degrees) about each joint's mean rotation ``anchor``
    (quaternion x y z w).
``euler_flips`` (J,), optional
    Frames with single-frame Euler flips per joint (a diagnostic).
``euler_jerk_cov`` (J, 3, 3), ``euler_jerk_norm`` (J,), the same for ``rotvec`` and ``tilt``, optional
    Second moment and mean length of the samples' second differences along time (how jerky
    each joint is): the budget of ``jitter="bound"``. Without them the budget is the input's
    own jitter.
``euler_slow_jerk_cov``, ``euler_slow_jerk_norm``, ``euler_fast_jerk_*``, the same for the others, optional
    The same for the samples' slow and fast bands (:mod:`motionstyle.bands`): the budgets of
    ``jitter="band"``. Without them (models saved by earlier versions) the jitter is bounded
    on the whole map.
``tilt_mean`` (1, 3), ``tilt_cov`` (1, 3, 3), ``tilt_anchor`` (1, 4), ``tilt_up`` (1, 3) optional
    The pelvis tilt (for ``--root tilt``), present when metadata ``tilt_joint`` names the
    pelvis: rotation vectors of the root rotation's swing away from the up axis ``tilt_up``.
``parented_mean`` (J, 3), ``parented_cov`` (J, 3, 3), ``parented_anchor`` (J, 4), and their jerks, optional
    The same as ``rotvec`` for each joint's rotation after its parent's (``parent · joint``; the
    joint's own where the parent has no rotation): what a rig that has one joint for the two
    (CMU's ``LHipJoint`` and ``LeftUpLeg``, a third spine joint) sees, so the model aligns onto
    it (:func:`align_model`).
``rest_rotations`` (R, 4), ``rest_translations`` (R, 3), ``rest_posed`` (R, 4), ``rest_spread`` (R,), optional
    The first clip's :class:`~motionstyle.rig.RigRest` for the R joints of its rig (``hierarchy``):
    what aligning the model onto another rig needs of its rest pose and rolls.
``cycles_stance`` (L,), ``cycles_phases`` (2L - 1,), optional
    The style's tempo (:class:`~motionstyle.timing.CycleStats`, for ``timing=``), when metadata
    ``cycles`` is ``{"kind": "steps" or "period", "frequency": Hz, "legs": L}`` (L = 0 for a
    period, which has no arrays): each foot's stance ratio and the stride's event phases, -1
    where unknown. Metadata ``cycles`` is
    ``{"reason": ...}`` when the clips have no clear cycle; a model without the key was saved by
    an earlier version (it keeps the input's timing, with a note).

``sway_tilt_cross`` (1, 3), ``sway_tilt_cov`` (1, 3, 3), optional, with the tilt
    How the pelvis's sway moves with its tilt (:class:`~motionstyle.sway.SwayTiltMoments`): what
    carrying the sway onto a rig whose pelvis frame is tilted against this one needs.

Metadata ``tilt_sway`` is the pelvis's sway (standard deviation in degrees, :mod:`motionstyle.sway`)
and ``hierarchy`` the first clip's BVH hierarchy (its rig: a transfer aligns a model of another
rig onto the input's, as it does a clip); either may be missing in a model saved by an earlier
version.

Each space's arrays are what its :meth:`~motionstyle.spaces.SampleSpace.arrays` gives, prefixed
with the space's name, beside its Gaussians' ``mean`` and ``cov``.

Loading checks the archive's directory before reading any member (only these member names,
each no larger than its shape for the metadata's joint count, 16× the file at most in all),
each array's ``.npy`` header before its data (float64, the expected shape), the format name
and version, every array's presence and finiteness, magnitudes no fit can give, that
covariances are symmetric positive semi-definite and anchors unit quaternions, and that
joint names are unique; anything else is a :class:`ModelError`. Fitting and saving apply
the same checks, so a model that is written can be read.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import struct
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from .bands import FastBand
from .errors import BvhError, InputError, ModelError, MotionStyleWarning, SettingsError, SkeletonError, printable
from .groups import BodyGroups
from .io import atomic_write
from .io.bvh import MAX_ROTATION, parse_hierarchy, read_bvh_from
from .motion import Motion
from .posture import different_content
from .rig import STEADY_DEG, RigAlignment, RigRest
from .root import up_axis
from .rotations import (
    euler_to_quat,
    exp_map_deg,
    log_map_deg,
    quat_apply,
    quat_conjugate,
    quat_multiply,
    quat_to_euler_near,
    swing_twist,
)
from .skeleton import Skeleton, name_problem
from .spaces import SPACES, AngleBlocks, EulerSpace, JointLayout, RotvecSpace, SampleSpace, TiltSpace, make_space, quote
from .stats import Accelerations, Gaussians, SampleStatistics, sqrtm_psd
from .sway import SwayTiltMoments
from .timing import CycleStats, find_cycles

_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])

FORMAT, VERSION = "motionstyle.style", 1
PARENTED = "parented"
"""The statistics of each joint's rotation after its parent's, beside a model's spaces (see the
module docstring): what aligning it onto a rig with fewer joints there needs."""
JERK_BANDS = ("", "slow_", "fast_")
"""Prefixes of the acceleration statistics a space may have: of its samples, of their slow and of
their fast band (:mod:`motionstyle.bands`)."""
OLD_CYCLES = ("the style model has no cycle statistics (it was saved by an earlier version); fit it again "
              "(motionstyle fit) for the style's tempo")
"""Why a model has no cycles when its file predates them."""
_ORDERS = {a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if len({a, b, c}) == 3}

__all__ = ["ModelError", "StyleModel", "align_model", "fit_style_model", "load_reference", "load_style_model",
           "model_poses", "save_style_model"]


@dataclass(frozen=True, eq=False)
class StyleModel:
    """Pooled distributions of a style: per sample space, its fitted anchors and Gaussians.

    Attributes
    ----------
    joints : tuple of str
        Joint names (the ``euler`` and ``rotvec`` spaces hold all of them).
    orders : tuple of str
        Each joint's rotation order in the fitted clips.
    spaces : dict of str to (SampleSpace, Gaussians)
        ``"euler"`` and ``"rotvec"`` for the joints; ``"tilt"`` for the pelvis, if the clips
        have a rotating root chain; :data:`PARENTED` for each joint after its parent (to align
        the model onto another rig). A model aligned onto another rig has only ``"rotvec"`` and
        ``"tilt"``.
    sources : tuple of str
        The clips it was fitted on.
    jerks : dict of str to Accelerations
        Per space, the statistics of the samples' second differences (acceleration), if known.
    cycles : CycleStats or None
        The style's tempo (the clips' cycles pooled), if known; ``cycles_reason`` says why not.
    cycles_reason : str
    sway : float or None
        The pelvis's sway about the up axis within each stride (standard deviation in degrees,
        :mod:`motionstyle.sway`), with the tilt; None when unknown.
    skeleton : Skeleton or None
        The rig of the first clip (its hierarchy is saved), so a transfer can tell whether the
        input is of the same rig; None for a model saved by an earlier version.
    rest : RigRest or None
        The rig's bones as the first clip holds them (:meth:`RigRest.of_clip`), so the model can
        be aligned onto another rig (:func:`align_model`); None for a model saved by an earlier
        version, or one already aligned.
    sway_tilt : SwayTiltMoments or None
        How the sway moves with the pelvis tilt, with the sway (None: not known).
    aligned_from : Skeleton or None
        For a model :func:`align_model` made, the rig it was fitted on (None: a fitted model).
    tilt_reason : str
        Why the model has no pelvis tilt, where it has none and the reason is known.
    frame_time : float or None
        Seconds per frame of the first clip, which the acceleration statistics are per frame of
        (a transfer converts them to the input's); None for a model saved by an earlier version.
    """

    joints: tuple[str, ...]
    orders: tuple[str, ...]
    spaces: dict[str, tuple[SampleSpace, Gaussians]]
    sources: tuple[str, ...] = ()
    jerks: dict[str, Accelerations] = field(default_factory=dict)
    cycles: CycleStats | None = None
    cycles_reason: str = OLD_CYCLES
    sway: float | None = None
    skeleton: Skeleton | None = None
    rest: RigRest | None = None
    sway_tilt: SwayTiltMoments | None = None
    aligned_from: Skeleton | None = None
    tilt_reason: str = ""
    frame_time: float | None = None

    @property
    def n_frames(self) -> int:
        """Frames the model was fitted on."""
        return next(iter(self.spaces.values()))[1].n_frames

    @property
    def pelvis(self) -> str | None:
        """The joint of the pelvis tilt distribution, if the model has one."""
        tilt = self.spaces.get(TiltSpace.name)
        return None if tilt is None else tilt[1].names[0]

    def _entry(self, space: str) -> tuple[SampleSpace, Gaussians]:
        if space not in self.spaces:
            known = ", ".join(self.spaces)
            raise SettingsError(f"this style model has no {space!r} statistics; it has {known}")
        return self.spaces[space]

    def stats(self, space: str) -> Gaussians:
        """The Gaussians in ``space`` (``"euler"``, ``"rotvec"`` or ``"tilt"``).

        Raises
        ------
        SettingsError
            For a space the model does not hold.
        """
        return self._entry(space)[1]

    def space(self, space: str) -> SampleSpace:
        """The fitted sample space ``space`` (see :meth:`stats`)."""
        return self._entry(space)[0]

    def fitted(self, space: str, names: tuple[str, ...], orders: tuple[str, ...],
               up: np.ndarray | None = None) -> tuple[SampleSpace, Gaussians]:
        """The fitted space and Gaussians of the named joints, decoding Euler triples in
        ``orders`` (the input's), with the input's ``up`` axis for the tilt space.

        Raises
        ------
        SettingsError
            For a space the model does not hold.
        SkeletonError
            For an Euler model in other rotation orders than ``orders``, a joint it lacks,
            or a tilt fitted with another up axis.
        """
        fitted_space, gaussians = self._entry(space)
        missing = [n for n in names if n not in gaussians.names]
        if missing:
            raise SkeletonError(f"the style model has no joint {missing[0]!r}")
        rows = [gaussians.names.index(n) for n in names]
        chosen = fitted_space.subset(rows, orders)
        if isinstance(chosen, TiltSpace) and up is not None:
            chosen = chosen.with_up(up)
        return chosen, gaussians.subset(names)

    def jerk(self, space: str, names: tuple[str, ...], band: str = "") -> Accelerations | None:
        """The named joints' accelerations in ``space`` (of its ``"slow"`` or ``"fast"`` band),
        or None if the model has none."""
        found = self.jerks.get(f"{space}_{band}" if band else space)
        return None if found is None else found.subset(names)

    def band_jerks(self, space: str, names: tuple[str, ...]) -> tuple[Accelerations, Accelerations] | None:
        """The named joints' accelerations in the slow and the fast band of ``space``, or None
        (a model saved before they were kept)."""
        slow, fast = self.jerk(space, names, "slow"), self.jerk(space, names, "fast")
        return None if slow is None or fast is None else (slow, fast)


class DisagreementError(ModelError):
    """Clips to pool disagree on some joints (see :data:`DISAGREEMENT`); ``found`` says which."""

    def __init__(self, found: str, remedy: str = "disagreeing='warn'") -> None:
        self.found = found
        super().__init__(f"{found}; pooled, they make a pose neither clip takes. Fit a model per clip, "
                         f"or pool them all the same ({remedy})")


DISAGREEMENT = (30.0, 4.0)
"""Clips disagree on a joint when their mean rotations lie more than 30° apart *and* more than
4 times the joints' spread (RMS over the clips' rotation vectors): pooled, such clips make one
wide Gaussian between two poses that neither clip takes (measured in the README)."""


def fit_style_model(clips: list[Motion], sources: list[str] | tuple[str, ...] = (), *,
                    disagreeing: str = "refuse") -> StyleModel:
    """Pool one or more clips of a style into a :class:`StyleModel`.

    The joints are those with rotation channels in every clip; angles are expressed in the
    first clip's rotation orders. Each space is fitted on all the clips together, as a
    transfer fits it on one (:meth:`~motionstyle.spaces.SampleSpace.fit`).

    Parameters
    ----------
    disagreeing : {"refuse", "warn"}, default "refuse"
        What to do when the clips disagree on some joints (see :data:`DISAGREEMENT`): a
        :class:`ModelError` naming them, or a :class:`MotionStyleWarning` and the pooled model.

    Raises
    ------
    ModelError
        Without clips, if the clips have no joint with rotations in common, if a rotation is
        not finite or beyond ±:data:`~motionstyle.io.bvh.MAX_ROTATION` degrees (the joint,
        clip and frames are named), if the clips disagree (above), or if the statistics are
        not what :func:`load_style_model` accepts: a model is never fitted that could not be used.

    Examples
    --------
    Fit, save, load, and use the model wherever a reference clip is taken:

    >>> import motionstyle as ms, tempfile, pathlib
    >>> neutral, proud = ms.demo_clips()
    >>> model = fit_style_model([proud], sources=["proud_walk.bvh"])
    >>> len(model.joints), model.n_frames, sorted(model.spaces), model.pelvis
    (21, 150, ['euler', 'parented', 'rotvec', 'tilt'], 'Hips')
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "proud.style"
    >>> save_style_model(model, path)
    >>> loaded = load_style_model(path)
    >>> loaded.joints == model.joints, loaded.sources
    (True, ('proud_walk.bvh',))
    >>> from_model = ms.StyleTransfer().fit(neutral, loaded).transform(neutral)
    >>> from_clip = ms.StyleTransfer().fit(neutral, proud).transform(neutral)
    >>> bool((from_model.channels == from_clip.channels).all())
    True
    """
    if disagreeing not in ("refuse", "warn"):
        raise SettingsError(f"disagreeing must be 'refuse' or 'warn', got {disagreeing!r}")
    if not clips:
        raise ModelError("fitting a style model needs at least one clip")
    first = clips[0].skeleton
    names = tuple(n for j, n in enumerate(first.names) if first.has_rotation(j)
                  and all(n in c.skeleton and c.skeleton.has_rotation(c.skeleton.index(n)) for c in clips))
    if not names:
        raise ModelError("the clips have no joint with rotations in common")
    for k, clip in enumerate(clips):
        _check_rotations(clip, names, str(sources[k]) if k < len(sources) else f"clip {k + 1}")
    orders = JointLayout.of(first, names).orders
    fitted = {name: _fit_pooled(make_space(name, orders), clips, names) for name in SPACES}
    fitted[PARENTED] = _fit_pooled(RotvecSpace(orders), clips, names, parented=True)
    labels = [str(sources[k]) if k < len(sources) else f"clip {k + 1}" for k in range(len(clips))]
    root = {first.names[j] for j in BodyGroups.from_skeleton(first).groups["root"]}
    # the root chain's heading is where a take walks, not its style: takes that walk opposite
    # ways agree; the pelvis is compared by its tilt below
    found = _disagreement(fitted[RotvecSpace.name][0], clips, tuple(n for n in names if n not in root), labels)
    pelvis = {BodyGroups.from_skeleton(c.skeleton).pelvis for c in clips}
    ups = {tuple(up_axis(c)) for c in clips}
    pelvis_name = pelvis.pop() if len(pelvis) == 1 else None
    sway, moments = None, None
    if pelvis_name is not None and len(ups) == 1:
        joint = (pelvis_name,)
        tilt_order = JointLayout.of(first, joint).orders
        up = np.array(ups.pop())
        fitted[TiltSpace.name] = _fit_pooled(TiltSpace(tilt_order, up), clips, joint)
        tilt = _disagreement(fitted[TiltSpace.name][0], clips, joint, labels, "tilt of ")
        found = "; ".join(part for part in (found, tilt) if part)
        moments = SwayTiltMoments.pooled([SwayTiltMoments.of_clip(c, pelvis_name, up, fitted[TiltSpace.name][0])
                                          for c in clips])
        sway = moments.spread
    content = different_content(clips, [f"the clip {label}" for label in labels], None)
    found = "; ".join(part for part in (found, content and f"the clips show different content: {content}") if part)
    if found and disagreeing == "refuse":
        raise DisagreementError(found)
    if found:
        warnings.warn(found, MotionStyleWarning, stacklevel=2)
    spaces = {name: (space, stats.gaussians) for name, (space, stats) in fitted.items()}
    jerks = {name: stats.acceleration for name, (_, stats) in fitted.items() if stats.acceleration is not None}
    for name, (_, stats) in fitted.items():
        if stats.bands is not None:
            jerks[f"{name}_slow"], jerks[f"{name}_fast"] = stats.bands
    cycles, reason = pool_cycles(clips)
    model = StyleModel(names, orders, spaces, tuple(str(s) for s in sources), jerks, cycles, reason, sway, first,
                       RigRest.of_clip(clips[0], STEADY_DEG), moments, frame_time=float(clips[0].frame_time))
    _check_arrays(_arrays(model), _meta(model) | {"rig": first}, "the fitted style model")
    return model


def align_model(model: StyleModel, alignment: RigAlignment) -> tuple[StyleModel, list[str]]:
    """``model``, fitted on clips of ``alignment``'s reference rig, as a model of its input rig,
    and notes on what could not be aligned.

    A paired input joint's rotation is a reference joint's between constant rotations
    (:class:`~motionstyle.rig.JointRecipe`: the rest poses' turns, and the reference joints the
    input's rig has no joint for, which must hold still: their means are taken), or a joint's
    after its parent's (:data:`PARENTED`) between constants. Rotation vectors about the mean
    rotation turn with the constant on the right: ``log((L·A·R)⁻¹ · L·q·R) = Rᵀ · log(A⁻¹·q)``,
    so mean, covariance and accelerations move exactly as if the clips had been aligned. The
    pelvis tilt takes the same constants: exact without them (the common case) or with a turn
    about the up axis; otherwise its Gaussian is carried by quadrature and its accelerations by
    the Jacobian at the mean, and the pelvis sway, whose heading gains the tilt's share there, by
    its moments with the tilt (:class:`~motionstyle.sway.SwayTiltMoments`), to first order; a
    left constant that tilts the world leaves the tilt out (noted). The Euler statistics are of
    the other rig's axes and are not kept.

    Raises
    ------
    SkeletonError
        If a paired joint's rotation takes in reference joints that move (more joints of the
        reference's than the model's pairs of joints can stand for), naming them, or if
        ``alignment`` is not from the model's rig.
    """
    theirs, ours = alignment.reference_skeleton_, alignment.input_skeleton_
    if model.skeleton is None or theirs != model.skeleton:
        raise SkeletonError("the alignment is not from the style model's rig: fit it on model.skeleton")
    single_space, single = model.spaces[RotvecSpace.name]
    index = {name: i for i, name in enumerate(model.joints)}
    held_joints: set[str] = set()  # the reference joints taken at their mean rotation

    def held(joints: tuple[int, ...]) -> np.ndarray:
        """The product of these reference joints' local rotations, each at its mean."""
        product = _IDENTITY
        for c in joints:
            i = index.get(theirs.names[c])
            if theirs.has_rotation(c) and i is not None:
                held_joints.add(theirs.names[c])
                product = quat_multiply(product, _anchor(single_space)[i])
        return product

    chosen: list[tuple[int, str, int, np.ndarray, np.ndarray]] = []  # joint, statistics, row, left, right
    for j, recipe in alignment.recipes_.items():
        k = recipe.down[-1]
        if not ours.has_rotation(j) or theirs.names[k] not in index:
            continue
        key = PARENTED if PARENTED in model.spaces and len(recipe.down) >= 2 and not recipe.up else RotvecSpace.name
        before = recipe.down[:-2] if key == PARENTED else recipe.down[:-1]
        left = quat_multiply(quat_multiply(_IDENTITY if recipe.left is None else recipe.left,
                                           quat_conjugate(held(recipe.up))), held(before))
        chosen.append((j, key, index[theirs.names[k]], left, _IDENTITY if recipe.right is None else recipe.right))
    motion = {name: _motion_deg(model, name) for name in held_joints}
    moved = sorted(name for name in held_joints if motion[name] > STEADY_DEG)
    if moved:
        raise SkeletonError("the input's rig has no joint for joints of the style model's rig that move "
                            f"{quote(moved)}, and a model cannot compose them into a neighbour's rotation (a clip "
                            "can): use the clips it was fitted on as the style, or pair the joints in a joint map "
                            "(--map FILE)")
    notes: list[str] = []
    still = sorted(name for name in held_joints if motion[name] > 0.01)
    if still:
        notes.append(f"joints of the style model's rig that the input's rig has no joint for are taken at their mean "
                     f"rotation {quote(f'{n} ({motion[n]:.1f}° RMS)' for n in still)}; their clips would keep that "
                     "motion")
    names = tuple(ours.names[j] for j, *_ in chosen)
    orders = tuple(ours.rotation_order(j) for j, *_ in chosen)
    turns = np.stack([_rotation_matrix(quat_conjugate(right)) for *_, right in chosen])  # Rᵀ
    anchors = np.stack([_positive(quat_multiply(quat_multiply(left, _anchor(model.spaces[key][0])[row]), right))
                        for _, key, row, left, right in chosen])

    keys = {key for _, key, *_ in chosen}

    def rows(of: dict[str, np.ndarray]) -> np.ndarray:
        """Each chosen joint's row of the array of its statistics' key."""
        return np.stack([of[key][row] for _, key, row, *_ in chosen])

    def turned(cov: np.ndarray) -> np.ndarray:
        return turns @ cov @ np.swapaxes(turns, 1, 2)

    space = RotvecSpace(orders)
    space.anchor_ = anchors
    mean = rows({key: model.spaces[key][1].mean for key in keys})
    cov = rows({key: model.spaces[key][1].cov for key in keys})
    gaussians = Gaussians(names, np.einsum("jab,jb->ja", turns, mean), turned(cov), model.n_frames)
    spaces: dict[str, tuple[SampleSpace, Gaussians]] = {RotvecSpace.name: (space, gaussians)}
    jerks: dict[str, Accelerations] = {}
    for band in ("", "_slow", "_fast"):
        found = {key: model.jerks.get(key + band) for key in keys}
        sets = {key: jerk for key, jerk in found.items() if jerk is not None}
        if len(sets) == len(found):
            jerks[RotvecSpace.name + band] = Accelerations(
                names, turned(rows({key: jerk.cov for key, jerk in sets.items()})),
                rows({key: jerk.mean_norm for key, jerk in sets.items()}),
                min(jerk.n_frames for jerk in sets.values()))
    tilt, tilt_reason = _aligned_tilt(model, alignment, held)
    sway = None
    if tilt is not None:
        spaces[TiltSpace.name], tilt_jerks, sway = tilt
        jerks |= tilt_jerks
    aligned = StyleModel(names, orders, spaces, model.sources, jerks, model.cycles, model.cycles_reason, sway, ours,
                         aligned_from=theirs, tilt_reason=tilt_reason, frame_time=model.frame_time)
    return aligned, notes


_CarriedTilt = tuple[tuple[SampleSpace, Gaussians], dict[str, Accelerations], float | None]


def _aligned_tilt(model: StyleModel, alignment: RigAlignment,
                  held: Callable[[tuple[int, ...]], np.ndarray]) -> tuple[_CarriedTilt | None, str]:
    """The model's pelvis tilt, its accelerations and sway for the input's pelvis (see
    :func:`align_model`), or None and why."""
    if model.pelvis is None:
        return None, model.tilt_reason
    theirs, ours = alignment.reference_skeleton_, alignment.input_skeleton_
    space, gaussians = model.spaces[TiltSpace.name]
    pelvis = BodyGroups.from_skeleton(ours).pelvis
    recipe = alignment.recipes_.get(ours.index(pelvis)) if pelvis is not None else None
    if (pelvis is None or recipe is None or theirs.names[recipe.down[-1]] != model.pelvis or recipe.up
            or not ours.has_rotation(recipe.joint)):
        return None, "the style model's pelvis has no partner on the input's rig"
    above = held(recipe.down[:-1])
    moving = [theirs.names[c] for c in recipe.down[:-1] if _motion_deg(model, theirs.names[c]) > STEADY_DEG]
    if moving:
        return None, (f"joints of the style model's rig above its pelvis move {quote(moving)}, and the input's rig "
                      "has no joint for them")
    left = quat_multiply(_IDENTITY if recipe.left is None else recipe.left, above)
    right = _IDENTITY if recipe.right is None else recipe.right
    up = space.up if isinstance(space, TiltSpace) and space.up is not None else None
    anchor = _anchor(space)[0]
    if up is None or np.linalg.norm(swing_twist(left, up)[1][:3]) > 1e-9:
        return None, ("the input's rig turns the style model's pelvis about another axis than its up axis, so its "
                      "tilt cannot be carried over")
    order = ours.rotation_order(recipe.joint)
    tilt_jerks = {key: value for key, value in model.jerks.items() if key.split("_")[0] == TiltSpace.name}
    if np.array_equal(left, _IDENTITY) and np.array_equal(right, _IDENTITY):
        moved = TiltSpace.from_arrays((order,), space.arrays())
        renamed = {key: Accelerations((pelvis,), j.cov, j.mean_norm, j.n_frames) for key, j in tilt_jerks.items()}
        return ((moved, Gaussians((pelvis,), gaussians.mean, gaussians.cov, gaussians.n_frames)), renamed,
                model.sway), ""
    # the tilt after the constants depends on the tilt only (a left turn about the up axis is heading)
    new_anchor = _positive(swing_twist(quat_multiply(anchor, right), up)[1])

    def after(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(twist, tilt) about the up axis of the rotations of tilt samples (n, 3) after ``right``."""
        return swing_twist(quat_multiply(exp_map_deg(anchor[None], v[:, None])[:, 0], right), up)

    def carried(v: np.ndarray) -> np.ndarray:
        """Tilt samples (n, 3) about the model's anchor, as samples about ``new_anchor`` after ``right``."""
        return log_map_deg(new_anchor[None], after(v)[1][:, None])[:, 0]

    # the Gaussian carried by Gauss-Hermite quadrature (3 nodes per axis: exact to degree 5), the
    # accelerations (second differences, small) by the Jacobian at the mean
    mean, cov = gaussians.mean[0], gaussians.cov[0]
    nodes, weights = np.polynomial.hermite_e.hermegauss(3)
    grid = np.stack(np.meshgrid(nodes, nodes, nodes, indexing="ij"), axis=-1).reshape(-1, 3)
    weight = np.prod(np.stack(np.meshgrid(*(weights / weights.sum(),) * 3, indexing="ij"), axis=-1).reshape(-1, 3),
                     axis=1)
    images = carried(mean + grid @ sqrtm_psd(cov).T)
    new_mean = weight @ images
    new_cov = np.einsum("n,na,nb->ab", weight, images - new_mean, images - new_mean)
    step = 1e-3  # degrees: central differences
    jacobian = (carried(mean + step * np.eye(3)) - carried(mean - step * np.eye(3))).T / (2.0 * step)
    moved = TiltSpace.from_arrays((order,), {"anchor": new_anchor[None], "up": up[None]})
    carried_jerks = {}
    for key, jerk in tilt_jerks.items():
        jerk_cov = jacobian @ jerk.cov[0] @ jacobian.T
        scale = np.sqrt(np.trace(jerk_cov) / np.trace(jerk.cov[0])) if np.trace(jerk.cov[0]) > 0 else 1.0
        carried_jerks[key] = Accelerations((pelvis,), jerk_cov[None], jerk.mean_norm * scale, jerk.n_frames)
    sway = model.sway
    if sway is not None and model.sway_tilt is not None:  # the heading gains heading(s · right), s the tilt

        def heading(v: np.ndarray) -> np.ndarray:
            twist = after(v)[0]
            return np.degrees(2.0 * np.arctan2(twist[:, :3] @ up, twist[:, 3]))

        gradient = (heading(mean + step * np.eye(3)) - heading(mean - step * np.eye(3))) / (2.0 * step)
        sway = model.sway_tilt.carried(sway, gradient)
    return ((moved, Gaussians((pelvis,), new_mean[None], new_cov[None], gaussians.n_frames)), carried_jerks, sway), ""


def model_poses(model: StyleModel) -> Motion:
    """Seven poses of ``model`` on its own rig: the mean rotation of every joint, then every joint
    one standard deviation along each principal axis of its rotation vectors, both ways, all
    joints together; the rest's translations, and its rotations on joints without statistics (a
    check of an alignment's posture, as a clip's frames are).

    Raises
    ------
    ModelError
        For a model that keeps no rig and rest (saved by an earlier version).
    """
    if model.skeleton is None or model.rest is None:
        raise ModelError("the style model keeps no rig and rest (it was saved by an earlier version)")
    space, gaussians = model.spaces[RotvecSpace.name]
    values, vectors = np.linalg.eigh(gaussians.cov)
    axes = vectors * np.sqrt(np.clip(values, 0.0, None))[:, None, :]  # (J, 3, 3): principal axes as columns
    offsets = [np.zeros_like(gaussians.mean)] + [sign * axes[:, :, a] for a in range(3) for sign in (1.0, -1.0)]
    samples = gaussians.mean[None] + np.stack(offsets)
    quats = exp_map_deg(_anchor(space), samples)
    skeleton = model.skeleton
    layout = JointLayout.of(skeleton, model.joints)
    rows = np.tile(model.rest.rows(skeleton, np.ones(skeleton.n_joints, dtype=bool)), (len(samples), 1))
    angles = quat_to_euler_near(quats, layout.orders, np.zeros((len(samples), len(model.joints), 3)))
    rows[:, layout.columns.reshape(-1)] = angles.reshape(len(samples), -1)
    return Motion(skeleton, rows, 1.0 / 30.0)


def _motion_deg(model: StyleModel, joint: str) -> float:
    """How far ``joint`` strays from its mean rotation in ``model`` (degrees, RMS; 0 without rotations)."""
    gaussians = model.spaces[RotvecSpace.name][1]
    return float(np.sqrt(np.trace(gaussians.cov[gaussians.names.index(joint)]))) if joint in gaussians.names else 0.0


def _rotation_matrix(q: np.ndarray) -> np.ndarray:
    """The 3×3 matrix of the unit quaternion ``q`` (its columns: the turned axes)."""
    return quat_apply(q, np.eye(3)).T


def _anchor(space: SampleSpace) -> np.ndarray:
    """The mean rotations of a rotation-vector space (a model's ``rotvec``, ``parented`` or ``tilt``)."""
    if not isinstance(space, RotvecSpace):
        raise ModelError(f"the style model's {space.name!r} statistics are not of rotation vectors")
    return space.anchor_


def _positive(q: np.ndarray) -> np.ndarray:
    """``q`` with w ≥ 0, as anchors are kept."""
    return q if q[3] >= 0 else -q


def pool_cycles(clips: list[Motion]) -> tuple[CycleStats | None, str]:
    """The clips' cycles pooled (medians over the clips that have the most common kind), or
    None and why."""
    found = [find_cycles(c) for c in clips]
    stats = [f.stats for f in found if f.stats is not None]
    if not stats:
        return None, "its clips have no clear cycle (" + "; ".join(f.reason for f in found) + ")"
    kinds = [s.kind for s in stats]
    kind = max(set(kinds), key=kinds.count)
    same = [s for s in stats if s.kind == kind and s.stance.size == stats[0].stance.size]
    with warnings.catch_warnings():  # an event no clip shows stays NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        stance = np.nanmedian(np.array([s.stance for s in same]), axis=0) if kind == "steps" else np.zeros(0)
        phases = np.nanmedian(np.array([s.phases for s in same]), axis=0) if kind == "steps" else np.zeros(0)
    return CycleStats(kind, float(np.median([s.frequency for s in same])), stance, phases), ""


def _disagreement(space: SampleSpace, clips: list[Motion], names: tuple[str, ...], labels: list[str],
                  what: str = "") -> str:
    """What the clips disagree on (see :data:`DISAGREEMENT`), or "" if nothing: per joint, the
    largest distance between two clips' mean rotation vectors about the pooled mean rotation;
    ``what`` names the quantity before each joint ("tilt of ")."""
    if len(clips) < 2:
        return ""
    per_clip = [space.gaussians([JointLayout.of(c.skeleton, names).angle_blocks(c, space.orders)], names)
                for c in clips]
    means = np.stack([g.mean for g in per_clip])  # (clips, joints, 3)
    spread = np.sqrt(np.mean([np.trace(g.cov, axis1=1, axis2=2) for g in per_clip], axis=0))
    gaps = np.linalg.norm(means[:, None] - means[None], axis=-1)  # (clips, clips, joints)
    widest = gaps.reshape(-1, len(names)).max(axis=0)
    degrees, ratio = DISAGREEMENT
    bad = np.flatnonzero((widest > degrees) & (widest > ratio * np.maximum(spread, 1e-9)))
    if not bad.size:
        return ""
    worst = bad[np.argsort(widest[bad])[::-1]]
    pairs = [np.unravel_index(int(np.argmax(gaps[..., j])), gaps.shape[:2]) for j in worst[:1]]
    a, b = pairs[0]
    listed = ", ".join(f"{what}{names[j]} {widest[j]:.0f}°" for j in worst[:6]) + (", ..." if bad.size > 6 else "")
    return (f"the clips disagree on {bad.size} joint(s) ({listed} apart, against a spread of "
            f"{spread[worst[0]]:.0f}°; most between {labels[a]} and {labels[b]})")


def _check_rotations(clip: Motion, names: tuple[str, ...], source: str) -> None:
    """Refuse rotations no statistics can be made of: NaN, infinite, beyond ±MAX_ROTATION."""
    skeleton = clip.skeleton
    for name in names:
        values = clip.channels[:, skeleton.rotation_index[skeleton.index(name)]]
        bad = ~(np.abs(values) <= MAX_ROTATION).all(axis=1)
        if bad.any():
            frames = np.flatnonzero(bad) + 1
            raise ModelError(f"{printable(source, 200)}: joint '{printable(name, 60)}' has rotations that are not "
                             f"finite or beyond ±{MAX_ROTATION:,.0f} degrees in frames {frames[0]}-{frames[-1]} "
                             f"({frames.size} frames); no style model can be fitted on them")


def _fit_pooled(space: SampleSpace, clips: list[Motion], names: tuple[str, ...],
                parented: bool = False) -> tuple[SampleSpace, SampleStatistics]:
    """``space`` fitted on the named joints of all ``clips`` and their statistics (of each joint
    after its parent, :data:`PARENTED`, if ``parented``)."""
    blocks = [_parented_blocks(c, names, space.orders) if parented
              else JointLayout.of(c.skeleton, names).angle_blocks(c, space.orders) for c in clips]
    space.fit(blocks)
    return space, space.statistics(blocks, names, [FastBand.design(c.frame_time) for c in clips])


def _parented_blocks(clip: Motion, names: tuple[str, ...], orders: tuple[str, ...]) -> AngleBlocks:
    """The named joints' rotations after their parents' (``parent · joint``; the joint's own
    where the parent has no rotation), as Euler triples in ``orders`` nearest the joint's own."""
    skeleton = clip.skeleton
    own = JointLayout.of(skeleton, names)
    parents = [int(skeleton.parents[skeleton.index(n)]) for n in names]
    rotating = sorted({p for p in parents if p >= 0 and skeleton.has_rotation(p)})
    above = JointLayout.of(skeleton, [skeleton.names[p] for p in rotating])
    slot = [rotating.index(p) if p in rotating else len(rotating) for p in parents]  # the last: the identity

    def blocks() -> Iterator[np.ndarray]:
        angles = own.angles(clip.channels, orders)
        parent = np.concatenate([euler_to_quat(above.angles(clip.channels), above.orders),
                                 np.broadcast_to(_IDENTITY, (clip.n_frames, 1, 4))], axis=1)
        yield quat_to_euler_near(quat_multiply(parent[:, slot], euler_to_quat(angles, orders)), orders, angles)

    return blocks


def _meta(model: StyleModel) -> dict:
    tilt = model.spaces.get(TiltSpace.name)
    return {"format": FORMAT, "version": VERSION, "joints": list(model.joints), "orders": list(model.orders),
            "n_frames": model.n_frames, "sources": list(model.sources),
            "tilt_joint": None if tilt is None else tilt[1].names[0],
            "tilt_order": None if tilt is None else tilt[0].orders[0],
            "tilt_sway": model.sway, "frame_time": model.frame_time,
            "hierarchy": None if model.skeleton is None else model.skeleton.to_hierarchy_text(),
            "cycles": ({"reason": model.cycles_reason} if model.cycles is None else
                       {"kind": model.cycles.kind, "frequency": model.cycles.frequency,
                        "legs": int(model.cycles.stance.size)})}


def _arrays(model: StyleModel) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    for name, (space, gaussians) in model.spaces.items():
        arrays |= {f"{name}_mean": gaussians.mean, f"{name}_cov": gaussians.cov}
        arrays |= {f"{name}_{key}": np.asarray(value) for key, value in space.arrays().items()}
    for name, jerk in model.jerks.items():
        arrays |= {f"{name}_jerk_cov": jerk.cov, f"{name}_jerk_norm": jerk.mean_norm}
    if model.rest is not None:
        arrays |= {f"rest_{key}": np.asarray(getattr(model.rest, key), dtype=np.float64) for key in _REST}
    if model.sway_tilt is not None:
        arrays |= {"sway_tilt_cross": model.sway_tilt.cross[None], "sway_tilt_cov": model.sway_tilt.cov[None]}
    if model.cycles is not None and model.cycles.kind == "steps":  # unknown (NaN) as -1: a model's arrays are finite
        arrays |= {f"cycles_{key}": np.nan_to_num(np.asarray(value, dtype=np.float64), nan=-1.0)
                   for key, value in (("stance", model.cycles.stance), ("phases", model.cycles.phases))}
    return arrays


def save_style_model(model: StyleModel, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write ``model`` as a versioned ``.npz`` (atomic; no pickle).

    Raises
    ------
    ModelError
        If the model holds what :func:`load_style_model` would refuse (nothing is written).
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    """
    if model.aligned_from is not None:
        raise ModelError("this style model was aligned onto another rig (align_model): save the model it was "
                         "aligned from, which aligns onto any rig")
    meta, arrays = _meta(model), _arrays(model)
    _check_arrays(arrays, meta | {"rig": model.skeleton}, "the style model")
    arrays["metadata"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_write(path, overwrite=overwrite) as handle:
        np.savez(handle, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle


# ---------------------------------------------------------------------------- loading
MAX_MODEL_BYTES = 256 << 20
"""Largest style model read from a pipe (a regular file is bounded by its archive checks)."""
_MAX_METADATA = 16 << 20
_NPY_HEADER = 4096  # an .npy member's header, at most (np.savez writes 128 bytes)
_MAX_N_FRAMES = 1 << 53
_MAX_HIERARCHY = 1 << 20  # characters: 10,000 joints
_REST = ("rotations", "translations", "posed", "spread")
"""The :class:`~motionstyle.rig.RigRest` attributes a model saves as ``rest_*`` arrays."""
_ARRAYS = {"euler_mean", "euler_cov", "euler_first", "euler_gimbal", "euler_flips", "rotvec_mean", "rotvec_cov",
           "rotvec_anchor", "parented_mean", "parented_cov", "parented_anchor", "tilt_mean", "tilt_cov", "tilt_anchor",
           "tilt_up", "cycles_stance", "cycles_phases", "sway_tilt_cross", "sway_tilt_cov"} | {
    f"rest_{key}" for key in _REST} | {
    f"{space}_{band}jerk_{kind}" for space in ("euler", "rotvec", PARENTED, "tilt") for band in JERK_BANDS
    for kind in ("cov", "norm")}
_MEMBERS = {f"{key}.npy" for key in _ARRAYS | {"metadata"}}
# what any fit gives, with a wide margin (the Euler statistics of unwrapped angles can exceed a turn)
_MAX_MEAN, _MAX_COV = 1e9, 1e18


def load_style_model(path: str | os.PathLike[str]) -> StyleModel:
    """Read and validate a style model written by :func:`save_style_model`.

    The archive's directory is checked before any member is read (member names and count,
    and each member's declared size against the metadata's joint count), each array's header
    (dtype float64, shape) before its data: a forged or compressed-bomb archive costs no
    more memory than the model it claims to be.

    Raises
    ------
    ModelError
        For anything but a complete, consistent model of a known version.
    """
    try:
        handle = open(path, "rb")
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with handle:
        return _load_model(handle, path, b"")


def _load_model(handle: BinaryIO, path: str | os.PathLike[str], head: bytes) -> StyleModel:
    """The model in ``handle`` (``head``: bytes already read from its start)."""
    try:
        regular = stat.S_ISREG(os.fstat(handle.fileno()).st_mode)
        if regular:
            handle.seek(0)
            archive: BinaryIO = handle
        else:  # a pipe: read it once, bounded
            parts, total = [head], len(head)
            while more := handle.read(1 << 20):
                parts.append(more)
                total += len(more)
                if total > MAX_MODEL_BYTES:
                    raise ModelError(f"{path}: more than {MAX_MODEL_BYTES >> 20} MiB, not a style model")
            archive = io.BytesIO(b"".join(parts))
        size = archive.seek(0, io.SEEK_END)
        archive.seek(0)
        if not zipfile.is_zipfile(archive):
            raise ModelError(f"{path}: not a motionstyle style model (not an .npz archive)")
        _check_zip_end(archive, size, path)
        archive.seek(0)
        with zipfile.ZipFile(archive) as zf:
            arrays, meta = _read_members(zf, size, path)
    except ModelError:
        raise
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, TypeError, zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, zlib.error,
            NotImplementedError, RuntimeError, struct.error, KeyError) as exc:
        reason = printable(str(exc), 200)
        raise ModelError(f"{path}: damaged style model ({exc.__class__.__name__}: {reason})") from None
    _check_arrays(arrays, meta, str(path))
    names, orders, n_frames = tuple(meta["joints"]), tuple(meta["orders"]), meta["n_frames"]

    def entry(name: str, cls: type[SampleSpace], joints: tuple[str, ...], joint_orders: tuple[str, ...]):
        own = {k[len(name) + 1:]: v for k, v in arrays.items() if k.startswith(f"{name}_")}
        gaussians = Gaussians(joints, own.pop("mean"), own.pop("cov"), n_frames)
        for band in JERK_BANDS:
            jerk, norm = own.pop(f"{band}jerk_cov", None), own.pop(f"{band}jerk_norm", None)
            if jerk is not None and norm is not None:  # both or neither (_check_arrays)
                jerks[f"{name}_{band[:-1]}" if band else name] = Accelerations(joints, jerk, norm, max(n_frames - 2, 1))
        return cls.from_arrays(joint_orders, own), gaussians

    jerks: dict[str, Accelerations] = {}
    spaces = {"euler": entry("euler", EulerSpace, names, orders), "rotvec": entry("rotvec", RotvecSpace, names, orders)}
    if "parented_mean" in arrays:
        spaces[PARENTED] = entry(PARENTED, RotvecSpace, names, orders)
    if meta.get("tilt_joint") is not None:
        spaces["tilt"] = entry("tilt", TiltSpace, (meta["tilt_joint"],), (meta["tilt_order"],))
    cycles, reason = _cycles_of(meta, arrays)
    rest = RigRest(*(arrays[f"rest_{key}"] for key in _REST)) if "rest_rotations" in arrays else None
    moments = (SwayTiltMoments(meta["tilt_sway"], arrays["sway_tilt_cross"][0], arrays["sway_tilt_cov"][0], n_frames)
               if "sway_tilt_cross" in arrays and meta.get("tilt_sway") is not None else None)
    return StyleModel(names, orders, spaces, tuple(meta["sources"]), jerks, cycles, reason, meta.get("tilt_sway"),
                      meta.get("rig"), rest, moments, frame_time=meta.get("frame_time"))


def _cycles_of(meta: dict, arrays: dict[str, np.ndarray]) -> tuple[CycleStats | None, str]:
    """A loaded model's cycle statistics (checked by :func:`_metadata` and :func:`_check_arrays`)."""
    cycles = meta.get("cycles")
    if cycles is None:
        return None, OLD_CYCLES
    if "reason" in cycles:
        return None, cycles["reason"]
    if cycles["kind"] != "steps":
        return CycleStats(cycles["kind"], cycles["frequency"], np.zeros(0), np.zeros(0)), ""
    stance, phases = (np.where(arrays[key] < 0, np.nan, arrays[key]) for key in ("cycles_stance", "cycles_phases"))
    return CycleStats(cycles["kind"], cycles["frequency"], stance, phases), ""


def _check_zip_end(archive: BinaryIO, size: int, path) -> None:
    """Refuse a central directory with more entries or bytes than a style model has, before
    :mod:`zipfile` reads it (a zip64 directory, for more than 65,535 entries or 4 GiB, too)."""
    tail = min(size, 22 + 0xFFFF)
    archive.seek(size - tail)
    data = archive.read(tail)
    end = data.rfind(b"PK\x05\x06")
    if end < 0 or len(data) - end < 22:
        raise ModelError(f"{path}: damaged style model (no zip directory)")
    entries, directory = struct.unpack("<HI", data[end + 10 : end + 16])
    if entries > 64 or directory > 64 << 10:  # a model has 48 members at most, of short names
        raise ModelError(f"{path}: not a motionstyle style model (an archive of {entries} entries, "
                         f"{directory} bytes of directory)")


def _read_members(zf: zipfile.ZipFile, size: int, path) -> tuple[dict[str, np.ndarray], dict]:
    infos = zf.infolist()
    names = [info.filename for info in infos]
    unknown = sorted(set(names) - _MEMBERS)
    if unknown:
        raise ModelError(f"{path}: not a motionstyle style model (unknown member '{printable(unknown[0], 60)}')")
    if len(set(names)) != len(names):
        raise ModelError(f"{path}: damaged style model (a member appears twice)")
    by_key = {info.filename[:-4]: info for info in infos}
    if "metadata" not in by_key:
        raise ModelError(f"{path}: missing metadata")
    if by_key["metadata"].file_size > _MAX_METADATA + _NPY_HEADER:
        raise ModelError(f"{path}: metadata of {by_key['metadata'].file_size} bytes, more than a style model has")
    raw = _read_npy(zf, by_key["metadata"], "metadata", None, "u", 1, path)
    meta = _metadata(raw, path)
    shapes = _shapes(len(meta["joints"]), meta)
    declared = 0
    for key, info in by_key.items():
        if key == "metadata":
            continue
        if key not in shapes:
            raise ModelError(f"{path}: unexpected array {key!r}")
        most = _NPY_HEADER + 8 * math.prod(shapes[key][0])
        if info.file_size > most:
            raise ModelError(f"{path}: array {key!r} declares {info.file_size} bytes, more than its shape "
                             f"{shapes[key][0]} needs ({most})")
        declared += info.file_size
    if declared > max(64 << 20, 16 * size):
        raise ModelError(f"{path}: damaged style model ({declared} bytes when unpacked from {size})")
    arrays = {key: _read_npy(zf, info, key, shapes[key][0], shapes[key][1], 8, path)
              for key, info in by_key.items() if key != "metadata"}
    return arrays, meta


def _shapes(n: int, meta: dict) -> dict[str, tuple[tuple[int, ...], str]]:
    """Shape and dtype kinds of every array a model of ``n`` joints may hold."""
    shapes = {"euler_mean": (n, 3), "euler_cov": (n, 3, 3), "euler_first": (n, 3), "euler_gimbal": (n,),
              "rotvec_mean": (n, 3), "rotvec_cov": (n, 3, 3), "rotvec_anchor": (n, 4), "euler_flips": (n,),
              "parented_mean": (n, 3), "parented_cov": (n, 3, 3), "parented_anchor": (n, 4), "tilt_up": (1, 3)}
    shapes |= {f"{space}_{band}jerk_{kind}": (n, 3, 3) if kind == "cov" else (n,)
               for space in ("euler", "rotvec", PARENTED) for band in JERK_BANDS for kind in ("cov", "norm")}
    rig = meta.get("rig")
    if rig is not None:
        r = rig.n_joints
        shapes |= {"rest_rotations": (r, 4), "rest_translations": (r, 3), "rest_posed": (r, 4), "rest_spread": (r,)}
    if meta.get("tilt_joint") is not None:
        shapes |= {"tilt_mean": (1, 3), "tilt_cov": (1, 3, 3), "tilt_anchor": (1, 4), "sway_tilt_cross": (1, 3),
                   "sway_tilt_cov": (1, 3, 3)}
        shapes |= {f"tilt_{band}jerk_{kind}": (1, 3, 3) if kind == "cov" else (1,)
                   for band in JERK_BANDS for kind in ("cov", "norm")}
    legs = _cycle_legs(meta)
    if legs is not None:
        shapes |= {"cycles_stance": (legs,), "cycles_phases": (2 * legs - 1,)}
    return {key: (shape, "fi" if key == "euler_flips" else "f") for key, shape in shapes.items()}


def _read_npy(zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, shape: tuple[int, ...] | None, kinds: str,
              itemsize: int, path) -> np.ndarray:
    """One ``.npy`` member: its header checked (dtype kind and size, ``shape``; None: one
    dimension) before its data is read."""
    with zf.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            found, fortran, dtype = np.lib.format.read_array_header_1_0(member, max_header_size=_NPY_HEADER)
        elif version == (2, 0):
            found, fortran, dtype = np.lib.format.read_array_header_2_0(member, max_header_size=_NPY_HEADER)
        else:
            raise ModelError(f"{path}: array {key!r} has an unknown .npy version {version}")
        if (dtype.kind not in kinds or dtype.itemsize != itemsize or dtype.fields is not None
                or dtype.subdtype is not None or (shape is not None and found != shape)
                or (shape is None and (len(found) != 1 or found[0] > _MAX_METADATA))):
            expected = "float64" if "f" in kinds else "bytes"
            raise ModelError(f"{path}: array {key!r} has shape {found} {dtype}, expected {shape or '(n,)'} {expected}")
        count = math.prod(found)
        data = member.read(count * itemsize)
        if len(data) != count * itemsize or member.read(1):
            raise ModelError(f"{path}: array {key!r} is truncated or has trailing data")
    array = np.frombuffer(data, dtype=dtype).reshape(found, order="F" if fortran else "C")
    return array.astype(array.dtype.newbyteorder("="))


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict, where: str) -> None:
    """What loading requires of a model's arrays, naming the first joint that fails."""
    names = list(meta["joints"])
    shapes = _shapes(len(names), meta)
    required = {"euler_mean", "euler_cov", "euler_first", "euler_gimbal", "rotvec_mean", "rotvec_cov", "rotvec_anchor"}
    if meta.get("tilt_joint") is not None:
        required |= {"tilt_mean", "tilt_cov", "tilt_anchor"}
    if _cycle_legs(meta) is not None:
        required |= {"cycles_stance", "cycles_phases"}
    for key in sorted(required - set(arrays)):
        raise ModelError(f"{where}: missing array {key!r}")
    for group in ([f"rest_{key}" for key in _REST], ["parented_mean", "parented_cov", "parented_anchor"],
                  ["sway_tilt_cross", "sway_tilt_cov"]):
        if any(key in arrays for key in group):  # all of a group or none
            for key in group:
                if key not in arrays:
                    raise ModelError(f"{where}: missing array {key!r}")
    if "parented_mean" in arrays:  # the same acceleration statistics as the joints' own
        for band in JERK_BANDS:
            own, after = f"rotvec_{band}jerk_cov", f"{PARENTED}_{band}jerk_cov"
            if (own in arrays) != (after in arrays):
                present, absent = (own, after) if own in arrays else (after, own)
                raise ModelError(f"{where}: array {present!r} comes without {absent!r}")
    for space in ("euler", "rotvec", PARENTED, "tilt"):  # the jitter statistics come as a pair or not at all
        for band in JERK_BANDS:
            moment, length = f"{space}_{band}jerk_cov", f"{space}_{band}jerk_norm"
            if (moment in arrays) != (length in arrays):
                present, absent = (moment, length) if moment in arrays else (length, moment)
                raise ModelError(f"{where}: array {present!r} comes without {absent!r}")
    for key, value in arrays.items():
        shape, kinds = shapes.get(key, (None, "f"))
        if value.shape != shape or value.dtype.kind not in kinds:
            raise ModelError(f"{where}: array {key!r} has shape {value.shape} {value.dtype}, expected {shape} float")
    rig_names = list(meta["rig"].names) if meta.get("rig") is not None else []
    joint_of = {key: (names if not key.startswith(("tilt_", "sway_", "rest_")) else rig_names
                      if key.startswith("rest_") else [meta.get("tilt_joint")]) for key in arrays}
    joint_of |= {key: [f"cycle statistic {k + 1}" for k in range(arrays[key].size)]
                 for key in arrays if key.startswith("cycles_")}

    def refuse(key: str, bad: np.ndarray, problem: str) -> None:
        rows = np.flatnonzero(bad.reshape(bad.shape[0], -1).any(axis=1))
        if rows.size:
            joint = joint_of[key][rows[0]] if key != "tilt_up" else "the up axis"
            raise ModelError(f"{where}: array {key!r} {problem} (joint '{printable(str(joint), 60)}')")

    for key, value in arrays.items():
        refuse(key, ~np.isfinite(value), "has NaN or infinite values")
    for key, value in arrays.items():
        if key.endswith(("_mean", "_first", "_cross")):
            refuse(key, np.abs(value) > _MAX_MEAN, f"has values beyond ±{_MAX_MEAN:g}")
        elif key.endswith("_cov"):
            refuse(key, np.abs(value) > _MAX_COV, f"has values beyond ±{_MAX_COV:g}")
            scale = np.maximum(1.0, np.abs(value).max(axis=(1, 2)))[:, None, None]
            asymmetric = np.abs(value - value.transpose(0, 2, 1)) > 1e-9 * scale
            negative = np.linalg.eigvalsh(value).min(axis=1) < -1e-9 * scale[:, 0, 0]
            refuse(key, asymmetric.any(axis=(1, 2)) | negative,
                   "is not a covariance (symmetric, positive semi-definite)")
        elif key.endswith("_anchor") or key in ("rest_rotations", "rest_posed"):
            refuse(key, ~(np.abs(_norms(value) - 1) <= 1e-6), "holds non-unit quaternions")
        elif key == "rest_translations":
            refuse(key, np.abs(value) > _MAX_MEAN, f"has values beyond ±{_MAX_MEAN:g}")
        elif key == "rest_spread":
            refuse(key, (value < 0) | (value > 180), "holds angles outside 0..180 degrees")
        elif key == "tilt_up":
            refuse(key, ~(np.abs(_norms(value) - 1) <= 1e-6), "is not a unit vector")
        elif key.endswith("_jerk_norm"):
            cov = arrays[key.replace("_norm", "_cov")]
            # a mean length is at most the root-mean-square length
            refuse(key, (value < 0) | (value > np.sqrt(np.abs(np.trace(cov, axis1=1, axis2=2))) * (1 + 1e-9) + 1e-12),
                   "holds lengths no acceleration statistics can give")
        elif key == "euler_gimbal":
            refuse(key, (value < 0) | (value > 1), "holds fractions outside 0..1")
        elif key == "euler_flips":
            refuse(key, (value < 0) | (value > meta["n_frames"]), "holds flip counts outside 0..n_frames")
        elif key.startswith("cycles_"):
            refuse(key, ((value < 0) | (value > 1)) & (value != -1), "holds shares outside 0..1 (or -1, unknown)")
    rig = meta.get("rig")
    if rig is not None:
        _check_rig(arrays, meta, rig, refuse, where)


def _check_rig(arrays: dict[str, np.ndarray], meta: dict, rig: Skeleton, refuse: Callable[..., None],
               where: str) -> None:
    """What a model's rig and rest must agree on: its joints' rotation orders, the OFFSETs of the
    joints without position channels, no rest rotation where a joint has none."""
    for name, order in zip(meta["joints"], meta["orders"]):
        j = rig.index(name)
        own = rig.rotation_order(j) if rig.has_rotation(j) else "none"
        if own != order:
            raise ModelError(f"{where}: joint '{printable(name, 60)}' has rotation order {order}, its rig {own}")
    if "rest_translations" not in arrays:
        return
    offsets = np.asarray(rig.offsets, dtype=np.float64)
    fixed = np.array([len(rig.position_axes(j)) != 3 for j in range(rig.n_joints)])
    scale = max(1.0, float(np.abs(offsets).max(initial=0.0)))
    refuse("rest_translations", fixed[:, None] & (np.abs(arrays["rest_translations"] - offsets) > 1e-9 * scale),
           "does not hold its rig's OFFSETs")
    still = np.array([not rig.has_rotation(j) for j in range(rig.n_joints)])
    for key in ("rest_rotations", "rest_posed"):
        refuse(key, still[:, None] & (np.abs(arrays[key] - _IDENTITY) > 1e-12), "turns a joint its rig cannot turn")


def _metadata(raw: np.ndarray, path) -> dict:
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSON errors, 5,000-digit numbers, nesting
        raise ModelError(f"{path}: corrupt metadata ({exc.__class__.__name__}: {printable(str(exc), 120)})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelError(f"{path}: not a motionstyle style model")
    if meta.get("version") != VERSION:
        raise ModelError(f"{path}: style model version {printable(repr(meta.get('version')), 40)}, "
                         f"this motionstyle reads {VERSION}")
    names, orders, n_frames = meta.get("joints"), meta.get("orders"), meta.get("n_frames")
    if (not isinstance(names, list) or not names or not all(isinstance(x, str) and x for x in names)
            or len(set(names)) != len(names)):
        raise ModelError(f"{path}: joint names must be a non-empty list of unique strings")
    problem = next(filter(None, map(name_problem, names)), None)
    if problem:
        raise ModelError(f"{path}: a joint name {problem}")
    if (not isinstance(orders, list) or len(orders) != len(names)
            or not all(isinstance(o, str) and o in _ORDERS for o in orders)):
        raise ModelError(f"{path}: one rotation order (like 'ZXY') per joint is required")
    if not isinstance(n_frames, int) or isinstance(n_frames, bool) or not 1 <= n_frames <= _MAX_N_FRAMES:
        raise ModelError(f"{path}: n_frames must be a positive integer (at most 2**53)")
    sources = meta.get("sources", [])
    if not isinstance(sources, list) or not all(isinstance(s, str) for s in sources):
        raise ModelError(f"{path}: sources must be a list of strings")
    meta["sources"] = sources
    cycles = meta.get("cycles")
    if cycles is not None and not (isinstance(cycles, dict) and (
            (set(cycles) == {"reason"} and isinstance(cycles["reason"], str))
            or (set(cycles) == {"kind", "frequency", "legs"} and cycles["kind"] in ("steps", "period")
                and isinstance(cycles["frequency"], (int, float)) and not isinstance(cycles["frequency"], bool)
                and 1e-6 < cycles["frequency"] < 1e6 and isinstance(cycles["legs"], int)
                and not isinstance(cycles["legs"], bool) and 0 <= cycles["legs"] <= 64
                and (cycles["legs"] >= 1) == (cycles["kind"] == "steps")))):
        raise ModelError(f"{path}: cycles must be {{\"kind\": \"steps\" or \"period\", \"frequency\": Hz, "
                         "\"legs\": count}} or {\"reason\": text}")
    tilt_joint, tilt_order = meta.get("tilt_joint"), meta.get("tilt_order")
    if tilt_joint is not None and (not isinstance(tilt_joint, str) or not tilt_joint or name_problem(tilt_joint)
                                   or not isinstance(tilt_order, str) or tilt_order not in _ORDERS):
        raise ModelError(f"{path}: tilt_joint must be a joint name with a tilt_order")
    sway = meta.get("tilt_sway")
    if sway is not None and (tilt_joint is None or isinstance(sway, bool) or not isinstance(sway, (int, float))
                             or not 0.0 <= sway < 360.0):
        raise ModelError(f"{path}: tilt_sway must be the pelvis sway in degrees (0 to 360), with a tilt_joint")
    frame_time = meta.get("frame_time")
    if frame_time is not None and (isinstance(frame_time, bool) or not isinstance(frame_time, (int, float))
                                   or not 1e-6 <= frame_time <= 60.0):
        raise ModelError(f"{path}: frame_time must be the clips' seconds per frame (1e-6 to 60)")
    meta["rig"] = _rig(meta.get("hierarchy"), names, path)
    return meta


def _rig(hierarchy: object, names: list[str], path) -> Skeleton | None:
    """The rig a model's metadata saves (its BVH hierarchy), checked as a BVH file's is."""
    if hierarchy is None:
        return None
    if not isinstance(hierarchy, str) or len(hierarchy) > _MAX_HIERARCHY:
        raise ModelError(f"{path}: hierarchy must be a BVH hierarchy text (at most {_MAX_HIERARCHY} characters)")
    try:
        skeleton = parse_hierarchy(hierarchy, f"{path} (its rig)")
    except BvhError as exc:
        raise ModelError(str(exc)) from None
    missing = [n for n in names if n not in skeleton]
    if missing:
        raise ModelError(f"{path}: its rig has no joint {printable(missing[0], 60)!r} of the model")
    return skeleton


def _cycle_legs(meta: dict) -> int | None:
    """The feet of a model's cycle statistics of steps, None if it has none."""
    cycles = meta.get("cycles")
    return cycles["legs"] if isinstance(cycles, dict) and cycles.get("kind") == "steps" else None


def load_reference(path: str | os.PathLike[str]) -> Motion | StyleModel:
    """A ``--style`` argument: a BVH clip, or a saved style model (told apart by content).

    The file is opened once, so ``--style <(cat proud.bvh)`` works too.
    """
    try:
        handle = open(path, "rb")
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with handle:
        try:
            magic = handle.read(4)
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if magic == b"PK\x03\x04" or Path(path).suffix.lower() in (".style", ".npz"):
            return _load_model(handle, path, magic)
        return read_bvh_from(handle, path, magic)


def _norms(rows: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row; a forged huge value gives inf, not an overflow warning."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.linalg.norm(rows, axis=1)
