"""Where the code implements each thesis equation: the reverse index of the labels it declares.

Read from what the code already says, never written by hand: each law's ``equations`` and
``source`` (:func:`replearn.controllers.controller_classes`), each plant's ``equations``
(the classes of ``replearn/plants/``), each law option's ``equation`` (the fields of
``cls.Options``), and the code itself: comments on code lines and the summary line of a
function's docstring that name a label, ranges such as "(4.11)-(4.27)" expanded by
:func:`expand`. Only this package's laws are indexed (a user's registered law is not).

``replearn equations [NUMBER ...]`` prints it; docs/equations.md is it in Markdown
(``python -m replearn.equations --markdown > docs/equations.md``).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import difflib
import enum
import functools
import importlib
import inspect
import io
import pkgutil
import re
import sys
import tokenize
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from replearn.errors import ReplearnError
from replearn.options import expand

PACKAGE = Path(__file__).resolve().parent
#: a label or a range of labels written in text: "(4.27)", "(4.11)-(4.27)".
_LABELS = re.compile(r"\((\d+)\.(\d+)\)(?:\s*[-\u2013]\s*\((\d+)\.(\d+)\))?")
#: what ``replearn equations`` takes as a number: 4.27 or (4.27).
_QUERY = re.compile(r"\(?\s*(\d+)\.(\d+)\s*\)?")
_CODE_TOKENS = frozenset(
    set(tokenize.tok_name)
    - {
        tokenize.COMMENT,
        tokenize.NL,
        tokenize.NEWLINE,
        tokenize.INDENT,
        tokenize.DEDENT,
        tokenize.ENDMARKER,
        tokenize.ENCODING,
    }
)


class Kind(enum.Enum):
    """What a place that names an equation is."""

    LAW = "law"  #: a controller's ``equations``
    PLANT = "plant"  #: a plant's ``equations``
    OPTION = "option"  #: a law option's ``equation``
    CODE = "code"  #: a comment on a code line, or a function's docstring summary


_KIND_ORDER = {k: i for i, k in enumerate(Kind)}


@dataclass(frozen=True)
class Place:
    """One place in the code that implements (or is) a thesis equation."""

    #: the equation, "(4.27)".
    label: str
    kind: Kind
    #: the law's name ("two-mode"), the plant's class, the option's name; "" for code.
    name: str
    #: the enclosing class or function, "TwoMode.command" ("<module>" at the top level).
    qualname: str
    #: the file, relative to the repository: "replearn/controllers/two_mode.py".
    path: str
    #: the line (1-based) of the class, the field, the comment or the docstring summary.
    line: int

    @property
    def where(self) -> str:
        """``path:line``."""
        return f"{self.path}:{self.line}"

    def columns(self) -> tuple[str, str, str, str]:
        """The place as a row of ``replearn equations``: label, where, in, what."""
        name = f" {self.name}" if self.name and self.name != self.qualname else ""
        return self.label, self.where, self.qualname, f"{self.kind.value}{name}"


@dataclass(frozen=True)
class Source:
    """A law that comes from the literature, not the thesis (``Controller.source``)."""

    #: the law's name, "norm-optimal".
    law: str
    #: the reference, as the law gives it.
    citation: str
    #: the law's class.
    qualname: str
    path: str
    line: int

    @property
    def where(self) -> str:
        """``path:line``."""
        return f"{self.path}:{self.line}"

    def columns(self) -> tuple[str, str, str, str]:
        """The source as a row of ``replearn equations``: law, where, in, the reference."""
        return self.law, self.where, self.qualname, f"source {self.citation}"


@dataclass(frozen=True)
class Index:
    """Every place that names an equation, sorted by number; the laws' literature sources."""

    places: tuple[Place, ...]
    sources: tuple[Source, ...]

    @property
    def labels(self) -> tuple[str, ...]:
        """The equations that some place names, in numerical order."""
        return tuple(dict.fromkeys(p.label for p in self.places))

    def of(self, label: str) -> tuple[Place, ...]:
        """The places of one equation, "(4.27)" (none if no code names it)."""
        return tuple(p for p in self.places if p.label == label)

    def lookup(self, query: str) -> tuple[Place | Source, ...]:
        """What ``replearn equations QUERY`` prints: an equation's places, or a law's.

        ``query`` is an equation number (``4.27`` or ``(4.27)``), a law's name (its source
        or its equations, and its class) or a word of a source ("Amann").

        Raises:
            ReplearnError: no place names that equation, or no law or source matches, with
                the nearest labels or names.
        """
        text = query.strip()
        number = _QUERY.fullmatch(text)
        if number:
            label = f"({int(number[1])}.{int(number[2])})"
            found = self.of(label)
            if not found:
                near = ", ".join(self.nearest(label))
                raise ReplearnError(
                    f"no code names {label}; the nearest: {near} "
                    "(`replearn equations` lists them all)."
                )
            return found
        laws = [p for p in self.places if p.kind is Kind.LAW and p.name == text]
        sources = [s for s in self.sources if s.law == text]
        if not laws and not sources and len(text) >= 3:
            sources = [s for s in self.sources if text.lower() in s.citation.lower()]
        if laws or sources:
            return (*sources, *laws)
        names = sorted({p.name for p in self.places if p.kind is Kind.LAW} | {
            s.law for s in self.sources})  # fmt: skip
        close = difflib.get_close_matches(text, names, n=3)
        hint = f"did you mean {', '.join(close)}? " if close else ""
        raise ReplearnError(
            f"'{query}' is no equation number (e.g. 4.27), law or source word; {hint}"
            "`replearn controllers` lists the laws."
        )

    def nearest(self, label: str, count: int = 3) -> tuple[str, ...]:
        """The ``count`` known labels closest to ``label`` (same chapter first), in order."""
        c, n = _number(label)
        ranked = sorted(self.labels, key=lambda k: (abs(_number(k)[0] - c), abs(_number(k)[1] - n)))
        return tuple(sorted(ranked[:count], key=_number))

    def lines(self) -> list[str]:
        """Every place, one line each, then the laws' sources."""
        places = _aligned([p.columns() for p in self.places])
        return places + _aligned([s.columns() for s in self.sources])

    def markdown(self) -> str:
        """The index as docs/equations.md: a table of the equations, one of the sources."""
        out = [
            "# The thesis equations in the code",
            "",
            "Generated by `python -m replearn.equations --markdown > docs/equations.md`; do not",
            "edit (tests/test_equations.py fails when it differs from what the code declares).",
            "`replearn equations NUMBER` prints one equation's places with their lines.",
            "",
            "A *law* or a *plant* declares the equation in its `equations`, an *option* in its",
            "field's `equation`; *code* is a comment on a code line or a function's docstring",
            "summary that names it.",
            "",
            "| Equation | Kind | Name | In | Where |",
            "|---|---|---|---|---|",
        ]
        for p in self.places:
            name = p.name if p.name != p.qualname else ""
            out.append(f"| {p.label} | {p.kind.value} | {name} | `{p.qualname}` | {_link(p)} |")
        out += [
            "",
            "## Laws from the literature",
            "",
            "| Law | Source | In | Where |",
            "|---|---|---|---|",
        ]
        for s in self.sources:
            out.append(f"| {s.law} | {s.citation} | `{s.qualname}` | {_link(s)} |")
        return "\n".join(out) + "\n"


def _aligned(rows: Sequence[tuple[str, ...]]) -> list[str]:
    """Rows as lines, the columns padded to line up (the last one not)."""
    if not rows:
        return []
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    pad = lambda r: [c.ljust(w) for c, w in zip(r[:-1], widths, strict=True)]  # noqa: E731
    return ["  ".join([*pad(r), r[-1]]) for r in rows]


def contract(labels: Iterable[str]) -> str:
    """Labels written short, the inverse of :func:`expand`: ``"(4.11)-(4.27), (7.20)"``."""
    runs: list[list[tuple[int, int]]] = []
    for c, n in sorted({_number(x) for x in labels}):
        if runs and runs[-1][-1] == (c, n - 1):
            runs[-1].append((c, n))
        else:
            runs.append([(c, n)])
    parts = [f"({r[0][0]}.{r[0][1]})" + (f"-({r[-1][0]}.{r[-1][1]})" if len(r) > 1 else "")
             for r in runs]  # fmt: skip
    return ", ".join(parts)


def _link(p: Place | Source) -> str:
    """A link from docs/ to the file (``replearn equations NUMBER`` gives the line).

    No line numbers: the page changes only when what the code declares changes.
    """
    return f"[{p.path}](../{p.path})"


def _number(label: str) -> tuple[int, int]:
    """``"(4.27)"`` -> ``(4, 27)``."""
    c, n = label.strip("()").split(".")
    return int(c), int(n)


def labels_in(text: str) -> tuple[str, ...]:
    """The equation labels a text names, ranges expanded, in order of appearance.

    A range ``expand`` refuses (across chapters, backwards) counts as its two ends.
    """
    out: list[str] = []
    for m in _LABELS.finditer(text):
        first = f"({int(m[1])}.{int(m[2])})"
        if m[3] is None:
            out.append(first)
            continue
        last = f"({int(m[3])}.{int(m[4])})"
        try:
            out.extend(expand(f"{first}-{last}"))
        except ReplearnError:
            out.extend((first, last))
    return tuple(dict.fromkeys(out))


# -- reading the code ------------------------------------------------------------------------
def _relative(path: str | Path) -> str:
    return Path(path).resolve().relative_to(PACKAGE.parent).as_posix()


@functools.cache
def _scopes(path: Path) -> tuple[tuple[int, int, str, ast.AST], ...]:
    """(first line, last line, qualname, node) of every class and function of a file."""
    out: list[tuple[int, int, str, ast.AST]] = []

    def walk(nodes: Iterable[ast.AST], prefix: str) -> None:
        for node in nodes:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{node.name}"
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                out.append((first, node.end_lineno or node.lineno, name, node))
                walk(node.body, name + ".")
            else:  # if/for/while/with/try/match bodies: statements only, no expressions
                for attr in ("body", "orelse", "finalbody", "handlers", "cases"):
                    walk(getattr(node, attr, ()), prefix)

    walk(ast.parse(path.read_text(encoding="utf-8"), str(path)).body, "")
    return tuple(out)


def _enclosing(scopes: Sequence[tuple[int, int, str, ast.AST]], line: int) -> str:
    """The innermost class or function holding ``line``, or ``<module>``."""
    inside = [s for s in scopes if s[0] <= line <= s[1]]
    return max(inside, key=lambda s: s[0])[2] if inside else "<module>"


def _class_line(cls: type) -> tuple[str, int]:
    """The file (relative) and the ``class`` line of a class."""
    path = Path(inspect.getsourcefile(cls) or "")
    for _, _, name, node in _scopes(path):
        if name == cls.__qualname__ and isinstance(node, ast.ClassDef):
            return _relative(path), node.lineno
    return _relative(path), inspect.getsourcelines(cls)[1]


def _field_line(cls: type, field: str) -> int:
    """The line that declares ``field`` in the class body of ``cls``."""
    path = Path(inspect.getsourcefile(cls) or "")
    for _, _, name, node in _scopes(path):
        if name == cls.__qualname__ and isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if (
                    isinstance(stmt, ast.AnnAssign)
                    and isinstance(stmt.target, ast.Name)
                    and stmt.target.id == field
                ):
                    return stmt.lineno
            return node.lineno
    return inspect.getsourcelines(cls)[1]


def _declaring(cls: type, field: str) -> type:
    """The class of ``cls``'s MRO whose body declares ``field``."""
    for base in cls.__mro__:
        if field in vars(base).get("__annotations__", {}):
            return base
    return cls


def _ours(cls: type) -> bool:
    path = inspect.getsourcefile(cls)
    return path is not None and Path(path).resolve().is_relative_to(PACKAGE)


def _laws() -> Iterator[Place | Source]:
    from replearn.controllers import controller_classes

    for name, cls in controller_classes().items():
        if not _ours(cls):
            continue  # a user's registered law
        path, line = _class_line(cls)
        for label in cls.equations:
            yield Place(label, Kind.LAW, name, cls.__qualname__, path, line)
        if cls.source:
            yield Source(name, " ".join(cls.source.split()), cls.__qualname__, path, line)
        for f in dataclasses.fields(cls.Options):
            spec = f.metadata.get("equation", "")
            if not spec:
                continue
            owner = _declaring(cls.Options, f.name)
            where = _relative(inspect.getsourcefile(owner) or "")
            line = _field_line(owner, f.name)
            for label in expand(spec):
                yield Place(label, Kind.OPTION, f.name, owner.__qualname__, where, line)


def _plants() -> Iterator[Place]:
    import replearn.plants
    from replearn.plants.base import Plant

    for info in pkgutil.iter_modules(replearn.plants.__path__):
        module = importlib.import_module(f"replearn.plants.{info.name}")
        for cls in vars(module).values():
            if not (
                inspect.isclass(cls)
                and issubclass(cls, Plant)
                and cls.__module__ == module.__name__
                and not inspect.isabstract(cls)
            ):
                continue
            path, line = _class_line(cls)
            for label in cls.equations:
                yield Place(label, Kind.PLANT, cls.__name__, cls.__qualname__, path, line)


def code_places(path: Path) -> Iterator[Place]:
    """The labels a file's code names: comments on code lines, docstring summaries."""
    text = path.read_text(encoding="utf-8")
    if not _LABELS.search(text):
        return
    rel = _relative(path)
    scopes = _scopes(path)
    code_lines: set[int] = set()
    comments: list[tokenize.TokenInfo] = []
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            comments.append(tok)
        elif tok.type in _CODE_TOKENS:
            code_lines.update((tok.start[0], tok.end[0]))
    for tok in comments:
        line = tok.start[0]
        if line in code_lines:
            for label in labels_in(tok.string):
                yield Place(label, Kind.CODE, "", _enclosing(scopes, line), rel, line)
    for _, _, qualname, node in scopes:
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        doc = ast.get_docstring(node, clean=False)
        if not doc:
            continue
        body = node.body[0]
        lead = len(doc) - len(doc.lstrip())
        summary = doc.lstrip().splitlines()[0]
        line = body.lineno + doc[:lead].count("\n")
        for label in labels_in(summary):
            yield Place(label, Kind.CODE, "", qualname, rel, line)


def _sort_key(p: Place) -> tuple:
    return (_number(p.label), _KIND_ORDER[p.kind], p.path, p.line, p.qualname, p.name)


@functools.cache
def build_index() -> Index:
    """The index of this package as its code stands (read once a process)."""
    places: set[Place] = set()
    sources: list[Source] = []
    for item in _laws():
        if isinstance(item, Source):
            sources.append(item)
        else:
            places.add(item)
    places.update(_plants())
    for path in sorted(PACKAGE.rglob("*.py")):
        if path != Path(__file__).resolve():  # this index's own examples implement nothing
            places.update(code_places(path))
    return Index(
        tuple(sorted(places, key=_sort_key)),
        tuple(sorted(sources, key=lambda s: s.law)),
    )


def lookup_lines(queries: Iterable[str]) -> list[str]:
    """The lines ``replearn equations QUERY ...`` prints (all of them without a query).

    Raises:
        ReplearnError: an equation no code names, or a name that is no law or source.
    """
    index = build_index()
    queries = list(queries)
    if not queries:
        return index.lines()
    found = [index.lookup(q) for q in queries]  # every query checked before anything prints
    rows: list[tuple[str, ...]] = []
    for query, items in zip(queries, found, strict=True):
        if _QUERY.fullmatch(query.strip()):
            rows += [item.columns() for item in items]
            continue
        laws: dict[tuple[str, str, str], list[str]] = {}  # a law: its labels on one row
        for item in items:
            if isinstance(item, Source):
                rows.append(item.columns())
            else:
                laws.setdefault((item.name, item.where, item.qualname), []).append(item.label)
        rows += [(n, w, q, f"law {contract(labels)}") for (n, w, q), labels in laws.items()]
    return _aligned(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m replearn.equations [--markdown] [NUMBER ...]``."""
    parser = argparse.ArgumentParser(prog="python -m replearn.equations", description=__doc__)
    parser.add_argument("query", nargs="*", help="an equation number (4.27) or a law's name")
    parser.add_argument("--markdown", action="store_true", help="the index as docs/equations.md")
    args = parser.parse_args(argv)
    if args.markdown:
        sys.stdout.write(build_index().markdown())
        return 0
    try:
        print("\n".join(lookup_lines(args.query)))
    except ReplearnError as exc:
        print(f"replearn: error: {exc}", file=sys.stderr)
        return 2
    return 0


__all__ = ["Index", "Kind", "Place", "Source", "build_index", "expand", "labels_in", "main"]

if __name__ == "__main__":
    raise SystemExit(main())
