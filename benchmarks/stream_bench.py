"""Live stream benchmarks (`motionstyle stream`): every figure beside its baseline, measured in the same run.

    python benchmarks/stream_bench.py                  # Euler and rotvec, about a minute
    python benchmarks/stream_bench.py --space euler    # one space

A 31-joint generated CMU-layout clip (96 channels, benchmarks/run.py's ``cmu_motion``), so nothing
here depends on downloaded data. The CLI runs in a subprocess as a user runs it; round trips are
one frame sent, its styled line read back, then the next. Baselines: the same transport with
``cat`` (pipe) or a Python echo server (TCP) in place of motionstyle, the polars path that single
lines took before (io.bvh's parse_motion_lines / write_frames), one client alone against four.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import cmu_motion  # noqa: E402  (the 31-joint generated clip of the main benchmarks)

import motionstyle as ms  # noqa: E402
from motionstyle.io.bvh import parse_motion_lines, write_frames  # noqa: E402
from motionstyle.io.lines import format_line, format_lines, parse_line  # noqa: E402
from motionstyle.stream import StyleStream  # noqa: E402

ROUND_TRIPS = 5_000
WARMUP = 300
BULK_FRAMES = 50_000
ROWS: list[tuple[str, str, str, str]] = []

ECHO_SERVER = """
import socket, sys
server = socket.create_server(("127.0.0.1", 0))
print(server.getsockname()[1], flush=True)
conn, _ = server.accept()
conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
while data := conn.recv(1 << 16):
    conn.sendall(data)
"""


def row(name: str, ours: str, baseline: str, target: str = "") -> None:
    ROWS.append((name, ours, baseline, target))
    print(f"  {name:<46} {ours:>26}   {baseline:<36} {target}", flush=True)


def percentiles(times_ns: list[int]) -> str:
    p50, p99 = np.percentile(np.array(times_ns[WARMUP:]) / 1e3, [50, 99])
    return f"{p50:.0f} / {p99:.0f} us"


def quiet_fit(space: str, source: ms.Motion, reference: ms.Motion) -> ms.StyleTransfer:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(space=space).fit(source, reference)


def stream_cmd(tmp: Path, space: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "motionstyle", "stream", "--style", str(tmp / "ref.bvh"),
            "--skeleton", str(tmp / "skel.bvh"), "--space", space, *extra]


# ---------------------------------------------------------------------------- pipe
def pipe_round_trips(cmd: list[str], lines: list[bytes]) -> list[int]:
    """Send a line, read its answer, then the next line; nanoseconds per round trip."""
    with subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL) as proc:
        fin, fout = proc.stdin.fileno(), proc.stdout.fileno()  # type: ignore[union-attr]
        times = []
        for i in range(ROUND_TRIPS):
            start = time.perf_counter_ns()
            os.write(fin, lines[i % len(lines)])
            reply = os.read(fout, 1 << 16)
            while not reply.endswith(b"\n"):
                reply += os.read(fout, 1 << 16)
            times.append(time.perf_counter_ns() - start)
        proc.stdin.close()  # type: ignore[union-attr]
        proc.wait()
    return times


def pipe_throughput(cmd: str, data_path: Path, frames: int) -> tuple[float, float]:
    """``cat data | cmd``: frames/s from the first styled line to the last, and the whole run in s."""
    start = time.perf_counter()
    with subprocess.Popen(f"cat {data_path} | {cmd}", shell=True, stdout=subprocess.PIPE,
                          stderr=subprocess.DEVNULL) as proc:
        out = proc.stdout
        assert isinstance(out, io.BufferedReader)
        first = out.read(1)
        t_first = time.perf_counter()
        count = first.count(b"\n")
        while chunk := out.read1(1 << 20):
            count += chunk.count(b"\n")
        end = time.perf_counter()
    assert count == frames, count
    return frames / (end - t_first), end - start


# ---------------------------------------------------------------------------- TCP
class CliServer:
    """``motionstyle stream --listen 127.0.0.1:0`` in a subprocess."""

    def __init__(self, cmd: list[str]) -> None:
        self.proc = subprocess.Popen([*cmd, "--listen", "127.0.0.1:0"], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        for line in self.proc.stderr:  # type: ignore[union-attr]
            if match := re.fullmatch(r"listening on (\S+):(\d+)\n", line):
                self.address = (match[1], int(match[2]))
                break
        else:
            raise RuntimeError("the server did not start")
        threading.Thread(target=self.proc.stderr.read, daemon=True).start()  # type: ignore[union-attr]

    def vm_hwm_mb(self) -> float:
        with open(f"/proc/{self.proc.pid}/status") as status:
            return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:")) / 1024

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait()


def connect(address: tuple[str, int]) -> socket.socket:
    conn = socket.create_connection(address, timeout=60)
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


def tcp_round_trips(address: tuple[str, int], lines: list[bytes]) -> list[int]:
    with connect(address) as conn:
        times = []
        for i in range(ROUND_TRIPS):
            start = time.perf_counter_ns()
            conn.sendall(lines[i % len(lines)])
            reply = conn.recv(1 << 16)
            while not reply.endswith(b"\n"):
                reply += conn.recv(1 << 16)
            times.append(time.perf_counter_ns() - start)
    return times


def tcp_throughput(address: tuple[str, int], data: bytes, frames: int, clients: int) -> float:
    """Total frames/s of ``clients`` clients each sending ``data`` in bulk and reading every styled line."""
    counts = [0] * clients
    conns = [connect(address) for _ in range(clients)]

    def send(conn: socket.socket) -> None:
        conn.sendall(data)
        conn.shutdown(socket.SHUT_WR)

    def receive(k: int) -> None:
        while chunk := conns[k].recv(1 << 20):
            counts[k] += chunk.count(b"\n")

    threads = [threading.Thread(target=send, args=(c,)) for c in conns]
    threads += [threading.Thread(target=receive, args=(k,)) for k in range(clients)]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    elapsed = time.perf_counter() - start
    for conn in conns:
        conn.close()
    assert counts == [frames] * clients, counts
    return clients * frames / elapsed


def big_line_memory(server: CliServer, good_line: bytes) -> tuple[float, float]:
    """Peak RSS (MB) of the server before and after a client sends a 50 MB line."""
    with connect(server.address) as good:
        good.sendall(good_line)
        good.recv(1 << 16)
        before = server.vm_hwm_mb()
        with connect(server.address) as big:
            replies: list[bytes] = []

            def read_reply() -> None:
                try:
                    replies.append(big.recv(1 << 16))
                except OSError:  # reset after the refusal
                    pass

            reader = threading.Thread(target=read_reply)
            reader.start()
            try:
                for _ in range(50):
                    big.sendall(b"1234567890" * 100_000)
            except OSError:  # refused and closed while sending: expected
                pass
            reader.join()
        assert replies and b"line longer than" in replies[0], replies
        good.sendall(good_line)  # still served
        assert good.recv(1 << 16).endswith(b"\n")
        return before, server.vm_hwm_mb()


# ---------------------------------------------------------------------------- in process
def stages(transfer: ms.StyleTransfer, source: ms.Motion, lines: list[bytes], space: str) -> None:
    """What one frame costs inside the server: parse, style, format (µs, p50)."""
    stream = StyleStream(transfer, source.skeleton)
    n = source.skeleton.n_channels
    out = np.empty(n)
    frames = list(source.channels)  # what parse_line gives for the lines, exactly

    def p50(fn, repeat: int = 2000) -> float:
        times = []
        for i in range(repeat):
            start = time.perf_counter_ns()
            fn(i % len(lines))
            times.append(time.perf_counter_ns() - start)
        return float(np.median(times)) / 1e3

    if space == "euler":  # the format stages do not depend on the space
        row("parse one line (io.lines.parse_line)", f"{p50(lambda i: parse_line(lines[i], n)):.1f} us",
            f"polars parse_motion_lines {p50(lambda i: parse_motion_lines(lines[i], n), 300):.0f} us")
        row("format one frame (io.lines.format_line)", f"{p50(lambda i: format_line(frames[i])):.1f} us",
            f"polars write_frames {p50(lambda i: write_frames(frames[i][None], io.BytesIO()), 300):.0f} us")
    row(f"style one frame {space} (StyleStream.process)", f"{p50(lambda i: stream.process(frames[i], out)):.1f} us",
        f"frame copy {p50(lambda i: frames[i].copy()):.2f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--space", choices=["euler", "rotvec"], action="append",
                        help="space(s) to measure (default: both)")
    spaces = parser.parse_args().space or ["euler", "rotvec"]
    print(f"motionstyle {ms.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    source, reference = cmu_motion(2_000, seed=4), cmu_motion(2_000, seed=5, scale=30)
    lines = format_lines(source.channels)
    bulk = format_lines(cmu_motion(BULK_FRAMES, seed=6).channels)
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        ms.write_bvh(source, tmp / "skel.bvh")
        ms.write_bvh(reference, tmp / "ref.bvh")
        (tmp / "bulk.txt").write_bytes(b"".join(bulk))
        print(f"  {'':<46} {'motionstyle':>26}   {'baseline (same run)':<36} target")
        for space in spaces:
            print(f"{space} space, 31 joints, 96 channels")
            stages(quiet_fit(space, source, reference), source, lines, space)
            cat_pipe = pipe_round_trips(["cat"], lines)
            row(f"pipe round trip p50 / p99 {space}", percentiles(pipe_round_trips(stream_cmd(tmp, space), lines)),
                f"cat {percentiles(cat_pipe)}", "p99 <= 200 us")
            server = CliServer(stream_cmd(tmp, space))
            echo = subprocess.Popen([sys.executable, "-c", ECHO_SERVER], stdout=subprocess.PIPE, text=True)
            echo_port = int(echo.stdout.readline())  # type: ignore[union-attr]
            try:
                echo_times = tcp_round_trips(("127.0.0.1", echo_port), lines)
                row(f"TCP round trip p50 / p99 {space}", percentiles(tcp_round_trips(server.address, lines)),
                    f"echo server {percentiles(echo_times)}", "p99 <= 200 us")
                one = tcp_throughput(server.address, b"".join(bulk[:20_000]), 20_000, 1)
                four = tcp_throughput(server.address, b"".join(bulk[:20_000]), 20_000, 4)
                row(f"TCP 4 clients at once, total {space}", f"{four:,.0f} frames/s", f"1 client {one:,.0f} frames/s")
                if space == spaces[0]:
                    before, after = big_line_memory(server, lines[0])
                    row("server peak RSS while a client sends 50 MB", f"{after:.0f} MB",
                        f"before the line {before:.0f} MB", "bounded")
            finally:
                server.close()
                echo.kill()
                echo.wait()
            cmd = " ".join(stream_cmd(tmp, space))
            steady, total = pipe_throughput(f"{cmd} > /dev/stdout", tmp / "bulk.txt", BULK_FRAMES)
            cat_steady, _ = pipe_throughput("cat", tmp / "bulk.txt", BULK_FRAMES)
            row(f"bulk pipe throughput {space} (flush per frame)", f"{steady:,.0f} frames/s",
                f"cat {cat_steady:,.0f} frames/s", ">= 50,000 frames/s")
            row(f"  same, whole run with start-up and fit {space}", f"{BULK_FRAMES / total:,.0f} frames/s",
                f"{total:.2f} s for {BULK_FRAMES:,} frames")


if __name__ == "__main__":
    main()
