"""motionstyle: transfer the style of one motion-capture clip onto another (Kilias & Mousas 2017).

Examples
--------
Quick start on the embedded demo walks (a BVH file works the same, through :func:`read_bvh`):

>>> import motionstyle as ms
>>> neutral, proud = ms.demo_clips()
>>> styled = ms.StyleTransfer(joints="upper-body").fit(neutral, proud).transform(neutral)
>>> styled.n_frames == neutral.n_frames
True
"""

from .demo import demo_clips, demo_walk
from .errors import (
    BvhError,
    ModelError,
    MotionStyleError,
    MotionStyleWarning,
    NotFittedError,
    OutputError,
    SettingsError,
    SkeletonError,
    StatisticsError,
)
from .groups import BodyGroups
from .io import BvhSource, read_bvh, write_bvh
from .model import StyleModel, fit_style_model, load_style_model, save_style_model
from .motion import Motion
from .skeleton import Skeleton
from .spaces import EulerSpace, RotvecSpace, TiltSpace
from .stats import Gaussians, gaussian_w2
from .stream import OnlineStyleStream, StyleStream
from .transfer import PartsTransfer, StyleTransfer

__all__ = [
    "BodyGroups",
    "BvhError",
    "BvhSource",
    "EulerSpace",
    "Gaussians",
    "ModelError",
    "Motion",
    "MotionStyleError",
    "MotionStyleWarning",
    "NotFittedError",
    "OnlineStyleStream",
    "OutputError",
    "PartsTransfer",
    "RotvecSpace",
    "SettingsError",
    "Skeleton",
    "SkeletonError",
    "StatisticsError",
    "StyleModel",
    "StyleStream",
    "StyleTransfer",
    "TiltSpace",
    "demo_clips",
    "demo_walk",
    "fit_style_model",
    "gaussian_w2",
    "load_style_model",
    "read_bvh",
    "save_style_model",
    "write_bvh",
]
__version__ = "0.1.0"
