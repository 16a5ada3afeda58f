"""Case study 4.4 (`replearn reproduce ch4`): the issue's "must show", as stated.

Each robot: the two-mode law, its single-mode relative and the pure learning law, 10 trials
of 2 s, the controllers' model off by 20 % (robot.nominal(0.2)).
"""

import json

import pytest

from replearn.cases import case
from replearn.cases.ch4 import (
    PURE_LEARNING,
    SINGLE_MODE,
    TWO_MODE,
    claims,
    comparison_gains,
    reproduce,
)
from replearn.cli import main

#: a thesis reproduction, a notebook or a browser: run by CI, left out of `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", params=[None, "panda", "ur5"], ids=["two_link_ch4", "panda", "ur5"])
def result(request):
    return reproduce(request.param)


def test_ten_trials_of_the_three_controllers(result):
    assert set(result.runs) == {TWO_MODE, SINGLE_MODE, PURE_LEARNING}
    assert all(len(h) == 10 for h in result.runs.values())
    assert all(h.config.model_error == 0.2 for h in result.runs.values())


def test_two_mode_trial_10_is_at_most_5_percent_of_trial_1(result):
    e = result.runs[TWO_MODE].series("rms_error")
    assert e[9] <= 0.05 * e[0], e


def test_two_mode_trial_1_beats_the_pure_learning_law(result):
    two = result.runs[TWO_MODE].series("rms_error")[0]
    pure = result.runs[PURE_LEARNING].series("rms_error")[0]
    assert two < pure, (two, pure)


def test_two_mode_trial_10_beats_the_single_mode(result):
    two = result.runs[TWO_MODE].series("rms_error")[9]
    single = result.runs[SINGLE_MODE].series("rms_error")[9]
    assert two < single, (two, single)


def test_thesis_errors_shrink_from_the_1st_to_the_10th_operation(result):
    h = result.runs[TWO_MODE]
    for key in ("rms_error", "rms_velocity_error", "max_abs_error"):
        s = h.series(key)
        assert s[9] < s[0], (key, s)


def test_every_claim_is_reported_as_holding(result):
    assert len(result.claims) == 5
    assert all(c.holds for c in result.claims), result.report()


def test_the_claims_can_fail():
    """A 'two-mode' run that does not learn (the single mode in its place) fails (a), (c)."""
    res = reproduce(trials=3)
    fake = dict(res.runs, **{TWO_MODE: res.runs[SINGLE_MODE]})
    held = {c.claim: c.holds for c in claims(fake)}
    assert not any(v for k, v in held.items() if "5%" in k or "single-mode" in k), held
    assert any(v for k, v in held.items() if "pure learning" in k), held


def test_equal_feedback_for_the_three_controllers():
    g = comparison_gains()
    two, pure = g[TWO_MODE], g[PURE_LEARNING]
    K = [a + b for a, b in zip(two["kp"], two["kl"], strict=True)]
    assert pure["kd"] == pytest.approx(K)
    assert pure["kp"] == pytest.approx([k * lam for k, lam in zip(K, two["lam"], strict=True)])
    assert pure["start"] == "zero" and 0 < pure["beta"] < 2
    assert g[SINGLE_MODE] == two


def test_cli_reproduce_writes_the_json(tmp_path, capsys):
    assert case("ch4") is reproduce
    path = tmp_path / "ch4.json"
    assert main(["reproduce", "ch4", "--trials", "2", "--quiet", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "two-mode-single" in out and "claims:" in out
    data = json.loads(path.read_text())
    assert data["case"] == "ch4"
    assert set(data["runs"]) == {TWO_MODE, SINGLE_MODE, PURE_LEARNING}
    run = data["runs"][TWO_MODE]
    assert run["resolved"]["controller"] == TWO_MODE and run["resolved"]["robot"] == "two_link_ch4"
    assert len(run["trials"]) == 2 and "rms_error" in run["trials"][0]
    assert {"claim", "measured", "holds"} <= set(data["claims"][0])
