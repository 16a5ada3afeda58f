"""A regular install without an extra: what needs it says its name in one line, exit 2.

Each optional module is made unimportable (``sys.modules[name] = None`` makes ``import``
raise ImportError), as on a machine without that extra.
"""

import sys

import numpy as np
import pytest

from replearn.cli import main
from replearn.errors import ReplearnError, optional_import


def _one_line_naming(capsys, argv, extra):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"pip install 'replearn[{extra}]'" in err, err
    return err


def test_optional_import_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ruckig", None)
    with pytest.raises(
        ReplearnError, match=r"waypoints needs ruckig: pip install 'replearn\[motion\]'"
    ):
        optional_import("ruckig", "motion", "waypoints")
    assert optional_import("json", "none", "-") is sys.modules["json"]


def test_waypoints_without_ruckig(monkeypatch, capsys, tmp_path):
    from replearn.model.loading import load_robot

    arm = load_robot("two_link_ch4")
    way = tmp_path / "way.csv"
    points = np.array([arm.reference, arm.reference + 0.3, arm.reference])
    np.savetxt(way, points, delimiter=",", header=",".join(arm.joint_names), comments="")
    monkeypatch.setitem(sys.modules, "ruckig", None)
    err = _one_line_naming(
        capsys, ["run", "two_link_ch4", "--motion", str(way), "--quiet"], "motion"
    )
    assert "--motion with waypoints" in err


def test_mujoco_plant_without_mujoco(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    argv = ["run", "two_link_ch4", "--plant", "mujoco", "--trials", "1", "--quiet"]
    _one_line_naming(capsys, argv, "mujoco")


@pytest.mark.parametrize("module", ["dask.distributed", "pyarrow"])
def test_sweep_without_its_extra(monkeypatch, capsys, tmp_path, module):
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\ntrials = 1\n[grid]\nseed = [0, 1]\n")
    monkeypatch.setitem(sys.modules, module, None)
    _one_line_naming(capsys, ["sweep", str(spec), "--out", str(tmp_path / "o")], "sweep")


def test_the_osqp_cross_check_without_osqp(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "osqp", None)
    argv = [
        "run", "two_link_ch4", "--controller", "norm-optimal", "--gain", "limits=true",
        "--gain", "qp=osqp", "--trials", "2", "--duration", "0.1", "--quiet",
    ]  # fmt: skip
    _one_line_naming(capsys, argv, "qp")
