"""File formats: parsing and formatting only, with atomic writes.

Examples
--------
A clip written and read back keeps every channel value:

>>> import motionstyle as ms, tempfile, pathlib
>>> walk = ms.demo_walk()
>>> path = pathlib.Path(tempfile.mkdtemp()) / "walk.bvh"
>>> write_bvh(walk, path)
>>> clip = read_bvh(path)
>>> clip.n_frames, clip.skeleton.names == walk.skeleton.names, bool((clip.channels == walk.channels).all())
(120, True, True)
"""

from .bvh import (
    BvhHeader,
    BvhSource,
    iter_bvh_frames,
    parse_bvh,
    read_bvh,
    read_bvh_header,
    write_bvh,
    write_bvh_chunks,
)
from .files import STDIN, STDOUT, Stdio, atomic_write, check_output_path

__all__ = [
    "STDIN",
    "STDOUT",
    "BvhHeader",
    "BvhSource",
    "Stdio",
    "atomic_write",
    "check_output_path",
    "iter_bvh_frames",
    "parse_bvh",
    "read_bvh",
    "read_bvh_header",
    "write_bvh",
    "write_bvh_chunks",
]
