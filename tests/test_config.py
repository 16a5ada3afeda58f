"""RunConfig: one checked description of a run, through JSON, TOML, the CLI and Python."""

import json
from pathlib import Path

import pytest

import replearn
from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.runs.config import PlantConfig, RunConfig, load_config
from replearn.runs.history import History, RunStatus

#: a result JSON of replearn before ``resolved`` (the run's facts at the top level, status as
#: text), made by `replearn run two_link_ch4 --trials 3 --duration 0.5 --json ...`.
OLD_RESULT = Path(__file__).parent / "data" / "result_before_resolved.json"

QUICK = ["--trials", "2", "--duration", "0.3", "--quiet"]


def test_defaults_are_the_readme_default():
    c = RunConfig()
    assert (c.robot, c.controller, c.trials, c.dt, c.model_error) == (
        "two_link_ch4",
        "two-mode",
        10,
        1e-3,
        0.2,
    )
    assert c.plant == PlantConfig("rigid", "", None)


def test_json_and_toml_round_trip_every_field(tmp_path):
    c = RunConfig(
        robot="panda",
        controller="pd-feedforward",
        trials=3,
        duration=0.5,
        noise=True,
        seed=7,
        stop_rms=1e-6,
        lock=("panda_joint7",),
        gains={"beta": 0.5, "kp": [1, 2, 3, 4, 5, 6, 7]},
        plant=PlantConfig("constraint", "plane:z=0.30", 10),
    )
    assert RunConfig.from_dict(json.loads(c.to_json())) == c
    path = tmp_path / "run.toml"
    path.write_text(c.to_toml())
    assert load_config(path) == c
    assert c.gains == {"beta": 0.5, "kp": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]}


def test_gains_from_text_and_from_numbers_are_the_same_config():
    text = RunConfig(controller="pd", gains={"kp": "400,200", "bandwidth": "12"})
    numbers = RunConfig(controller="pd", gains={"kp": [400, 200], "bandwidth": 12})
    assert text == numbers


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"trials": 0}, "trials"),
        ({"trials": 2.5}, "whole number"),
        ({"dt": -1e-3}, "dt"),
        ({"dt": float("nan")}, "finite"),
        ({"seed": -1}, "seed"),
        ({"stop_rms": -1.0}, "stop_rms"),
        ({"stop_rms": float("nan")}, "finite"),
        ({"model_error": 1.5}, "model_error"),
        ({"noise": 0.5}, "on or off"),
        ({"controller": ""}, "controller is empty"),
        ({"robot": " "}, "robot is empty"),
        ({"controller": None}, "None"),
        ({"gains": [1, 2]}, "gains are options by name"),
        ({"gains": {"beta": "fast"}, "controller": "pd-feedforward"}, "beta"),
        ({"gains": {"nonsense": 1}}, "nonsense"),
        ({"duration": 10.0, "dt": 1e-6}, "cap"),
        ({"integrator": "rk45"}, "rk4"),
    ],
)
def test_bad_fields_are_one_line_errors(fields, match):
    with pytest.raises(ReplearnError, match=match) as info:
        RunConfig(**fields)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"trials": "3"}, "trials is a number"),
        ({"dt": "0.001"}, "dt is a number"),
        ({"noise": "yes"}, "noise is on or off"),
        ({"trajectory_name": "ch4"}, "no argument trajectory_name"),
        ({"flexible": ""}, "--flexible needs a value"),
        ({"flexible": "1e4", "wall": "x>0.7"}, "choose one of"),
        ({"force": 10.0}, "needs a surface"),
    ],
)
def test_replearn_run_refuses_bad_arguments_before_any_trial(kwargs, match):
    with pytest.raises(ReplearnError, match=match):
        replearn.run("two_link_ch4", **kwargs)


def test_a_result_json_runs_its_config_again(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert (
        main(["run", "two_link_ch8", "--controller", "pd-feedforward", *QUICK, "--json", str(a)])
        == 0
    )
    assert main(["run", "--config", str(a), "--json", str(b), "--quiet"]) == 0
    first, again = json.loads(a.read_text()), json.loads(b.read_text())
    assert first["trials"] == again["trials"] and first["config"] == again["config"]
    assert first["status"] == {"state": "complete", "reason": None}
    assert first["config"]["robot"] == "two_link_ch8"
    assert list(first) == ["config", "resolved", "status", "trials"]


def test_an_older_result_json_runs_its_config_again_to_the_same_trials(tmp_path, capsys):
    old = json.loads(OLD_RESULT.read_text())
    assert "resolved" not in old and old["status"] == "complete"  # the older layout
    out = tmp_path / "again.json"
    assert main(["run", "--config", str(OLD_RESULT), "--quiet", "--json", str(out)]) == 0
    again = json.loads(out.read_text())
    assert len(again["trials"]) == len(old["trials"]) == 3
    for before, now in zip(old["trials"], again["trials"], strict=True):
        assert set(before) <= set(now)
        for key, value in before.items():
            assert now[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert again["resolved"]["duration"] == old["duration"] == 0.5
    # read as version 2 with 0.1's defaults where they changed: no Q-filter, no supervisor
    upgraded = {**old["config"], "version": 2, "gains": {"qfilter": 0.0}}
    assert {k: v for k, v in again["config"].items() if k in old["config"]} == upgraded
    assert again["config"]["supervise"] is False
    read = History.from_dict(old)  # the older layout read as a History of figures
    assert read.status is RunStatus.COMPLETE and read.resolved.trajectory == "ch4"
    assert read.series("rms_error") == [t["rms_error"] for t in old["trials"]]


def test_a_toml_written_by_hand_is_the_run_of_the_same_flags(tmp_path, capsys):
    toml = tmp_path / "run.toml"
    toml.write_text(
        'robot = "two_link_ch8"\ncontroller = "pd"\ntrials = 2\nduration = 0.3\nseed = 3\n'
        "noise = true\n\n[gains]\nkp = [400, 200]\n\n[plant]\n"
        'kind = "wall"\nspec = "x>0.7"\nforce = 5.0\n'
    )
    by_file, by_flags = tmp_path / "f.json", tmp_path / "g.json"
    assert main(["run", "--config", str(toml), "--quiet", "--json", str(by_file)]) == 0
    flags = ["two_link_ch8", "--controller", "pd", "--seed", "3", "--noise"]
    flags += ["--gain", "kp=400,200", "--wall", "x>0.7", "--force", "5"]
    assert main(["run", *flags, *QUICK, "--json", str(by_flags)]) == 0
    assert json.loads(by_file.read_text()) == json.loads(by_flags.read_text())


def test_flags_beside_a_config_change_it(tmp_path, capsys):
    toml = tmp_path / "run.toml"
    RunConfig(robot="two_link_ch8", controller="pd", trials=3, duration=0.3).to_toml()
    toml.write_text(RunConfig(robot="two_link_ch8", controller="pd", duration=0.3).to_toml())
    out = tmp_path / "out.json"
    assert main(["run", "--config", str(toml), "--trials", "2", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert len(data["trials"]) == 2 and data["config"]["trials"] == 2


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('trials = "many"', "trials"),
        ("robot = ", "not valid TOML"),
        ('version = 9\nrobot = "panda"', "layout version 9"),
        ('robt = "panda"', "unknown field"),
    ],
)
def test_bad_config_files_are_one_line_errors(tmp_path, capsys, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["run", "--config", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1


def test_the_history_embeds_the_config_it_was_run_from():
    config = RunConfig(robot="two_link_ch4", controller="pd", trials=2, duration=0.3)
    history = replearn.run(config)
    assert history.config == config
    assert history.to_dict()["config"] == config.to_dict()
    assert replearn.run(config, trials=1).config == config.with_changes(trials=1)
