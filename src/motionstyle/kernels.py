"""The compiled backend of :mod:`motionstyle.rotations` (Numba): per-rotation kernels.

:mod:`motionstyle.rotations` is the API; these fuse its steps per joint and frame — Euler
angles to quaternion, relative to an anchor, log map (and back: exp map, Euler angles nearest
the input's; :func:`rotvec_map` does all of it and the affine map in one pass; :func:`affine` is
the affine step of every space alone) — so the default rotation-vector path runs at kernel
speed instead of through a dozen array temporaries. Their sine, cosine and arc tangent are
branch-free polynomials (a few ulps from libm's), so each joint's loop over frames is
vectorised; :func:`euler_quats` also runs on libm's sines, the bits of
:func:`motionstyle.rotations.euler_to_quat`. ``tests/test_kernels.py`` checks each against the
NumPy functions and SciPy in all six rotation orders.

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

from .progress import watch_compiles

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
watch_compiles()


# ---------------------------------------------------------------------------- scalar math
VECTORISED = frozenset({"_encode", "_decode", "_map", "_quats", "_chain_world"})
"""The kernels whose loops over frames LLVM vectorises: the scalar helpers are inlined into them."""


def _into_vectorised(call: Any, caller: Any, callee: Any) -> bool:
    """Numba's inlining rule for the scalar helpers: inlined (before typing) into the kernels
    whose loops LLVM vectorises, where a call would stop it (4-5x slower); called elsewhere,
    each compiled once instead of typed again at every call site (4 s of a first run)."""
    return caller.func_id.modname == __name__ and caller.func_id.func_name in VECTORISED


scalar = njit(cache=True, inline=_into_vectorised)
"""The decorator of a scalar helper (numbers in, numbers out)."""


# sin, cos and atan2 as branch-free polynomials, so LLVM vectorises the loops over frames that
# call them (libm's are calls, one value at a time: about 7x slower). Both are accurate to an
# ulp or two: the argument is reduced in degrees, exactly (d - 90 n is exact by Sterbenz's
# lemma), and the Taylor series are cut where the next term is below 1e-19.
_TAN_1_16 = 0.19891236737965800691  # tan(pi/16)
_TAN_3_16 = 0.66817863791929891999  # tan(3 pi/16)
_TAN_1_8 = 0.41421356237309504880  # tan(pi/8)


@scalar
def _sincos_deg(d: float) -> tuple[float, float]:
    """(sin, cos) of ``d`` degrees."""
    n = math.floor(d / 90.0 + 0.5)  # the nearest quarter turn
    r = (d - 90.0 * n) * _RAD  # |r| <= pi/4
    r2 = r * r
    s = r + r * r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 * (
        1.0 / 362880.0 + r2 * (-1.0 / 39916800.0 + r2 * (1.0 / 6227020800.0 + r2 * (
            -1.0 / 1307674368000.0 + r2 * (1.0 / 355687428096000.0))))))))
    c = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40320.0 + r2 * (
        -1.0 / 3628800.0 + r2 * (1.0 / 479001600.0 + r2 * (-1.0 / 87178291200.0 + r2 * (
            1.0 / 20922789888000.0))))))))
    quarter = n - 4.0 * math.floor(n * 0.25)  # 0, 1, 2 or 3
    odd = quarter == 1.0 or quarter == 3.0
    sin, cos = (c, -s) if odd else (s, c)
    return (-sin, -cos) if quarter >= 2.0 else (sin, cos)


@scalar
def _atan2(y: float, x: float) -> float:
    """atan2(y, x) in radians (the signs of zeros as libm reads them)."""
    ax, ay = abs(x), abs(y)
    t = min(ax, ay) / max(max(ax, ay), 1e-300)  # in [0, 1]
    # atan(t) = atan(c) + atan(u) with u = (t - c) / (1 + t c), c = tan(0), tan(pi/8) or 1: |u| <= tan(pi/16)
    c = 1.0 if t > _TAN_3_16 else (_TAN_1_8 if t > _TAN_1_16 else 0.0)
    base = math.pi / 4.0 if t > _TAN_3_16 else (math.pi / 8.0 if t > _TAN_1_16 else 0.0)
    u = (t - c) / (1.0 + t * c)
    u2 = u * u
    r = base + (u + u * u2 * (-1.0 / 3.0 + u2 * (1.0 / 5.0 + u2 * (-1.0 / 7.0 + u2 * (1.0 / 9.0 + u2 * (
        -1.0 / 11.0 + u2 * (1.0 / 13.0 + u2 * (-1.0 / 15.0 + u2 * (1.0 / 17.0 + u2 * (
            -1.0 / 19.0 + u2 * (1.0 / 21.0 + u2 * (-1.0 / 23.0))))))))))))
    r = math.pi / 2.0 - r if ay > ax else r
    r = math.pi - r if math.copysign(1.0, x) < 0.0 else r
    return math.copysign(r, y)


@njit(cache=True, inline="always")  # a select: inlined everywhere (as a call, compiled once per literal axis)
def _pick(axis: int, p_i: float, p_j: float, p_k: float, i: int, j: int) -> float:
    """The component on ``axis`` of a vector given along an order's axes (i, j, k)."""
    return p_i if i == axis else (p_j if j == axis else p_k)


@scalar
def _quat_of_euler(a: float, b: float, c: float, i: int, j: int, k: int) -> tuple[float, float, float, float]:
    """(x, y, z, w) of q_i(a) ⊗ q_j(b) ⊗ q_k(c), angles in degrees, with the polynomial sines."""
    sa, ca = _sincos_deg(0.5 * a)
    sb, cb = _sincos_deg(0.5 * b)
    sc, cc = _sincos_deg(0.5 * c)
    return _quat_of_halves(sa, ca, sb, cb, sc, cc, i, j, k)


@scalar
def _sincos_half_libm(d: float) -> tuple[float, float]:
    """(sin, cos) of half of ``d`` degrees by libm, in NumPy's steps (``np.sin(np.radians(d) / 2)``)."""
    half = (d * (math.pi / 180.0)) / 2.0
    return math.sin(half), math.cos(half)


@scalar
def _quat_of_euler_libm(a: float, b: float, c: float, i: int, j: int, k: int) -> tuple[float, float, float, float]:
    """:func:`_quat_of_euler` with libm's sines (not vectorised; the bits NumPy gives)."""
    sa, ca = _sincos_half_libm(a)
    sb, cb = _sincos_half_libm(b)
    sc, cc = _sincos_half_libm(c)
    return _quat_of_halves(sa, ca, sb, cb, sc, cc, i, j, k)


@scalar
def _quat_of_halves(sa: float, ca: float, sb: float, cb: float, sc: float, cc: float, i: int, j: int,
                    k: int) -> tuple[float, float, float, float]:
    """(x, y, z, w) of q_i(a) ⊗ q_j(b) ⊗ q_k(c) from the sines and cosines of the half angles.

    With s = +1 for an even permutation (i, j, k) of x, y, z (−1 for odd): q_i = sa·cb·cc +
    s·ca·sb·sc, q_j = ca·sb·cc − s·sa·cb·sc, q_k = ca·cb·sc + s·sa·sb·cc, w = ca·cb·cc − s·sa·sb·sc."""
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    cbcc, sbsc, cbsc, sbcc = cb * cc, sb * sc, cb * sc, sb * cc
    p_i = sa * cbcc + sign * (ca * sbsc)
    p_j = ca * sbcc - sign * (sa * cbsc)
    p_k = ca * cbsc + sign * (sa * sbcc)
    w = ca * cbcc - sign * (sa * sbsc)
    return _pick(0, p_i, p_j, p_k, i, j), _pick(1, p_i, p_j, p_k, i, j), _pick(2, p_i, p_j, p_k, i, j), w


@scalar
def _product(ax: float, ay: float, az: float, aw: float,
             bx: float, by: float, bz: float, bw: float) -> tuple[float, float, float, float]:
    """a ⊗ b."""
    return (aw * bx + bw * ax + (ay * bz - az * by), aw * by + bw * ay + (az * bx - ax * bz),
            aw * bz + bw * az + (ax * by - ay * bx), aw * bw - (ax * bx + ay * by + az * bz))


@scalar
def _log_of(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Rotation vector (degrees, angle ≤ 180°) of a unit quaternion."""
    s = -1.0 if w < 0.0 else 1.0
    x, y, z, w = s * x, s * y, s * z, s * w
    norm = math.sqrt(x * x + y * y + z * z)
    scale = (2.0 * _atan2(norm, w) / max(norm, 1e-300) if norm > 1e-12 else 2.0 / max(w, 1e-12)) * _DEG
    return x * scale, y * scale, z * scale


@scalar
def _exp_of(vx: float, vy: float, vz: float) -> tuple[float, float, float, float]:
    """Unit quaternion of a rotation vector in degrees."""
    x, y, z = vx * _RAD, vy * _RAD, vz * _RAD
    angle = math.sqrt(x * x + y * y + z * z)
    half_sin, half_cos = _sincos_deg(angle * (0.5 * _DEG))
    scale = 0.5 - angle * angle / 48.0 if angle < 1e-8 else half_sin / max(angle, 1e-300)
    return x * scale, y * scale, z * scale, half_cos


@scalar
def _nearest_turn(value: float, near: float) -> float:
    return value + 360.0 * math.floor((near - value) / 360.0 + 0.5)


@scalar
def _nearest_triple(a: float, b: float, c: float, near_a: float, near_b: float,
                    near_c: float) -> tuple[float, float, float]:
    """Of (a, b, c) and (a+180°, 180°−b, c+180°), plus whole turns, the triple closest to the near one."""
    a1, b1, c1 = _nearest_turn(a, near_a), _nearest_turn(b, near_b), _nearest_turn(c, near_c)
    a2, b2, c2 = _nearest_turn(a + 180.0, near_a), _nearest_turn(180.0 - b, near_b), _nearest_turn(c + 180.0, near_c)
    first = (a1 - near_a) ** 2 + (b1 - near_b) ** 2 + (c1 - near_c) ** 2
    second = (a2 - near_a) ** 2 + (b2 - near_b) ** 2 + (c2 - near_c) ** 2
    return (a2, b2, c2) if second < first else (a1, b1, c1)


@scalar
def _euler_raw(x: float, y: float, z: float, w: float, i: int, j: int,
               k: int) -> tuple[float, float, float, float]:
    """The Euler triple (degrees) of a unit quaternion in intrinsic order (i, j, k), and the
    cosine of its middle angle (at gimbal lock, 0, the outer angles are not defined by it)."""
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    q_i, q_j, q_k = _pick(i, x, y, z, 0, 1), _pick(j, x, y, z, 0, 1), _pick(k, x, y, z, 0, 1)
    # the rotation matrix elements needed; R[m, n] = 2 (q_m q_n − e q_l w) off the diagonal
    # (e = +1 when (m, n, l) is an even permutation), 1 − 2 (q_n² + q_l²) on it
    r_ii = 1.0 - 2.0 * (q_j * q_j + q_k * q_k)
    r_kk = 1.0 - 2.0 * (q_i * q_i + q_j * q_j)
    r_ij = 2.0 * (q_i * q_j - sign * q_k * w)
    r_ik = 2.0 * (q_i * q_k + sign * q_j * w)
    r_jk = 2.0 * (q_j * q_k - sign * q_i * w)
    cos_b = math.sqrt(r_ii * r_ii + r_ij * r_ij)
    b = _atan2(sign * r_ik, cos_b) * _DEG
    return _atan2(-sign * r_jk, r_kk) * _DEG, b, _atan2(-sign * r_ij, r_ii) * _DEG, cos_b


_LOCKED = 1e-9
"""Below this cosine of the middle angle a rotation is at gimbal lock."""


# ---------------------------------------------------------------------------- array helpers
@njit(cache=True, inline="always")
def _multiply(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a ⊗ b (out must not alias a or b)."""
    out[0], out[1], out[2], out[3] = _product(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])


@njit(cache=True)
def _log(q: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (degrees, angle ≤ 180°) of a unit quaternion."""
    out[0], out[1], out[2] = _log_of(q[0], q[1], q[2], q[3])


@njit(cache=True)
def _exp(v: np.ndarray, out: np.ndarray) -> None:
    """Unit quaternion of a rotation vector in degrees."""
    out[0], out[1], out[2], out[3] = _exp_of(v[0], v[1], v[2])


@njit(cache=True)
def _quat_euler_near(q: np.ndarray, i: int, j: int, k: int, near: np.ndarray, out: np.ndarray) -> None:
    """The Euler triple (degrees) of q in intrinsic order (i, j, k), written as the one of
    (a, b, c) and (a+180°, 180°−b, c+180°), plus whole turns, closest to ``near``."""
    out[0], out[1], out[2] = _euler_near_of(q[0], q[1], q[2], q[3], i, j, k, near[0], near[1], near[2])


@njit(cache=True)
def _euler_near_of(x: float, y: float, z: float, w: float, i: int, j: int, k: int, near_a: float, near_b: float,
                   near_c: float) -> tuple[float, float, float]:
    """:func:`_quat_euler_near` on scalars: compiled once, whatever the layout of the arrays
    its callers hold."""
    a, b, c, cos_b = _euler_raw(x, y, z, w, i, j, k)
    if cos_b <= _LOCKED:  # gimbal lock: only a ± c is defined; keep the outer angle nearest the input's
        a, c = _locked_first(x, y, z, w, i, j, k, b, near_c), near_c
    return _nearest_triple(a, b, c, near_a, near_b, near_c)


@njit(cache=True)
def _locked_first(x: float, y: float, z: float, w: float, i: int, j: int, k: int, b: float, c: float) -> float:
    """At gimbal lock, the first angle (degrees) of the rotation q = R_i(a) R_j(b) R_k(c) given
    the other two: q_i(a) = q ⊗ (q_j(b) q_k(c))⁻¹."""
    rx, ry, rz, rw = _quat_of_euler(0.0, b, c, i, j, k)
    ax, ay, az, aw = _product(x, y, z, w, -rx, -ry, -rz, rw)
    s = -1.0 if aw < 0.0 else 1.0
    return 2.0 * _atan2(s * _pick(i, ax, ay, az, 0, 1), s * aw) * _DEG


@scalar
def _twist_of(x: float, y: float, z: float, w: float, up0: float, up1: float,
              up2: float) -> tuple[float, float, float, float]:
    """The twist of q about the unit axis ``up`` (swing-twist decomposition, q = twist · swing)."""
    along = x * up0 + y * up1 + z * up2
    tx, ty, tz = along * up0, along * up1, along * up2
    norm = math.sqrt(tx * tx + ty * ty + tz * tz + w * w)
    scale = 1.0 / max(norm, 1e-300)
    if norm > 1e-12:
        return tx * scale, ty * scale, tz * scale, w * scale
    return 0.0, 0.0, 0.0, 1.0


@njit(cache=True, inline="always")
def _copy(source: np.ndarray, out: np.ndarray) -> None:
    """out[:] = source for vectors of one length, with no shape check (whose error message
    costs seconds of compiling in every kernel that copies)."""
    for i in range(out.shape[0]):
        out[i] = source[i]


@njit(cache=True)
def _twist(q: np.ndarray, up: np.ndarray, out: np.ndarray) -> None:
    """The twist of q about the unit axis ``up`` (swing-twist decomposition, q = twist · swing)."""
    out[0], out[1], out[2], out[3] = _twist_of(q[0], q[1], q[2], q[3], up[0], up[1], up[2])


@njit(cache=True, inline="always")
def _load_joint(angles: np.ndarray, joint: int, start: int, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    """A joint's angles of frames ``start:start + len(a)`` into contiguous buffers (any layout
    of ``angles``, (n_frames, n_joints, 3)), for a loop over them that LLVM vectorises."""
    for f in range(a.shape[0]):
        a[f], b[f], c[f] = angles[start + f, joint, 0], angles[start + f, joint, 1], angles[start + f, joint, 2]


@njit(cache=True, error_model="numpy")
def _encode(angles_t: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
            out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`rotvec_encode` (``angles_t``: :func:`channels_major`):
    joint by joint, the angles copied into a contiguous buffer, a loop over frames that LLVM
    vectorises, the samples copied out."""
    angles = angles_t.T
    n = stop - start
    buffer = np.empty((6, n))
    up0, up1, up2 = up[0], up[1], up[2]
    for joint in range(angles.shape[1]):  # joint by joint: each channel is read in order, whatever the layout
        i, j, k = axes[joint, 0], axes[joint, 1], axes[joint, 2]
        ix, iy, iz, iw = -anchor[joint, 0], -anchor[joint, 1], -anchor[joint, 2], anchor[joint, 3]
        a, b, c, v0, v1, v2 = buffer[0], buffer[1], buffer[2], buffer[3], buffer[4], buffer[5]
        _load_joint(angles, joint, start, a, b, c)
        for f in range(n):
            x, y, z, w = _quat_of_euler(a[f], b[f], c[f], i, j, k)
            if tilt:  # the swing: twist⁻¹ · q
                tx, ty, tz, tw = _twist_of(x, y, z, w, up0, up1, up2)
                x, y, z, w = _product(-tx, -ty, -tz, tw, x, y, z, w)
            rx, ry, rz, rw = _product(ix, iy, iz, iw, x, y, z, w)
            v0[f], v1[f], v2[f] = _log_of(rx, ry, rz, rw)
        for f in range(n):
            out[start + f, joint, 0], out[start + f, joint, 1], out[start + f, joint, 2] = v0[f], v1[f], v2[f]


@njit(cache=True, parallel=True)
def _encode_tiles(angles_t: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
                  out: np.ndarray) -> None:
    n = angles_t.shape[2]
    for t in prange((n + TILE - 1) // TILE):
        _encode(angles_t, axes, anchor, up, tilt, out, t * TILE, min(n, (t + 1) * TILE))


@njit(cache=True, error_model="numpy")
def _decode(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
            near_t: np.ndarray, out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`rotvec_decode` (``near_t``: :func:`channels_major`),
    buffered as :func:`_map`: joint by joint, a loop over frames that LLVM vectorises, then the
    frames at gimbal lock, if any."""
    near = near_t.T
    n = stop - start
    buffer = np.empty((12, n))
    up0, up1, up2 = up[0], up[1], up[2]
    for joint in range(samples.shape[1]):
        i, j, k = axes[joint, 0], axes[joint, 1], axes[joint, 2]
        ax, ay, az, aw = anchor[joint, 0], anchor[joint, 1], anchor[joint, 2], anchor[joint, 3]
        near_a, near_b, near_c, v0, v1, v2 = buffer[0], buffer[1], buffer[2], buffer[3], buffer[4], buffer[5]
        qx, qy, qz, qw, middle, cosine = buffer[6], buffer[7], buffer[8], buffer[9], buffer[10], buffer[11]
        _load_joint(near, joint, start, near_a, near_b, near_c)
        _load_joint(samples, joint, start, v0, v1, v2)
        locked = 0
        for f in range(n):
            ex, ey, ez, ew = _exp_of(v0[f], v1[f], v2[f])
            x, y, z, w = _product(ax, ay, az, aw, ex, ey, ez, ew)
            if tilt:  # the input's heading put back: heading(near) · q
                sx, sy, sz, sw = _quat_of_euler(near_a[f], near_b[f], near_c[f], i, j, k)
                hx, hy, hz, hw = _twist_of(sx, sy, sz, sw, up0, up1, up2)
                x, y, z, w = _product(hx, hy, hz, hw, x, y, z, w)
            ea, eb, ec, cos_b = _euler_raw(x, y, z, w, i, j, k)
            v0[f], v1[f], v2[f] = _nearest_triple(ea, eb, ec, near_a[f], near_b[f], near_c[f])
            qx[f], qy[f], qz[f], qw[f], middle[f], cosine[f] = x, y, z, w, eb, cos_b
            locked += cos_b <= _LOCKED
        if locked:  # as _euler_near_of: the first outer angle solved, the last kept
            for f in range(n):
                if cosine[f] <= _LOCKED:
                    ea = _locked_first(qx[f], qy[f], qz[f], qw[f], i, j, k, middle[f], near_c[f])
                    v0[f], v1[f], v2[f] = _nearest_triple(ea, middle[f], near_c[f], near_a[f], near_b[f], near_c[f])
        for f in range(n):
            out[start + f, joint, 0], out[start + f, joint, 1], out[start + f, joint, 2] = v0[f], v1[f], v2[f]


@njit(cache=True, parallel=True)
def _decode_tiles(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, up: np.ndarray, tilt: bool,
                  near_t: np.ndarray, out: np.ndarray) -> None:
    n = samples.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _decode(samples, axes, anchor, up, tilt, near_t, out, t * TILE, min(n, (t + 1) * TILE))


@scalar
def _affine(v0: float, v1: float, v2: float, m: tuple[float, float, float, float, float, float, float, float, float],
            b: tuple[float, float, float]) -> tuple[float, float, float]:
    """``m · v + b`` of one sample (``m`` row by row) as ``((v0·m_a0 + b_a) + v1·m_a1) + v2·m_a2``
    per output axis a: the one order in which every map is applied, alone (:func:`affine`)
    or fused with the rotations (:func:`rotvec_map`), so both give the same bits."""
    return (((v0 * m[0] + b[0]) + v1 * m[1]) + v2 * m[2], ((v0 * m[3] + b[1]) + v1 * m[4]) + v2 * m[5],
            ((v0 * m[6] + b[2]) + v1 * m[7]) + v2 * m[8])


@njit(cache=True, inline="always")
def _joint_affine(matrix: np.ndarray, offset: np.ndarray, joint: int) -> tuple[
        tuple[float, float, float, float, float, float, float, float, float], tuple[float, float, float]]:
    """Joint ``joint``'s matrix (row by row) and offset as the numbers :func:`_affine` takes."""
    mj = matrix[joint]
    return ((mj[0, 0], mj[0, 1], mj[0, 2], mj[1, 0], mj[1, 1], mj[1, 2], mj[2, 0], mj[2, 1], mj[2, 2]),
            (offset[joint, 0], offset[joint, 1], offset[joint, 2]))


@njit(cache=True)
def _affine_rows(samples: np.ndarray, matrix: np.ndarray, offset: np.ndarray, out: np.ndarray, start: int,
                 stop: int) -> None:
    """Frames ``start:stop`` of :func:`affine`."""
    for joint in range(samples.shape[1]):
        m, b = _joint_affine(matrix, offset, joint)
        for f in range(start, stop):
            out[f, joint, 0], out[f, joint, 1], out[f, joint, 2] = _affine(
                samples[f, joint, 0], samples[f, joint, 1], samples[f, joint, 2], m, b)


@njit(cache=True, parallel=True)
def _affine_tiles(samples: np.ndarray, matrix: np.ndarray, offset: np.ndarray, out: np.ndarray) -> None:
    n = samples.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _affine_rows(samples, matrix, offset, out, t * TILE, min(n, (t + 1) * TILE))


@scalar
def _mapped(a: float, b: float, c: float, i: int, j: int, k: int, inverse: tuple[float, float, float, float],
            m: tuple[float, float, float, float, float, float, float, float, float], offset: tuple[float, float, float],
            anchor: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """The rotation ``anchor · exp(m · log(inverse · q) + offset)`` of the Euler triple (a, b, c)."""
    x, y, z, w = _quat_of_euler(a, b, c, i, j, k)
    rx, ry, rz, rw = _product(inverse[0], inverse[1], inverse[2], inverse[3], x, y, z, w)
    v0, v1, v2 = _log_of(rx, ry, rz, rw)
    u0, u1, u2 = _affine(v0, v1, v2, m, offset)
    ex, ey, ez, ew = _exp_of(u0, u1, u2)
    return _product(anchor[0], anchor[1], anchor[2], anchor[3], ex, ey, ez, ew)


@njit(cache=True, error_model="numpy")
def _map(near_t: np.ndarray, axes: np.ndarray, source_anchor: np.ndarray, reference_anchor: np.ndarray,
         matrix: np.ndarray, offset: np.ndarray, out_t: np.ndarray, columns: np.ndarray, start: int,
         stop: int) -> None:
    """Frames ``start:stop`` of :func:`rotvec_map` (``near_t``, ``out_t``: transposed, see
    :func:`channels_major`): joint by joint, a loop over frames that LLVM vectorises (no call,
    no branch but selects), then the frames at gimbal lock, if any."""
    near, out = near_t.T, out_t.T
    # the angles; the rotations, their middle angles and its cosines
    buffer, quats = np.empty((3, stop - start)), np.empty((6, stop - start))
    for joint in range(axes.shape[0]):
        i, j, k = axes[joint, 0], axes[joint, 1], axes[joint, 2]
        s = source_anchor[joint]
        inverse = (-s[0], -s[1], -s[2], s[3])
        r = reference_anchor[joint]
        anchor = (r[0], r[1], r[2], r[3])
        m, b = _joint_affine(matrix, offset, joint)
        near_a, near_b = near[start:stop, 3 * joint], near[start:stop, 3 * joint + 1]
        near_c = near[start:stop, 3 * joint + 2]
        out_a, out_b, out_c = buffer[0], buffer[1], buffer[2]
        qx, qy, qz, qw, middle, cosine = quats[0], quats[1], quats[2], quats[3], quats[4], quats[5]
        locked = 0
        for f in range(near_a.shape[0]):
            x, y, z, w = _mapped(near_a[f], near_b[f], near_c[f], i, j, k, inverse, m, b, anchor)
            ea, eb, ec, cos_b = _euler_raw(x, y, z, w, i, j, k)
            out_a[f], out_b[f], out_c[f] = _nearest_triple(ea, eb, ec, near_a[f], near_b[f], near_c[f])
            qx[f], qy[f], qz[f], qw[f], middle[f], cosine[f] = x, y, z, w, eb, cos_b
            locked += cos_b <= _LOCKED
        if locked:  # the outer angles of a rotation at gimbal lock: the first one solved, the last kept
            for f in range(near_a.shape[0]):
                if cosine[f] <= _LOCKED:
                    ea = _locked_first(qx[f], qy[f], qz[f], qw[f], i, j, k, middle[f], near_c[f])
                    out_a[f], out_b[f], out_c[f] = _nearest_triple(ea, middle[f], near_c[f], near_a[f], near_b[f],
                                                                   near_c[f])
        for axis in range(3):  # from the contiguous buffer (``out`` may be a strided view)
            column = out[start:stop, columns[joint, axis]]
            for f in range(near_a.shape[0]):
                column[f] = buffer[axis, f]


@njit(cache=True, parallel=True)
def _map_tiles(near_t: np.ndarray, axes: np.ndarray, source_anchor: np.ndarray, reference_anchor: np.ndarray,
               matrix: np.ndarray, offset: np.ndarray, out_t: np.ndarray, columns: np.ndarray) -> None:
    n = near_t.shape[1]
    for t in prange((n + TILE - 1) // TILE):
        _map(near_t, axes, source_anchor, reference_anchor, matrix, offset, out_t, columns, t * TILE,
             min(n, (t + 1) * TILE))


@njit(cache=True, error_model="numpy")
def _quats(angles_t: np.ndarray, axes: np.ndarray, libm: bool, out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`euler_quats` (buffered as :func:`_encode`)."""
    angles = angles_t.T
    n = stop - start
    buffer = np.empty((7, n))
    for joint in range(angles.shape[1]):
        i, j, k = axes[joint, 0], axes[joint, 1], axes[joint, 2]
        a, b, c, qx, qy, qz, qw = buffer[0], buffer[1], buffer[2], buffer[3], buffer[4], buffer[5], buffer[6]
        _load_joint(angles, joint, start, a, b, c)
        if libm:
            for f in range(n):
                qx[f], qy[f], qz[f], qw[f] = _quat_of_euler_libm(a[f], b[f], c[f], i, j, k)
        else:
            for f in range(n):
                qx[f], qy[f], qz[f], qw[f] = _quat_of_euler(a[f], b[f], c[f], i, j, k)
        for f in range(n):
            out[start + f, joint, 0], out[start + f, joint, 1] = qx[f], qy[f]
            out[start + f, joint, 2], out[start + f, joint, 3] = qz[f], qw[f]


@njit(cache=True, parallel=True)
def _quats_tiles(angles_t: np.ndarray, axes: np.ndarray, libm: bool, out: np.ndarray) -> None:
    n = angles_t.shape[2]
    for t in prange((n + TILE - 1) // TILE):
        _quats(angles_t, axes, libm, out, t * TILE, min(n, (t + 1) * TILE))


def read_only(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array``: a kernel's input, passed so, is compiled once, not once
    for writable and once for read-only arrays."""
    view = array.view()
    view.flags.writeable = False
    return view


def channels_major(array: np.ndarray) -> np.ndarray:
    """``array`` (frames first) as float64 with each channel contiguous, transposed: a
    C-contiguous view with the frames last, copied only if its channels are not contiguous.
    The kernels that read per-joint columns take this one layout (and read its ``.T``), so
    each is compiled once, for a block and for a live frame alike: in frames-first form a
    frame's rows (1, n) are flagged C-contiguous where a block's are Fortran-ordered."""
    return np.asarray(array, dtype=np.float64, order="F").T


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
def _gather(source: np.ndarray, columns: np.ndarray, out: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`gather_columns`."""
    for k in range(columns.shape[0]):
        c = columns[k]
        for f in range(start, stop):
            out[f, k] = source[f, c]


@njit(cache=True, parallel=True)
def _gather_tiles(source: np.ndarray, columns: np.ndarray, out: np.ndarray) -> None:
    n = source.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _gather(source, columns, out, t * TILE, min(n, (t + 1) * TILE))


def gather_columns(source: np.ndarray, columns: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[:, k] = source[:, columns[k]]``, in tiles of frames: between row-major and
    column-major blocks several times faster than NumPy's strided copy, which walks one of
    them a whole column at a time (``benchmarks/run.py``). Returns ``out``."""
    columns = np.ascontiguousarray(columns, dtype=np.int64)
    run_frames(_gather, _gather_tiles, source.shape[0], read_only(source), columns, out)
    return out


@njit(cache=True)
def _blend(start: np.ndarray, end: np.ndarray, axes: np.ndarray, fraction: np.ndarray, near: np.ndarray,
           out: np.ndarray, first: int, stop: int) -> None:
    """Frames ``first:stop`` of :func:`slerp_euler`."""
    for f in range(first, stop):
        for j in range(start.shape[1]):
            i0, i1, i2 = axes[j, 0], axes[j, 1], axes[j, 2]
            t = fraction[f, j]
            ax, ay, az, aw = _quat_of_euler(start[f, j, 0], start[f, j, 1], start[f, j, 2], i0, i1, i2)
            bx, by, bz, bw = _quat_of_euler(end[f, j, 0], end[f, j, 1], end[f, j, 2], i0, i1, i2)
            rx, ry, rz, rw = _product(-ax, -ay, -az, aw, bx, by, bz, bw)
            vx, vy, vz = _log_of(rx, ry, rz, rw)
            ex, ey, ez, ew = _exp_of(vx * t, vy * t, vz * t)
            x, y, z, w = _product(ax, ay, az, aw, ex, ey, ez, ew)
            out[f, j, 0], out[f, j, 1], out[f, j, 2] = _euler_near_of(x, y, z, w, i0, i1, i2, near[f, j, 0],
                                                                       near[f, j, 1], near[f, j, 2])


@njit(cache=True, parallel=True)
def _blend_tiles(start: np.ndarray, end: np.ndarray, axes: np.ndarray, fraction: np.ndarray, near: np.ndarray,
                 out: np.ndarray) -> None:
    n = start.shape[0]
    for t in prange((n + TILE - 1) // TILE):
        _blend(start, end, axes, fraction, near, out, t * TILE, min(n, (t + 1) * TILE))


def slerp_euler(start_deg: np.ndarray, end_deg: np.ndarray, axes: np.ndarray, fraction: np.ndarray,
                near_deg: np.ndarray | None = None) -> np.ndarray:
    """Euler angles (degrees) of ``q0 · exp(t · log(q0⁻¹ · q1))`` between the rotations of
    ``start_deg`` (t = 0) and ``end_deg`` (t = 1), the shorter arc, each written as the triple
    nearest ``near_deg`` (default ``start_deg``). Arrays of shape (n_frames, n_joints, 3);
    ``fraction`` t broadcasts to (n_frames, n_joints): one per joint, or per frame as (n_frames, 1)."""
    start = np.ascontiguousarray(start_deg, dtype=np.float64)
    near = start if near_deg is None else np.ascontiguousarray(np.broadcast_to(near_deg, start.shape),
                                                                 dtype=np.float64)
    t = np.ascontiguousarray(np.broadcast_to(np.asarray(fraction, dtype=np.float64), start.shape[:2]))
    out = np.empty_like(start)
    run_frames(_blend, _blend_tiles, start.shape[0], start, np.ascontiguousarray(end_deg, dtype=np.float64), axes, t,
               near, out)
    return out


# ---------------------------------------------------------------------------- forward kinematics
@njit(cache=True, error_model="numpy")
def _chain_world(rows_t: np.ndarray, rotation_columns: np.ndarray, axes: np.ndarray,
                 translation_columns: np.ndarray, offsets: np.ndarray, parents: np.ndarray, libm: bool,
                 local: np.ndarray, world: np.ndarray, position: np.ndarray, start: int, stop: int) -> None:
    """Frames ``start:stop`` of :func:`chain_world` (``rows_t``: :func:`channels_major`), joint by
    joint: the local rotations in a loop over frames (with the polynomial sines, one LLVM
    vectorises), then the world rotations and positions, parent first."""
    rows = rows_t.T
    local_rotations = np.empty((4, stop - start))
    for k in range(parents.shape[0]):
        p = parents[k]
        c0, c1, c2 = rotation_columns[k, 0], rotation_columns[k, 1], rotation_columns[k, 2]
        t0, t1, t2 = translation_columns[k, 0], translation_columns[k, 1], translation_columns[k, 2]
        if c0 >= 0:
            i, j, m = axes[k, 0], axes[k, 1], axes[k, 2]
            a, b, c = rows[start:stop, c0], rows[start:stop, c1], rows[start:stop, c2]
            qx, qy, qz, qw = local_rotations[0], local_rotations[1], local_rotations[2], local_rotations[3]
            if libm:
                for g in range(a.shape[0]):
                    qx[g], qy[g], qz[g], qw[g] = _quat_of_euler_libm(a[g], b[g], c[g], i, j, m)
            else:
                for g in range(a.shape[0]):
                    qx[g], qy[g], qz[g], qw[g] = _quat_of_euler(a[g], b[g], c[g], i, j, m)
        else:
            local_rotations[:3] = 0.0
            local_rotations[3] = 1.0
        o0, o1, o2 = offsets[k, 0], offsets[k, 1], offsets[k, 2]
        for g in range(stop - start):
            f = start + g
            x, y, z, w = local_rotations[0, g], local_rotations[1, g], local_rotations[2, g], local_rotations[3, g]
            v0, v1, v2 = (rows[f, t0], rows[f, t1], rows[f, t2]) if t0 >= 0 else (o0, o1, o2)
            local[f, k, 0], local[f, k, 1], local[f, k, 2], local[f, k, 3] = x, y, z, w
            if p < 0:
                world[f, k, 0], world[f, k, 1], world[f, k, 2], world[f, k, 3] = x, y, z, w
                position[f, k, 0], position[f, k, 1], position[f, k, 2] = v0, v1, v2
            else:
                px, py, pz, pw = world[f, p, 0], world[f, p, 1], world[f, p, 2], world[f, p, 3]
                world[f, k, 0], world[f, k, 1], world[f, k, 2], world[f, k, 3] = _product(px, py, pz, pw, x, y, z, w)
                d0, d1, d2 = _turned(px, py, pz, pw, v0, v1, v2)
                position[f, k, 0] = position[f, p, 0] + d0
                position[f, k, 1] = position[f, p, 1] + d1
                position[f, k, 2] = position[f, p, 2] + d2


@njit(cache=True, parallel=True)
def _chain_world_tiles(rows_t: np.ndarray, rotation_columns: np.ndarray, axes: np.ndarray,
                       translation_columns: np.ndarray, offsets: np.ndarray, parents: np.ndarray, libm: bool,
                       local: np.ndarray, world: np.ndarray, position: np.ndarray) -> None:
    n = rows_t.shape[1]
    for t in prange((n + TILE - 1) // TILE):
        _chain_world(rows_t, rotation_columns, axes, translation_columns, offsets, parents, libm, local, world,
                     position, t * TILE, min(n, (t + 1) * TILE))


def chain_world(rows: np.ndarray, rotation_columns: np.ndarray, axes: np.ndarray, translation_columns: np.ndarray,
                offsets: np.ndarray, parents: np.ndarray,
                libm: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward kinematics of a path of joints (each joint's parent earlier in the path) for a
    block of channel rows: local and world quaternions (n, P, 4) and world positions (n, P, 3).
    Per joint: ``rotation_columns`` (P, 3) of its Euler channels (-1: none) in order ``axes``;
    ``translation_columns`` (P, 3) of its X, Y, Z position channels (-1: its ``offsets`` row);
    ``parents`` (P,) its parent's place in the path (-1: a root). The local rotations as
    :func:`euler_quats` (``libm``: libm's sines). A long block runs on all cores; the compiled
    core of :class:`motionstyle.fk.Chain`."""
    n, size = rows.shape[0], parents.shape[0]
    local, world, position = np.empty((n, size, 4)), np.empty((n, size, 4)), np.empty((n, size, 3))
    block = read_only(channels_major(rows))
    run_frames(_chain_world, _chain_world_tiles, n, block, rotation_columns, axes, translation_columns, offsets,
               parents, libm, local, world, position)
    return local, world, position


_NO_UP = np.zeros(3)


def rotvec_encode(angles_deg: np.ndarray, axes: np.ndarray, anchor: np.ndarray,
                  up: np.ndarray | None = None) -> np.ndarray:
    """Rotation vectors (degrees) of each rotation relative to its joint's ``anchor``:
    ``log(anchor⁻¹ · q)``; with ``up``, of the rotation's swing away from the ``up`` axis (its
    tilt). angles (n_frames, n_joints, 3), any memory layout (read in place if column-major,
    else copied so: :func:`channels_major`) → C order
    (statistics sum in memory order: their bits depend on it)."""
    angles = channels_major(angles_deg)
    out = np.empty(angles.T.shape)
    run_frames(_encode, _encode_tiles, out.shape[0], angles, axes, np.ascontiguousarray(anchor, dtype=np.float64),
               _NO_UP if up is None else _unit(up), up is not None, out)
    return out


def rotvec_decode(samples: np.ndarray, axes: np.ndarray, anchor: np.ndarray, near_deg: np.ndarray,
                  up: np.ndarray | None = None) -> np.ndarray:
    """Euler angles (degrees) of ``anchor · exp(v)`` — with ``up``, of ``heading(near) · anchor ·
    exp(v)`` — each the equivalent triple nearest ``near_deg`` (see
    :func:`motionstyle.rotations.quat_to_euler_near`). All of shape (n_frames, n_joints, 3),
    any memory layout (``near_deg`` read in place if column-major, else copied so:
    :func:`channels_major`); the result has the samples' layout."""
    v = np.asarray(samples, dtype=np.float64)
    near = channels_major(near_deg)
    out = np.empty_like(v)
    run_frames(_decode, _decode_tiles, v.shape[0], v, axes, np.ascontiguousarray(anchor, dtype=np.float64),
               _NO_UP if up is None else _unit(up), up is not None, near, out)
    return out


def rotvec_map(near_deg: np.ndarray, axes: np.ndarray, source_anchor: np.ndarray, reference_anchor: np.ndarray,
               matrix: np.ndarray, offset: np.ndarray, out: np.ndarray, columns: np.ndarray) -> None:
    """Encode, map and decode in one pass: for each joint j, write into ``out[:, columns[j]]``
    the Euler angles, nearest ``near_deg``'s, of ``reference_anchor · exp(matrix[j] · v +
    offset[j])`` with ``v = log(source_anchor⁻¹ · q)`` the sample of ``near_deg``'s rotation
    (what :func:`rotvec_encode`, :func:`affine` and :func:`rotvec_decode` do in three).
    ``near_deg`` has shape (n_frames, 3·n_joints), ``out`` (n_frames, n_channels); column-major
    arrays (each channel contiguous) are read and written fastest."""
    run_frames(_map, _map_tiles, near_deg.shape[0], channels_major(near_deg), axes, source_anchor, reference_anchor,
               matrix, offset, out.T, columns)


def affine(samples: np.ndarray, matrix: np.ndarray, offset: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[f, j] = matrix[j] @ samples[f, j] + offset[j]`` (see :func:`_affine`); samples and
    ``out`` of shape (n_frames, n_joints, 3), any memory layout; matrix (n_joints, 3, 3) and
    offset (n_joints, 3) C-contiguous. Returns ``out``."""
    run_frames(_affine_rows, _affine_tiles, samples.shape[0], samples, matrix, offset, out)
    return out


def euler_quats(angles_deg: np.ndarray, axes: np.ndarray, libm: bool = False) -> np.ndarray:
    """Quaternions (n_frames, n_joints, 4) of Euler angles (n_frames, n_joints, 3), any memory
    layout (read in place if column-major, else copied so: :func:`channels_major`): with the
    polynomial sines (vectorised, as every kernel here), or with ``libm`` libm's
    (:func:`motionstyle.rotations.euler_to_quat`'s bits); the two agree to an ulp or two."""
    angles = channels_major(angles_deg)
    out = np.empty(angles.T.shape[:2] + (4,))
    run_frames(_quats, _quats_tiles, out.shape[0], angles, axes, libm, out)
    return out


def _unit(up: np.ndarray) -> np.ndarray:
    axis = np.asarray(up, dtype=np.float64)
    return axis / np.linalg.norm(axis)


@scalar
def _turned(qx: float, qy: float, qz: float, qw: float, v0: float, v1: float,
            v2: float) -> tuple[float, float, float]:
    """The vector (v0, v1, v2) turned by the unit quaternion q."""
    t0 = 2.0 * (qy * v2 - qz * v1)
    t1 = 2.0 * (qz * v0 - qx * v2)
    t2 = 2.0 * (qx * v1 - qy * v0)
    return (v0 + qw * t0 + (qy * t2 - qz * t1), v1 + qw * t1 + (qz * t0 - qx * t2),
            v2 + qw * t2 + (qx * t1 - qy * t0))


@njit(cache=True, inline="always")
def _turn(q: np.ndarray, v0: float, v1: float, v2: float, out: np.ndarray) -> None:
    """out += q · v (the vector (v0, v1, v2) turned by unit quaternion q)."""
    o0, o1, o2 = _turned(q[0], q[1], q[2], q[3], v0, v1, v2)
    out[0] += o0
    out[1] += o1
    out[2] += o2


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


# ---------------------------------------------------------------------------- filters
@njit(cache=True)
def _sos_filter(sos: np.ndarray, x: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Frame after frame, each section over all channels at once (a loop LLVM vectorises: the
    channels are independent), each channel's arithmetic as alone."""
    values = np.empty(x.shape[1])
    for frame in range(x.shape[0]):
        for channel in range(x.shape[1]):
            values[channel] = x[frame, channel]
        for section in range(sos.shape[0]):
            b0, b1, b2, a1, a2 = sos[section, 0], sos[section, 1], sos[section, 2], sos[section, 4], sos[section, 5]
            s0, s1 = state[section, 0], state[section, 1]
            for channel in range(x.shape[1]):
                value = values[channel]
                y = b0 * value + s0[channel]
                s0[channel] = b1 * value - a1 * y + s1[channel]
                s1[channel] = b2 * value - a2 * y
                values[channel] = y
        for channel in range(x.shape[1]):
            out[frame, channel] = values[channel]


def sos_filter(sos: np.ndarray, samples: np.ndarray, state: np.ndarray) -> np.ndarray:
    """``samples`` (n_frames, n_channels) through the second-order sections ``sos`` (SciPy's
    layout, a0 = 1; transposed direct form II, as :func:`scipy.signal.sosfilt`), carrying
    ``state`` (n_sections, 2, n_channels, updated in place). Each value's arithmetic is the same
    for any number of frames, so a clip filtered frame by frame gives the bits of the whole
    clip filtered at once; a single live frame costs a few microseconds, not SciPy's 40."""
    x = np.asarray(samples, dtype=np.float64)
    out = np.empty(x.shape)
    _sos_filter(sos, x, state, out)
    return out


# ---------------------------------------------------------------------------- headings
@njit(cache=True)
def _headings(angles: np.ndarray, i: int, j: int, k: int, up: np.ndarray, out: np.ndarray) -> None:
    for f in range(angles.shape[0]):
        x, y, z, w = _quat_of_euler(angles[f, 0], angles[f, 1], angles[f, 2], i, j, k)
        out[f] = 2.0 * _atan2(x * up[0] + y * up[1] + z * up[2], w) * _DEG


def headings(angles_deg: np.ndarray, axes: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The heading (degrees, ±180°: the twist about the unit ``up`` axis) of one joint's Euler
    angles (n_frames, 3) in the order of ``axes`` (3,)."""
    angles = np.ascontiguousarray(angles_deg, dtype=np.float64)
    out = np.empty(angles.shape[0])
    _headings(angles, axes[0], axes[1], axes[2], _unit(up), out)
    return out


@njit(cache=True)
def _turn_by(angles: np.ndarray, axes: np.ndarray, turn: np.ndarray, out: np.ndarray) -> None:
    for f in range(angles.shape[0]):
        tx, ty, tz, tw = _exp_of(turn[f, 0], turn[f, 1], turn[f, 2])
        for j in range(angles.shape[1]):
            i0, i1, i2 = axes[j, 0], axes[j, 1], axes[j, 2]
            a, b, c = angles[f, j, 0], angles[f, j, 1], angles[f, j, 2]
            x, y, z, w = _quat_of_euler(a, b, c, i0, i1, i2)
            x, y, z, w = _product(tx, ty, tz, tw, x, y, z, w)
            out[f, j, 0], out[f, j, 1], out[f, j, 2] = _euler_near_of(x, y, z, w, i0, i1, i2, a, b, c)


def turn_by(angles_deg: np.ndarray, axes: np.ndarray, turn_deg: np.ndarray) -> np.ndarray:
    """Joints' Euler angles (n_frames, n_joints, 3), in the orders of ``axes`` (n_joints, 3),
    turned by the rotation vectors ``turn_deg`` (n_frames, 3; degrees) in their parent's frame
    (applied last: exp(v) · q), each written nearest the angles given."""
    angles = np.ascontiguousarray(angles_deg, dtype=np.float64)
    out = np.empty(angles.shape)
    _turn_by(angles, axes, np.ascontiguousarray(turn_deg, dtype=np.float64), out)
    return out


def turn_about(angles_deg: np.ndarray, axes: np.ndarray, up: np.ndarray, turn_deg: np.ndarray) -> np.ndarray:
    """One joint's Euler angles (n_frames, 3) turned by ``turn_deg`` (n_frames,) about the unit
    ``up`` axis of its parent's frame (applied last), each written nearest the angles given
    (:func:`turn_by` about one axis)."""
    turn = np.multiply.outer(np.asarray(turn_deg, dtype=np.float64), _unit(up))
    return turn_by(np.asarray(angles_deg)[:, None], axes[None], turn)[:, 0]


@njit(cache=True)
def _change(start: np.ndarray, end: np.ndarray, i: int, j: int, k: int, out: np.ndarray) -> None:
    for f in range(start.shape[0]):
        sx, sy, sz, sw = _quat_of_euler(start[f, 0], start[f, 1], start[f, 2], i, j, k)
        ex, ey, ez, ew = _quat_of_euler(end[f, 0], end[f, 1], end[f, 2], i, j, k)
        x, y, z, w = _product(-sx, -sy, -sz, sw, ex, ey, ez, ew)
        out[f, 0], out[f, 1], out[f, 2] = _log_of(x, y, z, w)


def rotation_change(start_deg: np.ndarray, end_deg: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Rotation vectors (degrees, n_frames × 3) of ``start⁻¹ · end``, one joint's Euler angles
    (n_frames, 3) each in the order of ``axes`` (3,): what turns ``start`` into ``end``, in
    ``start``'s frame."""
    start = np.ascontiguousarray(start_deg, dtype=np.float64)
    out = np.empty(start.shape)
    _change(start, np.ascontiguousarray(end_deg, dtype=np.float64), axes[0], axes[1], axes[2], out)
    return out
