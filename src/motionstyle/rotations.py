"""Rotation kernels on whole arrays: Euler unwrapping and reordering, quaternions, log/exp maps.

Everything here is vectorised over frames and joints (NumPy broadcasting, no per-frame
Python loop) and trusts its input: the callers validate at the boundary.

Glossary
--------
order : str
    Intrinsic, upper-case SciPy sequence equal to a joint's rotation-channel order:
    ``"ZXY"`` means R = Rz · Rx · Ry with angles in channel order [z, x, y].
angles_deg : ndarray of shape (n_frames, n_joints, 3)
    Euler angles in degrees, in each joint's channel order.
quaternion : ndarray of shape (..., 4)
    Scalar last (x, y, z, w), as SciPy's ``from_quat``.
rotvec_deg : ndarray of shape (..., 3)
    Rotation vector: axis times angle, in degrees.
anchor : ndarray of shape (n_joints, 4)
    The quaternion a joint's rotation vectors are taken about (its mean rotation).
"""

from __future__ import annotations

import math
import warnings

import numpy as np


def unwrap_deg(angles_deg: np.ndarray, start_deg: np.ndarray | None = None) -> np.ndarray:
    """Remove ±360° jumps between consecutive frames (axis 0).

    Each frame is moved by the whole number of turns K that brings it within 180° of the
    previous one: ``K[i] = K[i-1] + floor((x[i] - x[i-1]) / 360 + 1/2)``, result ``x - 360 K``.
    :class:`Unwrapper` applies the same rule block by block (a block may be one frame), so
    streamed and whole-clip results are identical.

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


class Unwrapper:
    """:func:`unwrap_deg` over consecutive blocks of frames, one call per block.

    It keeps each channel's whole number of turns and last raw value, so the concatenated
    results equal ``unwrap_deg`` of the whole clip exactly (turn counts are whole numbers: no
    rounding differs), whether the blocks hold 16,384 frames or one (a live stream).

    Examples
    --------
    >>> import numpy as np
    >>> angles = np.array([[170.0], [-170.0], [-150.0]])
    >>> unwrap = Unwrapper()
    >>> np.concatenate([unwrap(angles[:1]), unwrap(angles[1:])]).ravel().tolist()
    [170.0, 190.0, 210.0]
    """

    def __init__(self, start_deg: np.ndarray | None = None) -> None:
        self.start_deg = start_deg
        self._turns: np.ndarray | None = None
        self._shift: np.ndarray | None = None
        """``360 * turns``, kept with them (a live frame's block of one row is mostly overhead)."""
        self._last_raw: np.ndarray | None = None

    def __call__(self, angles_deg: np.ndarray) -> np.ndarray:
        """The unwrapped copy of the next block, shape (n_frames, ...)."""
        x = np.asarray(angles_deg, dtype=np.float64)
        if x.shape[0] == 0:
            return x.copy()
        steps = np.empty_like(x)
        if self._turns is None or self._shift is None or self._last_raw is None:
            self._turns = np.array(first_turns(x[0], self.start_deg), dtype=np.float64)
            self._shift = 360.0 * self._turns
            steps[0] = 0.0
        else:
            np.subtract(x[:1], self._last_raw, out=steps[:1])
        if x.shape[0] > 1:
            np.subtract(x[1:], x[:-1], out=steps[1:])
        self._last_raw = x[-1].copy()
        if steps.max() < 179.0 and steps.min() > -179.0:  # no step of half a turn: every count stays ``turns``
            return np.subtract(x, self._shift, out=steps)
        steps /= 360.0
        steps += 0.5
        np.floor(steps, out=steps)
        steps[0] += self._turns
        np.cumsum(steps, axis=0, out=steps)
        self._turns = steps[-1].copy()
        self._shift = 360.0 * self._turns
        steps *= 360.0
        return np.subtract(x, steps, out=steps)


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
    from scipy.spatial.transform import Rotation  # SciPy's spatial package loads in ~0.2 s: only when needed

    rot = Rotation.from_euler(from_order, angles_deg.reshape(-1, 3), degrees=True)
    with warnings.catch_warnings():  # at exact gimbal lock SciPy warns; the triple is still right
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        return rot.as_euler(to_order, degrees=True).reshape(shape)


def gimbal_lock_fraction(angles_deg: np.ndarray, margin_deg: float = 10.0) -> np.ndarray:
    """Per joint, the fraction of frames whose middle Euler angle is within ``margin_deg`` of
    ±90°, where the first and third angles turn about nearly the same axis and Euler
    statistics become unreliable. ``angles_deg`` has shape (n_frames, n_joints, 3)."""
    middle = np.abs((angles_deg[..., 1] + 180.0) % 360.0 - 180.0)
    return (np.abs(middle - 90.0) < margin_deg).mean(axis=0)


# ---------------------------------------------------------------------------- rotations
def order_axes(orders: tuple[str, ...]) -> np.ndarray:
    """Axis indices (n_joints, 3) of intrinsic orders such as ``"ZXY"`` → ``(2, 0, 1)``."""
    return np.array([["XYZ".index(axis) for axis in order] for order in orders], dtype=np.int64).reshape(-1, 3)


def euler_to_quat(angles_deg: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    """Quaternions (x, y, z, w) of per-joint Euler angles: (..., n_joints, 3) -> (..., n_joints, 4);
    one order alone is every triple's, (..., 3) -> (..., 4).

    Intrinsic order ``"ZXY"`` gives q = q_z(a) ⊗ q_x(b) ⊗ q_y(c), as SciPy's ``from_euler``;
    computed in closed form by the compiled :func:`motionstyle.kernels.euler_quats`, with
    libm's sines (``benchmarks/run.py`` measures it against SciPy).
    """
    from .kernels import euler_quats  # compiled on first use

    angles = np.asarray(angles_deg, dtype=np.float64)
    shape = (-1, 1, 3) if len(orders) == 1 else (math.prod(angles.shape[:-2]), angles.shape[-2], 3)
    joints = angles.reshape(shape)
    return euler_quats(joints, order_axes(orders), libm=True).reshape(angles.shape[:-1] + (4,))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions (x, y, z, w) (apply ``b``, then ``a``), broadcasting."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + bw * ax + (ay * bz - az * by)
    out[..., 1] = aw * by + bw * ay + (az * bx - ax * bz)
    out[..., 2] = aw * bz + bw * az + (ax * by - ay * bx)
    out[..., 3] = aw * bw - (ax * bx + ay * by + az * bz)
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse rotation of unit quaternions."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis (length 3), broadcasting: ``np.cross`` without its axis
    handling, which costs more than the product on a frame or two."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (..., 3) rotated by unit quaternions ``q`` (..., 4), broadcasting."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest-arc rotations turning directions ``a`` onto ``b`` (..., 3), as unit
    quaternions; for opposite directions, a half turn about an axis perpendicular to ``a``."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    q = np.concatenate([cross(a, b), 1.0 + np.sum(a * b, axis=-1, keepdims=True)], axis=-1)
    opposite = q[..., 3] < 1e-9
    if np.any(opposite):
        helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        axis = cross(a, helper)
        q = np.where(opposite[..., None], np.concatenate([axis, np.zeros_like(axis[..., :1])], axis=-1), q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w), w ≥ 0, of a 3 × 3 rotation matrix (Shepperd's method:
    from the largest of the four squared components, so no division by a small number)."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    squares = np.array([1 + 2 * m[0, 0] - trace, 1 + 2 * m[1, 1] - trace, 1 + 2 * m[2, 2] - trace, 1 + trace])
    k = int(np.argmax(squares))
    q = np.empty(4)
    q[k] = np.sqrt(squares[k]) / 2
    s = 4 * q[k]
    if k == 3:
        q[0], q[1], q[2] = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    else:
        i, j = (k + 1) % 3, (k + 2) % 3
        q[3] = (m[j, i] - m[i, j]) / s
        q[i], q[j] = (m[i, k] + m[k, i]) / s, (m[j, k] + m[k, j]) / s
    return q if q[3] >= 0 else -q


def quat_to_rotvec_deg(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (degrees, angle ≤ 180°) of unit quaternions."""
    q = np.where(q[..., 3:] < 0, -q, q)
    norm = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(norm, q[..., 3:])
    scale = np.where(norm > 1e-12, angle / np.where(norm > 1e-12, norm, 1.0), 2.0 / np.maximum(q[..., 3:], 1e-12))
    return np.degrees(q[..., :3] * scale)


def rotvec_deg_to_quat(rotvec_deg: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors in degrees."""
    r = np.radians(rotvec_deg)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    small = angle < 1e-8
    scale = np.where(small, 0.5 - angle**2 / 48.0, np.sin(angle / 2) / np.where(small, 1.0, angle))
    return np.concatenate([r * scale, np.cos(angle / 2)], axis=-1)


def quat_to_euler_near(quats: np.ndarray, orders: tuple[str, ...], near_deg: np.ndarray) -> np.ndarray:
    """Euler angles of the rotations, each frame written as the one of its equivalent triples
    (a, b, c) or (a+180°, 180°−b, c+180°), plus whole turns, that lies closest to ``near_deg``.

    Writing output near the input's own angles keeps curves continuous and in the file's
    representation: no 360° jumps and no 180° flips. At gimbal lock (middle angle ±90°) only the
    sum or difference of the outer angles is defined; the last angle is then kept at
    ``near_deg``'s and the first takes the rest, so a locked frame stays beside its neighbours.
    Runs on the compiled backend (:func:`motionstyle.kernels.euler_near`), the one rule every
    decoding uses.
    """
    from .kernels import euler_near  # compiled on first use

    quats = np.asarray(quats, dtype=np.float64)
    return euler_near(quats, order_axes(orders), np.broadcast_to(near_deg, quats.shape[:-1] + (3,)))


def mean_rotation(quats: np.ndarray) -> np.ndarray:
    """Chordal L2 mean rotation of each joint (Markley et al. 2007): the principal eigenvector
    of Σ q qᵀ, which ignores the sign of each quaternion. (n_frames, n_joints, 4) -> (n_joints, 4)."""
    return rotation_from_scatter(quaternion_scatter(quats))


def quaternion_scatter(quats: np.ndarray) -> np.ndarray:
    """Σ q qᵀ per joint, (n_frames, n_joints, 4) -> (n_joints, 4, 4); sums of chunks add up."""
    return outer_sums(quats)


def outer_sums(x: np.ndarray) -> np.ndarray:
    """Σ_f x[f, j] x[f, j]ᵀ per joint, (n_frames, n_joints, d) -> (n_joints, d, d): the bits of
    ``np.einsum("fja,fjb->jab", x, x)`` (each entry summed over the frames in order), about 5x
    faster as one two-operand sum per entry of the upper triangle."""
    out = np.empty((x.shape[1], x.shape[2], x.shape[2]))
    for a in range(x.shape[2]):
        for b in range(a, x.shape[2]):
            out[:, a, b] = np.einsum("fj,fj->j", x[..., a], x[..., b])
            out[:, b, a] = out[:, a, b]
    return out


def rotation_from_scatter(scatter: np.ndarray) -> np.ndarray:
    """The chordal mean quaternion (w ≥ 0) from a :func:`quaternion_scatter`."""
    _, vectors = np.linalg.eigh(scatter)
    mean = vectors[:, :, -1]
    return mean * np.where(mean[:, 3:] < 0, -1.0, 1.0)


def log_map_deg(anchor: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Rotation vectors (degrees) of ``anchor⁻¹ · q``: each rotation relative to the joint's
    anchor, in the anchor's frame. anchor (n_joints, 4), quats (n_frames, n_joints, 4)."""
    return quat_to_rotvec_deg(quat_multiply(quat_conjugate(anchor), quats))


def exp_map_deg(anchor: np.ndarray, rotvec_deg: np.ndarray) -> np.ndarray:
    """Inverse of :func:`log_map_deg`: quaternions ``anchor · exp(v)``."""
    return quat_multiply(anchor, rotvec_deg_to_quat(rotvec_deg))


def slerp_euler(start_deg: np.ndarray, end_deg: np.ndarray, orders: tuple[str, ...], fraction: np.ndarray,
                near_deg: np.ndarray | None = None) -> np.ndarray:
    """Slerp ``start · exp(t · log(start⁻¹ · end))`` (the shorter arc) between per-joint Euler
    angles, (n_frames, n_joints, 3) each, written as the triple nearest ``near_deg`` (default
    ``start_deg``) by the rule of :func:`quat_to_euler_near`. ``fraction`` t broadcasts to
    (n_frames, n_joints): one per joint, or one per frame as (n_frames, 1). Runs on the compiled
    backend (:func:`motionstyle.kernels.slerp_euler`)."""
    from .kernels import slerp_euler as compiled  # compiled on first use

    return compiled(start_deg, end_deg, order_axes(orders), fraction, near_deg)


def swing_twist(quats: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split q = twist · tilt with twist about ``axis`` (the heading, applied last) and tilt
    a rotation about an axis perpendicular to it. quats (..., 4) -> (twist, tilt), both (..., 4)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    along = quats[..., :3] @ axis
    twist = np.concatenate([along[..., None] * axis, quats[..., 3:]], axis=-1)
    norm = np.linalg.norm(twist, axis=-1, keepdims=True)
    twist = np.where(norm > 1e-12, twist / np.where(norm > 1e-12, norm, 1.0), [0.0, 0.0, 0.0, 1.0])
    return twist, quat_multiply(quat_conjugate(twist), quats)


def _by_order(orders: tuple[str, ...]) -> list[tuple[str, slice | list[int]]]:
    """Joints grouped by rotation order; one slice when they all share one (no copies)."""
    groups: dict[str, list[int]] = {}
    for j, order in enumerate(orders):
        groups.setdefault(order, []).append(j)
    if len(groups) == 1:
        return [(orders[0], slice(None))]
    return list(groups.items())


def euler_flip_frames(angles_deg: np.ndarray, orders: tuple[str, ...], threshold_deg: float = 90.0) -> np.ndarray:
    """Frames where a joint's Euler triple jumps although its rotation barely moves: single-frame
    180° flips and gimbal-lock swaps, which plain unwrapping cannot undo.

    A step from frame i-1 to i counts when the unwrapped angles move by more than
    ``threshold_deg`` while the rotation itself turns by less than half of that.

    Returns
    -------
    ndarray of bool, shape (n_frames, n_joints)
        True at frame i if the step into it is such a jump.
    """
    flips = np.zeros(angles_deg.shape[:2], bool)
    if angles_deg.shape[0] < 2:
        return flips
    step = np.linalg.norm(np.diff(unwrap_deg(angles_deg), axis=0), axis=-1)
    quats = euler_to_quat(angles_deg, orders)
    dot = np.abs(np.sum(quats[1:] * quats[:-1], axis=-1))
    turn = np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))
    flips[1:] = (step > threshold_deg) & (turn < threshold_deg / 2)
    return flips
