"""The style's tempo: cycles found, clips retimed exactly, files like memory, models, CLI, stream."""

from __future__ import annotations

import json
import re
import warnings
import zipfile

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.model import fit_style_model, load_style_model, save_style_model
from motionstyle.pipeline import transfer_file
from motionstyle.timing import CycleStats, Retimer, find_cycles, gait

FPS = 30.0


def periodic_clip(period_frames: float, n_frames: int = 240, amplitude: float = 30.0) -> ms.Motion:
    """A chain whose joints swing as sines of one period (frames), the root walking along z."""
    skeleton = chain_skeleton(3)
    t = np.arange(n_frames)[:, None]
    values = np.zeros((n_frames, skeleton.n_channels))
    for j in range(3):
        phase = 2 * np.pi * t / period_frames + j
        values[:, skeleton.rotation_index[j]] = amplitude * np.hstack([np.sin(phase), 0.5 * np.cos(phase),
                                                                       0.2 * np.sin(2 * phase)])
    values[:, skeleton.position_index[0]] = np.hstack([0 * t, 90 + 0 * t, 2.0 * t])
    return ms.Motion(skeleton, values, 1 / FPS)


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return fn(*args, **kwargs)


def warned(fn, *args, **kwargs) -> tuple[object, list[str]]:
    """``fn``'s result and the messages of the warnings it gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn(*args, **kwargs)
    return result, [str(w.message) for w in caught]


def test_a_periodic_clip_retimed_to_another_cadence_has_exactly_the_target_period():
    clip = periodic_clip(40.0)  # 0.75 Hz at 30 fps
    found = find_cycles(clip)
    assert found.stats.kind == "period" and found.stats.frequency == pytest.approx(0.75, rel=1e-9)
    slower = Retimer("cadence").fit(CycleStats.of_frequency(0.5)).transform(clip)  # a period of 60 frames
    assert slower.frame_time == clip.frame_time and slower.n_frames == 359  # 1 + floor((240 - 1) * 1.5)
    angles = slower.rotations_deg()
    np.testing.assert_allclose(angles[60:], angles[:-60], atol=1e-9)  # the period is 60 frames, exactly
    assert find_cycles(slower).stats.frequency == pytest.approx(0.5, rel=1e-9)
    on_frame = np.arange(0, slower.n_frames, 3)  # output frame 3m samples input frame 2m: a copy
    np.testing.assert_array_equal(slower.channels[on_frame], clip.channels[2 * on_frame // 3])
    # the root keeps its path, its speed follows the timing
    assert gait(slower)["speed"] == pytest.approx(gait(clip)["speed"] / 1.5, rel=1e-9)


def test_a_clip_retimed_by_a_factor_and_back_is_the_original_within_interpolation_error():
    clip = periodic_clip(40.0)
    there = Retimer("cadence").fit(CycleStats.of_frequency(0.75 / 1.7)).transform(clip)
    back = Retimer("cadence").fit(CycleStats.of_frequency(0.75)).transform(there)
    n = min(back.n_frames, clip.n_frames)
    assert abs(back.n_frames - clip.n_frames) <= 1
    error = np.abs(back.rotations_deg()[:n] - clip.rotations_deg()[:n]).max()
    # a sine of 30° over 40 frames, interpolated twice: well under (2π/40)²/8 · 30° · 2 = 0.19°
    assert 1e-6 < error < 0.19
    np.testing.assert_allclose(back.channels[:n, :3], clip.channels[:n, :3], atol=1e-9)  # linear: exact


def test_a_still_clip_and_a_clip_without_a_period_are_left_as_they_are_with_the_reason():
    still = ms.Motion(chain_skeleton(3), np.tile(periodic_clip(40.0).channels[:1], (90, 1)), 1 / FPS)
    noise = ms.Motion(chain_skeleton(3), np.random.default_rng(3).normal(0, 20, (200, 12)), 1 / FPS)
    retimer = Retimer("cadence").fit(CycleStats.of_frequency(0.5))
    for clip, reason in ((still, "its joints do not move"), (noise, r"autocorrelation of at most .* \(0.5 needed\)")):
        plan, why = retimer.time_map(clip)
        assert plan is None and why.startswith("the timing is kept: the input has no clear cycle")
        assert re.search(reason, why)
        assert retimer.transform(clip) is clip
        fitted, messages = warned(ms.StyleTransfer(timing="cadence").fit, clip, periodic_clip(60.0))
        assert any(m.startswith("the timing is kept: the input has no clear cycle") for m in messages)
        assert fitted.time_map_ is None and fitted.transform(clip).n_frames == clip.n_frames


def test_a_standing_gesture_without_a_clear_period_keeps_its_frames_with_a_warning():
    bye, reference = ms.read_bvh(bandai("bye_normal_001")), ms.read_bvh(bandai("bye_proud_001"))
    fitted, messages = warned(ms.StyleTransfer().fit, bye, reference)
    # the reference is a standing gesture too: said of it, without looking for the input's cycles
    assert any(re.search(r"reference has no clear cycle \(its feet take 0 stride", m) for m in messages)
    styled = fitted.transform(bye)
    assert styled.n_frames == bye.n_frames
    kept = quiet(ms.StyleTransfer(timing="keep").fit, bye, reference).transform(bye)
    assert np.array_equal(styled.channels, kept.channels)


SHARED_WALKS = ["sad", "proud", "not-confident", "old", "feminine", "angry"]


def shared_walk_tempo(neutral_walk, style: str) -> tuple[dict, dict, dict]:
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    styled = quiet(ms.StyleTransfer().fit, neutral_walk, reference).transform(neutral_walk)
    return gait(styled), gait(reference), gait(neutral_walk)


@pytest.mark.parametrize("style", SHARED_WALKS)
def test_shared_walks_take_the_references_cadence_within_3_percent(neutral_walk, style):
    out, ref, before = shared_walk_tempo(neutral_walk, style)
    assert abs(out["cadence"] / ref["cadence"] - 1) <= 0.03 < abs(before["cadence"] / ref["cadence"] - 1)


@pytest.mark.parametrize("style", SHARED_WALKS)
def test_shared_walks_take_the_references_root_speed_within_15_percent(neutral_walk, style):
    out, ref, _ = shared_walk_tempo(neutral_walk, style)
    assert abs(out["speed"] / ref["speed"] - 1) <= 0.15


def test_phase_sends_the_inputs_lift_offs_to_the_references_phase_of_the_stride(neutral_walk):
    reference = ms.read_bvh(bandai("walk_sad_001"))
    retimer = Retimer("phase").fit(reference)
    found = retimer.cycles(neutral_walk)
    plan, why = retimer.time_map(found)
    assert why == "" and "stance and swing as the reference's" in plan.note
    frames = np.arange(plan.n_out, dtype=float)
    down, lift = found.down[0], found.lift[0]
    for start, stop in zip(down[:-1], down[1:]):
        lo = lift[(lift > start) & (lift < stop)][0]
        u0, u1, ul = np.interp([start, stop, lo], plan.positions, frames)  # (sampled: within a frame)
        assert (ul - u0) / (u1 - u0) == pytest.approx(retimer.reference_.phases[0], abs=1 / (u1 - u0))
        assert (u1 - u0) == pytest.approx((stop - start) * found.stats.frequency / retimer.reference_.frequency,
                                          abs=1.0)
    cadence_plan, _ = Retimer("cadence").fit(reference).time_map(found)
    assert abs(cadence_plan.n_out - plan.n_out) <= 1 and not np.allclose(cadence_plan.positions[:plan.n_out - 1],
                                                                          plan.positions[:plan.n_out - 1])


@pytest.mark.parametrize("timing", ["cadence", "phase"])
def test_the_file_path_and_the_memory_path_give_the_same_bits(tmp_path, neutral_walk, timing):
    reference = ms.read_bvh(bandai("walk_sad_001"))
    in_memory = quiet(ms.StyleTransfer(timing=timing).fit, neutral_walk, reference).transform(neutral_walk)
    assert in_memory.n_frames > 1.4 * neutral_walk.n_frames  # sad walks at 0.61 Hz, the input at 0.92
    ms.write_bvh(in_memory, tmp_path / "memory.bvh")
    calls, kept = [], []
    fitted = quiet(transfer_file, bandai("walk_normal_001"), [(ms.StyleTransfer(timing=timing), reference)],
                   tmp_path / "file.bvh", progress=lambda done, total: calls.append((done, total)),
                   precision="shortest")
    assert fitted.retiming()[1].n_out == in_memory.n_frames
    quiet(transfer_file, bandai("walk_normal_001"), [(ms.StyleTransfer(timing="keep"), reference)],
          tmp_path / "kept.bvh", progress=lambda done, total: kept.append((done, total)))
    # the progress reaches its total, two passes (the restyled clip's cycles) more than without a timing
    assert calls[-1][0] == calls[-1][1] == kept[-1][1] + 2 * 195
    assert (tmp_path / "file.bvh").read_bytes() == (tmp_path / "memory.bvh").read_bytes()
    # the resampling alone, from blocks of any size (boundaries between the two frames an output frame reads)
    retimer, plan = fitted.retiming()
    whole = np.vstack(list(retimer.transform_chunks([neutral_walk.channels], plan, neutral_walk.skeleton)))
    for size in (1, 2, 7, 100):
        blocks = retimer.transform_chunks(neutral_walk.chunks(size), plan, neutral_walk.skeleton)
        assert np.array_equal(np.vstack(list(blocks)), whole)
    with pytest.raises(ms.SettingsError, match="the time map is for a clip of 195 frames; 194 arrived"):
        list(retimer.transform_chunks([neutral_walk.channels[:-1]], plan, neutral_walk.skeleton))


def test_the_cli_prints_the_frame_count_change(tmp_path, capsys):
    out = tmp_path / "sad.bvh"
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", str(bandai("walk_sad_001")),
                 "-o", str(out)]) == 0
    err = capsys.readouterr().err
    # the first tempo is the restyled clip's (the contacts are found on the output), not the input's
    found = re.search(r"joints restyled, 195 -> (\d+) frames \(\+(\d+); timing: the restyled clip's 0\.9\d Hz "
                      r"strides -> the style's 0\.61 Hz "
                      r"\(x1\.5\d* frames\)\)", err)
    assert found and int(found[1]) == ms.read_bvh(out).n_frames == 195 + int(found[2])
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", str(bandai("walk_sad_001")),
                 "--timing", "keep", "-o", str(tmp_path / "kept.bvh")]) == 0
    assert "joints restyled, 195 frames" in capsys.readouterr().err
    assert main(["evaluate", str(bandai("walk_normal_001")), str(bandai("walk_sad_001")), str(out)]) == 0
    tempo = capsys.readouterr().out.split("\n  tempo")[1].splitlines()
    assert tempo[1].split()[:3] == ["(input)", "195", "0.94"] and tempo[2].split()[:3] == ["(reference)", "347", "0.61"]
    assert tempo[3].split()[:2] == ["sad.bvh", found[1]]
    assert abs(float(tempo[3].split()[2]) - 0.61) <= 0.03 * 0.61 + 0.005  # within 3%, printed to 2 decimals


def test_the_part_with_the_legs_sets_the_tempo_unless_timing_from_names_another(tmp_path, neutral_walk):
    sad, angry = ms.read_bvh(bandai("walk_sad_001")), ms.read_bvh(bandai("walk_angry_001"))
    parts = [ms.StyleTransfer("upper-body"), ms.StyleTransfer("lower-body")]
    legs = quiet(ms.PartsTransfer(parts).fit, neutral_walk, [angry, sad])
    assert legs.timing_part_ == 1 and legs.parts_[0].retiming() is None
    assert gait(legs.transform(neutral_walk))["cadence"] == pytest.approx(gait(sad)["cadence"], rel=0.03)
    upper = quiet(ms.PartsTransfer(parts, timing_from=0).fit, neutral_walk, [angry, sad])
    assert gait(upper.transform(neutral_walk))["cadence"] == pytest.approx(gait(angry)["cadence"], rel=0.03)
    out = tmp_path / "parts.bvh"
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", f"upper-body={bandai('walk_angry_001')}",
                 "--style", f"lower-body={bandai('walk_sad_001')}", "--timing-from", "upper-body", "-o", str(out)]) == 0
    assert ms.read_bvh(out).n_frames == upper.transform(neutral_walk).n_frames
    with pytest.raises(ms.SettingsError, match="timing_from must be the index of a part"):
        ms.PartsTransfer(parts, timing_from=2).check_params()
    assert main(["transfer", str(bandai("walk_normal_001")), "--style", "upper-body=x.bvh", "--style",
                 "lower-body=y.bvh", "--timing-from", "arms", "-o", "out.bvh"]) == 2


def test_a_style_model_keeps_the_cycle_statistics_and_an_older_model_keeps_the_timing(tmp_path, neutral_walk,
                                                                                     capsys):
    sad = ms.read_bvh(bandai("walk_sad_001"))
    model = fit_style_model([sad], ["sad.bvh"])
    found = find_cycles(sad).stats
    assert model.cycles.kind == "steps" and model.cycles.frequency == found.frequency
    save_style_model(model, tmp_path / "sad.style")
    loaded = load_style_model(tmp_path / "sad.style")
    assert loaded.cycles.kind == model.cycles.kind and loaded.cycles.frequency == model.cycles.frequency
    np.testing.assert_array_equal(loaded.cycles.stance, model.cycles.stance)
    np.testing.assert_array_equal(loaded.cycles.phases, model.cycles.phases)
    from_model = quiet(ms.StyleTransfer().fit, neutral_walk, loaded).transform(neutral_walk)
    from_clip = quiet(ms.StyleTransfer().fit, neutral_walk, sad).transform(neutral_walk)
    assert np.array_equal(from_model.channels, from_clip.channels)
    # a model written before the cycle statistics: no key in its metadata, no arrays
    with np.load(tmp_path / "sad.style") as archive:
        arrays = {k: archive[k] for k in archive.files if not k.startswith("cycles_")}
    meta = json.loads(arrays["metadata"].tobytes())
    del meta["cycles"]
    arrays["metadata"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(tmp_path / "old.style", "wb") as handle:
        np.savez(handle, **arrays)
    old = load_style_model(tmp_path / "old.style")
    assert old.cycles is None
    fitted, messages = warned(ms.StyleTransfer().fit, neutral_walk, old)
    assert any(re.search(r"timing is kept: .*saved by an earlier version.*fit it again", m) for m in messages)
    assert fitted.retiming() is None and fitted.transform(neutral_walk).n_frames == neutral_walk.n_frames
    with zipfile.ZipFile(tmp_path / "sad.style") as zf:
        assert {"cycles_stance.npy", "cycles_phases.npy"} <= set(zf.namelist())
    assert main(["info", str(tmp_path / "sad.style")]) == 0 and main(["info", str(tmp_path / "old.style")]) == 0
    shown = capsys.readouterr().out
    assert f"tempo: {found.frequency:.2f} Hz strides" in shown and "tempo: none (the style model has no cycle" in shown


def test_a_forged_cycle_entry_is_refused(tmp_path):
    model = fit_style_model([periodic_clip(40.0)])
    assert model.cycles.kind == "period" and model.cycles.frequency == pytest.approx(0.75)
    save_style_model(model, tmp_path / "m.style")
    with np.load(tmp_path / "m.style") as archive:
        arrays = {k: archive[k] for k in archive.files}
    meta = json.loads(arrays["metadata"].tobytes())
    meta["cycles"]["frequency"] = -1
    arrays["metadata"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(tmp_path / "bad.style", "wb") as handle:
        np.savez(handle, **arrays)
    with pytest.raises(ms.ModelError, match="cycles must be"):
        load_style_model(tmp_path / "bad.style")


def test_an_upper_body_style_keeps_the_clips_timing_unless_asked(neutral_walk):
    """The tempo is the whole body's: a style for the upper body alone leaves the legs, and so the
    timing, as they are, unless timing= asks for it."""
    sad = ms.read_bvh(bandai("walk_sad_001"))
    upper = quiet(ms.StyleTransfer(joints="upper-body").fit, neutral_walk, sad)
    assert upper.timing_mode(neutral_walk.skeleton) == "keep" and upper.transform(neutral_walk).n_frames == 195
    asked = quiet(ms.StyleTransfer(joints="upper-body", timing="cadence").fit, neutral_walk, sad)
    assert asked.transform(neutral_walk).n_frames > 250
    assert ms.StyleTransfer().timing_mode(neutral_walk.skeleton) == "cadence"


def test_the_stream_refuses_a_retiming_with_its_reason(tmp_path, capsys):
    clip, reference = random_motion(chain_skeleton(4), seed=1), random_motion(chain_skeleton(4), seed=2)
    fitted = quiet(ms.StyleTransfer(timing="cadence").fit, clip, reference)  # (a chain has no legs: keep by default)
    with pytest.raises(ms.SettingsError, match="a live stream keeps the input's timing"):
        ms.StyleStream(fitted)
    with pytest.raises(ms.SettingsError, match="timing='keep'"):
        ms.OnlineStyleStream(reference, clip.skeleton, ms.StyleTransfer(timing="phase"))
    ms.write_bvh(clip, tmp_path / "skel.bvh")
    assert main(["stream", "--style", str(tmp_path / "skel.bvh"), "--skeleton", str(tmp_path / "skel.bvh"),
                 "--timing", "cadence"]) == 2
    assert "--timing cadence changes the number of frames" in capsys.readouterr().err


def test_evaluate_compares_an_output_of_another_length_time_normalised(neutral_walk):
    reference = ms.read_bvh(bandai("walk_sad_001"))
    styled = quiet(ms.StyleTransfer().fit, neutral_walk, reference).transform(neutral_walk)
    kept = quiet(ms.StyleTransfer(timing="keep").fit, neutral_walk, reference).transform(neutral_walk)
    from motionstyle.evaluate import evaluate

    retimed, same = (quiet(evaluate, neutral_walk, reference, clip).summary() for clip in (styled, kept))
    assert retimed["cadence"] == pytest.approx(reference.fps / 49.5, rel=0.03)
    assert retimed["cadence_reference"] == same["cadence_reference"]
    assert abs(same["cadence"] - same["cadence_before"]) < 0.1 < abs(same["cadence"] - same["cadence_reference"])
    # the same poses, played slower: the content change and style distance barely move
    assert retimed["content_change"] == pytest.approx(same["content_change"], abs=0.5)
    assert retimed["style_distance"] == pytest.approx(same["style_distance"], abs=0.5)


def test_view_plays_a_retimed_output_beside_its_input_and_highlights_it_time_normalised(tmp_path):
    neutral, proud = ms.demo_clips()
    styled = quiet(ms.StyleTransfer().fit, neutral, proud).transform(neutral)
    assert styled.n_frames != neutral.n_frames
    paths = [tmp_path / f"{name}.bvh" for name in ("neutral", "proud", "styled")]
    for clip, path in zip((neutral, proud, styled), paths):
        ms.write_bvh(clip, path)
    for kind in ("contacts", "change"):
        html = tmp_path / f"{kind}.html"
        assert main(["view", *map(str, paths), "-o", str(html), "--highlight", kind]) == 0
        text = html.read_text()
        data = json.loads(text.split('id="data"')[1].split(">", 1)[1].split("</script>")[0].replace("<\\/", "</"))
        assert data["highlight"]["kind"] == kind
        # each panel keeps (and loops) its own length; the highlight has a row per output frame
        assert [len(c["positions"]) // (3 * c["points"]) for c in data["clips"]] == [120, 150, styled.n_frames]


def test_a_batch_retimes_each_take_as_a_transfer_does(tmp_path, neutral_walk):
    from motionstyle.batch import run_batch

    sad = ms.read_bvh(bandai("walk_sad_001"))
    (tmp_path / "in").mkdir()
    ms.write_bvh(neutral_walk, tmp_path / "in" / "walk.bvh")
    report = run_batch(tmp_path / "in", [(ms.StyleTransfer(timing="phase"), sad)], tmp_path / "out",
                       precision="shortest")
    assert len(report.done) == 1 and not report.failed
    ms.write_bvh(quiet(ms.StyleTransfer(timing="phase").fit, neutral_walk, sad).transform(neutral_walk),
                 tmp_path / "memory.bvh")
    assert (tmp_path / "out" / "walk.bvh").read_bytes() == (tmp_path / "memory.bvh").read_bytes()


@pytest.mark.parametrize("timing", ["cadence", "phase"])
def test_a_retimed_output_is_measured_sliding_where_its_own_feet_are_planted(neutral_walk, timing):
    """The input's contacts stretched to a retimed output's length fell off its planted feet at
    each end (and within the stride with phase): chimpira measured 5.0 and 6.7 cm/s of sliding
    with its feet planted. A clip that does slide still measures so at another length."""
    from motionstyle.evaluate import evaluate

    reference = ms.read_bvh(bandai("walk_chimpira_001"))
    out = quiet(ms.StyleTransfer(timing=timing).fit, neutral_walk, reference).transform(neutral_walk)
    assert out.n_frames != neutral_walk.n_frames
    measured = evaluate(neutral_walk, reference, out)
    assert measured.foot_sliding < 0.25 * measured.foot_sliding_before
    sliding = evaluate(neutral_walk, reference, neutral_walk.resample(45))  # the input's own sliding, resampled
    assert sliding.foot_sliding == pytest.approx(sliding.foot_sliding_before, rel=0.15)


def test_a_reference_without_a_clear_cycle_reads_the_input_no_more_than_keeping_the_timing_does(tmp_path):
    """Nothing would retime the input, so its restyled cycles are not looked for: the two
    passes over it they cost (a third of a one-hour file's transfer) are not made."""
    walk = ms.read_bvh(bandai("walk_normal_001"))
    still = ms.Motion(walk.skeleton, np.tile(walk.channels[:1], (90, 1)) + np.random.default_rng(4).normal(
        0, 2.0, (90, walk.skeleton.n_channels)), walk.frame_time)  # no steps, no period
    assert find_cycles(still).stats is None
    frames_read, notes = {}, {}
    for timing in ("cadence", "keep"):
        seen = [0]
        source = ms.BvhSource(bandai("walk_normal_001"),
                              progress=lambda done, total, seen=seen: seen.__setitem__(0, done))
        _, notes[timing] = warned(ms.StyleTransfer(timing=timing, feet="off", root="keep").fit, source, still)
        frames_read[timing] = seen[0]
    assert any(m.startswith("the timing is kept: the reference has no clear cycle") for m in notes["cadence"])
    assert frames_read["cadence"] == frames_read["keep"] > 0
    for reference in (still, ms.read_bvh(bandai("walk_proud_001"))):  # without and with cycles
        reports = []
        quiet(transfer_file, bandai("walk_normal_001"), [(ms.StyleTransfer(), reference)], tmp_path / "out.bvh",
              overwrite=True, progress=lambda done, total, reports=reports: reports.append((done, total)))
        assert reports[-1][0] == reports[-1][1]  # the progress bar counts the passes made, and ends full
