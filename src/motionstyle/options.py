"""The names every entry point offers, and the defaults: plain data, importable in no time.

The command line builds its ``--help`` from these without loading NumPy; the registries that
implement them (:data:`motionstyle.maps.MAPS`, :data:`motionstyle.spaces.SPACES`, the body
groups of :mod:`motionstyle.groups`) are checked against them by the tests.

Examples
--------
>>> DEFAULT_METHOD in METHODS and DEFAULT_SPACE in SPACES
True
"""

from __future__ import annotations

__version__ = "0.1.0"

METHODS = ("paper", "mk", "diagonal")
"""Maps between Gaussians (``method=``)."""
SPACES = ("euler", "rotvec")
"""Sample spaces (``space=``); the pelvis tilt space is chosen by ``root="tilt"``."""
ROOT_MODES = ("keep", "tilt", "full")
"""What happens to the root chain's rotation (``root=``)."""
JITTER_MODES = ("bound", "off")
"""Whether a map may make a joint jerkier than both its sources (``jitter=``)."""
FEET_MODES = ("root", "ik", "off")
"""Whether and how feet the input plants stay planted (``feet=``, see :mod:`motionstyle.feet`): by moving
the root under the styled legs, by IK on the legs along the input's path, or not at all."""
POSITION_MODES = ("all", "root")
"""Which joints' position channels a BVH file is written with (``positions=``, see
:func:`motionstyle.io.bvh.write_bvh_chunks`)."""
DEFAULT_METHOD, DEFAULT_SPACE = "mk", "rotvec"  # chosen by benchmarks/quality.py (README)
GROUP_NAMES = (
    "all", "root", "upper-body", "lower-body", "spine", "head",
    "left-arm", "right-arm", "left-leg", "right-leg",
)
"""Body groups found from any hierarchy (see :mod:`motionstyle.groups`)."""
LENGTH_UNITS = ("m", "cm", "mm", "inch", "in", "ft")
"""Length units a clip's file units can be declared in (``--unit``, see :mod:`motionstyle.io.gltf`)."""
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
        "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0)}
"""Up axes by name (``--up``)."""
