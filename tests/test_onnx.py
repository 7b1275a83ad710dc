"""ONNX networks as learned leaves: the five published ARCH-COMP controllers import, run as
onnxruntime runs them, and sit in trees; every other graph is refused whole, with the node named.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from onnx import TensorProto, helper, numpy_helper  # noqa: E402
from onnx.reference import ReferenceEvaluator  # noqa: E402

from btlang.errors import SpecValidationError  # noqa: E402
from btlang.lang.emit import to_bt, to_yaml  # noqa: E402
from btlang.lang.loader import load_text  # noqa: E402
from btlang.lang.spec import OnnxControllerSpec, resolve  # noqa: E402
from btlang.onnx_import import NetworkFormatError, load_onnx  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402

ARCH = Path(__file__).resolve().parent.parent / "specs" / "arch_comp"
NETWORKS = sorted(ARCH.glob("*.onnx"))


def test_the_vendored_networks_are_the_published_files() -> None:
    table = (ARCH / "SOURCES.md").read_text()
    listed = dict(re.findall(r"\| `([a-z_0-9]+\.onnx)` \| `[^`]+` \| `([0-9a-f]{64})` \|", table))
    assert sorted(listed) == [p.name for p in NETWORKS] and len(listed) == 5
    for path in NETWORKS:
        assert hashlib.sha256(path.read_bytes()).hexdigest() == listed[path.name], path.name


def _data_input(model) -> tuple[str, list[int]]:
    constants = {t.name for t in model.graph.initializer}
    inp = next(i for i in model.graph.input if i.name not in constants)
    return inp.name, [d.dim_value or 1 for d in inp.type.tensor_type.shape.dim]


@pytest.mark.parametrize("path", NETWORKS, ids=lambda p: p.stem)
def test_each_published_network_runs_as_the_onnx_runtimes_run_it(path: Path) -> None:
    net = load_onnx(path)
    model = onnx.load(str(path))
    name, shape = _data_input(model)
    rng = np.random.default_rng(11)
    n = 10_000
    X = rng.normal(size=(n, net.n_inputs)) * rng.choice([0.1, 1.0, 10.0], size=(n, 1))
    ours = net(X)
    if path.stem == "acc_controller_5_20":
        # onnxruntime refuses its rank-4 Gemm; the ONNX reference evaluator runs it (slowly: fewer rows).
        runtime, rows = ReferenceEvaluator(model), X[:2000]
        ref = np.array([runtime.run(None, {name: x.reshape(shape).astype(np.float32)})[0].reshape(-1) for x in rows])
    else:
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        batched = shape[0] == 1 and any(d.dim_param for d in next(
            i for i in model.graph.input if i.name == name).type.tensor_type.shape.dim)
        rows = X
        if batched:
            ref = session.run(None, {name: X.astype(np.float32)})[0].reshape(n, -1)
        else:
            ref = np.array([session.run(None, {name: x.reshape(shape).astype(np.float32)})[0].reshape(-1) for x in X])
        # and the reference evaluator on a few, too
        reference = ReferenceEvaluator(model)
        check = np.array([reference.run(None, {name: x.reshape(shape).astype(np.float32)})[0].reshape(-1)
                          for x in X[:200]])
        np.testing.assert_allclose(ours[:200], check, rtol=2e-5, atol=2e-5 * (1 + np.abs(check).max()))
    assert ref.shape == ours[: len(rows)].shape
    # float32 weights and arithmetic in the runtimes, float64 here: agreement to float32 rounding,
    # within 1e-5 of the output's scale.
    scale = 1 + np.abs(ref).max()
    assert np.max(np.abs(ours[: len(rows)] - ref)) <= 1e-5 * scale


def _save(tmp_path: Path, nodes, inputs, outputs, initializers, name: str = "net.onnx", opset: int = 13) -> Path:
    graph = helper.make_graph(nodes, "g", inputs, outputs, initializers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    path = tmp_path / name
    onnx.save(model, str(path))
    return path


def _tensor(name: str, shape) -> object:
    return helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)


def _const(name: str, value) -> object:
    return numpy_helper.from_array(np.asarray(value, dtype=np.float32), name)


def _dense(tmp_path: Path, extra_nodes, extra_inits, out: str, name: str = "net.onnx", inputs=None) -> Path:
    nodes = [helper.make_node("Gemm", ["x", "W", "b"], ["h"], transB=1), *extra_nodes]
    inits = [_const("W", np.ones((3, 2))), _const("b", np.zeros(3)), *extra_inits]
    return _save(tmp_path, nodes, inputs or [_tensor("x", [1, 2])], [_tensor(out, [1, 3])], inits, name)


@pytest.mark.parametrize("case, expected", [
    ("unsupported op", r"node 1 \(Exp\) is not an op btlang imports"),
    ("branch", r"feeds 2 nodes"),
    ("two inputs", r"has 2 inputs"),
    ("sliding conv", r"node 0 \(Conv\).*covers the whole image"),
    ("data on the right", r"node 1 \(MatMul\) multiplies by a constant on the left"),
    ("not the output", r"the chain ends at"),
    ("softmax", r"node 1 \(Softmax\) is not an op btlang imports"),
    ("lstm", r"node 1 \(LSTM\)"),
    ("nan weights", r"non-finite weights"),
])
def test_a_graph_that_is_not_an_affine_chain_is_refused_whole(tmp_path: Path, case: str, expected: str) -> None:
    if case == "unsupported op":
        path = _dense(tmp_path, [helper.make_node("Exp", ["h"], ["y"])], [], "y")
    elif case == "branch":
        path = _dense(tmp_path, [helper.make_node("Relu", ["h"], ["a"]), helper.make_node("Tanh", ["h"], ["y"])],
                      [], "y")
    elif case == "two inputs":
        path = _dense(tmp_path, [helper.make_node("Add", ["h", "z"], ["y"])], [], "y",
                      inputs=[_tensor("x", [1, 2]), _tensor("z", [1, 3])])
    elif case == "sliding conv":
        path = _save(tmp_path, [helper.make_node("Conv", ["x", "K"], ["y"], kernel_shape=[1, 2])],
                     [_tensor("x", [1, 1, 1, 4])], [_tensor("y", [1, 3, 1, 3])], [_const("K", np.ones((3, 1, 1, 2)))])
    elif case == "data on the right":
        path = _dense(tmp_path, [helper.make_node("MatMul", ["M", "h"], ["y"])], [_const("M", np.ones((3, 3)))], "y")
    elif case == "softmax":
        path = _dense(tmp_path, [helper.make_node("Softmax", ["h"], ["y"])], [], "y")
    elif case == "lstm":
        path = _dense(tmp_path, [helper.make_node("LSTM", ["h", "Wl", "Rl"], ["y"], hidden_size=1)],
                      [_const("Wl", np.ones((1, 4, 3))), _const("Rl", np.ones((1, 4, 1)))], "y")
    elif case == "nan weights":
        path = _save(tmp_path, [helper.make_node("Gemm", ["x", "W", "b"], ["y"], transB=1)], [_tensor("x", [1, 2])],
                     [_tensor("y", [1, 3])], [_const("W", np.full((3, 2), np.nan)), _const("b", np.zeros(3))])
    else:
        path = _save(tmp_path, [helper.make_node("Relu", ["x"], ["a"]), helper.make_node("Tanh", ["a"], ["b"])],
                     [_tensor("x", [1, 2])], [_tensor("a", [1, 2])], [])
    with pytest.raises(NetworkFormatError, match=expected):
        load_onnx(path)


def test_a_truncated_or_empty_file_is_refused(tmp_path: Path) -> None:
    whole = (ARCH / "single_pendulum_controller.onnx").read_bytes()
    for k, data in enumerate((whole[: len(whole) // 3], b"", b"\x00" * 4096)):
        path = tmp_path / f"cut{k}.onnx"
        path.write_bytes(data)
        with pytest.raises(NetworkFormatError, match="is not a readable ONNX model|has 0 inputs"):
            load_onnx(path)


def test_every_accepted_spelling_of_a_dense_layer_gives_the_same_network(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    W, b, mean = rng.normal(size=(4, 3)), rng.normal(size=3), rng.normal(size=4)
    spellings = {
        "gemm": ([helper.make_node("Sub", ["x", "m"], ["c"]), helper.make_node("Gemm", ["c", "Wt", "b"], ["y"], transB=1)],
                 [_const("m", mean), _const("Wt", W.T), _const("b", b)], [1, 4]),
        "matmul_add": ([helper.make_node("Sub", ["x", "m"], ["c"]), helper.make_node("MatMul", ["c", "W"], ["d"]),
                        helper.make_node("Add", ["d", "b"], ["y"])], [_const("m", mean), _const("W", W), _const("b", b)],
                       [1, 4]),
        "conv": ([helper.make_node("Sub", ["x", "m"], ["c"]), helper.make_node("Conv", ["c", "K", "b"], ["e"],
                                                                             kernel_shape=[1, 4]),
                  helper.make_node("Flatten", ["e"], ["y"])],
                 [_const("m", mean.reshape(1, 1, 1, 4)), _const("K", W.T.reshape(3, 1, 1, 4)), _const("b", b)],
                 [1, 1, 1, 4]),
    }
    X = rng.normal(size=(20, 4))
    outs = {}
    for name, (nodes, inits, shape) in spellings.items():
        path = _save(tmp_path, nodes, [_tensor("x", shape)], [_tensor("y", [1, 3])], inits, f"{name}.onnx")
        outs[name] = load_onnx(path)(X)
    expected = (X - mean) @ W + b
    for name, out in outs.items():
        np.testing.assert_allclose(out, expected, rtol=1e-6, atol=1e-6, err_msg=name)


# --- in a spec --------------------------------------------------------------------------------------------
DOCKING = """btlang 1

# The published docking network drives both thrusters; a tree would guard it (specs/arch_comp).
state x in [-200, 200]
state y in [-200, 200]
state vx in [-2, 2]
state vy in [-2, 2]
input Fx in [-1, 1]
input Fy in [-1, 1]
param n = 0.001027
param m = 12
dynamics {{
  x' = vx
  y' = vy
  vx' = 2*n*vy + 3*n**2*x + Fx/m
  vy' = -2*n*vx + Fy/m
}}
region far = x**2 + y**2 > 150**2
controller policy = onnx "{file}" inputs [x, y, vx, vy]{outputs}
controller brake = {{ Fx = -12*vx Fy = -12*vy }}
tree fallback {{
  condition close success not far
  action braking(brake) success false
}}
"""


def _docking(tmp_path: Path, outputs: str = "", fmt: str = "bt"):
    text = DOCKING.format(file=str(ARCH / "docking_controller.onnx"), outputs=outputs)
    text = text.replace("condition close success not far\n  action braking(brake) success false",
                        "action learned(policy) success not far\n  action braking(brake) success false")
    path = tmp_path / "docking.bt"
    path.write_text(text)
    return resolve(load_text(text, str(path), fmt, path))


def test_an_onnx_controller_resolves_and_round_trips(tmp_path: Path) -> None:
    spec = _docking(tmp_path, " outputs { Fx = f0 Fy = f1 }")
    ctrl = spec.controllers["policy"]
    assert isinstance(ctrl, OnnxControllerSpec) and ctrl.network is not None and ctrl.network.n_outputs == 2
    for text, fmt in ((to_bt(spec.document), "bt"), (to_yaml(spec.document), "yaml")):
        again = resolve(load_text(text, f"x.{fmt}", fmt, tmp_path / f"x.{fmt}"))
        assert again.controllers["policy"].output_map == ctrl.output_map


def test_the_tree_runs_the_network_as_onnxruntime_computes_it(tmp_path: Path) -> None:
    spec = _docking(tmp_path, " outputs { Fx = 12*f0 Fy = f1 }")
    sim = Simulator(compile_tree(spec))
    X = np.array([[90.0, 80.0, 0.1, -0.2], [100.0, 70.0, -0.05, 0.05]])
    U = sim.controllers.rows("policy", X, None)
    session = ort.InferenceSession(str(ARCH / "docking_controller.onnx"), providers=["CPUExecutionProvider"])
    ref = session.run(None, {"input_1": X.astype(np.float32)})[0]
    np.testing.assert_allclose(U[:, 0], 12 * ref[:, 0], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(U[:, 1], ref[:, 1], rtol=1e-5, atol=1e-6)
    run = sim.run(X, 2.0, 0.1)
    assert np.all(np.isfinite(run.final))


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace("inputs [x, y, vx, vy]", "inputs [x, y, vx]"), "takes 4 inputs, but the spec lists 3"),
    (lambda t: t.replace("docking_controller.onnx", "missing.onnx"), "does not exist"),
    (lambda t: t.replace("state vy in", "state f0 in [-1, 1]\nstate vy in"), "'f0' names a state"),
    (lambda t: t.replace(" outputs { Fx = f0 Fy = f1 }", " outputs { Fx = f0 }"), "gives no value for Fy"),
    (lambda t: t.replace(" outputs { Fx = f0 Fy = f1 }", " outputs { Fx = f0 Fy = f7 }"), "unknown name 'f7'"),
])
def test_a_wrong_onnx_controller_is_a_located_error(tmp_path: Path, change, message: str) -> None:
    text = DOCKING.format(file=str(ARCH / "docking_controller.onnx"), outputs=" outputs { Fx = f0 Fy = f1 }")
    if "f0 in" in change(text):
        text = change(text).replace("dynamics {", "dynamics {\n  f0' = 0", 1)
    else:
        text = change(text)
    path = tmp_path / "bad.bt"
    with pytest.raises(SpecValidationError, match=re.escape(message)) as err:
        resolve(load_text(text, str(path), "bt", path))
    assert err.value.location.line >= 1


def test_a_spec_naming_a_graph_btlang_cannot_run_gets_a_located_error(tmp_path: Path) -> None:
    _dense(tmp_path, [helper.make_node("Exp", ["h"], ["y"])], [], "y", name="bad.onnx")
    text = ("btlang 1\nstate x in [-1, 1]\nstate y in [-1, 1]\ninput u in [-1, 1]\ninput w in [-1, 1]\n"
            "input z in [-1, 1]\ndynamics {\n  x' = u\n  y' = w + z\n}\n"
            'controller c = onnx "bad.onnx" inputs [x, y]\ntree sequence {\n  action go(c) success false\n}\n')
    path = tmp_path / "spec.bt"
    with pytest.raises(SpecValidationError) as err:
        resolve(load_text(text, str(path), "bt", path))
    assert "node 1 (Exp) is not an op btlang imports" in str(err.value)
    assert err.value.location.line == 11 and "docs/networks.md" in str(err.value.hint)


# --- and back out: btlang's networks as ONNX ---------------------------------------------------------------
def test_the_shipped_mlp_written_as_onnx_runs_the_same_in_btlang_and_onnxruntime(tmp_path: Path) -> None:
    from btlang.mlp import load_mlp
    from btlang.onnx_export import network_of_mlp, onnx_bytes

    root = Path(__file__).resolve().parent.parent / "specs"
    mlp = load_mlp(root / "pendulum" / "mlp.npz").with_scale(2.0)
    path = tmp_path / "pendulum.onnx"
    path.write_bytes(onnx_bytes(network_of_mlp(mlp)))
    rng = np.random.default_rng(8)
    X = rng.normal(size=(2000, mlp.n_inputs)) * 2
    expected = mlp(X)
    np.testing.assert_allclose(network_of_mlp(mlp)(X), expected, rtol=1e-12, atol=1e-12)
    back = load_onnx(path)(X)            # float32 weights in the file
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    runtime = session.run(None, {"x": X.astype(np.float32)})[0]
    assert np.max(np.abs(back - expected)) <= 1e-5 * 2 and np.max(np.abs(runtime - expected)) <= 1e-5 * 2


def test_train_writes_onnx_checked_before_the_work(tmp_path: Path, capsys) -> None:
    from btlang.cli import main

    spec = Path(__file__).resolve().parent.parent / "specs" / "pendulum.yaml"
    (tmp_path / "link.onnx").symlink_to(tmp_path / "elsewhere")
    assert main(["train", str(spec), "--quick", "--out", str(tmp_path / "w.npz"), "--onnx",
                 str(tmp_path / "link.onnx")]) == 2
    assert "--onnx" in capsys.readouterr().err and not (tmp_path / "w.npz").exists()


def test_train_quick_writes_an_onnx_file_that_is_the_trained_network(tmp_path: Path) -> None:
    import io

    from btlang.cli import main
    from btlang.mlp import load_mlp

    spec = Path(__file__).resolve().parent.parent / "specs" / "pendulum.yaml"
    out = io.StringIO()
    assert main(["train", str(spec), "--quick", "--out", str(tmp_path / "w.npz"), "--onnx", str(tmp_path / "w.onnx"),
                 "--closed-loop", "0", "--iterations", "20", "--quiet"], out, io.StringIO()) == 0  # any weights do
    assert "the network as ONNX" in out.getvalue()
    mlp = load_mlp(tmp_path / "w.npz").with_scale(2.0)
    X = np.random.default_rng(1).normal(size=(500, mlp.n_inputs))
    assert np.max(np.abs(load_onnx(tmp_path / "w.onnx")(X) - mlp(X))) <= 2e-5


def test_a_network_never_overwrites_its_input_and_its_sigmoid_is_the_exact_one() -> None:
    from btlang.network import Activation, Affine, Network

    X = np.array([[-800.0, -3.0], [0.0, 40.0], [5.0, 800.0]])
    kept = X.copy()
    for kind in ("relu", "tanh", "sigmoid", "softplus", "identity"):
        Network((Activation(kind),), 2, 2)(X)
        np.testing.assert_array_equal(X, kept)
    net = Network((Affine(np.eye(2), np.zeros(2)), Activation("sigmoid")), 2, 2)
    exact = np.array([[float(1 / (1 + mpmath_exp(-v))) for v in row] for row in X])
    np.testing.assert_allclose(net(X), exact, rtol=1e-15, atol=1e-32)


def mpmath_exp(v: float):  # type: ignore[no-untyped-def]
    import mpmath

    return mpmath.exp(mpmath.mpf(v))
