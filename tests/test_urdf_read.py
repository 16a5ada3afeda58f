"""The URDF reader (replearn.model.urdf_read): what it reads, what it refuses, what it imports.

Each refused case is one that yourdfpy, the reader before it, raised on (its message then was
"not a valid URDF (ValueError: ...)"); here it is one line naming the element's line.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from replearn.errors import ReplearnError
from replearn.model.loading import ROBOTS_DIR, load_robot, shipped_robots
from replearn.model.urdf_check import read_urdf

L1 = (
    '<link name="l1"><inertial><origin xyz="0.1 0 0" rpy="0.3 -0.2 0.1"/><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>'
    "{}</link>"
)
J1 = (
    '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
    '<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="30" velocity="4"/>{}</joint>'
)


def doc(l1: str = "", j1: str = "", robot: str = 'name="t"', top: str = "") -> str:
    """A one-joint robot: l1 (line 4) gets ``l1``, j1 (line 5) gets ``j1``, then ``top``."""
    return (
        f'<?xml version="1.0"?>\n<robot {robot}>\n<link name="base"/>\n{L1.format(l1)}\n'
        f"{J1.format(j1)}\n{top}</robot>\n"
    )


SPHERE = '<geometry><sphere radius="0.1"/></geometry>'
#: name: (document, the line, what the message says)
REFUSED = {
    "robot_without_name": (doc(robot=""), 2, "the <robot> has no name"),
    "visual_without_geometry": (doc("<visual/>"), 4, "<visual> with no <geometry>"),
    "empty_geometry": (doc("<visual><geometry/></visual>"), 4, "holding nothing"),
    "unknown_shape": (
        doc('<visual><geometry><capsule radius="1" length="2"/></geometry></visual>'),
        4,
        "holding <capsule>",
    ),
    "box_without_size": (doc("<visual><geometry><box/></geometry></visual>"), 4, 'size="..."'),
    "box_size_words": (
        doc('<visual><geometry><box size="1 a 2"/></geometry></visual>'),
        4,
        '<box size="1 a 2">',
    ),
    "cylinder_without_radius": (
        doc('<visual><geometry><cylinder length="1"/></geometry></visual>'),
        4,
        'radius="..."',
    ),
    "cylinder_decimal_comma": (
        doc('<visual><geometry><cylinder radius="0.1" length="1,5"/></geometry></visual>'),
        4,
        '<cylinder length="1,5">, which is not a number',
    ),
    "sphere_radius_word": (
        doc('<collision><geometry><sphere radius="x"/></geometry></collision>'),
        4,
        '<sphere radius="x">',
    ),
    "mesh_scale_word": (
        doc('<visual><geometry><mesh filename="a.stl" scale="1 1 q"/></geometry></visual>'),
        4,
        '<mesh scale="1 1 q">',
    ),
    "visual_origin_word": (
        doc(f'<visual><origin xyz="0 0 zero"/>{SPHERE}</visual>'),
        4,
        '<origin xyz="0 0 zero">, which is not 3 numbers',
    ),
    "visual_origin_two_numbers": (
        doc(f'<visual><origin xyz="0 0"/>{SPHERE}</visual>'),
        4,
        '<origin xyz="0 0">, which is not 3 numbers',
    ),
    "collision_without_geometry": (doc("<collision/>"), 4, "<collision> with no <geometry>"),
    "visual_colour_word": (
        doc(f'<visual>{SPHERE}<material name="m"><color rgba="1 1 x 1"/></material></visual>'),
        4,
        '<color rgba="1 1 x 1">',
    ),
    "robot_material_colour_word": (
        doc(top='<material name="m"><color rgba="red"/></material>\n'),
        6,
        "material 'm' has <color rgba=\"red\">",
    ),
    "mimic_multiplier_word": (
        doc(j1='<mimic joint="j0" multiplier="two"/>'),
        5,
        "joint 'j1' has <mimic multiplier=\"two\">",
    ),
    "safety_controller_word": (
        doc(j1='<safety_controller k_velocity="ten"/>'),
        5,
        '<safety_controller k_velocity="ten">',
    ),
    "calibration_word": (doc(j1='<calibration rising="up"/>'), 5, '<calibration rising="up">'),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_what_the_reader_refuses_is_one_line_with_its_line(tmp_path, name):
    text, line, says = REFUSED[name]
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    with pytest.raises(ReplearnError) as info:
        load_robot(path)
    message = str(info.value)
    assert message.startswith(f"{path} line {line}: "), message
    assert says in message and "\n" not in message


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_yourdfpy_refused_it_too(name):
    """The cases above are those yourdfpy raised on (it read URDFs for replearn before)."""
    import io

    yourdfpy = pytest.importorskip("yourdfpy")
    with pytest.raises((KeyError, ValueError, TypeError, IndexError)):
        yourdfpy.URDF.load(io.BytesIO(REFUSED[name][0].encode()), build_scene_graph=False)


def test_an_element_with_an_undeclared_prefix_is_ignored(tmp_path):
    """A xacro leftover (an undeclared namespace prefix) loads, as Pinocchio ignores it."""
    path = tmp_path / "ok.urdf"
    path.write_text(doc(top='<xacro:property name="a" value="1"/>\n'))
    robot = load_robot(path)
    assert robot.joint_names == ["j1"]
    assert robot.model.inertias[1].mass == pytest.approx(1.0, abs=1e-12)


def test_a_box_size_with_commas_is_left_to_pinocchios_reader(tmp_path, capfd):
    """yourdfpy read "0.1,0.1,0.2" as three numbers, as this reader does; urdfdom refuses it."""
    path = tmp_path / "commas.urdf"
    path.write_text(doc('<visual><geometry><box size="0.1,0.1,0.2"/></geometry></visual>'))
    with pytest.raises(ReplearnError) as info:
        load_robot(path)
    message = str(info.value)
    assert message.startswith(f"{path} line 4: Pinocchio's URDF reader cannot read link 'l1'")
    assert "[0.1,0.1,0.2]" in message and "\n" not in message
    capfd.readouterr()


def test_the_records_hold_what_the_file_says():
    urdf = read_urdf(doc(j1='<mimic joint="j0" multiplier="-2" offset="0.5"/>'), "t")
    base, l1 = urdf.robot.links
    assert base.inertial is None and base.visuals == ()
    assert l1.inertial is not None and l1.inertial.mass == 1.0
    np.testing.assert_array_equal(l1.inertial.origin[:3, 3], [0.1, 0.0, 0.0])
    # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)
    r, p, y = 0.3, -0.2, 0.1
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(l1.inertial.origin[:3, :3], Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_array_equal(l1.inertial.inertia, l1.inertial.inertia.T)
    assert l1.inertial.inertia[0, 1] == 0.001
    (j1,) = urdf.robot.joints
    assert (j1.name, j1.type, j1.parent, j1.child) == ("j1", "revolute", "base", "l1")
    assert j1.limit is not None and (j1.limit.lower, j1.limit.effort) == (-2.0, 30.0)
    assert j1.mimic is not None and (j1.mimic.multiplier, j1.mimic.offset) == (-2.0, 0.5)


@pytest.mark.parametrize("name", [*shipped_robots(), "panda"])
def test_the_records_are_what_yourdfpy_read(name):
    """Masses, inertias, centres, limits and mimics as yourdfpy read them, bit for bit
    (centres' rotations within 1e-15)."""
    yourdfpy = pytest.importorskip("yourdfpy")
    if name == "panda":
        from replearn.model.loading import _resolve

        path = _resolve(name)[0]
    else:
        path = ROBOTS_DIR / f"{name}.urdf"
    theirs = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False).robot
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = read_urdf(path, name).robot
    assert [link.name for link in ours.links] == [link.name for link in theirs.links]
    for a, b in zip(theirs.links, ours.links, strict=True):
        assert len(b.visuals) == len(a.visuals)
        assert (a.inertial is None) == (b.inertial is None)
        if a.inertial is not None and b.inertial is not None:
            assert b.inertial.mass == float(a.inertial.mass)
            np.testing.assert_array_equal(b.inertial.inertia, a.inertial.inertia)
            T = a.inertial.origin if a.inertial.origin is not None else np.eye(4)
            np.testing.assert_allclose(b.inertial.origin, T, rtol=0, atol=1e-15)
    for a, b in zip(theirs.joints, ours.joints, strict=True):
        assert (b.name, b.type, b.parent, b.child) == (a.name, a.type, a.parent, a.child)
        assert (b.limit is None) == (a.limit is None)
        if a.limit is not None and b.limit is not None:
            for field in ("lower", "upper", "effort", "velocity"):
                assert getattr(b.limit, field) == getattr(a.limit, field)
        assert (b.mimic is None) == (a.mimic is None)
        if a.mimic is not None and b.mimic is not None:
            assert (b.mimic.joint, b.mimic.multiplier, b.mimic.offset) == (
                a.mimic.joint,
                a.mimic.multiplier,
                a.mimic.offset,
            )


def test_loading_a_built_in_robot_imports_neither_trimesh_nor_yourdfpy():
    code = (
        "import sys\n"
        "from replearn.model.loading import load_robot\n"
        "load_robot('two_link_ch4')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('trimesh', 'yourdfpy')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]", out.stdout
