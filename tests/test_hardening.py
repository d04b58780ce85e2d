"""Hostile input, fuzzing, degenerate statistics and crash safety."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
from conftest import all_bandai_files
from fuzzing import mutate
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from make_fixtures import ORDERS, batch_command, chain_skeleton, random_motion
from test_bvh import MINIMAL

import motionstyle as ms
from motionstyle.io.bvh import parse_bvh

REAL = [p.read_bytes() for p in all_bandai_files()[::15]]


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), rounds=st.integers(1, 4))
def test_mutated_real_files_parse_or_raise_bvh_error(seed, rounds):
    if not REAL:
        pytest.skip("real test data not found")
    rng = random.Random(seed)
    data = mutate(rng.choice(REAL), rng, rounds)
    try:
        motion = parse_bvh(data, path="fuzz.bvh")
    except ms.BvhError as exc:
        assert str(exc).startswith("fuzz.bvh")
        assert "\n" not in str(exc)
    else:
        assert motion.channels.shape == (motion.n_frames, motion.skeleton.n_channels)
        assert np.isfinite(motion.channels).all()


def _asf_amc_pair() -> tuple[bytes, bytes]:
    from test_asf import AMC, ASF

    return ASF.encode(), AMC.encode()


_MAP = {"json": b'{"LeftArm": "UpperArm_L", "RightArm": "UpperArm_R", "Spine": ""}\n',
        "toml": b'LeftArm = "UpperArm_L"\n"RightArm" = "UpperArm_R"\nSpine = ""\n'}
_MAP_JUNK = [b"[" * 5000, b"{" * 5000, b"a = " + b"[" * 5000, b"\"\\u0000\"", b"\"\\ud800\"", b"= =", b"[[a]]",
             b"1e999"]


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), rounds=st.integers(1, 4), which=st.sampled_from(["asf", "amc", "both"]))
def test_mutated_asf_amc_files_read_or_raise_bvh_error(tmp_path_factory, seed, rounds, which):
    from motionstyle.io.asf import read_asf_amc

    rng = random.Random(seed)
    asf, amc = _asf_amc_pair()
    if which in ("asf", "both"):
        asf = mutate(asf, rng, rounds)
    if which in ("amc", "both"):
        amc = mutate(amc, rng, rounds)
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "f.asf").write_bytes(asf)
    (folder / "f.amc").write_bytes(amc)
    try:
        motion = read_asf_amc(folder / "f.amc", folder / "f.asf")
    except ms.BvhError as exc:
        assert str(exc).startswith(str(folder)) and "\n" not in str(exc), str(exc)
    else:
        assert motion.channels.shape == (motion.n_frames, motion.skeleton.n_channels) and motion.n_frames
        assert np.isfinite(motion.channels).all()


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), rounds=st.integers(1, 4), suffix=st.sampled_from(["json", "toml"]),
       junk=st.sampled_from([b""] + _MAP_JUNK))
def test_mutated_joint_maps_read_or_raise_one_line(tmp_path_factory, seed, rounds, suffix, junk):
    from motionstyle.roles import read_joint_map

    rng = random.Random(seed)
    data = mutate(_MAP[suffix], rng, rounds)
    if junk:
        cut = rng.randrange(len(data) + 1)
        data = data[:cut] + junk + data[cut:]
    path = tmp_path_factory.mktemp("fuzz") / f"map.{suffix}"
    path.write_bytes(data)
    try:
        joint_map = read_joint_map(path)
    except ms.MotionStyleError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc), str(exc)
    else:
        assert all(isinstance(k, str) and isinstance(v, str) for k, v in joint_map.items())


@pytest.mark.parametrize(
    "data, message",
    [
        (bytes(range(256)) * 4, "not a BVH file"),
        (b"\x89PNG\r\n\x1a\n" + bytes(500), "not a BVH file"),
        (MINIMAL.replace("Frames: 2", "Frames: \u00b2").encode(), "Frames: needs a whole number"),
        (MINIMAL.replace("Frames: 2", "Frames: " + "9" * 23).encode(),
         "Frames: 9{23} is more frames than a file can hold"),
        (MINIMAL.replace("CHANNELS 3", "CHANNELS \u00b3").encode(), "CHANNELS count must be a whole number"),
        (MINIMAL.replace("16 17 18", "16 17 1e999").encode(), "non-finite value '1e999'"),
        (MINIMAL.replace("16 17 18", "16 17 inf").encode(), "non-finite value 'inf'"),
        (MINIMAL.replace("}\nMOTION", "}\n}\nMOTION").encode(), "expected 'ROOT' or 'MOTION', got '}'"),
    ],
    ids=["binary", "png", "unicode-digit-frames", "huge-frames", "unicode-digit-channels", "overflow", "inf",
         "extra-brace"],
)
def test_more_malformed_input(data, message):
    with pytest.raises(ms.BvhError, match=message):
        parse_bvh(data, path="x.bvh")


def test_mixed_line_endings_and_latin1_names_read():
    text = MINIMAL.replace("Leg", "Jamb\xe9").encode("latin-1")
    lines = text.split(b"\n")
    mixed = b"".join(line + (b"\r\n" if i % 2 else b"\n") for i, line in enumerate(lines[:-1]))
    motion = parse_bvh(mixed, path="mixed.bvh")
    assert motion.skeleton.names == ("Hips", "Jamb\xe9")
    assert np.array_equal(motion.channels, np.arange(1, 19, dtype=float).reshape(2, 9))


def test_huge_declared_frame_count_does_not_allocate(tmp_path):
    path = tmp_path / "huge.bvh"
    path.write_text(MINIMAL.replace("Frames: 2", "Frames: 999999999999999"))
    code = ("import resource, sys; from motionstyle.cli import main; "
            "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); sys.exit(main(['info', sys.argv[1]]))")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "declared but the file has 2 frames" in proc.stderr


# --------------------------------------------------------------------------- degenerate statistics
SETTINGS = [{"method": "paper", "space": "euler"}, {"method": "mk", "space": "rotvec"},
            {"method": "diagonal", "space": "euler"}]


def transfer_warnings(source, reference, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        styled = ms.StyleTransfer(**kw, timing="keep").fit(source, reference).transform(source)
    assert np.isfinite(styled.channels).all()
    return styled, " | ".join(str(w.message) for w in caught)


@pytest.mark.parametrize("kw", SETTINGS, ids=lambda k: f"{k['method']}-{k['space']}")
def test_constant_joint_on_both_sides(kw):
    skel = chain_skeleton(3)
    source, reference = random_motion(skel, seed=1), random_motion(skel, seed=2)
    def still(m, pose):
        return m.with_channels(_set(m.channels, skel.rotation_index[2], pose))

    styled, said = transfer_warnings(still(source, [5, 6, 7]), still(reference, [-5, 1, 2]), **kw)
    assert "J2" in said
    np.testing.assert_allclose(styled.channels[:, skel.rotation_index[2]], np.tile([-5, 1, 2], (200, 1)), atol=1e-6)


@pytest.mark.parametrize("kw", SETTINGS, ids=lambda k: f"{k['method']}-{k['space']}")
@pytest.mark.parametrize("n_ref", [1, 2])
def test_one_and_two_frame_references(kw, n_ref):
    skel = chain_skeleton(3)
    source, reference = random_motion(skel, seed=3), random_motion(skel, seed=4)
    short = reference.with_channels(reference.channels[:n_ref])
    styled, said = transfer_warnings(source, short, **kw)
    assert "J1" in said and "J2" in said  # named as not moving (enough) in the reference


@pytest.mark.parametrize("kw", SETTINGS, ids=lambda k: f"{k['method']}-{k['space']}")
def test_reference_still_input_moving_and_the_reverse(kw):
    skel = chain_skeleton(3)
    moving, other = random_motion(skel, seed=5), random_motion(skel, seed=6)
    still = other.with_channels(_set(other.channels, skel.rotation_index[1], [10, 20, 30]))
    styled, said = transfer_warnings(moving, still, **kw)
    assert "in the reference" in said and "J1" in said
    np.testing.assert_allclose(styled.channels[:, skel.rotation_index[1]], np.tile([10, 20, 30], (200, 1)), atol=1e-6)
    still_input = moving.with_channels(_set(moving.channels, skel.rotation_index[1], [1, 2, 3]))
    styled, said = transfer_warnings(still_input, other, **kw)
    assert "in the input" in said and "J1" in said


@pytest.mark.parametrize("kw", SETTINGS, ids=lambda k: f"{k['method']}-{k['space']}")
def test_collinear_one_dof_knee(kw):
    skel = chain_skeleton(3)
    source, reference = random_motion(skel, seed=7), random_motion(skel, seed=8)
    def knee(m, amp):
        return m.with_channels(_set(m.channels, skel.rotation_index[2],
                                    np.outer(amp * (1 + np.sin(np.linspace(0, 20, 200))), [0, 1, 0])))

    styled, said = transfer_warnings(knee(source, 30), knee(reference, 45), **kw)
    assert "J2" in said
    angles = styled.channels[:, skel.rotation_index[2]]
    np.testing.assert_allclose(angles[:, [0, 2]], 0, atol=1e-6)  # still a 1-DOF hinge
    np.testing.assert_allclose(angles[:, 1].std(), 45 * np.sin(np.linspace(0, 20, 200)).std(), rtol=1e-6)


@pytest.mark.parametrize("kw", SETTINGS, ids=lambda k: f"{k['method']}-{k['space']}")
def test_angles_spanning_more_than_a_turn(kw):
    skel = chain_skeleton(3)
    source, reference = random_motion(skel, seed=9), random_motion(skel, seed=10)
    spin = np.linspace(0, 900, 200)  # two and a half turns about one axis, written wrapped
    values = _set(source.channels, skel.rotation_index[1], np.stack([(spin + 180) % 360 - 180, 0 * spin, 0 * spin], 1))
    styled, _ = transfer_warnings(source.with_channels(values), reference, **kw)
    assert np.isfinite(styled.channels).all()


def _set(values, columns, data):
    out = np.array(values)
    out[:, columns] = data
    return out


@pytest.mark.parametrize("order", ORDERS)
def test_styled_output_round_trips_exactly_in_every_order(order, tmp_path):
    skel = chain_skeleton(4, order)
    source, reference = random_motion(skel, seed=11), random_motion(skel, seed=12, scale=40)
    styled = ms.StyleTransfer(timing="keep").fit(source, reference).transform(source)
    ms.write_bvh(styled, tmp_path / "s.bvh")
    assert np.array_equal(ms.read_bvh(tmp_path / "s.bvh").channels, styled.channels)


# --------------------------------------------------------------------------- crash safety
def _kill_when(proc, ready, limit=60.0):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline and proc.poll() is None:
        if ready():
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.01)
    proc.kill()
    return False


@pytest.mark.slow
def test_sigkill_during_a_large_transfer_leaves_no_output(tmp_path):
    skel = chain_skeleton(20)
    big = tmp_path / "big.bvh"
    ms.io.write_bvh_chunks(random_motion(skel, 1), 150_000, (random_motion(skel, 30_000, seed=k).channels
                                                           for k in range(5)), big)
    ref = tmp_path / "ref.bvh"
    ms.write_bvh(random_motion(skel, 500, seed=99), ref)
    out = tmp_path / "out.bvh"
    cmd = [sys.executable, "-m", "motionstyle", "transfer", str(big), "--style", str(ref), "-o", str(out),
           "--space", "euler"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    def temp_started():
        return any(p.name.startswith(".out.bvh.") and p.stat().st_size > 1_000_000 for p in tmp_path.iterdir())

    assert _kill_when(proc, temp_started), "the transfer ended before it could be killed"
    assert not out.exists()
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    assert ms.read_bvh(out).n_frames == 150_000


def test_sigkill_during_a_batch_then_rerun_completes(tmp_path):
    cmd = batch_command(tmp_path, n_takes=8, n_frames=20_000)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    def done():
        return (tmp_path / "out").exists() and len(list((tmp_path / "out").glob("*.bvh"))) >= 2

    assert _kill_when(proc, done), "the batch ended before it could be killed"
    finished = sorted((tmp_path / "out").glob("*.bvh"))
    assert 2 <= len(finished) < 8
    for path in finished:  # every output present is complete
        assert ms.read_bvh(path).n_frames == 20_000
    rerun = subprocess.run(cmd, capture_output=True, text=True)
    assert rerun.returncode == 0
    assert f"{8 - len(finished)} restyled, {len(finished)} skipped" in rerun.stderr
    assert len(list((tmp_path / "out").glob("*.bvh"))) == 8
