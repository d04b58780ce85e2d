"""Side-by-side stick-figure previews, drawn with Pillow (MP4 through imageio-ffmpeg, GIF, or
one still as PNG).

Each clip gets a panel; every panel's camera (direction, distance, lens) frames its own
figure at two thirds of the panel height whatever the units and up axis (or all the tallest
one, ``same_scale``), looks from a fixed direction or the figure's side or front, and follows
its own clip's pelvis over a ground grid (clipped at the camera's near plane and
fading out with distance), so the figures stay in view and comparable. Bones are thick lines
and the head a ball, the character's left in blue and right in red; a shadow straight below
shows how high each foot is; an optional trail shows where the pelvis went. Each panel shows
its label and the frame counter; shorter clips loop. With a highlight
(:mod:`motionstyle.render.highlight`) the last panel is coloured by it, with a legend.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..errors import MotionError, SettingsError
from ..io import atomic_write
from ..motion import Motion
from ..options import check_settings
from .highlight import HEAT, NEUTRAL, TRAFFIC, Highlight, check_highlight, compute_highlight
from .scene import (
    BACKGROUND,
    CENTRE,
    COLOURS,
    FILL,
    FOCAL,
    GRID,
    GRID_CELLS,
    GRID_SHADES,
    LEFT,
    NEAR,
    RIGHT,
    SHADOWS,
    TEXT,
    ClipScene,
    blend,
    figure_height,
    figure_shapes,
    prepare_scenes,
)

TRAIL = (150, 172, 206)
ELEVATION = 14.0
"""How far the preview camera looks down, degrees."""
_FOOT_SHADES = 6  # a foot's shadow, from the floor to high up


class Camera:
    """A perspective camera at a fixed direction and distance from a moving target (Y up),
    with a near plane at ``near`` distances from the eye.

    Examples
    --------
    The target lands in the middle of the image, a point above it higher up:

    >>> import numpy as np
    >>> camera = Camera(distance=300.0)
    >>> xy, depth = camera.project(np.array([[0.0, 0.0, 0.0], [0.0, 100.0, 0.0]]), np.zeros(3), size=480)
    >>> xy[0].tolist(), float(depth[0])
    ([240.0, 240.0], 300.0)
    >>> bool(xy[1, 1] < xy[0, 1])
    True
    >>> round(camera.horizon(480), 1)  # the image row where the floor meets the sky
    96.4
    """

    def __init__(self, distance: float, azimuth_deg: float = 35.0, elevation_deg: float = ELEVATION,
                 focal: float = FOCAL, near: float = NEAR) -> None:
        az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
        forward = -np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        self.axes = np.stack([right, np.cross(right, forward), forward])  # camera x, y, z (z = view)
        self.distance, self.focal, self.elevation = distance, focal, el
        self.near = near * distance

    def view(self, points: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Camera coordinates (..., 3) of world points: right, up and depth from the eye."""
        cam = (points - target) @ self.axes.T
        cam[..., 2] += self.distance
        return cam

    def pixels(self, cam: np.ndarray, size: int) -> np.ndarray:
        """Pixel coordinates (..., 2) of camera coordinates (in front of the eye) in a square image."""
        scale = self.focal * size / 2 / np.maximum(cam[..., 2], 1e-6 * self.distance)
        return np.stack([size / 2 + cam[..., 0] * scale, size / 2 - cam[..., 1] * scale], axis=-1)

    def project(self, points: np.ndarray, target: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (..., 2) and depth (...) of world points (..., 3) for a square image;
        ``target`` (3,) or broadcastable against ``points`` (one per frame, say)."""
        cam = self.view(points, target)
        return self.pixels(cam, size), cam[..., 2]

    def horizon(self, size: int) -> float:
        """The pixel row of the horizon (where a level floor ends) in a square image."""
        return size / 2 - self.focal * size / 2 * float(np.tan(self.elevation))




def camera_azimuth(scene: ClipScene, camera: str) -> float:
    """The azimuth (degrees about +Y, 0 looking from +Z) of ``camera`` (:data:`~motionstyle.options.CAMERAS`) for
    ``scene``: its figure's mean left (left leg and arm points against the right's) or front
    (left × up).

    Examples
    --------
    >>> import motionstyle as ms
    >>> from motionstyle.render.scene import prepare_scenes
    >>> scene = prepare_scenes([ms.demo_walk()])[0]
    >>> round(camera_azimuth(scene, "follow")), abs(camera_azimuth(scene, "front")) < 10  # it walks along +Z
    (35, True)
    """
    if camera == "follow":
        return 35.0
    left = (scene.positions[:, scene.sides == LEFT].mean(axis=(0, 1))
            - scene.positions[:, scene.sides == RIGHT].mean(axis=(0, 1)))
    left[1] = 0.0
    facing = left if camera == "side" else np.cross(left, [0.0, 1.0, 0.0])
    return float(np.degrees(np.arctan2(facing[0], facing[2])))


def render_frames(scenes: list[ClipScene], labels: list[str], size: int = 480, *,
                  highlight: Highlight | None = None, frames: Sequence[range] | None = None,
                  trail: float = 0.0, same_scale: bool = False, camera: str = "follow") -> Callable[[int], Image.Image]:
    """A function drawing frame ``i`` of the side-by-side preview as a Pillow image.

    ``highlight`` colours the last scene (see :mod:`motionstyle.render.highlight`); ``frames``
    are the frames of each clip to show (default all; a clip shorter than the longest loops);
    ``trail`` is how many seconds of the pelvis' path to draw on the floor (0: none). Each panel
    frames its own figure, or with ``same_scale`` all the tallest one (figures of one unit then
    compare in size); ``camera`` is one of :data:`~motionstyle.options.CAMERAS`.

    The geometry (projections, drawing order by depth, grid lines) is computed with NumPy for
    blocks of frames at once, so drawing a frame is only a few dozen Pillow calls.
    """
    return _Painter(scenes, labels, size, highlight, frames, trail, same_scale, camera).draw


_BLOCK = 256  # frames whose geometry is computed at once


class _Painter:
    """Draws frames of the preview; keeps one block of precomputed geometry per clip."""

    def __init__(self, scenes: list[ClipScene], labels: list[str], size: int, highlight: Highlight | None,
                 frames: Sequence[range] | None, trail: float, same_scale: bool = False,
                 camera: str = "follow") -> None:
        tallest = figure_height(scenes)
        self.heights = [tallest if same_scale else (scene.height or tallest) for scene in scenes]
        self.cameras = [Camera(distance=FOCAL * h / (2 * FILL), azimuth_deg=camera_azimuth(scene, camera))
                        for scene, h in zip(scenes, self.heights)]
        self.scenes, self.size, self.trail = scenes, size, trail
        self.frames = list(frames) if frames is not None else [range(s.n_frames) for s in scenes]
        self.font, self.small_font = _font(max(12, size // 28)), _font(max(10, size // 40))
        self.width = max(2, round(size / 48))
        self.label_stamps = [_stamp(label, self.font, "mt", (size / 2, size * 0.03), size) for label in labels]
        self.paints = [(*_side_paint(s), _side_paint(s)[1]) for s in scenes]  # bones, joints, head
        self.shapes = [figure_shapes(s) for s in scenes]
        self.legend: tuple[Image.Image, tuple[int, int]] | None = None
        if highlight is not None:
            scene = scenes[-1]
            colours = highlight.colours(highlight.values)
            # bones and the head show the values; the joints keep their sides' colours (left, right)
            self.paints[-1] = (colours[:, scene.bones[:, 0]], self.paints[-1][1], colours)
            self.legend = _legend(highlight, self.small_font, size)
        self.blocks: dict[int, tuple[int, list]] = {}  # clip -> (first frame, per-frame geometry)

    def draw(self, i: int) -> Image.Image:
        size = self.size
        image = Image.new("RGB", (size * len(self.scenes), size), BACKGROUND)
        pen = ImageDraw.Draw(image)
        for k, scene in enumerate(self.scenes):
            shown = self.frames[k]
            f = shown[i % len(shown)]
            grid, trail, shadow, figure = self._geometry(k, f)
            for line, colour in grid:
                pen.line(line, fill=colour, width=1)
            if len(trail) >= 4:
                pen.line(trail, fill=TRAIL, width=max(1, self.width // 2), joint="curve")
            for box, colour in shadow:
                pen.ellipse(box, fill=colour)
            if self.legend is not None and k == len(self.scenes) - 1:  # under the figure: it stays in sight
                legend, (x, y) = self.legend
                image.paste(legend, (k * size + x, y))
            for kind, box, colour in figure:
                if kind:
                    pen.ellipse(box, fill=colour)
                else:
                    pen.line(box, fill=colour, width=self.width)
            box, mask = self.label_stamps[k]
            if mask is not None:
                image.paste(TEXT, (k * size + box[0], box[1], k * size + box[2], box[3]), mask)
            pen.text((k * size + size * 0.03, size * 0.97), f"frame {f + 1}/{scene.n_frames}", fill=TEXT,
                     font=self.small_font, anchor="ld")
            if k:
                pen.line([(k * size, 0), (k * size, size)], fill=GRID, width=1)
        return image

    def _geometry(self, k: int, f: int) -> tuple:
        start, frames = self.blocks.get(k, (-1, []))
        if not start <= f < start + len(frames):
            start = f - f % _BLOCK
            frames = self._block(k, start, min(start + _BLOCK, self.scenes[k].n_frames))
            self.blocks[k] = (start, frames)
        return frames[f - start]

    def _block(self, k: int, start: int, stop: int) -> list:
        """(grid lines and shades, trail polyline, shadow ellipses, figure primitives far to near)
        for frames ``start:stop`` of clip ``k``; a primitive is (0, line, colour) for a bone,
        (1, box, colour) for a joint or the head."""
        scene, size, camera, height = self.scenes[k], self.size, self.cameras[k], self.heights[k]
        n = stop - start
        root = scene.root[start:stop]
        ground = scene.ground
        target = np.stack([root[:, 0], np.full(n, ground + 0.5 * height), root[:, 2]], axis=1)
        offset = np.array([k * size, 0.0])
        xy, depth = camera.project(scene.positions[start:stop], target[:, None], size)
        xy += offset
        rows = np.arange(n)[:, None]
        bones, drawn, shown = self.shapes[k]
        bone_colours, point_colours, head_colours = (c[np.arange(start, stop) % len(c)] for c in self.paints[k])
        bone_colours = bone_colours[:, shown]
        radius = 0.5 * self.width + max(1.0, 0.1 * self.width)
        boxes = np.concatenate([xy[:, drawn] - radius, xy[:, drawn] + radius], axis=2)
        parts = [xy[:, bones].reshape(n, len(bones), 4), boxes]
        depths = [depth[:, bones].mean(axis=2), depth[:, drawn]]
        colours = [bone_colours, point_colours[:, drawn]]
        kinds = [np.zeros(len(bones), np.intp), np.ones(len(drawn), np.intp)]
        if scene.head is not None:
            centre, head_depth = camera.project(scene.head[start:stop], target, size)
            head_radius = (camera.focal * size / 2 * scene.head_radius / head_depth)[:, None]
            centre += offset
            parts.append(np.concatenate([centre - head_radius, centre + head_radius], axis=1)[:, None])
            depths.append(head_depth[:, None])
            colours.append(head_colours[:, scene.head_joint][:, None])
            kinds.append(np.ones(1, np.intp))
        order = np.argsort(-np.concatenate(depths, axis=1), axis=1, kind="stable")  # far first
        figure = np.concatenate(parts, axis=1)[rows, order]
        figure_colours = np.concatenate(colours, axis=1)[rows, order]
        figure_kinds = np.concatenate(kinds)[order]

        shadow = self._shadows(k, start, stop, target, offset)
        grid = _grid_lines(camera, target, ground, height / 2, size, offset)
        trail = self._trail(k, start, stop, target, offset)
        return [(g, t, s, list(zip(kind, boxes, map(tuple, cols))))
                for g, t, s, kind, boxes, cols in zip(grid, trail, shadow, figure_kinds.tolist(), figure.tolist(),
                                                      figure_colours.tolist())]

    def _shadows(self, k: int, start: int, stop: int, target: np.ndarray,
                 offset: np.ndarray) -> list[list[tuple[list[float], tuple[int, int, int]]]]:
        """Per frame, the shadows on the floor as (ellipse box, colour), back to front: a soft
        one under the pelvis, then one under each foot, dark and small on the floor, fading and
        spreading as the foot rises (so its height can be read)."""
        scene, n, h = self.scenes[k], stop - start, self.heights[k]
        centres = [scene.root[start:stop], scene.root[start:stop]]
        radii = [np.full(n, 0.17 * h), np.full(n, 0.11 * h)]
        shades = [np.zeros(n, np.intp), np.ones(n, np.intp)]  # indices in the palette below
        for points in scene.feet:
            foot = scene.positions[start:stop, list(points)]
            rise = np.clip((foot[..., 1].min(axis=1) - scene.ground) / (0.15 * h), 0.0, 1.0)
            centres.append(foot.mean(axis=1))
            radii.append(0.045 * h * (1.0 + rise))
            shades.append(2 + np.round((1.0 - rise) * (_FOOT_SHADES - 1)).astype(np.intp))
        floor = np.stack(centres, axis=1)
        floor[..., 1] = scene.ground
        boxes = _floor_ellipses(self.cameras[k], floor, np.stack(radii, axis=1), target, self.size) + np.tile(offset, 2)
        palette = [SHADOWS[0], SHADOWS[1]] + [blend(SHADOWS[2], SHADOWS[1], 1 - level / (_FOOT_SHADES - 1))
                                              for level in range(_FOOT_SHADES)]
        return [list(zip(frame, (palette[c] for c in colours)))
                for frame, colours in zip(boxes.tolist(), np.stack(shades, axis=1).tolist())]

    def _trail(self, k: int, start: int, stop: int, target: np.ndarray, offset: np.ndarray) -> list[list[float]]:
        """Per frame, the pelvis' path over the last ``trail`` seconds on the floor as a flat
        polyline, from where it is in front of the near plane."""
        scene, n = self.scenes[k], stop - start
        length = min(int(round(self.trail * scene.fps)), scene.n_frames)  # longer: the same path
        if length < 1:
            return [[] for _ in range(n)]
        first = max(0, start - length)
        path = scene.root[first:stop].copy()
        path[:, 1] = scene.ground
        now = np.arange(start, stop) - first  # each frame's place in path
        window = np.clip(now[:, None] - np.arange(length, -1, -1), 0, None)  # (n, length + 1), oldest first
        camera = self.cameras[k]
        cam = camera.view(path[window], target[:, None])
        xy = camera.pixels(cam, self.size) + offset
        lines = []
        for points, ahead in zip(xy.tolist(), (cam[..., 2] > camera.near).tolist()):
            keep = len(ahead)  # the run of points up to now in front of the near plane
            while keep > 0 and ahead[keep - 1]:
                keep -= 1
            lines.append([c for p in points[keep:] for c in p])
        return lines


def _floor_ellipses(camera: Camera, centres: np.ndarray, radii: np.ndarray, target: np.ndarray,
                    size: int) -> np.ndarray:
    """Boxes (n, m, 4) of the ellipses that circles on the floor, centres (n, m, 3) and radii
    (n, m), look like from the camera of each frame (target (n, 3))."""
    across = np.array([camera.axes[0, 0], 0.0, camera.axes[0, 2]])
    along = np.array([-across[2], 0.0, across[0]])  # horizontal, away from the camera
    r = radii[..., None]
    xy = [camera.project(centres + sign * r * axis, target[:, None], size)[0]
          for axis in (across, along) for sign in (-1.0, 1.0)]
    middle = camera.project(centres, target[:, None], size)[0]
    half = np.stack([np.abs(xy[1][..., 0] - xy[0][..., 0]), np.abs(xy[3][..., 1] - xy[2][..., 1])], axis=-1) / 2
    return np.concatenate([middle - half, middle + half], axis=-1)


def _side_paint(scene: ClipScene) -> tuple[np.ndarray, np.ndarray]:
    """Bone and point colours (1, n, 3) of a clip drawn in its sides' colours."""
    palette = np.array([COLOURS[side] for side in (LEFT, RIGHT, CENTRE)], dtype=np.uint8)
    return palette[scene.sides[scene.bones[:, 1]]][None], palette[scene.sides][None]


def _stamp(text: str, font, anchor: str, xy: tuple[float, float], size: int) -> tuple[tuple, Image.Image | None]:
    """Text drawn once into a panel-sized mask: (bounding box, cropped mask), to paste in the
    text colour (the same pixels as drawing the text there)."""
    mask = Image.new("L", (size, size), 0)
    ImageDraw.Draw(mask).text(xy, text, fill=255, font=font, anchor=anchor)
    box = mask.getbbox()
    return (box, mask.crop(box)) if box else ((0, 0, 0, 0), None)


def _legend(highlight: Highlight, font, size: int) -> tuple[Image.Image, tuple[int, int]]:
    """The highlight's legend, drawn once: its title, the colour scale with its ticks and
    numbers, and what grey means; and where it goes in the panel (bottom right)."""
    line = font.size + 3
    rows = [highlight.title] + ([highlight.note] if highlight.note else [])
    width, bar = int(max(size * 0.4, *(font.getlength(row) + 8 for row in rows))), max(6, size // 48)
    height = line * (len(rows) + 1) + bar + 4
    image = Image.new("RGB", (width, height), BACKGROUND)
    pen = ImageDraw.Draw(image)
    pen.text((width, 0), rows[0], fill=TEXT, font=font, anchor="ra")
    top, left, right = line, 4, width - 4
    scale = np.linspace(highlight.low, highlight.high, right - left)
    strip = highlight.colours(scale)
    image.paste(Image.fromarray(np.repeat(strip[None], bar, axis=0)), (left, top))
    for x, text, anchor in _tick_labels(highlight, left, right, font.getlength):
        pen.line([(x, top + bar), (x, top + bar + 3)], fill=TEXT, width=1)
        if text:
            pen.text((x, top + bar + 3), text, fill=TEXT, font=font, anchor=anchor)
    if highlight.note:
        pen.text((width, top + bar + 3 + line), highlight.note, fill=TEXT, font=font, anchor="ra")
    return image, (int(size * 0.97) - width, int(size * 0.985) - height)


def _tick_labels(highlight: Highlight, left: float, right: float,
                 length: Callable[[str], float]) -> list[tuple[float, str, str]]:
    """Where each tick of the scale from ``left`` to ``right`` goes, its number and the
    number's anchor; the scale's end is placed first and a number that would overlap one
    placed is left out (empty), its tick kept (a jitter scale to 40: 0 and 1 would touch).

    >>> from motionstyle.render.highlight import HEAT
    >>> scale = Highlight("jitter", np.zeros((1, 1)), 0.0, 40.0, ((0.0, "0"), (1.0, "1"), (40.0, "40")), HEAT, "", "")
    >>> [text for _, text, _ in _tick_labels(scale, 0, 200, lambda text: 7.0 * len(text))]
    ['', '1', '40']
    """
    span = max(highlight.high - highlight.low, 1e-300)
    placed: list[tuple[float, str, str]] = []
    taken: list[tuple[float, float]] = []  # the numbers' extents placed so far
    for value, text in reversed(highlight.ticks):
        x = left + (right - left - 1) * (value - highlight.low) / span
        anchor = "la" if x < left + 8 else "ra" if x > right - 8 else "ma"
        size = length(text)
        start = x if anchor == "la" else x - size if anchor == "ra" else x - size / 2
        if any(start < end + 4 and begin < start + size + 4 for begin, end in taken):
            text = ""
        else:
            taken.append((start, start + size))
        placed.append((x, text, anchor))
    return placed[::-1]


def _grid_lines(camera: Camera, target: np.ndarray, ground: float, spacing: float, size: int,
                offset: np.ndarray) -> list[list[tuple[list[float], tuple[int, int, int]]]]:
    """Per frame, the floor grid's cell sides around the target as (line, shade): clipped at the
    camera's near plane and to the panel, fading out towards the grid's round edge."""
    n, cells = len(target), GRID_CELLS
    ticks = np.arange(-cells, cells + 1) * spacing
    a, b = (m.ravel() for m in np.meshgrid(ticks, ticks[:-1], indexing="ij"))
    starts = np.concatenate([np.stack([a, b], -1), np.stack([b, a], -1)])  # (x, z) of sides along z, then x
    steps = np.concatenate([np.tile([0.0, spacing], (len(a), 1)), np.tile([spacing, 0.0], (len(a), 1))])
    centre = np.round(target[:, [0, 2]] / spacing) * spacing
    ends = [centre[:, None] + starts, centre[:, None] + starts + steps]  # (n, sides, 2)
    reach = np.linalg.norm((ends[0] + ends[1]) / 2 - target[:, None, [0, 2]], axis=-1) / (cells * spacing)
    fades = len(GRID_SHADES)  # a shade of `fades`: not drawn
    shade = np.clip(np.floor((reach - 0.45) / 0.55 * fades), 0, fades).astype(np.intp)
    p, q = (camera.view(np.stack([e[..., 0], np.full(e.shape[:2], ground), e[..., 1]], -1), target[:, None])
            for e in ends)
    near, step = camera.near, q - p
    keep = ((p[..., 2] > near) | (q[..., 2] > near)) & (shade < fades)
    cut = p + ((near - p[..., 2]) / np.where(step[..., 2] == 0, 1.0, step[..., 2]))[..., None] * step
    p, q = np.where((p[..., 2] < near)[..., None], cut, p), np.where((q[..., 2] < near)[..., None], cut, q)
    inside, a2, b2 = _clip_to_box(camera.pixels(p, size), camera.pixels(q, size), size)
    keep &= inside
    lines = np.concatenate([a2, b2], axis=-1) + np.tile(offset, 2)
    return [[(line, GRID_SHADES[s]) for line, s in zip(frame_lines.tolist(), frame_shade.tolist())]
            for frame_lines, frame_shade in ((lines[i][keep[i]], shade[i][keep[i]]) for i in range(n))]


def _clip_to_box(a: np.ndarray, b: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky: segments a-b (..., 2) cut to the square [0, size]²: (any part inside, new a, new b)."""
    d = b - a
    low, high = np.zeros(a.shape[:-1]), np.ones(a.shape[:-1])
    ok = np.ones(a.shape[:-1], bool)
    for axis in (0, 1):
        for p, q in ((-d[..., axis], a[..., axis]), (d[..., axis], size - a[..., axis])):
            with np.errstate(divide="ignore", invalid="ignore"):
                r = q / p
            ok &= ~((p == 0) & (q < 0))
            low = np.where(p < 0, np.maximum(low, r), low)
            high = np.where(p > 0, np.minimum(high, r), high)
    ok &= low <= high
    return ok, a + low[..., None] * d, a + high[..., None] * d


def _font(pixels: int):
    try:
        return ImageFont.load_default(size=pixels)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def clip_frames(scenes: list[ClipScene], labels: list[str], start: float = 0.0,
                end: float | None = None) -> list[range]:
    """The frames of each clip from ``start`` to ``end`` seconds (each clip at its own rate;
    ``end`` None: to its end), at least one frame each (see :func:`check_preview` for the
    settings).

    Examples
    --------
    >>> import motionstyle as ms
    >>> scenes = prepare_scenes(list(ms.demo_clips()))  # 4 s and 5 s at 30 frames/s
    >>> clip_frames(scenes, ["a", "b"], 1.0, 4.5)
    [range(30, 120), range(30, 135)]
    >>> clip_frames(scenes, ["a", "b"], 4.2)
    Traceback (most recent call last):
        ...
    motionstyle.errors.SettingsError: a: the start, 4.2 s, is past the clip's last frame (3.96667 s)
    """
    ranges = []
    for scene, label in zip(scenes, labels):
        if start * scene.fps >= scene.n_frames - 0.5:  # (before int(): a huge start is past the end too)
            raise SettingsError(f"{label}: the start, {start:g} s, is past the clip's last frame "
                                f"({(scene.n_frames - 1) / scene.fps:g} s)")
        first = int(round(start * scene.fps))
        stop = scene.n_frames if end is None else min(scene.n_frames, int(round(min(end, 1e12) * scene.fps)))
        ranges.append(range(first, max(stop, first + 1)))
    return ranges


def check_preview(path: str | os.PathLike[str], n_clips: int, *, size: int = 480, highlight: str | None = None,
                  start: float = 0.0, end: float | None = None, trail: float = 0.0, camera: str = "follow") -> None:
    """Raise :class:`SettingsError` for settings :func:`render_preview` refuses (before any clip
    is read): the file type, the size, the highlight, the part to render, the trail.

    Examples
    --------
    >>> check_preview("walk.mp4", 3, highlight="change", start=1.0, end=2.5)
    >>> check_preview("walk.mp4", 2, highlight="change")
    Traceback (most recent call last):
        ...
    motionstyle.errors.SettingsError: a highlight compares clips in the order INPUT REFERENCE OUTPUT: ...
    """
    if Path(path).suffix.lower() not in (".mp4", ".gif", ".png"):
        raise SettingsError(f"{path}: the preview must be .mp4, .gif or .png (one frame)")
    if size < 64 or size > 4096 or size % 2:
        raise SettingsError(f"size must be an even number of pixels from 64 to 4096, got {size}")
    check_settings({"trail": trail})
    if not (np.isfinite(start) and start >= 0) or (end is not None and not end > start):
        raise SettingsError(f"the part to render must start at 0 s or later and end after it, got {start:g} "
                            f"to {'the end' if end is None else f'{end:g}'}")
    check_settings({"camera": camera})
    if highlight is not None:
        check_highlight(highlight, n_clips)


def render_preview(
    motions: list[Motion],
    path: str | os.PathLike[str],
    *,
    labels: list[str] | None = None,
    fps: float | None = None,
    size: int = 480,
    up: str | None = None,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    highlight: str | None = None,
    start: float = 0.0,
    end: float | None = None,
    trail: float = 0.0,
    same_scale: bool = False,
    camera: str = "follow",
) -> int:
    """Write an MP4 or GIF (by ``path``'s suffix) of the clips side by side, or a PNG of its
    first frame; returns the frame count.

    Parameters
    ----------
    motions : list of Motion
        The clips, drawn left to right; shorter ones loop until the longest ends.
    labels : list of str, optional
        Panel titles (default: clip 1, clip 2, ...).
    fps : float, optional
        Output frame rate (default: the first clip's). Frames are shown one per output frame.
    size : int
        Panel width and height in pixels (the video is ``size * len(motions)`` wide).
    up : {"x", "y", "z"}, optional
        The up axis (found from the data when omitted).
    highlight : {"change", "jitter", "contacts"}, optional
        Colour the last clip (the output of ``motions`` = input, reference, output) by what
        changed, with a legend (see :mod:`motionstyle.render.highlight`); measured on the
        whole clips.
    start, end : float
        The part to render, in seconds from each clip's start (default: all of it); a PNG shows
        the frame at ``start``.
    trail : float
        Seconds of the pelvis' path to draw on the floor, 0 to 60 (default 0: none).
    same_scale : bool
        Frame every panel's figure as the tallest one (default: each its own, so clips of
        other units or sizes fill their panels alike).
    camera : {"follow", "side", "front"}
        See :data:`~motionstyle.options.CAMERAS`.
    """
    check_preview(path, len(motions), size=size, highlight=highlight, start=start, end=end, trail=trail,
                  camera=camera)
    suffix = Path(path).suffix.lower()
    labels = list(labels) if labels else [f"clip {k + 1}" for k in range(len(motions))]
    if len(labels) != len(motions):
        raise SettingsError(f"{len(labels)} labels for {len(motions)} clips")
    scenes = prepare_scenes(motions, up)
    ranges = clip_frames(scenes, labels, start, end)
    colours = None if highlight is None else compute_highlight(highlight, motions, scenes[-1])
    draw = render_frames(scenes, labels, size, highlight=colours, frames=ranges, trail=trail, same_scale=same_scale,
                         camera=camera)
    n_frames = 1 if suffix == ".png" else max(len(r) for r in ranges)
    fps = scenes[0].fps if fps is None else fps  # (0 is a rate asked for, and refused below)
    if not (np.isfinite(fps) and 1.0 <= fps <= 1000.0):  # what a video player can show
        raise MotionError(f"a preview at {fps:g} frames/s cannot be encoded; pass a rate between 1 and 1000 "
                          f"(--fps)")
    frames = (draw(i) for i in range(n_frames))

    def counted():
        for i, image in enumerate(frames, start=1):
            yield image
            if progress is not None:
                progress(i, n_frames)

    with atomic_write(path, overwrite=overwrite) as handle:
        if suffix == ".png":
            next(counted()).save(handle, format="PNG")
        elif suffix == ".gif":
            palette = _palette()
            images = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in counted()]
            images[0].save(handle, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(round(1000 / fps)), loop=0, optimize=False)
        else:
            _write_mp4(handle.name, counted(), (size * len(scenes), size), fps)
    return n_frames


def _palette() -> Image.Image:
    """A fixed palette: the drawing colours, their blends with the background (anti-aliased
    text, the grid's shades), the highlight scales and a grey ramp; quantizing to it is much
    faster than per-frame palettes."""
    colours = [BACKGROUND, *GRID_SHADES, TEXT, *SHADOWS, TRAIL, NEUTRAL, *COLOURS.values()]
    entries = []
    for colour in colours:
        for t in np.linspace(0.0, 1.0, 10):
            entries.append(blend(colour, BACKGROUND, t))
    for stops in (HEAT, TRAFFIC):
        scale = Highlight("", np.zeros((1, 1)), 0.0, 1.0, (), stops, "", "")
        entries += [tuple(c) for c in scale.colours(np.linspace(0.0, 1.0, 32)).tolist()]
    entries += [(v, v, v) for v in range(0, 256, 16)]
    entries = list(dict.fromkeys(entries))[:256]
    flat = [c for entry in entries for c in entry] + [0] * (768 - 3 * len(entries))
    image = Image.new("P", (1, 1))
    image.putpalette(flat)
    return image


def _write_mp4(filename: str, images, frame_size: tuple[int, int], fps: float) -> None:
    import imageio_ffmpeg

    # raw RGB frames down a pipe; x264's fastest preset (the default one was the slowest part of
    # rendering): at the same quality (CRF 15) the file is about 2.5 times larger
    writer = imageio_ffmpeg.write_frames(filename, frame_size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                         output_params=["-preset", "ultrafast", "-f", "mp4"], macro_block_size=1,
                                         quality=7)
    writer.send(None)
    try:
        for image in images:
            writer.send(image.tobytes())
    finally:
        writer.close()
