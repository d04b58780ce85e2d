"""Generated clips for edge cases: any rotation order, wrap-around, still joints, odd text."""

from __future__ import annotations

import numpy as np

import motionstyle as ms

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def chain_skeleton(n_joints: int = 4, orders: str | tuple[str, ...] = "ZXY", names=None) -> ms.Skeleton:
    """A root with 6 channels and a chain of 3-channel joints, each in the given order."""
    if isinstance(orders, str):
        orders = (orders,) * n_joints
    names = tuple(names or [f"J{i}" for i in range(n_joints)])
    channels = tuple(
        (("Xposition", "Yposition", "Zposition") if i == 0 else ())
        + tuple(f"{axis}rotation" for axis in orders[i])
        for i in range(n_joints)
    )
    offsets = np.array([[0.0, 10.0 * (i > 0), 0.0] for i in range(n_joints)])
    ends = tuple(np.array([0.0, 5.0, 0.0]) if i == n_joints - 1 else None for i in range(n_joints))
    return ms.Skeleton(names, np.arange(n_joints) - 1, offsets, channels, ends)


def random_motion(skeleton: ms.Skeleton, n_frames: int = 200, seed: int = 0, scale: float = 20.0) -> ms.Motion:
    """Smooth correlated random angles (degrees) and a moving root."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4 * np.pi, n_frames)[:, None]
    values = np.zeros((n_frames, skeleton.n_channels))
    for j in range(skeleton.n_joints):
        cols = skeleton.rotation_index[j]
        mix = rng.normal(size=(3, 3))
        base = np.hstack([np.sin(t * (1 + k) + rng.uniform(0, 6)) for k in range(3)])
        values[:, cols] = scale * base @ mix + rng.normal(0, 10, 3) + rng.normal(0, 0.3, (n_frames, 3))
    values[:, skeleton.position_index[0]] = np.hstack([t, 90 + np.sin(t), 30 * t])
    return ms.Motion(skeleton, values, 1 / 30)


def wrap_deg(values: np.ndarray) -> np.ndarray:
    """Angles folded into [-180, 180)."""
    return (values + 180.0) % 360.0 - 180.0
