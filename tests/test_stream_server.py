"""The TCP line server: many clients at once, each isolated from the others' bad lines,
silence and hang-ups; bounded memory; clean errors; Ctrl-C and SIGTERM stop it at once."""

from __future__ import annotations

import io
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import warnings
from contextlib import ExitStack, contextmanager

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.io.bvh import write_frames
from motionstyle.stream import LineServer, StyleStream

SKEL = chain_skeleton(4)
N = SKEL.n_channels
LIMIT = 64 * N + 4096  # the file reader's longest line (io.bvh.max_line_bytes)
CLIPS = [random_motion(SKEL, n_frames=200, seed=10 + k) for k in range(4)]
REFERENCE = random_motion(SKEL, n_frames=300, seed=2, scale=30)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ms.MotionStyleWarning)  # degenerate joints of generated data
    TRANSFER = ms.StyleTransfer(space="euler", timing="keep").fit(CLIPS[0], REFERENCE)
WAIT = 20.0  # seconds: generous, for a loaded machine; nothing waits this long when all is well


def lines_of(values: np.ndarray) -> list[bytes]:
    out = io.BytesIO()
    write_frames(values, out)
    return out.getvalue().splitlines(keepends=True)


def styled(clip: ms.Motion) -> list[bytes]:
    return lines_of(TRANSFER.transform(clip).channels)


class Log(list):
    """The server's log messages (appended from its threads), awaitable."""

    def __init__(self):
        super().__init__()
        self.changed = threading.Condition()

    def __call__(self, message: str) -> None:
        with self.changed:
            self.append(message)
            self.changed.notify_all()

    def wait_for(self, pattern: str, count: int = 1, timeout: float = WAIT) -> list[str]:
        """The first ``count`` messages matching ``pattern``, once there are that many."""
        def found():
            return [m for m in self if re.search(pattern, m)]

        with self.changed:
            self.changed.wait_for(lambda: len(found()) >= count, timeout)
            assert len(found()) >= count, f"not {count} log messages matching {pattern!r} in {list(self)}"
            return found()[:count]


@contextmanager
def running_server(**options):
    log = Log()
    server = LineServer("127.0.0.1", 0, log=log, **options)
    thread = threading.Thread(target=server.serve, args=(lambda: StyleStream(TRANSFER),), daemon=True)
    thread.start()
    try:
        yield server, log
    finally:
        server.close()
        thread.join(WAIT)
        assert not thread.is_alive()


def connect(address) -> socket.socket:
    conn = socket.create_connection(address, timeout=WAIT)
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


def read_lines(conn: socket.socket, count: int | None = None) -> list[bytes]:
    """``count`` lines (or all until the server closes; a reset, after a refused line, counts as closed)."""
    data = b""
    while count is None or data.count(b"\n") < count:
        try:
            chunk = conn.recv(1 << 16)
        except ConnectionResetError:
            break
        if not chunk:
            break
        data += chunk
    return data.splitlines(keepends=True)


def round_trip(conn: socket.socket, line: bytes) -> bytes:
    conn.sendall(line)
    reply = b""
    while not reply.endswith(b"\n"):
        chunk = conn.recv(1 << 16)
        assert chunk, "the server closed a good client"
        reply += chunk
    return reply


# ---------------------------------------------------------------------------- in-process server
def test_concurrent_clients_each_get_exactly_their_own_styled_frames():
    with running_server() as (server, log):
        results: dict[int, list[bytes]] = {}

        def client(k: int) -> None:
            with connect(server.address) as conn:
                lines = lines_of(CLIPS[k].channels)
                for i in range(0, len(lines), 7):  # interleaved with the others, in uneven pieces
                    conn.sendall(b"".join(lines[i:i + 7]))
                    time.sleep(0.001)
                conn.shutdown(socket.SHUT_WR)
                results[k] = read_lines(conn)

        threads = [threading.Thread(target=client, args=(k,)) for k in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(WAIT)
        for k in range(4):
            assert results[k] == styled(CLIPS[k]), k  # each stream's own state: its own unwrapping
        log.wait_for(r"^127\.0\.0\.1:\d+: done, 200 frames$", count=4)


def test_bad_idle_and_vanishing_clients_do_not_disturb_a_good_one():
    with running_server(idle_timeout=1.5) as (server, log), ExitStack() as sockets:
        good = sockets.enter_context(connect(server.address))
        expected = styled(CLIPS[0])
        lines = lines_of(CLIPS[0].channels)
        for i in range(20):
            assert round_trip(good, lines[i]) == expected[i]

        idle = sockets.enter_context(connect(server.address))
        bad = sockets.enter_context(connect(server.address))
        bad.sendall(lines[0] + b"1 2 3\n" + lines[1])
        with connect(server.address) as vanishing:
            vanishing_port = vanishing.getsockname()[1]
            vanishing.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            vanishing.sendall(b"".join(lines_of(CLIPS[1].channels)) * 20)  # 4000 frames, then gone unread
        # (closed with linger 0: a reset, so the server's next send to it fails)

        for i in range(20, 200):  # the good client is served all along, line for line
            assert round_trip(good, lines[i]) == expected[i]
        bad_name = f"127.0.0.1:{bad.getsockname()[1]}"
        assert read_lines(bad) == [expected[0], f"error: {bad_name}:2: frame 2 has 3 values, expected {N}\n".encode()]
        log.wait_for(rf"^{bad_name}: closed: {bad_name}:2: frame 2 has 3 values, expected {N}$")
        log.wait_for(rf"^127\.0\.0\.1:{vanishing_port}: hung up after \d+ frames \(")
        assert read_lines(idle) == [b"error: idle for 1.5 s\n"]  # closed after the timeout, told why
        log.wait_for(rf"^127\.0\.0\.1:{idle.getsockname()[1]}: closed, idle for 1.5 s after 0 frames$")
        assert not [m for m in log if "crashed" in m]


def test_a_full_server_refuses_one_client_more_with_an_error_line():
    with running_server(max_clients=1) as (server, log):
        first = connect(server.address)
        round_trip(first, lines_of(CLIPS[0].channels[:1])[0])
        with connect(server.address) as second:
            assert read_lines(second) == [b"error: server busy: 1 clients already\n"]
        first.close()
        log.wait_for(r": done, 1 frames$")
        with connect(server.address) as third:  # a free place again
            assert round_trip(third, lines_of(CLIPS[0].channels[:1])[0]) == styled(CLIPS[0])[0]


def test_skip_sends_an_error_line_and_keeps_the_client():
    with running_server(on_error="skip") as (server, log):
        lines = lines_of(CLIPS[2].channels[:5])
        with connect(server.address) as conn:
            conn.sendall(b"".join(lines[:2]) + b"oops\n" + b"".join(lines[2:]))
            conn.shutdown(socket.SHUT_WR)
            got = read_lines(conn)
        port = got[2].split(b":")[2].decode()
        assert got == styled(CLIPS[2])[:2] + [
            f"error: 127.0.0.1:{port}:3: frame 3 has 1 values, expected {N}\n".encode()] + styled(CLIPS[2])[2:5]


def test_an_endless_line_is_refused_and_the_client_closed():
    with running_server() as (server, log):
        with connect(server.address) as conn:
            try:
                for _ in range(100):
                    conn.sendall(b"1" * 65536)
            except OSError:  # closed under the sender: expected
                pass
            got = read_lines(conn)
        assert len(got) == 1 and got[0].startswith(b"error: 127.0.0.1:")
        assert f":1: line longer than {LIMIT} bytes".encode() in got[0]


def test_server_settings_are_checked():
    for bad in ({"max_clients": 0}, {"idle_timeout": 0}, {"line_timeout": 0}, {"line_timeout": float("nan")},
                {"idle_timeout": float("inf")}, {"on_error": "ignore"}):
        with pytest.raises(ms.StreamError):
            LineServer("127.0.0.1", 0, **bad)


# ---------------------------------------------------------------------------- the CLI server
@pytest.fixture(scope="module")
def clip_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("server")
    ms.write_bvh(CLIPS[0], folder / "skel.bvh")
    ms.write_bvh(REFERENCE, folder / "ref.bvh")
    return folder


def stream_args(folder, *extra) -> list[str]:
    return ["stream", "--style", str(folder / "ref.bvh"), "--skeleton", str(folder / "skel.bvh"),
            "--space", "euler", *extra]


@contextmanager
def cli_server(folder, *extra):
    """``motionstyle stream --listen 127.0.0.1:0`` in a subprocess; yields (process, address)."""
    proc = subprocess.Popen([sys.executable, "-m", "motionstyle", *stream_args(folder, "--listen", "127.0.0.1:0",
                                                                              *extra)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:
            if match := re.fullmatch(r"listening on (\S+):(\d+)\n", line):
                break
        else:
            pytest.fail(f"the server did not start: {proc.wait(WAIT)}")
        yield proc, (match[1], int(match[2]))
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(WAIT)
        proc.stderr.close()


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code", "message"), [(signal.SIGTERM, 143, "motionstyle: terminated"),
                                                          (signal.SIGINT, 130, "motionstyle: interrupted")])
def test_the_server_stops_on_sigterm_and_ctrl_c(clip_files, signum, code, message):
    with cli_server(clip_files) as (proc, address):
        idle = connect(address)
        busy = connect(address)
        assert round_trip(busy, lines_of(CLIPS[0].channels[:1])[0]) == styled(CLIPS[0])[0]
        proc.send_signal(signum)  # after the handshake: the server said it listens, and has answered a line
        assert proc.wait(WAIT) == code
        assert proc.stderr.read().splitlines()[-1] == message
        for conn in (idle, busy):  # the clients' connections were closed
            assert read_lines(conn) == []
            conn.close()


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
def test_a_50_mb_line_is_refused_in_bounded_memory_and_others_are_served(clip_files):
    """The server's peak memory grows by less than a few MB while a client sends a 50 MB line
    (the old server kept the line whole, taking 11 GB for it)."""
    with cli_server(clip_files) as (proc, address):
        good = connect(address)
        lines, expected = lines_of(CLIPS[0].channels), styled(CLIPS[0])
        assert round_trip(good, lines[0]) == expected[0]
        before = vm_hwm_kb(proc.pid)
        replies: list[bytes] = []
        with connect(address) as big:
            reader = threading.Thread(target=lambda: replies.extend(read_lines(big)))
            reader.start()
            try:
                for _ in range(50):
                    big.sendall(b"1234567890" * 100_000)
            except OSError:  # the server closed the connection under the sender: expected
                pass
            reader.join(WAIT)
        assert len(replies) == 1 and f":1: line longer than {LIMIT} bytes".encode() in replies[0], replies
        for i in range(1, 50):
            assert round_trip(good, lines[i]) == expected[i]
        peak = vm_hwm_kb(proc.pid)
        assert peak - before < 20_000, (before, peak)
        good.close()


def vm_hwm_kb(pid: int) -> int:
    """Peak resident memory of a running process (kB)."""
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))


def test_busy_port_unknown_host_and_bad_address_exit_2_with_one_line(clip_files, capsys):
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert main(stream_args(clip_files, "--listen", f"127.0.0.1:{port}")) == 2
        err = capsys.readouterr().err
        assert err == f"motionstyle: error: cannot listen on 127.0.0.1:{port}: Address already in use\n"
    assert main(stream_args(clip_files, "--listen", "no-such-host.invalid:9000")) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionstyle: error: cannot listen on no-such-host.invalid:9000: unknown host")
    assert err.count("\n") == 1
    for bad in ("9000", "127.0.0.1:http", "127.0.0.1:65536", ":9000", "127.0.0.1:٩"):
        assert main(stream_args(clip_files, "--listen", bad)) == 2
        assert capsys.readouterr().err == f"motionstyle: error: --listen needs HOST:PORT, got {bad!r}\n"


@pytest.mark.slow
def test_slow_clients_sending_a_byte_now_and_then_are_closed_by_the_line_deadline():
    """Slow-loris: each byte comes before the idle timeout, so only a deadline per line frees the places."""
    with running_server(max_clients=2, idle_timeout=3.0, line_timeout=1.0) as (server, log):
        slow = [connect(server.address) for _ in range(2)]
        stop = threading.Event()

        def dribble(conn: socket.socket) -> None:
            try:
                for byte in lines_of(CLIPS[0].channels[:1])[0][:-1]:  # one line, never ended
                    if stop.wait(0.4):
                        return
                    conn.sendall(bytes([byte]))
            except OSError:  # closed under the sender: expected
                pass

        threads = [threading.Thread(target=dribble, args=(conn,)) for conn in slow]
        for thread in threads:
            thread.start()
        try:
            for conn in slow:
                assert read_lines(conn) == [b"error: a line unfinished after 1 s\n"]
            log.wait_for(r": closed, a line unfinished after 1 s after 0 frames$", count=2)
            with connect(server.address) as good:  # the places are free again
                line = lines_of(CLIPS[0].channels[:1])[0]
                assert round_trip(good, line) == styled(CLIPS[0])[0]
        finally:
            stop.set()
            for thread in threads:
                thread.join(WAIT)
            for conn in slow:
                conn.close()


def test_a_line_sent_in_pieces_within_its_deadline_is_served():
    with running_server(line_timeout=5.0) as (server, log), connect(server.address) as conn:
        lines = lines_of(CLIPS[0].channels[:3])
        expected = styled(CLIPS[0])[:3]
        for line, want in zip(lines, expected):
            half = len(line) // 2
            conn.sendall(line[:half])
            conn.sendall(line[half:])
            reply = b""
            while not reply.endswith(b"\n"):
                reply += conn.recv(1 << 16)
            assert reply == want


@pytest.mark.slow
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.integers(0, 40 * 80), max_size=25), pauses=st.lists(st.sampled_from([0.0, 0.001, 0.02, 0.15]),
                                                                              min_size=1, max_size=25),
       line_timeout=st.sampled_from([0.5, 5.0]))
def test_any_timing_of_the_pieces_gives_the_styled_lines_or_the_line_deadline(cuts, pauses, line_timeout):
    """TCP timing fuzz: the input cut anywhere, with pauses between the pieces; the frames come back
    styled, all of them, or up to a line that took longer than its deadline, which closes the
    client with that reason."""
    data = b"".join(lines_of(CLIPS[1].channels[:40]))
    bounds = sorted({0, len(data), *(c for c in cuts if c < len(data))})
    pieces = [data[a:b] for a, b in zip(bounds, bounds[1:])]
    with running_server(line_timeout=line_timeout) as (server, log), connect(server.address) as conn:
        try:
            for k, piece in enumerate(pieces):
                conn.sendall(piece)
                time.sleep(pauses[k % len(pauses)])
            conn.shutdown(socket.SHUT_WR)
        except OSError:  # closed under the sender, for a late line: its error line says so below
            pass
        got = read_lines(conn)
    expected = styled(CLIPS[1])[:40]
    if got and got[-1].startswith(b"error: "):
        assert got[-1] == f"error: a line unfinished after {line_timeout:g} s\n".encode(), got[-1]
        got.pop()
    assert got == expected[:len(got)]
    if len(got) < len(expected):  # only a late line cuts the client short, and the log says why
        log.wait_for(rf": closed, a line unfinished after {line_timeout:g} s after {len(got)} frames$")


def test_a_client_ending_its_lines_with_cr_only_is_not_taken_for_a_slow_one():
    lines = [line.replace(b"\n", b"\r") for line in lines_of(CLIPS[0].channels[:4])]
    with running_server(line_timeout=0.5) as (server, log), connect(server.address) as conn:
        for line in lines[:3]:
            conn.sendall(line)
            time.sleep(0.6)  # longer than the line deadline, between complete lines
        conn.sendall(lines[3])
        conn.shutdown(socket.SHUT_WR)
        assert read_lines(conn) == styled(CLIPS[0])[:4]
