"""motionstyle: transfer the style of one motion-capture clip onto another (Kilias & Mousas 2017)."""

from .demo import demo_clips, demo_walk
from .errors import (
    BvhError,
    MotionStyleError,
    MotionStyleWarning,
    NotFittedError,
    OutputError,
    SettingsError,
    SkeletonError,
    StatisticsError,
)
from .groups import BodyGroups
from .io import read_bvh, write_bvh
from .motion import Motion
from .skeleton import Skeleton
from .stats import JointStats, gaussian_w2
from .stream import OnlineStyleStream, StyleStream
from .transfer import StyleTransfer

__all__ = [
    "BodyGroups",
    "BvhError",
    "JointStats",
    "OnlineStyleStream",
    "StyleStream",
    "StyleTransfer",
    "demo_clips",
    "demo_walk",
    "gaussian_w2",
    "Motion",
    "MotionStyleError",
    "MotionStyleWarning",
    "NotFittedError",
    "OutputError",
    "SettingsError",
    "Skeleton",
    "SkeletonError",
    "StatisticsError",
    "read_bvh",
    "write_bvh",
]
__version__ = "0.1.0"
