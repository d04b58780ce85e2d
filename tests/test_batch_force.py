"""`batch --force` restyles files whose output exists, replacing it; without it they are skipped.
`batch --positions root` writes portable files."""

from __future__ import annotations

import pytest
from make_fixtures import cmu_skeleton, random_motion
from test_formats_portable import pelvis_under_a_moving_root

import motionstyle as ms
from motionstyle.batch import run_batch
from motionstyle.cli import main
from motionstyle.pipeline import transfer_file


@pytest.fixture
def takes(tmp_path):
    (tmp_path / "in" / "day1").mkdir(parents=True)
    for k, name in enumerate(("walk.bvh", "day1/run.bvh", "day1/jog.bvh")):
        ms.write_bvh(random_motion(cmu_skeleton(), 50, seed=k), tmp_path / "in" / name)
    ms.write_bvh(random_motion(cmu_skeleton(), 80, seed=9, scale=30), tmp_path / "ref.bvh")
    return tmp_path


def _batch(takes, *extra) -> int:
    return main(["batch", "--timing", "keep",
                 str(takes / "in"), "--style", str(takes / "ref.bvh"), "-o", str(takes / "out"),
                 "--workers", "1", "--feet", "off", *extra])


def _expected(takes, name: str) -> bytes:
    out = takes / "expected" / name
    out.parent.mkdir(parents=True, exist_ok=True)
    transfer_file(takes / "in" / name, [(ms.StyleTransfer(feet="off", timing="keep"),
                                         ms.read_bvh(takes / "ref.bvh"))], out)
    return out.read_bytes()


def test_existing_outputs_are_skipped_unless_forced(takes, capsys):
    assert _batch(takes) == 0
    (takes / "out" / "walk.bvh").write_text("an old output")
    (takes / "out" / "day1" / "run.bvh").unlink()
    capsys.readouterr()
    assert _batch(takes) == 0
    assert "1 restyled, 2 skipped (output exists), 0 failed" in capsys.readouterr().err
    assert (takes / "out" / "walk.bvh").read_text() == "an old output"
    assert _batch(takes, "--force") == 0
    assert "3 restyled (3 replaced), 0 skipped (output exists), 0 failed" in capsys.readouterr().err
    for name in ("walk.bvh", "day1/run.bvh", "day1/jog.bvh"):
        assert (takes / "out" / name).read_bytes() == _expected(takes, name)
    assert sorted(p.name for p in (takes / "out").rglob("*")) == ["day1", "jog.bvh", "run.bvh", "walk.bvh"]


def test_force_on_a_process_pool_replaces_every_output(takes):
    parts = [(ms.StyleTransfer(feet="off", timing="keep"), ms.read_bvh(takes / "ref.bvh"))]
    run_batch(takes / "in", parts, takes / "out", workers=1)
    for path in (takes / "out").rglob("*.bvh"):
        path.write_text("stale")
    report = run_batch(takes / "in", parts, takes / "out", workers=2, overwrite=True)
    assert (len(report.done), len(report.replaced), report.skipped, report.return_code) == (3, 3, [], 0)
    assert (takes / "out" / "day1" / "jog.bvh").read_bytes() == _expected(takes, "day1/jog.bvh")


def test_portable_outputs(tmp_path):
    (tmp_path / "in").mkdir()
    clip = pelvis_under_a_moving_root()
    ms.write_bvh(clip, tmp_path / "in" / "walk.bvh")
    assert main(["batch", "--timing", "keep", str(tmp_path / "in"), "--style", str(tmp_path / "in" / "walk.bvh"), "-o",
                 str(tmp_path / "out"), "--workers", "1", "--feet", "off", "--positions", "root"]) == 0
    channels = ms.read_bvh(tmp_path / "out" / "walk.bvh").skeleton.channels
    assert channels[0] == clip.skeleton.channels[0] and {len(c) for c in channels[1:]} == {3}
    with pytest.raises(ms.SettingsError, match="positions must be one of all, root, got 'every'"):
        run_batch(tmp_path / "in", [(ms.StyleTransfer(timing="keep"), clip)], tmp_path / "other", positions="every")
    assert not (tmp_path / "other").exists()
