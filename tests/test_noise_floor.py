"""Learning laws under sensor noise end near the noise floor and do not rise (Panda, --noise).

The noise model, the floor, the measured tables and why a per-trial "within 10 % of the best"
rule needs ~90 s trials: docs/readings.md (replearn.controllers.qfilter, "Noise floor").
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from replearn.runs.api import build, config_of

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
