"""See the learning: matplotlib figures and MeshCat animations of a run or of a thesis case.

From Python: ``history.plot("out.png")``, :func:`export_html`, :func:`serve`; from the command
line: ``--plot PATH``, ``--html PATH`` and ``--view`` on ``replearn run`` and ``replearn
reproduce`` (both call :func:`show`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.viz.figures import plot_history, plot_runs, save_figure
from replearn.viz.geometry import resolve_mesh, robot_geometry
from replearn.viz.scene import build_scene, force_axes
from replearn.viz.serve import LiveView, export_html, serve, wait_all

__all__ = [
    "LiveView",
    "build_scene",
    "export_html",
    "plot_history",
    "plot_runs",
    "force_axes",
    "resolve_mesh",
    "robot_geometry",
    "save_figure",
    "serve",
    "show",
]


def show(
    history_or_case: Any,
    plot: str | Path | None = None,
    html: str | Path | None = None,
    view: bool = False,
    *,
    wait: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Write figures and an animation of a History or a CaseResult, and serve it live.

    A History gets one figure (:func:`plot_history`) at ``plot`` and one animation at
    ``html``. A CaseResult (``replearn reproduce``), whose ``runs`` are several Histories, gets
    at ``plot`` a figure comparing the runs' RMS error per trial (:func:`plot_runs`) and, for
    each run, its own figure at ``<stem>_<run><suffix>`` beside it; at ``html`` a page of links
    to one animation per run at ``<stem>_<run>.html``. ``view`` serves each run on its own
    local MeshCat server (127.0.0.1), prints the URLs, and with ``wait`` blocks until Ctrl-C.

    Args:
        history_or_case: a History or a CaseResult.
        plot: figure path (``.png`` or ``.svg``), or None.
        html: animation path (``.html``), or None.
        view: start the live MeshCat server(s).
        wait: with ``view``, block until Ctrl-C and then stop the servers; False returns the
            running views (call ``close()`` on each).
        quiet: print nothing.

    Returns:
        ``{"plots": [paths], "html": [paths], "views": [LiveView]}``.
    """
    runs = _runs(history_or_case)
    single = not hasattr(history_or_case, "runs")
    out: dict[str, Any] = {"plots": [], "html": [], "views": []}
    if plot:
        plot = Path(plot)
        if single:
            out["plots"].append(save_figure(plot_history(runs[""], None), plot))
        else:
            out["plots"].append(
                save_figure(plot_runs(runs, None, title=f"case {history_or_case.case}"), plot)
            )
            for name, history in runs.items():
                out["plots"].append(save_figure(plot_history(history), _beside(plot, name)))
    if html:
        html = Path(html)
        if single:
            out["html"].append(export_html(runs[""], html))
        else:
            pages = {name: export_html(h, _beside(html, name)) for name, h in runs.items()}
            html.write_text(_index_page(history_or_case.case, pages), encoding="utf-8")
            out["html"] += [html, *pages.values()]
    if not quiet:
        for p in out["plots"] + out["html"]:
            print(f"wrote {p}")
    if view:
        for name, history in runs.items():
            live = serve(history)
            out["views"].append(live)
            if not quiet:
                label = f"{name}: " if name else ""
                print(f"MeshCat {label}{live.url}", flush=True)
        if wait:
            if not quiet:
                print("serving on 127.0.0.1; Ctrl-C to stop", flush=True)
            wait_all(out["views"])
    return out


def _runs(history_or_case: Any) -> dict[str, Any]:
    if hasattr(history_or_case, "runs"):
        runs = dict(history_or_case.runs)
        if not runs:
            raise ReplearnError(f"case {history_or_case.case} has no runs to show.")
        return runs
    if hasattr(history_or_case, "trials"):
        return {"": history_or_case}
    raise ReplearnError(
        f"show() takes a History or a CaseResult, not {type(history_or_case).__name__}."
    )


def _beside(path: Path, name: str) -> Path:
    """``out.png`` and run ``with payload`` -> ``out_with_payload.png``."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "run"
    return path.with_name(f"{path.stem}_{safe}{path.suffix}")


def _index_page(case: str, pages: dict[str, Path]) -> str:
    import html as html_lib

    items = "\n".join(
        f'<li><a href="{html_lib.escape(p.name)}">{html_lib.escape(name)}</a></li>'
        for name, p in pages.items()
    )
    title = html_lib.escape(f"replearn: case {case}")
    return (
        f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{title}</title></head>\n'
        f"<body><h1>{title}</h1>\n<p>One MeshCat animation per run:</p>\n<ul>\n{items}\n</ul>"
        "\n</body></html>\n"
    )
