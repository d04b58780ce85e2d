"""Command-line interface: parse arguments, call one library function, map errors to exit codes.

Exit status: 0 success; 2 a user error (bad file, bad argument, existing output) reported as
one line ``motionstyle: error: ...`` on stderr; 1 a bug (traceback shown); 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from . import __version__
from .errors import MotionStyleError
from .groups import GROUP_NAMES, BodyGroups
from .io import check_output_path, read_bvh
from .pipeline import transfer_file
from .progress import progress_bar
from .transfer import METHODS, StyleTransfer

EXIT_OK, EXIT_BUG, EXIT_USER, EXIT_INTERRUPT = 0, 1, 2, 130

_JOINTS_HELP = (
    "joints to restyle: joint names and/or groups, comma separated "
    f"(groups: {', '.join(GROUP_NAMES)}); default: all"
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="motionstyle",
        description="Transfer the style of one motion-capture clip onto another "
        "(Kilias & Mousas 2017). Start with `motionstyle demo`.",
    )
    parser.add_argument("--version", action="version", version=f"motionstyle {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("demo", help="run the whole pipeline on generated walks (no files needed)",
                       description="Generate a neutral and a proud walk, transfer the proud style onto "
                       "the neutral walk, write the three BVH files and print how close each joint "
                       "got to the reference's distribution.")
    p.add_argument("-o", "--output", default="demo", type=Path, help="output folder (default: demo/)")
    p.add_argument("--joints", default="all", help=_JOINTS_HELP)
    p.add_argument("--force", action="store_true", help="overwrite existing demo files")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("info", help="print a BVH file's skeleton, channels, timing and joint groups",
                       description="Print the skeleton tree with each joint's channels and rotation "
                       "order, the frame count and rate, and the body-part groups found.")
    p.add_argument("input", type=Path, help="BVH file")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("transfer", help="restyle a clip with the style of a reference clip",
                       description="Map each selected joint's Euler-angle distribution in INPUT onto "
                       "the reference's (Kilias & Mousas 2017, Eq. 2). Root position is never changed; "
                       "joints not selected are written exactly as read.",
                       epilog="example: motionstyle transfer walk.bvh --style proud_walk.bvh "
                       "--joints upper-body -o walk_proud.bvh")
    p.add_argument("input", type=Path, help="BVH clip to restyle (the content)")
    p.add_argument("--style", required=True, type=Path, metavar="REF", help="BVH clip with the wanted style")
    p.add_argument("-o", "--output", required=True, type=Path, help="BVH file to write")
    p.add_argument("--joints", default="all", help=_JOINTS_HELP)
    p.add_argument("--include-root", action="store_true",
                   help="also restyle the root's rotation (this moves the heading too)")
    p.add_argument("--method", default="paper", choices=METHODS, help="transfer map (default: paper)")
    p.add_argument("--force", action="store_true", help="overwrite OUTPUT if it exists")
    p.set_defaults(func=_cmd_transfer)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version exit 0, bad arguments exit 2
        return int(exc.code or 0)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _show_warning
        try:
            return args.func(args)
        except MotionStyleError as exc:
            if args.traceback:
                raise
            print(f"motionstyle: error: {exc}", file=sys.stderr)
            return EXIT_USER
        except KeyboardInterrupt:
            print("motionstyle: interrupted", file=sys.stderr)
            return EXIT_INTERRUPT


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"motionstyle: warning: {message}", file=sys.stderr)


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    report = run_demo(args.output, overwrite=args.force, joints=args.joints)
    print("Distance of each joint's distribution to the reference's (2-Wasserstein, degrees):")
    print(f"  {'joint':<14} {'before':>8} {'after':>8}")
    for name, before, after in zip(report.joints, report.before, report.after):
        print(f"  {name:<14} {before:8.2f} {after:8.2f}")
    print(f"  {'mean':<14} {report.before.mean():8.2f} {report.after.mean():8.2f}")
    for path in report.files:
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    motion = read_bvh(args.input)
    skel = motion.skeleton
    print(f"{args.input}")
    print(f"  {motion.n_frames} frames, frame time {motion.frame_time_text} s ({motion.fps:.2f} fps), "
          f"{motion.n_frames * motion.frame_time:.2f} s, {skel.n_joints} joints, {skel.n_channels} channels")
    print("hierarchy:")
    depth = [0] * skel.n_joints
    for j, name in enumerate(skel.names):
        parent = skel.parents[j]
        depth[j] = depth[parent] + 1 if parent >= 0 else 0
        order = skel.rotation_order(j)
        print(f"  {'  ' * depth[j]}{name}  [{' '.join(skel.channels[j])}]" + (f"  order {order}" if order else ""))
    print("groups:")
    for group, joints in BodyGroups.from_skeleton(skel).groups.items():
        if group != "all":
            print(f"  {group:<11} " + (", ".join(skel.names[j] for j in joints) or "-"))
    return EXIT_OK


def _cmd_transfer(args: argparse.Namespace) -> int:
    check_output_path(args.output, [args.input, args.style], overwrite=args.force)
    reference = read_bvh(args.style)
    transfer = StyleTransfer(joints=args.joints, include_root=args.include_root, method=args.method)
    with progress_bar(f"restyling {args.input.name}") as progress:
        transfer_file(args.input, reference, args.output, transfer, overwrite=args.force, progress=progress)
    print(f"wrote {args.output}: {len(transfer.joints_)} joints restyled, "
          f"{transfer.source_stats_.n_frames} frames", file=sys.stderr)
    return EXIT_OK
