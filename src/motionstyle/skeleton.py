"""Skeleton: joint names, hierarchy, offsets and each joint's channels as written in the file.

Conventions
-----------
* Joints are numbered in file order (depth first); ``parents[j] < j`` and roots have -1.
* A joint's rotation order is the order of its rotation channels, read as an *intrinsic*
  upper-case SciPy sequence: ``CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation
  Yrotation`` gives ``"ZXY"``, i.e. R = Rz · Rx · Ry, angles in channel order [z, x, y].
* Offsets and positions are in file units; angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import SkeletonError, did_you_mean, printable

POSITION_CHANNELS = ("xposition", "yposition", "zposition")
ROTATION_CHANNELS = ("xrotation", "yrotation", "zrotation")
VALID_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A BVH hierarchy.

    Parameters
    ----------
    names : tuple of str
        Joint names in file order, unique.
    parents : ndarray of shape (n_joints,)
        Parent index of each joint, -1 for a root.
    offsets : ndarray of shape (n_joints, 3)
        Joint offsets from the parent, in file units.
    channels : tuple of tuple of str
        Each joint's channel names, in file order and spelling.
    end_sites : tuple of (ndarray of shape (3,) or None)
        The End Site offset below each joint, if it has one.
    hierarchy_text : str or None
        The hierarchy exactly as read (from ``HIERARCHY`` up to ``MOTION``); the writer
        reproduces it verbatim. ``None`` for skeletons built in code: the writer formats one.

    Examples
    --------
    >>> import motionstyle as ms
    >>> skeleton = ms.demo_walk().skeleton
    >>> skeleton.n_joints, skeleton.n_channels
    (21, 66)
    >>> arm = skeleton.index("LeftArm")
    >>> skeleton.names[skeleton.parents[arm]], skeleton.rotation_order(arm), skeleton.position_axes(0)
    ('LeftShoulder', 'ZXY', 'XYZ')
    >>> "Tail" in skeleton
    False
    >>> skeleton.index("Tail")
    Traceback (most recent call last):
        ...
    motionstyle.errors.SkeletonError: no joint named 'Tail'

    Skeletons compare by value (names, parents, offsets, channels, End Sites; not the
    hierarchy text), so a clip read from a file matches the skeleton it was written from:

    >>> import dataclasses
    >>> dataclasses.replace(skeleton, hierarchy_text="HIERARCHY ...") == skeleton
    True
    >>> skeleton
    Skeleton(21 joints, 66 channels, root 'Hips')
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[np.ndarray | None, ...]
    hierarchy_text: str | None = None

    def __post_init__(self) -> None:
        n = len(self.names)
        parents = np.asarray(self.parents, dtype=np.intp)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(n, 3)
        if parents.shape != (n,) or len(self.channels) != n or len(self.end_sites) != n:
            raise SkeletonError("names, parents, offsets, channels and end_sites differ in length")
        if len(set(self.names)) != n:
            raise SkeletonError("joint names are not unique")
        if np.any(parents >= np.arange(n)):
            raise SkeletonError("every parent must come before its child")
        for name, chans in zip(self.names, self.channels):
            kinds = [c.lower() for c in chans]
            if any(k not in VALID_CHANNELS for k in kinds) or len(set(kinds)) != len(kinds):
                raise SkeletonError(f"joint {name!r}: invalid channels {' '.join(chans)}")
            n_rot = sum(k in ROTATION_CHANNELS for k in kinds)
            if n_rot not in (0, 3):
                raise SkeletonError(f"joint {name!r}: needs 0 or 3 rotation channels, got {n_rot}")
        for arr in (parents, offsets):
            arr.flags.writeable = False
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)

    # ------------------------------------------------------------------ value semantics
    def __eq__(self, other: object) -> bool:
        """Equal if names, parents, offsets, channels (names and spelling) and End Sites are.

        The hierarchy text is not compared: it is only how the same hierarchy was written.
        """
        if not isinstance(other, Skeleton):
            return NotImplemented
        if self is other:
            return True
        return (
            self.names == other.names
            and self.channels == other.channels
            and np.array_equal(self.parents, other.parents)
            and np.array_equal(self.offsets, other.offsets)
            and all(
                (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
                for a, b in zip(self.end_sites, other.end_sites)
            )
        )

    def __hash__(self) -> int:
        # from the names only: equal skeletons have equal names (caches keyed by skeleton,
        # such as the body groups', then share one entry, which depends only on compared fields)
        return self._hash

    @cached_property
    def _hash(self) -> int:
        return hash(self.names)

    def __repr__(self) -> str:
        roots = [repr(self.names[j]) for j in np.flatnonzero(self.parents < 0)]
        return (f"Skeleton({self.n_joints} joints, {self.n_channels} channels, "
                f"root{'s' if len(roots) > 1 else ''} {', '.join(roots)})")

    # ------------------------------------------------------------------ sizes and lookups
    @property
    def n_joints(self) -> int:
        """Number of joints (End Sites not counted)."""
        return len(self.names)

    @cached_property
    def channel_starts(self) -> np.ndarray:
        """Index of each joint's first channel in a motion row, shape (n_joints,)."""
        counts = np.array([len(c) for c in self.channels], dtype=np.intp)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)

    @cached_property
    def n_channels(self) -> int:
        """Number of values per motion row."""
        return sum(len(c) for c in self.channels)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {name: j for j, name in enumerate(self.names)}

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; :class:`SkeletonError` if there is none."""
        try:
            return self._index[name]
        except KeyError:
            raise SkeletonError(f"no joint named {printable(repr(name))}{did_you_mean(name, self.names)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """Children of each joint, in file order."""
        kids: list[list[int]] = [[] for _ in self.names]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        return tuple(tuple(k) for k in kids)

    def subtree(self, j: int) -> list[int]:
        """``j`` and all joints below it, in file order."""
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(reversed(self.children[k]))
        return sorted(out)

    # ------------------------------------------------------------------ channels
    def _channel_index(self, kinds: tuple[str, ...]) -> np.ndarray:
        index = np.full((self.n_joints, 3), -1, dtype=np.intp)
        for j, chans in enumerate(self.channels):
            picked = [i for i, c in enumerate(chans) if c.lower() in kinds]
            if len(picked) == 3:
                index[j] = self.channel_starts[j] + np.array(picked)
        index.flags.writeable = False
        return index

    @cached_property
    def rotation_index(self) -> np.ndarray:
        """Column of each joint's three rotation channels in channel order, shape (n_joints, 3); -1 if none."""
        return self._channel_index(ROTATION_CHANNELS)

    @cached_property
    def position_index(self) -> np.ndarray:
        """Column of each joint's X, Y, Z position channels in channel order, shape (n_joints, 3); -1 if none."""
        return self._channel_index(POSITION_CHANNELS)

    def position_xyz(self, j: int) -> np.ndarray:
        """Columns of joint ``j``'s position channels in X, Y, Z order (whatever their order in
        the file), empty if it has not all three: what its translation is read from."""
        columns = self.position_index[j]
        if columns[0] < 0:
            return columns[:0]
        return columns[np.argsort([ord(axis) for axis in self.position_axes(j)])]

    def has_rotation(self, j: int) -> bool:
        """Whether joint ``j`` has rotation channels."""
        return bool(self.rotation_index[j, 0] >= 0)

    def rotation_order(self, j: int) -> str:
        """Intrinsic rotation order of joint ``j`` (e.g. ``"ZXY"``), ``""`` if it has no rotation."""
        return "".join(c[0].upper() for c in self.channels[j] if c.lower() in ROTATION_CHANNELS)

    def position_axes(self, j: int) -> str:
        """Axes of joint ``j``'s position channels in channel order (e.g. ``"XYZ"``), ``""`` if none."""
        return "".join(c[0].upper() for c in self.channels[j] if c.lower() in POSITION_CHANNELS)

    # ------------------------------------------------------------------ text
    def to_hierarchy_text(self, newline: str = "\n") -> str:
        """The hierarchy as BVH text: verbatim if read from a file, else formatted."""
        if self.hierarchy_text is not None:
            return self.hierarchy_text
        lines = ["HIERARCHY"]

        def emit(j: int, depth: int) -> None:
            pad = "  " * depth
            keyword = "ROOT" if self.parents[j] < 0 else "JOINT"
            lines.append(f"{pad}{keyword} {self.names[j]}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}  OFFSET {_fmt3(self.offsets[j])}")
            lines.append(f"{pad}  CHANNELS {len(self.channels[j])} {' '.join(self.channels[j])}".rstrip())
            for child in self.children[j]:
                emit(child, depth + 1)
            end = self.end_sites[j]
            if end is not None:
                lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {_fmt3(end)}", f"{pad}  }}"])
            lines.append(f"{pad}}}")

        for root in np.flatnonzero(self.parents < 0):
            emit(int(root), 0)
        return newline.join(lines) + newline


def name_problem(name: str) -> str | None:
    """Why a joint name read from a file is refused, or None: a control character (ESC, BEL,
    the C1 codes), or an invisible formatting character (bidirectional overrides such as
    U+202E, zero-width spaces and joiners, U+FEFF), which would make the name print as another.

    >>> name_problem("Hips"), name_problem("Le\x1bg"), name_problem("Hi\u202eps")
    (None, 'contains a control character', 'contains the invisible formatting character U+202E')
    """
    if name.isprintable():
        return None
    import unicodedata

    for c in name:
        category = unicodedata.category(c)
        if category == "Cc":
            return "contains a control character"
        if category == "Cf":
            return f"contains the invisible formatting character U+{ord(c):04X}"
    return None


def _fmt3(values: np.ndarray) -> str:
    return " ".join(repr(float(v)).removesuffix(".0") for v in values)
