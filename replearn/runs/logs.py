"""A robot's joint log read from a CSV file or a ROS 2 bag: ``replearn learn`` and ``identify``.

CSV: a header, then one row per sample: ``t`` (s), and per joint ``q_NAME`` (rad),
``dq_NAME`` (rad/s), ``u_NAME`` (N m), and ``force_K`` (N) where a force is measured; lines
starting with ``#`` are comments. The times may be irregular (``replearn learn`` puts them
on its motion's grid: :func:`on_grid`). Columns of joints the robot does not have (a
gripper's) are ignored, with one line naming them.

ROS 2 bag (a bag folder with ``metadata.yaml``, or a single ``.db3`` / ``.mcap`` file):
``sensor_msgs/msg/JointState`` messages on one topic (``/joint_states`` by default), read by
joint name: ``position`` is q, ``velocity`` q', ``effort`` u. The time of a sample is the
message's header stamp (the bag's receive time where every stamp is zero), counted from the
first message. Messages that name none of the robot's joints (a gripper's own) are skipped.
Read through the ``rosbags`` library (no ROS install): ``pip install 'replearn[ros]'``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.fileio import did_you_mean, read_csv

#: the topic of the joint states in a ROS 2 bag unless one is named.
DEFAULT_TOPIC = "/joint_states"
JOINT_STATE = "sensor_msgs/msg/JointState"
_BAG_SUFFIXES = (".db3", ".mcap")


@dataclass(frozen=True)
class JointLog:
    """Samples of a robot's joints, columns in the robot's joint order.

    Attributes:
        source: the file or bag read.
        t: sample times, s (N,), increasing.
        q: positions, rad (N, dof).
        dq: velocities, rad/s (N, dof), or None where the log has none.
        u: torques, N m (N, dof) (the applied command or the measured effort), or None.
        force: measured forces, N (N, K), or None.
    """

    source: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray | None
    u: np.ndarray | None
    force: np.ndarray | None = None


def is_bag(path: str | Path) -> bool:
    """Whether ``path`` is a ROS 2 bag: a folder with ``metadata.yaml`` or a .db3/.mcap file."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix.lower() in _BAG_SUFFIXES


def read_log(
    path: str | Path,
    joint_names: list[str],
    *,
    need: tuple[str, ...] = ("dq", "u"),
    topic: str = DEFAULT_TOPIC,
    flag: str = "--log",
) -> JointLog:
    """The log at ``path`` (CSV or ROS 2 bag, see the module), columns in ``joint_names``'s order.

    Args:
        path: the CSV file or the bag.
        joint_names: the robot's moving joints.
        need: which of ``dq`` and ``u`` must be in the log (q and t always are).
        topic: the JointState topic of a bag.
        flag: the command-line flag that named the file (for the messages).

    Raises:
        ReplearnError: no such file, a missing column or joint (named), a non-number, times
            that do not increase, or rosbags missing for a bag.
    """
    p = Path(path)
    if is_bag(p):
        if not p.exists():
            raise ReplearnError(f"{flag}: no bag '{p}'; give a ROS 2 bag folder or file.")
        log = _read_bag(p, joint_names, topic, flag)
    else:
        if not p.is_file():
            raise ReplearnError(
                f"{flag}: no file '{p}'; give a CSV log or a ROS 2 bag (folder, .db3 or .mcap)."
            )
        log = _read_csv(p, joint_names, need, flag)
    missing = [k for k in need if getattr(log, k) is None]
    if missing:
        what = {"dq": "velocities", "u": "efforts"}
        raise ReplearnError(
            f"{flag} {p}: the log has no joint {' or '.join(what[k] for k in missing)}; "
            "they are needed here."
        )
    if log.t.size < 2 or np.any(np.diff(log.t) <= 0.0) or not np.all(np.isfinite(log.t)):
        raise ReplearnError(f"{flag} {p}: the sample times must increase from row to row.")
    for key in ("q", "dq", "u", "force"):
        values = getattr(log, key)
        if values is not None and not np.all(np.isfinite(values)):
            row, col = np.argwhere(~np.isfinite(values))[0]
            name = f"force_{col}" if key == "force" else f"{key}_{joint_names[col]}"
            raise ReplearnError(
                f"{flag} {p}: {name} is not finite at sample {row} (t = {log.t[row]:g} s); "
                "a log needs a number in every place."
            )
    return log


def _read_csv(p: Path, names: list[str], need: tuple[str, ...], flag: str) -> JointLog:
    header, data, _ = read_csv(p, flag, "logged value")  # size, encoding, finite numbers
    if len(data) < 1:
        raise ReplearnError(f"{flag} {p}: needs a header and one row per sample.")
    prefixes = ("q",) + tuple(k for k in ("dq", "u") if k in need)
    wanted = ["t"] + [f"{k}_{n}" for k in prefixes for n in names]
    known = ["t"] + [f"{k}_{n}" for k in ("q", "dq", "u") for n in names]
    unknown = [
        h
        for h in header
        if h not in known and not (h.startswith("force_") and h[len("force_") :].isdigit())
    ]
    missing = [c for c in wanted if c not in header]
    if unknown and (missing or not all(_joint_column(h) for h in unknown)):
        h = unknown[0]
        raise ReplearnError(
            f"{flag} {p}: the column '{h}' is not part of a log.{did_you_mean(h, known)} A "
            "log has t and, per joint, q_NAME (rad), dq_NAME (rad/s), u_NAME (applied "
            "command, N m), and force_0, ... where a force is measured; this robot's "
            f"joints are {', '.join(names)}."
        )
    if missing:
        raise ReplearnError(
            f"{flag} {p}: missing column(s) {', '.join(missing)}; a log has t and, per "
            f"joint, q_NAME (rad), dq_NAME (rad/s), u_NAME (applied command, N m)."
        )
    if unknown:
        others = sorted({h.partition("_")[2] for h in unknown})
        warnings.warn(
            f"{flag} {p}: the columns of joint(s) {', '.join(others)} are ignored (this "
            f"robot's joints are {', '.join(names)}).",
            ReplearnWarning,
            stacklevel=4,
        )
    col = {h: k for k, h in enumerate(header)}

    def block(prefix: str) -> np.ndarray | None:
        if not all(f"{prefix}_{n}" in col for n in names):
            return None
        return data[:, [col[f"{prefix}_{n}"] for n in names]].copy()

    force_cols = sorted((h for h in header if h.startswith("force_")), key=header.index)
    force = data[:, [col[h] for h in force_cols]].copy() if force_cols else None
    q = block("q")
    assert q is not None  # checked among the wanted columns
    return JointLog(str(p), data[:, col["t"]].copy(), q, block("dq"), block("u"), force)


def _joint_column(header: str) -> bool:
    """Whether a column is a joint's q_NAME, dq_NAME or u_NAME (of any joint)."""
    prefix, _, name = header.partition("_")
    return prefix in ("q", "dq", "u") and bool(name)


def _reader(p: Path, flag: str):
    """rosbags' reader of a bag folder or file, or one line naming the extra to install."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ReplearnError(
            f"{flag} {p}: reading a ROS 2 bag needs rosbags: pip install 'replearn[ros]'"
        ) from None
    # bags of ROS 2 Humble and before do not carry their message definitions
    return AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def _read_bag(p: Path, names: list[str], topic: str, flag: str) -> JointLog:
    reader = _reader(p, flag)
    try:
        with reader:
            found = [c for c in reader.connections if c.topic == topic]
            if not found:
                listed = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
                raise ReplearnError(
                    f"{flag} {p}: no topic '{topic}' in the bag (its topics: {listed}); name "
                    "the joint states' topic with --topic."
                )
            if any(c.msgtype != JOINT_STATE for c in found):
                raise ReplearnError(
                    f"{flag} {p}: topic '{topic}' holds {found[0].msgtype}, not {JOINT_STATE}."
                )
            samples = [
                (stamp, reader.deserialize(raw, c.msgtype))
                for c, stamp, raw in reader.messages(connections=found)
            ]
    except ReplearnError:
        raise
    except Exception as exc:  # rosbags' own errors: a broken or unknown bag
        raise ReplearnError(
            f"{flag} {p}: not a readable ROS 2 bag ({type(exc).__name__}: {exc})."
        ) from None
    return _joint_states(samples, names, f"{flag} {p}", str(p))


def _joint_states(samples: list, names: list[str], where: str, source: str) -> JointLog:
    """The JointLog of (bag time ns, JointState) pairs, columns by joint name."""
    stamps: list[tuple[int, int]] = []
    rows: dict[str, list[np.ndarray]] = {"q": [], "dq": [], "u": []}
    fields = {"q": "position", "dq": "velocity", "u": "effort"}
    present = {"dq": True, "u": True}
    others: set[str] = set()
    for bag_ns, msg in samples:
        index = {n: k for k, n in enumerate(msg.name)}
        have = [n for n in names if n in index]
        others.update(n for n in msg.name if n not in names)
        if not have:
            continue  # another device's joints on the same topic
        if len(have) < len(names):
            lacking = [n for n in names if n not in index]
            raise ReplearnError(
                f"{where}: a JointState message lacks joint(s) {', '.join(lacking)} (it names "
                f"{', '.join(msg.name)})."
            )
        cols = [index[n] for n in names]
        header_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        stamps.append((header_ns, bag_ns))
        for key, field in fields.items():
            values = np.asarray(getattr(msg, field), dtype=float)
            if key != "q" and values.size == 0:
                present[key] = False
                continue
            if values.size != len(msg.name):
                raise ReplearnError(
                    f"{where}: a JointState message has {values.size} {field} values for "
                    f"{len(msg.name)} names."
                )
            rows[key].append(values[cols])
    if len(stamps) < 2:
        raise ReplearnError(
            f"{where}: fewer than two JointState messages name the joints {', '.join(names)}."
        )
    if others:
        warnings.warn(
            f"{where}: joint(s) {', '.join(sorted(others))} are ignored (this robot's joints "
            f"are {', '.join(names)}).",
            ReplearnWarning,
            stacklevel=5,
        )
    ns = np.array(stamps, dtype=np.int64)
    clock = ns[:, 0] if np.any(ns[:, 0] != 0) else ns[:, 1]
    t = (clock - clock[0]).astype(float) * 1e-9
    return JointLog(
        source,
        t,
        np.array(rows["q"]),
        np.array(rows["dq"]) if present["dq"] else None,
        np.array(rows["u"]) if present["u"] else None,
    )


#: the largest time between two log samples that ``on_grid`` interpolates over, in dt.
MAX_GAP = 5.0
#: how far short of the motion's end (in dt) a log may stop; q is extrapolated over it.
END_SLACK = 0.5
#: how far (in dt) a log's time may be from the motion's sample to count as on it.
ON_GRID = 1e-6


@dataclass(frozen=True)
class Resampling:
    """What :func:`on_grid` did to a log (all times in s).

    Attributes:
        start: the log's first time, made t = 0.
        samples: the log's samples.
        jitter: the largest distance of a log time from the nearest grid time.
        gap: the largest time between two log samples.
        end: the log's last time, from its first.
    """

    start: float
    samples: int
    jitter: float
    gap: float
    end: float


def on_grid(log: JointLog, t: np.ndarray, where: str) -> tuple[JointLog, Resampling | None]:
    """The log at the motion's times ``t`` (s, t_i = i dt from 0), or the log itself on them.

    Times are made relative to the log's first sample. A log whose times are then ``t`` to
    ``ON_GRID`` dt is returned as it is (None: nothing resampled). Otherwise, on ``t``:

    - q is the cubic Hermite interpolant of the logged q with the logged q' as its slopes
      (linear where the log has no q'), q' and the forces are linear interpolants;
    - u_i is the logged command in force at t_i + dt/2, the middle of the step
      [t_i, t_i + dt) the motion holds u_i over (the command of the last log sample at or
      before it): a log's stamp jitter below dt/2 does not move a command to another step,
      and over a dropped sample the command before it is held;
    - the log's samples after the motion's end are not used.

    Raises:
        ReplearnError: two samples more than ``MAX_GAP`` dt apart, or a log that ends more
            than ``END_SLACK`` dt before the motion's end (the time named), in one line.
    """
    from scipy.interpolate import CubicHermiteSpline, make_interp_spline

    dt = float(t[1] - t[0])
    s = log.t - log.t[0]
    if s.size == t.size and np.max(np.abs(s - t)) <= ON_GRID * dt:
        return log, None
    steps = np.diff(s)
    k = int(np.argmax(steps))
    if steps[k] > MAX_GAP * dt:
        raise ReplearnError(
            f"{where}: no sample between t = {s[k]:.6g} and {s[k + 1]:.6g} s (from the log's "
            f"first), a gap of {steps[k]:.3g} s, more than {MAX_GAP:g} dt = {MAX_GAP * dt:.3g} "
            "s; a log must not drop more than a few samples in a row."
        )
    end = float(t[-1])
    if s[-1] < end - END_SLACK * dt:
        raise ReplearnError(
            f"{where}: the log ends at t = {s[-1]:.6g} s (from its first sample), before the "
            f"motion's end at {end:.6g} s; log the whole trial."
        )
    if log.dq is not None:
        q = CubicHermiteSpline(s, log.q, log.dq, axis=0)(t)
        dq = make_interp_spline(s, log.dq, k=1, axis=0)(t)
    else:
        q, dq = make_interp_spline(s, log.q, k=1, axis=0)(t), None
    u = None
    if log.u is not None:
        held = np.searchsorted(s, t + 0.5 * dt, side="right") - 1
        u = log.u[held]
    force = None if log.force is None else make_interp_spline(s, log.force, k=1, axis=0)(t)
    used = s[s <= end + 0.5 * dt]
    nearest = np.abs(used - dt * np.round(used / dt))
    done = Resampling(float(log.t[0]), int(s.size), float(np.max(nearest)), float(steps[k]),
                      float(s[-1]))  # fmt: skip
    return JointLog(log.source, t.copy(), q, dq, u, force), done
