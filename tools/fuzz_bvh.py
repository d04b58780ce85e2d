"""Long fuzz campaign for the BVH reader and the style-model loader: mutate real files and
models fitted on them, read them, classify the outcome.

    python tools/fuzz_bvh.py --cases 100000 [--seed 0] [--target bvh|style|both]
                             [--data ../shared/data/bandai-namco-1]

Every BVH case must either parse into a valid Motion or raise BvhError, every style case
either load into a StyleModel with finite statistics or raise ModelError, within --timeout
seconds and a 2 GiB address-space limit; anything else is printed with its seed so it can be
replayed (``--replay SEED``). Prints a summary table of outcomes by target and mutation count.
"""

from __future__ import annotations

import argparse
import collections
import random
import resource
import signal
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402
from fuzzing import mutate, mutate_model  # noqa: E402

import motionstyle as ms  # noqa: E402
from motionstyle.io.bvh import parse_bvh  # noqa: E402
from motionstyle.model import fit_style_model, load_style_model, save_style_model  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "bandai-namco-1"


class Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise Timeout


def run_case(data: bytes) -> str:
    try:
        motion = parse_bvh(data, path="case.bvh")
    except ms.BvhError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("case.bvh")
        return "BvhError"
    assert motion.channels.shape == (motion.n_frames, motion.skeleton.n_channels)
    assert np.isfinite(motion.channels).all() and motion.frame_time > 0
    return "valid"


def run_model_case(data: bytes, path: Path) -> str:
    path.write_bytes(data)
    try:
        model = load_style_model(path)
    except ms.ModelError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path))
        return "ModelError"
    for space in model.spaces:
        stats = model.stats(space)
        assert np.isfinite(stats.mean).all() and np.isfinite(stats.cov).all()
        assert stats.cov.shape == (len(stats.names), 3, 3)
    return "valid"


def _models(files: list[Path], folder: Path) -> list[bytes]:
    """Style models fitted on a few real clips: one clip, two pooled."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k, group in enumerate([files[:1], files[1:3], files[3:4]]):
            if group:
                path = folder / f"seed{k}.style"
                save_style_model(fit_style_model([ms.read_bvh(f) for f in group]), path)
                out.append(path.read_bytes())
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=5.0)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    parser.add_argument("--replay", type=int, help="run one case by its seed and show the traceback")
    parser.add_argument("--target", choices=["bvh", "style", "both"], default="both",
                        help="what to mutate: BVH files, style models, or both (alternating cases)")
    args = parser.parse_args()
    files = sorted(args.data.glob("*.bvh"))
    folder = Path(tempfile.mkdtemp(prefix="fuzz-"))
    models = _models(files, folder) if args.target != "bvh" else []
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    signal.signal(signal.SIGALRM, _alarm)
    # small files keep the campaign fast; the reader's paths are the same for every size
    seeds_data = [f.read_bytes() for f in files[:: max(1, len(files) // 12)]]
    outcomes = collections.Counter()
    failures = []
    start = time.perf_counter()
    cases = [args.replay] if args.replay is not None else range(args.seed, args.seed + args.cases)
    for case in cases:
        rng = random.Random(case)
        rounds = 1 + case % 4
        target = args.target if args.target != "both" else ("bvh", "style")[case // 4 % 2]
        if target == "bvh":
            data = mutate(rng.choice(seeds_data), rng, rounds)
        else:
            data = mutate_model(rng.choice(models), rng, rounds)
        signal.setitimer(signal.ITIMER_REAL, args.timeout)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # MotionStyleWarning on odd but valid data
                outcome = run_case(data) if target == "bvh" else run_model_case(data, folder / "case.style")
        except Timeout:
            outcome = "TIMEOUT"
        except Exception as exc:  # the bug class we are hunting
            outcome = f"{type(exc).__name__}"
            failures.append((case, outcome, str(exc)[:200]))
            if args.replay is not None:
                traceback.print_exc()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        outcomes[(target, rounds, outcome)] += 1
    elapsed = time.perf_counter() - start
    print(f"{len(cases)} cases in {elapsed:.0f} s ({len(cases) / elapsed:.0f}/s), seeds {args.seed}..")
    print("| target | mutations | outcome | cases |")
    print("|---|---:|---|---:|")
    for (target, rounds, outcome), count in sorted(outcomes.items()):
        print(f"| {target} | {rounds} | {outcome} | {count} |")
    for case, outcome, message in failures[:20]:
        print(f"FAIL seed {case}: {outcome}: {message}")
    return 1 if failures or any(o == "TIMEOUT" for *_, o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
