"""What a plant is asked to do: the desired motion, and the desired force where it presses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.motion.trajectory import Trajectory, late_samples


@dataclass(frozen=True)
class Reference:
    """The task's reference, the same every trial.

    Attributes:
        trajectory: the desired motion of the links.
        force: desired contact force per sample, N, (steps + 1, m), or None.
        force_axes: the world direction of each measured force component, (m, 3), or one
            set per sample (steps + 1, m, 3) where it turns along the motion (a curved
            surface); for drawing the force. None where there is no force.
    """

    trajectory: Trajectory
    force: np.ndarray | None = None
    force_axes: np.ndarray | None = None

    def __post_init__(self) -> None:
        samples = self.trajectory.t.size
        if self.force is not None:
            force = np.asarray(self.force, float)
            if force.ndim != 2 or force.shape[0] != samples or not np.all(np.isfinite(force)):
                raise ReplearnError(
                    f"the desired force needs finite values of shape ({samples}, m) for a "
                    f"motion of {samples} samples; got {force.shape}."
                )
            object.__setattr__(self, "force", force)
        if self.force_axes is not None:
            axes = np.asarray(self.force_axes, float)
            if axes.shape[-1] != 3 or axes.ndim not in (2, 3):
                raise ReplearnError(f"force_axes are (m, 3) or (samples, m, 3); got {axes.shape}.")
            object.__setattr__(self, "force_axes", axes)

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return self.trajectory.dt

    def delayed(self, k: int) -> Reference:
        """This reference k samples late, the first sample held for the first k.

        The motion as :meth:`Trajectory.delayed`, the force (and per-sample force axes) alike.
        """
        if k == 0:
            return self
        late = late_samples(self.trajectory.t.size, k)
        axes = self.force_axes
        if axes is not None and axes.ndim == 3:
            axes = axes[late]
        force = None if self.force is None else self.force[late]
        return Reference(self.trajectory.delayed(k), force, axes)
