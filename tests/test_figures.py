"""Figures of a run: written, non-empty, and showing the History's own numbers."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from matplotlib.figure import Figure

from replearn.cases.base import CaseResult
from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.runs.api import run
from replearn.viz import show
from replearn.viz.figures import plot_history, plot_runs


@pytest.fixture(scope="module")
def history():
    return run("two_link_ch4", trials=3, duration=0.5, keep="all")


def _lines(fig: Figure) -> dict[str, object]:
    return {
        line.get_gid(): line for ax in fig.get_axes() for line in ax.get_lines() if line.get_gid()
    }


def _with_force(history):
    trials = []
    for k, trial in enumerate(history.trials):
        n = trial.t.size
        force = np.column_stack([10.0 * (1 - np.exp(-trial.t / (0.05 * (k + 1))))])
        trial = dataclasses.replace(trial, force=force, force_desired=np.full((n, 1), 10.0))
        trials.append(trial)
    return dataclasses.replace(history, trials=trials, summaries=[t.summary() for t in trials])


def test_error_per_trial_is_the_history_s_on_a_log_scale(history):
    fig = history.plot()  # History.plot hands over to replearn.viz.figures
    lines = _lines(fig)
    for key in ("rms_error", "max_abs_error", "rms_velocity_error"):
        np.testing.assert_array_equal(lines[key].get_ydata(), history.series(key))
        np.testing.assert_array_equal(lines[key].get_xdata(), [1, 2, 3])
    assert lines["rms_error"].axes.get_yscale() == "log"


def test_joint_motion_desired_against_actual_for_chosen_trials(history):
    fig = plot_history(history, trials=[2, 3])
    lines = _lines(fig)
    desired = history[0].desired
    for j in range(history.dof):
        np.testing.assert_array_equal(lines[f"q_desired_joint{j + 1}"].get_ydata(), desired.q[:, j])
        for k in (2, 3):
            line = lines[f"q_trial{k}_joint{j + 1}"]
            np.testing.assert_array_equal(line.get_xdata(), history[k - 1].t)
            np.testing.assert_array_equal(line.get_ydata(), history[k - 1].q[:, j])
    assert "q_trial1_joint1" not in lines  # only the trials asked for
    # by default: the first and the last
    assert {"q_trial1_joint1", "q_trial3_joint1"} <= set(_lines(plot_history(history)))


def test_feedback_against_feedforward(history):
    lines = _lines(plot_history(history))
    fb = [np.sqrt(np.mean(t.u_feedback**2)) for t in history]
    ff = [np.sqrt(np.mean(t.u_feedforward**2)) for t in history]
    np.testing.assert_allclose(lines["rms_feedback"].get_ydata(), fb)
    np.testing.assert_allclose(lines["rms_feedforward"].get_ydata(), ff)
    last = history[-1]
    np.testing.assert_allclose(
        lines["feedback_trial3"].get_ydata(), np.linalg.norm(last.u_feedback, axis=1)
    )
    np.testing.assert_allclose(
        lines["feedforward_trial3"].get_ydata(), np.linalg.norm(last.u_feedforward, axis=1)
    )
    np.testing.assert_array_equal(lines["feedback_trial3"].get_xdata(), last.t[:-1])


def test_force_against_time_where_there_is_a_force(history):
    assert not any(k.startswith("force") for k in _lines(plot_history(history)))
    forced = _with_force(history)
    lines = _lines(plot_history(forced))
    np.testing.assert_array_equal(lines["force_trial1_1"].get_ydata(), forced[0].force[:, 0])
    np.testing.assert_array_equal(lines["force_trial3_1"].get_ydata(), forced[2].force[:, 0])
    np.testing.assert_array_equal(lines["force_desired_1"].get_ydata(), 10.0)
    np.testing.assert_allclose(
        lines["mean_abs_force_error"].get_ydata(), forced.series("mean_abs_force_error")
    )
    assert lines["mean_abs_force_error"].axes.get_yscale() == "log"


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".svg", b"<?xml")])
def test_written_as_png_or_svg_by_suffix(history, tmp_path, suffix, magic):
    path = tmp_path / f"figure{suffix}"
    history.plot(path)
    data = path.read_bytes()
    assert data.startswith(magic) and len(data) > 20_000
    if suffix == ".svg":
        assert b"<svg" in data[:2000]


def test_bad_suffix_and_bad_trial_are_clear_errors(history, tmp_path):
    with pytest.raises(ReplearnError, match="PNG or SVG"):
        history.plot(tmp_path / "figure.jpg")
    with pytest.raises(ReplearnError, match="no trial \\[7\\] kept in this run"):
        plot_history(history, trials=[7])


def test_a_run_that_kept_first_best_last_plots_every_trial_s_figures():
    few = run("two_link_ch4", trials=4, duration=0.5)  # keeps trials 1 and 4 (the best)
    assert few.kept == (1, 4)
    lines = _lines(plot_history(few))
    np.testing.assert_array_equal(lines["rms_error"].get_xdata(), [1, 2, 3, 4])
    np.testing.assert_array_equal(lines["rms_feedback"].get_xdata(), [1, 2, 3, 4])
    assert {"q_trial1_joint1", "q_trial4_joint1"} <= set(lines)
    with pytest.raises(ReplearnError, match="keep='all'"):
        plot_history(few, trials=[2])


def test_long_trials_are_thinned(history):
    lines = _lines(plot_history(history, max_points=100))
    q = history[0].q[:, 0]
    stride = int(np.ceil(q.size / 100))
    np.testing.assert_array_equal(lines["q_trial1_joint1"].get_ydata(), q[::stride])


def test_a_case_gets_a_comparison_and_one_figure_per_run(history, tmp_path):
    other = run("two_link_ch4", trials=2, duration=0.5, model_error=0.4)
    case = CaseResult("demo", runs={"model error 0.2": history, "model error 0.4": other})
    fig = plot_runs(case.runs)
    lines = _lines(fig)
    np.testing.assert_array_equal(
        lines["rms_error:model error 0.4"].get_ydata(), other.series("rms_error")
    )
    out = show(case, plot=tmp_path / "case.png", html=tmp_path / "case.html", quiet=True)
    names = sorted(p.name for p in out["plots"] + out["html"])
    assert names == sorted(
        [
            "case.png",
            "case_model_error_0.2.png",
            "case_model_error_0.4.png",
            "case.html",
            "case_model_error_0.2.html",
            "case_model_error_0.4.html",
        ]
    )
    assert all(p.stat().st_size > 1000 for p in out["plots"])
    index = (tmp_path / "case.html").read_text()
    assert 'href="case_model_error_0.4.html"' in index


def test_cli_run_writes_figure_and_animation(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(
        ["run", "--trials", "2", "--duration", "0.5", "--plot", "out.png", "--html", "out.html"]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "wrote out.png" in printed and "wrote out.html" in printed
    png, page = tmp_path / "out.png", tmp_path / "out.html"
    assert png.read_bytes().startswith(b"\x89PNG") and png.stat().st_size > 20_000
    text = page.read_text()
    assert "MeshCat.Viewer" in text and len(text) > 100_000
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)  # nothing fetched from the web
    assert not re.search(r"""(src|href)\s*=\s*["']?https?://""", text, re.I)


def test_cli_bad_plot_path_is_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--trials", "1", "--duration", "0.2", "--plot", "out.pdf"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("replearn: error:") and "PNG or SVG" in err[-1]
