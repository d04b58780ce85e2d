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

import numpy as np
from scipy.spatial.transform import Rotation


def unwrap_deg(angles_deg: np.ndarray) -> np.ndarray:
    """Remove ±360° jumps between consecutive frames (axis 0), keeping the first frame's value."""
    return np.unwrap(np.asarray(angles_deg, dtype=np.float64), period=360.0, axis=0)


def align_turns_deg(angles_deg: np.ndarray, target_mean_deg: np.ndarray) -> np.ndarray:
    """Shift each channel by whole turns so that its mean lies within 180° of ``target_mean_deg``.

    Two clips unwrapped independently can sit on different 360° branches; a map fitted on
    one must see the other on the same branch.
    """
    turns = np.round((angles_deg.mean(axis=0) - target_mean_deg) / 360.0)
    return angles_deg - 360.0 * turns if np.any(turns) else angles_deg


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


def near_gimbal_lock(angles_deg: np.ndarray, margin_deg: float = 10.0, fraction: float = 0.05) -> np.ndarray:
    """Joints whose middle Euler angle is within ``margin_deg`` of ±90° in more than
    ``fraction`` of the frames: their first and third angles are then nearly the same axis
    and Euler statistics are unreliable. ``angles_deg`` has shape (n_frames, n_joints, 3)."""
    middle = np.abs((angles_deg[..., 1] + 180.0) % 360.0 - 180.0)
    locked = np.abs(middle - 90.0) < margin_deg
    return locked.mean(axis=0) > fraction
