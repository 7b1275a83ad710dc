"""Each controller of a spec as a function of the batch's states: closed-form laws, btlang's MLPs
and ONNX networks, on numpy or on compiled row kernels."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from btlang.kernels import FusedMlp, RowKernel
from btlang.lang.spec import ExpressionController, MlpControllerSpec, OnnxControllerSpec, Spec

Array = NDArray[np.float64]


def columns(fn: Callable[..., Any], X: Array, n: int) -> Array:
    # A law that overflows or is undefined somewhere gives inf or NaN there; every caller tests the
    # values for finiteness and says where, so numpy's own warning would only be noise on stderr.
    with np.errstate(all="ignore"):
        out = fn(*X.T)
    # Assigning each output to its column broadcasts a constant output the same way, without
    # building a broadcast view per output per step (the simulator calls this every step).
    table = np.empty((n, len(out)))
    for j, c in enumerate(out):
        table[:, j] = c
    return table


def _expression_controller(fn: Callable[..., Any]) -> Callable[[Array], Array]:
    return lambda X: columns(fn, X, len(X))


def _mlp_controller(features: Callable[..., Any], mlp: Any) -> Callable[[Array], Array]:
    return lambda X: mlp(columns(features, X, len(X)))


class ControllerBank:
    """Each controller as a vectorized function of the state.

    With ``backend="numba"`` an expression controller (and an MLP's input features) is one
    compiled loop over the rows where its leaf is active (:mod:`btlang.kernels`); the MLP's
    matmuls stay BLAS, and a float32 network's softplus becomes one compiled pass per layer."""

    def __init__(self, spec: Spec, backend: str = "numpy"):
        self.spec = spec
        symbols = spec.state_symbols
        inputs = list(spec.inputs)
        self._fns: dict[str, Callable[[Array], Array]] = {}
        self._rows: dict[str, RowsFunction] = {}
        for name, ctrl in spec.controllers.items():
            if isinstance(ctrl, ExpressionController):
                outputs = [ctrl.outputs[i] for i in inputs]
                fn = sp.lambdify(symbols, outputs, modules="numpy", cse=True)
                self._fns[name] = _expression_controller(fn)
                if backend == "numba":
                    self._rows[name] = _kernel_rows(RowKernel(symbols, outputs, name=f"controller_{len(self._rows)}"))
            elif isinstance(ctrl, OnnxControllerSpec):
                assert ctrl.network is not None
                feats = sp.lambdify(symbols, list(ctrl.inputs), modules="numpy", cse=True)
                post = sp.lambdify([*symbols, *ctrl.results], [ctrl.output_map[i] for i in inputs], modules="numpy",
                                   cse=True)
                self._fns[name] = _network_controller(feats, ctrl.network, post, len(ctrl.results))
            else:
                assert isinstance(ctrl, MlpControllerSpec) and ctrl.mlp is not None
                feats = sp.lambdify(symbols, list(ctrl.inputs), modules="numpy", cse=True)
                mlp = ctrl.mlp
                self._fns[name] = _mlp_controller(feats, mlp)
                if backend == "numba":
                    features = _kernel_rows(RowKernel(symbols, list(ctrl.inputs), name=f"features_{len(self._rows)}"))
                    # A float32 network's hidden layers: a matmul and one compiled softplus pass each.
                    self._rows[name] = _mlp_rows(features, FusedMlp(mlp) if mlp.precision == "float32" else mlp)

    def __call__(self, name: str, X: Array) -> Array:
        return self._fns[name](X)

    def rows(self, name: str, X: Array, rows: NDArray[np.int64] | None) -> Array:
        """The controller's outputs at ``X[rows]`` (all of X when None), without copying the
        rows out first on the numba backend."""
        fn = self._rows.get(name)
        if fn is None:
            return self._fns[name](X if rows is None else X[rows])
        return fn(X, rows)


RowsFunction = Callable[[Array, NDArray[np.int64] | None], Array]


def _kernel_rows(kernel: RowKernel) -> RowsFunction:
    return lambda X, rows: kernel(X, rows=rows)


def _network_controller(features: Callable[..., Any], network: Any, post: Callable[..., Any],
                        n_results: int) -> Callable[[Array], Array]:
    """features → network → each plant input from the outputs (and the state)."""
    def run(X: Array) -> Array:
        F = network(columns(features, X, len(X)))
        cols = post(*X.T, *F.T)
        return np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), (len(X),)) for c in cols])

    return run


def _mlp_rows(features: RowsFunction, mlp: Any) -> RowsFunction:
    return lambda X, rows: mlp(features(X, rows))
