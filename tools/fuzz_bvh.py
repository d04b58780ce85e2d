"""Long fuzz campaign for the BVH reader: mutate real files, parse, classify the outcome.

    python tools/fuzz_bvh.py --cases 100000 [--seed 0] [--data ../shared/data/bandai-namco-1]

Every case must either parse into a valid Motion or raise BvhError, within --timeout seconds
and a 2 GiB address-space limit; anything else is printed with its seed so it can be replayed
(``--replay SEED``). Prints a summary table of outcomes by mutation count.
"""

from __future__ import annotations

import argparse
import collections
import random
import resource
import signal
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402
from fuzzing import mutate  # noqa: E402

import motionstyle as ms  # noqa: E402
from motionstyle.io.bvh import parse_bvh  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "bandai-namco-1"


class Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise Timeout


def run_case(data: bytes) -> str:
    try:
        motion = parse_bvh(data, path="case.bvh")
    except ms.BvhError:
        return "BvhError"
    assert motion.channels.shape == (motion.n_frames, motion.skeleton.n_channels)
    assert np.isfinite(motion.channels).all() and motion.frame_time > 0
    return "valid"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=5.0)
    parser.add_argument("--data", type=Path, default=DEFAULT)
    parser.add_argument("--replay", type=int, help="run one case by its seed and show the traceback")
    args = parser.parse_args()
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    signal.signal(signal.SIGALRM, _alarm)
    files = sorted(args.data.glob("*.bvh"))
    # small files keep the campaign fast; the reader's paths are the same for every size
    seeds_data = [f.read_bytes() for f in files[:: max(1, len(files) // 12)]]
    outcomes = collections.Counter()
    failures = []
    start = time.perf_counter()
    cases = [args.replay] if args.replay is not None else range(args.seed, args.seed + args.cases)
    for case in cases:
        rng = random.Random(case)
        rounds = 1 + case % 4
        data = mutate(rng.choice(seeds_data), rng, rounds)
        signal.setitimer(signal.ITIMER_REAL, args.timeout)
        try:
            outcome = run_case(data)
        except Timeout:
            outcome = "TIMEOUT"
        except Exception as exc:  # the bug class we are hunting
            outcome = f"{type(exc).__name__}"
            failures.append((case, outcome, str(exc)[:200]))
            if args.replay is not None:
                traceback.print_exc()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        outcomes[(rounds, outcome)] += 1
    elapsed = time.perf_counter() - start
    print(f"{len(cases)} cases in {elapsed:.0f} s ({len(cases) / elapsed:.0f}/s), seeds {args.seed}..")
    print("| mutations | outcome | cases |")
    print("|---:|---|---:|")
    for (rounds, outcome), count in sorted(outcomes.items()):
        print(f"| {rounds} | {outcome} | {count} |")
    for case, outcome, message in failures[:20]:
        print(f"FAIL seed {case}: {outcome}: {message}")
    return 1 if failures or any(o == "TIMEOUT" for _, o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
