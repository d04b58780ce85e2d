"""One table of the settings' allowed values (options.PARAMETERS), read by argparse and every check."""

from __future__ import annotations

import argparse
import inspect
import math
import warnings

import pytest

import motionstyle as ms
from motionstyle.batch import run_batch
from motionstyle.cli import build_parser, main
from motionstyle.options import PARAMETERS, Choice, Interval, PerGroup, check_settings
from motionstyle.render.preview import check_preview
from motionstyle.stream import LineServer
from motionstyle.timing import Retimer

COMMANDS = build_parser()._subparsers._group_actions[0].choices  # argparse keeps them here
RANGED = {name for name, entry in PARAMETERS.items() if not isinstance(entry, Choice)}
ESTIMATORS = [ms.StyleTransfer, ms.FootCleanup, Retimer, ms.OnlineStyleStream, LineServer]
ARGUMENTS = {  # what each command needs besides the option: parsing fails before any file is read
    "transfer": ["in.bvh", "--style", "proud.bvh", "-o", "out.bvh"],
    "batch": ["in", "--style", "proud.bvh", "-o", "out"],
    "stream": ["--style", "proud.bvh", "--skeleton", "walk.bvh"],
    "render": ["walk.bvh", "-o", "walk.gif"],
}


def _options(command: str) -> dict[str, object]:
    """The options of ``command`` that take one of a few names: setting -> the choices argparse holds."""
    return {action.dest: action.choices for action in COMMANDS[command]._actions if action.choices is not None}


def _ranged_options() -> list[tuple[str, argparse.Action]]:
    """(command, option) of every option whose setting takes a number in a range."""
    return [(command, action) for command, parser in sorted(COMMANDS.items()) for action in parser._actions
            if action.dest in RANGED]


def _settings_with_names(cls: type) -> list[str]:
    """The settings of ``cls`` that take a name (its ``up`` is a vector; the table's, the command line's name)."""
    return [name for name in inspect.signature(cls).parameters
            if isinstance(PARAMETERS.get(name), Choice) and name != "up"]


def _edges(entry: Interval | PerGroup) -> list[object]:
    """Each bound and the numbers just either side of it, and values of other kinds."""
    interval = entry.interval if isinstance(entry, PerGroup) else entry
    values: list[object] = [math.nan, math.inf, -math.inf, True, "1", [1]]
    for bound in (interval.low, interval.high):
        if bound is not None:
            values += ([int(bound) - 1, int(bound), int(bound) + 1] if interval.kind is int else
                       [math.nextafter(bound, -math.inf), float(bound), math.nextafter(bound, math.inf)])
    return values


def _refusal(make, setting: str, value: object) -> str | None:
    """The message the library's check refuses ``value`` with, None if it accepts it."""
    try:
        make(setting, value)
    except ms.MotionStyleError as exc:
        return str(exc) if str(exc).startswith(f"{setting} must be") else None  # another check (an empty folder)
    return None


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_option_with_choices_reads_the_table(command):
    """A hand-written ``choices=`` list fails here, even if its names are the same today."""
    for setting, choices in _options(command).items():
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


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda cls: cls.__name__)
def test_every_numeric_setting_has_a_range_in_the_table(cls):
    """A new number setting (one with a number for its default) needs its range in the table,
    and the default is in it."""
    for name, parameter in inspect.signature(cls).parameters.items():
        default = parameter.default
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            assert name in RANGED, f"{cls.__name__}({name}=...): its range belongs in options.PARAMETERS"
            assert PARAMETERS[name].problem(default) is None


def _check(cls: type, **settings) -> None:
    cls(**settings).check_params()


def _online(**settings) -> None:
    with warnings.catch_warnings():  # a warm-up shorter than a stride is allowed, and warned about
        warnings.simplefilter("ignore", ms.MotionStyleWarning)
        ms.OnlineStyleStream(ms.demo_walk(), ms.demo_walk().skeleton, ms.StyleTransfer(timing="keep"), **settings)


def _server(**settings) -> None:
    LineServer(**settings).close()


LIBRARY_CHECKS = {  # setting -> a call that checks it
    "strength": lambda **s: _check(ms.StyleTransfer, **s), "min_variance": lambda **s: _check(ms.StyleTransfer, **s),
    "min_coverage": lambda **s: _check(ms.StyleTransfer, **s),
    **{name: lambda **s: _check(ms.FootCleanup, **s) for name in (
        "height", "speed", "blend_in", "blend", "min_contact", "max_drop", "soft_reach", "settle", "overlap",
        "coast", "tolerance")},
    "min_correlation": lambda **s: _check(Retimer, **s),
    "warmup": _online, "forgetting": _online, "refit_every": _online,
    "port": _server, "max_clients": _server, "idle_timeout": _server, "line_timeout": _server,
    "workers": lambda **s: run_batch(".", [], ".", **s),
    "trail": lambda **s: check_preview("walk.gif", 1, **s),
}


def test_every_range_in_the_table_is_checked_by_the_library():
    assert set(LIBRARY_CHECKS) == RANGED


@pytest.mark.parametrize("setting", sorted(LIBRARY_CHECKS))
def test_the_library_accepts_and_refuses_as_the_table_says(setting):
    """At each bound and just beyond it, and for values of other kinds, the library's check says
    what the table's entry says, in its words: a hand-written check differs somewhere."""
    entry = PARAMETERS[setting]
    for value in _edges(entry):
        expected = entry.problem(value)
        got = _refusal(lambda name, v: LIBRARY_CHECKS[setting](**{name: v}), setting, value)
        assert got == (None if expected is None else f"{setting} {expected}"), value


@pytest.mark.parametrize("command, action", _ranged_options(), ids=lambda x: getattr(x, "dest", x))
def test_every_option_with_a_range_reads_the_table(command, action):
    """The option's type accepts and refuses each text as the table's entry does, and so does the
    library for the same value, in the same words (the library's but for the setting's name, and
    "or None" where None is allowed); the option's help says the range."""
    entry = PARAMETERS[action.dest]
    assert entry.describe() in action.help
    for value in _edges(entry):
        text = str(value)
        try:
            action.type(text)
            got = None
        except argparse.ArgumentTypeError as exc:
            got = str(exc)
        value = _spelt(entry, text)
        assert got == entry.problem(value, decided=True), (command, action.dest, text)
        library = _refusal(lambda name, v: LIBRARY_CHECKS[action.dest](**{name: v}), action.dest, value)
        assert library == (None if got is None else f"{action.dest} {entry.problem(value)}"), (command, action.dest)


def _spelt(entry: Interval | PerGroup, text: str) -> object:
    """The number ``text`` spells, or ``text`` if it spells none."""
    try:
        return (entry.interval if isinstance(entry, PerGroup) else entry).kind(text)
    except ValueError:
        return text


@pytest.mark.parametrize("command, action", [(c, a) for c, a in _ranged_options() if c in ARGUMENTS],
                         ids=lambda x: getattr(x, "dest", x))
def test_a_number_out_of_range_exits_2_with_one_line(command, action, capsys):
    entry = PARAMETERS[action.dest]
    interval = entry.interval if isinstance(entry, PerGroup) else entry
    bad = str(interval.low - 1)
    assert main([command, *ARGUMENTS[command], action.option_strings[0], bad]) == 2
    err = capsys.readouterr().err
    assert err == (f"motionstyle: error: {command}: argument {action.option_strings[0]}: "
                   f"{entry.problem(interval.kind(bad), decided=True)} (see motionstyle {command} --help)\n")


def test_none_is_a_choice_only_where_the_default_is_decided_from_the_data():
    check_settings({"root": None, "timing": None, "highlight": None, "max_clients": None})
    with pytest.raises(ms.SettingsError, match=r"^method must be one of paper, mk, diagonal, got None$"):
        check_settings({"method": None})
    with pytest.raises(ms.SettingsError, match=r"^timing must be one of keep, cadence, phase, got None$"):
        check_settings({"timing": None}, decided=True)
    with pytest.raises(ms.SettingsError, match=r"^jitter must be one of band, bound, off, got \['band'\]$"):
        check_settings({"jitter": ["band"]})
    with pytest.raises(ms.SettingsError, match=r"^warmup must be a whole number from 2 to 100,000 frames, got None$"):
        check_settings({"warmup": None})
    check_settings({"joints": "all", "frame_time": -1})  # not in the table: the callers check them


@pytest.mark.parametrize("entry, words", [
    (Interval(float, 0, 1), "a number from 0 to 1"),
    (Interval(float, 0, 1, closed="right"), "a number above 0 and at most 1"),
    (Interval(float, 0, 1, closed="neither"), "a number above 0 and below 1"),
    (Interval(float, 0, None, closed="neither", unit="seconds"), "a positive number of seconds"),
    (Interval(float, 0, None), "a non-negative number"),
    (Interval(int, 1, None), "a positive whole number"),
    (Interval(int, 0, None, closed="neither"), "a positive whole number"),
    (Interval(int, 1, None, closed="neither"), "a whole number above 1"),
    (Interval(int, 2, 100_000, unit="frames"), "a whole number from 2 to 100,000 frames"),
    (Interval(float, None, 3, closed="left"), "a number below 3"),
])
def test_a_range_in_words(entry, words):
    assert entry.describe() == words


def test_strength_per_group():
    strength = PARAMETERS["strength"]
    assert strength.parse("upper-body=1, lower-body=0") == [("upper-body", 1.0), ("lower-body", 0.0)]
    assert strength.parse({"head": 0.5}) == [("head", 0.5)] and strength.parse(1) == 1.0
    assert strength.problem("head=1.5") == "must be a number from 0 to 1, got 1.5"
    assert strength.problem("head") == "must be a number from 0 to 1, got 'head'"
    assert strength.problem("head=1,arms") == "item 'arms' must be GROUP=VALUE"
    assert Interval(int, 1, None, optional=True).problem(0) == "must be a positive whole number (or None), got 0"
    assert Interval(int, 1, None, optional=True).problem(None, decided=True).endswith("number, got None")
    assert strength.problem(None).startswith("must be a number from 0 to 1, or per body group or joint")
