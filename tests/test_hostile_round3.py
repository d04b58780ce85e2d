"""Hostile input, round three: absurd frame times, still clips, broken standard streams, huge
ASF/AMC files, slow TCP clients, markup in names, deep map files, absurd settings, empty clips,
nested batch folders, the library's own boundaries, very wide skeletons, spoofing names.

Tests are numbered by the case they cover (``test_r1_...`` for the first).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import bandai
from test_bvh import MINIMAL
from test_hostile_input import parse, run_cli, user_error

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
