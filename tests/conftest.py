"""Shared fixtures: the real test data in ../shared/data, found from this file's location."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import motionstyle as ms

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bandai-namco-1"
if os.environ.get("CI") and not DATA.exists():
    raise RuntimeError(f"CI needs the real test data in {DATA}")
STYLES = ("active", "angry", "childish", "chimpira", "feminine", "giant", "happy", "masculinity",
          "musical", "not-confident", "old", "proud", "sad", "tired")


def bandai(name: str) -> Path:
    """Path of ``dataset-1_{name}.bvh``; skips the test if the shared data is absent."""
    path = DATA / f"dataset-1_{name}.bvh"
    if not path.exists():
        pytest.skip(f"real test data not found: {path} (the shared test data: ../shared/data, see its README)")
    return path


@pytest.fixture(scope="session")
def neutral_walk() -> ms.Motion:
    """Bandai-Namco walk, normal style, take 1 (195 frames): the neutral input."""
    return ms.read_bvh(bandai("walk_normal_001"))


def all_bandai_files() -> list[Path]:
    return sorted(DATA.glob("*.bvh")) if DATA.exists() else []
