import warnings

import numpy as np
import pytest

import replearn
from replearn.errors import ReplearnError

LAWS = ["pd-feedforward", "arimoto-pd", "discrete-time", "newton", "two-mode", "sadegh",
        "high-gain", "neural"]  # fmt: skip


@pytest.mark.parametrize("law", LAWS)
def test_saved_memory_continues_the_run(tmp_path, law):
    """Trial 1 after --memory is trial 4 of one 4-trial run (rigid plant, exactly)."""
    warnings.simplefilter("ignore")
    kw = dict(controller=law, duration=0.5)
    one = replearn.run("two_link_ch4", trials=4, **kw)
    mem = tmp_path / "m.npz"
    replearn.run("two_link_ch4", trials=3, save_memory=mem, save_last=True, **kw)
    two = replearn.run("two_link_ch4", trials=1, memory=str(mem), **kw)
    assert np.max(np.abs(one[3].q - two[0].q)) <= 1e-12
    assert np.max(np.abs(one[3].u - two[0].u)) <= 1e-12


def test_memory_refused_for_another_law_dt_or_motion(tmp_path):
    mem = tmp_path / "m.npz"
    replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.5,
                 save_memory=mem)  # fmt: skip
    for change, word in (({"controller": "arimoto-pd"}, "law"), ({"dt": 2e-3}, "dt"),
                         ({"trajectory": "ch8"}, "motion")):  # fmt: skip
        kw = {"controller": "pd-feedforward", "duration": 0.5, **change}
        with pytest.raises(ReplearnError, match=word):
            replearn.run("two_link_ch4", trials=1, memory=str(mem), **kw)
    with pytest.raises(ReplearnError, match="no file"):
        replearn.run("two_link_ch4", memory=str(tmp_path / "none.npz"))


def test_memory_file_holds_config_and_export_is_the_table(tmp_path):
    from replearn.controllers.memory import read_memory
    from replearn.controllers.qfilter import QFilter, default_cutoff

    mem, ff = tmp_path / "m.npz", tmp_path / "ff.csv"
    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=2, duration=0.5,
                     save_memory=mem, export_feedforward=ff, save_last=True)  # fmt: skip
    state, meta, config = read_memory(mem)
    assert meta["controller"] == "pd-feedforward" and meta["trials"] == 2
    assert '"controller": "pd-feedforward"' in config
    table = np.loadtxt(ff, delimiter=",", skiprows=1)
    header = ff.read_text().splitlines()[0].split(",")
    assert header == ["t", *h.true_robot.joint_names]
    np.testing.assert_array_equal(table[:, 1:], state["H"])
    # H_3 = H_2 + Q(beta T_2) (beta 0.9, the default Q-filter): the table the next trial plays
    q = QFilter(default_cutoff(h.dt, 10.0), h.dt)
    expected = h.trials[1].u_feedforward + q(0.9 * h.trials[1].u_feedback)
    np.testing.assert_allclose(state["H"], expected, rtol=0, atol=1e-12)


def test_cli_save_then_load(tmp_path):
    from replearn.cli import main

    mem = tmp_path / "m.npz"
    base = ["two_link_ch4", "--controller", "pd-feedforward", "--duration", "0.5", "--quiet"]
    assert main([*base, "--trials", "2", "--save-memory", str(mem), "--save-last"]) == 0
    assert main([*base, "--trials", "1", "--memory", str(mem)]) == 0
    assert main([*base, "--trials", "1", "--memory", str(tmp_path / "x.npz")]) == 2


def test_a_law_without_memory_says_so(tmp_path):
    with pytest.raises(ReplearnError, match="keeps no memory"):
        replearn.run("two_link_ch4", controller="pd", trials=1, duration=0.3,
                     save_memory=tmp_path / "m.npz")  # fmt: skip


@pytest.mark.slow
def test_panda_eleven_trials_equal_ten_plus_one(tmp_path):
    kw = dict(controller="pd-feedforward", model_error=0.2)
    one = replearn.run("panda", trials=11, **kw)
    replearn.run("panda", trials=10, save_memory=tmp_path / "m.npz", save_last=True, **kw)
    two = replearn.run("panda", trials=1, memory=str(tmp_path / "m.npz"), **kw)
    assert np.max(np.abs(one[10].q - two[0].q)) <= 1e-12


def test_outputs_are_written_whole_with_the_umask_mode(tmp_path):
    """JSON, memories and tables get 0644 under umask 022 (mkstemp's 0600 is not kept)."""
    import os

    from replearn.controllers.memory import write_table
    from replearn.fileio import write_atomically

    text, raw, table = tmp_path / "a.json", tmp_path / "b.bin", tmp_path / "c.csv"
    old = os.umask(0o022)
    try:
        write_atomically(text, "{}")
        write_atomically(raw, b"\x00")
        write_table(table, np.arange(3.0), np.ones((2, 1)), ["j"])
    finally:
        os.umask(old)
    for p in (text, raw, table):
        assert p.stat().st_mode & 0o777 == 0o644, p
    assert text.read_text() == "{}" and raw.read_bytes() == b"\x00"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json", "b.bin", "c.csv"]
