"""The fast band of a joint's samples: what ``jitter="band"`` bounds, leaving the rest mapped in full.

A style lives in a joint's slow motion (its posture and swings, a walk's cycle at about 1 Hz);
capture noise and tremor live in the fast part. :class:`FastBand` splits samples along time
with a causal second-order Butterworth high-pass (the bilinear transform's closed form, as
:func:`scipy.signal.butter` designs it to the last bits or two, without its 0.5 s import): the
fast part is the high-passed samples, the slow part what is left, so the two always add up to
the samples exactly. Being causal (each output frame depends on that frame and earlier ones
only), the split costs a live stream no latency, and a clip split in blocks of any length, a
frame at a time included, gives the same bits as split whole: the filter state is carried over
by a :class:`BandState`.

Examples
--------
>>> import numpy as np
>>> band = FastBand.design(frame_time=1 / 30)
>>> t = np.arange(300) / 30
>>> slow, noise = np.sin(2 * np.pi * 0.5 * t), 0.01 * np.random.default_rng(0).normal(size=300)
>>> fast = band.state().split((slow + noise)[:, None])[:, 0]
>>> bool(np.std(fast[60:]) < 0.05 * np.std(slow))  # the 0.5 Hz swing stays slow
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FAST_BAND_HZ = 3.0
"""Where the fast band starts: above a walk's or a wave's cycle and its first harmonics (0.5 to
1.5 Hz), below most capture noise; chosen by the style benchmark (README, Quality)."""
SLOW_BAND_SLACK = 1.2
"""How much jerkier than the jerkier source's slow band a mapped slow band may be before it is
shrunk: a causal split leaves some of the fast band in the slow one, and a style's swing at the
input's pace may be quicker than the reference's (measured in the README, Quality)."""


@dataclass(frozen=True, eq=False)
class FastBand:
    """A causal high-pass filter for samples at one frame rate.

    Attributes
    ----------
    sos : ndarray of shape (n_sections, 6)
        The filter's second-order sections (SciPy's layout).
    cutoff_hz : float
    """

    sos: np.ndarray
    cutoff_hz: float

    @classmethod
    def design(cls, frame_time: float, cutoff_hz: float = FAST_BAND_HZ) -> FastBand:
        """The high-pass for clips of ``frame_time`` seconds per frame; a cutoff at or above the
        Nyquist frequency is lowered to just below it (at such low frame rates every change
        between frames is fast). With K = tan(π f_c Δt) (the prewarped cutoff) and
        n = 1 / (1 + √2 K + K²): b = n (1, −2, 1), a = (1, 2 (K² − 1) n, (1 − √2 K + K²) n)."""
        nyquist = 0.5 / frame_time
        cutoff = min(cutoff_hz, 0.95 * nyquist)
        k = math.tan(math.pi * cutoff * frame_time)
        n = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        sos = np.array([[n, -2.0 * n, n, 1.0, 2.0 * (k * k - 1.0) * n, (1.0 - math.sqrt(2.0) * k + k * k) * n]])
        return cls(sos, cutoff)

    def state(self) -> BandState:
        """A fresh split for one clip."""
        return BandState(self.sos)


class BandState:
    """The carried state of one clip's split (made by :meth:`FastBand.state`): the filter starts
    settled on the clip's first frame, so a clip that starts still has no fast band there."""

    def __init__(self, sos: np.ndarray) -> None:
        self._sos = sos
        self._zi: np.ndarray | None = None

    def split(self, samples: np.ndarray) -> np.ndarray:
        """The fast band of the clip's next consecutive samples (n_frames, n_channels)."""
        from .kernels import sos_filter  # compiled on first use

        if self._zi is None:  # the state of a filter that has seen the first sample forever: no fast band
            settled = np.array([-self._sos[0, 0], self._sos[0, 2]])  # a high-pass passes nothing constant
            self._zi = np.ascontiguousarray(settled[None, :, None] * samples[0][None, None, :])
        return sos_filter(self._sos, samples, self._zi)
