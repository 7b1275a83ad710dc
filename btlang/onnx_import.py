"""ONNX files → :class:`btlang.network.Network`: a chain of affine layers and activations.

A controller network as PyTorch, Keras, TensorFlow and MATLAB export it. The graph must be a
chain from its one input to its one output, each node reading the previous node's tensor and
constants; the spellings these exporters use are accepted:

* affine: ``Gemm`` (any opset, ``broadcast``, ``transB``, ``alpha``/``beta``), ``MatMul`` with a
  constant, ``Add``/``Sub`` of a constant (input normalization, biases), ``Mul``/``Div`` by a
  constant, ``Conv`` whose kernel covers the whole input image (1×1 over a [1, C, 1, 1] tensor,
  1×n over [1, 1, 1, n]: a dense layer written as a convolution);
* shape: ``Flatten``, ``Reshape`` to a constant shape, ``Identity``, ``Squeeze``/``Unsqueeze``
  of unit dimensions;
* activations: ``Relu``, ``Tanh``, ``Sigmoid``, ``Softplus``.

Anything else — another op, a second input, a branch, a constant where the data should flow, a
convolution that slides — is refused with an error naming the node, its op and its index, and
nothing of the graph is imported. Reading the file needs the ``onnx`` package (the ``onnx``
extra), imported only here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from btlang.network import Activation, Affine, Layer, Network

MAX_ONNX_BYTES = 64 * 2**20
ACTIVATION_OPS = {"Relu": "relu", "Tanh": "tanh", "Sigmoid": "sigmoid", "Softplus": "softplus"}
SHAPE_OPS = {"Flatten", "Reshape", "Identity", "Squeeze", "Unsqueeze"}


class NetworkFormatError(ValueError):
    """An ONNX file btlang cannot run as a chain of affine layers and activations (located by
    the spec that names it)."""


def _onnx() -> Any:
    try:
        import onnx
    except ImportError:
        raise NetworkFormatError("reading ONNX networks needs the onnx package: pip install 'btlang[onnx]'") from None
    return onnx


class _Chain:
    """The network being built: the layers so far, an affine map not yet closed by an
    activation, and the shape of the current tensor (without the batch dimension)."""

    def __init__(self, shape: tuple[int, ...], shown: str):
        self.shape = shape
        self.shown = shown
        n = int(np.prod(shape)) if shape else 1
        self.layers: list[Layer] = []
        self.W = np.eye(n)
        self.b = np.zeros(n)
        self.n_inputs = n

    @property
    def width(self) -> int:
        return int(self.W.shape[1])

    def affine(self, W: np.ndarray, b: np.ndarray, shape: tuple[int, ...]) -> None:
        self.W, self.b = self.W @ W, self.b @ W + b
        self.shape = shape

    def activation(self, kind: str) -> None:
        self.flush()
        self.layers.append(Activation(kind))

    def flush(self) -> None:
        n = self.W.shape[0]
        if not (self.W.shape[0] == self.W.shape[1] and np.array_equal(self.W, np.eye(n)) and not self.b.any()):
            self.layers.append(Affine(self.W.copy(), self.b.copy()))
        self.W, self.b = np.eye(self.width), np.zeros(self.width)


def load_onnx(path: str | Path, display: str | None = None) -> Network:
    """The network in the ONNX file at ``path``; every problem is a :class:`NetworkFormatError`."""
    shown = display or str(path)
    p = Path(path)
    try:
        size = p.stat().st_size if p.is_file() else None
    except (OSError, RuntimeError) as err:
        raise NetworkFormatError(f"network file '{shown}' cannot be opened ({err})") from None
    if size is None:
        if p.exists():  # /dev/zero, a FIFO, a folder: never opened (a FIFO would block)
            raise NetworkFormatError(f"network file '{shown}' is not a regular file")
        raise NetworkFormatError(f"network file '{shown}' does not exist (looked for {p})")
    if size > MAX_ONNX_BYTES:
        raise NetworkFormatError(f"network file '{shown}' is {size / 2**20:.0f} MiB, more than the "
                                 f"{MAX_ONNX_BYTES // 2**20} MiB btlang reads")
    onnx = _onnx()
    try:
        model = onnx.load(str(p), load_external_data=False)
    except Exception as err:  # noqa: BLE001 - protobuf raises several kinds for a broken file
        raise NetworkFormatError(f"network file '{shown}' is not a readable ONNX model ({type(err).__name__})") from None
    return network_from_graph(model.graph, shown, onnx)


def network_from_graph(graph: Any, shown: str, onnx: Any) -> Network:
    from onnx import numpy_helper

    constants: dict[str, np.ndarray] = {t.name: numpy_helper.to_array(t).astype(np.float64)
                                        if numpy_helper.to_array(t).dtype.kind == "f"
                                        else numpy_helper.to_array(t) for t in graph.initializer}
    for node in graph.node:
        if node.op_type == "Constant":
            value = next((a for a in node.attribute if a.name == "value"), None)
            if value is not None and len(node.output) == 1:
                constants[node.output[0]] = numpy_helper.to_array(value.t)
    inputs = [i for i in graph.input if i.name not in constants]
    if len(inputs) != 1 or len(graph.output) != 1:
        raise NetworkFormatError(f"network '{shown}' has {len(inputs)} inputs and {len(graph.output)} outputs: "
                                 "btlang runs a network with one input tensor and one output tensor")
    dims = [d.dim_value if d.HasField("dim_value") else None for d in inputs[0].type.tensor_type.shape.dim]
    if not dims or any(d is None or d <= 0 for d in dims[1:]):
        raise NetworkFormatError(f"network '{shown}': the input '{inputs[0].name}' has shape {dims}; btlang needs a "
                                 "batch dimension and fixed sizes after it")
    chain = _Chain(tuple(int(d or 0) for d in dims[1:]), shown)
    current = inputs[0].name
    consumers: dict[str, int] = {}
    for node in graph.node:
        for name in node.input:
            consumers[name] = consumers.get(name, 0) + 1
    index = 0
    for index, node in enumerate(graph.node):
        if node.op_type == "Constant":
            continue
        where = f"network '{shown}': node {index} ({node.op_type}{' ' + repr(node.name) if node.name else ''})"
        data = [n for n in node.input if n and n not in constants]
        if data != [current] or len(node.output) != 1:
            raise NetworkFormatError(f"{where} does not continue the chain from '{current}': btlang imports a "
                                     "chain of layers, each reading only the previous layer's output and constants")
        if consumers.get(current, 0) != 1:
            raise NetworkFormatError(f"{where}: the tensor '{current}' feeds {consumers.get(current, 0)} nodes; "
                                     "btlang imports a chain, not a graph with branches")
        _step(chain, node, constants, where)
        current = node.output[0]
    if current != graph.output[0].name:
        raise NetworkFormatError(f"network '{shown}': the chain ends at '{current}', not at the graph's output "
                                 f"'{graph.output[0].name}'")
    chain.flush()
    layers = tuple(chain.layers)
    for k, layer in enumerate(layers):
        if isinstance(layer, Affine) and not (np.all(np.isfinite(layer.W)) and np.all(np.isfinite(layer.b))):
            raise NetworkFormatError(f"network '{shown}': layer {k} has non-finite weights")
    return Network(layers, chain.n_inputs, chain.width, origin=f"{shown} (ONNX)")


def _attributes(node: Any) -> dict[str, Any]:
    from onnx import helper

    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def _flat(chain: _Chain, where: str) -> None:
    """A dense op reads a vector: every dimension but the last must be 1 (a [1, 1, 1, n] "image")."""
    if len(chain.shape) > 1 and int(np.prod(chain.shape[:-1])) != 1:
        raise NetworkFormatError(f"{where} multiplies a tensor of shape {list(chain.shape)}: btlang takes dense layers "
                                 "on vectors (flatten it first)")


def _constant(constants: dict[str, np.ndarray], node: Any, where: str) -> np.ndarray:
    names = [n for n in node.input if n in constants]
    if len(names) != 1:
        raise NetworkFormatError(f"{where} needs exactly one constant operand")
    return constants[names[0]]


def _broadcast(c: np.ndarray, chain: _Chain, where: str) -> np.ndarray:
    """A constant broadcast against the current tensor (batch dimension first), flattened."""
    shape = (1, *chain.shape)
    try:
        full = np.broadcast_to(c, np.broadcast_shapes(c.shape, shape))
    except ValueError:
        raise NetworkFormatError(f"{where}: a constant of shape {list(c.shape)} does not broadcast against the "
                                 f"tensor's shape {list(shape)}") from None
    if full.shape != shape:
        raise NetworkFormatError(f"{where}: a constant of shape {list(c.shape)} would change the tensor's shape "
                                 f"{list(shape)}")
    return full.reshape(-1).astype(np.float64)


def _step(chain: _Chain, node: Any, constants: dict[str, np.ndarray], where: str) -> None:
    op = node.op_type
    n = chain.width
    if op in ACTIVATION_OPS:
        chain.activation(ACTIVATION_OPS[op])
    elif op in ("Add", "Sub"):
        c = _broadcast(_constant(constants, node, where), chain, where)
        if op == "Sub" and node.input[0] != next(i for i in node.input if i not in constants):
            chain.affine(-np.eye(n), c, chain.shape)  # constant − x
        else:
            chain.affine(np.eye(n), c if op == "Add" else -c, chain.shape)
    elif op in ("Mul", "Div"):
        c = _broadcast(_constant(constants, node, where), chain, where)
        if op == "Div" and node.input[0] in constants:
            raise NetworkFormatError(f"{where} divides a constant by the data: not an affine map")
        chain.affine(np.diag(c if op == "Mul" else 1.0 / c), np.zeros(n), chain.shape)
    elif op == "MatMul":
        _flat(chain, where)
        if node.input[1] not in constants:
            raise NetworkFormatError(f"{where} multiplies by a constant on the left: btlang takes x·W")
        W = constants[node.input[1]]
        if W.ndim != 2 or W.shape[0] != n:
            raise NetworkFormatError(f"{where}: a weight of shape {list(W.shape)} for a vector of {n}")
        chain.affine(W.astype(np.float64), np.zeros(W.shape[1]), (W.shape[1],))
    elif op == "Gemm":
        _flat(chain, where)
        attrs = _attributes(node)
        if attrs.get("transA", 0):
            raise NetworkFormatError(f"{where} transposes its data input (transA = 1)")
        if node.input[1] not in constants:
            raise NetworkFormatError(f"{where}: its weight is not a constant")
        W = constants[node.input[1]].astype(np.float64)
        if attrs.get("transB", 0):
            W = W.T
        if W.ndim != 2 or W.shape[0] != n:
            raise NetworkFormatError(f"{where}: a weight of shape {list(W.shape)} for a vector of {n}")
        W = W * float(attrs.get("alpha", 1.0))
        b = np.zeros(W.shape[1])
        if len(node.input) > 2 and node.input[2]:
            if node.input[2] not in constants:
                raise NetworkFormatError(f"{where}: its bias is not a constant")
            c = constants[node.input[2]].astype(np.float64) * float(attrs.get("beta", 1.0))
            try:
                b = np.broadcast_to(c.reshape(-1) if c.size == W.shape[1] else c, (W.shape[1],)).copy()
            except ValueError:
                raise NetworkFormatError(f"{where}: a bias of shape {list(c.shape)} for {W.shape[1]} outputs") from None
        chain.affine(W, b, (W.shape[1],))
    elif op == "Conv":
        _conv(chain, node, constants, where)
    elif op in SHAPE_OPS:
        _reshape(chain, node, constants, where)
    else:
        raise NetworkFormatError(f"{where} is not an op btlang imports (affine: Gemm, MatMul, Add, Sub, Mul, Div, "
                                 "a Conv over the whole image; shape: Flatten, Reshape, Squeeze, Unsqueeze, Identity; "
                                 "activations: Relu, Tanh, Sigmoid, Softplus)")


def _conv(chain: _Chain, node: Any, constants: dict[str, np.ndarray], where: str) -> None:
    attrs = _attributes(node)
    if len(chain.shape) != 3:
        raise NetworkFormatError(f"{where} convolves a tensor of shape {list(chain.shape)}: btlang takes a "
                                 "[batch, channels, height, width] image")
    C, H, Wd = chain.shape
    if node.input[1] not in constants:
        raise NetworkFormatError(f"{where}: its kernel is not a constant")
    K = constants[node.input[1]].astype(np.float64)
    if K.ndim != 4 or K.shape[1] != C or K.shape[2:] != (H, Wd):
        raise NetworkFormatError(f"{where}: a kernel of shape {list(K.shape)} over an image of shape {[C, H, Wd]}: "
                                 "btlang imports a convolution whose kernel covers the whole image (a dense layer)")
    if attrs.get("group", 1) != 1 or any(attrs.get("pads", [0])) or any(d != 1 for d in attrs.get("dilations", [1])):
        raise NetworkFormatError(f"{where}: groups, padding or dilation: not a dense layer")
    out = K.shape[0]
    W = K.reshape(out, C * H * Wd).T
    b = np.zeros(out)
    if len(node.input) > 2 and node.input[2]:
        b = constants[node.input[2]].astype(np.float64).reshape(out)
    chain.affine(W, b, (out, 1, 1))


def _reshape(chain: _Chain, node: Any, constants: dict[str, np.ndarray], where: str) -> None:
    op, n = node.op_type, chain.width
    if op == "Identity":
        return
    if op == "Flatten":
        axis = _attributes(node).get("axis", 1)
        if axis != 1:
            raise NetworkFormatError(f"{where} flattens from axis {axis}: btlang keeps the batch dimension (axis 1)")
        chain.shape = (n,)
        return
    if op == "Reshape":
        target = _constant(constants, node, where).astype(np.int64).reshape(-1)
        rest = [int(t) for t in target[1:]]
        if target[0] not in (0, 1, -1) or rest.count(-1) > 1:
            raise NetworkFormatError(f"{where} reshapes to {target.tolist()}: the batch dimension must stay first")
        if -1 in rest:
            known = int(np.prod([r for r in rest if r != -1])) or 1
            rest[rest.index(-1)] = n // known
        if int(np.prod(rest)) != n:
            raise NetworkFormatError(f"{where} reshapes {n} values to {target.tolist()}")
        chain.shape = tuple(rest)
        return
    # Squeeze / Unsqueeze: only unit dimensions come and go; the order of the values stays.
    shape = [d for d in chain.shape if d != 1] or [1]
    chain.shape = tuple(shape)
