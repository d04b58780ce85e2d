"""Writing outputs, round two: device nodes and FIFOs are never replaced, modes and owners are
kept, signals and dead processes leave no temporaries, no-clobber is atomic, and full disks,
file-size limits, long names and symlink loops are one-line errors."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import sys
import time

import pytest
from conftest import bandai
from make_fixtures import batch_command, chain_skeleton, random_motion
from test_hostile_input import run_cli, user_error

import motionstyle as ms
from motionstyle.io import atomic_write, check_output_path


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp"))


def _transfer(*extra):
    return ("transfer", bandai("walk_normal_001"), "--style", bandai("walk_proud_001"), "--timing", "keep", *extra)


# ----------------------------------------------------------------------------- 10. special files
def test_10_a_fifo_or_socket_output_is_never_replaced(tmp_path):
    fifo = tmp_path / "fifo.bvh"  # named as outputs are: the suffix is not what refuses them
    os.mkfifo(fifo)
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(tmp_path / "sock.bvh"))
    try:
        for target, kind in ((fifo, "a FIFO"), (tmp_path / "sock.bvh", "a socket")):
            user_error(run_cli(*_transfer("-o", target, "--force")), "exists and is not a regular file", kind)
            with pytest.raises(ms.OutputError, match="not a regular file"):
                with atomic_write(target, overwrite=True) as handle:
                    handle.write(b"x")
        assert stat.S_ISFIFO(fifo.lstat().st_mode) and stat.S_ISSOCK((tmp_path / "sock.bvh").lstat().st_mode)
    finally:
        server.close()
    assert _temporaries(tmp_path) == []


def test_10_a_symlink_to_a_device_is_refused_and_the_device_untouched(tmp_path):
    link = tmp_path / "null.bvh"
    link.symlink_to("/dev/null")
    user_error(run_cli(*_transfer("-o", link, "--force")), "not a regular file (a character device)")
    with pytest.raises(ms.OutputError, match="a character device"):
        check_output_path("/dev/null", overwrite=True)
    assert link.is_symlink() and stat.S_ISCHR(os.stat("/dev/null").st_mode)


# ----------------------------------------------------------------------------- 11. mode and owner
@pytest.mark.parametrize("mode", [0o600, 0o640, 0o604])
def test_11_force_keeps_the_mode(tmp_path, mode):
    out = tmp_path / "out.bvh"
    out.write_text("old")
    out.chmod(mode)
    assert run_cli(*_transfer("-o", out, "--force")).returncode == 0
    assert stat.S_IMODE(out.stat().st_mode) == mode and ms.read_bvh(out).n_frames == 195


def test_11_a_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        with atomic_write(tmp_path / "new.txt") as handle:
            handle.write(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o640


@pytest.mark.skipif(os.geteuid() != 0, reason="giving a file to another owner needs root")
def test_11_force_keeps_the_owner_where_permitted(tmp_path):
    out = tmp_path / "out.bvh"
    out.write_text("old")
    os.chown(out, 4242, 4343)
    with atomic_write(out, overwrite=True) as handle:
        handle.write(b"new")
    assert (out.stat().st_uid, out.stat().st_gid, out.read_bytes()) == (4242, 4343, b"new")


# ----------------------------------------------------------------------------- 12. signals, dead writers
_SLOW_WRITER = """
import sys, time
from motionstyle.io import atomic_write
with atomic_write(sys.argv[1], overwrite=True) as handle:
    handle.write(b"x" * 1_000_000)
    handle.flush()
    print("writing", flush=True)
    time.sleep(60)
"""


def _default_signals() -> None:
    """A writer started with the signals' default actions, as from a shell (a session under
    ``nohup`` would hand it SIGHUP ignored, and the writer rightly keeps what is ignored)."""
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(signum, signal.SIG_DFL)


def _start_writer(target):
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, str(target)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals)
    assert proc.stdout.readline() == "writing\n", proc.stderr.read()
    assert len(_temporaries(target.parent)) == 1
    return proc


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_12_a_signal_while_writing_removes_the_temporary(tmp_path, signum):
    target = tmp_path / "out.bvh"
    target.write_bytes(b"previous")
    proc = _start_writer(target)
    proc.send_signal(signum)
    proc.communicate(timeout=20)
    assert _temporaries(tmp_path) == [] and target.read_bytes() == b"previous"
    if signum != signal.SIGINT:  # the usual effect of the signal (SIGINT: KeyboardInterrupt)
        assert proc.returncode == -signum


@pytest.mark.slow
def test_12_a_signal_during_a_cli_transfer_removes_the_temporary(tmp_path):
    skel = chain_skeleton(20)
    big = tmp_path / "big.bvh"
    ms.write_bvh(random_motion(skel, 60_000, seed=1), big)
    ref = tmp_path / "ref.bvh"
    ms.write_bvh(random_motion(skel, 500, seed=2), ref)
    out = tmp_path / "out.bvh"
    proc = subprocess.Popen([sys.executable, "-m", "motionstyle", "transfer", str(big), "--style", str(ref),
                             "-o", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline and not _temporaries(tmp_path):
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    proc.wait(20)
    assert proc.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM), "the transfer ended before it was stopped"
    assert _temporaries(tmp_path) == [] and not out.exists()


def test_12_temporaries_of_dead_writers_are_removed_by_the_next_write(tmp_path):
    target = tmp_path / "out.bvh"
    dead = _start_writer(target)
    dead.kill()
    dead.communicate(timeout=20)
    stale = _temporaries(tmp_path)
    assert len(stale) == 1 and str(dead.pid) in stale[0]
    alive = _start_writer(tmp_path / "other.bvh")  # a live writer's temporary is left alone
    try:
        live = sorted(set(_temporaries(tmp_path)) - set(stale))
        ms.write_bvh(random_motion(chain_skeleton(3), 10), tmp_path / "new.bvh")
        assert _temporaries(tmp_path) == live
    finally:
        alive.kill()
        alive.communicate(timeout=20)


def test_12_a_batch_killed_mid_write_leaves_no_temporaries_after_a_rerun(tmp_path):
    cmd = batch_command(tmp_path, n_takes=3, n_frames=10_000)
    out = tmp_path / "out"
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline and not (out.exists() and _temporaries(out)):
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    assert _temporaries(out), "the batch ended before it could be killed"
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    assert _temporaries(out) == [] and len(list(out.glob("*.bvh"))) == 3


def test_12_temporary_names_carry_the_writer(tmp_path):
    with atomic_write(tmp_path / "out.bvh") as handle:
        name = os.path.basename(handle.name)
        assert name.startswith(".out.bvh.") and f".{os.getpid()}-" in name and name.endswith(".tmp")
        assert stat.S_IMODE(os.stat(handle.name).st_mode) == 0o600


# ----------------------------------------------------------------------------- 13. atomic no-clobber
def test_13_of_two_writers_of_a_new_file_only_one_succeeds(tmp_path):
    target = tmp_path / "out.bvh"
    with pytest.raises(ms.OutputError, match="already exists"):
        with atomic_write(target) as first:  # passes the existence check ...
            first.write(b"first")
            with atomic_write(target) as second:  # ... and so does a second writer, who finishes first
                second.write(b"second")
    assert target.read_bytes() == b"second"
    assert _temporaries(tmp_path) == []


def test_13_overwrite_still_replaces(tmp_path):
    target = tmp_path / "out.bvh"
    with atomic_write(target) as handle:
        handle.write(b"one")
    with atomic_write(target, overwrite=True) as handle:
        handle.write(b"two")
    assert target.read_bytes() == b"two" and target.stat().st_nlink == 1


# ----------------------------------------------------------------------------- 15. OS conditions
def test_15_file_size_limit_is_a_one_line_error(tmp_path):
    out = tmp_path / "out.bvh"
    proc = run_cli(*_transfer("-o", out), limits={"RLIMIT_FSIZE": 50_000})
    user_error(proc, "out.bvh: cannot write: File too large")
    assert not out.exists() and _temporaries(tmp_path) == []
    out.write_text("keep")
    user_error(run_cli(*_transfer("-o", out, "--force"), limits={"RLIMIT_FSIZE": 50_000}), "File too large")
    assert out.read_text() == "keep" and _temporaries(tmp_path) == []


def test_15_a_full_disk_is_a_one_line_error(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        (mount / "out.bvh").write_text("keep")
        user_error(run_cli(*_transfer("-o", mount / "out.bvh", "--force")),
                   "out.bvh: cannot write: No space left on device")
        assert (mount / "out.bvh").read_text() == "keep" and _temporaries(mount) == []
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_15_long_names(tmp_path):
    fits = tmp_path / ("a" * 250 + ".bvh")  # 254 bytes: fits, although the temporary's name would not
    assert run_cli(*_transfer("-o", fits)).returncode == 0
    assert ms.read_bvh(fits).n_frames == 195 and _temporaries(tmp_path) == []
    accented = tmp_path / ("\u00e9" * 125 + ".bvh")  # 254 bytes in UTF-8
    with atomic_write(accented) as handle:
        handle.write(b"x")
    assert accented.read_bytes() == b"x"
    too_long = tmp_path / ("a" * 300 + ".bvh")
    user_error(run_cli(*_transfer("-o", too_long)), "cannot write: File name too long")
    user_error(run_cli("info", too_long), "cannot read: File name too long")
    with pytest.raises(ms.OutputError, match="File name too long"):
        with atomic_write(too_long) as handle:
            handle.write(b"x")


def test_15_symlink_loops(tmp_path):
    loop = tmp_path / "loop.bvh"
    loop.symlink_to(loop.name)
    user_error(run_cli(*_transfer("-o", loop)), "loop.bvh: cannot write: Too many levels of symbolic links")
    user_error(run_cli("transfer", loop, "--style", bandai("walk_proud_001"), "-o", tmp_path / "o.bvh"),
               "loop.bvh: cannot read: Too many levels of symbolic links")
    user_error(run_cli("transfer", bandai("walk_normal_001"), "--style", loop, "-o", tmp_path / "o.bvh"),
               "loop.bvh: cannot read: Too many levels of symbolic links")
    user_error(run_cli("info", loop), "cannot read: Too many levels of symbolic links")
    assert not (tmp_path / "o.bvh").exists()


def test_15_an_output_below_a_file_is_a_one_line_error(tmp_path):
    (tmp_path / "file").write_text("a file, not a folder")
    user_error(run_cli(*_transfer("-o", tmp_path / "file" / "out.bvh")), "out.bvh: cannot write:")
    with pytest.raises(ms.OutputError, match="not a folder"):
        with atomic_write(tmp_path / "file" / "out.bvh") as handle:
            handle.write(b"x")
