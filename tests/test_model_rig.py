"""A style model keeps its clips' rig and rest, so a transfer takes a model of the input's rig as
it is and aligns a model of another rig as it aligns the clips it was fitted on."""

from __future__ import annotations

import io
import json
import re
import warnings
import zipfile

import numpy as np
import pytest
from conftest import bandai
from rerig import aalto_style, cmu_style, insert_joint, rerig, without_joints
from scipy.spatial.transform import Rotation

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.model import align_model, load_style_model, save_style_model
from motionstyle.rig import RigAlignment
from motionstyle.roles import match_joints


def _fitted(clips: list[ms.Motion], path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        save_style_model(ms.fit_style_model(clips), path)
    return load_style_model(path)


def _rewritten(path, out, drop=(), **changes):
    """The model at ``path`` with its metadata changed (None: the key removed) and the members
    starting with ``drop`` left out, written to ``out``."""
    with zipfile.ZipFile(path) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()
                   if not info.filename.startswith(tuple(drop))}
    meta = json.loads(np.load(io.BytesIO(members["metadata.npy"])).tobytes())
    for key, value in changes.items():
        if value is None:
            meta.pop(key, None)
        else:
            meta[key] = value
    buffer = io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(meta).encode(), np.uint8), allow_pickle=False)
    members["metadata.npy"] = buffer.getvalue()
    with zipfile.ZipFile(out, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return out


def test_a_model_keeps_its_rig_and_gives_the_clips_bits(neutral_walk, tmp_path):
    proud = ms.read_bvh(bandai("walk_proud_001"))
    model = _fitted([proud], tmp_path / "proud.style")
    assert model.skeleton == proud.skeleton
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        from_model = ms.StyleTransfer(timing="keep").fit(neutral_walk, model).transform(neutral_walk)
        from_clip = ms.StyleTransfer(timing="keep").fit(neutral_walk, proud).transform(neutral_walk)
    assert np.array_equal(from_model.channels, from_clip.channels)


def _styled(source: ms.Motion, reference, **settings) -> ms.Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(timing="keep", **settings).fit(source, reference).transform(source)


def _a_pose(clip: ms.Motion) -> ms.Motion:
    return rerig(clip, bend={"UpperArm_L": (0, 0, -45), "UpperArm_R": (0, 0, 45)})


def test_a_model_of_another_rig_is_aligned_as_its_clip_is(neutral_walk, tmp_path):
    """An A-pose rig with the input's joint names: by name alone every joint was restyled in the
    wrong frames (exit 0), then such a model was refused; now the saved rest aligns it, and its
    statistics move as the clip's rows do (the same map to round-off)."""
    sad = _a_pose(ms.read_bvh(bandai("walk_sad_001")))
    model = _fitted([sad], tmp_path / "sad-a-pose.style")
    assert model.rest is not None and model.skeleton == sad.skeleton
    from_model = ms.StyleTransfer(timing="keep", feet="off")
    from_clip = ms.StyleTransfer(timing="keep", feet="off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        from_model.fit(neutral_walk, model)
        from_clip.fit(neutral_walk, sad)
    for ours, theirs in zip(from_model.maps_, from_clip.maps_):
        assert ours.layout.names == theirs.layout.names
        np.testing.assert_allclose(ours.reference.mean, theirs.reference.mean, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.reference.cov, theirs.reference.cov, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(from_model.transform(neutral_walk).channels, from_clip.transform(neutral_walk).channels,
                               rtol=0, atol=1e-6)
    out = tmp_path / "out.bvh"
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", str(tmp_path / "sad-a-pose.style"),
                 "-o", str(out)]) == 0
    assert out.exists()


def test_a_model_of_a_rig_with_other_names_is_matched_by_role(neutral_walk, tmp_path):
    sad = aalto_style(ms.read_bvh(bandai("walk_sad_001"))).resample(30)  # at the input's rate, as a clip is read
    model = _fitted([sad], tmp_path / "sad-aalto.style")
    np.testing.assert_allclose(_styled(neutral_walk, model, feet="off").channels,
                               _styled(neutral_walk, sad, feet="off").channels, rtol=0, atol=1e-5)


def test_a_model_of_another_rig_saved_without_its_rest_is_refused(neutral_walk, tmp_path):
    _fitted([_a_pose(ms.read_bvh(bandai("walk_sad_001")))], tmp_path / "sad.style")
    old = load_style_model(_rewritten(tmp_path / "sad.style", tmp_path / "old.style", drop=("rest_",)))
    assert old.rest is None and old.skeleton is not None
    with pytest.raises(ms.SkeletonError, match="needs aligning onto the input's rig.*earlier version.*fit it again"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, old)


def test_a_model_of_a_rig_with_a_tilted_pelvis_frame_keeps_its_tilt(neutral_walk, tmp_path):
    """The pelvis frames 20° apart about a horizontal axis: the tilt's samples are no linear
    image of the model's, so its Gaussian is carried by quadrature, and the heading, so the sway,
    gains a share of the tilt (carried by their moments: 1.3° off without them). The pelvis lands
    within 0.1° of what the clip gives (0.02° measured), the other joints within 0.05°."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    lean = rerig(sad, bend={"Hips": (20, 0, 0)})
    model = _fitted([lean], tmp_path / "lean.style")
    from_model, from_clip = (_styled(neutral_walk, ref, feet="off") for ref in (model, lean))
    skeleton = neutral_walk.skeleton
    pelvis = skeleton.index("Hips")
    turn = [Rotation.from_euler(skeleton.rotation_order(pelvis), clip.channels[:, skeleton.rotation_index[pelvis]],
                                degrees=True) for clip in (from_model, from_clip)]
    assert np.degrees((turn[0].inv() * turn[1]).magnitude()).max() < 0.1
    others = np.setdiff1d(np.arange(skeleton.n_channels), skeleton.rotation_index[pelvis])
    np.testing.assert_allclose(from_model.channels[:, others], from_clip.channels[:, others], rtol=0, atol=0.05)


def test_a_reference_at_another_frame_rate_is_read_at_the_inputs(neutral_walk):
    """The jitter bound compares accelerations per frame, which a 120 fps clip has about 16x
    smaller than a 30 fps one: a 120 fps reference read as it is bounded the map by a style it
    took for still (the Aalto- and CMU-style references, at 100 and 120 fps, were recognised
    36% and 50% of the time against 64% on the input's rig). Resampled to the input's rate, the
    same walk at 120 fps gives the 30 fps walk's output."""
    proud = ms.read_bvh(bandai("walk_proud_001"))
    fast = proud.resample(120)
    with pytest.warns(ms.MotionStyleWarning, match="the reference is at 120 fps, the input's 30: resampled"):
        at_120 = ms.StyleTransfer(timing="keep").fit(neutral_walk, fast)
    at_30 = ms.StyleTransfer(timing="keep").fit(neutral_walk, proud)
    np.testing.assert_allclose(at_120.matrix_, at_30.matrix_, rtol=0, atol=0.3)  # 0.13 (1.4 read at 120 fps)
    model = ms.fit_style_model([fast])
    with pytest.warns(ms.MotionStyleWarning, match="style model's clips are at 120 fps.*at the input's frame rate"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, model)


def test_a_model_of_another_rig_in_the_euler_space_is_refused(neutral_walk, tmp_path):
    model = _fitted([_a_pose(ms.read_bvh(bandai("walk_sad_001")))], tmp_path / "sad.style")
    with pytest.raises(ms.SkeletonError, match="space='euler' cannot take a style model of another rig"):
        ms.StyleTransfer(timing="keep", space="euler").fit(neutral_walk, model)


def _two_more_spine_joints(degrees: float) -> ms.Motion:
    """The sad walk with ``Spine2`` and ``Spine3`` inserted above the chest, each turning by up to
    ``degrees`` about its bone (the world motion kept)."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    steps = np.linspace(0.0, 6.0, sad.n_frames)
    return insert_joint(insert_joint(sad, "Chest", "Spine2", degrees * np.sin(steps)), "Spine2", "Spine3",
                        degrees * np.cos(steps))


def test_moving_joints_the_input_has_none_for_are_named(neutral_walk, tmp_path):
    """Two moving joints in one segment of the reference: a model keeps a joint after its parent,
    not after two, so it cannot stand for them (the clip can, and is taken)."""
    spine = _two_more_spine_joints(5.0)
    model = _fitted([spine], tmp_path / "spine.style")
    with pytest.raises(ms.SkeletonError, match=r"no joint for joints of the style model's rig that move \(1\): Spine3"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, model)
    _styled(neutral_walk, spine)


def test_joints_held_at_their_mean_are_named(neutral_walk, tmp_path):
    """Moving less than 2° (RMS), a joint the input has none for is taken at its mean: said, with
    how much motion that leaves out (the chest was 1.2° off in every frame, with no note)."""
    spine = _two_more_spine_joints(2.5)
    model = _fitted([spine], tmp_path / "spine.style")
    with pytest.warns(ms.MotionStyleWarning, match=r"taken at their mean rotation \(1\): Spine3 \(1\.\d° RMS\)"):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "a reference of another rig", ms.MotionStyleWarning)
            ms.StyleTransfer(timing="keep").fit(neutral_walk, model)


def test_a_model_is_aligned_only_from_its_own_rig(neutral_walk, tmp_path):
    model = _fitted([aalto_style(ms.read_bvh(bandai("walk_sad_001")))], tmp_path / "sad.style")
    other = ms.read_bvh(bandai("walk_proud_001")).skeleton
    pairs = {name: name for name in neutral_walk.skeleton.names}
    with pytest.raises(ms.SkeletonError, match="not from the style model's rig"):
        align_model(model, RigAlignment().fit(neutral_walk.skeleton, other, pairs))


def test_an_aligned_model_is_not_saved(neutral_walk, tmp_path):
    model = _fitted([aalto_style(ms.read_bvh(bandai("walk_sad_001")))], tmp_path / "sad.style")
    alignment = RigAlignment().fit(neutral_walk.skeleton, model.skeleton,
                                   match_joints(neutral_walk.skeleton, model.skeleton), None, model.rest)
    aligned, _ = align_model(model, alignment)
    with pytest.raises(ms.ModelError, match="aligned onto another rig.*save the model it was aligned from"):
        save_style_model(aligned, tmp_path / "aligned.style")
    assert not (tmp_path / "aligned.style").exists()


def test_the_note_on_kept_joints_says_which_the_pelvis_roll_still_moves(neutral_walk):
    """CMU's ``LHipJoint`` has no partner and keeps the input's rotation, but with the tilt it takes
    the pelvis's roll within each stride (the legs stay under the pelvis): the note said it was kept."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    with warnings.catch_warnings(record=True) as found:
        warnings.simplefilter("always", ms.MotionStyleWarning)
        ms.StyleTransfer(timing="keep").fit(cmu_style(neutral_walk, sad), sad)
    note = next(str(w.message) for w in found if "keep the input's rotations (4)" in str(w.message))
    assert "the legs' first joints below the pelvis (2): LHipJoint, RHipJoint still take the pelvis's roll" in note


def test_leaf_joints_whose_frames_the_clips_cannot_tell_are_named(neutral_walk, tmp_path):
    """The CMU-style rig's hands and toes have frames 18–28° off Bandai-Namco's, which no bone shows
    (Bandai-Namco's End Sites have no length): under 40° that is read as the styles' difference,
    and the leaves came out turned by as much with a warning that named no joint. Clip and model
    alike now name them."""
    sad = cmu_style(ms.read_bvh(bandai("walk_sad_001")))
    model = _fitted([sad], tmp_path / "sad.style")
    for reference in (sad, model):
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always", ms.MotionStyleWarning)
            ms.StyleTransfer(timing="keep").fit(neutral_walk, reference)
        note = next(str(w.message) for w in found if "frames no bone shows" in str(w.message))
        assert re.search(r"\(4\): Hand_L \d+°, Hand_R \d+°, Toes_L \d+°, Toes_R \d+°", note), note


def test_a_model_is_covered_by_the_joints_it_has_statistics_for(neutral_walk, tmp_path):
    """A model pooled from clips one of which lacks a joint keeps no statistics for it, though its
    rig has it: matched on the rig, the joint counted as covered."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    model = _fitted([sad, without_joints(sad, ["Toes_L"])], tmp_path / "sad.style")
    assert "Toes_L" not in model.joints and "Toes_L" in model.skeleton
    with pytest.raises(ms.SkeletonError, match=r"unmatched: Toes_L \(its partner Toes_L has no rotations there\)"):
        ms.StyleTransfer(timing="keep", min_coverage=1.0).fit(neutral_walk, model)


def test_a_tilt_that_cannot_be_carried_is_one_note_with_its_reason(neutral_walk, tmp_path):
    """Bandai-Namco's ``joint_Root`` made to move: a CMU-style input has no joint for it, so the
    model's pelvis tilt cannot be carried over. That was two notes, one of them false (that the
    model had no tilt)."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    rows = np.array(sad.channels)
    rows[:, sad.skeleton.rotation_index[0][0]] += 10.0 * np.sin(np.linspace(0.0, 6.0, sad.n_frames))
    model = _fitted([sad.with_channels(rows)], tmp_path / "moving-root.style")
    with warnings.catch_warnings(record=True) as found:
        warnings.simplefilter("always", ms.MotionStyleWarning)
        ms.StyleTransfer(timing="keep").fit(cmu_style(neutral_walk, sad), model)
    notes = [str(w.message) for w in found if "root's rotation is left" in str(w.message)]
    assert len(notes) == 1 and "above its pelvis move (1): joint_Root" in notes[0], notes


def test_a_clip_with_a_joint_inserted_is_another_rig(neutral_walk):
    """Same names and rest directions, one moving joint more in the spine: taken as the same rig,
    the chest's rotation was read in the wrong frame (relative to the inserted joint); aligned,
    the reference means the motion it draws."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    spine = insert_joint(sad, "Chest", "Spine2", 5.0 * np.sin(np.linspace(0.0, 6.0, sad.n_frames)))
    np.testing.assert_allclose(_styled(neutral_walk, spine, feet="off").channels,
                               _styled(neutral_walk, sad, feet="off").channels, rtol=0, atol=1e-6)


@pytest.mark.parametrize("rig", ["aalto", "tilted pelvis"])
def test_a_model_read_back_aligns_to_the_same_bits(neutral_walk, tmp_path, rig):
    sad = ms.read_bvh(bandai("walk_sad_001"))
    sad = aalto_style(sad) if rig == "aalto" else rerig(sad, bend={"Hips": (20, 0, 0)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        fitted = ms.fit_style_model([sad])
    loaded = _fitted([sad], tmp_path / "sad.style")
    assert np.array_equal(_styled(neutral_walk, fitted).channels, _styled(neutral_walk, loaded).channels)


def test_a_model_saved_without_its_rig_is_used_with_a_note(neutral_walk, tmp_path):
    _fitted([ms.read_bvh(bandai("walk_proud_001"))], tmp_path / "proud.style")
    old = load_style_model(_rewritten(tmp_path / "proud.style", tmp_path / "old.style", drop=("rest_",),
                                      hierarchy=None))
    assert old.skeleton is None
    with pytest.warns(ms.MotionStyleWarning, match="keeps no rig"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, old)


@pytest.mark.parametrize("hierarchy", ["HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n", 7, "x" * (2 << 20)])
def test_a_forged_rig_is_a_model_error(tmp_path, hierarchy):
    _fitted([ms.read_bvh(bandai("walk_proud_001"))], tmp_path / "proud.style")
    forged = _rewritten(tmp_path / "proud.style", tmp_path / "forged.style", hierarchy=hierarchy)
    with pytest.raises(ms.ModelError):
        load_style_model(forged)
