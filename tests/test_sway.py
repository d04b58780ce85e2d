"""The pelvis's sway about the up axis within each stride, scaled to the reference's (``root="tilt"``)."""

from __future__ import annotations

import io
import json
import tempfile
import warnings
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import bandai

import motionstyle as ms
from motionstyle.model import load_style_model, save_style_model
from motionstyle.root import up_axis
from motionstyle.sway import PelvisSway, sway_spread

UP = np.array([0.0, 1.0, 0.0])
HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
  End Site
  {
    OFFSET 0 10 0
  }
}
"""


def turning(sway_deg: float, hz: float, seconds: float = 12.0, fps: float = 60.0) -> ms.Motion:
    """A pelvis turning 30° along its path, swaying ``sway_deg`` (amplitude) at ``hz`` about it;
    with the yaw first in the order, the heading is exactly the first angle."""
    t = np.arange(int(seconds * fps)) / fps
    rows = np.zeros((t.size, 6))
    rows[:, 3] = 30.0 * t / seconds + sway_deg * np.sin(2 * np.pi * hz * t)
    text = HIERARCHY + f"MOTION\nFrames: {t.size}\nFrame Time: {1 / fps:.10f}\n"
    text += "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in rows)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "clip.bvh"
        path.write_text(text)
        return ms.read_bvh(path)


def test_the_sway_takes_the_references_spread_and_the_path_keeps_its_heading():
    source, reference = turning(8.0, 0.9), turning(5.0, 0.7)
    sway = PelvisSway.fit(source, "Hips", UP, sway_spread(reference, "Hips", UP))
    assert 0.4 < sway.scale < 0.6
    out = np.array(source.channels)
    sway.apply(out, sway.state())
    styled = source.with_channels(out)
    assert sway_spread(styled, "Hips", UP) == pytest.approx(sway_spread(reference, "Hips", UP), rel=1e-6)
    turn = out[:, 3] - source.channels[:, 3]
    half = len(turn) // 2
    assert abs(turn[half:].mean()) < 0.2  # the path's heading is the input's: only the sway changed
    assert np.abs(out[:, 4:]).max() < 1e-9  # no tilt appears


def test_a_spread_out_of_reach_gives_the_nearest_one():
    source, reference = turning(8.0, 0.9), turning(1.0, 0.7)  # the causal split's phase lead: not below ~47%
    sway = PelvisSway.fit(source, "Hips", UP, sway_spread(reference, "Hips", UP))
    spreads = []
    for scale in (sway.scale - 0.05, sway.scale, sway.scale + 0.05):
        out = np.array(source.channels)
        replace(sway, scale=scale).apply(out, sway.state())
        spreads.append(sway_spread(source.with_channels(out), "Hips", UP))
    assert spreads[1] < min(spreads[0], spreads[2]) and spreads[1] < 0.5 * sway.source_spread


def test_blocks_of_any_length_give_the_same_bits():
    source, reference = turning(8.0, 0.9), turning(3.0, 0.7)
    sway = PelvisSway.fit(source, "Hips", UP, sway_spread(reference, "Hips", UP))
    whole = np.array(source.channels)
    sway.apply(whole, sway.state())
    state, rows, start = sway.state(), np.array(source.channels), 0
    for size in np.random.default_rng(3).integers(1, 40, size=200):
        block = rows[start:start + size]
        if not len(block):
            break
        sway.apply(block, state)
        start += size
    assert np.array_equal(rows, whole)


@pytest.fixture(scope="module")
def proud():
    return ms.read_bvh(bandai("walk_proud_001"))


def test_a_proud_walk_sways_its_pelvis_as_the_reference_does(neutral_walk, proud):
    up = up_axis(neutral_walk)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        out = ms.StyleTransfer().fit(neutral_walk, proud).transform(neutral_walk)
    before, want = sway_spread(neutral_walk, "Hips", up), sway_spread(proud, "Hips", up)
    assert want < 0.7 * before  # the proud take turns its pelvis less
    assert sway_spread(out, "Hips", up) == pytest.approx(want, rel=0.1)


def test_a_style_model_keeps_the_sway_and_an_older_one_says_it_has_none(neutral_walk, proud, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        model = ms.fit_style_model([proud])
        save_style_model(model, tmp_path / "proud.style")
        loaded = load_style_model(tmp_path / "proud.style")
        from_clip = ms.StyleTransfer(timing="keep").fit(neutral_walk, proud).transform(neutral_walk)
        from_model = ms.StyleTransfer(timing="keep").fit(neutral_walk, loaded).transform(neutral_walk)
    assert loaded.sway == model.sway == pytest.approx(sway_spread(proud, "Hips", up_axis(proud)))
    assert np.array_equal(from_clip.channels, from_model.channels)
    with zipfile.ZipFile(tmp_path / "proud.style") as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    meta = json.loads(np.load(io.BytesIO(members["metadata.npy"])).tobytes())
    del meta["tilt_sway"]
    buffer = io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(meta).encode(), np.uint8), allow_pickle=False)
    members["metadata.npy"] = buffer.getvalue()
    with zipfile.ZipFile(tmp_path / "old.style", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.warns(ms.MotionStyleWarning, match="no pelvis sway"):
        ms.StyleTransfer(timing="keep").fit(neutral_walk, load_style_model(tmp_path / "old.style"))


def side_to_side(motion: ms.Motion) -> float:
    """Peak to peak (3rd to 97th percentile) of the root's position across its path, less a
    quadratic trend: how far the pelvis swings from side to side (file units)."""
    from motionstyle.root import root_position_columns

    up = up_axis(motion)
    track = motion.channels[:, root_position_columns(motion.skeleton)]
    track = track - np.outer(track @ up, up)
    across = track @ np.cross(up, (track[-1] - track[0]) / np.linalg.norm(track[-1] - track[0]))
    frames = np.arange(across.size)
    across = across - np.polyval(np.polyfit(frames, across, 2), frames)
    return float(np.percentile(across, 97) - np.percentile(across, 3))


@pytest.mark.parametrize("style", ["proud", "sad", "feminine"])
def test_the_styled_walk_does_not_waddle(neutral_walk, style):
    """The tilted pelvis no longer swings the planted legs sideways (the root following the
    feet then swung 2-3x the reference's from side to side: 21 cm for a proud walk, 7 in the
    reference)."""
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        out = ms.StyleTransfer().fit(neutral_walk, reference).transform(neutral_walk)
    assert side_to_side(out) < 1.6 * side_to_side(reference)


def test_the_legs_keep_the_pelvis_posture_and_take_its_swing(neutral_walk):
    """A constant change of the pelvis (the style's posture) reaches the legs; a change within
    each stride does not: the legs' world rotation stays the input's there."""
    from motionstyle.rotations import euler_to_quat, quat_multiply
    from motionstyle.sway import LegsUnderPelvis

    skeleton = neutral_walk.skeleton
    legs = LegsUnderPelvis.design("Hips", 1 / 30).on(skeleton)
    hips = skeleton.rotation_index[skeleton.index("Hips")]
    thigh = skeleton.rotation_index[skeleton.index("UpperLeg_L")]
    rows = np.zeros((300, skeleton.n_channels))
    rows[:, thigh] = 5.0
    out = rows.copy()
    out[:, hips[1]] = 8.0  # a lean held through the clip
    styled = out.copy()
    legs.apply(legs.input_pelvis(rows), styled, legs.state())
    np.testing.assert_allclose(styled, out, atol=1e-9)

    def world(block: np.ndarray) -> np.ndarray:
        return quat_multiply(euler_to_quat(block[:, hips], ("ZXY",)), euler_to_quat(block[:, thigh], ("ZXY",)))

    def apart(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.degrees(2 * np.arccos(np.minimum(1.0, np.abs(np.sum(a * b, axis=-1)))))[120:]  # settled

    leaned = out.copy()
    out[:, hips[2]] = 6.0 * np.sin(2 * np.pi * np.arange(300) / 30)  # a roll at 1 Hz, a stride's rhythm
    styled = out.copy()
    legs.apply(legs.input_pelvis(rows), styled, legs.state())
    swung = apart(world(out), world(leaned)).max()
    assert swung > 5.0  # without it, the roll reaches the legs
    assert apart(world(styled), world(leaned)).max() < 0.25 * swung
