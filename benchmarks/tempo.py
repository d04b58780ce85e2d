"""The style's tempo on real walks: stride frequency and root speed of the outputs of every timing.

    python benchmarks/tempo.py [--data ../shared/data/bandai-namco-1]

Input ``walk_normal_001``, each style's ``walk_<style>_001`` as reference, the default transfer
with ``timing`` keep, cadence and phase. Measured on each clip as ``motionstyle evaluate`` does
(:func:`motionstyle.timing.gait`): stride frequency from the feet's contacts (Hz), the root's
horizontal speed (cm/s) and the stance ratio (share of a stride a foot is planted). Prints a
Markdown table, then the share of styles whose output is within 3% (frequency) and 15% (speed)
of its reference. A second table splits the root's speed (its path length over time, as
``gait`` measures it) of the default timing's outputs into the progression (distance between the
first and last frame over time) and the side-to-side sway (spread of the velocity across the
walking direction): a path that waddles is longer than the ground it covers.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

import motionstyle as ms
from motionstyle.options import DEFAULT_TIMING
from motionstyle.root import root_position_columns, up_axis
from motionstyle.timing import gait

STYLES = ("active", "angry", "childish", "chimpira", "feminine", "giant", "happy", "masculinity",
          "musical", "not-confident", "old", "proud", "sad", "tired")
DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bandai-namco-1"
TIMINGS = ("keep", "cadence", "phase")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    args = parser.parse_args()
    source = ms.read_bvh(args.data / "dataset-1_walk_normal_001.bvh")
    before = gait(source)
    print(f"input walk_normal_001: {before['cadence']:.2f} Hz, {before['speed']:.0f} cm/s, "
          f"stance {before['stance']:.2f}\n")
    print("| style | reference Hz | " + " | ".join(f"{t} Hz" for t in TIMINGS) + " | reference cm/s | "
          + " | ".join(f"{t} cm/s" for t in TIMINGS) + " | reference stance | "
          + " | ".join(f"{t} stance" for t in TIMINGS) + " |")
    print("|---|" + "---:|" * (3 * (1 + len(TIMINGS))))
    hits = {t: [0, 0] for t in TIMINGS}
    paths: list[tuple[str, dict[str, float], dict[str, float]]] = []
    for style in STYLES:
        reference = ms.read_bvh(args.data / f"dataset-1_walk_{style}_001.bvh")
        want = gait(reference)
        got = {}
        for timing in TIMINGS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ms.MotionStyleWarning)
                styled = ms.StyleTransfer(timing=timing).fit(source, reference).transform(source)
            got[timing] = gait(styled)
            if timing == DEFAULT_TIMING:
                paths.append((style, root_speeds(reference), root_speeds(styled)))
            hits[timing][0] += abs(got[timing]["cadence"] / want["cadence"] - 1) <= 0.03
            hits[timing][1] += abs(got[timing]["speed"] / want["speed"] - 1) <= 0.15
        cells = [f"{want['cadence']:.2f}"] + [f"{got[t]['cadence']:.2f}" for t in TIMINGS]
        cells += [f"{want['speed']:.0f}"] + [f"{got[t]['speed']:.0f}" for t in TIMINGS]
        cells += [f"{want['stance']:.2f}"] + [f"{got[t]['stance']:.2f}" for t in TIMINGS]
        print(f"| {style} | " + " | ".join(cells) + " |", flush=True)
    print()
    for timing, (cadence, speed) in hits.items():
        print(f"{timing}: frequency within 3% for {cadence}/{len(STYLES)} styles, speed within 15% for "
              f"{speed}/{len(STYLES)}")
    print(f"\n`{DEFAULT_TIMING}` (the default): the root's path against the ground it covers (cm/s)\n")
    print("| style | path, reference | path, output | progression, reference | progression, output | "
          "side sway, reference | side sway, output |")
    print("|---|" + "---:|" * 6)
    near = 0
    for style, reference_speeds, output_speeds in paths:
        near += abs(output_speeds["progression"] / reference_speeds["progression"] - 1) <= 0.15
        print(f"| {style} | " + " | ".join(f"{d[k]:.0f}" for k in ("path", "progression", "sway")
                                          for d in (reference_speeds, output_speeds)) + " |")
    print(f"\nprogression within 15% for {near}/{len(STYLES)} styles")


def root_speeds(motion: ms.Motion) -> dict[str, float]:
    """The root's horizontal path speed, its progression (end less start over time) and its side
    sway (standard deviation of the velocity across the start-to-end direction), in file units
    (the walks': cm) per second, as ``gait``'s speed."""
    up = up_axis(motion)
    columns = root_position_columns(motion.skeleton)
    assert columns is not None, "the walks carry the root's position"
    track = motion.channels[:, columns] - np.outer(motion.channels[:, columns] @ up, up)
    seconds = (motion.n_frames - 1) * motion.frame_time
    ahead = (track[-1] - track[0]) / np.linalg.norm(track[-1] - track[0])
    velocity = np.diff(track, axis=0) / motion.frame_time
    return {"path": float(np.linalg.norm(velocity, axis=1).mean()),
            "progression": float(np.linalg.norm(track[-1] - track[0])) / seconds,
            "sway": float((velocity @ np.cross(up, ahead)).std())}


if __name__ == "__main__":
    main()
