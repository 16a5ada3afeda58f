"""replearn reproduce ch2: every survey law on one robot, each claim computed from its run."""

import json

import pytest

from replearn.cases import case
from replearn.cases.ch2 import BAR, SURVEY_LAWS
from replearn.cli import main

#: a thesis reproduction, a notebook or a browser: run by CI, left out of `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_one_run_and_one_claim_per_law_computed_from_it():
    result = case("ch2")(trials=3)
    assert list(result.runs) == list(SURVEY_LAWS)
    for law, claim in zip(SURVEY_LAWS, result.claims, strict=True):
        rms = result.runs[law].series("rms_error")
        assert len(rms) == 3 and claim.claim.startswith(law)
        assert claim.measured["ratio"] == rms[-1] / rms[0]
        assert claim.holds == (rms[-1] / rms[0] <= BAR)


def test_the_claims_can_fail():
    result = case("ch2")(trials=1)
    assert not any(c.holds for c in result.claims)  # one trial learns nothing


def test_cli_writes_the_case_json(tmp_path):
    path = tmp_path / "ch2.json"
    assert (
        main(
            [
                "reproduce",
                "ch2",
                "--robot",
                "one_link_ch6",
                "--trials",
                "2",
                "--quiet",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    d = json.loads(path.read_text())
    assert d["case"] == "ch2" and set(d["runs"]) == set(SURVEY_LAWS)
    assert all(r["resolved"]["robot"] == "one_link_ch6" for r in d["runs"].values())
    assert len(d["claims"]) == len(SURVEY_LAWS)
