"""The Q-filter and the forgetting factor of the learning laws (on by default where needed).

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.qfilter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.signal import butter, filtfilt, lfilter

from replearn.analysis.frozen import Operator, wrap
from replearn.errors import ReplearnError
from replearn.options import Options, number

#: the default cutoff is this many times the PD bandwidth (see docs/readings.md).
CUTOFF_PER_BANDWIDTH = 10.0
#: and at most this fraction of the Nyquist frequency.
CUTOFF_PER_NYQUIST = 0.2


def default_cutoff(dt: float, bandwidth: float) -> float:
    """F_c, Hz: 10 bandwidth / (2 pi), at most 0.2 / (2 dt) (docs/readings.md)."""
    return min(CUTOFF_PER_BANDWIDTH * bandwidth / (2 * math.pi), CUTOFF_PER_NYQUIST / (2 * dt))


@dataclass(frozen=True)
class QFilter:
    """A zero-phase Butterworth low-pass along the time axis of (N, dof) signals.

    Attributes:
        cutoff: f_c, Hz (its -3 dB point of one pass; the two passes make it -6 dB).
        dt: sample time, s.
        order: of one pass (2 by default: 80 dB/decade after the two passes).
    """

    cutoff: float
    dt: float
    order: int = 2

    def __post_init__(self) -> None:
        nyquist = 0.5 / self.dt
        if not 0 < self.cutoff < nyquist:
            raise ReplearnError(
                f"Q-filter cutoff must be in (0, {nyquist:g}) Hz (the Nyquist frequency at "
                f"dt = {self.dt:g} s); got {self.cutoff}."
            )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The filtered signal, same shape (time along axis 0)."""
        b, a = butter(self.order, self.cutoff * 2 * self.dt)
        y = lfilter(b, a, np.asarray(x, float), axis=0)
        return lfilter(b, a, y[::-1], axis=0)[::-1].copy()

    def response(self, w: np.ndarray) -> np.ndarray:
        """|H(e^jw)|^2 of the two digital passes at w (rad/sample, 0..pi): Q's frequency gain."""
        from scipy.signal import freqz

        b, a = butter(self.order, self.cutoff * 2 * self.dt)
        _, h = freqz(b, a, worN=np.asarray(w, float))
        return np.abs(h) ** 2

    def gain(self, frequency: float | np.ndarray) -> np.ndarray:
        """|H(f)|^2 of the two passes at frequency f (Hz), analogue design."""
        f = np.asarray(frequency, float)
        return 1.0 / (1.0 + (f / self.cutoff) ** (2 * self.order))


#: what ``qfilter=auto`` is (:func:`default_cutoff`).
AUTO_CUTOFF = "10 bandwidth / 2 pi, at most 0.2 Nyquist"


def qfilter_option(on: bool) -> Any:
    """The ``qfilter`` option of a law: on by default (auto, the loop's cutoff) or off (0).

    On for the laws whose update amplifies some frequency, which then grows over hundreds
    of trials without it (docs/readings.md, "All day: defaults that hold"); off for those
    that hold without it, where it is set only with sensor noise (``noise_defaults``).
    """
    return number(
        None if on else 0.0,
        unit="Hz",
        help="zero-phase Q-filter cutoff on the learning update (0: off; auto: the loop's cutoff)",
        auto=f"auto: {AUTO_CUTOFF}" if on else f"{AUTO_CUTOFF}; on by default with --noise",
        low=0.0,
    )


@dataclass(frozen=True)
class FilterOptions(Options):
    """The Q-filter and forgetting of a law that learns a feedforward (docs/readings.md).

    Both off here; a law whose update amplifies some frequency declares ``qfilter`` again
    with :func:`qfilter_option` on (two-mode, pd-feedforward, discrete-time, sadegh).
    ``qfilter=auto`` is the loop's cutoff (:func:`default_cutoff`), and
    :func:`replearn.runs.api.execute` sets it when the run has sensor noise and the user gave
    no ``qfilter``. The thesis's case studies pass ``qfilter=0`` where it is on, so that its
    laws run as printed (:data:`replearn.cases.base.AS_PRINTED`).
    """

    qfilter: float | None = qfilter_option(on=False)
    forgetting: float = number(
        0.0, help="gamma: pull towards the first trial's feedforward each trial", low=0.0, high=1.0
    )


def make_qfilter(cutoff: float | None, dt: float, bandwidth: float) -> QFilter | None:
    """The Q-filter of a law's ``qfilter`` option: None (auto) the default cutoff, 0 off."""
    f = default_cutoff(dt, bandwidth) if cutoff is None else cutoff
    return QFilter(f, dt) if f > 0 else None


def apply_filter(qfilter: QFilter | None, x: np.ndarray) -> np.ndarray:
    """Q x, or x when there is no filter."""
    return x if qfilter is None else qfilter(x)


def forget(u: np.ndarray, u_first: np.ndarray, gamma: float) -> np.ndarray:
    """-gamma (u - u_first): the forgetting term added to an update."""
    return -gamma * (u - u_first) if gamma else np.zeros_like(u)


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


class FilteredLaw(Protocol):
    """A law that learns a feedforward through a Q-filter and forgetting (FilterOptions)."""

    options: Any
    qfilter: QFilter | None


def forgetting_of(law: FilteredLaw) -> float:
    """The law's forgetting gamma (0 where its options have none)."""
    return float(getattr(law.options, "forgetting", 0.0) or 0.0)


def filtered_map(law: FilteredLaw, inner: Operator, inner_t: Operator) -> tuple[Operator, Operator]:
    """(1 - gamma) I + Q inner and its transpose, with the law's forgetting and Q-filter."""
    return wrap(inner, inner_t, forgetting_of(law), law.qfilter)
