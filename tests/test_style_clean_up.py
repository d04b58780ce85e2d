"""Clean-ups that keep the style: feet planted by moving the root, the jitter bound on the fast band
only, the heading left out of what counts as style."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.evaluate import evaluate
from motionstyle.feet import FootCleanup
from motionstyle.model import fit_style_model
from motionstyle.spaces import JointLayout


def quiet(make):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return make()


def leg_columns(skeleton: ms.Skeleton, cleanup: FootCleanup) -> list[np.ndarray]:
    """Each leg's rotation channel columns (thigh, shin, foot)."""
    return [np.concatenate([skeleton.rotation_index[j] for j in (leg.thigh, leg.shin, leg.foot)])
            for leg in cleanup.legs_]


@pytest.mark.parametrize("style", ["proud", "old", "angry"])
def test_root_following_keeps_the_styled_stance_legs_bit_for_bit_and_the_stance_foot_still(style, neutral_walk):
    """With the IK for double support left out (a tolerance of a body height), the clean-up
    moves only the root: wherever a leg carries the body alone its rotations are the map's, bit
    for bit (the stance foot's stillness with the default tolerance: the next test). (A landing foot,
    while the other still carries the root, is lifted where the styled leg would put it under
    the floor, and a contact starts once the foot has touched for 0.05 s: the first frames of
    each are left out.)"""
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    mapped = np.array(quiet(lambda: ms.StyleTransfer(feet="off", timing="keep").fit(neutral_walk, reference)
                            .transform(neutral_walk)).channels)
    cleanup = FootCleanup(plant="root", tolerance=1.0).fit(neutral_walk)
    cleaned = mapped.copy()
    contacts = cleanup.cleaner()(np.asarray(neutral_walk.channels), cleaned)
    assert contacts.any(axis=0).all()
    single = contacts.sum(axis=1) == 1
    for k, columns in enumerate(leg_columns(neutral_walk.skeleton, cleanup)):
        planted = contacts[:, k]
        settled = planted & np.roll(planted, 1) & np.roll(planted, 2) & np.roll(planted, 3) & np.roll(planted, 4)
        alone = settled & single
        assert alone.sum() > 20
        assert np.array_equal(cleaned[alone][:, columns], mapped[alone][:, columns])
    assert not np.array_equal(cleaned, mapped)  # the root did move


@pytest.mark.parametrize("style", ["masculinity", "proud", "sad"])
def test_root_following_keeps_the_planted_feet_within_1e_3_body_heights(style, neutral_walk):
    """The default: what double support leaves beyond the tolerance goes to the IK, so a planted
    foot's lowest point moves less than 1e-3 body heights a frame (evaluate's sliding measure;
    the input's own feet slide about 0.03 body heights per second)."""
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    out = quiet(lambda: ms.StyleTransfer(timing="keep").fit(neutral_walk, reference).transform(neutral_walk))
    cleanup = FootCleanup().fit(neutral_walk)
    contacts = cleanup.contacts(neutral_walk)
    sliding, floor = cleanup.measure(out, contacts)
    sliding_in, _ = cleanup.measure(neutral_walk, contacts)
    assert sliding * neutral_walk.frame_time < 1e-3 * cleanup.body_height_ and sliding < 0.2 * sliding_in
    assert floor <= 1e-6


def test_a_standing_clip_keeps_its_feet_and_its_root_where_they_are(neutral_walk):
    rows = np.repeat(np.asarray(neutral_walk.channels)[15:16], 120, axis=0)
    skeleton = neutral_walk.skeleton
    for name in ("Spine", "Chest", "UpperArm_L", "UpperArm_R", "Head"):  # the upper body sways, the legs stand
        rows[:, skeleton.rotation_index[skeleton.index(name)]] += 8.0 * np.sin(np.arange(120) / 9.0)[:, None]
    standing = neutral_walk.with_channels(rows)
    proud = ms.read_bvh(bandai("walk_proud_001"))
    out = quiet(lambda: ms.StyleTransfer(timing="keep").fit(standing, proud).transform(standing))
    cleanup = FootCleanup().fit(standing)
    assert cleanup.contacts(standing).all()
    _, points = cleanup._points(cleanup._kinematics(), np.asarray(out.channels))
    assert np.abs(points - points[0]).max() < 1e-3 * cleanup.body_height_
    hips = skeleton.position_index[skeleton.index("Hips")]
    assert np.abs(out.channels[:, hips] - out.channels[0, hips]).max() < 1e-3 * cleanup.body_height_


def test_root_following_lets_the_styled_stride_set_the_path_and_says_so(neutral_walk):
    """A sad walk's short strides carry the root less far than the input's walk; ``--feet ik``
    keeps the input's path. evaluate reports both."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    root = evaluate(neutral_walk, sad,
                    quiet(lambda: ms.StyleTransfer(timing="keep").fit(neutral_walk, sad).transform(neutral_walk)))
    ik = evaluate(neutral_walk, sad, quiet(lambda: ms.StyleTransfer(feet="ik", timing="keep").fit(neutral_walk, sad)
                                           .transform(neutral_walk)))
    assert root.path_length_before == pytest.approx(ik.path_length_before)
    assert root.path_length < 0.9 * root.path_length_before and root.end_shift > 50.0
    assert ik.path_length == pytest.approx(ik.path_length_before) and ik.end_shift == pytest.approx(0.0, abs=1e-9)


def swinging_pair(seed: int = 3):
    """A joint swinging slowly with capture noise, and a reference swinging three times wider with
    less noise: the plain map scales the noise up threefold."""
    skeleton = chain_skeleton(3, "ZXY")
    rng = np.random.default_rng(seed)
    n = 900
    t = np.arange(n) / 30.0
    base = np.array(random_motion(skeleton, n_frames=n, seed=seed).channels)
    source, reference = base.copy(), base.copy()
    swing = np.stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.4 * t), np.sin(2 * np.pi * 0.3 * t)], 1)
    columns = skeleton.rotation_index[2]
    source[:, columns] = 8.0 * swing + rng.normal(scale=0.4, size=(n, 3))
    reference[:, columns] = 24.0 * swing + rng.normal(scale=0.2, size=(n, 3))
    return skeleton, ms.Motion(skeleton, source, 1 / 30), ms.Motion(skeleton, reference, 1 / 30)


def test_the_band_bound_keeps_more_of_a_slow_swing_than_the_whole_map_bound():
    skeleton, source, reference = swinging_pair()

    def angles(motion):
        return JointLayout.of(skeleton, ["J2"]).angles(motion.channels)[:, 0]

    def jitter(motion):
        return float(np.abs(np.diff(angles(motion), 2, axis=0)).mean())

    sources = max(jitter(source), jitter(reference))
    out = {mode: quiet(lambda mode=mode: ms.StyleTransfer(joints="J2", jitter=mode,
                                                          timing="keep").fit(source, reference)
                       .transform(source)) for mode in ("off", "bound", "band")}
    assert jitter(out["off"]) > 2.5 * sources
    for mode in ("bound", "band"):
        assert jitter(out[mode]) <= 1.05 * sources
    swing = {mode: float(angles(out[mode]).std(axis=0).mean() / angles(reference).std(axis=0).mean())
             for mode in out}
    assert swing["band"] > 1.15 * swing["bound"]


def test_the_band_split_gives_the_input_back_when_both_bands_are_mapped_by_the_identity(neutral_walk):
    proud = ms.read_bvh(bandai("walk_proud_001"))
    settings = {"space": "euler", "jitter": "band", "feet": "off", "root": "keep"}
    transfer = quiet(lambda: ms.StyleTransfer(**settings, timing="keep").fit(neutral_walk, proud))
    assert all(m.fast_excess is not None for m in transfer.maps_)
    identity = np.tile(np.eye(3), (len(transfer.maps_[0].layout.names), 1, 1))
    transfer.maps_ = [dataclasses.replace(m, matrix=identity, offset=np.zeros_like(m.offset),
                                          fast_excess=np.zeros_like(identity)) for m in transfer.maps_]
    back = np.asarray(transfer.transform(neutral_walk).channels) - np.asarray(neutral_walk.channels)
    assert np.abs((back + 180.0) % 360.0 - 180.0).max() < 1e-9  # the same rotations (unwrapped along time)


@pytest.mark.parametrize("settings", [{"jitter": "band"}, {"jitter": "band", "root": "tilt"}])
def test_the_band_bound_gives_the_same_bits_in_memory_on_files_frame_by_frame_and_from_a_model(
        settings, neutral_walk, tmp_path):
    from motionstyle.model import load_style_model, save_style_model
    from motionstyle.pipeline import transfer_file

    proud = ms.read_bvh(bandai("walk_proud_001"))
    transfer = quiet(lambda: ms.StyleTransfer(**settings, timing="keep").fit(neutral_walk, proud))
    whole = transfer.transform(neutral_walk)
    restyle = transfer.restyler()
    rows = np.asarray(neutral_walk.channels)
    frames = np.vstack([restyle(rows[f:f + 1], np.empty((1, rows.shape[1])))[0] for f in range(len(rows))])
    assert np.array_equal(frames, whole.channels)
    ms.write_bvh(neutral_walk, tmp_path / "walk.bvh")
    ms.write_bvh(proud, tmp_path / "proud.bvh")
    parts = [(ms.StyleTransfer(**settings, timing="keep"), ms.read_bvh(tmp_path / "proud.bvh"))]
    quiet(lambda: transfer_file(tmp_path / "walk.bvh", parts, tmp_path / "out.bvh", chunk_frames=7,
                                precision="shortest"))
    assert np.allclose(ms.read_bvh(tmp_path / "out.bvh").channels, whole.channels, atol=1e-5)
    save_style_model(fit_style_model([proud]), tmp_path / "proud.style")
    model = load_style_model(tmp_path / "proud.style")
    from_model = quiet(lambda: ms.StyleTransfer(**settings,
                                                timing="keep").fit(neutral_walk, model).transform(neutral_walk))
    np.testing.assert_allclose(from_model.channels, whole.channels, atol=1e-9)


def turned_around(motion: ms.Motion) -> ms.Motion:
    """The same take walking the other way: the root turned 180° about the up axis (Y)."""
    skeleton = motion.skeleton
    rows = np.array(motion.channels)
    hips = skeleton.index("Hips")
    order = skeleton.rotation_order(hips)
    columns = skeleton.rotation_index[hips]
    turned = Rotation.from_euler("Y", 180, degrees=True) * Rotation.from_euler(order, rows[:, columns], degrees=True)
    rows[:, columns] = turned.as_euler(order, degrees=True)
    position = skeleton.position_index[hips]
    rows[:, position[[0, 2]]] *= -1.0
    return motion.with_channels(rows)


def test_takes_walking_opposite_ways_pool_into_one_style_model(tmp_path):
    first = ms.read_bvh(bandai("walk_tired_001"))
    model = fit_style_model([first, turned_around(first)], ["there", "back"])  # refused: "Hips 180° apart"
    assert model.n_frames == 2 * first.n_frames
    with pytest.warns(ms.MotionStyleWarning, match=r"Chest \d+° apart"):  # what does disagree is still found
        fit_style_model([first, turned_around(ms.read_bvh(bandai("walk_proud_001")))], ["tired", "proud"],
                        disagreeing="warn")


def test_evaluate_leaves_the_heading_out_of_the_style_distance(neutral_walk):
    proud = ms.read_bvh(bandai("walk_proud_001"))
    out = quiet(lambda: ms.StyleTransfer(timing="keep").fit(neutral_walk, proud).transform(neutral_walk))
    same, back = evaluate(neutral_walk, proud, out), evaluate(neutral_walk, turned_around(proud), out)
    hips = same.joints.index("Hips")
    assert back.style_distance[hips] == pytest.approx(same.style_distance[hips], abs=0.5)
    assert back.summary()["style_distance"] == pytest.approx(same.summary()["style_distance"], abs=0.1)


def test_a_refused_pooling_names_the_command_line_option_on_the_command_line(tmp_path):
    paths = [bandai("walk_proud_001"), bandai("walk_proud_002")]
    command = [sys.executable, "-m", "motionstyle", "fit", *map(str, paths), "-o", str(tmp_path / "p.style")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 2 and "--pool-anyway" in done.stderr and "disagreeing=" not in done.stderr
    with pytest.raises(ms.ModelError, match="disagreeing='warn'"):
        fit_style_model([ms.read_bvh(p) for p in paths])
