"""Per-joint Gaussian statistics of Euler-angle triples (Kilias & Mousas 2017, Sec. 3).

All covariances use ``ddof=0`` (the maximum-likelihood estimate), for input and reference
alike, so a linear map fitted on them reproduces the reference covariance exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .errors import SkeletonError, StatisticsError
from .fk import up_axis
from .groups import BodyGroups
from .motion import Motion
from .rotations import (
    euler_to_quat,
    gimbal_lock_fraction,
    log_map_deg,
    mean_rotation,
    reorder_euler_deg,
    swing_twist,
    unwrap_deg,
)

SPACES = ("euler", "rotvec")


@dataclass(frozen=True, eq=False)
class JointStats:
    """Mean and covariance of each joint's three (unwrapped) Euler angles.

    Attributes
    ----------
    names : tuple of str
        Joint names, one per row of ``mean``.
    orders : tuple of str
        Each joint's rotation order (the meaning of its three angles), e.g. ``"ZXY"``.
    mean : ndarray of shape (n_joints, 3)
        Mean angles in degrees, in each joint's channel order.
    cov : ndarray of shape (n_joints, 3, 3)
        Covariance in degrees², ``ddof=0``.
    n_frames : int
        Number of samples the statistics come from.
    first : ndarray of shape (n_joints, 3)
        The first sample (unwrapped): the 360° branch the statistics live on.
    gimbal_fraction : ndarray of shape (n_joints,)
        Fraction of frames whose middle angle is within 10° of ±90° (gimbal lock).
    space : {"euler", "rotvec"}
        What the samples are: the file's Euler angles (unwrapped), or rotation vectors
        (degrees) of each rotation relative to ``anchor``.
    anchor : ndarray of shape (n_joints, 4) or None
        ``rotvec`` only: each joint's mean rotation (chordal mean quaternion, x y z w).
    """

    names: tuple[str, ...]
    orders: tuple[str, ...]
    mean: np.ndarray
    cov: np.ndarray
    n_frames: int
    first: np.ndarray
    gimbal_fraction: np.ndarray
    space: str = "euler"
    anchor: np.ndarray | None = None

    @classmethod
    def from_angles(cls, angles_deg: np.ndarray, names: tuple[str, ...], orders: tuple[str, ...]) -> "JointStats":
        """Statistics of already unwrapped angles of shape (n_frames, n_joints, 3).

        Raises
        ------
        StatisticsError
            If there are no frames or a value is not finite.
        """
        x = np.asarray(angles_deg, dtype=np.float64)
        if x.ndim != 3 or x.shape[1:] != (len(names), 3) or len(orders) != len(names):
            raise StatisticsError(f"angles must have shape (n_frames, {len(names)}, 3), got {x.shape}")
        if x.shape[0] == 0:
            raise StatisticsError("no frames to compute statistics from")
        if not np.isfinite(x).all():
            raise StatisticsError("angles contain NaN or infinite values")
        mean = x.mean(axis=0)
        centred = x - mean
        cov = np.einsum("fja,fjb->jab", centred, centred) / x.shape[0]
        return cls(tuple(names), tuple(orders), mean, 0.5 * (cov + cov.transpose(0, 2, 1)),
                   x.shape[0], x[0].copy(), gimbal_lock_fraction(x))

    @classmethod
    def from_motion(cls, motion: Motion, names: tuple[str, ...] | list[str],
                    orders: tuple[str, ...] | None = None, space: str = "euler") -> "JointStats":
        """Statistics of the named joints of ``motion`` (see :meth:`from_motions`)."""
        return cls.from_motions([motion], names, orders, space)

    @classmethod
    def from_motions(cls, motions: list[Motion], names: tuple[str, ...] | list[str],
                     orders: tuple[str, ...] | None = None, space: str = "euler") -> "JointStats":
        """Pooled statistics of the named joints over one or more clips.

        Parameters
        ----------
        motions : list of Motion
            Clips with these joints (matched by name).
        orders : tuple of str, optional
            Rotation order to express each joint's angles in (default: the first clip's).
        space : {"euler", "rotvec"}
            ``euler``: angles unwrapped along time per clip, later clips moved by whole turns
            onto the first clip's branch. ``rotvec``: rotation vectors relative to the
            joint's chordal mean rotation over all clips (order-independent).
        """
        if space not in SPACES:
            raise StatisticsError(f"unknown space {space!r}; choose from {', '.join(SPACES)}")
        names = tuple(names)
        raw = []
        for motion in motions:
            skel = motion.skeleton
            joints = [skel.index(n) for n in names]
            own = tuple(skel.rotation_order(j) for j in joints)
            if any(not o for o in own):
                raise StatisticsError("a requested joint has no rotation channels")
            orders = own if orders is None else tuple(orders)
            angles = motion.channels[:, skel.rotation_index[joints]]
            for k, (have, want) in enumerate(zip(own, orders)):
                if have != want:
                    angles[:, k] = reorder_euler_deg(angles[:, k], have, want)
            raw.append(angles)
        if space == "rotvec":
            quats = [euler_to_quat(a, orders) for a in raw]
            anchor = mean_rotation(np.concatenate(quats))
            samples = [log_map_deg(anchor, q) for q in quats]
        else:
            anchor = None
            samples = []
            for angles in raw:
                flat = unwrap_deg(angles.reshape(angles.shape[0], -1)).reshape(angles.shape)
                if samples:
                    flat = flat - 360.0 * np.round((flat.mean(axis=0) - samples[0].mean(axis=0)) / 360.0)
                samples.append(flat)
        stats = None
        for angles, sample in zip(raw, samples):
            part = cls.from_angles(sample, names, orders)
            part = replace(part, space=space, anchor=anchor, gimbal_fraction=gimbal_lock_fraction(angles))
            stats = part if stats is None else stats.combine(part)
        return stats

    def combine(self, later: "JointStats") -> "JointStats":
        """Statistics of this clip followed by ``later`` (Chan et al.'s pairwise update), so
        long clips can be summarised chunk by chunk and several clips pooled."""
        if later.names != self.names or later.orders != self.orders or later.space != self.space:
            raise StatisticsError("cannot combine statistics of different joints, orders or spaces")
        if self.anchor is not None and not np.array_equal(self.anchor, later.anchor):
            raise StatisticsError("cannot combine rotation-vector statistics about different anchors")
        n_a, n_b = self.n_frames, later.n_frames
        n = n_a + n_b
        delta = later.mean - self.mean
        mean = self.mean + delta * (n_b / n)
        cov = (self.cov * n_a + later.cov * n_b) / n + np.einsum("ja,jb->jab", delta, delta) * (n_a * n_b / n**2)
        gimbal = (self.gimbal_fraction * n_a + later.gimbal_fraction * n_b) / n
        return replace(self, mean=mean, cov=cov, n_frames=n, gimbal_fraction=gimbal)

    def eigen(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (descending, clipped at 0) and eigenvectors (columns) of each covariance.

        Returns
        -------
        eigenvalues : ndarray of shape (n_joints, 3)
        eigenvectors : ndarray of shape (n_joints, 3, 3)
            ``eigenvectors[j, :, k]`` belongs to ``eigenvalues[j, k]``.
        """
        values, vectors = np.linalg.eigh(self.cov)
        return np.clip(values[:, ::-1], 0.0, None), vectors[:, :, ::-1]

    def subset(self, names: list[str] | tuple[str, ...]) -> "JointStats":
        """The statistics of the named joints only, in that order."""
        rows = [self.names.index(n) for n in names]
        return replace(self, names=tuple(names), orders=tuple(self.orders[r] for r in rows),
                       mean=self.mean[rows], cov=self.cov[rows], first=self.first[rows],
                       gimbal_fraction=self.gimbal_fraction[rows],
                       anchor=None if self.anchor is None else self.anchor[rows])


def tilt_stats(motions: list[Motion], up=None) -> JointStats:
    """Statistics of the pelvis tilt (the root rotation's swing away from the up axis) over one or
    more clips: rotation vectors about the mean tilt (``space="tilt"``). Each clip's up axis is
    ``up`` or found from its own data."""
    tilts, joint, order = [], None, None
    for motion in motions:
        skel = motion.skeleton
        pelvis = [j for j in BodyGroups.from_skeleton(skel).groups["root"] if skel.has_rotation(j)]
        if not pelvis:
            raise SkeletonError("root='tilt': the root chain has no rotation channels")
        if joint is not None and skel.names[pelvis[-1]] != joint:
            raise SkeletonError(f"root='tilt': pelvis {skel.names[pelvis[-1]]!r} is not {joint!r}")
        joint, order = skel.names[pelvis[-1]], skel.rotation_order(pelvis[-1])
        axis = np.asarray(up, float) if up is not None else up_axis(motion)
        quats = euler_to_quat(motion.channels[:, skel.rotation_index[pelvis[-1]]][:, None], (order,))
        tilts.append(swing_twist(quats[:, 0], axis)[1][:, None])
    anchor = mean_rotation(np.concatenate(tilts))
    stats = None
    for tilt in tilts:
        part = replace(JointStats.from_angles(log_map_deg(anchor, tilt), (joint,), (order,)),
                       space="tilt", anchor=anchor)
        stats = part if stats is None else stats.combine(part)
    return stats


def sqrtm_psd(cov: np.ndarray) -> np.ndarray:
    """Symmetric square root of each positive semi-definite matrix in a stack (..., 3, 3)."""
    values, vectors = np.linalg.eigh(cov)
    root = np.sqrt(np.clip(values, 0.0, None))
    return (vectors * root[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def gaussian_w2(mean_a: np.ndarray, cov_a: np.ndarray, mean_b: np.ndarray, cov_b: np.ndarray) -> np.ndarray:
    """2-Wasserstein distance between Gaussians, per joint, in the units of the means (degrees).

    W2² = |μa − μb|² + tr(Ca + Cb − 2 (Cb^½ Ca Cb^½)^½).
    """
    root_b = sqrtm_psd(cov_b)
    cross = sqrtm_psd(root_b @ cov_a @ root_b)
    trace = np.trace(cov_a + cov_b - 2.0 * cross, axis1=-2, axis2=-1)
    return np.sqrt(np.clip(np.sum((mean_a - mean_b) ** 2, axis=-1) + trace, 0.0, None))
