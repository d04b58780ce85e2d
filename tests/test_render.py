"""Previews, plots and the browser viewer: files that open, with the right frames and size."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from conftest import bandai
from PIL import Image

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.fk import forward_kinematics
from motionstyle.render.preview import render_frames, render_preview
from motionstyle.render.scene import prepare_scenes

pytestmark = pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def clips():
    neutral, proud = ms.demo_clips()
    return neutral, proud, ms.StyleTransfer().fit(neutral, proud).transform(neutral)


def test_fk_bone_lengths_are_constant_on_real_data():
    for name in ("walk_normal_001", "bye_happy_001", "walk-left_old_001"):
        motion = ms.read_bvh(bandai(name))
        pose = forward_kinematics(motion)
        skel = motion.skeleton
        moving = {j for j in range(skel.n_joints) if skel.position_index[j, 0] >= 0
                  and np.ptp(motion.channels[:, skel.position_index[j]], axis=0).max() > 1e-6}
        bones = [(p, c) for c, p in enumerate(pose.parents) if p >= 0 and c not in moving]
        lengths = np.linalg.norm(
            pose.positions[:, [c for _, c in bones]] - pose.positions[:, [p for p, _ in bones]], axis=-1
        )
        assert np.ptp(lengths, axis=0).max() < 1e-3
        head = pose.positions[:, skel.index("Head"), 1]
        feet = pose.positions[:, [skel.index("Toes_L"), skel.index("Toes_R")], 1].min(axis=1)
        assert np.all(head - feet > 100)  # upright, in cm


def test_gif_has_expected_frames_and_size(tmp_path, clips):
    path = tmp_path / "p.gif"
    n = render_preview(list(clips), path, labels=["a", "b", "c"], size=160)
    assert n == 150  # the longest clip; the others loop
    with Image.open(path) as image:
        assert image.size == (480, 160) and image.n_frames == 150
        image.seek(10)
        pixels = np.asarray(image.convert("RGB"))
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 4  # figures, grid, text: not blank


# imageio-ffmpeg's reader leaves its pipes to the GC
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_mp4_has_expected_frames_and_size(tmp_path, clips):
    import imageio_ffmpeg

    path = tmp_path / "p.mp4"
    render_preview(list(clips[:2]), path, size=192, fps=30)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    frames = sum(1 for _ in reader)
    assert tuple(meta["size"]) == (384, 192) and frames == 150


def test_render_and_plot_cli(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    out = tmp_path / "styled.bvh"
    assert main(["transfer", str(walk), "--style", str(proud), "-o", str(out)]) == 0
    assert main(["render", str(walk), str(proud), str(out), "-o", str(tmp_path / "v.gif"), "--size", "96",
                 "--labels", "input,reference,styled"]) == 0
    with Image.open(tmp_path / "v.gif") as image:
        assert image.n_frames == 331 and image.size == (288, 96)
    assert main(["render", str(walk), "-o", str(tmp_path / "v.gif")]) == 2  # exists
    assert main(["render", str(walk), str(proud), "-o", str(tmp_path / "w.gif"), "--labels", "one"]) == 2
    assert main(["plot", str(walk), str(proud), str(out), "--joint", "UpperArm_L", "-o", str(tmp_path / "s.png")]) == 0
    with Image.open(tmp_path / "s.png") as image:
        assert image.size == (1500, 950)
    assert main(["plot", str(walk), str(proud), str(out), "--joint", "Tail", "-o", str(tmp_path / "t.png")]) == 2


def test_demo_writes_preview_and_stats(tmp_path):
    assert main(["demo", "-o", str(tmp_path), "--preview", "gif"]) == 0
    with Image.open(tmp_path / "preview.gif") as image:
        assert image.n_frames == 150
    assert (tmp_path / "stats.png").stat().st_size > 10_000


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (apt-get install chromium); .ci/run installs it")
def test_html_viewer_loads_and_draws_in_headless_chromium(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("bye_proud_001")
    html = tmp_path / "view.html"
    assert main(["view", str(walk), str(proud), "-o", str(html), "--labels", "walk,bye"]) == 0
    text = html.read_text()
    assert "http://" not in text.replace("http://www.w3.org", "") and "https://" not in text
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=3000"]
    dom = subprocess.run(flags + ["--dump-dom", html.as_uri()], capture_output=True, text=True, timeout=120).stdout
    assert "<title>motionstyle viewer: ready 2 clips; frames 195,173; drawn</title>" in dom
    shot = tmp_path / "shot.png"
    subprocess.run(flags + ["--window-size=900,500", f"--screenshot={shot}", html.as_uri()],
                   capture_output=True, timeout=120)
    pixels = np.asarray(Image.open(shot).convert("RGB"))
    background = np.array([247, 247, 244])
    figure = (np.all(np.abs(pixels[60:] - [232, 65, 60]) < 40, axis=-1)
              | np.all(np.abs(pixels[60:] - [52, 120, 246]) < 40, axis=-1))
    assert figure.sum() > 200  # the stick figures (red and blue bones) were drawn
    assert (np.abs(pixels - background).sum(axis=-1) > 30).mean() > 0.01


def test_frames_drawn_in_any_order_are_the_same_pictures():
    """The geometry is computed in blocks of frames: jumping about (and looping a shorter clip
    past a block's end) draws exactly what drawing frame after frame does."""
    long, short = ms.demo_walk("neutral", 10.0), ms.demo_walk("proud", 4.0, seed=1)  # 300 and 120 frames
    scenes = prepare_scenes([long, short])
    in_order = render_frames(scenes, ["a", "b"], size=96)
    pictures = [in_order(i).tobytes() for i in range(300)]
    jumping = render_frames(scenes, ["a", "b"], size=96)
    for i in np.random.default_rng(0).permutation(300)[:60].tolist() + [255, 256, 0, 299]:
        assert jumping(i).tobytes() == pictures[i], i


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # imageio-ffmpeg's reader
def test_three_clips_of_300_frames_render_with_progress_to_every_frame(tmp_path):
    """(Speed is measured in benchmarks/run.py, not asserted here.)"""
    import imageio_ffmpeg

    neutral, proud = ms.demo_walk("neutral", 10.0), ms.demo_walk("proud", 10.0, seed=1)
    clips = [neutral, proud, ms.StyleTransfer().fit(neutral, proud).transform(neutral)]
    calls: list[tuple[int, int]] = []
    render_preview(clips, tmp_path / "p.mp4", size=480, progress=lambda done, total: calls.append((done, total)))
    assert calls[0] == (1, 300) and calls[-1] == (300, 300) and len(calls) == 300
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "p.mp4"))
    assert tuple(next(reader)["size"]) == (1440, 480) and sum(1 for _ in reader) == 300


def test_viewer_refuses_positions_that_overflow():
    from make_fixtures import chain_skeleton

    from motionstyle.render.viewer import write_viewer

    skel = chain_skeleton(3)
    offsets = np.zeros_like(skel.offsets)
    offsets[1:, 1] = 1e308  # each finite; their sum along the chain is not
    huge = ms.Skeleton(skel.names, skel.parents, offsets, skel.channels, skel.end_sites)
    clip = ms.Motion(huge, np.zeros((3, huge.n_channels)), 1 / 30)
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "v.html"
    with pytest.raises(ms.MotionError, match="overflow"):
        write_viewer([clip], path)
    assert not path.exists()


def test_render_refuses_a_frame_rate_no_video_can_play(tmp_path):
    import dataclasses

    slow = dataclasses.replace(ms.demo_walk(), frame_time=1e308, frame_time_text=None)
    with pytest.raises(ms.MotionError, match="cannot be encoded"):
        render_preview([slow], tmp_path / "slow.mp4")
    assert list(tmp_path.iterdir()) == []
