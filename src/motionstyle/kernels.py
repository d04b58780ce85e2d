"""Compiled per-rotation kernels of the rotation-vector and tilt spaces (Numba).

The NumPy functions of :mod:`motionstyle.rotations` are the reference; these fuse the same
steps per joint and frame — Euler angles to quaternion, relative to an anchor, log map (and
back: exp map, Euler angles nearest the input's) — so the default rotation-vector path runs
at kernel speed instead of through a dozen array temporaries. ``tests/test_kernels.py`` checks
each against the NumPy reference and SciPy in all six rotation orders.

Conventions as in :mod:`motionstyle.rotations`: intrinsic orders given as axis indices
``(i, j, k)`` (``"ZXY"`` → ``(2, 0, 1)``), angles in degrees in channel order, quaternions
scalar last (x, y, z, w), rotation vectors in degrees. Every kernel works on arrays of
shape (n_frames, n_joints, ...) and any number of frames, one included, with the
same operations per element: a live frame gives the same bits as a whole clip. A long block
runs in tiles of frames on all cores (:func:`run_frames`), each frame as it would alone.

Examples
--------
>>> import numpy as np
>>> from motionstyle.rotations import euler_to_quat, log_map_deg, order_axes
>>> angles = np.array([[[30.0, -20.0, 50.0]]])
>>> anchor = np.array([[0.0, 0.0, 0.0, 1.0]])
>>> samples = rotvec_encode(angles, order_axes(("ZXY",)), anchor)
>>> bool(np.allclose(samples, log_map_deg(anchor, euler_to_quat(angles, ("ZXY",)))))
True
>>> bool(np.allclose(rotvec_decode(samples, order_axes(("ZXY",)), anchor, angles), angles))
True
"""

from __future__ import annotations

import math
import os
import threading
from typing import Any

import numpy as np
from numba import njit, parallel_chunksize, prange

_DEG = 180.0 / math.pi
_RAD = math.pi / 180.0
TILE = 256
"""Frames per task of a kernel run on all cores."""
PARALLEL_FRAMES = 2 * TILE
"""Blocks of at least this many frames run on all cores; shorter ones (a live frame) on one."""
_LAUNCH = threading.Lock()
# OpenMP workers that spin between kernels take the core from the serial work around them on a
# busy machine (measured: the whole transform at 0.6x); unless told otherwise, they sleep.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


@njit(cache=True, inline="always")
def _euler_quat(a: float, b: float, c: float, i: int, j: int, k: int, q: np.ndarray) -> None:
    """q = q_i(a) ⊗ q_j(b) ⊗ q_k(c), angles in degrees (closed form of rotations.euler_to_quat)."""
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    ha, hb, hc = a * _RAD / 2.0, b * _RAD / 2.0, c * _RAD / 2.0
    sa, ca, sb, cb, sc, cc = math.sin(ha), math.cos(ha), math.sin(hb), math.cos(hb), math.sin(hc), math.cos(hc)
    cbcc, sbsc, cbsc, sbcc = cb * cc, sb * sc, cb * sc, sb * cc
    q[i] = sa * cbcc + sign * (ca * sbsc)
    q[j] = ca * sbcc - sign * (sa * cbsc)
    q[k] = ca * cbsc + sign * (sa * sbcc)
    q[3] = ca * cbcc - sign * (sa * sbsc)


@njit(cache=True, inline="always")
def _multiply(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a ⊗ b (out must not alias a or b)."""
    out[0] = a[3] * b[0] + b[3] * a[0] + (a[1] * b[2] - a[2] * b[1])
    out[1] = a[3] * b[1] + b[3] * a[1] + (a[2] * b[0] - a[0] * b[2])
    out[2] = a[3] * b[2] + b[3] * a[2] + (a[0] * b[1] - a[1] * b[0])
    out[3] = a[3] * b[3] - (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


@njit(cache=True, inline="always")
def _log(q: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (degrees, angle ≤ 180°) of a unit quaternion."""
    s = -1.0 if q[3] < 0.0 else 1.0
    x, y, z, w = s * q[0], s * q[1], s * q[2], s * q[3]
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > 1e-12:
        scale = 2.0 * math.atan2(norm, w) / norm
    else:
        scale = 2.0 / max(w, 1e-12)
    out[0], out[1], out[2] = x * scale * _DEG, y * scale * _DEG, z * scale * _DEG


@njit(cache=True, inline="always")
def _exp(v: np.ndarray, out: np.ndarray) -> None:
    """Unit quaternion of a rotation vector in degrees."""
    x, y, z = v[0] * _RAD, v[1] * _RAD, v[2] * _RAD
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:
        scale = 0.5 - angle * angle / 48.0
    else:
        scale = math.sin(angle / 2.0) / angle
    out[0], out[1], out[2], out[3] = x * scale, y * scale, z * scale, math.cos(angle / 2.0)


@njit(cache=True, inline="always")
def _quat_euler_near(q: np.ndarray, i: int, j: int, k: int, near: np.ndarray, out: np.ndarray) -> None:
    """The Euler triple (degrees) of q in intrinsic order (i, j, k), written as the one of
    (a, b, c) and (a+180°, 180°−b, c+180°), plus whole turns, closest to ``near``."""
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    # the rotation matrix elements needed; R[m, n] = 2 (q_m q_n − e q_l w) off the diagonal
    # (e = +1 when (m, n, l) is an even permutation), 1 − 2 (q_n² + q_l²) on it
    w = q[3]
    r_ii = 1.0 - 2.0 * (q[j] * q[j] + q[k] * q[k])
    r_kk = 1.0 - 2.0 * (q[i] * q[i] + q[j] * q[j])
    r_ij = 2.0 * (q[i] * q[j] - sign * q[k] * w)
    r_ik = 2.0 * (q[i] * q[k] + sign * q[j] * w)
    r_jk = 2.0 * (q[j] * q[k] - sign * q[i] * w)
    cos_b = math.sqrt(r_ii * r_ii + r_ij * r_ij)
    b = math.atan2(sign * r_ik, cos_b)
    if cos_b > 1e-9:
        a = math.atan2(-sign * r_jk, r_kk)
        c = math.atan2(-sign * r_ij, r_ii)
    else:  # gimbal lock: only a ± c is defined; keep the outer angle nearest the input's
        c = near[2] * _RAD
        # R = R_i(a) R_j(±90°) R_k(c): solve a from the remaining freedom with c fixed
        rk = np.empty(4)
        _euler_quat(0.0, b * _DEG, c * _DEG, i, j, k, rk)
        conj = np.empty(4)
        conj[0], conj[1], conj[2], conj[3] = -rk[0], -rk[1], -rk[2], rk[3]
        qa = np.empty(4)
        _multiply(q, conj, qa)  # q_i(a) = q ⊗ (q_j(b) q_k(c))⁻¹
        s = -1.0 if qa[3] < 0.0 else 1.0
        a = 2.0 * math.atan2(s * qa[i], s * qa[3])
    a, b, c = a * _DEG, b * _DEG, c * _DEG
    best = 1e300
    for candidate in range(2):
        ca_, cb_, cc_ = (a, b, c) if candidate == 0 else (a + 180.0, 180.0 - b, c + 180.0)
        ca_ += 360.0 * math.floor((near[0] - ca_) / 360.0 + 0.5)
        cb_ += 360.0 * math.floor((near[1] - cb_) / 360.0 + 0.5)
        cc_ += 360.0 * math.floor((near[2] - cc_) / 360.0 + 0.5)
        distance = (ca_ - near[0]) ** 2 + (cb_ - near[1]) ** 2 + (cc_ - near[2]) ** 2
        if distance < best:
            best = distance
            out[0], out[1], out[2] = ca_, cb_, cc_


@njit(cache=True, inline="always")
def _twist(q: np.ndarray, up: np.ndarray, out: np.ndarray) -> None:
    """The twist of q about the unit axis ``up`` (swing-twist decomposition, q = twist · swing)."""
    along = q[0] * up[0] + q[1] * up[1] + q[2] * up[2]
    x, y, z, w = along * up[0], along * up[1], along * up[2], q[3]
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm > 1e-12:
        out[0], out[1], out[2], out[3] = x / norm, y / norm, z / norm, w / norm
    else:
        out[0], out[1], out[2], out[3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True)
def _encode(angles: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
            out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`rotvec_encode`."""
    q, rel, twist, swing = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    inverse = anchor.copy()
    inverse[:, :3] = -inverse[:, :3]
    for j in range(angles.shape[1]):  # joint by joint: each channel is read in order, whatever the layout
        for f in range(start, stop):
            _euler_quat(angles[f, j, 0], angles[f, j, 1], angles[f, j, 2], axes[j, 0], axes[j, 1], axes[j, 2], q)
            if tilt:
                _twist(q, up, twist)
                twist[0], twist[1], twist[2] = -twist[0], -twist[1], -twist[2]
                _multiply(twist, q, swing)
                q[:] = swing
            _multiply(inverse[j], q, rel)
            _log(rel, out[f, j])


@njit(cache=True, parallel=True)
def _encode_tiles(angles: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
                  out: np.ndarray) -> None:
    n = angles.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _encode(angles, axes, anchor, up, tilt, out, t * TILE, min(n, (t + 1) * TILE))


@njit(cache=True)
def _decode(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
            near: np.ndarray, out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`rotvec_decode`."""
    e, q, heading, styled = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    for j in range(samples.shape[1]):
        for f in range(start, stop):
            _exp(samples[f, j], e)
            _multiply(anchor[j], e, q)
            if tilt:
                _euler_quat(near[f, j, 0], near[f, j, 1], near[f, j, 2], axes[j, 0], axes[j, 1], axes[j, 2], styled)
                _twist(styled, up, heading)
                _multiply(heading, q, styled)
                q[:] = styled
            _quat_euler_near(q, axes[j, 0], axes[j, 1], axes[j, 2], near[f, j], out[f, j])


@njit(cache=True, parallel=True)
def _decode_tiles(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
                  near: np.ndarray, out: np.ndarray) -> None:
    n = samples.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _decode(samples, axes, anchor, up, tilt, near, out, t * TILE, min(n, (t + 1) * TILE))


@njit(cache=True)
def _quats(angles: np.ndarray, axes: np.ndarray, out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`euler_quats`."""
    for j in range(angles.shape[1]):
        for f in range(start, stop):
            _euler_quat(angles[f, j, 0], angles[f, j, 1], angles[f, j, 2], axes[j, 0], axes[j, 1], axes[j, 2],
                        out[f, j])


@njit(cache=True, parallel=True)
def _quats_tiles(angles: np.ndarray, axes: np.ndarray, out: np.ndarray) -> None:
    n = angles.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _quats(angles, axes, out, t * TILE, min(n, (t + 1) * TILE))


def run_frames(serial: Any, tiles: Any, n_frames: int, *args: Any) -> None:
    """Run a kernel over ``n_frames`` frames: ``serial(*args, 0, n_frames)`` for a short block (a
    live frame), ``tiles(*args)`` (the same per-frame work, tiles of frames on all cores) for a
    long one. Every frame's arithmetic is the same either way, so the bits are. Parallel
    launches are serialised (Numba's fallback threading layer, workqueue, aborts on concurrent
    ones: a server styles clients on threads); tiles are handed out one at a time, so a core
    busy with other work takes fewer of them."""
    if n_frames < PARALLEL_FRAMES:
        serial(*args, 0, n_frames)
        return
    with _LAUNCH, parallel_chunksize(1):
        tiles(*args)


@njit(cache=True)
def _blend(start: np.ndarray, end: np.ndarray, axes: np.ndarray, fraction: np.ndarray, out: np.ndarray) -> None:
    q0, q1, rel, v, e, q = np.empty(4), np.empty(4), np.empty(4), np.empty(3), np.empty(4), np.empty(4)
    for f in range(start.shape[0]):
        for j in range(start.shape[1]):
            i0, i1, i2 = axes[j, 0], axes[j, 1], axes[j, 2]
            _euler_quat(start[f, j, 0], start[f, j, 1], start[f, j, 2], i0, i1, i2, q0)
            _euler_quat(end[f, j, 0], end[f, j, 1], end[f, j, 2], i0, i1, i2, q1)
            q0[0], q0[1], q0[2] = -q0[0], -q0[1], -q0[2]
            _multiply(q0, q1, rel)
            q0[0], q0[1], q0[2] = -q0[0], -q0[1], -q0[2]
            _log(rel, v)
            v[0], v[1], v[2] = v[0] * fraction[j], v[1] * fraction[j], v[2] * fraction[j]
            _exp(v, e)
            _multiply(q0, e, q)
            _quat_euler_near(q, i0, i1, i2, start[f, j], out[f, j])


def slerp_euler(start_deg: np.ndarray, end_deg: np.ndarray, axes: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Euler angles (degrees) of ``q0 · exp(t · log(q0⁻¹ · q1))`` between the rotations of
    ``start_deg`` (t = 0) and ``end_deg`` (t = 1), ``fraction`` t per joint, each written as the
    triple nearest ``start_deg``. Arrays of shape (n_frames, n_joints, 3); fraction (n_joints,)."""
    start = np.ascontiguousarray(start_deg, dtype=np.float64)
    out = np.empty_like(start)
    _blend(start, np.ascontiguousarray(end_deg, dtype=np.float64), axes,
           np.ascontiguousarray(fraction, dtype=np.float64), out)
    return out


_NO_UP = np.zeros(3)


def rotvec_encode(angles_deg: np.ndarray, axes: np.ndarray, anchor: np.ndarray,
                  up: np.ndarray | None = None) -> np.ndarray:
    """Rotation vectors (degrees) of each rotation relative to its joint's ``anchor``:
    ``log(anchor⁻¹ · q)``; with ``up``, of the rotation's swing away from the ``up`` axis (its
    tilt). angles (n_frames, n_joints, 3), any memory layout (read in place) → C order
    (statistics sum in memory order: their bits depend on it)."""
    angles = np.asarray(angles_deg, dtype=np.float64)
    out = np.empty(angles.shape)
    run_frames(_encode, _encode_tiles, angles.shape[0], angles, axes, np.ascontiguousarray(anchor, dtype=np.float64),
               _NO_UP if up is None else _unit(up), up is not None, out)
    return out


def rotvec_decode(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, near_deg: np.ndarray,
                  up: np.ndarray | None = None) -> np.ndarray:
    """Euler angles (degrees) of ``anchor · exp(v)`` — with ``up``, of ``heading(near) · anchor ·
    exp(v)`` — each the equivalent triple nearest ``near_deg`` (see
    :func:`motionstyle.rotations.quat_to_euler_near`). All of shape (n_frames, n_joints, 3),
    any memory layout (read in place); the result has the samples' layout."""
    v = np.asarray(samples, dtype=np.float64)
    near = np.asarray(near_deg, dtype=np.float64)
    out = np.empty_like(v)
    run_frames(_decode, _decode_tiles, v.shape[0], v, axes, np.ascontiguousarray(anchor, dtype=np.float64),
               _NO_UP if up is None else _unit(up), up is not None, near, out)
    return out


def euler_quats(angles_deg: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Quaternions (n_frames, n_joints, 4) of Euler angles (n_frames, n_joints, 3): the compiled
    :func:`motionstyle.rotations.euler_to_quat` (the same closed form, the same bits); any
    memory layout, read in place."""
    angles = np.asarray(angles_deg, dtype=np.float64)
    out = np.empty(angles.shape[:2] + (4,))
    run_frames(_quats, _quats_tiles, angles.shape[0], angles, axes, out)
    return out


def _unit(up: np.ndarray) -> np.ndarray:
    axis = np.asarray(up, dtype=np.float64)
    return axis / np.linalg.norm(axis)


@njit(cache=True, inline="always")
def _turn(q: np.ndarray, v0: float, v1: float, v2: float, out: np.ndarray) -> None:
    """out += q · v (the vector (v0, v1, v2) turned by unit quaternion q)."""
    t0 = 2.0 * (q[1] * v2 - q[2] * v1)
    t1 = 2.0 * (q[2] * v0 - q[0] * v2)
    t2 = 2.0 * (q[0] * v1 - q[1] * v0)
    out[0] += v0 + q[3] * t0 + (q[1] * t2 - q[2] * t1)
    out[1] += v1 + q[3] * t1 + (q[2] * t0 - q[0] * t2)
    out[2] += v2 + q[3] * t2 + (q[0] * t1 - q[1] * t0)


@njit(cache=True)
def _euler_near_all(quats: np.ndarray, axes: np.ndarray, near: np.ndarray, out: np.ndarray) -> None:
    for f in range(quats.shape[0]):
        for j in range(quats.shape[1]):
            _quat_euler_near(quats[f, j], axes[j, 0], axes[j, 1], axes[j, 2], near[f, j], out[f, j])


def euler_near(quats: np.ndarray, axes: np.ndarray, near_deg: np.ndarray) -> np.ndarray:
    """Euler angles (degrees) of quaternions (n_frames, n_joints, 4), each the equivalent triple
    nearest ``near_deg`` (the compiled :func:`motionstyle.rotations.quat_to_euler_near`)."""
    near = np.ascontiguousarray(near_deg, dtype=np.float64)
    out = np.empty_like(near)
    _euler_near_all(np.ascontiguousarray(quats, dtype=np.float64), axes, near, out)
    return out
