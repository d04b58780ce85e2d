"""The examples in the public docstrings run, and every CLI command has help a newcomer can read."""

from __future__ import annotations

import doctest

import pytest

import motionstyle.stream
import motionstyle.transfer
from motionstyle.cli import build_parser


@pytest.mark.parametrize("module", [motionstyle.transfer, motionstyle.stream], ids=lambda m: m.__name__)
def test_docstring_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_every_command_has_a_description_and_every_option_help():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # argparse keeps them here
    assert set(commands) >= {"demo", "info", "transfer", "batch", "stream", "fit", "evaluate", "render", "plot", "view"}
    for name, sub in commands.items():
        assert sub.description, name
        for action in sub._actions:
            if action.dest != "help":
                assert action.help, f"{name} {action.option_strings or action.dest}"
