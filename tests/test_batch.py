"""Batched runs (replearn.runs.batch): equal to the same runs made one at a time, refusals, and
the sweep's use of them."""

import numpy as np
import pytest

import replearn
from replearn.errors import ReplearnError
from replearn.runs.api import config_of
from replearn.runs.batch import batch_key, can_batch, group_runs, run_batch, why_not
from replearn.runs.history import RunStatus
from replearn.runs.simulate import DivergenceError

FIELDS = ("q", "v", "q_measured", "v_measured", "u", "u_feedback", "u_feedforward")


def runs(robot):
    """Six short runs differing in law, gains, model error, payload, seed and noise."""
    table = [
        ("pd-feedforward", True, 1, {"beta": 0.5}, 0.2, 0.0),
        ("pd-feedforward", True, 2, {"beta": 0.9}, 0.1, 0.0),
        ("pd-feedforward", False, 3, {"beta": 0.7}, 0.3, 0.5),
        ("pd-feedforward", True, 7, {"beta": 1.1, "bandwidth": 15.0}, 0.0, 0.5),
        ("pd", True, 4, {}, 0.2, 0.5),
        ("pd", False, 5, {"kp": 50.0}, 0.0, 0.0),
    ]
    return [
        config_of(
            robot,
            controller=c,
            trials=2,
            duration=0.3,
            noise=nz,
            seed=s,
            gains=g,
            model_error=me,
            payload=pl,
        )
        for c, nz, s, g, me, pl in table
    ]


def difference(a, b):
    assert a.status is b.status is RunStatus.COMPLETE
    assert len(a) == len(b) == 2
    assert a.to_dict().keys() == b.to_dict().keys()
    assert a.kept == b.kept
    d = 0.0
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert ta.saturated_steps == tb.saturated_steps
        for f in FIELDS:
            d = max(d, float(np.abs(getattr(ta, f) - getattr(tb, f)).max()))
    for ma, mb in zip(a.metrics(), b.metrics(), strict=True):
        assert ma.keys() == mb.keys()
        d = max(d, max(abs(ma[k] - mb[k]) for k in ma))
    return d


@pytest.mark.parametrize("robot", ["two_link_ch4", "panda"])
def test_a_batch_equals_the_runs_one_at_a_time(robot):
    configs = runs(robot)
    assert can_batch(configs)
    alone = [replearn.run(c) for c in configs]
    for dynamics, tolerance in (("parallel", 1e-9), ("loop", 0.0)):
        batched = run_batch(configs, dynamics=dynamics)
        for b, a, c in zip(batched, alone, configs, strict=True):
            assert difference(b, a) <= tolerance, dynamics
            assert b.config == c and b.to_dict()["config"]["seed"] == c.seed
            assert b.resolved == a.resolved
    # the seeds and the gains matter: the runs differ from each other
    assert batched[0].series("rms_error") != batched[1].series("rms_error")


def test_a_diverging_run_ends_alone_and_the_others_go_on():
    good = config_of(
        "two_link_ch4", controller="pd-feedforward", trials=3, duration=0.3, saturate=False
    )
    bad = good.with_changes(gains={"kp": 1e9, "kd": 1e-3})
    with pytest.raises(ReplearnError) as raised:
        replearn.run(bad)
    g, b = run_batch([good, bad])
    assert g.status is RunStatus.COMPLETE and len(g) == 3
    assert b.status is RunStatus.DIVERGED and b.reason == str(raised.value)
    assert isinstance(raised.value, DivergenceError)
    assert len(b) == len(raised.value.history)


def test_can_batch_refuses_what_it_cannot_batch():
    base = config_of("two_link_ch4", controller="pd-feedforward", trials=2, duration=0.3)
    refused = base.with_changes(payload_variation=0.1)
    assert batch_key(refused) is None
    assert not can_batch([base, refused])
    assert why_not([base, refused]).startswith("run 1: payload_variation")
    # every law and every plant batches; a batch shares its robot, plant, motion and clock
    for c in (base.with_changes(controller="two-mode"), base.with_changes(friction=True)):
        assert can_batch([base, c])
    other = [
        base.with_changes(dt=5e-4),
        base.with_changes(trials=3),
        base.with_changes(robot="panda"),
        base.with_changes(flexible="1e4,0.1"),
        base.with_changes(measure_delay=1),
    ]
    for c in other:
        assert batch_key(c) is not None and not can_batch([base, c])
        assert "differs from run 0" in why_not([base, c])
    with pytest.raises(ReplearnError, match="do not batch"):
        run_batch([base, refused])
    two_mode = base.with_changes(controller="two-mode")
    groups, alone = group_runs([two_mode, base, refused, other[0], base.with_changes(seed=3)])
    # a group's runs in the order of their laws (a batch's laws of one class together)
    assert sorted(groups) == [[1, 4, 0], [3]] and alone == [2]


def test_the_sweep_uses_the_batch_and_its_rows_equal_the_unbatched_sweeps(tmp_path, monkeypatch):
    pytest.importorskip("dask.distributed")
    pytest.importorskip("pyarrow")
    from dask.distributed import Client, LocalCluster

    import replearn.sweep.batched as batched
    from replearn.sweep import run_sweep

    spec = {
        "base": {
            "robot": "two_link_ch4",
            "controller": "pd-feedforward",
            "trials": 2,
            "duration": 0.3,
            "noise": True,
        },
        "grid": {
            "gains.beta": [0.3, 0.9],
            "seed": [0, 1],
            "controller": ["pd-feedforward", "two-mode"],
        },
    }
    tasks = []
    real_plan = batched.plan

    def spy(todo, size, workers=1):
        out = real_plan(todo, size, workers)
        tasks.append([len(t) for t in out])
        return out

    monkeypatch.setattr("replearn.sweep.runner.plan", spy)
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as c,
        Client(c) as client,
    ):
        got = run_sweep(spec, tmp_path / "b.parquet", client=client, progress=False)
        ref = run_sweep(spec, tmp_path / "s.parquet", client=client, progress=False, batch=1)
    # the 8 runs are one group: one batch of both laws (a task has at least MIN_BATCH runs
    # while every worker has one)
    assert batched.MIN_BATCH >= 8 and sorted(tasks[0]) == [8]
    assert set(tasks[1]) == {1}
    drop = {"run", "key"}
    a = got.table().sort_by("run").to_pylist()
    b = ref.table().sort_by("run").to_pylist()
    assert len(a) == len(b) == 8
    for ra, rb in zip(a, b, strict=True):
        assert ra["status"] == "complete"
        assert {k: v for k, v in ra.items() if k not in drop} == {
            k: v for k, v in rb.items() if k not in drop
        }


# -- every law, every plant: bit for bit the single runs ---------------------------------------

ALL_FIELDS = (*FIELDS, "motor_q", "motor_v", "force")


def same_to_the_bit(a, b):
    """Two Histories of one config hold the same bytes: series, figures, records, status."""
    assert (a.status, a.reason, len(a), a.kept) == (b.status, b.reason, len(b), b.kept)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert ta.saturated_steps == tb.saturated_steps
        for f in ALL_FIELDS:
            x, y = getattr(ta, f), getattr(tb, f)
            assert (x is None) == (y is None), f
            if x is not None:
                assert x.tobytes() == y.tobytes(), f
        assert ta.record.figures == tb.record.figures
    for ma, mb in zip(a.metrics(), b.metrics(), strict=True):
        assert ma == mb
    assert a.to_dict() == b.to_dict()


def rigid_laws():
    from replearn.controllers.registry import controller_classes
    from replearn.plants.rigid import RigidPlant

    return [n for n, c in controller_classes().items() if issubclass(RigidPlant, c.plants)]


def three(config):
    """Three runs of a config: other seeds, noise on one, a model error on another."""
    return [
        config,
        config.with_changes(seed=3, noise=True),
        config.with_changes(seed=5, model_error=0.2),
    ]


def check_batch(configs, dynamics="loop"):
    alone = []
    for c in configs:
        try:
            alone.append(replearn.run(c))
        except DivergenceError as exc:
            alone.append(exc.history)
    batched = run_batch(configs, dynamics=dynamics)
    for b, a in zip(batched, alone, strict=True):
        same_to_the_bit(b, a)
    return batched


@pytest.mark.parametrize("law", rigid_laws())
def test_every_law_batches_bit_for_bit(law):
    base = config_of("two_link_ch4", controller=law, trials=2, duration=0.2)
    configs = three(base)
    assert can_batch(configs)
    check_batch(configs)


@pytest.mark.parametrize(
    "changes",
    [
        {"controller": "two-mode", "flexible": "1e4,0.1"},
        {"controller": "flexible-nonsingular", "flexible": "1e4,0.1"},
        {"controller": "pd-feedforward", "friction": True},
        {"controller": "two-mode", "joint_friction": "coulomb:fc=0.5", "armature": 0.01},
        {"controller": "pd-feedforward", "simulator": "mujoco"},
        {"controller": "arimoto-pd", "measure_delay": 2, "command_delay": 1},
        {"controller": "two-mode", "measure_delay": 1, "known_delay": 1},
        {"controller": "norm-optimal", "known_delay": 2},
        {"controller": "pd-feedforward", "wall": "x=0.7", "robot": "two_link_ch8",
         "known_delay": 1},  # fmt: skip
        {"controller": "norm-optimal", "encoder_resolution": 1e-4},
        {"controller": "pd-feedforward", "wall": "x=0.7", "robot": "two_link_ch8"},
        # the force and the motors recorded as read, late, as run_trial records them
        {"controller": "pd-feedforward", "wall": "x=0.7", "robot": "two_link_ch8",
         "measure_delay": 1},  # fmt: skip
        {"controller": "two-mode", "flexible": "1e4,0.1", "measure_delay": 2},
    ],
    ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()),
)
def test_other_plants_and_sensors_batch_bit_for_bit(changes):
    base = dict(robot="two_link_ch4", trials=2, duration=0.2) | changes
    configs = three(config_of(base.pop("robot"), **base))
    assert can_batch(configs)
    check_batch(configs)


def test_mixed_laws_in_one_batch_and_the_fast_dynamics():
    base = config_of("two_link_ch4", trials=2, duration=0.2)
    configs = [
        base.with_changes(controller=c, seed=s)
        for c, s in (("two-mode", 1), ("pd", 2), ("two-mode", 3), ("arimoto-d", 4))
    ]
    check_batch(configs)
    fast = run_batch(configs, dynamics="parallel")
    alone = [replearn.run(c) for c in configs]
    for f, a in zip(fast, alone, strict=True):  # abaInParallel: WORLD, the plant LOCAL
        assert difference(f, a) <= 1e-9


def test_a_run_from_a_memory_batches(tmp_path):
    from replearn.runs.api import execute

    base = config_of("two_link_ch4", controller="two-mode", trials=2, duration=0.2)
    execute(base, save_memory=tmp_path / "m.npz")
    configs = three(base.with_changes(memory=str(tmp_path / "m.npz")))
    assert can_batch(configs)
    check_batch(configs)


def test_two_modes_model_estimate_in_a_batch_is_each_runs_own():
    # S_hat_0 'model' (4.26) for the runs at once (a stacked matmul): the single runs' bytes.
    # Four runs on the two-link arm with noise were what showed a strided M~ (numpy's own
    # loop, not BLAS's) differing in the last bit.
    configs = [
        config_of(
            "two_link_ch4", controller="two-mode", trials=2, duration=0.3, noise=True,
            seed=s, gains={"beta": b},
        )  # fmt: skip
        for b in (0.3, 0.9)
        for s in (0, 1)
    ]
    for b, c in zip(run_batch(configs, dynamics="loop"), configs, strict=True):
        same_to_the_bit(b, replearn.run(c))


def test_the_exact_dynamics_steps_in_the_compiled_library():
    from replearn.runs import compiled, lockstep
    from replearn.runs.api import build

    lib = compiled.library()
    if isinstance(lib, str):
        pytest.skip(lib)
    plants = [
        build(config_of("panda", controller="pd", payload=p, duration=0.1)).plant
        for p in (0.0, 0.5, 0.0)
    ]
    n = plants[0].dof
    rng = np.random.default_rng(3)
    x, u = rng.standard_normal((3, 2 * n)), 5 * rng.standard_normal((3, n))
    stepper = compiled.lockstep([p.robot.model for p in plants])
    assert stepper is not None
    python = lockstep._dynamics(plants, n, "loop")
    for name, step in (("rk4", lockstep._rk4), ("euler", lockstep._euler)):
        # pin.aba per run in one C++ call: the Python loop's bytes (payloads differ per run)
        got = stepper.step(x, u, 1e-3, name)
        assert got.tobytes() == step(python, x, u, 1e-3).tobytes()
    with pytest.raises(ReplearnError, match="compiled batch"):
        stepper.step(x[:2], u[:2], 1e-3, "rk4")


def test_runs_of_one_model_and_motion_share_the_resets_computations(monkeypatch):
    from replearn.controllers import base
    from replearn.controllers.base import Task
    from replearn.runs.api import build

    monkeypatch.setattr(base, "_SHARED", {})
    calls = []
    real = base.Robot.inverse_dynamics

    def counted(self, *args):
        calls.append(1)
        return real(self, *args)

    monkeypatch.setattr(base.Robot, "inverse_dynamics", counted)
    laws = []
    for seed, error in ((1, 0.0), (2, 0.0), (3, 0.2)):
        built = build(config_of("two_link_ch4", controller="arimoto-pd", duration=0.3,
                                seed=seed, model_error=error))  # fmt: skip
        built.law.reset(Task(built.reference, built.nominal, built.plant.spec))
        laws.append(built.law)
    N = laws[0].u.shape[0]
    assert len(calls) == 2 * N  # the second run's u_0 was the first's; the third's model differs
    assert laws[0].u.tobytes() == laws[1].u.tobytes() and laws[0].u is not laws[1].u
    assert laws[0].condition == laws[1].condition
    assert laws[0].u.tobytes() != laws[2].u.tobytes()


def test_compiled_off_keeps_the_batch_out_of_the_compiled_library(monkeypatch):
    # --compiled off says 'never': the lockstep batch's exact dynamics steps in Python then,
    # and runs that differ in it do not batch together.
    from replearn.runs import compiled

    asked = []
    real = compiled.lockstep

    def counted(models):
        asked.append(len(models))
        return real(models)

    monkeypatch.setattr(compiled, "lockstep", counted)
    base = config_of("two_link_ch4", controller="pd", trials=1, duration=0.05)
    off = [base.with_changes(compiled="off", seed=s) for s in (1, 2)]
    assert can_batch(off) and not can_batch([base, off[0]])
    run_batch(off, dynamics="loop")
    assert asked == []
    run_batch([base, base.with_changes(seed=2)], dynamics="loop")
    assert asked, "with compiled auto the batch asks for the library"


def test_the_shared_table_takes_threads(monkeypatch):
    # runs in threads (a Dask worker with several) fill and trim one table: no
    # 'dictionary changed size during iteration'
    import sys
    import threading

    from replearn.controllers import base

    monkeypatch.setattr(base, "_SHARED", {})
    errors = []

    def work(t):
        try:
            for k in range(2000):
                got = base.shared((t, k), lambda k=k: np.full(10, float(k)))
                assert got[0] == k
        except Exception as exc:  # noqa: BLE001 - what a thread raised, to the test
            errors.append(repr(exc))

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert errors == [] and len(base._SHARED) <= base.SHARED_KEEP
