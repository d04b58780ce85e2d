"""The portable layout of a BVH file (``positions="root"``): position channels on the roots only.

In BVH a joint's position channels replace its OFFSET (see :mod:`motionstyle.fk`), but
three.js, fairmotion and PyMO add them to it, and pybvh refuses them. :class:`PortableLayout`
rewrites a skeleton and its rows so that every reader places every joint the same: constant
positions become the OFFSET, a root's only child passes its movement to the root.

Examples
--------
>>> import numpy as np
>>> six = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
>>> skeleton = Skeleton(("Hips", "Leg"), np.array([-1, 0]), np.array([[5.0, 5, 5], [0, -9, 0]]), (six, six),
...                     (None, np.array([0.0, -5, 0])))
>>> rows = np.array([[1.0, 90, 2, 0, 0, 0, 0, -9.5, 0, 0, 0, 0]])
>>> layout = PortableLayout(skeleton, rows, "portable.bvh")
>>> layout.skeleton.channels[1], layout.skeleton.offsets.tolist()  # the root's only child keeps its OFFSET
(('Zrotation', 'Xrotation', 'Yrotation'), [[0.0, 0.0, 0.0], [0.0, -9.0, 0.0]])
>>> layout.rows(rows).tolist()  # and its movement (0 -0.5 0) goes to the root
[[1.0, 89.5, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
"""

from __future__ import annotations

import os

import numpy as np

from .errors import MotionError, printable
from .fk import forward_kinematics
from .motion import Motion
from .rotations import euler_to_quat, quat_apply
from .skeleton import POSITION_CHANNELS, Skeleton


class PortableLayout:
    """``positions="root"`` for rows of ``skeleton``: the skeleton written (without hierarchy
    text), its columns, and how each chunk of rows becomes them (see
    :func:`~motionstyle.io.bvh.write_bvh_chunks`).

    ``first`` is the first chunk of rows (its first frame gives the OFFSETs), ``path`` names
    the file in errors.
    """

    def __init__(self, skeleton: Skeleton, first: np.ndarray | None, path: str | os.PathLike[str]) -> None:
        self.source, self.path, self.done = skeleton, path, 0
        roots = set(np.flatnonzero(skeleton.parents < 0).tolist())
        self.hoists = [(r, skeleton.children[r][0]) for r in sorted(roots) if len(skeleton.children[r]) == 1
                       and skeleton.position_xyz(r).size and skeleton.position_xyz(skeleton.children[r][0]).size]
        hoisted = {child for _, child in self.hoists}
        frame = None if first is None or not first.shape[0] else first[0]
        offsets = skeleton.offsets.copy()
        folds: list[tuple[int, np.ndarray]] = []  # (joint, its X Y Z columns): positions that become the OFFSET
        for j in range(skeleton.n_joints):
            columns = skeleton.position_xyz(j)
            if j in roots and columns.size:
                offsets[j] = 0.0
            elif columns.size and j not in hoisted:
                folds.append((j, columns))
                if frame is not None:
                    offsets[j] = frame[columns]
        self.folds = [j for j, _ in folds]
        self.fold_columns = np.concatenate([c for _, c in folds]) if folds else np.zeros(0, np.intp)
        self.fold_values = offsets[self.folds].ravel()
        self.tolerance = 0.0 if frame is None else 1e-6 * _body_size(skeleton, frame)
        channels = tuple(chans if j in roots else tuple(c for c in chans if c.lower() not in POSITION_CHANNELS)
                         for j, chans in enumerate(skeleton.channels))
        self.columns = np.array([skeleton.channel_starts[j] + i for j, chans in enumerate(skeleton.channels)
                                 for i, c in enumerate(chans) if j in roots or c.lower() not in POSITION_CHANNELS],
                                dtype=np.intp)
        where = np.full(skeleton.n_channels, -1, dtype=np.intp)
        where[self.columns] = np.arange(self.columns.size)
        self.targets = [where[skeleton.position_xyz(root)] for root, _ in self.hoists]
        self.skeleton = Skeleton(skeleton.names, skeleton.parents, offsets, channels, skeleton.end_sites)

    def rows(self, rows: np.ndarray) -> np.ndarray:
        """``rows`` as written: the folded positions checked, the hoisted ones moved to the root."""
        self._check_folds(rows)
        out = rows[:, self.columns]
        skel = self.source
        for (root, child), target in zip(self.hoists, self.targets):
            step = rows[:, skel.position_xyz(child)] - skel.offsets[child]
            if skel.has_rotation(root):
                turn = euler_to_quat(rows[:, skel.rotation_index[root]][:, None], (skel.rotation_order(root),))
                step = quat_apply(turn[:, 0], step)
            out[:, target] = rows[:, skel.position_xyz(root)] + step
        self.done += rows.shape[0]
        return out

    def _check_folds(self, rows: np.ndarray) -> None:
        moved = np.abs(rows[:, self.fold_columns] - self.fold_values)
        if (moved <= self.tolerance).all():
            return
        far = moved.reshape(rows.shape[0], len(self.folds), 3).max(axis=2)
        frame, k = np.unravel_index(int(np.argmax(far)), far.shape)
        name = printable(repr(self.source.names[self.folds[k]]), 60)
        raise MotionError(f"{self.path}: --positions root cannot fold the position channels of joint {name} into "
                          f"its OFFSET: they move {far[frame, k]:.6g} units away from frame 1's (at frame "
                          f"{self.done + frame + 1}), more than {self.tolerance:.3g} (1e-6 of the body's size); "
                          "keep them with --positions all")


def _body_size(skeleton: Skeleton, frame: np.ndarray) -> float:
    """The largest extent of the pose of one frame (joints and End Sites), in file units."""
    points = forward_kinematics(Motion(skeleton, frame[None], 1.0)).positions[0]
    return float(np.ptp(points, axis=0).max())
