"""The names every entry point offers, and the defaults: plain data, importable in no time.

:data:`PARAMETERS` lists each setting that takes one of a few names or a number in a range, once
(as scikit-learn's ``_parameter_constraints``): the command line's ``choices`` and ``type``s and
the estimators', the feet's and the stream's checks (:func:`check_settings`) all read it. The
command line builds its ``--help`` from these without loading NumPy; the registries that
implement them (:data:`motionstyle.maps.MAPS`, :data:`motionstyle.spaces.SPACES`, the body
groups of :mod:`motionstyle.groups`) are checked against them by the tests.

Examples
--------
>>> DEFAULT_METHOD in METHODS and DEFAULT_SPACE in SPACES
True
>>> check_settings({"method": "MK"})
Traceback (most recent call last):
    ...
motionstyle.errors.SettingsError: method must be one of paper, mk, diagonal, got 'MK' (did you mean 'mk'?)
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral, Real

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
DEMO_PREVIEWS = ("mp4", "gif", "none")
"""The pictures the demo writes (``--preview``): a video, a GIF, or none."""
DEFAULT_METHOD, DEFAULT_SPACE = "mk", "rotvec"  # chosen by benchmarks/quality.py (README)
DEFAULT_TIMING = "cadence"  # chosen by benchmarks/style_recognition.py (README)
ONLINE_DEFAULTS: dict[str, float] = {"warmup": 60, "forgetting": 0.999, "refit_every": 10}
"""The defaults of an online stream's settings (:class:`~motionstyle.stream.OnlineStyleStream`,
``stream --online``)."""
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

    def problem(self, value: object, decided: bool = False) -> str | None:
        """What is wrong with ``value`` (``"must be one of ..., got ..."``), or None if it is
        allowed; ``decided``: None is refused too."""
        optional = self.optional and not decided
        if (value is None and optional) or (isinstance(value, str) and value in self.values):
            return None
        close = did_you_mean(value, self.values) if isinstance(value, str) else ""
        return f"must be one of {', '.join(self.values)}{' (or None)' if optional else ''}, got {value!r}{close}"


@dataclass(frozen=True)
class Interval:
    """The numbers a setting takes (scikit-learn's ``Interval``): of ``kind`` (``int``: whole
    numbers only; never a bool, NaN or infinity), from ``low`` to ``high`` (None: no bound),
    ``closed`` at ``"both"`` ends, the ``"left"`` (low), the ``"right"`` (high) or
    ``"neither"``; ``unit``: what it counts; ``optional``: None too.

    Examples
    --------
    >>> Interval(float, 0, 1, closed="right").describe(), Interval(int, 2, 100_000, unit="frames").describe()
    ('a number above 0 and at most 1', 'a whole number from 2 to 100,000 frames')
    >>> Interval(float, 0, None, closed="neither", unit="seconds").parse("1e9")
    1000000000.0
    >>> Interval(int, 1, None).problem(2.0)
    'must be a positive whole number, got 2.0'
    """

    kind: type[int] | type[float]
    low: float | None
    high: float | None
    closed: str = "both"
    unit: str = ""
    optional: bool = False

    def describe(self) -> str:
        """The allowed numbers in words: ``"a number from 0 to 60 seconds"``."""
        noun = "whole number" if self.kind is int else "number"
        low_in, high_in = self.closed in ("both", "left"), self.closed in ("both", "right")
        unit = f" {self.unit}" if self.unit else ""
        positive = self.low == 0 and not low_in or self.kind is int and self.low == 1 and low_in
        if self.high is None and (positive or self.low == 0):
            sign = "positive" if positive else "non-negative"
            return f"a {sign} {noun}{' of' + unit if unit else ''}"
        if self.low is not None and self.high is not None and low_in and high_in:
            bounds = f"from {self._shown(self.low)} to {self._shown(self.high)}"
        else:
            ends = [("at least" if low_in else "above", self.low), ("at most" if high_in else "below", self.high)]
            bounds = " and ".join(f"{words} {self._shown(bound)}" for words, bound in ends if bound is not None)
        return f"a {noun} {bounds}{unit}"

    def problem(self, value: object, decided: bool = False) -> str | None:
        """What is wrong with ``value`` (``"must be ..., got ..."``), or None if it is allowed;
        ``decided``: None is refused too."""
        number, optional = _number(value), self.optional and not decided
        if value is None and optional or number is not None and (
                self.kind is float or isinstance(number, int)) and self._holds(number):
            return None
        shown = value if number is None else number
        return f"must be {self.describe()}{' (or None)' if optional else ''}, got {shown!r}"

    def parse(self, value: object) -> int | float:
        """``value`` (a number or the text of one) as a number of ``kind``.

        Raises
        ------
        ValueError
            Saying what is allowed (:meth:`problem`); the caller names the setting.
        """
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                value = self.kind(value.strip())
        number, problem = _number(value), self.problem(value, decided=True)
        if problem or number is None:
            raise ValueError(problem)
        return float(number) if self.kind is float else number

    def _holds(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        low_in, high_in = self.closed in ("both", "left"), self.closed in ("both", "right")
        above = self.low is None or value > self.low or (low_in and value == self.low)
        below = self.high is None or value < self.high or (high_in and value == self.high)
        return above and below

    def _shown(self, bound: float) -> str:
        return f"{bound:,}" if self.kind is int else f"{bound:g}"


def _number(value: object) -> int | float | None:
    """``value`` as Python's own int or float (shown so: not as ``np.float64(...)``), if it is a
    number (a bool is not)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        return None
    return int(value) if isinstance(value, Integral) else float(value)


@dataclass(frozen=True)
class PerGroup:
    """A number of ``interval`` for every joint, or per body group or joint, as
    ``"upper-body=1, lower-body=0.4"`` or a dict (groups as
    :meth:`~motionstyle.groups.BodyGroups.select` reads them;
    :func:`~motionstyle.strength.resolve_strength` gives joints not named 1).

    Examples
    --------
    >>> PARAMETERS["strength"].parse("upper-body=1, lower-body=0.4")
    [('upper-body', 1.0), ('lower-body', 0.4)]
    """

    interval: Interval

    def describe(self) -> str:
        """The allowed values in words."""
        return f"{self.interval.describe()}, or per body group or joint as 'group=value,...'"

    def problem(self, value: object, decided: bool = False) -> str | None:
        """What is wrong with ``value`` (``"must be ..., got ..."``), or None if it is allowed."""
        try:
            self.parse(value)
        except ValueError as exc:
            return str(exc)
        return None

    def parse(self, value: object) -> float | list[tuple[str, float]]:
        """``value`` as one number or ``[(group or joint, number), ...]``.

        Raises
        ------
        ValueError
            For a number out of the interval, an item without ``=`` or another type.
        """
        if isinstance(value, str) and "=" not in value or isinstance(value, Real) and not isinstance(value, bool):
            return self.interval.parse(value)
        if isinstance(value, dict):
            return [(str(k), self.interval.parse(v)) for k, v in value.items()]
        if not isinstance(value, str):
            raise ValueError(f"must be {self.describe()} or a dict, got {value!r}")
        items = []
        for item in (i for i in value.split(",") if i.strip()):
            spec, sep, number = item.partition("=")
            if not sep or not spec.strip():
                raise ValueError(f"item {item!r} must be GROUP=VALUE")
            items.append((spec.strip(), self.interval.parse(number)))
        return items


Parameter = Choice | Interval | PerGroup
"""An entry of :data:`PARAMETERS`."""

STRENGTH = PerGroup(Interval(float, 0, 1))
"""How far each joint goes from the input (0) to the full transfer (1): see :mod:`motionstyle.strength`."""
_SECONDS = Interval(float, 0, None, unit="seconds")
_BODY_HEIGHTS = Interval(float, 0, None, unit="body heights")

PARAMETERS: dict[str, Parameter] = {
    "method": Choice(METHODS),
    "space": Choice(SPACES),
    "root": Choice(ROOT_MODES, optional=True),
    "jitter": Choice(JITTER_MODES),
    "feet": Choice(FEET_MODES),
    "timing": Choice(TIMING_MODES, optional=True),
    "strength": STRENGTH,
    "min_variance": Interval(float, 0, None, closed="neither"),
    "min_coverage": Interval(float, 0, 1),
    "plant": Choice(PLANTINGS),
    "target": Choice(FEET_TARGETS),
    "height": _BODY_HEIGHTS,
    "speed": Interval(float, 0, None, unit="body heights per second"),
    "blend_in": _SECONDS,
    "blend": _SECONDS,
    "min_contact": _SECONDS,
    "max_drop": _BODY_HEIGHTS,
    "soft_reach": Interval(float, 0, 0.5),
    "settle": _SECONDS,
    "overlap": _SECONDS,
    "coast": _SECONDS,
    "tolerance": _BODY_HEIGHTS,
    "min_correlation": Interval(float, 0, 1, closed="neither"),
    "warmup": Interval(int, 2, 100_000, unit="frames"),
    "forgetting": Interval(float, 0, 1, closed="right"),
    "refit_every": Interval(int, 1, None, unit="frames"),
    "port": Interval(int, 0, 65535),
    "max_clients": Interval(int, 1, None, optional=True),
    "idle_timeout": Interval(float, 0, None, closed="neither", unit="seconds"),
    "line_timeout": Interval(float, 0, None, closed="neither", unit="seconds"),
    "workers": Interval(int, 1, None),
    "positions": Choice(POSITION_MODES),
    "suffix": Choice(OUTPUT_SUFFIXES),
    "format": Choice(OUTPUT_FORMATS),
    "on_error": Choice(ON_ERROR),
    "camera": Choice(CAMERAS),
    "highlight": Choice(HIGHLIGHTS, optional=True),
    "trail": Interval(float, 0, 60, unit="seconds"),
    "up": Choice(tuple(AXES)),
    "preview": Choice(DEMO_PREVIEWS),
}
"""Every setting that takes one of a few names or a number in a range, by its keyword (``--``
and ``-`` for ``_`` on the command line). ``up`` is the command line's axis name (the
estimators take a vector: they check it themselves); ``preview`` the demo's."""


def check_settings(settings: Mapping[str, object], *, decided: bool = False,
                   error: type[MotionStyleError] = SettingsError) -> None:
    """Check each of ``settings`` (keyword -> value) that :data:`PARAMETERS` lists; others are
    the caller's to check. ``decided``: None is refused too (the default was decided already).

    Raises
    ------
    SettingsError
        Naming the setting, the value and what is allowed: the names and the closest of them, or
        the range (``error`` instead: the stream's :class:`~motionstyle.errors.StreamError`).
    """
    for name, value in settings.items():
        entry = PARAMETERS.get(name)
        problem = entry.problem(value, decided) if entry is not None else None
        if problem:
            raise error(f"{name} {problem}")
