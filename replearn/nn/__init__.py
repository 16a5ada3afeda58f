"""The neural network of thesis chapter 7 and its training algorithms."""

from __future__ import annotations

from collections.abc import Callable

from replearn.errors import ReplearnError
from replearn.nn.backprop import train as train_backprop
from replearn.nn.modified import train as train_modified
from replearn.nn.momentum import train as train_momentum
from replearn.nn.network import Network
from replearn.nn.training import TrainReport

TRAINERS: dict[str, Callable[..., TrainReport]] = {
    "modified": train_modified,
    "backprop": train_backprop,
    "momentum": train_momentum,
}
"""The trainers by name; "modified" (section 7.3) is the default."""


def train(
    net: Network, X: object, Y: object, method: str = "modified", **kw: object
) -> TrainReport:
    """Train ``net`` in place with the trainer named ``method``; keywords go to that trainer.

    Calling it again on a trained network continues from its weights (warm start) and keeps
    its scaling unless ``refit_scaling=True``.

    Raises:
        ReplearnError: on an unknown method, or whatever the trainer refuses.
    """
    try:
        trainer = TRAINERS[method]
    except (KeyError, TypeError):
        raise ReplearnError(
            f"unknown training method {method!r}; use one of {', '.join(map(repr, TRAINERS))}"
        ) from None
    return trainer(net, X, Y, **kw)


__all__ = [
    "TRAINERS",
    "Network",
    "TrainReport",
    "train",
    "train_backprop",
    "train_modified",
    "train_momentum",
]
