"""The check's robust figure: the worst over a band of plant models, the law's gains nominal."""

import numpy as np
import pytest

from replearn import load_robot
from replearn.cli import main
from replearn.controllers import make_controller
from replearn.errors import ReplearnError
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.runs.check import CheckOptions, band_corners, check, robust_check
from replearn.runs.loop import learn


@pytest.fixture(scope="module")
def two_link():
    robot = load_robot("two_link_ch4")
    return RigidPlant(robot), default_motion(robot, duration=1.0), robot.nominal(0.2)


@pytest.mark.parametrize(
    "law, gains",
    [
        ("pd-feedforward", {"qfilter": 0}),
        ("pd-feedforward", {}),
        ("two-mode", {}),
        ("arimoto-pd", {}),
        ("norm-optimal", {}),
        ("gradient", {"qfilter": 0}),
    ],
)
def test_band_of_one_is_the_nominal(two_link, law, gains):
    """A band of 1:1 is one plant model, a copy of the nominal one: the nominal figures.

    Through the other path for the model-based laws (the plant's G apart from the law's,
    the cross term G^H Q G_p): the same numbers to rounding.
    """
    plant, tr, model = two_link
    nominal = check(plant, make_controller(law, **gains), tr, model)
    band = robust_check(plant, make_controller(law, **gains), tr, model, CheckOptions(band="1:1"))
    assert len(band.cases) == 1
    assert band.verdict == nominal.verdict
    assert band.norm == pytest.approx(nominal.norm, rel=1e-9)
    assert band.radius == pytest.approx(nominal.radius, rel=1e-9)


def test_band_with_a_diverging_plant_says_so_and_the_run_grows(two_link):
    """Arimoto-d with gamma = 1.5 (Gamma = 1.5 M~): on the nominal model I - C B Gamma =
    -0.5, rho 0.5; on a plant with half the model's inertia, I - 2 x 1.5 = -2, rho 2. The band
    0.5:2 finds it at 'all x 0.5'; 0.8:1.25 does not (rho 1 - 1.5 / 0.8 = -0.875). The law
    (given the nominal model) run on that half-inertia plant grows."""
    plant, tr, _ = two_link
    robot = plant.robot
    nominal = check(plant, make_controller("arimoto-d", gamma=1.5), tr, robot)
    assert nominal.converges and nominal.radius == pytest.approx(0.5, abs=0.02)
    band = robust_check(plant, make_controller("arimoto-d", gamma=1.5), tr, robot)
    label, worst = band.worst
    assert band.verdict == "diverges" and label == "all x 0.5"
    assert worst.radius == pytest.approx(2.0, abs=0.1)
    assert "diverges" in band.report() and "all x 0.5" in band.report()
    narrow = robust_check(
        plant, make_controller("arimoto-d", gamma=1.5), tr, robot, CheckOptions(band="0.8:1.25")
    )
    assert narrow.verdict in ("converges", "converges monotonically")
    assert narrow.radius == pytest.approx(0.875, abs=0.03)
    half = RigidPlant(robot.with_bodies_scaled([0.5] * robot.dof))
    law = make_controller("arimoto-d", gamma=1.5)
    history = learn(half, law, tr, robot, trials=10, supervise=False)
    rms = list(history.series("rms_error"))
    print("rms over the trials on the half-inertia plant:", [f"{e:.3g}" for e in rms])
    assert rms[-1] > 10 * min(rms)


def test_the_law_keeps_its_nominal_gains(two_link):
    """beta=auto is chosen on the nominal model, whatever plant model the band checks."""
    plant, tr, model = two_link
    law = make_controller("pd-feedforward", beta="auto")
    with pytest.warns(Warning):
        check(plant, law, tr, model)
    beta = law.beta
    scaled = model.with_bodies_scaled([2.0] * model.dof)
    with pytest.warns(Warning):
        moved = check(plant, law, tr, model, plant_model=scaled)
    assert law.beta == beta
    with pytest.warns(Warning):
        nominal = check(plant, law, tr, model)
    assert moved.norm != pytest.approx(nominal.norm, rel=1e-3)


def test_corners_and_band_text():
    corners = band_corners(3, 0.5, 2.0, count=4, seed=0)
    factors = [f for _, f in corners]
    assert factors[:4] == [(0.5,) * 3, (2.0,) * 3, (0.5, 2.0, 0.5), (2.0, 0.5, 2.0)]
    assert len(set(factors)) == len(factors)  # no corner twice
    assert all(set(f) <= {0.5, 2.0} for f in factors)
    assert [f for _, f in band_corners(2, 1.0, 1.0)] == [(1.0, 1.0)]
    for bad in ("2:3", "0.5", "a:b", "0:2", "0.5:inf"):
        with pytest.raises(ReplearnError, match="LOW:HIGH"):
            CheckOptions(band=bad)


def test_model_ilc_exact_band_of_one_is_the_nominal(two_link):
    """--exact: gradient's lifted map with the plant's G apart (its own G kept)."""
    plant, _, model = two_link
    tr = default_motion(plant.robot, duration=0.3)
    nominal = check(plant, make_controller("gradient", qfilter=0), tr, model, exact=True)
    one = robust_check(
        plant, make_controller("gradient", qfilter=0), tr, model, CheckOptions(band="1:1"),
        exact=True,
    )  # fmt: skip
    assert one.norm == pytest.approx(nominal.norm, rel=1e-6)
    assert np.isfinite(one.radius)


def test_cli_check_prints_the_robust_line(capsys):
    args = ["check", "two_link_ch4", "--controller", "arimoto-d", "--duration", "1"]
    assert main([*args, "--gain", "gamma=1.5"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "verdict: converges monotonically"
    assert out[-1].startswith("robust over inertia x0.5 to x2 (4 models): worst verdict 'diverges'")
    assert main([*args, "--band", "1:1"]) == 0
    assert "robust" not in capsys.readouterr().out
    assert main([*args, "--band", "2:3"]) == 2
    assert "LOW:HIGH" in capsys.readouterr().err
