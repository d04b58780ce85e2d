"""The apply engine: fitted maps (:class:`FittedMap`) applied to a clip's consecutive blocks of
channel rows (:class:`Restyler`), a live frame being a block of one row.

A :class:`FittedMap` holds what a fit learned for a set of joints (spaces, Gaussians, the
affine map, strength); a :class:`Restyler` carries one clip's state from block to block (the
unwrapping, the band split, the legs under the pelvis, the sway, the foot clean-up), so a clip
styled whole, in chunks or frame by frame gives the same bits. The estimators (:mod:`motionstyle.transfer`) make both.

Examples
--------
>>> import numpy as np, motionstyle as ms
>>> neutral, proud = ms.demo_clips()
>>> restyle = ms.StyleTransfer(timing="keep").fit(neutral, proud).restyler()
>>> rows = neutral.channels[:10]
>>> whole = restyle(rows, np.empty_like(rows))
>>> restyle.reset()
>>> by_frame = np.stack([restyle.frame(row, np.empty_like(row)) for row in rows])
>>> bool(np.array_equal(whole, by_frame))
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .bands import BandState, FastBand
from .errors import SkeletonError
from .feet import FootCleaner, FootCleanup
from .maps import apply_affine
from .rotations import Unwrapper, order_axes
from .skeleton import Skeleton
from .spaces import JointLayout, Mapper, SampleSpace
from .stats import Accelerations, Gaussians
from .sway import LegsUnderPelvis, PelvisSway, SwayState


class Jerks(NamedTuple):
    """How jerky the input and the reference are, per joint, for the jitter bounds: their
    samples' accelerations, and those of their slow and fast bands (None where unknown)."""

    source: Accelerations | None
    reference: Accelerations | None
    source_bands: tuple[Accelerations, Accelerations] | None = None
    reference_bands: tuple[Accelerations, Accelerations] | None = None


@dataclass(frozen=True, eq=False)
class FittedMap:
    """One fitted map over a set of joints: their spaces, Gaussians and the affine map.

    Attributes
    ----------
    layout : JointLayout
        The joints in the fitted input's skeleton.
    source_space, reference_space : SampleSpace
        Fitted on the input and on the reference (decoding uses the reference's anchors).
    source, reference : Gaussians
    matrix : ndarray of shape (n_joints, 3, 3)
    offset : ndarray of shape (n_joints, 3)
        ``x' = matrix[j] @ x + offset[j]`` on the samples.
    strength : ndarray of shape (n_joints,)
    jerks : Jerks, optional
        The accelerations the jitter bound was fitted with.
    fast_excess : ndarray of shape (n_joints, 3, 3), optional
        With ``jitter="band"``: what the jitter bound takes off the matrix, applied to the
        samples' fast band only (``x' = matrix @ x + offset - fast_excess @ fast(x)``).
    band : FastBand, optional
        The split into slow and fast bands, for clips of the fitted input's frame rate.
    """

    layout: JointLayout
    source_space: SampleSpace
    reference_space: SampleSpace
    source: Gaussians
    reference: Gaussians
    matrix: np.ndarray
    offset: np.ndarray
    strength: np.ndarray
    jerks: Jerks | None = None
    fast_excess: np.ndarray | None = None
    band: FastBand | None = None
    partial: np.ndarray = field(init=False, repr=False)
    """Joints (rows) with strength below 1, blended towards the input."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "partial", np.flatnonzero(self.strength < 1.0))

    def unwrapper(self) -> Unwrapper:
        """A fresh unwrapping state for one clip, starting on the fitted branch."""
        branch = self.source_space.branch_
        return Unwrapper(None if branch is None else branch.ravel())

    def band_state(self) -> BandState | None:
        """A fresh band split for one clip, if this map bounds the fast band only."""
        return None if self.band is None or self.fast_excess is None else self.band.state()

    def _mapped(self, angles: np.ndarray, band: BandState | None) -> np.ndarray:
        """The mapped samples of unwrapped ``angles`` (n_frames, n_joints, 3), the fast band's
        excess taken off with ``jitter="band"``."""
        samples = self.source_space.encode(angles)
        mapped = apply_affine(samples, self.matrix, self.offset)
        if band is not None and self.fast_excess is not None:
            fast = band.split(samples.reshape(samples.shape[0], -1)).reshape(samples.shape)
            mapped -= apply_affine(fast, self.fast_excess, np.zeros_like(self.offset))
        return mapped

    def apply(self, block: np.ndarray, layout: JointLayout, unwrap: Unwrapper, band: BandState | None = None) -> None:
        """Style, in place, the angles at ``layout`` of ``block`` (channel rows, column-major
        for speed), whose other columns are left alone; ``band`` carries the clip's band split
        (:meth:`band_state`)."""
        n = block.shape[0]
        # of a column-major block: column-major, what the kernels read fastest (a row has no
        # layout to keep, and ``take`` copies it in a fraction of the time)
        near = unwrap(block.take(layout.flat, axis=1) if n == 1 else block[:, layout.flat])
        styled: np.ndarray | None = None
        if self.mapper is not None:
            self.mapper(near, block, layout.columns)
            if self.partial.size:
                styled = block[:, layout.flat].reshape(n, -1, 3)
        else:
            angles = near.reshape(n, -1, 3)
            styled = self.reference_space.decode(self._mapped(angles, band), angles)
        if styled is not None:
            block[:, layout.flat] = self._blend(styled, near.reshape(n, -1, 3)).reshape(n, -1)

    @cached_property
    def mapper(self) -> Mapper | None:
        """The one-pass encode, map and decode of the spaces, if they have one (not for a map
        that treats the fast band apart)."""
        if self.fast_excess is not None:
            return None
        return self.source_space.mapper(self.reference_space, self.matrix, self.offset)

    def _blend(self, styled: np.ndarray, near: np.ndarray) -> np.ndarray:
        """Styled Euler angles (n_frames, n_joints, 3) blended towards the input's by strength."""
        if not self.partial.size:
            return styled
        from .kernels import slerp_euler  # compiled on first use

        partial = self.partial
        styled = styled.copy()
        styled[:, partial] = slerp_euler(near[:, partial], styled[:, partial], self.partial_axes,
                                         self.strength[partial])
        return styled

    @cached_property
    def partial_axes(self) -> np.ndarray:
        """Axis indices (n_partial, 3) of the partial joints' rotation orders (a clip transformed
        has the fitted orders), found once rather than every frame."""
        return order_axes(tuple(self.layout.orders[k] for k in self.partial))


class Restyler:
    """A fitted transfer applied to one clip's consecutive blocks of rows (of any length, a
    single frame included), carrying the unwrapping state (and the pelvis's and feet's) from
    block to block.

    Made by :meth:`~motionstyle.transfer.StyleTransfer.restyler`; its ``transform``, the file pipeline
    and :class:`~motionstyle.stream.StyleStream` all apply a transfer through one.
    """

    def __init__(self, steps: list[tuple[FittedMap, JointLayout]], skeleton: Skeleton,
                 feet: FootCleanup | None = None, sway: PelvisSway | None = None,
                 legs: LegsUnderPelvis | None = None) -> None:
        self.skeleton = skeleton
        self._steps = steps
        self._feet = feet
        self._sway = None if sway is None or sway.scale == 1.0 else sway.on(skeleton)
        self._legs = None if legs is None else legs.on(skeleton)
        self._compiled = feet is not None or any(fitted.mapper is not None for fitted, _ in steps)
        """Whether compiled kernels do the work (then they copy the blocks too)."""
        self.reset()

    def reset(self) -> None:
        """Start a new clip (forget the previous frames)."""
        self._unwrappers = [fitted.unwrapper() for fitted, _ in self._steps]
        self._bands = [fitted.band_state() for fitted, _ in self._steps]
        self._cleaner: FootCleaner | None = None if self._feet is None else self._feet.cleaner()
        self._swaying: SwayState | None = None if self._sway is None else self._sway.state()
        self._legs_state: BandState | None = None if self._legs is None else self._legs.state()

    def restart_feet(self) -> None:
        """Start the foot clean-up afresh (the root back on the input's path, no foot planted),
        the rest of the state carried on: where styling begins in the middle of a clip."""
        self._cleaner = None if self._feet is None else self._feet.cleaner()

    @property
    def maps(self) -> list[FittedMap]:
        """The fitted maps, in the order they are applied."""
        return [fitted for fitted, _ in self._steps]

    def frame(self, frame: np.ndarray, out: np.ndarray) -> np.ndarray:
        """One frame of shape (n_channels,) styled into ``out`` (a live stream's path): a block
        of one row."""
        self(frame[None], out[None])
        return out

    def replace_maps(self, maps: list[FittedMap]) -> None:
        """Apply refitted maps (same joints, in the same order) from the next block on,
        keeping the unwrapping state (what a live stream that refits needs)."""
        if [m.layout.names for m in maps] != [m.layout.names for m, _ in self._steps]:
            raise SkeletonError("the refitted maps are for other joints")
        self._steps = [(m, layout) for m, (_, layout) in zip(maps, self._steps)]

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the styled block into ``out``: a copy of ``rows`` with the fitted joints mapped."""
        pelvis = None if self._legs is None else self._legs.input_pelvis(rows)
        if out is not rows and self._compiled and rows.shape[0] > 1:
            from .kernels import gather_columns  # loaded already

            gather_columns(rows, np.arange(rows.shape[1]), out)
        elif out is not rows:
            out[...] = rows
        for (fitted, layout), unwrap, band in zip(self._steps, self._unwrappers, self._bands):  # disjoint joints
            fitted.apply(out, layout, unwrap, band)
        if self._legs is not None:
            assert self._legs_state is not None and pelvis is not None
            self._legs.apply(pelvis, out, self._legs_state)
        if self._sway is not None and self._swaying is not None:
            self._sway.apply(out, self._swaying)
        if self._cleaner is not None:
            self._cleaner(rows, out)
        return out


def layout_for(fitted: FittedMap, skeleton: Skeleton) -> JointLayout:
    """``fitted``'s joints in ``skeleton`` (a clip transformed), with the fitted rotation orders.

    Raises
    ------
    SkeletonError
        If ``skeleton`` lacks a fitted joint or has another rotation order for it.
    """
    layout = fitted.layout if skeleton is None else JointLayout.of(skeleton, fitted.layout.names)
    for name, have, want in zip(layout.names, layout.orders, fitted.layout.orders):
        if have != want:
            raise SkeletonError(f"joint {name!r} has rotation order {have}, the map was fitted on {want}")
    return layout
