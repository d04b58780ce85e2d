"""A style from another capture rig, measured by the style benchmark's classifier
(``benchmarks/style_recognition.py``: joint positions of the 14 shared walks styled from
``walk_normal_001``, a classifier trained on other takes), is recognised as on the input's own
rig: the references re-rigged as a CMU-style rig at 120 fps, clip and style model alike."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import pytest
from conftest import DATA
from rerig import cmu_style

import motionstyle as ms

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from style_recognition import Benchmark  # noqa: E402


def test_a_cmu_style_reference_is_recognised_as_the_inputs_own_rig():
    """Read at its own 120 fps, the CMU-style reference's jitter statistics were 16x smaller per
    frame than the input's, the style was taken for still: 50% recognised (p 0.33) against 64%
    (0.39) on the input's rig."""
    if not DATA.exists():
        pytest.skip(f"real test data not found: {DATA} (the shared test data: ../shared/data, see its README)")
    bench = Benchmark.load(DATA, "walk")
    own = bench.recognise({})
    clips = {style: cmu_style(motion, bench.source) for style, motion in bench.references.items()}
    bench.references = clips
    across = bench.recognise({})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        bench.references = {style: ms.fit_style_model([clip.resample(30)]) for style, clip in clips.items()}
    as_models = bench.recognise({})
    for found in (across, as_models):
        assert found.accuracy >= own.accuracy - 1 / 14, (found, own)  # a pair at most
        assert found.probability >= own.probability - 0.02, (found, own)
