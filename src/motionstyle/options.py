"""The names every entry point offers, and the defaults: plain data, importable in no time.

:data:`PARAMETERS` lists each setting that takes one of a few names, once (as scikit-learn's
``_parameter_constraints``): the command line's ``choices`` and the estimators', the feet's and
the stream's checks (:func:`check_choices`) all read it. The command line builds its ``--help``
from these without loading NumPy; the registries that implement them
(:data:`motionstyle.maps.MAPS`, :data:`motionstyle.spaces.SPACES`, the body groups of
:mod:`motionstyle.groups`) are checked against them by the tests.

Examples
--------
>>> DEFAULT_METHOD in METHODS and DEFAULT_SPACE in SPACES
True
>>> check_choices({"method": "MK"})
Traceback (most recent call last):
    ...
motionstyle.errors.SettingsError: method must be one of paper, mk, diagonal, got 'MK' (did you mean 'mk'?)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .errors import MotionStyleError, SettingsError, did_you_mean

__version__ = "0.1.0"

METHODS = ("paper", "mk", "diagonal")
"""Maps between Gaussians (``method=``)."""
SPACES = ("euler", "rotvec")
"""Sample spaces (``space=``); the pelvis tilt space is chosen by ``root="tilt"``."""
ROOT_MODES = ("keep", "tilt", "full")
"""What happens to the root chain's rotation (``root=``)."""
JITTER_MODES = ("band", "bound", "off")
"""Whether a map may make a joint jerkier than both its sources (``jitter=``): bounded on the fast band
only (:mod:`motionstyle.bands`), on the whole map, or not at all."""
FEET_MODES = ("root", "ik", "off")
"""Whether and how feet the input plants stay planted (``feet=``, see :mod:`motionstyle.feet`): by moving
the root under the styled legs, by IK on the legs along the input's path, or not at all."""
TIMING_MODES = ("keep", "cadence", "phase")
"""Whether the styled clip keeps the input's tempo or takes the reference's (``timing=``, see
:mod:`motionstyle.timing`): its cycle frequency, or that and its stance and swing proportions."""
POSITION_MODES = ("all", "root")
"""Which joints' position channels a BVH file is written with (``positions=``, see
:func:`motionstyle.io.bvh.write_bvh_chunks`)."""
OUTPUT_FORMATS = ("bvh", "glb", "gltf")
"""The outputs' formats a batch writes (``--format``): BVH, or glTF as
:func:`motionstyle.io.gltf.write_gltf` writes it."""
OUTPUT_SUFFIXES = tuple(f".{name}" for name in OUTPUT_FORMATS)
"""Their suffixes (``suffix=`` of :func:`motionstyle.batch.run_batch`)."""
PLANTINGS = ("root", "ik")
"""How a planted foot is kept in place (``plant=`` of :class:`motionstyle.feet.FootCleanup`): by
moving the root under the styled legs, or by IK on the legs."""
FEET_TARGETS = ("styled", "input")
"""Where a pinned foot stays (``target=``, with ``plant="ik"``): where the styled foot touched
down, or the input's footprint."""
ON_ERROR = ("stop", "skip")
"""What a live stream does with a bad line (``on_error=``): stop, or skip it and go on."""
CAMERAS = ("follow", "side", "front")
"""Preview cameras (``camera=``): ``follow`` looks from 35° off the world's +Z axis, the same for
every panel; ``side`` from each figure's left and ``front`` from its front (its mean facing over
the clip). All follow their figure's pelvis."""
HIGHLIGHTS = ("change", "jitter", "contacts")
"""What a preview's or viewer's ``highlight=`` can colour by."""
MAX_DECIMALS = 17
"""Most decimals a value is written with (a float64 has at most 17 significant digits)."""
PRECISIONS = ("input", "shortest")
"""How a BVH writer spells the values it writes, besides a number of decimals (``precision=``,
see :func:`motionstyle.io.bvh.write_bvh_chunks`): as the input file's channel, or the shortest
decimal that reads back to the same float64."""
OUTPUT_SUFFIXES = (".bvh", ".glb", ".gltf")
"""The outputs' suffixes a batch writes (``--format`` without the dot, ``suffix=`` of
:func:`motionstyle.batch.run_batch`): BVH, or glTF as :func:`motionstyle.io.gltf.write_gltf`
writes it."""
DEFAULT_METHOD, DEFAULT_SPACE = "mk", "rotvec"  # chosen by benchmarks/quality.py (README)
DEFAULT_TIMING = "cadence"  # chosen by benchmarks/style_recognition.py (README)
GROUP_NAMES = (
    "all", "root", "upper-body", "lower-body", "spine", "head",
    "left-arm", "right-arm", "left-leg", "right-leg",
)
"""Body groups found from any hierarchy (see :mod:`motionstyle.groups`)."""
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "ft": 0.3048, "cmu": 0.0254 / 0.45}
"""Metres per unit of each length unit a clip's file units can be declared in (``--unit``,
``unit=`` of :func:`motionstyle.io.gltf.write_gltf`; ``in`` is inch too). ``cmu`` is the CMU
motion capture database's unit: its ASF files declare ``:units length 0.45``, one unit is
1/0.45 inch (0.05644 m)."""
UNIT_ALIASES = {"in": "inch"}
"""Other names of :data:`LENGTH_UNITS`."""
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
        "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0)}
"""Up axes by name (``--up``)."""


def length_unit(text: str) -> tuple[str, float]:
    """The name and metres per unit of a length unit: a name of :data:`LENGTH_UNITS` or
    :data:`UNIT_ALIASES` (any case), or a positive number of metres per file unit (named
    ``"<number> m"``).

    Raises
    ------
    ValueError
        For anything else, saying what is accepted.

    Examples
    --------
    >>> length_unit(" In "), length_unit("0.056444")
    (('inch', 0.0254), ('0.056444 m', 0.056444))
    """
    name = text.strip().lower()
    name = UNIT_ALIASES.get(name, name)
    if name in LENGTH_UNITS:
        return name, LENGTH_UNITS[name]
    try:
        metres = float(name)
    except ValueError:
        raise ValueError(f"unknown unit {text!r}: choose one of {', '.join(LENGTH_UNITS)} (or in), "
                         "or give a number of metres per file unit (CMU: 0.056444)") from None
    if not 0.0 < metres < math.inf:  # also false for NaN
        raise ValueError(f"unit {text!r}: a number of metres per file unit must be positive and finite")
    return f"{metres:g} m", metres


@dataclass(frozen=True)
class Choice:
    """The names a setting takes (scikit-learn's ``StrOptions``); ``optional``: None too (then
    decided from the data)."""

    values: tuple[str, ...]
    optional: bool = False


PARAMETERS: dict[str, Choice] = {
    "method": Choice(METHODS),
    "space": Choice(SPACES),
    "root": Choice(ROOT_MODES, optional=True),
    "jitter": Choice(JITTER_MODES),
    "feet": Choice(FEET_MODES),
    "timing": Choice(TIMING_MODES, optional=True),
    "plant": Choice(PLANTINGS),
    "target": Choice(FEET_TARGETS),
    "positions": Choice(POSITION_MODES),
    "suffix": Choice(OUTPUT_SUFFIXES),
    "format": Choice(OUTPUT_FORMATS),
    "on_error": Choice(ON_ERROR),
    "camera": Choice(CAMERAS),
    "highlight": Choice(HIGHLIGHTS, optional=True),
}
"""Every setting that takes one of a few names, by its keyword (``--`` and ``-`` for ``_`` on
the command line)."""


def check_choices(settings: Mapping[str, object], *, decided: bool = False,
                  error: type[MotionStyleError] = SettingsError) -> None:
    """Check each of ``settings`` (keyword -> value) that :data:`PARAMETERS` lists; others are
    the caller's to check. ``decided``: None is refused too (the default was decided already).

    Raises
    ------
    SettingsError
        Naming the setting, the value, the allowed names and the closest of them (``error``
        instead: the stream's :class:`~motionstyle.errors.StreamError`).
    """
    for name, value in settings.items():
        choice = PARAMETERS.get(name)
        optional = choice is not None and choice.optional and not decided
        if choice is None or (value is None and optional) or (isinstance(value, str) and value in choice.values):
            continue
        close = did_you_mean(value, choice.values) if isinstance(value, str) else ""
        allowed = ", ".join(choice.values) + (" (or None)" if optional else "")
        raise error(f"{name} must be one of {allowed}, got {value!r}{close}")
