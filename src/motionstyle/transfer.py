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

from .errors import NotFittedError, SkeletonError, StatisticsError, MotionStyleWarning
from .groups import BodyGroups
from .motion import Motion
from .rotations import unwrap_chunks, unwrap_deg
from .skeleton import Skeleton
from .maps import MAPS
from .stats import JointStats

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
    include_root : bool, default False
        Also transfer the root chain's rotation (``joint_Root``/``Hips``...). Root positions
        are never changed.
    method : {"paper"}, default "paper"
        The map: ``paper`` is Kilias & Mousas Eq. 2.
    min_variance : float, default 1e-6
        Floor (deg²) for the input's eigenvalues before dividing by their square root.

    Attributes
    ----------
    joints_ : tuple of str
        The joints the map was fitted for (selected, in both clips, with rotations).
    source_stats_, reference_stats_ : JointStats
        Unwrapped statistics of the input and reference clips on ``joints_``.
    matrix_ : ndarray of shape (n_joints, 3, 3)
    offset_ : ndarray of shape (n_joints, 3)
        The fitted map: ``x' = matrix_[j] @ x + offset_[j]`` on unwrapped angles.
    rotation_orders_ : tuple of str
        The input's rotation order of each fitted joint.
    source_start_ : ndarray of shape (n_joints, 3)
        The fitted input's first frame (unwrapped): a clip transformed later is moved by
        whole turns so that its first frame lies within 180° of it.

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
        include_root: bool = False,
        method: str = "paper",
        min_variance: float = 1e-6,
    ) -> None:
        self.joints = joints
        self.include_root = include_root
        self.method = method
        self.min_variance = min_variance

    def get_params(self) -> dict:
        """The settings as keyword arguments of ``StyleTransfer(**params)``."""
        return {"joints": self.joints, "include_root": self.include_root, "method": self.method,
                "min_variance": self.min_variance}

    def __repr__(self) -> str:
        return (f"StyleTransfer(joints={self.joints!r}, include_root={self.include_root}, "
                f"method={self.method!r}, min_variance={self.min_variance})")

    # ------------------------------------------------------------------ fitting
    def fit(self, source: Motion, reference: Motion | JointStats) -> "StyleTransfer":
        """Learn the map from ``source``'s statistics to ``reference``'s.

        Parameters
        ----------
        source : Motion
            The clip to restyle (its statistics are the input's).
        reference : Motion or JointStats
            The clip with the wanted style, or its statistics (e.g. a saved style model).

        Raises
        ------
        SkeletonError
            Unknown joint or group, or no selected joint with rotations in both clips.
        StatisticsError
            A clip without frames.
        """
        names = self.common_joints(source.skeleton, reference)
        source_stats = JointStats.from_motion(source, names)
        return self.fit_stats(source_stats, reference_stats(reference, names, source_stats.orders))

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

    def fit_stats(self, source_stats: JointStats, reference_stats: JointStats) -> "StyleTransfer":
        """Learn the map from statistics alone (both for the same joints, in the same order).

        This is what :meth:`fit` calls once it has the statistics; file pipelines that
        summarise a long clip chunk by chunk call it directly.
        """
        if self.method not in MAPS:
            raise ValueError(f"unknown method {self.method!r}; choose from {', '.join(MAPS)}")
        if not self.min_variance > 0:
            raise ValueError("min_variance must be positive")
        if source_stats.names != reference_stats.names:
            raise SkeletonError("source and reference statistics are for different joints")
        for name, have, want in zip(source_stats.names, reference_stats.orders, source_stats.orders):
            if have != want:
                raise SkeletonError(f"joint {name!r}: the reference statistics are in rotation order "
                                    f"{have}, the input is in {want}")
        self.source_stats_ = source_stats
        self.reference_stats_ = reference_stats
        locked = (source_stats.gimbal_fraction > 0.05) | (reference_stats.gimbal_fraction > 0.05)
        if locked.any():
            _warn(f"near gimbal lock (middle angle close to ±90°), their Euler statistics are"
                  f" unreliable {_quote(np.array(source_stats.names)[locked])}")
        self._warn_degenerate()
        self.matrix_, self.offset_ = MAPS[self.method](source_stats, reference_stats, self.min_variance)
        self.joints_ = source_stats.names
        self.rotation_orders_ = source_stats.orders
        self.source_start_ = source_stats.first
        return self

    def select_joints(self, skeleton: Skeleton) -> list[str]:
        """Names of the joints this transfer's settings select in ``skeleton`` (root chain
        excluded unless ``include_root``; joints without rotation channels dropped)."""
        skel = skeleton
        groups = BodyGroups.from_skeleton(skel)
        chosen = groups.select(self.joints)
        if not self.include_root:
            root = set(groups.groups["root"])
            items = self.joints.split(",") if isinstance(self.joints, str) else self.joints
            explicit = [n.strip() for n in items if n.strip() in skel and skel.index(n.strip()) in root]
            if explicit:
                _warn(f"left unchanged, root joints need include_root=True {_quote(explicit)}")
            chosen = [j for j in chosen if j not in root]
        names = [skel.names[j] for j in chosen if skel.has_rotation(j)]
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
        for _, angles in unwrap_chunks(blocks, plan.columns.ravel(), self.source_start_.ravel()):
            affine_into(angles, self.matrix_, self.offset_, out[start : start + angles.shape[0]], plan.columns)
            start += angles.shape[0]
        return motion.with_channels(out)

    def transform_chunks(self, skeleton: Skeleton, chunks: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
        """Transform a clip that arrives as consecutive blocks of channel rows.

        Unwrapping carries over from block to block, so the result equals :meth:`transform`
        of the whole clip, bit for bit, with memory proportional to one block.
        """
        self._check_fitted()
        plan = self._plan_for(skeleton)
        for rows, angles in unwrap_chunks(chunks, plan.columns.ravel(), self.source_start_.ravel()):
            out = np.array(rows, order="K")
            affine_into(angles, self.matrix_, self.offset_, out, plan.columns)
            yield out

    def joint_angles(self, motion: Motion) -> np.ndarray:
        """The fitted joints' angles of ``motion`` as the map sees them: unwrapped along time
        and moved by whole turns onto the branch of the fitted input, shape (n_frames, n_joints, 3)."""
        self._check_fitted()
        return self._aligned_angles(motion, _plan(motion.skeleton, self.joints_))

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

    def _aligned_angles(self, motion: Motion, plan: _Plan) -> np.ndarray:
        flat = motion.channels[:, plan.columns.ravel()]  # column-major stays column-major
        return unwrap_deg(flat, self.source_start_.ravel()).reshape(motion.n_frames, -1, 3)

    def fit_transform(self, source: Motion, reference: Motion) -> Motion:
        """``fit(source, reference).transform(source)``."""
        return self.fit(source, reference).transform(source)


def reference_stats(reference: Motion | JointStats, names: list[str], orders: tuple[str, ...]) -> JointStats:
    """Statistics of a reference (clip or saved statistics) for ``names`` in the input's ``orders``."""
    if isinstance(reference, JointStats):
        return reference.subset(names)
    return JointStats.from_motion(reference, names, orders=orders)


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


def _quote(names) -> str:
    names = list(names)
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"({len(names)}): {shown}"


def _warn(message: str) -> None:
    warnings.warn(f"joints {message}", MotionStyleWarning, stacklevel=3)
