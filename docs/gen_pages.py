"""The site's pages that document the code, generated from the code when the site is built.

mkdocs-gen-files runs this file (``plugins: gen-files`` in mkdocs.yml) before every build;
the pages it writes exist only in the build. What it generates:

- ``guide/options.md``: every law's summary, equations, plants and options
  (``replearn controllers NAME``, from each law's ``Options.describe()``);
- the plants matrix (``replearn controllers --plants``,
  :func:`replearn.controllers.matrix.cell`), the flags' grammar
  (:mod:`replearn.scenarios.grammar`) and RunConfig's fields (``RunConfig.describe()``), put
  where a page says ``<!-- generated: NAME -->``;
- ``equations.md``: the equation index (``python -m replearn.equations --markdown``) with
  its links into the source as paths (the site holds no source files);
- ``cases/chN.md``: each thesis case's setup (its module's docstring) and the claims and
  figures measured by ``docs/measure_cases.py`` (stored in ``docs/cases/chN.json``);
- ``notebooks/*.ipynb``: the notebooks, copied in for mkdocs-jupyter to render.

Each page is a function returning Markdown, so the tests read the same text the site shows.
``python docs/gen_pages.py OUT`` writes the pages into the folder OUT instead.
"""

from __future__ import annotations

import importlib
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent

#: ``<!-- generated: NAME -->`` in a hand-written page: replaced by ``MARKERS[NAME]()``.
MARKER = re.compile(r"<!-- generated: ([a-z-]+) -->")


def _cell_text(text: str) -> str:
    return "no (see below)" if text.startswith("no: ") else text


def plant_matrix_markdown() -> str:
    """The law x plant table of ``replearn controllers --plants`` as Markdown, reasons below."""
    from replearn.controllers import controller_classes
    from replearn.controllers.matrix import PLANT_COLUMNS, cell

    heads = [c for c, _ in PLANT_COLUMNS]
    lines = ["| law | " + " | ".join(heads) + " |", "|---" * (len(heads) + 1) + "|"]
    reasons: dict[str, str] = {}
    for name in controller_classes():
        cells = []
        for _, plant in PLANT_COLUMNS:
            text = cell(name, plant)
            if text.startswith("no: "):
                reasons[name] = text[4:]
            cells.append(_cell_text(text))
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    lines.append("")
    lines.extend(f"- `{name}`: {why}." for name, why in reasons.items())
    return "\n".join(lines)


def grammar_markdown() -> str:
    """The forms of ``--constraint``, ``--wall``, ``--flexible`` and ``--tool``, from the code."""
    from replearn.scenarios import grammar

    lines = ["`--constraint SURFACE` (the end effector stays on it):", ""]
    lines += [f"- {form}" for form in grammar.SURFACE_FORMS]
    lines += ["", f"`--wall PLANE` (a compliant surface to press on): {grammar.WALL_SYNTAX}", ""]
    lines += ["`--flexible JOINTS`:", ""]
    lines += [f"- {form}" for form in grammar.FLEXIBLE_FORMS]
    lines += ["", "`--tool`:", ""]
    lines += [f"- {form}" for form in grammar.TOOL_FORMS]
    return "\n".join(_escape(line) for line in lines)


def _escape(text: str) -> str:
    """Text from the code set in Markdown: ``| * [ ]`` taken literally."""
    for char in "|*[]":
        text = text.replace(char, "\\" + char)
    return text


def options_page() -> str:
    """Every law's options, as ``replearn controllers NAME`` prints them."""
    from replearn.controllers import controller_classes

    out = [
        "# Every law's options",
        "",
        "Generated from the code (each law's `Options.describe()`) when the site is built;",
        "`replearn controllers NAME` prints the same. Options are given as",
        "`--gain NAME=VALUE` (`--gain kp=100,50` per joint) or, from Python, as",
        '`replearn.run(..., gains={"NAME": VALUE})`. The laws themselves:',
        "[the laws and the thesis](laws.md).",
        "",
    ]
    for name, cls in controller_classes().items():
        out += [f"## {name}", "", _escape(cls.summary) + ".", ""]
        if cls.equations:
            out += [f"Equations: {' '.join(cls.equations)}. "]
        plants = ", ".join(f"`{p.__name__}`" for p in cls.plants)
        out += [f"Drives natively: {plants} ([the matrix](plants.md#the-matrix)).", ""]
        rows = cls.Options.describe()
        if not rows:
            out += ["No options.", ""]
            continue
        out += [_options_table(rows), ""]
    return "\n".join(out)


def _options_table(rows: list) -> str:
    """Options (:meth:`replearn.options.Options.describe` rows) as a Markdown table."""
    out = ["| option | kind | default | unit | equation | what it is |", "|---" * 6 + "|"]
    for r in rows:
        cells = [f"`{r.name}`", r.kind, r.default, r.unit, r.equation, r.help]
        out.append("| " + " | ".join(_escape(str(c)) for c in cells) + " |")
    return "\n".join(out)


def run_config_markdown() -> str:
    """RunConfig's fields (``replearn run --help``), from ``RunConfig.describe()``."""
    from replearn.runs.config import RunConfig

    table = _options_table(RunConfig.describe())
    return table.replace("| option |", "| field |", 1).replace("| equation |", "| eq. |", 1)


def equations_page() -> str:
    """The equation index, its links to source files turned into paths."""
    from replearn.equations import build_index

    text = build_index().markdown()
    return re.sub(r"\[([^\]]+)\]\(\.\./[^)]+\)", r"`\1`", text)


def _figure(value: object) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} = {_figure(v)}" for k, v in value.items())
    if isinstance(value, list):
        return ", ".join(_figure(v) for v in value)
    return str(value)


def measured_cases() -> dict[str, dict]:
    """The stored measurements of the cases, by case name (``docs/cases/chN.json``)."""
    files = sorted((DOCS / "cases").glob("ch*.json"), key=lambda p: int(p.stem[2:]))
    return {p.stem: json.loads(p.read_text()) for p in files}


def case_page(name: str, data: dict) -> str:
    """One thesis case: its setup and choices, then each claim beside what was measured."""
    module = importlib.import_module(f"replearn.cases.{name}")
    doc = (module.__doc__ or "").strip()
    title, _, body = doc.partition("\n")
    held = sum(c["holds"] for c in data["claims"])
    out = [
        f"# {name}: {title.rstrip('.')}",
        "",
        body.strip(),
        "",
        "## Claims and what was measured",
        "",
        f"`{data['command']}` (replearn {data['replearn']}, {data['seconds']:g} s on the",
        f"project's 2-core machine): {held} of {len(data['claims'])} claims hold. The case is",
        f"`replearn/cases/{name}.py`; its figures are stored in `docs/cases/{name}.json` by",
        f"`python docs/measure_cases.py {name}`.",
        "",
        "| claim | measured | holds |",
        "|---|---|---|",
    ]
    for c in data["claims"]:
        mark = "yes" if c["holds"] else "**no**"
        out.append(f"| {_escape(c['claim'])} | {_escape(_figure(c['measured']))} | {mark} |")
    if data["notes"]:
        out += ["", "Notes:", ""] + [f"- {_escape(n)}" for n in data["notes"]]
    runs = data["rms_error"]
    if runs:
        longest = max(len(s) for s in runs.values())
        out += ["", "## RMS error per trial (rad)", ""]
        out += ["| trial | " + " | ".join(f"`{n}`" for n in runs) + " |"]
        out += ["|---" * (len(runs) + 1) + "|"]
        for k in range(longest):
            cells = [f"{s[k]:.3e}" if k < len(s) else "" for s in runs.values()]
            out.append(f"| {k + 1} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


#: generated blocks of hand-written pages.
MARKERS: dict[str, Callable[[], str]] = {
    "plant-matrix": plant_matrix_markdown,
    "grammar": grammar_markdown,
    "run-config": run_config_markdown,
}


def fill_markers(text: str) -> str:
    """A hand-written page with each ``<!-- generated: NAME -->`` replaced by its block."""
    return MARKER.sub(lambda m: MARKERS[m.group(1)](), text)


def pages() -> dict[str, str]:
    """Every generated page (path in the site -> Markdown); notebooks are copied separately."""
    out = {"guide/options.md": options_page(), "equations.md": equations_page()}
    for path in sorted(DOCS.rglob("*.md")):
        text = path.read_text()
        if MARKER.search(text):
            out[path.relative_to(DOCS).as_posix()] = fill_markers(text)
    for name, data in measured_cases().items():
        out[f"cases/{name}.md"] = case_page(name, data)
    return out


def notebooks() -> list[Path]:
    """The notebooks the site renders: every one in notebooks/."""
    return sorted((ROOT / "notebooks").glob("*.ipynb"))


def write_with(opener: Callable[..., object]) -> None:
    """Write every page and notebook through ``opener(path, mode)`` (a site or a folder)."""
    for path, text in pages().items():
        with opener(path, "w") as f:  # type: ignore[attr-defined]
            f.write(text)
    for nb in notebooks():
        with opener(f"notebooks/{nb.name}", "w") as f:  # type: ignore[attr-defined]
            f.write(nb.read_text())


def _folder_opener(root: Path) -> Callable[..., object]:
    def opener(path: str, mode: str) -> object:
        target = root / path
        target.parent.mkdir(parents=True, exist_ok=True)
        return open(target, mode)

    return opener


if __name__ == "<run_path>":  # run by mkdocs-gen-files
    import mkdocs_gen_files

    write_with(mkdocs_gen_files.open)
elif __name__ == "__main__":
    write_with(_folder_opener(Path(sys.argv[1] if len(sys.argv) > 1 else "site-pages")))
