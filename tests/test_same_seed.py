"""Same seed, same results: nothing wall-clock goes into what a run records."""

from __future__ import annotations

import json

import replearn


def test_neural_runs_with_the_same_seed_give_the_same_results():
    def once():
        history = replearn.run(
            "two_link_ch8", controller="neural", noise=True, seed=5, trials=2, duration=0.3
        )
        return history.to_dict()

    first, second = once(), once()
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)
    assert "train_seconds" not in json.dumps(first)
