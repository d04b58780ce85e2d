"""Maps (paper, mk, diagonal), spaces (euler, rotvec), strength, pelvis tilt, style models, evaluation."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.maps import MAPS, mk_map, paper_map
from motionstyle.model import ModelError, fit_style_model, load_style_model, save_style_model
from motionstyle.rotations import euler_flip_frames, euler_to_quat, log_map_deg, swing_twist

pytestmark = pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")


def gaussian(seed: int, scale, shift) -> ms.Gaussians:
    rng = np.random.default_rng(seed)
    x = (rng.normal(size=(4000, 2, 3)) * scale) @ Rotation.random(random_state=seed).as_matrix() + shift
    return ms.Gaussians.from_samples(x, ("A", "B")), x


def joint_quats(motion: ms.Motion, names) -> np.ndarray:
    skel = motion.skeleton
    joints = [skel.index(n) for n in names]
    return euler_to_quat(motion.channels[:, skel.rotation_index[joints]], tuple(skel.rotation_order(j) for j in joints))


def output_stats(transfer: ms.StyleTransfer, styled: ms.Motion) -> ms.Gaussians:
    """The output's statistics in the transfer's own space (rotvec about the reference anchor)."""
    if transfer.space == "euler":
        skel = styled.skeleton
        cols = skel.rotation_index[[skel.index(n) for n in transfer.joints_]]
        return ms.Gaussians.from_samples(styled.channels[:, cols], transfer.joints_)
    tangent = log_map_deg(transfer.reference_space_.anchor_, joint_quats(styled, transfer.joints_))
    return ms.Gaussians.from_samples(tangent, transfer.joints_)


@pytest.mark.parametrize("method", list(MAPS))
def test_every_map_hits_the_reference_gaussian(method):
    source, x = gaussian(1, [3.0, 7.0, 1.5], 10)
    reference, _ = gaussian(2, [9.0, 2.0, 4.0], -30)
    matrix, offset = MAPS[method](source, reference)
    mapped = ms.Gaussians.from_samples(np.einsum("jab,fjb->fja", matrix, x) + offset, ("A", "B"))
    np.testing.assert_allclose(mapped.mean, reference.mean, atol=1e-9)
    if method == "diagonal":  # matches variances only
        np.testing.assert_allclose(np.diagonal(mapped.cov, axis1=1, axis2=2),
                                   np.diagonal(reference.cov, axis1=1, axis2=2), rtol=1e-9)
        assert np.abs(mapped.cov - reference.cov).max() > 0.1
    else:
        np.testing.assert_allclose(mapped.cov, reference.cov, rtol=1e-9, atol=1e-9)


def test_mk_has_the_least_displacement_of_all_maps_to_the_reference_gaussian():
    source, x = gaussian(3, [4.0, 8.0, 2.0], 0)
    reference, _ = gaussian(4, [6.0, 3.0, 5.0], 5)

    def displacement(matrix, offset):
        return float(np.mean(np.sum((np.einsum("jab,fjb->fja", matrix, x) + offset - x) ** 2, axis=-1)))

    best = displacement(*mk_map(source, reference))
    assert best < displacement(*paper_map(source, reference))
    # every valid map is C_ref^½ R C_in^-½ for an orthogonal R; try many random R
    from motionstyle.stats import sqrtm_psd

    root_ref, inv_root_in = sqrtm_psd(reference.cov), np.linalg.inv(sqrtm_psd(source.cov))
    for seed in range(50):
        rot = Rotation.random(2, random_state=seed).as_matrix()
        matrix = root_ref @ rot @ inv_root_in
        offset = reference.mean - np.einsum("jab,jb->ja", matrix, source.mean)
        np.testing.assert_allclose(matrix @ source.cov @ matrix.transpose(0, 2, 1), reference.cov, atol=1e-8)
        assert best <= displacement(matrix, offset) + 1e-9
    matrix, _ = mk_map(source, reference)
    np.testing.assert_allclose(matrix, matrix.transpose(0, 2, 1), atol=1e-12)
    assert np.linalg.eigvalsh(matrix).min() > 0  # symmetric positive definite
    same, _ = mk_map(source, source)
    np.testing.assert_allclose(same, np.broadcast_to(np.eye(3), same.shape), atol=1e-9)


@pytest.mark.parametrize("method", ["paper", "mk"])
@pytest.mark.parametrize("space", ["euler", "rotvec"])
def test_real_walk_output_matches_reference_in_each_space(method, space, neutral_walk):
    reference = ms.read_bvh(bandai("walk_happy_001"))
    # the map alone: no clean-up, no jitter bound, and no pelvis step turning the thigh after it
    transfer = ms.StyleTransfer(method=method, space=space, joints="Chest,Neck,Head,UpperArm_L,UpperLeg_R", feet="off",
                                jitter="off", timing="keep", root="keep")
    styled = transfer.fit(neutral_walk, reference).transform(neutral_walk)
    out, ref = output_stats(transfer, styled), transfer.reference_stats_
    np.testing.assert_allclose(out.mean, ref.mean, atol=1e-6)
    np.testing.assert_allclose(out.cov, ref.cov, rtol=1e-6, atol=1e-6)


def test_rotvec_gives_the_same_style_whatever_the_rotation_order():
    skel = chain_skeleton(4, "ZXY")
    source, reference = random_motion(skel, seed=20, scale=25), random_motion(skel, seed=21, scale=35)
    results = []
    for order in ORDERS:
        other = chain_skeleton(4, ("ZXY",) + (order,) * 3)
        values = np.array(source.channels)
        for j in range(1, 4):
            cols = skel.rotation_index[j]
            values[:, cols] = Rotation.from_euler("ZXY", source.channels[:, cols], degrees=True).as_euler(
                order, degrees=True
            )
        clip = ms.Motion(other, values, source.frame_time)
        styled = ms.StyleTransfer(space="rotvec", timing="keep").fit(clip, reference).transform(clip)
        results.append(joint_quats(styled, ["J1", "J2", "J3"]))
    for quats in results[1:]:
        dots = np.abs(np.sum(quats * results[0], axis=-1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_strength_zero_is_the_input_one_is_the_transfer_half_is_halfway(neutral_walk):
    reference = ms.read_bvh(bandai("walk_giant_001"))
    full = ms.StyleTransfer(feet="off", timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
    one = ms.StyleTransfer(strength=1.0, feet="off", timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
    assert np.array_equal(one.channels, full.channels)
    for nothing in (0, "upper-body=0,lower-body=0"):
        for timing in ("keep", "cadence"):  # not a tempo-only transfer either
            with pytest.raises(ms.SettingsError, match="strength 0 on every selected joint: no joint would change, "
                               "and a clip's timing is not transferred without its style"):
                ms.StyleTransfer(strength=nothing, timing=timing).fit(neutral_walk, reference)
    with pytest.raises(ms.SettingsError, match="strength 0 on every selected joint"):  # before any data is read
        ms.StyleTransfer(strength=0).check_params()
    done = subprocess.run([sys.executable, "-m", "motionstyle", "transfer", "missing.bvh", "--style", "missing.bvh",
                           "--strength", "0", "-o", "out.bvh"], capture_output=True, text=True)
    assert done.returncode == 2 and "strength 0 on every selected joint" in done.stderr, done.stderr
    names = ["Chest", "UpperLeg_L", "LowerArm_R"]
    # the blend alone (the pelvis step turns the thigh after it: motionstyle.sway.LegsUnderPelvis)
    full = ms.StyleTransfer(feet="off", timing="keep", root="keep").fit(neutral_walk, reference).transform(neutral_walk)
    half = ms.StyleTransfer(strength=0.5, joints=",".join(names), feet="off", timing="keep",
                            root="keep").fit(neutral_walk, reference)
    half = half.transform(neutral_walk)
    q_in, q_full, q_half = (joint_quats(m, names) for m in (neutral_walk, full, half))
    def angle(a, b):
        return 2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(a * b, -1)), 0, 1)))

    np.testing.assert_allclose(angle(q_in, q_half), angle(q_in, q_full) / 2, atol=1e-6)
    np.testing.assert_allclose(angle(q_half, q_full), angle(q_in, q_full) / 2, atol=1e-6)
    partial = ms.StyleTransfer(strength="upper-body=1,lower-body=0", root="keep",
                               timing="keep").fit(neutral_walk, reference)
    styled = partial.transform(neutral_walk)
    legs = [j for j in ms.BodyGroups.from_skeleton(neutral_walk.skeleton).groups["lower-body"]]
    cols = neutral_walk.skeleton.rotation_index[legs].ravel()
    assert np.array_equal(styled.channels[:, cols], neutral_walk.channels[:, cols])
    with pytest.raises(ms.SettingsError, match="strength must be a number from 0 to 1"):
        ms.StyleTransfer(strength=1.5, timing="keep").fit(neutral_walk, reference)


def test_root_tilt_keeps_the_paths_heading_and_moves_the_tilt(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    transfer = ms.StyleTransfer(root="tilt", feet="off", timing="keep").fit(neutral_walk, reference)
    styled = transfer.transform(neutral_walk)
    up = transfer.up_
    np.testing.assert_array_equal(up, [0, 1, 0])
    q_in, q_out = (joint_quats(m, ["Hips"])[:, 0] for m in (neutral_walk, styled))
    heading_in, tilt_in = swing_twist(q_in, up)
    heading_out, tilt_out = swing_twist(q_out, up)
    turn = np.degrees(2 * np.arctan2(heading_out[:, :3] @ up, heading_out[:, 3])
                      - 2 * np.arctan2(heading_in[:, :3] @ up, heading_in[:, 3]))
    turn = (turn + 180.0) % 360.0 - 180.0
    assert abs(turn.mean()) < 0.5 and np.abs(turn).max() < 10.0  # only the sway within each stride changed
    assert transfer.sway_ is not None and transfer.sway_.scale < 0.9
    assert np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(tilt_in * tilt_out, -1)), 0, 1))).mean() > 1.0
    positions = neutral_walk.skeleton.position_index[1]
    assert np.array_equal(styled.channels[:, positions], neutral_walk.channels[:, positions])


def test_flips_and_gimbal_swaps_are_detected_and_vanish_in_rotvec():
    skel = chain_skeleton(3, "ZXY")
    clean = random_motion(skel, seed=30, scale=15)
    reference = random_motion(skel, seed=31, scale=25)
    values = np.array(clean.channels)
    cols = skel.rotation_index[1]
    a, b, c = values[:, cols].T.copy()
    frames = np.arange(20, 200, 37)
    values[frames, cols[0]], values[frames, cols[1]], values[frames, cols[2]] = (
        a[frames] + 180, 180 - b[frames], c[frames] + 180)  # the same rotations, other triples
    flipped = clean.with_channels(values)
    np.testing.assert_allclose(
        np.abs(np.sum(joint_quats(flipped, ["J1"]) * joint_quats(clean, ["J1"]), -1)), 1, atol=1e-12
    )
    found = euler_flip_frames(flipped.rotations_deg([1, 2]), ("ZXY", "ZXY"))
    assert set(np.flatnonzero(found[:, 0])) >= set(frames) and not found[:, 1].any()
    assert not euler_flip_frames(clean.rotations_deg([1, 2]), ("ZXY", "ZXY")).any()
    euler_clean = ms.StyleTransfer(space="euler", timing="keep").fit(clean, reference).source_stats_.cov[0]
    euler_flipped = ms.StyleTransfer(space="euler", timing="keep").fit(flipped, reference).source_stats_.cov[0]
    assert np.trace(euler_flipped) > 5 * np.trace(euler_clean)  # Euler statistics inflated by the flips
    q_clean = joint_quats(ms.StyleTransfer(timing="keep").fit(clean, reference).transform(clean), ["J1"])
    q_flipped = joint_quats(ms.StyleTransfer(timing="keep").fit(flipped, reference).transform(flipped), ["J1"])
    np.testing.assert_allclose(np.abs(np.sum(q_clean * q_flipped, -1)), 1.0, atol=1e-9)


def test_style_model_round_trip_and_pooling(tmp_path, neutral_walk):
    clips = [ms.read_bvh(bandai("walk_angry_001")), ms.read_bvh(bandai("walk_angry_002"))]  # takes that agree
    model = fit_style_model(clips, ["a.bvh", "b.bvh"])
    assert model.n_frames == sum(c.n_frames for c in clips)
    save_style_model(model, tmp_path / "proud.style")
    loaded = load_style_model(tmp_path / "proud.style")
    assert loaded.joints == model.joints and loaded.sources == ("a.bvh", "b.bvh")
    for space in ("euler", "rotvec"):
        a, b = model.stats(space), loaded.stats(space)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.cov, b.cov)
        from_model = ms.StyleTransfer(space=space, timing="keep").fit(neutral_walk, loaded).transform(neutral_walk)
        from_memory = ms.StyleTransfer(space=space, timing="keep").fit(neutral_walk, model).transform(neutral_walk)
        assert np.array_equal(from_model.channels, from_memory.channels)
    single = fit_style_model(clips[:1])
    direct = ms.StyleTransfer(timing="keep").fit(neutral_walk, clips[0]).transform(neutral_walk)
    assert np.array_equal(
        ms.StyleTransfer(timing="keep").fit(neutral_walk, single).transform(neutral_walk).channels, direct.channels
    )


def tampered(tmp_path, name, **changes):
    source = np.load(tmp_path / "good.style", allow_pickle=False)
    arrays = {k: source[k] for k in source.files}
    for key, value in changes.items():
        arrays[key] = value(arrays[key]) if callable(value) else value
    path = tmp_path / name
    np.savez(path, **arrays)
    return path.with_suffix(".npz")


def test_corrupt_or_tampered_models_are_refused(tmp_path):
    save_style_model(fit_style_model([random_motion(chain_skeleton(3), seed=40)]), tmp_path / "good.style")
    good = (tmp_path / "good.style").read_bytes()
    (tmp_path / "truncated.style").write_bytes(good[: len(good) // 2])
    (tmp_path / "text.style").write_text("not a model")
    def meta(**kv):
        return np.frombuffer(json.dumps({"format": "motionstyle.style", "version": 1, "joints": ["J0", "J1", "J2"],
                                         "orders": ["ZXY"] * 3, "n_frames": 200, "sources": []} | kv).encode(),
                             np.uint8)

    cases = {
        tmp_path / "truncated.style": "damaged|not an .npz",
        tmp_path / "text.style": "not an .npz",
        tampered(tmp_path, "nan", euler_mean=lambda a: a * np.nan): "NaN",
        tampered(tmp_path, "shape", rotvec_cov=lambda a: a[:2]): "shape",
        tampered(tmp_path, "version", metadata=meta(version=99)): "version 99",
        tampered(tmp_path, "names", metadata=meta(joints=["J0", "J0", "J2"])): "unique",
        tampered(tmp_path, "cov", euler_cov=lambda a: -a - np.eye(3)): "positive semi-definite",
        tampered(tmp_path, "anchor", rotvec_anchor=lambda a: 2 * a): "non-unit",
        tampered(tmp_path, "missing", metadata=np.zeros(3, np.uint8)): "corrupt metadata",
    }
    for path, message in cases.items():
        with pytest.raises(ModelError, match=message):
            load_style_model(path)
    walk = random_motion(chain_skeleton(3), seed=41)
    ms.write_bvh(walk, tmp_path / "walk.bvh")
    for path in (tmp_path / "truncated.style", tmp_path / "nan.npz"):
        proc = subprocess.run([sys.executable, "-m", "motionstyle", "transfer", str(tmp_path / "walk.bvh"),
                               "--style", str(path), "-o", str(tmp_path / "out.bvh")], capture_output=True, text=True)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr and str(path.name) in proc.stderr


def test_cli_fit_parts_and_evaluate(tmp_path):
    from motionstyle.cli import main

    walk, proud, tired = bandai("walk_normal_001"), bandai("walk_proud_001"), bandai("walk_tired_001")
    takes = [str(bandai("walk_angry_001")), str(bandai("walk_angry_002"))]  # (proud's takes disagree)
    assert main(["fit", *takes, "-o", str(tmp_path / "proud.style")]) == 0
    out = tmp_path / "out.bvh"
    assert main(["transfer", str(walk), "--style", f"upper-body={tmp_path / 'proud.style'}",
                 "--style", f"lower-body={tired}", "--timing", "keep", "--precision", "shortest", "-o", str(out)]) == 0
    source, styled = ms.read_bvh(walk), ms.read_bvh(out)
    upper = (ms.StyleTransfer(joints="upper-body", root="keep",
                              timing="keep")  # the part with the legs tilts the pelvis
             .fit(source, load_style_model(tmp_path / "proud.style"))
             .transform(source))
    both = ms.StyleTransfer(joints="lower-body", timing="keep").fit(source, ms.read_bvh(tired)).transform(upper)
    assert np.array_equal(styled.channels, both.channels)
    assert main(["transfer", str(walk), "--style", f"all={proud}", "--style", f"lower-body={tired}",
                 "-o", str(tmp_path / "x.bvh")]) == 2
    proc = subprocess.run([sys.executable, "-m", "motionstyle", "evaluate", str(walk), str(proud), str(out), "--json"],
                          capture_output=True, text=True)
    report = json.loads(proc.stdout)
    assert report["summary"]["style_distance_before"] > 0 and len(report["joints"]) >= 20
    table = subprocess.run([sys.executable, "-m", "motionstyle", "evaluate", str(walk), str(proud), str(out)],
                           capture_output=True, text=True).stdout
    assert out.name in table and "sliding" in table and "floor" in table and "vs sources" in table


def test_evaluate_scores_a_perfect_transfer_at_zero(neutral_walk):
    from motionstyle.evaluate import evaluate

    reference = ms.read_bvh(bandai("walk_sad_001"))
    plain = ms.StyleTransfer(root="full", feet="off", jitter="off", timing="keep")
    styled = plain.fit(neutral_walk, reference).transform(neutral_walk)
    result = evaluate(neutral_walk, reference, styled)
    hips = result.joints.index("Hips")  # compared without its heading: the swing alone is not matched exactly
    assert np.delete(result.style_distance, hips).max() < 1e-4 and result.style_distance[hips] < 0.1
    assert result.style_distance_before.mean() > 1
    same = evaluate(neutral_walk, reference, neutral_walk)
    assert np.all(same.content_change == 0) and np.allclose(same.jitter_ratio, 1)
    assert same.foot_sliding == same.foot_sliding_before > 0


def test_root_tilt_from_a_style_model_equals_from_the_clip(tmp_path, neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    save_style_model(fit_style_model([reference]), tmp_path / "proud.style")
    model = load_style_model(tmp_path / "proud.style")
    assert model.pelvis == "Hips" and model.stats("tilt").names == ("Hips",)
    from_clip = ms.StyleTransfer(root="tilt", timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
    from_model = ms.StyleTransfer(root="tilt", timing="keep").fit(neutral_walk, model).transform(neutral_walk)
    np.testing.assert_allclose(from_model.channels, from_clip.channels, atol=1e-9)
    from test_bvh import MINIMAL, parse

    still_root = parse(MINIMAL.replace("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                                       "CHANNELS 3 Xposition Yposition Zposition")
                       .replace(" 4 5 6 ", " ").replace(" 13 14 15 ", " "))
    no_tilt = fit_style_model([still_root])
    assert no_tilt.pelvis is None
    with pytest.warns(ms.MotionStyleWarning, match="root's rotation is left as it is.*root chain has no rotation"):
        tilted = ms.StyleTransfer(root="tilt", timing="keep").fit(still_root, no_tilt)
    assert tilted.tilt_ is None


@pytest.mark.parametrize("jitter", ["bound", "band"])
def test_the_jitter_bounds_keep_a_noisy_still_joint_no_jerkier_than_its_sources(jitter, tmp_path):
    """A joint that barely moves in the input (capture noise) while the reference moves it slowly:
    the plain map (jitter='off') scales the noise up; the bounds keep its acceleration within the
    sources', from the clip and from a saved style model alike."""
    from motionstyle.spaces import JointLayout

    skel = chain_skeleton(3, "ZXY")
    rng = np.random.default_rng(12)
    n = 600
    t = np.arange(n) / 30.0
    still = np.array(random_motion(skel, n_frames=n, seed=12).channels)
    moving = np.array(still)
    cols = skel.rotation_index[2]
    still[:, cols] = rng.normal(scale=0.05, size=(n, 3))  # noise only
    moving[:, cols] = 25.0 * np.stack([np.sin(0.7 * t), np.cos(0.5 * t), np.sin(0.3 * t)], 1)  # slow, large
    source, reference = ms.Motion(skel, still, 1 / 30), ms.Motion(skel, moving, 1 / 30)

    def acceleration(motion: ms.Motion) -> float:
        x = JointLayout.of(skel, ["J2"]).angles(motion.channels)[:, 0]
        return float(np.abs(np.diff(x, 2, axis=0)).mean())

    sources = max(acceleration(source), acceleration(reference))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        plain = ms.StyleTransfer(joints="J2", jitter="off", timing="keep").fit(source, reference).transform(source)
        default = ms.StyleTransfer(joints="J2", jitter=jitter, timing="keep").fit(source, reference).transform(source)
        save_style_model(fit_style_model([reference]), tmp_path / "slow.style")
        model = ms.StyleTransfer(joints="J2", jitter=jitter, timing="keep")
        model = model.fit(source, load_style_model(tmp_path / "slow.style")).transform(source)
    assert acceleration(plain) > 5 * sources
    assert acceleration(default) <= 1.05 * sources
    assert np.array_equal(model.channels, default.channels)


def test_fit_refuses_takes_that_disagree_and_names_the_joints(tmp_path):
    """proud_002 holds its elbows out: pooled with proud_001 the arms land between both poses."""
    first, second = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("walk_proud_002"))
    with pytest.raises(ms.ModelError, match=r"disagree on 5 joint\(s\) \(LowerArm_L 14\d°") as refused:
        fit_style_model([first, second], ["proud_001", "proud_002"])
    assert "between proud_001 and proud_002" in str(refused.value)
    with pytest.warns(ms.MotionStyleWarning, match="disagree"):
        fit_style_model([first, second], disagreeing="warn")
    agreeing = [ms.read_bvh(bandai(f"walk_tired_00{k}")) for k in (1, 2)]
    assert fit_style_model(agreeing).n_frames == sum(c.n_frames for c in agreeing)
    command = [sys.executable, "-m", "motionstyle", "fit", str(bandai("walk_proud_001")), str(bandai("walk_proud_002")),
               "-o", str(tmp_path / "proud.style")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 2 and "LowerArm_L" in done.stderr and not (tmp_path / "proud.style").exists()
    done = subprocess.run([*command, "--pool-anyway"], capture_output=True, text=True)
    assert done.returncode == 0 and "disagree" in done.stderr


def test_fit_refuses_takes_of_other_content_as_a_transfer_warns_of_them(tmp_path):
    """A proud walk pooled with a proud wave: the poses agree (no joint 30° apart), but one take
    travels and the other stands, so the model is neither's style (it misled with exit 0)."""
    walk, bye = ms.read_bvh(bandai("walk_proud_001")), ms.read_bvh(bandai("bye_proud_001"))
    with pytest.raises(ms.ModelError, match=r"the clips show different content: the clip walk's root travels at "
                       r"\d\.\d\d body heights/s, the clip bye's at 0\.\d\d \(a locomotion against a standing clip\)"):
        fit_style_model([walk, bye], ["walk", "bye"])
    with pytest.warns(ms.MotionStyleWarning, match="different content"):
        fit_style_model([walk, bye], ["walk", "bye"], disagreeing="warn")
    done = subprocess.run([sys.executable, "-m", "motionstyle", "fit", str(bandai("walk_proud_001")),
                           str(bandai("bye_proud_001")), "-o", str(tmp_path / "mixed.style")], capture_output=True,
                          text=True)
    assert done.returncode == 2 and "different content" in done.stderr and not (tmp_path / "mixed.style").exists()
