"""Case study 8.4 (`replearn reproduce ch8`): the issue's "must show", as stated.

The thesis case (true two_link_ch8, model two_link_ch8_nominal, network 6-25-35-2, motion
(8.11), 9 trials), with a 10 % payload change and with 5 % / 10 % measurement noise, and the
same three runs on the Panda.
"""

import json
from dataclasses import replace

import pytest

from replearn.cases import case
from replearn.cases.ch8 import FALL_FACTOR, FLOOR_FACTOR, arm, claims, noise_floor, reproduce
from replearn.cli import main

#: a thesis reproduction, a notebook or a browser: run by CI, left out of `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result():
    return reproduce()


@pytest.fixture(scope="module", params=["thesis", "panda"])
def label(request):
    return request.param


def test_runs_of_the_case(result):
    assert list(result.runs) == [
        f"{r}{v}" for r in ("thesis", "panda") for v in ("", "+payload", "+noise")
    ]
    assert all(len(h) == 9 for h in result.runs.values())
    thesis = result.runs["thesis"]
    assert thesis.robot == "two_link_ch8" and thesis.resolved.model == "two_link_ch8_nominal"
    assert thesis.resolved.trajectory == "ch8"
    assert result.runs["panda"].resolved.trajectory == "default"


def test_thesis_abs_sum_error_falls_at_least_tenfold_by_trial_9(result):
    e = result.runs["thesis"].series("abs_sum_error")
    assert e[8] * FALL_FACTOR <= e[0], e


def test_abs_sum_errors_fall(result, label):
    h = result.runs[label]
    for key in ("abs_sum_error", "abs_sum_velocity_error"):
        s = h.series(key)
        assert s[-1] < s[0], (key, s)
    assert h.series("abs_sum_error")[-1] * FALL_FACTOR <= h.series("abs_sum_error")[0]


def test_feedback_share_falls_across_trials(result, label):
    share = result.runs[label].series("feedback_share")
    assert max(share[1:]) < share[0], share
    assert share[-1] < 0.2 * share[0], share


def test_still_improves_with_the_payload_change(result, label):
    h = result.runs[label + "+payload"]
    changes = h.series("payload_change_kg")
    assert changes[0] == 0 and all(c != 0 for c in changes[1:])
    e = h.series("abs_sum_error")
    assert e[-1] < 0.5 * e[0], e
    assert min(e[1:]) < 0.2 * e[0], e


def test_still_improves_with_measurement_noise(result, label):
    h = result.runs[label + "+noise"]
    assert h.annotations["noise"]
    assert (h[0].q_measured != h[0].q).any()
    e = h.series("abs_sum_error")
    assert e[-1] < e[0], e


def test_with_noise_it_reaches_the_floor_of_its_pd(result, label):
    floor = noise_floor(arm(None if label == "thesis" else "panda"))
    last = result.runs[label + "+noise"].series("abs_sum_error")[-1]
    assert last <= FLOOR_FACTOR * floor["abs_sum_error"], (last, floor)


def test_every_claim_holds_and_is_computed(result):
    assert len(result.claims) == 12
    assert all(c.holds for c in result.claims), result.report()
    # The claims are computed: the same runs played backwards (errors growing) fail them.
    backwards = {
        name: replace(h, summaries=list(reversed(h.summaries))) for name, h in result.runs.items()
    }
    floor = {"abs_sum_error": 1e-9}
    failed = [c for c in claims("thesis", backwards, floor) if not c.holds]
    assert len(failed) == 6, [c.claim for c in failed]


def test_report_shows_the_abs_sums_and_the_claims(result):
    text = result.report()
    assert text.startswith("case ch8: abs_sum_error per trial")
    assert "fig. 8.13" in text and "holds" in text


def test_command_line_json_has_the_case_shape(tmp_path, capsys):
    out = tmp_path / "ch8.json"
    assert case("ch8") is reproduce
    code = main(
        ["reproduce", "ch8", "--robot", "ur5", "--trials", "3", "--quiet", "--json", str(out)]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"case", "runs", "claims"} and data["case"] == "ch8"
    assert set(data["runs"]) == {"ur5", "ur5+payload", "ur5+noise"}
    assert all(len(r["trials"]) == 3 for r in data["runs"].values())
    assert "train_nmse" in data["runs"]["ur5"]["trials"][1]
