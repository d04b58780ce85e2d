"""A style model keeps its clips' rig, so a transfer refuses a model of another rig (only clips
can be aligned) and takes a model of the input's rig, other actors' takes included."""

from __future__ import annotations

import io
import json
import warnings
import zipfile

import numpy as np
import pytest
from conftest import bandai
from rerig import aalto_style, rerig

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.model import load_style_model, save_style_model


def _fitted(clips: list[ms.Motion], path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        save_style_model(ms.fit_style_model(clips), path)
    return load_style_model(path)


def _rewritten(path, out, **changes):
    with zipfile.ZipFile(path) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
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


def test_a_model_of_another_rig_is_refused(neutral_walk, tmp_path):
    """An A-pose rig with the same joint names passes a check by name (every joint restyled in
    the wrong frames, exit 0): the saved rest pose tells the rigs apart."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    model = _fitted([rerig(sad, bend={"UpperArm_L": (0, 0, -45), "UpperArm_R": (0, 0, 45)})],
                    tmp_path / "sad-aalto.style")
    with pytest.raises(ms.SkeletonError, match="another rig.*use those clips as the style"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, model)
    out = tmp_path / "out.bvh"
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", str(tmp_path / "sad-aalto.style"),
                 "-o", str(out)]) == 2
    assert not out.exists()


def test_a_model_of_a_rig_with_other_names_is_refused_by_its_coverage(neutral_walk, tmp_path):
    model = _fitted([aalto_style(ms.read_bvh(bandai("walk_sad_001")))], tmp_path / "sad-aalto.style")
    with pytest.raises(ms.SkeletonError, match="are in the style model.*use such a clip as the style"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, model)


def test_a_model_saved_without_its_rig_is_used_with_a_note(neutral_walk, tmp_path):
    _fitted([ms.read_bvh(bandai("walk_proud_001"))], tmp_path / "proud.style")
    old = load_style_model(_rewritten(tmp_path / "proud.style", tmp_path / "old.style", hierarchy=None))
    assert old.skeleton is None
    with pytest.warns(ms.MotionStyleWarning, match="keeps no rig"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, old)


@pytest.mark.parametrize("hierarchy", ["HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n", 7, "x" * (2 << 20)])
def test_a_forged_rig_is_a_model_error(tmp_path, hierarchy):
    _fitted([ms.read_bvh(bandai("walk_proud_001"))], tmp_path / "proud.style")
    forged = _rewritten(tmp_path / "proud.style", tmp_path / "forged.style", hierarchy=hierarchy)
    with pytest.raises(ms.ModelError):
        load_style_model(forged)
