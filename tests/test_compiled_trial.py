"""The compiled trial (replearn.runs.compiled) against the Python loop, and its fallbacks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import replearn
from replearn.controllers.adapters import adapt
from replearn.core.task import Task
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.runs import compiled
from replearn.runs.api import build
from replearn.runs.config import RunConfig
from replearn.runs.simulate import DivergenceError, TrialSettings, run_trial

FIELDS = ("q", "v", "u", "u_feedback", "u_feedforward")


def _library_or_skip() -> None:
    lib = compiled.library()
    if isinstance(lib, str):
        pytest.skip(f"no compiled trial on this machine: {lib}")


def _law(robot: str, law: str, duration: float = 1.0):
    b = build(RunConfig(robot=robot, controller=law, duration=duration))
    c = adapt(b.law, b.plant)
    c.reset(Task(b.reference, b.nominal, b.plant.spec))
    return b.plant, c, b.reference.trajectory


def _both(plant, law, traj, k: int, **settings):
    py = run_trial(plant, law, traj, k, TrialSettings(compiled="off", **settings))
    fast = run_trial(plant, law, traj, k, TrialSettings(compiled="on", **settings))
    return py, fast


@pytest.mark.parametrize("robot", ["two_link_ch4", "panda", "ur5", "kinova"])
def test_pd_feedforward_compiled_is_the_python_trial(robot):
    """Trials 1 and 2 (a learnt table): the same arrays to the bit, so within 1e-12 rad.

    kinova has continuous joints (nq != nv: the angle goes over as (cos, sin)).
    """
    _library_or_skip()
    plant, law, traj = _law(robot, "pd-feedforward")
    for k in (1, 2):
        py, fast = _both(plant, law, traj, k)
        assert np.abs(py.q - fast.q).max() <= 1e-12
        for f in FIELDS:
            assert np.array_equal(getattr(py, f), getattr(fast, f)), (robot, k, f)
        assert fast.saturated_steps == py.saturated_steps
        law.learn(py)


@pytest.mark.parametrize(
    "law", ["pd", "arimoto-pd", "discrete-time", "newton", "computed-torque", "norm-optimal"]
)
def test_other_laws_agree_within_1e12(law):
    """Each law that declares its command: the compiled trial within 1e-12 rad of Python's;
    to the bit where the law says its declaration is exact."""
    _library_or_skip()
    plant, c, traj = _law("two_link_ch4", law)
    for k in (1, 2):
        py, fast = _both(plant, c, traj, k)
        assert np.abs(py.q - fast.q).max() <= 1e-12, (law, k)
        assert np.abs(py.u - fast.u).max() <= 1e-9, (law, k)
        command = c.table_command()
        assert command is not None
        if command.exact:
            assert all(np.array_equal(getattr(py, f), getattr(fast, f)) for f in FIELDS)
        c.learn(py)


@pytest.mark.parametrize("robot", ["two_link_ch4", "panda", "ur5"])
def test_two_mode_compiled_is_the_python_trial(robot):
    """Two-mode after its first trial (S_hat_0 from the model, in Python): trials 2 and 3
    compiled are the Python trials to the bit, and so is what the law stores of them
    (S_hat_{k-1} applied, S_hat_k (4.27), its record) and learns from them.

    ur5's shoulder and wrist joints are continuous in its URDF.
    """
    _library_or_skip()
    plant, law, traj = _law(robot, "two-mode")
    n, lib = plant.dof, compiled.library()
    assert not isinstance(lib, str)
    if lib.dot_form(n) is None:
        pytest.skip(f"numpy's e @ e for {n} terms is neither summation the library has here")
    assert law.table_command() is None  # trial 1: S_hat_0 at the measured state
    law.learn(run_trial(plant, law, traj, 1, TrialSettings()))
    for k in (2, 3):
        fast = run_trial(plant, law, traj, k, TrialSettings(compiled="on"))
        stored = law._used.copy(), law._current.copy()
        py = run_trial(plant, law, traj, k, TrialSettings(compiled="off"))
        assert np.abs(py.q - fast.q).max() == 0.0
        for f in FIELDS:
            assert np.array_equal(getattr(py, f), getattr(fast, f)), (robot, k, f)
        assert np.array_equal(stored[0], law._used) and np.array_equal(stored[1], law._current)
        assert np.array_equal(py.record.S_hat, fast.record.S_hat)
        assert np.abs(fast.record.S_hat - fast.u_feedforward).max() > 0  # it learnt something
        law.learn(fast)


def test_two_mode_default_run_is_unchanged_to_the_bit():
    """The default run (two-mode, 'auto') gives the History that 'off' gives, to the bit."""
    _library_or_skip()
    a = replearn.run("two_link_ch4", trials=4, duration=1.0)
    b = replearn.run("two_link_ch4", trials=4, duration=1.0, compiled="off")
    assert a.metrics() == b.metrics()
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert all(np.array_equal(getattr(ta, f), getattr(tb, f)) for f in FIELDS)
        assert np.array_equal(ta.record.S_hat, tb.record.S_hat)


def test_the_dot_probe_finds_numpys_summation():
    """The form dot_form picks sums e . e as numpy's e @ e, on vectors it did not probe."""
    _library_or_skip()
    lib = compiled.library()
    assert not isinstance(lib, str)
    rng = np.random.default_rng(7)
    for n in (2, 6, 7):
        form = lib.dot_form(n)
        if form is None:
            continue
        E = rng.standard_normal((500, n)) * 10.0 ** rng.uniform(-6, 0, (500, n))
        got = np.empty(len(E))
        lib.lib.rl_dots(form, n, len(E), compiled._p(E), compiled._p(got))
        assert np.array_equal(got, [float(e.copy() @ e.copy()) for e in E])


def test_two_mode_runs_in_python_where_the_dot_is_not_numpys(monkeypatch):
    """'auto': the Python trial where the library cannot sum e @ e as numpy does; 'on': the
    compiled trial all the same, within rounding."""
    _library_or_skip()
    plant, law, traj = _law("two_link_ch4", "two-mode", duration=0.5)
    law.learn(run_trial(plant, law, traj, 1, TrialSettings()))
    lib = compiled.library()
    monkeypatch.setattr(lib, "_forms", {plant.dof: None})
    called = []

    def command(i, y):
        called.append(i)
        return type(law).command(law, i, y)

    monkeypatch.setattr(law, "command", command)
    monkeypatch.setattr(compiled, "_said", set())
    with pytest.warns(ReplearnWarning, match="sums e . e over 2 joints"):
        auto = run_trial(plant, law, traj, 2, TrialSettings())
    assert len(called) == traj.steps  # the Python loop ran, and said why once
    on = run_trial(plant, law, traj, 2, TrialSettings(compiled="on"))
    assert len(called) == traj.steps and np.abs(auto.q - on.q).max() <= 1e-12


def test_default_run_is_unchanged_to_the_bit():
    """'auto' (the default) gives the History that 'off' gives, to the bit."""
    _library_or_skip()
    a = replearn.run("two_link_ch4", controller="pd-feedforward", trials=3, duration=1.0)
    b = replearn.run(
        "two_link_ch4", controller="pd-feedforward", trials=3, duration=1.0, compiled="off"
    )
    assert a.metrics() == b.metrics()
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert all(np.array_equal(getattr(ta, f), getattr(tb, f)) for f in FIELDS)


def test_a_known_delay_runs_compiled_to_the_bit():
    """known_delay alone: the law declares its own (late) reference; 'on' is 'off' to the bit."""
    _library_or_skip()
    runs = [
        replearn.run("two_link_ch4", controller="pd-feedforward", trials=3, duration=0.5,
                     known_delay=1, compiled=mode, keep="all")  # fmt: skip
        for mode in ("on", "off")
    ]
    for ta, tb in zip(*(h.trials for h in runs), strict=True):
        assert all(np.array_equal(getattr(ta, f), getattr(tb, f)) for f in FIELDS)
    assert runs[0].metrics() == runs[1].metrics()


def test_divergence_says_what_the_python_loop_says():
    _library_or_skip()
    plant, law, traj = _law("two_link_ch4", "pd-feedforward")
    messages = []
    for mode in ("off", "on"):
        with pytest.raises(DivergenceError) as err:
            run_trial(plant, law, traj, 1, TrialSettings(compiled=mode, divergence_limit=0.5))
        messages.append(str(err.value))
    assert messages[0] == messages[1]


@pytest.fixture
def no_toolchain(monkeypatch, tmp_path):
    """No compiler and an empty cache: the library cannot be had."""
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(compiled, "_state", {})
    monkeypatch.setattr(compiled, "_said", set())


def test_without_a_compiler_python_runs_and_says_so_once(no_toolchain):
    plant, law, traj = _law("two_link_ch4", "pd-feedforward", duration=0.3)
    with pytest.warns(ReplearnWarning, match="no C\\+\\+ compiler") as said:
        auto = [run_trial(plant, law, traj, k, TrialSettings()) for k in (1, 2)]
    assert len([w for w in said if issubclass(w.category, ReplearnWarning)]) == 1
    off = run_trial(plant, law, traj, 1, TrialSettings(compiled="off"))
    assert np.array_equal(auto[0].q, off.q)
    with pytest.raises(ReplearnError, match="no C\\+\\+ compiler"):
        run_trial(plant, law, traj, 1, TrialSettings(compiled="on"))


def test_a_law_that_declares_nothing_runs_in_python(no_toolchain):
    """'auto': the Python loop, silently; 'on': an error naming the law."""
    plant, law, traj = _law("two_link_ch4", "two-mode", duration=0.3)
    assert law.table_command() is None
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        run_trial(plant, law, traj, 1, TrialSettings())
    with pytest.raises(ReplearnError, match="two-mode"):
        run_trial(plant, law, traj, 1, TrialSettings(compiled="on"))


def test_two_mode_without_a_compiler_is_the_same_run(no_toolchain):
    """Trial 2 of two-mode (compiled where it can be) without a compiler: the Python trial."""
    plant, law, traj = _law("two_link_ch4", "two-mode", duration=0.3)
    law.learn(run_trial(plant, law, traj, 1, TrialSettings(compiled="off")))
    assert law.table_command() is not None
    off = run_trial(plant, law, traj, 2, TrialSettings(compiled="off"))
    with pytest.warns(ReplearnWarning, match="no C\\+\\+ compiler"):
        auto = run_trial(plant, law, traj, 2, TrialSettings())
    assert all(np.array_equal(getattr(off, f), getattr(auto, f)) for f in FIELDS)
    assert np.array_equal(off.record.S_hat, auto.record.S_hat)


def test_settings_it_does_not_cover_fall_back(no_toolchain):
    plant, law, traj = _law("two_link_ch4", "pd-feedforward", duration=0.3)
    with pytest.raises(ReplearnError, match="delays"):
        run_trial(plant, law, traj, 1, TrialSettings(compiled="on", measure_delay=1))
    with pytest.raises(ReplearnError, match="compiled is"):
        TrialSettings(compiled="yes")
