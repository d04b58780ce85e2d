"""The ``strength`` setting: how far each joint goes from the input (0) to the full transfer (1).

A number for every joint, or per group or joint as ``"upper-body=1,lower-body=0.4"`` or a dict
(groups as :meth:`~motionstyle.groups.BodyGroups.select` reads them; joints not named get 1).

Examples
--------
>>> parse_strength("upper-body=1, lower-body=0.4")
[('upper-body', 1.0), ('lower-body', 0.4)]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import SettingsError
from .groups import BodyGroups
from .skeleton import Skeleton


def parse_strength(strength: float | str | dict) -> float | list[tuple[str, float]]:
    """A strength setting as a number or ``[(group or joint, value), ...]``, values in [0, 1].

    Raises
    ------
    SettingsError
        For a value that is not a number in [0, 1] or an item without ``=``.
    """
    if isinstance(strength, str) and "=" not in strength:
        strength = _number(strength)
    if isinstance(strength, (int, float)) and not isinstance(strength, bool):
        return _number(strength)
    if isinstance(strength, dict):
        items = [(str(k), _number(v)) for k, v in strength.items()]
    elif isinstance(strength, str):
        items = []
        for item in (i for i in strength.split(",") if i.strip()):
            spec, sep, value = item.partition("=")
            if not sep or not spec.strip():
                raise SettingsError(f"strength item {item!r} must be GROUP=VALUE")
            items.append((spec.strip(), _number(value)))
    else:
        raise SettingsError(f"strength must be a number, 'group=value,...' or a dict, got {strength!r}")
    return items


def resolve_strength(strength: float | str | dict, names: tuple[str, ...], skeleton: Skeleton) -> np.ndarray:
    """Per-joint strength in [0, 1] of the named joints from a number, ``"group=value,..."``
    or a dict (joints not named get 1)."""
    parsed = parse_strength(strength)
    if isinstance(parsed, float):
        return np.full(len(names), parsed)
    values = np.ones(len(names))
    groups = BodyGroups.from_skeleton(skeleton)
    for spec, value in parsed:
        chosen = {skeleton.names[j] for j in groups.select(spec)}
        values[[k for k, n in enumerate(names) if n in chosen]] = value
    return values


def _number(text: Any) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise SettingsError(f"strength must be a number between 0 and 1, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise SettingsError(f"strength must be between 0 and 1, got {text!r}")
    return value
