"""Per-joint Gaussians of 3-D samples (Kilias & Mousas 2017, Sec. 3) and distances between them.

What the samples are (unwrapped Euler angles, rotation vectors, pelvis tilt) is the business of
:mod:`motionstyle.spaces`; here they are plain numbers. All covariances use ``ddof=0`` (the
maximum-likelihood estimate), for input and reference alike, so a linear map fitted on them
reproduces the reference covariance exactly.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = rng.normal(size=(1000, 2, 3))
>>> whole = Gaussians.from_samples(x, ("A", "B"))
>>> halves = Gaussians.from_samples(x[:400], ("A", "B")).combine(Gaussians.from_samples(x[400:], ("A", "B")))
>>> bool(np.allclose(whole.cov, halves.cov)), halves.n_frames
(True, 1000)
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple, TypeVar

import numpy as np

from .errors import StatisticsError
from .rotations import outer_sums


@dataclass(frozen=True, eq=False)
class Gaussians:
    """Mean and covariance of each joint's 3-D samples.

    Attributes
    ----------
    names : tuple of str
        Joint names, one per row of ``mean``.
    mean : ndarray of shape (n_joints, 3)
        Mean sample (degrees).
    cov : ndarray of shape (n_joints, 3, 3)
        Covariance (degrees²), ``ddof=0``, symmetric.
    n_frames : int
        Number of samples.
    """

    names: tuple[str, ...]
    mean: np.ndarray
    cov: np.ndarray
    n_frames: int

    @classmethod
    def from_samples(cls, samples: np.ndarray, names: tuple[str, ...] | list[str]) -> Gaussians:
        """The Gaussians of samples of shape (n_frames, n_joints, 3).

        Raises
        ------
        StatisticsError
            If there are no frames or a value is not finite.
        """
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim != 3 or x.shape[1:] != (len(names), 3):
            raise StatisticsError(f"samples must have shape (n_frames, {len(names)}, 3), got {x.shape}")
        if x.shape[0] == 0:
            raise StatisticsError("no frames to compute statistics from")
        if not np.isfinite(x).all():
            raise StatisticsError("samples contain NaN or infinite values")
        with np.errstate(over="ignore", invalid="ignore"):
            mean = x.mean(axis=0)
            centred = x - mean
            cov = outer_sums(centred) / x.shape[0]
        bad = ~(np.isfinite(mean).all(axis=1) & np.isfinite(cov).all(axis=(1, 2)))
        if bad.any():
            joints = ", ".join(n for n, b in zip(names, bad) if b)
            raise StatisticsError(f"values too large for statistics (they overflow) in joints {joints}")
        return cls(tuple(names), mean, 0.5 * (cov + cov.transpose(0, 2, 1)), x.shape[0])

    def combine(self, later: Gaussians, weights: tuple[float, float] | None = None) -> Gaussians:
        """The Gaussians of these samples and ``later``'s together (Chan et al.'s pairwise
        update), so long clips are summarised chunk by chunk and clips are pooled exactly.

        ``weights`` weigh the two sides (default: their frame counts); a running estimate
        that forgets passes its decayed weight and the new samples' (exponential forgetting).
        ``n_frames`` counts the frames either way.
        """
        if later.names != self.names:
            raise StatisticsError("cannot combine statistics of different joints")
        w_a, w_b = (self.n_frames, later.n_frames) if weights is None else weights
        w = w_a + w_b
        delta = later.mean - self.mean
        mean = self.mean + delta * (w_b / w)
        cov = (self.cov * w_a + later.cov * w_b) / w + (delta[:, :, None] * delta[:, None, :]) * (w_a * w_b / w**2)
        return Gaussians(self.names, mean, cov, self.n_frames + later.n_frames)  # (not replace: a live frame's cost)

    def shifted(self, delta: np.ndarray) -> Gaussians:
        """The same Gaussians with every sample moved by ``delta`` (n_joints, 3)."""
        return replace(self, mean=self.mean + delta)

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

    def subset(self, names: list[str] | tuple[str, ...]) -> Gaussians:
        """The Gaussians of the named joints only, in that order."""
        rows = [self.names.index(n) for n in names]
        return replace(self, names=tuple(names), mean=self.mean[rows], cov=self.cov[rows])


@dataclass(frozen=True, eq=False)
class Accelerations:
    """How jerky each joint is: statistics of its samples' second differences along time.

    Attributes
    ----------
    names : tuple of str
    cov : ndarray of shape (n_joints, 3, 3)
        Second moment of the second differences (deg² per frame⁴; their mean is ~0).
    mean_norm : ndarray of shape (n_joints,)
        Mean length of the second differences (deg per frame²): what a viewer sees as jitter.
    n_frames : int
        Number of second differences.
    """

    names: tuple[str, ...]
    cov: np.ndarray
    mean_norm: np.ndarray
    n_frames: int

    @classmethod
    def from_samples(cls, samples: np.ndarray, names: tuple[str, ...] | list[str]) -> Accelerations:
        """The accelerations of consecutive samples (n_frames >= 3, n_joints, 3)."""
        second = samples[2:] - 2.0 * samples[1:-1] + samples[:-2]
        cov = outer_sums(second) / second.shape[0]
        return cls(tuple(names), cov, np.linalg.norm(second, axis=-1).mean(axis=0), second.shape[0])

    def combine(self, later: Accelerations, weights: tuple[float, float] | None = None) -> Accelerations:
        """These accelerations and ``later``'s together, weighed as :meth:`Gaussians.combine`."""
        w_a, w_b = (self.n_frames, later.n_frames) if weights is None else weights
        w = w_a + w_b
        a, b = w_a / w, w_b / w
        return replace(self, cov=a * self.cov + b * later.cov, mean_norm=a * self.mean_norm + b * later.mean_norm,
                       n_frames=self.n_frames + later.n_frames)

    def subset(self, names: list[str] | tuple[str, ...]) -> Accelerations:
        """The accelerations of the named joints only, in that order."""
        rows = [self.names.index(n) for n in names]
        return replace(self, names=tuple(names), cov=self.cov[rows], mean_norm=self.mean_norm[rows])

    @property
    def shape_factor(self) -> np.ndarray:
        """Mean length over root-mean-square length, per joint: 0.92 for isotropic Gaussian
        noise, lower for motion that is still most of the time and fast in bursts."""
        rms = np.sqrt(np.trace(self.cov, axis1=1, axis2=2))
        return np.where(rms > 0, self.mean_norm / np.where(rms > 0, rms, 1.0), 1.0)


class SecondDifferences:
    """:class:`Accelerations` of one clip's samples that arrive in consecutive blocks (the
    differences across block boundaries included)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self._names = names
        self._parts: list[Accelerations] = []
        self._previous: np.ndarray | None = None

    def add(self, samples: np.ndarray) -> None:
        """The clip's next samples (n_frames, n_joints, 3)."""
        joined = samples if self._previous is None else np.concatenate([self._previous, samples])
        if joined.shape[0] >= 3:
            self._parts.append(Accelerations.from_samples(joined, self._names))
        self._previous = joined[-2:]

    @property
    def parts(self) -> list[Accelerations]:
        """The blocks' accelerations so far (none before the third frame)."""
        return self._parts


class SampleStatistics(NamedTuple):
    """What a sample space learns from clips: the samples' Gaussians, their accelerations, and
    those of their slow and fast bands (:mod:`motionstyle.bands`) when asked for."""

    gaussians: Gaussians
    acceleration: Accelerations | None
    bands: tuple[Accelerations, Accelerations] | None = None
    """Accelerations of the slow and of the fast band."""


_Pooled = TypeVar("_Pooled", Gaussians, Accelerations)


def pooled(parts: list[_Pooled]) -> _Pooled:
    """All parts combined in order (at least one)."""
    if not parts:
        raise StatisticsError("no frames to compute statistics from")
    total = parts[0]
    for part in parts[1:]:
        total = total.combine(part)
    return total


def sqrtm_psd(cov: np.ndarray) -> np.ndarray:
    """Symmetric square root of each positive semi-definite matrix in a stack (..., 3, 3)."""
    values, vectors = np.linalg.eigh(cov)
    root = np.sqrt(np.clip(values, 0.0, None))
    return (vectors * root[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def gaussian_w2(mean_a: np.ndarray, cov_a: np.ndarray, mean_b: np.ndarray, cov_b: np.ndarray) -> np.ndarray:
    """2-Wasserstein distance between Gaussians, per joint, in the units of the means (degrees).

    W2² = |μa − μb|² + tr(Ca + Cb − 2 (Cb^½ Ca Cb^½)^½).

    Examples
    --------
    >>> import numpy as np
    >>> float(gaussian_w2(np.zeros(3), np.eye(3), np.array([3.0, 4.0, 0.0]), np.eye(3)).round(6))
    5.0
    """
    root_b = sqrtm_psd(cov_b)
    cross = sqrtm_psd(root_b @ cov_a @ root_b)
    trace = np.trace(cov_a + cov_b - 2.0 * cross, axis1=-2, axis2=-1)
    return np.sqrt(np.clip(np.sum((mean_a - mean_b) ** 2, axis=-1) + trace, 0.0, None))
