"""File pipelines: chunked transfer_file and resumable batches (process pool and Dask)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import bandai
from rerig import aalto_style

import motionstyle as ms
from motionstyle.batch import run_batch
from motionstyle.cli import main
from motionstyle.pipeline import transfer_file

pytestmark = pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")


def test_transfer_file_equals_in_memory_transform_byte_for_byte(tmp_path, neutral_walk):
    reference = ms.read_bvh(bandai("walk_proud_001"))
    calls = []
    transfer_file(bandai("walk_normal_001"), [(ms.StyleTransfer(joints="upper-body", timing="keep"), reference)],
                  tmp_path / "file.bvh", progress=lambda d, t: calls.append((d, t)), precision="shortest")
    memory = ms.StyleTransfer(joints="upper-body", timing="keep").fit(neutral_walk, reference).transform(neutral_walk)
    ms.write_bvh(memory, tmp_path / "memory.bvh")
    # the same values, bit for bit (the file spells the values left alone as the input does)
    assert np.array_equal(ms.read_bvh(tmp_path / "file.bvh").channels.view(np.int64), memory.channels.view(np.int64))
    done, total = calls[-1]  # passes over the 195 frames: anchors, statistics (body and pelvis tilt), content, mapping
    assert done == total and total % 195 == 0 and total >= 4 * 195


# Euler statistics of the near-hinge knees are nearly singular: the map (with the jitter bound)
# carries their chunk-by-chunk rounding (1e-16) to a few 1e-6 degrees
@pytest.mark.parametrize("space, tolerance", [("euler", 1e-5), ("rotvec", 1e-6)])
def test_small_chunks_give_the_same_result(tmp_path, neutral_walk, space, tolerance):
    reference = ms.read_bvh(bandai("walk_sad_001"))
    (fitted,) = transfer_file(bandai("walk_normal_001"), [(ms.StyleTransfer(space=space, timing="keep"), reference)],
                              tmp_path / "c.bvh", chunk_frames=7, precision="shortest").parts_
    whole = ms.StyleTransfer(space=space, timing="keep").fit(neutral_walk, reference)
    np.testing.assert_allclose(fitted.source_stats_.cov, whole.source_stats_.cov, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(fitted.source_space_.branch_, whole.source_space_.branch_)
    np.testing.assert_allclose(ms.read_bvh(tmp_path / "c.bvh").channels, whole.transform(neutral_walk).channels,
                               rtol=tolerance, atol=tolerance)


def test_chunked_reader_reports_the_global_bad_line(tmp_path):
    lines = bandai("walk_normal_001").read_text().splitlines(keepends=True)
    lines[300] = lines[300].replace(" ", " x", 1)
    bad = tmp_path / "bad.bvh"
    bad.write_text("".join(lines))
    with pytest.raises(ms.BvhError, match=r"bad.bvh:301:\d+: frame 167: 'x"):
        list(ms.io.iter_bvh_frames(bad, chunk_frames=16))


def make_takes(folder):
    (folder / "day1").mkdir(parents=True)
    (folder / "day2").mkdir()
    for style, sub in (("normal", "day1"), ("happy", "day1"), ("old", "day2")):
        shutil.copy(bandai(f"walk_{style}_001"), folder / sub / f"{style}.bvh")


def test_batch_mirrors_layout_resumes_and_reports_failures(tmp_path):
    make_takes(tmp_path / "in")
    (tmp_path / "in" / "day2" / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    reference = ms.read_bvh(bandai("walk_proud_001"))
    report = run_batch(tmp_path / "in", [(ms.StyleTransfer(timing="keep"), reference)], tmp_path / "out")
    assert sorted(r.output.relative_to(tmp_path / "out").as_posix() for r in report.done) == [
        "day1/happy.bvh", "day1/normal.bvh", "day2/old.bvh"]
    assert [r.source.name for r in report.failed] == ["broken.bvh"]
    assert "broken.bvh:4" in report.failed[0].error and report.return_code == 2
    assert not (tmp_path / "out" / "day2" / "broken.bvh").exists()
    (tmp_path / "out" / "day1" / "happy.bvh").unlink()
    again = run_batch(tmp_path / "in", [(ms.StyleTransfer(timing="keep"), reference)], tmp_path / "out")
    assert [r.source.name for r in again.done] == ["happy.bvh"]
    assert sorted(p.name for p in again.skipped) == ["normal.bvh", "old.bvh"]


def test_batch_two_workers_and_dask_are_byte_identical_to_one(tmp_path):
    distributed = pytest.importorskip("distributed", reason="Dask distributed is not installed")
    make_takes(tmp_path / "in")
    reference = ms.read_bvh(bandai("walk_childish_001"))
    parts = [(ms.StyleTransfer(joints="upper-body,left-leg", timing="keep"), reference)]
    run_batch(tmp_path / "in", parts, tmp_path / "one", workers=1)
    run_batch(tmp_path / "in", parts, tmp_path / "two", workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        report = run_batch(tmp_path / "in", parts, tmp_path / "dask", dask_address=cluster.scheduler_address)
    assert len(report.done) == 3 and not report.failed
    for rel in ("day1/normal.bvh", "day1/happy.bvh", "day2/old.bvh"):
        one = (tmp_path / "one" / rel).read_bytes()
        assert one == (tmp_path / "two" / rel).read_bytes() == (tmp_path / "dask" / rel).read_bytes()


def test_cli_batch_exit_status(tmp_path, capsys):
    make_takes(tmp_path / "in")
    ref = str(bandai("walk_proud_001"))
    assert main(["batch", str(tmp_path / "in"), "--style", ref, "-o", str(tmp_path / "out"), "--workers", "1"]) == 0
    assert "3 restyled, 0 skipped" in capsys.readouterr().err
    (tmp_path / "in" / "junk.bvh").write_bytes(b"\x00\x01 binary")
    assert main(["batch", str(tmp_path / "in"), "--style", ref, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "0 restyled, 3 skipped (output exists), 1 failed" in err and "junk.bvh:1:1: not a BVH file" in err


def test_batch_output_folder_inside_the_input_folder_is_refused(tmp_path):
    make_takes(tmp_path / "in")
    parts = [(ms.StyleTransfer(timing="keep"), ms.read_bvh(bandai("walk_proud_001")))]
    with pytest.raises(ms.OutputError, match="the output folder is inside the input folder"):
        run_batch(tmp_path / "in", parts, tmp_path / "in" / "styled")
    assert not (tmp_path / "in" / "styled").exists()


@pytest.mark.parametrize("settings", [
    {}, {"root": "keep"}, {"feet": "off"}, {"feet": "ik"}, {"timing": "keep"}, {"timing": "phase"},
    {"space": "euler"}, {"root": "keep", "feet": "off", "timing": "keep"}, {"joints": "upper-body"},
    {"model": True}, {"parts": True}, {"rig": True}, {"rig": True, "model": True},
], ids=lambda s: ",".join(f"{k}={v}" for k, v in s.items()) or "defaults")
def test_the_progress_total_is_known_before_the_first_chunk_and_reached(tmp_path, settings):
    """The estimators count the passes their fit makes (a look at the first frames is none):
    the bar's total never moves and the last chunk reaches it, whatever adds or drops a pass
    (it moved back twice on a default transfer: 10 passes announced, 12 read)."""
    settings = dict(settings)
    reference: object = ms.read_bvh(bandai("walk_sad_001"))
    if settings.pop("rig", False):  # aligning reads the input once more, for its rest
        reference = aalto_style(reference)
    if settings.pop("model", False):
        reference = ms.fit_style_model([reference])
    if settings.pop("parts", False):
        parts = [(ms.StyleTransfer(joints="upper-body"), reference), (ms.StyleTransfer(joints="lower-body"), reference)]
    else:
        parts = [(ms.StyleTransfer(**settings), reference)]
    calls = []
    transfer_file(bandai("walk_normal_001"), parts, tmp_path / "out.bvh", progress=lambda d, t: calls.append((d, t)))
    totals = {total for _, total in calls}
    assert len(totals) == 1 and calls[-1][0] == calls[-1][1] and calls[-1][1] % 195 == 0, sorted(totals)


@pytest.mark.parametrize("parts", ["a path", "a clip alone", "no settings"])
def test_transfer_file_names_what_parts_must_be(tmp_path, parts):
    """A raw ``ValueError: not enough values to unpack`` was all a wrong ``parts`` got."""
    parts = {"a path": "proud_walk.bvh", "a clip alone": [ms.read_bvh(bandai("walk_proud_001"))],
             "no settings": [("x", "y")]}[parts]
    with pytest.raises(ms.SettingsError, match=r"parts must be a list of \(StyleTransfer, reference\) pairs"):
        transfer_file(bandai("walk_normal_001"), parts, tmp_path / "out.bvh")
    assert not (tmp_path / "out.bvh").exists()
