"""Force learning on arms nobody tuned for: the force error never ends above its first trial's.

Per trial the RMS force error (``rms_force_error``, over the law's force mask) is computed
from the measured and the desired force, with default gains and a 0.2 model error, on an
arm of our own with a slide and three revolute joints (tests/data/slide_arm.urdf) and on
the Z1, the Kinova and the UR5; readings in docs/readings.md
(replearn.controllers.adapters.force).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import replearn
from replearn.model.loading import load_robot

SLIDE_ARM = str(Path(__file__).parent / "data" / "slide_arm.urdf")

#: each arm's surface and wall (reachable near its reference posture), 10 N.
SPECS = {
    SLIDE_ARM: {"surface": {"constraint": "plane:z=0.30"}, "wall": {"wall": "x>0.45"}},
    "z1": {"surface": {"constraint": "plane:z=0.15"}, "wall": {"wall": "z<0.25"}},
    "kinova": {"surface": {"constraint": "plane:z=0.30"}, "wall": {"wall": "z<0.3"}},
    "ur5": {"surface": {"constraint": "plane:z=0.30"}, "wall": {"wall": "x>0.7"}},
}
#: the force-capable laws with default gains on each plant (two-mode on a constraint is
#: the ch. 5 law 'constrained'; pd-feedforward there runs over the constraint's adapter).
LAWS = {"surface": ("constrained", "pd-feedforward"), "wall": ("two-mode", "neural-force")}


def rms_force_errors(robot: str, plant: str, law: str, **fields):
    """The RMS force error of each trial, N, computed from the trials' force series; the run."""
    out: list[float] = []

    def on_trial(history) -> None:
        t = history.trials[-1]
        ef = (t.force - t.force_desired)[t.record.force_mask]
        out.append(float(np.sqrt(np.mean(ef**2))))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        h = replearn.run(
            robot, controller=law, model_error=0.2, force=10.0, on_trial=on_trial,
            **SPECS[robot][plant], **fields,
        )  # fmt: skip
    assert np.allclose(out, h.series("rms_force_error"))  # the summary's figure is the same
    return np.array(out), h


def test_the_slide_arm_loads_with_its_prismatic_joint():
    arm = load_robot(SLIDE_ARM)
    assert arm.dof == 4 and arm.joint_names == ["slide", "yaw", "shoulder", "elbow"]
    assert arm.model.joints[1].shortname() == "JointModelPZ"
    assert np.all(np.linalg.eigvalsh(arm.mass_matrix(arm.reference)) > 0)


def test_pd_feedforward_on_a_constraint_ends_below_its_first_force_error():
    # The force memory at t_0 learns the feedback at t_1, the first that answers it: learnt
    # at t itself, the error at t_1 (which no memory at t_1 changes) was summed trial after
    # trial and the force error at the start grew without end.
    f, _ = rms_force_errors(SLIDE_ARM, "surface", "pd-feedforward", trials=8, supervise=False)
    assert f[-1] <= f[0]
    assert np.all(np.diff(f) <= 0)


def test_the_supervisor_compares_the_neural_law_with_its_own_trials_not_the_teacher():
    # On the Kinova's table the task-space teacher (trial 1) tracks the motion 8 x better
    # than the first network: compared with it, every network trial was a rise.
    f, h = rms_force_errors("kinova", "wall", "neural-force", trials=4)
    assert "supervisor" not in h.annotations
    assert f[-1] <= f[0]


@pytest.mark.slow
@pytest.mark.parametrize("supervise", [True, False], ids=["supervised", "as-given"])
@pytest.mark.parametrize(
    ("robot", "plant", "law"),
    [(r, p, law) for r in SPECS for p in LAWS for law in LAWS[p]],
    ids=lambda x: Path(str(x)).stem,
)
def test_the_force_error_never_ends_above_the_first_trial(robot, plant, law, supervise):
    f, _ = rms_force_errors(robot, plant, law, trials=10, supervise=supervise)
    assert f[-1] <= f[0]
