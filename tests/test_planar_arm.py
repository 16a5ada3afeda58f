"""The planar-arm generator and the thesis arms shipped in replearn/robots/.

The numbers below are the case studies' (docs/cases.md), read back from the loaded
robots, not from the generator's table. Tolerance 1e-12 (Pinocchio against a closed form).
"""

from __future__ import annotations

import numpy as np
import pytest

from replearn.errors import ReplearnError
from replearn.model.loading import ROBOTS_DIR, load_robot, shipped_robots
from replearn.model.planar_arm import THESIS_ARMS, planar_arm, planar_arm_urdf, write_thesis_arms

G = 9.81

#: (masses kg, lengths m) as docs/cases.md gives them; None where it gives nothing.
CASES = {
    "two_link_ch4": ((2.5, 2.0), None),  # ch. 4.4: equal lengths, not given
    "two_link_ch5": (None, None),  # ch. 5.4: link length L, masses not given
    "two_link_ch8": ((2.0, 2.5), (0.6, 0.6)),  # ch. 8.4 / 9.4 true arm
    "two_link_ch8_nominal": ((1.7, 3.1), (0.8, 0.8)),  # ch. 8.4 model
    "two_link_ch9_nominal": ((1.7, 2.0), (0.6, 0.6)),  # ch. 9.4 model
    "two_link_ch10": ((2.0, 2.5), None),  # ch. 10.4: equal lengths
    "two_link_ch10_nominal": ((2.0, 3.0), None),  # ch. 10.4 model: m2 = 3.0
}


def masses_and_lengths(name):
    """Link masses and lengths of a shipped arm, read from its Pinocchio model."""
    r = load_robot(name)
    masses = [inertia.mass for inertia in r.model.inertias[1:]]
    # Joint i+1 sits at the end of link i; the tip frame at the end of the last link.
    ends = [r.model.jointPlacements[i].translation for i in range(2, r.model.njoints)]
    ends.append(r.model.frames[r.ee_frame_id].placement.translation)
    lengths = [float(np.linalg.norm(p)) for p in ends]
    return r, masses, lengths


@pytest.mark.parametrize("name", sorted(THESIS_ARMS))
def test_shipped_file_matches_the_generator(name):
    spec = THESIS_ARMS[name]
    expected = planar_arm_urdf(spec.masses, spec.lengths, name)
    assert (ROBOTS_DIR / f"{name}.urdf").read_text() == expected


def test_robots_dir_holds_exactly_the_generated_arms(tmp_path):
    assert shipped_robots() == sorted(THESIS_ARMS)
    for path in write_thesis_arms(tmp_path):
        assert path.read_bytes() == (ROBOTS_DIR / path.name).read_bytes()


@pytest.mark.parametrize("name", sorted(CASES))
def test_two_link_arms_have_the_case_studies_parameters(name):
    masses, lengths = CASES[name]
    r, m, lengths_read = masses_and_lengths(name)
    assert r.dof == 2 and r.ee_frame == "tip"
    if masses is not None:
        np.testing.assert_allclose(m, masses, atol=1e-12)
    if lengths is not None:
        np.testing.assert_allclose(lengths_read, lengths, atol=1e-12)
    # Every two-link arm of the thesis has equal lengths (the closed form (8.9) assumes it).
    assert lengths_read[0] == pytest.approx(lengths_read[1], abs=1e-12)


def test_nominal_and_true_arms_pair_up():
    """The ch. 8 model differs from the ch. 8 arm in masses and lengths, ch. 9's in masses."""
    _, m8, l8 = masses_and_lengths("two_link_ch8")
    _, m8n, l8n = masses_and_lengths("two_link_ch8_nominal")
    _, m9n, l9n = masses_and_lengths("two_link_ch9_nominal")
    _, m10, l10 = masses_and_lengths("two_link_ch10")
    _, m10n, l10n = masses_and_lengths("two_link_ch10_nominal")
    assert l8n[0] != l8[0] and m8n != m8
    assert l9n == pytest.approx(l8) and m9n[1] != m8[1]
    assert l10n == pytest.approx(l10) and m10n[0] == m10[0] and m10n[1] != m10[1]


def test_one_link_ch6_inertia_and_gravity():
    """Ch. 6.4: I = 0.031 kg m^2 about the joint, MgL = 0.8 N m (the largest gravity torque)."""
    r = load_robot("one_link_ch6")
    assert r.dof == 1
    for q in np.linspace(-np.pi, np.pi, 9):
        np.testing.assert_allclose(r.mass_matrix(np.array([q])), [[0.031]], atol=1e-12)
        # Angle from the horizontal: g(q) = MgL cos q.
        np.testing.assert_allclose(r.gravity(np.array([q])), [0.8 * np.cos(q)], atol=1e-12)


@pytest.mark.parametrize("name", sorted(THESIS_ARMS))
def test_every_link_can_be_drawn(name):
    """MeshCat needs a visual per moving link (read_urdf reads the shipped file)."""
    from replearn.model.urdf_check import read_urdf

    urdf = read_urdf(ROBOTS_DIR / f"{name}.urdf", name)
    links = {link.name: link for link in urdf.robot.links}
    for i in range(1, len(THESIS_ARMS[name].masses) + 1):
        assert links[f"link{i}"].visuals, f"{name}: link{i} has no visual"


def test_planar_arm_matches_the_shipped_file():
    spec = THESIS_ARMS["two_link_ch8"]
    made = planar_arm(spec.masses, spec.lengths, "made")
    shipped = load_robot("two_link_ch8")
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v, a = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(
            made.inverse_dynamics(q, v, a), shipped.inverse_dynamics(q, v, a), atol=1e-12
        )
    assert made.ee_frame == "tip"


def test_three_link_arm_gravity_and_tip():
    """At the horizontal posture joint i holds every rod beyond it: sum m_k g x_k."""
    masses, lengths = (1.0, 2.0, 0.5), (0.4, 0.3, 0.2)
    r = planar_arm(masses, lengths)
    assert r.dof == 3
    q0 = np.zeros(3)
    np.testing.assert_allclose(r.frame_position(q0), [sum(lengths), 0, 0], atol=1e-12)
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    centres = starts + np.array(lengths) / 2
    expected = [
        G * sum(m * (c - starts[i]) for m, c in zip(masses[i:], centres[i:], strict=True))
        for i in range(3)
    ]
    np.testing.assert_allclose(r.gravity(q0), expected, atol=1e-12)
    # Straight up, gravity has no lever.
    np.testing.assert_allclose(r.gravity(np.array([np.pi / 2, 0, 0])), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "masses, lengths, says",
    [
        ((1.0, 2.0), (0.5,), "one mass and one length per link"),
        ((), (), "one mass and one length per link"),
        ((1.0, -2.0), (0.5, 0.5), "must be > 0"),
        ((1.0, 2.0), (0.5, 0.0), "must be > 0"),
    ],
)
def test_generator_refuses_bad_arms(masses, lengths, says):
    with pytest.raises(ReplearnError, match=says):
        planar_arm_urdf(masses, lengths)


def test_thesis_arms_are_package_data():
    """A non-editable install keeps them: robots/ is the package replearn.robots, shipped."""
    import fnmatch
    from pathlib import Path

    import replearn

    tomllib = pytest.importorskip("tomllib")

    source = Path(replearn.__file__).resolve().parent.parent
    assert ROBOTS_DIR.resolve() == source / "robots"  # the top-level folder of the checkout
    setuptools = tomllib.loads((source / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert setuptools["package-dir"]["replearn.robots"] == "robots"
    assert "replearn.robots" in setuptools["packages"]
    globs = setuptools["package-data"]["replearn.robots"]
    for name in shipped_robots():
        assert any(fnmatch.fnmatch(f"{name}.urdf", g) for g in globs), name
