"""A rigid law over another plant: the adapter every plant-specific inner loop derives from.

A law written for a rigid arm reads link positions and velocities and returns a joint torque
that it believes reaches the links. An :class:`OverPlant` adapter stands between it and a
plant that is not a rigid arm:

- :meth:`OverPlant.command` hands the inner law the link-side measurement (q, q' only) and
  turns its torque tau into the plant's command (:meth:`OverPlant.to_plant`: a motor torque
  through the springs, a torque along a surface plus a force normal to it);
- :meth:`OverPlant.learn` hands the inner law the finished trial with the link-side signals
  it expects: its own torque (feedback and feedforward parts as it returned them) in place
  of the plant's command, no motor or force channels;
- the inner law's Task is what it would have on a rigid arm (:meth:`OverPlant.inner_task`).

``Controller.plants`` of the inner law keeps meaning "drives natively"; the adapter's
``plants`` is the plant type it carries laws to.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.core.trial import LawRecord, Trial
from replearn.motion.reference import Reference
from replearn.options import Options
from replearn.plants.base import Measurement


class OverPlant(Controller):
    """Run ``inner`` (a law for rigid arms) over the plant type of this adapter.

    Args:
        inner: the rigid law (its options are its own).
        options: the adapter's options (its :attr:`Options`), or by keyword.
    """

    #: what the adapter's part is called in messages and the JSON ('motor torque loop', ...).
    part: ClassVar[str] = ""

    def __init__(self, inner: Controller, options: Options | None = None, **values: Any) -> None:
        super().__init__(options, **values)
        self.inner = inner
        # an adapter is named for its law, instance by instance
        self.name = inner.name  # type: ignore[misc]
        self.summary = f"{inner.summary}, over the plant through the {self.part}"  # type: ignore[misc]
        self.equations = inner.equations  # type: ignore[misc]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.inner.name!r})"

    # -- what the inner law is told -------------------------------------------------------
    def inner_task(self, task: Task) -> Task:
        """The rigid task: the motion only, the nominal model, no plant spec."""
        return Task(Reference(task.trajectory), task.model, None)

    def reset(self, task: Task) -> None:
        """Set the adapter up for ``task``, then reset the inner law on its rigid task."""
        super().reset(task)
        self.setup(task)
        self.inner.reset(self.inner_task(task))
        steps, n = task.trajectory.steps, task.model.dof
        self._fb = np.zeros((steps, n))
        self._ff = np.zeros((steps, n))

    def setup(self, task: Task) -> None:
        """Resolve the adapter's gains against the task (before the inner law's reset)."""

    def start_trial(self, index: int) -> None:
        """Both get ready for trial ``index``."""
        self.inner.start_trial(index)
        self.begin(index)

    def begin(self, index: int) -> None:
        """The adapter's own state at the start of a trial."""

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The inner law's torque from the link-side measurement, carried to the plant."""
        fb, ff = self.inner.command(i, Measurement(y.q, y.v))
        self._fb[i], self._ff[i] = fb, ff
        return self.to_plant(i, y, np.asarray(fb, float), np.asarray(ff, float))

    def to_plant(
        self, i: int, y: Measurement, fb: np.ndarray, ff: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The plant's (feedback, feedforward) from the inner law's (feedback, feedforward)."""
        raise NotImplementedError

    # -- between trials ---------------------------------------------------------------------
    def inner_trial(self, trial: Trial) -> Trial:
        """The trial as the inner law would have seen it on a rigid arm."""
        return dataclasses.replace(
            trial,
            u=self._fb + self._ff,
            u_feedback=self._fb.copy(),
            u_feedforward=self._ff.copy(),
            motor_q=None,
            motor_v=None,
            force=None,
            force_desired=None,
            record=trial.record,
            figures=dict(trial.figures),
        )

    def learn(self, trial: Trial) -> None:
        """The inner law learns from its link-side trial; the adapter from the plant's."""
        self.inner.learn(self.inner_trial(trial))
        self.learn_outer(trial)

    def learn_outer(self, trial: Trial) -> None:
        """What the adapter itself keeps from a trial (a force memory, say)."""

    # -- memory and gains: the inner law's, then the adapter's own -------------------------
    @property
    def keeps_memory(self) -> bool:
        """The inner law's or the adapter's own memory."""
        return self.inner.keeps_memory or bool(type(self).memory_fields)

    def memory_state(self) -> dict[str, np.ndarray]:
        """The inner law's memory (``inner/NAME``) and the adapter's own (its ``memory``).

        Raises:
            ReplearnError: neither keeps a memory.
        """
        out: dict[str, np.ndarray] = {}
        if type(self.inner).memory_fields:
            out.update({f"inner/{k}": v for k, v in self.inner.memory_state().items()})
        if type(self).memory_fields or not out:
            out.update(super().memory_state())  # (raises where neither keeps one)
        return out

    def load_memory(self, state: dict[str, np.ndarray]) -> None:
        """Put back what :meth:`memory_state` gave, into the inner law and the adapter."""
        if type(self.inner).memory_fields:
            prefix = "inner/"
            self.inner.load_memory(
                {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
            )
        if type(self).memory_fields:
            super().load_memory(state)

    @property
    def teaching(self) -> bool:
        """The inner law's."""
        return self.inner.teaching

    def back_off(self, factor: float) -> bool:
        """The inner law's learning gain and the adapter's own (:meth:`back_off_outer`)."""
        inner = self.inner.back_off(factor)
        return self.back_off_outer(factor) or inner

    def back_off_outer(self, factor: float) -> bool:
        """The adapter's own learning gain times ``factor``; False where it has none."""
        return False

    def record(self) -> LawRecord:
        """The inner law's record, with the adapter's figures added to its own."""
        inner = self.inner.record()
        figures = {**inner.figures, **self.summary_outer()}
        return dataclasses.replace(inner, figures=figures, adapter=self.part)

    def summary_outer(self) -> dict[str, float]:
        """The adapter's figures for the trial's summary."""
        return {}
