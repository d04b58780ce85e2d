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
``euler_flips`` (J,), optional
    Frames with single-frame Euler flips per joint (a diagnostic).
``tilt_mean`` (1, 3), ``tilt_cov`` (1, 3, 3), ``tilt_anchor`` (1, 4), ``tilt_up`` (1, 3) optional
    The pelvis tilt (for ``--root tilt``), present when metadata ``tilt_joint`` names the
    pelvis: rotation vectors of the root rotation's swing away from the up axis ``tilt_up``.

Each space's arrays are what its :meth:`~motionstyle.spaces.SampleSpace.arrays` gives, prefixed
with the space's name, beside its Gaussians' ``mean`` and ``cov``.

Loading checks the format name and version, every array's presence, shape and finiteness,
that covariances are symmetric positive semi-definite and anchors unit quaternions, and that
joint names are unique; anything else is a :class:`ModelError`.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, ModelError, SettingsError, SkeletonError
from .fk import up_axis
from .groups import BodyGroups
from .io import atomic_write
from .motion import Motion
from .spaces import SPACES, EulerSpace, JointLayout, RotvecSpace, SampleSpace, TiltSpace, make_space
from .stats import Gaussians

FORMAT, VERSION = "motionstyle.style", 1
_ORDERS = {a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if len({a, b, c}) == 3}

__all__ = ["ModelError", "StyleModel", "fit_style_model", "load_reference", "load_style_model", "save_style_model"]


@dataclass(frozen=True, eq=False)
class StyleModel:
    """Pooled distributions of a style: per sample space, its fitted anchors and Gaussians.

    Attributes
    ----------
    joints : tuple of str
        Joint names (the ``euler`` and ``rotvec`` spaces hold all of them).
    orders : tuple of str
        Each joint's rotation order in the fitted clips.
    spaces : dict of str to (SampleSpace, Gaussians)
        ``"euler"`` and ``"rotvec"`` for the joints; ``"tilt"`` for the pelvis, if the clips
        have a rotating root chain.
    sources : tuple of str
        The clips it was fitted on.
    """

    joints: tuple[str, ...]
    orders: tuple[str, ...]
    spaces: dict[str, tuple[SampleSpace, Gaussians]]
    sources: tuple[str, ...] = ()

    @property
    def n_frames(self) -> int:
        """Frames the model was fitted on."""
        return next(iter(self.spaces.values()))[1].n_frames

    @property
    def pelvis(self) -> str | None:
        """The joint of the pelvis tilt distribution, if the model has one."""
        tilt = self.spaces.get(TiltSpace.name)
        return None if tilt is None else tilt[1].names[0]

    def _entry(self, space: str) -> tuple[SampleSpace, Gaussians]:
        if space not in self.spaces:
            known = ", ".join(self.spaces)
            raise SettingsError(f"this style model has no {space!r} statistics; it has {known}")
        return self.spaces[space]

    def stats(self, space: str) -> Gaussians:
        """The Gaussians in ``space`` (``"euler"``, ``"rotvec"`` or ``"tilt"``).

        Raises
        ------
        SettingsError
            For a space the model does not hold.
        """
        return self._entry(space)[1]

    def space(self, space: str) -> SampleSpace:
        """The fitted sample space ``space`` (see :meth:`stats`)."""
        return self._entry(space)[0]

    def fitted(self, space: str, names: tuple[str, ...], orders: tuple[str, ...],
               up: np.ndarray | None = None) -> tuple[SampleSpace, Gaussians]:
        """The fitted space and Gaussians of the named joints, decoding Euler triples in
        ``orders`` (the input's), with the input's ``up`` axis for the tilt space.

        Raises
        ------
        SettingsError
            For a space the model does not hold.
        SkeletonError
            For an Euler model in other rotation orders than ``orders``, a joint it lacks,
            or a tilt fitted with another up axis.
        """
        fitted_space, gaussians = self._entry(space)
        missing = [n for n in names if n not in gaussians.names]
        if missing:
            raise SkeletonError(f"the style model has no joint {missing[0]!r}")
        rows = [gaussians.names.index(n) for n in names]
        chosen = fitted_space.subset(rows, orders)
        if isinstance(chosen, TiltSpace) and up is not None:
            chosen = chosen.with_up(up)
        return chosen, gaussians.subset(names)


def fit_style_model(clips: list[Motion], sources: list[str] | tuple[str, ...] = ()) -> StyleModel:
    """Pool one or more clips of a style into a :class:`StyleModel`.

    The joints are those with rotation channels in every clip; angles are expressed in the
    first clip's rotation orders. Each space is fitted on all the clips together, as a
    transfer fits it on one (:meth:`~motionstyle.spaces.SampleSpace.fit`).

    Raises
    ------
    ModelError
        Without clips, or if the clips have no joint with rotations in common.

    Examples
    --------
    Fit, save, load, and use the model wherever a reference clip is taken:

    >>> import motionstyle as ms, tempfile, pathlib
    >>> neutral, proud = ms.demo_clips()
    >>> model = fit_style_model([proud], sources=["proud_walk.bvh"])
    >>> len(model.joints), model.n_frames, sorted(model.spaces), model.pelvis
    (21, 150, ['euler', 'rotvec', 'tilt'], 'Hips')
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "proud.style"
    >>> save_style_model(model, path)
    >>> loaded = load_style_model(path)
    >>> loaded.joints == model.joints, loaded.sources
    (True, ('proud_walk.bvh',))
    >>> from_model = ms.StyleTransfer().fit(neutral, loaded).transform(neutral)
    >>> from_clip = ms.StyleTransfer().fit(neutral, proud).transform(neutral)
    >>> bool((from_model.channels == from_clip.channels).all())
    True
    """
    if not clips:
        raise ModelError("fitting a style model needs at least one clip")
    first = clips[0].skeleton
    names = tuple(n for j, n in enumerate(first.names) if first.has_rotation(j)
                  and all(n in c.skeleton and c.skeleton.has_rotation(c.skeleton.index(n)) for c in clips))
    if not names:
        raise ModelError("the clips have no joint with rotations in common")
    orders = JointLayout.of(first, names).orders
    spaces = {name: _fit_pooled(make_space(name, orders), clips, names) for name in SPACES}
    pelvis = {BodyGroups.from_skeleton(c.skeleton).pelvis for c in clips}
    ups = {tuple(up_axis(c)) for c in clips}
    found = pelvis.pop() if len(pelvis) == 1 else None
    if found is not None and len(ups) == 1:
        joint = (found,)
        tilt_order = JointLayout.of(first, joint).orders
        spaces[TiltSpace.name] = _fit_pooled(TiltSpace(tilt_order, np.array(ups.pop())), clips, joint)
    return StyleModel(names, orders, spaces, tuple(str(s) for s in sources))


def _fit_pooled(space: SampleSpace, clips: list[Motion], names: tuple[str, ...]) -> tuple[SampleSpace, Gaussians]:
    blocks = [JointLayout.of(c.skeleton, names).angle_blocks(c, space.orders) for c in clips]
    space.fit(blocks)
    return space, space.gaussians(blocks, names)


def save_style_model(model: StyleModel, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write ``model`` as a versioned ``.npz`` (atomic; no pickle)."""
    tilt = model.spaces.get(TiltSpace.name)
    meta = {"format": FORMAT, "version": VERSION, "joints": list(model.joints), "orders": list(model.orders),
            "n_frames": model.n_frames, "sources": list(model.sources),
            "tilt_joint": None if tilt is None else tilt[1].names[0],
            "tilt_order": None if tilt is None else tilt[0].orders[0]}
    arrays = {"metadata": np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)}
    for name, (space, gaussians) in model.spaces.items():
        arrays |= {f"{name}_mean": gaussians.mean, f"{name}_cov": gaussians.cov}
        arrays |= {f"{name}_{key}": value for key, value in space.arrays().items()}
    with atomic_write(path, overwrite=overwrite) as handle:
        np.savez(handle, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle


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
    optional = {"euler_flips": (n,), "tilt_up": (1, 3)}
    if meta.get("tilt_joint") is not None:
        shapes |= {"tilt_mean": (1, 3), "tilt_cov": (1, 3, 3), "tilt_anchor": (1, 4)}
    for key, shape in shapes.items() | {k: v for k, v in optional.items() if k in arrays}.items():
        value = arrays.get(key)
        if value is None:
            raise ModelError(f"{path}: missing array {key!r}")
        kinds = "fi" if key == "euler_flips" else "f"
        if value.shape != shape or value.dtype.kind not in kinds:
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

    def entry(name: str, cls: type[SampleSpace], joints: tuple[str, ...], joint_orders: tuple[str, ...]):
        own = {k[len(name) + 1:]: v for k, v in arrays.items() if k.startswith(f"{name}_")}
        gaussians = Gaussians(joints, own.pop("mean"), own.pop("cov"), n_frames)
        return cls.from_arrays(joint_orders, own), gaussians

    spaces = {"euler": entry("euler", EulerSpace, names, orders), "rotvec": entry("rotvec", RotvecSpace, names, orders)}
    if meta.get("tilt_joint") is not None:
        spaces["tilt"] = entry("tilt", TiltSpace, (meta["tilt_joint"],), (meta["tilt_order"],))
    return StyleModel(names, orders, spaces, tuple(meta["sources"]))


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
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    is_model = magic == b"PK\x03\x04" or Path(path).suffix.lower() in (".style", ".npz")
    return load_style_model(path) if is_model else read_bvh(path)
