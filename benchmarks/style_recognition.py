"""Style recognition: is a styled clip recognised as its reference's style by a classifier that never saw it?

    python benchmarks/style_recognition.py [--data ../shared/data/bandai-namco-1]

The measure that chooses motionstyle's defaults. A linear classifier (scikit-learn's
``LogisticRegression`` on standardised features) is trained on real takes only, never on the
pair's input or reference, and says which style an output is:

* walks: trained on ``walk_<style>_002``, ``walk-left_<style>_001`` and ``walk-right_<style>_001``
  of the 15 styles; the pairs are ``walk_normal_001`` → ``walk_<style>_001``;
* byes: leave one content out: trained on every walk take (the byes' content is never seen);
  the pairs are ``bye_normal_001`` → ``bye_<style>_001``.

Features, from forward kinematics, in windows of 2 s (hop 0.5 s; a shorter clip is one window):
joint positions relative to the root with the window's heading removed (the heading is the path,
not the style) and lengths in body heights; per joint their mean, spread and mean speed; and the
spectrum of the end effectors' heights (feet, hands, head; 0.5 Hz bands up to 4 Hz). A clip's
style is the one with the highest mean log-probability over its windows.

Reported: accuracy (share of pairs recognised as the target style), the target style's mean
probability, the ceiling (the same classifier on the real references themselves) and per style.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import motionstyle as ms
from motionstyle.feet import find_legs
from motionstyle.fk import forward_kinematics
from motionstyle.root import body_height, up_axis

STYLES = ("active", "angry", "childish", "chimpira", "feminine", "giant", "happy", "masculinity",
          "musical", "normal", "not-confident", "old", "proud", "sad", "tired")
TARGETS = tuple(s for s in STYLES if s != "normal")
DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bandai-namco-1"
WINDOW, HOP = 2.0, 0.5  # seconds
BANDS = np.arange(0.0, 4.01, 0.5)  # Hz, edges of the height spectrum's bands


def _heading_free(positions: np.ndarray, root: np.ndarray, hips: tuple[int, int], up: np.ndarray,
                  size: float) -> np.ndarray:
    """Positions (n, P, 3) relative to the root, turned about ``up`` so that the window's mean
    hip line lies along a fixed axis, in body heights."""
    relative = positions - root[:, None]
    across = (relative[:, hips[1]] - relative[:, hips[0]]).mean(axis=0)
    across -= (across @ up) * up
    across /= max(np.linalg.norm(across), 1e-12)
    forward = np.cross(across, up)
    frame = np.stack([across, up, forward])  # rows: the new x, y, z
    return relative @ frame.T / size


def _spectrum(heights: np.ndarray, fps: float) -> np.ndarray:
    """Mean magnitude of the heights' spectrum (n, E) in :data:`BANDS`, (E, bands)."""
    n = heights.shape[0]
    padded = max(256, 1 << int(np.ceil(np.log2(n))))
    centred = (heights - heights.mean(axis=0)) * np.hanning(n)[:, None]
    magnitude = np.abs(np.fft.rfft(centred, n=padded, axis=0)) / n
    freqs = np.fft.rfftfreq(padded, 1.0 / fps)
    bands = [magnitude[(freqs >= lo) & (freqs < hi)].mean(axis=0) for lo, hi in zip(BANDS[:-1], BANDS[1:])]
    return np.stack(bands, axis=1)


def clip_features(motion: ms.Motion) -> np.ndarray:
    """Feature rows (n_windows, n_features) of one clip (see the module docstring)."""
    skeleton = motion.skeleton
    up = up_axis(motion)
    size = body_height(skeleton, up)
    pose = forward_kinematics(motion)
    joints = np.arange(skeleton.n_joints)
    positions = pose.positions[:, joints]
    legs = find_legs(skeleton)
    hips = (legs[0].thigh, legs[1].thigh)
    groups = ms.BodyGroups.from_skeleton(skeleton).groups
    ends = [leg.foot for leg in legs] + [groups[arm][-1] for arm in ("left-arm", "right-arm") if groups[arm]]
    ends += list(groups["head"][-1:])
    root = positions[:, groups["root"][-1]]
    fps = 1.0 / motion.frame_time
    length = min(motion.n_frames, int(round(WINDOW * fps)))
    hop = max(1, int(round(HOP * fps)))
    rows = []
    for start in range(0, motion.n_frames - length + 1, hop):
        window = slice(start, start + length)
        local = _heading_free(positions[window], root[window], hips, up, size)
        speed = np.linalg.norm(np.diff(local, axis=0), axis=-1).mean(axis=0) * fps
        heights = positions[window][:, ends] @ up / size
        rows.append(np.concatenate([local.mean(axis=0).ravel(), local.std(axis=0).ravel(), speed,
                                    _spectrum(heights, fps).ravel()]))
    return np.array(rows)


@dataclass
class Recognition:
    """How well one set of outputs is recognised."""

    accuracy: float
    probability: float
    per_style: dict[str, float]
    """Each target style's probability."""
    predicted: dict[str, str]


class StyleClassifier:
    """A linear classifier of styles trained on real takes (see the module docstring)."""

    def __init__(self, takes: Sequence[tuple[str, ms.Motion]]) -> None:
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        features = [clip_features(motion) for _, motion in takes]
        labels = np.concatenate([[style] * len(f) for (style, _), f in zip(takes, features)])
        self.model = make_pipeline(StandardScaler(), LogisticRegression(C=0.1, max_iter=5000))
        self.model.fit(np.vstack(features), labels)
        self.classes = list(self.model.classes_)

    def log_probabilities(self, motion: ms.Motion) -> np.ndarray:
        """The clip's mean log-probability of each style over its windows."""
        return np.log(np.maximum(self.model.predict_proba(clip_features(motion)), 1e-12)).mean(axis=0)

    def recognise(self, outputs: dict[str, ms.Motion]) -> Recognition:
        """Recognition of outputs keyed by their target style."""
        per_style, predicted, hits = {}, {}, 0
        for style, motion in outputs.items():
            scores = self.log_probabilities(motion)
            probability = np.exp(scores - scores.max())
            probability /= probability.sum()
            per_style[style] = float(probability[self.classes.index(style)])
            predicted[style] = self.classes[int(np.argmax(scores))]
            hits += predicted[style] == style
        return Recognition(hits / len(outputs), float(np.mean(list(per_style.values()))), per_style, predicted)


def _read(data: Path, name: str) -> ms.Motion | None:
    path = data / f"dataset-1_{name}.bvh"
    return ms.read_bvh(path) if path.exists() else None


def training_takes(data: Path, content: str) -> list[tuple[str, ms.Motion]]:
    """The real takes the classifier for ``content``'s pairs learns from."""
    names = (["walk_{}_002", "walk-left_{}_001", "walk-right_{}_001"] if content == "walk"
             else ["walk_{}_001", "walk_{}_002", "walk-left_{}_001", "walk-right_{}_001"])
    takes = [(style, motion) for style in STYLES for name in names
             if (motion := _read(data, name.format(style))) is not None]
    return takes


@dataclass
class Benchmark:
    """The classifier, input and references of one content (``walk`` or ``bye``)."""

    content: str
    classifier: StyleClassifier
    source: ms.Motion
    references: dict[str, ms.Motion]

    @classmethod
    def load(cls, data: Path, content: str) -> Benchmark:
        source = _read(data, f"{content}_normal_001")
        if source is None:
            raise SystemExit(f"test data not found in {data} (the shared test data, see its README)")
        references = {s: m for s in TARGETS if (m := _read(data, f"{content}_{s}_001")) is not None}
        return cls(content, StyleClassifier(training_takes(data, content)), source, references)

    def ceiling(self) -> Recognition:
        """Recognition of the real references themselves."""
        return self.classifier.recognise(self.references)

    def outputs(self, make: Callable[[ms.Motion, ms.Motion], ms.Motion]) -> dict[str, ms.Motion]:
        """``make(source, reference)`` for every reference, warnings silenced."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ms.MotionStyleWarning)
            return {style: make(self.source, reference) for style, reference in self.references.items()}

    def recognise(self, settings: dict) -> Recognition:
        """Recognition of the outputs of ``StyleTransfer(**settings)``."""
        return self.classifier.recognise(self.outputs(
            lambda source, reference: ms.StyleTransfer(**settings).fit(source, reference).transform(source)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    args = parser.parse_args()
    for content in ("walk", "bye"):
        bench = Benchmark.load(args.data, content)
        ceiling = bench.ceiling()
        source = bench.classifier.recognise({s: bench.source for s in bench.references})
        print(f"{content}: ceiling (real references) {ceiling.accuracy:.0%} (p {ceiling.probability:.2f}); "
              f"input unchanged {source.accuracy:.0%} (p {source.probability:.2f})")
        print("| output | recognised | p(target) |")
        print("|---|---:|---:|")
        for name, settings in (("plain map (--feet off --jitter off --timing keep)",
                                {"feet": "off", "jitter": "off", "timing": "keep"}),
                               ("default but --timing keep", {"timing": "keep"}),
                               ("default but --timing phase", {"timing": "phase"}),
                               ("default (--timing cadence)", {})):
            r = bench.recognise(settings)
            print(f"| {name} | {r.accuracy:.0%} | {r.probability:.2f} |", flush=True)


if __name__ == "__main__":
    main()
