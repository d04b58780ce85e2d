"""Ctrl-C and SIGTERM during `motionstyle batch`: queued files are cancelled at once, running ones
stop with their temporary files removed, the exit status is 130 or 143, and a rerun finishes."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms

pytestmark = [pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and process groups"), pytest.mark.slow]
FILES = 8
FRAMES = 20_000  # a fraction of a second per file


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    """Takes (copies of one) in two folders, and a reference."""
    root = tmp_path_factory.mktemp("takes")
    skel = chain_skeleton(12)
    (root / "in" / "day1").mkdir(parents=True)
    ms.write_bvh(random_motion(skel, FRAMES, seed=1), root / "in" / "take0.bvh")
    for k in range(1, FILES):
        shutil.copy(root / "in" / "take0.bvh", root / "in" / ("day1" if k % 2 else ".") / f"take{k}.bvh")
    ms.write_bvh(random_motion(skel, 500, seed=99), root / "ref.bvh")
    return root


def _command(takes, out, workers):
    return [sys.executable, "-m", "motionstyle", "batch", str(takes / "in"), "--style", str(takes / "ref.bvh"),
            "-o", str(out), "--workers", str(workers)]


def _temporaries(out):
    return list(out.rglob(".*.tmp")) if out.exists() else []


def _outputs(out):
    return sorted(p for p in out.rglob("*.bvh") if not p.name.startswith("."))


def _interrupt(takes, out, workers, signum, group):
    """Start a batch, send ``signum`` once a file is being written; (status, stderr)."""
    proc = subprocess.Popen(_command(takes, out, workers), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not _temporaries(out):
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            assert time.monotonic() < deadline, "no file was ever being written"
            time.sleep(0.005)
        if group:  # as a terminal sends Ctrl-C: to every process of the group, the workers too
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)  # a hang guard: stopping takes well under a second
        return proc.returncode, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("workers, signum, group", [
    pytest.param(2, signal.SIGINT, False, id="pool-SIGINT-to-the-batch"),
    pytest.param(2, signal.SIGINT, True, id="pool-SIGINT-to-the-group"),
    pytest.param(2, signal.SIGTERM, False, id="pool-SIGTERM-to-the-batch"),
    pytest.param(2, signal.SIGTERM, True, id="pool-SIGTERM-to-the-group"),
    pytest.param(1, signal.SIGINT, False, id="in-process-SIGINT"),
    pytest.param(1, signal.SIGTERM, False, id="in-process-SIGTERM"),
])
def test_signal_stops_the_batch_without_temporaries_and_a_rerun_finishes(tmp_path, takes, workers, signum, group):
    out = tmp_path / "out"
    status, err = _interrupt(takes, out, workers, signum, group)
    assert status == (130 if signum == signal.SIGINT else 143), err
    assert "Traceback" not in err, err
    assert ("interrupted" if signum == signal.SIGINT else "terminated") in err
    assert "run the same command again" in err
    assert _temporaries(out) == []
    finished = _outputs(out)
    assert len(finished) < FILES  # the queued files were not run
    for path in finished:  # what is there is complete
        assert ms.read_bvh(path).n_frames == FRAMES
    if signum == signal.SIGINT and (group or workers == 1):  # the rerun skips them and does the rest
        rerun = subprocess.run(_command(takes, out, workers), capture_output=True, text=True)
        assert rerun.returncode == 0, rerun.stderr
        assert f"{FILES - len(finished)} restyled, {len(finished)} skipped" in rerun.stderr
        assert len(_outputs(out)) == FILES and _temporaries(out) == []
        assert (out / "day1" / "take1.bvh").read_bytes() == (out / "take0.bvh").read_bytes()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the workers in /proc")
def test_a_signal_to_one_worker_stops_the_whole_batch(tmp_path, takes):
    """`kill WORKER_PID`: that file stops cleanly and the batch ends as if it had been sent SIGTERM."""
    out = tmp_path / "out"
    proc = subprocess.Popen(_command(takes, out, 2), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not _temporaries(out):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.005)
        with open(f"/proc/{proc.pid}/task/{proc.pid}/children") as handle:
            children = [int(pid) for pid in handle.read().split()]
        workers = []
        for pid in children:
            with open(f"/proc/{pid}/cmdline", "rb") as handle:
                if b"spawn_main" in handle.read():
                    workers.append(pid)
        os.kill(workers[0], signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143 and "Traceback" not in err, err
    assert _temporaries(out) == []



_CALLBACK = """
import ctypes, os, signal, sys, threading, time
from motionstyle import batch, signals

def busy(seconds):
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        pass

callback = ctypes.CFUNCTYPE(ctypes.c_int)(lambda: busy(0.5) or 0)  # C code calling Python, as Numba's cache does

def restyle():
    threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
    callback()  # the signal's exception is raised in here, where it cannot propagate
    busy(2.0)
    print("never stopped")
"""


_WORKER = "signals.install(batch._on_signal, [signal.SIGINT])\nbatch._Worker.busy = True\n"


@pytest.mark.parametrize("where, setup, stopped", [
    ("in-process", "with signals.never_lost():\n    restyle()", "KeyboardInterrupt"),
    ("worker", "sys.unraisablehook = batch._unraisable_in_worker(sys.unraisablehook)\n" + _WORKER + "restyle()",
     "_Stopped"),
])
def test_a_signal_raised_inside_a_c_callback_is_delivered_again(where, setup, stopped):
    """An exception raised inside a C callback is only reported ("Exception ignored") and lost:
    the batch would carry on as if Ctrl-C had never been pressed."""
    proc = subprocess.run([sys.executable, "-c", _CALLBACK + setup], capture_output=True, text=True, timeout=60)
    assert "never stopped" not in proc.stdout
    assert proc.returncode != 0 and stopped in proc.stderr.splitlines()[-1], proc.stderr
    assert "Exception ignored" not in proc.stderr


_UNINTERRUPTED = """
import os, signal, time
from motionstyle import batch, signals

def busy(seconds):
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        pass

def restyle():
    with signals.uninterrupted():  # as io.files creates, commits and removes its temporaries
        os.kill(os.getpid(), signal.SIGINT)
        busy(0.3)
        print("uninterrupted done", flush=True)
    print("never reached")
    busy(2.0)
    print("never stopped")
"""


@pytest.mark.parametrize("where, setup, stopped", [
    ("in-process", "with signals.never_lost():\n    restyle()", "KeyboardInterrupt"),
    ("worker", _WORKER + "restyle()", "_Stopped"),
])
def test_a_signal_waits_while_uninterrupted_code_runs(where, setup, stopped):
    """An exception raised between creating a temporary and the code that removes it on the way
    out would strand it: a signal arriving in io.files' uninterrupted code takes effect as it ends."""
    proc = subprocess.run([sys.executable, "-c", _UNINTERRUPTED + setup], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.splitlines() == ["uninterrupted done"], proc.stdout + proc.stderr
    assert proc.returncode != 0 and stopped in proc.stderr.splitlines()[-1], proc.stderr
