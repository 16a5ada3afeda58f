"""Constraints, the McClamroch-Wang reduced form and the constrained plant (thesis ch. 5).

Jacobians against finite differences at seeded random postures, the thesis's (5.64)-(5.67),
Property 2 at random states, the contact force against statics worked out by hand, and the
constraint violation over a 2 s trial at dt = 1 ms.
"""

import json

import numpy as np
import pytest

from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.model.constraints import (
    Circle,
    FrameConstraint,
    FunctionConstraint,
    Plane,
    Sphere,
    Stacked,
)
from replearn.model.loading import load_robot
from replearn.model.reduced_form import ReducedForm, slotine_li_regressor
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.integrators import rk4
from replearn.scenarios.grammar import parse_surface
from replearn.scenarios.surface import starts_on_surface, surface_curve
from replearn.scenarios.surface import surface_setup as setup_from_option

G = 9.81
M1, M2, L = 2.0, 2.5, 0.6  # two_link_ch5


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch5")


def numeric_jacobian(f, q, h=1e-6):
    return np.stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)], axis=1)


# -- surfaces --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "surface",
    [
        Plane((0.1, -0.2, 0.3), (1.0, 2.0, -0.5)),
        Sphere((0.3, 0.1, -0.2), 0.4, sign=-1.0),
        Circle((0.2, 0.0, 0.1), 0.5, (0.0, 0.3, 1.0)),
    ],
    ids=["plane", "sphere", "circle"],
)
def test_surface_gradient_and_hessian_match_finite_differences(surface):
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = rng.normal(size=3)
        grad = numeric_jacobian(surface.value, p)
        assert np.allclose(surface.gradient(p), grad, atol=1e-8)
        hess = np.stack(
            [
                numeric_jacobian(lambda x, k=k: surface.gradient(x)[k], p)
                for k in range(surface.equations)
            ]
        )
        assert np.allclose(surface.hessian(p), hess, atol=1e-6)


def test_surfaces_have_a_unit_gradient_on_them_and_face_the_robot():
    sphere = Sphere((0.0, 0.0, 0.0), 0.5)
    p = np.array([0.3, 0.0, 0.4])  # on the sphere
    assert abs(sphere.value(p)[0]) < 1e-15
    assert np.isclose(np.linalg.norm(sphere.gradient(p)), 1.0)
    inside = sphere.facing(np.zeros(3))
    assert inside.sign == -1.0 and inside.value(np.zeros(3))[0] > 0
    plane = Plane((0, 0, 0.3), (0, 0, 1)).facing(np.array([0.0, 0.0, 0.1]))
    assert np.allclose(plane.normal, [0, 0, -1])


def test_parse_surface_forms_and_refusals():
    plane, frame = parse_surface("plane:z=0.30")
    assert frame is None and np.allclose(plane.point, [0, 0, 0.3])
    assert np.allclose(plane.normal, [0, 0, 1])
    plane, _ = parse_surface("plane:p=0.5,0,0:n=-1,0,0:frame=tip")
    assert np.allclose(plane.normal, [-1, 0, 0])
    sphere, frame = parse_surface("sphere:c=0.5,0,0.3:r=0.2:frame=panda_hand")
    assert isinstance(sphere, Sphere) and sphere.radius == 0.2 and frame == "panda_hand"
    circle, _ = parse_surface("circle:c=0,0,0:r=0.8")
    assert isinstance(circle, Circle) and np.allclose(circle.normal, [0, 1, 0])
    for bad in (
        "cube:a=1",
        "plane:z=abc",
        "plane:z=1:x=2",
        "sphere:c=1,2:r=1",
        "sphere:c=0,0,0",
        "sphere:c=0,0,0:r=-1",
        "plane:z=0.3:colour=red",
        "plane:z",
    ):
        with pytest.raises(ReplearnError):
            parse_surface(bad)


# -- constraints in joint space --------------------------------------------------------------
CASES = [
    ("two_link_ch5", Circle((0.0, 0.0, 0.0), 0.85), 1),
    ("two_link_ch5", Plane((0.9, 0.0, 0.0), (-1.0, 0.0, 0.0)), 1),
    ("panda", Plane((0.0, 0.0, 0.3), (0.0, 0.0, 1.0)), 1),
    ("panda", Sphere((0.4, 0.0, 0.3), 0.2), 1),
    ("panda", Circle((0.4, 0.0, 0.3), 0.2, (0.0, 0.0, 1.0)), 2),
    ("ur5", Circle((0.3, 0.2, 0.3), 0.25, (0.0, 0.0, 1.0)), 2),
]


@pytest.mark.parametrize(
    "name,surface,m", CASES, ids=[f"{c[0]}-{type(c[1]).__name__}-{i}" for i, c in enumerate(CASES)]
)
def test_frame_constraint_jacobian_rate_and_drift_match_finite_differences(name, surface, m):
    robot = load_robot(name)
    c = FrameConstraint(robot, surface)
    assert c.m == m and c.pressing[0] == 1.0
    rng = np.random.default_rng(1)
    for _ in range(4):
        q = robot.reference + 0.4 * rng.standard_normal(robot.dof)
        v = rng.standard_normal(robot.dof)
        J = c.jacobian(q)
        assert np.allclose(J, numeric_jacobian(c.phi, q), atol=1e-7)
        rate = c.jacobian_rate(q, v)
        h = 1e-6
        assert np.allclose(
            rate, (c.jacobian(q + h * v) - c.jacobian(q - h * v)) / (2 * h), atol=1e-6
        )
        phi, J2, drift = c.evaluate(q, v)
        assert np.allclose(phi, c.phi(q)) and np.allclose(J2, J)
        assert np.allclose(drift, rate @ v, atol=1e-10)
        assert np.allclose(c.drift(q, v), drift)


def test_the_thesis_circle_is_one_equation_with_the_thesis_phi_and_jacobian(arm):
    """(5.64) phi = 2L^2 + 2L^2 cos q2 - r^2 and (5.66) J = [0, -2L^2 sin q2], up to our 1/(2r)."""
    r = 0.85
    c = FrameConstraint(arm, Circle((0.0, 0.0, 0.0), r))
    assert c.m == 1
    rng = np.random.default_rng(2)
    for q in rng.uniform(-np.pi, np.pi, (5, 2)):
        assert np.isclose(c.phi(q)[0], (2 * L**2 + 2 * L**2 * np.cos(q[1]) - r**2) / (2 * r))
        assert np.allclose(c.jacobian(q)[0], [0.0, -2 * L**2 * np.sin(q[1]) / (2 * r)], atol=1e-12)


def test_a_circle_off_the_arm_plane_is_refused_and_a_sideways_plane_is_singular(arm):
    with pytest.raises(ReplearnError, match="moves only in a plane"):
        FrameConstraint(arm, Circle((0.0, 0.2, 0.0), 0.8))
    c = FrameConstraint(arm, Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)))  # the arm's own plane
    assert c.is_singular(np.array([0.3, 0.5]))


def test_function_constraint_numeric_jacobian_and_checked_jacobian():
    def phi(q):
        return np.array([q[0] ** 2 + np.sin(q[1]) - 0.5, q[0] * q[2]])

    def jac(q):
        return np.array([[2 * q[0], np.cos(q[1]), 0.0], [q[2], 0.0, q[0]]])

    c = FunctionConstraint(phi, 3)
    q, v = np.array([0.3, 0.2, -0.4]), np.array([0.5, -1.0, 2.0])
    assert c.m == 2
    assert np.allclose(c.jacobian(q), jac(q), atol=1e-8)
    exact_rate = np.array([[2 * v[0], -np.sin(q[1]) * v[1], 0.0], [v[2], 0.0, v[0]]])
    assert np.allclose(c.jacobian_rate(q, v), exact_rate, atol=1e-5)
    FunctionConstraint(phi, 3, jacobian=jac)  # a right Jacobian passes the check
    with pytest.raises(ReplearnError, match="differs from central differences"):
        FunctionConstraint(phi, 3, jacobian=lambda q: 1.01 * jac(q))
    with pytest.raises(ReplearnError, match="must be"):
        FunctionConstraint(phi, 3, jacobian=lambda q: jac(q)[:, :2])
    both = Stacked([c, FunctionConstraint(lambda q: q[2:3] - 0.1, 3)])
    assert both.m == 3 and np.allclose(both.jacobian(q)[2], [0, 0, 1])


def test_solve_reaches_the_surface_or_says_it_is_out_of_reach(arm):
    c = FrameConstraint(arm, Plane((0.0, 0.0, 0.3), (0.0, 0.0, 1.0)))
    q = c.solve(np.array([0.4, -0.8]))
    assert abs(c.phi(q)[0]) < 1e-12
    far = FrameConstraint(arm, Plane((0.0, 0.0, 2.0), (0.0, 0.0, 1.0)))
    with pytest.raises(ReplearnError, match="out of reach"):
        far.solve(np.array([0.4, -0.8]))


# -- the reduced form ------------------------------------------------------------------------
REDUCED = [
    ("two_link_ch5", Circle((0.6, 0.0, 0.3), 0.35), np.array([-1.1, 2.1])),
    ("panda", Sphere((0.4, 0.0, 0.3), 0.2), None),
    ("panda", Circle((0.4, 0.0, 0.3), 0.2, (0.0, 0.0, 1.0)), None),
]


@pytest.fixture(scope="module", params=REDUCED, ids=["two-link", "panda-sphere", "panda-circle"])
def reduced(request):
    name, surface, guess = request.param
    robot = load_robot(name)
    c = FrameConstraint(robot, surface)
    q0 = c.solve(robot.reference if guess is None else guess)
    return robot, ReducedForm(c, q0), q0


def random_states(robot, rf, q0, count=4, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x = np.zeros(robot.dof)
        x[rf.free] = q0[rf.free] + 0.05 * rng.standard_normal(rf.free.size)
        x[rf.constrained] = 0.01 * rng.standard_normal(rf.m)  # off the surface, too
        yield x, rng.standard_normal(robot.dof)


def test_property_2_a_dot_minus_2b_is_skew_symmetric_at_random_states(reduced):
    robot, rf, q0 = reduced
    for x, xd in random_states(robot, rf, q0):
        A, B, _ = rf.dynamics(robot, rf.to_joint(x, xd))
        h = 1e-5
        A_dot = (
            rf.dynamics(robot, rf.to_joint(x + h * xd, xd))[0]
            - rf.dynamics(robot, rf.to_joint(x - h * xd, xd))[0]
        ) / (2 * h)
        S = A_dot - 2 * B
        assert np.abs(S + S.T).max() < 1e-6 * np.abs(S).max(), np.abs(S + S.T).max()
        assert np.allclose(A, A.T) and np.all(np.linalg.eigvalsh(A) > 0)


def test_transformation_15_16_and_the_reduced_regressor_24_26(reduced):
    robot, rf, q0 = reduced
    rng = np.random.default_rng(4)
    for x, xd in random_states(robot, rf, q0):
        st = rf.to_joint(x, xd)
        h = 1e-6
        plus, minus = rf.to_joint(x + h * xd, xd), rf.to_joint(x - h * xd, xd)
        assert np.allclose((plus.q - minus.q) / (2 * h), st.v, atol=1e-7)  # q' = T x' (5.15)
        assert np.allclose((plus.T - minus.T) / (2 * h), st.T_dot, atol=1e-6)
        assert np.allclose(st.T[rf.constrained][:, rf.constrained], np.eye(rf.m))
        assert np.allclose(st.T[rf.free][:, rf.free], np.eye(rf.free.size))
        back = rf.to_reduced(st.q, st.v)
        assert np.allclose(back.x, x, atol=1e-10) and np.allclose(back.xdot, xd, atol=1e-10)
        a, w = rng.standard_normal(robot.dof), rng.standard_normal(robot.dof)
        A, B, Gv = rf.dynamics(robot, st)
        Y = rf.regressor(robot, st, a, w)
        assert np.allclose(Y @ robot.parameters, A @ a + B @ w + Gv, atol=1e-10)
        # (5.20): the constraint force has no component along the free coordinates.
        assert np.allclose((st.T.T @ st.J.T)[rf.free], 0.0, atol=1e-12)


def test_slotine_li_regressor_uses_the_christoffel_coriolis_matrix(panda):
    rng = np.random.default_rng(5)
    q, v, a, w = (rng.standard_normal(7) for _ in range(4))
    tau = slotine_li_regressor(panda, q, v, a, w) @ panda.parameters
    expected = panda.mass_matrix(q) @ a + panda.coriolis_matrix(q, v) @ w + panda.gravity(q)
    assert np.allclose(tau, expected, atol=1e-10)


def test_the_thesis_case_has_q2_constrained_and_t_equal_to_identity(arm):
    c = FrameConstraint(arm, Circle((0.0, 0.0, 0.0), np.sqrt(2) * L))
    q = np.array([0.3, np.pi / 2])
    rf = ReducedForm(c, q)
    assert rf.constrained.tolist() == [1] and rf.free.tolist() == [0]
    st = rf.to_reduced(q, np.array([0.7, 0.0]))
    assert np.allclose(st.T, np.eye(2)) and np.allclose(st.T_dot, 0.0)  # (5.67)
    assert np.isclose(rf.omega(np.array([1.2]))[0], np.pi / 2)  # (5.65): q2* whatever q1


# -- the constrained plant -------------------------------------------------------------------
def test_contact_force_of_a_limp_link_leaning_on_a_wall_matches_statics(arm):
    """Link 2 hangs limp (u2 = 0) with its tip on a frictionless wall x = 0.9 m.

    Moments about joint 2: m2 g (l/2) cos(theta) = N l sin(theta), theta = q1 + q2, so the
    wall pushes with N = m2 g cot(theta) / 2 (a ladder). Joint 1 holds the rest:
    u1 = (m1/2 + m2) g l cos q1 + m2 g l cos(theta) / 2 - N l (sin q1 + sin theta).
    """
    wall = FrameConstraint(arm, Plane((0.9, 0.0, 0.0), (-1.0, 0.0, 0.0)))
    plant = ConstrainedPlant(arm, wall)
    for guess in ([-0.3, 1.0], [-0.6, 1.6]):
        q = wall.solve(np.array(guess))
        theta = q.sum()
        N = M2 * G / (2 * np.tan(theta))
        u1 = (
            (M1 / 2 + M2) * G * L * np.cos(q[0])
            + M2 * G * L * np.cos(theta) / 2
            - N * L * (np.sin(q[0]) + np.sin(theta))
        )
        x = plant.initial_state(q, np.zeros(2))
        u = np.array([u1, 0.0])
        a, lam = plant.accelerations(q, np.zeros(2), u)
        assert np.allclose(a, 0.0, atol=1e-10), a  # held still
        assert np.isclose(lam[0], N, rtol=1e-10), (lam, N)
        assert np.isclose(plant.measure(x, u).force[0], N, rtol=1e-10)


def test_contact_force_of_a_limp_link_resting_on_a_floor_is_half_its_weight(arm):
    """Tip on a floor z = -0.3 m, u2 = 0: the floor carries m2 g / 2, joint 1 the rest."""
    floor = FrameConstraint(arm, Plane((0.0, 0.0, -0.3), (0.0, 0.0, 1.0)))
    plant = ConstrainedPlant(arm, floor)
    q = floor.solve(np.array([0.3, -1.2]))
    u = np.array([(M1 + M2) * G * L * np.cos(q[0]) / 2, 0.0])
    a, lam = plant.accelerations(q, np.zeros(2), u)
    assert np.allclose(a, 0.0, atol=1e-10)
    assert np.isclose(lam[0], M2 * G / 2, rtol=1e-10)


@pytest.mark.parametrize("projection,stabilisation", [(True, 50.0), (False, 50.0)])
def test_phi_stays_below_1e_5_over_a_2_s_trial_at_1_ms(panda, projection, stabilisation):
    """The Panda's hand on a sphere, falling freely under gravity (the worst case: nothing
    holds it): |phi| < 1e-5 m at every one of the 2001 samples, with the projection of
    Plant.project and with Baumgarte's stabilisation alone."""
    c = FrameConstraint(panda, Sphere((0.45, 0.0, 0.3), 0.2))
    q0 = c.solve(panda.reference)
    plant = ConstrainedPlant(panda, c, projection=projection, stabilisation=stabilisation)
    x = plant.initial_state(q0, np.zeros(7))
    worst = 0.0
    for _ in range(2000):
        x = plant.project(rk4(plant, x, np.zeros(7), 1e-3))
        worst = max(worst, float(np.abs(c.phi(x[:7])).max()))
    assert np.all(np.isfinite(x))
    assert worst < 1e-5, worst
    if projection:
        assert worst < 1e-10, worst


def test_plant_refuses_a_start_off_the_surface_or_at_a_singular_posture(arm):
    c = FrameConstraint(arm, Plane((0.0, 0.0, 0.3), (0.0, 0.0, 1.0)))
    plant = ConstrainedPlant(arm, c)
    assert plant.kind == "constrained"
    with pytest.raises(ReplearnError, match="off the constraint"):
        plant.initial_state(np.array([0.0, 0.0]), np.zeros(2))
    reach = FrameConstraint(arm, Plane((1.2, 0.0, 0.0), (-1.0, 0.0, 0.0)))  # the straight arm
    with pytest.raises(ReplearnError, match="singular at the start"):
        ConstrainedPlant(arm, reach).initial_state(np.zeros(2), np.zeros(2))
    q = c.solve(np.array([0.4, -0.8]))
    with pytest.raises(ReplearnError, match="leaves the constraint"):
        plant.initial_state(q, c.jacobian(q)[0])


# -- replearn run's --constraint ----------------------------------------------------------------
def test_setup_from_option_starts_on_the_surface_and_traces_a_curve_on_it(panda):
    setup = setup_from_option(panda, "plane:z=0.30", force=10.0)
    c, tr = setup.plant.spec, setup.trajectory
    assert setup.plant.kind == "constrained" and setup.force.shape == (tr.t.size, 1)
    assert np.allclose(setup.force, 10.0)
    assert max(abs(c.phi(q)[0]) for q in tr.q) < 1e-10
    heights = [panda.frame_position(q)[2] for q in tr.q[::100]]
    assert np.allclose(heights, 0.30, atol=1e-10)
    p = np.array([panda.frame_position(q) for q in tr.q])
    assert np.ptp(p[:, 0]) > 0.05 and np.ptp(p[:, 1]) > 0.05  # a curve on the table
    assert np.allclose(p[0], p[-1], atol=1e-6) and np.allclose(tr.v[[0, -1]], 0.0, atol=1e-5)
    assert np.all(tr.q >= panda.limits.lower) and np.all(tr.q <= panda.limits.upper)


@pytest.mark.slow
def test_setup_from_option_on_a_planar_arm_and_for_a_sphere(arm, panda):
    setup = setup_from_option(arm, "plane:z=0.30", force=5.0, duration=1.0)
    q0 = setup.trajectory.q[0]
    assert np.isclose(arm.frame_position(q0)[2], 0.30)
    assert not setup.plant.constraint.is_singular(q0)
    assert np.ptp([arm.frame_position(q)[0] for q in setup.trajectory.q]) > 0.05
    sphere = setup_from_option(panda, "sphere:c=0.45,0,0.35:r=0.15", duration=1.0)
    assert np.allclose(sphere.force, 0.0)  # no --force: slide without pressing
    c = sphere.plant.spec
    assert max(abs(c.phi(q)[0]) for q in sphere.trajectory.q) < 1e-10


def test_a_surface_out_of_reach_is_a_clear_error(arm, panda):
    with pytest.raises(ReplearnError, match="out of reach"):
        setup_from_option(panda, "plane:z=3.0", force=10.0)
    with pytest.raises(ReplearnError, match="out of reach"):
        setup_from_option(arm, "sphere:c=5,0,0:r=0.5")
    c = FrameConstraint(arm, Plane((0.0, 0.0, 0.3), (0.0, 0.0, 1.0)))
    q0 = starts_on_surface(c)[0]
    assert surface_curve(c, q0, radius=0.05, duration=0.5).steps == 500


def test_cli_run_constrained_on_the_two_link_arm(tmp_path, capsys):
    out = tmp_path / "run.json"
    code = main(
        [
            "run",
            "two_link_ch5",
            "--controller",
            "constrained",
            "--constraint",
            "plane:z=0.30",
            "--force",
            "10",
            "--trials",
            "2",
            "--duration",
            "0.5",
            "--json",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert data["resolved"]["plant"] == "constrained" and len(data["trials"]) == 2
    for trial in data["trials"]:
        assert trial["mean_abs_force_error"] >= 0 and trial["max_abs_phi"] < 1e-5
        assert "rms_surface_error" in trial and "rms_surface_velocity_error" in trial
    assert "mean|f-fd|" in capsys.readouterr().out


def test_cli_refuses_a_bad_surface_and_an_unreachable_one(capsys):
    assert main(["run", "panda", "--controller", "constrained", "--constraint", "cube:1"]) == 2
    assert "unknown constraint" in capsys.readouterr().err
    assert main(["run", "panda", "--controller", "constrained", "--constraint", "plane:z=3"]) == 2
    assert "out of reach" in capsys.readouterr().err
