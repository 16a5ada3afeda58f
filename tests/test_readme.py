"""The README is the front door: short, the two commands first, its Python running as written.

The guide's examples moved to the site's pages (docs/); tests/test_docs.py runs them.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

INSTALL = "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && replearn"
TESTS = (
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && ruff check .'
    " && pytest"
)


def _bash_blocks(text: str) -> list[str]:
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", text, re.S)]


def test_the_readme_is_a_front_door_of_at_most_300_lines():
    assert len(README.read_text().splitlines()) <= 300


def test_the_two_commands_come_first_and_ci_runs_the_second():
    first, second = _bash_blocks(README.read_text())[:2]
    assert (first, second) == (INSTALL, TESTS)
    ci = (ROOT / ".ci" / "run").read_text().replace("pip install -q ", "pip install ")
    assert TESTS in ci  # CI runs the README's test command (quietly)


def test_the_readmes_python_runs(monkeypatch):
    import replearn

    calls = []
    monkeypatch.setattr(replearn, "run", lambda *a, **k: calls.append((a, k)) or _Table())
    for block in re.findall(r"```python\n(.*?)```", README.read_text(), re.S):
        exec(compile(block, "README.md", "exec"), {})
    ((args, kwargs),) = calls
    # the options it shows are those of a real run (checked without running 10 Panda trials)
    from replearn.runs.api import config_of

    assert config_of(*args, **kwargs).trials == 10


class _Table:
    def table(self) -> str:
        return ""
