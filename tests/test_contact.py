"""The compliant wall of ch. 9: its force law, the dynamics it adds, its --wall text, its setup."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.loading import load_robot
from replearn.plants.contact import DEFAULT_STIFFNESS, ContactPlant, Wall, normal_mass
from replearn.plants.integrators import rk4
from replearn.scenarios import make_setup
from replearn.scenarios.grammar import parse_wall
from replearn.scenarios.wall import DEFAULT_FORCE
from replearn.scenarios.wall import wall_setup as setup_from_option


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch8")


def test_force_law_is_9_20():
    wall = Wall([0.7, 0, 0], [1, 0, 0], stiffness=5000.0, damping=20.0)
    assert wall.force(-1e-3) == 0.0  # outside: nothing
    assert wall.force(0.0, rate=1.0) == 0.0  # on the plane: nothing yet
    assert wall.force(2e-3) == pytest.approx(10.0)  # K_e (x - X_e)
    assert wall.force(2e-3, rate=0.1) == pytest.approx(12.0)  # + B_e d'
    assert wall.force(1e-4, rate=-10.0) == 0.0  # a wall pushes, never pulls
    assert wall.depth(np.array([0.71, 0.3, -2.0])) == pytest.approx(0.01)
    assert wall.depth_for(10.0) == pytest.approx(2e-3)


def test_wall_refuses_nonsense():
    with pytest.raises(ReplearnError, match="stiffness"):
        Wall([0, 0, 0], [1, 0, 0], stiffness=0.0)
    with pytest.raises(ReplearnError, match="damping"):
        Wall([0, 0, 0], [1, 0, 0], damping=-1.0)
    with pytest.raises(ReplearnError, match="normal"):
        Wall([0, 0, 0], [0, 0, 0])
    with pytest.raises(ReplearnError, match="point"):
        Wall([0, np.nan, 0], [1, 0, 0])


@pytest.mark.parametrize("name", ["two_link_ch8", "panda"])
def test_derivative_is_aba_with_the_walls_push(name):
    """q'' = FD(q, q', u - J^T n F): the push opposes penetration, with F from the depth."""
    robot = load_robot(name)
    rng = np.random.default_rng(1)
    q = robot.reference + 0.3 * rng.standard_normal(robot.dof)
    v = rng.standard_normal(robot.dof)
    u = rng.standard_normal(robot.dof)
    p = robot.frame_position(q)
    normal = np.array([0.3, -0.2, 0.9])
    normal /= np.linalg.norm(normal)
    wall = Wall(p - 0.004 * normal, normal, stiffness=3e3, damping=15.0)
    plant = ContactPlant(robot, wall)
    x = np.concatenate([q, v])
    Jn = normal @ robot.frame_jacobian(q)[:3]
    force = 3e3 * 0.004 + 15.0 * (Jn @ v)
    assert force > 0
    expected = robot.forward_dynamics(q, v, u - force * Jn)
    np.testing.assert_allclose(plant.derivative(x, u)[robot.dof :], expected, atol=1e-9)
    assert plant.measure(x, u).force == pytest.approx([force])
    # Moved out of the wall, the robot is free.
    free = ContactPlant(robot, Wall(p + 0.01 * normal, normal))
    np.testing.assert_allclose(
        free.derivative(x, u)[robot.dof :], robot.forward_dynamics(q, v, u), atol=1e-12
    )
    assert free.measure(x, u).force == pytest.approx([0.0])


def test_energy_is_kept_on_an_undamped_wall(arm):
    """Falling on the wall and bouncing, unforced: kinetic + gravity + spring energy is kept."""
    wall = Wall([0.55, 0, 0], [1, 0, 0], stiffness=2e4)
    plant = ContactPlant(arm, wall)
    q0 = np.array([-0.8, 1.9])
    x = np.concatenate([q0, [3.0, -1.0]])
    u = np.zeros(2)  # unforced

    def energy(x):
        q, v = x[:2], x[2:]
        kinetic = 0.5 * v @ arm.mass_matrix(q) @ v
        gravity = pin.computePotentialEnergy(arm.model, arm.data, arm.configuration(q))
        d = wall.depth(arm.frame_position(q))
        return kinetic + gravity + (0.5 * wall.stiffness * d * d if d > 0 else 0.0)

    e0, touched = energy(x), 0
    for _ in range(3000):
        x = rk4(plant, x, u, 1e-4)
        touched += plant.contact_force(x) > 0
    assert touched > 50, "the test must hit the wall"
    assert abs(energy(x) - e0) < 1e-4 * max(1.0, abs(e0))


def test_parse_wall_forms():
    wall, frame = parse_wall("x=0.5")
    np.testing.assert_allclose(wall.point, [0.5, 0, 0])
    np.testing.assert_allclose(wall.normal, [1, 0, 0])
    assert (wall.stiffness, wall.damping, frame) == (DEFAULT_STIFFNESS, 0.0, None)
    assert parse_wall("x>0.5:k=5000")[0].stiffness == 5000.0
    table, _ = parse_wall("z<0.3:d=20")
    np.testing.assert_allclose(table.normal, [0, 0, -1])
    assert table.depth(np.array([0, 0, 0.29])) == pytest.approx(0.01)
    assert table.damping == 20.0
    plane, frame = parse_wall("plane:n=0,0,-2:p=0,0,0.3:frame=tip:k=3e4")
    np.testing.assert_allclose(plane.normal, [0, 0, -1])
    assert frame == "tip" and plane.stiffness == 3e4
    offset, _ = parse_wall("plane:n=1,1,0:p=0.5")
    assert offset.depth(np.array([0.5, 0.5, 0]) / np.sqrt(2)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    "text",
    [
        "",
        "q=1",
        "x=a",
        "x=1,2",
        "plane:n=0,0,0:p=1",
        "plane:p=1",
        "plane:n=1,0,0:p=1,2",
        "x=1:k=-1",
        "x=1:k=0",
        "x=1:d=-2",
        "x=1:foo=2",
        "x=1:n=1,0,0",
        "x=1:k=1:k=2",
        "x=inf",
    ],
)
def test_parse_wall_refuses_bad_text_and_says_the_syntax(text):
    with pytest.raises(ReplearnError, match="--wall") as info:
        parse_wall(text)
    assert "x>0.5" in str(info.value)


@pytest.mark.parametrize("name,text", [("two_link_ch8", "x=0.7"), ("panda", "z<0.3:k=2e4")])
def test_setup_starts_pressed_and_moves_along_the_wall(name, text):
    robot = load_robot(name)
    setup = setup_from_option(robot, text, force=None, duration=1.0, dt=2e-3)
    plant, traj = setup.plant, setup.trajectory
    assert plant.kind == "contact"
    assert setup.force.shape == (traj.t.size, 1)
    np.testing.assert_allclose(setup.force, DEFAULT_FORCE)
    x = plant.initial_state(traj.q[0], traj.v[0])
    assert plant.measure(x, np.zeros(robot.dof)).force[0] == pytest.approx(DEFAULT_FORCE, rel=1e-5)
    wall = plant.wall
    depths = [wall.depth(robot.frame_position(q)) for q in traj.q]
    np.testing.assert_allclose(depths, wall.depth_for(DEFAULT_FORCE), atol=1e-8)
    path = np.array([robot.frame_position(q) for q in traj.q])
    travel = path[-1] - path[0]
    assert np.linalg.norm(travel) > 0.02
    assert abs(travel @ wall.normal) < 1e-8
    np.testing.assert_allclose(traj.v[[0, -1]], 0.0, atol=1e-4)  # rest to rest (to O(dt^2))
    assert setup.plant.spec.wall is wall and setup.plant.spec.frame == robot.ee_frame
    np.testing.assert_allclose(setup.reference.force_axes, [wall.normal])


def test_make_setup_reaches_the_wall_and_takes_the_force(arm):
    setup = make_setup(arm, wall="x=0.6:k=2e4", force=4.0)
    np.testing.assert_allclose(setup.force, 4.0)
    x = setup.plant.initial_state(setup.trajectory.q[0], setup.trajectory.v[0])
    assert setup.plant.contact_force(x) == pytest.approx(4.0, rel=1e-5)


def test_setup_refuses_unreachable_walls_and_bad_forces(arm):
    with pytest.raises(ReplearnError, match="out of reach"):
        setup_from_option(arm, "x=3.0")
    with pytest.raises(ReplearnError, match="force"):
        setup_from_option(arm, "x=0.7", force=-1.0)
    with pytest.raises(ReplearnError, match="frame"):
        setup_from_option(arm, "x=0.7:frame=nothing")


def test_stiff_wall_warns_about_the_step(arm):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup_from_option(arm, "x=0.7:k=1e9", duration=0.2)
    assert any(issubclass(w.category, ReplearnWarning) and "--dt" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        setup_from_option(arm, "x=0.7:k=1e4", duration=0.2)


def test_contact_frequency_is_sqrt_k_over_m(panda):
    wall = Wall([0, 0, 0.3], [0, 0, -1], stiffness=4e4)
    plant = ContactPlant(panda, wall)
    q = panda.reference
    m = normal_mass(panda, panda.ee_frame, q, wall.normal)
    assert 0 < m < 50
    assert plant.contact_frequency(q) == pytest.approx(np.sqrt(4e4 / m))


def test_a_run_on_a_wall_reports_the_force_error():
    import replearn

    history = replearn.run(
        "two_link_ch8", controller="task-space", wall="x=0.7", trials=1, duration=0.3
    )
    entry = history.to_dict()["trials"][0]
    assert entry["mean_abs_force_error"] > 0
    assert history.resolved.plant == "contact"
    assert history.to_dict()["resolved"]["force_axes"] == [[1.0, 0.0, 0.0]]
