"""The Q-filter and the forgetting factor of the model-based learning laws (norm-optimal, gradient).

A learning update u_{k+1} = u_k + du is made robust by two classical devices:

- a **Q-filter**: du is low-pass filtered before it is added, so that what the trial model
  gets wrong at high frequency (where its gain is small and the model error dominates) is
  not learned and cannot accumulate from trial to trial. Ours is zero-phase: a Butterworth
  filter (``scipy.signal.butter``) run forward and then backward in time, filtfilt's
  scheme, whose gain is |H(f)|^2 = 1 / (1 + (f / f_c)^(2 order)) with no phase lag, so a
  learned torque is not delayed. Unlike ``scipy.signal.filtfilt`` both passes start from
  rest (no edge padding, no initial conditions fitted to the first sample): the filter is
  then exactly Q = F^T F with F the causal filter's lower-triangular Toeplitz matrix,
  symmetric with eigenvalues in [0, 1] -- it never amplifies, and :mod:`replearn.check`
  can use it as its own adjoint. The price: the first and last ~1 / f_c of the increment
  are attenuated (learned over more trials there). It filters the increment, not the
  whole feedforward: the nominal inverse dynamics the law starts from is kept whole, and
  the filter costs no accuracy on what the model already gets right (a filter on the
  whole u_k would leave a floor of |1 - |H|^2| times the torque at each frequency).
- a **forgetting factor** gamma in [0, 1): u_{k+1} = u_k + Q(du) - gamma (u_k - u_1), a pull
  back towards the first trial's feedforward u_1 (the nominal inverse dynamics) that bounds
  what noise can build up, at the price of a floor of the order of gamma times the learned
  correction. 0 (off) by default.

Default cutoff (:func:`default_cutoff`): ten times the PD loop's bandwidth, where the closed
loop, which rolls off as (w_b / w)^2, has fallen to 1/100 of its static gain, so the trial
model's inverse there is mostly model error; at most a fifth of the Nyquist frequency
1 / (2 dt), so that the sampled filter keeps the shape of its analogue design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, lfilter

from replearn.errors import ReplearnError
from replearn.options import Options, number

#: the default cutoff is this many times the PD bandwidth (see the module docstring).
CUTOFF_PER_BANDWIDTH = 10.0
#: and at most this fraction of the Nyquist frequency.
CUTOFF_PER_NYQUIST = 0.2


def default_cutoff(dt: float, bandwidth: float) -> float:
    """F_c, Hz: 10 bandwidth / (2 pi), at most 0.2 / (2 dt) (module docstring)."""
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


AUTO_CUTOFF = "10 bandwidth / 2 pi, at most 0.2 Nyquist; on by default with --noise"


@dataclass(frozen=True)
class FilterOptions(Options):
    """The Q-filter and forgetting of a law that learns a feedforward (module docstring).

    Both off by default, so that the thesis's laws run as printed; ``qfilter=auto`` is the
    loop's cutoff (:func:`default_cutoff`), and :func:`replearn.api.execute` sets it when
    the run has sensor noise and the user gave no ``qfilter``.
    """

    qfilter: float = number(
        0.0,
        unit="Hz",
        help="zero-phase Q-filter cutoff on the learning update; 0 off, auto: the loop's",
        auto=AUTO_CUTOFF,
        low=0.0,
    )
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
