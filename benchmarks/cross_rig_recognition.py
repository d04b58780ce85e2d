"""Style recognition across rigs: is a walk styled with a reference of another capture rig
recognised as that style as often as one styled with a reference of its own rig?

    python benchmarks/cross_rig_recognition.py [--data ../shared/data/bandai-namco-1]

The classifier and pairs of :mod:`style_recognition` (walks: ``walk_normal_001`` →
``walk_<style>_001``, the classifier trained on other takes). The references are also
re-rigged by ``tests/rerig.py`` with the same world motion: a CMU-style rig (Hips the root, a
10° roll in the hip joints, three spine joints, ``Neck1``, fingers, 120 fps, other joint
frames) and an Aalto-style rig (an A-pose, collars, no toes, 100 fps), each as a clip (resampled
to the input's rate by the transfer) and as a style model fitted on it resampled so (aligned by its
statistics). The input stays on its own rig, so the
classifier reads every output on the rig it was trained on.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import motionstyle as ms

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from rerig import aalto_style, cmu_style  # noqa: E402
from style_recognition import DEFAULT, Benchmark  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    args = parser.parse_args()
    bench = Benchmark.load(args.data, "walk")
    own = dict(bench.references)
    print("| reference rig | recognised | p(target) |")
    print("|---|---:|---:|")
    for rig, make in (("its own (Bandai-Namco)", None), ("CMU-style", cmu_style), ("Aalto-style", aalto_style)):
        clips = own if make is None else {s: make(m, bench.source) for s, m in own.items()}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ms.MotionStyleWarning)
            rate = 1.0 / bench.source.frame_time  # a model fitted at the input's rate, as its warning asks
            models = {s: ms.fit_style_model([m if abs(m.frame_time * rate - 1.0) <= 0.01 else m.resample(rate)])
                      for s, m in clips.items()}
        for label, references, settings in (("", clips, {}), (", --jitter off", clips, {"jitter": "off"}),
                                            (", as a .style model of it at the input's rate", models, {})):
            bench.references = references
            r = bench.recognise(settings)
            print(f"| {rig}{label} | {r.accuracy:.0%} | {r.probability:.2f} |", flush=True)
    bench.references = own


if __name__ == "__main__":
    main()
