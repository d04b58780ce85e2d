"""The compiled kernels against the NumPy reference (motionstyle.rotations) and SciPy, in all six orders."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.spatial.transform import Rotation

from motionstyle.bands import FastBand
from motionstyle.kernels import headings, rotvec_decode, rotvec_encode, sos_filter, turn_about
from motionstyle.rotations import (
    euler_to_quat,
    exp_map_deg,
    log_map_deg,
    mean_rotation,
    order_axes,
    quat_multiply,
    quat_to_euler_near,
    swing_twist,
)

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def clip(order: str, n: int = 500, seed: int = 0, middle: float = 80.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-400.0, 400.0, size=(n, 2, 3))
    angles[..., 1] = rng.uniform(-middle, middle, size=(n, 2))
    return angles


def same_rotation(a: np.ndarray, b: np.ndarray, orders: tuple[str, ...]) -> None:
    qa, qb = euler_to_quat(a, orders), euler_to_quat(b, orders)
    np.testing.assert_allclose(np.abs(np.sum(qa * qb, axis=-1)), 1.0, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_encode_equals_the_numpy_log_map(order):
    angles, orders = clip(order), (order, order)
    anchor = mean_rotation(euler_to_quat(angles, orders))
    expected = log_map_deg(anchor, euler_to_quat(angles, orders))
    np.testing.assert_allclose(rotvec_encode(angles, order_axes(orders), anchor), expected, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_decode_equals_the_numpy_exp_map_and_nearest_triple(order):
    angles, orders = clip(order, seed=1), (order, order)
    rng = np.random.default_rng(2)
    anchor = mean_rotation(euler_to_quat(angles, orders))
    samples = rng.normal(scale=40.0, size=angles.shape)
    near = angles + rng.normal(scale=5.0, size=angles.shape)
    expected = quat_to_euler_near(exp_map_deg(anchor, samples), orders, near)
    np.testing.assert_allclose(rotvec_decode(samples, order_axes(orders), anchor, near), expected, atol=1e-7)
    reference = Rotation.from_quat(exp_map_deg(anchor, samples).reshape(-1, 4)).as_matrix()
    ours = Rotation.from_euler(order, rotvec_decode(samples, order_axes(orders), anchor, near).reshape(-1, 3),
                               degrees=True).as_matrix()
    np.testing.assert_allclose(ours, reference, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [90.0, -90.0])
def test_decode_at_exact_gimbal_lock_returns_the_rotation_near_the_input(order, middle):
    angles = clip(order, n=50, seed=3)
    angles[..., 1] = middle
    orders = (order, order)
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    samples = rotvec_encode(angles, order_axes(orders), identity)
    out = rotvec_decode(samples, order_axes(orders), identity, angles)
    same_rotation(out, angles, orders)
    np.testing.assert_allclose(out, angles, atol=1e-6)  # the outer angles stay the input's


@pytest.mark.parametrize("order", ORDERS)
def test_tilt_kernels_equal_the_swing_twist_reference(order):
    angles, orders = clip(order, seed=4)[:, :1], (order,)
    up = np.array([0.0, 1.0, 0.0])
    quats = euler_to_quat(angles, orders)
    heading, tilt = swing_twist(quats, up)
    anchor = mean_rotation(tilt)
    expected = log_map_deg(anchor, tilt)
    samples = rotvec_encode(angles, order_axes(orders), anchor, up)
    np.testing.assert_allclose(samples, expected, atol=1e-9)
    moved = samples * 0.5
    decoded = rotvec_decode(moved, order_axes(orders), anchor, angles, up)
    reference = quat_multiply(heading, exp_map_deg(anchor, moved))
    np.testing.assert_allclose(decoded, quat_to_euler_near(reference, orders, angles), atol=1e-7)


def test_one_frame_gives_the_same_bits_as_a_block():
    angles, orders = clip("ZXY", seed=7), ("ZXY", "ZXY")
    axes, anchor = order_axes(orders), mean_rotation(euler_to_quat(angles, orders))
    block = rotvec_encode(angles, axes, anchor)
    frames = np.concatenate([rotvec_encode(angles[f:f + 1], axes, anchor) for f in range(angles.shape[0])])
    assert np.array_equal(block, frames)
    decoded = rotvec_decode(block, axes, anchor, angles)
    assert np.array_equal(decoded, np.concatenate([rotvec_decode(block[f:f + 1], axes, anchor, angles[f:f + 1])
                                                   for f in range(angles.shape[0])]))


@pytest.mark.parametrize("order", ORDERS)
def test_compiled_quaternions_equal_the_numpy_closed_form_to_an_ulp_or_two(order):
    from motionstyle.kernels import PARALLEL_FRAMES, euler_quats

    orders = (order, order)
    for n in (1, PARALLEL_FRAMES + 77):  # one core, then tiles on all cores
        angles = clip(order, n=n, seed=8)
        np.testing.assert_allclose(euler_quats(angles, order_axes(orders)), euler_to_quat(angles, orders),
                                   rtol=0, atol=6e-16)


def test_a_block_run_on_all_cores_gives_the_bits_of_short_blocks():
    from motionstyle.kernels import PARALLEL_FRAMES

    angles, orders = clip("YXZ", n=3 * PARALLEL_FRAMES + 5, seed=9), ("YXZ", "YXZ")
    axes, anchor = order_axes(orders), mean_rotation(euler_to_quat(angles, orders))
    up = np.array([0.0, 0.0, 1.0])
    short = range(0, angles.shape[0], PARALLEL_FRAMES // 3)
    for tilt in (None, up):
        block = rotvec_encode(angles, axes, anchor, tilt)
        pieces = [rotvec_encode(angles[s:s + PARALLEL_FRAMES // 3], axes, anchor, tilt) for s in short]
        assert np.array_equal(block, np.concatenate(pieces))
        decoded = rotvec_decode(block * 0.7, axes, anchor, angles, tilt)
        pieces = [rotvec_decode(block[s:s + PARALLEL_FRAMES // 3] * 0.7, axes, anchor,
                                angles[s:s + PARALLEL_FRAMES // 3], tilt) for s in short]
        assert np.array_equal(decoded, np.concatenate(pieces))


def test_polynomial_sine_cosine_and_arctangent_match_libm_to_a_few_ulps():
    import math

    from numba import njit

    from motionstyle.kernels import _atan2, _sincos_deg

    @njit
    def sines(degrees, s, c):
        for n in range(degrees.shape[0]):
            s[n], c[n] = _sincos_deg(degrees[n])

    @njit
    def arctangents(y, x, out):
        for n in range(y.shape[0]):
            out[n] = _atan2(y[n], x[n])

    rng = np.random.default_rng(11)
    degrees = np.concatenate([rng.uniform(-1e4, 1e4, 20_000), rng.uniform(-1.0, 1.0, 2_000),
                              np.arange(-1080.0, 1081.0, 15.0), [0.0, -0.0, 5e-324, 1e9]])
    s, c = np.empty_like(degrees), np.empty_like(degrees)
    sines(degrees, s, c)
    reduced = np.radians(np.fmod(degrees, 360.0))  # exact in degrees first: libm's own argument then has no error
    np.testing.assert_allclose(s, np.sin(reduced), rtol=0, atol=6e-16)
    np.testing.assert_allclose(c, np.cos(reduced), rtol=0, atol=6e-16)
    quarter = np.fmod(degrees, 90.0) == 0.0  # whole quarter turns give exact values, as no libm call on radians does
    assert set(np.abs(s[quarter])) | set(np.abs(c[quarter])) <= {0.0, 1.0}
    y = np.concatenate([rng.normal(size=20_000) * 10.0 ** rng.integers(-9, 9, 20_000), [0.0, -0.0, 0.0, -0.0, 1.0]])
    x = np.concatenate([rng.normal(size=20_000) * 10.0 ** rng.integers(-9, 9, 20_000), [0.0, 0.0, -0.0, -0.0, 0.0]])
    out = np.empty_like(y)
    arctangents(y, x, out)
    expected = np.arctan2(y, x)
    assert np.all(np.abs(out - expected) <= 4 * np.spacing(np.abs(expected)))
    assert [math.copysign(1.0, v) for v in out[-5:-1]] == [math.copysign(1.0, v) for v in expected[-5:-1]]


@pytest.mark.parametrize("order", ORDERS)
def test_the_one_pass_map_equals_encode_affine_decode_bit_for_bit(order):
    from motionstyle.kernels import PARALLEL_FRAMES, rotvec_map
    from motionstyle.maps import apply_affine

    orders = (order, order)
    angles = clip(order, n=PARALLEL_FRAMES + 77, seed=12)
    angles[::50, 1, 1] = 90.0  # some frames mapped onto gimbal lock below
    rng = np.random.default_rng(13)
    axes = order_axes(orders)
    source, reference = mean_rotation(euler_to_quat(angles, orders)), mean_rotation(euler_to_quat(angles[::-1], orders))
    matrix, offset = rng.normal(scale=0.5, size=(2, 3, 3)), rng.normal(scale=20.0, size=(2, 3))
    matrix[1], offset[1] = np.eye(3), 0.0
    reference[1] = source[1]  # the second joint mapped onto itself: the gimbal-lock frames stay there
    expected = rotvec_decode(apply_affine(rotvec_encode(angles, axes, source), matrix, offset), axes, reference, angles)
    columns = np.array([[5, 3, 4], [0, 2, 1]])  # anywhere in the rows, in any order
    for n in (1, angles.shape[0]):  # one frame (one core), then tiles on all cores
        rows = np.asfortranarray(np.zeros((n, 6)))
        rotvec_map(np.asfortranarray(angles[:n].reshape(n, -1)), axes, source, reference, matrix, offset, rows,
                   columns)
        assert np.array_equal(rows[:, columns.ravel()].reshape(n, 2, 3), expected[:n])
    same_rotation(expected[:, 1], angles[:, 1], (order,))


@pytest.mark.parametrize("order", ORDERS)
def test_headings_and_turns_about_up_equal_the_numpy_swing_twist(order):
    angles, up = clip(order, middle=60.0)[:, 0], np.array([0.0, 0.6, 0.8])
    axes = order_axes((order,))[0]
    quats = euler_to_quat(angles[:, None], (order,))[:, 0]
    twist = swing_twist(quats, up)[0]
    expected = np.degrees(2.0 * np.arctan2(twist[:, :3] @ up, twist[:, 3]))
    np.testing.assert_allclose(headings(angles, axes, up), expected, atol=1e-9)
    turn = np.random.default_rng(1).uniform(-40.0, 40.0, size=len(angles))
    half = np.radians(turn)[:, None] / 2.0
    about = np.concatenate([np.sin(half) * up, np.cos(half)], axis=1)
    turned = turn_about(angles, axes, up, turn)
    same_rotation(turned[:, None], quat_to_euler_near(quat_multiply(about, quats)[:, None], (order,),
                                                        angles[:, None]), (order,))
    assert np.abs(turned - angles).max() < 180.0  # written near the input's angles


def test_the_sections_filter_equals_scipys_and_a_frame_at_a_time_the_whole():
    sos = signal.butter(4, 3.0, btype="highpass", fs=30.0, output="sos")
    x = np.cumsum(np.random.default_rng(2).normal(size=(400, 6)), axis=0)
    start = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    expected, _ = signal.sosfilt(sos, x, axis=0, zi=start)
    whole = sos_filter(sos, x, start.copy())
    np.testing.assert_allclose(whole, expected, rtol=0, atol=1e-10)
    state = start.copy()
    assert np.array_equal(np.vstack([sos_filter(sos, x[f:f + 1], state) for f in range(len(x))]), whole)


@pytest.mark.parametrize(("fps", "cutoff"), [(30, 3.0), (120, 3.0), (100, 0.3), (8, 3.0)])
def test_the_band_design_is_scipys_butterworth_and_starts_settled(fps, cutoff):
    band = FastBand.design(1.0 / fps, cutoff)
    expected = signal.butter(2, band.cutoff_hz, btype="highpass", fs=fps, output="sos")
    np.testing.assert_allclose(band.sos, expected, rtol=0, atol=1e-14)
    first = np.array([[3.0, -7.0]])
    np.testing.assert_allclose(band.state().split(np.repeat(first, 5, axis=0)), 0.0, atol=1e-12)
    start = signal.sosfilt_zi(expected)[:, :, None] * first[0][None, None, :]
    np.testing.assert_allclose(sos_filter(band.sos, first, start.copy()), band.state().split(first), atol=1e-10)



LAYOUTS_SCRIPT = """
import numpy as np
from motionstyle import kernels
from motionstyle.io.lines import _format_rows, format_block
from motionstyle.rotations import euler_to_quat, mean_rotation, order_axes

rng = np.random.default_rng(9)
angles = rng.uniform(-200.0, 200.0, size=(40, 2, 3))
orders = ("ZXY", "XYZ")
axes, anchor = order_axes(orders), mean_rotation(euler_to_quat(angles, orders))
for held in (angles, np.asfortranarray(angles), angles[::2], angles[:1]):
    samples = kernels.rotvec_encode(held, axes, anchor)
    kernels.rotvec_decode(samples, axes, anchor, held)
    kernels.euler_quats(held, axes)
    format_block(held.reshape(held.shape[0], -1), decimals=np.full(6, 3))
    format_block(held.reshape(held.shape[0], -1))
for kernel in (kernels._encode, kernels._decode, kernels._quats, _format_rows):
    print(kernel.__name__, len(kernel.signatures))
"""


def test_each_column_kernel_is_compiled_once_whatever_layout_its_callers_hold():
    """A first run compiles each kernel once: a slice, a C-order live frame and a column-major
    block all reach one specialisation (each more costs seconds). In a fresh process, so no
    other test's calls count."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", LAYOUTS_SCRIPT], capture_output=True, text=True, check=True)
    counts = dict(line.split() for line in done.stdout.splitlines())
    assert counts == {name: "1" for name in ("_encode", "_decode", "_quats", "_format_rows")}


def test_turn_by_turns_in_the_parents_frame_and_writes_the_triple_nearest_the_input():
    from motionstyle.kernels import rotation_change, turn_by

    rng = np.random.default_rng(12)
    orders = ("ZXY", "XYZ", "YZX")
    angles = rng.uniform(-170.0, 170.0, size=(50, 3, 3)) * [1.0, 0.4, 1.0]
    turn = rng.normal(0.0, 30.0, size=(50, 3))
    out = turn_by(angles, order_axes(orders), turn)
    for j, order in enumerate(orders):
        expected = Rotation.from_rotvec(turn, degrees=True) * Rotation.from_euler(order, angles[:, j], degrees=True)
        got = Rotation.from_euler(order, out[:, j], degrees=True)
        assert np.all((expected.inv() * got).magnitude() < 1e-9)
    assert np.abs(out - angles).max() < 180.0  # written near the input's angles, no whole turns
    # rotation_change is what turns one clip's angles into another's, in the first one's frame
    start, end = angles[:, 0], angles[:, 1]
    axes = order_axes(("ZXY",))[0]
    change = rotation_change(start, end, axes)
    q_start, q_end = Rotation.from_euler("ZXY", start, degrees=True), Rotation.from_euler("ZXY", end, degrees=True)
    assert np.all(((q_start * Rotation.from_rotvec(change, degrees=True)).inv() * q_end).magnitude() < 1e-9)


def test_the_kernels_named_vectorised_inline_their_scalar_helpers_and_vectorise():
    """Each kernel in ``VECTORISED`` (the one place the scalar helpers are inlined) exists, and
    compiled afresh its loops over frames hold vector arithmetic: a renamed kernel or a helper
    left as a call would leave them scalar (4-5x slower), with the same results."""
    import re

    from numba import njit

    from motionstyle import kernels
    from motionstyle.fk import Chain  # noqa: F401  (chain_world's caller)

    angles, axes = clip("ZXY", n=40), order_axes(("ZXY", "ZXY"))
    anchor = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    samples = kernels.rotvec_encode(angles, axes, anchor)
    kernels.rotvec_decode(samples, axes, anchor, angles)
    kernels.euler_quats(angles, axes)
    kernels.affine(samples, np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)), np.empty_like(samples))
    kernels.rotvec_map(np.asfortranarray(angles.reshape(40, -1)), axes, anchor, anchor, np.tile(np.eye(3), (2, 1, 1)),
                       np.zeros((2, 3)), np.asfortranarray(np.zeros((40, 6))), np.arange(6).reshape(2, 3))
    kernels.chain_world(angles.reshape(40, -1), np.arange(6).reshape(2, 3), axes, -np.ones((2, 3), np.int64),
                        np.ones((2, 3)), np.array([-1, 0]))
    helpers = [name for name, value in vars(kernels).items()
               if getattr(value, "targetoptions", {}).get("inline") is kernels._into_vectorised]
    assert {"_quat_of_euler", "_log_of", "_exp_of", "_sincos_deg", "_euler_raw"} <= set(helpers)
    for name in sorted(kernels.VECTORISED):
        kernel = getattr(kernels, name)
        options = {key: value for key, value in kernel.targetoptions.items() if key not in ("nopython", "boundscheck")}
        fresh = njit(**options)(kernel.py_func)  # not from the cache, whose code cannot be inspected
        signature = kernel.signatures[0]
        fresh.compile(signature)
        module = fresh.inspect_llvm(signature)  # the kernel's own function (Numba's mangled name), not its callees'
        code = re.search(rf"define [^\n]*{len(name)}{name}[^\n]*\n(.*?)\n}}\n", module, re.S)[1]
        calls = [h for h in helpers if re.search(rf"call [^\n]*{len(h)}{h}", code)]
        assert not calls, f"{name} calls {calls}"
        assert len(re.findall(r"fmul (fast )?<\d+ x double>", code)) >= 20, f"{name}: its loops are not vectorised"
