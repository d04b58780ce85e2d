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

from ..errors import SettingsError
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
        """Pixel coordinates (n, 2) and depth (n,) of world points for a square image."""
        cam = (points - target) @ self.axes.T
        depth = cam[:, 2] + self.distance
        safe = np.maximum(depth, 1e-6 * self.distance)
        scale = self.focal * size / 2 / safe
        return np.stack([size / 2 + cam[:, 0] * scale, size / 2 - cam[:, 1] * scale], axis=1), depth


def render_frames(scenes: list[ClipScene], labels: list[str], size: int = 480) -> Callable[[int], Image.Image]:
    """A function drawing frame ``i`` of the side-by-side preview as a Pillow image."""
    height = max(float(np.percentile(np.ptp(s.positions[..., 1], axis=1), 95)) for s in scenes)
    height = height if height > 0 else 1.0
    camera = Camera(distance=1.9 * height, focal=2.0)
    ground = [float(np.percentile(s.positions[..., 1].min(axis=1), 5)) for s in scenes]
    font = _font(max(12, size // 28))
    width = max(2, size // 80)
    spacing = height / 2

    def draw(i: int) -> Image.Image:
        image = Image.new("RGB", (size * len(scenes), size), BACKGROUND)
        pen = ImageDraw.Draw(image)
        for k, scene in enumerate(scenes):
            f = i % scene.n_frames
            root = scene.root[f]
            target = np.array([root[0], ground[k] + 0.5 * height, root[2]])
            offset = np.array([k * size, 0.0])
            _grid(pen, camera, target, ground[k], spacing, size, offset)
            xy, depth = camera.project(scene.positions[f], target, size)
            xy = xy + offset
            order = np.argsort(-depth[scene.bones].mean(axis=1))  # far bones first
            for a, b in scene.bones[order]:
                pen.line([tuple(xy[a]), tuple(xy[b])], fill=COLOURS[int(scene.sides[b])], width=width)
            radius = width * 0.9
            drawn = np.zeros(len(depth), bool)
            drawn[scene.bones.ravel()] = True
            for p in np.argsort(-depth):
                if not drawn[p]:
                    continue
                x, y = xy[p]
                pen.ellipse([x - radius, y - radius, x + radius, y + radius], fill=COLOURS[int(scene.sides[p])])
            pen.text((k * size + size / 2, size * 0.03), labels[k], fill=TEXT, font=font, anchor="mt")
            pen.text((k * size + size * 0.03, size * 0.97), f"frame {f + 1}/{scene.n_frames}", fill=TEXT,
                     font=_font(max(10, size // 40)), anchor="ld")
            if k:
                pen.line([(k * size, 0), (k * size, size)], fill=GRID, width=1)
        return image

    return draw


def _grid(pen, camera, target, ground, spacing, size, offset) -> None:
    """Ground lines around the target, cell by cell (so perspective stays right near the camera)."""
    n = 4
    cx, cz = np.round(target[0] / spacing) * spacing, np.round(target[2] / spacing) * spacing
    ticks = np.arange(-n, n + 1) * spacing
    a, b = np.meshgrid(ticks, ticks, indexing="ij")
    nodes = np.stack([cx + a, np.full_like(a, ground), cz + b], axis=-1)
    xy, depth = camera.project(nodes.reshape(-1, 3), target, size)
    xy, depth = xy.reshape(a.shape + (2,)) + offset, depth.reshape(a.shape)
    near = 0.45 * camera.distance
    for i in range(2 * n + 1):
        for j in range(2 * n):
            for p, q in (((i, j), (i, j + 1)), ((j, i), (j + 1, i))):
                if depth[p] > near and depth[q] > near:
                    pen.line([tuple(xy[p]), tuple(xy[q])], fill=GRID, width=1)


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

    writer = imageio_ffmpeg.write_frames(filename, frame_size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                         output_params=["-f", "mp4"], macro_block_size=1, quality=7)
    writer.send(None)
    try:
        for image in images:
            writer.send(image.tobytes())
    finally:
        writer.close()
