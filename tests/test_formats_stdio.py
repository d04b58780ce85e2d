"""`-` on the command line: standard input for the files a command reads, standard output for
`-o -` of BVH output (transfer, convert), through real pipes; nothing reaches the pipe on failure."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import BinaryIO

import numpy as np
import pytest
from make_fixtures import cmu_skeleton, random_motion
from test_asf import write as write_asf

import motionstyle as ms


def run(*args: object, stdin: bytes | BinaryIO = b"") -> subprocess.CompletedProcess[bytes]:
    """``motionstyle ARGS`` with ``stdin`` through a pipe (bytes) or as the file itself (a `<` redirection)."""
    feed = {"input": stdin} if isinstance(stdin, bytes) else {"stdin": stdin}
    return subprocess.run([sys.executable, "-m", "motionstyle", *map(str, args)], capture_output=True, timeout=120,
                          **feed)


@pytest.fixture
def clips(tmp_path):
    ms.write_bvh(random_motion(cmu_skeleton(), 120, seed=1), tmp_path / "walk.bvh")
    ms.write_bvh(random_motion(cmu_skeleton(), 150, seed=2, scale=35), tmp_path / "proud.bvh")
    return tmp_path


def one_error_line(proc: subprocess.CompletedProcess[bytes]) -> str:
    err = proc.stderr.decode()
    assert proc.returncode == 2 and "Traceback" not in err, err
    assert err.count("\n") == 1 and err.startswith("motionstyle: error: "), err
    return err


def test_transfer_from_a_pipe_or_a_redirected_file_to_standard_output(clips):
    walk, proud = clips / "walk.bvh", clips / "proud.bvh"
    joints = ["--joints", "Spine,LeftArm"]
    assert run("transfer", walk, "--style", proud, *joints, "-o", clips / "file.bvh").returncode == 0
    expected = (clips / "file.bvh").read_bytes()
    piped = run("transfer", "-", "--style", proud, *joints, "-o", "-", stdin=walk.read_bytes())
    assert piped.returncode == 0, piped.stderr
    assert piped.stdout == expected and b"wrote <stdout>: 2 joints restyled" in piped.stderr
    with walk.open("rb") as redirected:  # `< walk.bvh`: a regular file, read once per pass
        again = run("transfer", "-", "--style", proud, *joints, "-o", "-", stdin=redirected)
    assert again.returncode == 0 and again.stdout == expected
    assert sorted(p.name for p in clips.iterdir()) == ["file.bvh", "proud.bvh", "walk.bvh"]  # no file named "-"


def test_a_failed_transfer_sends_nothing_down_the_pipe(clips):
    skel = ms.Skeleton(("Root", "Hips", "Leg"), np.array([-1, 0, 1]), np.zeros((3, 3)),
                       (("Zrotation", "Xrotation", "Yrotation"),) * 1 + (("Xposition", "Yposition", "Zposition",
                        "Zrotation", "Xrotation", "Yrotation"),) * 2, (None, None, np.array([0.0, -5.0, 0.0])))
    moving = random_motion(skel, 60, seed=3)
    rows = moving.channels.copy()
    rows[:, 9] = np.linspace(0, 5, 60)  # the leg's X position moves: not foldable
    ms.write_bvh(moving.with_channels(rows), clips / "moving.bvh")
    proc = run("transfer", "-", "--style", clips / "moving.bvh", "--positions", "root", "--timing", "keep", "-o", "-",
               stdin=(clips / "moving.bvh").read_bytes())
    assert "<stdout>: --positions root cannot fold the position channels of joint 'Leg'" in one_error_line(proc)
    assert proc.stdout == b""


def test_info_evaluate_export_and_fit_read_standard_input(clips):
    walk, proud = clips / "walk.bvh", clips / "proud.bvh"
    info = run("info", "-", "--json", stdin=walk.read_bytes())
    assert info.returncode == 0 and json.loads(info.stdout)["file"] == "<stdin>"
    assert json.loads(info.stdout)["frames"] == 120 and len(json.loads(info.stdout)["joints"]) == 29
    assert run("transfer", walk, "--style", proud, "-o", clips / "out.bvh").returncode == 0
    piped = run("evaluate", walk, proud, "-", "--json", stdin=(clips / "out.bvh").read_bytes())
    direct = run("evaluate", walk, proud, clips / "out.bvh", "--json")
    assert piped.returncode == direct.returncode == 0
    assert json.loads(piped.stdout)["joints"] == json.loads(direct.stdout)["joints"]
    assert run("export", "-", "-o", clips / "walk.npz", stdin=walk.read_bytes()).returncode == 0
    assert np.array_equal(np.load(clips / "walk.npz")["channels"], ms.read_bvh(walk).channels)
    assert run("fit", "-", proud, "-o", clips / "both.style", stdin=walk.read_bytes()).returncode == 0
    assert ms.load_style_model(clips / "both.style").sources == ("<stdin>", str(proud))


def test_render_reads_a_clip_from_standard_input(clips):
    ms.write_bvh(random_motion(cmu_skeleton(), 6, seed=5), clips / "short.bvh")
    proc = run("render", "-", clips / "short.bvh", "-o", clips / "two.gif", "--size", "64",
               stdin=(clips / "short.bvh").read_bytes())
    assert proc.returncode == 0, proc.stderr
    assert (clips / "two.gif").read_bytes().startswith(b"GIF")


def test_convert_reads_the_amc_from_standard_input_and_writes_standard_output(tmp_path):
    amc, asf = write_asf(tmp_path)
    assert run("convert", amc, "--asf", asf, "-o", tmp_path / "file.bvh").returncode == 0
    piped = run("convert", "-", "--asf", asf, "-o", "-", "--positions", "root", stdin=amc.read_bytes())
    assert piped.returncode == 0, piped.stderr
    assert piped.stdout == (tmp_path / "file.bvh").read_bytes()  # its only position channels are the root's


@pytest.mark.parametrize("args, message", [
    (["export", "{walk}", "-o", "-"], "only BVH output (transfer, convert) can go to standard output"),
    (["render", "{walk}", "-o", "-"], "only BVH output (transfer, convert) can go to standard output"),
    (["fit", "{walk}", "-o", "-"], "only BVH output (transfer, convert) can go to standard output"),
    (["evaluate", "-", "-", "{walk}"], "only one input can be '-' (standard input)"),
    (["render", "-", "{walk}", "-", "-o", "{out}"], "only one input can be '-' (standard input)"),
], ids=["export", "render", "fit", "evaluate-twice", "render-twice"])
def test_what_standard_input_and_output_cannot_do_is_refused(clips, args, message):
    proc = run(*[a.format(walk=clips / "walk.bvh", out=clips / "x.gif") for a in args])
    err = proc.stderr.decode()
    assert proc.returncode == 2 and message in err and "Traceback" not in err, err
    assert proc.stdout == b""


def test_a_bad_clip_on_standard_input_is_named_stdin(clips):
    text = (clips / "walk.bvh").read_text().replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation",
                                                      1)
    err = one_error_line(run("info", "-", stdin=text.encode()))
    assert err.startswith("motionstyle: error: <stdin>:9:") and "CHANNELS says 3 but lists 1 names" in err
    proc = run("transfer", "-", "--style", clips / "proud.bvh", "-o", "-", stdin=b"not a clip")
    assert "<stdin>:1:1: not a BVH file" in one_error_line(proc) and proc.stdout == b""


def test_a_style_from_standard_input_is_refused_in_one_line(tmp_path):
    ms.write_bvh(ms.demo_walk(seconds=0.5), tmp_path / "walk.bvh")
    done = subprocess.run([sys.executable, "-m", "motionstyle", "transfer", str(tmp_path / "walk.bvh"), "--style", "-",
                           "-o", str(tmp_path / "out.bvh")], input="", capture_output=True, text=True)
    assert done.returncode == 2 and "--style cannot read standard input" in done.stderr
    assert done.stderr.count("\n") == 1 and not (tmp_path / "out.bvh").exists()
