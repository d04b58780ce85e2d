"""NumPy rotation kernels in motionstyle.rotations checked against scipy.spatial.transform.Rotation."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation, Slerp

from motionstyle.rotations import (
    Unwrapper,
    euler_flip_frames,
    euler_to_quat,
    exp_map_deg,
    first_turns,
    gimbal_lock_fraction,
    log_map_deg,
    mean_rotation,
    quat_conjugate,
    quat_multiply,
    quat_to_euler_near,
    quat_to_rotvec_deg,
    quaternion_scatter,
    reorder_euler_deg,
    rotation_from_scatter,
    rotvec_deg_to_quat,
    slerp_euler,
    swing_twist,
    unwrap_deg,
)

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
SPECIAL_DEG = (-540.0, -360.0, -180.0, -179.9999999, -90.0, -89.9999, -45.0, -1e-9, 0.0, 1e-9, 30.0,
               89.9999, 90.0, 179.9999999, 180.0, 180.0000001, 270.0, 360.0, 720.0)
SETTINGS = settings(max_examples=200, deadline=None)


# ---------------------------------------------------------------------------- helpers
def scipy_euler_quat(angles_deg: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    """Reference quaternions (n_frames, n_joints, 4), one SciPy ``from_euler`` call per joint."""
    out = np.empty(angles_deg.shape[:-1] + (4,))
    for j, order in enumerate(orders):
        out[:, j] = Rotation.from_euler(order, angles_deg[:, j].reshape(-1, 3), degrees=True).as_quat()
    return out


def align_sign(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``q`` or ``-q``, whichever is closer to ``reference`` (the same rotation)."""
    sign = np.where(np.sum(q * reference, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return q * sign


def assert_same_rotation(q: np.ndarray, reference: np.ndarray, atol: float = 1e-12) -> None:
    """Quaternions equal up to sign (q and -q are the same rotation)."""
    assert q.shape == reference.shape
    np.testing.assert_allclose(align_sign(q, reference), reference, rtol=0, atol=atol)


def random_quats(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation taking ``a`` to ``b``, by SciPy."""
    rel = Rotation.from_quat(a.reshape(-1, 4)).inv() * Rotation.from_quat(b.reshape(-1, 4))
    return np.degrees(rel.magnitude()).reshape(a.shape[:-1])


def wrap_to_180(x: np.ndarray) -> np.ndarray:
    return (np.asarray(x) + 180.0) % 360.0 - 180.0


@st.composite
def euler_clips(draw, max_frames: int = 4, max_joints: int = 6):
    """(angles (F, J, 3) in [-720, 720] degrees, one order per joint)."""
    n_frames = draw(st.integers(1, max_frames))
    n_joints = draw(st.integers(1, max_joints))
    elements = st.floats(-720.0, 720.0, allow_nan=False, allow_infinity=False)
    angles = draw(arrays(np.float64, (n_frames, n_joints, 3), elements=elements))
    orders = tuple(draw(st.lists(st.sampled_from(ORDERS), min_size=n_joints, max_size=n_joints)))
    return angles, orders


def rotvecs(bound: float):
    elements = st.floats(-bound, bound, allow_nan=False, allow_infinity=False)
    return arrays(np.float64, st.tuples(st.integers(1, 8), st.just(3)), elements=elements)


unit_quats = arrays(
    np.float64, st.tuples(st.integers(1, 8), st.just(4)),
    elements=st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False),
).filter(lambda q: np.all(np.linalg.norm(q, axis=-1) > 1e-3)).map(
    lambda q: q / np.linalg.norm(q, axis=-1, keepdims=True))


# ---------------------------------------------------------------------------- euler_to_quat
@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_matches_scipy_on_random_angles(order):
    rng = np.random.default_rng(0)
    angles = rng.uniform(-720.0, 720.0, size=(50, 3, 3))
    q = euler_to_quat(angles, (order,) * 3)
    assert q.shape == (50, 3, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    assert_same_rotation(q, scipy_euler_quat(angles, (order,) * 3))


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_matches_scipy_at_gimbal_lock_and_half_turns(order):
    """Every triple of special angles: middle angle exactly ±90°, first/third at and near ±180°."""
    angles = np.array(list(itertools.product(SPECIAL_DEG, repeat=3)))[:, None, :]
    assert_same_rotation(euler_to_quat(angles, (order,)), scipy_euler_quat(angles, (order,)))


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_is_the_product_of_the_three_axis_rotations(order):
    """Intrinsic order: q = q_first ⊗ q_second ⊗ q_third, as rotation matrices R1 · R2 · R3."""
    rng = np.random.default_rng(0)
    angles = rng.uniform(-180.0, 180.0, size=(20, 1, 3))
    matrices = Rotation.from_quat(euler_to_quat(angles, (order,))[:, 0]).as_matrix()
    for f in range(20):
        expected = np.eye(3)
        for axis, angle in zip(order, angles[f, 0]):
            expected = expected @ Rotation.from_euler(axis.lower(), angle, degrees=True).as_matrix()
        np.testing.assert_allclose(matrices[f], expected, atol=1e-12)


def test_euler_to_quat_mixed_orders_per_joint():
    rng = np.random.default_rng(0)
    orders = ORDERS + ("ZXY", "XYZ", "ZXY")
    angles = rng.uniform(-360.0, 360.0, size=(30, len(orders), 3))
    assert_same_rotation(euler_to_quat(angles, orders), scipy_euler_quat(angles, orders))


def test_euler_to_quat_no_frames():
    assert euler_to_quat(np.zeros((0, 2, 3)), ("ZXY", "XYZ")).shape == (0, 2, 4)


@SETTINGS
@given(clip=euler_clips())
def test_euler_to_quat_property_matches_scipy(clip):
    angles, orders = clip
    assert_same_rotation(euler_to_quat(angles, orders), scipy_euler_quat(angles, orders), atol=1e-11)


# ---------------------------------------------------------------------------- products and inverses
def test_quat_multiply_matches_scipy_composition():
    rng = np.random.default_rng(0)
    a, b = random_quats(rng, (100,)), random_quats(rng, (100,))
    expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    assert_same_rotation(quat_multiply(a, b), expected)
    product = Rotation.from_quat(quat_multiply(a, b)).as_matrix()
    np.testing.assert_allclose(product, Rotation.from_quat(a).as_matrix() @ Rotation.from_quat(b).as_matrix(),
                               atol=1e-12)


def test_quat_multiply_applies_right_operand_first():
    rng = np.random.default_rng(0)
    a, b = random_quats(rng, (20,)), random_quats(rng, (20,))
    v = rng.normal(size=(20, 3))
    expected = Rotation.from_quat(a).apply(Rotation.from_quat(b).apply(v))
    np.testing.assert_allclose(Rotation.from_quat(quat_multiply(a, b)).apply(v), expected, atol=1e-12)


def test_quat_multiply_identity_associativity_and_broadcasting():
    rng = np.random.default_rng(0)
    a, b, c = random_quats(rng, (3, 10))
    np.testing.assert_allclose(quat_multiply(a, IDENTITY), a, atol=1e-15)
    np.testing.assert_allclose(quat_multiply(IDENTITY, a), a, atol=1e-15)
    np.testing.assert_allclose(quat_multiply(quat_multiply(a, b), c), quat_multiply(a, quat_multiply(b, c)),
                               atol=1e-14)
    anchor = random_quats(rng, (4,))
    quats = random_quats(rng, (7, 4))
    broadcast = quat_multiply(anchor, quats)
    assert broadcast.shape == (7, 4, 4)
    for f in range(7):
        np.testing.assert_allclose(broadcast[f], quat_multiply(anchor, quats[f]), atol=0)


def test_quat_multiply_of_unit_quaternions_is_unit():
    rng = np.random.default_rng(0)
    product = quat_multiply(random_quats(rng, (200,)), random_quats(rng, (200,)))
    np.testing.assert_allclose(np.linalg.norm(product, axis=-1), 1.0, atol=1e-14)


def test_quat_conjugate_is_scipy_inverse():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (100,))
    assert_same_rotation(quat_conjugate(q), Rotation.from_quat(q).inv().as_quat())
    assert_same_rotation(quat_multiply(q, quat_conjugate(q)), np.tile(IDENTITY, (100, 1)), atol=1e-14)
    assert_same_rotation(quat_multiply(quat_conjugate(q), q), np.tile(IDENTITY, (100, 1)), atol=1e-14)
    np.testing.assert_array_equal(quat_conjugate(quat_conjugate(q)), q)
    assert quat_conjugate(random_quats(rng, (5, 3))).shape == (5, 3, 4)


# ---------------------------------------------------------------------------- rotation vectors
def test_quat_to_rotvec_matches_scipy():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (500,))
    rotvec = quat_to_rotvec_deg(q)
    np.testing.assert_allclose(rotvec, Rotation.from_quat(q).as_rotvec(degrees=True), atol=1e-10)
    assert np.all(np.linalg.norm(rotvec, axis=-1) <= 180.0 + 1e-9)


def test_quat_to_rotvec_ignores_quaternion_sign():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (100,))
    np.testing.assert_allclose(quat_to_rotvec_deg(-q), quat_to_rotvec_deg(q), atol=1e-12)


def test_quat_to_rotvec_keeps_shape():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (5, 3))
    rotvec = quat_to_rotvec_deg(q)
    assert rotvec.shape == (5, 3, 3)
    np.testing.assert_allclose(rotvec.reshape(-1, 3), quat_to_rotvec_deg(q.reshape(-1, 4)), atol=0)


def test_rotvec_to_quat_matches_scipy_beyond_a_half_turn():
    rng = np.random.default_rng(0)
    rotvec = rng.uniform(-720.0, 720.0, size=(500, 3))
    q = rotvec_deg_to_quat(rotvec)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    assert_same_rotation(q, Rotation.from_rotvec(rotvec, degrees=True).as_quat())


def test_rotvec_round_trip_at_tiny_angles():
    """Relative precision near 0°, where both kernels switch to series expansions."""
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    magnitudes = 10.0 ** -np.arange(0, 20)
    rotvec = (magnitudes[:, None, None] * directions).reshape(-1, 3)
    q = rotvec_deg_to_quat(rotvec)
    reference = Rotation.from_rotvec(rotvec, degrees=True).as_quat()
    np.testing.assert_allclose(q[:, :3], reference[:, :3], rtol=1e-12, atol=0)
    np.testing.assert_allclose(q[:, 3], reference[:, 3], rtol=1e-15)
    np.testing.assert_allclose(quat_to_rotvec_deg(q), rotvec, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(rotvec_deg_to_quat(np.zeros((2, 3))), np.tile(IDENTITY, (2, 1)))
    np.testing.assert_array_equal(quat_to_rotvec_deg(np.tile(IDENTITY, (2, 1))), np.zeros((2, 3)))


def test_rotvec_round_trip_near_a_half_turn():
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    below = 180.0 - 10.0 ** -np.arange(1, 10)
    rotvec = (below[:, None, None] * directions).reshape(-1, 3)
    np.testing.assert_allclose(quat_to_rotvec_deg(rotvec_deg_to_quat(rotvec)), rotvec, rtol=1e-12, atol=0)
    np.testing.assert_allclose(quat_to_rotvec_deg(rotvec_deg_to_quat(rotvec)),
                               Rotation.from_rotvec(rotvec, degrees=True).as_rotvec(degrees=True), atol=1e-9)
    # Just past 180°, the same rotation is written the short way round: v (1 - 360° / |v|).
    above = 180.0 + 10.0 ** -np.arange(1, 8)
    rotvec = (above[:, None, None] * directions).reshape(-1, 3)
    expected = rotvec * (1.0 - 360.0 / np.linalg.norm(rotvec, axis=-1, keepdims=True))
    np.testing.assert_allclose(quat_to_rotvec_deg(rotvec_deg_to_quat(rotvec)), expected, rtol=1e-9, atol=0)
    # Exactly 180°: either direction is right.
    half = 180.0 * directions
    back = quat_to_rotvec_deg(rotvec_deg_to_quat(half))
    np.testing.assert_allclose(np.linalg.norm(back, axis=-1), 180.0, rtol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(back * directions, axis=-1)), 180.0, rtol=1e-12)


@SETTINGS
@given(rotvec=rotvecs(103.0))
def test_rotvec_to_quat_to_rotvec_property_recovers_short_vectors(rotvec):
    """Components bounded by 103° keep |v| < 180°, where the rotation vector is unique."""
    back = quat_to_rotvec_deg(rotvec_deg_to_quat(rotvec))
    np.testing.assert_allclose(back, rotvec, rtol=1e-9, atol=1e-12)


@SETTINGS
@given(rotvec=rotvecs(720.0))
def test_rotvec_to_quat_property_matches_scipy(rotvec):
    q = rotvec_deg_to_quat(rotvec)
    assert_same_rotation(q, Rotation.from_rotvec(rotvec, degrees=True).as_quat(), atol=1e-12)
    assert_same_rotation(rotvec_deg_to_quat(quat_to_rotvec_deg(q)), q, atol=1e-12)


@SETTINGS
@given(q=unit_quats)
def test_quat_to_rotvec_to_quat_property_round_trip(q):
    rotvec = quat_to_rotvec_deg(q)
    assert np.all(np.linalg.norm(rotvec, axis=-1) <= 180.0 + 1e-9)
    assert_same_rotation(rotvec_deg_to_quat(rotvec), q, atol=1e-12)
    assert_same_rotation(Rotation.from_rotvec(rotvec, degrees=True).as_quat(), q, atol=1e-12)


# ---------------------------------------------------------------------------- log / exp maps
def test_log_map_is_rotation_relative_to_anchor():
    rng = np.random.default_rng(0)
    anchor, quats = random_quats(rng, (4,)), random_quats(rng, (30, 4))
    logs = log_map_deg(anchor, quats)
    assert logs.shape == (30, 4, 3)
    for j in range(4):
        rel = Rotation.from_quat(anchor[j]).inv() * Rotation.from_quat(quats[:, j])
        np.testing.assert_allclose(logs[:, j], rel.as_rotvec(degrees=True), atol=1e-10)
    np.testing.assert_allclose(log_map_deg(anchor, np.broadcast_to(anchor, (3, 4, 4))), 0.0, atol=1e-12)


def test_exp_of_log_is_identity_up_to_sign():
    rng = np.random.default_rng(0)
    anchor, quats = random_quats(rng, (4,)), random_quats(rng, (30, 4))
    assert_same_rotation(exp_map_deg(anchor, log_map_deg(anchor, quats)), quats, atol=1e-12)


def test_log_of_exp_recovers_vectors_shorter_than_a_half_turn():
    rng = np.random.default_rng(0)
    anchor = random_quats(rng, (4,))
    rotvec = rng.normal(size=(30, 4, 3))
    rotvec *= rng.uniform(0.0, 179.0, size=(30, 4, 1)) / np.linalg.norm(rotvec, axis=-1, keepdims=True)
    expq = exp_map_deg(anchor, rotvec)
    np.testing.assert_allclose(log_map_deg(anchor, expq), rotvec, atol=1e-10)
    for j in range(4):
        expected = Rotation.from_quat(anchor[j]) * Rotation.from_rotvec(rotvec[:, j], degrees=True)
        assert_same_rotation(expq[:, j], expected.as_quat())


# ---------------------------------------------------------------------------- slerp
SLERP_ORDERS = ("ZXY", "XYZ", "YZX", "ZYX", "XZY")


def random_euler(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-400.0, 400.0, size=(n, len(SLERP_ORDERS), 3)) * [1.0, 0.2, 1.0]


def test_slerp_endpoints_and_halfway():
    rng = np.random.default_rng(0)
    start, end = random_euler(rng, 20), random_euler(rng, 20)
    q0, q1 = euler_to_quat(start, SLERP_ORDERS), euler_to_quat(end, SLERP_ORDERS)
    np.testing.assert_allclose(slerp_euler(start, end, SLERP_ORDERS, np.zeros(5)), start, atol=1e-9)
    assert_same_rotation(euler_to_quat(slerp_euler(start, end, SLERP_ORDERS, np.ones(5)), SLERP_ORDERS), q1,
                         atol=1e-12)
    half = euler_to_quat(slerp_euler(start, end, SLERP_ORDERS, np.full(5, 0.5)), SLERP_ORDERS)
    total = angle_between_deg(q0, q1)
    assert np.all(total <= 180.0 + 1e-9)
    np.testing.assert_allclose(angle_between_deg(q0, half), total / 2, atol=1e-9)
    np.testing.assert_allclose(angle_between_deg(half, q1), total / 2, atol=1e-9)


@pytest.mark.parametrize("per", ["joint", "frame"])
def test_slerp_matches_scipy_and_takes_the_short_way(per):
    rng = np.random.default_rng(0)
    start, end = random_euler(rng, 20), random_euler(rng, 20)
    fraction = np.array([0.0, 0.1, 0.5, 0.75, 1.0]) if per == "joint" else rng.uniform(0.0, 1.0, size=(20, 1))
    out = euler_to_quat(slerp_euler(start, end, SLERP_ORDERS, fraction), SLERP_ORDERS)
    assert out.shape == (20, 5, 4)
    t = np.broadcast_to(fraction, (20, 5))
    for f, j in itertools.product(range(20), range(5)):
        ends = Rotation.from_euler(SLERP_ORDERS[j], np.stack([start[f, j], end[f, j]]), degrees=True)
        assert_same_rotation(out[f, j], Slerp([0.0, 1.0], ends)([t[f, j]]).as_quat()[0], atol=1e-12)


def test_slerp_writes_the_triple_nearest_the_given_angles():
    rng = np.random.default_rng(1)
    start, end = random_euler(rng, 30), random_euler(rng, 30)
    fraction = np.full(5, 0.3)
    near_start = slerp_euler(start, end, SLERP_ORDERS, fraction)
    assert np.all(np.abs(near_start - start) <= 180.0 + 1e-9)
    turned = slerp_euler(start, end, SLERP_ORDERS, fraction, start + 720.0)
    np.testing.assert_allclose(turned, near_start + 720.0, atol=1e-9)


# ---------------------------------------------------------------------------- swing / twist
@pytest.mark.parametrize("axis", [[0.0, 1.0, 0.0], [0.0, 0.0, 2.5], [1.0, -2.0, 0.5]],
                         ids=["y", "z-unnormalised", "oblique"])
def test_swing_twist_twist_about_axis_tilt_perpendicular_product_reconstructs(axis):
    rng = np.random.default_rng(0)
    q = random_quats(rng, (40, 3))
    twist, tilt = swing_twist(q, np.array(axis))
    unit = np.asarray(axis) / np.linalg.norm(axis)
    assert twist.shape == tilt.shape == q.shape
    np.testing.assert_allclose(np.linalg.norm(twist, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(tilt, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(twist[..., :3], unit), 0.0, atol=1e-14)
    np.testing.assert_allclose(tilt[..., :3] @ unit, 0.0, atol=1e-14)
    np.testing.assert_allclose(quat_multiply(twist, tilt), q, atol=1e-14)
    # Twist is applied last: R = R_twist · R_tilt, and the tilt's rotation axis is perpendicular to axis.
    tilt_axis = Rotation.from_quat(tilt.reshape(-1, 4)).as_rotvec()
    np.testing.assert_allclose(tilt_axis @ unit, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        Rotation.from_quat(q.reshape(-1, 4)).as_matrix(),
        Rotation.from_quat(twist.reshape(-1, 4)).as_matrix() @ Rotation.from_quat(tilt.reshape(-1, 4)).as_matrix(),
        atol=1e-12)


def test_swing_twist_twist_is_the_closest_rotation_about_the_axis():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (30,))
    axis = np.array([0.0, 1.0, 0.0])
    twist, _ = swing_twist(q, axis)
    candidates = Rotation.from_rotvec(np.linspace(-180.0, 180.0, 7201)[:, None] * axis, degrees=True).as_quat()
    best = np.abs(q @ candidates.T).max(axis=1)
    assert np.all(np.abs(np.sum(twist * q, axis=-1)) >= best - 1e-9)


def test_swing_twist_degenerate_cases():
    axis = np.array([0.0, 1.0, 0.0])
    pure_twist = Rotation.from_rotvec([[0.0, 70.0, 0.0], [0.0, -170.0, 0.0]], degrees=True).as_quat()
    twist, tilt = swing_twist(pure_twist, axis)
    np.testing.assert_allclose(twist, pure_twist, atol=1e-15)
    assert_same_rotation(tilt, np.tile(IDENTITY, (2, 1)), atol=1e-15)
    pure_tilt = Rotation.from_rotvec([[180.0, 0.0, 0.0], [0.0, 0.0, 40.0]], degrees=True).as_quat()
    twist, tilt = swing_twist(pure_tilt, axis)
    assert_same_rotation(twist, np.tile(IDENTITY, (2, 1)), atol=1e-15)
    np.testing.assert_allclose(quat_multiply(twist, tilt), pure_tilt, atol=1e-15)


# ---------------------------------------------------------------------------- mean rotation
def clustered_quats(rng: np.random.Generator, n_frames: int, n_joints: int, spread_deg: float) -> np.ndarray:
    centres = random_quats(rng, (n_joints,))
    noise = rotvec_deg_to_quat(rng.normal(scale=spread_deg, size=(n_frames, n_joints, 3)))
    return quat_multiply(centres, noise)


@pytest.mark.parametrize("spread_deg", [5.0, 40.0, 1000.0], ids=["tight", "loose", "uniform-ish"])
def test_mean_rotation_matches_scipy_mean(spread_deg):
    rng = np.random.default_rng(0)
    quats = clustered_quats(rng, 200, 4, spread_deg)
    mean = mean_rotation(quats)
    assert mean.shape == (4, 4)
    assert np.all(mean[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(mean, axis=-1), 1.0, atol=1e-14)
    for j in range(4):
        assert_same_rotation(mean[j], Rotation.from_quat(quats[:, j]).mean().as_quat(), atol=1e-10)


def test_mean_rotation_ignores_quaternion_signs():
    rng = np.random.default_rng(0)
    quats = clustered_quats(rng, 100, 3, 30.0)
    flipped = quats * np.where(rng.random((100, 3, 1)) < 0.5, -1.0, 1.0)
    np.testing.assert_allclose(mean_rotation(flipped), mean_rotation(quats), atol=1e-12)
    np.testing.assert_allclose(mean_rotation(-quats), mean_rotation(quats), atol=1e-12)


def test_mean_rotation_of_copies_is_that_rotation():
    rng = np.random.default_rng(0)
    q = random_quats(rng, (3,))
    assert_same_rotation(mean_rotation(np.broadcast_to(q, (10, 3, 4)).copy()), q, atol=1e-12)


def test_quaternion_scatter_of_chunks_adds_up():
    rng = np.random.default_rng(0)
    quats = clustered_quats(rng, 90, 2, 20.0)
    total = quaternion_scatter(quats)
    assert total.shape == (2, 4, 4)
    pooled = quaternion_scatter(quats[:40]) + quaternion_scatter(quats[40:])
    np.testing.assert_allclose(pooled, total, atol=1e-12)
    np.testing.assert_allclose(rotation_from_scatter(pooled), mean_rotation(quats), atol=1e-12)


# ---------------------------------------------------------------------------- quat_to_euler_near
def family_distance_brute_force(quats: np.ndarray, order: str, near: np.ndarray) -> np.ndarray:
    """Smallest squared distance to ``near`` over (a, b, c), (a+180, 180-b, c+180) and whole turns,
    searched exhaustively over -4..4 turns per channel."""
    with warnings.catch_warnings():  # this reference computation meets exact gimbal lock on purpose
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        canonical = Rotation.from_quat(quats.reshape(-1, 4)).as_euler(order, degrees=True)
    alternative = canonical * [1.0, -1.0, 1.0] + 180.0
    turns = 360.0 * np.array(list(itertools.product(range(-4, 5), repeat=3)))
    near = near.reshape(-1, 3)
    best = np.full(len(near), np.inf)
    for candidate in (canonical, alternative):
        shifted = candidate[:, None, :] + turns[None]
        best = np.minimum(best, np.sum((shifted - near[:, None, :]) ** 2, axis=-1).min(axis=1))
    return best


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_near_same_rotation_and_closest_equivalent_triple(order):
    rng = np.random.default_rng(0)
    quats = random_quats(rng, (100, 2))
    near = rng.uniform(-720.0, 720.0, size=(100, 2, 3))
    out = quat_to_euler_near(quats, (order, order), near)
    assert out.shape == (100, 2, 3)
    assert_same_rotation(euler_to_quat(out, (order, order)), quats, atol=1e-10)
    assert_same_rotation(scipy_euler_quat(out, (order, order)), quats, atol=1e-10)
    assert np.all(np.abs(out - near) <= 180.0 + 1e-9)
    distance = np.sum((out - near) ** 2, axis=-1).reshape(-1)
    np.testing.assert_allclose(distance, family_distance_brute_force(quats, order, near), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_near_recovers_the_angles_it_was_given(order):
    """Away from gimbal lock, the triple nearest the original angles is the original angles."""
    rng = np.random.default_rng(0)
    angles = rng.uniform(-720.0, 720.0, size=(200, 1, 3))
    keep = np.abs(np.cos(np.radians(angles[:, 0, 1]))) > 0.05
    angles = angles[keep]
    near = angles + rng.uniform(-20.0, 20.0, size=angles.shape)
    out = quat_to_euler_near(euler_to_quat(angles, (order,)), (order,), near)
    np.testing.assert_allclose(out, angles, atol=1e-8)


def test_quat_to_euler_near_mixed_orders():
    rng = np.random.default_rng(0)
    orders = ("ZXY", "XYZ", "ZXY", "YZX", "ZYX", "XZY", "YXZ")
    quats = random_quats(rng, (50, len(orders)))
    near = rng.uniform(-360.0, 360.0, size=(50, len(orders), 3))
    out = quat_to_euler_near(quats, orders, near)
    assert_same_rotation(euler_to_quat(out, orders), quats, atol=1e-10)
    for j, order in enumerate(orders):
        one = quat_to_euler_near(quats[:, j:j + 1], (order,), near[:, j:j + 1])
        np.testing.assert_array_equal(out[:, j:j + 1], one)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [90.0, -90.0, 270.0, 89.9, -89.9])
def test_quat_to_euler_near_at_and_near_gimbal_lock(order, middle):
    """Exact gimbal lock: the same rotation comes back, never further from the input than SciPy's
    triple and its family (the last angle kept at the input's, the first taking the rest)."""
    rng = np.random.default_rng(0)
    angles = rng.uniform(-180.0, 180.0, size=(50, 1, 3))
    angles[:, 0, 1] = middle
    quats = euler_to_quat(angles, (order,))
    out = quat_to_euler_near(quats, (order,), angles)
    assert_same_rotation(euler_to_quat(out, (order,)), quats, atol=1e-9)
    assert np.all(np.abs(out - angles) <= 180.0 + 1e-9)
    distance = np.sum((out - angles) ** 2, axis=-1).reshape(-1)
    family = family_distance_brute_force(quats, order, angles)
    if abs(middle) != 90.0 and middle != 270.0:
        np.testing.assert_allclose(distance, family, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out, angles, atol=1e-7)
    else:
        assert np.all(distance <= family + 1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_near_follows_the_near_branch_across_half_turns(order):
    """A joint turning steadily past ±180° comes back unwrapped when each frame is written near the last."""
    angles = np.zeros((73, 1, 3))
    angles[:, 0, 0] = np.linspace(0.0, 720.0, 73)
    angles[:, 0, 1] = 20.0
    angles[:, 0, 2] = -30.0
    quats = euler_to_quat(angles, (order,))
    out = np.empty_like(angles)
    previous = angles[:1]
    for f in range(73):
        out[f:f + 1] = quat_to_euler_near(quats[f:f + 1], (order,), previous)
        previous = out[f:f + 1]
    np.testing.assert_allclose(out, angles, atol=1e-9)


# ---------------------------------------------------------------------------- reorder_euler_deg
@pytest.mark.parametrize("from_order, to_order", list(itertools.permutations(ORDERS, 2)))
def test_reorder_euler_keeps_the_rotation(from_order, to_order):
    rng = np.random.default_rng(0)
    angles = rng.uniform(-360.0, 360.0, size=(40, 1, 3))
    out = reorder_euler_deg(angles, from_order, to_order)
    assert out.shape == angles.shape
    assert_same_rotation(euler_to_quat(out, (to_order,)), euler_to_quat(angles, (from_order,)), atol=1e-12)


def test_reorder_euler_same_order_and_any_leading_shape():
    rng = np.random.default_rng(0)
    angles = rng.uniform(-180.0, 180.0, size=(6, 2, 3))
    np.testing.assert_array_equal(reorder_euler_deg(angles, "ZXY", "ZXY"), angles)
    flat = reorder_euler_deg(angles.reshape(-1, 3), "ZXY", "XYZ")
    np.testing.assert_allclose(reorder_euler_deg(angles, "ZXY", "XYZ").reshape(-1, 3), flat, atol=0)


# ---------------------------------------------------------------------------- unwrap
def smooth_curve(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random walk with steps below 170°, starting in [-180°, 180°)."""
    start = rng.uniform(-180.0, 180.0, size=(1,) + shape[1:])
    steps = rng.uniform(-170.0, 170.0, size=(shape[0] - 1,) + shape[1:])
    return np.concatenate([start, start + np.cumsum(steps, axis=0)])


def test_unwrap_recovers_a_wrapped_smooth_curve():
    rng = np.random.default_rng(0)
    truth = smooth_curve(rng, (300, 4, 3))
    wrapped = wrap_to_180(truth)
    assert np.abs(np.diff(wrapped, axis=0)).max() > 180
    np.testing.assert_allclose(unwrap_deg(wrapped), truth, atol=1e-9)


def test_unwrap_moves_by_whole_turns_and_leaves_no_jump():
    rng = np.random.default_rng(0)
    x = rng.uniform(-720.0, 720.0, size=(200, 5))
    out = unwrap_deg(x)
    turns = (x - out) / 360.0
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert np.all(np.abs(np.diff(out, axis=0)) <= 180.0)
    np.testing.assert_array_equal(out[0], x[0])


def test_unwrap_start_lands_first_frame_within_half_a_turn():
    rng = np.random.default_rng(0)
    x = wrap_to_180(smooth_curve(rng, (50, 3)))
    start = rng.uniform(-1000.0, 1000.0, size=3)
    out = unwrap_deg(x, start_deg=start)
    assert np.all(np.abs(out[0] - start) <= 180.0)
    turns = (x - out) / 360.0
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    np.testing.assert_allclose(out - out[0], unwrap_deg(x) - x[0], atol=1e-9)
    np.testing.assert_array_equal(first_turns(x[0], None), np.zeros(3))
    np.testing.assert_array_equal(first_turns(np.array([350.0, -190.0]), np.array([0.0, 0.0])), [1.0, -1.0])


def test_unwrap_edge_cases_return_copies():
    empty = np.zeros((0, 3))
    assert unwrap_deg(empty).shape == (0, 3)
    flat = np.array([[10.0, 20.0], [15.0, 25.0]])
    out = unwrap_deg(flat)
    np.testing.assert_array_equal(out, flat)
    assert not np.shares_memory(out, flat)
    np.testing.assert_array_equal(unwrap_deg([[170.0], [-170.0], [170.0]])[:, 0], [170.0, 190.0, 170.0])
    # Steps of exactly ±180° follow floor(d / 360 + 1/2): +180° becomes -180°, -180° stays.
    np.testing.assert_array_equal(unwrap_deg([[0.0], [180.0], [0.0], [-180.0]])[:, 0], [0.0, -180.0, -360.0, -540.0])


@SETTINGS
@given(x=arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 4)),
                elements=st.floats(-720.0, 720.0, allow_nan=False, allow_infinity=False)))
def test_unwrap_property_whole_turns_and_no_jumps(x):
    out = unwrap_deg(x)
    turns = (x - out) / 360.0
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert np.all(np.abs(np.diff(out, axis=0)) <= 180.0 + 1e-9)


def test_unwrapper_blocks_equal_whole_clip():
    """Blocks of any size, including empty and one-frame blocks, concatenate to unwrap_deg exactly."""
    rng = np.random.default_rng(0)
    clip = wrap_to_180(smooth_curve(rng, (120, 6)))
    start = rng.uniform(-500.0, 500.0, size=6)
    unwrap = Unwrapper(start)
    cuts = [0, 0, 1, 2, 17, 17, 60, 119, 120]
    parts = [unwrap(clip[a:b]) for a, b in itertools.pairwise(cuts)]
    assert [len(p) for p in parts] == [b - a for a, b in itertools.pairwise(cuts)]
    np.testing.assert_array_equal(np.concatenate(parts), unwrap_deg(clip, start))
    frame_by_frame = Unwrapper()
    np.testing.assert_array_equal(np.concatenate([frame_by_frame(clip[f:f + 1]) for f in range(120)]),
                                  unwrap_deg(clip))


# ---------------------------------------------------------------------------- gimbal lock / flips
def test_gimbal_lock_fraction():
    middle = np.array([90.0, 85.0, 0.0, -90.0, 270.0, 450.0, 79.0, -101.0])
    angles = np.zeros((len(middle), 2, 3))
    angles[:, 0, 1] = middle
    np.testing.assert_allclose(gimbal_lock_fraction(angles), [5 / 8, 0.0])
    np.testing.assert_allclose(gimbal_lock_fraction(angles, margin_deg=12.0), [7 / 8, 0.0])


def flip_clip() -> np.ndarray:
    """Smooth motion of three joints, the same angles each: (40, 3, 3) degrees."""
    t = np.linspace(0.0, 1.0, 40)[:, None]
    base = np.stack([30.0 + 40.0 * t, 10.0 - 20.0 * t, -50.0 + 60.0 * t], axis=-1)
    return np.repeat(base, 3, axis=1).copy()


@pytest.mark.parametrize("order", ORDERS)
def test_euler_flip_frames_ignores_smooth_motion_and_360_wraps(order):
    angles = flip_clip()
    angles[10:, 1, 0] += 360.0
    angles[25:, 2, 2] -= 720.0
    flips = euler_flip_frames(angles, (order,) * 3)
    assert flips.shape == (40, 3) and flips.dtype == bool
    assert not flips.any()


@pytest.mark.parametrize("order", ORDERS)
def test_euler_flip_frames_finds_a_single_frame_half_turn_flip(order):
    angles = flip_clip()
    a, b, c = angles[12, 1]
    angles[12, 1] = [a + 180.0, 180.0 - b, c + 180.0]
    orders = (order,) * 3
    assert_same_rotation(euler_to_quat(angles[12:13], orders), euler_to_quat(flip_clip()[12:13], orders))
    flips = euler_flip_frames(angles, orders)
    assert set(zip(*np.nonzero(flips))) == {(12, 1), (13, 1)}


@pytest.mark.parametrize("order", ORDERS)
def test_euler_flip_frames_finds_a_gimbal_lock_swap(order):
    """At middle angle ±90°, SciPy's triple (first ± third, ±90°, 0) is the same rotation but far away."""
    angles = np.zeros((6, 1, 3))
    angles[:, 0] = [20.0, 90.0, 120.0]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        swapped = Rotation.from_euler(order, angles[3, 0], degrees=True).as_euler(order, degrees=True)
    angles[3:, 0] = swapped
    assert np.linalg.norm(swapped - [20.0, 90.0, 120.0]) > 90.0
    flips = euler_flip_frames(angles, (order,))
    np.testing.assert_array_equal(flips[:, 0], [False, False, False, True, False, False])


def test_euler_flip_frames_ignores_fast_real_rotation_and_respects_threshold():
    angles = np.zeros((4, 1, 3))
    angles[2:, 0, 0] = 100.0  # a real 100° turn in one frame
    assert not euler_flip_frames(angles, ("ZXY",)).any()
    flipped = np.zeros((3, 1, 3))
    flipped[1, 0] = [180.0, 180.0, 180.0]  # the same rotation, written the other way
    assert euler_flip_frames(flipped, ("ZXY",))[:, 0].tolist() == [False, True, True]
    assert not euler_flip_frames(flipped, ("ZXY",), threshold_deg=400.0).any()
    assert not euler_flip_frames(np.zeros((1, 2, 3)), ("ZXY", "XYZ")).any()


def test_quat_from_matrix_matches_scipy_including_half_turns():
    from scipy.spatial.transform import Rotation

    from motionstyle.rotations import quat_from_matrix

    rotations = list(Rotation.random(500, random_state=7)) + [
        Rotation.from_rotvec(np.pi * np.array(axis, float) / np.linalg.norm(axis))
        for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1])] + [Rotation.identity()]
    for rotation in rotations:
        q = quat_from_matrix(rotation.as_matrix())
        assert q[3] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
        assert np.allclose(Rotation.from_quat(q).as_matrix(), rotation.as_matrix(), atol=1e-12)


def test_outer_sums_give_the_bits_of_the_three_operand_einsum():
    from motionstyle.rotations import outer_sums

    rng = np.random.default_rng(21)
    for shape in [(1, 2, 3), (4099, 31, 3), (777, 4, 4)]:
        x = rng.normal(size=shape) * 10.0 ** rng.integers(-3, 4, size=shape)
        for layout in (x, np.asfortranarray(x.reshape(shape[0], -1)).reshape(shape), x[::2]):
            assert np.array_equal(outer_sums(layout), np.einsum("fja,fjb->jab", layout, layout))


def test_euler_to_quat_takes_empty_arrays_and_single_orders():
    assert euler_to_quat(np.zeros((3, 0, 3)), ()).shape == (3, 0, 4)
    assert euler_to_quat(np.zeros((0, 2, 3)), ("ZXY", "XYZ")).shape == (0, 2, 4)
    angles = np.array([[10.0, 20.0, 30.0], [-40.0, 50.0, 60.0]])
    np.testing.assert_array_equal(euler_to_quat(angles, ("ZXY",)), euler_to_quat(angles[:, None], ("ZXY",))[:, 0])
