"""File formats: parsing and formatting only, with atomic writes."""

from .bvh import parse_bvh, read_bvh, write_bvh
from .files import atomic_write, check_output_path

__all__ = ["atomic_write", "check_output_path", "parse_bvh", "read_bvh", "write_bvh"]
