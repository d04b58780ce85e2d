"""The command line: demo, info, transfer, exit codes and safe outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import bandai

import motionstyle as ms
from motionstyle.cli import main


def test_demo_writes_three_files_and_reports_distances(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    files = sorted(p.name for p in (tmp_path / "demo").iterdir())
    assert files == ["neutral_walk.bvh", "neutral_walk_proud.bvh", "preview.mp4", "proud_walk.bvh", "stats.png"]
    mean_line = next(line for line in out.splitlines() if line.strip().startswith("mean"))
    before, after = map(float, mean_line.split()[1:])
    assert before > 1.0 and after < 0.25 * before
    spine = next(line for line in out.splitlines() if line.strip().startswith("Spine "))
    assert float(spine.split()[2]) < 0.5 * float(spine.split()[1])
    styled = ms.read_bvh(tmp_path / "demo" / "neutral_walk_proud.bvh")
    neutral = ms.read_bvh(tmp_path / "demo" / "neutral_walk.bvh")
    assert neutral.n_frames == 120 and styled.frame_time == neutral.frame_time  # retimed to the proud walk's tempo
    proud = ms.read_bvh(tmp_path / "demo" / "proud_walk.bvh")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        assert styled.n_frames == ms.StyleTransfer().fit(neutral, proud).transform(neutral).n_frames
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 2  # exists: refuses without --force
    assert "already exists" in capsys.readouterr().err
    assert main(["demo", "-o", str(tmp_path / "demo"), "--force"]) == 0


def test_info_prints_tree_and_groups(capsys):
    assert main(["info", str(bandai("walk_normal_001"))]) == 0
    out = capsys.readouterr().out
    assert "195 frames" in out and "30.00 fps" in out and "22 joints" in out
    assert "order ZXY" in out
    assert "left-leg    UpperLeg_L, LowerLeg_L, Foot_L, Toes_L" in out


def test_transfer_upper_body_and_named_joints(tmp_path, capsys):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    out = tmp_path / "out.bvh"
    assert main(["transfer", "--timing", "keep", "--precision", "shortest",
                 str(src), "--style", str(ref), "--joints", "upper-body", "-o", str(out)]) == 0
    assert "12 joints restyled" in capsys.readouterr().err
    styled, source = ms.read_bvh(out), ms.read_bvh(src)
    legs = [j for j, n in enumerate(source.skeleton.names) if "Leg" in n or "Foot" in n or "Toes" in n]
    cols = np.concatenate([source.skeleton.channel_starts[j] + np.arange(6) for j in legs])
    assert np.array_equal(styled.channels[:, cols], source.channels[:, cols])
    expected = ms.StyleTransfer(joints="upper-body", timing="keep").fit(source, ms.read_bvh(ref)).transform(source)
    assert np.array_equal(styled.channels, expected.channels)
    out2 = tmp_path / "out2.bvh"
    assert main(["transfer", "--timing", "keep",
                 str(src), "--style", str(ref), "--joints", "Spine,Chest,Neck,Head", "-o", str(out2)]) == 0


def test_transfer_refuses_existing_output_and_input_as_output(tmp_path, capsys):
    src = tmp_path / "walk.bvh"
    src.write_bytes(bandai("walk_normal_001").read_bytes())
    ref = bandai("walk_proud_001")
    original = src.read_bytes()
    for target in (str(src), str(tmp_path / "." / "walk.bvh")):
        assert main(["transfer", str(src), "--style", str(ref), "-o", target, "--force"]) == 2
        assert "refusing to write over the input" in capsys.readouterr().err
    (tmp_path / "link.bvh").symlink_to(src)
    assert main(["transfer", str(src), "--style", str(ref), "-o", str(tmp_path / "link.bvh"), "--force"]) == 2
    assert src.read_bytes() == original
    existing = tmp_path / "existing.bvh"
    existing.write_text("mine")
    assert main(["transfer", str(src), "--style", str(ref), "-o", str(existing)]) == 2
    assert existing.read_text() == "mine"


@pytest.mark.parametrize(
    "args, message",
    [
        (["transfer", "{bad}", "--style", "{ref}", "-o", "{out}"], r"bad.bvh:9:14: CHANNELS says 6 but lists 5 names"),
        (["transfer", "{missing}", "--style", "{ref}", "-o", "{out}"], r"missing.bvh: cannot read"),
        (["transfer", "{ref}", "--style", "{ref}", "-o", "{out}", "--joints", "Tail"], r"'Tail' is neither a joint"),
        (["info", "{bad}"], r"bad.bvh:9:14"),
        (["transfer", "{ref}"], r"the following arguments are required"),
        (["frobnicate"], r"invalid choice"),
    ],
    ids=["bad-file", "missing-file", "unknown-joint", "info-bad-file", "missing-args", "bad-command"],
)
def test_user_errors_exit_2_with_one_line_and_no_traceback(args, message, tmp_path):
    lines = bandai("walk_normal_001").read_text().splitlines(keepends=True)
    lines[8] = lines[8].replace(" Yrotation", "")  # Hips: CHANNELS 6 with five names
    bad = tmp_path / "bad.bvh"
    bad.write_text("".join(lines))
    paths = {"bad": bad, "ref": bandai("walk_proud_001"), "out": tmp_path / "o.bvh",
             "missing": tmp_path / "missing.bvh"}
    argv = [a.format(**paths) for a in args]
    proc = subprocess.run([sys.executable, "-m", "motionstyle", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert __import__("re").search(message, proc.stderr), proc.stderr
    assert not (tmp_path / "o.bvh").exists()


def test_help_everywhere():
    for argv in ([], ["demo"], ["info"], ["transfer"]):
        proc = subprocess.run([sys.executable, "-m", "motionstyle", *argv, "--help"], capture_output=True, text=True)
        assert proc.returncode == 0 and "usage: motionstyle" in proc.stdout


@pytest.mark.slow
def test_sigterm_stops_a_transfer_with_143_and_no_temporary(tmp_path):
    import signal
    import time

    from make_fixtures import chain_skeleton, random_motion

    clip = random_motion(chain_skeleton(30), n_frames=100_000, seed=5)
    ms.write_bvh(clip, tmp_path / "long.bvh")
    ms.write_bvh(random_motion(chain_skeleton(30), seed=6), tmp_path / "ref.bvh")
    proc = subprocess.Popen([sys.executable, "-m", "motionstyle", "transfer", str(tmp_path / "long.bvh"),
                             "--style", str(tmp_path / "ref.bvh"), "-o", str(tmp_path / "out.bvh")],
                            stderr=subprocess.PIPE, text=True)
    while not list(tmp_path.glob(".*.tmp")):  # ready: the output's temporary file is being written
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)  # a hang guard
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "terminated" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.bvh", "ref.bvh"]


def test_info_into_a_closed_pipe_exits_quietly(tmp_path):
    from make_fixtures import chain_skeleton

    ms.write_bvh(ms.Motion(chain_skeleton(200), np.zeros((2, chain_skeleton(200).n_channels)), 1 / 30),
                 tmp_path / "wide.bvh")
    proc = subprocess.run(f"{sys.executable} -m motionstyle info {tmp_path / 'wide.bvh'} | head -1",
                          shell=True, capture_output=True, text=True)
    assert proc.stdout.count("\n") == 1 and "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_outputs_of_a_format_the_command_does_not_write_are_refused_in_one_line(tmp_path):
    import subprocess
    import sys

    for args in (["transfer", "walk.bvh", "--style", "proud.bvh", "-o", str(tmp_path / "t.npz")],
                 ["transfer", "walk.bvh", "--style", "proud.bvh", "-o", str(tmp_path / "t.fbx")],
                 ["convert", "a.amc", "--asf", "a.asf", "-o", str(tmp_path / "x.glb")],
                 ["convert", "a.amc", "-o", str(tmp_path / "x.bvh")]):
        done = subprocess.run([sys.executable, "-m", "motionstyle", *args], capture_output=True, text=True)
        assert done.returncode == 2, args
        assert done.stderr.count("\n") == 1 and done.stderr.startswith("motionstyle: error: "), done.stderr
        assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["transfer", "fit", "plot"])
def test_an_output_that_is_a_folder_is_named_as_one(tmp_path, capsys, command):
    """An existing folder given as the output file is refused as a folder (it was refused for
    its missing suffix, which is not the point)."""
    (tmp_path / "out").mkdir()
    walk, proud = str(bandai("walk_normal_001")), str(bandai("walk_proud_001"))
    args = {"transfer": ["transfer", walk, "--style", proud], "fit": ["fit", proud],
            "plot": ["plot", walk, proud, walk]}[command]
    assert main([*args, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "is a folder; give the output file's name" in err and "suffix" not in err
    assert list((tmp_path / "out").iterdir()) == []


def test_a_style_model_as_the_reference_of_plot_is_refused_as_evaluate_refuses_it(tmp_path, capsys):
    """Both commands measure the reference's frames: a model is named as one, with the remedy
    (plot said "not a BVH file: expected 'HIERARCHY'")."""
    model = tmp_path / "tired.style"
    walk, tired = str(bandai("walk_normal_001")), str(bandai("walk_tired_001"))
    assert main(["fit", tired, "-o", str(model)]) == 0
    capsys.readouterr()
    for args in (["plot", walk, str(model), walk, "--joint", "Hips", "-o", str(tmp_path / "p.png")],
                 ["evaluate", walk, str(model), walk]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert f"{args[0]} needs the reference clip (a BVH file), not a style model" in err, err
        assert "give one of the clips it was fitted on" in err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("option", [["--warmup", "5"], ["--forgetting", "0.99"], ["--refit-every", "3"]])
def test_an_online_option_without_online_is_refused_not_ignored(capsys, option):
    walk, sad = str(bandai("walk_normal_001")), str(bandai("walk_sad_001"))
    assert main(["stream", "--style", sad, "--skeleton", walk, *option]) == 2
    assert f"stream: {option[0]} only with --online" in capsys.readouterr().err


def test_the_first_compile_of_a_kernel_is_announced_once_and_a_cached_one_not_at_all(capsys, monkeypatch):
    from numba import njit

    from motionstyle import kernels  # noqa: F401 (its loading starts the watch)
    from motionstyle.progress import on_first_compile

    assert main(["--version"]) == 0  # the CLI sets its notice
    capsys.readouterr()
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # shown on a terminal only, as progress is

    def probe(x):
        return x + 1

    probe.__module__ = "motionstyle.probe"  # compiled as one of ours, not cached
    foreign = njit(lambda x: x * 2)
    assert foreign(2) == 4  # another package's compile: no notice
    assert capsys.readouterr().err == ""
    assert njit(probe)(1) == 2 and njit(probe)(1.5) == 2.5  # two compiles, one notice
    assert capsys.readouterr().err.count("compiling kernels for this install") == 1
    assert kernels.euler_quats(np.zeros((1, 1, 3)), np.array([[2, 0, 1]])).shape == (1, 1, 4)  # cached
    assert capsys.readouterr().err == ""
    on_first_compile(None)


def test_kernels_are_cached_in_the_temporary_folder_where_numba_finds_no_writable_one(monkeypatch):
    import tempfile

    import numba

    from motionstyle import progress

    def no_locator(**options):  # what Numba raises for a read-only package and home folder
        raise RuntimeError("cannot cache function '_cache_probe': no locator available")

    monkeypatch.setattr(numba, "njit", no_locator)
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    with pytest.warns(ms.MotionStyleWarning, match="no writable folder"):
        progress._find_cache_folder()
    assert numba.config.CACHE_DIR == os.path.join(tempfile.gettempdir(), "motionstyle-kernels")


def test_an_argument_error_names_the_program_once(capsys):
    assert main(["transfer", "walk.bvh", "--style", "proud.bvh", "--space", "eular", "-o", "out.bvh"]) == 2
    assert capsys.readouterr().err == ("motionstyle: error: transfer: argument --space: invalid choice: 'eular' "
                                       "(choose from 'euler', 'rotvec') (did you mean 'euler'?) (see motionstyle "
                                       "transfer --help)\n")
    assert main(["tranfser"]) == 2
    assert capsys.readouterr().err.startswith("motionstyle: error: argument COMMAND: invalid choice: 'tranfser'")


def test_an_output_folder_that_does_not_exist_is_refused_before_any_file_is_read(tmp_path, capsys):
    missing_input, output = tmp_path / "no-such-walk.bvh", tmp_path / "no-such-folder" / "out.bvh"
    assert main(["transfer", str(missing_input), "--style", str(missing_input), "-o", str(output)]) == 2
    assert capsys.readouterr().err == f"motionstyle: error: {output}: cannot write: No such file or directory\n"


def test_traceback_shows_the_stack_and_keeps_the_user_error_status(tmp_path, capsys):
    missing = tmp_path / "no-such-walk.bvh"
    assert main(["--traceback", "info", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):")
    assert err.endswith(f"motionstyle: error: {missing}: cannot read: No such file or directory\n")


class _InterruptedImport:
    """A Ctrl-C arriving while a compiled module initialises: the import fails, the interrupt is
    its context (as SciPy's extension modules report it)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("initialization failed")  # noqa: B904 (the interrupt stays its context)


def test_ctrl_c_while_a_module_loads_is_an_interruption(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.delitem(sys.modules, "motionstyle.demo", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_InterruptedImport("motionstyle.demo"), *sys.meta_path])
    assert main(["demo", "-o", str(tmp_path / "demo"), "--preview", "none"]) == 130
    assert capsys.readouterr().err.strip().endswith("motionstyle: interrupted")


@pytest.mark.parametrize(("command", "wrong"), [
    (["fit", "{walk}", "-o", "{tmp}/model.bvh"], "model.bvh"),
    (["plot", "{walk}", "{walk}", "{walk}", "--joint", "Head", "-o", "{tmp}/stats.txt"], "stats.txt"),
    (["view", "{walk}", "-o", "{tmp}/player.png"], "player.png"),
])
def test_an_output_with_another_formats_suffix_is_refused(tmp_path, capsys, command, wrong):
    """A model written as .bvh is read back as a model by every command that takes a clip."""
    walk = str(bandai("walk_normal_001"))
    argv = [a.format(walk=walk, tmp=tmp_path) for a in command]
    assert main(argv) == 2
    assert wrong in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_evaluate_names_the_output_whose_skeleton_is_not_the_inputs(tmp_path, capsys):
    neutral, _ = ms.demo_clips()
    other = tmp_path / "demo_walk.bvh"
    ms.write_bvh(neutral, other)
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    assert main(["evaluate", str(walk), str(proud), str(other)]) == 2
    err = capsys.readouterr().err
    assert f"{other}: the output must have the input's skeleton: it lacks (17): joint_Root, Shoulder_L" in err
    assert "it has others (16): LeftShoulder" in err and f"(input: {walk})" in err


def test_evaluate_measures_a_retimed_output_written_with_root_positions_only_as_the_full_one(tmp_path, capsys):
    """--positions root (for three.js, PyMO) changes the channels, not the motion: a retimed such
    output is measured as the one with every channel (it crashed finding its contacts)."""
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    full, portable = tmp_path / "full.bvh", tmp_path / "portable.bvh"
    assert main(["transfer", str(walk), "--style", str(proud), "-o", str(full)]) == 0
    assert main(["transfer", str(walk), "--style", str(proud), "--positions", "root", "-o", str(portable)]) == 0
    assert ms.read_bvh(portable).n_frames != ms.read_bvh(walk).n_frames  # retimed
    capsys.readouterr()
    assert main(["evaluate", str(walk), str(proud), str(full), str(portable), "--json"]) == 0
    measured = [entry["summary"] for entry in json.loads(capsys.readouterr().out)]
    for key in ("foot_sliding", "floor_penetration", "style_distance", "path_length", "cadence", "stance"):
        assert measured[0][key] == pytest.approx(measured[1][key], rel=1e-3), key  # rounded alike, not the same digits
