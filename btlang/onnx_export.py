"""btlang's networks as ONNX files, for the runtimes and verification tools that read them.

A network (:class:`btlang.network.Network`) is written as a chain of ``Gemm`` nodes and
activation nodes (opset 13, float32 weights, a batch dimension ``N``): the chain
:mod:`btlang.onnx_import` reads back. btlang's own MLP becomes one (:func:`network_of_mlp`):
its input normalisation as a first affine layer, softplus hidden layers, and ``scale · tanh``.
Writing needs the ``onnx`` package (the ``onnx`` extra), imported only here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from btlang.mlp import Mlp
from btlang.network import Activation, Affine, Network

ONNX_OPS = {"relu": "Relu", "tanh": "Tanh", "sigmoid": "Sigmoid", "softplus": "Softplus"}
OPSET = 13


def network_of_mlp(mlp: Mlp) -> Network:
    """The MLP as a chain: (x − mean)/std, then softplus layers, then scale · tanh."""
    n = mlp.n_inputs
    layers: list[Affine | Activation] = [Affine(np.diag(1.0 / mlp.input_std), -mlp.input_mean / mlp.input_std)]
    for w, b in zip(mlp.weights[:-1], mlp.biases[:-1]):
        layers += [Affine(np.asarray(w, np.float64), np.asarray(b, np.float64)), Activation("softplus")]
    layers += [Affine(np.asarray(mlp.weights[-1], np.float64), np.asarray(mlp.biases[-1], np.float64)),
               Activation("tanh"), Affine(np.eye(mlp.n_outputs) * mlp.scale, np.zeros(mlp.n_outputs))]
    return Network(tuple(layers), n, mlp.n_outputs, origin="btlang MLP")


def onnx_bytes(network: Network, input_name: str = "x", output_name: str = "u") -> bytes:
    """The network as a serialized ONNX model."""
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        from btlang.errors import BtlangError

        raise BtlangError("writing ONNX needs the onnx package: pip install 'btlang[onnx]'") from None
    nodes: list[Any] = []
    initializers: list[Any] = []
    current = input_name
    for k, layer in enumerate(network.layers):
        out = output_name if k == len(network.layers) - 1 else f"t{k}"
        if isinstance(layer, Affine):
            initializers += [numpy_helper.from_array(layer.W.astype(np.float32), f"W{k}"),
                             numpy_helper.from_array(layer.b.astype(np.float32), f"b{k}")]
            nodes.append(helper.make_node("Gemm", [current, f"W{k}", f"b{k}"], [out], name=f"layer{k}"))
        elif layer.kind == "identity":
            nodes.append(helper.make_node("Identity", [current], [out], name=f"layer{k}"))
        else:
            nodes.append(helper.make_node(ONNX_OPS[layer.kind], [current], [out], name=f"layer{k}"))
        current = out
    graph = helper.make_graph(nodes, "btlang", [helper.make_tensor_value_info(input_name, TensorProto.FLOAT,
                                                                                ["N", network.n_inputs])],
                              [helper.make_tensor_value_info(output_name, TensorProto.FLOAT,
                                                             ["N", network.n_outputs])], initializers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="btlang")
    onnx.checker.check_model(model)
    return bytes(model.SerializeToString())
