"""The documentation site's pages: their code runs, and what they say of the code is the code's.

The build itself (`mkdocs build --strict`) runs in .ci/run after the tests.
"""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import replearn
from replearn.controllers import controller_classes, registry
from replearn.controllers.matrix import PLANT_COLUMNS, cell

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PLANTS = [c for c, _ in PLANT_COLUMNS]


def _gen_pages():
    spec = importlib.util.spec_from_file_location("gen_pages", DOCS / "gen_pages.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _section(path: Path, heading: str) -> str:
    text = path.read_text()
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end > 0 else None]


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


# -- the code on the pages runs ---------------------------------------------------------------


def test_the_adding_a_law_example_runs_and_its_law_learns(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTERED", {})  # the example's law stays in this test
    namespace: dict = {}
    (block,) = _python_blocks((DOCS / "guide" / "adding-a-law.md").read_text())
    exec(compile(block, "adding-a-law.md", "exec"), namespace)
    history = namespace["history"]
    rms = history.series("rms_error")
    assert history.controller == "p-type" and len(rms) == 5
    assert rms[-1] < 0.5 * rms[0]  # what the law claims: the error falls
    assert np.all(np.diff(rms) < 0)


def test_getting_started_writes_a_urdf_and_a_motion_that_learn(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    page = DOCS / "getting-started.md"
    for heading in ("## Your first URDF", "## Your first motion"):
        for block in _python_blocks(_section(page, heading)):
            exec(compile(block, page.name, "exec"), {})
    robot = replearn.load_robot("my_arm.urdf")
    assert robot.dof == 3 and robot.joint_names == ["joint1", "joint2", "joint3"]
    history = replearn.run("my_arm.urdf", motion="my_motion.csv", trials=3)
    assert history.duration == pytest.approx(2.0)
    rms = history.series("rms_error")
    assert rms[-1] < 0.5 * rms[0]  # the page's claim: the arm learns its motion


# -- what the pages say of the code is the code's ---------------------------------------------


def _normal(text: str) -> str:
    """A matrix cell compared by what it says: 'no' with or without its reason."""
    text = text.strip().strip("`")
    return "no" if text == "no" or text.startswith(("no:", "no (")) else text


def hand_written_matrices(text: str) -> list[list[list[str]]]:
    """Every law x plant table in a Markdown text: rows of cells, the header first.

    A table is a header line naming 'law' and the four plants (as a Markdown table or as
    the columns `replearn controllers --plants` prints), then its rows up to a blank line.
    """
    tables = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        words = [w for w in re.split(r"\s*\|\s*|\s{2,}", line.strip()) if w]
        if words[:1] != ["law"] or words[1:5] != PLANTS:
            continue
        rows = []
        for row in lines[i + 1 :]:
            if not row.strip():
                break
            if set(row.strip()) <= set("|-: "):
                continue
            rows.append([w for w in re.split(r"\s*\|\s*|\s{2,}", row.strip()) if w])
        tables.append(rows)
    return tables


def matrix_differences(rows: list[list[str]]) -> list[str]:
    """What a hand-written matrix says that `replearn controllers --plants` does not."""
    laws = controller_classes()
    wrong, seen = [], set()
    for cells in rows:
        name = cells[0].strip("`")
        if name not in laws:
            wrong.append(f"row '{cells[0]}' names no law (one row per law, by its name)")
            continue
        seen.add(name)
        if len(cells) != 1 + len(PLANTS):
            wrong.append(f"row '{name}' has {len(cells) - 1} cells, not one per plant")
            continue
        for (plant_name, plant), said in zip(PLANT_COLUMNS, cells[1:], strict=True):
            code = cell(name, plant)
            if _normal(said) != _normal(code):
                wrong.append(f"{name} on {plant_name}: the page says '{said}', the code '{code}'")
    wrong += [f"no row for '{name}'" for name in laws if name not in seen]
    return wrong


DOC_FILES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


@pytest.mark.parametrize("path", DOC_FILES, ids=[p.relative_to(ROOT).as_posix() for p in DOC_FILES])
def test_a_hand_written_plants_matrix_says_what_the_code_says(path):
    for rows in hand_written_matrices(path.read_text()):
        assert not matrix_differences(rows), f"{path.name}: {matrix_differences(rows)}"


def test_the_matrix_check_finds_a_wrong_cell_and_a_missing_law():
    rows = hand_written_matrices(_gen_pages().plant_matrix_markdown())[0]
    assert len(rows) == len(controller_classes()) and not matrix_differences(rows)
    high_gain = next(r for r in rows if r[0] == "`high-gain`")
    high_gain[4] = "runs (projection)"  # what the README said before the site
    rows = [r for r in rows if r[0] != "`gradient`"]  # the row the README lacked
    found = matrix_differences(rows)
    assert any(f.startswith("high-gain on wall") for f in found)
    assert "no row for 'gradient'" in found


def test_the_sites_plants_matrix_is_generated_from_the_code():
    pages = _gen_pages().pages()
    plants = pages["guide/plants.md"]
    assert "<!-- generated" not in plants
    (rows,) = hand_written_matrices(plants)
    assert not matrix_differences(rows)
    assert "<!-- generated: plant-matrix -->" in (DOCS / "guide" / "plants.md").read_text()


def test_every_laws_options_are_on_the_options_page():
    page = _gen_pages().options_page()
    for name, cls in controller_classes().items():
        section = page[page.index(f"\n## {name}\n") :].split("\n## ", 2)[1]
        for row in cls.Options.describe():
            assert f"| `{row.name}` | " in section, (name, row.name)


def test_each_case_page_carries_every_claim_measured():
    gen = _gen_pages()
    measured = gen.measured_cases()
    from replearn.cases import case_names

    assert sorted(measured) == sorted(case_names())  # python docs/measure_cases.py
    for name, data in measured.items():
        page = gen.case_page(name, data)
        assert page.count("| yes |") + page.count("| **no** |") == len(data["claims"])


def test_the_site_nav_names_every_page():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = set(_gen_pages().pages()) | {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    pages |= {f"notebooks/{p.name}" for p in (ROOT / "notebooks").glob("*.ipynb")}
    missing = [p for p in sorted(pages) if f" {p}\n" not in nav and f"- {p}\n" not in nav]
    assert not missing


def _text_blocks(text: str) -> list[str]:
    return re.findall(r"```text\n(.*?)```", text, re.S)


def test_getting_started_shows_what_run_prints(tmp_path, monkeypatch, capsys):
    """The output shown in getting-started is what the command it names prints."""
    from replearn.cli import main

    (block,) = _text_blocks((DOCS / "getting-started.md").read_text())
    monkeypatch.chdir(tmp_path)
    argv = "run two_link_ch4 --trials 3 --duration 1 --json run.json --save-memory mem.npz"
    assert main([*argv.split(), "--quiet"]) == 0
    assert capsys.readouterr().out.splitlines() == block.strip().splitlines()


def test_the_check_lines_shown_are_what_run_prints(capsys):
    """The convergence guide's check lines, one per verdict, are the ones replearn prints."""
    from replearn.cli import main

    block, robust = _text_blocks((DOCS / "guide" / "convergence.md").read_text())
    for shown in block.strip().splitlines():
        law = shown.split()[1]
        extra = {"arimoto-d": ["--gain", "gamma=3.5"]}.get(law, [])
        if law == "two-mode" and "slowly" in shown:
            extra = ["--gain", "qfilter=0"]
        argv = ["run", "two_link_ch4", "--duration", "1", "--trials", "1", "--controller", law]
        main([*argv, *extra, "--quiet"])
        assert capsys.readouterr().out.splitlines()[0] == shown
    # the robust line of `replearn check`, as the guide names it
    argv = ["check", "two_link_ch4", "--controller", "arimoto-pd", "--gain", "gamma=1"]
    assert main(argv) == 0
    assert capsys.readouterr().out.splitlines()[-1] == robust.strip()
