"""A transfer's output keeps the input's text wherever a value did not change: a diff of the two
files shows only what the transfer changed (spelling, spacing, line ends, the MOTION lines)."""

from __future__ import annotations

import os
import re
import threading

import numpy as np
import pytest
from conftest import bandai
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.io import BvhSource, write_bvh_chunks
from motionstyle.io.lines import format_block
from motionstyle.pipeline import transfer_file

_FIELDS = re.compile(rb"(\s+)")


def motion_lines(data: bytes) -> list[bytes]:
    """The motion lines of a BVH file's bytes, each with its line end."""
    start = re.search(rb"Frame Time:[^\r\n]*(\r\n|\r|\n)", data).end()
    return data[start:].splitlines(keepends=True)


def assert_only_changed_values_differ(before: bytes, after: bytes, rows_before: np.ndarray,
                                      rows_after: np.ndarray, columns: np.ndarray | None = None,
                                      places: np.ndarray | None = None) -> None:
    """Line by line: the same spacing and line ends; a value equal to the input's (the same
    float64) spelled as in the input, any other one with its column's ``places`` decimals
    (the input's :meth:`BvhSource.precision`; -1 or None: the shortest decimal of its value)."""
    columns = np.arange(rows_before.shape[1]) if columns is None else columns
    same = rows_after.view(np.int64) == rows_before[:, columns].view(np.int64)
    lines_in, lines_out = [x for x in motion_lines(before) if x.strip()], [x for x in motion_lines(after) if x.strip()]
    assert len(lines_in) == len(lines_out) == rows_before.shape[0]
    shortest = format_block(rows_after, decimals=None if places is None else places[columns]).splitlines()
    for i, (line_in, line_out) in enumerate(zip(lines_in, lines_out)):
        fields_in, fields_out = _FIELDS.split(line_in), _FIELDS.split(line_out)
        values_in, values_out = [f for f in fields_in[::2] if f], [f for f in fields_out[::2] if f]
        assert len(values_out) == columns.size
        expected = [values_in[c] if same[i, k] else new for k, (c, new) in enumerate(zip(columns,
                    shortest[i].split()))]
        assert values_out == expected, i
        if columns.size == rows_before.shape[1]:
            assert fields_out[1::2] == fields_in[1::2], i  # every space, tab and line end as it was


def test_an_upper_body_transfer_changes_the_text_of_the_upper_body_only(tmp_path):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    out = tmp_path / "out.bvh"
    assert main(["transfer", "--timing", "keep",
                 str(src), "--style", str(ref), "--joints", "upper-body", "-o", str(out)]) == 0
    before, after = src.read_bytes(), out.read_bytes()
    header = len(before) - len(b"".join(motion_lines(before)))
    assert after[:header] == before[:header]  # the hierarchy, MOTION, "Frames:\t195", "Frame Time:\t0.0333333"
    assert b"Frames:\t195\n" in after[:header]
    source, styled = ms.read_bvh(src), ms.read_bvh(out)
    assert_only_changed_values_differ(before, after, source.channels, styled.channels, None, BvhSource(src).precision())
    skel = source.skeleton
    legs = [j for j, name in enumerate(skel.names) if re.search("Leg|Foot|Toes", name)]
    untouched = np.concatenate([skel.channel_starts[j] + np.arange(6) for j in legs])
    fields = [line.split(b" ") for line in motion_lines(before)], [line.split(b" ") for line in motion_lines(after)]
    for line_in, line_out in zip(*fields):
        assert [line_out[c] for c in untouched] == [line_in[c] for c in untouched]  # every leg value, as spelled
    assert sum(a != b for a, b in zip(*fields)) == source.n_frames  # and each line has restyled values


def irregular_file(tmp_path) -> tuple[ms.Motion, bytes]:
    """A clip whose motion lines have tabs, runs of blanks, CRLF, blank lines and odd spellings
    (``+1.50``, ``-0``, ``2.5E+01``), and no line end after the last one."""
    clip = random_motion(chain_skeleton(6), 40, seed=4)
    rows = np.round(clip.channels, 2)
    rows[::5, 4] = -0.0
    rng = np.random.default_rng(1)
    spellings = [lambda v: f"{v:+.2f}0", lambda v: f"{v:.6g}", lambda v: f"{v:.4E}", lambda v: f"{v:.2f}"]
    lines = []
    for row in rows:
        gaps = rng.choice([" ", "  ", "\t", " \t "], size=row.size)
        text = "".join(gap + spellings[rng.integers(4)](v) for gap, v in zip(gaps, row))
        lines.append(text[rng.integers(2) :] + rng.choice(["", " "]))
    lines[10] += "\r\n"  # a blank line among the frames
    ms.write_bvh(clip.with_channels(rows), tmp_path / "plain.bvh")
    head = (tmp_path / "plain.bvh").read_bytes().split(b"MOTION")[0].replace(b"\n", b"\r\n")
    data = head + f"MOTION\r\nFrames:\t{len(lines)}\r\nFrame Time:  0.0333\r\n".encode() + "\r\n".join(lines).encode()
    (tmp_path / "irregular.bvh").write_bytes(data)
    return ms.read_bvh(tmp_path / "irregular.bvh"), data


def test_tabs_blank_lines_crlf_and_odd_spellings_are_kept(tmp_path):
    clip, data = irregular_file(tmp_path)
    assert np.array_equal(np.signbit(clip.channels[::5, 4]), np.ones(8, bool))
    reference = random_motion(chain_skeleton(6), 80, seed=9)
    parts = [(ms.StyleTransfer(joints="J2,J4", feet="off", timing="keep"), reference)]
    transfer_file(tmp_path / "irregular.bvh", parts, tmp_path / "out.bvh")
    after = (tmp_path / "out.bvh").read_bytes()
    styled = ms.read_bvh(tmp_path / "out.bvh")
    expected = ms.StyleTransfer(joints="J2,J4", feet="off", timing="keep").fit(clip, reference).transform(clip)
    places = BvhSource(tmp_path / "irregular.bvh").precision()
    assert_rounded(styled.channels, expected.channels, places)
    assert after.split(b"MOTION")[0] == data.split(b"MOTION")[0]
    assert b"MOTION\r\nFrames:\t40\r\nFrame Time:  0.0333\r\n" in after
    assert not after.endswith((b"\n", b"\r")) and after.count(b"\r\n\r\n") == 1
    assert_only_changed_values_differ(data, after, clip.channels, styled.channels, places=places)


def assert_rounded(written: np.ndarray, exact: np.ndarray, places: np.ndarray) -> None:
    """``written`` is ``exact`` rounded to ``places`` decimals a column (-1: equal)."""
    for column, p in enumerate(places):
        if p < 0:
            assert np.array_equal(written[:, column], exact[:, column]), column
        else:
            np.testing.assert_allclose(written[:, column], exact[:, column], rtol=0, atol=0.5 * 10.0**-p * (1 + 1e-9))


@pytest.mark.parametrize("kind", ["kept", "chunks", "pipe", "spooled pipe"])
def test_the_same_bytes_from_a_file_kept_read_in_chunks_or_a_pipe(tmp_path, kind):
    clip, data = irregular_file(tmp_path)
    fitted = ms.StyleTransfer(joints="J1,J3", feet="off",
                              timing="keep").fit(clip, random_motion(chain_skeleton(6), 80, seed=2))
    kept = BvhSource(tmp_path / "irregular.bvh")
    ms.write_bvh(fitted.transform(clip), tmp_path / "rows.bvh", precision=kept.precision())  # spelled anew
    write_bvh_chunks(kept.header.empty_motion(), kept.n_frames, fitted.transform_chunks(kept.chunks()),
                     tmp_path / "expected.bvh", source=kept)
    small = {"cache_bytes": 0, "chunk_frames": 3} if kind in ("chunks", "spooled pipe") else {}
    path = tmp_path / "irregular.bvh"
    if "pipe" in kind:
        path = tmp_path / "fifo"
        os.mkfifo(path)
        threading.Thread(target=(path).write_bytes, args=(data,), daemon=True).start()
    source = BvhSource(path, **small)
    write_bvh_chunks(source.header.empty_motion(), source.n_frames, fitted.transform_chunks(source.chunks()),
                     tmp_path / "out.bvh", source=source)
    assert (tmp_path / "out.bvh").read_bytes() == (tmp_path / "expected.bvh").read_bytes()
    assert np.array_equal(ms.read_bvh(tmp_path / "out.bvh").channels, ms.read_bvh(tmp_path / "rows.bvh").channels)


def test_a_portable_transfer_keeps_the_spelling_of_the_values_it_writes_unchanged(tmp_path):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    out = tmp_path / "out.bvh"
    assert main(["transfer", "--timing", "keep",
                 str(src), "--style", str(ref), "--joints", "upper-body", "--positions", "root",
                 "-o", str(out)]) == 0
    source, styled = ms.read_bvh(src), ms.read_bvh(out)
    skel = source.skeleton
    columns = np.concatenate([np.arange(6)] + [skel.rotation_index[j] for j in range(1, skel.n_joints)])
    assert_only_changed_values_differ(src.read_bytes(), out.read_bytes(), source.channels, styled.channels, columns,
                                      BvhSource(src).precision())


def test_a_source_of_another_layout_is_refused(tmp_path):
    clip = random_motion(chain_skeleton(4), 20)
    ms.write_bvh(clip, tmp_path / "in.bvh")
    with pytest.raises(ms.MotionError, match="has 20 frames of 15 channels, the rows 19 of 15"):
        write_bvh_chunks(clip, 19, [clip.channels[:19]], tmp_path / "out.bvh", source=BvhSource(tmp_path / "in.bvh"))


def test_columns_not_written_go_with_their_spacing(tmp_path):
    six = b"CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    head = (b"HIERARCHY\r\nROOT R\r\n{\r\n OFFSET 1 2 3\r\n CHANNELS 0\r\n JOINT Hips\r\n {\r\n  OFFSET 0 9 0\r\n  "
            + six + b"\r\n  JOINT Leg\r\n  {\r\n   OFFSET 0 -9 0\r\n   " + six + b"\r\n   End Site\r\n   {\r\n"
            b"    OFFSET 0 -5 0\r\n   }\r\n  }\r\n }\r\n}\r\nMOTION\r\nFrames:\t3\r\nFrame Time:\t0.04\r\n")
    lines = b"  1\t90  2 0 0 -0 0 -10 0 10 0 0 \r\n\r\n1 90 2 0 0 -0 0 -10 0 20 0 0\r\n1 90 2 0 0 -0 0 -10 0 30 0 0"
    (tmp_path / "in.bvh").write_bytes(head + lines)
    source = BvhSource(tmp_path / "in.bvh")
    rows = ms.read_bvh(tmp_path / "in.bvh").channels.copy()
    rows[:, 10] += 1  # the leg's X rotation
    write_bvh_chunks(source.header.empty_motion(), 3, [rows[:1], rows[1:]], tmp_path / "out.bvh", source=source,
                     positions="root")
    out = (tmp_path / "out.bvh").read_bytes()
    # the pelvis' positions (the first values of each line: the root has no channels) go with the space after them
    assert out.endswith(b"Frames:\t3\r\nFrame Time:\t0.04\r\n  0 0 -0 10 1.0 0 \r\n\r\n0 0 -0 20 1.0 0\r\n"
                        b"0 0 -0 30 1.0 0")
    assert b"  OFFSET 1 90 2\r\n  CHANNELS 3 Zrotation Xrotation Yrotation\r\n" in out  # the pelvis: folded


# ---------------------------------------------------------------------------- precision
def decimals_file(path, n_frames: int = 50) -> ms.Motion:
    """A clip whose columns are written with 3, 6, 0 (whole numbers) and 2 decimals (``%g`` style
    ``1.5e-03`` in the last one), one joint of each kind: the root's positions, a rotation."""
    clip = random_motion(chain_skeleton(1), n_frames, seed=3)
    rows = clip.channels
    text = [f"{a:.3f} {b:.6f} {round(c):d} {d:.3f} {e:.0f} {f:.2e}\n" for a, b, c, d, e, f in rows.tolist()]
    ms.write_bvh(clip, path)
    head = path.read_bytes().split(b"MOTION")[0]
    path.write_bytes(head + f"MOTION\nFrames: {n_frames}\nFrame Time: 0.04\n".encode() + "".join(text).encode())
    return ms.read_bvh(path)


def test_a_changed_value_is_written_with_the_decimals_of_its_column_and_the_others_as_they_were(tmp_path):
    clip = decimals_file(tmp_path / "in.bvh")
    source = BvhSource(tmp_path / "in.bvh")
    assert source.precision().tolist() == [3, 6, -1, 3, -1, 3]  # whole numbers only: shortest
    rows = clip.channels.copy()
    rows[1::2] += np.array([0.1234567, 1 / 3, 0.25, 0.0, 2 / 3, 0.01])  # odd frames change, the fourth column never
    write_bvh_chunks(clip, clip.n_frames, [rows[:7], rows[7:]], tmp_path / "out.bvh", source=source)
    before, after = (tmp_path / "in.bvh").read_bytes(), (tmp_path / "out.bvh").read_bytes()
    lines_in, lines_out = motion_lines(before), motion_lines(after)
    assert lines_out[::2] == lines_in[::2]  # the frames left alone: byte for byte
    for line, row in zip(lines_out[1::2], rows[1::2].tolist()):
        values = line.split()
        assert values[0] == f"{row[0]:.3f}".encode() and values[1] == f"{row[1]:.6f}".encode()
        assert values[2] == repr(row[2]).encode() and values[4] == repr(row[4]).encode()
        assert values[5] == f"{row[5]:.3f}".encode()
    assert [line.split()[3] for line in lines_out] == [line.split()[3] for line in lines_in]
    assert_only_changed_values_differ(before, after, clip.channels, ms.read_bvh(tmp_path / "out.bvh").channels,
                                      places=source.precision())


def test_precision_shortest_and_a_number_of_decimals(tmp_path):
    clip = decimals_file(tmp_path / "in.bvh", 20)
    rows = clip.channels + 1 / 3
    for precision, spell in (("shortest", repr), (2, lambda v: f"{v:.2f}"), (0, lambda v: f"{v:.0f}")):
        write_bvh_chunks(clip, clip.n_frames, [rows], tmp_path / "out.bvh", source=BvhSource(tmp_path / "in.bvh"),
                         precision=precision, overwrite=True)
        lines = motion_lines((tmp_path / "out.bvh").read_bytes())
        assert [line.split() for line in lines] == [[spell(v).encode() for v in row] for row in rows.tolist()]
    ms.write_bvh(clip.with_channels(rows), tmp_path / "memory.bvh", precision=4)  # without a source: every value
    first = motion_lines((tmp_path / "memory.bvh").read_bytes())[0]
    assert first == " ".join(f"{v:.4f}" for v in rows[0]).encode() + b"\n"
    ms.write_bvh(clip.with_channels(rows), tmp_path / "memory.bvh", overwrite=True)  # shortest: read back exactly
    assert np.array_equal(ms.read_bvh(tmp_path / "memory.bvh").channels, rows)
    for bad in (18, -1, "fine", 2.5, True, [3, 3]):
        with pytest.raises(ms.SettingsError, match="precision must be one of input, shortest or a number of decimals"):
            ms.write_bvh(clip, tmp_path / "bad.bvh", precision=bad)


def test_cli_precision_writes_that_many_decimals_and_keeps_the_values_left_alone(tmp_path, capsys):
    src, ref = bandai("walk_normal_001"), bandai("walk_proud_001")
    out = tmp_path / "out.bvh"
    assert main(["transfer", str(src), "--style", str(ref), "--joints", "upper-body", "--timing", "keep",
                 "--precision", "3", "-o", str(out)]) == 0
    source, styled = ms.read_bvh(src), ms.read_bvh(out)
    places = np.full(source.skeleton.n_channels, 3)
    assert_only_changed_values_differ(src.read_bytes(), out.read_bytes(), source.channels, styled.channels,
                                      places=places)
    assert main(["transfer", str(src), "--style", str(ref), "--precision", "3", "-o", str(tmp_path / "a.glb")]) == 2
    assert "--precision 3 is for BVH output" in capsys.readouterr().err
    assert main(["transfer", str(src), "--style", str(ref), "--precision", "18", "-o", str(out), "--force"]) == 2
    assert "needs a number of decimals from 0 to 17, input or shortest, got '18'" in capsys.readouterr().err


def test_a_long_capture_restyled_is_written_about_its_own_size(tmp_path):
    """Changed values in the capture's 4 decimals, not 17 digits: the output is the input's size."""
    clip = random_motion(chain_skeleton(8), 20_000, seed=5)
    rows = np.round(clip.channels * 40, 4)
    ms.write_bvh(clip.with_channels(rows), tmp_path / "in.bvh")
    source = BvhSource(tmp_path / "in.bvh")
    styled = rows * 1.01 + 1 / 7  # every value changes
    write_bvh_chunks(source.header.empty_motion(), source.n_frames, [styled], tmp_path / "input.bvh", source=source)
    write_bvh_chunks(source.header.empty_motion(), source.n_frames, [styled], tmp_path / "shortest.bvh",
                     source=source, precision="shortest")
    size_in, size_input, size_shortest = (os.path.getsize(tmp_path / name) for name in
                                          ("in.bvh", "input.bvh", "shortest.bvh"))
    assert size_input < 1.1 * size_in and size_shortest > 1.5 * size_in
    np.testing.assert_allclose(ms.read_bvh(tmp_path / "input.bvh").channels, styled, rtol=0, atol=5.0001e-5)
