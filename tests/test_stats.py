"""Joint statistics: unwrapping, mean/covariance, pooling chunks, Gaussian distances."""

from __future__ import annotations

import numpy as np
import pytest
from make_fixtures import wrap_deg

import motionstyle as ms
from motionstyle.rotations import unwrap_deg
from motionstyle.stats import gaussian_w2, sqrtm_psd


def test_real_data_wraps_and_unwrapping_removes_every_jump(neutral_walk):
    skel = neutral_walk.skeleton
    cols = skel.rotation_index[skel.index("UpperLeg_L")]
    raw = neutral_walk.channels[:, cols]
    assert np.abs(np.diff(raw, axis=0)).max() > 300  # the file wraps across ±180°
    unwrapped = unwrap_deg(raw)
    assert np.abs(np.diff(unwrapped, axis=0)).max() < 180
    np.testing.assert_allclose(wrap_deg(unwrapped - raw), 0, atol=1e-9)
    assert np.array_equal(unwrapped[0], raw[0])


def test_unwrap_start_moves_first_frame_by_whole_turns():
    x = np.array([[350.0], [355.0], [-5.0]])
    out = unwrap_deg(x, start_deg=np.array([0.0]))
    np.testing.assert_array_equal(out[:, 0], [-10.0, -5.0, -5.0])


def test_stats_match_numpy_with_ddof0():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 2, 3)) @ rng.normal(size=(3, 3)) + [10, -20, 30]
    stats = ms.Gaussians.from_samples(x, ("A", "B"))
    for j in range(2):
        np.testing.assert_allclose(stats.mean[j], x[:, j].mean(axis=0))
        np.testing.assert_allclose(stats.cov[j], np.cov(x[:, j].T, ddof=0), rtol=1e-12)
    values, vectors = stats.eigen()
    assert np.all(np.diff(values, axis=1) <= 0)
    np.testing.assert_allclose(vectors[0] @ np.diag(values[0]) @ vectors[0].T, stats.cov[0], atol=1e-12)


def test_combining_chunks_equals_whole_clip():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(1000, 3, 3)) * 20 + 100
    whole = ms.Gaussians.from_samples(x, ("A", "B", "C"))
    parts = [ms.Gaussians.from_samples(x[a:b], ("A", "B", "C")) for a, b in [(0, 1), (1, 400), (400, 1000)]]
    pooled = parts[0].combine(parts[1]).combine(parts[2])
    assert pooled.n_frames == 1000
    np.testing.assert_allclose(pooled.mean, whole.mean, rtol=1e-13)
    np.testing.assert_allclose(pooled.cov, whole.cov, rtol=1e-10)
    with pytest.raises(ms.StatisticsError):
        parts[0].combine(ms.Gaussians.from_samples(x[:5, :2], ("A", "B")))


def test_empty_and_non_finite_are_statistics_errors():
    with pytest.raises(ms.StatisticsError, match="no frames"):
        ms.Gaussians.from_samples(np.zeros((0, 1, 3)), ("A",))
    with pytest.raises(ms.StatisticsError, match="NaN"):
        ms.Gaussians.from_samples(np.full((2, 1, 3), np.nan), ("A",))


def test_w2_is_zero_for_equal_and_matches_closed_form_for_1d_like():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(4, 3, 3))
    cov = a @ a.transpose(0, 2, 1)
    mean = rng.normal(size=(4, 3))
    np.testing.assert_allclose(gaussian_w2(mean, cov, mean, cov), 0, atol=1e-6)
    # isotropic: W2^2 = |dm|^2 + 3 (s1 - s2)^2
    eye = np.eye(3)[None]
    d = gaussian_w2(np.zeros((1, 3)), 4 * eye, np.array([[3.0, 0, 0]]), 9 * eye)
    np.testing.assert_allclose(d, np.sqrt(9 + 3 * 1.0))
    np.testing.assert_allclose(sqrtm_psd(cov) @ sqrtm_psd(cov), cov, atol=1e-10)


def test_overflowing_statistics_are_a_statistics_error_naming_the_joint():
    x = np.zeros((10, 2, 3))
    x[3, 1, 0] = 1e308
    x[4, 1, 0] = -1e308
    with pytest.raises(ms.StatisticsError, match="overflow.*B"):
        ms.Gaussians.from_samples(x, ("A", "B"))
