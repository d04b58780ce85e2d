"""Euler-angle helpers: unwrapping along time and re-expressing angles in another order.

Glossary
--------
order : str
    Intrinsic, upper-case SciPy sequence equal to a joint's rotation-channel order:
    ``"ZXY"`` means R = Rz · Rx · Ry with angles in channel order [z, x, y].
angles_deg : ndarray of shape (n_frames, n_joints, 3)
    Euler angles in degrees, in each joint's channel order.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
from scipy.spatial.transform import Rotation


def unwrap_deg(angles_deg: np.ndarray, start_deg: np.ndarray | None = None) -> np.ndarray:
    """Remove ±360° jumps between consecutive frames (axis 0).

    Each frame is moved by the whole number of turns K that brings it within 180° of the
    previous one: ``K[i] = K[i-1] + floor((x[i] - x[i-1]) / 360 + 1/2)``, result ``x - 360 K``.
    :class:`~motionstyle.stream.UnwrapState` applies the same rule frame by frame, with the
    same floating-point operations, so streaming and whole-clip results are identical.

    Parameters
    ----------
    angles_deg : ndarray of shape (n_frames, ...)
    start_deg : ndarray of shape (...), optional
        If given, the first frame is moved by whole turns to within 180° of it (so a clip
        lands on the branch a map was fitted on); otherwise the first frame is kept.
    """
    x = np.asarray(angles_deg, dtype=np.float64)
    if x.shape[0] == 0:
        return x.copy()
    turns = first_turns(x[0], start_deg)
    steps = np.floor(np.diff(x, axis=0) / 360.0 + 0.5)
    if not steps.any() and not turns.any():
        return x.copy()
    np.cumsum(steps, axis=0, out=steps)
    steps += turns
    out = np.empty_like(x)
    out[0] = x[0] - 360.0 * turns
    np.multiply(steps, 360.0, out=steps)
    np.subtract(x[1:], steps, out=out[1:])
    return out


def unwrap_chunks(
    chunks: Iterable[np.ndarray], columns: np.ndarray, start_deg: np.ndarray | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """:func:`unwrap_deg` of ``block[:, columns]`` over consecutive blocks of frames.

    Yields ``(block, unwrapped angles)``; the turn count carries over between blocks, so the
    concatenated results equal ``unwrap_deg`` of the whole clip exactly (turn counts are
    whole numbers: no rounding differs).
    """
    last_raw = last = None
    for block in chunks:
        if block.shape[0] == 0:
            continue
        angles = block[:, columns]
        if last is None:
            out = unwrap_deg(angles, start_deg)
        else:
            out = unwrap_deg(np.concatenate([last_raw, angles]), last)[1:]
        last_raw, last = angles[-1:], out[-1]
        yield block, out


def first_turns(first_deg: np.ndarray, start_deg: np.ndarray | None) -> np.ndarray:
    """Whole turns to subtract from a first frame to bring it within 180° of ``start_deg``."""
    if start_deg is None:
        return np.zeros_like(first_deg)
    return np.floor((first_deg - start_deg) / 360.0 + 0.5)


def reorder_euler_deg(angles_deg: np.ndarray, from_order: str, to_order: str) -> np.ndarray:
    """The same rotations written as Euler angles of another intrinsic order.

    Parameters
    ----------
    angles_deg : ndarray of shape (..., 3)
        Angles in ``from_order`` channel order.
    from_order, to_order : str
        Intrinsic orders such as ``"ZXY"``.
    """
    if from_order == to_order:
        return angles_deg
    shape = angles_deg.shape
    rot = Rotation.from_euler(from_order, angles_deg.reshape(-1, 3), degrees=True)
    return rot.as_euler(to_order, degrees=True).reshape(shape)


def gimbal_lock_fraction(angles_deg: np.ndarray, margin_deg: float = 10.0) -> np.ndarray:
    """Per joint, the fraction of frames whose middle Euler angle is within ``margin_deg`` of
    ±90°, where the first and third angles turn about nearly the same axis and Euler
    statistics become unreliable. ``angles_deg`` has shape (n_frames, n_joints, 3)."""
    middle = np.abs((angles_deg[..., 1] + 180.0) % 360.0 - 180.0)
    return (np.abs(middle - 90.0) < margin_deg).mean(axis=0)
