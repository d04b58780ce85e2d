"""motionstyle: transfer the style of one motion-capture clip onto another (Kilias & Mousas 2017).

The names below are re-exported lazily: ``import motionstyle`` loads nothing heavy, and each
name imports its module on first use (so the command line starts in a few milliseconds).

Examples
--------
Quick start on the embedded demo walks (a BVH file works the same, through :func:`read_bvh`):

>>> import motionstyle as ms
>>> neutral, proud = ms.demo_clips()
>>> styled = ms.StyleTransfer().fit(neutral, proud).transform(neutral)
>>> neutral.n_frames, styled.n_frames  # at the proud walk's tempo (timing="cadence"; "keep" keeps 120)
(120, 136)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .options import __version__

_EXPORTS = {
    "demo": ["demo_clips", "demo_walk"],
    "errors": ["BvhError", "InputError", "ModelError", "MotionError", "MotionStyleError", "MotionStyleWarning",
               "NotFittedError", "OutputError", "SettingsError", "SkeletonError", "StatisticsError", "StreamError"],
    "feet": ["FootCleanup"],
    "groups": ["BodyGroups"],
    "io": ["BvhSource", "read_bvh", "write_bvh"],
    "io.asf": ["read_asf_amc"],
    "io.gltf": ["write_gltf"],
    "model": ["StyleModel", "fit_style_model", "load_style_model", "save_style_model"],
    "motion": ["ClipSource", "Motion"],
    "skeleton": ["Skeleton"],
    "spaces": ["EulerSpace", "RotvecSpace", "TiltSpace"],
    "stats": ["Gaussians", "gaussian_w2"],
    "stream": ["OnlineStyleStream", "StyleStream"],
    "transfer": ["PartsTransfer", "StyleTransfer"],
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = [
    "BodyGroups",
    "BvhError",
    "BvhSource",
    "ClipSource",
    "EulerSpace",
    "FootCleanup",
    "Gaussians",
    "InputError",
    "ModelError",
    "Motion",
    "MotionError",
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
    "StreamError",
    "StyleModel",
    "StyleStream",
    "StyleTransfer",
    "TiltSpace",
    "demo_clips",
    "demo_walk",
    "fit_style_model",
    "gaussian_w2",
    "load_style_model",
    "read_asf_amc",
    "read_bvh",
    "save_style_model",
    "write_bvh",
    "write_gltf",
    "__version__",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'motionstyle' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from .demo import demo_clips, demo_walk
    from .errors import (
        BvhError,
        InputError,
        ModelError,
        MotionError,
        MotionStyleError,
        MotionStyleWarning,
        NotFittedError,
        OutputError,
        SettingsError,
        SkeletonError,
        StatisticsError,
        StreamError,
    )
    from .feet import FootCleanup
    from .groups import BodyGroups
    from .io import BvhSource, read_bvh, write_bvh
    from .io.asf import read_asf_amc
    from .io.gltf import write_gltf
    from .model import StyleModel, fit_style_model, load_style_model, save_style_model
    from .motion import ClipSource, Motion
    from .skeleton import Skeleton
    from .spaces import EulerSpace, RotvecSpace, TiltSpace
    from .stats import Gaussians, gaussian_w2
    from .stream import OnlineStyleStream, StyleStream
    from .transfer import PartsTransfer, StyleTransfer
