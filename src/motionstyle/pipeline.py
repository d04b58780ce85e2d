"""File-to-file style transfer in bounded memory, with progress.

:func:`transfer_file` reads the input twice in chunks — once to summarise each joint's
statistics (pooled chunk by chunk), once to map and write — so an hour of 120 fps capture
needs memory for one chunk, not for the clip. For a file of one chunk the result is
identical to ``write_bvh(StyleTransfer(...).fit(src, ref).transform(src))``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import numpy as np

from .io import iter_bvh_frames, read_bvh_header, write_bvh_chunks
from .motion import Motion
from .rotations import unwrap_chunks
from .stats import JointStats
from .transfer import StyleTransfer, joint_columns, reference_stats

Progress = Callable[[int, int], None]
"""``progress(done, total)``: frames processed so far out of ``total`` (both passes)."""


def transfer_file(
    input_path: str | os.PathLike[str],
    reference: Motion | JointStats,
    output_path: str | os.PathLike[str],
    transfer: StyleTransfer | None = None,
    *,
    overwrite: bool = False,
    chunk_frames: int = 16384,
    progress: Progress | None = None,
) -> StyleTransfer:
    """Restyle the BVH file ``input_path`` after ``reference`` and write ``output_path``.

    Parameters
    ----------
    input_path, output_path : path
        Input and output BVH files; the output is written atomically.
    reference : Motion or JointStats
        The style: a clip or its statistics.
    transfer : StyleTransfer, optional
        Settings (joints, method, ...); it is fitted here and returned.
    chunk_frames : int
        Frames per chunk: memory is proportional to it.
    progress : callable, optional
        Called as ``progress(done, total)`` after each chunk of each pass.

    Returns
    -------
    StyleTransfer
        The fitted transfer.
    """
    transfer = transfer or StyleTransfer()
    header = read_bvh_header(input_path)
    skeleton = header.skeleton
    names = transfer.common_joints(skeleton, reference)
    orders = tuple(skeleton.rotation_order(skeleton.index(n)) for n in names)
    columns = joint_columns(skeleton, names).ravel()
    total = 2 * header.frames
    done = 0

    def chunks() -> Iterator[np.ndarray]:
        nonlocal done
        for rows in iter_bvh_frames(input_path, chunk_frames, header):
            yield rows
            done += rows.shape[0]
            if progress is not None:
                progress(done, total)

    source_stats = None
    for _, angles in unwrap_chunks(chunks(), columns):
        part = JointStats.from_angles(angles.reshape(angles.shape[0], -1, 3), tuple(names), orders)
        source_stats = part if source_stats is None else source_stats.combine(part)
    transfer.fit_stats(source_stats, reference_stats(reference, names, orders))
    write_bvh_chunks(header.empty_motion(), header.frames, transfer.transform_chunks(skeleton, chunks()),
                     output_path, overwrite=overwrite)
    return transfer
