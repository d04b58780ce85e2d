"""Sample spaces: how a joint's rotations become the 3-D samples of its Gaussian, and back.

Kilias & Mousas treat each joint's Euler triples as samples (:class:`EulerSpace`). Euler
numbers depend on the rotation order and break down near gimbal lock, so the default is
:class:`RotvecSpace`: each rotation relative to the joint's mean rotation as a rotation
vector. :class:`TiltSpace` samples only the pelvis' tilt (its swing away from the up axis),
so a transfer can restyle posture while keeping the heading and so the trajectory.

A space is fitted on one or more clips (its *anchors*: the Euler branch, a mean rotation),
then ``encode`` maps unwrapped Euler triples to samples and ``decode`` maps samples back to
the Euler triples nearest given angles. Both are vectorised over frames and take a block of
any length, one frame included, with the same floating-point operations: a live stream and a
whole-clip transform give the same bits. Spaces are created by name through :func:`make_space`
(the only place that knows the names).

Examples
--------
>>> import motionstyle as ms
>>> neutral, proud = ms.demo_clips()
>>> layout = JointLayout.of(neutral.skeleton, ["Spine", "Neck"])
>>> clip = layout.angle_blocks(neutral)
>>> space = make_space("rotvec", layout.orders).fit([clip])
>>> gaussians = space.gaussians([clip], layout.names)
>>> gaussians.mean.shape, space.anchor_.shape
((2, 3), (2, 4))
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import ClassVar

import numpy as np

from .bands import FastBand
from .errors import SettingsError, SkeletonError, StatisticsError
from .motion import ClipSource
from .options import check_settings
from .rotations import (
    Unwrapper,
    euler_flip_frames,
    gimbal_lock_fraction,
    order_axes,
    quaternion_scatter,
    reorder_euler_deg,
    rotation_from_scatter,
    swing_twist,
)
from .skeleton import Skeleton
from .stats import Accelerations, Gaussians, SampleStatistics, SecondDifferences, pooled

Mapper = Callable[[np.ndarray, np.ndarray, np.ndarray], None]
"""``mapper(near, out, columns)``: the mapped Euler angles of ``near`` (n_frames, 3·n_joints),
unwrapped, written into ``out[:, columns[j]]`` for each joint j (see :meth:`SampleSpace.mapper`)."""

AngleBlocks = Callable[[], Iterable[np.ndarray]]
"""A re-readable clip: each call yields, in order, blocks of shape (n_frames, n_joints, 3) of
the joints' unwrapped Euler angles (degrees) in the space's rotation orders."""


@dataclass(frozen=True, eq=False)
class JointLayout:
    """Where some joints' rotations live in a skeleton's channel rows.

    Attributes
    ----------
    names : tuple of str
    columns : ndarray of shape (n_joints, 3)
        Channel columns of each joint's three rotation channels, in channel order.
    orders : tuple of str
        Each joint's own rotation order (its channel order, e.g. ``"ZXY"``).
    """

    names: tuple[str, ...]
    columns: np.ndarray
    orders: tuple[str, ...]

    @classmethod
    def of(cls, skeleton: Skeleton, names: Sequence[str]) -> JointLayout:
        """The layout of the named joints in ``skeleton``.

        Raises
        ------
        SkeletonError
            If a joint is missing or has no rotation channels.
        """
        missing = [n for n in names if n not in skeleton]
        if missing:
            raise SkeletonError(f"joints not in this skeleton: {', '.join(missing)}")
        joints = [skeleton.index(n) for n in names]
        still = [n for n, j in zip(names, joints) if not skeleton.has_rotation(j)]
        if still:
            raise SkeletonError(f"joints without rotation channels: {', '.join(still)}")
        columns = skeleton.rotation_index[np.asarray(joints, dtype=np.intp)]
        return cls(tuple(names), columns, tuple(skeleton.rotation_order(j) for j in joints))

    @property
    def flat(self) -> np.ndarray:
        """The channel columns as one index array of length 3·n_joints."""
        return self.columns.ravel()

    def angles(self, rows: np.ndarray, orders: tuple[str, ...] | None = None) -> np.ndarray:
        """The joints' Euler angles in ``rows``, shape (n_frames, n_joints, 3), re-expressed
        in ``orders`` where a joint's own order differs (default: their own)."""
        angles = rows[:, self.columns]
        for k, (have, want) in enumerate(zip(self.orders, orders or self.orders)):
            if have != want:
                angles[:, k] = reorder_euler_deg(angles[:, k], have, want)
        return angles

    def angle_blocks(self, source: ClipSource, orders: tuple[str, ...] | None = None,
                     start_deg: np.ndarray | None = None) -> AngleBlocks:
        """``source`` as a re-readable clip of unwrapped angles (see :data:`AngleBlocks`)."""

        def blocks() -> Iterator[np.ndarray]:
            unwrap = Unwrapper(start_deg)
            for rows in source.chunks():
                raw = self.angles(rows, orders)
                yield unwrap(raw.reshape(raw.shape[0], -1)).reshape(raw.shape)

        return blocks


class SampleSpace:
    """What a joint's samples are; subclasses define ``fit``, ``encode`` and ``decode``.

    Parameters
    ----------
    orders : tuple of str
        Rotation order of each joint's Euler triples, as given to ``encode`` and returned
        by ``decode``.
    """

    name: ClassVar[str]
    order_dependent: ClassVar[bool] = False
    """Whether the samples mean something else in another rotation order (Euler angles do)."""
    dimensions: ClassVar[int] = 3
    """Axes along which the samples can vary (the tilt has none along the up axis)."""
    branch_: np.ndarray | None = None
    """Euler only: the first fitted frame; a clip transformed later is moved onto its branch."""

    def __init__(self, orders: tuple[str, ...]) -> None:
        self.orders = tuple(orders)

    def fit(self, clips: Sequence[AngleBlocks]) -> SampleSpace:
        """Find the anchors from one or more clips; returns ``self``."""
        raise NotImplementedError

    def encode(self, angles_deg: np.ndarray) -> np.ndarray:
        """Samples (n_frames, n_joints, 3) of unwrapped Euler angles of the same shape."""
        raise NotImplementedError

    def decode(self, samples: np.ndarray, near_deg: np.ndarray) -> np.ndarray:
        """Euler angles of ``samples``, each the equivalent triple closest to ``near_deg``."""
        raise NotImplementedError

    def mapper(self, decoder: SampleSpace, matrix: np.ndarray, offset: np.ndarray) -> Mapper | None:
        """Encoding here, ``matrix[j] @ x + offset[j]`` and decoding in ``decoder`` in one pass, if
        this space has such a kernel for that decoder (else None: do the three steps)."""
        return None

    def gaussians(self, clips: Sequence[AngleBlocks], names: tuple[str, ...]) -> Gaussians:
        """The Gaussians of all the clips' samples, pooled (one pass over each clip)."""
        return self.statistics(clips, names)[0]

    def statistics(self, clips: Sequence[AngleBlocks], names: tuple[str, ...],
                   bands: Sequence[FastBand] | None = None) -> SampleStatistics:
        """In one pass over each clip: the Gaussians of the samples, and those of their second
        differences along time (the samples' acceleration: how jerky each joint is; None for
        clips of fewer than three frames), and with ``bands`` (one per clip, for its frame rate)
        the accelerations of the samples' slow and fast bands."""
        per_clip: list[Gaussians] = []
        whole: list[Accelerations] = []
        slow: list[Accelerations] = []
        fast: list[Accelerations] = []
        for k, clip in enumerate(clips):
            parts = []
            split = None if bands is None else bands[k].state()
            clip_whole, clip_slow, clip_fast = (SecondDifferences(names) for _ in range(3))
            for block in clip():
                samples = self.encode(block)
                parts.append(Gaussians.from_samples(samples, names))
                clip_whole.add(samples)
                if split is not None:
                    fast_band = split.split(samples.reshape(samples.shape[0], -1)).reshape(samples.shape)
                    clip_slow.add(samples - fast_band)
                    clip_fast.add(fast_band)
            per_clip.append(pooled(parts))
            whole += clip_whole.parts
            slow += clip_slow.parts
            fast += clip_fast.parts
        acceleration = pooled(whole) if whole else None
        split_bands = (pooled(slow), pooled(fast)) if slow else None
        return SampleStatistics(self._pool(per_clip), acceleration, split_bands)

    def _pool(self, per_clip: list[Gaussians]) -> Gaussians:
        return pooled(per_clip)

    def warnings(self, names: tuple[str, ...], which: str) -> list[str]:
        """Problems of the fitted clips worth telling the user (``which``: "input", ...)."""
        return []

    def arrays(self) -> dict[str, np.ndarray]:
        """The fitted anchors as named arrays, one row per joint (for style model files)."""
        raise NotImplementedError

    @classmethod
    def from_arrays(cls, orders: tuple[str, ...], arrays: dict[str, np.ndarray]) -> SampleSpace:
        """A fitted space from :meth:`arrays`."""
        raise NotImplementedError

    def subset(self, rows: Sequence[int], orders: tuple[str, ...] | None = None) -> SampleSpace:
        """The fitted space of some joints (by row), for Euler triples in ``orders`` (default:
        the fitted ones).

        Raises
        ------
        SkeletonError
            If the samples depend on the rotation order and ``orders`` differ from the fitted ones.
        """
        rows = list(rows)
        fitted = tuple(self.orders[r] for r in rows)
        orders = fitted if orders is None else tuple(orders)
        if self.order_dependent and orders != fitted:
            bad = next(k for k, (a, b) in enumerate(zip(orders, fitted)) if a != b)
            raise SkeletonError(f"the {self.name} statistics of joint {bad + 1} are in rotation order "
                                f"{fitted[bad]}, the input is in {orders[bad]}; use space='rotvec'")
        return type(self).from_arrays(orders, {k: v[rows] for k, v in self.arrays().items()})

    def _check_fitted(self, attribute: str) -> None:
        if not hasattr(self, attribute):
            raise StatisticsError(f"{type(self).__name__} used before fit()")


class EulerSpace(SampleSpace):
    """The paper's samples: each joint's unwrapped Euler triple, in its rotation order.

    Attributes
    ----------
    branch_ : ndarray of shape (n_joints, 3)
        The first frame of the first fitted clip (unwrapped from it): the 360° branch the
        statistics live on. Later clips are moved onto it by whole turns.
    gimbal_fraction_ : ndarray of shape (n_joints,)
        Fraction of frames within 10° of gimbal lock (middle angle ±90°).
    flips_ : ndarray of shape (n_joints,)
        Frames with single-frame Euler flips or gimbal-lock swaps.
    """

    name = "euler"
    order_dependent = True
    gimbal_fraction_: np.ndarray
    flips_: np.ndarray

    def fit(self, clips: Sequence[AngleBlocks]) -> EulerSpace:
        first: np.ndarray | None = None
        n, gimbal, flips = 0, np.zeros(len(self.orders)), np.zeros(len(self.orders), dtype=np.int64)
        for clip in clips:
            previous = None
            for block in clip():
                if first is None:
                    first = block[0].copy()
                n += block.shape[0]
                gimbal = gimbal + gimbal_lock_fraction(block) * block.shape[0]
                steps = block if previous is None else np.concatenate([previous, block])
                flips = flips + euler_flip_frames(steps, self.orders).sum(axis=0)
                previous = block[-1:]
        if first is None:
            raise StatisticsError("no frames to compute statistics from")
        self.branch_, self.gimbal_fraction_, self.flips_ = first, gimbal / n, flips
        return self

    def encode(self, angles_deg: np.ndarray) -> np.ndarray:
        return angles_deg

    def decode(self, samples: np.ndarray, near_deg: np.ndarray) -> np.ndarray:
        return samples

    def _pool(self, per_clip: list[Gaussians]) -> Gaussians:
        """Later clips moved by whole turns onto the first clip's branch, then pooled."""
        first = per_clip[0].mean
        return pooled([g.shifted(-360.0 * np.round((g.mean - first) / 360.0)) for g in per_clip])

    def warnings(self, names: tuple[str, ...], which: str) -> list[str]:
        self._check_fitted("gimbal_fraction_")
        found = []
        flagged = [f"{n} ({c} frames)" for n, c in zip(names, self.flips_) if c]
        if flagged:
            found.append(f"have Euler flips or gimbal-lock swaps in the {which} that inflate Euler statistics;"
                         f" space='rotvec' is immune {quote(flagged)}")
        locked = [n for n, f in zip(names, self.gimbal_fraction_) if f > 0.05]
        if locked:
            found.append(f"are near gimbal lock in the {which} (middle angle close to ±90°), their Euler"
                         f" statistics are unreliable; space='rotvec' avoids this {quote(locked)}")
        return found

    def arrays(self) -> dict[str, np.ndarray]:
        self._check_fitted("gimbal_fraction_")
        return {"first": np.asarray(self.branch_), "gimbal": self.gimbal_fraction_, "flips": self.flips_}

    @classmethod
    def from_arrays(cls, orders: tuple[str, ...], arrays: dict[str, np.ndarray]) -> EulerSpace:
        """A fitted space from :meth:`arrays` (``flips`` optional)."""
        space = cls(orders)
        space.branch_, space.gimbal_fraction_ = arrays["first"], arrays["gimbal"]
        space.flips_ = arrays.get("flips", np.zeros(len(orders), dtype=np.int64))
        return space


class RotvecSpace(SampleSpace):
    """Rotation vectors (degrees) of each rotation relative to the joint's mean rotation:
    ``log(anchor⁻¹ · q)``. Independent of the rotation order and free of gimbal lock.

    Attributes
    ----------
    anchor_ : ndarray of shape (n_joints, 4)
        Each joint's chordal mean rotation over all fitted frames (quaternion, w ≥ 0).
    """

    name = "rotvec"

    def fit(self, clips: Sequence[AngleBlocks]) -> RotvecSpace:
        scatter = None
        for clip in clips:
            for block in clip():
                part = quaternion_scatter(self._rotations(block))
                scatter = part if scatter is None else scatter + part
        if scatter is None:
            raise StatisticsError("no frames to compute statistics from")
        self.anchor_ = rotation_from_scatter(scatter)
        return self

    def __init__(self, orders: tuple[str, ...]) -> None:
        super().__init__(orders)
        self._axes = order_axes(self.orders)

    @property
    def _kernels(self) -> ModuleType:
        """The compiled kernels, looked up where they are used (a module in the instance's state
        would not pickle); imported on first use, so Euler-space work never loads Numba."""
        from . import kernels

        return kernels

    def _rotations(self, angles_deg: np.ndarray) -> np.ndarray:
        return self._kernels.euler_quats(angles_deg, self._axes)

    def _kernel_up(self) -> np.ndarray | None:
        return None

    def encode(self, angles_deg: np.ndarray) -> np.ndarray:
        return self._kernels.rotvec_encode(angles_deg, self._axes, self.anchor_, self._kernel_up())

    def decode(self, samples: np.ndarray, near_deg: np.ndarray) -> np.ndarray:
        return self._kernels.rotvec_decode(samples, self._axes, self.anchor_, near_deg, self._kernel_up())

    def mapper(self, decoder: SampleSpace, matrix: np.ndarray, offset: np.ndarray) -> Mapper | None:
        if type(decoder) is not type(self) or decoder.orders != self.orders:
            return None
        reference_anchor = np.ascontiguousarray(decoder.anchor_)  # the same type (checked above)
        return RotvecMapper(self._axes, np.ascontiguousarray(self.anchor_), reference_anchor,
                            np.ascontiguousarray(matrix, dtype=np.float64),
                            np.ascontiguousarray(offset, dtype=np.float64))

    def arrays(self) -> dict[str, np.ndarray]:
        self._check_fitted("anchor_")
        return {"anchor": self.anchor_}

    @classmethod
    def from_arrays(cls, orders: tuple[str, ...], arrays: dict[str, np.ndarray]) -> RotvecSpace:
        """A fitted space from :meth:`arrays`."""
        space = cls(orders)
        space.anchor_ = arrays["anchor"]
        return space


@dataclass(frozen=True, eq=False)
class RotvecMapper:
    """The one-pass rotation-vector map (encode, affine, decode) of fitted arrays; plain data, so a
    fitted transfer pickles (the kernel is looked up when called)."""

    axes: np.ndarray
    source_anchor: np.ndarray
    reference_anchor: np.ndarray
    matrix: np.ndarray
    offset: np.ndarray

    def __call__(self, near: np.ndarray, out: np.ndarray, columns: np.ndarray) -> None:
        from .kernels import rotvec_map

        rotvec_map(near, self.axes, self.source_anchor, self.reference_anchor, self.matrix, self.offset, out, columns)


class TiltSpace(RotvecSpace):
    """The pelvis' tilt only: its rotation split into heading (twist about the up axis,
    applied last) and tilt (the swing away from it); samples are rotation vectors of the
    tilt about the mean tilt. ``decode`` puts back the heading of ``near_deg``, so the
    trajectory stays the input's.

    Parameters
    ----------
    orders : tuple of str
        The pelvis' rotation order (one joint).
    up : array-like of shape (3,)
        World up axis of the clips (see :func:`motionstyle.root.up_axis`).
    """

    name = "tilt"
    dimensions = 2

    def __init__(self, orders: tuple[str, ...], up: np.ndarray | Sequence[float] | None = None) -> None:
        super().__init__(orders)
        if len(self.orders) != 1:
            raise SkeletonError("the tilt space holds one joint, the pelvis")
        self.up = None if up is None else np.asarray(up, dtype=np.float64)

    def _rotations(self, angles_deg: np.ndarray) -> np.ndarray:
        return swing_twist(super()._rotations(angles_deg), self._kernel_up())[1]

    def mapper(self, decoder: SampleSpace, matrix: np.ndarray, offset: np.ndarray) -> Mapper | None:
        return None  # decoding puts back the input's heading: the three steps

    def _kernel_up(self) -> np.ndarray:
        if self.up is None:
            raise SettingsError("the tilt space needs the up axis")
        return self.up

    def arrays(self) -> dict[str, np.ndarray]:
        return super().arrays() | ({} if self.up is None else {"up": self.up[None]})

    @classmethod
    def from_arrays(cls, orders: tuple[str, ...], arrays: dict[str, np.ndarray]) -> TiltSpace:
        """A fitted space from :meth:`arrays` (``up`` optional, shape (1, 3))."""
        up = arrays.get("up")
        space = cls(orders, None if up is None else up[0])
        space.anchor_ = arrays["anchor"]
        return space

    def with_up(self, up: np.ndarray) -> TiltSpace:
        """This fitted space for clips whose up axis is ``up``.

        Raises
        ------
        SkeletonError
            If the space was fitted with another up axis.
        """
        if self.up is not None and not np.array_equal(self.up, up):
            raise SkeletonError(f"root='tilt': the input's up axis is {np.asarray(up).tolist()}, the "
                                f"reference's {self.up.tolist()}; set up= (--up) to the axis both use")
        return TiltSpace.from_arrays(self.orders, self.arrays() | {"up": np.asarray(up, dtype=np.float64)[None]})


SPACES: dict[str, type[SampleSpace]] = {"euler": EulerSpace, "rotvec": RotvecSpace}
"""The spaces a transfer's ``space`` setting names (the tilt space is chosen by ``root``)."""


def make_space(name: str, orders: tuple[str, ...], up: np.ndarray | None = None) -> SampleSpace:
    """A new, unfitted space of the given name (``"tilt"`` takes the clip's ``up`` axis).

    Raises
    ------
    SettingsError
        For a name not in :data:`SPACES` nor ``"tilt"``.
    """
    if name == TiltSpace.name:
        return TiltSpace(orders, up)
    check_settings({"space": name})
    return SPACES[name](orders)


def quote(names: Iterable[str]) -> str:
    """``"(n): a, b, c"``, at most 8 names shown: how warnings list joints."""
    names = list(names)
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"({len(names)}): {shown}"
