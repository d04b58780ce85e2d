"""The ``strength`` setting: how far each joint goes from the input (0) to the full transfer (1).

A number for every joint, or per group or joint as ``"upper-body=1,lower-body=0.4"`` or a dict
(groups as :meth:`~motionstyle.groups.BodyGroups.select` reads them; joints not named get 1).

Examples
--------
>>> parse_strength("upper-body=1, lower-body=0.4")
[('upper-body', 1.0), ('lower-body', 0.4)]
"""

from __future__ import annotations

import numpy as np

from .errors import SettingsError
from .groups import BodyGroups
from .options import STRENGTH
from .skeleton import Skeleton


def parse_strength(strength: float | str | dict) -> float | list[tuple[str, float]]:
    """A strength setting as a number or ``[(group or joint, value), ...]``, values in [0, 1]
    (:data:`~motionstyle.options.STRENGTH`).

    Raises
    ------
    SettingsError
        For a value that is not a number in [0, 1] or an item without ``=``.
    """
    try:
        return STRENGTH.parse(strength)
    except ValueError as exc:
        raise SettingsError(f"strength {exc}") from None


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
