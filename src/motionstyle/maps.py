"""Linear maps between per-joint Gaussians: ``x' = matrix @ x + offset`` with output N(μ_ref, C_ref).

Every map here sends the input Gaussian N(μ_in, C_in) onto the reference's (exactly, where the
input has variance along every axis), but they differ in how much they move each sample:

``paper``
    Kilias & Mousas 2017, Eq. 2: whitening by the input's eigen-axes, colouring by the
    reference's, axes paired by sorted eigenvalue, each reference axis oriented to agree with
    its paired input axis (so nothing is mirrored).
``mk``
    The Monge–Kantorovich (Bures–Wasserstein) map A = C_in^-½ (C_in^½ C_ref C_in^½)^½ C_in^-½
    (Pitié & Kokaram 2007): symmetric positive definite, the unique map between the two
    Gaussians with the least mean squared displacement, and free of any sign or ordering choice.
``diagonal``
    Per-channel mean and standard-deviation matching (Reinhard-style): cheap, ignores the
    correlations, so it matches only the diagonal of C_ref.

Input eigenvalues (variances) below ``min_variance`` are raised to it before any inverse square
root, so joints that do not move give finite maps.

:func:`apply_affine` applies a fitted map to samples (every transfer's affine step).

Examples
--------
>>> import numpy as np
>>> from motionstyle.stats import Gaussians
>>> rng = np.random.default_rng(0)
>>> source = Gaussians.from_samples(rng.normal(size=(500, 1, 3)), ("J",))
>>> reference = Gaussians.from_samples(rng.normal(size=(500, 1, 3)) * [3, 2, 1] + 10, ("J",))
>>> matrix, offset = mk_map(source, reference)
>>> bool(np.allclose(matrix @ source.mean[0] + offset, reference.mean))
True
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .stats import Accelerations, Gaussians, sqrtm_psd

MapFunction = Callable[[Gaussians, Gaussians, float], tuple[np.ndarray, np.ndarray]]


def paper_map(source: Gaussians, reference: Gaussians, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Kilias & Mousas Eq. 2 with √λ_ref, as ``matrix (J, 3, 3)`` and ``offset (J, 3)``."""
    lam_in, u_in = source.eigen()
    lam_ref, u_ref = reference.eigen()
    signs = np.where(np.einsum("jak,jak->jk", u_ref, u_in) < 0, -1.0, 1.0)
    u_ref = u_ref * signs[:, None, :]
    scale = np.sqrt(lam_ref / np.maximum(lam_in, min_variance))
    matrix = (u_ref * scale[:, None, :]) @ u_in.transpose(0, 2, 1)
    return matrix, _offset(matrix, source, reference)


def mk_map(source: Gaussians, reference: Gaussians, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Monge–Kantorovich linear map A = C_in^-½ (C_in^½ C_ref C_in^½)^½ C_in^-½."""
    lam_in, u_in = np.linalg.eigh(source.cov)
    lam_in = np.maximum(lam_in, min_variance)
    root_in = (u_in * np.sqrt(lam_in)[:, None, :]) @ u_in.transpose(0, 2, 1)
    inv_root_in = (u_in / np.sqrt(lam_in)[:, None, :]) @ u_in.transpose(0, 2, 1)
    middle = sqrtm_psd(root_in @ reference.cov @ root_in)
    matrix = inv_root_in @ middle @ inv_root_in
    matrix = 0.5 * (matrix + matrix.transpose(0, 2, 1))
    return matrix, _offset(matrix, source, reference)


def diagonal_map(source: Gaussians, reference: Gaussians, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel standard-deviation ratio on the diagonal (no correlations)."""
    var_in = np.maximum(np.diagonal(source.cov, axis1=1, axis2=2), min_variance)
    var_ref = np.clip(np.diagonal(reference.cov, axis1=1, axis2=2), 0.0, None)
    matrix = np.zeros_like(source.cov)
    idx = np.arange(3)
    matrix[:, idx, idx] = np.sqrt(var_ref / var_in)
    return matrix, _offset(matrix, source, reference)


def _offset(matrix: np.ndarray, source: Gaussians, reference: Gaussians) -> np.ndarray:
    return reference.mean - np.einsum("jab,jb->ja", matrix, source.mean)


MAPS: dict[str, MapFunction] = {"paper": paper_map, "mk": mk_map, "diagonal": diagonal_map}

def bound_jitter(matrix: np.ndarray, source_acceleration: Accelerations,
                 reference_acceleration: Accelerations | None, min_variance: float = 1e-6,
                 slack: float = 1.0) -> np.ndarray:
    """The map's matrices shrunk, per joint, along the output directions where the mapped
    input would be jerkier than both clips it comes from.

    Where the input barely moves, its covariance is mostly capture noise, and a map that scales
    it up to the reference's variance scales the noise up too: a head that shook 6× its input's.
    With J the second moments of the samples' second differences along time (acceleration),
    the mapped input's acceleration is O = A J_in Aᵀ. Jitter is what a viewer sees, the mean
    length of those differences, and a linear map keeps the input's ratio κ of mean to RMS
    length; so the budget B is the input's J where the input is the jerkier source (by mean
    length), else the reference's J scaled by (κ_ref / κ_in)² (a reference still most of the
    time and fast in bursts has a large J for its mean jitter). In B's whitened frame,
    O = V D Vᵀ; every direction with d > 1 is scaled by 1/√d, so A' = B^½ V min(1, D^-½) Vᵀ
    B^-½ A gives A' J_in A'ᵀ ≼ B: no joint gets jerkier than its sources, and directions within
    budget keep the exact map. ``slack`` scales the budget's jitter (B by its square). ``matrix``
    has shape (n_joints, 3, 3).
    """
    source = source_acceleration.cov
    budget = source
    if reference_acceleration is not None:
        ratio = reference_acceleration.shape_factor / np.maximum(source_acceleration.shape_factor, 1e-12)
        reference = reference_acceleration.cov * (ratio**2)[:, None, None]
        larger = reference_acceleration.mean_norm > source_acceleration.mean_norm
        budget = np.where(larger[:, None, None], reference, source)
    values, vectors = np.linalg.eigh(budget * slack**2)
    values = np.maximum(values, min_variance)
    root = (vectors * np.sqrt(values)[:, None, :]) @ vectors.transpose(0, 2, 1)
    inverse_root = (vectors / np.sqrt(values)[:, None, :]) @ vectors.transpose(0, 2, 1)
    mapped = matrix @ source @ matrix.transpose(0, 2, 1)
    excess, directions = np.linalg.eigh(inverse_root @ mapped @ inverse_root)
    shrink = 1.0 / np.sqrt(np.maximum(excess, 1.0))
    return root @ (directions * shrink[:, None, :]) @ directions.transpose(0, 2, 1) @ inverse_root @ matrix


def apply_affine(samples: np.ndarray, matrix: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``matrix[j] @ x[f, j] + offset[j]`` for every frame and joint, shape (n_frames, n_joints, 3).

    The compiled :func:`motionstyle.kernels.affine` (the operations in the order the one-pass
    rotation-vector map uses), the same per frame whatever the number of frames: a clip mapped
    frame by frame gives the same bits as mapped whole. The result has the samples' layout.
    """
    from .kernels import affine  # compiled on first use

    x = np.asarray(samples, dtype=np.float64)
    return affine(x, np.ascontiguousarray(matrix, dtype=np.float64), np.ascontiguousarray(offset, dtype=np.float64),
                  np.empty_like(x))
