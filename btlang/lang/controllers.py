"""Resolving a document's controllers: closed-form laws, btlang's own MLPs and ONNX networks."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import sympy as sp

from btlang.errors import SpecValidationError, did_you_mean
from btlang.lang import document as d
from btlang.lang.loader import DataPath
from btlang.lang.model import ControllerSpec, ExpressionController, MlpControllerSpec, OnnxControllerSpec
from btlang.lang.names import CONTROLLER_NAMES, Namespace
from btlang.mlp import MlpFormatError, load_mlp
from btlang.onnx_import import NetworkFormatError, load_onnx

# Weights paths print into .bt and YAML and reach the file system: plain path characters only
# (a quote or newline made `fmt --to bt` print an unparsable file, a NUL byte was a traceback).
MLP_PATH = re.compile(r"[A-Za-z0-9._/-][A-Za-z0-9._/ -]{0,254}")


class Controllers(Namespace):
    """The controllers section, resolved in the document's namespace."""

    def _controller(self, name: str, ctrl: Any) -> ControllerSpec:
        inputs = list(self.doc.system.inputs)
        path: DataPath = ("controllers", name)
        if isinstance(ctrl, str):
            if len(inputs) != 1:
                raise SpecValidationError(
                    f"controller '{name}' gives one expression but the system has "
                    f"{len(inputs)} inputs", self.smap.location(path),
                    "write `outputs: {input: expression, ...}`",
                )
            return ExpressionController(name, {inputs[0]: self._named(name, self._loc(name)).value})
        if isinstance(ctrl, d.OutputsController):
            outputs = {}
            for inp, text in ctrl.outputs.items():
                if inp not in self.doc.system.inputs:
                    raise SpecValidationError(
                        f"'{inp}' is not an input", self.smap.location(path + ("outputs", inp),
                                                                        key=True),
                        did_you_mean(inp, inputs),
                    )
                outputs[inp] = self.expression(path + ("outputs", inp), text, CONTROLLER_NAMES,
                                               "a controller")
            missing = [i for i in inputs if i not in outputs]
            if missing:
                raise SpecValidationError(f"controller '{name}' gives no value for {missing[0]}",
                                          self.smap.location(path))
            return ExpressionController(name, outputs)
        if isinstance(ctrl, d.OnnxController):
            return self._onnx_controller(name, ctrl, inputs)
        assert isinstance(ctrl, d.MlpController)
        if len(inputs) != 1:
            raise SpecValidationError(f"an mlp controller drives one input; the system has "
                                      f"{len(inputs)}", self.smap.location(path))
        if MLP_PATH.fullmatch(ctrl.mlp) is None:
            raise SpecValidationError(f"{repr(ctrl.mlp)[:60]} is not a weights path btlang reads",
                                      self.smap.location(path + ("mlp",)),
                                      "use letters, digits and . _ - / (at most 255 characters), e.g. "
                                      "pendulum/mlp.npz")
        base = self.loaded.path.parent if self.loaded.path is not None else Path.cwd()
        try:
            weights_path = (base / ctrl.mlp).resolve()
        except (OSError, RuntimeError) as err:   # a symlink loop on the way
            raise SpecValidationError(f"the weights path '{ctrl.mlp}' cannot be resolved ({err})",
                                      self.smap.location(path + ("mlp",))) from None
        features = []
        for i, feature in enumerate(ctrl.inputs):
            features.append(self.expression(path + ("inputs", i), feature,
                                            {"state", "param", "definition"}, "an mlp input"))
        scale = self.constant(path + ("scale",), ctrl.scale, "an mlp scale")
        if not self.load_weights:
            return MlpControllerSpec(name, weights_path, tuple(features), tuple(ctrl.inputs), inputs[0],
                                     scale, None)
        try:
            mlp = load_mlp(weights_path, display=ctrl.mlp)
        except MlpFormatError as err:
            raise SpecValidationError(str(err), self.smap.location(path + ("mlp",)),
                                      "the path is relative to the spec file; regenerate the "
                                      "weights with `btlang train`") from None
        if len(features) != mlp.n_inputs or mlp.n_outputs != 1:
            raise SpecValidationError(
                f"the network in '{ctrl.mlp}' maps {mlp.n_inputs} inputs to {mlp.n_outputs} "
                f"outputs, but the spec lists {len(features)} inputs for one output",
                self.smap.location(path + ("inputs",)),
            )
        return MlpControllerSpec(name, weights_path, tuple(features), tuple(ctrl.inputs),
                                 inputs[0], scale, mlp.with_scale(float(scale)).with_precision(ctrl.precision))

    def _onnx_controller(self, name: str, ctrl: d.OnnxController, inputs: list[str]) -> OnnxControllerSpec:
        """A network from an ONNX file; its outputs f0, f1, … become the plant's inputs through
        ``outputs`` (default: the inputs in order)."""
        path: DataPath = ("controllers", name)
        if MLP_PATH.fullmatch(ctrl.onnx) is None:
            raise SpecValidationError(f"{repr(ctrl.onnx)[:60]} is not a network path btlang reads",
                                      self.smap.location(path + ("onnx",)),
                                      "use letters, digits and . _ - / (at most 255 characters), e.g. acc/controller.onnx")
        base = self.loaded.path.parent if self.loaded.path is not None else Path.cwd()
        try:
            file = (base / ctrl.onnx).resolve()
        except (OSError, RuntimeError) as err:
            raise SpecValidationError(f"the network path '{ctrl.onnx}' cannot be resolved ({err})",
                                      self.smap.location(path + ("onnx",))) from None
        features = tuple(self.expression(path + ("inputs", i), feature, {"state", "param", "definition"},
                                         "a network input") for i, feature in enumerate(ctrl.inputs))
        network = None
        if self.load_weights:
            try:
                network = load_onnx(file, display=ctrl.onnx)
            except NetworkFormatError as err:
                absent = "does not exist" in str(err)
                raise SpecValidationError(str(err), self.smap.location(path + ("onnx",)),
                                          "the path is relative to the spec file" if absent else
                                          "btlang runs a chain of affine layers and activations; docs/networks.md "
                                          "lists the ONNX ops it reads") from None
            if network.n_inputs != len(features):
                raise SpecValidationError(f"the network in '{ctrl.onnx}' takes {network.n_inputs} inputs, but the spec "
                                          f"lists {len(features)}", self.smap.location(path + ("inputs",)))
        n_out = network.n_outputs if network is not None else len(ctrl.outputs or inputs)
        results = tuple(sp.Symbol(f"f{k}", real=True) for k in range(n_out))
        taken = [r.name for r in results if r.name in self.kinds]
        if taken:
            raise SpecValidationError(f"'{taken[0]}' names a {self.kinds[taken[0]]}, and in controller '{name}' it is "
                                      "the network's output", self.smap.location(self.paths[taken[0]], key=True),
                                      "rename it: f0, f1, … are the outputs of a network controller")
        local = {r.name: r for r in results}
        if ctrl.outputs is None:
            if n_out != len(inputs):
                raise SpecValidationError(f"the network in '{ctrl.onnx}' has {n_out} outputs and the system {len(inputs)} "
                                          "inputs", self.smap.location(path),
                                          "say how its outputs drive the inputs: outputs: {u: f0, ...}")
            output_map = dict(zip(inputs, results))
        else:
            output_map = {}
            for inp, text in ctrl.outputs.items():
                if inp not in inputs:
                    raise SpecValidationError(f"'{inp}' is not an input", self.smap.location(path + ("outputs", inp),
                                                                                             key=True),
                                              did_you_mean(inp, inputs))
                output_map[inp] = self.expression(path + ("outputs", inp), text, {"state", "param", "definition"},
                                                  "a network output", local)
            missing = [i for i in inputs if i not in output_map]
            if missing:
                raise SpecValidationError(f"controller '{name}' gives no value for {missing[0]}",
                                          self.smap.location(path))
        return OnnxControllerSpec(name, file, features, tuple(ctrl.inputs), output_map, results, network)
