"""Every law over every plant: the adapters (controllers.adapters) and the law x plant matrix."""

import warnings

import numpy as np
import pytest

import replearn
from replearn.controllers import controller_class, controller_classes, make_controller
from replearn.controllers.adapters import OverConstraint, OverFlexible, OverWall, adapt, refusal
from replearn.controllers.constrained import ConstrainedLearning
from replearn.controllers.matrix import PLANT_COLUMNS, cell, plant_matrix
from replearn.controllers.pd import PD
from replearn.controllers.task_space_teacher import TaskSpaceTeacher
from replearn.controllers.two_mode import TwoMode
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.trajectory import named_trajectory
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant
from replearn.runs.history import RunStatus
from replearn.runs.loop import learn
from replearn.scenarios import make_setup

FLAGS = {
    "rigid": {},
    "flexible": {"flexible": "1e4,0.1"},
    "constraint": {"constraint": "plane:z=0.30", "force": 10.0},
    "wall": {"wall": "x>0.7", "force": 10.0},
}


def ratio(history, key="rms_error"):
    """Last trial's figure over the first's."""
    return history.trials[-1].metrics()[key] / history.trials[0].metrics()[key]


# -- the adapters against what they claim ------------------------------------------------------


def test_flexible_adapter_with_stiff_springs_reproduces_the_rigid_tracking():
    """Exact model, K large: the law over the springs tracks as it does on the rigid arm."""
    arm = load_robot("two_link_ch8")
    traj = named_trajectory("ch8", arm, 0.5, 1e-3)
    stiff = FlexiblePlant(arm, 1e5, 0.05)  # sqrt(K / J) = 1400 rad/s, above the fast mode
    rigid = RigidPlant(stiff.rigid_limit())
    over = learn(stiff, PD(), traj, arm, trials=1).trials[0]
    on = learn(rigid, PD(), traj, stiff.rigid_limit(), trials=1).trials[0]
    e_over, e_on = over.metrics()["rms_error"], on.metrics()["rms_error"]
    assert e_on > 1e-4  # the PD alone leaves an error to compare
    assert abs(e_over - e_on) < 0.05 * e_on
    assert np.max(np.abs(over.q - on.q)) < 0.05 * np.max(np.abs(on.error))


def test_flexible_adapter_without_its_fast_loop_tracks_worse():
    """The fast loop matters: with K_T = K_v = 0 the soft springs ring and the error grows."""
    arm = load_robot("two_link_ch8")
    traj = named_trajectory("ch8", arm, 0.5, 1e-3)
    plant = FlexiblePlant(arm, 1e3, 0.1)
    with_loop = learn(plant, adapt(PD(), plant), traj, arm, trials=1).trials[0]
    bare = OverFlexible(PD(), torque_gain=0.0, spring_damping=0.0)
    without = learn(plant, bare, traj, arm, trials=1).trials[0]
    assert with_loop.metrics()["rms_error"] < 0.8 * without.metrics()["rms_error"]


def test_fast_loop_gains_follow_K_J_and_dt():
    from replearn.controllers.adapters.flexible import fast_loop_gains

    kt, kv = fast_loop_gains(np.array([1e4, 1e4]), np.array([1.0, 1e-3]), 1e-3, None)
    # J = 1: sqrt(K/J) = 100 < 250 rad/s, raised by K_T; J = 1e-3: 3162 rad/s, K_T = 0.
    assert kt[0] == pytest.approx(250.0**2 * 1.0 / 1e4 - 1.0)
    assert kt[1] == 0.0
    assert np.all(kv * 1e-3 / np.array([1.0, 1e-3]) <= 0.5 + 1e-12)


def test_constraint_adapter_commands_the_desired_force_on_the_exact_model(panda):
    """No force feedback, no memory, exact model: the measured lambda is lambda_d."""
    setup = make_setup(panda, constraint="plane:z=0.30", force=10.0, duration=0.3)
    law = OverConstraint(PD(), force_ki=0.0, force_kp=0.0, force_learning=0.0)
    trial = learn(setup.plant, law, setup.reference, panda, trials=1).trials[0]
    error = np.abs(trial.force[1:] - trial.force_desired[1:])
    assert np.mean(error) < 1e-2 * 10.0
    # With 20 % model error and the same settings the force is off: the loop is needed.
    nominal = panda.nominal(0.2)
    off = learn(setup.plant, law, setup.reference, nominal, trials=1).trials[0]
    assert np.mean(np.abs(off.force[1:] - off.force_desired[1:])) > 5 * np.mean(error)
    closed = learn(setup.plant, adapt(PD(), setup.plant), setup.reference, nominal, trials=1)
    closed_error = closed.trials[0].metrics()["mean_abs_force_error"]
    assert closed_error < 0.2 * np.mean(np.abs(off.force[1:] - off.force_desired[1:]))


def test_constraint_adapter_leaves_the_motion_to_the_inner_law(panda):
    """On a rigid constraint N^T mu changes lambda only: the motion is the inner law's."""
    setup = make_setup(panda, constraint="plane:z=0.30", force=10.0, duration=0.3)
    a = learn(setup.plant, OverConstraint(PD(), force_ki=0.0), setup.reference, panda, trials=1)
    b = learn(setup.plant, OverConstraint(PD(), force_kp=0.5), setup.reference, panda, trials=1)
    assert np.max(np.abs(a.trials[0].q - b.trials[0].q)) < 1e-6


def test_wall_adapter_holds_the_desired_force_on_the_exact_model(panda):
    setup = make_setup(panda, wall="x>0.7", force=10.0, duration=0.6)
    law = OverWall(PD(), force_ki=0.0, force_learning=0.0)
    trial = learn(setup.plant, law, setup.reference, panda, trials=1).trials[0]
    late = slice(len(trial.t) // 2, None)
    assert np.mean(np.abs(trial.force[late] - trial.force_desired[late])) < 0.05 * 10.0


def test_force_memory_lowers_the_force_error_across_trials(panda):
    setup = make_setup(panda, constraint="plane:z=0.30", force=10.0, duration=0.3)
    nominal = panda.nominal(0.2)
    h = learn(setup.plant, adapt(PD(), setup.plant), setup.reference, nominal, trials=3)
    assert ratio(h, "mean_abs_force_error") < 0.7
    none = OverConstraint(PD(), force_learning=0.0)
    h0 = learn(setup.plant, none, setup.reference, nominal, trials=3)
    assert ratio(h0, "mean_abs_force_error") == pytest.approx(1.0, rel=1e-6)


# -- the registry, learn() and the config give the adapted law ---------------------------------


def test_make_controller_adapts_a_rigid_law_and_splits_the_options():
    law = make_controller("two-mode", FlexiblePlant, bandwidth=12.0, torque_gain=2.0)
    assert isinstance(law, OverFlexible) and isinstance(law.inner, TwoMode)
    assert law.inner.options.bandwidth == 12.0 and law.options.torque_gain == 2.0
    assert law.name == "two-mode"
    assert isinstance(make_controller("pd", ConstrainedPlant, force_ki=5.0), OverConstraint)
    assert isinstance(make_controller("sadegh", ContactPlant), OverWall)
    assert isinstance(make_controller("task-space", ContactPlant), TaskSpaceTeacher)  # native
    with pytest.raises(ReplearnError, match="no option 'force_ki'"):
        make_controller("pd", RigidPlant, force_ki=5.0)


def test_two_mode_on_a_constraint_is_the_thesis_ch5_law():
    assert controller_class("two-mode", ConstrainedPlant) is ConstrainedLearning
    assert isinstance(make_controller("two-mode", ConstrainedPlant), ConstrainedLearning)
    # its no-memory relative runs over the projection (the comparison of the thesis's claim)
    assert isinstance(make_controller("two-mode-single", ConstrainedPlant), OverConstraint)


def test_the_config_checks_the_adapter_options():
    from replearn.runs.api import config_of

    config = config_of("panda", controller="pd", flexible="1e4", gains={"torque_gain": 1.0})
    assert config.gains == {"torque_gain": 1.0}
    with pytest.raises(ReplearnError, match="no option 'torque_gain'"):
        config_of("panda", controller="pd", gains={"torque_gain": 1.0})


# -- the matrix ---------------------------------------------------------------------------------

CELLS = [(name, column, plant) for name in controller_classes() for column, plant in PLANT_COLUMNS]


@pytest.mark.parametrize(("name", "column", "plant"), CELLS)
def test_every_cell_runs_or_gives_its_reason(name, column, plant, panda):
    """A cell that says it runs runs (2 trials of 0.3 s on the Panda); the others refuse."""
    text = cell(name, plant)
    if text.startswith("no: "):
        reason = refusal(controller_class(name, plant), plant)
        assert reason and text[4:] in reason
        with pytest.raises(ReplearnError, match="does not run on a"):
            replearn.run(panda, controller=name, trials=2, duration=0.3, **FLAGS[column])
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        h = replearn.run(
            panda, controller=name, trials=2, duration=0.3, model_error=0.2, **FLAGS[column]
        )
    assert h.status is RunStatus.COMPLETE and len(h.trials) == 2
    assert all(np.isfinite(t.metrics()["rms_error"]) for t in h.trials)
    if column in ("constraint", "wall"):
        assert np.isfinite(h.trials[-1].metrics()["mean_abs_force_error"])


def test_the_matrix_has_every_law_and_the_reasons():
    text = plant_matrix()
    for name in controller_classes():
        assert name in text
    assert "constrained: its reduced form" in text
    assert cell("two-mode", ConstrainedPlant) == "as constrained"
    assert cell("two-mode", FlexiblePlant).startswith("runs")
    assert cell("flexible-singular", RigidPlant).startswith("no: ")


# -- what the issue asked to show (model error 0.2, 10 trials, default gains) ------------------


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5", "panda"])
@pytest.mark.parametrize(("law", "bar"), [("two-mode", 0.05), ("pd-feedforward", 0.10),
                                          ("arimoto-pd", 0.10)])  # fmt: skip
def test_laws_over_flexible_joints_learn(robot, law, bar):
    h = replearn.run(robot, controller=law, flexible="1e4,0.1", trials=10, model_error=0.2)
    assert ratio(h) <= bar


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_two_mode_on_a_constraint_learns_motion_and_force(robot):
    h = replearn.run(robot, controller="two-mode", constraint="plane:z=0.30", force=10,
                     trials=10, model_error=0.2)  # fmt: skip
    assert h.controller == "constrained"
    assert ratio(h) <= 0.05
    assert ratio(h, "mean_abs_force_error") <= 0.15


@pytest.mark.slow
@pytest.mark.parametrize(
    ("law", "without"),
    [("two-mode", "two-mode-single"), ("pd-feedforward", "pd"), ("neural", "pd")],
)
def test_learning_beats_a_law_without_memory_on_a_constraint(law, without):
    """The thesis's claim: after 10 trials the learning law's error is below the other's."""
    runs = {
        name: replearn.run(
            "panda",
            controller=name,
            constraint="plane:z=0.30",
            force=10,
            trials=10,
            model_error=0.2,
        )  # fmt: skip
        for name in (law, without)
    }
    last = {name: h.trials[-1].metrics()["rms_error"] for name, h in runs.items()}
    assert last[law] < 0.5 * last[without]


def test_a_law_that_does_not_work_on_a_plant_is_refused_with_what_was_measured():
    with pytest.raises(ReplearnError, match="acceleration feedback") as info:
        replearn.run("panda", controller="high-gain", wall="z<0.3", trials=1, duration=0.3)
    assert "\n" not in str(info.value) and "wall" in str(info.value)
