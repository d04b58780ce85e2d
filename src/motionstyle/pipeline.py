"""File-to-file style transfer in bounded memory, with progress.

:func:`transfer_file` reads the input twice in chunks — once to summarise each joint's
statistics (pooled chunk by chunk), once to map and write — so an hour of 120 fps capture
needs memory for one chunk, not for the clip. For a file of one chunk the result is
identical to ``write_bvh(StyleTransfer(...).fit(src, ref).transform(src))``. Several
transfers for disjoint joint sets ("parts": upper body after one style, legs after another)
are applied in one pass.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace

import numpy as np

from .errors import SettingsError
from .io import iter_bvh_frames, read_bvh, read_bvh_header, write_bvh, write_bvh_chunks
from .model import StyleModel
from .motion import Motion
from .rotations import (
    euler_to_quat,
    log_map_deg,
    quaternion_scatter,
    rotation_from_scatter,
    unwrap_chunks,
)
from .stats import JointStats
from .transfer import StyleTransfer, joint_columns, reference_stats

Progress = Callable[[int, int], None]
"""``progress(done, total)``: frames processed so far out of ``total`` (both passes)."""
Reference = Motion | StyleModel | JointStats


def transfer_file(
    input_path: str | os.PathLike[str],
    parts: Sequence[tuple[StyleTransfer, Reference]],
    output_path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    chunk_frames: int = 16384,
    progress: Progress | None = None,
) -> list[StyleTransfer]:
    """Restyle the BVH file ``input_path`` and write ``output_path`` (atomically).

    Parameters
    ----------
    parts : sequence of (StyleTransfer, reference)
        Each transfer's settings select its joints (disjoint between parts); its reference
        is a clip, a style model or statistics. The transfers are fitted here.
    chunk_frames : int
        Frames per chunk: memory is proportional to it.
    progress : callable, optional
        Called as ``progress(done, total)`` after each chunk of each pass.

    Returns
    -------
    list of StyleTransfer
        The fitted transfers.

    Raises
    ------
    SettingsError
        If two parts select the same joint.
    """
    header = read_bvh_header(input_path)
    skeleton = header.skeleton
    if any(t.root == "tilt" for t, _ in parts):  # the tilt split needs the whole clip
        motion = read_bvh(input_path)
        fitted = [t.fit(motion, ref) for t, ref in _checked(parts, skeleton)]
        for transfer in fitted:
            motion = transfer.transform(motion)
        write_bvh(motion, output_path, overwrite=overwrite)
        return fitted
    passes = 1 + sum(2 if t.space == "rotvec" else 1 for t, _ in parts)
    total, done = passes * header.frames, 0

    def chunks() -> Iterator[np.ndarray]:
        nonlocal done
        for rows in iter_bvh_frames(input_path, chunk_frames, header):
            yield rows
            done += rows.shape[0]
            if progress is not None:
                progress(done, total)

    plans = []
    for transfer, reference in _checked(parts, skeleton):
        if isinstance(reference, StyleModel):
            reference = reference.stats(transfer.space)
        names = transfer.common_joints(skeleton, reference)
        orders = tuple(skeleton.rotation_order(skeleton.index(n)) for n in names)
        plans.append((transfer, reference, names, orders))
    summaries = [_chunk_stats(chunks, skeleton, names, orders, transfer.space)
                 for transfer, _, names, orders in plans]
    for (transfer, reference, names, orders), source_stats in zip(plans, summaries):
        transfer.fit_stats(source_stats, reference_stats(reference, names, orders, transfer.space),
                           skeleton=skeleton)
    stream: Iterator[np.ndarray] = chunks()
    for transfer, *_ in plans:
        stream = transfer.transform_chunks(skeleton, stream)
    write_bvh_chunks(header.empty_motion(), header.frames, stream, output_path, overwrite=overwrite)
    return [p[0] for p in plans]


def _checked(parts, skeleton):
    seen: dict[str, int] = {}
    for k, (transfer, _) in enumerate(parts):
        for name in transfer.select_joints(skeleton):
            if name in seen:
                raise SettingsError(f"joint {name!r} is selected by style parts {seen[name] + 1} and {k + 1}")
            seen[name] = k
    return parts


def _chunk_stats(chunks: Callable[[], Iterator[np.ndarray]], skeleton, names, orders, space) -> JointStats:
    """Input statistics summarised chunk by chunk. Rotation vectors need the anchor (mean
    rotation over all frames) first, so they take two passes: scatter, then tangents."""
    columns = joint_columns(skeleton, names).ravel()
    names = tuple(names)
    if space == "rotvec":
        scatter = sum(quaternion_scatter(_quats(rows, columns, orders)) for rows in chunks())
        anchor = rotation_from_scatter(scatter)
        samples = (log_map_deg(anchor, _quats(rows, columns, orders)) for rows in chunks())
    else:
        anchor = None
        samples = (angles.reshape(angles.shape[0], -1, 3) for _, angles in unwrap_chunks(chunks(), columns))
    stats = None
    for sample in samples:
        part = replace(JointStats.from_angles(sample, names, orders), space=space, anchor=anchor)
        stats = part if stats is None else stats.combine(part)
    return stats


def _quats(rows: np.ndarray, columns: np.ndarray, orders: tuple[str, ...]) -> np.ndarray:
    return euler_to_quat(rows[:, columns].reshape(rows.shape[0], -1, 3), orders)
