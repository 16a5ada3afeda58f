"""Loading robots: joint types, locks, floating roots, missing meshes, and refused inputs.

Small URDFs are written into tmp_path by the helpers below. Tolerances: Pinocchio against
Pinocchio or a closed form, 1e-12 absolute (terms of order 1 to 100).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from replearn.errors import ReplearnError
from replearn.model.loading import load_robot

G = 9.81


# -- small URDFs ---------------------------------------------------------------------------


def link(name, mass=None, inertia=(0.01, 0.01, 0.01), com=(0.1, 0.0, 0.0), extra=""):
    if mass is None:
        return f'<link name="{name}">{extra}</link>'
    ixx, iyy, izz = inertia
    return (
        f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/>'
        f'<mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" '
        f'izz="{izz}"/></inertial>{extra}</link>'
    )


def joint(name, parent, child, kind="revolute", xyz=(0, 0, 0), axis=(0, 0, 1)):
    limit = (
        '<limit lower="-2" upper="2" effort="30" velocity="4"/>'
        if kind in ("revolute", "prismatic")
        else ""
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}</joint>'
    )


def write(tmp_path: Path, name: str, *parts: str) -> Path:
    path = tmp_path / f"{name}.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="t">' + "".join(parts) + "</robot>\n")
    return path


def two_links(tmp_path, name="arm", link2=None):
    """base -j1-> l1 -j2-> l2, both joints about z, l2 given by ``link2``."""
    return write(
        tmp_path,
        name,
        link("base"),
        link("l1", 1.0),
        link2 if link2 is not None else link("l2", 1.0),
        joint("j1", "base", "l1"),
        joint("j2", "l1", "l2", xyz=(0.3, 0, 0)),
    )


def refused(x, *expected, **kwargs) -> str:
    """Load ``x``, expect a ReplearnError whose message contains every string in ``expected``."""
    with pytest.raises(ReplearnError) as info:
        load_robot(x, **kwargs)
    message = str(info.value)
    for text in expected:
        assert text in message, f"{text!r} not in {message!r}"
    return message


# -- bad inputs: each refused with a message naming what is wrong and how to fix it ----------


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "robot.urdf"
    refused(path, str(path), "no such file", "Give the path")


@pytest.mark.parametrize(
    "text, says",
    [
        ('<robot name="t"><link name="a">', "not well-formed XML (line 1"),  # truncated
        ("just words", "not well-formed XML"),
        ("", "empty"),
        ("<html><body/></html>", "root element is <html>"),
    ],
    ids=["truncated", "not_xml", "empty", "not_a_robot"],
)
def test_file_that_does_not_parse(tmp_path, text, says):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    message = refused(path, str(path), says)
    assert "Fix" in message or "Give" in message


def test_joint_naming_a_missing_link(tmp_path):
    path = write(tmp_path, "dangling", link("base"), link("l1", 1.0), joint("j1", "base", "l9"))
    refused(path, str(path), "joint 'j1'", "'l9'", "Add a <link")


@pytest.mark.parametrize(
    "link2",
    [link("l2"), link("l2", 1.0, inertia=(0, 0, 0), com=(0, 0, 0))],
    ids=["massless_last_link", "point_mass_on_the_axis"],
)
def test_joint_that_moves_nothing(tmp_path, link2):
    path = two_links(tmp_path, link2=link2)
    refused(path, str(path), "joint 'j2'", "singular", "<inertial>", "lock")


def test_the_same_joint_loads_once_locked(tmp_path):
    """The fix the message offers works: lock the joint that moves nothing."""
    r = load_robot(two_links(tmp_path, link2=link("l2")), lock=["j2"])
    assert r.joint_names == ["j1"]


def test_massless_intermediate_link_with_fixed_joint_loads(tmp_path):
    path = write(
        tmp_path,
        "mid",
        link("base"),
        link("l1", 1.0),
        link("mid"),
        link("l2", 2.0),
        joint("j1", "base", "l1"),
        joint("fix", "l1", "mid", "fixed", xyz=(0.3, 0, 0)),
        joint("j2", "mid", "l2", axis=(0, 1, 0)),
    )
    r = load_robot(path)
    assert r.joint_names == ["j1", "j2"]
    assert np.linalg.eigvalsh(r.mass_matrix(np.array([0.3, -0.4])))[0] > 0
    assert sum(i.mass for i in r.model.inertias[1:]) == pytest.approx(3.0, abs=1e-12)


def test_massless_link_followed_by_massive_ones_loads(tmp_path):
    """j1 carries a massless link; the massive l2 after j2 gives j1 its inertia."""
    path = write(
        tmp_path,
        "chain",
        link("base"),
        link("l1"),
        link("l2", 1.0, com=(0.2, 0, 0)),
        joint("j1", "base", "l1"),
        joint("j2", "l1", "l2", xyz=(0.3, 0, 0), axis=(0, 1, 0)),
    )
    r = load_robot(path)
    assert r.dof == 2
    assert r.model.inertias[1].mass == 0.0
    assert np.linalg.eigvalsh(r.mass_matrix(np.array([0.1, 0.2])))[0] > 0


def test_negative_mass(tmp_path):
    path = two_links(tmp_path, link2=link("l2", -1.5))
    refused(path, str(path), "link 'l2'", "-1.5", "<mass")


@pytest.mark.parametrize(
    "inertia, says",
    [((-0.1, 0.1, 0.1), "negative principal moment"), ((1.0, 0.1, 0.1), "triangle inequality")],
    ids=["negative_moment", "triangle_inequality"],
)
def test_impossible_inertia(tmp_path, inertia, says):
    path = two_links(tmp_path, link2=link("l2", 1.0, inertia=inertia))
    refused(path, str(path), "link 'l2'", says, "Fix its <inertia")


def test_no_moving_joint(tmp_path):
    path = write(
        tmp_path, "statue", link("base"), link("l1", 1.0), joint("f", "base", "l1", "fixed")
    )
    refused(path, str(path), "no moving joint", "revolute")


def test_unknown_robot_name_lists_close_matches():
    message = refused("pand", "unknown robot 'pand'", "Did you mean", "panda", "replearn robots")
    assert "ur5" not in message
    refused("two_link_ch88", "two_link_ch8")


def test_locking_a_joint_that_does_not_exist():
    refused("two_link_ch8", "two_link_ch8.urdf", "'joint9'", "joint1, joint2", lock=["joint9"])


def test_locking_every_joint_is_refused():
    refused("one_link_ch6", "leaves no moving joint", lock=["joint1"])


# -- joint types ---------------------------------------------------------------------------


def test_revolute_joints():
    r = load_robot("ur5")
    assert r.dof == r.model.nq == 6
    assert all(j.shortname().startswith("JointModelR") for j in r.model.joints[1:])
    assert np.all(np.isfinite(r.limits.lower)) and np.all(np.isfinite(r.limits.effort))


def _pinocchio_configuration(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """An angle per dof to Pinocchio's q, written out joint by joint: (cos, sin) if nq = 2."""
    out = np.zeros(model.nq)
    for j in model.joints[1:]:
        if j.nq == 2:
            out[j.idx_q : j.idx_q + 2] = np.cos(q[j.idx_v]), np.sin(q[j.idx_v])
        else:
            out[j.idx_q] = q[j.idx_v]
    return out


def test_continuous_joints_kinova():
    r = load_robot("kinova")
    assert (r.model.nq, r.model.nv, r.dof) == (9, 6, 6)
    continuous = [i for i, j in enumerate(r.model.joints[1:]) if j.nq == 2]
    assert continuous == [0, 3, 5]
    assert np.all(np.isinf(r.limits.lower[continuous]))
    rng = np.random.default_rng(42)
    model, data = r.model, r.model.createData()
    for _ in range(4):
        q, v, a = rng.uniform(-np.pi, np.pi, 6), rng.normal(size=6), rng.normal(size=6)
        x = _pinocchio_configuration(model, q)
        np.testing.assert_allclose(r.configuration(q), x, atol=1e-15)
        M = pin.crba(model, data, x)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(r.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(
            r.inverse_dynamics(q, v, a), pin.rnea(model, data, x, v, a), atol=1e-12
        )
        np.testing.assert_allclose(
            r.coriolis_matrix(q, v), pin.computeCoriolisMatrix(model, data, x, v), atol=1e-12
        )
        pin.framesForwardKinematics(model, data, x)
        np.testing.assert_allclose(
            r.frame_position(q), data.oMf[r.ee_frame_id].translation, atol=1e-12
        )
        # An angle and the same angle plus a turn are the same posture.
        turn = np.zeros(6)
        turn[continuous] = 2 * np.pi
        np.testing.assert_allclose(r.gravity(q + turn), r.gravity(q), atol=1e-10)


def test_prismatic_joint_closed_form(tmp_path):
    """A vertical slider (m1) carrying a rod on a horizontal hinge (m2, centre at r)."""
    m1, m2, r_c, iyy = 1.5, 0.8, 0.25, 0.02
    path = write(
        tmp_path,
        "slider",
        link("base"),
        link("carriage", m1, com=(0, 0, 0)),
        link("rod", m2, inertia=(0.01, iyy, 0.01), com=(r_c, 0, 0)),
        joint("slide", "base", "carriage", "prismatic", axis=(0, 0, 1)),
        joint("hinge", "carriage", "rod", axis=(0, 1, 0)),
    )
    r = load_robot(path)
    assert r.joint_names == ["slide", "hinge"]
    assert r.model.joints[1].shortname() == "JointModelPZ"
    np.testing.assert_array_equal(r.limits.lower, [-2, -2])  # metres for the slider
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = rng.uniform(-1.5, 1.5, 2)
        c = np.cos(q[1])
        # Rod centre at (r cos q2, 0, q1 - r sin q2): rotation about y turns x towards -z.
        M = np.array([[m1 + m2, -m2 * r_c * c], [-m2 * r_c * c, m2 * r_c**2 + iyy]])
        g = np.array([(m1 + m2) * G, -m2 * G * r_c * c])
        np.testing.assert_allclose(r.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(r.gravity(q), g, atol=1e-12)
        np.testing.assert_allclose(r.frame_position(q, "rod")[2], q[0], atol=1e-12)


def test_fixed_joints_merge_their_links(tmp_path):
    """A link on a fixed joint adds its mass to its parent's body and keeps its frame."""
    path = write(
        tmp_path,
        "tool",
        link("base"),
        link("l1", 1.0),
        link("tool", 0.5, com=(0, 0, 0)),
        joint("j1", "base", "l1", axis=(0, 1, 0)),
        joint("mount", "l1", "tool", "fixed", xyz=(0.4, 0, 0)),
    )
    r = load_robot(path)
    assert r.dof == 1
    assert r.model.inertias[1].mass == pytest.approx(1.5, abs=1e-12)
    assert r.ee_frame == "tool"
    # Gravity torque about y of 1 kg at 0.1 m and 0.5 kg at 0.4 m, arm horizontal.
    np.testing.assert_allclose(r.gravity(np.zeros(1)), [-(1.0 * 0.1 + 0.5 * 0.4) * G], atol=1e-12)
    np.testing.assert_allclose(r.frame_position(np.zeros(1)), [0.4, 0, 0], atol=1e-12)


# -- roots, locks, grippers, meshes --------------------------------------------------------


def test_so101_root_is_fixed_to_the_world():
    """example-robot-data loads so101 with a free flyer; ours has only its arm joints."""
    r = load_robot("so101")
    assert r.model.nq == r.model.nv == r.dof == 5
    assert all(j.nv == 1 for j in r.model.joints[1:])
    q = r.reference
    np.testing.assert_allclose(r.frame_position(q, "base_link"), 0.0, atol=1e-12)


def test_floating_root_joint_is_fixed(tmp_path):
    """A URDF whose base floats on the world loads as if the root joint were fixed."""
    parts = [link("world"), link("base", 2.0), link("l1", 1.0), joint("j1", "base", "l1")]
    floating = write(tmp_path, "floating", *parts, joint("root", "world", "base", "floating"))
    fixed = write(tmp_path, "fixed", *parts, joint("root", "world", "base", "fixed"))
    r, ref = load_robot(floating), load_robot(fixed)
    assert r.joint_names == ["j1"] and r.dof == 1
    assert "root" in r.locked[0]
    q, v, a = np.array([0.4]), np.array([1.0]), np.array([-2.0])
    np.testing.assert_allclose(r.inverse_dynamics(q, v, a), ref.inverse_dynamics(q, v, a))
    np.testing.assert_allclose(r.frame_position(q), ref.frame_position(q), atol=1e-12)


def test_user_lock_reduces_dof_and_keeps_the_rest_of_the_dynamics():
    full = load_robot("ur5")
    r = load_robot("ur5", lock=["elbow_joint"])
    assert r.dof == 5 and "elbow_joint" not in r.joint_names
    names, q_lock = r.locked
    assert names == ("elbow_joint",)
    keep = [i for i, n in enumerate(full.joint_names) if n != "elbow_joint"]
    rng = np.random.default_rng(5)
    for _ in range(3):
        q_full = rng.uniform(-np.pi, np.pi, 6)
        q_full[2] = q_lock[2]  # the locked joint is held where it was locked
        M = full.mass_matrix(q_full)[np.ix_(keep, keep)]
        np.testing.assert_allclose(r.mass_matrix(q_full[keep]), M, atol=1e-12)
        np.testing.assert_allclose(r.gravity(q_full[keep]), full.gravity(q_full)[keep], atol=1e-12)


def test_panda_fingers_locked_by_default():
    r = load_robot("panda")
    assert r.dof == 7
    assert not any("finger" in n for n in r.joint_names)
    assert set(r.locked[0]) == {"panda_finger_joint1", "panda_finger_joint2"}
    free = load_robot("panda", lock_gripper=False)
    assert free.dof == 9
    assert {"panda_finger_joint1", "panda_finger_joint2"} <= set(free.joint_names)


def test_gripper_lock_with_a_joint_named_like_a_body():
    """so100's gripper joint and link are both called 'gripper' (Pinocchio's reduction chokes)."""
    r = load_robot("so100")
    assert r.dof == 5 and "gripper" not in r.joint_names
    assert load_robot("so100", lock_gripper=False, ee_frame="gripper").dof == 6


def test_robot_made_only_of_fingers_keeps_them():
    r = load_robot("finger_edu")
    assert r.dof == 3


def test_missing_meshes_do_not_stop_the_dynamics(tmp_path):
    meshes = (
        '<visual><geometry><mesh filename="package://nowhere/meshes/arm.stl"/></geometry></visual>'
        '<collision><geometry><mesh filename="meshes/missing.dae" scale="1 1 1"/></geometry>'
        "</collision>"
    )
    path = write(
        tmp_path,
        "meshy",
        link("base", extra=meshes),
        link("l1", 1.0, extra=meshes),
        joint("j1", "base", "l1", axis=(0, 1, 0)),
    )
    r = load_robot(path)
    assert r.dof == 1
    np.testing.assert_allclose(r.gravity(np.zeros(1)), [-0.1 * G], atol=1e-12)


def test_shipped_name_and_path_load_the_same_robot():
    from replearn.model.loading import ROBOTS_DIR

    by_name = load_robot("two_link_ch8")
    by_path = load_robot(ROBOTS_DIR / "two_link_ch8.urdf")
    q = np.array([0.3, -0.7])
    np.testing.assert_array_equal(by_name.mass_matrix(q), by_path.mass_matrix(q))
    assert by_name.name == by_path.name == "two_link_ch8"


def test_limits_come_from_the_urdf(tmp_path):
    """Revolute and prismatic limits as written; a continuous joint is unbounded in position;
    an effort or velocity of 0 (the URDF's "not given") means no limit."""
    path = write(
        tmp_path,
        "limits",
        link("base"),
        link("l1", 1.0),
        link("l2", 1.0),
        link("l3", 1.0),
        joint("j1", "base", "l1"),
        joint("p2", "l1", "l2", "prismatic", xyz=(0.3, 0, 0), axis=(1, 0, 0)),
        '<joint name="c3" type="continuous"><parent link="l2"/><child link="l3"/>'
        '<origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit effort="0" velocity="0"/></joint>',
    )
    r = load_robot(path)
    assert r.joint_names == ["j1", "p2", "c3"] and (r.model.nq, r.dof) == (4, 3)
    lim = r.limits
    np.testing.assert_array_equal(lim.lower, [-2, -2, -np.inf])
    np.testing.assert_array_equal(lim.upper, [2, 2, np.inf])
    np.testing.assert_array_equal(lim.velocity, [4, 4, np.inf])
    np.testing.assert_array_equal(lim.effort, [30, 30, np.inf])
    q = np.array([0.5, 0.1, 2.0])
    np.testing.assert_allclose(r.configuration(q), [0.5, 0.1, np.cos(2.0), np.sin(2.0)])
    np.testing.assert_allclose(r.reference, 0.0)


# -- URDF mistakes Pinocchio half reads, or explains poorly: one line, with the file's line ---


def inertial(mass='<mass value="1"/>', inertia=None):
    if inertia is None:
        inertia = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'
    return f'<inertial><origin xyz="0.1 0 0"/>{mass}{inertia}</inertial>'


def one_joint(tmp_path, name, l1=None, j1=None, head='<?xml version="1.0"?>\n'):
    """base -j1-> l1, written one element per line so that lines can be checked."""
    l1 = l1 if l1 is not None else link("l1", 1.0)
    j1 = j1 if j1 is not None else joint("j1", "base", "l1")
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'{head}<robot name="t">\n{link("base")}\n{l1}\n{j1}\n</robot>\n')
    return path


def quiet(capfd):
    """Nothing reached the terminal: Pinocchio's C++ lines were captured."""
    out, err = capfd.readouterr()
    assert "Error:" not in err and "urdfdom" not in err and not out, err


@pytest.mark.parametrize(
    "l1, says",
    [
        (
            '<link name="l1">'
            + inertial(inertia='<inertia ixx="0.01" iyy="0.01" izz="0.01"/>')
            + "</link>",
            ["line 4", "link 'l1'", "without ixy, ixz, iyz", "all six terms"],
        ),
        (
            '<link name="l1">' + inertial(mass="") + "</link>",
            ["line 4", "link 'l1'", '<mass value="...">', "Add the mass"],
        ),
        (
            '<link name="l1">' + inertial(mass='<mass value="1,5"/>') + "</link>",
            ["line 4", "link 'l1'", '<mass value="1,5">', "not a number", "1.5"],
        ),
    ],
    ids=["inertia_without_off_diagonal", "inertial_without_mass", "decimal_comma"],
)
def test_inertial_pinocchio_half_reads_is_refused(tmp_path, capfd, l1, says):
    path = one_joint(tmp_path, "half", l1=l1)
    message = refused(path, str(path), *says)
    assert "\n" not in message
    quiet(capfd)


def test_mass_through_a_dtd_entity_is_refused_with_pinocchios_reason(tmp_path, capfd):
    """lxml expands &m;, urdfdom does not: Pinocchio would build a massless link."""
    l1 = '<link name="l1">' + inertial(mass='<mass value="&m;"/>') + "</link>"
    head = '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY m "2.5">]>\n'
    path = one_joint(tmp_path, "entity", l1=l1, head=head)
    message = refused(path, str(path), "line 5", "link 'l1'", "mass [&m;] is not a float")
    assert "no mass or inertia" in message and "\n" not in message
    quiet(capfd)


def test_model_that_disagrees_with_the_file_is_refused(tmp_path):
    """The comparison behind the parser's messages: every body's inertia, every joint's limits."""
    from replearn.model.urdf_check import build_model, check_model, read_urdf

    path = two_links(tmp_path)
    urdf = read_urdf(path, str(path))
    model = build_model(path, str(path))
    check_model(model, urdf, str(path), path)  # as built: agrees
    wrong = pin.Model(model)
    wrong.inertias[2] = pin.Inertia.Zero()
    with pytest.raises(ReplearnError, match=r"line \d+: link 'l2' has mass 1 kg .* built 0 kg"):
        check_model(wrong, urdf, str(path), path)
    wrong = pin.Model(model)
    wrong.upperPositionLimit[0] = 0.5
    with pytest.raises(ReplearnError, match="joint 'j1' has upper limit 2 in the file, but "):
        check_model(wrong, urdf, str(path), path)


@pytest.mark.parametrize(
    "j1, says",
    [
        (
            joint("j1", "base", "l1").replace('type="revolute"', 'type="prismatc"'),
            ["line 5: joint 'j1' has type 'prismatc'", "did you mean 'prismatic'", "use one of"],
        ),
        (
            joint("j1", "base", "l1", "continuous").replace('type="continuous"', 'type="revolute"'),
            ["line 5", "joint 'j1' is revolute but has no <limit>", "continuous"],
        ),
        (
            joint("j1", "base", "l1").replace("<child ", "<chld "),
            ["line 5", "joint 'j1' has no <child", "<chld>", "misspelling"],
        ),
        (
            joint("j1", "base", "l1").replace('lower="-2" upper="2"', 'lower="2" upper="-2"'),
            ["line 5", "joint 'j1' has lower limit 2 above its upper limit -2", "Swap"],
        ),
        (
            joint("j1", "base", "l1").replace(' effort="30"', ""),
            ["line 5", "joint 'j1'", 'without effort="..."'],
        ),
        (
            joint("j1", "base", "l1").replace('xyz="0 0 1"', 'xyz="0 0 z"'),
            ["line 5", "joint 'j1'", '<axis xyz="0 0 z">', "not 3 numbers"],
        ),
    ],
    ids=["type_typo", "revolute_without_limit", "chld", "lower_above_upper", "no_effort", "axis"],
)
def test_joint_mistakes_are_one_line_with_the_line_of_the_file(tmp_path, capfd, j1, says):
    path = one_joint(tmp_path, "bad_joint", j1=j1)
    message = refused(path, str(path), *says)
    assert "\n" not in message and "NoneType" not in message
    quiet(capfd)


def test_mimic_joint_is_refused_with_the_reason(tmp_path, capfd):
    """Pinocchio builds mimic joints (mimic=True) but its ABA refuses them: no simulation."""
    j2 = joint("j2", "l1", "l2", xyz=(0.3, 0, 0)).replace(
        "</joint>", '<mimic joint="j1" multiplier="2"/></joint>'
    )
    path = two_links(tmp_path, name="mimic")
    path.write_text(path.read_text().replace(joint("j2", "l1", "l2", xyz=(0.3, 0, 0)), j2))
    refused(path, str(path), "joint 'j2' mimics 'j1'", "ABA", "Make 'j2' fixed", "<mimic>")
    assert load_robot(path, lock=["j2"]).joint_names == ["j1"]  # the fix it offers works
    quiet(capfd)


def test_zero_velocity_and_effort_read_as_no_limit_said_once(tmp_path):
    from replearn.errors import ReplearnWarning

    zero = joint("j1", "base", "l1").replace('effort="30" velocity="4"', 'effort="0" velocity="0"')
    path = one_joint(tmp_path, "zero", j1=zero)
    with pytest.warns(ReplearnWarning) as record:
        r = load_robot(path)
    said = [str(w.message) for w in record if issubclass(w.category, ReplearnWarning)]
    assert len(said) == 1 and "'j1' (effort and velocity)" in said[0] and "no limit" in said[0]
    assert np.isinf(r.limits.velocity[0]) and np.isinf(r.limits.effort[0])


def test_gripper_joints_locked_automatically_are_recorded():
    assert set(load_robot("panda").auto_locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert load_robot("panda", lock_gripper=False).auto_locked == ()
    assert load_robot("ur5", lock=["elbow_joint"]).auto_locked == ()
    r = load_robot("so100")
    assert r.auto_locked == ("gripper",) and r.nominal(0.1).auto_locked == ("gripper",)
