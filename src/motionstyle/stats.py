"""Per-joint Gaussian statistics of Euler-angle triples (Kilias & Mousas 2017, Sec. 3).

All covariances use ``ddof=0`` (the maximum-likelihood estimate), for input and reference
alike, so a linear map fitted on them reproduces the reference covariance exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import StatisticsError


@dataclass(frozen=True, eq=False)
class JointStats:
    """Mean and covariance of each joint's three angles.

    Attributes
    ----------
    names : tuple of str
        Joint names, one per row of ``mean``.
    mean : ndarray of shape (n_joints, 3)
        Mean angles in degrees, in each joint's channel order.
    cov : ndarray of shape (n_joints, 3, 3)
        Covariance in degrees², ``ddof=0``.
    n_frames : int
        Number of samples the statistics come from.
    """

    names: tuple[str, ...]
    mean: np.ndarray
    cov: np.ndarray
    n_frames: int

    @classmethod
    def from_angles(cls, angles_deg: np.ndarray, names: tuple[str, ...]) -> "JointStats":
        """Statistics of already unwrapped angles of shape (n_frames, n_joints, 3).

        Raises
        ------
        StatisticsError
            If there are no frames or a value is not finite.
        """
        x = np.asarray(angles_deg, dtype=np.float64)
        if x.ndim != 3 or x.shape[1:] != (len(names), 3):
            raise StatisticsError(f"angles must have shape (n_frames, {len(names)}, 3), got {x.shape}")
        if x.shape[0] == 0:
            raise StatisticsError("no frames to compute statistics from")
        if not np.isfinite(x).all():
            raise StatisticsError("angles contain NaN or infinite values")
        mean = x.mean(axis=0)
        centred = x - mean
        cov = np.einsum("fja,fjb->jab", centred, centred) / x.shape[0]
        return cls(tuple(names), mean, 0.5 * (cov + cov.transpose(0, 2, 1)), x.shape[0])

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
        return JointStats(tuple(names), self.mean[rows], self.cov[rows], self.n_frames)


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
