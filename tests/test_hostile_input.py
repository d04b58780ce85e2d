"""Hostile BVH input, round two: bounded memory and depth, pipes and devices, files that change
while read, absurd and non-decimal numbers, messages that are safe to print, line counting.

Each test names the item of the issue ("hostile input, round two") it covers.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion
from test_bvh import MINIMAL

import motionstyle as ms
from motionstyle.io import BvhSource, iter_bvh_frames, read_bvh_header, write_bvh_chunks
from motionstyle.io.bvh import MAX_DEPTH, max_line_bytes, parse_bvh
from motionstyle.transfer import PartsTransfer

_RUN = """
import resource, sys
for name, value in {limits!r}.items():
    resource.setrlimit(getattr(resource, name), (value, value))
from motionstyle.cli import main
sys.exit(main(sys.argv[1:]))
"""


def run_cli(*args: object, timeout: float = 60, limits: dict[str, int] | None = None,
            **kwargs) -> subprocess.CompletedProcess:
    """``motionstyle ARGS`` in a fresh interpreter, with ``resource`` limits such as
    ``{"RLIMIT_AS": 2 << 30}`` set before motionstyle is imported."""
    return subprocess.run([sys.executable, "-c", _RUN.format(limits=limits or {}), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kwargs)


def user_error(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit status 2 and one line ``motionstyle: error: ...`` holding every fragment, no traceback."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert lines and lines[-1].startswith("motionstyle: error: "), proc.stderr[-3000:]
    for fragment in fragments:
        assert fragment in lines[-1], (fragment, lines[-1])
    return lines[-1]


def parse(text: str | bytes) -> ms.Motion:
    return parse_bvh(text.encode("utf-8") if isinstance(text, str) else text, path="x.bvh")


def _wide_file(path, n_joints: int, frames: int = 2) -> None:
    """A root with ``n_joints - 1`` children: wide, not deep."""
    rot = "CHANNELS 3 Zrotation Xrotation Yrotation"
    parts = ["HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
             "Yrotation\n", "".join(f"JOINT J{i}\n{{\nOFFSET 0 1 0\n{rot}\n}}\n" for i in range(1, n_joints)),
             f"}}\nMOTION\nFrames: {frames}\nFrame Time: 0.04\n"]
    n_channels = 6 + 3 * (n_joints - 1)
    parts += [" ".join([str(k)] * n_channels) + "\n" for k in range(frames)]
    path.write_text("".join(parts))


# ----------------------------------------------------------------------------- 1. long lines
@pytest.mark.slow
def test_1_a_long_line_is_refused_in_bounded_memory(tmp_path):
    path = tmp_path / "long.bvh"
    path.write_bytes(MINIMAL.replace("1 2 3 4 5 6 7 8 9", "1 " * (16 << 20)).encode())  # a 32 MB line
    for command in ("info", "transfer"):
        args = [path] if command == "info" else [path, "--style", path, "-o", tmp_path / "o.bvh"]
        proc = run_cli(command, *args, limits={"RLIMIT_AS": 2 << 30}, timeout=30)
        user_error(proc, "long.bvh:19: line longer than 4672 bytes, more than 9 values can need")
    assert not (tmp_path / "o.bvh").exists()


def test_1_a_line_padded_past_what_its_values_need_is_refused():
    padded = MINIMAL.replace("1 2 3 4 5 6 7 8 9", "1 2 3" + " " * 100_000 + "4 5 6 7 8 9")
    with pytest.raises(ms.BvhError, match=r"x.bvh:19: line longer than 4672 bytes"):
        parse(padded)
    fits = MINIMAL.replace("1 2 3 4 5 6 7 8 9", "1 2 3" + " " * 4000 + "4 5 6 7 8 9")
    assert parse(fits).channels[0, 8] == 9.0  # just under the limit: read


def test_1_chunked_reader_refuses_a_long_line_before_reading_it_whole(tmp_path):
    path = tmp_path / "long.bvh"
    path.write_bytes(MINIMAL.replace("1 2 3 4 5 6 7 8 9", "7" * (64 << 20)).encode())
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); "
            "from motionstyle.io import BvhSource\n"
            "try:\n  list(BvhSource(sys.argv[1], cache_bytes=0).chunks())\n"
            "except Exception as exc:\n  print(type(exc).__name__, exc)")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=30)
    assert proc.stdout.startswith("BvhError") and "line longer than" in proc.stdout, proc.stdout + proc.stderr


# ----------------------------------------------------------------------------- 2. wide skeletons
def test_2_blocks_are_sized_by_bytes_for_a_very_wide_skeleton(tmp_path):
    path = tmp_path / "wide.bvh"
    _wide_file(path, 30_000)  # 90,003 channels: 65536 frames of them would be 59 GB of text
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); "
            "from motionstyle.io import BvhSource, iter_bvh_frames\n"
            "rows = [r for r in iter_bvh_frames(sys.argv[1])]\n"
            "again = [r for r in BvhSource(sys.argv[1], cache_bytes=0).chunks()]\n"
            "print(sum(len(r) for r in rows), rows[0].shape[1], rows[-1][-1, -1], sum(len(r) for r in again))")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert proc.stdout.split() == ["2", "90003", "1.0", "2"], proc.stderr[-2000:]


# ----------------------------------------------------------------------------- 3. nesting
def _chain_text(depth: int) -> str:
    rot = "CHANNELS 3 Zrotation Xrotation Yrotation"
    head = "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\n" + rot + "\n"
    body = "".join(f"JOINT J{i}\n{{\nOFFSET 0 1 0\n{rot}\n" for i in range(1, depth))
    data = " ".join(["1"] * (3 * depth))
    tail = "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * depth
    return head + body + tail + f"MOTION\nFrames: 1\nFrame Time: 0.1\n{data}\n"


def test_3_deep_nesting_is_a_clean_error_not_a_recursion_error():
    with pytest.raises(ms.BvhError, match=rf"x.bvh:1026:1: joints nested more than {MAX_DEPTH} levels deep"):
        parse(_chain_text(1000))


def test_3_the_deepest_allowed_chain_reads_and_prints(tmp_path, capsys):
    motion = parse(_chain_text(MAX_DEPTH))
    assert motion.skeleton.n_joints == MAX_DEPTH and motion.skeleton.parents[-1] == MAX_DEPTH - 2
    (tmp_path / "deep.bvh").write_text(_chain_text(MAX_DEPTH))
    from motionstyle.cli import main
    assert main(["info", str(tmp_path / "deep.bvh")]) == 0
    with pytest.raises(ms.BvhError, match="nested more than"):
        parse(_chain_text(MAX_DEPTH + 1))


# ----------------------------------------------------------------------------- 4. pipes, FIFOs, devices
def test_4_dev_zero_is_refused_at_once():
    for args in (["info", "/dev/zero"], ["transfer", "/dev/zero", "--style", "/dev/zero", "-o", "/tmp/never.bvh"]):
        user_error(run_cli(*args, timeout=20, limits={"RLIMIT_AS": 2 << 30}), "/dev/zero:1:1: not a BVH file")


def _piped(path):
    """A pipe carrying the file, as a shell's ``<(cat path)``: (process, its /dev/fd path)."""
    proc = subprocess.Popen(["cat", str(path)], stdout=subprocess.PIPE)
    return proc, f"/dev/fd/{proc.stdout.fileno()}"


def test_4_process_substitution_input_and_style_work(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    assert run_cli("transfer", "--timing", "keep", walk, "--style", proud, "-o", tmp_path / "file.bvh").returncode == 0
    feeders = [_piped(walk), _piped(proud)]
    (_, walk_fd), (_, proud_fd) = feeders
    fds = [p.stdout.fileno() for p, _ in feeders]
    proc = run_cli("transfer", "--timing", "keep",
                   walk_fd, "--style", proud_fd, "-o", tmp_path / "pipe.bvh", pass_fds=fds)
    for feeder, _ in feeders:
        feeder.stdout.close()
        feeder.wait()
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "pipe.bvh").read_bytes() == (tmp_path / "file.bvh").read_bytes()


def test_4_a_fifo_input_is_read_once(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("walk_proud_001")
    fifo = tmp_path / "walk.fifo"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_bytes(walk.read_bytes()), daemon=True)
    writer.start()
    proc = run_cli("transfer", "--timing", "keep", fifo, "--style", proud, "-o", tmp_path / "out.bvh", timeout=30)
    writer.join(5)
    assert proc.returncode == 0, proc.stderr
    assert ms.read_bvh(tmp_path / "out.bvh").n_frames == 195


def test_4_a_large_piped_input_is_spooled_and_read_on_every_pass(tmp_path):
    motion = random_motion(chain_skeleton(5), 3000, seed=2)
    path = tmp_path / "clip.bvh"
    ms.write_bvh(motion, path)
    read, write = os.pipe()
    writer = threading.Thread(target=lambda: (os.write(write, path.read_bytes()), os.close(write)), daemon=True)
    writer.start()
    try:
        source = BvhSource(f"/dev/fd/{read}", chunk_frames=500, cache_bytes=10_000)  # too big to keep: spooled
        passes = [np.concatenate(list(source.chunks())) for _ in range(3)]
    finally:
        writer.join(5)
        os.close(read)
    for rows in passes:
        assert np.array_equal(rows, motion.channels)


def test_4_a_piped_input_the_cache_holds_is_kept_as_one_array_not_twice(tmp_path):
    """Read once, a pipe of many text blocks is copied block by block into its motion: about the
    motion's memory, not its blocks and then their copy (twice the motion)."""
    import tracemalloc

    motion = random_motion(chain_skeleton(20), 40_000, seed=3)
    path = tmp_path / "clip.bvh"
    write_bvh_chunks(motion, motion.n_frames, motion.chunks(5000), path)
    data = path.read_bytes()  # before tracing: the writer's copy is not the reader's memory
    read, write = os.pipe()
    writer = threading.Thread(target=lambda: (os.write(write, data), os.close(write)), daemon=True)
    writer.start()
    tracemalloc.start()
    try:
        source = BvhSource(f"/dev/fd/{read}", chunk_frames=500)  # blocks of 1 MiB of text
        first = source.skeleton  # the pipe read, parsed and kept
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        writer.join(5)
        os.close(read)
    assert first.n_channels == motion.skeleton.n_channels
    assert np.array_equal(np.concatenate(list(source.chunks())), motion.channels)
    assert peak < 1.4 * motion.channels.nbytes, (peak, motion.channels.nbytes)


def test_4_a_pipe_cannot_be_read_twice_by_a_separate_header(tmp_path):
    path = tmp_path / "m.bvh"
    path.write_text(MINIMAL)
    header = read_bvh_header(path)
    read, write = os.pipe()
    os.write(write, MINIMAL.encode())
    os.close(write)
    try:
        with pytest.raises(ms.BvhError, match="not a regular file, so it cannot be read a second time"):
            list(iter_bvh_frames(f"/dev/fd/{read}", header=header))
    finally:
        os.close(read)


# ----------------------------------------------------------------------------- 5. changed between passes
def _two_clips(tmp_path):
    skel = chain_skeleton(4)
    first, second = random_motion(skel, 4000, seed=1), random_motion(skel, 4000, seed=2)
    path, other = tmp_path / "in.bvh", tmp_path / "other.bvh"
    ms.write_bvh(first, path)
    ms.write_bvh(second, other)
    return path, other


@pytest.mark.parametrize("how", ["replaced", "rewritten in place"])
def test_5_a_file_changed_between_passes_is_an_error(tmp_path, how):
    path, other = _two_clips(tmp_path)
    source = BvhSource(path, chunk_frames=1000, cache_bytes=0)  # read again on every pass
    first = np.concatenate(list(source.chunks()))
    if how == "replaced":
        os.replace(other, path)
    else:
        time.sleep(0.02)  # a later write (file times have a clock tick's resolution)
        with open(path, "r+b") as handle:  # same size, same inode
            handle.write(other.read_bytes()[: path.stat().st_size])
    with pytest.raises(ms.BvhError, match="changed while it was being read"):
        list(source.chunks())
    assert first.shape == (4000, 15)


def test_5_a_transfer_whose_input_is_replaced_midway_fails_and_writes_nothing(tmp_path):
    path, other = _two_clips(tmp_path)
    reference = random_motion(chain_skeleton(4), 500, seed=3)
    swapped = []

    def progress(done, total):  # after the first pass, another file takes the input's name
        if done >= 4000 and not swapped:
            os.replace(other, path)
            swapped.append(True)

    # what transfer_file does, with a source read again on every pass (as a file over 1 GiB is)
    source = BvhSource(path, chunk_frames=1000, cache_bytes=0, progress=progress)
    with pytest.raises(ms.BvhError, match="in.bvh: the file changed while it was being read"):
        transfer = PartsTransfer([ms.StyleTransfer(space="euler", timing="keep")]).fit(source, [reference])
        rows = transfer.transform_chunks(source.chunks(), source.skeleton)
        write_bvh_chunks(source.header.empty_motion(), source.n_frames, rows, tmp_path / "out.bvh")
    assert swapped and not (tmp_path / "out.bvh").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["in.bvh"]


def test_5_a_small_file_is_read_once_header_and_frames_together(tmp_path):
    path, other = _two_clips(tmp_path)
    original = ms.read_bvh(path).channels
    source = BvhSource(path)  # kept in memory: the header and rows come from one read
    assert source.n_frames == 4000
    os.replace(other, path)
    for _ in range(2):
        assert np.array_equal(np.concatenate(list(source.chunks())), original)


# ----------------------------------------------------------------------------- 6, 7. numbers
@pytest.mark.parametrize("value, where", [
    ("1e308", "Yrotation of joint 'Leg', beyond ±1,000,000 degrees"),
    ("-1000000.5", "Yrotation of joint 'Leg', beyond ±1,000,000 degrees"),
])
def test_6_absurd_rotations_are_refused_where_they_are(value, where):
    with pytest.raises(ms.BvhError, match=rf"x.bvh:20:25: frame 2: value '{value}' is out of range \({where}\)"):
        parse(MINIMAL.replace("16 17 18", f"16 17 {value}"))
    assert parse(MINIMAL.replace("16 17 18", "16 17 -1000000")).channels[1, 8] == -1e6  # the bound itself: read


def test_6_absurd_positions_and_offsets_are_refused():
    with pytest.raises(ms.BvhError, match=r":20:1: frame 2: value '1e308' .*Xposition of joint 'Hips', beyond"):
        parse(MINIMAL.replace("10 11 12", "1e308 11 12"))
    with pytest.raises(ms.BvhError, match=r":8:14: offset '1e300' is out of range"):
        parse(MINIMAL.replace("OFFSET 0 -10 0", "OFFSET 0 1e300 0"))


def test_6_fit_refuses_a_file_with_a_huge_value(tmp_path):
    path = tmp_path / "bad.bvh"
    source = bandai("walk_proud_001")
    lines = source.read_bytes().split(b"\n")
    first = read_bvh_header(source).data_line - 1  # 0-based index of frame 1's line
    values = lines[first + 40].split()
    values[10] = b"1e308"
    lines[first + 40] = b" ".join(values)
    path.write_bytes(b"\n".join(lines))
    user_error(run_cli("fit", path, "-o", tmp_path / "bad.style"), f"bad.bvh:{first + 41}:",
               "frame 41: value '1e308' is out of range")
    assert not (tmp_path / "bad.style").exists()


@pytest.mark.parametrize("token", ["1_0", "1_000.5", "0x10", "1e5_0", "\u0661", "+-1", "1.2.3"])
def test_7_numbers_are_plain_decimals(token):
    with pytest.raises(ms.BvhError, match=r"x.bvh:20:25: frame 2: '.*' is not a number"):
        parse(MINIMAL.replace("16 17 18", f"16 17 {token}"))
    with pytest.raises(ms.BvhError, match=r"x.bvh:8:14: expected a number"):
        parse(MINIMAL.replace("OFFSET 0 -10 0", f"OFFSET 0 {token} 0"))


def test_7_plain_decimals_in_every_spelling_read():
    motion = parse(MINIMAL.replace("16 17 18", "+16 .5e1 18.").replace("1 2 3", "1E0 -2.0e+0 0003"))
    assert list(motion.channels[1, 6:]) == [16.0, 5.0, 18.0]
    assert list(motion.channels[0, :3]) == [1.0, -2.0, 3.0]


# ----------------------------------------------------------------------------- 16. messages, line ends
def test_16_control_characters_are_escaped_and_tokens_cut(tmp_path):
    path = tmp_path / "esc.bvh"
    path.write_bytes(MINIMAL.replace("16 17 18", "16 17 \x1b[2J\x07" + "z" * 1000).encode())
    line = user_error(run_cli("info", path), "esc.bvh:20:25: frame 2: '\\x1b[2J\\x07zzz")
    assert "\x1b" not in line and "\x07" not in line and len(line) < 200
    assert "(1005 bytes)" in line
    with pytest.raises(ms.BvhError, match=r"joint name 'Le\\x1bg' contains a control character"):
        parse(MINIMAL.replace("JOINT Leg", "JOINT Le\x1bg"))
    with pytest.raises(ms.BvhError) as caught:
        parse(MINIMAL.replace("OFFSET 0 -10 0", "OFFSET 0 \x1b]0;pwned\x07 0"))
    assert "\x1b" not in str(caught.value) and "\\x1b]0;pwned\\x07" in str(caught.value)


@pytest.mark.parametrize("mark", ["\x0c", "\x0b"])
def test_16_form_feed_is_a_blank_not_a_line_end(mark):
    text = MINIMAL.replace("JOINT Leg", f"JOINT Leg{mark}").replace("OFFSET 0 -10 0", "OFFSET 0 x 0")
    with pytest.raises(ms.BvhError, match=r"x.bvh:8:14: expected a number, got 'x'"):
        parse(text)


@pytest.mark.parametrize("mark, encoding", [("\x1c", "utf-8"), ("\x1e", "utf-8"), ("\x85", "latin-1"),
                                            ("\u2028", "utf-8")])
def test_16_other_unicode_line_breaks_are_not_line_ends(mark, encoding):
    text = MINIMAL.replace("JOINT Leg", f"JOINT Leg{mark}").replace("OFFSET 0 -10 0", "OFFSET 0 x 0")
    try:
        motion_or_error = parse(text.encode(encoding))
    except ms.BvhError as exc:
        motion_or_error = exc
    assert isinstance(motion_or_error, ms.BvhError)
    assert str(motion_or_error).startswith(("x.bvh:6:9: joint name", "x.bvh:8:14: expected a number")), motion_or_error


def test_16_a_file_with_only_cr_line_ends_reads_and_writes_back(tmp_path):
    motion = parse(MINIMAL.replace("\n", "\r"))
    assert np.array_equal(motion.channels, np.arange(1, 19, dtype=float).reshape(2, 9))
    assert motion.skeleton.names == ("Hips", "Leg") and motion.newline == "\r"
    ms.write_bvh(motion, tmp_path / "cr.bvh")
    data = (tmp_path / "cr.bvh").read_bytes()
    assert b"\n" not in data
    assert np.array_equal(ms.read_bvh(tmp_path / "cr.bvh").channels, motion.channels)
    assert np.array_equal(np.concatenate(list(iter_bvh_frames(tmp_path / "cr.bvh"))), motion.channels)
    with pytest.raises(ms.BvhError, match=r"x.bvh:20:25: frame 2: 'x' is not a number"):
        parse(MINIMAL.replace("16 17 18", "16 17 x").replace("\n", "\r"))
    with pytest.raises(ms.BvhError, match=r"x.bvh:21: more data than 'Frames: 2' declares"):
        parse((MINIMAL + "1 2 3 4 5 6 7 8 9\n").replace("\n", "\r"))


def _mark_frame(path, frame: int, end: bytes) -> int:
    """Put an 'x' before frame ``frame``'s first value, with line ends ``end``; its line number."""
    first = read_bvh_header(path).data_line
    lines = path.read_bytes().split(b"\n")
    lines[first - 1 + frame - 1] = b"x" + lines[first - 1 + frame - 1]
    path.write_bytes(end.join(lines))
    return first + frame - 1


def test_16_cr_only_line_ends_across_chunk_boundaries(tmp_path):
    motion = random_motion(chain_skeleton(3), 60_000, seed=5)
    path = tmp_path / "cr.bvh"
    ms.write_bvh(motion, path)
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r"))
    assert np.array_equal(np.concatenate(list(iter_bvh_frames(path, chunk_frames=1))), motion.channels)
    path.write_bytes(path.read_bytes().replace(b"\r", b"\n"))
    line = _mark_frame(path, 50_000, b"\r")
    with pytest.raises(ms.BvhError, match=rf"cr.bvh:{line}:1: frame 50000: 'x"):
        list(iter_bvh_frames(path, chunk_frames=1))


def test_16_crlf_split_between_blocks_keeps_line_numbers(tmp_path):
    motion = random_motion(chain_skeleton(3), 60_000, seed=6)
    path = tmp_path / "crlf.bvh"
    ms.write_bvh(motion, path)
    line = _mark_frame(path, 50_000, b"\r\n")
    for chunk_frames in (1, 3000, 7777):
        with pytest.raises(ms.BvhError, match=rf"crlf.bvh:{line}:1: frame 50000: 'x"):
            list(iter_bvh_frames(path, chunk_frames=chunk_frames))
    with pytest.raises(ms.BvhError, match=rf"crlf.bvh:{line}:1: frame 50000: 'x"):
        ms.read_bvh(path)


# ----------------------------------------------------------------------------- 17. what we write, we read
def test_17_nbsp_in_the_frame_time_is_refused_on_read():
    with pytest.raises(ms.BvhError, match=r"x.bvh:18: Frame Time: needs a number, got '0.0333333\\xa0'"):
        parse(MINIMAL.replace("0.0333333", "0.0333333\xa0").encode("latin-1"))


def test_17_a_latin1_hierarchy_is_written_back_byte_for_byte(tmp_path):
    source = MINIMAL.replace("Leg", "Jamb\xe9 d\xb4appui").encode("latin-1")
    (tmp_path / "latin1.bvh").write_bytes(source)
    motion = ms.read_bvh(tmp_path / "latin1.bvh")
    assert motion.skeleton.names == ("Hips", "Jamb\xe9 d\xb4appui")
    ms.write_bvh(motion, tmp_path / "out.bvh")
    written = (tmp_path / "out.bvh").read_bytes()
    assert written[: written.index(b"MOTION")] == source[: source.index(b"MOTION")]
    again = ms.read_bvh(tmp_path / "out.bvh")
    assert again.skeleton.names == motion.skeleton.names
    assert np.array_equal(again.channels, motion.channels)


def test_17_a_frame_time_that_would_not_read_back_is_written_as_a_decimal(tmp_path):
    motion = parse(MINIMAL)
    odd = ms.Motion(motion.skeleton, motion.channels, 0.04, "0.04\xa0")
    ms.write_bvh(odd, tmp_path / "o.bvh")
    assert ms.read_bvh(tmp_path / "o.bvh").frame_time == 0.04


def test_17_values_that_would_not_read_back_are_not_written(tmp_path):
    motion = parse(MINIMAL)
    huge = motion.with_channels(motion.channels * 1e6)
    with pytest.raises(ms.MotionError, match="refusing to write values beyond"):
        ms.write_bvh(huge, tmp_path / "o.bvh")
    assert not (tmp_path / "o.bvh").exists()


@pytest.mark.parametrize("name", ["b  c", "x{y", " b", "b\x1b", "a\nb", ""])
def test_17_a_skeleton_built_in_code_is_written_only_if_it_reads_back(tmp_path, name):
    skeleton = chain_skeleton(3, names=("a", name or "", "c"))
    with pytest.raises(ms.MotionError, match="cannot be written to BVH"):
        ms.write_bvh(random_motion(skeleton, 5), tmp_path / "o.bvh")
    assert list(tmp_path.iterdir()) == []


def test_17_a_skeleton_deeper_than_the_reader_reads_is_not_written(tmp_path):
    with pytest.raises(ms.MotionError, match=f"nested {MAX_DEPTH + 1} levels deep"):
        ms.write_bvh(random_motion(chain_skeleton(MAX_DEPTH + 1), 2), tmp_path / "o.bvh")
    ms.write_bvh(random_motion(chain_skeleton(MAX_DEPTH), 2), tmp_path / "ok.bvh")
    assert ms.read_bvh(tmp_path / "ok.bvh").skeleton.n_joints == MAX_DEPTH


def test_max_line_bytes_covers_every_real_file_with_room_to_spare():
    path = bandai("walk_normal_001")
    longest = max(len(line) for line in path.read_bytes().split(b"\n"))
    assert longest * 4 < max_line_bytes(read_bvh_header(path).skeleton.n_channels)


def test_chunks_of_a_large_file_match_the_whole(tmp_path):
    motion = random_motion(chain_skeleton(20), 20_000, seed=8)
    path = tmp_path / "big.bvh"
    write_bvh_chunks(motion, motion.n_frames, motion.chunks(3000), path)
    whole = ms.read_bvh(path)
    assert np.array_equal(whole.channels, motion.channels)
    for chunk_frames in (1, 999, 65536):
        assert np.array_equal(np.concatenate(list(iter_bvh_frames(path, chunk_frames))), motion.channels)


def test_a_file_of_several_text_blocks_is_read_whole_into_one_motion(tmp_path):
    """Over one 16 MiB block of text, each block's rows are copied into the motion as they are
    parsed: the same values by every reader, and a file declaring more frames than it holds is
    the frame-count error, not an allocation of the frames declared."""
    motion = random_motion(chain_skeleton(20), 60_000, seed=9)
    path = tmp_path / "big.bvh"
    write_bvh_chunks(motion, motion.n_frames, motion.chunks(5000), path)
    data = path.read_bytes()
    assert len(data) > 2 * (16 << 20)
    for whole in (ms.read_bvh(path).channels, parse_bvh(data).channels, np.concatenate(list(BvhSource(path).chunks()))):
        assert np.array_equal(whole, motion.channels)
    more = data.replace(b"Frames: 60000", b"Frames: 999999999", 1)
    (tmp_path / "more.bvh").write_bytes(more)
    with pytest.raises(ms.BvhError, match="'Frames: 999999999' declared but the file has 60000 frames"):
        ms.read_bvh(tmp_path / "more.bvh")
    blank = (b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 0\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\n"
             b"MOTION\nFrames: 2\nFrame Time: 0.04\n" + b"\n" * (17 << 20))
    (tmp_path / "blank.bvh").write_bytes(blank)
    with pytest.raises(ms.BvhError, match=r"blank.bvh:\d+: 'Frames: 2' declared but the file has 0 frames"):
        ms.read_bvh(tmp_path / "blank.bvh")


def test_file_names_with_control_characters_are_escaped_in_every_message(tmp_path):
    folder = tmp_path / "a\x1b[31mred"
    folder.mkdir()
    neutral, proud = ms.demo_clips()
    walk, style = folder / "walk\x07.bvh", folder / "proud.bvh"
    ms.write_bvh(neutral, walk)
    ms.write_bvh(proud, style)
    done = run_cli("transfer", walk, "--style", style, "-o", folder / "out\x1b.bvh")
    assert done.returncode == 0, done.stderr
    assert "wrote " in done.stderr and "\\x1b" in done.stderr
    assert "\x1b" not in done.stderr and "\x07" not in done.stderr
    done = run_cli("info", walk)
    assert done.returncode == 0 and "\x1b" not in done.stdout and "\x07" not in done.stdout


def test_an_interrupt_right_after_the_temporary_is_made_leaves_nothing(tmp_path, monkeypatch):
    """KeyboardInterrupt while the temporary's handle is being opened: no file stays behind."""
    import builtins

    from motionstyle.io import files

    real_open = builtins.open

    def interrupted(path, *args, **kwargs):
        if str(path).endswith(".tmp"):
            raise KeyboardInterrupt
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(files, "open", interrupted, raising=False)
    with pytest.raises(KeyboardInterrupt):
        with files.atomic_write(tmp_path / "out.bvh") as handle:
            handle.write(b"never")
    assert list(tmp_path.iterdir()) == []
