"""The examples in the public docstrings run, and every CLI command has help a newcomer can read."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import motionstyle
from motionstyle.cli import build_parser

# ``python -m motionstyle`` runs the CLI when imported, so it can hold no doctest (pytest's
# --doctest-modules skips __main__.py as well).
_NO_DOCTEST = {"motionstyle.__main__"}
MODULES = ["motionstyle"] + sorted(
    info.name for info in pkgutil.walk_packages(motionstyle.__path__, "motionstyle.") if info.name not in _NO_DOCTEST
)


def test_the_module_list_covers_the_package():
    assert {"motionstyle.transfer", "motionstyle.io.bvh", "motionstyle.render.viewer"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_every_module_has_docstring_examples_and_they_run(name):
    """Run on the installed package (not the source tree), with warnings as errors."""
    module = importlib.import_module(name)
    examples = sum(len(test.examples) for test in doctest.DocTestFinder().find(module))
    assert examples > 0, f"{name} has no doctest example"
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_every_command_has_a_description_and_every_option_help():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # argparse keeps them here
    assert set(commands) >= {"demo", "info", "transfer", "batch", "stream", "fit", "evaluate", "render", "plot", "view"}
    for name, sub in commands.items():
        assert sub.description, name
        for action in sub._actions:
            if action.dest != "help":
                assert action.help, f"{name} {action.option_strings or action.dest}"


def test_the_bare_cli_loads_no_heavy_library():
    """`motionstyle --help` and `--version` import no NumPy, SciPy, polars, matplotlib, Pillow or rich."""
    import json
    import subprocess
    import sys

    script = ("import sys\nfrom motionstyle.cli import main\n"
              "for argv in (['--help'], ['--version'], ['transfer', '--help']):\n"
              "    assert main(argv) == 0\n"
              "import json\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    loaded = set(json.loads(out.strip().splitlines()[-1]))
    assert not loaded & {"numpy", "scipy", "polars", "matplotlib", "PIL", "rich", "imageio_ffmpeg", "dask", "numba"}


def test_option_names_match_their_registries():
    from motionstyle import options
    from motionstyle.maps import MAPS
    from motionstyle.spaces import SPACES

    assert tuple(MAPS) == options.METHODS and tuple(SPACES) == options.SPACES
    import motionstyle as ms

    assert set(ms.BodyGroups.from_skeleton(ms.demo_walk().skeleton).groups) == set(options.GROUP_NAMES)
    assert sorted(ms.__all__) == sorted(set(ms.__all__)) and all(hasattr(ms, name) for name in ms.__all__)
