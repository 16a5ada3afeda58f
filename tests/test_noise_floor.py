"""Learning laws under sensor noise end near the noise floor (Panda, --noise, 30 trials of 1 s).

The floor: computed torque on the TRUE model (model error 0), which has nothing to learn, so
its error is what the noise alone leaves. Its RMS scatters from trial to trial by more than
10 % of its mean (measured here), so a per-trial "within 10 % of the floor" cannot hold even
for the floor itself; the must-show is the mean of the last 10 trials within 1.5x the
floor's mean, and norm-optimal's noise defaults (s = 1, Q-filter on) within 1.2x.
"""

import warnings

import numpy as np
import pytest

from replearn import run
from replearn.api import build, config_of
from replearn.errors import ReplearnWarning

TRIALS = 30


def _rms(controller, **fields):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReplearnWarning)
        h = run("panda", controller=controller, noise=True, trials=TRIALS, duration=1.0, **fields)
    return np.asarray(h.series("rms_error"))


@pytest.fixture(scope="module")
def floor():
    rms = _rms("computed-torque", model_error=0.0)
    mean, scatter = float(np.mean(rms)), float(np.std(rms) / np.mean(rms))
    beyond = int(np.count_nonzero(rms > 1.1 * mean))
    print(
        f"noise floor (computed torque, true model): mean {mean:.3e}, trial-to-trial "
        f"scatter {scatter:.1%}; {beyond} of its {TRIALS} trials are beyond 1.1x its own mean"
    )
    return mean, scatter, beyond


def test_norm_optimal_gets_its_noise_defaults():
    law = build(config_of("panda", controller="norm-optimal", noise=True)).law
    assert law.options.s == 1.0 and law.options.qfilter is None
    given = build(config_of("panda", controller="norm-optimal", noise=True, gains={"s": 1e-3}))
    assert given.law.options.s == 1e-3
    assert build(config_of("panda", controller="norm-optimal")).law.options.s == 1e-5


@pytest.mark.slow
def test_the_floor_scatters_more_than_ten_percent(floor):
    _, scatter, beyond = floor
    assert scatter > 0.10  # the real limit: a per-trial 10 % rule fails on the floor itself
    assert beyond > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("controller", "within"), [("two-mode", 1.5), ("pd-feedforward", 1.5), ("norm-optimal", 1.2)]
)
def test_learning_laws_end_near_the_noise_floor(floor, controller, within):
    mean, _, _ = floor
    rms = _rms(controller)
    last = float(np.mean(rms[-10:]))
    ratio = last / mean
    print(f"{controller}: trial 1 {rms[0]:.3e}, mean of the last 10 {last:.3e} = {ratio:.2f}x")
    assert last <= within * mean
