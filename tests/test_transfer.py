"""StyleTransfer (Kilias & Mousas Eq. 2) on real Bandai-Namco clips and generated edge cases."""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest
from conftest import STYLES, bandai
from make_fixtures import ORDERS, chain_skeleton, random_motion, wrap_deg

import motionstyle as ms
from motionstyle.groups import BodyGroups
from motionstyle.maps import paper_map
from motionstyle.rotations import unwrap_deg

PAPER = {"method": "paper", "space": "euler", "feet": "off", "jitter": "off", "root": "keep"}  # the paper's map alone


def fitted_columns(transfer: ms.StyleTransfer, motion: ms.Motion) -> np.ndarray:
    skel = motion.skeleton
    return skel.rotation_index[[skel.index(n) for n in transfer.joints_]]


def assert_matches_reference(transfer: ms.StyleTransfer, styled: ms.Motion) -> None:
    """The written angles of every fitted joint have the reference's mean and covariance.

    Where the input has (almost) no variance along an axis, no linear map can create it: the
    documented floor leaves the reference variance on that paired axis scaled by
    λ_in / min_variance, and the test checks exactly that.
    """
    out = ms.Gaussians.from_samples(styled.channels[:, fitted_columns(transfer, styled)], transfer.joints_)
    ref = transfer.reference_stats_
    lam_in, _ = transfer.source_stats_.eigen()
    lam_ref, u_ref = ref.eigen()
    kept = lam_in / np.maximum(lam_in, transfer.min_variance)
    expected = (u_ref * (lam_ref * kept)[:, None, :]) @ u_ref.transpose(0, 2, 1)
    full_rank = lam_in.min(axis=1) >= transfer.min_variance
    expected[full_rank] = ref.cov[full_rank]
    mean_err = np.linalg.norm(out.mean - ref.mean, axis=1) / np.maximum(np.linalg.norm(ref.mean, axis=1), 1.0)
    cov_err = np.linalg.norm(out.cov - expected, axis=(1, 2)) / np.linalg.norm(ref.cov, axis=(1, 2))
    assert mean_err.max() < 1e-6, dict(zip(transfer.joints_, mean_err))
    assert cov_err.max() < 1e-6, dict(zip(transfer.joints_, cov_err))


def untouched_columns(transfer: ms.StyleTransfer, motion: ms.Motion) -> np.ndarray:
    mask = np.ones(motion.skeleton.n_channels, bool)
    mask[fitted_columns(transfer, motion).ravel()] = False
    return np.flatnonzero(mask)


def fit_quietly(transfer, source, reference):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return transfer.fit(source, reference)


@pytest.mark.parametrize("style", STYLES)
def test_walk_normal_to_every_style_matches_reference_gaussians(style, neutral_walk):
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    transfer = fit_quietly(ms.StyleTransfer(**PAPER, timing="keep"), neutral_walk, reference)
    styled = transfer.transform(neutral_walk)
    assert len(transfer.joints_) == 20  # every joint but joint_Root and Hips
    assert "Hips" not in transfer.joints_
    assert_matches_reference(transfer, styled)
    keep = untouched_columns(transfer, styled)
    assert np.array_equal(styled.channels[:, keep].view(np.int64), neutral_walk.channels[:, keep].view(np.int64))
    hips = neutral_walk.skeleton.position_index[neutral_walk.skeleton.index("Hips")]
    assert np.array_equal(styled.channels[:, hips], neutral_walk.channels[:, hips])


@pytest.mark.parametrize("style", STYLES)
def test_bye_gesture_upper_body_leaves_legs_untouched(style):
    source = ms.read_bvh(bandai("bye_normal_001"))
    reference = ms.read_bvh(bandai(f"bye_{style}_001"))
    transfer = fit_quietly(ms.StyleTransfer(**PAPER, joints="upper-body", timing="keep"), source, reference)
    styled = transfer.transform(source)
    assert_matches_reference(transfer, styled)
    skel = source.skeleton
    legs = BodyGroups.from_skeleton(skel).groups["lower-body"]
    leg_columns = np.concatenate([np.arange(skel.channel_starts[j], skel.channel_starts[j] + 6) for j in legs])
    assert np.array_equal(styled.channels[:, leg_columns], source.channels[:, leg_columns])
    assert not np.array_equal(styled.channels, source.channels)


@pytest.mark.parametrize("style", STYLES)
def test_knees_keep_bending_forwards(style, neutral_walk):
    """The sign rule keeps each knee's flexion in phase with the input's, never mirrored."""
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    transfer = fit_quietly(ms.StyleTransfer(**PAPER, joints="lower-body", timing="keep"), neutral_walk, reference)
    styled = transfer.transform(neutral_walk)
    skel = neutral_walk.skeleton
    for knee in ("LowerLeg_L", "LowerLeg_R"):
        cols = skel.rotation_index[skel.index(knee)]
        before, after = unwrap_deg(neutral_walk.channels[:, cols]), styled.channels[:, cols]
        ref = unwrap_deg(reference.channels[:, reference.skeleton.rotation_index[reference.skeleton.index(knee)]])
        flexion = np.argmax(before.var(axis=0))
        assert np.corrcoef(before[:, flexion], after[:, flexion])[0, 1] > 0.8
        # bending stays on the reference's side of its mean pose: same sign of skew as the reference
        assert np.sign(np.median(after[:, flexion]) - after[:, flexion].mean()) == np.sign(
            np.median(ref[:, flexion]) - ref[:, flexion].mean())


def test_partial_body_named_joints_only(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    transfer = fit_quietly(ms.StyleTransfer(**PAPER, joints="Chest,Neck,Head", timing="keep"), neutral_walk, reference)
    styled = transfer.transform(neutral_walk)
    assert transfer.joints_ == ("Chest", "Neck", "Head")
    keep = untouched_columns(transfer, styled)
    assert keep.size == neutral_walk.skeleton.n_channels - 9
    assert np.array_equal(styled.channels[:, keep], neutral_walk.channels[:, keep])


def test_root_full_transfers_hips_rotation_but_never_position(neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    transfer = fit_quietly(ms.StyleTransfer(**(PAPER | {"root": "full"}), timing="keep"), neutral_walk, reference)
    styled = transfer.transform(neutral_walk)
    assert "Hips" in transfer.joints_
    skel = neutral_walk.skeleton
    positions = skel.position_index[skel.position_index[:, 0] >= 0].ravel()
    assert np.array_equal(styled.channels[:, positions], neutral_walk.channels[:, positions])
    hips = skel.rotation_index[skel.index("Hips")]
    assert not np.array_equal(styled.channels[:, hips], neutral_walk.channels[:, hips])


def test_missing_joints_warn_and_stay_unchanged():
    source = random_motion(chain_skeleton(6), seed=1)  # five joints below the root, the reference four
    reference = random_motion(chain_skeleton(5), seed=2)
    with pytest.warns(ms.MotionStyleWarning) as record:
        transfer = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference)
    assert any(re.search(r"inside segments the reference covers keep the input.s rotations \(1\): J", str(w.message))
               for w in record)
    assert any("another rig: 4 of 5 selected joints matched" in str(w.message) for w in record)
    styled = transfer.transform(source)
    (missing,) = [n for n in source.skeleton.names[1:] if n not in transfer.joints_]
    columns = source.skeleton.rotation_index[source.skeleton.index(missing)]
    assert np.array_equal(styled.channels[:, columns], source.channels[:, columns])


def test_too_few_joints_in_common_is_an_error_naming_them():
    source = random_motion(chain_skeleton(5), seed=1)  # four joints below the root, the reference three
    reference = random_motion(chain_skeleton(4), seed=2)
    # the chains pair end to end (J4, the chest, with the reference's chest): J3 lies inside a covered segment
    with pytest.warns(ms.MotionStyleWarning) as record:
        ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference)
    messages = [str(w.message) for w in record]
    assert "joints without a partner inside segments the reference covers keep the input's rotations (1): J3" \
        in messages
    assert not [m for m in messages if "not in the reference" in m]  # one line for J3, not two
    lone = random_motion(chain_skeleton(1), seed=3)
    with pytest.raises(ms.SkeletonError, match=r"only 0% of the selected joints .* unmatched: J1 \(spine\).*--map.*"
                                               r"--joints.*--min-coverage 0\.00"):
        ms.StyleTransfer(**PAPER, timing="keep").fit(source, lone)


def test_unknown_joint_is_an_error():
    motion = random_motion(chain_skeleton(3))
    with pytest.raises(ms.SkeletonError, match="'Tail' is neither"):
        ms.StyleTransfer(**PAPER, joints="Tail", timing="keep").fit(motion, motion)


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
@pytest.mark.parametrize("order", ORDERS)
def test_every_rotation_order_matches_reference(order):
    source = random_motion(chain_skeleton(4, order), seed=4)
    reference = random_motion(chain_skeleton(4, order), seed=5, scale=35)
    transfer = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference)
    assert_matches_reference(transfer, transfer.transform(source))


def test_reference_in_another_order_is_reexpressed_in_the_input_order():
    source = random_motion(chain_skeleton(3, "ZXY"), seed=6)
    reference = random_motion(chain_skeleton(3, "ZXY"), seed=7)
    from scipy.spatial.transform import Rotation

    cols = reference.skeleton.rotation_index[1:].ravel()
    xyz = Rotation.from_euler("ZXY", reference.channels[:, cols].reshape(-1, 3), degrees=True).as_euler(
        "XYZ", degrees=True
    )
    other_skel = chain_skeleton(3, ("ZXY", "XYZ", "XYZ"))
    values = np.array(reference.channels)
    values[:, cols] = xyz.reshape(values.shape[0], -1)
    other = ms.Motion(other_skel, values, reference.frame_time)
    same = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference).transform(source)
    reordered = ms.StyleTransfer(**PAPER, timing="keep").fit(source, other).transform(source)
    np.testing.assert_allclose(reordered.channels, same.channels, atol=1e-8)


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")  # degenerate joints of generated data
def test_wrapped_input_gives_the_same_rotations_as_unwrapped():
    skel = chain_skeleton(3)
    source = random_motion(skel, seed=8, scale=120)  # spans well past ±180°
    reference = random_motion(skel, seed=9, scale=30)
    cols = skel.rotation_index[1:].ravel()
    wrapped_values = np.array(source.channels)
    wrapped_values[:, cols] = wrap_deg(wrapped_values[:, cols])
    wrapped = source.with_channels(wrapped_values)
    assert np.abs(np.diff(wrapped_values[:, cols], axis=0)).max() > 300  # really wraps
    plain = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference).transform(source)
    folded = ms.StyleTransfer(**PAPER, timing="keep").fit(wrapped, reference).transform(wrapped)
    np.testing.assert_allclose(wrap_deg(folded.channels[:, cols] - plain.channels[:, cols]), 0, atol=1e-8)


def test_a_joint_still_in_both_clips_is_one_note():
    """A finger that never moves in either clip: one line naming it, not one list per clip."""
    skel = chain_skeleton(3)
    clips = []
    for seed in (10, 11):
        values = np.array(random_motion(skel, seed=seed).channels)
        values[:, skel.rotation_index[2]] = [10.0, 20.0, 30.0]
        clips.append(ms.Motion(skel, values, 1 / 30))
    with pytest.warns(ms.MotionStyleWarning) as record:
        ms.StyleTransfer(**PAPER, timing="keep").fit(*clips)
    still = [str(w.message) for w in record if "barely move" in str(w.message)]
    assert still == ["joints barely move along some axis in the input and the reference (variance < 1e-06 deg²); "
                     "the output holds the reference's mean there (1): J2"]


def test_still_joint_in_input_takes_reference_mean_with_warning():
    skel = chain_skeleton(3)
    source = random_motion(skel, seed=10)
    values = np.array(source.channels)
    values[:, skel.rotation_index[2]] = [10.0, 20.0, 30.0]
    source = source.with_channels(values)
    reference = random_motion(skel, seed=11)
    with pytest.warns(ms.MotionStyleWarning, match=r"barely move .* input .*\(1\): J2"):
        transfer = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference)
    styled = transfer.transform(source)
    assert np.isfinite(styled.channels).all()
    np.testing.assert_allclose(styled.channels[:, skel.rotation_index[2]],
                               np.broadcast_to(transfer.reference_stats_.mean[1], (source.n_frames, 3)), atol=1e-9)


def test_still_joint_in_reference_holds_its_pose_with_warning():
    skel = chain_skeleton(3)
    source = random_motion(skel, seed=12)
    values = np.array(random_motion(skel, seed=13).channels)
    values[:, skel.rotation_index[1]] = [-5.0, 0.0, 5.0]
    reference = source.with_channels(values)
    with pytest.warns(ms.MotionStyleWarning, match=r"in the reference; .* \(1\): J1"):
        transfer = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference)
    styled = transfer.transform(source)
    np.testing.assert_allclose(
        styled.channels[:, skel.rotation_index[1]], [[-5.0, 0.0, 5.0]] * source.n_frames, atol=1e-9
    )


def test_one_frame_input_and_reference_give_finite_output():
    skel = chain_skeleton(3)
    clip = random_motion(skel, seed=14)
    one = clip.with_channels(clip.channels[:1])
    with pytest.warns(ms.MotionStyleWarning):
        styled = ms.StyleTransfer(**PAPER, timing="keep").fit(one, clip).transform(one)
    assert np.isfinite(styled.channels).all() and styled.n_frames == 1
    with pytest.warns(ms.MotionStyleWarning):
        styled = ms.StyleTransfer(**PAPER, timing="keep").fit(clip, one).transform(clip)
    cols = skel.rotation_index[1:]
    np.testing.assert_allclose(styled.channels[:, cols], np.broadcast_to(one.channels[0, cols], (clip.n_frames, 2, 3)))


def test_paper_map_pairs_axes_by_eigenvalue_and_orients_them():
    rng = np.random.default_rng(15)
    a = ms.Gaussians.from_samples(rng.normal(size=(500, 1, 3)) * [5, 2, 1], ("J",))
    b = ms.Gaussians.from_samples(rng.normal(size=(500, 1, 3)) * [9, 3, 1] + 40, ("J",))
    matrix, offset = paper_map(a, b)
    np.testing.assert_allclose(matrix[0] @ a.cov[0] @ matrix[0].T, b.cov[0], rtol=1e-10)
    np.testing.assert_allclose(matrix[0] @ a.mean[0] + offset[0], b.mean[0], rtol=1e-12)
    assert np.all(np.diag(matrix[0]) > 0)  # near-axis-aligned covariances: no axis mirrored


# --------------------------------------------------------------------------- estimator contract
def test_contract_fit_returns_self_not_fitted_deterministic_input_untouched():
    skel = chain_skeleton(4)
    source, reference = random_motion(skel, seed=16), random_motion(skel, seed=17)
    before = source.channels.copy()
    transfer = ms.StyleTransfer(**PAPER, timing="keep")
    with pytest.raises(ms.NotFittedError):
        transfer.transform(source)
    assert transfer.fit(source, reference) is transfer
    first = transfer.transform(source)
    second = ms.StyleTransfer(**PAPER, timing="keep").fit(source, reference).transform(source)
    assert np.array_equal(first.channels, second.channels)
    assert np.array_equal(source.channels, before)
    assert first is not source and not first.channels.flags.writeable
    assert "joints='all'" in repr(transfer)


def test_transform_refuses_a_clip_with_another_rotation_order():
    source = random_motion(chain_skeleton(3, "ZXY"))
    transfer = ms.StyleTransfer(**PAPER, timing="keep").fit(source, source)
    other = random_motion(chain_skeleton(3, "XYZ"))
    with pytest.raises(ms.SkeletonError, match="rotation order XYZ"):
        transfer.transform(other)


def test_a_style_model_is_matched_and_covered_as_a_clip_is():
    """A model keeps its rig, so its joints are matched (by name, then role) and covered as its
    clip's are: the same pairs, the same notes, the same map."""
    source = random_motion(chain_skeleton(5), seed=1)
    clip = random_motion(chain_skeleton(3), seed=2)
    model = ms.fit_style_model([clip])
    settings = PAPER | {"space": "rotvec", "timing": "keep"}
    fitted = []
    notes = []
    for reference in (clip, model):
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always", ms.MotionStyleWarning)
            fitted.append(ms.StyleTransfer(**settings).fit(source, reference))
        notes.append([str(w.message) for w in found])
    assert notes[0] == notes[1] and any("keep the input's rotations (2): J2, J3" in n for n in notes[0])
    assert dict(fitted[0].joint_match_) == dict(fitted[1].joint_match_) == {"J0": "J0", "J1": "J1", "J4": "J2"}
    np.testing.assert_allclose(fitted[0].matrix_, fitted[1].matrix_, rtol=0, atol=1e-9)


def test_a_style_model_without_its_rig_missing_joints_is_refused_by_name():
    """A model saved before models kept their rig has joint names only: too few of the selected
    joints in it is the same refusal, naming them and every remedy; the joints it lacks stay
    unchanged above the limit."""
    source = random_motion(chain_skeleton(5), seed=1)
    fitted = ms.fit_style_model([random_motion(chain_skeleton(3), seed=2)])
    model = dataclasses.replace(fitted, skeleton=None, rest=None)
    with pytest.raises(ms.SkeletonError, match=r"only 50% of the selected joints are in the style model .* "
                                               r"not in it: J3, J4\..*--joints.*--min-coverage 0\.49"):
        ms.StyleTransfer(**PAPER, timing="keep").fit(source, model)
    with warnings.catch_warnings(record=True) as found:
        warnings.simplefilter("always", ms.MotionStyleWarning)
        ms.StyleTransfer(**PAPER, min_coverage=0.5, timing="keep").fit(source, model)
    assert any("not in the reference (2): J3, J4" in str(w.message) for w in found)
