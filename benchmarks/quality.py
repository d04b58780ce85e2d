"""Transfer quality on real data: every method x space on every Bandai-Namco walk style.

    python benchmarks/quality.py [--data ../shared/data/bandai-namco-1]

First every clean-up setting on walk normal_001 → every walk style and bye normal_001 → every
bye style (take 001 as reference), judged first by style recognition (``style_recognition.py``:
a classifier trained on other real takes says whether the output reads as the reference's style). Then, on the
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


CLEAN_UPS = (
    ("plain map, no clean-up", {"root": "keep", "feet": "off", "jitter": "off"}),
    ("--root keep --feet ik --jitter bound (the earlier default)", {"root": "keep", "feet": "ik", "jitter": "bound"}),
    ("--root keep --feet root --jitter off", {"root": "keep", "feet": "root", "jitter": "off"}),
    ("--root keep --feet root --jitter bound", {"root": "keep", "feet": "root", "jitter": "bound"}),
    ("--root keep --feet root --jitter band", {"root": "keep", "feet": "root", "jitter": "band"}),
    ("--root tilt, plain map", {"root": "tilt", "feet": "off", "jitter": "off"}),
    ("--root tilt --feet ik --jitter band", {"root": "tilt", "feet": "ik", "jitter": "band"}),
    ("--root tilt --feet root --jitter bound", {"root": "tilt", "feet": "root", "jitter": "bound"}),
    ("--root tilt --feet root --jitter band", {"root": "tilt", "feet": "root", "jitter": "band"}),
)
"""The clean-up settings compared (``motionstyle transfer`` options); the defaults are marked."""


def defaults_table(data: Path) -> None:
    """Every clean-up setting judged first by style recognition (benchmarks/style_recognition.py),
    then sliding against the input's, floor, worst joint jitter, content change, the root's
    path and W2 (a diagnostic)."""
    from style_recognition import Benchmark

    defaults = ms.StyleTransfer()
    print("| clips | output | recognised (p) | sliding / input's | floor (cm) | worst joint jitter / sources "
          "| content change (deg) | path / input's | end shift (cm) | W2 (deg) |")
    print("|---|---|---:|---:|---:|---|---:|---:|---:|---:|")
    for content in ("walk", "bye"):
        bench = Benchmark.load(data, content)
        default = {"feet": defaults.feet, "jitter": defaults.jitter, "root": defaults.root_mode(bench.source.skeleton)}
        label = f"{content} normal_001 → {len(bench.references)} {content} styles"
        unchanged = bench.classifier.recognise({s: bench.source for s in bench.references})
        print(f"| {label} | input | {unchanged.accuracy:.0%} ({unchanged.probability:.2f}) | 1 | 0 | 1 | 0 | 1 | 0 | "
              f"- |")
        for name, settings in CLEAN_UPS:
            outputs = bench.outputs(lambda source, reference, settings=settings:
                                    ms.StyleTransfer(**({"timing": "keep"} | settings)).fit(source, reference)
                                    .transform(source))
            recognition = bench.classifier.recognise(outputs)
            rows = [evaluate(bench.source, bench.references[style], out).summary() | {"style": style}
                    for style, out in outputs.items()]
            worst = max(rows, key=lambda r: r["worst_jitter_vs_sources"])
            sliding = max(r["foot_sliding"] / r["foot_sliding_before"] for r in rows)
            path = np.mean([r["path_length"] / r["path_length_before"] for r in rows])
            marked = f"**{name}** (default)" if {**default, **settings} == default else name
            print(f"| {label} | {marked} | {recognition.accuracy:.0%} ({recognition.probability:.2f}) | "
                  f"{sliding:.2f} | {max(r['floor_penetration'] for r in rows):.2f} | "
                  f"{worst['worst_jitter_vs_sources']:.2f} ({worst['worst_jitter_joint']}, {worst['style']}) | "
                  f"{np.mean([r['content_change'] for r in rows]):.2f} | {path:.2f} | "
                  f"{max(r['end_shift'] for r in rows):.0f} | {np.mean([r['style_distance'] for r in rows]):.2f} |",
                  flush=True)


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
    print("clean-ups, by style recognition (sliding: worst style; floor, jitter: worst; the rest: means)")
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
    for jitter in ("off", "bound", "band"):
        r = run({"jitter": jitter}, source, references)
        print(f"| {jitter} | {r['style_distance']:.2f} | {r['worst_style_distance']:.2f} | {r['content_change']:.2f} | "
              f"{r['worst_jitter']} |", flush=True)
    print(f"\n({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
