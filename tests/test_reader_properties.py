"""Property tests (Hypothesis) of the readers: random and mutated inputs never raise anything
but ReplearnError, and a valid input written and read back is the same input.

Each property has a small, fixed budget (``max_examples``, ``deadline``, derandomized), so
the file stays in the fast set; ``HYPOTHESIS_PROFILE=long`` runs ten times the examples.
"""

import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from replearn.controllers.memory import read_memory  # noqa: E402
from replearn.errors import ReplearnError  # noqa: E402
from replearn.model.loading import load_robot  # noqa: E402
from replearn.motion.files import read_motion  # noqa: E402
from replearn.runs.config import PlantConfig, RunConfig, load_config  # noqa: E402

settings.register_profile(
    "fast",
    max_examples=60,
    deadline=2000,  # ms per example: a waypoint motion is timed by ruckig
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("long", parent=settings.get_profile("fast"), max_examples=600)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))

ROBOT = load_robot("two_link_ch4")
FOLDER = Path(tempfile.mkdtemp(prefix="replearn-properties-"))


def written(name: str, data: bytes) -> Path:
    path = FOLDER / name
    path.write_bytes(data)
    return path


def only_replearn_errors(call):
    """Run ``call``; a ReplearnError (one line) is fine, anything else fails the property."""
    try:
        return call()
    except ReplearnError as exc:
        assert "\n" not in str(exc).strip(), str(exc)
        return None


# -- mutations of a valid file ------------------------------------------------------------------
@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` with 1 to 4 edits: a byte changed, bytes inserted, a span deleted or repeated."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(out)))
        kind = draw(st.sampled_from(["set", "insert", "delete", "repeat"]))
        if kind == "set" and at < len(out):
            out[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=8) | st.sampled_from(INSERTS))
        elif kind == "delete":
            del out[at : at + draw(st.integers(1, 16))]
        else:
            out[at:at] = out[at : at + draw(st.integers(1, 32))] * draw(st.integers(1, 3))
    return bytes(out)


#: text that is likely to break a reader where it lands.
INSERTS = [b"nan", b"inf", b"-", b"1e999", b"[", b"]", b"{", b"\"", b",", b"\n", b"=", b"#",
           b"\xef\xbb\xbf", b"\xff\xfe", b"\x00", b"9" * 40, b"true", b"[[", b"1j"]  # fmt: skip

# -- the config reader --------------------------------------------------------------------------
FIELDS = [f for f in RunConfig.__dataclass_fields__]
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=12),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
config_dicts = st.dictionaries(
    st.sampled_from([*FIELDS, "version", "trails", "modle_error"]) | st.text(max_size=10),
    json_values,
    max_size=6,
)
VALID = RunConfig(
    robot="two_link_ch8", controller="pd-feedforward", trials=3, duration=0.5, seed=7,
    stop_rms=1e-6, lock=("joint2",), gains={"beta": 0.5, "kp": [100, 50]},
    plant=PlantConfig("wall", "x>0.7", 5.0),
)  # fmt: skip


@given(config_dicts)
def test_from_dict_of_anything_is_a_config_or_one_line(data):
    only_replearn_errors(lambda: RunConfig.from_dict(data))


@given(st.sampled_from(FIELDS), json_values)
def test_a_valid_config_with_one_field_replaced_is_a_config_or_one_line(name, value):
    data = VALID.to_dict() | {name: value}
    only_replearn_errors(lambda: RunConfig.from_dict(data))


@given(st.binary(max_size=200), st.sampled_from([".toml", ".json"]))
def test_random_bytes_as_a_config_file(data, suffix):
    only_replearn_errors(lambda: load_config(written(f"random{suffix}", data)))


@given(st.data(), st.sampled_from([".toml", ".json"]))
def test_a_mutated_config_file(data, suffix):
    text = (VALID.to_toml() if suffix == ".toml" else VALID.to_json()).encode()
    only_replearn_errors(lambda: load_config(written(f"mutated{suffix}", data.draw(mutated(text)))))


words = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
    min_size=1,
    max_size=12,
).filter(str.strip)
finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def valid_configs(draw) -> RunConfig:
    fields = {
        "robot": draw(st.sampled_from(["two_link_ch4", "panda", "robots/x.urdf"]) | words),
        "controller": draw(st.sampled_from(["pd", "pd-feedforward", "two-mode"])),
        "trials": draw(st.integers(1, 100_000)),
        "dt": draw(st.floats(1e-3, 1.0)),
        "duration": draw(st.none() | st.floats(0.01, 100.0)),
        "model_error": draw(st.floats(0.0, 0.9)),
        "payload": draw(st.floats(0.0, 1e6)),
        "noise": draw(st.booleans()),
        "seed": draw(st.integers(0, 2**32 - 1)),
        "initial_error": draw(finite),
        "stop_rms": draw(st.none() | st.floats(1e-12, 1.0)),
        "memory": draw(st.none() | words),
        "motion": draw(st.none() | words),
        "lock": tuple(draw(st.lists(words, max_size=3))),
        "measure_delay": draw(st.integers(0, 1000)),
        "armature": draw(
            st.none() | st.floats(0.0, 10.0) | st.tuples(finite.map(abs), finite.map(abs))
        ),
    }
    if fields["controller"] == "pd-feedforward":
        fields["gains"] = {"beta": draw(st.floats(0.01, 2.0))}
    try:
        return RunConfig(**fields)
    except ReplearnError:
        hypothesis.assume(False)


@given(valid_configs())
def test_a_valid_config_written_and_read_back_is_the_same(config):
    toml, js = FOLDER / "round.toml", FOLDER / "round.json"
    toml.write_text(config.to_toml(), encoding="utf-8")
    js.write_text(config.to_json(), encoding="utf-8")
    assert load_config(toml) == config
    assert load_config(js) == config
    assert RunConfig.from_dict(json.loads(config.to_json())) == config


# -- the motion reader --------------------------------------------------------------------------
def _csv(t, q) -> bytes:
    out = io.StringIO()
    np.savetxt(out, np.column_stack([t, q]), delimiter=",", header="t,joint1,joint2",
               comments="", fmt="%.17g")  # fmt: skip
    return out.getvalue().encode()


def _npz(**arrays) -> bytes:
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()


T = np.arange(21) * 0.01
Q = np.column_stack([0.2 * np.sin(2 * T), 0.1 * np.sin(3 * T)])
GOOD = {
    ".csv": _csv(T, Q),
    ".npz": _npz(
        t=T, q=Q, v=np.gradient(Q, axis=0), a=Q * 0, joints=np.array(["joint1", "joint2"])
    ),
    ".toml": b'joints = ["joint1", "joint2"]\nwaypoints = [[0.0, 0.0], [0.2, -0.1], [0.0, 0.0]]\n'
    b"velocity_scale = 0.5\n",
}


def _read(name, data):
    return read_motion(written(name, data), ROBOT, 1e-3)


@given(st.binary(max_size=300), st.sampled_from(sorted(GOOD)))
def test_random_bytes_as_a_motion_file(data, suffix):
    only_replearn_errors(lambda: _read(f"random{suffix}", data))


@given(st.data(), st.sampled_from(sorted(GOOD)))
def test_a_mutated_motion_file(data, suffix):
    only_replearn_errors(lambda: _read(f"mutated{suffix}", data.draw(mutated(GOOD[suffix]))))


cells = st.sampled_from(["nan", "inf", "", " ", "1e999", "1j", "0x10", "1_0", "--1", "abc", "1,"])


@given(st.integers(0, len(T) - 1), st.integers(0, 2), cells)
def test_a_bad_csv_cell_is_said_at_its_line_and_column(row, col, cell):
    lines = GOOD[".csv"].decode().splitlines()
    parts = lines[row + 1].split(",")
    parts[col] = cell
    lines[row + 1] = ",".join(parts)
    with pytest.raises(ReplearnError) as info:
        _read("cell.csv", ("\n".join(lines) + "\n").encode())
    assert f"line {row + 2}" in str(info.value)


samples = st.integers(12, 60)


@given(samples, st.floats(-3, 3), st.floats(0.1, 2.0), st.sampled_from([1e-3, 2e-3]))
def test_a_sampled_motion_with_derivatives_is_read_back_as_given(n, offset, amp, dt):
    t = np.arange(n) * dt
    q = offset + amp * np.column_stack([np.sin(t), np.cos(2 * t)])
    v = amp * np.column_stack([np.cos(t), -2 * np.sin(2 * t)])
    a = amp * np.column_stack([-np.sin(t), -4 * np.cos(2 * t)])
    traj, notes = read_motion(written("given.npz", _npz(t=t, q=q, v=v, a=a)), ROBOT, dt)
    assert notes.method == "given"
    assert np.array_equal(traj.q, q) and np.array_equal(traj.v, v) and np.array_equal(traj.a, a)


@given(samples, st.floats(-3, 3), st.floats(0.01, 2.0))
def test_sampled_positions_written_as_csv_are_read_back_at_their_samples(n, offset, amp):
    t = np.arange(n) * 1e-3
    q = offset + amp * np.column_stack([np.sin(5 * t), t**2])
    traj, notes = read_motion(written("back.csv", _csv(t, q)), ROBOT, 1e-3)
    assert notes.kind == "samples" and traj.q.shape == q.shape
    # the spline through every sample (s = 0) gives them back, to rounding
    assert np.max(np.abs(traj.q - q)) <= 1e-9 * max(1.0, float(np.max(np.abs(q))))


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=2, max_size=4))
def test_waypoints_written_as_toml_are_passed_at_rest(points):
    hypothesis.assume(all(math.dist(a, b) > 1e-3 for a, b in zip(points, points[1:], strict=False)))
    rows = ", ".join(f"[{x!r}, {y!r}]" for x, y in points)
    text = f'joints = ["joint1", "joint2"]\nwaypoints = [{rows}]\n'.encode()
    traj, notes = read_motion(written("way.toml", text), ROBOT, 1e-3)
    assert notes.kind == "waypoints"
    np.testing.assert_allclose(traj.q[0], points[0], atol=1e-9)
    np.testing.assert_allclose(traj.q[-1], points[-1], atol=1e-9)
    assert np.max(np.abs(traj.v[[0, -1]])) <= 1e-9


# -- the memory reader --------------------------------------------------------------------------
MEMORY = _npz(**{
    "memory/H": np.zeros((5, 2)),
    "version": np.array(1),
    "meta": np.array(json.dumps({"controller": "pd-feedforward", "trials": 1})),
    "config": np.array("{}"),
})  # fmt: skip


@given(st.data())
def test_a_mutated_memory_file(data):
    only_replearn_errors(lambda: read_memory(written("mem.npz", data.draw(mutated(MEMORY)))))


@given(st.binary(max_size=300))
def test_random_bytes_as_a_memory_file(data):
    only_replearn_errors(lambda: read_memory(written("random.npz", b"PK" + data)))
