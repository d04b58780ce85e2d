"""NumPy export for learning pipelines: a clip as plain arrays in one ``.npz`` file.

Written with :func:`numpy.savez` (atomically) and read with ``allow_pickle=False``: every
entry is a plain numeric, boolean or Unicode array, so ``np.load(path)`` works anywhere.

Layout (``J`` joints, ``C`` channels, ``F`` frames, ``E`` End Sites):

=================== ============ ========= ==================================================
key                 shape        dtype     meaning
=================== ============ ========= ==================================================
``format``          ()           str       ``"motionstyle.motion"``
``format_version``  ()           int64     ``1``
``channels``        (F, C)       float64   every frame's channel values as in the BVH file:
                                           degrees for rotations, file units for positions
``channel_names``   (C,)         str       each column's channel name, file spelling
                                           (``"Zrotation"``)
``channel_joints``  (C,)         int64     the joint each column belongs to
``frame_time``      ()           float64   seconds per frame
``frame_time_text`` ()           str       the ``Frame Time:`` literal of the source file, or
                                           ``""`` (then ``frame_time`` is what counts)
``joint_names``     (J,)         str       joint names in file order (depth first)
``parents``         (J,)         int64     parent joint, -1 for a root; ``parents[j] < j``
``offsets``         (J, 3)       float64   OFFSET from the parent, file units
``rotation_orders`` (J,)         str       intrinsic rotation order (``"ZXY"``), ``""`` if none
``has_end_site``    (J,)         bool      whether the joint has an End Site
``end_sites``       (J, 3)       float64   its End Site OFFSET (zeros where none)
``quaternions``     (F, J, 4)    float64   local rotation of each joint, scalar last (x, y, z,
                                           w); identity for joints without rotation channels
``positions``       (F, J, 3)    float64   world position of each joint (forward kinematics)
``end_positions``   (F, E, 3)    float64   world position of each End Site, in joint order
=================== ============ ========= ==================================================

:func:`read_npz` rebuilds the :class:`~motionstyle.motion.Motion` from the channels, the
skeleton entries and the timing (the derived ``rotation_orders``, ``quaternions`` and
positions are for the reader's convenience and not read back); the hierarchy text is then
formatted anew when written as BVH.

Examples
--------
>>> import motionstyle as ms, numpy as np, tempfile, pathlib
>>> walk = ms.demo_walk()
>>> path = pathlib.Path(tempfile.mkdtemp()) / "walk.npz"
>>> write_npz(walk, path)
>>> data = np.load(path, allow_pickle=False)
>>> data["quaternions"].shape, data["positions"].shape, str(data["joint_names"][0])
((120, 21, 4), (120, 21, 3), 'Hips')
>>> clip = read_npz(path)
>>> clip, bool((clip.channels == walk.channels).all()), clip.skeleton == walk.skeleton
(Motion(120 frames at 30 fps, 21 joints, 66 channels), True, True)
"""

from __future__ import annotations

import os
import zipfile
import zlib

import numpy as np

from ..errors import MotionError, MotionStyleError
from ..fk import forward_kinematics
from ..motion import Motion
from ..rotations import euler_to_quat
from ..skeleton import Skeleton
from .files import atomic_write

FORMAT = "motionstyle.motion"
FORMAT_VERSION = 1
_READ_BACK = ("format", "format_version", "channels", "channel_names", "channel_joints", "frame_time",
              "frame_time_text", "joint_names", "parents", "offsets", "has_end_site", "end_sites")
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a zip archive's first local header, or an empty one


def motion_arrays(motion: Motion) -> dict[str, np.ndarray]:
    """The arrays :func:`write_npz` saves, by key (see the module's layout table).

    Examples
    --------
    >>> import motionstyle as ms
    >>> arrays = motion_arrays(ms.demo_walk())
    >>> arrays["channels"].shape, arrays["channel_names"][:2].tolist(), arrays["end_positions"].shape
    ((120, 66), ['Xposition', 'Yposition'], (120, 5, 3))
    """
    skel = motion.skeleton
    orders = tuple(skel.rotation_order(j) for j in range(skel.n_joints))
    rotating = [j for j, order in enumerate(orders) if order]
    quats = np.zeros((motion.n_frames, skel.n_joints, 4))
    quats[..., 3] = 1.0
    if rotating:
        angles = motion.channels[:, skel.rotation_index[rotating]]
        quats[:, rotating] = euler_to_quat(angles, tuple(orders[j] for j in rotating))
    pose = forward_kinematics(motion)
    has_end = np.array([end is not None for end in skel.end_sites], dtype=bool)
    ends = np.array([np.zeros(3) if end is None else end for end in skel.end_sites], dtype=np.float64)
    return {
        "format": np.array(FORMAT),
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "channels": np.ascontiguousarray(motion.channels),
        "channel_names": np.array([name for chans in skel.channels for name in chans], dtype=str),
        "channel_joints": np.repeat(np.arange(skel.n_joints, dtype=np.int64), [len(c) for c in skel.channels]),
        "frame_time": np.array(motion.frame_time, dtype=np.float64),
        "frame_time_text": np.array(motion.frame_time_text or "", dtype=str),
        "joint_names": np.array(skel.names, dtype=str),
        "parents": skel.parents.astype(np.int64),
        "offsets": np.array(skel.offsets, dtype=np.float64),
        "rotation_orders": np.array(orders, dtype=str),
        "has_end_site": has_end,
        "end_sites": ends.reshape(skel.n_joints, 3),
        "quaternions": quats,
        "positions": pose.positions[:, : skel.n_joints],
        "end_positions": pose.positions[:, skel.n_joints :],
    }


def write_npz(motion: Motion, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Write ``motion`` as an ``.npz`` file (the module's layout), atomically.

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or cannot be written.
    MotionError
        If a value is NaN or infinite (:func:`read_npz` would refuse the file).
    """
    if not np.isfinite(motion.channels).all():
        raise MotionError(f"{path}: refusing to write NaN or infinite values")
    arrays = motion_arrays(motion)
    with atomic_write(path, overwrite=overwrite) as handle:
        np.savez(handle, **arrays)  # type: ignore[arg-type]


def read_npz(path: str | os.PathLike[str]) -> Motion:
    """Read a clip written by :func:`write_npz`.

    Returns
    -------
    Motion
        The channels bit for bit, the skeleton (names, parents, offsets, channels, End
        Sites; no hierarchy text) and the frame time (and its literal, if it had one).

    Raises
    ------
    MotionError
        If the file cannot be read, is not such a file (another ``.npz``, a pickle, a
        truncated or corrupt archive), or holds arrays that do not fit together; the message
        names the file.
    """
    try:
        # our own handle: np.load leaves the file it opened open when the archive is corrupt
        with open(path, "rb") as handle:
            if handle.read(4) not in _ZIP_MAGIC:
                raise MotionError(f"{path}: not an .npz file (no zip archive; write one with `motionstyle export`)")
            handle.seek(0)
            with np.load(handle, allow_pickle=False) as data:
                missing = [key for key in _READ_BACK if key not in data.files]
                if "format" in missing or str(data["format"]) != FORMAT:
                    raise MotionError(f"{path}: not a motionstyle motion file (no 'format' entry {FORMAT!r}; "
                                      "write one with `motionstyle export`)")
                arrays = {key: data[key] for key in _READ_BACK if key in data.files}
    except MotionError:
        raise
    except FileNotFoundError:
        raise MotionError(f"{path}: cannot read: no such file") from None
    except IsADirectoryError:
        raise MotionError(f"{path}: cannot read: is a directory") from None
    except OSError as exc:
        raise MotionError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, EOFError, KeyError, UnicodeDecodeError, zipfile.BadZipFile, zlib.error) as exc:
        raise MotionError(f"{path}: corrupt .npz file ({_reason(exc)})") from None
    if missing:
        raise MotionError(f"{path}: missing entries: {', '.join(missing)}")
    version = arrays["format_version"]
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != FORMAT_VERSION:
        raise MotionError(f"{path}: format version {version.tolist()!r}; this motionstyle reads version "
                          f"{FORMAT_VERSION}")
    try:
        return _motion_from(arrays)
    except MotionStyleError as exc:
        raise MotionError(f"{path}: {exc}") from None


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:200]


def _array(arrays: dict[str, np.ndarray], key: str, kinds: str, ndim: int) -> np.ndarray:
    value = arrays[key]
    if value.dtype.kind not in kinds or value.ndim != ndim:
        raise MotionError(f"entry '{key}' has dtype {value.dtype} and shape {value.shape}")
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        raise MotionError(f"entry '{key}' holds NaN or infinite values")
    return value


def _motion_from(arrays: dict[str, np.ndarray]) -> Motion:
    names = _array(arrays, "joint_names", "U", 1)
    n = len(names)
    parents = _array(arrays, "parents", "iu", 1)
    offsets = _array(arrays, "offsets", "f", 2)
    has_end = _array(arrays, "has_end_site", "b", 1)
    end_sites = _array(arrays, "end_sites", "f", 2)
    channel_names = _array(arrays, "channel_names", "U", 1)
    channel_joints = _array(arrays, "channel_joints", "iu", 1)
    channels = _array(arrays, "channels", "f", 2)
    frame_time = _array(arrays, "frame_time", "f", 0)
    frame_time_text = _array(arrays, "frame_time_text", "U", 0)
    if parents.shape != (n,) or offsets.shape != (n, 3) or has_end.shape != (n,) or end_sites.shape != (n, 3):
        raise MotionError(f"joint entries do not fit {n} joints: parents {parents.shape}, offsets "
                          f"{offsets.shape}, has_end_site {has_end.shape}, end_sites {end_sites.shape}")
    if channel_joints.shape != channel_names.shape:
        raise MotionError(f"channel_names {channel_names.shape} and channel_joints {channel_joints.shape} differ")
    if len(channel_joints) and (np.any(np.diff(channel_joints) < 0) or channel_joints[0] < 0
                                or channel_joints[-1] >= n):
        raise MotionError("channel_joints must be joint indices in file order")
    starts = np.searchsorted(channel_joints, np.arange(n + 1))
    per_joint = tuple(tuple(str(c) for c in channel_names[starts[j] : starts[j + 1]]) for j in range(n))
    skeleton = Skeleton(
        names=tuple(str(name) for name in names),
        parents=parents.astype(np.intp),
        offsets=offsets.astype(np.float64),
        channels=per_joint,
        end_sites=tuple(end.astype(np.float64) if has else None for end, has in zip(end_sites, has_end)),
    )
    text = str(frame_time_text) or None
    return Motion(skeleton, channels.astype(np.float64), float(frame_time), text)
