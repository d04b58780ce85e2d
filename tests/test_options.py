"""One table of the settings' allowed names (options.PARAMETERS), read by argparse and every check."""

from __future__ import annotations

import inspect

import pytest

import motionstyle as ms
from motionstyle.batch import run_batch
from motionstyle.cli import build_parser
from motionstyle.options import PARAMETERS, check_choices
from motionstyle.stream import LineServer

COMMANDS = build_parser()._subparsers._group_actions[0].choices  # argparse keeps them here
NOT_SETTINGS = {"up", "preview"}  # names of axes (options.AXES) and the demo's preview format


def _options(command: str) -> dict[str, object]:
    """The options of ``command`` that take one of a few names: setting -> the choices argparse holds."""
    return {action.dest: action.choices for action in COMMANDS[command]._actions if action.choices is not None}


def _settings_with_names(cls: type) -> list[str]:
    return [name for name in inspect.signature(cls).parameters if name in PARAMETERS]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_option_with_choices_reads_the_table(command):
    """A hand-written ``choices=`` list fails here, even if its names are the same today."""
    for setting, choices in _options(command).items():
        if setting not in NOT_SETTINGS:
            assert setting in PARAMETERS, f"{command} --{setting}: its names belong in options.PARAMETERS"
            assert choices is PARAMETERS[setting].values, f"{command} --{setting} does not read options.PARAMETERS"


@pytest.mark.parametrize("command", ["transfer", "batch", "stream"])
def test_every_estimator_setting_with_names_has_its_option_reading_the_table(command):
    settings = _settings_with_names(ms.StyleTransfer)
    assert set(settings) == {"method", "space", "root", "jitter", "feet", "timing"}
    options = _options(command)
    for setting in settings:
        assert options.get(setting) is PARAMETERS[setting].values, f"{command} has no --{setting} reading the table"
    if command == "stream":
        assert options["on_error"] is PARAMETERS["on_error"].values


@pytest.mark.parametrize("make, setting", [
    *[(lambda name, value: ms.StyleTransfer(**{name: value}).check_params(), name)
      for name in _settings_with_names(ms.StyleTransfer)],
    *[(lambda name, value: ms.FootCleanup(**{name: value}).check_params(), name)
      for name in _settings_with_names(ms.FootCleanup)],
    (lambda name, value: LineServer(**{name: value}).close(), "on_error"),
    (lambda name, value: run_batch(".", [], ".", **{name: value}), "positions"),
    (lambda name, value: run_batch(".", [], ".", **{name: value}), "suffix"),
])
def test_every_check_reads_the_table(make, setting):
    """A name the table does not list is refused, naming the setting, the value, the names allowed
    and the closest; every name it lists is accepted by the same check."""
    values = PARAMETERS[setting].values
    typo = values[-1].upper()
    with pytest.raises(ms.StreamError if setting == "on_error" else ms.SettingsError) as caught:
        make(setting, typo)
    assert str(caught.value).startswith(f"{setting} must be one of {', '.join(values)}")
    assert f"got {typo!r} (did you mean {values[-1]!r}?)" in str(caught.value)
    for value in values:
        try:
            make(setting, value)
        except ms.MotionStyleError as exc:  # another check may refuse it (run_batch's empty folder), not this one
            assert f"{setting} must be one of" not in str(exc)


def test_none_is_a_choice_only_where_the_default_is_decided_from_the_data():
    check_choices({"root": None, "timing": None, "highlight": None})
    with pytest.raises(ms.SettingsError, match=r"^method must be one of paper, mk, diagonal, got None$"):
        check_choices({"method": None})
    with pytest.raises(ms.SettingsError, match=r"^timing must be one of keep, cadence, phase, got None$"):
        check_choices({"timing": None}, decided=True)
    with pytest.raises(ms.SettingsError, match=r"^jitter must be one of band, bound, off, got \['band'\]$"):
        check_choices({"jitter": ["band"]})
    check_choices({"up": [0, 1, 0], "joints": "all"})  # not named settings: the callers check them
