"""motionstyle: transfer the style of one motion-capture clip onto another (Kilias & Mousas 2017)."""

from .errors import (
    BvhError,
    MotionStyleError,
    MotionStyleWarning,
    NotFittedError,
    OutputError,
    SkeletonError,
    StatisticsError,
)
from .io import read_bvh, write_bvh
from .motion import Motion
from .skeleton import Skeleton

__all__ = [
    "BvhError",
    "Motion",
    "MotionStyleError",
    "MotionStyleWarning",
    "NotFittedError",
    "OutputError",
    "Skeleton",
    "SkeletonError",
    "StatisticsError",
    "read_bvh",
    "write_bvh",
]
__version__ = "0.1.0"
