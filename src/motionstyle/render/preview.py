"""Side-by-side stick-figure previews, drawn with Pillow (MP4 through imageio-ffmpeg, or GIF).

Each clip gets a panel; every panel uses the same camera (direction, distance, lens) and
follows its own clip's pelvis over a ground grid, so the figures stay in view and comparable.
Bones are thick lines, joints dots, the character's left in blue and right in red; each panel
shows its label and the frame counter. Shorter clips loop.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..errors import MotionError, SettingsError
from ..io import atomic_write
from ..motion import Motion
from .scene import CENTRE, LEFT, RIGHT, ClipScene, prepare_scenes

COLOURS = {LEFT: (52, 120, 246), RIGHT: (232, 65, 60), CENTRE: (70, 70, 78)}
BACKGROUND, GRID, TEXT = (247, 247, 244), (205, 205, 198), (30, 30, 30)


class Camera:
    """A perspective camera at a fixed direction and distance from a moving target (Y up).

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
    """

    def __init__(self, distance: float, azimuth_deg: float = 35.0, elevation_deg: float = 12.0,
                 focal: float = 1.6) -> None:
        az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
        forward = -np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        self.axes = np.stack([right, np.cross(right, forward), forward])  # camera x, y, z (z = view)
        self.distance, self.focal = distance, focal

    def project(self, points: np.ndarray, target: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (..., 2) and depth (...) of world points (..., 3) for a square image;
        ``target`` (3,) or broadcastable against ``points`` (one per frame, say)."""
        cam = (points - target) @ self.axes.T
        depth = cam[..., 2] + self.distance
        safe = np.maximum(depth, 1e-6 * self.distance)
        scale = self.focal * size / 2 / safe
        return np.stack([size / 2 + cam[..., 0] * scale, size / 2 - cam[..., 1] * scale], axis=-1), depth


def render_frames(scenes: list[ClipScene], labels: list[str], size: int = 480) -> Callable[[int], Image.Image]:
    """A function drawing frame ``i`` of the side-by-side preview as a Pillow image.

    The geometry (projections, drawing order by depth, grid lines) is computed with NumPy for
    blocks of frames at once, so drawing a frame is only a few dozen Pillow calls.
    """
    return _Painter(scenes, labels, size).draw


_BLOCK = 256  # frames whose geometry is computed at once


class _Painter:
    """Draws frames of the preview; keeps one block of precomputed geometry per clip."""

    def __init__(self, scenes: list[ClipScene], labels: list[str], size: int) -> None:
        height = max(float(np.percentile(np.ptp(s.positions[..., 1], axis=1), 95)) for s in scenes)
        self.height = height if height > 0 else 1.0
        self.camera = Camera(distance=1.9 * self.height, focal=2.0)
        self.ground = [float(np.percentile(s.positions[..., 1].min(axis=1), 5)) for s in scenes]
        self.scenes, self.size = scenes, size
        self.font, self.small_font = _font(max(12, size // 28)), _font(max(10, size // 40))
        self.width = max(2, size // 80)
        self.label_stamps = [_stamp(label, self.font, "mt", (size / 2, size * 0.03), size) for label in labels]
        self.blocks: dict[int, tuple[int, list]] = {}  # clip -> (first frame, per-frame geometry)

    def draw(self, i: int) -> Image.Image:
        size = self.size
        image = Image.new("RGB", (size * len(self.scenes), size), BACKGROUND)
        pen = ImageDraw.Draw(image)
        for k, scene in enumerate(self.scenes):
            f = i % scene.n_frames
            grid, bones, joints = self._geometry(k, f)
            for line in grid:
                pen.line(line, fill=GRID, width=1)
            for segment, side in bones:
                pen.line(segment, fill=COLOURS[side], width=self.width)
            for box, side in joints:
                pen.ellipse(box, fill=COLOURS[side])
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
        """(grid polylines, bones far to near, joints far to near) for frames ``start:stop`` of clip ``k``."""
        scene, size, camera = self.scenes[k], self.size, self.camera
        n = stop - start
        root = scene.root[start:stop]
        target = np.stack([root[:, 0], np.full(n, self.ground[k] + 0.5 * self.height), root[:, 2]], axis=1)
        offset = np.array([k * size, 0.0])
        xy, depth = camera.project(scene.positions[start:stop], target[:, None], size)
        xy += offset
        rows = np.arange(n)[:, None]

        bones = scene.bones
        order = np.argsort(-depth[:, bones].mean(axis=2), axis=1)  # far bones first
        segments = xy[:, bones].reshape(n, len(bones), 4)[rows, order]
        bone_sides = scene.sides[bones[:, 1]][order]

        drawn = np.zeros(depth.shape[1], bool)
        drawn[bones.ravel()] = True
        order = np.argsort(-depth, axis=1)
        order = order[drawn[order]].reshape(n, -1)  # far joints first, those on a bone only
        centres = xy[rows, order]
        radius = self.width * 0.9
        boxes = np.concatenate([centres - radius, centres + radius], axis=2)
        joint_sides = scene.sides[order]

        grid = _grid_lines(camera, target, self.ground[k], self.height / 2, size, offset)
        return list(zip(grid, [list(zip(*pair)) for pair in zip(segments.tolist(), bone_sides.tolist())],
                        [list(zip(*pair)) for pair in zip(boxes.tolist(), joint_sides.tolist())]))


def _stamp(text: str, font, anchor: str, xy: tuple[float, float], size: int) -> tuple[tuple, Image.Image | None]:
    """Text drawn once into a panel-sized mask: (bounding box, cropped mask), to paste in the
    text colour (the same pixels as drawing the text there)."""
    mask = Image.new("L", (size, size), 0)
    ImageDraw.Draw(mask).text(xy, text, fill=255, font=font, anchor=anchor)
    box = mask.getbbox()
    return (box, mask.crop(box)) if box else ((0, 0, 0, 0), None)


def _grid_lines(camera: Camera, target: np.ndarray, ground: float, spacing: float, size: int,
                offset: np.ndarray) -> list[list[list[float]]]:
    """Per frame, the ground lines around the target as flat polylines; a cell side is drawn
    only if both its ends are far enough in front of the camera (so perspective stays right)."""
    n = 4
    ticks = np.arange(-n, n + 1) * spacing
    cx, cz = np.round(target[:, 0] / spacing) * spacing, np.round(target[:, 2] / spacing) * spacing
    a, b = np.meshgrid(ticks, ticks, indexing="ij")
    nodes = np.stack(np.broadcast_arrays(cx[:, None, None] + a, ground, cz[:, None, None] + b), axis=-1)
    xy, depth = camera.project(nodes, target[:, None, None], size)
    xy += offset
    # lines of constant first index, then of constant second index: (frames, lines, nodes)
    xy = np.concatenate([xy, xy.transpose(0, 2, 1, 3)], axis=1)
    ahead = np.concatenate([depth, depth.transpose(0, 2, 1)], axis=1) > 0.45 * camera.distance
    count = ahead.sum(axis=2)
    first = np.argmax(ahead, axis=2)
    # depth is linear along a line, so the nodes ahead of the camera are consecutive
    whole = (count >= 2) & (count == 2 * n + 1 - np.argmax(ahead[..., ::-1], axis=2) - first)
    lines = []
    for points, oks, counts, starts, wholes in zip(xy.reshape(*xy.shape[:2], -1).tolist(), ahead.tolist(),
                                                   count.tolist(), first.tolist(), whole.tolist()):
        frame = []
        for line, ok, c, s, w in zip(points, oks, counts, starts, wholes):
            if w:
                frame.append(line[2 * s:2 * (s + c)])
            elif c >= 2:  # not consecutive (rounding at the near limit): side by side
                frame += [line[2 * j:2 * j + 4] for j in range(2 * n) if ok[j] and ok[j + 1]]
        lines.append(frame)
    return lines


def _font(pixels: int):
    try:
        return ImageFont.load_default(size=pixels)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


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
) -> int:
    """Write an MP4 or GIF (by ``path``'s suffix) of the clips side by side; returns the frame count.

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
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise SettingsError(f"{path}: the preview must be .mp4 or .gif")
    if size < 64 or size % 2:
        raise SettingsError("size must be an even number of pixels, at least 64")
    labels = list(labels) if labels else [f"clip {k + 1}" for k in range(len(motions))]
    if len(labels) != len(motions):
        raise SettingsError(f"{len(labels)} labels for {len(motions)} clips")
    scenes = prepare_scenes(motions, up)
    draw = render_frames(scenes, labels, size)
    n_frames = max(s.n_frames for s in scenes)
    fps = fps or scenes[0].fps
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
        if suffix == ".gif":
            palette = _palette()
            images = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in counted()]
            images[0].save(handle, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(round(1000 / fps)), loop=0, optimize=False)
        else:
            _write_mp4(handle.name, counted(), (size * len(scenes), size), fps)
    return n_frames


def _palette() -> Image.Image:
    """A fixed palette: the drawing colours, their blends with the background (anti-aliased
    text and lines) and a grey ramp; quantizing to it is much faster than per-frame palettes."""
    colours = [BACKGROUND, GRID, TEXT, *COLOURS.values()]
    entries = []
    for colour in colours:
        for t in np.linspace(0.0, 1.0, 12):
            entries.append(tuple(int(round(c * (1 - t) + b * t)) for c, b in zip(colour, BACKGROUND)))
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
