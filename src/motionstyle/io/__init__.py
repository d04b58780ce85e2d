"""File formats: parsing and formatting only, with atomic writes."""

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
from .files import atomic_write, check_output_path

__all__ = [
    "BvhHeader",
    "BvhSource",
    "atomic_write",
    "check_output_path",
    "iter_bvh_frames",
    "parse_bvh",
    "read_bvh",
    "read_bvh_header",
    "write_bvh",
    "write_bvh_chunks",
]
