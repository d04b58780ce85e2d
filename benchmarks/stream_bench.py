"""Live stream benchmarks (`motionstyle stream`): every figure beside its baseline, measured in the same run.

    python benchmarks/stream_bench.py                  # Euler, rotvec, rotvec + tilt, 3 runs each: a few minutes
    python benchmarks/stream_bench.py --space euler --runs 1

Round trips and bulk throughput are measured ``--runs`` times, each run beside its own baseline
run; the medians are printed, with the baseline's own p99 so that the machine's noise shows.

A 31-joint generated CMU-layout clip (96 channels, benchmarks/run.py's ``cmu_motion``), so nothing
here depends on downloaded data. The CLI runs in a subprocess as a user runs it; round trips are
one frame sent, its styled line read back, then the next. Baselines: the same transport with
``cat`` (pipe) or a Python echo server (TCP) in place of motionstyle, the paths lines took before
(a single line or a block split and read by ``float``; a frame joined from ``repr``),
one client alone against four.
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
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import cmu_motion  # noqa: E402  (the 31-joint generated clip of the main benchmarks)

import motionstyle as ms  # noqa: E402
from motionstyle.io.lines import MAX_POSITION, format_line, format_lines, parse_line, parse_lines  # noqa: E402
from motionstyle.stream import StyleStream  # noqa: E402

ROUND_TRIPS = 5_000
WARMUP = 300
BULK_FRAMES = 50_000
ROWS: list[tuple[str, str, str, str]] = []

ECHO_SERVER = """
import socket, sys
server = socket.create_server(("127.0.0.1", 0))
print(server.getsockname()[1], flush=True)
while True:
    conn, _ = server.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    while data := conn.recv(1 << 16):
        conn.sendall(data)
    conn.close()
"""


def row(name: str, ours: str, baseline: str, target: str = "") -> None:
    ROWS.append((name, ours, baseline, target))
    print(f"  {name:<46} {ours:>26}   {baseline:<36} {target}", flush=True)


def p50_p99(times_ns: list[int]) -> tuple[float, float]:
    p50, p99 = np.percentile(np.array(times_ns[WARMUP:]) / 1e3, [50, 99])
    return float(p50), float(p99)


def median_runs(runs: list[tuple[float, float]]) -> str:
    """Median p50 / p99 over runs, and the p99 range."""
    p50s, p99s = zip(*runs)
    spread = f" (p99 {min(p99s):.0f}-{max(p99s):.0f})" if len(runs) > 1 else ""
    return f"{np.median(p50s):.0f} / {np.median(p99s):.0f} us{spread}"


def quiet_fit(source: ms.Motion, reference: ms.Motion, **settings: Any) -> ms.StyleTransfer:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return ms.StyleTransfer(timing="keep", **settings).fit(source, reference)  # a stream keeps the timing


def stream_cmd(tmp: Path, options: list[str]) -> list[str]:
    return [sys.executable, "-m", "motionstyle", "stream", "--style", str(tmp / "ref.bvh"),
            "--skeleton", str(tmp / "skel.bvh"), *options]


# the spaces the stream accepts, and the root mode that adds most per-frame work: settings, CLI options
CASES: dict[str, tuple[dict[str, Any], list[str]]] = {
    "euler": ({"space": "euler"}, ["--space", "euler"]),
    "rotvec": ({"space": "rotvec"}, ["--space", "rotvec"]),
    "rotvec+tilt": ({"space": "rotvec", "root": "tilt", "up": (0.0, 1.0, 0.0)},
                    ["--space", "rotvec", "--root", "tilt", "--up", "y"]),
}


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
def split_and_float(line: bytes, n_channels: int) -> np.ndarray | None:
    """The single-line parse before the compiled parser: split, ``float`` each value, range check."""
    values = np.fromiter(map(float, line.split()), np.float64, n_channels)
    return values if (np.abs(values) <= MAX_POSITION).all() else None


def median_us(fn: Any, repeat: int) -> float:
    """Median over ``repeat`` calls ``fn(i)`` (µs)."""
    times = []
    for i in range(repeat):
        start = time.perf_counter_ns()
        fn(i)
        times.append(time.perf_counter_ns() - start)
    return float(np.median(times)) / 1e3


def stages(transfer: ms.StyleTransfer, source: ms.Motion, lines: list[bytes], case: str) -> None:
    """What one frame costs inside the server: parse, style, format (µs, median of many calls)."""
    stream = StyleStream(transfer, source.skeleton)
    n = source.skeleton.n_channels
    out = np.empty(n)
    frames = list(source.channels)  # what parse_line gives for the lines, exactly

    def p50(fn: Any, repeat: int = 20_000) -> float:
        return median_us(lambda i: fn(i % len(lines)), repeat)

    if case == "euler":  # the parse and format stages do not depend on the space
        assert all(np.array_equal(parse_line(line, n), frame) for line, frame in zip(lines, frames))
        row("parse one line (io.lines.parse_line)", f"{p50(lambda i: parse_line(lines[i], n)):.1f} us",
            f"split + float {p50(lambda i: split_and_float(lines[i], n)):.1f} us")
        block = b"".join(lines)
        per_frame = 1e3 / len(lines)  # µs a call, in ns: per frame
        new = median_us(lambda i: parse_lines(block, n), 30) * per_frame
        old = median_us(lambda i: [split_and_float(line, n) for line in lines], 30) * per_frame
        row(f"parse a block of {len(lines)} lines, a frame", f"{new:.0f} ns", f"split + float {old:.0f} ns")
        row("format one frame (io.lines.format_line)", f"{p50(lambda i: format_line(frames[i])):.1f} us",
            f"repr join {p50(lambda i: (' '.join(map(repr, frames[i].tolist())) + chr(10)).encode()):.1f} us")
    row(f"style one frame {case} (StyleStream.process)", f"{p50(lambda i: stream.process(frames[i], out)):.1f} us",
        f"frame copy {p50(lambda i: frames[i].copy()):.2f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--space", choices=list(CASES), action="append",
                        help="case(s) to measure (default: all)")
    parser.add_argument("--runs", type=int, default=3, help="runs of each round-trip and bulk figure (median)")
    args = parser.parse_args()
    cases = args.space or list(CASES)
    print(f"motionstyle {ms.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}, median of {args.runs} run(s)")
    source, reference = cmu_motion(2_000, seed=4), cmu_motion(2_000, seed=5, scale=30)
    lines = format_lines(source.channels)
    bulk = format_lines(cmu_motion(BULK_FRAMES, seed=6).channels)
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        ms.write_bvh(source, tmp / "skel.bvh")
        ms.write_bvh(reference, tmp / "ref.bvh")
        (tmp / "bulk.txt").write_bytes(b"".join(bulk))
        print(f"  {'':<46} {'motionstyle':>26}   {'baseline (same run)':<36} target")
        for case in cases:
            settings, options = CASES[case]
            cmd = stream_cmd(tmp, options)
            print(f"{case}, 31 joints, 96 channels")
            stages(quiet_fit(source, reference, **settings), source, lines, case)
            ours, cat = [], []
            for _ in range(args.runs):
                cat.append(p50_p99(pipe_round_trips(["cat"], lines)))
                ours.append(p50_p99(pipe_round_trips(cmd, lines)))
            row(f"pipe round trip p50 / p99 {case}", median_runs(ours), f"cat {median_runs(cat)}", "p99 <= 200 us")
            server = CliServer(cmd)
            echo = subprocess.Popen([sys.executable, "-c", ECHO_SERVER], stdout=subprocess.PIPE, text=True)
            echo_port = int(echo.stdout.readline())  # type: ignore[union-attr]
            try:
                ours, base = [], []
                for _ in range(args.runs):
                    base.append(p50_p99(tcp_round_trips(("127.0.0.1", echo_port), lines)))
                    ours.append(p50_p99(tcp_round_trips(server.address, lines)))
                row(f"TCP round trip p50 / p99 {case}", median_runs(ours), f"echo server {median_runs(base)}",
                    "p99 <= 200 us")
                one = tcp_throughput(server.address, b"".join(bulk[:20_000]), 20_000, 1)
                four = tcp_throughput(server.address, b"".join(bulk[:20_000]), 20_000, 4)
                row(f"TCP 4 clients at once, total {case}", f"{four:,.0f} frames/s", f"1 client {one:,.0f} frames/s")
                if case == cases[0]:
                    before, after = big_line_memory(server, lines[0])
                    row("server peak RSS while a client sends 50 MB", f"{after:.0f} MB",
                        f"before the line {before:.0f} MB", "bounded")
            finally:
                server.close()
                echo.kill()
                echo.wait()
            shell = " ".join(cmd)
            steady, totals, cat_steady = [], [], []
            for _ in range(args.runs):
                cat_steady.append(pipe_throughput("cat", tmp / "bulk.txt", BULK_FRAMES)[0])
                rate, total = pipe_throughput(f"{shell} > /dev/stdout", tmp / "bulk.txt", BULK_FRAMES)
                steady.append(rate)
                totals.append(total)
            row(f"bulk pipe throughput {case} (flush per frame)", f"{np.median(steady):,.0f} frames/s",
                f"cat {np.median(cat_steady):,.0f} frames/s", ">= 50,000 frames/s")
            row(f"  same, whole run with start-up and fit {case}", f"{BULK_FRAMES / np.median(totals):,.0f} frames/s",
                f"{np.median(totals):.2f} s for {BULK_FRAMES:,} frames")


if __name__ == "__main__":
    main()
