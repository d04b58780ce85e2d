"""Command-line interface: parse arguments, call one library function, map errors to exit codes.

Exit status: 0 success; 2 a user error (bad file, bad argument, existing output) reported as
one line ``motionstyle: error: ...`` on stderr; 1 a bug (traceback shown); 130 on Ctrl-C; 143 on SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import threading
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, cast

from .errors import InputError, MotionStyleError, SettingsError, SkeletonError, did_you_mean
from .options import (
    AXES,
    DEFAULT_METHOD,
    DEFAULT_SPACE,
    DEFAULT_TIMING,
    GROUP_NAMES,
    LENGTH_UNITS,
    MAX_DECIMALS,
    ONLINE_DEFAULTS,
    PARAMETERS,
    PRECISIONS,
    STRENGTH,
    Choice,
    Interval,
    PerGroup,
    __version__,
)
from .signals import Terminated, terminating

if TYPE_CHECKING:  # the commands import what they use when they run: `--help` loads no NumPy
    from .model import StyleModel
    from .motion import Motion
    from .transfer import PartsTransfer, Reference, StyleTransfer

EXIT_OK, EXIT_BUG, EXIT_USER, EXIT_INTERRUPT, EXIT_TERMINATED = 0, 1, 2, 130, 143
_ORDER_HELP = "the clips in the order used by every command: INPUT REFERENCE OUTPUT"

_JOINTS_HELP = (
    "joints to restyle: joint names and/or groups, comma separated "
    f"(groups: {', '.join(GROUP_NAMES)}); default: all"
)


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error every user mistake gets, pointing at ``--help``."""

    def error(self, message: str) -> NoReturn:
        command = self.prog.removeprefix("motionstyle").strip()  # a subcommand's, once: "transfer: "
        where = f"{command}: " if command else ""
        choice = re.match(r"argument .*: invalid choice: '(.*)' \(choose from (.*)\)$", message)
        if choice:  # a close match to a mistyped command or setting
            message += did_you_mean(choice[1], re.findall(r"'([^']*)'", choice[2]))
        self.exit(EXIT_USER, f"motionstyle: error: {where}{message} (see {self.prog} --help)\n")


class _ExamplesFormatter(argparse.HelpFormatter):
    """Help wrapped to the terminal, but for the epilog's example lines (indented), kept as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n".join(indent + line if line.startswith(" ") else super(_ExamplesFormatter, self)._fill_text(
            line, width, indent) for line in text.splitlines())


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = _Parser(
        prog="motionstyle",
        description="Transfer the style of one motion-capture clip onto another "
        "(Kilias & Mousas 2017). Start with `motionstyle demo`.",
    )
    parser.add_argument("--version", action="version", version=f"motionstyle {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    inputs = _Inputs()  # the type of every file read: `-` is standard input

    p = sub.add_parser("demo", help="run the whole pipeline on generated walks (no files needed)",
                       description="Generate a neutral and a proud walk, transfer the proud style onto "
                       "the neutral walk, write the three BVH files and print how close each joint "
                       "got to the reference's distribution.")
    p.add_argument("-o", "--output", default="demo", type=Path, help="output folder (default: demo/)")
    p.add_argument("--joints", default="all", help=_JOINTS_HELP)
    p.add_argument("--force", action="store_true", help="overwrite existing demo files")
    _add_choice(p, "--preview",
                   help="also write preview.mp4 / preview.gif and stats.png (default: mp4 if the preview "
                   "extra is installed, else none)")
    _add_precision_option(p, "shortest")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("info", help="print a BVH file's skeleton, channels, timing and joint groups, or a "
                       "style model's",
                       description="Print the skeleton tree with each joint's channels and rotation "
                       "order and role (what a joint is: pelvis, left_thigh..., used to match joints across "
                       "rigs), the frame count and rate, and the body-part groups found; for a style "
                       "model (from `motionstyle fit`), its clips, frames, joints and sample spaces.",
                       epilog="examples: motionstyle info walk.bvh; motionstyle info walk.bvh --json; "
                       "motionstyle info proud.style; cat walk.bvh | motionstyle info -")
    p.add_argument("input", type=inputs, help="BVH file or style model; - reads standard input")
    p.add_argument("--json", action="store_true", help="print JSON (machine-readable) instead of text")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("convert", help="convert a CMU-style ASF/AMC clip to BVH",
                       description="Read an Acclaim AMC motion on its ASF skeleton (the CMU database's own "
                       "format) and write the equivalent BVH: one joint per bone at the bone's start, rotations "
                       "in degrees, positions in the ASF's length unit. AMC files store no frame rate: give it "
                       "with --fps (CMU captured at 120).",
                       epilog="example: motionstyle convert 02_01.amc --asf 02.asf -o 02_01.bvh")
    p.add_argument("input", type=inputs, help="AMC motion file (- reads standard input)")
    p.add_argument("--asf", required=True, type=inputs, help="the subject's ASF skeleton file")
    p.add_argument("-o", "--output", required=True, type=_bvh_output,
                   help="BVH file to write (- writes standard output)")
    p.add_argument("--fps", type=float, default=120.0, help="frames per second of the AMC (default: 120)")
    _add_positions_option(p)
    _add_precision_option(p, "shortest")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_convert)

    p = sub.add_parser("export", help="write a BVH clip as glTF/GLB (game engines, the web) or NumPy arrays (.npz)",
                       description="By the output's suffix.\n"
                       ".glb/.gltf: the skeleton (one node per joint, names kept) with a skin of its joints "
                       "(an armature in Blender), a body bound to it (a capsule per bone; --no-mesh for none) "
                       "and one animation, in metres and Y-up, for game engines, three.js and Blender.\n"
                       ".npz: the clip's channels, joint names, parents, offsets, End Sites, frame time, local "
                       "quaternions (x, y, z, w) and world positions of every joint (np.load(path) reads it; "
                       "the layout is in motionstyle.io.npz), for learning pipelines.",
                       epilog="examples:\n  motionstyle export walk.bvh -o walk.glb\n"
                       "  motionstyle export walk.bvh -o walk.glb --unit cm --up z\n"
                       "  motionstyle export 02_01.bvh -o 02_01.glb --unit 0.056444 --no-mesh\n"
                       "  motionstyle export walk.bvh -o walk.npz",
                       formatter_class=_ExamplesFormatter)
    p.add_argument("input", type=inputs, help="BVH file (- reads standard input)")
    p.add_argument("-o", "--output", required=True, type=_file_output, help=".glb, .gltf or .npz file to write")
    _add_gltf_options(p)
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("transfer", help="restyle a clip with the style of a reference clip",
                       description="Map each selected joint's distribution of rotations in INPUT onto "
                       "the reference's (Kilias & Mousas 2017; by default with the minimum-displacement "
                       "map on rotation vectors, see --method and --space), then keep the feet the input "
                       "plants planted (--feet; by default the root moves under the styled legs, so the stride and "
                       "the walking speed become the style's); joints not selected and not in the legs are "
                       "written exactly as read. Then the "
                       "clip is resampled in time to the reference's tempo (--timing; the frame count changes and "
                       "is reported).",
                       epilog="example: motionstyle transfer walk.bvh --style proud_walk.bvh "
                       "--joints upper-body -o walk_proud.bvh")
    p.add_argument("input", type=inputs, help="BVH clip to restyle (the content; - reads standard input)")
    _add_style_option(p)
    p.add_argument("-o", "--output", required=True, type=_bvh_output,
                   help="BVH file to write (- writes standard output), or .glb/.gltf as export writes it "
                   "(--unit, --up, --no-mesh)")
    _add_transfer_options(p)
    _add_positions_option(p)
    _add_precision_option(p, "input")
    _add_gltf_options(p, up=False)  # --up is the transfer's, and the glTF's too
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_transfer)

    p = sub.add_parser("batch", help="restyle every BVH file under a folder (resumable, parallel)",
                       description="Restyle every *.bvh under IN_DIR into OUT_DIR, mirroring the folder layout.\n"
                       "Outputs that already exist are skipped (replaced with --force), so an interrupted\n"
                       "batch is finished by running it again. A failing file is reported and the batch goes\n"
                       "on; the exit status is non-zero if any file failed. --format glb or gltf writes glTF\n"
                       "instead, each file as export writes it (--unit, --up, --no-mesh).",
                       epilog="examples:\n  motionstyle batch takes/ --style proud.bvh -o styled/ --workers 2\n"
                       "  motionstyle batch takes/ --style proud.bvh -o styled/ --format glb --unit cm",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input_dir", type=Path, metavar="IN_DIR", help="folder with BVH files (searched recursively)")
    _add_style_option(p)
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT_DIR",
                   help="the folder the restyled files go to, in IN_DIR's layout (created if needed; outside IN_DIR)")
    _add_transfer_options(p)
    _add_number(p, "--workers", default=os.cpu_count() or 1, metavar="N", help="worker processes",
                default_help="one per core")
    p.add_argument("--dask", metavar="ADDRESS", help="run on the Dask distributed scheduler at ADDRESS "
                   "(e.g. tcp://10.0.0.5:8786); workers must share the file system")
    _add_positions_option(p)
    _add_precision_option(p, "input")
    _add_choice(p, "--format", default="bvh",
                   help="the outputs' format: BVH, or glTF as GLB or .gltf files (default: bvh)")
    _add_gltf_options(p, up=False)  # --up is the transfer's, and the glTF's too
    p.add_argument("--force", action="store_true", help="restyle every file again, replacing existing outputs")
    p.set_defaults(func=_cmd_batch)

    p = sub.add_parser("stream", help="restyle motion lines live, from stdin or a TCP socket",
                       description="Read BVH motion lines (one frame per line, channels as in SKEL.bvh) "
                       "from stdin, or from each client of --listen, and write the styled lines back, "
                       "flushed per frame. The map is fitted offline on SKEL.bvh's motion (the performer's "
                       "own neutral clip) with the same options as `transfer`, so the styled lines equal "
                       "what `transfer` writes for the same frames; with --online the input's statistics "
                       "are learned as frames arrive instead (one --style). Lines are checked as a file's "
                       "motion lines are; a line longer than the file reader allows is refused as soon as "
                       "that much of it has arrived, so memory stays bounded. With --listen, many clients "
                       "are served at once, each with its own stream; a client's bad line, silence or "
                       "hang-up never affects the others.",
                       epilog="example: tail -n +200 walk.bvh | motionstyle stream --style proud.bvh "
                       "--skeleton walk.bvh")
    _add_style_option(p)
    p.add_argument("--skeleton", required=True, type=Path, metavar="SKEL",
                   help="BVH file giving the incoming channel layout (and, unless --online, the input statistics)")
    _add_transfer_options(p)
    p.add_argument("--listen", metavar="HOST:PORT", help="serve TCP clients instead of stdin/stdout "
                   "(port 0: any free port; the address is printed on stderr)")
    _add_choice(p, "--on-error", default="stop",
                   help="a bad line: stop (stdin: exit 2; --listen: send the client an error line and close "
                   "its connection), or skip it (report it with its line number on stderr, or to the client, "
                   "and go on; stdin then exits 2 at the end) (default: stop)")
    _add_number(p, "--max-clients", default=64, metavar="N",
                help="--listen: clients served at once; one more gets an error line")
    _add_number(p, "--line-timeout", default=10.0, metavar="SECONDS",
                help="--listen: close a client that takes longer to finish a line it began")
    _add_number(p, "--idle-timeout", default=300.0, metavar="SECONDS",
                help="--listen: close a client that sends nothing, or reads nothing, for this long")
    p.add_argument("--online", action="store_true", help="estimate the input statistics on the fly")
    _add_number(p, "--warmup", default=ONLINE_DEFAULTS["warmup"], metavar="N",
                help="--online: frames passed through unchanged while statistics gather")
    _add_number(p, "--forgetting", default=ONLINE_DEFAULTS["forgetting"], metavar="F",
                help="--online: weight decay per frame, 1 = remember everything")
    _add_number(p, "--refit-every", default=ONLINE_DEFAULTS["refit_every"], metavar="N",
                help="--online: refit the map every N frames")
    p.set_defaults(func=_cmd_stream)

    p = sub.add_parser("fit", help="pool one or more style clips into a saved style model",
                       description="Pool the clips' per-joint distributions (Euler and rotation-vector "
                       "statistics) into one style model file, usable wherever --style takes a BVH file, on "
                       "inputs of the clips' rig or of another (the model keeps its rig and is aligned as its "
                       "clips would be). Clips "
                       "that disagree (a joint held more than 30 degrees apart and 4 times its spread, e.g. elbows "
                       "out in one take and in in the other) are refused, naming the joints: pooled, they make a "
                       "pose neither clip takes.",
                       epilog="example: motionstyle fit tired_1.bvh tired_2.bvh -o tired.style")
    p.add_argument("clips", nargs="+", type=inputs, metavar="CLIP", help="BVH clips of one style")
    p.add_argument("-o", "--output", required=True, type=_output_as(".style", ".npz"),
                   help="model file to write (.style)")
    p.add_argument("--pool-anyway", action="store_true", help="pool clips that disagree (with a warning)")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("evaluate", help="measure a transfer: style reached, content kept, feet, jitter",
                       description="Per joint and overall: distance of OUTPUT's distribution to REFERENCE's "
                       "(2-Wasserstein between Gaussians of rotation vectors, degrees), content change "
                       "(mean angle between OUTPUT and INPUT rotations, degrees), jitter (angular "
                       "acceleration of OUTPUT over INPUT, and over the jerkier of INPUT and REFERENCE: above 1, "
                       "the joint shakes more than both), foot sliding (horizontal foot speed during INPUT's "
                       "ground contacts, file units/s) and floor penetration (deepest a foot goes below "
                       "INPUT's ground, file units); and the tempo of every clip: cadence (cycle frequency, Hz), root "
                       "speed (file units/s) and stance ratio. An output of another length (retimed, --timing) is "
                       "compared time-normalised. Arguments: " + _ORDER_HELP + ".",
                       epilog="examples:\n  motionstyle evaluate walk.bvh proud.bvh walk_proud.bvh\n"
                       "  motionstyle evaluate walk.bvh proud.bvh clean.bvh raw.bvh   # --feet root vs off",
                       formatter_class=_ExamplesFormatter)
    p.add_argument("input", type=inputs, help="the clip before the transfer")
    p.add_argument("reference", type=inputs, help="the style clip")
    p.add_argument("output", type=inputs, nargs="+",
                   help="the restyled clip; several are compared side by side (e.g. made with --feet root and off)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_evaluate)

    highlight_help = ("colour the last clip (the OUTPUT of INPUT REFERENCE OUTPUT), with a legend, by: change = each "
                      "joint's rotation change from the input (degrees), jitter = its jitter over the jerkier of "
                      "input and reference, contacts = the feet's sliding where the input plants them")
    p = sub.add_parser("render", help="render clips side by side as an MP4 or GIF preview, or a PNG still",
                       description="Draw the clips side by side as stick figures (left side blue, right "
                       "red) on a ground grid with their shadows, one panel each, each figure framed at the "
                       "same share of its panel (--same-scale: all as the tallest), the camera following each "
                       "clip's pelvis, with labels and a frame counter. Shorter clips loop.",
                       epilog="examples: motionstyle render walk.bvh proud.bvh out.bvh -o preview.mp4 "
                       "--labels input,reference,styled; motionstyle render walk.bvh proud.bvh out.bvh "
                       "-o still.png --start 1.5 --highlight change")
    p.add_argument("clips", nargs="+", type=inputs, metavar="CLIP",
                   help="BVH files, drawn left to right; for a transfer: " + _ORDER_HELP)
    p.add_argument("-o", "--output", required=True, type=_file_output,
                   help="preview file: .mp4, .gif, or .png for one still (the frame at --start)")
    p.add_argument("--labels", help="comma-separated panel titles (default: file names)")
    p.add_argument("--fps", type=float, help="frame rate of the preview (default: the first clip's)")
    p.add_argument("--size", type=int, default=480, help="panel size in pixels (default: 480)")
    _add_choice(p, "--up", help="up axis (default: from the data)")
    p.add_argument("--start", type=float, default=0.0, metavar="SECONDS",
                   help="render from this time, in seconds from each clip's start (default: 0)")
    p.add_argument("--end", type=float, metavar="SECONDS", help="render up to this time, in seconds (default: the end)")
    _add_choice(p, "--highlight", help=highlight_help)
    _add_number(p, "--trail", default=0.0, metavar="SECONDS",
                help="draw the pelvis' path over the last SECONDS on the floor", default_help="0, none")
    _add_choice(p, "--camera", default="follow",
                   help="follow: the same oblique view in every panel; side, front: from each figure's left or "
                   "front (its mean facing); all follow the pelvis (default: follow)")
    p.add_argument("--same-scale", action="store_true",
                   help="frame every figure as the tallest (default: each its own, so rigs in other units or "
                   "of other sizes fill their panels alike)")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("plot", help="plot one joint's distributions with covariance ellipsoids",
                       description="The paper's Fig. 1/2 for one joint: samples of input, reference and output "
                       "with 1σ/2σ ellipses in three projections and a 3-D view, plus every joint's distance "
                       "to the reference before and after. Arguments: " + _ORDER_HELP + ".",
                       epilog="example: motionstyle plot walk.bvh proud.bvh walk_proud.bvh --joint UpperArm_L "
                       "-o arm.png")
    p.add_argument("input", type=inputs, help="the clip before the transfer")
    p.add_argument("reference", type=inputs, help="the style clip")
    p.add_argument("output", type=inputs, help="the restyled clip")
    p.add_argument("--joint", required=True, help="joint to plot, e.g. UpperArm_L")
    _add_choice(p, "--space", default=DEFAULT_SPACE,
                   help=f"samples to plot: Euler angles in the input's order, or rotation vectors about the "
                   f"reference's mean rotation (what the default transfer matches) (default: {DEFAULT_SPACE})")
    p.add_argument("-o", "--png", required=True, type=_output_as(".png"), dest="png_path", help="PNG file to write")
    p.add_argument("--force", action="store_true", help="overwrite the PNG if it exists")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("view", help="write a self-contained HTML player of clips side by side",
                       description="One HTML file that plays the clips in any browser with no network, filling "
                       "the window: play/pause, timeline, speed, drag to orbit, wheel to zoom, space to play or "
                       "pause, arrow keys to step a frame.",
                       epilog="example: motionstyle view walk.bvh proud.bvh out.bvh -o view.html --highlight change")
    p.add_argument("clips", nargs="+", type=inputs, metavar="CLIP",
                   help="BVH files; for a transfer: " + _ORDER_HELP)
    p.add_argument("-o", "--output", required=True, type=_output_as(".html", ".htm"), help="HTML file to write")
    p.add_argument("--labels", help="comma-separated clip titles (default: file names)")
    _add_choice(p, "--up", help="up axis (default: from the data)")
    _add_choice(p, "--highlight", help=highlight_help)
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_view)
    return parser


def _setting(flag: str) -> str:
    """The keyword of :data:`PARAMETERS` an option sets: ``--min-coverage`` sets ``min_coverage``."""
    return flag.removeprefix("--").replace("-", "_")


def _add_number(p: argparse.ArgumentParser, flag: str, *, default: float, help: str,
                default_help: str | None = None, **kwargs: Any) -> None:
    """Add an option taking a number in the range :data:`PARAMETERS` gives its setting: its
    ``type`` checks the range and its help says it."""
    entry = cast(Interval, PARAMETERS[_setting(flag)])
    p.add_argument(flag, type=_setting_type(_setting(flag)), default=default, **kwargs,
                   help=f"{help} ({entry.describe()}; default: {default_help or f'{default:g}'})")


def _setting_type(setting: str) -> Callable[[str], Any]:
    """argparse type of a setting that takes a number: its entry of :data:`PARAMETERS` parses the
    text and refuses it, saying what is allowed."""
    entry = cast("Interval | PerGroup", PARAMETERS[setting])

    def parse(text: str) -> Any:
        try:
            return entry.parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def _add_choice(p: argparse.ArgumentParser, flag: str, **kwargs: Any) -> None:
    """An option taking the names :data:`~motionstyle.options.PARAMETERS` lists for its setting
    (``--on-error``: ``on_error``)."""
    p.add_argument(flag, choices=cast(Choice, PARAMETERS[_setting(flag)]).values, **kwargs)


def _add_style_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--style", required=True, action="append", metavar="[PART=]REF",
                   help="the wanted style: a BVH clip or a style model from `motionstyle fit`; repeat "
                   "with a part for a style per body part, e.g. --style upper-body=proud.style "
                   "--style lower-body=tired.bvh")


def _add_gltf_options(p: argparse.ArgumentParser, up: bool = True) -> None:
    p.add_argument("--unit", type=_length_unit, metavar="UNIT",
                   help="the BVH's length unit, for glTF output in metres: "
                   f"{', '.join(LENGTH_UNITS)} (or in; cmu is CMU's 1/0.45 inch), or a number of metres per "
                   "file unit, e.g. 0.056444 for CMU (default: guessed from the body height)")
    if up:
        _add_choice(p, "--up", help="the BVH's up axis, for glTF output Y-up (default: from the data)")
    p.add_argument("--no-mesh", action="store_true",
                   help="glTF output: the skinned skeleton alone (an armature), without the body of a capsule per bone")


def _length_unit(text: str) -> str:
    """argparse type of ``--unit``: a unit name or a number of metres per file unit."""
    from .options import length_unit

    try:
        length_unit(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _add_transfer_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--joints", default="all", help=_JOINTS_HELP)
    _add_choice(p, "--method", default=DEFAULT_METHOD,
                   help=f"map between the distributions: paper = Kilias & Mousas Eq. 2, mk = minimum-"
                   f"displacement Monge-Kantorovich map, diagonal = per-channel mean/std (default: {DEFAULT_METHOD})")
    _add_choice(p, "--space", default=DEFAULT_SPACE,
                   help=f"statistics on the file's Euler angles (euler, as the paper) or on rotation "
                   f"vectors about each joint's mean rotation (rotvec; order- and gimbal-lock-free) "
                   f"(default: {DEFAULT_SPACE})")
    _add_choice(p, "--up", help="world up axis for --root tilt (default: from the data)")
    _add_choice(p, "--jitter", default="band",
                   help="band: split each joint's motion into a slow band (posture, swings: mapped in full) and a "
                   "fast one (capture noise: shrunk where it would be jerkier than both the input's and the "
                   "reference's), so a still head is not scaled up into shaking; bound: shrink the whole map "
                   "instead (costs style); off: the plain map, the reference's covariance exactly (default: band)")
    p.add_argument("--map", type=Path, metavar="FILE",
                   help="joint map for a reference of another rig: a .toml ('InputJoint = \"RefJoint\"' lines) or "
                   ".json object; without it joints are matched by name, then spelling, then role (see info)")
    _add_number(p, "--min-coverage", default=0.8, metavar="F",
                help="share of the selected joints that must find a counterpart in the reference")
    _add_choice(p, "--feet", default="root",
                   help="where the input plants a foot, the styled foot stays planted: root moves the root "
                   "under the styled legs (the style's stride and speed; the path's direction and heading stay "
                   "the input's; a clip that stays in place, a wave, keeps its footprints by IK); ik bends the "
                   "legs onto the input's path (to hit marks); off: the mapped rotations as they are (default: root)")
    p.add_argument("--strength", default="1", type=_strength, metavar="S",
                   help=f"how far the joints go from the input (0) to the full transfer (1), blended on the "
                   f"rotation: {STRENGTH.describe()}, e.g. upper-body=1,lower-body=0.4 (default: 1)")
    _add_choice(p, "--root",
                   help="root rotation: keep it, transfer only the pelvis tilt (a hunch, a lean back; keeps the "
                   "heading and the path's direction), or transfer it in full (default: tilt when the selected "
                   "joints include the legs, else keep)")
    p.add_argument("--include-root", dest="root", action="store_const", const="full",
                   help="same as --root full: also restyle the root's rotation (this moves the heading too)")
    _add_timing_options(p)


def _add_timing_options(p: argparse.ArgumentParser) -> None:
    _add_choice(p, "--timing",
                   help="the style's tempo: cadence resamples the styled clip in time to the reference's cycle "
                   "frequency (strides from the feet's contacts, or a gesture's period), phase also gives each "
                   "stride the reference's stance and swing proportions, keep keeps the input's timing; the frame "
                   f"time stays the input's, the frame count changes (default: {DEFAULT_TIMING} when the selected "
                   "joints include the legs, else keep; stream: keep)")
    p.add_argument("--timing-from", metavar="PART",
                   help="with several --style PART=REF: the part whose reference sets the tempo of the whole body "
                   "(default: the part with the legs)")


def _add_positions_option(p: argparse.ArgumentParser) -> None:
    _add_choice(p, "--positions", default="all",
                   help="all: every joint's position channels as read; root: the root's only, for three.js, "
                   "fairmotion, PyMO and pybvh, which misread or refuse them on other joints (a root's only child, "
                   "such as Bandai-Namco's Hips, passes its movement to the root; other joints' positions must be "
                   "constant and become their OFFSETs) (default: all)")


def _add_precision_option(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--precision", default=default, type=_precision, metavar="N|input|shortest",
                   help=f"the decimals of the values written: a number from 0 to {MAX_DECIMALS}; input: as many as "
                   "the value's channel has in the input file (values the transfer leaves keep their text either "
                   "way; a channel of whole numbers only, or of more than 17 decimals, as shortest); shortest: the "
                   f"shortest decimal that reads back to the same 64-bit float (default: {default})")


def _precision(text: str) -> int | str:
    """argparse type of ``--precision``: a number of decimals, or one of PRECISIONS."""
    if text in PRECISIONS:
        return text
    if text.isdecimal() and int(text) <= MAX_DECIMALS:
        return int(text)
    raise argparse.ArgumentTypeError(f"needs a number of decimals from 0 to {MAX_DECIMALS}, "
                                     f"{' or '.join(PRECISIONS)}, got {text!r}")


class _Inputs:
    """argparse type of the files a command reads: ``-`` is standard input, once per command line."""

    def __init__(self) -> None:
        self.stdin = False

    def __call__(self, text: str) -> Path | os.PathLike[str]:
        if text != "-":
            return Path(text)
        if self.stdin:
            raise argparse.ArgumentTypeError("only one input can be '-' (standard input)")
        self.stdin = True
        from .io.files import STDIN

        return STDIN


def _bvh_output(text: str) -> Path | os.PathLike[str]:
    """argparse type of a BVH output (``transfer`` also writes glTF): ``-`` is standard output."""
    if text != "-":
        _not_a_folder(text)
        suffix = Path(text).suffix.lower()
        if suffix not in (".bvh", ".glb", ".gltf"):
            raise argparse.ArgumentTypeError(f"{text}: the output is a .bvh file (transfer also writes .glb or "
                                             f".gltf; motionstyle export writes .npz), not "
                                             f"{suffix or 'a name without a suffix'!r}")
        return Path(text)
    from .io.files import STDOUT

    return STDOUT


def _strength(text: str) -> str:
    """argparse type of ``--strength``: as :data:`PARAMETERS` says, and a group or joint named
    twice is refused (which would win?)."""
    parsed = _setting_type("strength")(text)
    parts = [spec for spec, _ in parsed] if isinstance(parsed, list) else []
    twice = next((part for k, part in enumerate(parts) if part in parts[:k]), None)
    if twice is not None:
        raise argparse.ArgumentTypeError(f"{_shown(twice)!r} is given twice in {_shown(text)!r}")
    return text


def _file_output(text: str) -> Path:
    """argparse type of an output that is not BVH text: a file (``-`` is refused)."""
    if text == "-":
        raise argparse.ArgumentTypeError("only BVH output (transfer, convert) can go to standard output ('-'); "
                                         "give a file name")
    _not_a_folder(text)
    return Path(text)


def _not_a_folder(text: str) -> None:
    """Refuse an output file named by an existing folder, saying so (its suffix is not the point)."""
    try:
        folder = Path(text).is_dir()
    except OSError:  # a name too long to look up: the writer says so
        folder = False
    if folder:
        raise argparse.ArgumentTypeError(f"{text}: is a folder; give the output file's name (only batch "
                                         "writes into a folder)")


def _output_as(*suffixes: str) -> Callable[[str], Path]:
    """argparse type of a file output that must have one of ``suffixes`` (a model written as
    ``.bvh`` would then be read back as a model by every command that takes a clip)."""
    def output(text: str) -> Path:
        path = _file_output(text)
        if path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text}: writes {' or '.join(suffixes)}, not "
                                             f"{path.suffix or 'a name without a suffix'!r}")
        return path
    return output


_PREVIEW_PACKAGES = {"PIL": "Pillow", "imageio_ffmpeg": "imageio-ffmpeg", "matplotlib": "matplotlib"}


def _need_previews(what: str, modules: tuple[str, ...], hint: str = "") -> None:
    """Refuse, before any work, pictures whose ``modules`` (of the ``preview`` extra) are not installed."""
    missing = _missing_previews(modules)
    if missing:
        raise InputError(f"cannot {what} without {missing} (not installed): pip install 'motionstyle[preview]'{hint}")


def _missing_previews(modules: tuple[str, ...]) -> str:
    """The packages of ``modules`` not installed, by name (``"Pillow and matplotlib"``); empty if none."""
    from importlib.util import find_spec

    missing = [_PREVIEW_PACKAGES[m] for m in modules if find_spec(m) is None]
    return " and ".join([", ".join(missing[:-1]), missing[-1]] if len(missing) > 1 else missing)


_DEMO_PREVIEW = {"mp4": ("PIL", "matplotlib", "imageio_ffmpeg"), "gif": ("PIL", "matplotlib")}


def _demo_preview(choice: str | None) -> str | None:
    """The demo's preview: the one chosen (its packages checked first), else mp4 if the preview
    extra is installed, else none, saying on stderr how to get the pictures."""
    if choice is None:
        missing = _missing_previews(_DEMO_PREVIEW["mp4"])
        if missing:
            print(f"motionstyle: note: no preview.mp4 and stats.png, which need {missing} (not installed): "
                  "pip install 'motionstyle[preview]'", file=sys.stderr)
            return None
        return "mp4"
    if choice != "none":
        _need_previews(f"write the demo's preview.{choice} and stats.png", _DEMO_PREVIEW[choice],
                       " (or run the demo with --preview none)")
    return None if choice == "none" else choice


def _compile_notice() -> None:
    """On a terminal, as progress is (pipes and logs stay clean): why the first run waits."""
    if sys.stderr.isatty():
        print("motionstyle: compiling kernels for this install (each once: up to half a minute on the first "
              "command, cached afterwards)", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status.

    Examples
    --------
    ``--version`` prints to stdout; a user error is one line on stderr and status 2:

    >>> main(["--version"])  # doctest: +ELLIPSIS
    motionstyle ...
    0
    >>> import contextlib, io
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     status = main(["info", "no-such-file.bvh"])
    >>> status
    2
    >>> print(err.getvalue(), end="")
    motionstyle: error: no-such-file.bvh: cannot read: No such file or directory
    """
    from .stdio import guarded_stdio

    with guarded_stdio():  # a failing or closed stdout is a user error; a failing stderr is not heard
        try:
            return _main(argv)
        except MotionStyleError as exc:  # --help or --version to a standard output that fails
            print(f"motionstyle: error: {exc}", file=sys.stderr)
            return EXIT_USER


def _main(argv: list[str] | None) -> int:
    """:func:`main` once the standard streams are guarded."""
    from .progress import on_first_compile

    on_first_compile(_compile_notice)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version exit 0, bad arguments exit 2
        return int(exc.code or 0)
    with warnings.catch_warnings(), terminating():
        warnings.simplefilter("always")
        warnings.showwarning = _show_warning
        try:
            status = args.func(args)
            sys.stdout.flush()  # here, to hear of a full disk or a file-size limit behind it
            return status
        except MotionStyleError as exc:
            if args.traceback:  # the full story first; the status stays a user error's
                import traceback

                traceback.print_exc()
            print(f"motionstyle: error: {exc}", file=sys.stderr)
            return EXIT_USER
        except KeyboardInterrupt:
            print("motionstyle: interrupted", file=sys.stderr)
            return EXIT_INTERRUPT
        except Terminated:
            print("motionstyle: terminated", file=sys.stderr)
            return EXIT_TERMINATED
        except BrokenPipeError:  # `motionstyle info clip.bvh | head`: the reader left; quietly done
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return EXIT_OK
        except ImportError as exc:  # Ctrl-C inside a compiled module's import surfaces as its failure
            if not isinstance(exc.__context__, KeyboardInterrupt):
                raise
            print("motionstyle: interrupted", file=sys.stderr)
            return EXIT_INTERRUPT


def run() -> NoReturn:
    """The ``motionstyle`` command: :func:`main`'s status as the process's. After a stop by a
    signal the interpreter's teardown is skipped (the outputs are already cleaned up): a kernel
    compile the signal cut short can leave LLVM's state to crash in its destructors at exit
    (``free(): double free``), turning a clean 143 into an abort."""
    status = main()
    if status in (EXIT_INTERRUPT, EXIT_TERMINATED):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a reader gone, a stream closed: nothing more to say
                pass
        os._exit(status)
    sys.exit(status)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"motionstyle: warning: {_shown(message)}", file=sys.stderr)


def _cmd_demo(args: argparse.Namespace) -> int:
    preview = _demo_preview(args.preview)
    from .demo import run_demo
    from .progress import progress_bar

    label = "styling the demo walk" + (", then its preview" if preview is not None else "")
    with progress_bar(label) as progress:
        report = run_demo(args.output, overwrite=args.force, joints=args.joints,
                          preview=preview, progress=progress, precision=args.precision)
    print("Distance of each joint's distribution to the reference's (2-Wasserstein, degrees):")
    print(f"  {'joint':<14} {'before':>8} {'after':>8}")
    for name, before, after in zip(report.joints, report.before, report.after):
        print(f"  {_shown(name):<14} {before:8.2f} {after:8.2f}")
    print(f"  {'mean':<14} {report.before.mean():8.2f} {report.after.mean():8.2f}")
    for path in report.files:
        print(f"wrote {_shown(path)}")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    from .model import StyleModel, load_reference

    clip = load_reference(args.input)  # a BVH clip or a style model, told apart by content
    info = _model_info(clip) if isinstance(clip, StyleModel) else _clip_info(clip)
    if args.json:
        print(json.dumps({"file": str(args.input), **info}, indent=2))
    elif isinstance(clip, StyleModel):
        print(f"{_shown(args.input)}: style model, {len(info['clips'])} clip(s), {info['frames']} frames")
        print("  clips: " + (", ".join(map(_shown, info["clips"])) or "-"))
        pelvis = f" (pelvis tilt: {info['pelvis']})" if info["pelvis"] else ""
        print(f"  spaces: {', '.join(info['spaces'])}{pelvis}")
        print("  rig: " + ("kept, with its rest (aligns onto other rigs)" if info["aligns"] else
                           "kept, without its rest (inputs of this rig only; fit it again)" if info["rig"] else
                           "not kept (saved by an earlier version)"))
        tempo = info["cycles"]
        print(f"  tempo: {tempo['frequency']:.2f} Hz {'strides' if tempo['kind'] == 'steps' else 'period'}"
              if tempo["kind"] else f"  tempo: none ({tempo['reason']})")
        print(f"{len(info['joints'])} joints:")
        for joint in info["joints"]:
            print(f"  {_shown(joint['name'])}  order {joint['rotation_order']}")
    else:
        print(f"{_shown(args.input)}")
        print(f"  {info['frames']} frames, frame time {info['frame_time_text']} s ({info['fps']:.2f} fps), "
              f"{info['duration']:.2f} s, {len(info['joints'])} joints, {info['channels']} channels")
        print("hierarchy:")
        depth: dict[str | None, int] = {None: -1}
        for joint in info["joints"]:
            depth[joint["name"]] = depth[joint["parent"]] + 1
            order = f"  order {joint['rotation_order']}" if joint["rotation_order"] else ""
            role = f"  ({joint['role']})" if joint["role"] else ""
            channels = " ".join(joint["channels"])
            print(f"  {'  ' * depth[joint['name']]}{_shown(joint['name'])}{role}  [{channels}]{order}")
        print("groups:")
        for group, names in info["groups"].items():
            print(f"  {group:<11} " + (", ".join(map(_shown, names)) or "-"))
    return EXIT_OK


def _clip_info(motion: Motion) -> dict:
    """What `info` tells about a clip: timing, every joint (role, parent, channels, rotation
    order, offset, End Site) and the body groups found."""
    from .groups import BodyGroups
    from .roles import JointRoles

    skel = motion.skeleton
    roles = JointRoles.from_skeleton(skel).role_of
    joints = [{"name": name, "role": roles.get(name),
               "parent": skel.names[skel.parents[j]] if skel.parents[j] >= 0 else None,
               "channels": list(skel.channels[j]), "rotation_order": skel.rotation_order(j) or None,
               "offset": skel.offsets[j].tolist(), "end_site": None if end is None else [float(v) for v in end]}
              for j, (name, end) in enumerate(zip(skel.names, skel.end_sites))]
    groups = {group: [skel.names[j] for j in members]
              for group, members in BodyGroups.from_skeleton(skel).groups.items() if group != "all"}
    return {"format": "bvh", "frames": motion.n_frames, "frame_time": motion.frame_time,
            "frame_time_text": motion.frame_time_text, "fps": motion.fps,
            "duration": motion.n_frames * motion.frame_time, "channels": skel.n_channels, "joints": joints,
            "groups": groups}


def _model_info(model: StyleModel) -> dict:
    """What `info` tells about a style model: its clips, frames, sample spaces, rig and joints."""
    from .model import PARENTED

    cycles = model.cycles
    return {"format": "style model", "clips": list(model.sources), "frames": model.n_frames,
            "spaces": [name for name in model.spaces if name != PARENTED], "pelvis": model.pelvis,
            "rig": model.skeleton is not None, "aligns": model.skeleton is not None and model.rest is not None,
            "cycles": {"kind": None if cycles is None else cycles.kind,
                       "frequency": None if cycles is None else cycles.frequency,
                       "reason": model.cycles_reason if cycles is None else ""},
            "joints": [{"name": name, "rotation_order": order} for name, order in zip(model.joints, model.orders)]}


def _cmd_convert(args: argparse.Namespace) -> int:
    from .io import check_output_path, write_bvh
    from .io.asf import read_asf_amc
    from .motion import MAX_FRAME_TIME, MIN_FRAME_TIME, frame_time_problem

    if not args.fps > 0 or frame_time_problem(1.0 / args.fps) is not None:
        raise SettingsError(f"--fps must be a frame rate from {1 / MAX_FRAME_TIME:g} to {round(1 / MIN_FRAME_TIME):g} "
                            f"frames per second, got {args.fps}")
    if args.output is not None and Path(str(args.output)).suffix.lower() in (".glb", ".gltf"):
        raise SettingsError(f"{_shown(args.output)}: convert writes BVH; export it to glTF afterwards")
    check_output_path(args.output, [args.input, args.asf], overwrite=args.force)
    motion = read_asf_amc(args.input, args.asf, frame_time=1.0 / args.fps)
    write_bvh(motion, args.output, overwrite=args.force, positions=args.positions, precision=args.precision)
    print(f"wrote {_shown(args.output)}: {motion.n_frames} frames, {motion.skeleton.n_joints} joints", file=sys.stderr)
    return EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    from .io import check_output_path, read_bvh

    writer = _export_writer(args.output)
    _check_output_options(args, args.output.suffix.lower() in (".glb", ".gltf"), shared_up=False)
    check_output_path(args.output, [args.input], overwrite=args.force)
    motion = read_bvh(args.input)
    note = writer(motion, args)
    print(f"wrote {_shown(args.output)}: {motion.n_frames} frames, {motion.skeleton.n_joints} joints, "
          f"{motion.skeleton.n_channels} channels{note}", file=sys.stderr)
    return EXIT_OK


def _export_writer(path: Path) -> Callable[[Motion, argparse.Namespace], str]:
    """The writer for ``path``'s suffix (checked before any file is read); it returns a note."""
    suffix = path.suffix.lower()
    if suffix == ".npz":
        def npz(motion: Motion, args: argparse.Namespace) -> str:
            from .io.npz import write_npz

            write_npz(motion, args.output, overwrite=args.force)
            return ""
        return npz
    if suffix in (".glb", ".gltf"):
        def gltf(motion: Motion, args: argparse.Namespace) -> str:
            from .io.gltf import write_gltf

            written = write_gltf(motion, args.output, **_gltf_keywords(args), overwrite=args.force)
            return f"; {written.note}"
        return gltf
    raise SettingsError(f"{path}: cannot export to {suffix or 'a name without a suffix'!r}; use .glb, .gltf or .npz")


def _gltf_keywords(args: argparse.Namespace) -> dict:
    """The options of :func:`_add_gltf_options` as :func:`~motionstyle.io.gltf.write_gltf`'s keywords."""
    return {"unit": args.unit, "up": args.up, "mesh": not args.no_mesh}


def _check_output_options(args: argparse.Namespace, gltf: bool, shared_up: bool, where: str = ".glb/.gltf output",
                          ) -> None:
    """``--positions`` and ``--precision`` for BVH output only; the glTF options for glTF output only (``--up``
    too unless ``shared_up``: it is the transfer's as well)."""
    if gltf:
        if getattr(args, "positions", "all") != "all":
            raise SettingsError(f"--positions {args.positions} is for BVH output; glTF places every joint as BVH does")
        if getattr(args, "precision", "input") != "input":
            raise SettingsError(f"--precision {args.precision} is for BVH output; glTF stores 32-bit floats")
        return
    options = ("unit", "no_mesh") if shared_up else ("unit", "up", "no_mesh")
    given = [f"--{option.replace('_', '-')}" for option in options if getattr(args, option) not in (None, False)]
    if given:
        raise SettingsError(f"{_shown(args.output)}: {' and '.join(given)} {'is' if len(given) == 1 else 'are'} "
                            f"for {where}")


def _cmd_transfer(args: argparse.Namespace) -> int:
    from .io import check_output_path
    from .pipeline import transfer_file, transfer_to_gltf
    from .progress import progress_bar

    styles = [Path(spec.partition("=")[2] if _is_part(spec) else spec) for spec in args.style]
    gltf = args.output.suffix.lower() in (".glb", ".gltf")
    _check_output_options(args, gltf, shared_up=True)
    check_output_path(args.output, [args.input, *styles], overwrite=args.force)
    parts = _transfer_parts(args)
    note = ""
    with progress_bar(f"restyling {args.input.name}") as progress:
        if gltf:
            fitted, written = transfer_to_gltf(args.input, parts, args.output, **_gltf_keywords(args),
                                               overwrite=args.force, progress=progress, timing_from=args.timing_part)
            note = f"; {written.note}"
        else:
            fitted = transfer_file(args.input, parts, args.output, overwrite=args.force, positions=args.positions,
                                   precision=args.precision, progress=progress, timing_from=args.timing_part)
    print(f"wrote {_shown(args.output)}: {sum(len(t.joints_) for t in fitted.parts_)} joints restyled, "
          f"{_frames_note(fitted)}{note}", file=sys.stderr)
    return EXIT_OK


def _frames_note(fitted: PartsTransfer) -> str:
    """``"195 frames"``, or the change a retiming made: ``"195 -> 301 frames (+106; timing: ...)"``."""
    n_frames = fitted.parts_[0].source_stats_.n_frames
    timing = fitted.retiming()
    plan = None if timing is None else timing[1]
    if plan is None:
        return f"{n_frames} frames"
    change = plan.n_out - n_frames
    return f"{n_frames} -> {plan.n_out} frames ({change:+d}; timing: {plan.note})"


def _shown(path: object, limit: int | None = None) -> str:
    """A path as it is safe to print: control characters in a file name written as escapes."""
    from .errors import printable

    return printable(str(path), limit)


def _is_part(spec: str) -> bool:
    """``PART=FILE`` unless the whole argument names an existing file."""
    return "=" in spec and not Path(spec).exists()


def _transfer_parts(args: argparse.Namespace) -> list[tuple[StyleTransfer, Reference]]:
    """(settings, loaded reference) per --style argument; every setting is checked before
    any reference is read."""
    from .model import load_reference
    from .transfer import PartsTransfer

    specs = [spec.partition("=")[::2] if _is_part(spec) else (args.joints, spec) for spec in args.style]
    empty = next((spec for spec, (part, path) in zip(args.style, specs) if not part.strip() or not path), None)
    if empty is not None:
        raise SettingsError(f"--style {_shown(empty)!r}: PART=REF needs a body part and a reference on either "
                            "side of '=' (no such file either)")
    if any(path == "-" for _, path in specs):
        raise SettingsError("--style cannot read standard input ('-'): a style is read more than once; give a file")
    if len(specs) > 1 and args.joints != "all":
        raise SettingsError("with several --style PART=REF, the parts select the joints, not --joints")
    # the root mode belongs to the first style; later parts never touch the root
    transfers = [_transfer_from(args, joints, root=args.root if k == 0 or args.root in (None, "tilt") else "keep")
                 for k, (joints, _) in enumerate(specs)]
    args.timing_part = _timing_part(args, specs)  # for the command's PartsTransfer
    PartsTransfer(transfers, timing_from=args.timing_part).check_params()
    return [(transfer, load_reference(path)) for transfer, (_, path) in zip(transfers, specs)]


def _timing_part(args: argparse.Namespace, specs: list[tuple[str, str]]) -> int | None:
    """The index of the --style part named by --timing-from (None: the part with the legs)."""
    wanted = getattr(args, "timing_from", None)
    if wanted is None:
        return None
    names = [joints for joints, _ in specs]
    if len(specs) < 2 or wanted not in names:
        raise SettingsError(f"--timing-from {wanted!r} names no --style PART=REF part"
                            + (f"; the parts are {', '.join(names)}" if len(specs) > 1 else ""))
    return names.index(wanted)


def _cmd_fit(args: argparse.Namespace) -> int:
    from .io import check_output_path, read_bvh
    from .model import DisagreementError, fit_style_model, save_style_model

    check_output_path(args.output, args.clips, overwrite=args.force)
    try:
        model = fit_style_model([read_bvh(p) for p in args.clips], [str(p) for p in args.clips],
                                disagreeing="warn" if args.pool_anyway else "refuse")
    except DisagreementError as exc:
        raise DisagreementError(exc.found, "--pool-anyway") from None
    save_style_model(model, args.output, overwrite=args.force)
    print(f"wrote {_shown(args.output)}: {len(model.joints)} joints, {model.n_frames} frames from "
          f"{len(args.clips)} clip(s)", file=sys.stderr)
    return EXIT_OK


def _reference_clip(path: Path | os.PathLike[str], command: str, why: str) -> Motion:
    """The reference clip a command measures, read from ``path``; a style model (which keeps no
    frames) is refused saying ``why`` the command needs them."""
    from .model import StyleModel, load_reference

    reference = load_reference(path)
    if isinstance(reference, StyleModel):
        raise InputError(f"{_shown(path)}: {command} needs the reference clip (a BVH file), not a style model: "
                         f"{why}, which a model does not keep; give one of the clips it was fitted on")
    return reference


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from .evaluate import evaluate
    from .io import read_bvh

    source = read_bvh(args.input)
    reference = _reference_clip(args.reference, "evaluate", "its jitter and mean rotations come from the clip's frames")
    outputs = [read_bvh(path) for path in args.output]
    results = []
    for path, output in zip(args.output, outputs):
        try:
            results.append(evaluate(source, reference, output))
        except SkeletonError as exc:  # the library's message does not know the files
            raise SkeletonError(f"{_shown(path)}: {exc} (input: {_shown(args.input)})") from None
    if args.json:
        dicts = [r.to_dict() | {"output": str(path)} for r, path in zip(results, args.output)]
        print(json.dumps(dicts[0] if len(dicts) == 1 else dicts, indent=2))
        return EXIT_OK
    print(f"{_shown(args.output[0])}:")
    print(f"  {'joint':<16} {'style dist':>10} {'before':>8} {'content':>8} {'jitter':>7} {'vs sources':>10}")
    for row in results[0].to_dict()["joints"]:
        print(f"  {_shown(row['joint']):<16} {row['style_distance']:10.2f} {row['style_distance_before']:8.2f} "
              f"{row['content_change']:8.2f} {row['jitter_ratio']:7.2f} {row['jitter_vs_sources']:10.2f}")
    print(f"\n  {'output':<24} {'style dist':>10} {'content':>8} {'jitter':>7} {'worst joint jitter':>26} "
          f"{'path':>8} {'end':>6} {'sliding':>8} {'floor':>6}")
    first = results[0].summary()
    print(f"  {'(input)':<24} {first['style_distance_before']:10.2f} {0:8.2f} {1:7.2f} {'':>26} "
          f"{_measured(first['path_length_before'], 8)} "
          f"{_measured(0.0 if first['end_shift'] is not None else None, 6)} "
          f"{_measured(first['foot_sliding_before'], 8)} {_measured(first['floor_penetration_before'], 6)}")
    for result, path in zip(results, args.output):
        s = result.summary()
        worst = ("-" if s["worst_jitter_joint"] is None
                 else f"{s['worst_jitter_vs_sources']:.2f} ({_shown(s['worst_jitter_joint'])})")
        print(f"  {_shown(path.name, 24):<24} {s['style_distance']:10.2f} {s['content_change']:8.2f} "
              f"{s['jitter_ratio']:7.2f} {worst:>26} {_measured(s['path_length'], 8)} {_measured(s['end_shift'], 6)} "
              f"{_measured(s['foot_sliding'], 8)} {_measured(s['floor_penetration'], 6)}")
    print(f"\n  {'posture':<24} {'shoulders':>10} {'lean':>8} {'knees back':>10} {'legs crossed':>12}")
    for label, figures in (("(input)", first["posture_before"]), ("(reference)", first["posture_reference"]),
                           *((_shown(path.name, 24), r.summary()["posture"]) for r, path in zip(results, args.output))):
        print(f"  {label:<24} {_measured(figures['shoulder_twist'], 10)} {_measured(figures['trunk_lean'], 8)} "
              f"{_share(figures['knees_backwards'], 10)} {_share(figures['crossed_legs'], 12)}")
    print("style dist: 2-Wasserstein to the reference (deg; the root's heading left out; before: the input's, "
          "how far the style had to go); content: mean angle to "
          "the input (deg); jitter: angular acceleration / input's (vs sources: / the jerkier of input and "
          "reference); path: the root's horizontal path (units); end: how far from the input's end it ends "
          "(units); sliding: foot "
          "speed in the input's contacts (units/s); floor: deepest foot point below the ground (units); n/a: "
          "no legs found (or, for sliding, no foot contact in the input); posture, by forward kinematics: shoulders "
          "turned against the hips and trunk lean forwards (deg), share of knees bent backwards and of frames with "
          "the feet crossed")
    _print_tempo([source, reference, *outputs], results, args.output)
    return EXIT_OK


def _print_tempo(clips: list[Motion], results: list, paths: list) -> None:
    """The tempo table of `evaluate`: frames, cadence, root speed and stance ratio of input,
    reference and every output."""
    print(f"\n  {'tempo':<24} {'frames':>7} {'cadence':>8} {'speed':>8} {'stance':>7}")
    names = ["(input)", "(reference)"] + [_shown(path.name, 24) for path in paths]
    tempos = [results[0].tempo["input"], results[0].tempo["reference"]] + [r.tempo["output"] for r in results]
    for name, clip, tempo in zip(names, clips, tempos):
        print(f"  {name:<24} {clip.n_frames:>7} {_measured(tempo['cadence'], 8)} "
              f"{_measured(tempo['root_speed'], 8)} {_measured(tempo['stance'], 7)}")
    print("cadence: cycles per second (strides from the feet's contacts, or the dominant period; Hz); speed: the "
          "root's horizontal speed (units/s); stance: share of a stride a foot is planted; outputs of another "
          "length than the input are compared time-normalised")


def _measured(value: float | None, width: int) -> str:
    return f"{'n/a':>{width}}" if value is None else f"{value:{width}.2f}"


def _share(value: float | None, width: int) -> str:
    return f"{'n/a':>{width}}" if value is None else f"{value:{width}.0%}"


def _transfer_from(args: argparse.Namespace, joints: str | None = None, root: str | None = None) -> StyleTransfer:
    from .transfer import StyleTransfer

    if args.map is not None and not hasattr(args, "joint_map"):
        from .roles import read_joint_map

        args.joint_map = read_joint_map(args.map)  # read once, before any clip; names checked in fit
    return StyleTransfer(joints=joints or args.joints, method=args.method, space=args.space,
                         strength=args.strength, root=root or args.root, up=list(AXES[args.up]) if args.up else None,
                         jitter=args.jitter, feet=args.feet, joint_map=getattr(args, "joint_map", None),
                         min_coverage=args.min_coverage, timing=args.timing)


def _cmd_batch(args: argparse.Namespace) -> int:
    from .batch import run_batch
    from .progress import progress_bar

    suffix = f".{args.format}"
    _check_output_options(args, suffix != ".bvh", shared_up=True, where="--format glb or gltf")
    parts = _transfer_parts(args)
    finished = [0]

    def count(done: int, total: int) -> None:
        finished[0] = done
        progress(done, total)

    try:
        with progress_bar(f"restyling {args.input_dir}") as progress:
            report = run_batch(args.input_dir, parts, args.output, workers=args.workers,
                               dask_address=args.dask, progress=count, overwrite=args.force,
                               positions=args.positions, precision=args.precision, suffix=suffix,
                               timing_from=args.timing_part,
                               **(_gltf_keywords(args) if suffix != ".bvh" else {}))
    except (KeyboardInterrupt, Terminated):  # the files not begun were cancelled, the running ones stopped
        rerun = "run the same command without --force" if args.force else "run the same command again"
        print(f"motionstyle: stopped after {finished[0]} file(s); {rerun} to finish the batch "
              "(finished outputs are skipped)", file=sys.stderr)
        raise
    for result in report.done:
        for message in result.warnings:
            print(f"motionstyle: warning: {_shown(result.source)}: {_shown(message)}", file=sys.stderr)
    for result in report.failed:
        error = _shown((result.error or "").rstrip())
        named = error if str(result.source) in error else f"{_shown(result.source)}: {error}"
        print(f"motionstyle: failed: {named}" if result.user_error
              else f"motionstyle: crashed on {_shown(result.source)}:\n{result.error}", file=sys.stderr)
    replaced = f" ({len(report.replaced)} replaced)" if report.replaced else ""
    print(f"{len(report.done)} restyled{replaced}, {len(report.skipped)} skipped (output exists), "
          f"{len(report.failed)} failed", file=sys.stderr)
    return report.return_code


def _cmd_stream(args: argparse.Namespace) -> int:
    from .io import read_bvh
    from .stream import LineServer, OnlineStyleStream, StyleStream, run_line_stream
    from .transfer import PartsTransfer

    changed = [f"--{name.replace('_', '-')}" for name, value in ONLINE_DEFAULTS.items() if getattr(args, name) != value]
    if changed and not args.online:
        raise SettingsError(f"stream: {', '.join(changed)} only with --online (without it the map is fitted once, "
                            "offline, on the --skeleton clip)")
    if args.timing not in (None, "keep"):
        raise SettingsError(f"stream: --timing {args.timing} changes the number of frames, and a live stream "
                            "writes one styled frame per frame received; the stream keeps the input's timing "
                            "(--timing keep). Restyle a recorded clip with `transfer` for the style's tempo")
    args.timing = "keep"

    lock = threading.Lock()

    def log(message: str) -> None:  # from the client threads too: one whole line at a time
        with lock:
            sys.stderr.write(f"motionstyle: {message}\n")
            sys.stderr.flush()

    server = None
    if args.listen:  # bound first: a busy port or unknown host fails before any fitting
        server = LineServer(*_listen_address(args.listen), max_clients=args.max_clients,
                            idle_timeout=args.idle_timeout, line_timeout=args.line_timeout,
                            on_error=args.on_error, log=log)
    with server or contextlib.nullcontext():
        parts = _transfer_parts(args)
        skeleton_clip = read_bvh(args.skeleton)
        skeleton = skeleton_clip.skeleton
        if args.online:
            if len(parts) != 1:
                raise SettingsError("--online takes one --style")
            settings, reference = parts[0]

            def make_stream():
                return OnlineStyleStream(reference, skeleton, settings, warmup=args.warmup,
                                         forgetting=args.forgetting, refit_every=args.refit_every,
                                         frame_time=skeleton_clip.frame_time)
        else:
            fitted = PartsTransfer([t for t, _ in parts]).fit(skeleton_clip, [r for _, r in parts])

            def make_stream():
                return StyleStream(fitted, skeleton)

        if server is not None:
            host, port = server.address
            with lock:
                print(f"listening on {f'[{host}]' if ':' in host else host}:{port}", file=sys.stderr, flush=True)
            server.serve(make_stream)  # until Ctrl-C or SIGTERM
            return EXIT_OK
    skipped = 0

    def report(exc: MotionStyleError) -> None:
        nonlocal skipped
        skipped += 1
        log(f"skipped: {exc}")

    try:
        frames = run_line_stream(make_stream(), sys.stdin.buffer, sys.stdout.buffer, on_error=args.on_error,
                                 report=report)
    except BrokenPipeError:  # the reader went away: not an error; nothing more can reach it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    if skipped:
        log(f"error: {skipped} bad line{'s' if skipped > 1 else ''} skipped, {frames} frames written")
        return EXIT_USER
    return EXIT_OK


def _listen_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for an IPv6 address) as (host, port)."""
    host, _, port = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not host or not (port.isascii() and port.isdigit()) or PARAMETERS["port"].problem(int(port)):
        raise SettingsError(f"--listen needs HOST:PORT, got {text!r}")
    return host, int(port)


def _labels(args: argparse.Namespace) -> list[str]:
    labels = args.labels.split(",") if args.labels else [p.stem for p in args.clips]
    if len(labels) != len(args.clips):
        raise SettingsError(f"--labels has {len(labels)} names for {len(args.clips)} clips")
    return labels


def _cmd_render(args: argparse.Namespace) -> int:
    _need_previews(f"write {args.output.name}",
                   ("PIL", "imageio_ffmpeg") if args.output.suffix.lower() == ".mp4" else ("PIL",))
    from .io import check_output_path, read_bvh
    from .progress import progress_bar
    from .render.preview import check_preview, render_preview

    settings = dict(size=args.size, highlight=args.highlight, start=args.start, end=args.end, trail=args.trail,
                    camera=args.camera)
    check_preview(args.output, len(args.clips), **settings)
    if args.fps is not None and not 1.0 <= args.fps <= 1000.0:  # (NaN too) before any clip is read
        raise SettingsError(f"--fps {args.fps:g}: a preview plays at 1 to 1000 frames/s")
    labels = _labels(args)
    check_output_path(args.output, args.clips, overwrite=args.force)
    motions = [read_bvh(p) for p in args.clips]
    with progress_bar(f"rendering {args.output.name}") as progress:
        frames = render_preview(motions, args.output, labels=labels, fps=args.fps, up=args.up, overwrite=args.force,
                                progress=progress, same_scale=args.same_scale, **settings)
    print(f"wrote {_shown(args.output)}: {frames} frame{'s' if frames != 1 else ''}, "
          f"{args.size * len(motions)}x{args.size}", file=sys.stderr)
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    _need_previews(f"write {args.png_path.name}", ("matplotlib",))
    from .io import check_output_path, read_bvh
    from .render.plot import plot_joint_stats

    check_output_path(args.png_path, [args.input, args.reference, args.output], overwrite=args.force)
    reference = _reference_clip(args.reference, "plot", "the plot shows the clip's frames")
    plot_joint_stats(read_bvh(args.input), reference, read_bvh(args.output), args.joint,
                     args.png_path, space=args.space, overwrite=args.force)
    print(f"wrote {_shown(args.png_path)}", file=sys.stderr)
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from .io import check_output_path, read_bvh
    from .render.highlight import check_highlight
    from .render.viewer import write_viewer

    if args.highlight is not None:
        check_highlight(args.highlight, len(args.clips))
    labels = _labels(args)
    check_output_path(args.output, args.clips, overwrite=args.force)
    write_viewer([read_bvh(p) for p in args.clips], args.output, labels=labels, up=args.up,
                 overwrite=args.force, highlight=args.highlight)
    print(f"wrote {_shown(args.output)}", file=sys.stderr)
    return EXIT_OK
