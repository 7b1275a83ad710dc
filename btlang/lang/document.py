"""The spec as written: frozen pydantic models mirroring the YAML format.

Expressions are kept as their source text here; :mod:`btlang.lang.spec` parses and types them. Both
front ends (YAML and .bt) produce a :class:`Document`, and both writers print one, so
``Document`` equality is the round-trip criterion. ``Document.model_json_schema()`` is the JSON
Schema of the YAML format.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag, WithJsonSchema


def _expression_text(value: Any) -> Any:
    """YAML numbers are expressions too; booleans are a mistake worth rejecting."""
    if isinstance(value, bool):
        raise ValueError("expected an expression, got a boolean (write `true`/`false` in quotes)")
    if isinstance(value, int | float):
        return repr(value) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        # Whitespace is insignificant in the expression grammar; one canonical spacing makes the
        # same spec written in YAML and in .bt compare equal.
        return " ".join(value.split())
    return value


ExprText = Annotated[
    str,
    BeforeValidator(_expression_text),
    WithJsonSchema({"type": ["string", "number"], "description": "an expression or predicate"}),
]


class Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class StateDecl(Model):
    """A state variable. ``angle`` states are periodic (2π); ``cost`` marks the accumulated cost."""

    bounds: tuple[ExprText, ExprText] | None = None
    angle: bool = False
    cost: bool = False


class InputDecl(Model):
    bounds: tuple[ExprText, ExprText] | None = None


class System(Model):
    states: dict[str, StateDecl]
    inputs: dict[str, InputDecl] = Field(default_factory=dict)
    params: dict[str, ExprText] = Field(default_factory=dict)
    definitions: dict[str, ExprText] = Field(
        default_factory=dict, description="named state-dependent expressions"
    )
    dynamics: dict[str, ExprText]


class MlpController(Model):
    """A multilayer perceptron whose weights live in an .npz file next to the spec."""

    mlp: str = Field(description="weights file, relative to the spec")
    inputs: tuple[ExprText, ...] = Field(description="the network's input features, as expressions")
    scale: ExprText = "1"
    precision: Literal["float64", "float32"] = Field(
        default="float64", description="arithmetic of the forward pass: float32 is about 1.7x faster and "
        "moves u by ~1e-4 (benchmarks/bench_mlp.py); the inputs are normalized in float64 first")


class OnnxController(Model):
    """A network in an ONNX file next to the spec: its input features and how its outputs
    f0, f1, … become the plant's inputs."""

    onnx: str = Field(description="ONNX file, relative to the spec")
    inputs: tuple[ExprText, ...] = Field(description="the network's input features, as expressions")
    outputs: dict[str, ExprText] | None = Field(
        default=None, description="each plant input as an expression of the network's outputs f0, f1, … "
        "(default: the inputs in order, f0, f1, …)")


class OutputsController(Model):
    """A controller for a system with several inputs: one expression per input."""

    outputs: dict[str, ExprText]


def _controller_tag(value: Any) -> str:
    if isinstance(value, str | int | float) and not isinstance(value, bool):
        return "expression"
    if isinstance(value, dict):
        return "mlp" if "mlp" in value else "onnx" if "onnx" in value else "outputs"
    if isinstance(value, MlpController):
        return "mlp"
    if isinstance(value, OnnxController):
        return "onnx"
    if isinstance(value, OutputsController):
        return "outputs"
    return "expression"


Controller = Annotated[
    Union[
        Annotated[ExprText, Tag("expression")],
        Annotated[MlpController, Tag("mlp")],
        Annotated[OnnxController, Tag("onnx")],
        Annotated[OutputsController, Tag("outputs")],
    ],
    Discriminator(_controller_tag),
]


class SwitchingSpec(Model):
    """Success region with one bit of memory (Theorem 3): inner S', outer S''."""

    inner: ExprText
    outer: ExprText
    initial: Literal["inner", "outer", "auto"] = Field(
        default="inner",
        description="memory at t=0: 'inner' (S = S'), 'outer' (S = S''), or 'auto' (outer iff x0 in S'')",
    )


class Switching(Model):
    switching: SwitchingSpec


def _region_tag(value: Any) -> str:
    if isinstance(value, dict | Switching):
        return "switching"
    return "predicate"


RegionValue = Annotated[
    Union[Annotated[ExprText, Tag("predicate")], Annotated[Switching, Tag("switching")]],
    Discriminator(_region_tag),
]


class FtsContract(Model):
    """The leaf's promise: from B (positively invariant under its own controller) it reaches its
    success region in finite time; proved with the ranking certificate V, which must decrease at
    rate ``decrease`` on B outside the success region."""

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    from_: ExprText = Field(alias="from", description="the start set B, a predicate or a region name")
    certificate: ExprText | None = Field(default=None, description="a ranking function V over the states; "
                                         "without one the reach claim is tested by simulation")
    decrease: ExprText | None = Field(default=None, description="ε > 0 with dV/dt <= -ε on B outside the "
                                      "success region (with a certificate)")
    rate: ExprText | None = Field(default=None, description="λ > 0 with dV/dt <= -λ V on B outside the success "
                                  "region (instead of decrease: an exponential bound on the time)")
    safe: bool = Field(default=False, description="also promise B ∩ O = ∅: the leaf alone never enters O from B")
    safeguarding: bool = Field(default=False, description="safe, and the success region lies inside B "
                               "(the paper's safety leaf)")
    exits: bool = Field(default=False, description="the weaker promise: from B it reaches its success region "
                        "or leaves B within τ (B need not be invariant); what a leaf that other nodes preempt "
                        "needs, e.g. the model-based leaf's turn")


class Action(Model):
    """A leaf with a controller. Running is what is neither success nor failure."""

    action: str = Field(description="the leaf's name")
    controller: str
    success: RegionValue = "false"
    failure: RegionValue = "false"
    fts: FtsContract | None = Field(default=None, description="a finite-time-success contract (optional)")


class Condition(Model):
    """A leaf without a controller: success where the predicate holds, failure elsewhere."""

    condition: str = Field(description="the leaf's name")
    success: RegionValue


class Sequence(Model):
    sequence: tuple["Node", ...] = Field(min_length=1)
    name: str | None = None


class Fallback(Model):
    fallback: tuple["Node", ...] = Field(min_length=1)
    name: str | None = None


NODE_KINDS = ("sequence", "fallback", "action", "condition")


def _node_tag(value: Any) -> str | None:
    if isinstance(value, dict):
        for kind in NODE_KINDS:
            if kind in value:
                return kind
        return None
    kinds: dict[type, str] = {Sequence: "sequence", Fallback: "fallback", Action: "action", Condition: "condition"}
    return kinds.get(type(value))


Node = Annotated[
    Union[
        Annotated[Sequence, Tag("sequence")],
        Annotated[Fallback, Tag("fallback")],
        Annotated[Action, Tag("action")],
        Annotated[Condition, Tag("condition")],
    ],
    Discriminator(
        _node_tag,
        custom_error_type="node_kind",
        custom_error_message="a tree node needs one of the keys: sequence, fallback, action, condition",
    ),
]


class Roles(Model):
    safety: str | None = None
    high_cost: str | None = None
    data_driven: str | None = None
    model_based: str | None = None


class Guarantees(Model):
    """What `btlang check` must establish, and on which bounded domain."""

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    theorem: Literal["constant", "switching"] = "switching"
    unsafe: str | None = None
    goal: str | None = None
    high_cost: str | None = None
    roles: Roles = Field(default_factory=Roles)
    b5: ExprText | None = Field(default=None, description="where the model-based leaf is FTS")
    from_: ExprText | None = Field(default=None, alias="from",
                                   description="the start set B₀ of the tree's guarantees (default: not unsafe)")
    domain: dict[str, tuple[ExprText, ExprText]] = Field(
        default_factory=dict, description="bounds per state for the checks (default: state bounds)"
    )
    safety_equilibrium: dict[str, ExprText] | None = Field(
        default=None, description="rest state of the safety leaf inside S1 (Lemma 1)")
    goal_equilibrium: dict[str, ExprText] | None = Field(
        default=None, description="rest state of the model-based leaf inside G")
    samples: int = Field(default=200, ge=1, le=1_000_000, description="samples/simulations for tested checks")
    horizon: ExprText = Field(default="120", description="simulation horizon (s) for tested checks")


class Document(Model):
    btlang: Literal[1]
    system: System
    regions: dict[str, ExprText] = Field(default_factory=dict)
    controllers: dict[str, Controller] = Field(default_factory=dict)
    tree: Node
    period: ExprText | None = Field(default=None, description="the tick period h (s): the tree ticks at t = 0, h, "
                                    "2h, … and each input is held until the next tick; without it the spec is about "
                                    "the continuous-time loop")
    guarantees: Guarantees | None = None


Sequence.model_rebuild()
Fallback.model_rebuild()
Document.model_rebuild()

LeafNode = Action | Condition
TreeNode = Sequence | Fallback | Action | Condition
