"""Transfer quality on real data: every method x space on every Bandai-Namco walk style.

    python benchmarks/quality.py [--data ../shared/data/bandai-namco-1]

First the plain map, the foot clean-up alone and the defaults (clean-up and ``--jitter bound``), on walk normal_001 →
every walk style and bye normal_001 → every bye style (take 001 as reference). Then, on the
walks, each method x space, the root modes and the jitter modes. Measures (``motionstyle
evaluate``): style distance (2-Wasserstein to the reference, degrees; lower is better), content
change (mean angle to the input, degrees; lower keeps more of the content), foot sliding
(horizontal foot speed during the input's contacts, cm/s), floor penetration (deepest foot
point under the input's ground, cm), jitter (angular acceleration over the input's; 1 = as
smooth) and the worst joint's jitter over the jerkier of input and reference, with its style.
Every transfer here keeps the input's timing (``--timing keep``; the tempo is measured by
``benchmarks/tempo.py``).
Means over styles, worst style distance and worst penetration over styles.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import motionstyle as ms
from motionstyle.evaluate import evaluate
from motionstyle.feet import FootCleanup

STYLES = ("active", "angry", "childish", "chimpira", "feminine", "giant", "happy", "masculinity",
          "musical", "not-confident", "old", "proud", "sad", "tired")
DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bandai-namco-1"


def defaults_table(data: Path) -> None:
    """Input vs the plain map, the foot clean-up alone and the defaults (clean-up and jitter bound)."""
    print("| clips | output | style dist (deg) | content change (deg) | foot sliding (cm/s) | floor (cm) "
          "| jitter | worst joint jitter / sources |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    for content in ("walk", "bye"):
        source = ms.read_bvh(data / f"dataset-1_{content}_normal_001.bvh")
        references = {s: ms.read_bvh(path) for s in STYLES
                      if (path := data / f"dataset-1_{content}_{s}_001.bvh").exists()}
        label = f"{content} normal_001 → {len(references)} {content} styles"
        for name, settings in (("plain map, no clean-up (--feet off --jitter off)", {"feet": "off", "jitter": "off"}),
                               ("--feet keep --jitter off", {"jitter": "off"}),
                               ("default (--feet keep --jitter bound)", {})):
            r = run(settings, source, references)
            if settings.get("feet") == "off":  # the first row: the input itself
                print(f"| {label} | input | {r['style_distance_before']:.2f} | 0 | {r['foot_sliding_before']:.1f} | "
                      f"{r['floor_penetration_before']:.2f} | 1 | 1 |")
            print(f"| {label} | {name} | {r['style_distance']:.2f} | {r['content_change']:.2f} | "
                  f"{r['foot_sliding']:.1f} | {r['worst_floor_penetration']:.2f} | {r['jitter_ratio']:.2f} | "
                  f"{r['worst_jitter']} |", flush=True)


def foot_targets_table(source: ms.Motion, references: dict) -> None:
    """Pinning feet where the styled foot touched down vs on the input's footprints."""
    print("| foot target | style dist (deg) | lower-body style dist (deg) | foot sliding (cm/s) | floor (cm) |")
    print("|---|---:|---:|---:|---:|")
    legs = {source.skeleton.names[j] for j in ms.BodyGroups.from_skeleton(source.skeleton).groups["lower-body"]}
    for target, blend_in in (("styled", 0.03), ("input", 0.1)):  # the input's footprints need a slower blend
        cleanup = FootCleanup(target=target, blend_in=blend_in).fit(source)
        rows = []
        for reference in references.values():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ms.MotionStyleWarning)
                mapped = np.array(ms.StyleTransfer(feet="off", timing="keep").fit(source, reference)
                                  .transform(source).channels)
            cleanup.cleaner()(np.asarray(source.channels), mapped)
            result = evaluate(source, reference, source.with_channels(mapped))
            lower = [k for k, name in enumerate(result.joints) if name in legs]
            rows.append((result.style_distance.mean(), result.style_distance[lower].mean(), result.foot_sliding,
                         result.floor_penetration))
        mean = np.mean(rows, axis=0)
        floor = max(r[3] for r in rows)
        print(f"| {target} | {mean[0]:.2f} | {mean[1]:.2f} | {mean[2]:.1f} | {floor:.2f} |", flush=True)


def run(settings: dict, source: ms.Motion, references: dict) -> dict:
    rows = []
    for style, reference in references.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ms.MotionStyleWarning)
            # the map's quality at the input's timing (the tempo: benchmarks/tempo.py)
            styled = ms.StyleTransfer(**({"timing": "keep"} | settings)).fit(source, reference).transform(source)
        rows.append(evaluate(source, reference, styled).summary() | {"style": style})
    worst = max(rows, key=lambda r: r["worst_jitter_vs_sources"])
    numbers = [key for key in rows[0] if all(isinstance(r[key], float) for r in rows)]
    return {key: float(np.mean([r[key] for r in rows])) for key in numbers} | {
        "worst_style_distance": float(max(r["style_distance"] for r in rows)),
        "worst_floor_penetration": float(max(r["floor_penetration"] for r in rows)),
        "worst_jitter": f"{worst['worst_jitter_vs_sources']:.2f} ({worst['worst_jitter_joint']}, {worst['style']})"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    args = parser.parse_args()
    start = time.perf_counter()
    print("defaults before and after the foot clean-up")
    defaults_table(args.data)
    print()
    source = ms.read_bvh(args.data / "dataset-1_walk_normal_001.bvh")
    references = {s: ms.read_bvh(args.data / f"dataset-1_walk_{s}_001.bvh") for s in STYLES}
    print("foot clean-up target, walks")
    foot_targets_table(source, references)
    print()
    print(f"input walk_normal_001, {len(STYLES)} reference styles, means over styles")
    print("| method | space | style dist (deg) | worst style | content change (deg) | foot sliding (cm/s) | jitter "
          "| worst joint jitter / sources |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    results = {}
    for method in ("paper", "mk", "diagonal"):
        for space in ("euler", "rotvec"):
            r = run({"method": method, "space": space}, source, references)
            results[method, space] = r
            print(f"| {method} | {space} | {r['style_distance']:.2f} | {r['worst_style_distance']:.2f} | "
                  f"{r['content_change']:.2f} | {r['foot_sliding']:.1f} | {r['jitter_ratio']:.2f} | "
                  f"{r['worst_jitter']} |", flush=True)
    print(f"input: style distance {r['style_distance_before']:.2f}, foot sliding {r['foot_sliding_before']:.1f}")
    print()
    print("root modes (mk, rotvec); style distance includes the root joints")
    print("| root | style dist (deg) | content change (deg) | foot sliding (cm/s) | jitter |")
    print("|---|---:|---:|---:|---:|")
    for root in ("keep", "tilt", "full"):
        r = run({"method": "mk", "space": "rotvec", "root": root}, source, references)
        print(f"| {root} | {r['style_distance']:.2f} | {r['content_change']:.2f} | {r['foot_sliding']:.1f} | "
              f"{r['jitter_ratio']:.2f} |", flush=True)
    print()
    print("jitter (mk, rotvec): worst joint's mean angular acceleration over the jerkier of input and reference")
    print("| jitter | style dist (deg) | worst style | content change (deg) | worst joint jitter / sources |")
    print("|---|---:|---:|---:|---|")
    for jitter in ("off", "bound"):
        r = run({"jitter": jitter}, source, references)
        print(f"| {jitter} | {r['style_distance']:.2f} | {r['worst_style_distance']:.2f} | {r['content_change']:.2f} | "
              f"{r['worst_jitter']} |", flush=True)
    print(f"\n({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
