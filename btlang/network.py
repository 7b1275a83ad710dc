"""A feed-forward network as btlang runs it: a chain of affine maps and elementwise activations.

The form every learned leaf's network is brought into, whatever wrote it: btlang's own ``.npz``
MLP (:mod:`btlang.mlp`) and ONNX files (:mod:`btlang.onnx_import`). Evaluated in float64 on
batches of rows, so a controller runs on every row where its leaf is active in one pass.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

ACTIVATIONS = ("relu", "tanh", "sigmoid", "softplus", "identity")


def _softplus(z: Array) -> Array:
    return np.logaddexp(0.0, z)


def _sigmoid(z: Array) -> Array:
    # σ(z) = (1 + tanh(z/2))/2, in place: one transcendental pass, no overflow anywhere (exp(-z)
    # overflows past z = -709). Below z ≈ -75 it gives 0 where σ is under 1e-32.
    z *= 0.5
    np.tanh(z, out=z)
    z += 1.0
    z *= 0.5
    return z


def _relu(z: Array) -> Array:
    return np.maximum(z, 0.0, out=z)


def _tanh(z: Array) -> Array:
    return np.tanh(z, out=z)


def _identity(z: Array) -> Array:
    return z


# Each works in place on the pre-activations it is given (a fresh array: the product of an
# affine layer, or a copy of the input).
_APPLY: dict[str, Callable[[Array], Array]] = {"relu": _relu, "tanh": _tanh, "sigmoid": _sigmoid,
                                               "softplus": _softplus, "identity": _identity}


@dataclass(frozen=True)
class Affine:
    """x ↦ x·W + b on rows: W has shape (inputs, outputs)."""

    W: Array
    b: Array


@dataclass(frozen=True)
class Activation:
    kind: str  # one of ACTIVATIONS


Layer = Affine | Activation


@dataclass(frozen=True)
class Network:
    """A chain of layers from ``n_inputs`` features to ``n_outputs``; ``origin`` says where it
    came from (a file and its format) for messages."""

    layers: tuple[Layer, ...]
    n_inputs: int
    n_outputs: int
    origin: str = ""

    def __call__(self, x: NDArray[np.floating]) -> Array:
        """Outputs for a batch ``x`` of shape (N, n_inputs): shape (N, n_outputs)."""
        h: Array = np.asarray(x, dtype=np.float64)
        fresh = False  # h is an array of our own, which the activations may overwrite
        for layer in self.layers:
            if isinstance(layer, Affine):
                h = h @ layer.W
                h += layer.b
                fresh = True
            else:
                if not fresh:
                    h, fresh = h.copy(), True
                h = _APPLY[layer.kind](h)
        return h

    @property
    def sizes(self) -> tuple[int, ...]:
        """The width after each affine layer."""
        return tuple(int(layer.W.shape[1]) for layer in self.layers if isinstance(layer, Affine))
