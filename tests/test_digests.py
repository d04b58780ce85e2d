"""Pinned digests of today's outputs on the shared data.

Refactoring the numeric core (rotations, forward kinematics, the affine step, the file codec)
must not change a single bit of what a user gets; these digests were taken before it. A change
of behaviour that is meant (a new default, a fix) updates a digest in the same commit and says
why in the commit message.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import bandai

import motionstyle as ms
from motionstyle.pipeline import transfer_file

CASES: dict[str, tuple[str, dict[str, Any], str]] = {
    # style, settings, digest of the output channels (float64, column-major bytes)
    "proud-default": ("proud", {}, "bc04da928ae409e2"),
    "sad-default": ("sad", {}, "1b53819e73b5e766"),
    "angry-paper-euler": ("angry", {"space": "euler", "method": "paper", "timing": "keep"}, "2f3b04eee46ea31a"),
    "old-ik-bound": ("old", {"feet": "ik", "jitter": "bound"}, "d824d6df2d57a295"),
    "happy-upper-body": ("happy", {"joints": "upper-body"}, "fff5bf074bf9295d"),
}


def digest(values: np.ndarray) -> str:
    return hashlib.sha256(np.asfortranarray(values, dtype=np.float64).tobytes(order="F")).hexdigest()[:16]


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")
@pytest.mark.parametrize("case", sorted(CASES))
def test_in_memory_output_is_pinned(case: str, neutral_walk: ms.Motion) -> None:
    style, settings, pinned = CASES[case]
    reference = ms.read_bvh(bandai(f"walk_{style}_001"))
    out = ms.StyleTransfer(**settings).fit(neutral_walk, reference).transform(neutral_walk)
    assert digest(out.channels) == pinned


@pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")
def test_model_file_and_stream_outputs_are_pinned(tmp_path: Path, neutral_walk: ms.Motion) -> None:
    reference = ms.read_bvh(bandai("walk_proud_001"))
    from_model = ms.StyleTransfer().fit(neutral_walk, ms.fit_style_model([reference])).transform(neutral_walk)
    assert digest(from_model.channels) == CASES["proud-default"][2]
    out = tmp_path / "out.bvh"
    transfer_file(bandai("walk_normal_001"), [(ms.StyleTransfer(), reference)], out)  # in the input's decimals
    assert hashlib.sha256(out.read_bytes()).hexdigest()[:16] == "73647e86a5c475d5"
    transfer_file(bandai("walk_normal_001"), [(ms.StyleTransfer(), reference)], out, precision="shortest",
                  overwrite=True)  # every value written as the shortest decimal that reads back exactly
    assert hashlib.sha256(out.read_bytes()).hexdigest()[:16] == "12a5d1179e3cb906"
    transfer = ms.StyleTransfer(space="euler", timing="keep", feet="off", jitter="off").fit(neutral_walk, reference)
    stream = ms.StyleStream(transfer)
    rows = np.stack([stream.process(frame).copy() for frame in neutral_walk.channels])
    assert digest(rows) == "02cb6092609cbe90"
