"""The style's tempo: a clip's cycles, and retiming a styled clip to the reference's.

A per-joint Gaussian carries a style's poses, not its timing: the styled clip keeps the input's
cadence. :class:`Retimer` learns the reference's cycle statistics (:class:`CycleStats`) and
resamples a clip in time so that its cycles take the reference's frequency (``"cadence"``), and
also the reference's proportions of stance and swing within each cycle (``"phase"``).

* **Cycles.** For locomotion, from the feet's ground contacts (as the foot clean-up detects them,
  :class:`motionstyle.feet.FootCleanup`): the stride frequency is one over the median time between
  successive touch-downs of the same foot; each foot's stance ratio is the median share of a stride
  it is planted; the *phases* are where, in the first foot's stride, its lift-off and every other
  foot's touch-down and lift-off fall (medians). Without steps (a wave, a bye), from the dominant
  period: the first peak of the autocorrelation of the joints' rotations (quaternions, centred,
  all joints together) at least :attr:`Retimer.min_correlation` strong, within half the clip (two
  periods seen), refined between frames by a parabola (a clip that repeats exactly after whole
  frames, a loop, has that period). No clear period: no retiming, and the reason is given.
* **Time map.** ``k = f_in / f_ref``. ``cadence``: output frame ``i`` samples the clip at input
  frame ``i / k``. ``phase``: per stride of the first foot, a piecewise-linear map sending the
  input's events to the reference's phases in a stride ``k`` times as long as the input's
  (before the first and after the last touch-down: ``cadence``). The frame time is kept; the
  frame count becomes about ``k`` times the input's.
* **Resampling.** Rotations by slerp, root and other positions linearly
  (:func:`motionstyle.motion.interpolate_rows`, as :meth:`Motion.resample`): the path is the
  styled clip's, its speed follows the new timing. Blocks of rows are resampled as they come,
  so a file is retimed in bounded memory and gives the bits of the clip in memory.

Memory: the analysis keeps the contacts (a byte per foot and frame) and, for the period, the
rotations of the first :data:`PERIOD_SECONDS` seconds; the time map one float per output frame.

Examples
--------
>>> import motionstyle as ms
>>> walk = ms.demo_walk()
>>> cycles = find_cycles(walk)
>>> cycles.stats.kind, round(cycles.stats.frequency, 2)
('period', 0.91)
>>> slower = Retimer("cadence").fit(CycleStats.of_frequency(0.455)).transform(walk)
>>> walk.n_frames, slower.n_frames, slower.frame_time == walk.frame_time
(120, 238, True)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from .errors import NotFittedError, SettingsError
from .feet import FootCleaner, FootCleanup
from .motion import ClipSource, Motion, frame_weights, interpolate_rows
from .options import check_settings
from .root import root_speed, up_axis
from .rotations import euler_to_quat
from .skeleton import Skeleton

PERIOD_SECONDS = 120.0
"""The period of a clip without steps is found on its first this many seconds."""
MIN_STRIDES = 2
"""Strides (touch-down to touch-down of one foot, over all feet) that make a clip's steps a cycle."""


@dataclass(frozen=True, eq=False)
class CycleStats:
    """A clip's (or a style's) cycle statistics.

    Attributes
    ----------
    kind : {"steps", "period"}
        Cycles from the feet's contacts, or the dominant period of the joints' rotations.
    frequency : float
        Cycles per second (strides per second for steps).
    stance : ndarray of shape (n_legs,)
        Steps: each foot's median share of a stride on the ground (empty for a period).
    phases : ndarray of shape (2 * n_legs - 1,)
        Steps: the median phase (0..1) in the first foot's stride of its lift-off, then each
        other foot's touch-down and lift-off; NaN where a stride never shows the event (empty
        for a period).
    """

    kind: str
    frequency: float
    stance: np.ndarray
    phases: np.ndarray

    @classmethod
    def of_frequency(cls, frequency: float, kind: str = "period") -> CycleStats:
        """Statistics of a given frequency only (Hz), e.g. a target tempo."""
        if not (math.isfinite(frequency) and frequency > 0):
            raise SettingsError(f"a cycle frequency must be a positive number of Hz, got {frequency!r}")
        return cls(kind, float(frequency), np.zeros(0), np.zeros(0))

    def describe(self) -> str:
        """``"0.92 Hz strides"`` or ``"1.10 Hz period"``."""
        return f"{self.frequency:.2f} Hz {'strides' if self.kind == 'steps' else 'period'}"


@dataclass(frozen=True, eq=False)
class ClipCycles:
    """What :func:`find_cycles` finds in one clip.

    Attributes
    ----------
    n_frames : int
    frame_time : float
    stats : CycleStats or None
        None when the clip has no clear cycle; ``reason`` says why.
    reason : str
    down, lift : tuple of ndarray
        Per foot, the frames of its touch-downs and lift-offs (empty without legs).
    """

    n_frames: int
    frame_time: float
    stats: CycleStats | None
    reason: str
    down: tuple[np.ndarray, ...] = ()
    lift: tuple[np.ndarray, ...] = ()


def find_cycles(source: Motion | ClipSource, *, up: np.ndarray | None = None,
                min_correlation: float = 0.5) -> ClipCycles:
    """The cycles of ``source`` (see the module docstring): two passes over it.

    Parameters
    ----------
    up : array-like of shape (3,), optional
        World up axis for the contacts; found from the clip when omitted.
    min_correlation : float, default 0.5
        The autocorrelation a period's peak must reach (clips without steps).
    """
    feet = FootCleanup(up=up).fit(source)  # pass 1: legs, ground, body height
    skeleton, frame_time = source.skeleton, float(source.frame_time)
    rotating = [j for j in range(skeleton.n_joints) if skeleton.has_rotation(j)]
    columns = skeleton.rotation_index[rotating]
    orders = tuple(skeleton.rotation_order(j) for j in rotating)
    keep = max(2, int(PERIOD_SECONDS / frame_time))
    tracker = FootCleaner(feet, detect_only=True) if feet.legs_ else None
    contacts, angles, n = [], [], 0
    for rows in source.chunks():  # pass 2: contacts; rotations for the period
        if tracker is not None:
            contacts.append(tracker(rows, np.array(rows)))
        if n < keep and rotating:
            angles.append(np.asarray(rows[: keep - n])[:, columns])
        n += rows.shape[0]
    if n < 3:
        return ClipCycles(n, frame_time, None, f"it has {n} frame{'s' if n != 1 else ''}")
    if tracker is not None:
        touching = np.concatenate(contacts)
        down = tuple(np.flatnonzero(touching[1:, leg] & ~touching[:-1, leg]) + 1 for leg in range(touching.shape[1]))
        lift = tuple(np.flatnonzero(~touching[1:, leg] & touching[:-1, leg]) + 1 for leg in range(touching.shape[1]))
        strides = [np.diff(d) for d in down]
        if sum(s.size for s in strides) >= MIN_STRIDES:
            stats = _step_stats(touching, down, lift, frame_time)
            return ClipCycles(n, frame_time, stats, "", down, lift)
        steps = f"its feet take {sum(s.size for s in strides)} stride(s) ({MIN_STRIDES} needed)"
    else:
        steps = "no legs were found"
    if not rotating:
        return ClipCycles(n, frame_time, None, f"{steps} and no joint rotates")
    period, strength = _dominant_period(euler_to_quat(np.concatenate(angles), orders), min_correlation)
    if period is None:
        why = ("its joints do not move" if strength is None else
               f"its joints' rotations repeat with an autocorrelation of at most {strength:.2f} within half its "
               f"length ({min_correlation:g} needed)")
        return ClipCycles(n, frame_time, None, f"{steps} and {why}")
    return ClipCycles(n, frame_time, CycleStats("period", 1.0 / (period * frame_time), np.zeros(0), np.zeros(0)),
                      "")


def _step_stats(touching: np.ndarray, down: tuple[np.ndarray, ...], lift: tuple[np.ndarray, ...],
                frame_time: float) -> CycleStats:
    """Stride frequency, stance ratios and event phases from contacts (n_frames, n_legs)."""
    intervals = np.concatenate([np.diff(d) for d in down])
    frequency = 1.0 / (float(np.median(intervals)) * frame_time)
    cumulative = np.vstack([np.zeros((1, touching.shape[1]), np.int64), np.cumsum(touching, axis=0)])
    stance = np.full(touching.shape[1], np.nan)
    for leg, d in enumerate(down):
        if d.size >= 2:
            stance[leg] = float(np.median((cumulative[d[1:], leg] - cumulative[d[:-1], leg]) / np.diff(d)))
    return CycleStats("steps", frequency, stance, _event_phases(down, lift))


def _events(down: tuple[np.ndarray, ...], lift: tuple[np.ndarray, ...]) -> list[np.ndarray]:
    """The events a stride of the first foot is warped by, in :attr:`CycleStats.phases` order."""
    events = [lift[0]]
    for touch, leave in zip(down[1:], lift[1:]):
        events += [touch, leave]
    return events


def _first_in(events: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Per stride [start, stop), the first event frame in it, or -1 (events sorted)."""
    k = np.searchsorted(events, start)
    found = np.append(events, np.iinfo(np.int64).max)[k]
    return np.where(found < stop, found, -1)


def _event_phases(down: tuple[np.ndarray, ...], lift: tuple[np.ndarray, ...]) -> np.ndarray:
    """Median phase of each event in the first foot's strides (NaN where never seen)."""
    first = down[0]
    if first.size < 2:
        return np.full(2 * len(down) - 1, np.nan)
    start, stop = first[:-1], first[1:]
    phases = []
    for events in _events(down, lift):
        at = _first_in(events, start, stop)
        seen = at >= 0
        phases.append(float(np.median((at[seen] - start[seen]) / (stop[seen] - start[seen]))) if seen.any()
                      else np.nan)
    return np.array(phases)


def _dominant_period(quats: np.ndarray, min_correlation: float) -> tuple[float | None, float | None]:
    """The first autocorrelation peak (frames, refined between frames) of quaternions
    (n_frames, n_joints, 4) reaching ``min_correlation`` within half the clip, and the strongest
    peak seen (None, None for joints that do not move)."""
    dots = np.sum(quats[1:] * quats[:-1], axis=-1)
    signs = np.cumprod(np.vstack([np.ones((1, quats.shape[1])), np.where(dots < 0, -1.0, 1.0)]), axis=0)
    x = (quats * signs[..., None]).reshape(quats.shape[0], -1)
    x = x - x.mean(axis=0)
    n = x.shape[0]
    size = 1 << int(math.ceil(math.log2(2 * n)))
    spectrum = np.fft.rfft(x, n=size, axis=0)
    raw = np.fft.irfft(np.sum(np.abs(spectrum) ** 2, axis=1), n=size)[:n]
    if not raw[0] > 1e-12 * n:
        return None, None
    acf = raw / (n - np.arange(n)) / (raw[0] / n)  # unbiased, 1 at lag 0
    lags = np.arange(2, n // 2)
    if lags.size == 0:
        return None, 0.0
    peaks = lags[(acf[lags] >= acf[lags - 1]) & (acf[lags] > acf[lags + 1])]
    strong = peaks[acf[peaks] >= min_correlation]
    if strong.size == 0:
        return None, float(acf[peaks].max()) if peaks.size else 0.0
    lag = int(strong[0])
    if np.abs(x[lag:] - x[:-lag]).max() <= 1e-12 * max(1.0, float(np.abs(x).max())):
        return float(lag), float(acf[lag])  # it repeats exactly after whole frames (a looped clip)
    a, b, c = acf[lag - 1], acf[lag], acf[lag + 1]
    bend = a - 2.0 * b + c
    shift = 0.5 * (a - c) / bend if bend < 0 else 0.0
    return lag + float(np.clip(shift, -0.5, 0.5)), float(b)


@dataclass(frozen=True, eq=False)
class TimeMap:
    """Where each output frame samples a clip: ``positions`` (n_out,), fractional frames of
    the clip, ascending; ``note`` describes the change (for messages)."""

    n_frames: int
    positions: np.ndarray
    note: str

    @property
    def n_out(self) -> int:
        """Frames of the retimed clip."""
        return int(self.positions.size)


class Retimer:
    """Resample a clip in time to the reference's tempo (see the module docstring).

    Parameters
    ----------
    mode : {"cadence", "phase", "keep"}, default "cadence"
        ``cadence``: the reference's cycle frequency; ``phase``: also its stance and swing
        proportions within each stride (clips with steps; others get ``cadence``); ``keep``:
        no change.
    up : array-like of shape (3,), optional
        World up axis for the contacts; found from each clip when omitted.
    min_correlation : float, default 0.5
        How strong a period without steps must be (:func:`find_cycles`).

    Attributes
    ----------
    reference_ : CycleStats or None
        The reference's cycles (None: it has none, ``reason_`` says why).
    reason_ : str
    """

    def __init__(self, mode: str = "cadence", *, up: np.ndarray | list[float] | None = None,
                 min_correlation: float = 0.5) -> None:
        self.mode = mode
        self.up = up
        self.min_correlation = min_correlation

    def check_params(self) -> None:
        """Raise :class:`SettingsError` for a bad setting."""
        check_settings({"timing": self.mode}, decided=True)
        check_settings({"min_correlation": self.min_correlation})

    def fit(self, reference: Motion | ClipSource | CycleStats | None) -> Retimer:
        """Learn the reference's cycle statistics (from a clip, or given; None: none known)."""
        self.check_params()
        if isinstance(reference, CycleStats) or reference is None:
            self.reference_, self.reason_ = reference, "" if reference is not None else "it has no cycle statistics"
        else:
            found = self.cycles(reference)
            self.reference_, self.reason_ = found.stats, found.reason
        return self

    def cycles(self, clip: Motion | ClipSource) -> ClipCycles:
        """:func:`find_cycles` of ``clip`` with this retimer's settings."""
        return find_cycles(clip, up=None if self.up is None else np.asarray(self.up, dtype=np.float64),
                           min_correlation=self.min_correlation)

    def time_map(self, clip: Motion | ClipSource | ClipCycles) -> tuple[TimeMap | None, str]:
        """The time map of ``clip`` (or of its cycles, found already), or None and why not.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
        if not hasattr(self, "reference_"):
            raise NotFittedError("call fit(reference) before using this Retimer")
        if self.mode == "keep":
            return None, ""
        ref = self.reference_
        if ref is None:  # the clip is not read: nothing would retime it
            return None, f"the timing is kept: the reference has no clear cycle ({self.reason_})"
        found = clip if isinstance(clip, ClipCycles) else self.cycles(clip)
        if found.stats is None:
            return None, f"the timing is kept: the input has no clear cycle ({found.reason})"
        mine = found.stats
        if mine.kind != ref.kind:
            what = {"steps": "steps", "period": "has no steps"}
            return None, (f"the timing is kept: the input {what[mine.kind]} and the reference "
                          f"{what[ref.kind]}; their cycles do not compare")
        k = mine.frequency / ref.frequency
        last = (found.n_frames - 1) * k
        note = f"the restyled clip's {mine.describe()} -> the style's {ref.frequency:.2f} Hz (x{k:.3g} frames)"
        reason = ""
        if self.mode == "phase":
            knots, reason = _phase_knots(found, ref, k)
            if knots is not None:
                t_knots, u_knots = knots
                last = float(np.interp(found.n_frames - 1, t_knots, u_knots, right=np.nan))
                if not math.isfinite(last):
                    last = u_knots[-1] + (found.n_frames - 1 - t_knots[-1]) * k
                n_out = int(math.floor(last + 1e-9 * max(1.0, last))) + 1
                u = np.arange(n_out, dtype=np.float64)
                positions = _extended_interp(u, u_knots, t_knots, 1.0 / k)
                return TimeMap(found.n_frames, np.clip(positions, 0.0, found.n_frames - 1),
                               note + ", stance and swing as the reference's"), ""
        n_out = int(math.floor(last + 1e-9 * max(1.0, last))) + 1
        positions = np.minimum(np.arange(n_out, dtype=np.float64) / k, found.n_frames - 1)
        return TimeMap(found.n_frames, positions, note), reason

    def transform(self, motion: Motion) -> Motion:
        """``motion`` retimed by its own cycles (unchanged if it or the reference has none);
        the frame time is kept. (A transfer retimes its restyled clip by the restyled clip's
        cycles: the contacts are found on the output, not copied from the input.)"""
        plan, _ = self.time_map(motion)
        if plan is None:
            return motion
        rows = np.vstack(list(self.transform_chunks(motion.chunks(), plan, motion.skeleton)))
        return motion.with_channels(rows)

    def transform_chunks(self, chunks: Iterable[np.ndarray], plan: TimeMap | None,
                         skeleton: Skeleton) -> Iterator[np.ndarray]:
        """Retime a clip arriving as consecutive blocks of rows by ``plan`` (made for it), block
        by block (memory: one block); None passes the blocks through."""
        return _resample_chunks(chunks, plan, skeleton) if plan is not None else iter(chunks)


def _extended_interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, slope: float) -> np.ndarray:
    """``np.interp`` continued beyond both ends with ``slope``."""
    y = np.interp(x, xp, fp)
    y = np.where(x < xp[0], fp[0] + (x - xp[0]) * slope, y)
    return np.where(x > xp[-1], fp[-1] + (x - xp[-1]) * slope, y)


def _phase_knots(found: ClipCycles, ref: CycleStats, k: float) -> tuple[tuple[np.ndarray, np.ndarray] | None, str]:
    """Knots (input frames, output frames) of the ``phase`` time map, or None and why (the
    clip then gets ``cadence``)."""
    first = found.down[0] if found.down else np.zeros(0, np.int64)
    if first.size < 2 or ref.phases.size != 2 * len(found.down) - 1 or not np.isfinite(ref.phases).any():
        return None, ("timing 'phase' retimes by the cadence only: the input and the reference need strides of "
                      "the first foot and the same feet")
    start, stop = first[:-1], first[1:]
    found_at = np.stack([_first_in(e, start, stop) for e in _events(found.down, found.lift)], axis=1)
    t_knots, u_knots = [float(first[0])], [first[0] * k]
    for s in range(start.size):
        length = float(stop[s] - start[s])
        order = np.argsort(np.where(found_at[s] >= 0, found_at[s], np.iinfo(np.int64).max), kind="stable")
        phase_before, frame_before = 0.0, float(start[s])
        for e in order:
            at, phase = found_at[s, e], ref.phases[e]
            if at < 0 or not np.isfinite(phase) or at <= frame_before or not phase_before < phase < 1.0:
                continue
            t_knots.append(float(at))
            u_knots.append(u_knots[-1] + (phase - phase_before) * length * k)
            phase_before, frame_before = phase, float(at)
        t_knots.append(float(stop[s]))
        u_knots.append(u_knots[-1] + (1.0 - phase_before) * length * k)
    return (np.array(t_knots), np.array(u_knots)), ""


def _resample_chunks(chunks: Iterable[np.ndarray], plan: TimeMap, skeleton: Skeleton) -> Iterator[np.ndarray]:
    """The rows at ``plan.positions``, from blocks that arrive in order (the previous block's
    last row kept for the frames between two blocks)."""
    index, fraction = frame_weights(plan.positions, plan.n_frames)
    need = index + (fraction > 0)  # the last input frame each output frame reads
    done, start = 0, 0
    before: np.ndarray | None = None
    for rows in chunks:
        stop = start + rows.shape[0]
        if stop > plan.n_frames:
            raise SettingsError(f"the time map is for a clip of {plan.n_frames} frames; more arrived")
        window = rows if before is None else np.vstack([before, rows])
        offset = start - (0 if before is None else 1)
        ready = done + int(np.searchsorted(need[done:], stop - 1, side="right"))
        if ready > done:
            yield interpolate_rows(skeleton, window, index[done:ready] - offset, fraction[done:ready])
            done = ready
        if rows.shape[0]:
            before = rows[-1:]
        start = stop
    if done < index.size:
        raise SettingsError(f"the time map is for a clip of {plan.n_frames} frames; {start} arrived")


def nearest_frames(n_frames: int, n_out: int) -> np.ndarray:
    """For each of ``n_out`` frames spanning a clip of ``n_frames``, time-normalised, the nearest
    of its frames (intp): per-frame flags such as contacts, stretched to another length."""
    return np.rint(np.linspace(0.0, max(n_frames - 1, 0), n_out)).astype(np.intp)


def time_normalised(motion: Motion, n_frames: int) -> Motion:
    """``motion`` resampled uniformly to ``n_frames`` frames spanning the same first and last
    frame (slerp of rotations, positions linearly): clips of other lengths compared frame by
    frame, phase for phase."""
    if motion.n_frames == n_frames or motion.n_frames == 0:
        return motion
    positions = np.linspace(0.0, motion.n_frames - 1, n_frames)
    index, fraction = frame_weights(positions, motion.n_frames)
    return motion.with_channels(interpolate_rows(motion.skeleton, motion.channels, index, fraction))


def gait(motion: Motion, up: np.ndarray | None = None) -> dict[str, float | None]:
    """A clip's tempo: ``cadence`` (cycle frequency, Hz: strides, or the period without steps),
    ``speed`` (the root's mean horizontal speed, file units per second) and ``stance`` (the
    feet's median share of a stride on the ground); None where not measurable."""
    axis = up_axis(motion) if up is None else np.asarray(up, dtype=np.float64)
    found = find_cycles(motion, up=axis)
    speed = root_speed(motion.skeleton, motion.chunks(), motion.frame_time, axis, per_body_height=False)
    stats = found.stats
    stance = None
    if stats is not None and stats.kind == "steps" and np.isfinite(stats.stance).any():
        stance = float(np.nanmean(stats.stance))
    return {"cadence": None if stats is None else stats.frequency,
            "speed": speed,
            "stance": stance}
