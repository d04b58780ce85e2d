"""motionstyle speed benchmarks: every figure beside its baseline, measured in the same run.

    python benchmarks/run.py            # everything (about 2 minutes, ~1 GB of temporary files)
    python benchmarks/run.py --quick    # skip the one-hour large-file run

Needs the benchmark extra (``pip install '.[bench]'``) for the pybvh comparison.
Figures are medians of at least 5 runs on a generated CMU-layout clip (31 joints: root
6 channels + 30 joints x 3 = 96 channels), so nothing here depends on downloaded data.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numba
import numpy as np

import motionstyle as ms
import motionstyle.batch
from motionstyle.maps import apply_affine
from motionstyle.rotations import euler_to_quat
from motionstyle.spaces import JointLayout
from motionstyle.stream import StyleStream

CMU = [("Hips", None, (0, 0, 0))]
for _s, _x in (("Left", 1), ("Right", -1)):
    _p = _s[0]
    CMU += [(f"{_p}HipJoint", "Hips", (0, 0, 0)), (f"{_s}UpLeg", f"{_p}HipJoint", (_x * 1.6, -1.8, 0.8)),
            (f"{_s}Leg", f"{_s}UpLeg", (_x * 2.4, -6.6, 0)), (f"{_s}Foot", f"{_s}Leg", (_x * 2.5, -6.9, 0)),
            (f"{_s}ToeBase", f"{_s}Foot", (0.2, -0.6, 2.2))]
CMU += [("LowerBack", "Hips", (0, 0, 0)), ("Spine", "LowerBack", (0, 2.0, 0)), ("Spine1", "Spine", (0, 2.0, 0)),
        ("Neck", "Spine1", (0, 1.9, 0)), ("Neck1", "Neck", (0, 1.5, 0)), ("Head", "Neck1", (0, 1.5, 0))]
for _s, _x in (("Left", 1), ("Right", -1)):
    _p = _s[0]
    CMU += [(f"{_s}Shoulder", "Spine1", (0, 0, 0)), (f"{_s}Arm", f"{_s}Shoulder", (_x * 3.2, 0.8, 0)),
            (f"{_s}ForeArm", f"{_s}Arm", (_x * 5.2, 0, 0)), (f"{_s}Hand", f"{_s}ForeArm", (_x * 3.7, 0, 0)),
            (f"{_s}FingerBase", f"{_s}Hand", (_x * 0.6, 0, 0)),
            (f"{_s}HandIndex1", f"{_s}FingerBase", (_x * 0.6, 0, 0)),
            (f"{_p}Thumb", f"{_s}Hand", (_x * 0.5, 0, 0.5))]


def cmu_skeleton() -> ms.Skeleton:
    names = tuple(r[0] for r in CMU)
    parents = np.array([-1 if p is None else names.index(p) for _, p, _ in CMU])
    rot = ("Zrotation", "Yrotation", "Xrotation")
    channels = tuple((("Xposition", "Yposition", "Zposition") + rot) if p is None else rot for _, p, _ in CMU)
    kids = {p for _, p, _ in CMU}
    ends = tuple(None if n in kids else np.array([0.0, 1.0, 0.0]) for n in names)
    return ms.Skeleton(names, parents, np.array([o for *_, o in CMU], float), channels, ends)


def cmu_motion(n_frames: int, seed: int = 0, scale: float = 20.0) -> ms.Motion:
    """Smooth random motion with CMU-like values (4 decimals, as exported by common tools)."""
    skel = cmu_skeleton()
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)[:, None] / 120.0
    freq = rng.uniform(0.3, 2.0, skel.n_channels)
    phase = rng.uniform(0, 6.3, skel.n_channels)
    values = scale * np.sin(2 * np.pi * freq * t + phase) + rng.normal(0, 40, skel.n_channels)
    values[:, :3] = np.hstack([10 * np.sin(t), 17 + np.sin(3 * t), 50 * t])
    return ms.Motion(skel, np.round(values, 4), 1 / 120, "0.008333")


def run_times(fn, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def median_time(fn, repeat: int = 7) -> float:
    return float(np.median(run_times(fn, repeat)))


ROWS: list[tuple[str, str, str, str, str]] = []


def row(name: str, ours: str, baseline: str, ratio: str, target: str) -> None:
    ROWS.append((name, ours, baseline, ratio, target))
    print(f"  {name:<38} {ours:>16} {baseline:>26} {ratio:>8}  {target}", flush=True)


def quiet_fit(settings: ms.StyleTransfer, source, reference):
    """Fit without printing the (expected) warnings about generated data."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        return settings.fit(source, reference)


def bench_kernel() -> None:
    print("transfer kernel (31 joints, 96 channels, float64, 200,000 frames)")
    source, reference = cmu_motion(200_000, seed=1), cmu_motion(2_000, seed=2, scale=30)
    transfer = quiet_fit(ms.StyleTransfer(space="euler"), source, reference)
    n = source.n_frames
    copy = median_time(lambda: source.channels.copy(order="K"))
    cols = JointLayout.of(source.skeleton, transfer.joints_).columns
    x3 = np.asfortranarray(source.channels[:, cols.ravel()]).reshape(n, -1, 3)
    kernel = median_time(lambda: apply_affine(x3, transfer.matrix_, transfer.offset_))
    full = median_time(lambda: transfer.transform(source))
    einsum = median_time(lambda: np.einsum("jab,fjb->fja", transfer.matrix_, x3) + transfer.offset_, repeat=5)
    row("memory copy of the channel array", f"{n / copy / 1e6:.2f} M frames/s", "", "", "(reference)")
    row("map kernel (apply_affine)", f"{n / kernel / 1e6:.2f} M frames/s", f"copy {n / copy / 1e6:.2f} M/s",
        f"{copy / kernel:.2f}x", ">= 1 M frames/s, ~1/4 of a copy")
    row("einsum of the same map", f"{n / einsum / 1e6:.2f} M frames/s", "", f"{einsum / kernel:.1f}x slower", "")
    row("full transform, euler (unwrap+map)", f"{n / full / 1e6:.2f} M frames/s", "", "", "")
    rotvec = quiet_fit(ms.StyleTransfer(space="rotvec"), source, reference)
    short = source.with_channels(source.channels[:50_000])
    rotvec_times = run_times(lambda: rotvec.transform(short), repeat=9)
    full_rotvec, best_rotvec = float(np.median(rotvec_times)), min(rotvec_times)  # best: least disturbed by neighbours
    whole = median_time(lambda: quiet_fit(ms.StyleTransfer(), short, reference).transform(short), repeat=5)
    cores = numba.get_num_threads()
    numba.set_num_threads(1)
    one_core = median_time(lambda: rotvec.transform(short), repeat=5)
    numba.set_num_threads(cores)
    row("full transform, rotvec (default)",
        f"{short.n_frames / full_rotvec / 1e6:.2f} (best {short.n_frames / best_rotvec / 1e6:.2f}) M frames/s",
        f"1 core {short.n_frames / one_core / 1e6:.2f} M frames/s", f"{one_core / full_rotvec:.2f}x",
        ">= 0.5 M frames/s")
    row("fit + transform, rotvec (default)", f"{short.n_frames / whole / 1e6:.2f} M frames/s", "", "", "")
    orders = transfer.rotation_orders_
    x = short.channels[:, cols.ravel()].reshape(short.n_frames, -1, 3)
    ours = median_time(lambda: euler_to_quat(x, orders), repeat=5)
    scipy = median_time(lambda: _scipy_quats(x, orders), repeat=5)
    row("euler_to_quat (compiled, libm)", f"{short.n_frames / ours / 1e6:.2f} M frames/s",
        f"SciPy {short.n_frames / scipy / 1e6:.2f} M frames/s", f"{scipy / ours:.1f}x", "faster than SciPy")


LAYERS = (("the map alone", {"timing": "keep", "feet": "off", "root": "keep", "jitter": "off"}),
          ("+ jitter bound", {"timing": "keep", "feet": "off", "root": "keep"}),
          ("+ pelvis tilt, sway, legs", {"timing": "keep", "feet": "off"}),
          ("+ foot clean-up", {"timing": "keep"}),
          ("+ timing (the default)", {}))
"""Each layer of the default transform, added one at a time (what each costs per frame)."""


def bench_layers() -> None:
    """The default in-memory transform layer by layer, on the embedded demo walk repeated to
    about 20,000 frames, against the map alone (the paper's method) in the same run."""
    neutral, proud = ms.demo_clips()
    long = neutral.with_channels(np.concatenate([neutral.channels] * (20_000 // neutral.n_frames + 1)))
    rates = []
    for label, settings in LAYERS:
        fitted = quiet_fit(ms.StyleTransfer(**settings), neutral, proud)
        fitted.transform(long)  # the block size's kernels compiled
        seconds = median_time(lambda fitted=fitted: fitted.transform(long), repeat=5)
        rates.append(long.n_frames / seconds / 1e6)
        row(f"transform, {label}", f"{rates[-1]:.2f} M frames/s", f"map alone {rates[0]:.2f} M/s",
            f"{rates[0] / rates[-1]:.1f}x slower" if len(rates) > 1 else "",
            ">= 0.5 M frames/s" if not settings else "")


def _scipy_quats(angles: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.stack([Rotation.from_euler(o, angles[:, k], degrees=True).as_quat() for k, o in enumerate(orders)], 1)


def bench_io(tmp: Path) -> None:
    print("BVH read/write (10,000 frames, 31 joints) vs pybvh 0.9.0")
    motion = cmu_motion(10_000, seed=3)
    path = tmp / "io.bvh"
    ms.write_bvh(motion, path)
    size = path.stat().st_size / 1e6
    ours_read = median_time(lambda: ms.read_bvh(path))
    ours_write = median_time(lambda: ms.write_bvh(motion, tmp / "w.bvh", overwrite=True))
    again = ms.read_bvh(tmp / "w.bvh")
    assert np.array_equal(again.channels, motion.channels), "round trip must be exact"
    try:
        import pybvh
    except ImportError:
        row("read", f"{size / ours_read:.0f} MB/s", "pybvh not installed", "", ">= 1.5x pybvh")
        row("write", f"{size / ours_write:.0f} MB/s", "pybvh not installed", "", ">= 2x pybvh")
        return
    theirs = pybvh.read_bvh_file(path)
    their_read = median_time(lambda: pybvh.read_bvh_file(path))
    their_write = median_time(lambda: pybvh.write_bvh_file(theirs, tmp / "p.bvh", overwrite=True))
    row("read", f"{size / ours_read:.0f} MB/s", f"pybvh {size / their_read:.0f} MB/s",
        f"{their_read / ours_read:.2f}x", ">= 1.5x pybvh")
    row("write (exact round trip)", f"{size / ours_write:.0f} MB/s", f"pybvh {size / their_write:.0f} MB/s",
        f"{their_write / ours_write:.2f}x", ">= 2x pybvh")


STREAM_SETTINGS = [("euler", "keep", 1.0), ("rotvec", "keep", 1.0), ("rotvec", "tilt", 1.0), ("rotvec", "tilt", 0.5)]


def bench_stream(tmp: Path) -> None:
    print("live stream (31 joints), per frame, by setting (space, root, strength)")
    source, reference = cmu_motion(2_000, seed=4), cmu_motion(2_000, seed=5, scale=30)
    frames = source.channels.copy()
    out = np.empty(source.skeleton.n_channels)
    clock = time.perf_counter_ns
    copy = np.percentile([_time_ns(lambda: frames[0].copy()) for _ in range(2000)], 50) / 1e3
    for space, root, strength in STREAM_SETTINGS:
        settings = ms.StyleTransfer(space=space, root=root, strength=strength, up=[0, 1, 0], timing="keep")
        transfer = quiet_fit(settings, source, reference)
        stream = StyleStream(transfer, source.skeleton)
        latencies = np.empty(5_000)
        for i in range(latencies.size):
            frame = frames[i % 2_000]
            start = clock()
            stream.process(frame, out)
            latencies[i] = clock() - start
        p50, p99 = np.percentile(latencies, [50, 99]) / 1e3
        row(f"latency p50 / p99 {space} {root} {strength:g}", f"{p50:.1f} / {p99:.1f} us",
            f"frame copy {copy:.2f} us", "", "p99 <= 200 us")
    skel_path, ref_path = tmp / "skel.bvh", tmp / "ref.bvh"
    ms.write_bvh(source, skel_path, overwrite=True)
    ms.write_bvh(reference, ref_path, overwrite=True)
    rows = cmu_motion(50_000, seed=6).channels.tolist()
    lines = b"".join(b" ".join(repr(v).encode() for v in r) + b"\n" for r in rows)
    cat = time.perf_counter()
    subprocess.run(["cat"], input=lines, capture_output=True, check=True)
    cat = time.perf_counter() - cat
    for space in ("euler", "rotvec"):
        cmd = [sys.executable, "-W", "ignore", "-m", "motionstyle", "stream", "--style", str(ref_path),
               "--skeleton", str(skel_path), "--space", space]
        start = time.perf_counter()
        proc = subprocess.run(cmd, input=lines, capture_output=True, check=True)
        elapsed = time.perf_counter() - start
        assert proc.stdout.count(b"\n") == len(rows)
        row(f"pipe throughput {space} (flush per frame)", f"{len(rows) / elapsed:,.0f} frames/s",
            f"cat {len(rows) / cat:,.0f} frames/s", "", ">= 10,000 frames/s")


def _time_ns(fn) -> int:
    start = time.perf_counter_ns()
    fn()
    return time.perf_counter_ns() - start


def bench_batch(tmp: Path) -> None:
    print("batch (24 files of 20,000 frames)")
    folder = tmp / "batch_in"
    folder.mkdir()
    for i in range(24):
        ms.write_bvh(cmu_motion(20_000, seed=10 + i), folder / f"take_{i:02d}.bvh")
    reference = cmu_motion(2_000, seed=9, scale=30)
    rates = {}
    for workers in (1, 2):
        start = time.perf_counter()
        report = ms.batch.run_batch(folder, [(ms.StyleTransfer(), reference)], tmp / f"batch_out_{workers}",
                                    workers=workers)
        rates[workers] = len(report.done) / (time.perf_counter() - start)
    row("files/s, 1 worker vs 2", f"{rates[2]:.1f} files/s (2)", f"{rates[1]:.1f} files/s (1)",
        f"{rates[2] / rates[1]:.2f}x", "2 cores: up to 2x")


def bench_render(tmp: Path) -> None:
    print("preview rendering (3 clips x 300 frames, 480x480 each)")
    from motionstyle.render.preview import render_preview

    clips = [cmu_motion(300, seed=40 + k).with_channels(cmu_motion(300, seed=40 + k, scale=15).channels)
             for k in range(3)]
    for suffix in ("mp4", "gif"):
        start = time.perf_counter()
        render_preview(clips, tmp / f"preview.{suffix}", labels=["a", "b", "c"], overwrite=True)
        row(f"render {suffix}", f"{time.perf_counter() - start:.1f} s", "matplotlib 3-D: ~10 s / 120 frames",
            "", "<= 3 s")
    long = cmu_motion(20_000, seed=45, scale=15)
    start = time.perf_counter()
    render_preview([long], tmp / "long.mp4", overwrite=True)
    row("render a 20,000-frame clip (mp4)", f"{long.n_frames / (time.perf_counter() - start):.0f} frames/s", "", "",
        ">= 300 frames/s")


NUMPY_SCRIPT = r"""
import sys
import numpy as np
def motion(path):
    lines = open(path).read().split("\n")
    start = next(i for i, l in enumerate(lines) if l.startswith("Frame Time")) + 1
    return lines[:start], np.loadtxt(lines[start:])
head, x = motion(sys.argv[1])
_, ref = motion(sys.argv[2])
out = x.copy()
for c in range(6, x.shape[1], 3):  # the paper's map per joint, Euler angles as read (no unwrapping)
    a, b = x[:, c:c + 3], ref[:, c:c + 3]
    la, ua = np.linalg.eigh(np.cov(a.T, bias=True))
    lb, ub = np.linalg.eigh(np.cov(b.T, bias=True))
    m = ub @ np.diag(np.sqrt(lb / np.maximum(la, 1e-6))) @ ua.T
    out[:, c:c + 3] = (a - a.mean(0)) @ m.T + b.mean(0)
with open(sys.argv[3], "w") as f:
    f.write("\n".join(head) + "\n")
    np.savetxt(f, out, fmt="%.6f")
"""


def bench_cli(tmp: Path) -> None:
    print("motionstyle transfer end to end (31 joints, 20,000 frames) vs a 15-line NumPy script")
    path, ref_path = tmp / "cli_in.bvh", tmp / "cli_ref.bvh"
    ms.write_bvh(cmu_motion(20_000, seed=40), path, overwrite=True)
    ms.write_bvh(cmu_motion(2_000, seed=41, scale=30), ref_path, overwrite=True)
    script = tmp / "paper_map.py"
    script.write_text(NUMPY_SCRIPT)

    def run(cmd: list[str]) -> float:
        start = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - start

    numpy_time = min(run([sys.executable, str(script), str(path), str(ref_path), str(tmp / "np_out.bvh")])
                     for _ in range(3))
    base = [sys.executable, "-W", "ignore", "-m", "motionstyle", "transfer", str(path), "--style", str(ref_path),
            "--force", "-o", str(tmp / "ms_out.bvh")]
    for label, extra in (("default (rotvec)", []), ("--space euler", ["--space", "euler"])):
        ours = min(run(base + extra) for _ in range(3))
        row(f"transfer {label}", f"{ours:.2f} s", f"NumPy script {numpy_time:.2f} s", f"{ours / numpy_time:.2f}x",
            "<= 0.5x the script")
    # a new install's first run compiles the kernels it uses; Numba caches them (here in a fresh folder)
    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp / "fresh_kernel_cache")}
    start = time.perf_counter()
    subprocess.run(base, check=True, capture_output=True, env=env)
    first = time.perf_counter() - start
    warm = min(run(base) for _ in range(2))
    row("transfer, first run (kernels compiled)", f"{first:.1f} s", f"cached {warm:.2f} s", f"{first / warm:.0f}x", "")
    startup = min(run([sys.executable, "-m", "motionstyle", "--help"]) for _ in range(5))
    version = min(run([sys.executable, "-m", "motionstyle", "--version"]) for _ in range(5))
    row("start-up: --help / --version", f"{startup:.3f} / {version:.3f} s", "", "", "<= 0.15 s")


def bench_large(tmp: Path) -> None:
    print("large file: one hour at 120 fps (432,000 frames x 96 channels)")
    n = 432_000
    path = tmp / "hour.bvh"
    chunks = (cmu_motion(43_200, seed=20 + k).channels for k in range(10))
    ms.io.write_bvh_chunks(cmu_motion(1), n, chunks, path)
    ref_path = tmp / "hour_ref.bvh"
    ms.write_bvh(cmu_motion(5_000, seed=30, scale=30), ref_path)
    array_mb = n * 96 * 8 / 1e6
    # VmHWM (peak RSS of this process image); ru_maxrss would include the parent's RSS at fork
    peak = "print(next(l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')))"
    script = f"import sys; from motionstyle.cli import main; rc = main(sys.argv[1:]); {peak}; sys.exit(rc)"
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", script, "transfer", str(path), "--style", str(ref_path),
                           "-o", str(tmp / "hour_out.bvh")], capture_output=True, text=True, check=True)
    elapsed = time.perf_counter() - start
    peak_mb = int(proc.stdout.split()[-1]) / 1e3
    numpy_script = tmp / "paper_map.py"
    numpy_script.write_text(NUMPY_SCRIPT + f"\n{peak}\n")
    start = time.perf_counter()
    numpy_proc = subprocess.run([sys.executable, str(numpy_script), str(path), str(ref_path), str(tmp / "hour_np.bvh")],
                                capture_output=True, text=True, check=True)
    numpy_elapsed = time.perf_counter() - start
    numpy_mb = int(numpy_proc.stdout.split()[-1]) / 1e3
    base = subprocess.run([sys.executable, "-c", f"import motionstyle.cli; {peak}"],
                          capture_output=True, text=True, check=True)
    base_mb = int(base.stdout.split()[-1]) / 1e3
    row("peak memory, end to end", f"{peak_mb:.0f} MB", f"array {array_mb:.0f} MB", f"{peak_mb / array_mb:.2f}x",
        "<= 3x the array")
    row("  of which importing motionstyle", f"{base_mb:.0f} MB", "", "", "")
    row("time, end to end", f"{elapsed:.1f} s", f"NumPy script {numpy_elapsed:.1f} s",
        f"{elapsed / numpy_elapsed:.2f}x", "<= 0.5x the script")
    row("  the NumPy script's peak memory", f"{numpy_mb:.0f} MB", f"{path.stat().st_size / 1e6:.0f} MB file", "", "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="skip the large-file run")
    args = parser.parse_args()
    print(f"motionstyle {ms.__version__}, numpy {np.__version__}, {os.cpu_count()} cores")
    print(f"  {'figure':<38} {'motionstyle':>16} {'baseline (same run)':>26} {'ratio':>8}  target")
    with tempfile.TemporaryDirectory() as tmp:
        bench_kernel()
        bench_layers()
        bench_cli(Path(tmp))
        bench_io(Path(tmp))
        bench_stream(Path(tmp))
        bench_batch(Path(tmp))
        bench_render(Path(tmp))
        if not args.quick:
            bench_large(Path(tmp))


if __name__ == "__main__":
    main()
