"""BVH files read and written as they were: the header (:mod:`.header`), reading whole, in
chunks or again and again (:mod:`.source`), and writing (:mod:`.writer`); the motion lines go
through the line codec (:mod:`motionstyle.io.lines`).

Examples
--------
>>> clip = parse_bvh(b"HIERARCHY\\nROOT Hips\\n{ OFFSET 0 0 0 CHANNELS 3 Zrotation Xrotation Yrotation\\n"
...                  b"End Site { OFFSET 0 1 0 } }\\nMOTION\\nFrames: 2\\nFrame Time: 0.04\\n0 1.5 2\\n3 4 5.25\\n")
>>> clip.n_frames, clip.channels[1].tolist()
(2, [3.0, 4.0, 5.25])
"""

from ..lines import MAX_POSITION, MAX_ROTATION, channel_bounds, max_line_bytes, parse_motion_lines, write_frames
from .header import MAX_DEPTH, MAX_HEADER_BYTES, BvhHeader, parse_hierarchy
from .source import BvhSource, iter_bvh_frames, parse_bvh, read_bvh, read_bvh_from, read_bvh_header
from .writer import check_precision, write_bvh, write_bvh_chunks

__all__ = [
    "MAX_DEPTH",
    "MAX_HEADER_BYTES",
    "MAX_POSITION",
    "MAX_ROTATION",
    "BvhHeader",
    "BvhSource",
    "channel_bounds",
    "check_precision",
    "iter_bvh_frames",
    "max_line_bytes",
    "parse_bvh",
    "parse_hierarchy",
    "parse_motion_lines",
    "read_bvh",
    "read_bvh_from",
    "read_bvh_header",
    "write_bvh",
    "write_bvh_chunks",
    "write_frames",
]
