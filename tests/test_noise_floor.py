"""Learning laws under sensor noise end near the noise floor and do not rise (Panda, --noise).

The noise model (:class:`replearn.simulate.MeasurementNoise`): white Gaussian noise on every
sample of the measured q and q', its standard deviation per joint 5 % of the RMS of q_d
(10 % of that of q_d') over the trial; one generator per run, seeded by ``seed``, drawing the
same count per trial, so trial k of two runs with the same seed and trial length sees the
same noise samples (paired realisations), whatever the law.

The floor (``benchmarks/bench_noise_floor.py``, :func:`floor_rms`): the PD the laws run plus
the TRUE robot's inverse dynamics along q_d, nothing learned, under the same noise. (Computed
torque on the true model is no floor: M(q) and C(q, q') q' taken at the noisy state pass
the noise on, its error is 2.2-2.6x this floor's.)

Measured (30 trials, seed 0; "rise" is the mean of law_k / floor_k over trials 21-30 over
that over trials 11-20):

==============  ============  ============  ============  ==============  =====
8 s trials      mean10/floor  max10/best30  max10/best10  paired max/min  rise
==============  ============  ============  ============  ==============  =====
floor           1             1.29          1.21          1               1
two-mode        1.48          1.24          1.14          1.11            1.00
pd-feedforward  1.10          1.20          1.17          1.10            0.98
norm-optimal    1.05          1.27          1.23          1.11            0.98
==============  ============  ============  ============  ==============  =====

At 1 s: floor 1.70 / 1.44 (max10 over best30 / best10); two-mode 1.48x the floor, 1.54,
1.48, paired 1.38; pd-feedforward 1.27x, 1.37, 1.37, paired 1.43 (still converging);
norm-optimal 1.14x, 1.88, 1.55, paired 1.35 (benchmarks/bench_noise_floor.py 1 8).

A per-trial "never more than 10 % above the best trial over the last 10" cannot be shown on
one run of trials this short: the per-trial RMS of a noise-driven error is a random
variable whose scatter falls like 1/sqrt(trial length), and the floor's own is 19 %, 13 %,
10 %, 6.5 %, 4.6 %, 3.4 % at 1, 2, 4, 8, 16, 32 s; 10 trials stay within 10 % of the best of
30 with 93 % odds only at a scatter of 2 %, so at ~90 s trials for the floor itself (and as
long for each law; norm-optimal's learning costs ~0.35 s per trial-second). What is checked
here is what the rule is for: that no law rises (its memory taking in noise trial after
trial), on the paired ratio law_k / floor_k, which cancels most of the common noise, and
that each ends within 1.5x of the floor. pd-feedforward at its old noise default (beta 0.9)
rose: paired ratio 1.43 over trials 11-20, 1.57 over 21-30 at 8 s (rise 1.10), its mean of
the last 10 at 1.56x (hence beta 0.5 with --noise, :class:`PDFeedforwardOptions`).
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from replearn.api import build, config_of

_spec = importlib.util.spec_from_file_location(
    "bench_noise_floor", Path(__file__).parents[1] / "benchmarks" / "bench_noise_floor.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

#: trial length, s: the longest at which the three laws and the floor fit in ~3 min.
DURATION = 8.0
TRIALS = 30


@functools.cache
def floor():
    rms = bench.floor_rms(DURATION, TRIALS)
    print(f"floor: mean {rms.mean():.3e}, scatter {rms.std(ddof=1) / rms.mean():.1%}")
    return rms


@functools.cache
def law(controller):
    rms = bench.law_rms(controller, DURATION, TRIALS)
    f = bench.figures(rms, floor())
    print(f"{controller}: " + ", ".join(f"{k} {v:.3f}" for k, v in f.items()))
    return f


def test_laws_get_their_noise_defaults():
    norm = build(config_of("panda", controller="norm-optimal", noise=True)).law
    assert norm.options.s == 1.0 and norm.options.qfilter is None
    given = build(config_of("panda", controller="norm-optimal", noise=True, gains={"s": 1e-3}))
    assert given.law.options.s == 1e-3
    assert build(config_of("panda", controller="norm-optimal")).law.options.s == 1e-5
    pd = build(config_of("panda", controller="pd-feedforward", noise=True)).law
    assert pd.options.beta == 0.5 and pd.options.qfilter is None
    given = build(config_of("panda", controller="pd-feedforward", noise=True, gains={"beta": 0.9}))
    assert given.law.options.beta == 0.9
    assert build(config_of("panda", controller="pd-feedforward")).law.options.beta == 0.9


def test_the_floor_pairs_with_a_law_run():
    """Same seed and length: the floor's trial k and a law's see the same noise samples."""
    a, b = bench.floor_rms(0.2, 3), bench.floor_rms(0.2, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, bench.floor_rms(0.2, 3, seed=1))


@pytest.mark.slow
def test_the_floor_itself_breaks_a_per_trial_ten_percent_rule():
    f = bench.figures(floor(), floor())
    assert f["max10/best30"] > 1.1  # measured 1.29: per trial, the rule fails on the floor


@pytest.mark.slow
@pytest.mark.parametrize("controller", bench.LAWS)
def test_no_law_rises_over_the_floor(controller):
    assert law(controller)["rise"] <= 1.05  # measured 0.98-1.00; beta 0.9 pd-feedforward 1.10


@pytest.mark.slow
@pytest.mark.parametrize(
    ("controller", "within"), [("two-mode", 1.5), ("pd-feedforward", 1.5), ("norm-optimal", 1.2)]
)
def test_learning_laws_end_near_the_noise_floor(controller, within):
    assert law(controller)["mean10/floor"] <= within
