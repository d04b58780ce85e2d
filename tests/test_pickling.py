"""Fitted objects pickle, deepcopy and go through joblib and a spawn pool, giving the same bits.

A process pool with spawn (the default on macOS and Windows), a PyTorch DataLoader's workers and
``batch`` with a style model all send fitted objects to other processes by pickle.
"""

from __future__ import annotations

import copy
import multiprocessing
import pickle

import numpy as np
import pytest
from conftest import bandai

import motionstyle as ms
from motionstyle.cli import main


@pytest.fixture(scope="module")
def clips() -> tuple[ms.Motion, ms.Motion, ms.Motion]:
    return (ms.read_bvh(bandai("walk_normal_001")), ms.read_bvh(bandai("walk_proud_001")),
            ms.read_bvh(bandai("walk_old_001")))


def _fitted(kind: str, clips: tuple[ms.Motion, ms.Motion, ms.Motion]) -> object:
    walk, proud, old = clips
    if kind == "transfer":
        return ms.StyleTransfer(timing="keep").fit(walk, proud)
    if kind == "tilt":
        return ms.StyleTransfer(root="tilt", strength=0.5, timing="keep").fit(walk, proud)
    if kind == "parts":
        return ms.PartsTransfer([ms.StyleTransfer("upper-body", timing="keep"),
                                 ms.StyleTransfer("lower-body", timing="keep")]).fit(walk, [proud, old])
    if kind == "model":
        return ms.StyleTransfer(timing="keep").fit(walk, ms.fit_style_model([proud]))
    raise AssertionError(kind)


def _transform(fitted: object, walk: ms.Motion) -> np.ndarray:
    return np.asarray(fitted.transform(walk).channels)  # type: ignore[attr-defined]


@pytest.mark.parametrize("kind", ["transfer", "tilt", "parts", "model"])
def test_a_fitted_transfer_pickles_and_deepcopies_to_the_same_bits(kind, clips):
    fitted = _fitted(kind, clips)
    expected = _transform(fitted, clips[0])
    for twin in (pickle.loads(pickle.dumps(fitted)), copy.deepcopy(fitted)):
        assert np.array_equal(_transform(twin, clips[0]).view(np.int64), expected.view(np.int64))


def test_a_style_model_and_a_stream_pickle(clips):
    walk, proud, _ = clips
    model = ms.fit_style_model([proud])
    again = pickle.loads(pickle.dumps(model))
    stream = ms.StyleStream(ms.StyleTransfer(timing="keep").fit(walk, model))
    expected = [stream.process(row).copy() for row in walk.channels[:3]]
    twin = pickle.loads(pickle.dumps(ms.StyleStream(ms.StyleTransfer(timing="keep").fit(walk, again))))
    got = [twin.process(row).copy() for row in walk.channels[:3]]
    assert all(np.array_equal(a, b) for a, b in zip(expected, got))


def test_joblib_round_trip(clips, tmp_path):
    joblib = pytest.importorskip("joblib")
    fitted = _fitted("transfer", clips)
    joblib.dump(fitted, tmp_path / "fitted.joblib")
    assert np.array_equal(_transform(joblib.load(tmp_path / "fitted.joblib"), clips[0]),
                          _transform(fitted, clips[0]))


def _styled_rows(fitted: object, path: str) -> np.ndarray:
    return _transform(fitted, ms.read_bvh(path))


def test_a_spawn_pool_gives_the_same_bits(clips):
    fitted = _fitted("parts", clips)
    path = str(bandai("walk_normal_001"))
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        got = pool.apply(_styled_rows, (fitted, path))
    assert np.array_equal(got, _transform(fitted, clips[0]))


def test_batch_with_a_style_model_restyles_every_file(tmp_path):
    takes = tmp_path / "takes"
    takes.mkdir()
    for name in ("walk_normal_001", "walk_normal_002"):
        (takes / f"{name}.bvh").write_bytes(bandai(name).read_bytes())
    assert main(["fit", str(bandai("walk_old_001")), "-o", str(tmp_path / "old.style")]) == 0
    assert main(["batch", "--timing", "keep",
                 str(takes), "--style", str(tmp_path / "old.style"), "-o", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["walk_normal_001.bvh", "walk_normal_002.bvh"]
