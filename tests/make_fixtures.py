"""Generated clips for edge cases: any rotation order, wrap-around, still joints, odd text."""

from __future__ import annotations

import numpy as np

import motionstyle as ms

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def chain_skeleton(n_joints: int = 4, orders: str | tuple[str, ...] = "ZXY", names=None) -> ms.Skeleton:
    """A root with 6 channels and a chain of 3-channel joints, each in the given order."""
    if isinstance(orders, str):
        orders = (orders,) * n_joints
    names = tuple(names or [f"J{i}" for i in range(n_joints)])
    channels = tuple(
        (("Xposition", "Yposition", "Zposition") if i == 0 else ())
        + tuple(f"{axis}rotation" for axis in orders[i])
        for i in range(n_joints)
    )
    offsets = np.array([[0.0, 10.0 * (i > 0), 0.0] for i in range(n_joints)])
    ends = tuple(np.array([0.0, 5.0, 0.0]) if i == n_joints - 1 else None for i in range(n_joints))
    return ms.Skeleton(names, np.arange(n_joints) - 1, offsets, channels, ends)


def random_motion(skeleton: ms.Skeleton, n_frames: int = 200, seed: int = 0, scale: float = 20.0) -> ms.Motion:
    """Smooth correlated random angles (degrees) and a moving root."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4 * np.pi, n_frames)[:, None]
    values = np.zeros((n_frames, skeleton.n_channels))
    for j in range(skeleton.n_joints):
        cols = skeleton.rotation_index[j]
        mix = rng.normal(size=(3, 3))
        base = np.hstack([np.sin(t * (1 + k) + rng.uniform(0, 6)) for k in range(3)])
        values[:, cols] = scale * base @ mix + rng.normal(0, 10, 3) + rng.normal(0, 0.3, (n_frames, 3))
    values[:, skeleton.position_index[0]] = np.hstack([t, 90 + np.sin(t), 30 * t])
    return ms.Motion(skeleton, values, 1 / 30)


def wrap_deg(values: np.ndarray) -> np.ndarray:
    """Angles folded into [-180, 180)."""
    return (values + 180.0) % 360.0 - 180.0


def tree_skeleton(spec: list[tuple[str, str | None, tuple[float, float, float]]]) -> ms.Skeleton:
    """A skeleton from (name, parent name, offset) rows in depth-first order; ZXY everywhere."""
    names = tuple(row[0] for row in spec)
    parents = np.array([-1 if p is None else names.index(p) for _, p, _ in spec])
    rot = ("Zrotation", "Xrotation", "Yrotation")
    channels = tuple((("Xposition", "Yposition", "Zposition") + rot) if p is None else rot for _, p, _ in spec)
    return ms.Skeleton(names, parents, np.array([o for *_, o in spec], float), channels, (None,) * len(spec))


def cmu_skeleton() -> ms.Skeleton:
    """The CMU (cgspeed) hierarchy: Hips, LHipJoint/LeftUpLeg..., LowerBack/Spine/Spine1..."""
    spec = [("Hips", None, (0, 0, 0))]
    for side, x in (("L", 1), ("R", -1)):
        full = "Left" if side == "L" else "Right"
        spec += [(f"{side}HipJoint", "Hips", (0, 0, 0)), (f"{full}UpLeg", f"{side}HipJoint", (x * 5, -5, 0)),
                 (f"{full}Leg", f"{full}UpLeg", (0, -20, 0)), (f"{full}Foot", f"{full}Leg", (0, -20, 0)),
                 (f"{full}ToeBase", f"{full}Foot", (0, -2, 5))]
    spec += [("LowerBack", "Hips", (0, 2, 0)), ("Spine", "LowerBack", (0, 5, 0)), ("Spine1", "Spine", (0, 5, 0)),
             ("Neck", "Spine1", (0, 5, 0)), ("Neck1", "Neck", (0, 2, 0)), ("Head", "Neck1", (0, 3, 0))]
    for side, x in (("L", 1), ("R", -1)):
        full = "Left" if side == "L" else "Right"
        spec += [(f"{full}Shoulder", "Spine1", (x * 2, 4, 0)), (f"{full}Arm", f"{full}Shoulder", (x * 5, 0, 0)),
                 (f"{full}ForeArm", f"{full}Arm", (x * 10, 0, 0)), (f"{full}Hand", f"{full}ForeArm", (x * 10, 0, 0)),
                 (f"{full}FingerBase", f"{full}Hand", (x * 2, 0, 0)), (f"{side}Thumb", f"{full}Hand", (x, 0, 1))]
    return tree_skeleton(spec)


def mixamo_skeleton() -> ms.Skeleton:
    """The Mixamo hierarchy with ``mixamorig:`` names."""
    p = "mixamorig:"
    spec = [(f"{p}Hips", None, (0, 100, 0)), (f"{p}Spine", f"{p}Hips", (0, 10, 0)),
            (f"{p}Spine1", f"{p}Spine", (0, 10, 0)), (f"{p}Spine2", f"{p}Spine1", (0, 10, 0)),
            (f"{p}Neck", f"{p}Spine2", (0, 15, 0)), (f"{p}Head", f"{p}Neck", (0, 10, 0))]
    for side, x in (("Left", 1), ("Right", -1)):
        spec += [(f"{p}{side}Shoulder", f"{p}Spine2", (x * 6, 12, 0)),
                 (f"{p}{side}Arm", f"{p}{side}Shoulder", (x * 12, 0, 0)),
                 (f"{p}{side}ForeArm", f"{p}{side}Arm", (x * 27, 0, 0)),
                 (f"{p}{side}Hand", f"{p}{side}ForeArm", (x * 27, 0, 0))]
    for side, x in (("Left", 1), ("Right", -1)):
        spec += [(f"{p}{side}UpLeg", f"{p}Hips", (x * 9, -6, 0)), (f"{p}{side}Leg", f"{p}{side}UpLeg", (0, -42, 0)),
                 (f"{p}{side}Foot", f"{p}{side}Leg", (0, -41, 0)), (f"{p}{side}ToeBase", f"{p}{side}Foot", (0, -6, 13))]
    return tree_skeleton(spec)


def batch_command(folder, n_takes: int, n_frames: int) -> list[str]:
    """Write ``n_takes`` generated takes into ``folder/in`` and a reference, and return the
    ``motionstyle batch`` command (one worker) that restyles them into ``folder/out``."""
    import sys

    skel = chain_skeleton(12)
    (folder / "in").mkdir()
    for k in range(n_takes):
        ms.write_bvh(random_motion(skel, n_frames, seed=k), folder / "in" / f"take{k}.bvh")
    ms.write_bvh(random_motion(skel, 500, seed=99), folder / "ref.bvh")
    return [sys.executable, "-m", "motionstyle", "batch", str(folder / "in"), "--style", str(folder / "ref.bvh"),
            "-o", str(folder / "out"), "--workers", "1"]
