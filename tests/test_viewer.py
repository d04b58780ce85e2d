"""The browser viewer in headless Chromium: it loads offline, fills the window at any size,
draws across it, answers the keyboard; and it refuses what it cannot show."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import bandai
from PIL import Image

import motionstyle as ms
from motionstyle.cli import main
from motionstyle.render.scene import COLOURS, LEFT, RIGHT
from motionstyle.render.viewer import NARROW, write_viewer

pytestmark = pytest.mark.filterwarnings("ignore::motionstyle.MotionStyleWarning")
_BROWSERS = ("chromium", "chromium-browser", "/usr/bin/chromium", "/usr/bin/chromium-browser", "/snap/bin/chromium")
CHROMIUM = next(filter(None, map(shutil.which, _BROWSERS)), None)  # PATH first, then the system's own
_NO_CHROMIUM = pytest.mark.skipif(CHROMIUM is None, reason=f"no Chromium found (looked for {', '.join(_BROWSERS)}): "
                                  "apt-get install chromium; .ci/run installs it")


def needs_chromium(test):
    """A test in headless Chromium: slow, and skipped (saying so) without one."""
    return pytest.mark.slow(_NO_CHROMIUM(test))
BACKGROUND = np.array([247, 247, 244])
BAR = 60  # pixels at the bottom the control bar may take


def chromium(page: Path, profile: Path, *args: str) -> subprocess.CompletedProcess:
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--virtual-time-budget=3000"]
    return subprocess.run([*flags, *args, page.as_uri()], capture_output=True, text=True, timeout=120)


def screenshot(page: Path, tmp_path: Path, width: int, height: int) -> np.ndarray:
    shot = tmp_path / f"shot_{width}x{height}.png"
    chromium(page, tmp_path / "profile", f"--window-size={width},{height}", f"--screenshot={shot}")
    with Image.open(shot) as image:
        return np.asarray(image.convert("RGB")).astype(int)


def near(pixels: np.ndarray, colour, tolerance: int = 40) -> np.ndarray:
    return np.abs(pixels - np.asarray(colour)).sum(axis=-1) < tolerance


@pytest.fixture(scope="module")
def transfer(tmp_path_factory):
    folder = tmp_path_factory.mktemp("viewer")
    neutral, proud = ms.demo_clips()
    styled = ms.StyleTransfer(timing="keep").fit(neutral, proud).transform(neutral)
    paths = []
    for name, clip in (("neutral", neutral), ("proud", proud), ("styled", styled)):
        ms.write_bvh(clip, folder / f"{name}.bvh")
        paths.append(folder / f"{name}.bvh")
    return paths


@needs_chromium
def test_html_viewer_loads_and_draws_in_headless_chromium(tmp_path):
    walk, proud = bandai("walk_normal_001"), bandai("bye_proud_001")
    html = tmp_path / "view.html"
    assert main(["view", str(walk), str(proud), "-o", str(html), "--labels", "walk,bye"]) == 0
    text = html.read_text()
    assert "http://" not in text.replace("http://www.w3.org", "") and "https://" not in text
    dom = chromium(html, tmp_path / "profile", "--dump-dom").stdout
    assert "<title>motionstyle viewer: ready 2 clips; frames 195,173; drawn</title>" in dom
    pixels = screenshot(html, tmp_path, 900, 500)
    figure = near(pixels[60:], COLOURS[RIGHT]) | near(pixels[60:], COLOURS[LEFT])
    assert figure.sum() > 200  # the stick figures (red and blue bones) were drawn
    assert (np.abs(pixels - BACKGROUND).sum(axis=-1) > 30).mean() > 0.01


@needs_chromium
@pytest.mark.parametrize("width, height", [(1200, 700), (520, 820)])
def test_the_canvas_fills_the_window_and_the_drawing_fills_the_canvas(tmp_path, transfer, width, height):
    html = tmp_path / "view.html"
    assert main(["view", *map(str, transfer), "-o", str(html), "--highlight", "change"]) == 0
    layout = re.search(r'data-layout="canvas (\d+)x(\d+) pixels (\d+)x(\d+) window (\d+)x(\d+) ratio ([\d.]+)"',
                       chromium(html, tmp_path / "profile", f"--window-size={width},{height}", "--dump-dom").stdout)
    assert layout, "the page did not report its layout"
    css_w, css_h, px_w, px_h, win_w, win_h = map(int, layout.groups()[:6])
    ratio = float(layout.group(7))
    assert (css_w, css_h) == (win_w, win_h) and (px_w, px_h) == (round(win_w * ratio), round(win_h * ratio))

    pixels = screenshot(html, tmp_path, width, height)
    assert pixels.shape[:2] == (height, width)
    # the page behind the canvas is white: not one white pixel shows above the control bar
    assert not np.all(pixels[:-BAR] == 255, axis=-1).any()
    panel = width // 3
    for k in range(3):
        columns = pixels[:, k * panel:(k + 1) * panel]
        grey = (np.ptp(columns, axis=-1) < 12) & (columns.mean(axis=-1) < 236) & (columns.mean(axis=-1) > 150)
        floor = grey[height // 2:-BAR]
        edge = max(4, panel // 10)  # the floor grid reaches both sides of every panel
        assert floor[:, :edge].sum() > 20 and floor[:, -edge:].sum() > 20, k
        coloured = (np.ptp(columns, axis=-1) > 60) | (columns.mean(axis=-1) < 110)  # the figure, its dark spine
        rows = np.flatnonzero(coloured[int(0.12 * height):-BAR].sum(axis=1) > 2)
        assert rows.size, k
        if k < 2:  # (the last panel has the legend at the bottom) framed at the preview's two thirds of the
            # panel, of NARROW widths in a narrow panel
            assert 0.55 < (rows[-1] - rows[0]) / min(height, NARROW * panel) < 0.8, k


@needs_chromium
def test_the_camera_starts_at_chest_height_and_orbits_above_the_floor(tmp_path, transfer):
    html = tmp_path / "view.html"
    assert main(["view", *map(str, transfer[:2]), "-o", str(html)]) == 0
    probe = """<script>
    const eye = () => (data.height / 2 + data.distance / zoom * Math.sin(elevation)) / data.height;
    const start = eye(), down = (dy, steps) => {
      canvas.dispatchEvent(new MouseEvent("mousedown", {clientX: 300, clientY: 300}));
      for (let i = 1; i <= steps; i++) {
        window.dispatchEvent(new MouseEvent("mousemove", {clientX: 300, clientY: 300 + dy * i}));
      }
      window.dispatchEvent(new MouseEvent("mouseup"));
    };
    down(-40, 50); const low = eye();
    canvas.dispatchEvent(new WheelEvent("wheel", {deltaY: -3000})); down(-40, 50); const close = eye();
    down(40, 100); const high = elevation;
    document.body.dataset.camera = [start, data.elevation, low, close, high].join("|");
    </script></body>"""
    html.write_text(html.read_text().replace("</body>", probe))
    found = re.search(r'data-camera="([^"]*)"', chromium(html, tmp_path / "profile", "--dump-dom").stdout)
    assert found, "the probe did not run"
    start, looking_down, low, close, high = map(float, found.group(1).split("|"))
    assert 0.65 < start < 0.8 and 0 < looking_down < 0.3  # the eye at chest height, looking slightly down
    assert 0.0 < low < 0.1 and 0.0 < close < 0.2  # dragged (and zoomed in) down: it stops above the floor
    assert high < 1.5  # and short of straight down from above


@needs_chromium
def test_space_pauses_and_the_arrow_keys_step_a_frame(tmp_path, transfer):
    html = tmp_path / "view.html"
    assert main(["view", *map(str, transfer[:2]), "-o", str(html)]) == 0
    probe = """<script>
    const shown = () => document.getElementById("frame").textContent;
    const press = key => window.dispatchEvent(new KeyboardEvent("keydown", {key, bubbles: true}));
    press(" "); const paused = shown(); press("ArrowRight"); press("ArrowRight"); press("ArrowRight");
    press("ArrowLeft"); const stepped = shown();
    setTimeout(() => { document.body.dataset.keys = [paused, stepped, shown(),
      document.getElementById("play").textContent].join("|"); }, 1500);
    </script></body>"""
    html.write_text(html.read_text().replace("</body>", probe))
    keys = re.search(r'data-keys="([^"]*)"', chromium(html, tmp_path / "profile", "--dump-dom").stdout)
    assert keys, "the probe did not run"
    paused, stepped, later, button = keys.group(1).split("|")
    first = int(re.search(r"frame (\d+)/", paused).group(1))
    assert stepped == f"frame {first + 2}/150" and later == stepped and button == "play"


def test_viewer_refuses_positions_that_overflow():
    from make_fixtures import chain_skeleton

    skel = chain_skeleton(3)
    offsets = np.zeros_like(skel.offsets)
    offsets[1:, 1] = 1e308  # each finite; their sum along the chain is not
    huge = ms.Skeleton(skel.names, skel.parents, offsets, skel.channels, skel.end_sites)
    clip = ms.Motion(huge, np.zeros((3, huge.n_channels)), 1 / 30)
    path = Path(tempfile.mkdtemp()) / "v.html"
    with pytest.raises(ms.MotionError, match="overflow"):
        write_viewer([clip], path)
    assert not path.exists()


def test_the_viewer_needs_no_pillow(tmp_path):
    """`view` is not a preview: it works without the preview extra (Pillow, matplotlib, ffmpeg)."""
    script = ("import sys, motionstyle as ms\nfrom motionstyle.render.viewer import write_viewer\n"
              "neutral, proud = ms.demo_clips()\n"
              "styled = ms.StyleTransfer(timing='keep').fit(neutral, proud).transform(neutral)\n"
              f"write_viewer([neutral, proud, styled], {str(tmp_path / 'v.html')!r}, highlight='contacts')\n"
              "print(sorted({'PIL', 'matplotlib', 'imageio_ffmpeg'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]" and (tmp_path / "v.html").stat().st_size > 10_000


def test_the_viewer_carries_the_highlight_and_checks_it_first(tmp_path, transfer):
    html = tmp_path / "view.html"
    assert main(["view", *map(str, transfer), "-o", str(html), "--highlight", "jitter"]) == 0
    assert '"kind":"jitter"' in html.read_text()
    # two clips cannot be compared; the files are not even read
    assert main(["view", "missing.bvh", "gone.bvh", "-o", str(tmp_path / "w.html"), "--highlight", "change"]) == 2
    assert not (tmp_path / "w.html").exists()
