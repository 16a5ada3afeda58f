"""The equation index: read from the code, pointing at the lines that name each equation."""

import ast
import dataclasses
import re
from pathlib import Path

import pytest

import replearn
from replearn.cli import main
from replearn.controllers import controller_classes
from replearn.equations import Kind, build_index, contract, expand, labels_in, lookup_lines

REPO = Path(replearn.__file__).resolve().parent.parent


def _enclosing_function(path: Path, line: int) -> str:
    """The qualname of the function of ``path`` that holds ``line``, read afresh with ast."""
    best = ""

    def walk(nodes, prefix):
        nonlocal best
        for node in nodes:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
                name = prefix + node.name
                if node.lineno <= line <= node.end_lineno:
                    best = name
                walk(node.body, name + ".")

    walk(ast.parse(path.read_text()).body, "")
    return best


def test_expand_is_still_importable_from_here_and_is_the_options_one():
    from replearn.options import expand as real

    assert expand is real
    assert expand("(2.16)-(2.18)", "(2.24)") == ("(2.16)", "(2.17)", "(2.18)", "(2.24)")


def test_4_27_points_at_two_modes_update_inside_its_command(capsys):
    assert main(["equations", "4.27"]) == 0
    out = capsys.readouterr().out.splitlines()
    code = [row for row in out if row.endswith(" code") and "TwoMode.command" in row]
    assert len(code) == 1, out
    where = re.search(r"(\S+\.py):(\d+)", code[0])
    path, line = REPO / where[1], int(where[2])
    assert where[1] == "replearn/controllers/two_mode.py"
    text = path.read_text().splitlines()[line - 1]
    assert "(4.27)" in text and "self._current[i]" in text, text
    assert _enclosing_function(path, line) == "TwoMode.command"
    assert main(["equations", "(4.27)"]) == 0  # the label as the thesis writes it
    assert capsys.readouterr().out.splitlines() == out


def test_every_code_place_is_a_line_that_names_its_label_in_the_function_it_says():
    for p in build_index().places:
        if p.kind is not Kind.CODE:
            continue
        path = REPO / p.path
        text = path.read_text().splitlines()[p.line - 1]
        assert p.label in labels_in(text), (p, text)
        if p.qualname != "<module>":
            assert _enclosing_function(path, p.line) == p.qualname, p


def test_every_law_plant_and_option_declaration_is_in_the_index():
    from replearn.plants.flexible import FlexiblePlant
    from replearn.plants.rigid import RigidPlant

    index = build_index()
    laws = {(p.name, p.label) for p in index.places if p.kind is Kind.LAW}
    options = {(p.name, p.label) for p in index.places if p.kind is Kind.OPTION}
    checked = 0
    for name, cls in controller_classes().items():
        if not cls.__module__.startswith("replearn."):
            continue  # a user's registered law
        for label in cls.equations:
            assert (name, label) in laws, (name, label)
            checked += 1
        for f in dataclasses.fields(cls.Options):
            for label in expand(f.metadata["equation"]) if f.metadata.get("equation") else ():
                assert (f.name, label) in options, (name, f.name, label)
        if cls.source:
            assert [s.law for s in index.sources].count(name) == 1, name
    assert checked > 100
    plants = {(p.name, p.label) for p in index.places if p.kind is Kind.PLANT}
    assert {("RigidPlant", "(4.1)"), ("FlexiblePlant", "(6.2)")} <= plants
    assert RigidPlant.equations and FlexiblePlant.equations
    numbers = [tuple(map(int, p.label.strip("()").split("."))) for p in index.places]
    assert numbers == sorted(numbers)  # (2.3) before (2.10), (9.20) before (10.1)


def test_a_law_name_or_a_source_word_gives_the_law_and_its_class(capsys):
    assert main(["equations", "norm-optimal"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 and "Amann" in out[0]
    path, line = re.search(r"(\S+\.py):(\d+)", out[0]).groups()
    text = REPO.joinpath(path).read_text().splitlines()[int(line) - 1]
    assert text.startswith("class NormOptimal("), text
    assert [r.split()[0] for r in lookup_lines(["Owens"])] == ["gradient", "norm-optimal"]
    (two_mode,) = lookup_lines(["two-mode"])
    assert two_mode.endswith("law (4.11)-(4.27)")


@pytest.mark.parametrize(
    "query, nearest",
    [("4.99", "(4.25), (4.26), (4.27)"), ("(2.99)", "(2.38), (2.39), (2.40)")],
)
def test_an_unknown_number_is_one_line_naming_the_nearest_and_exit_2(capsys, query, nearest):
    assert main(["equations", query]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1
    assert nearest in captured.err
    assert main(["equations", "two-mod"]) == 2
    assert "two-mode" in capsys.readouterr().err


def test_labels_in_text_and_contract_are_inverse_on_runs():
    assert labels_in("u (4.24)-(4.26), and (7.20)") == ("(4.24)", "(4.25)", "(4.26)", "(7.20)")
    assert labels_in("(5.9)-(4.1)") == ("(5.9)", "(4.1)")  # not a range: its two ends
    assert contract(expand("(4.11)-(4.27)", "(7.20)", "(2.3)")) == "(2.3), (4.11)-(4.27), (7.20)"


def test_docs_equations_md_is_what_the_code_generates():
    committed = (REPO / "docs" / "equations.md").read_text()
    assert committed == build_index().markdown(), (
        "docs/equations.md is out of date: run "
        "`python -m replearn.equations --markdown > docs/equations.md`"
    )
