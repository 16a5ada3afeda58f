"""Case study 6.4 (`replearn reproduce ch6`): the thesis's link, the flexible two-link arm and
the flexible Panda, 5 trials with the adaptive law's estimates carried over."""

import dataclasses
import json

import numpy as np
import pytest

from replearn.cases import case
from replearn.cases.ch6 import (
    ADAPTIVE,
    BOUND_FACTOR,
    DEFLECTED,
    KNOWN,
    PRECISION,
    SINGULAR,
    TRUE,
    TRUE_START,
    ch6_motion,
    link_claims,
    link_estimates,
    reproduce,
)
from replearn.cli import main
from replearn.controllers.flexible_adaptive import FlexibleAdaptive
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot

#: a thesis reproduction, a notebook or a browser: run by CI, left out of `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result():
    return reproduce()


def _claim(result, text):
    found = [c for c in result.claims if text in c.claim]
    assert len(found) == 1, [c.claim for c in result.claims]
    return found[0]


def test_runs_and_json_shape(result):
    data = result.to_dict()
    assert data["case"] == "ch6" and set(data) >= {"case", "runs", "claims"}
    assert set(result.runs) == {
        ADAPTIVE,
        KNOWN,
        SINGULAR,
        TRUE_START,
        DEFLECTED,
        "two_link_ch10 adaptive",
        "panda adaptive",
    }
    for name in (ADAPTIVE, DEFLECTED, "two_link_ch10 adaptive", "panda adaptive"):
        assert len(result.runs[name]) == 5
    entry = data["runs"][ADAPTIVE]["trials"][0]
    for key in ("estimate_I", "estimate_MgL", "estimate_J", "estimate_K", "max_motor_error"):
        assert np.isfinite(entry[key])
    json.dumps(data)


def test_motion_is_the_quintic_held_and_shifted():
    m = ch6_motion()
    assert m.t[-1] == pytest.approx(2.5) and m.dt == pytest.approx(1e-3)
    assert m.q[0, 0] == pytest.approx(-np.pi / 2) and m.q[-1, 0] == pytest.approx(1 - np.pi / 2)
    i2 = int(round(2.0 / m.dt))
    assert np.allclose(m.v[i2:], 0) and np.allclose(m.a[i2:], 0)
    # the same gravity torque as the thesis's MgL sin q1 with q1 = q + pi/2
    link = load_robot("one_link_ch6")
    for q1 in (0.3, 1.0):
        assert link.gravity(np.array([q1 - np.pi / 2]))[0] == pytest.approx(
            TRUE["MgL"] * np.sin(q1)
        )


def test_link_tracks_closely_and_the_motor_keeps_larger_errors(result):
    """The thesis's figs. 6.1-6.4, trial 1 (its single run)."""
    t = result.runs[ADAPTIVE][0]
    e, ev = np.abs(t.error).max(), np.abs(t.velocity_error).max()
    e2 = np.abs(t.motor_q - t.desired.q).max()
    e2v = np.abs(t.motor_v - t.desired.v).max()
    assert e <= PRECISION * np.ptp(t.desired.q) and ev <= PRECISION * np.abs(t.desired.v).max()
    assert e2 > e and e2v > ev
    assert _claim(result, "high precision").holds and _claim(result, "motor keeps").holds


def test_estimates_stay_bounded_and_are_kept_over_time(result):
    """Figs. 6.5-6.8: I, MgL, J, K over trial 1, one value per sample."""
    t = result.runs[ADAPTIVE][0]
    est = link_estimates(t)
    for name, series in est.items():
        assert series.shape == (t.t.size,)
        assert (
            TRUE[name] / BOUND_FACTOR <= series.min() and series.max() <= BOUND_FACTOR * TRUE[name]
        )
        assert result.runs[ADAPTIVE].summaries[0].figures[f"estimate_{name}"] == series[-1]
    # the run starts from the thesis's table
    assert [est[k][0] for k in ("I", "MgL", "J", "K")] == pytest.approx([0.025, 0.6, 0.005, 60])
    assert _claim(result, "stay bounded over the run").holds


def test_known_parameter_law_leaves_the_link_hanging_on_the_spring(result):
    """Theorem 6.1's claim, measured: the motor reaches q_d and the link stays short by the
    spring's static deflection g(q)/K, so the claim is reported as not holding."""
    t = result.runs[KNOWN][0]
    link = load_robot("one_link_ch6")
    sag = link.gravity(t.desired.q[-1])[0] / TRUE["K"]
    assert t.error[-1, 0] == pytest.approx(-sag, rel=0.05)
    assert abs(t.motor_q[-1, 0] - t.desired.q[-1, 0]) < 0.05 * sag
    assert not _claim(result, "Theorem 6.1").holds


def test_singular_law_breaks_down(result):
    t = result.runs[SINGULAR][0]
    assert t.saturated_steps > 0.1 * t.u.shape[0]
    assert _claim(result, "Case 1").holds


def test_carried_estimates_lower_the_error_on_the_flexible_two_link_arm(result):
    """The issue's "must show" on the two-link arm: trial 5 below trial 1 (RMS link error)."""
    e = result.runs["two_link_ch10 adaptive"].series("rms_error")
    assert e[-1] < e[0], e
    assert _claim(result, "falls across trials on two_link_ch10").holds


def test_carried_estimates_on_the_ch6_link_are_reported_as_measured(result):
    """On the ch. 6 link the carried estimates drift and the error grows (see the report);
    the claim says so, from the series."""
    e = result.runs[ADAPTIVE].series("rms_error")
    claim = _claim(result, "falls across trials on the ch. 6 link (RMS")
    assert claim.measured["RMS e per trial, rad"] == e
    assert claim.holds == (e[-1] < e[0])
    summaries = [s.figures for s in result.runs[ADAPTIVE].summaries]
    assert [s["estimates_carried"] for s in summaries] == [False] + [True] * 4


def test_the_deflected_motor_target_makes_carried_estimates_lower_the_error(result):
    """Our fix of the motor loop's target: the issue's "must show" on the ch. 6 link."""
    thesis = result.runs[ADAPTIVE].series("rms_error")
    ours = result.runs[DEFLECTED].series("rms_error")
    assert ours[-1] < 0.5 * ours[0] and thesis[-1] > thesis[0]
    claim = _claim(result, "falls across trials on the ch. 6 link with the motor loop")
    assert claim.holds and claim.measured["RMS e per trial, rad"] == ours
    end = result.runs[DEFLECTED].summaries[-1].figures
    assert 45 < end["estimate_K"] < 55  # the true K is 50; the thesis's law drifts to 17
    assert 0.7 < end["estimate_MgL"] < 0.95  # the true MgL is 0.8


def test_motor_reference_is_checked():
    with pytest.raises(ReplearnError, match="motor_reference is one of 'link', 'deflected'"):
        FlexibleAdaptive(motor_reference="motor")


def test_claims_can_fail(result):
    """The singular law's run in the adaptive law's place fails the thesis's statements."""
    singular = result.runs[SINGULAR]
    record = dataclasses.replace(
        result.runs[ADAPTIVE][0].record, figures=singular[0].record.figures
    )  # the singular law's trial with the adaptive law's estimates
    trial = dataclasses.replace(singular[0], record=record)
    fake = dict(result.runs, **{ADAPTIVE: dataclasses.replace(singular, trials=[trial])})
    held = {c.claim: c.holds for c in link_claims(fake)}
    assert not next(v for k, v in held.items() if "high precision" in k)


def test_reproduce_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "ch6.json"
    assert case("ch6") is reproduce
    code = main(
        ["reproduce", "ch6", "--robot", "two_link_ch4", "--trials", "2", "--json", str(out)]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert list(data["runs"]) == ["two_link_ch4 adaptive"] and len(data["claims"]) == 2
    assert "claims:" in capsys.readouterr().out
