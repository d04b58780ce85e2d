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
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .stats import JointStats, sqrtm_psd

MapFunction = Callable[[JointStats, JointStats, float], tuple[np.ndarray, np.ndarray]]


def paper_map(source: JointStats, reference: JointStats, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Kilias & Mousas Eq. 2 with √λ_ref, as ``matrix (J, 3, 3)`` and ``offset (J, 3)``."""
    lam_in, u_in = source.eigen()
    lam_ref, u_ref = reference.eigen()
    signs = np.where(np.einsum("jak,jak->jk", u_ref, u_in) < 0, -1.0, 1.0)
    u_ref = u_ref * signs[:, None, :]
    scale = np.sqrt(lam_ref / np.maximum(lam_in, min_variance))
    matrix = (u_ref * scale[:, None, :]) @ u_in.transpose(0, 2, 1)
    return matrix, _offset(matrix, source, reference)


def mk_map(source: JointStats, reference: JointStats, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Monge–Kantorovich linear map A = C_in^-½ (C_in^½ C_ref C_in^½)^½ C_in^-½."""
    lam_in, u_in = np.linalg.eigh(source.cov)
    lam_in = np.maximum(lam_in, min_variance)
    root_in = (u_in * np.sqrt(lam_in)[:, None, :]) @ u_in.transpose(0, 2, 1)
    inv_root_in = (u_in / np.sqrt(lam_in)[:, None, :]) @ u_in.transpose(0, 2, 1)
    middle = sqrtm_psd(root_in @ reference.cov @ root_in)
    matrix = inv_root_in @ middle @ inv_root_in
    matrix = 0.5 * (matrix + matrix.transpose(0, 2, 1))
    return matrix, _offset(matrix, source, reference)


def diagonal_map(source: JointStats, reference: JointStats, min_variance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel standard-deviation ratio on the diagonal (no correlations)."""
    var_in = np.maximum(np.diagonal(source.cov, axis1=1, axis2=2), min_variance)
    var_ref = np.clip(np.diagonal(reference.cov, axis1=1, axis2=2), 0.0, None)
    matrix = np.zeros_like(source.cov)
    idx = np.arange(3)
    matrix[:, idx, idx] = np.sqrt(var_ref / var_in)
    return matrix, _offset(matrix, source, reference)


def _offset(matrix: np.ndarray, source: JointStats, reference: JointStats) -> np.ndarray:
    return reference.mean - np.einsum("jab,jb->ja", matrix, source.mean)


MAPS: dict[str, MapFunction] = {"paper": paper_map, "mk": mk_map, "diagonal": diagonal_map}
