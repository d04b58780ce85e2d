"""Style models: one or more reference clips pooled into per-joint distributions, saved to disk.

File format (``.style``, version 1)
-----------------------------------
A NumPy ``.npz`` archive, read with ``allow_pickle=False`` (no code can be loaded from it):

``metadata``
    UTF-8 JSON as a uint8 array: ``{"format": "motionstyle.style", "version": 1,
    "joints": [...], "orders": [...], "n_frames": N, "sources": [...]}``.
``euler_mean`` (J, 3), ``euler_cov`` (J, 3, 3), ``euler_first`` (J, 3), ``euler_gimbal`` (J,)
    Statistics of the unwrapped Euler angles in each joint's ``orders`` (degrees, ddof=0).
``rotvec_mean`` (J, 3), ``rotvec_cov`` (J, 3, 3), ``rotvec_anchor`` (J, 4)
    Statistics of rotation vectors (degrees) about each joint's mean rotation ``anchor``
    (quaternion x y z w).
``tilt_mean`` (1, 3), ``tilt_cov`` (1, 3, 3), ``tilt_anchor`` (1, 4), optional
    The pelvis tilt (for ``--root tilt``), present when metadata ``tilt_joint`` names the
    pelvis: rotation vectors of the root rotation's swing away from the up axis.

Loading checks the format name and version, every array's presence, shape and finiteness,
that covariances are symmetric positive semi-definite and anchors unit quaternions, and that
joint names are unique; anything else is a :class:`ModelError`.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import MotionStyleError, SkeletonError
from .io import atomic_write
from .motion import Motion
from .stats import JointStats, tilt_stats

FORMAT, VERSION = "motionstyle.style", 1
_ORDERS = {a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if len({a, b, c}) == 3}


class ModelError(MotionStyleError, ValueError):
    """A style model file that cannot be read: wrong format, version, shapes or values."""


@dataclass(frozen=True, eq=False)
class StyleModel:
    """Pooled statistics of a style, in both spaces.

    Attributes
    ----------
    euler, rotvec : JointStats
        The distributions in Euler and rotation-vector space, for the same joints.
    tilt : JointStats or None
        The pelvis tilt distribution, if the clips have a rotating root chain.
    sources : tuple of str
        The clips it was fitted on.
    """

    euler: JointStats
    rotvec: JointStats
    sources: tuple[str, ...] = ()
    tilt: JointStats | None = None

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names."""
        return self.euler.names

    def stats(self, space: str) -> JointStats:
        """The statistics for ``space`` (``"euler"`` or ``"rotvec"``)."""
        return self.rotvec if space == "rotvec" else self.euler


def fit_style_model(clips: list[Motion], sources: list[str] | tuple[str, ...] = ()) -> StyleModel:
    """Pool one or more clips of a style into a :class:`StyleModel`.

    The joints are those with rotation channels in every clip; angles are expressed in the
    first clip's rotation orders.
    """
    if not clips:
        raise ModelError("fitting a style model needs at least one clip")
    first = clips[0].skeleton
    names = [n for j, n in enumerate(first.names) if first.has_rotation(j)
             and all(n in c.skeleton and c.skeleton.has_rotation(c.skeleton.index(n)) for c in clips)]
    if not names:
        raise ModelError("the clips have no joint with rotations in common")
    orders = tuple(first.rotation_order(first.index(n)) for n in names)
    euler = JointStats.from_motions(clips, names, orders, "euler")
    rotvec = JointStats.from_motions(clips, names, orders, "rotvec")
    try:
        tilt = tilt_stats(clips)
    except SkeletonError:
        tilt = None
    return StyleModel(euler, rotvec, tuple(str(s) for s in sources), tilt)


def save_style_model(model: StyleModel, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write ``model`` as a versioned ``.npz`` (atomic; no pickle)."""
    e, r = model.euler, model.rotvec
    meta = {"format": FORMAT, "version": VERSION, "joints": list(e.names), "orders": list(e.orders),
            "n_frames": e.n_frames, "sources": list(model.sources),
            "tilt_joint": None if model.tilt is None else model.tilt.names[0],
            "tilt_order": None if model.tilt is None else model.tilt.orders[0]}
    arrays = {
        "metadata": np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8),
        "euler_mean": e.mean, "euler_cov": e.cov, "euler_first": e.first, "euler_gimbal": e.gimbal_fraction,
        "rotvec_mean": r.mean, "rotvec_cov": r.cov, "rotvec_anchor": r.anchor,
    }
    if model.tilt is not None:
        arrays |= {"tilt_mean": model.tilt.mean, "tilt_cov": model.tilt.cov, "tilt_anchor": model.tilt.anchor}
    with atomic_write(path, overwrite=overwrite) as handle:
        np.savez(handle, **arrays)


def load_style_model(path: str | os.PathLike[str]) -> StyleModel:
    """Read and validate a style model written by :func:`save_style_model`.

    Raises
    ------
    ModelError
        For anything but a complete, consistent model of a known version.
    """
    try:
        with open(path, "rb") as handle:
            if not zipfile.is_zipfile(handle):
                raise ModelError(f"{path}: not a motionstyle style model (not an .npz archive)")
            handle.seek(0)
            with np.load(handle, allow_pickle=False) as archive:
                arrays = {key: archive[key] for key in archive.files}
    except ModelError:
        raise
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ModelError(f"{path}: damaged style model ({exc.__class__.__name__}: {exc})") from None
    meta = _metadata(arrays, path)
    names, orders, n_frames = meta["joints"], meta["orders"], meta["n_frames"]
    n = len(names)
    shapes = {"euler_mean": (n, 3), "euler_cov": (n, 3, 3), "euler_first": (n, 3), "euler_gimbal": (n,),
              "rotvec_mean": (n, 3), "rotvec_cov": (n, 3, 3), "rotvec_anchor": (n, 4)}
    if meta.get("tilt_joint") is not None:
        shapes |= {"tilt_mean": (1, 3), "tilt_cov": (1, 3, 3), "tilt_anchor": (1, 4)}
    for key, shape in shapes.items():
        value = arrays.get(key)
        if value is None:
            raise ModelError(f"{path}: missing array {key!r}")
        if value.shape != shape or value.dtype.kind != "f":
            raise ModelError(f"{path}: array {key!r} has shape {value.shape} {value.dtype}, expected {shape} float")
        if not np.isfinite(value).all():
            raise ModelError(f"{path}: array {key!r} has NaN or infinite values")
    for key in [k for k in ("euler_cov", "rotvec_cov", "tilt_cov") if k in shapes]:
        cov = arrays[key]
        scale = max(1.0, float(np.abs(cov).max()))
        if np.abs(cov - cov.transpose(0, 2, 1)).max() > 1e-9 * scale or np.linalg.eigvalsh(cov).min() < -1e-9 * scale:
            raise ModelError(f"{path}: {key!r} is not a covariance (symmetric, positive semi-definite)")
    for key in [k for k in ("rotvec_anchor", "tilt_anchor") if k in shapes]:
        if np.abs(np.linalg.norm(arrays[key], axis=1) - 1).max() > 1e-6:
            raise ModelError(f"{path}: {key!r} holds non-unit quaternions")
    names, orders = tuple(names), tuple(orders)
    euler = JointStats(names, orders, arrays["euler_mean"], arrays["euler_cov"], n_frames,
                       arrays["euler_first"], arrays["euler_gimbal"])
    rotvec = replace(euler, mean=arrays["rotvec_mean"], cov=arrays["rotvec_cov"], space="rotvec",
                     anchor=arrays["rotvec_anchor"], first=np.zeros((n, 3)))
    tilt = None
    if meta.get("tilt_joint") is not None:
        tilt = JointStats((meta["tilt_joint"],), (meta["tilt_order"],), arrays["tilt_mean"], arrays["tilt_cov"],
                          n_frames, np.zeros((1, 3)), np.zeros(1), space="tilt", anchor=arrays["tilt_anchor"])
    return StyleModel(euler, rotvec, tuple(meta["sources"]), tilt)


def _metadata(arrays: dict, path) -> dict:
    raw = arrays.get("metadata")
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise ModelError(f"{path}: missing metadata")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"{path}: corrupt metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelError(f"{path}: not a motionstyle style model")
    if meta.get("version") != VERSION:
        raise ModelError(f"{path}: style model version {meta.get('version')!r}, this motionstyle reads {VERSION}")
    names, orders, n_frames = meta.get("joints"), meta.get("orders"), meta.get("n_frames")
    if (not isinstance(names, list) or not all(isinstance(x, str) and x for x in names)
            or len(set(names)) != len(names) or not names):
        raise ModelError(f"{path}: joint names must be a non-empty list of unique strings")
    if not isinstance(orders, list) or len(orders) != len(names) or not all(o in _ORDERS for o in orders):
        raise ModelError(f"{path}: one rotation order (like 'ZXY') per joint is required")
    if not isinstance(n_frames, int) or isinstance(n_frames, bool) or n_frames < 1:
        raise ModelError(f"{path}: n_frames must be a positive integer")
    if not isinstance(meta.get("sources", []), list):
        raise ModelError(f"{path}: sources must be a list")
    tilt_joint = meta.get("tilt_joint")
    if tilt_joint is not None and (not isinstance(tilt_joint, str) or meta.get("tilt_order") not in _ORDERS):
        raise ModelError(f"{path}: tilt_joint must be a joint name with a tilt_order")
    return meta


def load_reference(path: str | os.PathLike[str]) -> Motion | StyleModel:
    """A ``--style`` argument: a BVH clip, or a saved style model (told apart by content)."""
    from .io import read_bvh

    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
    except OSError as exc:
        raise MotionStyleError(f"{path}: cannot read: {exc.strerror}") from None
    is_model = magic == b"PK\x03\x04" or Path(path).suffix.lower() in (".style", ".npz")
    return load_style_model(path) if is_model else read_bvh(path)
