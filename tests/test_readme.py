"""The README's Python examples run as written."""

import re
from pathlib import Path

import numpy as np

from replearn.controllers import registry

README = Path(__file__).resolve().parent.parent / "README.md"


def _block(heading: str) -> str:
    text = README.read_text()
    section = text[text.index(heading) :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_adding_a_law_example_runs_and_its_law_learns(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTERED", {})  # the example's law stays in this test
    namespace: dict = {}
    exec(compile(_block("## Adding a law"), "README.md", "exec"), namespace)
    history = namespace["history"]
    rms = history.series("rms_error")
    assert history.controller == "p-type" and len(rms) == 5
    assert rms[-1] < 0.5 * rms[0]  # what the law claims: the error falls
    assert np.all(np.diff(rms) < 0)
