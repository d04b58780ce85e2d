"""`motionstyle batch` refuses outputs it cannot write, and a Dask cluster it cannot use, with
one line and exit status 2, before any file is restyled."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest
from make_fixtures import chain_skeleton, random_motion

import motionstyle as ms
from motionstyle.batch import run_batch
from motionstyle.cli import main


@pytest.fixture
def takes(tmp_path):
    skel = chain_skeleton(5)
    (tmp_path / "in" / "day1").mkdir(parents=True)
    ms.write_bvh(random_motion(skel, 60, seed=1), tmp_path / "in" / "walk.bvh")
    ms.write_bvh(random_motion(skel, 60, seed=2), tmp_path / "in" / "day1" / "run.bvh")
    ms.write_bvh(random_motion(skel, 60, seed=3), tmp_path / "ref.bvh")
    return tmp_path


def _batch(takes, output, *extra):
    return main(["batch", str(takes / "in"), "--style", str(takes / "ref.bvh"), "-o", str(output),
                 "--workers", "1", *extra])


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("motionstyle: error: ") and err.count("\n") == 1, err
    return err


def _tree(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("spelling", ["in", "in/", "in/day1/..", "link"])
def test_output_folder_equal_to_the_input_folder_is_refused(takes, capsys, spelling):
    os.symlink(takes / "in", takes / "link")
    before = _tree(takes / "in")
    assert _batch(takes, str(takes) + "/" + spelling) == 2
    assert "is the input folder" in _one_error_line(capsys)
    assert _tree(takes / "in") == before


@pytest.mark.parametrize("output, reason", [
    ("in/styled", "the output folder is inside the input folder"),
    ("in/day1/styled", "the output folder is inside the input folder"),
    (".", "the output folder holds the input folder"),
    ("in/..", "the output folder holds the input folder"),
])
def test_an_output_folder_inside_or_around_the_input_folder_is_refused(takes, capsys, output, reason):
    (takes / "in" / "in").mkdir()  # in/in/walk.bvh mirrors onto the input in/walk.bvh from '.'
    ms.write_bvh(random_motion(chain_skeleton(5), 60, seed=4), takes / "in" / "in" / "walk.bvh")
    before = {p: p.read_bytes() for p in takes.rglob("*.bvh")}
    assert _batch(takes, f"{takes}/{output}") == 2
    assert reason in _one_error_line(capsys)
    assert {p: p.read_bytes() for p in takes.rglob("*.bvh")} == before


def test_output_folder_that_is_a_file_is_refused(takes, capsys):
    (takes / "styled").write_text("not a folder")
    assert _batch(takes, takes / "styled") == 2
    assert "styled: is a file, not a folder" in _one_error_line(capsys)
    assert _batch(takes, takes / "styled" / "deeper") == 2
    assert "styled: is a file, so the output folder" in _one_error_line(capsys)


def test_a_file_where_a_mirrored_folder_must_be_created_is_refused_before_any_file(takes, capsys):
    (takes / "out").mkdir()
    (takes / "out" / "day1").write_text("in the way")
    assert _batch(takes, takes / "out") == 2
    assert "day1: is a file" in _one_error_line(capsys)
    assert _tree(takes / "out") == ["day1"]  # walk.bvh was not written either: nothing was started
    with pytest.raises(ms.OutputError, match="day1: is a file"):
        run_batch(takes / "in", [(ms.StyleTransfer(timing="keep"), ms.read_bvh(takes / "ref.bvh"))], takes / "out")


def test_dask_not_installed_says_how_to_install_it(takes, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    assert _batch(takes, takes / "out", "--dask", "tcp://127.0.0.1:8786") == 2
    assert "pip install 'motionstyle[dask]'" in _one_error_line(capsys)
    assert not (takes / "out").exists()


def test_no_dask_scheduler_at_the_address_fails_with_one_line(takes):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = subprocess.run([sys.executable, "-m", "motionstyle", "batch", str(takes / "in"), "--style",
                           str(takes / "ref.bvh"), "-o", str(takes / "out"), "--dask", f"tcp://127.0.0.1:{port}"],
                          capture_output=True, text=True, timeout=60)  # a hang guard: it fails in seconds
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("motionstyle: error: cannot reach the Dask scheduler at tcp://127.0.0.1:")
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert not (takes / "out").exists()


def test_every_failure_line_names_its_file(tmp_path):
    (tmp_path / "in").mkdir()
    for k in range(2):
        ms.write_bvh(random_motion(chain_skeleton(4), seed=k), tmp_path / "in" / f"take{k}.bvh")
    ms.write_bvh(random_motion(chain_skeleton(1), seed=9), tmp_path / "lone.bvh")  # nothing to match
    done = subprocess.run([sys.executable, "-m", "motionstyle", "batch", str(tmp_path / "in"), "--style",
                           str(tmp_path / "lone.bvh"), "-o", str(tmp_path / "out")], capture_output=True, text=True)
    failed = [line for line in done.stderr.splitlines() if line.startswith("motionstyle: failed:")]
    assert done.returncode == 2 and len(failed) == 2
    assert all(("take0.bvh" in line) != ("take1.bvh" in line) for line in failed)
