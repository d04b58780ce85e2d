"""Previews and plots: files that open, with the right frames and size; frames people can read
(the figure's size whatever the units and up axis, the floor below the horizon, the highlight's
colours); the plot's ellipses where the transfer put them."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import bandai
from PIL import Image
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.cli import build_parser, main
from motionstyle.fk import forward_kinematics
from motionstyle.options import CAMERAS, HIGHLIGHTS
from motionstyle.render.highlight import HEAT, compute_highlight
from motionstyle.render.preview import Camera, camera_azimuth, render_frames, render_preview
from motionstyle.render.scene import COLOURS, FILL, FOCAL, GRID_SHADES, figure_height, prepare_scenes

pytestmark = pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")


@pytest.fixture(scope="module")
def clips():
    neutral, proud = ms.demo_clips()
    return neutral, proud, ms.StyleTransfer(timing="keep").fit(neutral, proud).transform(neutral)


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
    clips = [neutral, proud, ms.StyleTransfer(timing="keep").fit(neutral, proud).transform(neutral)]
    calls: list[tuple[int, int]] = []
    render_preview(clips, tmp_path / "p.mp4", size=480, progress=lambda done, total: calls.append((done, total)))
    assert calls[0] == (1, 300) and calls[-1] == (300, 300) and len(calls) == 300
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "p.mp4"))
    assert tuple(next(reader)["size"]) == (1440, 480) and sum(1 for _ in reader) == 300


def test_render_refuses_a_frame_rate_no_video_can_play(tmp_path):
    import dataclasses

    slow = dataclasses.replace(ms.demo_walk(), frame_time=100.0, frame_time_text=None)
    with pytest.raises(ms.MotionError, match="cannot be encoded"):
        render_preview([slow], tmp_path / "slow.mp4")
    assert list(tmp_path.iterdir()) == []


def z_up(motion: ms.Motion, scale: float) -> ms.Motion:
    """The same clip in a Z-up world (the root turned +90° about X) and in other units."""
    skel = motion.skeleton
    turn = Rotation.from_euler("x", 90, degrees=True)
    channels = motion.channels.copy()
    columns, order = skel.rotation_index[0], skel.rotation_order(0)
    with warnings.catch_warnings():  # a still root is exactly in gimbal lock (X = 90°): the triple is right
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        channels[:, columns] = (turn * Rotation.from_euler(order, channels[:, columns], degrees=True)).as_euler(
            order, degrees=True)
    for j in range(skel.n_joints):
        if len(skel.position_axes(j)) == 3:
            xyz = skel.position_index[j][np.argsort(list(skel.position_axes(j)))]
            channels[:, xyz] = (turn.apply(channels[:, xyz]) if j == 0 else channels[:, xyz]) * scale
    ends = tuple(None if e is None else e * scale for e in skel.end_sites)
    return ms.Motion(ms.Skeleton(skel.names, skel.parents, skel.offsets * scale, skel.channels, ends),
                     channels, motion.frame_time)


def test_z_up_turns_the_clip():
    walk = ms.demo_walk()
    assert ms.root.up_axis(z_up(walk, 0.01)).tolist() == [0.0, 0.0, 1.0]
    height = np.ptp(forward_kinematics(z_up(walk, 0.01)).positions[0, :, 2])
    assert height == pytest.approx(np.ptp(forward_kinematics(walk).positions[0, :, 1]) * 0.01)


UNITS = {"cm Y-up": lambda m: m, "m Z-up": lambda m: z_up(m, 0.01), "inch Z-up": lambda m: z_up(m, 1 / 2.54)}


def figure_rows(image: Image.Image) -> np.ndarray:
    """Rows with bone pixels (exactly the side colours: Pillow's lines are not anti-aliased)."""
    pixels = np.asarray(image).astype(int)
    bones = (np.abs(pixels[:, :, None] - np.array(list(COLOURS.values()))).sum(axis=-1) == 0).any(axis=-1)
    return np.flatnonzero(bones.any(axis=1))


@pytest.mark.parametrize("source", ["demo", "bandai"])
@pytest.mark.parametrize("units", list(UNITS))
def test_the_figure_fills_two_thirds_of_the_panel_and_the_floor_stays_below_the_horizon(source, units):
    clip = UNITS[units](ms.demo_walk() if source == "demo" else ms.read_bvh(bandai("walk_normal_001")))
    size = 480
    draw = render_frames(prepare_scenes([clip]), [units], size=size)
    horizon = Camera(1.0).horizon(size)
    fractions = []
    for f in range(0, clip.n_frames, 12):
        image = draw(f)
        rows = figure_rows(image)
        fractions.append((rows[-1] - rows[0] + 1) / size)
        pixels = np.asarray(image).astype(int)
        grid = (np.abs(pixels[:, :, None] - np.array(GRID_SHADES)).sum(axis=-1) == 0).any(axis=-1)
        assert not grid[:int(np.floor(horizon))].any(), f  # nothing of the floor behind the camera, flipped up
        assert grid[int(0.9 * size):].any(), f  # the floor runs to the bottom edge (clipped, not dropped)
    assert 0.60 <= np.median(fractions) <= 0.75
    assert 0.55 <= min(fractions) and max(fractions) <= 0.8


def test_each_panel_frames_its_own_figure_unless_same_scale():
    """A clip in metres beside one in centimetres: both fill two thirds of their panels; with
    same_scale the one in metres is a speck, as before."""
    walk = ms.demo_walk()
    skel = walk.skeleton
    channels = np.array(walk.channels)
    for j in range(skel.n_joints):
        channels[:, skel.position_index[j][skel.position_index[j] >= 0]] *= 0.01
    metres = ms.Motion(ms.Skeleton(skel.names, skel.parents, skel.offsets * 0.01, skel.channels,
                                   tuple(None if e is None else e * 0.01 for e in skel.end_sites)),
                       channels, walk.frame_time)
    scenes = prepare_scenes([walk, metres])
    size = 240

    def fractions(**settings) -> list[float]:
        image = np.asarray(render_frames(scenes, ["cm", "m"], size=size, **settings)(0))
        panels = [Image.fromarray(image[:, k * size:(k + 1) * size]) for k in range(2)]
        return [(rows[-1] - rows[0] + 1) / size if len(rows := figure_rows(panel)) else 0.0 for panel in panels]

    own = fractions()
    assert all(0.55 <= f <= 0.8 for f in own), own
    same = fractions(same_scale=True)
    assert same[0] == pytest.approx(own[0], abs=0.02) and same[1] < 0.05, same


def test_side_and_front_cameras_look_from_the_figure_s_side_and_front():
    """The demo walk faces +Z: the front camera sees the shoulders widest, the side camera the
    feet spread front to back; the command line offers the library's cameras."""
    walk = ms.demo_walk()
    scene = prepare_scenes([walk])[0]
    assert camera_azimuth(scene, "front") == pytest.approx(0.0, abs=10.0)
    assert abs(camera_azimuth(scene, "side")) == pytest.approx(90.0, abs=10.0)
    skel = walk.skeleton
    shoulders = [skel.index("LeftArm"), skel.index("RightArm")]
    widths = {}
    for camera in ("front", "side"):
        view = Camera(300.0, azimuth_deg=camera_azimuth(scene, camera))
        xy, _ = view.project(scene.positions[0, shoulders], scene.root[0], 480)
        widths[camera] = abs(xy[0, 0] - xy[1, 0])
    assert widths["front"] > 4 * widths["side"]
    commands = build_parser()._subparsers._group_actions[0].choices
    option = next(a for a in commands["render"]._actions if a.dest == "camera")
    assert tuple(option.choices) == CAMERAS


def test_render_takes_the_camera_and_scale_options(tmp_path, clips, capsys):
    paths = []
    for name, clip in zip(("a.bvh", "b.bvh"), clips[:2]):
        ms.write_bvh(clip, tmp_path / name)
        paths.append(str(tmp_path / name))
    out = tmp_path / "still.png"
    assert main(["render", *paths, "-o", str(out), "--camera", "side", "--same-scale"]) == 0
    with Image.open(out) as image:
        assert image.size == (960, 480)
    assert main(["render", *paths, "-o", str(tmp_path / "x.png"), "--camera", "top"]) == 2
    assert "invalid choice: 'top'" in capsys.readouterr().err


def test_the_bone_that_changed_most_wears_the_top_of_the_scale(tmp_path):
    neutral, proud = ms.demo_clips()
    skel = neutral.skeleton
    channels = neutral.channels.copy()
    channels[:, skel.rotation_index[skel.index("LeftForeArm")][0]] += 70.0  # the forearm, turned far away
    styled = neutral.with_channels(channels)
    clips = [neutral, proud, styled]
    scenes = prepare_scenes(clips)
    changed = compute_highlight("change", clips, scenes[-1])
    assert int(np.nanargmax(changed.values[0])) == skel.index("LeftForeArm")
    assert changed.high == pytest.approx(70.0, abs=1.0)
    size, frame = 480, 40
    path = tmp_path / "changed.png"
    render_preview(clips, path, size=size, highlight="change", start=frame / neutral.fps)
    with Image.open(path) as image:
        panel = np.asarray(image.convert("RGB")).astype(int)[:, 2 * size:]
    top = np.all(panel == HEAT[-1][1], axis=-1)
    rows, columns = np.nonzero(top[:int(0.85 * size)])  # above the legend
    assert rows.size > 40
    # where the forearm is, in the painter's camera: following the pelvis, aimed at mid-height
    scene = scenes[-1]
    height = figure_height(scenes)
    target = np.array([scene.root[frame, 0], scene.ground + height / 2, scene.root[frame, 2]])
    xy, _ = Camera(FOCAL * height / (2 * FILL)).project(
        scene.positions[frame, [skel.index("LeftForeArm"), skel.index("LeftHand")]], target, size)
    middle = xy.mean(axis=0)
    assert np.hypot(columns.mean() - middle[0], rows.mean() - middle[1]) < 0.02 * size
    # the legend's scale ends in the same colour
    legend = top[int(0.85 * size):]
    assert legend.any() and np.flatnonzero(legend.any(axis=0)).max() > 0.9 * size


def test_contacts_colour_the_feet_the_input_plants():
    walk = ms.read_bvh(bandai("walk_normal_001"))
    proud = ms.read_bvh(bandai("walk_proud_001"))
    styled = ms.StyleTransfer(feet="off", timing="keep").fit(walk, proud).transform(walk)
    clips = [walk, proud, styled]
    scene = prepare_scenes(clips)[-1]
    contacts = compute_highlight("contacts", clips, scene)
    feet = {p for points in scene.feet for p in points}
    measured = np.isfinite(contacts.values)
    assert set(np.flatnonzero(measured.any(axis=0))) == feet  # only the feet have values
    assert 0.2 < measured[:, scene.feet[0][0]].mean() < 0.8  # planted in part of the walk
    assert np.nanmax(contacts.values) > contacts.ticks[1][0]  # with the feet off, some planted foot slides


def test_render_a_part_and_a_still(tmp_path, clips):
    assert render_preview(list(clips), tmp_path / "part.gif", size=96, start=1.0, end=2.0) == 30
    render_preview(list(clips), tmp_path / "still.png", size=96, start=1.0, trail=1.0)
    with Image.open(tmp_path / "still.png") as image:
        still = np.asarray(image.convert("RGB"))
    draw = render_frames(prepare_scenes(list(clips)), ["clip 1", "clip 2", "clip 3"], size=96, trail=1.0,
                         frames=[range(30, 120), range(30, 150), range(30, 120)])
    assert np.array_equal(still, np.asarray(draw(0)))
    for bad in ({"start": -1.0}, {"start": 2.0, "end": 1.0}, {"start": 4.5}, {"trail": -1.0}):
        with pytest.raises(ms.SettingsError):
            render_preview(list(clips), tmp_path / "bad.mp4", **bad)
    assert not (tmp_path / "bad.mp4").exists()


def test_render_checks_its_settings_before_reading_a_clip(tmp_path, capsys):
    out = str(tmp_path / "p.mp4")
    assert main(["render", "missing.bvh", "gone.bvh", "-o", out, "--highlight", "change"]) == 2
    assert "INPUT REFERENCE OUTPUT" in capsys.readouterr().err
    assert main(["render", "missing.bvh", "-o", out, "--end", "-1"]) == 2
    assert "part to render" in capsys.readouterr().err


def test_the_command_line_offers_the_library_highlights():
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in ("render", "view"):
        option = next(a for a in commands[name]._actions if a.dest == "highlight")
        assert tuple(option.choices) == HIGHLIGHTS


def test_plot_rotvec_puts_the_output_on_the_reference_near_gimbal_lock(tmp_path):
    """LeftArm's middle Euler angle (ZXY) within 3° of 90°: the rotation-vector transfer matches the
    reference's Gaussian, and the rotvec plot draws the output's ellipses on the reference's."""
    def near_lock(style: str, seed: int) -> ms.Motion:
        clip = ms.demo_walk(style, 6.0, seed=seed)
        channels = clip.channels.copy()
        x = clip.skeleton.rotation_index[clip.skeleton.index("LeftArm")][1]
        channels[:, x] = 87.0 + 0.05 * (channels[:, x] - channels[:, x].mean())
        return clip.with_channels(channels)

    walk, proud = near_lock("neutral", 0), near_lock("proud", 1)
    paths = [tmp_path / f"{name}.bvh" for name in ("walk", "proud", "styled")]
    for path, clip in zip(paths, (walk, proud, ms.StyleTransfer(jitter="off",
                                                                timing="keep").fit(walk, proud).transform(walk))):
        ms.write_bvh(clip, path)
    png = tmp_path / "p.png"
    assert main(["plot", *map(str, paths), "--joint", "LeftArm", "--space", "rotvec", "-o", str(png)]) == 0
    from motionstyle.render.plot import plot_joint_stats

    drawn = plot_joint_stats(*(ms.read_bvh(p) for p in paths), "LeftArm", tmp_path / "q.png", space="rotvec")
    (ref_mean, ref_cov), (out_mean, out_cov), (_, in_cov) = (drawn[k] for k in ("reference", "output", "input"))
    assert np.linalg.norm(out_mean - ref_mean) < 0.02 * np.sqrt(np.trace(ref_cov))
    assert np.linalg.norm(out_cov - ref_cov) < 0.05 * np.linalg.norm(ref_cov)
    assert np.linalg.norm(in_cov - ref_cov) > 0.3 * np.linalg.norm(ref_cov)  # the input's were elsewhere
    with Image.open(png) as image:
        assert image.size == (1500, 950)


@pytest.mark.parametrize("args", [["--fps", "0"], ["--fps", "nan"], ["--start", "1e308"], ["--size", "100000"]])
def test_render_settings_out_of_range_are_one_line_errors(args, tmp_path):
    import subprocess
    import sys

    neutral, proud = ms.demo_clips()
    for name, clip in (("a.bvh", neutral), ("b.bvh", proud)):
        ms.write_bvh(clip, tmp_path / name)
    command = [sys.executable, "-m", "motionstyle", "render", str(tmp_path / "a.bvh"), str(tmp_path / "b.bvh"),
               "-o", str(tmp_path / "p.png"), *args]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "p.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bvh", "b.bvh"]  # no temporary left behind
