"""A self-contained HTML player: our forward kinematics as JSON plus a small canvas player of
our own (no network at view time, no third-party code)."""

from __future__ import annotations

import json
import os
from importlib.resources import files

import numpy as np

from ..errors import MotionError, SettingsError
from ..io import atomic_write
from ..motion import Motion
from .scene import prepare_scenes


def write_viewer(motions: list[Motion], path: str | os.PathLike[str], *, labels: list[str] | None = None,
                 up: str | None = None, overwrite: bool = False, decimals: int = 2) -> None:
    """Write one HTML file that plays the clips side by side in a browser.

    The page shows play/pause, a timeline, a speed menu and the labels; drag orbits, the wheel
    zooms. When it has drawn its first frame it sets ``document.title`` to
    ``"motionstyle viewer: ready N clips; frames a,b,...; drawn"`` (used by the tests).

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
    with np.errstate(over="ignore", invalid="ignore"):  # checked just below
        scenes = prepare_scenes(motions, up)
    for scene, label in zip(scenes, labels):  # JSON has no Infinity: the page would not load
        if not np.isfinite(scene.positions).all():
            raise MotionError(f"{label}: joint positions overflow (offsets or positions too large to draw)")
        if not (np.isfinite(scene.fps) and 1e-3 <= scene.fps <= 1e6):
            raise MotionError(f"{label}: a frame rate of {scene.fps:g} fps cannot be played")
    height = max(float(np.percentile(np.ptp(s.positions[..., 1], axis=1), 95)) for s in scenes) or 1.0
    clips = []
    for scene, label in zip(scenes, labels):
        root = int(np.argmin(np.linalg.norm(scene.positions[0] - scene.root[0], axis=1)))
        clips.append({
            "label": label,
            "points": int(scene.positions.shape[1]),
            "positions": np.round(scene.positions, decimals).ravel().tolist(),
            "bones": scene.bones.tolist(),
            "sides": scene.sides.tolist(),
            "root": root,
            "ground": float(np.percentile(scene.positions[..., 1].min(axis=1), 5)),
        })
    data = {"clips": clips, "fps": scenes[0].fps, "height": height, "distance": 1.9 * height}
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    template = files("motionstyle.render").joinpath("viewer.html").read_text(encoding="utf-8")
    with atomic_write(path, overwrite=overwrite) as handle:
        handle.write(template.replace("__MOTIONSTYLE_DATA__", payload).encode("utf-8"))
