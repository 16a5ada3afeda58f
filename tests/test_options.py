"""Every law declares its options once, as a frozen dataclass (replearn.options)."""

import dataclasses
import importlib
import inspect
import math
import re

import pytest

from replearn.controllers.arimoto import ArimotoDOptions, ArimotoPDOptions
from replearn.controllers.base import Controller
from replearn.controllers.neural import NeuralOptions
from replearn.controllers.neural_flexible import NeuralFlexibleOptions
from replearn.controllers.neural_force import NeuralForceOptions
from replearn.controllers.pd_feedforward import PDFeedforward, PDFeedforwardOptions
from replearn.controllers.registry import controller_classes, make_controller
from replearn.controllers.two_mode import TwoModeOptions, TwoModeSingleOptions
from replearn.errors import ReplearnError
from replearn.options import Options

LAWS = controller_classes()
NAMES = sorted(LAWS)


def fields(cls):
    return [f for f in dataclasses.fields(cls) if "kind" in f.metadata]


def test_every_law_is_registered_with_its_own_options():
    assert {"two-mode", "pd-feedforward", "constrained", "neural"} <= set(LAWS)
    for name, law in LAWS.items():
        assert law.Options is not Options, name
        assert issubclass(law.Options, Options)
        assert law.Options.owner == f"controller '{name}'"


@pytest.mark.parametrize("name", NAMES)
def test_defaults_build_and_describe_every_field(name):
    cls = LAWS[name].Options
    options = cls()
    assert isinstance(LAWS[name](), Controller)
    rows = cls.describe()
    assert [r.name for r in rows] == list(cls.names()) == [f.name for f in fields(cls)]
    assert rows, name
    for row in rows:
        assert row.unit or row.help, (name, row.name)
        assert row.default, (name, row.name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.__setattr__(rows[0].name, None)


@pytest.mark.parametrize("name", NAMES)
def test_unknown_names_are_refused_with_the_close_one(name):
    cls = LAWS[name].Options
    first = cls.names()[0]
    with pytest.raises(ReplearnError, match=f"no option '{first}x'. Did you mean {first}"):
        cls.from_mapping({f"{first}x": 1.0})
    with pytest.raises(ReplearnError, match="no option 'nonsense_option'"):
        make_controller(name, nonsense_option=1)


def bad_values(f):
    """Values field ``f`` must refuse: out of range, of the wrong kind, NaN."""
    m = f.metadata
    kind = m["kind"]
    if kind == "switch":
        return ["maybe", 2, [1]]
    if kind == "word":
        return [3.0, None] + (["no-such-choice"] if m["choices"] else [])
    out = [math.nan, "abc", True]
    if m["low"] is not None:
        out.append(m["low"] - 1.0)
    if m["high"] is not None:
        out.append(m["high"] + 1.0)
    if kind == "integer":
        out.append(2.5)
    return out


@pytest.mark.parametrize("name", NAMES)
def test_bad_values_are_refused_naming_the_option(name):
    cls = LAWS[name].Options
    checked = 0
    for f in fields(cls):
        for value in bad_values(f):
            with pytest.raises(ReplearnError, match=f"controller '{name}': option {f.name} "):
                cls(**{f.name: value})
            checked += 1
    assert checked >= 3 * len(fields(cls))


def test_the_old_hand_written_checks_are_field_bounds():
    with pytest.raises(ReplearnError, match="beta must be > 0 and < 2"):
        PDFeedforward(beta=2.0)
    with pytest.raises(ReplearnError, match="force_gain must be > 0 and < 1"):
        make_controller("constrained", force_gain=1.0)
    with pytest.raises(ReplearnError, match="kf must be >= -1"):
        make_controller("task-space", kf=-2.0)
    with pytest.raises(ReplearnError, match="start is one of 'model', 'desired', 'zero'"):
        make_controller("two-mode", start="nominal")
    with pytest.raises(ReplearnError, match="method is one of 'modified'"):
        make_controller("neural", method="lbfgs")
    with pytest.raises(ReplearnError, match="samples must be >= 10"):
        make_controller("neural", samples=3)
    # Zero is allowed where it switches a term off.
    assert make_controller("two-mode", beta=0).options.beta == 0.0
    assert make_controller("sadegh", sigma=0).options.sigma == 0.0
    assert make_controller("flexible-nonsingular", lambda2=0).options.lambda2 == 0.0


def test_command_line_text_is_read_by_kind():
    assert PDFeedforwardOptions.parse("beta", " 0.5 ") == 0.5
    assert TwoModeOptions.parse("kp", "100,50") == (100.0, 50.0)
    assert TwoModeOptions.parse("kp", "100") == 100.0
    assert TwoModeOptions.parse("kp", "auto") is None
    for text, value in (("on", True), ("off", False), ("true", True), ("1", True), ("no", False)):
        assert ArimotoDOptions.parse("feedback", text) is value
    assert ArimotoDOptions.parse("operator", "diagonal") == "diagonal"
    assert NeuralOptions.parse("hidden", "25,35") == (25.0, 35.0)
    with pytest.raises(ReplearnError, match="option feedback is on or off"):
        ArimotoDOptions.parse("feedback", "maybe")
    with pytest.raises(ReplearnError, match="option beta takes a number"):
        PDFeedforwardOptions.parse("beta", "fast")
    with pytest.raises(ReplearnError, match="option beta takes one number, not a list"):
        PDFeedforwardOptions.parse("beta", "0.5,0.6")
    with pytest.raises(ReplearnError, match=r"option epochs takes a whole number \(e.g. 10\)"):
        NeuralOptions.parse("epochs", "many")  # not "a number (e.g. 0.5)"
    with pytest.raises(ReplearnError, match="option hidden takes whole numbers"):
        NeuralOptions.parse("hidden", "wide")
    # Text given as a value (what --gain passes) is parsed and checked the same way.
    law = make_controller("arimoto-d", kp="100,50", feedback="off", start="zero")
    assert law.options.kp == (100.0, 50.0)
    assert law.options.feedback is False and law.options.start == "zero"
    net = make_controller("neural", hidden="25,35", epochs=5.0, kp="auto")
    assert net.options.hidden == (25, 35) and net.options.epochs == 5
    assert net.options.kp is None


def test_python_keywords_still_build_the_laws():
    assert PDFeedforward(beta=0.5).options.beta == 0.5
    assert make_controller("two-mode", kp=[100, 50]).options.kp == (100.0, 50.0)
    adaptive = make_controller("flexible-adaptive", parameters=["joint1.Izz", "joint1.mcx"])
    assert adaptive.options.parameters == "joint1.Izz,joint1.mcx"
    law = PDFeedforward(PDFeedforwardOptions(beta=0.4))
    assert law.options.beta == 0.4
    with pytest.raises(TypeError):
        PDFeedforward(PDFeedforwardOptions(), beta=0.4)
    with pytest.raises(TypeError):
        PDFeedforward(TwoModeOptions())


def test_shared_options_are_inherited_not_repeated():
    assert TwoModeSingleOptions.names() == TwoModeOptions.names()
    assert set(ArimotoPDOptions.names()) == set(ArimotoDOptions.names()) | {"phi"}
    assert set(NeuralOptions.names()) < set(NeuralForceOptions.names())
    assert set(NeuralOptions.names()) < set(NeuralFlexibleOptions.names())
    assert {"stiffness", "motor_inertia", "kv"} < set(NeuralFlexibleOptions.names())
    for name in ("flexible-singular", "flexible-nonsingular", "flexible-adaptive"):
        assert {"kd", "lambda1", "stiffness", "motor_inertia"} <= set(LAWS[name].Options.names())
    # each option is declared in one class only (subclasses only change defaults; qfilter is
    # declared again, by qfilter_option, where a law has it on or off by default)
    for name in ("neural-flexible", "flexible-adaptive", "arimoto-pd", "newton"):
        for f in fields(LAWS[name].Options):
            owners = [
                c
                for c in LAWS[name].Options.__mro__
                if f.name in c.__dict__.get("__annotations__", {})
            ]
            assert len(owners) == 1 or f.name in ("hidden", "smooth", "qfilter"), (
                name,
                f.name,
                owners,
            )


#: the defaults the laws had as keyword arguments before the Options dataclasses.
DEFAULTS = {
    "pd-feedforward": {"beta": 0.9, "bandwidth": 10.0, "start": "zero", "kp": None},
    # gamma: was 1.0, now 0.8 for a margin over a 0.5x-2x inertia band (issue 21)
    "arimoto-d": {"gamma": 0.8, "operator": "model", "start": "model", "feedback": True},
    "arimoto-p": {"phi": 5.0, "operator": "model", "start": "model", "feedback": True},
    "newton": {"step": "trial", "gain": 1.0, "start": "model", "feedback": True},
    "discrete-time": {"gamma": 0.5, "l": None, "bandwidth": 10.0},
    "high-gain": {"alpha": 2.0, "kappa": 0.1, "bandwidth": 10.0},
    # bandwidth: was 10.0, now 10 raised where gravity stiffens a joint (issue 14)
    "sadegh": {"margin": 0.5, "start": "model", "bandwidth": None, "sigma": None},
    "two-mode": {"bandwidth": 15.0, "start": "model", "beta": None},
    "constrained": {"force_gain": 0.5, "learning": 2.0, "bandwidth": 10.0},
    "task-space": {"bandwidth": 10.0, "kf": None},
    "neural": {"hidden": (25, 35), "epochs": 20, "teacher_epochs": 60, "alpha": 0.3},
    "neural-flexible": {"hidden": (20, 40), "smooth": 5.0, "samples": 1000, "seed": 0},
    "neural-force": {"hidden": (25, 35), "smooth": 10.0, "bandwidth": 15.0},
    "flexible-nonsingular": {"lambda1": 2.5, "lambda2": 1.5, "alpha": 10.0, "delta": 0.08},
    "flexible-singular": {"lambda1": 2.5, "kd": None},
    "flexible-adaptive": {
        "adaptation": 1.0,
        "parameters": "all",
        "carry_estimates": False,
        "motor_reference": "deflected",  # was 'link' (the thesis's): issue 14
    },
}


@pytest.mark.parametrize("name", sorted(DEFAULTS))
def test_defaults_are_the_old_keyword_defaults(name):
    options = LAWS[name].Options()
    for key, value in DEFAULTS[name].items():
        assert getattr(options, key) == value, (name, key)


@pytest.mark.parametrize("name", NAMES)
def test_every_law_names_its_equations(name):
    law = LAWS[name]
    if not law.equations:  # a law from the ILC literature, not the thesis
        assert law.source, name
        return
    for label in law.equations:
        assert re.fullmatch(r"\(\d+\.\d+\)", label), (name, label)
    assert len(set(law.equations)) == len(law.equations)


def test_pd_feedforward_names_its_range_expanded():
    assert LAWS["pd-feedforward"].equations == ("(2.16)", "(2.17)", "(2.18)", "(2.19)", "(2.20)")
    assert "(2.18)" in LAWS["pd-feedforward"].equations


@pytest.mark.parametrize(
    "module", ["feedforward_ilc", "convergence", "flexible_common", "registry", "base"]
)
def test_shared_modules_hold_no_concrete_law(module):
    mod = importlib.import_module(f"replearn.controllers.{module}")
    concrete = [
        obj
        for obj in vars(mod).values()
        if inspect.isclass(obj)
        and issubclass(obj, Controller)
        and obj.__module__ == mod.__name__
        and not inspect.isabstract(obj)
    ]
    assert concrete == [], concrete


def test_options_made_with_an_unknown_name_say_the_closest_one():
    import numpy as np

    from replearn.errors import ReplearnError
    from replearn.runs.config import RunConfig

    with pytest.raises(ReplearnError, match="no option 'trails'. Did you mean 'trials'"):
        RunConfig(trails=3)
    with pytest.raises(ReplearnError, match="no option 'colour'"):
        RunConfig(colour=1)
    made = RunConfig(trials=np.int64(2), dt=np.float32(0.001))  # numpy numbers are numbers
    assert made.trials == 2 and type(made.trials) is int and made.dt == 0.001
