"""Style transfer maps: fit offline on two clips, apply per frame as an affine map.

For each joint the Euler triples of all frames are samples of a 3-D Gaussian; the map
``x' = matrix_ @ x + offset_`` sends the input clip's Gaussian onto the reference's
(Kilias & Mousas 2017, Eq. 2)::

    x' = μ_ref + U_ref · Λ_ref^½ · Λ_in^-½ · U_inᵀ · (x − μ_in)

Conventions and choices where the paper is silent
--------------------------------------------------
* Angles are unwrapped along time before any statistic; a clip transformed later is moved
  by whole turns so that its first frame lies within 180° of the fitted input's first frame
  (the branch the map was fitted on).
* Eigen-axes are paired by sorting eigenvalues in descending order (the paper's pairing).
  Each reference axis is then oriented to agree with its paired input axis
  (``u_ref · u_in ≥ 0``): of all sign choices this keeps the map's rotation part closest to
  the identity, so motion is not mirrored (knees keep bending forwards).
* Input eigenvalues below ``min_variance`` (deg²) are raised to it before ``Λ_in^-½``: a
  joint that does not move in the input stays at the reference's mean pose instead of
  producing inf/NaN. Reference eigenvalues need no floor (√0 = 0): a joint that never
  moves in the reference is held at the reference's mean. Both cases emit a warning.
* Reference angles in another rotation order than the input's are first re-expressed in
  the input's order (same rotations, other Euler numbers).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from .errors import MotionStyleWarning, NotFittedError, SettingsError, SkeletonError
from .fk import up_axis
from .groups import BodyGroups
from .maps import MAPS
from .model import StyleModel
from .motion import Motion
from .rotations import (
    euler_flip_frames,
    euler_to_quat,
    exp_map_deg,
    log_map_deg,
    quat_multiply,
    quat_to_euler_near,
    slerp_quat,
    swing_twist,
    unwrap_chunks,
    unwrap_deg,
)
from .skeleton import Skeleton
from .stats import SPACES, JointStats, tilt_stats

ROOT_MODES = ("keep", "tilt", "full")
DEFAULT_METHOD, DEFAULT_SPACE = "mk", "rotvec"  # chosen by benchmarks/quality.py (README)
_BLOCK = 4096  # frames per block in transform(): the working set of unwrap + map stays in cache


def apply_affine(angles_deg: np.ndarray, matrix: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``matrix[j] @ x[f, j] + offset[j]`` for every frame and joint, shape (n_frames, n_joints, 3)."""
    n_frames, n_joints, _ = angles_deg.shape
    columns = np.arange(3 * n_joints).reshape(n_joints, 3)
    flat = np.asfortranarray(angles_deg.reshape(n_frames, 3 * n_joints))
    out = np.empty_like(flat, order="F")
    affine_into(flat, matrix, offset, out, columns)
    return out.reshape(n_frames, n_joints, 3)


def affine_into(
    angles: np.ndarray, matrix: np.ndarray, offset: np.ndarray, out: np.ndarray, out_columns: np.ndarray
) -> None:
    """Write ``matrix[j] @ angles[:, 3j:3j+3] + offset[j]`` into ``out[:, out_columns[j]]``.

    The hot loop of :meth:`StyleTransfer.transform`: per joint and output axis, three
    scaled column additions over all frames, ``((x0·m0 + b) + x1·m1) + x2·m2``; on
    column-major arrays (what :func:`~motionstyle.io.read_bvh` returns) every operand is a
    contiguous column. :class:`~motionstyle.stream.StyleStream` evaluates the same
    expression in the same order, so both give identical bits.
    """
    tmp = np.empty(angles.shape[0])
    for j in range(matrix.shape[0]):
        x0, x1, x2 = angles[:, 3 * j], angles[:, 3 * j + 1], angles[:, 3 * j + 2]
        for a in range(3):
            dst = out[:, out_columns[j, a]]
            np.multiply(x0, matrix[j, a, 0], out=dst)
            dst += offset[j, a]
            np.multiply(x1, matrix[j, a, 1], out=tmp)
            dst += tmp
            np.multiply(x2, matrix[j, a, 2], out=tmp)
            dst += tmp


@dataclass(frozen=True)
class _Plan:
    """Where the fitted joints live in a skeleton."""

    joints: np.ndarray  # joint indices in the skeleton
    columns: np.ndarray  # (J, 3) channel columns of their rotations


class StyleTransfer:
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
        Samples the statistics are taken on: ``euler`` the file's own channels (unwrapped),
        as in the paper; ``rotvec`` each rotation relative to the joint's mean rotation as a
        rotation vector, which does not depend on the rotation order or gimbal lock.
    strength : float, str or dict, default 1.0
        How far to go from the input (0) to the full transfer (1), blended on the rotation
        (slerp). Per group or joint as ``"upper-body=1,lower-body=0.4"`` or a dict; joints not
        named get 1.
    root : {"keep", "tilt", "full"}, default "keep"
        The root chain's rotation (``joint_Root``/``Hips``...): ``keep`` it; ``tilt``
        transfers only the pelvis tilt (the swing away from the up axis), keeping the heading
        and so the trajectory; ``full`` transfers the whole rotation, heading included.
        Root positions are never changed.
    up : array-like of shape (3,), optional
        World up axis for ``root="tilt"``; found from the data when omitted.
    min_variance : float, default 1e-6
        Floor (deg²) for the input's variances before dividing by their square root.

    Attributes
    ----------
    joints_ : tuple of str
        The joints the map was fitted for (selected, in both clips, with rotations).
    source_stats_, reference_stats_ : JointStats
        Statistics of the input and reference clips on ``joints_`` in ``space``.
    matrix_ : ndarray of shape (n_joints, 3, 3)
    offset_ : ndarray of shape (n_joints, 3)
        The fitted map ``x' = matrix_[j] @ x + offset_[j]`` on the samples.
    rotation_orders_ : tuple of str
        The input's rotation order of each fitted joint.
    strength_ : ndarray of shape (n_joints,)
        Strength of each fitted joint.
    source_start_ : ndarray of shape (n_joints, 3)
        The fitted input's first frame (unwrapped): a clip transformed later is moved by
        whole turns so that its first frame lies within 180° of it.
    tilt_ : TiltTransfer or None
        The fitted pelvis-tilt transfer when ``root="tilt"``.

    Examples
    --------
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> styled = ms.StyleTransfer(joints="upper-body").fit(neutral, proud).transform(neutral)
    >>> styled.n_frames == neutral.n_frames
    True
    """

    def __init__(
        self,
        joints: str | list[str] = "all",
        *,
        method: str = DEFAULT_METHOD,
        space: str = DEFAULT_SPACE,
        strength: float | str | dict = 1.0,
        root: str = "keep",
        up: np.ndarray | list[float] | None = None,
        min_variance: float = 1e-6,
    ) -> None:
        self.joints = joints
        self.method = method
        self.space = space
        self.strength = strength
        self.root = root
        self.up = up
        self.min_variance = min_variance

    def get_params(self) -> dict:
        """The settings as keyword arguments of ``StyleTransfer(**params)``."""
        return {"joints": self.joints, "method": self.method, "space": self.space,
                "strength": self.strength, "root": self.root, "up": self.up,
                "min_variance": self.min_variance}

    def __repr__(self) -> str:
        return f"StyleTransfer({', '.join(f'{k}={v!r}' for k, v in self.get_params().items())})"

    def _check_params(self) -> None:
        if self.method not in MAPS:
            raise SettingsError(f"unknown method {self.method!r}; choose from {', '.join(MAPS)}")
        if self.space not in SPACES:
            raise SettingsError(f"unknown space {self.space!r}; choose from {', '.join(SPACES)}")
        if self.root not in ROOT_MODES:
            raise SettingsError(f"unknown root mode {self.root!r}; choose from {', '.join(ROOT_MODES)}")
        if not self.min_variance > 0:
            raise SettingsError("min_variance must be positive")

    # ------------------------------------------------------------------ fitting
    def fit(self, source: Motion, reference: Motion | JointStats | StyleModel) -> "StyleTransfer":
        """Learn the map from ``source``'s statistics to ``reference``'s.

        Parameters
        ----------
        source : Motion
            The clip to restyle (its statistics are the input's).
        reference : Motion, StyleModel or JointStats
            The clip with the wanted style, a saved style model, or statistics.

        Raises
        ------
        SkeletonError
            Unknown joint or group, or no selected joint with rotations in both clips.
        StatisticsError
            A clip without frames.
        """
        self._check_params()
        tilt_reference = reference
        if isinstance(reference, StyleModel):
            tilt_reference = reference.tilt
            reference = reference.stats(self.space)
        names = self.common_joints(source.skeleton, reference)
        if self.space == "euler":
            _warn_flips(source, names, "input")
            if isinstance(reference, Motion):
                _warn_flips(reference, names, "reference")
        source_stats = JointStats.from_motion(source, names, space=self.space)
        self.fit_stats(source_stats, reference_stats(reference, names, source_stats.orders, self.space),
                       skeleton=source.skeleton)
        self.tilt_ = None
        if self.root == "tilt":
            if tilt_reference is None or (isinstance(tilt_reference, JointStats) and tilt_reference.space != "tilt"):
                raise SkeletonError("root='tilt' needs a reference clip or a style model with pelvis tilt")
            self.tilt_ = TiltTransfer(self.method, self.up, self.min_variance).fit(source, tilt_reference)
        return self

    def common_joints(self, skeleton: Skeleton, reference: Motion | JointStats) -> list[str]:
        """The selected joints of ``skeleton`` that ``reference`` also has (with rotations);
        warns about the others, which stay unchanged.

        Raises
        ------
        SkeletonError
            If no selected joint is in both.
        """
        names = self.select_joints(skeleton)
        if isinstance(reference, JointStats):
            available = set(reference.names)
        else:
            ref_skel = reference.skeleton
            available = {n for n in names if n in ref_skel and ref_skel.has_rotation(ref_skel.index(n))}
        missing = [n for n in names if n not in available]
        if missing:
            _warn(f"left unchanged, not in the reference {_quote(missing)}")
        names = [n for n in names if n in available]
        if not names:
            raise SkeletonError("the input and the reference have no selected joint in common")
        return names

    def fit_stats(self, source_stats: JointStats, reference_stats: JointStats,
                  skeleton: Skeleton | None = None) -> "StyleTransfer":
        """Learn the map from statistics alone (both for the same joints, in the same order).

        This is what :meth:`fit` calls once it has the statistics; file pipelines that
        summarise a long clip chunk by chunk call it directly. ``skeleton`` resolves a
        per-group ``strength``.
        """
        self._check_params()
        if source_stats.names != reference_stats.names:
            raise SkeletonError("source and reference statistics are for different joints")
        if source_stats.space != self.space or reference_stats.space != self.space:
            raise SkeletonError(f"statistics in space {reference_stats.space!r}, the transfer works in {self.space!r}")
        for name, have, want in zip(source_stats.names, reference_stats.orders, source_stats.orders):
            if have != want and self.space == "euler":
                raise SkeletonError(f"joint {name!r}: the reference statistics are in rotation order "
                                    f"{have}, the input is in {want}")
        self.source_stats_ = source_stats
        self.reference_stats_ = reference_stats
        locked = (source_stats.gimbal_fraction > 0.05) | (reference_stats.gimbal_fraction > 0.05)
        if locked.any() and self.space == "euler":
            _warn(f"near gimbal lock (middle angle close to ±90°), their Euler statistics are"
                  f" unreliable; space='rotvec' avoids this {_quote(np.array(source_stats.names)[locked])}")
        self._warn_degenerate()
        self.matrix_, self.offset_ = MAPS[self.method](source_stats, reference_stats, self.min_variance)
        self.joints_ = source_stats.names
        self.rotation_orders_ = source_stats.orders
        self.source_start_ = source_stats.first if self.space == "euler" else np.zeros_like(source_stats.first)
        self.strength_ = resolve_strength(self.strength, self.joints_, skeleton)
        self.tilt_ = None
        return self

    def select_joints(self, skeleton: Skeleton) -> list[str]:
        """Names of the joints this transfer's settings select in ``skeleton`` (the root chain
        only with ``root="full"``; joints without rotation channels or with strength 0 dropped)."""
        skel = skeleton
        groups = BodyGroups.from_skeleton(skel)
        chosen = groups.select(self.joints)
        if self.root != "full":
            root = set(groups.groups["root"])
            items = self.joints.split(",") if isinstance(self.joints, str) else self.joints
            explicit = [n.strip() for n in items if n.strip() in skel and skel.index(n.strip()) in root]
            if explicit:
                _warn(f"left unchanged, root joints need root='full' {_quote(explicit)}")
            chosen = [j for j in chosen if j not in root]
        names = [skel.names[j] for j in chosen if skel.has_rotation(j)]
        strength = resolve_strength(self.strength, tuple(names), skel)
        names = [n for n, value in zip(names, strength) if value > 0]
        if not names:
            raise SkeletonError("no selected joint has rotation channels")
        return names

    def _warn_degenerate(self) -> None:
        lam_in, _ = self.source_stats_.eigen()
        lam_ref, _ = self.reference_stats_.eigen()
        names = np.array(self.source_stats_.names)
        still_in = names[lam_in.min(axis=1) < self.min_variance]
        still_ref = names[lam_ref.min(axis=1) < self.min_variance]
        if still_in.size:
            _warn(f"barely move along some axis in the input (variance < {self.min_variance:g} deg²);"
                  f" along it they take the reference's mean {_quote(still_in)}")
        if still_ref.size:
            _warn(f"barely move along some axis in the reference; the output holds the"
                  f" reference's mean there {_quote(still_ref)}")

    # ------------------------------------------------------------------ applying
    def transform(self, motion: Motion) -> Motion:
        """A new Motion with the fitted joints' rotations mapped; all other channels as read.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        SkeletonError
            If ``motion`` lacks a fitted joint or has another rotation order for it.
        """
        self._check_fitted()
        plan = self._plan_for(motion.skeleton)
        out = np.array(motion.channels, order="F")
        blocks = (motion.channels[start : start + _BLOCK] for start in range(0, motion.n_frames, _BLOCK))
        start = 0
        for rows, near in unwrap_chunks(blocks, plan.columns.ravel(), self.source_start_.ravel()):
            self._map_block(rows, near, out[start : start + rows.shape[0]], plan)
            start += rows.shape[0]
        if self.tilt_ is not None:
            out = self.tilt_.apply(motion.skeleton, out)
        return motion.with_channels(out)

    def transform_chunks(self, skeleton: Skeleton, chunks: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
        """Transform a clip that arrives as consecutive blocks of channel rows.

        Unwrapping carries over from block to block, so the result equals :meth:`transform`
        of the whole clip, bit for bit, with memory proportional to one block.
        """
        self._check_fitted()
        plan = self._plan_for(skeleton)
        if self.tilt_ is not None:
            raise SkeletonError("root='tilt' needs the whole clip: use transform()")
        for rows, near in unwrap_chunks(chunks, plan.columns.ravel(), self.source_start_.ravel()):
            out = np.array(rows, order="F")
            self._map_block(rows, near, out, plan)
            yield out

    def _map_block(self, rows: np.ndarray, near: np.ndarray, out: np.ndarray, plan: _Plan) -> None:
        """Write the styled angles of one block of frames into ``out`` (same shape as ``rows``).

        ``near`` holds the fitted joints' input angles, unwrapped, shape (n_frames, 3·n_joints).
        """
        n = rows.shape[0]
        if self.space == "euler":
            affine_into(near, self.matrix_, self.offset_, out, plan.columns)
        else:
            quats = euler_to_quat(rows[:, plan.columns], self.rotation_orders_)
            tangent = log_map_deg(self.source_stats_.anchor, quats)
            styled = exp_map_deg(self.reference_stats_.anchor, apply_affine(tangent, self.matrix_, self.offset_))
            out[:, plan.columns] = quat_to_euler_near(styled, self.rotation_orders_, near.reshape(n, -1, 3))
        partial = np.flatnonzero(self.strength_ < 1.0)
        if partial.size:
            orders = tuple(self.rotation_orders_[k] for k in partial)
            cols = plan.columns[partial]
            start = euler_to_quat(rows[:, cols], orders)
            end = euler_to_quat(out[:, cols], orders)
            blend = slerp_quat(start, end, self.strength_[partial])
            out[:, cols] = quat_to_euler_near(blend, orders, near.reshape(n, -1, 3)[:, partial])

    def _check_fitted(self) -> None:
        if not hasattr(self, "matrix_"):
            raise NotFittedError("call fit(source, reference) first")

    def _plan_for(self, skeleton: Skeleton) -> _Plan:
        plan = _plan(skeleton, self.joints_)
        for k, j in enumerate(plan.joints):
            if skeleton.rotation_order(j) != self.rotation_orders_[k]:
                raise SkeletonError(
                    f"joint {self.joints_[k]!r} has rotation order {skeleton.rotation_order(j)}"
                    f", the map was fitted on {self.rotation_orders_[k]}"
                )
        return plan

    def fit_transform(self, source: Motion, reference: Motion) -> Motion:
        """``fit(source, reference).transform(source)``."""
        return self.fit(source, reference).transform(source)


def resolve_strength(strength: float | str | dict, names: tuple[str, ...], skeleton: Skeleton | None) -> np.ndarray:
    """Per-joint strength in [0, 1] from a number, ``"group=value,..."`` or a dict."""
    if isinstance(strength, str) and "=" not in strength:
        strength = _number(strength)
    if isinstance(strength, (int, float)):
        values = np.full(len(names), float(strength))
    else:
        items = strength.items() if isinstance(strength, dict) else (
            item.split("=", 1) for item in strength.split(",") if item.strip())
        values = np.ones(len(names))
        if skeleton is None:
            raise SettingsError("a per-group strength needs the skeleton")
        groups = BodyGroups.from_skeleton(skeleton)
        for spec, value in items:
            chosen = {skeleton.names[j] for j in groups.select(spec.strip())}
            values[[k for k, n in enumerate(names) if n in chosen]] = _number(value)
    if np.any((values < 0) | (values > 1)) or not np.isfinite(values).all():
        raise SettingsError(f"strength must be between 0 and 1, got {strength!r}")
    return values


def _number(text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise SettingsError(f"strength must be a number between 0 and 1, got {text!r}") from None


class TiltTransfer:
    """Transfer of the pelvis tilt only: the root rotation split into heading (twist about the
    up axis) and tilt (the swing away from it); the tilt's distribution is mapped in rotation-
    vector space about its mean, the heading is kept, so the trajectory stays the input's."""

    def __init__(self, method: str = "mk", up=None, min_variance: float = 1e-6) -> None:
        self.method, self.up, self.min_variance = method, up, min_variance

    def fit(self, source: Motion, reference: Motion | JointStats) -> "TiltTransfer":
        """Fit on the input clip and a reference clip or its :func:`tilt_stats`."""
        self.up_ = np.asarray(self.up, float) if self.up is not None else up_axis(source)
        self.source_stats_ = tilt_stats([source], self.up_)
        self.reference_stats_ = reference if isinstance(reference, JointStats) else tilt_stats([reference], self.up)
        self.joint_, self.order_ = self.source_stats_.names[0], self.source_stats_.orders[0]
        if self.reference_stats_.names != (self.joint_,):
            raise SkeletonError(f"root='tilt': the reference's pelvis is {self.reference_stats_.names[0]!r}, "
                                f"the input's {self.joint_!r}")
        self.matrix_, self.offset_ = MAPS[self.method](self.source_stats_, self.reference_stats_, self.min_variance)
        return self

    def apply(self, skeleton: Skeleton, channels: np.ndarray) -> np.ndarray:
        """``channels`` with the pelvis tilt mapped (a new array)."""
        j = skeleton.index(self.joint_)
        cols = skeleton.rotation_index[j]
        raw = channels[:, cols][:, None]
        heading, tilt = swing_twist(euler_to_quat(raw, (self.order_,))[:, 0], self.up_)
        tangent = log_map_deg(self.source_stats_.anchor, tilt[:, None])
        styled = exp_map_deg(self.reference_stats_.anchor, apply_affine(tangent, self.matrix_, self.offset_))
        quats = quat_multiply(heading[:, None], styled)
        out = np.array(channels, order="F")
        out[:, cols] = quat_to_euler_near(quats, (self.order_,), unwrap_deg(raw))[:, 0]
        return out


def reference_stats(reference: Motion | JointStats, names: list[str], orders: tuple[str, ...],
                    space: str = "euler") -> JointStats:
    """Statistics of a reference (clip or saved statistics) for ``names`` in the input's ``orders``."""
    if isinstance(reference, JointStats):
        return reference.subset(names)
    return JointStats.from_motion(reference, names, orders=orders, space=space)


def joint_columns(skeleton: Skeleton, names) -> np.ndarray:
    """Channel columns (n_joints, 3) of the named joints' rotations in ``skeleton``.

    Raises
    ------
    SkeletonError
        If a joint is missing or has no rotation channels.
    """
    return _plan(skeleton, names).columns


def _plan(skeleton: Skeleton, names) -> _Plan:
    missing = [n for n in names if n not in skeleton]
    if missing:
        raise SkeletonError(f"joints not in this skeleton {_quote(missing)}")
    joints = np.array([skeleton.index(n) for n in names], dtype=np.intp)
    columns = skeleton.rotation_index[joints]
    if np.any(columns < 0):
        raise SkeletonError("a fitted joint has no rotation channels in this skeleton")
    return _Plan(joints, columns)


def _warn_flips(motion: Motion, names: list[str], which: str) -> None:
    """Warn about single-frame Euler flips and gimbal-lock swaps, which inflate Euler statistics."""
    skel = motion.skeleton
    joints = [skel.index(n) for n in names]
    flips = euler_flip_frames(motion.rotations_deg(joints), tuple(skel.rotation_order(j) for j in joints))
    counts = flips.sum(axis=0)
    if counts.any():
        flagged = [f"{n} ({c} frames)" for n, c in zip(names, counts) if c]
        _warn(f"have Euler flips or gimbal-lock swaps in the {which} that inflate Euler statistics;"
              f" space='rotvec' is immune {_quote(flagged)}")


def _quote(names) -> str:
    names = list(names)
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"({len(names)}): {shown}"


def _warn(message: str) -> None:
    warnings.warn(f"joints {message}", MotionStyleWarning, stacklevel=3)
