"""What changed, in colour: a value per joint of the styled clip (the last one, in the order
input, reference, output) and the colour scale that turns values into colours.

``change``
    Each joint's mean rotation change from the input, degrees (``evaluate``'s ``content_change``).
``jitter``
    Each joint's angular jitter over the jerkier of input and reference (``evaluate``'s
    ``jitter_vs_sources``): above 1, jerkier than both clips it comes from.
``contacts``
    Where the input plants a foot (:meth:`motionstyle.feet.FootCleanup.contacts`), the styled
    foot's sliding speed, frame by frame: the horizontal speed of its lowest point, as
    :meth:`~motionstyle.feet.FootCleanup.measure` takes it; the feet are grey in the air.

A bone is drawn in the colour of the joint it starts from (the joint whose rotation turns it);
a point without a value (an End Site, a joint without rotations) takes its bone's.
Both the preview and the viewer read the same :class:`Highlight`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError, SkeletonError
from ..motion import Motion
from ..options import check_settings
from .scene import ClipScene, Colour

HEAT: tuple[tuple[float, Colour], ...] = (
    (0.0, (172, 172, 166)), (0.35, (246, 178, 38)), (0.7, (226, 78, 42)), (1.0, (146, 22, 108)))
"""Grey (nothing happened) to amber, red and purple (the most)."""
TRAFFIC: tuple[tuple[float, Colour], ...] = ((0.0, (34, 160, 84)), (0.5, (240, 176, 30)), (1.0, (214, 40, 40)))
"""Green (planted) to amber (the contact speed limit) and red (sliding)."""
NEUTRAL: Colour = (200, 200, 194)
"""Bones and joints without a value."""


@dataclass(frozen=True, eq=False)
class Highlight:
    """Values to colour one clip's points by, and their legend.

    Attributes
    ----------
    kind : str
        One of :data:`~motionstyle.options.HIGHLIGHTS`.
    values : ndarray of shape (1 or n_frames, n_points)
        Per point of the clip's :class:`~motionstyle.render.scene.ClipScene`, one row for the
        whole clip or one per frame: what the point's dot and the bones starting from it show.
        A point without a value of its own (an End Site, a joint without rotations) has its
        bone's; NaN where there is none.
    low, high : float
        The values at the two ends of the colour scale (beyond: clipped).
    ticks : tuple of (float, str)
        Values marked on the scale and their labels.
    stops : tuple of (float, (r, g, b))
        The colour scale: colours at fractions from ``low`` (0) to ``high`` (1), linear between.
    title, note : str
        What the scale measures, and what grey means.
    """

    kind: str
    values: np.ndarray
    low: float
    high: float
    ticks: tuple[tuple[float, str], ...]
    stops: tuple[tuple[float, Colour], ...]
    title: str
    note: str

    def colours(self, values: np.ndarray) -> np.ndarray:
        """RGB (..., 3) uint8 of ``values`` on the scale, :data:`NEUTRAL` for NaN.

        Examples
        --------
        >>> import numpy as np
        >>> scale = Highlight("change", np.zeros((1, 1)), 0.0, 10.0, (), HEAT, "", "")
        >>> scale.colours(np.array([0.0, 10.0, 99.0, np.nan])).tolist()
        [[172, 172, 166], [146, 22, 108], [146, 22, 108], [200, 200, 194]]
        """
        at = np.array([s for s, _ in self.stops])
        rgb = np.array([c for _, c in self.stops], dtype=np.float64)
        with np.errstate(invalid="ignore"):
            t = np.clip((values - self.low) / max(self.high - self.low, 1e-300), 0.0, 1.0)
        t = np.where(np.isnan(t), 0.0, t)
        out = np.stack([np.interp(t, at, rgb[:, c]) for c in range(3)], axis=-1)
        out[np.isnan(values)] = NEUTRAL
        return np.round(out).astype(np.uint8)


def check_highlight(kind: str, n_clips: int) -> None:
    """Raise :class:`SettingsError` for an unknown ``kind`` or fewer than three clips."""
    check_settings({"highlight": kind})
    if n_clips < 3:
        raise SettingsError("a highlight compares clips in the order INPUT REFERENCE OUTPUT: give at least three")


def compute_highlight(kind: str, motions: list[Motion], scene: ClipScene) -> Highlight:
    """The :class:`Highlight` of the last of ``motions`` (input, reference, ..., output) by
    ``kind``; ``scene`` is the output's.

    Raises
    ------
    SettingsError
        For an unknown kind, or fewer than three clips.
    SkeletonError
        If the output has not the input's skeleton. (An output of another length, retimed, is
        compared time-normalised, as :func:`~motionstyle.evaluate.evaluate` does.)

    Examples
    --------
    >>> import numpy as np
    >>> import motionstyle as ms
    >>> from motionstyle.render.scene import prepare_scenes
    >>> neutral, proud = ms.demo_clips()
    >>> styled = ms.StyleTransfer().fit(neutral, proud).transform(neutral)
    >>> scenes = prepare_scenes([neutral, proud, styled])
    >>> changed = compute_highlight("change", [neutral, proud, styled], scenes[-1])
    >>> changed.values.shape, changed.title
    ((1, 26), 'rotation change from the input (°)')
    >>> float(np.nanmax(changed.values)) == changed.high
    True
    """
    check_highlight(kind, len(motions))
    source, reference, output = motions[0], motions[1], motions[-1]
    if output.skeleton.names != source.skeleton.names:
        raise SkeletonError("a highlight needs the output (the last clip) to have the input's (the first clip's) "
                            "skeleton")
    if kind == "contacts":
        return _contacts(source, output, scene)
    from ..evaluate import evaluate

    scores = evaluate(source, reference, output)
    values = np.full((1, len(scene.names)), np.nan)
    measure = scores.content_change if kind == "change" else scores.jitter_vs_sources
    values[0, [output.skeleton.index(name) for name in scores.joints]] = measure
    _inherit(values, scene)
    note = "grey: not compared" if np.isnan(values[0, scene.bones[:, 0]]).any() else ""
    most = float(measure.max()) if measure.size else 0.0
    if kind == "change":
        high = most if most > 0 else 1.0
        return Highlight(kind, values, 0.0, high, _ticks(0.0, high), HEAT, "rotation change from the input (°)", note)
    high = max(2.0, most)  # 1 (as jerky as a source) stays at most mid-scale
    return Highlight(kind, values, 0.0, high, ((0.0, "0"), (1.0, "1"), (high, f"{high:.3g}")), HEAT,
                     "jitter over the jerkier source (ratio)", note)


def _contacts(source: Motion, output: Motion, scene: ClipScene) -> Highlight:
    """Sliding speed of the output's feet where the input's are planted (see the module)."""
    from ..feet import FootCleanup
    from ..root import up_axis
    from ..timing import nearest_frames

    cleanup = FootCleanup(up=up_axis(source)).fit(source)
    values = np.full((output.n_frames, len(scene.names)), np.nan)
    contacts = cleanup.contacts(source) if cleanup.legs_ else np.zeros((source.n_frames, 0), bool)
    contacts = contacts[nearest_frames(source.n_frames, output.n_frames)]  # a retimed output: time-normalised
    for k, points in enumerate(scene.feet):  # the clean-up's legs: both from find_legs on the same skeleton
        feet = scene.positions[:, list(points)]
        lowest = np.argmin(feet[..., 1], axis=1)
        moved = np.zeros(output.n_frames)
        if output.n_frames > 1:  # the lowest point's horizontal step into each frame (the first: the next one's)
            step = feet[1:] - feet[:-1]
            moved[1:] = np.linalg.norm(step[np.arange(len(step)), lowest[1:]][:, [0, 2]], axis=-1)
            moved[0] = moved[1]
        speed = np.where(contacts[:, k], moved / output.frame_time, np.nan)
        values[:, [j for j in points if j < output.skeleton.n_joints]] = speed[:, None]
    _inherit(values, scene)
    limit = cleanup.speed * cleanup.body_height_
    high = 2.0 * limit if limit > 0 else 1.0
    return Highlight("contacts", values, 0.0, high,
                     ((0.0, "0"), (limit, f"{limit:.3g} limit"), (high, f"{high:.3g}")), TRAFFIC,
                     "sliding of the feet the input plants (units/s)", "grey: not planted in the input")


def _inherit(values: np.ndarray, scene: ClipScene) -> None:
    """Give every valueless point its bone's value, in place: a joint without rotations turns
    as its parent, an End Site shows its joint."""
    for parent, child in scene.bones:  # parents come first in the point order
        values[:, child] = np.where(np.isnan(values[:, child]), values[:, parent], values[:, child])


def _ticks(low: float, high: float) -> tuple[tuple[float, str], ...]:
    """The two ends and the middle of a scale, labelled with three significant digits."""
    return tuple((v, f"{v:.3g}") for v in (low, (low + high) / 2, high))
