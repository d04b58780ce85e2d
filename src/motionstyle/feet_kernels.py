"""The foot clean-up's per-frame work, compiled (Numba): kinematics, contacts, two-bone IK.

:mod:`motionstyle.feet` describes the method; this module runs it frame after frame on a
block of rows (one frame included) with the state carried in arrays, so a live frame costs
microseconds and gives the same bits as a whole clip. Quaternions are (x, y, z, w), angles in
degrees, conventions as in :mod:`motionstyle.kernels`, whose inline helpers it reuses.

Examples
--------
A bent leg reaches a target below the hip, its bones keeping their lengths:

>>> import numpy as np
>>> from motionstyle.rotations import quat_apply, quat_multiply
>>> hip, knee, ankle = np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.5, 0.1]]), np.array([[0.0, 0.0, 0.0]])
>>> target = np.array([[0.0, 0.2, 0.3]])
>>> turn_hip, turn_knee = two_bone(hip, knee, ankle, target)
>>> new_knee = hip + quat_apply(turn_hip, knee - hip)
>>> reached = new_knee + quat_apply(quat_multiply(turn_knee, turn_hip), ankle - knee)
>>> bool(np.allclose(reached, target)), bool(np.isclose(np.linalg.norm(new_knee - hip), np.linalg.norm(knee - hip)))
(True, True)
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from .kernels import (
    _chain_world,
    _chain_world_tiles,
    _copy,
    _exp,
    _log,
    _multiply,
    _quat_euler_near,
    _turn,
    _twist,
    channels_major,
    read_only,
    run_frames,
)


# The 3-vector and quaternion helpers below (and kernels' _multiply, _copy, _turn) are inlined
# by Numba: the clean-up calls them hundreds of times a frame, and as calls they made its pass
# 2.5x slower (438 against 170 ms per 50,000 frames of a real walk), for 2 s more compiling once.
@njit(cache=True, inline="always")
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _norm(a: np.ndarray) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, inline="always")
def _difference(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a − b (3-vectors, no temporary array)."""
    out[0], out[1], out[2] = a[0] - b[0], a[1] - b[1], a[2] - b[2]


@njit(cache=True, inline="always")
def _step(a: np.ndarray, scale: float, v: np.ndarray, out: np.ndarray) -> None:
    """out = a + scale · v (3-vectors, no temporary array)."""
    out[0], out[1], out[2] = a[0] + scale * v[0], a[1] + scale * v[1], a[2] + scale * v[2]


@njit(cache=True, inline="always")
def _level(v: np.ndarray, up: np.ndarray) -> None:
    """Remove ``v``'s component along the unit axis ``up``, in place."""
    along = _dot(v, up)
    v[0], v[1], v[2] = v[0] - along * up[0], v[1] - along * up[1], v[2] - along * up[2]


@njit(cache=True, inline="always")
def _conjugate(q: np.ndarray, out: np.ndarray) -> None:
    out[0], out[1], out[2], out[3] = -q[0], -q[1], -q[2], q[3]


@njit(cache=True)
def _between(ax: float, ay: float, az: float, bx: float, by: float, bz: float, out: np.ndarray) -> None:
    """The shortest-arc rotation turning direction a onto b (a half turn if opposite)."""
    na, nb = math.sqrt(ax * ax + ay * ay + az * az), math.sqrt(bx * bx + by * by + bz * bz)
    if na < 1e-300 or nb < 1e-300:
        out[0], out[1], out[2], out[3] = 0.0, 0.0, 0.0, 1.0
        return
    x, y, z = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    w = na * nb + (ax * bx + ay * by + az * bz)
    if w < 1e-9 * na * nb:  # opposite: about any axis across a
        if abs(ax) < 0.9 * na:  # a × (1, 0, 0)
            x, y, z = 0.0, az, -ay
        else:  # a × (0, 1, 0)
            x, y, z = -az, 0.0, ax
        w = 0.0
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    out[0], out[1], out[2], out[3] = x / norm, y / norm, z / norm, w / norm


@njit(cache=True)
def _two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray, pole: np.ndarray,
              turn_hip: np.ndarray, turn_knee: np.ndarray, work: np.ndarray) -> None:
    """World rotations bringing the ankle onto ``target``: ``turn_hip`` about the hip, then
    ``turn_knee`` about the moved knee (scalar arithmetic into ``work``, (8, 4) scratch: no arrays
    are made, a live frame stays in microseconds).

    The knee stays a hinge: the leg is turned about its hip–ankle line onto the bending plane
    (a knee bent by less than 10° only in part: its own plane is mostly noise), re-bent in
    that plane, then swung onto the target by the shortest arc. The plane is the knee's own
    (thigh × shin), a knee bent backwards mirrored to the front, and tilted towards
    ``pole`` (the way the knee bends, a world direction; zero: none) as far as the reach
    changes and the knee is straight: a straight or overstretched knee the IK bends goes
    forwards, never backwards, and a target at the ankle leaves a knee bent in its pole's plane
    as it is."""
    tx, ty, tz = knee[0] - hip[0], knee[1] - hip[1], knee[2] - hip[2]  # thigh
    sx, sy, sz = ankle[0] - knee[0], ankle[1] - knee[1], ankle[2] - knee[2]  # shin
    ax, ay, az = ankle[0] - hip[0], ankle[1] - hip[1], ankle[2] - hip[2]  # hip to ankle
    rx, ry, rz = target[0] - hip[0], target[1] - hip[1], target[2] - hip[2]  # reach
    thigh, shin = math.sqrt(tx * tx + ty * ty + tz * tz), math.sqrt(sx * sx + sy * sy + sz * sz)
    turn_hip[0], turn_hip[1], turn_hip[2], turn_hip[3] = 0.0, 0.0, 0.0, 1.0
    _copy(turn_hip, turn_knee)
    if thigh * shin <= 0.0:  # a bone of no length cannot bend
        return
    span = math.sqrt(ax * ax + ay * ay + az * az)
    if span <= 1e-12 * (thigh + shin):  # folded onto the hip: the thigh's line
        ax, ay, az, span = tx, ty, tz, thigh
    ux, uy, uz = ax / span, ay / span, az / span
    distance = math.sqrt(rx * rx + ry * ry + rz * rz)
    d = min(max(distance, abs(thigh - shin) + 1e-9 * (thigh + shin)), (thigh + shin) * (1.0 - 1e-12))
    # the knee's own plane (unit bones), the pole's (pole × hip-ankle line) and the plane bent in
    scale = 1.0 / (thigh * shin)
    ox, oy, oz = (ty * sz - tz * sy) * scale, (tz * sx - tx * sz) * scale, (tx * sy - ty * sx) * scale
    mx, my, mz = pole[1] * uz - pole[2] * uy, pole[2] * ux - pole[0] * uz, pole[0] * uy - pole[1] * ux
    size = math.sqrt(mx * mx + my * my + mz * mz)
    nx, ny, nz = ox, oy, oz
    if size > 1e-12:
        behind = min((ox * mx + oy * my + oz * mz) / size, 0.0) / size  # mirrored to the pole's side
        weight = _POLE_WEIGHT * min(1.0, abs(d - span) / (_POLE_REACH * (thigh + shin)))
        nx, ny, nz = ox + (weight - 2.0 * behind) * mx, oy + (weight - 2.0 * behind) * my, \
            oz + (weight - 2.0 * behind) * mz
    size = math.sqrt(nx * nx + ny * ny + nz * nz)
    if size <= 1e-9:  # straight, no pole: any plane through the leg
        nx, ny, nz = (0.0, uz, -uy) if abs(ux) < 0.9 else (-uz, 0.0, ux)
        size = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / size, ny / size, nz / size
    onto, bend, bent, fold, swing, inverse, turned, moved = (work[0], work[1], work[2], work[3], work[4], work[5],
                                                             work[6], work[7])
    # turn the leg about its hip-ankle line from its own plane onto that one (the nearer way)
    onto[0], onto[1], onto[2], onto[3] = 0.0, 0.0, 0.0, 1.0
    bent_by = math.sqrt(ox * ox + oy * oy + oz * oz)  # sin of the knee's bend
    if bent_by > 1e-9:  # a knee near straight has no plane of its own to keep: no turn
        side = 1.0 if ox * nx + oy * ny + oz * nz >= 0.0 else -1.0
        _between(side * ox, side * oy, side * oz, nx, ny, nz, onto)
        share = min(1.0, bent_by / _HINGE_BEND)
        if share < 1.0:  # the turn's angle scaled by the share, about the same axis
            half = math.acos(min(onto[3], 1.0)) * share
            scale = math.sin(half) / max(math.sqrt(1.0 - min(onto[3], 1.0) ** 2), 1e-300)
            onto[0], onto[1], onto[2], onto[3] = onto[0] * scale, onto[1] * scale, onto[2] * scale, math.cos(half)
    fx, fy, fz = uy * nz - uz * ny, uz * nx - ux * nz, ux * ny - uy * nx  # the knee's front, in the plane
    cos_a = min(max((thigh * thigh + d * d - shin * shin) / (2.0 * thigh * d), -1.0), 1.0)
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    # the new knee and ankle before the swing: ankle on the hip-ankle line at the reach's distance
    kx = hip[0] + thigh * (cos_a * ux + sin_a * fx)
    ky = hip[1] + thigh * (cos_a * uy + sin_a * fy)
    kz = hip[2] + thigh * (cos_a * uz + sin_a * fz)
    turned[:] = 0.0
    _turn(onto, tx, ty, tz, turned)
    _between(turned[0], turned[1], turned[2], kx - hip[0], ky - hip[1], kz - hip[2], bend)
    _multiply(bend, onto, bent)
    moved[:] = 0.0  # the shin after the thigh turned and bent
    _turn(bent, sx, sy, sz, moved)
    _between(moved[0], moved[1], moved[2], hip[0] + d * ux - kx, hip[1] + d * uy - ky, hip[2] + d * uz - kz, fold)
    _between(ux, uy, uz, rx, ry, rz, swing)
    _multiply(swing, bent, turn_hip)
    _conjugate(swing, inverse)  # the fold seen after the swing: swing · fold · swing⁻¹
    _multiply(swing, fold, bent)
    _multiply(bent, inverse, turn_knee)


_POLE_WEIGHT = 0.5
"""How much the pole tilts the bending plane, against sin(knee bend): it decides the plane of a
knee within about 30° of straight."""
_HINGE_BEND = 0.17
"""sin(10°): a knee bent less turns its leg onto the bending plane only in part (its own plane
is mostly noise there; turning by it would spin the thigh)."""
_POLE_REACH = 0.05
"""The change of reach (share of the leg's length) over which the pole comes in fully: a target
at the ankle keeps the knee's own plane, so the IK starts and ends without a jump."""


@njit(cache=True)
def _reach(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray, pole: np.ndarray, zone: float,
           length: float, turn_hip: np.ndarray, turn_knee: np.ndarray, work: np.ndarray) -> None:
    """:func:`_two_bone` towards ``target`` with a soft reach: the leg approaches the last
    ``zone`` of its ``length`` exponentially, so its knee does not snap straight (knee bend p99
    |Δ²| on the walks 16.2 -> 13.7 deg/frame²). ``work`` (9, 4) is scratch."""
    goal = work[8, :3]
    goal[0], goal[1], goal[2] = target[0] - hip[0], target[1] - hip[1], target[2] - hip[2]
    distance, start = math.sqrt(goal[0] ** 2 + goal[1] ** 2 + goal[2] ** 2), length - zone
    scale = 1.0
    if zone > 0.0 and distance > start:
        scale = (start + zone * (1.0 - math.exp((start - distance) / zone))) / distance
    goal[0], goal[1], goal[2] = hip[0] + scale * goal[0], hip[1] + scale * goal[1], hip[2] + scale * goal[2]
    _two_bone(hip, knee, ankle, goal, pole, turn_hip, turn_knee, work)


@njit(cache=True)
def _two_bone_all(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray, pole: np.ndarray,
                  turn_hip: np.ndarray, turn_knee: np.ndarray) -> None:
    work = np.empty((8, 4))
    for f in range(hip.shape[0]):
        _two_bone(hip[f], knee[f], ankle[f], target[f], pole[f], turn_hip[f], turn_knee[f], work)


def two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
             pole: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_two_bone` over rows of positions (n, 3): (turn_hip, turn_knee), each (n, 4)."""
    pole = np.zeros(3) if pole is None else pole
    arrays = [np.ascontiguousarray(np.atleast_2d(a), dtype=np.float64) for a in (hip, knee, ankle, target, pole)]
    n = max(a.shape[0] for a in arrays)
    hip, knee, ankle, target, pole = (np.ascontiguousarray(np.broadcast_to(a, (n, 3))) for a in arrays)
    turn_hip, turn_knee = np.empty((n, 4)), np.empty((n, 4))
    _two_bone_all(hip, knee, ankle, target, pole, turn_hip, turn_knee)
    return turn_hip, turn_knee


@njit(cache=True)
def _slerp(a: np.ndarray, b: np.ndarray, t: float, out: np.ndarray, work: np.ndarray) -> None:
    """out = a · exp(t · log(a⁻¹ · b)); ``work`` (3, 4) is scratch."""
    _conjugate(a, work[0])
    _multiply(work[0], b, work[1])
    _log(work[1], work[2])
    work[2, 0], work[2, 1], work[2, 2] = work[2, 0] * t, work[2, 1] * t, work[2, 2] * t
    _exp(work[2], work[0])
    _multiply(a, work[0], out)


@njit(cache=True)
def _write_joint(q: np.ndarray, columns: np.ndarray, axes: np.ndarray, row: np.ndarray, work: np.ndarray) -> None:
    """Write rotation ``q`` into ``row``'s Euler channels, the triple nearest the ones there;
    ``work`` (2, 3) is scratch."""
    for a in range(3):
        work[0, a] = row[columns[a]]
    _quat_euler_near(q, axes[0], axes[1], axes[2], work[0], work[1])
    for a in range(3):
        row[columns[a]] = work[1, a]


class CleanupPlan(NamedTuple):
    """What the compiled clean-up reads of a skeleton and a fitted :class:`~motionstyle.feet.FootCleanup`
    (every index a kinematics slot or a channel column; -1: none)."""

    rotation_columns: np.ndarray
    """(P, 3) each path joint's Euler channels, in order ``axes`` (P, 3)."""
    axes: np.ndarray
    translation_columns: np.ndarray
    """(P, 3) each path joint's X, Y, Z position channels (-1: its ``offsets`` row)."""
    offsets: np.ndarray
    parents: np.ndarray
    """(P,) each path joint's parent's slot (-1: a root)."""
    legs: np.ndarray
    """(L, 6) slots of thigh, shin, foot and of their parents."""
    leg_columns: np.ndarray
    """(L, 3, 3) Euler channels of thigh, shin and foot, in orders ``leg_axes``."""
    leg_axes: np.ndarray
    toes: np.ndarray
    """(L, T) slots of the toes with rotations (-1: padding), channels ``toe_columns`` (L, T, 3)."""
    toe_columns: np.ndarray
    toe_axes: np.ndarray
    points: np.ndarray
    """(L, K) slots of each leg's foot points; ``is_tip`` (L, K) marks an End Site at ``tips`` (L, K, 3)."""
    tips: np.ndarray
    is_tip: np.ndarray
    ground: np.ndarray
    """(L, K) each foot point's ground level along ``up`` (3,)."""
    up: np.ndarray
    poles: np.ndarray
    """(L, 3) the way each knee bends, in its thigh's frame."""
    pelvis_columns: np.ndarray
    """(3,) the pelvis' position channels, in the frame of its parent's slot ``pelvis_parent``."""
    pelvis_parent: int
    moved_by_pelvis: np.ndarray
    """(P,) the slots the pelvis' translation moves (itself and everything below it)."""


class CleanupSettings(NamedTuple):
    """The clean-up's settings in file units and frames (see :class:`~motionstyle.feet.FootCleanup`)."""

    height: float
    speed: float
    frame_time: float
    rise: float
    """Per frame: how fast a pin blends in, out (``fall``) and a foot settles onto it (``settle``)."""
    fall: float
    settle: float
    max_drop: float
    release: float
    """How far the lowered pelvis comes back per frame."""
    styled_target: bool
    floor: bool
    soft_floor: float
    """Height over which a free foot nearing the floor is eased up (:func:`_smooth_ramp` of its
    depth): it never goes under and its lift has no kink (a knee does not pop)."""
    detect_only: bool
    soft_reach: float
    confirm: int
    """Frames a foot must touch before a contact starts."""
    follow_root: bool
    """Plant the feet by moving the root (``feet="root"``) rather than by IK on the legs."""
    overlap: float
    """Per frame: how fast a newer contact takes over the root from the older one."""
    coast: float
    """Per frame: the share of the root's extra velocity kept when no foot is planted."""
    tolerance: float
    """Distance from a planted foot's anchor beyond which IK takes the residual (root mode)."""


class CleanupState(NamedTuple):
    """What the clean-up carries from frame to frame, block to block (arrays, changed in place)."""

    on: np.ndarray
    """(L,) bool: each leg's contact."""
    touches: np.ndarray
    """(L,) frames the foot has touched while not in contact."""
    level: np.ndarray
    """(L,) the pin's blend, 0–1."""
    fresh: np.ndarray
    """(L,) bool: no frame seen yet (a foot on the ground at the first frame is pinned at once)."""
    down: np.ndarray
    """(L,) how far the foot has settled onto its pin's height."""
    last_points: np.ndarray
    """(L, K, 3) the input's foot points at the previous frame."""
    shift: np.ndarray
    """(L, 3) the pin's offset from the input's foot, and its turn ``heading`` (L, 4)."""
    heading: np.ndarray
    previous_shift: np.ndarray
    previous_turn: np.ndarray
    seen: np.ndarray
    """(1,) bool: a frame before this one exists."""
    drop: np.ndarray
    """(1,) how far the pelvis is lowered."""
    age: np.ndarray
    """(L,) frames since the leg's contact began (root mode)."""
    pivot: np.ndarray
    """(L,) the foot point that stays where it is, and where: ``anchor`` (L, 3) (root mode)."""
    anchor: np.ndarray
    last_styled: np.ndarray
    """(L, K, 3) the styled foot points at the previous frame, the root moved (root mode)."""
    estimate: np.ndarray
    """(L, 3) each planted leg's root offset that keeps its pivot on its anchor; kept at lift-off."""
    holding: np.ndarray
    """(L,) bool: a lifted leg whose estimate still takes part while the newer contact takes over."""
    root_shift: np.ndarray
    """(3,) the root's world offset from the styled clip's, and its change per frame ``root_step``."""
    root_step: np.ndarray
    residual: np.ndarray
    """(L, 3) the planted foot's offset from its anchor after the root moved (IK's target shift)."""
    ik_level: np.ndarray
    """(L,) how much of the residual the IK takes (root mode)."""


def new_state(n_legs: int, n_points: int) -> CleanupState:
    """The state before a clip's first frame."""
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (n_legs, 1))
    return CleanupState(np.zeros(n_legs, np.bool_), np.zeros(n_legs, np.int64), np.zeros(n_legs),
                        np.ones(n_legs, np.bool_), np.zeros(n_legs), np.zeros((n_legs, n_points, 3)),
                        np.zeros((n_legs, 3)), identity.copy(), np.zeros((n_legs, 3)), identity.copy(),
                        np.zeros(1, np.bool_), np.zeros(1), np.zeros(n_legs, np.int64), np.zeros(n_legs, np.int64),
                        np.zeros((n_legs, 3)), np.zeros((n_legs, n_points, 3)), np.zeros((n_legs, 3)),
                        np.zeros(n_legs, np.bool_), np.zeros(3),
                        np.zeros(3), np.zeros((n_legs, 3)), np.zeros(n_legs))


@njit(cache=True)
def _point(position: np.ndarray, world: np.ndarray, plan: CleanupPlan, leg: int, k: int, out: np.ndarray) -> None:
    """World position of foot point ``k`` of ``leg`` from one frame's kinematics."""
    s = plan.points[leg, k]
    _copy(position[s], out)
    if plan.is_tip[leg, k]:
        _turn(world[s], plan.tips[leg, k, 0], plan.tips[leg, k, 1], plan.tips[leg, k, 2], out)


@njit(cache=True)
def _detect(f: int, plan: CleanupPlan, settings: CleanupSettings, state: CleanupState, kinematics: np.ndarray,
            positions: np.ndarray, contacts: np.ndarray, weight: np.ndarray, settled: np.ndarray,
            onset: np.ndarray, scratch: np.ndarray) -> None:
    """Frame ``f``'s contacts of the input (a foot point near its ground level and slow; twice
    both to stay), each leg's pin blend ``weight`` and settling ``settled``, and whether its
    contact begins (``onset``); ``scratch`` (2, 3)."""
    up, frame_time = plan.up, settings.frame_time
    in_world, in_pos = kinematics[1, f], positions[0, f]
    point, delta = scratch[0], scratch[1]
    for leg in range(plan.legs.shape[0]):
        enter, stay = False, False
        for k in range(plan.points.shape[1]):
            _point(in_pos, in_world, plan, leg, k, point)
            above = _dot(point, up) - plan.ground[leg, k]
            moved = 0.0
            if state.seen[0]:
                _difference(point, state.last_points[leg, k], delta)
                _level(delta, up)
                moved = _norm(delta) / frame_time
            _copy(point, state.last_points[leg, k])
            enter = enter or (above < settings.height and moved < settings.speed)
            stay = stay or (above < 2.0 * settings.height and moved < 2.0 * settings.speed)
        on, count, level, fresh = state.on[leg], state.touches[leg], state.level[leg], state.fresh[leg]
        started = False
        if on:
            if not stay:
                on, count = False, 0
        else:
            count = count + 1 if enter else 0
            if count >= settings.confirm or (fresh and enter):
                on, started = True, True
                if fresh:
                    level = 1.0
        level = min(1.0, level + settings.rise) if on else max(0.0, level - settings.fall)
        down = state.down[leg]
        down = (1.0 if started and fresh else min(1.0, down + settings.settle)) if on else \
            max(0.0, down - settings.fall)
        state.on[leg], state.touches[leg], state.level[leg], state.fresh[leg], state.down[leg] = \
            on, count, level, False, down
        contacts[f, leg] = on
        weight[leg] = level * level * (3.0 - 2.0 * level)  # smoothstep: no kink where a blend starts
        settled[leg] = min(weight[leg], down * down * (3.0 - 2.0 * down))
        onset[leg] = started


@njit(cache=True)
def _input_targets(f: int, plan: CleanupPlan, settings: CleanupSettings, state: CleanupState,
                   kinematics: np.ndarray, positions: np.ndarray, weight: np.ndarray, settled: np.ndarray,
                   onset: np.ndarray, targets: np.ndarray, facings: np.ndarray, scratch: np.ndarray) -> None:
    """IK mode: each leg's pin target, the input's foot shifted to where the styled foot was the
    frame before touch-down, and the foot's world rotation (the input's, turned by the styled
    heading); ``scratch`` (1, 3) and (3, 4) as ``quats``."""
    up = plan.up
    in_world, in_pos = kinematics[1, f], positions[0, f]
    out_world, out_pos = kinematics[3, f], positions[1, f]
    delta = scratch[0]
    q, r, inverse = np.empty(4), np.empty(4), np.empty(4)
    for leg in range(plan.legs.shape[0]):
        foot = plan.legs[leg, 2]
        if settings.styled_target:
            _difference(out_pos[foot], in_pos[foot], delta)
            _level(delta, up)
            _conjugate(in_world[foot], inverse)
            _multiply(out_world[foot], inverse, r)
            _twist(r, up, q)
        else:
            delta[:] = 0.0
            q[0], q[1], q[2], q[3] = 0.0, 0.0, 0.0, 1.0
        if not state.seen[0]:  # a clip's first frame has no earlier frame: its own
            _copy(delta, state.previous_shift[leg])
            _copy(q, state.previous_turn[leg])
        if onset[leg]:
            _copy(state.previous_shift[leg], state.shift[leg])
            _copy(state.previous_turn[leg], state.heading[leg])
        _copy(delta, state.previous_shift[leg])
        _copy(q, state.previous_turn[leg])
        _step(in_pos[foot], 1.0, state.shift[leg], targets[leg])
        # a foot still above its pin's height at touch-down settles onto it over ``settle`` (its
        # horizontal pin holds at once: no sliding), so the leg is not yanked straight
        above = _dot(out_pos[foot], up) - _dot(targets[leg], up)
        if above > 0.0 and weight[leg] > 0.0:
            _step(targets[leg], above * (1.0 - settled[leg] / weight[leg]), up, targets[leg])
        _multiply(state.heading[leg], in_world[foot], facings[leg])


@njit(cache=True)
def _follow_root(f: int, plan: CleanupPlan, settings: CleanupSettings, state: CleanupState,
                 kinematics: np.ndarray, positions: np.ndarray, contacts: np.ndarray, row_out: np.ndarray,
                 weight: np.ndarray, targets: np.ndarray, facings: np.ndarray, scratch: np.ndarray) -> None:
    """Root mode: move the styled root so that each planted foot's lowest point stays where it
    landed (horizontally) and as high above its ground level as the input's foot stands
    (vertically), the styled legs kept as they are.

    A planted leg's estimate is the root offset that keeps its pivot (its lowest foot point,
    re-anchored where it is when another point becomes the lowest) on its anchor; with both feet
    planted the newer contact takes over from the older one over ``overlap`` (the older's last
    estimate kept should it lift off first), so the root never jumps; with none planted the
    root keeps a decaying share of its last extra velocity (vertically it returns to the
    styled height). The pelvis channels and the styled kinematics below it are moved; what a
    double support leaves (the two styled feet do not span the two anchors) is each leg's
    ``residual``, which the IK takes where it exceeds ``tolerance``: ``weight`` and
    ``targets`` (the ankle moved by the residual) are set for :func:`_pin_legs`, ``facings``
    the foot's own world rotation. ``scratch`` (2, 3)."""
    up, n_legs, n_points = plan.up, plan.legs.shape[0], plan.points.shape[1]
    in_world, in_pos, out_world, out_pos = kinematics[1, f], positions[0, f], kinematics[3, f], positions[1, f]
    point, delta = scratch[0], scratch[1]
    floors = np.zeros(n_legs)
    total, vertical = 0.0, 0.0
    horizontal = np.zeros(3)
    newest = -1
    for leg in range(n_legs):
        if contacts[f, leg] and (newest < 0 or state.age[leg] < state.age[newest]):
            newest = leg
    for leg in range(n_legs):  # feet planted together (a clip that starts standing) count alike
        if newest >= 0 and leg != newest and contacts[f, leg] and state.age[leg] == state.age[newest]:
            newest = -1
    for leg in range(n_legs):
        planted = contacts[f, leg]
        if planted:
            lowest, pivot = 1e300, np.int64(0)
            for k in range(n_points):
                _point(out_pos, out_world, plan, leg, k, point)
                height = _dot(point, up) - plan.ground[leg, k]
                if height < lowest:
                    lowest, pivot = height, k
            floor_in = 1e300  # how high the input's own foot stands (heel and toe roll off the ground)
            for k in range(n_points):
                _point(in_pos, in_world, plan, leg, k, point)
                floor_in = min(floor_in, _dot(point, up) - plan.ground[leg, k])
            floor_in = max(floor_in, 0.0)
            floors[leg] = floor_in
            _point(out_pos, out_world, plan, leg, pivot, point)
            if state.age[leg] == 0 or pivot != state.pivot[leg]:  # lands, or rolls onto another point:
                # it stays where it was the frame before (its last step is not a slide): the root takes it back
                if state.seen[0]:  # where it was, with the IK's correction of the frame before
                    pinned = state.ik_level[leg] if state.age[leg] > 0 else 0.0
                    _step(state.last_styled[leg, pivot], pinned * pinned * (3.0 - 2.0 * pinned), state.residual[leg],
                          state.anchor[leg])
                else:
                    _step(point, 1.0, state.root_shift, state.anchor[leg])
                state.pivot[leg] = pivot
            _difference(state.anchor[leg], point, delta)
            _level(delta, up)
            state.estimate[leg, 0], state.estimate[leg, 1], state.estimate[leg, 2] = delta[0], delta[1], delta[2]
            _step(state.estimate[leg], floor_in - lowest, up, state.estimate[leg])  # as high as the input's
            state.age[leg] += 1
            state.holding[leg] = False
        elif state.age[leg] > 0:  # lifted off: its estimate is held while a newer contact takes over
            state.age[leg] = 0
            state.holding[leg] = newest >= 0 and state.age[newest] * settings.overlap < 1.0
        if state.holding[leg] and (newest < 0 or state.age[newest] * settings.overlap >= 1.0):
            state.holding[leg] = False
    for leg in range(n_legs):
        if not (contacts[f, leg] or state.holding[leg]):
            continue
        w = 1.0
        if leg == newest:  # the newer contact takes over from every older one
            older = False
            for other in range(n_legs):
                older = older or (other != leg and (contacts[f, other] or state.holding[other]))
            if older:
                level = min(1.0, state.age[leg] * settings.overlap)
                w = level * level * (3.0 - 2.0 * level)
        elif newest >= 0:
            level = min(1.0, state.age[newest] * settings.overlap)
            w = 1.0 - level * level * (3.0 - 2.0 * level)
        total += w
        along = _dot(state.estimate[leg], up)
        for a in range(3):
            horizontal[a] += w * (state.estimate[leg, a] - along * up[a])
        vertical += w * along
    if total > 0.0:
        for a in range(3):
            delta[a] = horizontal[a] / total + (vertical / total) * up[a]
    else:  # no foot planted: coast on the last extra velocity, return to the styled height
        along = _dot(state.root_shift, up)
        for a in range(3):
            delta[a] = state.root_shift[a] + settings.coast * state.root_step[a]
        _step(delta, -settings.fall * along - settings.coast * _dot(state.root_step, up), up, delta)
    if state.seen[0]:
        _difference(delta, state.root_shift, state.root_step)
    _copy(delta, state.root_shift)
    for s in range(plan.parents.shape[0]):  # the styled kinematics below the pelvis move with it
        if plan.moved_by_pelvis[s]:
            _step(out_pos[s], 1.0, delta, out_pos[s])
    for leg in range(n_legs):
        for k in range(n_points):
            _point(out_pos, out_world, plan, leg, k, state.last_styled[leg, k])
    if plan.pelvis_columns[0] >= 0:
        _copy(delta, point)
        if plan.pelvis_parent >= 0:
            inverse = np.empty(4)
            _conjugate(out_world[plan.pelvis_parent], inverse)
            point[:] = 0.0
            _turn(inverse, delta[0], delta[1], delta[2], point)
        for a in range(3):
            row_out[plan.pelvis_columns[a]] += point[a]
    for leg in range(n_legs):  # what the root cannot take: the IK, beyond the tolerance
        foot = plan.legs[leg, 2]
        _copy(out_world[foot], facings[leg])
        if contacts[f, leg]:
            pivot = state.pivot[leg]
            _point(out_pos, out_world, plan, leg, pivot, point)
            _difference(state.anchor[leg], point, state.residual[leg])
            _level(state.residual[leg], up)
            _step(state.residual[leg], plan.ground[leg, pivot] + floors[leg] - _dot(point, up), up,
                  state.residual[leg])
            size = _norm(state.residual[leg])
            level = min(1.0, max(0.0, size / settings.tolerance - 1.0)) if settings.tolerance > 0.0 else 1.0
            state.ik_level[leg] = level
        else:  # lifted off: the IK's last correction blends out
            state.ik_level[leg] = max(0.0, state.ik_level[leg] - settings.fall)
        level = state.ik_level[leg]
        weight[leg] = level * level * (3.0 - 2.0 * level)
        _step(out_pos[foot], 1.0, state.residual[leg], targets[leg])


@njit(cache=True)
def _smooth_ramp(x: float, width: float) -> float:
    """``max(x, 0)`` with its corner rounded over ``-width..width`` by a parabola: at least
    ``x`` and 0, exactly 0 below ``-width`` and ``x`` above ``width``, with no kink."""
    if x >= width:
        return x
    if x <= -width:
        return 0.0
    return (x + width) * (x + width) / (4.0 * width)


@njit(cache=True)
def _pin_legs(f: int, plan: CleanupPlan, settings: CleanupSettings, state: CleanupState, kinematics: np.ndarray,
              positions: np.ndarray, contacts: np.ndarray, row_out: np.ndarray, weight: np.ndarray,
              targets: np.ndarray, facings: np.ndarray, scratch: np.ndarray, quats: np.ndarray) -> None:
    """Lower the pelvis where a pinned leg cannot reach (at once; it comes back slowly), lift a
    free foot the map pushed under the floor, and turn each leg with the IK towards its
    target by its ``weight``; ``scratch`` (6, 3), ``quats`` (16, 4)."""
    up, n_legs, n_points = plan.up, plan.legs.shape[0], plan.points.shape[1]
    in_local = kinematics[0, f]
    out_local, out_world, out_pos = kinematics[2, f], kinematics[3, f], positions[1, f]
    point, delta, hip, knee, ankle, goal = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5]
    q, inverse, turn_hip, turn_knee, both, facing, lifted = (quats[0], quats[1], quats[2], quats[3], quats[4],
                                                            quats[5], quats[6])
    free_hip, free_knee, new_world, parent_world = quats[7], quats[8], quats[9], quats[10]
    spin, ik_work = quats[11:14], np.empty((9, 4))
    digits, pole = np.empty((2, 3)), np.empty(3)
    lengths, depth = np.empty(n_legs), np.empty(n_legs)
    need = 0.0
    for leg in range(n_legs):
        thigh_s, shin_s, foot = plan.legs[leg, 0], plan.legs[leg, 1], plan.legs[leg, 2]
        _difference(out_pos[shin_s], out_pos[thigh_s], delta)
        thigh = _norm(delta)
        _difference(out_pos[foot], out_pos[shin_s], delta)
        lengths[leg] = thigh + _norm(delta)
        reach = 0.999 * lengths[leg]
        _difference(targets[leg], out_pos[thigh_s], delta)
        along = _dot(delta, up)
        _step(delta, -along, up, delta)
        lower = -math.sqrt(max(reach * reach - _dot(delta, delta), 0.0)) - along
        need = max(need, weight[leg] * min(max(lower, 0.0), settings.max_drop))
    drop = max(need, state.drop[0] - settings.release, 0.0)
    state.drop[0] = drop
    for leg in range(n_legs):  # a free foot the map pushed under the floor comes out of it
        lowest = 1e300
        for k in range(n_points):
            _point(out_pos, out_world, plan, leg, k, point)
            lowest = min(lowest, _dot(point, up) - drop - plan.ground[leg, k])
        if not settings.floor:
            depth[leg] = 0.0
        elif contacts[f, leg]:  # on its pin, or settling onto it
            depth[leg] = max(-lowest, 0.0)
        else:
            depth[leg] = _smooth_ramp(-lowest, settings.soft_floor)
    soft = settings.soft_reach
    for leg in range(n_legs):
        w = weight[leg]
        if w <= 0.0 and depth[leg] <= 0.0:
            continue
        thigh_s, shin_s, foot = plan.legs[leg, 0], plan.legs[leg, 1], plan.legs[leg, 2]
        _step(out_pos[thigh_s], -drop, up, hip)
        _step(out_pos[shin_s], -drop, up, knee)
        _step(out_pos[foot], -drop, up, ankle)
        pole[:] = 0.0
        _turn(out_world[thigh_s], plan.poles[leg, 0], plan.poles[leg, 1], plan.poles[leg, 2], pole)
        _step(ankle, depth[leg], up, goal)  # the floor fix alone
        if contacts[f, leg]:  # pinned, or blending in: towards the pin's target
            _difference(targets[leg], goal, delta)
            _step(goal, w, delta, goal)
            _reach(hip, knee, ankle, goal, pole, soft * lengths[leg], lengths[leg], turn_hip, turn_knee, ik_work)
        else:  # blending out: the leg's turns without the pin (the floor fix only) and with it,
            # blended as rotations, so a leg the pin held straight bends back smoothly, where
            # blending the target would snap the knee (near straight, a small change of reach
            # is a large one of bend)
            free_hip[0], free_hip[1], free_hip[2], free_hip[3] = 0.0, 0.0, 0.0, 1.0
            _copy(free_hip, free_knee)
            if depth[leg] > 0.0:
                _reach(hip, knee, ankle, goal, pole, soft * lengths[leg], lengths[leg], free_hip, free_knee, ik_work)
            _copy(free_hip, turn_hip)
            _copy(free_knee, turn_knee)
            if w > 0.0:
                _reach(hip, knee, ankle, targets[leg], pole, soft * lengths[leg], lengths[leg], turn_hip,
                       turn_knee, ik_work)
                _slerp(free_hip, turn_hip, w, both, spin)
                _copy(both, turn_hip)
                _slerp(free_knee, turn_knee, w, both, spin)
                _copy(both, turn_knee)
        _multiply(turn_knee, turn_hip, both)
        _slerp(out_world[foot], facings[leg], w, facing, spin)
        # thigh: parent ⁻¹ · turn_hip · world
        _conjugate(out_world[plan.legs[leg, 3]], inverse)
        _multiply(turn_hip, out_world[thigh_s], new_world)
        _multiply(inverse, new_world, q)
        _write_joint(q, plan.leg_columns[leg, 0], plan.leg_axes[leg, 0], row_out, digits)
        # shin: (turn_hip · parent)⁻¹ · both · world
        _multiply(turn_hip, out_world[plan.legs[leg, 4]], parent_world)
        _conjugate(parent_world, inverse)
        _multiply(both, out_world[shin_s], new_world)
        _multiply(inverse, new_world, q)
        _write_joint(q, plan.leg_columns[leg, 1], plan.leg_axes[leg, 1], row_out, digits)
        # foot: (both · parent)⁻¹ · facing
        _multiply(both, out_world[plan.legs[leg, 5]], parent_world)
        _conjugate(parent_world, inverse)
        _multiply(inverse, facing, q)
        _write_joint(q, plan.leg_columns[leg, 2], plan.leg_axes[leg, 2], row_out, digits)
        if not settings.follow_root:
            for t in range(plan.toes.shape[1]):  # the toes bend as the input's
                s = plan.toes[leg, t]
                if s >= 0:
                    _slerp(out_local[s], in_local[s], w, lifted, spin)
                    _write_joint(lifted, plan.toe_columns[leg, t], plan.toe_axes[leg, t], row_out, digits)
    if plan.pelvis_columns[0] >= 0 and drop > 0.0:
        point[:] = 0.0
        if plan.pelvis_parent >= 0:
            _conjugate(out_world[plan.pelvis_parent], inverse)
            _turn(inverse, up[0], up[1], up[2], point)
        else:
            _copy(up, point)
        for a in range(3):
            row_out[plan.pelvis_columns[a]] -= drop * point[a]


@njit(cache=True)
def _clean(rows_out_t: np.ndarray, plan: CleanupPlan, settings: CleanupSettings, state: CleanupState,
           contacts: np.ndarray, kinematics: np.ndarray, positions: np.ndarray) -> None:
    """The clean-up, frame after frame (its state carries over), given each frame's kinematics
    of the input and of the styled rows before the clean-up: ``kinematics`` (4, n, P, 4) holds
    their local and world rotations (input, input, styled, styled), ``positions`` (2, n, P, 3)
    their world positions: contacts, then the pins' targets (the input's footprints, or the root
    moved under the styled legs), then the legs. ``rows_out_t``: the rows, transposed (see
    :func:`~motionstyle.kernels.channels_major`)."""
    rows_out = rows_out_t.T
    n_legs = plan.legs.shape[0]
    weight, settled, onset = np.empty(n_legs), np.empty(n_legs), np.empty(n_legs, np.bool_)
    targets, facings = np.empty((n_legs, 3)), np.empty((n_legs, 4))
    scratch, quats = np.empty((6, 3)), np.empty((16, 4))
    for f in range(contacts.shape[0]):
        _detect(f, plan, settings, state, kinematics, positions, contacts, weight, settled, onset, scratch)
        if not settings.detect_only:
            if settings.follow_root:
                _follow_root(f, plan, settings, state, kinematics, positions, contacts, rows_out[f], weight,
                             targets, facings, scratch)
            else:
                _input_targets(f, plan, settings, state, kinematics, positions, weight, settled, onset, targets,
                               facings, scratch)
            _pin_legs(f, plan, settings, state, kinematics, positions, contacts, rows_out[f], weight, targets,
                      facings, scratch, quats)
        state.seen[0] = True


def clean(rows_in: np.ndarray, rows_out: np.ndarray, plan: CleanupPlan, settings: CleanupSettings,
          state: CleanupState) -> np.ndarray:
    """Run the clean-up over a block: ``rows_out`` (float64, any memory order) is changed in place
    (with ``settings.detect_only``, only the contacts are found); ``state`` carries over from
    block to block (see :class:`motionstyle.feet.FootCleaner`). Returns the input's contacts
    (n_frames, n_legs)."""
    n, n_legs = rows_in.shape[0], plan.legs.shape[0]
    contacts = np.empty((n, n_legs), dtype=np.bool_)
    rows_in = np.asarray(rows_in, dtype=np.float64)
    # the kinematics of every frame first, on all cores for a long block (a frame's own rows
    # only: the same as frame by frame); then the clean-up, which carries its state, in order
    size = plan.parents.shape[0]
    kinematics, positions = np.empty((4, n, size, 4)), np.empty((2, n, size, 3))
    for k, rows in enumerate((rows_in,) if settings.detect_only else (rows_in, rows_out)):  # contacts: the input's
        run_frames(_chain_world, _chain_world_tiles, n, read_only(channels_major(rows)), plan.rotation_columns,
                   plan.axes, plan.translation_columns, plan.offsets, plan.parents, False, kinematics[2 * k],
                   kinematics[2 * k + 1], positions[k])
    run: Any = _clean  # a compiled function: its arguments are checked when it is compiled, not by mypy
    run(rows_out.T, plan, settings, state, contacts, kinematics, positions)  # in place, any memory order
    return contacts
