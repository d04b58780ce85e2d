"""File-to-file style transfer in bounded memory, with progress.

:func:`transfer_file` is the library's transfer on files: it fits a
:class:`~motionstyle.transfer.PartsTransfer` on a :class:`~motionstyle.io.BvhSource` (a file
of up to 1 GiB, an hour of 120 fps capture, is read once and kept; a larger one is read in
chunks on each pass, so it needs memory for one chunk) and writes ``transform_chunks`` of it.
With ``precision="shortest"`` the file is identical to
``write_bvh(transfer.fit(motion, ...).transform(motion))``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

from .errors import SettingsError, printable
from .io import BvhSource, write_bvh_chunks
from .io.bvh import check_precision
from .io.gltf import GltfExport, check_gltf_settings, write_gltf
from .motion import Motion
from .transfer import PartsTransfer, Reference, StyleTransfer

Progress = Callable[[int, int], None]
"""``progress(done, total)``: frames processed so far out of ``total`` (all passes)."""


def transfer_file(
    input_path: str | os.PathLike[str],
    parts: Sequence[tuple[StyleTransfer, Reference]],
    output_path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    positions: str = "all",
    precision: int | str = "input",
    chunk_frames: int = 16384,
    progress: Progress | None = None,
    timing_from: int | None = None,
) -> PartsTransfer:
    """Restyle the BVH file ``input_path`` and write ``output_path`` (atomically).

    Values not changed keep the input's text, so a diff of the two files shows only what the
    transfer changed (see :func:`~motionstyle.io.bvh.write_bvh_chunks`'s ``source``); the
    others are written with the decimals their channel has in the input.

    Parameters
    ----------
    parts : sequence of (StyleTransfer, reference)
        Each transfer's settings select its joints (disjoint between parts, at most one
        owning the root); its reference is a clip or a style model.
    positions : {"all", "root"}
        Position channels on every joint that has them, or on the roots only (see
        :func:`~motionstyle.io.bvh.write_bvh_chunks`).
    precision : "input", "shortest" or int
        How the values the transfer changed (all of them, when it retimes) are written: with
        the decimals their channel has in the input, the shortest decimal that reads back to
        the same float64, or that many decimals (see :func:`~motionstyle.io.bvh.write_bvh_chunks`).
    chunk_frames : int
        Frames per chunk: memory is proportional to it for files too large to keep.
    progress : callable, optional
        Called as ``progress(done, total)`` after each chunk of each pass.
    timing_from : int, optional
        The part whose timing retimes the whole clip (see :class:`~motionstyle.transfer.PartsTransfer`).

    Returns
    -------
    PartsTransfer
        The fitted transfer (``parts_`` holds each fitted part).

    Raises
    ------
    SettingsError
        For a bad setting (``precision`` too) or overlapping parts, before any frame is read.

    Examples
    --------
    With ``precision="shortest"``, the file written is byte for byte what the in-memory transfer writes:

    >>> import motionstyle as ms, tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> neutral, proud = ms.demo_clips()
    >>> ms.write_bvh(neutral, folder / "walk.bvh")
    >>> fitted = transfer_file(folder / "walk.bvh", [(ms.StyleTransfer(joints="upper-body"), proud)],
    ...                        folder / "walk_proud.bvh", precision="shortest")
    >>> len(fitted.parts_[0].joints_), ms.read_bvh(folder / "walk_proud.bvh").n_frames  # the upper body: its timing
    (12, 120)
    >>> in_memory = ms.StyleTransfer(joints="upper-body").fit(neutral, proud).transform(neutral)
    >>> ms.write_bvh(in_memory, folder / "in_memory.bvh")
    >>> (folder / "walk_proud.bvh").read_bytes() == (folder / "in_memory.bvh").read_bytes()
    True
    """
    check_precision(precision)
    transfer, source = _fit(input_path, parts, chunk_frames, progress, extra_passes=1, timing_from=timing_from)
    rows = transfer.transform_chunks(source.chunks(), source.skeleton)
    retimed = output_frames(transfer, source.n_frames) != source.n_frames
    # retimed, no line of the input is kept: every value goes in its channel's decimals
    written = source.precision() if retimed and precision == "input" else precision
    write_bvh_chunks(source.header.empty_motion(), output_frames(transfer, source.n_frames), rows, output_path,
                     overwrite=overwrite, positions=positions, source=None if retimed else source,
                     precision=written)
    return transfer


def output_frames(transfer: PartsTransfer, n_frames: int) -> int:
    """Frames the fitted ``transfer`` writes for its input of ``n_frames`` frames (another
    count when it retimes, see :mod:`motionstyle.timing`)."""
    timing = transfer.retiming()
    return n_frames if timing is None or timing[1] is None else timing[1].n_out


def transfer_to_motion(
    input_path: str | os.PathLike[str],
    parts: Sequence[tuple[StyleTransfer, Reference]],
    *,
    chunk_frames: int = 16384,
    progress: Progress | None = None,
    timing_from: int | None = None,
) -> tuple[PartsTransfer, Motion]:
    """:func:`transfer_file` into memory: the fitted transfer and the restyled clip (for
    writers that need the whole clip, such as glTF)."""
    transfer, source = _fit(input_path, parts, chunk_frames, progress, extra_passes=1, timing_from=timing_from)
    rows = np.vstack(list(transfer.transform_chunks(source.chunks(), source.skeleton)))
    return transfer, source.header.empty_motion().with_channels(rows)


def transfer_to_gltf(
    input_path: str | os.PathLike[str],
    parts: Sequence[tuple[StyleTransfer, Reference]],
    output_path: str | os.PathLike[str],
    *,
    unit: str | float | None = None,
    up: str | None = None,
    mesh: bool = True,
    overwrite: bool = False,
    chunk_frames: int = 16384,
    progress: Progress | None = None,
    timing_from: int | None = None,
) -> tuple[PartsTransfer, GltfExport]:
    """:func:`transfer_to_motion` written as glTF (``.glb``, or ``.gltf``) by
    :func:`~motionstyle.io.gltf.write_gltf` with ``unit``, ``up``, ``mesh`` and ``overwrite``:
    the file that exporting the restyled BVH file writes. The settings are checked before the
    file is read.

    Returns
    -------
    (PartsTransfer, GltfExport)
        The fitted transfer, and what :func:`~motionstyle.io.gltf.write_gltf` wrote.
    """
    check_gltf_settings(unit, up)
    transfer, motion = transfer_to_motion(input_path, parts, chunk_frames=chunk_frames, progress=progress,
                                          timing_from=timing_from)
    return transfer, write_gltf(motion, output_path, unit=unit, up=up, mesh=mesh, overwrite=overwrite)


def _fit(input_path: str | os.PathLike[str], parts: Sequence[tuple[StyleTransfer, Reference]], chunk_frames: int,
         progress: Progress | None, extra_passes: int,
         timing_from: int | None = None) -> tuple[PartsTransfer, BvhSource]:
    """The parts fitted on the file (settings checked before it is read), and its source."""
    if isinstance(parts, (str, os.PathLike)) or not all(
            isinstance(part, tuple) and len(part) == 2 and isinstance(part[0], StyleTransfer) for part in parts):
        raise SettingsError("parts must be a list of (StyleTransfer, reference) pairs, such as "
                            "[(StyleTransfer(), read_bvh('proud.bvh'))], got " + printable(repr(parts)[:200]))
    transfer = PartsTransfer([settings for settings, _ in parts], timing_from=timing_from)
    transfer.check_params()
    source = BvhSource(input_path, chunk_frames=chunk_frames, progress=progress)
    references = [reference for _, reference in parts]
    source.passes = extra_passes + transfer.fit_passes(source.skeleton, references)
    transfer.fit(source, references)
    return transfer, source
