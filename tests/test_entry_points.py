"""Every entry point (library, file pipeline, CLI, stream) runs the same fitting path: same checks
before any file is read, same warnings, same errors, same output."""

from __future__ import annotations

import inspect
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import build_parser, main
from motionstyle.evaluate import evaluate
from motionstyle.io.bvh import parse_motion_lines
from motionstyle.model import fit_style_model
from motionstyle.pipeline import transfer_file
from motionstyle.render.plot import joint_samples
from motionstyle.rotations import reorder_euler_deg
from motionstyle.stream import OnlineStyleStream, StyleStream, run_line_stream


def flipped_clip() -> tuple[ms.Motion, ms.Motion]:
    """A clip with single-frame Euler flips (same rotations, other triples) and a reference."""
    skel = chain_skeleton(3, "ZXY")
    clean = random_motion(skel, seed=30, scale=15)
    values = np.array(clean.channels)
    cols = skel.rotation_index[1]
    frames = np.arange(20, 200, 37)
    a, b, c = values[:, cols].T.copy()
    values[frames, cols[0]], values[frames, cols[1]], values[frames, cols[2]] = (
        a[frames] + 180, 180 - b[frames], c[frames] + 180)
    return clean.with_channels(values), random_motion(skel, seed=31, scale=25)


def warning_texts(fn) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn()
    return sorted(str(w.message) for w in caught if issubclass(w.category, ms.MotionStyleWarning))


def test_cli_transfer_warns_exactly_as_the_library(tmp_path, capsys):
    clip, reference = flipped_clip()
    ms.write_bvh(clip, tmp_path / "in.bvh")
    ms.write_bvh(reference, tmp_path / "ref.bvh")
    library = warning_texts(lambda: ms.StyleTransfer(space="euler", timing="keep").fit(clip, reference))
    assert any("Euler flips" in w for w in library)
    assert main(["transfer", "--timing", "keep",
                 str(tmp_path / "in.bvh"), "--style", str(tmp_path / "ref.bvh"), "--space", "euler",
                 "-o", str(tmp_path / "out.bvh")]) == 0
    cli = sorted(line.removeprefix("motionstyle: warning: ") for line in capsys.readouterr().err.splitlines()
                 if line.startswith("motionstyle: warning: "))
    assert cli == library


@pytest.mark.parametrize("bad", [{"space": "rotvek"}, {"method": "pca"}, {"root": "tilted"}, {"strength": 2},
                                 {"strength": "upper-body"}, {"min_variance": 0}, {"up": [0, 0, 0]}])
def test_every_bad_setting_fails_before_any_file_is_read(tmp_path, bad):
    missing = tmp_path / "missing.bvh"  # reading it would be a BvhError; a SettingsError proves it was not read
    settings = ms.StyleTransfer(**bad, timing="keep")
    with pytest.raises(ms.SettingsError):
        transfer_file(missing, [(settings, ms.BvhSource(missing))], tmp_path / "out.bvh")
    with pytest.raises(ms.SettingsError):
        settings.fit(ms.BvhSource(missing), ms.BvhSource(missing))
    with pytest.raises(ms.SettingsError):
        ms.PartsTransfer([settings]).fit(ms.BvhSource(missing), [ms.BvhSource(missing)])
    with pytest.raises(ms.SettingsError):
        OnlineStyleStream(ms.BvhSource(missing), chain_skeleton(3), settings)


def test_cli_bad_strength_is_reported_before_reading(tmp_path, capsys):
    code = main(["transfer", str(tmp_path / "missing.bvh"), "--style", str(tmp_path / "missing.style"),
                 "--strength", "2", "-o", str(tmp_path / "out.bvh")])
    assert code == 2 and "argument --strength: must be a number from 0 to 1, got 2.0" in capsys.readouterr().err


def test_two_parts_cannot_both_own_the_root(tmp_path, neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    parts = [(ms.StyleTransfer("upper-body", root="full", timing="keep"), reference),
             (ms.StyleTransfer("lower-body", root="tilt", timing="keep"), reference)]
    with pytest.raises(ms.SettingsError, match="only one part may own it"):
        transfer_file(bandai("walk_normal_001"), parts, tmp_path / "out.bvh")
    with pytest.raises(ms.SettingsError, match="only one part may own it"):
        ms.PartsTransfer([t for t, _ in parts]).fit(neutral_walk, [reference, reference])
    assert not (tmp_path / "out.bvh").exists()


def test_of_parts_that_all_tilt_the_pelvis_the_one_with_the_legs_does(neutral_walk):
    """Every part has the default root="tilt": the pelvis is tilted once, by the lower body's style."""
    proud, tired = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("walk_tired_001"))
    parts = ms.PartsTransfer([ms.StyleTransfer("upper-body", feet="off",
                                               timing="keep"), ms.StyleTransfer("lower-body", feet="off",
                                                                                                          timing="keep")])
    assert parts.root_owner(neutral_walk.skeleton) == 1
    both = parts.fit(neutral_walk, [proud, tired]).transform(neutral_walk)
    assert parts.parts_[0].tilt_ is None and parts.parts_[1].tilt_ is not None
    upper = ms.StyleTransfer("upper-body", root="keep", feet="off",
                             timing="keep").fit(neutral_walk, proud).transform(neutral_walk)
    lower = ms.StyleTransfer("lower-body", feet="off", timing="keep").fit(neutral_walk, tired).transform(upper)
    assert np.array_equal(both.channels, lower.channels)


def test_overlapping_parts_are_refused_by_the_library(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    parts = ms.PartsTransfer([ms.StyleTransfer("all", timing="keep"), ms.StyleTransfer("left-arm", timing="keep")])
    with pytest.raises(ms.SettingsError, match="selected by style parts 1 and 2"):
        parts.fit(neutral_walk, [reference, reference])


def test_parts_transfer_equals_parts_applied_one_after_another(neutral_walk):
    proud, tired = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("walk_tired_001"))
    # the maps alone: the foot clean-up looks at the original input (tests/test_feet.py)
    parts = ms.PartsTransfer([ms.StyleTransfer("upper-body", root="tilt", feet="off", timing="keep"),
                              ms.StyleTransfer("lower-body", root="keep", feet="off", timing="keep")])
    both = parts.fit(neutral_walk, [proud, tired]).transform(neutral_walk)
    upper = ms.StyleTransfer("upper-body", root="tilt", feet="off",
                             timing="keep").fit(neutral_walk, proud).transform(neutral_walk)
    lower = ms.StyleTransfer("lower-body", root="keep", feet="off", timing="keep")
    lower = lower.fit(neutral_walk, tired).transform(upper)
    # the thighs take the tilted pelvis's swing after every part's map (motionstyle.sway.LegsUnderPelvis):
    # applied one after another, the second part maps thighs the first has turned already
    skeleton = neutral_walk.skeleton
    thighs = skeleton.rotation_index[[skeleton.index("UpperLeg_L"), skeleton.index("UpperLeg_R")]].reshape(-1)
    rest = np.setdiff1d(np.arange(skeleton.n_channels), thighs)
    assert np.array_equal(both.channels[:, rest], lower.channels[:, rest])
    assert not np.array_equal(both.channels[:, thighs], lower.channels[:, thighs])


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
def test_online_stream_never_fits_the_callers_transfer():
    skel = chain_skeleton(3)
    clip, reference = random_motion(skel, seed=1), random_motion(skel, seed=2, scale=30)
    settings = ms.StyleTransfer(space="euler", timing="keep")
    stream = OnlineStyleStream(reference, skel, settings, warmup=20)
    for frame in clip.channels:
        stream.process(frame)
    assert not hasattr(settings, "maps_") and stream.transfer_ is not settings
    assert stream.transfer_.get_params() == settings.get_params()


def test_style_model_refuses_an_unknown_space():
    model = fit_style_model([random_motion(chain_skeleton(3))])
    for bad in ("bogus", "Rotvec", ""):
        with pytest.raises(ms.SettingsError, match="no .* statistics"):
            model.stats(bad)
        with pytest.raises(ms.SettingsError):
            model.space(bad)
    assert model.stats("rotvec").names == model.joints


def test_plot_puts_the_reference_in_the_inputs_rotation_order():
    skel = chain_skeleton(3, "ZXY")
    clip = random_motion(skel, seed=3, scale=20)
    other = chain_skeleton(3, "XYZ")  # same rotations, written in another order
    values = np.array(clip.channels)
    for j in range(1, 3):
        cols = skel.rotation_index[j]
        values[:, cols] = reorder_euler_deg(values[:, cols], "ZXY", "XYZ")
    reordered = ms.Motion(other, values, clip.frame_time)
    samples = joint_samples((clip, reordered, clip), "J1", "euler")
    np.testing.assert_allclose(samples["reference"], samples["input"], atol=1e-9)
    rotvec = joint_samples((clip, reordered, clip), "J1", "rotvec")
    np.testing.assert_allclose(rotvec["reference"], rotvec["input"], atol=1e-9)


def test_rotvec_plot_of_a_near_gimbal_lock_joint_shows_the_output_on_the_reference(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    styled = ms.StyleTransfer(jitter="off", timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
    samples = joint_samples((neutral_walk, reference, styled), "Spine", "rotvec")
    out, ref = ms.Gaussians.from_samples(samples["output"][:, None], ("Spine",)), \
        ms.Gaussians.from_samples(samples["reference"][:, None], ("Spine",))
    assert ms.gaussian_w2(out.mean, out.cov, ref.mean, ref.cov)[0] < 1e-3


def test_one_argument_order_everywhere():
    assert list(inspect.signature(evaluate).parameters)[:3] == ["input_motion", "reference", "output"]
    from motionstyle.render.plot import plot_joint_stats

    assert list(inspect.signature(plot_joint_stats).parameters)[:3] == ["input_motion", "reference", "output"]
    commands = build_parser()._subparsers._group_actions[0].choices
    assert [a.dest for a in commands["evaluate"]._actions if not a.option_strings][:3] == ["input", "reference",
                                                                                          "output"]
    assert [a.dest for a in commands["plot"]._actions if not a.option_strings][:3] == ["input", "reference", "output"]
    for name in ("evaluate", "plot", "render", "view"):
        assert "INPUT REFERENCE OUTPUT" in " ".join(commands[name].format_help().split()), name


def test_deep_params_reach_the_parts_and_a_clone_shares_nothing():
    """get_params(deep=True) lists the parts' settings as parts__0__joints (scikit-learn's
    nesting; deep was ignored) and set_params takes them; a clone's joint map and parts are its
    own (they were the original's objects)."""
    joint_map = {"Chest": "Spine2"}
    transfer = ms.StyleTransfer("upper-body", joint_map=joint_map)
    twin = transfer.clone()
    assert twin.joint_map == joint_map and twin.joint_map is not joint_map
    parts = ms.PartsTransfer([ms.StyleTransfer("upper-body"), ms.StyleTransfer("lower-body", strength=0.5)])
    deep = parts.get_params(deep=True)
    assert deep["parts__1__strength"] == 0.5 and deep["parts__0__joints"] == "upper-body"
    assert "parts__0__joints" not in parts.get_params(deep=False)
    assert parts.set_params(parts__1__strength=0.25) is parts and parts.parts[1].strength == 0.25
    with pytest.raises(ms.SettingsError, match="unknown setting 'parts__2__strength'"):
        parts.set_params(parts__2__strength=1.0)
    copy = parts.clone()
    settings = {key: value for key, value in parts.get_params(deep=True).items() if key != "parts"}
    assert copy.parts[0] is not parts.parts[0]
    assert {key: value for key, value in copy.get_params(deep=True).items() if key != "parts"} == settings


def test_scikit_learn_clone_and_params():
    sklearn_base = pytest.importorskip("sklearn.base")
    transfer = ms.StyleTransfer("upper-body", method="paper", strength=0.5, timing="keep")
    copy = sklearn_base.clone(transfer)
    assert copy is not transfer and copy.get_params() == transfer.get_params()
    assert transfer.get_params(deep=True)["method"] == "paper"
    assert transfer.set_params(method="mk", space="euler") is transfer and transfer.method == "mk"
    with pytest.raises(ms.SettingsError, match="unknown setting"):
        transfer.set_params(colour="red")
    parts = sklearn_base.clone(ms.PartsTransfer([ms.StyleTransfer("upper-body", timing="keep"),
                                                 ms.StyleTransfer("lower-body", timing="keep")]))
    assert [p.joints for p in parts.parts] == ["upper-body", "lower-body"]
    neutral, proud = ms.demo_clips()
    fitted = ms.StyleTransfer(timing="keep").fit(neutral, proud)
    assert not hasattr(sklearn_base.clone(fitted), "maps_")  # fitted attributes end in _ and are not cloned
    assert all(name.endswith("_") for name in vars(fitted) if name not in fitted.get_params())


SETTINGS = [dict(space=space, root=root, strength=strength)
            for space in ("euler", "rotvec") for root in ("keep", "tilt") for strength in (1.0, 0.5)]


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # Spine near gimbal lock, Hand_R still
@pytest.mark.parametrize("settings", SETTINGS, ids=lambda s: "-".join(map(str, s.values())))
def test_stream_equals_transform_bit_for_bit_in_every_setting(neutral_walk, settings):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    transfer = ms.StyleTransfer(**settings, timing="keep").fit(neutral_walk, reference)
    stream = StyleStream(transfer)
    frames = np.array([stream.process(f) for f in neutral_walk.channels])
    assert np.array_equal(frames, transfer.transform(neutral_walk).channels)


@pytest.mark.parametrize("settings", [SETTINGS[0], SETTINGS[-1]], ids=["euler-keep-1", "rotvec-tilt-0.5"])
def test_cli_stream_lines_equal_cli_transfer(tmp_path, settings):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    options = ["--space", settings["space"], "--root", settings["root"], "--strength", str(settings["strength"])]
    assert main(["transfer", "--timing", "keep", "--precision", "shortest",
                 str(src), "--style", str(ref), "-o", str(tmp_path / "out.bvh"), *options]) == 0
    lines = src.read_bytes().split(b"Frame Time:")[1].split(b"\n", 1)[1]
    proc = subprocess.run([sys.executable, "-m", "motionstyle", "stream", "--style", str(ref), "--skeleton", str(src),
                           *options], input=lines, capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    written = (tmp_path / "out.bvh").read_bytes().split(b"Frame Time:")[1].split(b"\n", 1)[1]
    # the same values, bit for bit (the file spells the values left alone as the input does)
    n = ms.read_bvh(src).skeleton.n_channels
    streamed, styled = parse_motion_lines(proc.stdout, n), parse_motion_lines(written, n)
    assert np.array_equal(streamed.view(np.int64), styled.view(np.int64))


def test_stream_of_parts_equals_transfer_of_parts(neutral_walk):
    import io

    proud, tired = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("walk_tired_001"))
    parts = ms.PartsTransfer([ms.StyleTransfer("upper-body", timing="keep"),
                              ms.StyleTransfer("lower-body", space="euler", timing="keep")])
    parts.fit(neutral_walk, [proud, tired])
    text = bandai("walk_normal_001").read_bytes().split(b"Frame Time:")[1].split(b"\n", 1)[1]
    sink = io.BytesIO()
    run_line_stream(StyleStream(parts), io.BytesIO(text), sink)
    values = np.array([np.array(line.split(), float) for line in sink.getvalue().splitlines()])
    assert np.array_equal(values, parts.transform(neutral_walk).channels)


def test_bounded_memory_file_source_equals_memory_with_tilt(tmp_path, neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    source = ms.BvhSource(bandai("walk_normal_001"), chunk_frames=16, cache_bytes=0)  # never kept in memory
    from_file = ms.StyleTransfer(root="tilt", timing="keep").fit(source, ms.BvhSource(bandai("walk_proud_001"),
                                                                                      cache_bytes=0))
    in_memory = ms.StyleTransfer(root="tilt", timing="keep").fit(neutral_walk, reference)
    np.testing.assert_allclose(from_file.tilt_.source.cov, in_memory.tilt_.source.cov, rtol=1e-9, atol=1e-12)
    chunks = list(from_file.transform_chunks(source.chunks()))
    np.testing.assert_allclose(np.concatenate(chunks), in_memory.transform(neutral_walk).channels, atol=1e-9)


def test_no_clip_of_the_shared_data_is_taken_for_the_other_content():
    """Content-mismatch thresholds against every real clip: every walk travels faster than a
    standing clip may, every bye stands slower than a locomotion must (no false alarm on any
    walk -> walk or bye -> bye pair)."""
    from conftest import all_bandai_files

    from motionstyle.posture import LOCOMOTION, STANDING
    from motionstyle.root import root_speed, up_axis

    files = all_bandai_files()
    if not files:
        pytest.skip("real test data not found (the shared test data: ../shared/data, see its README)")
    speeds = {}
    for path in files:
        clip = ms.read_bvh(path)
        speeds[path.name] = root_speed(clip.skeleton, clip.chunks(), clip.frame_time, up_axis(clip))
    walks = [v for k, v in speeds.items() if "_walk" in k]
    byes = [v for k, v in speeds.items() if "_bye_" in k]
    assert len(walks) == 60 and len(byes) == 15
    assert min(walks) > STANDING and max(byes) < LOCOMOTION
    assert sum(v <= STANDING for v in byes) >= 10 and sum(v >= LOCOMOTION for v in walks) >= 55


def test_a_gesture_style_on_a_walk_is_warned_with_the_measured_reason(neutral_walk, tmp_path, capsys):
    bye = ms.read_bvh(bandai("bye_proud_001"))
    messages = warning_texts(lambda: ms.StyleTransfer(joints="upper-body", timing="keep").fit(neutral_walk, bye))
    assert any("different content" in m and "body heights/s" in m for m in messages)
    assert not any("different content" in m for m in warning_texts(
        lambda: ms.StyleTransfer(timing="keep").fit(neutral_walk, ms.read_bvh(bandai("walk_proud_001")))))
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", str(bandai("bye_proud_001")),
                 "--joints", "upper-body", "-o", str(tmp_path / "out.bvh")]) == 0
    assert "different content" in capsys.readouterr().err
