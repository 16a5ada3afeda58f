"""Signal filters used on measured data between trials."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, filtfilt


def low_pass(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass of each column of x (run both ways).

    Args:
        x: (samples, channels) signals sampled every dt.
        cutoff: -3 dB frequency of one pass, Hz (below the Nyquist frequency 1 / (2 dt)).
        dt: sample time, s.
    """
    b, a = butter(2, cutoff * 2.0 * dt)
    # The signal is extended by its odd reflection at both ends over one period of the
    # cutoff (scipy's default, 6 samples, leaves edge transients of a few % of the signal).
    padlen = min(math.ceil(1.0 / (cutoff * dt)), x.shape[0] - 1)
    return filtfilt(b, a, x, axis=0, padlen=padlen)
