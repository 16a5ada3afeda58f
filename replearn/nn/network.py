"""The multilayer perceptron of thesis chapter 7: sigmoid hidden layers, a linear output layer."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.errors import ReplearnError

# A scale below this (relative to the column's mean) is a constant column: it is left unscaled
# rather than divided by ~0, so a joint that never moves in one trial does not blow up.
_TINY_SCALE = 1e-12


def sigmoid(x: np.ndarray) -> np.ndarray:
    """The sigmoid f(x) = 1 / (1 + exp(-x)) of (7.3).

    Written as (1 + tanh(x / 2)) / 2, which is the same function but never overflows.
    """
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _as_2d(name: str, a: object, width: int) -> np.ndarray:
    """Check that ``a`` is a finite (N, width) array and return it as float64."""
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ReplearnError(f"{name} must be a numeric array of shape (N, {width}): {exc}") from exc
    if arr.ndim == 1 and width == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ReplearnError(
            f"{name} has shape {arr.shape} but this network needs (N, {width}), one row per "
            f"sample and {width} columns; reshape {name} or build the network with matching sizes"
        )
    if arr.shape[0] == 0:
        raise ReplearnError(f"{name} has no rows; give at least one sample")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise ReplearnError(
            f"{name} has {int(bad.sum())} NaN or infinite entries (first in rows "
            f"{rows[:5].tolist()}); drop or repair those samples before using the network"
        )
    return arr


class Network:
    """A multilayer perceptron with built-in input and output standardisation.

    Layer n maps the outputs of layer n - 1 through the weights ``weights[n - 1]`` and the
    sigmoid (7.1)-(7.3); the last layer is linear, f(x) = x (section 7.3), so that its weights
    can be trained by least squares. ``weights[n]`` has shape ``(sizes[n] + 1, sizes[n + 1])``:
    row i < sizes[n] holds the weights from node i of layer n, the last row is the bias
    (the thesis has no bias; it is the weight from a constant-1 input). This is the transpose
    of the thesis's W_ij (from node j to node i), so that a batch is ``[Y, 1] @ W``.

    Inputs and targets are standardised inside the network: the first training fits a per-column
    mean and standard deviation of X and Y and stores them in the model, so the weights work in
    standardised units and a user never scales anything. Units of X and Y are the caller's
    (e.g. rad, rad/s, rad/s^2 in, N m out); predictions come back in the units of Y.

    Args:
        sizes: nodes per layer, input first, output last, e.g. ``(6, 25, 35, 2)``.
        seed: seed of the ``numpy.random.Generator`` that draws the initial weights.

    Raises:
        ReplearnError: if ``sizes`` has fewer than two layers or a non-positive entry.
    """

    def __init__(self, sizes: Sequence[int], seed: int = 0) -> None:
        try:
            sizes = tuple(int(s) for s in sizes)
        except (TypeError, ValueError) as exc:
            raise ReplearnError(f"sizes must be a sequence of integers, got {sizes!r}") from exc
        if len(sizes) < 2 or min(sizes) < 1:
            raise ReplearnError(
                f"sizes = {sizes} is not a network: give at least the input and output widths, "
                "all positive, e.g. sizes=(6, 25, 35, 2)"
            )
        self.sizes: tuple[int, ...] = sizes
        self.seed = int(seed)
        rng = np.random.default_rng(self.seed)
        # Standard deviation 1/sqrt(fan-in) keeps the sigmoid inputs O(1) for standardised
        # inputs, i.e. on the sloped part of the sigmoid where the gradient is not vanishing.
        self.weights: list[np.ndarray] = [
            rng.normal(0.0, 1.0 / np.sqrt(n_in + 1), size=(n_in + 1, n_out))
            for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True)
        ]
        self.x_mean: np.ndarray | None = None
        self.x_scale: np.ndarray | None = None
        self.y_mean: np.ndarray | None = None
        self.y_scale: np.ndarray | None = None

    def __repr__(self) -> str:
        state = "trained" if self.is_scaled else "untrained"
        return f"Network(sizes={self.sizes}, seed={self.seed}) [{state}]"

    @property
    def n_in(self) -> int:
        """Width of the input layer."""
        return self.sizes[0]

    @property
    def n_out(self) -> int:
        """Width of the output layer."""
        return self.sizes[-1]

    @property
    def is_scaled(self) -> bool:
        """Whether the input and output scaling has been fitted (by a first training)."""
        return self.x_mean is not None

    def copy(self) -> Network:
        """Return an independent deep copy (weights and scaling)."""
        new = Network.__new__(Network)
        new.sizes = self.sizes
        new.seed = self.seed
        new.weights = [w.copy() for w in self.weights]
        for name in ("x_mean", "x_scale", "y_mean", "y_scale"):
            value = getattr(self, name)
            setattr(new, name, None if value is None else value.copy())
        return new

    def state(self) -> dict[str, np.ndarray]:
        """The weights and the scaling as arrays by name (what a saved memory holds)."""
        out = {f"w{i}": w.copy() for i, w in enumerate(self.weights)}
        out["sizes"] = np.array(self.sizes)
        for name in ("x_mean", "x_scale", "y_mean", "y_scale"):
            value = getattr(self, name)
            if value is not None:
                out[name] = value.copy()
        return out

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Put back what :meth:`state` gave (same layer sizes).

        Raises:
            ReplearnError: the saved network has other layer sizes.
        """
        sizes = tuple(int(s) for s in np.asarray(state["sizes"]))
        if sizes != self.sizes:
            raise ReplearnError(
                f"the saved network has layers {sizes}, this one {self.sizes}; "
                "give the same hidden sizes (and robot)."
            )
        self.weights = [np.array(state[f"w{i}"], float) for i in range(len(self.weights))]
        for name in ("x_mean", "x_scale", "y_mean", "y_scale"):
            setattr(self, name, np.array(state[name], float) if name in state else None)

    # --- scaling -------------------------------------------------------------------------------

    def check_inputs(self, X: object) -> np.ndarray:
        """Validate inputs: a finite array of shape (N, n_in); returned as float64."""
        return _as_2d("X", X, self.n_in)

    def check_targets(self, Y: object, n_rows: int) -> np.ndarray:
        """Validate targets: a finite array of shape (n_rows, n_out); returned as float64."""
        arr = _as_2d("Y", Y, self.n_out)
        if arr.shape[0] != n_rows:
            raise ReplearnError(
                f"X has {n_rows} rows but Y has {arr.shape[0]}; give one target row per input row"
            )
        return arr

    def fit_scaling(self, X: object, Y: object) -> None:
        """Fit the per-column mean and standard deviation of inputs and targets.

        Trainers call this on the first training (or with ``refit_scaling=True``); afterwards
        the scaling stays fixed so that a warm-started network keeps meaning the same thing.
        """
        X = self.check_inputs(X)
        Y = self.check_targets(Y, X.shape[0])
        self.x_mean, self.x_scale = _mean_scale(X)
        self.y_mean, self.y_scale = _mean_scale(Y)

    def scale_inputs(self, X: np.ndarray) -> np.ndarray:
        """Map validated inputs to standardised units."""
        self._require_scaling()
        return (X - self.x_mean) / self.x_scale

    def scale_targets(self, Y: np.ndarray) -> np.ndarray:
        """Map validated targets to standardised units."""
        self._require_scaling()
        return (Y - self.y_mean) / self.y_scale

    def _require_scaling(self) -> None:
        if not self.is_scaled:
            raise ReplearnError(
                "the network has not been trained yet, so its input/output scaling is unknown; "
                "train it first (replearn.nn.train(net, X, Y)) or call net.fit_scaling(X, Y)"
            )

    # --- evaluation ----------------------------------------------------------------------------

    def forward_scaled(self, Xs: np.ndarray) -> list[np.ndarray]:
        """Layer outputs for standardised inputs, (7.1)-(7.3) with a linear last layer.

        Args:
            Xs: (N, n_in) standardised inputs.

        Returns:
            ``[Y^1, ..., Y^m]``: the input layer (``Xs`` itself), every hidden layer's sigmoid
            outputs, and the linear output in standardised target units; each (N, width).
        """
        outs = [Xs]
        last = len(self.weights) - 1
        for n, W in enumerate(self.weights):
            x = outs[-1] @ W[:-1] + W[-1]
            outs.append(x if n == last else sigmoid(x))
        return outs

    def forward(self, X: object) -> list[np.ndarray]:
        """Validate and standardise X, then return every layer's outputs (see `forward_scaled`).

        Args:
            X: (N, n_in) inputs in the caller's units.

        Returns:
            The layer outputs in standardised units; the last one is the output before
            un-scaling, the ones in between are the hidden activations the trainers need.
        """
        return self.forward_scaled(self.scale_inputs(self.check_inputs(X)))

    def predict(self, X: object) -> np.ndarray:
        """Network output in the units of the training targets.

        Args:
            X: (N, n_in) inputs in the units of the training inputs.

        Returns:
            (N, n_out) predictions.

        Raises:
            ReplearnError: on a wrong shape, NaN/inf, or an untrained (unscaled) network.
        """
        return self.forward(X)[-1] * self.y_scale + self.y_mean

    def normalised_mse(self, X: object, Y: object) -> float:
        """Mean squared error divided by the stored target variance, averaged over outputs.

        1.0 is as good as predicting the mean of the data the scaling was fitted on; this is
        the figure the trainers report and stop on.
        """
        X = self.check_inputs(X)
        Y = self.check_targets(Y, X.shape[0])
        E = self.scale_targets(Y) - self.forward_scaled(self.scale_inputs(X))[-1]
        return float(np.mean(E * E))

    def gradient_scaled(self, outs: list[np.ndarray], E: np.ndarray) -> list[np.ndarray]:
        """Gradient of J = sum_l e(l)^T e(l) with respect to every weight array, (7.6)-(7.9).

        Back-propagation through the layers: the derivative of the linear output is the unit
        vector (7.9), each sigmoid layer multiplies by f'(x) = Y (1 - Y), and the weight
        derivative is the outer product of the back-propagated term with the layer's *input*
        Y^n. (7.7) as printed multiplies by x_j^n, the pre-activation; that cannot be right for
        x = W Y, whose derivative with respect to W_ij is Y_j, so Y_j^n is used. The sums over
        p in (7.8) run over the N_{n+2} nodes of the next layer (printed "N_n+2").

        Args:
            outs: layer outputs from `forward_scaled` for the samples in E.
            E: (N, n_out) errors e = Y_s - Y in standardised units.

        Returns:
            dJ/dW for each entry of ``weights``, same shapes. Includes the factor 2 of
            d(e^T e) = 2 e^T de that (7.6) drops.
        """
        grads: list[np.ndarray] = [np.empty(0)] * len(self.weights)
        delta = -2.0 * E  # dJ/d(output pre-activation); the output layer is linear
        for n in range(len(self.weights) - 1, -1, -1):
            Yin = outs[n]
            W = self.weights[n]
            grads[n] = np.vstack([Yin.T @ delta, delta.sum(axis=0, keepdims=True)])
            if n > 0:
                delta = (delta @ W[:-1].T) * Yin * (1.0 - Yin)
        return grads


def _mean_scale(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = A.mean(axis=0)
    scale = A.std(axis=0)
    constant = scale <= _TINY_SCALE * np.maximum(1.0, np.abs(mean))
    return mean, np.where(constant, 1.0, scale)
