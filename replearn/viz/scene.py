"""A History as a MeshCat animation: a self-contained HTML file, or a live local server.

The scene shows, trial after trial:

- the true robot moving as it did in that trial (its URDF's visual geometry: the thesis arms'
  cylinders and spheres, the meshes of the example-robot-data arms);
- a translucent green "ghost" robot following the desired motion, and the desired path of
  the end-effector frame as a green line;
- the end-effector path of the trial being played as a red line;
- a label "trial k of n" with that trial's RMS position error;
- the contact force at the end-effector frame as an orange arrow (and the desired force as a
  translucent green one) where the trials have a force.

The scene is recorded once (:func:`build_scene`) as MeshCat commands and a
``meshcat.animation.Animation``; :func:`export_html` writes it as one HTML file with the MeshCat
viewer inlined (it needs no network and no server), :func:`serve` replays it to a MeshCat
server bound to 127.0.0.1.

Our choices (the thesis shows no animation): 30 frames per second, a 0.5 s pause at the end of
each trial, the ghost drawn from the collision geometry when the visual one is made of mesh
files (the Panda's visual meshes are 10 MB, its collision hulls 0.1 MB), force arrows 1/4 of
the scene's size at the largest force.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.viz.geometry import RobotGeometry, robot_geometry
from replearn.viz.recorder import SceneRecorder

#: RGBA of the ghost robot that follows the desired motion.
GHOST_RGBA = (0.15, 0.85, 0.3, 0.22)


DESIRED_PATH_COLOR = 0x22AA33


ACTUAL_PATH_COLOR = 0xDD2222


FORCE_COLOR = 0xFF8800


FRAMES_PER_SECOND = 30.0


HOLD_SECONDS = 0.5


def build_scene(
    history: Any,
    *,
    trials: Iterable[int] | None = None,
    fps: float = FRAMES_PER_SECOND,
    ghost: bool = True,
    paths: bool = True,
    forces: bool = True,
    force_scale: float | None = None,
    hold: float = HOLD_SECONDS,
    play: bool = True,
) -> Any:
    """Record the animation of a History into a ``meshcat.Visualizer`` backed by a SceneRecorder.

    Args:
        history: the run (its ``true_robot`` is drawn).
        trials: trial numbers to play (1 for the first), among the kept ones; None for every
            kept trial (the first, the best and the last unless the run kept all:
            :class:`replearn.runs.history.Keep`).
        fps: frames per second of the animation (the trial's samples are thinned to it).
        ghost: draw the desired motion as a translucent robot.
        paths: draw the desired and the actual end-effector paths.
        forces: draw contact forces as arrows where trials have a force.
        force_scale: arrow length per newton, m/N; None for 1/4 of the scene size at the
            largest force.
        hold: s the last pose of each trial is held before the next starts.
        play: start playing when the page opens.

    Returns:
        The visualizer; ``visualizer.static_html()`` is the page, ``visualizer.window`` the
        :class:`SceneRecorder`.
    """
    with warnings.catch_warnings():
        # meshcat 0.3 imports zmq.eventloop.ioloop, deprecated by pyzmq: not ours to fix.
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation as ma
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

    chosen = _chosen_trials(history, trials)
    robot = _true_robot(history)
    if not 0 < fps < np.inf:
        raise ReplearnError(f"fps must be a positive number of frames per second; got {fps}.")
    if not 0 <= hold < np.inf:
        raise ReplearnError(f"hold is in seconds and must be >= 0; got {hold}.")
    geometry = robot_geometry(robot)
    recorder = SceneRecorder(f"replearn: {history.robot}, {history.controller}")
    recorder.caption = (
        f"{history.robot}  |  {history.controller}  |  {len(history)} trials of "
        f"{history.duration:g} s\nrobot: what it did   green ghost and line: desired motion\n"
        "red line: end-effector path of the trial"
    )
    vis = meshcat.Visualizer(window=recorder)

    drawn = _load_robot(MeshcatVisualizer, geometry, geometry.visual, vis, "robot", None)
    ghost_geom = geometry.visual
    if geometry.uses_mesh_files and geometry.collision is not None:
        ghost_geom = geometry.collision
    ghost_viz = (
        _load_robot(MeshcatVisualizer, geometry, ghost_geom, vis, "ghost", GHOST_RGBA)
        if ghost
        else None
    )

    # Sample indices shown, and the poses they give.
    step = max(1, int(round(1.0 / (fps * history.dt))))
    first = chosen[0]
    n = first.t.size
    idx = np.unique(np.r_[np.arange(0, n, step), n - 1])
    desired = _poses(drawn, robot, first.desired.q[idx])
    actual = {t.index: _poses(drawn, robot, _link_q(t, robot)[idx]) for t in chosen}

    everything = np.vstack([desired.points] + [a.points for a in actual.values()])
    center, size = _extent(everything)
    vis.set_transform(_translation(-center))  # the camera looks at the origin: move the scene
    vis["/Grid"].set_transform(_translation(-center))
    vis["/Axes"].set_transform(_translation(-center))
    view_dir = _view_direction(desired.points)
    distance = 1.3 * size + 0.2
    eye = view_dir * distance
    vis["/Cameras/default/rotated/<object>"].set_property("position", [eye[0], eye[2], -eye[1]])

    if paths:
        vis["paths/desired"].set_object(_line(desired.ee, DESIRED_PATH_COLOR, mg))
        for t in chosen:
            vis[f"paths/trial{t.index}"].set_object(
                _line(actual[t.index].ee, ACTUAL_PATH_COLOR, mg)
            )
    labels = _labels(vis, history, chosen, center, size, view_dir, mg)

    arrows = _force_arrows(vis, history, chosen, size, force_scale, mg) if forces else None

    anim = ma.Animation(default_framerate=fps)
    frames_per_trial = first.t[-1] * fps
    slot_frames = frames_per_trial + hold * fps
    ghost_placements = (
        [_geometry_placements(ghost_viz, drawn.model, q) for q in desired.configurations]
        if ghost_viz is not None
        else None
    )
    # Frame times within a trial; the last pose is held until just before the next trial.
    offsets = list(first.t[idx] * fps)
    samples = list(range(idx.size))
    if hold > 0:
        offsets.append(slot_frames - 0.01)
        samples.append(idx.size - 1)
    for slot, t in enumerate(chosen):
        start = slot * slot_frames
        for k, offset in zip(samples, offsets, strict=True):
            with anim.at_frame(vis, float(start + offset)) as f:
                _place(f, drawn, actual[t.index].placements[k])
                if ghost_placements is not None:
                    _place(f, ghost_viz, ghost_placements[k])
                if arrows is not None:
                    arrows.place(f, t, idx[k], actual[t.index].ee[k], desired.ee[k])
        # This trial's label and path show from its start to the next trial's start.
        shown = [labels[t.index]] + ([f"paths/trial{t.index}"] if paths else [])
        for path in shown:
            vis[path].set_property("visible", slot == 0)  # before the animation starts
            keys = [(0.0, slot == 0)]
            if slot > 0:
                keys.append((start, True))
            if slot < len(chosen) - 1:
                keys.append((start + slot_frames, False))
            for frame, visible in keys:
                with anim.at_frame(vis, float(frame)) as f:
                    f[path].set_property("visible", "boolean", visible)
    vis.set_animation(anim, play=play, repetitions=1)
    return vis


def _chosen_trials(history: Any, trials: Iterable[int] | None) -> list[Any]:
    if len(history) == 0 or not history.trials:
        raise ReplearnError("the History has no trials to animate.")
    if trials is None:
        return list(history.trials)
    by_index = {t.index: t for t in history.trials}
    out = []
    for k in trials:
        if k not in by_index:
            raise ReplearnError(
                f"no trial {k} kept in this run; its time series are those of trials "
                f"{', '.join(str(i) for i in by_index)} of {len(history)} (keep='all' keeps "
                "every trial)."
            )
        out.append(by_index[k])
    if not out:
        raise ReplearnError("trials is empty; give at least one trial number (1 for the first).")
    return out


def _true_robot(history: Any) -> Any:
    robot = getattr(history, "true_robot", None)
    if robot is not None:
        return robot
    from replearn.model.loading import load_robot

    source = history.resolved.source or history.robot
    try:
        return load_robot(source)
    except ReplearnError as exc:
        raise ReplearnError(
            f"this History does not carry its robot (true_robot is None) and '{source}' does "
            f"not load ({exc}); set history.true_robot to the Robot to draw."
        ) from exc


def _link_q(trial: Any, robot: Any) -> np.ndarray:
    q = np.asarray(trial.q)
    if q.ndim != 2 or q.shape != (trial.desired.t.size, robot.dof):
        raise ReplearnError(
            f"trial {trial.index}: q has shape {q.shape}; drawing {robot.name} needs one row "
            f"per sample ({trial.desired.t.size}) and one column per joint ({robot.dof})."
        )
    return q


def _load_robot(
    viz_cls: Any, geometry: RobotGeometry, geom: pin.GeometryModel, vis: Any, root: str, rgba: Any
) -> Any:
    """A pinocchio MeshcatVisualizer for ``geom`` under ``root``, warnings as ReplearnWarning."""
    viz = viz_cls(geometry.model, collision_model=None, visual_model=geom)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=root, visual_color=list(rgba) if rgba else None)
    for w in caught:
        if issubclass(w.category, DeprecationWarning):
            continue
        warnings.warn(
            f"drawing {root}: {' '.join(str(w.message).split())}", ReplearnWarning, stacklevel=3
        )
    if rgba is not None:
        # visual_color reaches primitives and STL meshes; the "color" property also recolours
        # meshes that bring their own materials (Collada).
        for obj in viz.visual_model.geometryObjects:
            vis[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)].set_property(
                "color", list(rgba)
            )
    return viz


@dataclass
class _Poses:
    """Geometry placements and tool positions along a sampled motion."""

    configurations: np.ndarray
    placements: list[list[np.ndarray]]
    ee: np.ndarray
    points: np.ndarray


def _poses(viz: Any, robot: Any, q: np.ndarray) -> _Poses:
    model = viz.model
    data = model.createData()
    fid = model.getFrameId(robot.ee_frame)
    configurations = np.array([robot.configuration(qi) for qi in q])
    placements: list[list[np.ndarray]] = []
    ee: list[np.ndarray] = []
    points: list[np.ndarray] = []
    for qi in configurations:
        placements.append(_geometry_placements(viz, model, qi, data))
        pin.updateFramePlacement(model, data, fid)
        ee.append(data.oMf[fid].translation.copy())
        points.extend(data.oMi[j].translation.copy() for j in range(model.njoints))
        points.append(ee[-1])
    return _Poses(configurations, placements, np.array(ee), np.array(points))


def _geometry_placements(
    viz: Any, model: pin.Model, q: np.ndarray, data: pin.Data | None = None
) -> list[np.ndarray]:
    data = data if data is not None else model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, viz.visual_model, viz.visual_data)
    return [viz.visual_data.oMg[i].homogeneous.copy() for i in range(viz.visual_model.ngeoms)]


def _place(frame: Any, viz: Any, placements: list[np.ndarray]) -> None:
    # Position and orientation only: a mesh's scale stays as loadViewerModel set it.
    for obj, T in zip(viz.visual_model.geometryObjects, placements, strict=True):
        frame[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)].set_transform(T)


def _extent(points: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    return 0.5 * (lo + hi), max(float(np.max(hi - lo)), 0.3)


def _view_direction(points: np.ndarray) -> np.ndarray:
    """Unit vector from the scene to the camera: across the plane of a planar motion."""
    centred = points - points.mean(axis=0)
    eigvals, eigvecs = np.linalg.eigh(centred.T @ centred)
    up = np.array([0.0, 0.0, 1.0])
    if eigvals[0] <= 1e-8 * max(eigvals[-1], 1e-300):
        normal = eigvecs[:, 0]
        if normal @ np.array([0.3, -1.0, 0.2]) < 0:
            normal = -normal
        d = normal + 0.25 * up
        if np.linalg.norm(np.cross(d, up)) > 0.2 * np.linalg.norm(d):
            return d / np.linalg.norm(d)
    d = np.array([1.0, -1.1, 0.7])
    return d / np.linalg.norm(d)


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _line(points: np.ndarray, color: int, mg: Any) -> Any:
    return mg.Line(
        mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
        mg.LineBasicMaterial(color=color, linewidth=2),
    )


class _PlaneGeometry:
    """three.js PlaneGeometry (in the local x-y plane, facing +z); meshcat 0.3 has none."""

    def __new__(cls, width: float, height: float) -> Any:
        import meshcat.geometry as mg

        class Plane(mg.Geometry):
            def lower(self, object_data: Any) -> dict[str, Any]:
                return {"uuid": self.uuid, "type": "PlaneGeometry", "width": width,
                        "height": height}  # fmt: skip

        return Plane()


def _label_png(text: str) -> bytes:
    """A white rounded box with ``text`` in black, as PNG bytes (512 x 64 px)."""
    from matplotlib import font_manager
    from PIL import Image, ImageDraw, ImageFont

    image = Image.new("RGBA", (512, 64), (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    draw.rounded_rectangle((2, 2, 509, 61), radius=12, fill=(255, 255, 255, 220))
    font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 30)
    draw.text((256, 32), text, fill=(10, 10, 10, 255), font=font, anchor="mm")
    out = io.BytesIO()
    image.save(out, format="PNG")
    return out.getvalue()


def _labels(
    vis: Any,
    history: Any,
    chosen: list[Any],
    center: np.ndarray,
    size: float,
    view_dir: np.ndarray,
    mg: Any,
) -> dict[int, str]:
    """One label per trial above the scene, facing the camera; returns trial -> path."""
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, view_dir)
    right /= np.linalg.norm(right)
    face_up = np.cross(view_dir, right)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([right, face_up, view_dir])
    T[:3, 3] = center + face_up * (0.7 * size)
    width = 0.8 * size
    paths = {}
    for t in chosen:
        text = f"trial {t.index} of {len(history)}   RMS e {t.metrics()['rms_error']:.2e}"
        texture = mg.ImageTexture(mg.PngImage(_label_png(text)))
        # Drawn over everything (no depth test): the robot must not hide the trial number.
        material = mg.MeshBasicMaterial(map=texture, transparent=True, depthTest=False)
        path = f"labels/trial{t.index}"
        vis[path].set_object(mg.Mesh(_PlaneGeometry(width, width / 8.0), material))
        vis[path].set_transform(T)
        paths[t.index] = path
    return paths


class _ForceArrows:
    """The measured (and desired) force at the end-effector frame as arrows."""

    def __init__(self, vis: Any, axes: dict[int, np.ndarray], scale: float, mg: Any) -> None:
        self.axes, self.scale = axes, scale
        self.paths = {"measured": "forces/measured", "desired": "forces/desired"}
        radius = 0.01 * max(scale * 4.0, 0.3)
        for kind, color, opacity in (("measured", FORCE_COLOR, 1.0), ("desired", 0x22CC44, 0.4)):
            material = mg.MeshPhongMaterial(color=color, opacity=opacity)
            root = self.paths[kind]
            # An arrow of unit length along +y (three.js cylinders are along y).
            vis[f"{root}/shaft"].set_object(mg.Cylinder(0.8, radius), material)
            vis[f"{root}/shaft"].set_transform(_translation(np.array([0.0, 0.4, 0.0])))
            vis[f"{root}/head"].set_object(
                mg.Cylinder(0.2, radiusTop=0.0, radiusBottom=2.5 * radius), material
            )
            vis[f"{root}/head"].set_transform(_translation(np.array([0.0, 0.9, 0.0])))
            vis[root].set_property("scale", [1e-6, 1e-6, 1e-6])

    def place(self, frame: Any, trial: Any, i: int, ee: np.ndarray, ee_desired: np.ndarray) -> None:
        if trial.index not in self.axes:
            return
        axes = self.axes[trial.index]
        for kind, force, at in (
            ("measured", trial.force, ee),
            ("desired", trial.force_desired, ee_desired),
        ):
            if force is None:
                continue
            a = axes[i] if axes.ndim == 3 else axes
            vector = np.asarray(force[i], dtype=float) @ a
            length = float(np.linalg.norm(vector)) * self.scale
            T = _translation(at)
            if length > 1e-9:
                T[:3, :3] = pin.Quaternion.FromTwoVectors(
                    np.array([0.0, 1.0, 0.0]), vector / np.linalg.norm(vector)
                ).matrix()
                scale = [1.0, length, 1.0]
            else:
                scale = [1e-6, 1e-6, 1e-6]
            node = frame[self.paths[kind]]
            node.set_transform(T)
            node.set_property("scale", "vector3", scale)


def force_axes(history: Any, trial: Any) -> np.ndarray | None:
    """World directions of the components of ``trial.force``: (m, 3) or (N + 1, m, 3), or None.

    A 3-component force is a world-frame vector. Any other force needs its directions from
    the plant: ``history.force_axes`` (:attr:`replearn.runs.history.Resolved.force_axes`; for
    a 1-component normal force, the surface normal as a (1, 3) array).
    """
    if trial.force is None:
        return None
    m = np.asarray(trial.force).shape[1]
    given = getattr(history, "force_axes", None)
    if given is not None:
        axes = np.asarray(given, dtype=float)
        if axes.ndim == 1:
            axes = axes[None, :]
        if axes.shape[-2:] != (m, 3):
            raise ReplearnError(
                f"force_axes of trial {trial.index} has shape {axes.shape}; it must be (m, 3) "
                f"or (N + 1, m, 3) with m = {m} force components."
            )
        return axes
    return np.eye(3) if m == 3 else None


def _force_arrows(
    vis: Any,
    history: Any,
    chosen: list[Any],
    size: float,
    force_scale: float | None,
    mg: Any,
) -> _ForceArrows | None:
    axes: dict[int, np.ndarray] = {}
    largest = 0.0
    for t in chosen:
        if t.force is None:
            continue
        a = force_axes(history, t)
        if a is None:
            warnings.warn(
                f"trial {t.index}: its force has {np.asarray(t.force).shape[1]} components and "
                "no directions (history.resolved.force_axes); the force arrows are not drawn.",
                ReplearnWarning,
                stacklevel=3,
            )
            continue
        axes[t.index] = a
        for f in (t.force, t.force_desired):
            if f is not None and np.size(f):
                largest = max(largest, float(np.max(np.linalg.norm(np.asarray(f), axis=1))))
    if not axes:
        return None
    if force_scale is None:
        force_scale = 0.25 * size / largest if largest > 0 else 0.0
    elif not force_scale > 0:
        raise ReplearnError(f"force_scale is in m/N and must be > 0; got {force_scale}.")
    return _ForceArrows(vis, axes, force_scale, mg)
