"""The live line protocol on a pipe: single-line and block paths give the same bytes as the
file writer, bad lines are reported by number without losing good frames, memory is bounded."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.io.bvh import parse_motion_lines, write_frames
from motionstyle.io.lines import (
    _parse_rows,
    format_block,
    format_line,
    format_lines,
    format_values,
    parse_line,
    parse_lines,
)
from motionstyle.stream import BLOCK_LINES, OnlineStyleStream, StyleStream, run_line_stream

SKEL = chain_skeleton(4)  # 15 channels
N = SKEL.n_channels
LIMIT = 64 * N + 4096  # the file reader's longest line (io.bvh.max_line_bytes)
CLIP = random_motion(SKEL, n_frames=300, seed=1)
REFERENCE = random_motion(SKEL, n_frames=300, seed=2, scale=30)


def quiet(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)  # degenerate joints of generated data
        return fn()


TRANSFERS = {space: quiet(lambda space=space: ms.StyleTransfer(space=space, root="tilt", strength=0.7, timing="keep")
                          .fit(CLIP, REFERENCE)) for space in ("euler", "rotvec")}


def file_lines(values: np.ndarray) -> list[bytes]:
    """What the BVH writer writes for these rows."""
    out = io.BytesIO()
    write_frames(values, out)
    return out.getvalue().splitlines(keepends=True)


class Chunks(io.RawIOBase):
    """A source that hands out the given pieces, one per read (as a pipe or socket would)."""

    def __init__(self, pieces):
        self.pieces = iter(pieces)
        self.reads = 0

    def readable(self):
        return True

    def read1(self, size=-1):
        self.reads += 1
        return next(self.pieces, b"")


def stream_bytes(pieces, space="euler", **kw) -> bytes:
    sink = io.BytesIO()
    run_line_stream(StyleStream(TRANSFERS[space]), Chunks(pieces), sink, **kw)
    return sink.getvalue()


# ---------------------------------------------------------------------------- lines module
def test_formatting_equals_the_file_writer_for_every_subnormal_power_of_two_and_non_finite_value():
    tiny = np.arange(1, 200_001, dtype=np.uint64).view(np.float64)  # the widest rounding intervals
    powers = np.ldexp(1.0, np.arange(-1074, 1024))  # asymmetric intervals
    values = np.concatenate([tiny, powers, np.nextafter(powers, 0), -powers[:-1] * 1.5, [np.nan, np.inf, -np.inf]])
    rows = values[: values.size // 8 * 8].reshape(-1, 8)
    assert format_block(rows) == b"".join(file_lines(rows))
    assert format_line(values[-3:]) == file_lines(values[None, -3:])[0]


def test_formatting_equals_the_file_writer_for_any_float():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**64, size=96 * 400, dtype=np.uint64).view(np.float64)
    scaled = rng.normal(size=96 * 400) * 10.0 ** rng.integers(-12, 22, 96 * 400)
    special = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, 1e-5, 1.5e-5, 1e-7,
               1e-9, 1e-10, 1e15, 1e16, 123456.789, 0.1, 1 / 3, 100.0]
    values = np.concatenate([bits[np.isfinite(bits)][: 96 * 300], scaled, np.round(scaled, 4),
                             np.resize(special, 96 * 2)])
    rows = values[: values.size // 96 * 96].reshape(-1, 96)
    expected = file_lines(rows)
    assert format_lines(rows) == expected
    assert [format_line(row) for row in rows[::7]] == expected[::7]
    assert format_block(rows) == b"".join(expected)
    readable = np.where(np.abs(rows) <= ms.io.bvh.MAX_POSITION, rows, 1.0)  # what a file may hold
    back = np.array([parse_line(line, 96) for line in format_lines(readable)])
    assert np.array_equal(back.view(np.uint64), readable.view(np.uint64))  # read back bit for bit, -0.0 included


def test_fixed_decimals_are_rounded_as_python_formats_them():
    rng = np.random.default_rng(3)
    bits = rng.integers(0, 2**64, size=20_000, dtype=np.uint64).view(np.float64)
    values = np.concatenate([bits[np.isfinite(bits) & (np.abs(bits) < 2.0**63)], np.arange(-400, 400) / 8,
                             rng.normal(size=20_000) * 10.0 ** rng.integers(-9, 9, 20_000), [0.0, -0.0, 5e-324]])
    for places in range(ms.options.MAX_DECIMALS + 1):
        text, lengths = format_values(values, np.full(values.size, places))
        ends = np.cumsum(lengths)
        assert [text[e - n : e].decode() for e, n in zip(ends, lengths)] == [f"{v:.{places}f}" for v in values.tolist()]
    rows = values[:600].reshape(-1, 3)
    expected = [f"{a:.2f} ".encode() + format_line(np.array([b]))[:-1] + f" {c:.0f}\r\n".encode()
                for a, b, c in rows.tolist()]
    assert format_block(rows, "\r\n", np.array([2, -1, 0])) == b"".join(expected)


def test_the_decimals_of_each_column_are_counted_alike_by_both_parsers():
    rng = np.random.default_rng(8)
    values = rng.normal(size=12 * 400) * 10.0 ** rng.integers(-8, 6, 12 * 400)
    tokens = spellings(values, rng)
    lines = [b" ".join(tokens[i : i + 12]) + b"\n" for i in range(0, len(tokens), 12)]
    expected = np.zeros(12, np.int64)
    for k, token in enumerate(tokens):
        expected[k % 12] = max(expected[k % 12], ms.io.lines._decimals_of(token))
    compiled, by_float = np.zeros(12, np.int64), np.zeros(12, np.int64)
    parse_motion_lines(b"".join(lines), 12, decimals=compiled)
    ms.io.lines._diagnose_rows(b"".join(lines), 12, 1, None, np.inf, 0, np.full(12, np.inf), None, by_float)
    assert compiled.tolist() == by_float.tolist() == expected.tolist()
    assert [ms.io.lines._decimals_of(t) for t in (b"12.50", b"5.1e-06", b"3e2", b"-0", b".5", b"1.5E+1")] == [
        2, 7, 0, 0, 1, 0]


ODD_LINES = [b"1 2 3", b"+1 .5 5.", b"1e5 1E-5 -0", b"1 2 3\r\n", b"\t1  2\t 3  ", b"1_0 2 3", b"nan 2 3",
             b"1 inf 3", b"1 2 -Infinity", b"1e999 2 3", b"0x10 2 3", b"1,5 2 3", b"1 2", b"1 2 3 4", b"1 2 3e",
             b"2e6 2 3", b"1 2 2e6", b"1 2 3\r4 5 6", b"   ", b"", b"1 2 \xff", b"1\x0b2\x0c3",
             b". 2 3", b"+ 2 3", b"- 2 3", b"1.2.3 2 3", b"1e5.5 2 3", b"--1 2 3", b"+-1 2 3", b"1e+ 2 3", b"e5 2 3",
             b".e5 2 3", b"1d5 2 3", b"+nan 2 3", b"1 +INF 3", b"1e-400 2 3", b"4.9e-324 -0.0 +0",
             b"1" + b"0" * 25 + b" 2 3", b"0." + b"0" * 30 + b"1 2 3", b"000001.50000 +2 -.5e+3",
             b"1e999999999999 2 3", b"1 2 3\x00", b"1\x1c2 3", b"1 2 3\r", b"\r\n", b"1000000000.0000001 2 3",
             b"1000000000.00000000001 2 3", b"-999999999.99999999 2 3", b"1.7976931348623159e308 2 3", b"1 2 3\n",
             b"1 2 3\n\n", b"\n1 2 3", b"1 2 3\r\n4 5 6\r\n", b"1 2 3 \t\r\n", b"1 2 3\r\r\n", b"0x1p3 2 3",
             b"1e5e5 2 3", b"1__0 2 3", b"12345678901234567890123 2 3"]


@pytest.mark.parametrize("line", ODD_LINES, ids=range(len(ODD_LINES)))
def test_a_line_is_read_as_the_file_reader_reads_it(line):
    skel = chain_skeleton(1)  # 6 channels: positions (1e9) and rotations (1e6)
    line6 = line + b" 0 0 0" if line.strip() else line

    def file_reader():
        rows = parse_motion_lines(line6, 6, 7, "<x>", first_frame=4, skeleton=skel)
        return rows[0] if rows.shape[0] == 1 else (None if rows.shape[0] == 0 else "several")

    try:
        expected = file_reader()
    except ms.BvhError as exc:
        with pytest.raises(ms.BvhError) as caught:
            parse_line(line6, 6, 7, "<x>", frame=5, skeleton=skel)
        assert str(caught.value) == str(exc)
        return
    if isinstance(expected, str):  # two lines in one: the stream splits at CR before it gets here
        with pytest.raises(ms.BvhError, match="line break inside"):
            parse_line(line6, 6, 7, "<x>", frame=5, skeleton=skel)
        return
    got = parse_line(line6, 6, 7, "<x>", frame=5, skeleton=skel)
    assert (got is None) == (expected is None)
    if got is not None:
        assert np.array_equal(got, expected)


def spellings(values: np.ndarray, rng: np.random.Generator) -> list[bytes]:
    """Each value written one of many ways the grammar allows: shortest, fixed or scientific with
    0 to 24 digits, a '+' or leading zeros, 'E', exponents with leading zeros, '.5' and '5.'."""
    out = []
    for v in values.tolist():
        style = int(rng.integers(0, 8))
        digits = int(rng.integers(0, 25))
        if style == 0:
            text = repr(v)
        elif style == 1:
            text = f"{v:.{digits}e}"
        elif style == 2:
            text = f"{v:.{digits}f}" if abs(v) < 1e15 else repr(v)
        elif style == 3:
            text = f"{v:.{digits + 1}g}".replace("e", "E")
        elif style == 4:
            text = f"{v:.17e}".replace("e-", "e-00").replace("e+", "e+0")
        elif style == 5:
            text = f"{v:.{digits}f}".replace("0.", ".", 1) if abs(v) < 1 else f"{v:.0f}."
        elif style == 6:
            text = f"{v:.{min(digits, 17) + 1}e}".replace("e", "0000e")  # trailing zeros, more digits
        else:
            text = ("-" if v < 0 or str(v)[0] == "-" else "") + "000" + repr(abs(v))
        if text[0] != "-" and rng.random() < 0.3:
            text = "+" + text
        out.append(text.encode())
    return out


BLANKS = [b" ", b"  ", b"\t", b" \t ", b"\x0b", b"\x0c", b"   "]
ENDS = [b"\n", b"\r\n", b" \n", b"\t\r\n", b"  \r\n"]


def test_parsing_gives_floats_bits_for_every_spelling_and_layout():
    rng = np.random.default_rng(7)
    n = 12
    bits = rng.integers(0, 2**64, size=40_000, dtype=np.uint64).view(np.float64)
    scaled = rng.normal(size=40_000) * 10.0 ** rng.integers(-12, 9, 40_000)
    special = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1e9, -1e9, 0.1, 0.3, 1 / 3, 9007199254740993.0,
               2.0**53 + 2, 123456789.12345679, 1e-7, 4.35e-5, 999999999.9999999]
    values = np.concatenate([bits[np.abs(bits) <= 1e9], scaled, np.round(scaled, 6), special])
    values = values[: values.size // n * n]
    tokens = spellings(values, rng)
    lines = []
    for row in range(values.size // n):
        cells = tokens[row * n:(row + 1) * n]
        gaps = [BLANKS[int(k)] for k in rng.integers(0, len(BLANKS), n)]
        line = (b" " if rng.random() < 0.1 else b"") + b"".join(c + g for c, g in zip(cells, gaps[1:] + [b""]))
        lines.append(line + (b" " * int(rng.integers(0, 3))) + ENDS[int(rng.integers(0, len(ENDS)))])
    expected = np.array([float(t) for t in tokens]).reshape(-1, n)  # Python's float is correctly rounded
    single = np.array([parse_line(line, n) for line in lines])
    assert np.array_equal(single.view(np.uint64), expected.view(np.uint64))
    block = parse_lines(b"".join(lines), n)
    assert np.array_equal(block.view(np.uint64), expected.view(np.uint64))
    plain = b"".join(line.replace(b"\x0b", b" ").replace(b"\x0c", b" ") for line in lines)
    assert np.array_equal(parse_lines(plain, n).view(np.uint64), parse_motion_lines(plain, n).view(np.uint64))


def test_the_compiled_conversion_rounds_as_float_does_over_the_whole_double_range():
    """Halfway cases (ties to even), their neighbours, 16 to 20 digits, exponents from -340 to 308,
    subnormals: what the compiled parser takes has float's bits, what it cannot decide it leaves."""
    rng = np.random.default_rng(11)
    tokens = []
    for _ in range(4000):
        m = int(rng.integers(1 << 52, 1 << 53))
        halfway = (2 * m + 1) << int(rng.integers(0, 11))  # exactly between two doubles above 2**53
        tokens += [str(halfway + d).encode() for d in (-1, 0, 1)]
        tokens.append(f"{halfway}e{int(rng.integers(-330, 290))}".encode())
    wide = rng.integers(0, 2**64, size=20_000, dtype=np.uint64).view(np.float64)
    tokens += [t for v in wide[np.isfinite(wide)].tolist() for t in (repr(v).encode(), f"{v:.18e}".encode())]
    tokens += [b"9007199254740993", b"9223372036854775807", b"18446744073709551615", b"2.2250738585072011e-308",
               b"4.9406564584124654e-324", b"1.7976931348623157e308", b"1.7976931348623159e308", b"1e-400",
               b"0e999999999"]
    taken = []
    for token in tokens:
        out = np.empty(1)
        if _parse_rows(token, 0, np.array([np.inf]), 100, out, np.zeros(1, np.int64)) == (1, len(token)):
            taken.append(token)
            assert out.view(np.uint64)[0] == np.float64(float(token)).view(np.uint64), token
    assert {b"9007199254740993", b"9223372036854775807", b"1.7976931348623157e308"} <= set(taken)
    assert len(taken) > 0.9 * len(tokens)


@pytest.mark.parametrize("line", ODD_LINES, ids=range(len(ODD_LINES)))
def test_a_block_is_read_as_the_file_reader_reads_it(line):
    good = file_lines(CLIP.channels[:3, :6])
    skel = chain_skeleton(1)
    block = good[0] + good[1] + line + (b" 0 0 0" if line.strip() else b"") + b"\n" + good[2]

    def read(parse):
        try:
            rows = parse(block, 6, 7, "<x>", first_frame=4, skeleton=skel)
        except ms.BvhError as exc:
            return str(exc)
        return rows.view(np.uint64).tolist()

    assert read(parse_lines) == read(parse_motion_lines)


def test_lines_at_the_length_limit_are_read_and_longer_ones_refused_as_in_a_file():
    skel = chain_skeleton(1)
    limit = 64 * 6 + 4096

    def outcome(parse, line):
        try:
            return np.reshape(parse(line, 6, 3, "<x>", skeleton=skel), (-1, 6)).tolist()
        except ms.BvhError as exc:
            return str(exc)

    for end in (b"", b"\n", b"\r\n", b"\r"):
        for pad in (0, 1):
            line = b"1 2 3 4 5 6".ljust(limit + pad) + end
            expected = outcome(parse_motion_lines, line)
            assert outcome(parse_line, line) == outcome(parse_lines, line) == expected
            assert isinstance(expected, list) == (pad == 0)


def no_line_by_line_parser(*args, **kwargs):
    raise AssertionError("the line-by-line parser was called")


def test_good_lines_and_blocks_never_go_through_the_line_by_line_parser(monkeypatch):
    lines = file_lines(CLIP.channels)
    expected = stream_bytes([b"".join(lines)])
    monkeypatch.setattr(ms.io.lines, "_diagnose_rows", no_line_by_line_parser)
    assert stream_bytes([b"".join(lines)]) == expected
    assert stream_bytes([b"".join(lines).replace(b"\n", b"\r\n")]) == expected
    assert stream_bytes(lines) == expected
    assert parse_lines(b"1 2\r3 4\r\n\n5 6", 2).tolist() == [[1, 2], [3, 4], [5, 6]]  # CR, CRLF, LF line ends


def test_a_line_the_compiled_parser_leaves_is_read_alone_and_the_rest_compiled(monkeypatch):
    """A value of 21 digits is read by float, its line only; the lines around it stay compiled."""
    lines = file_lines(CLIP.channels[:20])
    long = b"1." + b"1" * 20
    odd = long + lines[7][lines[7].index(b" "):]
    taken = []

    def one_line(data, *args, **kwargs):
        taken.append(data)
        return diagnose(data, *args, **kwargs)

    diagnose = ms.io.lines._diagnose_rows
    monkeypatch.setattr(ms.io.lines, "_diagnose_rows", one_line)
    rows = parse_motion_lines(b"".join(lines[:7] + [odd] + lines[8:]), N)
    assert taken == [odd]
    assert rows[7, 0] == float(long) and np.array_equal(np.delete(rows, 7, 0), np.delete(CLIP.channels[:20], 7, 0))


# ---------------------------------------------------------------------------- process_block
@pytest.mark.parametrize("space", ["euler", "rotvec"])
def test_process_block_equals_frame_by_frame_bit_for_bit(space):
    transfer = TRANSFERS[space]
    stream = StyleStream(transfer)
    frames = np.array([stream.process(f) for f in CLIP.channels])
    stream.reset()
    blocks = [stream.process_block(CLIP.channels[a:b]) for a, b in ((0, 1), (1, 40), (40, 41), (41, 300))]
    assert np.array_equal(np.concatenate(blocks), frames)
    assert np.array_equal(frames, transfer.transform(CLIP).channels)
    with pytest.raises(ms.StreamError, match="shape"):
        stream.process_block(CLIP.channels[:, :5])


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")
def test_online_process_block_equals_frame_by_frame():
    settings = ms.StyleTransfer(space="euler", timing="keep")
    one = OnlineStyleStream(REFERENCE, SKEL, settings, warmup=30, refit_every=7)
    other = OnlineStyleStream(REFERENCE, SKEL, settings, warmup=30, refit_every=7)
    frames = np.array([one.process(f) for f in CLIP.channels])
    blocks = np.concatenate([other.process_block(CLIP.channels[:50]), other.process_block(CLIP.channels[50:])])
    assert np.array_equal(blocks, frames)


# ---------------------------------------------------------------------------- run_line_stream
@pytest.mark.parametrize("space", ["euler", "rotvec"])
def test_single_line_and_block_paths_write_the_file_writers_bytes(space):
    lines = file_lines(CLIP.channels)
    expected = b"".join(file_lines(TRANSFERS[space].transform(CLIP).channels))
    assert stream_bytes([b"".join(lines)], space) == expected  # one read: the block path
    assert stream_bytes(lines, space) == expected  # a line per read: the single-line path
    small = [b"".join(lines[i:i + BLOCK_LINES - 1]) for i in range(0, len(lines), BLOCK_LINES - 1)]
    assert stream_bytes(small, space) == expected


class Writes(io.BytesIO):
    """A sink that counts its writes."""

    writes = 0

    def write(self, data):
        self.writes += 1
        return super().write(data)


def test_lines_styled_together_go_out_in_one_write_and_a_live_line_in_one_write_each():
    lines = file_lines(CLIP.channels)
    expected = b"".join(file_lines(TRANSFERS["euler"].transform(CLIP).channels))
    for pieces, writes in (([b"".join(lines)], 1), (lines, len(lines))):
        sink = Writes()
        run_line_stream(StyleStream(TRANSFERS["euler"]), Chunks(pieces), sink)
        assert (sink.writes, sink.getvalue()) == (writes, expected)


@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(0, 300 * 120), max_size=12), crlf=st.booleans())
def test_any_split_of_the_input_gives_the_same_output(cuts, crlf):
    data = b"".join(file_lines(CLIP.channels))
    if crlf:
        data = data.replace(b"\n", b"\r\n")
    points = sorted({min(c, len(data)) for c in cuts} | {0, len(data)})
    pieces = [data[a:b] for a, b in zip(points, points[1:]) if b > a]
    assert stream_bytes(pieces) == b"".join(file_lines(TRANSFERS["euler"].transform(CLIP).channels))


def test_cr_only_line_ends_and_blank_lines_are_read_as_in_a_file():
    lines = file_lines(CLIP.channels[:50])
    expected = stream_bytes([b"".join(lines)])
    data = b"\r".join(line.rstrip(b"\n") for line in lines) + b"\r"
    assert stream_bytes([data]) == expected
    assert stream_bytes([data[i:i + 333] for i in range(0, len(data), 333)]) == expected
    assert stream_bytes([b"\n\n".join(lines) + b"\n   \n"]) == expected
    assert stream_bytes([b"\n" * 40 + b" \r\n" * 40], "rotvec") == b""  # a block of blank lines
    assert stream_bytes([lines[0] + lines[1].rstrip(b"\n")]) == b"".join(expected.splitlines(keepends=True)[:2])


@pytest.mark.parametrize("block", [True, False], ids=["one-read", "a-line-per-read"])
def test_skip_reports_each_bad_line_by_number_and_keeps_every_good_frame(block):
    lines = file_lines(CLIP.channels[:80])
    bad = {20: b"1 2 3\n", 41: lines[41].replace(b" ", b" x", 1), 60: b"0 " * 5000 + b"\n"}
    sent = [bad.get(i, line) for i, line in enumerate(lines)]
    errors: list[ms.MotionStyleError] = []
    out = stream_bytes([b"".join(sent)] if block else sent, on_error="skip", report=errors.append)
    good = [i for i in range(80) if i not in bad]
    stream = StyleStream(TRANSFERS["euler"])
    assert out == b"".join(format_line(stream.process(CLIP.channels[i])) for i in good)
    assert [e.line for e in errors] == [21, 42, 61]  # 1-based line numbers
    assert f"frame 21 has 3 values, expected {N}" in str(errors[0])
    assert "'x" in str(errors[1]) and "is not a number" in str(errors[1])
    assert "line longer than" in str(errors[2])


@pytest.mark.parametrize("block", [True, False], ids=["one-read", "a-line-per-read"])
def test_stop_writes_the_good_frames_before_the_bad_line_then_raises(block):
    lines = file_lines(CLIP.channels[:60])
    sent = lines[:45] + [b"1 2\n"] + lines[45:]
    sink = io.BytesIO()
    source = Chunks([b"".join(sent)] if block else sent)
    with pytest.raises(ms.BvhError, match=rf"^<stdin>:46: frame 46 has 2 values, expected {N}$"):
        run_line_stream(StyleStream(TRANSFERS["euler"]), source, sink)
    assert sink.getvalue() == b"".join(file_lines(TRANSFERS["euler"].transform(CLIP).channels[:45]))


def test_an_endless_line_is_refused_after_the_limit_not_read_to_its_end():
    def endless():
        while True:
            yield b"1" * 4096

    source = Chunks(endless())
    with pytest.raises(ms.BvhError, match=rf"<stdin>:1: line longer than {LIMIT} bytes"):
        run_line_stream(StyleStream(TRANSFERS["euler"]), source, io.BytesIO())
    assert source.reads <= LIMIT // 4096 + 2
    # skipped: the rest of it is dropped as it arrives, the lines after it are styled
    lines = file_lines(CLIP.channels[:3])
    pieces = [lines[0]] + [b"7" * 4096] * 50 + [b"7\n" + lines[1], lines[2]]
    errors: list[ms.MotionStyleError] = []
    out = stream_bytes(pieces, on_error="skip", report=errors.append)
    assert out == b"".join(file_lines(TRANSFERS["euler"].transform(CLIP).channels[:3])[i] for i in (0, 1, 2))
    assert [e.line for e in errors] == [2]


def test_bad_on_error_value_is_a_stream_error():
    with pytest.raises(ms.StreamError, match="on_error"):
        run_line_stream(StyleStream(TRANSFERS["euler"]), io.BytesIO(b""), io.BytesIO(), on_error="ignore")


# ---------------------------------------------------------------------------- the CLI on a pipe
@pytest.fixture(scope="module")
def clip_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stream")
    ms.write_bvh(CLIP, folder / "skel.bvh")
    ms.write_bvh(REFERENCE, folder / "ref.bvh")
    return folder


def stream_command(folder, *extra):
    return [sys.executable, "-m", "motionstyle", "stream", "--style", str(folder / "ref.bvh"),
            "--skeleton", str(folder / "skel.bvh"), "--space", "euler", *extra]


def test_cli_answers_each_line_before_the_next_arrives(clip_files):
    euler = ms.StyleTransfer(space="euler", timing="keep")
    expected = file_lines(quiet(lambda: euler.fit(CLIP, REFERENCE)).transform(CLIP).channels)
    with subprocess.Popen(stream_command(clip_files), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                          stderr=subprocess.DEVNULL) as proc:
        for i, line in enumerate(file_lines(CLIP.channels[:20])):
            proc.stdin.write(line)
            proc.stdin.flush()
            assert proc.stdout.readline() == expected[i]  # flushed per frame: no deadlock, the right line
        proc.stdin.close()
        assert proc.wait(timeout=60) == 0


def test_cli_on_error_skip_reports_line_numbers_and_goes_on(clip_files):
    lines = file_lines(CLIP.channels[:100])
    sent = lines[:10] + [b"1 2 3\n"] + lines[10:70] + [b"oops\n"] + lines[70:]
    proc = subprocess.run(stream_command(clip_files, "--on-error", "skip"), input=b"".join(sent),
                          capture_output=True, timeout=60)
    euler = ms.StyleTransfer(space="euler", timing="keep")
    expected = file_lines(quiet(lambda: euler.fit(CLIP, REFERENCE)).transform(CLIP).channels)
    assert proc.stdout.splitlines(keepends=True) == expected[:100]
    err = proc.stderr.decode().splitlines()
    assert [line for line in err if "skipped" in line and "<stdin>" in line] == [
        f"motionstyle: skipped: <stdin>:11: frame 11 has 3 values, expected {N}",
        f"motionstyle: skipped: <stdin>:72: frame 71 has 1 values, expected {N}"]
    assert err[-1] == "motionstyle: error: 2 bad lines skipped, 100 frames written"
    assert proc.returncode == 2
    stop = subprocess.run(stream_command(clip_files), input=b"".join(sent), capture_output=True, timeout=60)
    assert stop.returncode == 2 and stop.stdout.splitlines(keepends=True) == expected[:10]
    assert stop.stderr.decode().splitlines()[-1] == (
        f"motionstyle: error: <stdin>:11: frame 11 has 3 values, expected {N}")


def vm_hwm_kb(pid: int) -> int:
    """Peak resident memory of a running process (kB)."""
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
def test_cli_skips_a_50_mb_line_in_bounded_memory(clip_files):
    """The process's peak memory grows by less than a few MB while a 50 MB line goes through
    (the old reader kept the line whole, taking 11 GB for it); the frames after it
    are styled."""
    euler = ms.StyleTransfer(space="euler", timing="keep")
    expected = file_lines(quiet(lambda: euler.fit(CLIP, REFERENCE)).transform(CLIP).channels)
    lines = file_lines(CLIP.channels[:51])
    with subprocess.Popen(stream_command(clip_files, "--on-error", "skip"), stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
        proc.stdin.write(b"".join(lines[:50]))
        proc.stdin.flush()
        assert [proc.stdout.readline() for _ in range(50)] == expected[:50]
        before = vm_hwm_kb(proc.pid)
        for _ in range(50):
            proc.stdin.write(b"1234567890" * 100_000)  # 50 MB, then its line end and one more frame
        proc.stdin.write(b"\n" + lines[50])
        proc.stdin.flush()
        assert proc.stdout.readline() == expected[50]
        peak = vm_hwm_kb(proc.pid)
        proc.stdin.close()
        assert proc.wait(timeout=60) == 2
        err = proc.stderr.read().decode()
    assert f"motionstyle: skipped: <stdin>:51: line longer than {LIMIT} bytes" in err
    assert peak - before < 20_000, (before, peak)
