"""Previews are the `preview` extra: without it, the commands that draw say how to get it (exit 2,
before any work); the tests' extra includes it, so CI runs every preview test."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from motionstyle.cli import main

PREVIEW = {"PIL", "imageio_ffmpeg", "matplotlib"}
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_previews(monkeypatch):
    """As if the preview extra were not installed."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in PREVIEW else real(name, *a))


@pytest.mark.parametrize("argv, message", [
    (["demo", "-o", "{out}/demo", "--preview", "mp4"], "cannot write the demo's preview.mp4 and stats.png without "
     "Pillow, matplotlib and imageio-ffmpeg (not installed): pip install 'motionstyle[preview]' "
     "(or run the demo with --preview none)"),
    (["demo", "-o", "{out}/demo", "--preview", "gif"], "without Pillow and matplotlib (not installed)"),
    (["render", "{out}/walk.bvh", "-o", "{out}/walk.mp4"],
     "cannot write walk.mp4 without Pillow and imageio-ffmpeg (not installed): pip install 'motionstyle[preview]'"),
    (["render", "{out}/walk.bvh", "-o", "{out}/walk.gif"], "cannot write walk.gif without Pillow (not installed)"),
    (["plot", "{out}/a.bvh", "{out}/b.bvh", "{out}/c.bvh", "--joint", "Hips", "-o", "{out}/arm.png"],
     "cannot write arm.png without matplotlib (not installed): pip install 'motionstyle[preview]'"),
], ids=["demo", "demo-gif", "render-mp4", "render-gif", "plot"])
def test_pictures_without_the_preview_extra_say_how_to_get_it(no_previews, tmp_path, capsys, argv, message):
    assert main([a.format(out=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionstyle: error: cannot write ") and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []  # nothing was read or written


def test_the_demo_runs_without_previews(no_previews, tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path), "--preview", "none"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["neutral_walk.bvh", "neutral_walk_proud.bvh",
                                                          "proud_walk.bvh"]
    assert capsys.readouterr().err == ""


def test_the_demo_of_a_base_install_writes_its_clips_and_says_how_to_get_the_pictures(no_previews, tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["neutral_walk.bvh", "neutral_walk_proud.bvh",
                                                          "proud_walk.bvh"]
    assert capsys.readouterr().err == ("motionstyle: note: no preview.mp4 and stats.png, which need Pillow, "
                                       "matplotlib and imageio-ffmpeg (not installed): pip install "
                                       "'motionstyle[preview]'\n")


def test_the_preview_packages_are_an_extra_that_the_tests_install():
    tomllib = pytest.importorskip("tomllib", reason="Python 3.11 reads TOML")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = [re.match(r"[\w.-]+", r).group() for r in project["dependencies"]]
    extras = project["optional-dependencies"]
    assert {re.match(r"[\w.-]+", r).group() for r in extras["preview"]} == {"matplotlib", "pillow", "imageio-ffmpeg"}
    assert not set(names) & {"matplotlib", "pillow", "imageio-ffmpeg"}
    assert "motionstyle[preview]" in extras["test"] and "pybvh>=0.9.0" in extras["test"]
