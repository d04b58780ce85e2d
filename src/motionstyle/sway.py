"""The pelvis within each stride: its turn scaled to the reference's, its legs kept under its roll.

Walking, the pelvis turns about the vertical with every step (the pelvic rotation, about 16°
peak to peak in a brisk walk, half that in a proud or a hesitant one). ``root="tilt"`` maps the
pelvis's tilt and keeps its heading, so without :class:`PelvisSway` the styled walk keeps the
input's pelvic rotation: a proud output turned its hips 17° peak to peak against the
reference's 8°. And the legs hang from the pelvis, so without :class:`LegsUnderPelvis` the
mapped tilt swings the planted legs sideways and the walk waddles.

The heading angle about the up axis is split by a causal high-pass (:class:`~motionstyle.bands.FastBand`
at :data:`SWAY_HZ`, below any stride frequency, above a path's turning) into the path's heading
and the sway around it; the sway is scaled by one factor per transfer, chosen so that the
styled input's sway, measured the same way, has the reference's spread (Eq. 2 of the method in
one dimension, on the sway). The path's heading is untouched, and a factor of 1 changes
nothing. Causal, carried from block to block, so files, memory and a live stream agree. The
causal split leads the sway by about 28° at a 0.9 Hz stride, so a reference swaying less than
about half as much as the input is approached, not reached (the nearest spread is taken).

Examples
--------
>>> import numpy as np
>>> yaw_first = np.array([[30.0, 0.0, 0.0]])  # Yrotation Xrotation Zrotation, Y up
>>> round(float(heading_deg(yaw_first, "YXZ", np.array([0.0, 1.0, 0.0]))[0]), 6)
30.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .bands import BandState, FastBand
from .motion import ClipSource
from .rotations import order_axes
from .skeleton import Skeleton
from .spaces import JointLayout, SampleSpace

SWAY_HZ = 0.3
"""Where the sway starts: below the slowest stride frequency of the shared walks (0.6 Hz), above a
path's turning."""
LEGS_HZ = 0.1
"""Where the legs' share of the pelvis's swing starts (:class:`LegsUnderPelvis`): well below the
slowest stride (0.6 Hz), so the causal high-pass takes a stride's swing nearly whole (its phase
lead at 0.6 Hz is 14°, at 1 Hz 8°), and above a style's posture held for many strides."""
MAX_SCALE = 3.0
"""The largest factor the sway is scaled by (a reference swaying much more than a nearly rigid
input would otherwise amplify the input's noise)."""


def heading_deg(angles_deg: np.ndarray, order: str, up: np.ndarray) -> np.ndarray:
    """The heading (twist about ``up``, degrees, wrapped to ±180°) of one joint's Euler angles
    (n_frames, 3)."""
    from . import kernels  # compiled on first use

    return kernels.headings(angles_deg, order_axes((order,))[0], up)


class SwayState:
    """One clip's carried state: the unwrapped heading and the high-pass (made by
    :meth:`PelvisSway.state`)."""

    def __init__(self, band: BandState) -> None:
        self._band = band
        self._last: tuple[float, float] | None = None  # the last heading, as read and unwrapped

    def sway(self, heading: np.ndarray) -> np.ndarray:
        """The sway (degrees) of the clip's next consecutive headings (wrapped)."""
        read, unwrapped = (heading[0], heading[0]) if self._last is None else self._last
        steps = (np.diff(heading, prepend=read) + 180.0) % 360.0 - 180.0
        unwrapped = np.cumsum(np.concatenate([[unwrapped], steps]))[1:]  # frame after frame, as a stream adds
        self._last = (float(heading[-1]), float(unwrapped[-1]))
        return self._band.split(unwrapped[:, None])[:, 0]


@dataclass(frozen=True, eq=False)
class PelvisSway:
    """The fitted sway scaling of one pelvis joint.

    Attributes
    ----------
    joint : str
    columns : ndarray of shape (3,)
        The pelvis's rotation channels in the rows.
    order : str
        Their rotation order.
    up : ndarray of shape (3,)
    band : FastBand
        The high-pass for the clips' frame rate.
    scale : float
        What the sway is multiplied by.
    source_spread, reference_spread : float
        The input's and the reference's sway, standard deviation in degrees.
    """

    joint: str
    columns: np.ndarray
    order: str
    up: np.ndarray
    band: FastBand
    scale: float
    source_spread: float
    reference_spread: float

    @classmethod
    def fit(cls, source: ClipSource, joint: str, up: np.ndarray, reference_spread: float) -> PelvisSway:
        """The scaling that gives ``source`` (the pelvis's heading is the same after the tilt map)
        a sway of ``reference_spread`` degrees, or the nearest spread a causal split reaches."""
        layout = JointLayout.of(source.skeleton, [joint])
        up = np.asarray(up, dtype=np.float64)
        band = FastBand.design(source.frame_time, SWAY_HZ)
        sway = _sway_of(source, layout, up, band)
        # the output's sway is HP(h - (1 - s) HP(h)) = a - (1 - s) b: solve its spread for s
        again = SwayState(band.state()).sway(sway)
        scale = _scale_for(sway, again, reference_spread)
        return cls(joint, layout.flat, layout.orders[0], up, band, scale, float(np.std(sway)), reference_spread)

    def on(self, skeleton: Skeleton) -> PelvisSway:
        """This scaling for rows of ``skeleton`` (the same joint, its columns there)."""
        return replace(self, columns=JointLayout.of(skeleton, [self.joint]).flat)

    def state(self) -> SwayState:
        """A fresh state for one clip."""
        return SwayState(self.band.state())

    def apply(self, out: np.ndarray, state: SwayState) -> None:
        """Scale the sway of the pelvis in the rows ``out`` (in place)."""
        from . import kernels  # compiled on first use

        angles = out[:, self.columns]
        axes = order_axes((self.order,))[0]
        sway = state.sway(kernels.headings(angles, axes, self.up))
        out[:, self.columns] = kernels.turn_about(angles, axes, self.up, -(1.0 - self.scale) * sway)


def sway_spread(clip: ClipSource, joint: str, up: np.ndarray) -> float:
    """The standard deviation (degrees) of the sway of ``joint`` in ``clip``."""
    band = FastBand.design(clip.frame_time, SWAY_HZ)
    return float(np.std(_sway_of(clip, JointLayout.of(clip.skeleton, [joint]), np.asarray(up, float), band)))


@dataclass(frozen=True, eq=False)
class SwayTiltMoments:
    """How a clip's sway moves with its pelvis tilt: what carrying the sway onto a rig whose
    pelvis frame is tilted against the clip's needs. There the heading is this one plus, to first
    order, ``g · v`` of the tilt sample v, so the sway's variance is
    ``spread² + 2 g · cross + gᵀ · cov · g`` (:meth:`carried`).

    Attributes
    ----------
    spread : float
        The sway's standard deviation (degrees), as :func:`sway_spread` measures it.
    cross : ndarray of shape (3,)
        The sway's covariance with the samples of the pelvis tilt (a fitted
        :class:`~motionstyle.spaces.TiltSpace`'s, degrees), high-passed as the heading is.
    cov : ndarray of shape (3, 3)
        The covariance of those high-passed samples.
    n_frames : int
    """

    spread: float
    cross: np.ndarray
    cov: np.ndarray
    n_frames: int

    @classmethod
    def of_clip(cls, clip: ClipSource, joint: str, up: np.ndarray, tilt: SampleSpace) -> SwayTiltMoments:
        """The moments of ``joint``'s sway in ``clip`` with the samples of the fitted ``tilt``."""
        layout = JointLayout.of(clip.skeleton, [joint])
        band = FastBand.design(clip.frame_time, SWAY_HZ)
        sway = _sway_of(clip, layout, np.asarray(up, float), band)
        samples = np.concatenate([tilt.encode(block)[:, 0] for block in layout.angle_blocks(clip, tilt.orders)()])
        tilts = band.state().split(samples)
        spread = float(np.std(sway))
        sway, tilts = sway - sway.mean(), tilts - tilts.mean(axis=0)
        return cls(spread, tilts.T @ sway / len(sway), tilts.T @ tilts / len(sway), len(sway))

    @classmethod
    def pooled(cls, parts: Sequence[SwayTiltMoments]) -> SwayTiltMoments:
        """The clips' moments together, weighed by their frames (the spread: the root mean square
        of theirs)."""
        n = [part.n_frames for part in parts]
        spread = math.sqrt(sum(part.spread ** 2 * k for part, k in zip(parts, n)) / sum(n))
        cross = sum(part.cross * k for part, k in zip(parts, n)) / sum(n)
        cov = sum(part.cov * k for part, k in zip(parts, n)) / sum(n)
        return cls(spread, np.asarray(cross), np.asarray(cov), sum(n))

    def carried(self, spread: float, gradient: np.ndarray) -> float:
        """``spread``, the sway's (degrees), where the heading gains ``gradient · v`` of the tilt sample v."""
        g = np.asarray(gradient, dtype=np.float64)
        return float(np.sqrt(max(0.0, spread ** 2 + 2.0 * g @ self.cross + g @ self.cov @ g)))


def _sway_of(clip: ClipSource, layout: JointLayout, up: np.ndarray, band: FastBand) -> np.ndarray:
    """The sway (degrees, every frame) of the one joint of ``layout`` in ``clip``."""
    headings = [heading_deg(rows[:, layout.flat], layout.orders[0], up) for rows in clip.chunks()]
    return SwayState(band.state()).sway(np.concatenate(headings))


def _scale_for(a: np.ndarray, b: np.ndarray, spread: float) -> float:
    """The s in [0, MAX_SCALE] whose ``a - (1 - s) b`` has standard deviation closest to ``spread``."""
    a, b = a - a.mean(), b - b.mean()
    # var(a - t b) = aa - 2 t ab + t² bb with t = 1 - s
    aa, ab, bb = float(a @ a) / a.size, float(a @ b) / a.size, float(b @ b) / a.size
    if bb <= 0.0:
        return 1.0
    disc = ab * ab - bb * (aa - spread * spread)
    t_min = ab / bb
    if disc < 0.0:
        t = t_min
    else:
        roots = [(ab - math.sqrt(disc)) / bb, (ab + math.sqrt(disc)) / bb]
        t = min(roots, key=lambda r: abs(r))  # the smaller change
    return float(np.clip(1.0 - t, 0.0, MAX_SCALE))


@dataclass(frozen=True, eq=False)
class LegsUnderPelvis:
    """The legs keep their world rotation while the tilt map swings the pelvis within each stride.

    ``root="tilt"`` maps the pelvis's tilt, and the legs hang from the pelvis: where the mapped
    pelvis rolls in another rhythm than the input's, its planted legs swing sideways, the root
    follows the feet (the foot clean-up) and the walk waddles. A proud output's pelvis went 21 cm
    from side to side against the reference's 7 (and the outputs' paths measured up to 18%
    longer than the ground they cover). Here the first rotating joint of each leg below the
    pelvis (the thigh, or a hip joint such as CMU's ``LHipJoint``, which the foot clean-up's legs
    skip) takes the within-stride part of the tilt map's change, ``P_map⁻¹ · P_in`` (its rotation
    vector high-passed at :data:`LEGS_HZ`), as hips under a rolling pelvis do. The slow part, the
    style's posture (a lean, a tilt held through the walk), still reaches the legs, and so does
    the scaled sway (:class:`PelvisSway`, applied after): a pelvis turning about the vertical
    carries its legs, and the stride, with it. Causal, carried from block to block, so files,
    memory and a live stream agree. An upper-body transfer that tilts the pelvis keeps, so, its
    legs where the input has them in the world (their channels change by the pelvis's swing).

    Attributes
    ----------
    pelvis : str
    band : FastBand
        The high-pass for the clips' frame rate.
    pelvis_columns, leg_columns : ndarray or None
        The pelvis's rotation channels and the legs' first rotating joints' (3 each) in the
        rows, and ``pelvis_axes``, ``leg_axes`` their rotation orders' axes
        (:func:`~motionstyle.rotations.order_axes`): set by :meth:`on`, None before.
    """

    pelvis: str
    band: FastBand
    pelvis_columns: np.ndarray | None = None
    leg_columns: np.ndarray | None = None
    pelvis_axes: np.ndarray | None = None
    leg_axes: np.ndarray | None = None

    @classmethod
    def design(cls, pelvis: str, frame_time: float) -> LegsUnderPelvis:
        """The legs of ``pelvis`` for clips of ``frame_time`` seconds per frame."""
        return cls(pelvis, FastBand.design(frame_time, LEGS_HZ))

    def on(self, skeleton: Skeleton) -> LegsUnderPelvis:
        """These legs in rows of ``skeleton``: each branch below the pelvis outside its upper
        body (:class:`~motionstyle.groups.BodyGroups`), down to its first joint with rotation
        channels."""
        from .groups import BodyGroups

        joint = skeleton.index(self.pelvis)
        upper = set(BodyGroups.from_skeleton(skeleton).groups["upper-body"])
        legs = []
        for leg in skeleton.children[joint]:
            while not skeleton.has_rotation(leg) and len(skeleton.children[leg]) == 1:
                leg = skeleton.children[leg][0]
            if leg not in upper and skeleton.has_rotation(leg):
                legs.append(leg)
        return replace(self, pelvis_columns=skeleton.rotation_index[joint],
                       leg_columns=skeleton.rotation_index[legs].reshape(-1),
                       pelvis_axes=order_axes((skeleton.rotation_order(joint),))[0],
                       leg_axes=order_axes(tuple(skeleton.rotation_order(j) for j in legs)))

    def state(self) -> BandState:
        """A fresh state for one clip."""
        return self.band.state()

    def input_pelvis(self, rows: np.ndarray) -> np.ndarray:
        """The input's pelvis angles of a block, kept before the block is styled (in place)."""
        assert self.pelvis_columns is not None, "LegsUnderPelvis.on(skeleton) first"
        return np.array(rows[:, self.pelvis_columns])

    def apply(self, input_pelvis: np.ndarray, out: np.ndarray, state: BandState) -> None:
        """Turn the legs of the styled rows ``out`` (in place) by the within-stride part of the
        pelvis's change from ``input_pelvis``."""
        from . import kernels  # compiled on first use

        assert self.leg_columns is not None and self.leg_axes is not None and self.pelvis_axes is not None, \
            "LegsUnderPelvis.on(skeleton) first"
        if not self.leg_axes.shape[0]:
            return
        n = out.shape[0]
        change = kernels.rotation_change(out[:, self.pelvis_columns], input_pelvis, self.pelvis_axes)
        legs = out[:, self.leg_columns].reshape(n, -1, 3)
        turned = kernels.turn_by(legs, self.leg_axes, state.split(change))
        out[:, self.leg_columns] = turned.reshape(n, -1)
