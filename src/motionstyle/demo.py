"""Embedded demo data: a neutral and a proud walk generated in code on a humanoid skeleton.

The skeleton is Y-up, faces +Z, has its left side at +X, CMU-style names and ``ZXY``
rotation channels; units are centimetres. The walks are sums of harmonics of the gait
phase with a little smooth noise (seeded), so the clips are small, deterministic and owe
nothing to third-party data. The proud walk is slower, leans the chest back, lifts the
chin, pulls the shoulders back and swings the arms more with straighter elbows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, printable
from .evaluate import evaluate
from .io import check_output_path, write_bvh
from .io.bvh import check_precision
from .motion import Motion
from .skeleton import Skeleton
from .transfer import StyleTransfer

_ROT = ("Zrotation", "Xrotation", "Yrotation")
_ROOT = ("Xposition", "Yposition", "Zposition") + _ROT
# name, parent, offset (cm), end-site offset or None
_JOINTS = [
    ("Hips", None, (0, 95, 0), None),
    ("Spine", "Hips", (0, 10, 0), None),
    ("Chest", "Spine", (0, 15, 0), None),
    ("Neck", "Chest", (0, 22, 0), None),
    ("Head", "Neck", (0, 9, 0), (0, 16, 0)),
    ("LeftShoulder", "Chest", (4, 18, 0), None),
    ("LeftArm", "LeftShoulder", (13, 0, 0), None),
    ("LeftForeArm", "LeftArm", (28, 0, 0), None),
    ("LeftHand", "LeftForeArm", (25, 0, 0), (12, 0, 0)),
    ("RightShoulder", "Chest", (-4, 18, 0), None),
    ("RightArm", "RightShoulder", (-13, 0, 0), None),
    ("RightForeArm", "RightArm", (-28, 0, 0), None),
    ("RightHand", "RightForeArm", (-25, 0, 0), (-12, 0, 0)),
    ("LeftUpLeg", "Hips", (9, -6, 0), None),
    ("LeftLeg", "LeftUpLeg", (0, -42, 0), None),
    ("LeftFoot", "LeftLeg", (0, -41, 0), None),
    ("LeftToeBase", "LeftFoot", (0, -6, 13), (0, 0, 6)),
    ("RightUpLeg", "Hips", (-9, -6, 0), None),
    ("RightLeg", "RightUpLeg", (0, -42, 0), None),
    ("RightFoot", "RightLeg", (0, -41, 0), None),
    ("RightToeBase", "RightFoot", (0, -6, 13), (0, 0, 6)),
]

# Style parameters: gait period (s), speed (cm/s), then per joint the three angles
# [z, x, y] in degrees as constant + amplitude·sin(phase·k + lag).
_STYLES = {
    "neutral": dict(period=1.1, speed=125.0, lean=0.0, chin=0.0, shoulders=0.0,
                    arm_swing=16.0, elbow=18.0, stride=24.0, knee=30.0, twist=4.0),
    "proud": dict(period=1.25, speed=120.0, lean=-9.0, chin=-12.0, shoulders=12.0,
                  arm_swing=30.0, elbow=8.0, stride=27.0, knee=24.0, twist=8.0),
}


def demo_skeleton() -> Skeleton:
    """The demo's humanoid skeleton (21 joints)."""
    names = tuple(j[0] for j in _JOINTS)
    parents = np.array([-1 if p is None else names.index(p) for _, p, _, _ in _JOINTS])
    offsets = np.array([o for _, _, o, _ in _JOINTS], dtype=np.float64)
    channels = tuple(_ROOT if p is None else _ROT for _, p, _, _ in _JOINTS)
    ends = tuple(None if e is None else np.array(e, dtype=np.float64) for *_, e in _JOINTS)
    return Skeleton(names, parents, offsets, channels, ends)


def demo_walk(style: str = "neutral", seconds: float = 4.0, fps: int = 30, seed: int = 0) -> Motion:
    """A generated walk in the given style (``"neutral"`` or ``"proud"``)."""
    p = _STYLES[style]
    skeleton = demo_skeleton()
    n = int(round(seconds * fps))
    t = np.arange(n) / fps
    phase = 2 * np.pi * t / p["period"]
    s, c = np.sin(phase), np.cos(phase)
    rng = np.random.default_rng(seed)
    angles = {name: np.zeros((n, 3)) for name in skeleton.names}  # [z, x, y]

    def smooth_noise(scale: float) -> np.ndarray:
        kernel = np.hanning(9) / np.hanning(9).sum()
        raw = rng.normal(0.0, scale, (n + 8, 3))
        return np.stack([np.convolve(raw[:, i], kernel, mode="valid") for i in range(3)], axis=1)

    angles["Hips"][:] = np.stack([3 * s, 2 + 2 * np.sin(2 * phase), 5 * s], axis=1)
    angles["Spine"][:] = np.stack([-1.5 * s, p["lean"] * 0.4 + np.sin(2 * phase), -p["twist"] * 0.5 * s], axis=1)
    angles["Chest"][:] = np.stack([-s, p["lean"] * 0.6 + 0.5 * np.sin(2 * phase), -p["twist"] * s], axis=1)
    angles["Neck"][:] = np.stack([0.5 * s, p["chin"] * 0.4 + 2 + 0.5 * c, 1.5 * p["twist"] / 4 * s], axis=1)
    angles["Head"][:] = np.stack([0.5 * s, p["chin"] * 0.6 - 0.8 * np.sin(2 * phase), p["twist"] / 4 * s], axis=1)
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        leg_phase = phase if side == "Left" else phase + np.pi
        ls, lc = np.sin(leg_phase), np.cos(leg_phase)
        angles[f"{side}Shoulder"][:] = np.stack([sign * 2 * ls, 0 * ls, sign * p["shoulders"] + ls], axis=1)
        # arm hangs down (Z) and swings opposite to the leg of its side (Y)
        angles[f"{side}Arm"][:] = np.stack([-sign * 72 + 2 * lc, 4 * ls, -sign * p["arm_swing"] * ls], axis=1)
        angles[f"{side}ForeArm"][:] = np.stack(
            [0 * ls, 0 * ls, -sign * (p["elbow"] + 0.5 * p["elbow"] * (1 - ls))], axis=1
        )
        angles[f"{side}Hand"][:] = np.stack([sign * 4 * ls, 3 * lc, 0 * ls], axis=1)
        angles[f"{side}UpLeg"][:] = np.stack([sign * 2 * lc, -p["stride"] * ls - 4, sign * 3 * ls], axis=1)
        knee = 4 + p["knee"] * (1 + np.sin(leg_phase + 1.3))
        angles[f"{side}Leg"][:] = np.stack([0 * ls, knee, 0 * ls], axis=1)
        angles[f"{side}Foot"][:] = np.stack([sign * 2 * ls, 12 * np.sin(leg_phase - 0.6), 0 * ls], axis=1)
        angles[f"{side}ToeBase"][:] = np.stack([0 * ls, 10 * np.clip(np.sin(leg_phase - 1.8), 0, None), 0 * ls], axis=1)
    channels = np.zeros((n, skeleton.n_channels))
    for j, name in enumerate(skeleton.names):
        channels[:, skeleton.rotation_index[j]] = angles[name] + smooth_noise(0.4)
    channels[:, skeleton.position_index[0]] = np.stack(
        [2.5 * s, 93 + 2 * np.cos(2 * phase), p["speed"] * t], axis=1
    )
    return Motion(skeleton, np.round(channels, 4), 1.0 / fps, f"{1.0 / fps:.6f}")


def demo_clips(seed: int = 0) -> tuple[Motion, Motion]:
    """The demo's (neutral input, proud reference) pair: 4 s and 5 s at 30 fps."""
    return demo_walk("neutral", 4.0, seed=seed), demo_walk("proud", 5.0, seed=seed + 1)


@dataclass(frozen=True)
class DemoReport:
    """What :func:`run_demo` wrote and how close each joint came to the reference.

    ``before[j]`` and ``after[j]`` are 2-Wasserstein distances (degrees) of the input's and
    the output's per-joint distribution to the reference's (rotation vectors, as
    :func:`~motionstyle.evaluate.evaluate` measures them).
    """

    files: tuple[Path, ...]
    joints: tuple[str, ...]
    before: np.ndarray
    after: np.ndarray


def run_demo(out_dir: str | Path, *, overwrite: bool = False, joints: str = "all",
             preview: str | None = "mp4", progress=None, precision: int | str = "shortest") -> DemoReport:
    """Generate the demo clips, transfer the proud style, write three BVH files into ``out_dir``
    (values with ``precision`` decimals, or the shortest that read back exactly), and, unless
    ``preview`` is None, ``preview.mp4`` (or ``.gif``) and ``stats.png``.

    Raises
    ------
    InputError
        If ``out_dir`` is not a folder and cannot be made one.
    OutputError
        If a file to write exists and ``overwrite`` is False.

    Examples
    --------
    >>> import tempfile
    >>> report = run_demo(tempfile.mkdtemp(), preview=None)
    >>> [path.name for path in report.files]
    ['neutral_walk.bvh', 'proud_walk.bvh', 'neutral_walk_proud.bvh']
    >>> bool(report.after.mean() < report.before.mean())  # closer to the proud walk than before
    True
    """
    check_precision(precision)
    neutral, proud = demo_clips()
    transfer = StyleTransfer(joints=joints).fit(neutral, proud)
    styled = transfer.transform(neutral)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{printable(str(out))}: exists and is not a folder (the demo writes a folder of files)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{printable(str(out))}: cannot make the folder: {exc.strerror or exc}") from None
    files: tuple[Path, ...] = (out / "neutral_walk.bvh", out / "proud_walk.bvh", out / "neutral_walk_proud.bvh")
    pictures: tuple[Path, ...] = (out / f"preview.{preview}", out / "stats.png") if preview else ()
    for path in files + pictures:
        check_output_path(path, overwrite=overwrite)
    for motion, path in zip((neutral, proud, styled), files):
        write_bvh(motion, path, overwrite=overwrite, precision=precision)
    if preview:
        from .render.plot import plot_joint_stats
        from .render.preview import render_preview

        render_preview([neutral, proud, styled], pictures[0], labels=["neutral", "proud (reference)", "styled"],
                       overwrite=overwrite, progress=progress)
        plot_joint_stats(neutral, proud, styled, "LeftArm", pictures[1], overwrite=overwrite)
        files = files + pictures
    scores = evaluate(neutral, proud, styled)
    return DemoReport(files, scores.joints, scores.style_distance_before, scores.style_distance)
