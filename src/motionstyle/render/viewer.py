"""A self-contained HTML player: our forward kinematics as JSON plus a small canvas player of
our own (no network at view time, no third-party code).

The page draws what the preview draws (:mod:`motionstyle.render.preview`: the same colours,
lens, framing, floor, shadows and highlight), with NumPy only (no Pillow), filling the browser
window: one panel per clip, the tallest figure two thirds of a panel's height (of
:data:`NARROW` panel widths, in a narrow panel). The camera starts at chest height looking
slightly down and can be orbited (never below the floor) and zoomed.
"""

from __future__ import annotations

import json
import os
from importlib.resources import files

import numpy as np

from ..errors import MotionError, SettingsError
from ..io import atomic_write
from ..motion import Motion
from .highlight import NEUTRAL, Highlight, check_highlight, compute_highlight
from .scene import (
    BACKGROUND,
    COLOURS,
    FILL,
    FOCAL,
    GRID_CELLS,
    GRID_SHADES,
    NEAR,
    SHADOWS,
    TEXT,
    figure_height,
    figure_shapes,
    prepare_scenes,
)

CHEST = 0.72
"""The eye's starting height, in figure heights above the floor."""
NARROW = 2.6
"""A panel narrower than its height over this frames the figure as if it were this many widths tall."""


def write_viewer(motions: list[Motion], path: str | os.PathLike[str], *, labels: list[str] | None = None,
                 up: str | None = None, overwrite: bool = False, decimals: int = 2,
                 highlight: str | None = None) -> None:
    """Write one HTML file that plays the clips side by side in a browser.

    The page shows play/pause, a timeline, a speed menu and the labels; drag orbits, the wheel
    zooms, space plays and pauses, the arrow keys step a frame. ``highlight`` colours the last
    clip as :func:`motionstyle.render.preview.render_preview` does, with its legend. When the
    page has drawn its first frame it sets ``document.title`` to ``"motionstyle viewer: ready N
    clips; frames a,b,...; drawn"``, and after every drawing ``data-layout`` on the body to
    ``"canvas WxH pixels WxH window WxH ratio R"`` (the canvas in CSS pixels and in device pixels,
    the window, the device pixel ratio; used by the tests).

    Examples
    --------
    >>> import motionstyle as ms, tempfile, pathlib
    >>> neutral, proud = ms.demo_clips()
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "walks.html"
    >>> write_viewer([neutral, proud], path, labels=["neutral", "proud"])
    >>> page = path.read_text(encoding="utf-8")
    >>> page.startswith("<!DOCTYPE html>"), '"label":"proud"' in page
    (True, True)
    """
    labels = list(labels) if labels else [f"clip {k + 1}" for k in range(len(motions))]
    if len(labels) != len(motions):
        raise SettingsError(f"{len(labels)} labels for {len(motions)} clips")
    if highlight is not None:
        check_highlight(highlight, len(motions))
    with np.errstate(over="ignore", invalid="ignore"):  # checked just below
        scenes = prepare_scenes(motions, up)
    for scene, label in zip(scenes, labels):  # JSON has no Infinity: the page would not load
        if not (np.isfinite(scene.positions).all() and np.isfinite(scene.height)):
            raise MotionError(f"{label}: joint positions overflow (offsets or positions too large to draw)")
        if not (np.isfinite(scene.fps) and 1e-3 <= scene.fps <= 1e6):
            raise MotionError(f"{label}: a frame rate of {scene.fps:g} fps cannot be played")
    height = figure_height(scenes)
    distance = FOCAL * height / (2 * FILL)
    clips = []
    for scene, label in zip(scenes, labels):
        bones, joints, _ = figure_shapes(scene)
        clips.append({
            "label": label,
            "points": int(scene.positions.shape[1]),
            "positions": _numbers(scene.positions, decimals),
            "bones": bones.tolist(),
            "joints": joints.tolist(),
            "sides": scene.sides.tolist(),
            "root": int(np.argmin(np.linalg.norm(scene.positions[0] - scene.root[0], axis=1))),
            "head": None if scene.head is None else _numbers(scene.head, decimals),
            "headRadius": scene.head_radius,
            "headJoint": scene.head_joint,
            "feet": [list(points) for points in scene.feet],
            "ground": scene.ground,
        })
    data = {
        "clips": clips, "fps": scenes[0].fps, "height": height, "distance": distance, "focal": FOCAL, "narrow": NARROW,
        "near": NEAR, "cells": GRID_CELLS,
        "elevation": float(np.arcsin(min(1.0, (CHEST - 0.5) * height / distance))),
        "colours": {"sides": [COLOURS[side] for side in sorted(COLOURS)], "background": BACKGROUND, "grid": GRID_SHADES,
                    "text": TEXT, "shadows": SHADOWS, "neutral": NEUTRAL},
        "highlight": None if highlight is None else _highlight(compute_highlight(highlight, motions, scenes[-1])),
    }
    payload = _script_json(data)
    template = files("motionstyle.render").joinpath("viewer.html").read_text(encoding="utf-8")
    with atomic_write(path, overwrite=overwrite) as handle:
        handle.write(template.replace("__MOTIONSTYLE_DATA__", payload).encode("utf-8"))


def _script_json(data: dict) -> str:
    """``data`` as JSON that is safe inside a ``<script>`` element whatever its strings hold:
    every ``<``, ``>`` and ``&`` (``</script>``, ``<!--``) is written as a ``\\u`` escape, as
    is every non-ASCII character (the line ends U+2028 and U+2029); JSON reads them back as the
    same characters."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)  # ensure_ascii: \\u escapes
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _numbers(array: np.ndarray, decimals: int) -> list[float]:
    """A flat list of ``array``'s numbers, rounded (the page's size)."""
    return np.round(array, decimals).ravel().tolist()


def _highlight(highlight: Highlight) -> dict:
    """The highlight for the page: the scale, and the values of the points that have any (one
    row per frame, or one for the clip; null where a point has none)."""
    columns = np.flatnonzero(np.isfinite(highlight.values).any(axis=0))
    values = np.round(highlight.values[:, columns], 4)
    return {
        "kind": highlight.kind, "title": highlight.title, "note": highlight.note,
        "low": highlight.low, "high": highlight.high, "ticks": [list(tick) for tick in highlight.ticks],
        "stops": [[at, list(colour)] for at, colour in highlight.stops],
        "rows": int(values.shape[0]), "points": columns.tolist(),
        "values": [None if np.isnan(v) else v for v in values.ravel().tolist()],
    }
