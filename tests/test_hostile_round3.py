"""Hostile input, round three: absurd frame times, still clips, broken standard streams, huge
ASF/AMC files, slow TCP clients, markup in names, deep map files, absurd settings, empty clips,
nested batch folders, the library's own boundaries, very wide skeletons, spoofing names.

Tests are numbered by the case they cover (``test_r1_...`` for the first).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from conftest import bandai
from test_bvh import MINIMAL
from test_hostile_input import _RUN, parse, run_cli, user_error

import motionstyle as ms


def _with_frame_time(tmp_path, text: str, name: str = "t.bvh"):
    """The shared walk with its ``Frame Time:`` replaced by ``text``."""
    data = bandai("walk_normal_001").read_text()
    head, _, rest = data.partition("Frame Time:")
    path = tmp_path / name
    path.write_text(head + "Frame Time: " + text + "\n" + rest.split("\n", 1)[1])
    return path


# ----------------------------------------------------------------------------- 1, 2, 11. frame times
@pytest.mark.parametrize("text", ["1e-300", "5e-324", "1e-7", "1e300", "101"])
def test_r1_a_frame_time_out_of_range_is_refused_naming_its_line(text):
    with pytest.raises(ms.BvhError, match=rf"x.bvh:18: Frame Time: must be from 1e-06 to 100 seconds, got '{text}'"):
        parse(MINIMAL.replace("0.0333333", text))


@pytest.mark.parametrize("text", ["1e-6", "100"])
def test_r1_the_range_of_frame_times_is_inclusive(text):
    assert parse(MINIMAL.replace("0.0333333", text)).frame_time == float(text)


def test_r1_a_motion_made_in_code_obeys_the_same_rule():
    with pytest.raises(ms.MotionError, match="frame time must be from 1e-06 to 100 seconds"):
        dataclasses.replace(ms.demo_walk(), frame_time=1e-300, frame_time_text=None)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["transfer", "evaluate", "batch", "export"])
def test_r1_r2_r11_commands_refuse_a_tiny_or_huge_frame_time(tmp_path, command):
    proud = bandai("walk_proud_001")
    tiny = _with_frame_time(tmp_path, "1e-300", "tiny.bvh")
    huge = _with_frame_time(tmp_path, "1e300", "huge.bvh")
    for bad in (tiny, huge):
        if command == "transfer":
            args = [bad, "--style", proud, "-o", tmp_path / "o.bvh"]
        elif command == "evaluate":
            args = [bad, proud, bad]
        elif command == "export":
            args = [bad, "-o", tmp_path / "o.glb"]
        else:
            (tmp_path / "in").mkdir(exist_ok=True)
            (tmp_path / "in" / bad.name).write_bytes(bad.read_bytes())
            args = [tmp_path / "in", "--style", proud, "-o", tmp_path / "out", "--workers", "1"]
        proc = run_cli(command, *args, timeout=300)
        if command == "batch":
            assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
            assert f"failed: {tmp_path / 'in' / bad.name}:134: Frame Time: must be from" in proc.stderr
            continue
        user_error(proc, f"{bad.name}:134: Frame Time: must be from 1e-06 to 100 seconds")
    assert not (tmp_path / "o.bvh").exists() and not (tmp_path / "o.glb").exists()


@pytest.mark.slow
@pytest.mark.parametrize("where", ["--skeleton", "--style"])
def test_r1_stream_refuses_a_tiny_frame_time_in_either_clip(tmp_path, where):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    tiny = _with_frame_time(tmp_path, "5e-324", "tiny.bvh")
    clips = {"--skeleton": tiny, "--style": proud} if where == "--skeleton" else {"--skeleton": walk, "--style": tiny}
    lines = "\n".join(walk.read_text().splitlines()[-3:]) + "\n"
    proc = run_cli("stream", "--style", clips["--style"], "--skeleton", clips["--skeleton"], input=lines, timeout=300)
    user_error(proc, "tiny.bvh:134: Frame Time: must be from 1e-06 to 100 seconds, got '5e-324'")
    assert proc.stdout == ""


# ----------------------------------------------------------------------------- 3. a still clip
def test_r3_evaluate_on_clips_where_no_joint_moves_gives_a_result(tmp_path, capsys):
    import json

    from motionstyle.cli import main

    walk = ms.read_bvh(bandai("walk_normal_001"))
    still = dataclasses.replace(walk, channels=np.repeat(walk.channels[:1], 40, axis=0), frame_time_text=None)
    ms.write_bvh(still, tmp_path / "still.bvh")
    path = str(tmp_path / "still.bvh")
    assert main(["evaluate", path, path, path, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)["summary"]
    assert summary["style_distance"] == 0.0 and summary["content_change"] == 0.0
    assert summary["worst_jitter_joint"] is None and summary["jitter_ratio"] == 1.0
    assert main(["evaluate", path, path, path]) == 0
    assert "still.bvh" in capsys.readouterr().out


# ----------------------------------------------------------------------------- 4, 14. failing standard streams
_SINKS = {"full": ">/dev/full", "closed": ">&-"}


def _redirected(redirect: str, *args: object, cwd=None) -> subprocess.CompletedProcess:
    """``motionstyle ARGS`` with a shell redirection such as ``>&-`` or ``2>/dev/full``."""
    script = f'exec "$@" {redirect}'
    return subprocess.run(["sh", "-c", script, "sh", sys.executable, "-m", "motionstyle", *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=cwd)


def _commands(tmp_path) -> dict[str, list[object]]:
    from test_asf import write as write_asf

    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    amc, asf = write_asf(tmp_path)
    return {"transfer": ["transfer", walk, "--style", proud, "-o", "-"],
            "convert": ["convert", amc, "--asf", asf, "-o", "-"],
            "info": ["info", walk], "info-json": ["info", walk, "--json"],
            "evaluate": ["evaluate", walk, proud, walk], "help": ["--help"]}


@pytest.mark.slow
@pytest.mark.parametrize("sink", list(_SINKS))
@pytest.mark.parametrize("command", ["transfer", "convert", "info", "info-json", "evaluate", "help"])
def test_r4_a_standard_output_that_fails_is_a_one_line_error(tmp_path, command, sink):
    proc = _redirected(_SINKS[sink], *_commands(tmp_path)[command])
    reason = "No space left on device" if sink == "full" else "standard output is closed"
    user_error(proc, f"<stdout>: cannot write: {reason}")


@pytest.mark.slow
@pytest.mark.parametrize("command", ["transfer", "convert", "info-json"])
def test_r4_standard_output_past_the_file_size_limit_is_a_one_line_error(tmp_path, command):
    with open(tmp_path / "out", "wb") as out:
        code = _RUN.format(limits={"RLIMIT_FSIZE": 200})
        proc = subprocess.run([sys.executable, "-c", code, *map(str, _commands(tmp_path)[command])], stdout=out,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    user_error(proc, "<stdout>: cannot write: File too large")


@pytest.mark.slow
@pytest.mark.parametrize("sink", list(_SINKS))
def test_r4_stream_to_a_standard_output_that_fails_is_a_one_line_error(tmp_path, sink):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    lines = walk.read_text().splitlines()[-5:]
    (tmp_path / "lines").write_text("\n".join(lines) + "\n")
    proc = _redirected(f"{_SINKS[sink]} <{tmp_path / 'lines'}", "stream", "--style", proud, "--skeleton", walk)
    user_error(proc, "<stdout>: cannot write:")


@pytest.mark.parametrize("redirect", ["2>&-", "2>/dev/full"])
def test_r14_a_user_error_with_a_failing_standard_error_still_exits_2(tmp_path, redirect):
    assert _redirected(redirect, "info", tmp_path / "missing.bvh").returncode == 2
    assert _redirected(redirect, "transfer", "--bogus").returncode == 2
    assert _redirected(redirect, "info", bandai("walk_normal_001")).returncode == 0


# ----------------------------------------------------------------------------- 7. markup in names
def test_r7_names_and_labels_cannot_close_or_comment_out_the_viewers_script(tmp_path):
    import json
    import re

    from motionstyle.render.viewer import write_viewer

    neutral, proud = ms.demo_clips()
    labels = ["<!--<script>", "</script><b>&amp;"]
    write_viewer([neutral, proud], tmp_path / "v.html", labels=labels)
    page = (tmp_path / "v.html").read_text()
    payload = re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S).group(1)
    assert not set("<>&") & set(payload)
    assert [clip["label"] for clip in json.loads(payload)["clips"]] == labels


def test_r7_view_of_a_file_named_like_markup_escapes_it(tmp_path):
    walk = tmp_path / "<!--<script>.bvh"
    ms.write_bvh(ms.demo_walk(), walk)
    proc = run_cli("view", walk, "-o", tmp_path / "v.html")
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "v.html").read_text()
    assert page.count("<script") == 2 and "<!--" not in page and "\\u003c!--\\u003cscript\\u003e" in page


# ----------------------------------------------------------------------------- 8. deep map files
@pytest.mark.parametrize("suffix, text", [(".json", "[" * 100_000 + "]" * 100_000),
                                          (".toml", "a = " + "[" * 100_000 + "]" * 100_000),
                                          (".toml", "a = " + "{b = " * 100_000 + "}" * 100_000)])
def test_r8_a_map_nested_100k_levels_deep_is_not_valid(tmp_path, suffix, text):
    from motionstyle.roles import read_joint_map

    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    with pytest.raises(ms.InputError, match=rf"deep{suffix}: not valid {suffix[1:].upper()}: nested too deeply"):
        read_joint_map(path)


def test_r8_transfer_with_a_deep_map_exits_2(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    user_error(run_cli("transfer", walk, "--style", proud, "--map", path, "-o", tmp_path / "o.bvh"),
               "deep.json: not valid JSON: nested too deeply")


# ----------------------------------------------------------------------------- 9. absurd settings
def test_r9_a_huge_warmup_is_refused_before_any_allocation(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    proc = run_cli("stream", "--online", "--warmup", "1000000000", "--style", proud, "--skeleton", walk,
                   input="", limits={"RLIMIT_AS": 3 << 30})
    user_error(proc, "argument --warmup: must be a whole number from 2 to 100,000 frames, got 1000000000")
    with pytest.raises(ms.StreamError, match="warmup must be a whole number from 2 to 100,000 frames, got 100001"):
        ms.OnlineStyleStream(ms.demo_walk(), ms.demo_walk().skeleton, warmup=100_001)
    assert ms.OnlineStyleStream(ms.demo_walk(), ms.demo_walk().skeleton, warmup=100_000).warmup == 100_000


def test_r9_a_huge_trail_is_refused(tmp_path):
    from motionstyle.render.preview import check_preview

    ms.write_bvh(ms.demo_walk(), tmp_path / "w.bvh")
    user_error(run_cli("render", tmp_path / "w.bvh", "--trail", "1e9", "-o", tmp_path / "r.gif"),
               "argument --trail: must be a number from 0 to 60 seconds, got 1000000000.0")
    check_preview(tmp_path / "r.gif", 1, trail=60.0)
    assert not (tmp_path / "r.gif").exists()


def test_r9_a_trail_longer_than_the_clip_draws_its_whole_path(tmp_path):
    pytest.importorskip("PIL")
    from motionstyle.render.preview import render_preview

    walk = ms.demo_walk()  # 4 s
    render_preview([walk], tmp_path / "long.png", trail=60.0, start=3.9)
    render_preview([walk], tmp_path / "clip.png", trail=4.0, start=3.9)
    assert (tmp_path / "long.png").read_bytes() == (tmp_path / "clip.png").read_bytes()


# ----------------------------------------------------------------------------- 10. demo into a file
def test_r10_the_demo_into_an_existing_file_is_refused(tmp_path):
    (tmp_path / "walk.bvh").write_text("mine")
    user_error(run_cli("demo", "-o", tmp_path / "walk.bvh", "--preview", "none"),
               "walk.bvh: exists and is not a folder (the demo writes a folder of files)")
    assert (tmp_path / "walk.bvh").read_text() == "mine"


# ----------------------------------------------------------------------------- 15. the library's boundaries
@pytest.mark.parametrize("online", [False, True], ids=["fitted", "online"])
def test_r15_streams_refuse_what_the_line_protocol_refuses(online):
    neutral, proud = ms.demo_clips()
    stream = (ms.OnlineStyleStream(proud, neutral.skeleton) if online
              else ms.StyleStream(ms.StyleTransfer(timing="keep").fit(neutral, proud)))
    n = neutral.skeleton.n_channels
    with pytest.raises(ms.StreamError, match="a frame must be an array of numbers, got str"):
        stream.process("1 2 3")
    for bad, shown in ((np.nan, "nan"), (1e300, "1e\\+300"), (-np.inf, "-inf")):
        frame = neutral.channels[0].copy()
        frame[4] = bad
        with pytest.raises(ms.StreamError, match=rf"frame 1: value {shown} is not finite or out of range "
                                                 r"\(Xrotation of joint 'Hips', beyond ±1,000,000 degrees\)"):
            stream.process(frame)
        rows = np.repeat(neutral.channels[:1], 3, axis=0)
        rows[2, 4] = bad
        with pytest.raises(ms.StreamError, match=rf"frame 3: value {shown}"):
            stream.process_block(rows)
    with pytest.raises(ms.StreamError, match="a block of frames must be an array of numbers"):
        stream.process_block([["a"] * n])
    assert stream.process_block(neutral.channels[:3]).shape == (3, n)  # nothing refused was taken in


# ----------------------------------------------------------------------------- 5. huge ASF/AMC files
@pytest.mark.parametrize("which", ["amc", "asf"])
@pytest.mark.parametrize("source", ["/dev/zero", "sparse"])
def test_r5_an_endless_or_sparse_asf_amc_is_refused_in_bounded_memory(tmp_path, which, source):
    from test_asf import write as write_asf

    amc, asf = write_asf(tmp_path)
    bad = source
    if source == "sparse":
        bad = tmp_path / f"sparse.{which}"
        with open(bad, "wb") as handle:
            handle.truncate(1 << 30)  # 1 GiB of NUL bytes, none on disk
    args = [bad, "--asf", asf] if which == "amc" else [amc, "--asf", bad]
    proc = run_cli("convert", *args, "-o", tmp_path / "z.bvh", limits={"RLIMIT_AS": 2 << 30}, timeout=60)
    user_error(proc, f"{bad}:1: a NUL byte: this is binary data, not an ASF or AMC text file")
    assert not (tmp_path / "z.bvh").exists()


def test_r5_long_lines_large_files_and_huge_frame_numbers_are_refused(tmp_path):
    from test_asf import write as write_asf

    from motionstyle.io.asf import MAX_ASF_BYTES, read_amc, read_asf

    amc, asf = write_asf(tmp_path)
    skeleton = read_asf(asf)
    (tmp_path / "long.amc").write_text(":FULLY-SPECIFIED\n1\nroot " + "0 " * 40_000 + "\n")
    with pytest.raises(ms.BvhError, match=r"long.amc:3: a line longer than 64 KiB"):
        read_amc(tmp_path / "long.amc", skeleton)
    (tmp_path / "number.amc").write_text(":FULLY-SPECIFIED\n" + "1" * 5000 + "\n")
    with pytest.raises(ms.BvhError, match=r"number.amc:2: frame number '1111.*' is too large"):
        read_amc(tmp_path / "number.amc", skeleton)
    (tmp_path / "big.asf").write_bytes(b"#\n" * (MAX_ASF_BYTES // 2 + 1))
    with pytest.raises(ms.BvhError, match=r"big.asf: larger than 16 MiB, more than this reader takes"):
        read_asf(tmp_path / "big.asf")
    (tmp_path / "cr.asf").write_bytes(b"# a\r# b\r\n# c\r\x00")
    with pytest.raises(ms.BvhError, match=r"cr.asf:4: a NUL byte"):
        read_asf(tmp_path / "cr.asf")


@pytest.mark.parametrize("path", ["a\0b", None, 3.5])
def test_r15_a_path_that_is_not_one_is_a_read_error(path):
    from motionstyle.io.asf import read_asf

    with pytest.raises(ms.BvhError, match="cannot read: "):
        ms.read_bvh(path)
    with pytest.raises(ms.BvhError, match="cannot read: "):
        read_asf(path)


# ----------------------------------------------------------------------------- 12. empty clips
def test_r12_a_clip_of_no_frames_is_refused_by_the_bvh_writer_and_round_trips_through_npz(tmp_path):
    from motionstyle.io.npz import read_npz, write_npz

    walk = ms.demo_walk()
    empty = walk.with_channels(np.zeros((0, walk.skeleton.n_channels)))
    with pytest.raises(ms.MotionError, match=r"z.bvh: refusing to write a clip of 0 frames"):
        ms.write_bvh(empty, tmp_path / "z.bvh")
    assert not (tmp_path / "z.bvh").exists()
    write_npz(empty, tmp_path / "z.npz")
    back = read_npz(tmp_path / "z.npz")
    assert back.n_frames == 0 and back.skeleton == walk.skeleton and back.frame_time == walk.frame_time


# ----------------------------------------------------------------------------- 17. huge numbers in the hierarchy
@pytest.mark.parametrize("token", ["1" * 1_000_000, "0." + "0" * 1_000_000 + "1", "1" * 65])
def test_r17_a_long_number_token_in_an_offset_is_refused_at_once(token):
    with pytest.raises(ms.BvhError, match=r"x.bvh:8:14: number '[0-9.]{40}\.\.\. \(\d+ characters\)' is longer "
                                          r"than 64 characters"):
        parse(MINIMAL.replace("OFFSET 0 -10 0", f"OFFSET 0 {token} 0"))


def test_r17_a_number_of_64_characters_is_read():
    token = "1." + "0" * 62
    assert parse(MINIMAL.replace("OFFSET 0 -10 0", f"OFFSET 0 {token} 0")).skeleton.offsets[1, 1] == 1.0


# ----------------------------------------------------------------------------- 18. absurd arguments, spoofing names
@pytest.mark.parametrize("value, reason", [("0", "got 0"), ("-3", "got -3"), ("two", "got 'two'")])
def test_r18_a_worker_count_below_one_is_refused(tmp_path, capsys, value, reason):
    from motionstyle.cli import main

    (tmp_path / "in").mkdir()
    ms.write_bvh(ms.demo_walk(), tmp_path / "in" / "w.bvh")
    assert main(["batch", str(tmp_path / "in"), "--style", str(tmp_path / "in" / "w.bvh"), "-o",
                 str(tmp_path / "out"), f"--workers={value}"]) == 2
    assert f"argument --workers: must be a positive whole number, {reason}" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("spec", ["=ref.bvh", "upper-body=", " =ref.bvh"])
def test_r18_a_style_part_without_a_name_or_a_file_is_refused(tmp_path, capsys, spec):
    from motionstyle.cli import main

    ms.write_bvh(ms.demo_walk(), tmp_path / "ref.bvh")
    ms.write_bvh(ms.demo_walk(), tmp_path / "w.bvh")
    spec = spec.replace("ref.bvh", str(tmp_path / "ref.bvh"))
    assert main(["transfer", str(tmp_path / "w.bvh"), "--style", spec, "-o", str(tmp_path / "o.bvh")]) == 2
    assert "PART=REF needs a body part and a reference on either side of '='" in capsys.readouterr().err
    assert not (tmp_path / "o.bvh").exists()


def test_r18_a_strength_naming_a_part_twice_is_refused(tmp_path, capsys):
    from motionstyle.cli import main

    ms.write_bvh(ms.demo_walk(), tmp_path / "w.bvh")
    args = ["transfer", str(tmp_path / "w.bvh"), "--style", str(tmp_path / "w.bvh"), "-o", str(tmp_path / "o.bvh")]
    assert main([*args, "--strength", "upper-body=0.5, upper-body =1"]) == 2
    assert "argument --strength: 'upper-body' is given twice in" in capsys.readouterr().err
    assert not (tmp_path / "o.bvh").exists()


def test_r18_motion_on_the_frames_line_is_refused_with_the_reason():
    with pytest.raises(ms.BvhError, match=r"x.bvh:16:1: MOTION must stand alone on its line"):
        parse(MINIMAL.replace("MOTION\nFrames:", "MOTION Frames:"))


@pytest.mark.parametrize("char", ["\u202e", "\u200b", "\u200d", "\u2066", "\ufeff", "\u061c"])
def test_r18_joint_names_with_invisible_formatting_characters_are_refused(char):
    code = f"U\\+{ord(char):04X}"
    with pytest.raises(ms.BvhError, match=rf"x.bvh:6:9: joint name 'Le.*g' contains the invisible formatting "
                                          rf"character {code}"):
        parse(MINIMAL.replace("JOINT Leg", f"JOINT Le{char}g"))


def test_r18_asf_bone_names_with_invisible_formatting_characters_are_refused(tmp_path):
    from test_asf import ASF

    from motionstyle.io.asf import read_asf

    (tmp_path / "s.asf").write_text(ASF.replace("name upper", "name up\u202eper"))
    with pytest.raises(ms.BvhError, match=r"s.asf:\d+: bone name 'up\\u202eper' contains the invisible formatting "
                                          r"character U\+202E"):
        read_asf(tmp_path / "s.asf")


def test_r18_info_escapes_the_names_it_prints(tmp_path, capsys):
    from motionstyle.cli import main

    take = tmp_path / "take\u202e1\u200b.bvh"
    ms.write_bvh(ms.demo_walk(), take)
    assert main(["fit", str(take), "-o", str(tmp_path / "m.style")]) == 0
    capsys.readouterr()
    assert main(["info", str(tmp_path / "m.style")]) == 0
    out = capsys.readouterr().out
    assert "take\\u202e1\\u200b.bvh" in out and "\u202e" not in out and "\u200b" not in out


# ----------------------------------------------------------------------------- 16. very wide skeletons
@pytest.mark.slow
def test_r16_a_flat_skeleton_of_20000_joints_is_restyled_in_bounded_memory(tmp_path):
    from test_hostile_input import _wide_file

    _wide_file(tmp_path / "wide.bvh", 20_000, frames=5)
    _wide_file(tmp_path / "ref.bvh", 25, frames=40)
    proc = run_cli("transfer", tmp_path / "wide.bvh", "--style", tmp_path / "ref.bvh", "-o", tmp_path / "o.bvh",
                   limits={"RLIMIT_AS": 3 << 30}, timeout=300)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert ms.read_bvh(tmp_path / "o.bvh").skeleton.n_joints == 20_000


# ----------------------------------------------------------------------------- polish
def test_evaluate_says_why_a_style_model_cannot_be_its_reference(tmp_path, capsys):
    from motionstyle.cli import main

    walk = tmp_path / "w.bvh"
    ms.write_bvh(ms.demo_walk(), walk)
    assert main(["fit", str(walk), "-o", str(tmp_path / "w.style")]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(walk), str(tmp_path / "w.style"), str(walk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionstyle: error: ") and err.count("\n") == 1
    assert "w.style: evaluate needs the reference clip (a BVH file), not a style model" in err


def _online_warnings(input_clip: ms.Motion, reference: ms.Motion) -> list[str]:
    import warnings

    stream = ms.OnlineStyleStream(reference, input_clip.skeleton, frame_time=input_clip.frame_time, warmup=60)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        stream.process_block(input_clip.channels[:60])
    return [str(w.message) for w in caught if "different content" in str(w.message)]


def test_an_online_walk_against_a_walk_is_not_called_standing():
    walk, proud = (ms.read_bvh(bandai(name)) for name in ("walk_normal_001", "walk_proud_001"))
    assert _online_warnings(walk, proud) == []
    stream = ms.OnlineStyleStream(proud, walk.skeleton)
    assert stream.frame_time == proud.frame_time  # the default: the reference's


def test_an_online_gesture_against_a_walk_is_still_called_standing():
    bye, proud = (ms.read_bvh(bandai(name)) for name in ("bye_normal_001", "walk_proud_001"))
    (note,) = _online_warnings(bye, proud)
    assert "(a locomotion against a standing clip)" in note


@pytest.mark.parametrize("frame_time", [0.0, 1e-300, float("nan"), "fast"])
def test_an_online_stream_refuses_a_frame_time_no_clip_can_have(frame_time):
    walk = ms.demo_walk()
    with pytest.raises(ms.StreamError, match="frame_time must be"):
        ms.OnlineStyleStream(walk, walk.skeleton, frame_time=frame_time)


@pytest.mark.parametrize("argv, suggestion", [
    (["transfr"], "(did you mean 'transfer'?)"),
    (["transfer", "{w}", "--style", "{w}", "-o", "{o}", "--method", "MK"], "(did you mean 'mk'?)"),
    (["transfer", "{w}", "--style", "{w}", "-o", "{o}", "--joints", "upperbody"], "(did you mean 'upper-body'?)"),
    (["transfer", "{w}", "--style", "{w}", "-o", "{o}", "--joints", "leftforearm"], "(did you mean 'LeftForeArm'?)"),
])
def test_a_mistyped_command_setting_group_or_joint_gets_the_closest_name(tmp_path, capsys, argv, suggestion):
    from motionstyle.cli import main

    ms.write_bvh(ms.demo_walk(), tmp_path / "w.bvh")
    assert main([a.format(w=tmp_path / "w.bvh", o=tmp_path / "o.bvh") for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and suggestion in err, err


def test_nothing_close_suggests_nothing():
    from motionstyle.groups import BodyGroups

    with pytest.raises(ms.SkeletonError) as caught:
        BodyGroups.from_skeleton(ms.demo_walk().skeleton).select("zzz")
    assert "did you mean" not in str(caught.value)
    with pytest.raises(ms.SkeletonError, match=r"no joint named 'Hipz' \(did you mean 'Hips'\?\)"):
        ms.demo_walk().skeleton.index("Hipz")


@pytest.mark.parametrize("command", ["export", "evaluate", "transfer", "render", "stream"])
def test_help_is_wrapped_to_the_terminal(command):
    import os

    proc = subprocess.run([sys.executable, "-m", "motionstyle", command, "--help"], capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "80"})
    assert proc.returncode == 0
    long = [line for line in proc.stdout.splitlines() if len(line) > 80 and not line.startswith("  motionstyle ")]
    assert long == []
    assert "examples:\n  motionstyle" in proc.stdout or command not in ("export", "evaluate")


def test_a_highlighted_output_keeps_its_sides_colours_on_the_joints(tmp_path):
    pytest.importorskip("PIL")
    from PIL import Image

    from motionstyle.render.preview import render_preview
    from motionstyle.render.scene import COLOURS, LEFT, RIGHT

    neutral, proud = ms.demo_clips()
    styled = ms.StyleTransfer(timing="keep").fit(neutral, proud).transform(neutral)
    for kind in ("jitter", "change"):
        render_preview([neutral, proud, styled], tmp_path / f"{kind}.png", highlight=kind, start=2.0, size=480)
        panel = np.asarray(Image.open(tmp_path / f"{kind}.png").convert("RGB"))[:, 960:]  # the output's
        for side in (LEFT, RIGHT):
            assert (panel == COLOURS[side]).all(axis=-1).sum() > 20, (kind, side)


def test_legend_numbers_that_would_overlap_are_left_out():
    pytest.importorskip("PIL")
    from motionstyle.render.highlight import HEAT, Highlight
    from motionstyle.render.preview import _font, _tick_labels

    font = _font(12)
    for high, shown in ((40.0, ["", "1", "40"]), (2.0, ["0", "1", "2"])):
        scale = Highlight("jitter", np.zeros((1, 1)), 0.0, high, ((0.0, "0"), (1.0, "1"), (high, f"{high:g}")), HEAT,
                          "", "")
        placed = _tick_labels(scale, 4, 188, font.getlength)
        assert [text for _, text, _ in placed] == shown
        boxes = sorted((x - font.getlength(t) / 2, x + font.getlength(t) / 2) for x, t, _ in placed if t)
        assert all(a[1] <= b[0] for a, b in zip(boxes, boxes[1:]))


def test_a_joint_map_naming_a_missing_joint_gets_the_closest_name(tmp_path):
    from motionstyle.roles import read_joint_map

    skeleton = ms.demo_walk().skeleton
    (tmp_path / "map.json").write_text('{"LeftForarm": "LeftForeArm"}')
    with pytest.raises(ms.SkeletonError, match=r"no joint 'LeftForarm' in the input skeleton \(did you mean "
                                               r"'LeftForeArm'\?\)"):
        read_joint_map(tmp_path / "map.json", skeleton, skeleton)
    (tmp_path / "map.json").write_text('{"LeftForeArm": "leftforearm_"}')
    with pytest.raises(ms.SkeletonError, match=r"in the reference skeleton \(did you mean 'LeftForeArm'\?\)"):
        read_joint_map(tmp_path / "map.json", skeleton, skeleton)


def test_r15_estimators_name_the_argument_that_is_not_a_clip():
    import warnings

    neutral, proud = ms.demo_clips()
    with pytest.raises(ms.SettingsError, match=r"up must be a non-zero 3-vector, got 'q'"):
        ms.StyleTransfer(up="q", timing="keep").fit(neutral, proud)
    with pytest.raises(ms.SettingsError, match="source must be a Motion or a ClipSource .*got NoneType"):
        ms.StyleTransfer(timing="keep").fit(None, proud)
    with pytest.raises(ms.SettingsError, match="reference must be a Motion, a ClipSource or a StyleModel"):
        ms.StyleTransfer(timing="keep").fit(neutral, "proud.bvh")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        fitted = ms.StyleTransfer(timing="keep").fit(neutral, proud)
    with pytest.raises(ms.SettingsError, match="motion must be a Motion or a ClipSource .*got ndarray"):
        fitted.transform(np.zeros((3, 4)))
