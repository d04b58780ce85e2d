"""Exceptions: one type per domain, each a :class:`MotionStyleError` the user can fix.

The CLI turns every :class:`MotionStyleError` into a one-line message and exit status 2;
any other exception is a bug and keeps its traceback.

Examples
--------
Catching :class:`MotionStyleError` catches every problem the user can fix:

>>> import motionstyle as ms
>>> try:
...     ms.demo_walk().skeleton.index("Tail")
... except ms.MotionStyleError as exc:
...     print(type(exc).__name__, "-", exc)
SkeletonError - no joint named 'Tail'
"""

from __future__ import annotations

from collections.abc import Iterable
from os import PathLike


def printable(text: str, limit: int | None = None) -> str:
    """``text`` safe to print on one line: cut to ``limit`` characters (``...`` marks the cut),
    then every non-printable character (control characters such as ESC or BEL, line breaks,
    tabs) written as its escape.

    Examples
    --------
    >>> print(printable("Hips\x1b[31m\a"))
    Hips\\x1b[31m\\x07
    >>> printable("x" * 100, 10)
    'xxxxxxxxxx...'
    """
    if limit is not None and len(text) > limit:
        text = text[:limit] + "..."
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``" (did you mean 'upper-body'?)"`` for the closest of ``choices`` to a mistyped ``word``
    (:func:`difflib.get_close_matches`, ignoring case, ``-`` and ``_``), else ``""``.

    >>> did_you_mean("upperbody", ["all", "upper-body", "lower-body"]), did_you_mean("zzz", ["all"])
    (" (did you mean 'upper-body'?)", '')
    """
    from difflib import get_close_matches

    def key(text: str) -> str:
        return text.lower().replace("-", "").replace("_", "")

    choices = list(choices)
    by_key = {key(c): c for c in reversed(choices)}  # the first choice wins a tie of keys
    match = get_close_matches(key(word), list(by_key), n=1, cutoff=0.75)
    return f" (did you mean {printable(by_key[match[0]])!r}?)" if match else ""


class MotionStyleError(Exception):
    """A problem the user can fix (bad file, unknown joint, ...); the CLI exits 2."""


class BvhError(MotionStyleError, ValueError):
    """A BVH file that cannot be read or written.

    The message reads like a compiler's: ``walk.bvh:57:12: CHANNELS needs 3 or 6 names, got 4``;
    control characters in it (from the file or its name) are escaped (:func:`printable`).

    Attributes
    ----------
    path : str or None
        The file, when known.
    line : int or None
        1-based line number, when the problem sits on one line.
    column : int or None
        1-based column, when known.
    reason : str
        The problem, without the location.

    Examples
    --------
    >>> import motionstyle as ms
    >>> str(ms.BvhError("CHANNELS needs 3 or 6 names, got 4", "walk.bvh", 57, 12))
    'walk.bvh:57:12: CHANNELS needs 3 or 6 names, got 4'
    >>> str(ms.BvhError("unexpected end of file"))
    '<bvh>: unexpected end of file'
    >>> print(ms.BvhError("unexpected 'a\x1bb'", "walk.bvh", 3))
    walk.bvh:3: unexpected 'a\\x1bb'
    """

    def __init__(
        self,
        reason: str,
        path: str | PathLike[str] | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.reason = reason
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        super().__init__(self._format())

    def _format(self) -> str:
        where = [self.path or "<bvh>"]
        if self.line is not None:
            where.append(str(self.line))
            if self.column is not None:
                where.append(str(self.column))
        return printable(f"{':'.join(where)}: {self.reason}")


class SettingsError(MotionStyleError, ValueError):
    """An invalid setting: unknown method, space or root mode, strength out of range."""


class SkeletonError(MotionStyleError, ValueError):
    """Unknown joint or group, no joint in common, mismatched skeletons."""


class StatisticsError(MotionStyleError, ValueError):
    """Statistics that cannot be computed (no frames, non-finite values)."""


class NotFittedError(MotionStyleError, AttributeError):
    """A transfer map used before :meth:`fit`."""


class ModelError(MotionStyleError, ValueError):
    """A style model file that cannot be read: wrong format, version, shapes or values."""


class MotionError(MotionStyleError, ValueError):
    """Channel values or timing that do not fit a skeleton (wrong shape, bad frame time)."""


class StreamError(MotionStyleError, ValueError):
    """A live frame of the wrong size, or stream settings out of range."""


class InputError(MotionStyleError, ValueError):
    """An input that cannot be opened or is not what it must be (a missing file, not a folder)."""


class MotionStyleWarning(UserWarning):
    """Something was done that the user should know about (joints skipped, variance floored)."""


class OutputError(MotionStyleError):
    """An output that may not be written (exists without ``force``, same file as an input)."""
