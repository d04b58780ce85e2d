"""Live streaming: frame-by-frame equals whole clip, the line protocol, TCP, online estimation."""

from __future__ import annotations

import io
import socket
import subprocess
import sys
import threading
import warnings

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.stream import OnlineStyleStream, StyleStream, run_line_stream, serve_tcp

EULER = {"space": "euler", "jitter": "off"}  # the plain Euler-space map


def fitted(source, reference, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(**EULER, **kw, timing="keep").fit(source, reference)


def motion_lines(motion: ms.Motion) -> bytes:
    return b"".join(b" ".join(repr(v).encode() for v in row) + b"\n" for row in motion.channels.tolist())


def test_frame_by_frame_equals_whole_clip_bit_for_bit(neutral_walk):
    reference = ms.read_bvh(bandai("walk_angry_001"))
    transfer = fitted(neutral_walk, reference)
    whole = transfer.transform(neutral_walk)
    stream = StyleStream(transfer, neutral_walk.skeleton)
    frames = np.array([stream.process(f) for f in neutral_walk.channels])
    assert np.array_equal(frames, whole.channels)
    stream.reset()
    again = np.array([stream.process(f) for f in neutral_walk.channels])
    assert np.array_equal(again, whole.channels)


@pytest.mark.parametrize("settings", [{}, {"root": "keep"}], ids=["defaults", "one-pass map"])
def test_a_live_frame_runs_the_kernels_a_clip_compiled(neutral_walk, settings):
    """A stream's frames, one at a time, take the kernels a transfer of a clip compiled, not
    their own (a first stream after a first transfer compiled for 9 s): one row is a block
    whose arrays have the block's compiled types."""
    from motionstyle import feet_kernels, kernels

    def compiled() -> set[tuple[str, tuple]]:
        return {(name, signature) for module in (kernels, feet_kernels) for name, kernel in vars(module).items()
                if hasattr(kernel, "overloads") for signature in kernel.overloads}

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        transfer = ms.StyleTransfer(**settings, timing="keep").fit(neutral_walk, ms.read_bvh(bandai("walk_proud_001")))
    transfer.transform(neutral_walk)
    after_clip = compiled()
    stream = StyleStream(transfer, neutral_walk.skeleton)
    for frame in neutral_walk.channels[:3]:
        stream.process(frame)
    assert compiled() - after_clip == set()


def test_line_protocol_equals_transform(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    transfer = fitted(neutral_walk, reference, joints="upper-body")
    text = bandai("walk_normal_001").read_bytes().split(b"Frame Time:")[1].split(b"\n", 1)[1]
    sink = io.BytesIO()
    count = run_line_stream(StyleStream(transfer, neutral_walk.skeleton), io.BytesIO(text), sink)
    assert count == 195
    out_lines = sink.getvalue().splitlines()
    values = np.array([np.array(line.split(), float) for line in out_lines])
    assert np.array_equal(values, transfer.transform(neutral_walk).channels)
    assert np.array_equal(np.signbit(values), np.signbit(transfer.transform(neutral_walk).channels))  # "-0" stays -0


def test_line_protocol_rejects_a_bad_line():
    skel = chain_skeleton(3)
    clip = random_motion(skel)
    stream = StyleStream(ms.StyleTransfer(**EULER, timing="keep").fit(clip, clip), skel)
    with pytest.raises(ms.BvhError, match=r"<stdin>:2: frame 2 has 2 values, expected 12"):
        run_line_stream(stream, io.BytesIO(motion_lines(clip)[:200].split(b"\n")[0] + b"\n1 2\n"), io.BytesIO())


def test_tcp_round_trip_on_loopback():
    skel = chain_skeleton(4)
    source, reference = random_motion(skel, seed=1), random_motion(skel, seed=2)
    transfer = ms.StyleTransfer(**EULER, timing="keep").fit(source, reference)
    ready = threading.Event()
    address = {}

    def on_ready(addr):
        address["addr"] = addr
        ready.set()

    server = threading.Thread(target=serve_tcp, args=(lambda: StyleStream(transfer, skel), "127.0.0.1", 0),
                              kwargs={"on_ready": on_ready, "max_connections": 1}, daemon=True)
    server.start()
    assert ready.wait(10)
    with socket.create_connection(address["addr"], timeout=10) as conn:
        conn.sendall(motion_lines(source))
        conn.shutdown(socket.SHUT_WR)
        received = b""
        while chunk := conn.recv(1 << 16):
            received += chunk
    server.join(10)
    values = np.array([np.array(line.split(), float) for line in received.splitlines()])
    assert np.array_equal(values, transfer.transform(source).channels)


def test_cli_stream_through_a_pipe(tmp_path):
    src, ref = bandai("walk_normal_001"), bandai("walk_tired_001")
    lines = src.read_bytes().split(b"Frame Time:")[1].split(b"\n", 1)[1]
    proc = subprocess.run([sys.executable, "-m", "motionstyle", "stream", "--style", str(ref), "--skeleton", str(src)],
                          input=lines, capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    values = np.array([np.array(line.split(), float) for line in proc.stdout.splitlines()])
    source = ms.read_bvh(src)
    # the defaults, as `transfer` (the stream keeps the timing)
    expected = ms.StyleTransfer(timing="keep").fit(source, ms.read_bvh(ref)).transform(source)
    assert np.array_equal(values, expected.channels)


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
def test_online_converges_to_offline_map_on_a_long_stationary_clip():
    skel = chain_skeleton(4)
    rng = np.random.default_rng(3)
    n = 20000
    base = random_motion(skel, n_frames=n, seed=4)
    values = np.array(base.channels)
    from scipy.spatial.transform import Rotation

    for j in range(1, skel.n_joints):  # well separated eigenvalues: a stable axis pairing
        axes = Rotation.random(random_state=j).as_matrix()
        values[:, skel.rotation_index[j]] = (rng.normal(size=(n, 3)) * [2.0, 5.0, 12.0]) @ axes + 20
    source = base.with_channels(values)
    reference = random_motion(skel, n_frames=500, seed=5, scale=30)
    plain = EULER | {"feet": "off", "root": "keep"}  # (the root-following feet carry every earlier frame's map)
    offline = ms.StyleTransfer(**plain, timing="keep").fit(source, reference)
    settings = ms.StyleTransfer(**plain, timing="keep")
    exact = OnlineStyleStream(reference, skel, settings, forgetting=1.0, warmup=50, refit_every=1)
    fading = OnlineStyleStream(reference, skel, settings, forgetting=0.9995, warmup=50, refit_every=50)
    for frame in source.channels:
        last_exact = exact.process(frame)
        fading.process(frame)
    assert not hasattr(settings, "maps_")  # the caller's transfer is never fitted in place
    np.testing.assert_allclose(exact.maps_[0].matrix, offline.matrix_, atol=1e-9)
    np.testing.assert_allclose(last_exact, offline.transform(source).channels[-1], atol=1e-7)
    # with forgetting the estimate follows the recent ~2000 frames: close, not exact
    assert np.abs(fading.maps_[0].matrix - offline.matrix_).max() < 0.15
    assert np.abs(fading.maps_[0].matrix - offline.matrix_).max() > 1e-6


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
def test_online_jitter_bound_follows_the_input_seen_so_far():
    """With the default jitter bound, the online map's budget is the input's jitter over every
    frame seen (not only the warm-up's): without forgetting it ends on the offline map."""
    skel = chain_skeleton(3)
    rng = np.random.default_rng(8)
    values = np.array(random_motion(skel, n_frames=3000, seed=8).channels)
    cols = skel.rotation_index[2]
    values[:, cols] = 0.05 * rng.normal(size=(3000, 3))
    values[1500:, cols] *= 8.0  # the input gets jerkier after the warm-up
    source = ms.Motion(skel, values, 1 / 30)
    t = np.arange(500) / 30
    slow = np.array(random_motion(skel, n_frames=500, seed=9).channels)
    slow[:, cols] = 25.0 * np.stack([np.sin(0.7 * t), np.cos(0.5 * t), np.sin(0.3 * t)], 1)
    reference = ms.Motion(skel, slow, 1 / 30)
    settings = ms.StyleTransfer(space="euler", jitter="bound",
                                timing="keep")  # (online refits keep the warm-up's bands)
    offline = ms.StyleTransfer(space="euler", jitter="bound", timing="keep").fit(source, reference)
    online = OnlineStyleStream(reference, skel, settings, forgetting=1.0, warmup=100, refit_every=1)
    for frame in source.channels:
        online.process(frame)
    np.testing.assert_allclose(online.maps_[0].matrix, offline.matrix_, atol=1e-9)


def test_online_warmup_passes_input_through():
    skel = chain_skeleton(3)
    clip = random_motion(skel, n_frames=100)
    reference = random_motion(skel, n_frames=100, seed=7, scale=30)
    stream = OnlineStyleStream(reference, skel, ms.StyleTransfer(**EULER, timing="keep"), warmup=30)
    out = np.array([stream.process(f) for f in clip.channels])
    assert np.array_equal(out[:30], clip.channels[:30])
    assert not np.array_equal(out[40:], clip.channels[40:])
    assert stream.source_stats()[0].n_frames == 100


def test_stream_needs_fitted_transfer_and_right_frame_size():
    skel = chain_skeleton(3)
    with pytest.raises(ms.NotFittedError):
        StyleStream(ms.StyleTransfer(**EULER, timing="keep"), skel)
    clip = random_motion(skel)
    stream = StyleStream(ms.StyleTransfer(**EULER, timing="keep").fit(clip, clip), skel)
    with pytest.raises(ms.MotionStyleError, match="needs 12 values"):
        stream.process(np.zeros(5))


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
def test_the_online_statistics_take_in_every_frame_of_a_block():
    """A block of frames updates the running Gaussians and jitter as its frames one by one would
    (it took in the block's first frame only, counting all of them)."""
    from motionstyle.stream import _RunningGaussians

    skel = chain_skeleton(3)
    clip, reference = random_motion(skel, n_frames=200, seed=3), random_motion(skel, n_frames=200, seed=4, scale=30)
    warm = clip.with_channels(np.asarray(clip.channels)[:50])
    fitted = ms.StyleTransfer(**EULER).fit(warm, reference).maps_[0]
    rows = np.asarray(clip.channels)[50:]
    block, frames = _RunningGaussians(fitted, warm, 0.999), _RunningGaussians(fitted, warm, 0.999)
    block.update(rows)
    for row in rows:
        frames.update(row[None])
    np.testing.assert_array_equal(block.gaussians().mean, frames.gaussians().mean)
    np.testing.assert_array_equal(block.gaussians().cov, frames.gaussians().cov)
    np.testing.assert_array_equal(block.accelerations().cov, frames.accelerations().cov)


@pytest.mark.parametrize("warmup", [3, 4])
def test_a_short_online_warmup_on_a_real_walk_styles_the_rest(neutral_walk, warmup):
    """A body of three frames is not judged broken: one knee in three frames is no share."""
    reference = ms.read_bvh(bandai("walk_proud_001"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        stream = OnlineStyleStream(reference, neutral_walk.skeleton, ms.StyleTransfer(timing="keep"), warmup=warmup)
        out = np.array([stream.process(f).copy() for f in neutral_walk.channels])
    assert np.array_equal(out[:warmup], neutral_walk.channels[:warmup])
    assert not np.array_equal(out[warmup + 5:], neutral_walk.channels[warmup + 5:])


def test_the_online_style_comes_in_without_a_jump_after_the_warm_up(neutral_walk):
    """The frame after the warm-up was the styled clip's at once: the root 28 cm back and the arms
    12-20 degrees away in one frame, on a walk stepping 5 cm a frame. The style now comes in over
    half a second, the root starting from where the input has it."""
    from motionstyle.root import root_position_columns

    reference = ms.read_bvh(bandai("walk_proud_001"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        stream = OnlineStyleStream(reference, neutral_walk.skeleton, ms.StyleTransfer(timing="keep"), warmup=60)
        out = np.array([stream.process(f).copy() for f in neutral_walk.channels])
    root = root_position_columns(neutral_walk.skeleton)
    steps = np.linalg.norm(np.diff(out[:, root], axis=0), axis=1)
    input_steps = np.linalg.norm(np.diff(neutral_walk.channels[:, root], axis=0), axis=1)
    assert steps[55:75].max() < 1.5 * input_steps.max()
    rotations = np.setdiff1d(np.arange(neutral_walk.skeleton.n_channels), root)
    turns = np.abs(np.diff(out[:, rotations], axis=0))
    input_turns = np.abs(np.diff(neutral_walk.channels[:, rotations], axis=0))
    assert turns[55:75].max() < 2.0 * input_turns.max() + 1.0
    assert not np.array_equal(out[80:], neutral_walk.channels[80:])  # styled after the hand-over


def test_an_online_warm_up_shorter_than_a_stride_is_warned_about(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    with pytest.warns(ms.MotionStyleWarning, match=r"a warm-up of 10 frames \(0.33 s\) is shorter than a stride.*"
                                                   r"give at least 30 frames"):
        OnlineStyleStream(reference, neutral_walk.skeleton, ms.StyleTransfer(timing="keep"), warmup=10)
