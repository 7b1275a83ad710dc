"""Resolution: :class:`~btlang.lang.document.Document` → :class:`~btlang.lang.model.Spec`, a
typed, checked model.

The sections of a document — states and inputs with their bounds, dynamics, controllers, the tree
(numbered in pre-order from 0, the paper's numbering), contracts and guarantees — resolved in the
document's :class:`~btlang.lang.names.Namespace`. The model's classes are re-exported here: this is
the module a caller loads specs from.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import sympy as sp

from btlang.errors import SpecValidationError, did_you_mean
from btlang.lang import document as d
from btlang.lang.loader import MAX_TREE_LEVELS, DataPath, LoadedDocument, load_document
from btlang.lang.model import (ControllerSpec, ExpressionController, FtsSpec, InputVar, MlpControllerSpec,
                               OnnxControllerSpec, Region, ResolvedGuarantees, Spec, StateVar, SwitchingRegion, TreeNode)
from btlang.lang.controllers import Controllers
from btlang.lang.names import require_identifier

__all__ = ["ControllerSpec", "ExpressionController", "FtsSpec", "InputVar", "MAX_TREE_NODES", "MlpControllerSpec",
           "OnnxControllerSpec", "Region", "ResolvedGuarantees", "Spec", "StateVar", "SwitchingRegion", "TreeNode", "load_spec", "resolve"]

# The region compiler is linear in the tree (shared subexpressions, btlang/regions/compiler.py): about
# 0.4–0.5 ms per node, 1 000 nodes in 0.4 s. Past this many nodes a user gets this limit, not a
# silent wait: the tick costs about as the node count too, and `check` composes per leaf.
MAX_TREE_NODES = 5000


def _finite_float(e: Any) -> float | None:
    """The value of a constant expression as a finite float, or None (overflow, not real): from
    the sympy tree our grammar built, with math's functions, which raise on overflow instead of
    building exp(exp(exp(100))) exactly."""
    import math

    try:
        value = complex(sp.lambdify((), e, modules="math")())
    except (OverflowError, ValueError, ZeroDivisionError, TypeError):
        return None
    if value.imag != 0 or not math.isfinite(value.real):
        return None
    return value.real


MAX_PERIOD = 60.0  # s: a tree ticked more slowly than once a minute is not a controller
MAX_HORIZON = 1e5   # s: the tested checks simulate this long at dt = 0.01 s


class _Resolver(Controllers):
    """Resolves one document's sections in its namespace."""

    # --- sections ----------------------------------------------------------------------------
    def resolve(self) -> Spec:
        sys = self.doc.system
        if not sys.states:
            raise SpecValidationError("a system needs at least one state",
                                      self.smap.location(("system", "states"), key=True))
        states = {}
        for name, decl in sys.states.items():
            bounds = self._bounds(("system", "states", name, "bounds"), decl.bounds, f"state {name}")
            states[name] = StateVar(name, self.symbols[name], bounds, decl.angle, decl.cost)
        inputs = {}
        for name, inp in sys.inputs.items():
            bounds = self._bounds(("system", "inputs", name, "bounds"), inp.bounds, f"input {name}")
            inputs[name] = InputVar(name, self.symbols[name], bounds)
        params = {n: self._named(n, self._loc(n)).value for n in sys.params}
        definitions = {n: self._named(n, self._loc(n)).value for n in sys.definitions}
        dynamics = {}
        for name, text in sys.dynamics.items():
            if self.kinds.get(name) != "state":
                hint = did_you_mean(name, list(sys.states)) or "give one equation per state"
                raise SpecValidationError(
                    f"dynamics given for '{name}', which is not a state",
                    self.smap.location(("system", "dynamics", name), key=True), hint,
                )
            dynamics[name] = self.expression(("system", "dynamics", name), text,
                                             {"state", "input", "param", "definition"}, "dynamics")
        for name in sys.states:
            if name not in dynamics:
                raise SpecValidationError(
                    f"state '{name}' has no dynamics", self.smap.location(("system", "states", name),
                                                                          key=True),
                    f"add an equation for {name} under dynamics",
                )
        regions = {n: self._named(n, self._loc(n)).value for n in self.doc.regions}
        controllers = {n: self._controller(n, c) for n, c in self.doc.controllers.items()}
        counter = [0]
        leaf_names: dict[str, DataPath] = {}
        root = self._node(self.doc.tree, ("tree",), counter, leaf_names)
        guarantees = self._guarantees(leaf_names)
        domain = self._domain(states)
        period = self._period()
        return Spec(self.loaded, states, inputs, params, definitions, dynamics, regions,
                    controllers, root, guarantees, domain, None if period is None else float(period), period)

    def _period(self) -> sp.Expr | None:
        """The tick period, exactly: a constant number of seconds in (0, MAX_PERIOD]."""
        if self.doc.period is None:
            return None
        value = self.constant(("period",), self.doc.period, "the period")
        if not (value.is_real and value.is_finite and 0 < value <= MAX_PERIOD):
            raise SpecValidationError(f"the period must be a number of seconds in (0, {MAX_PERIOD:g}], got "
                                      f"{sp.sstr(value)}", self.smap.location(("period",)),
                                      "write the tick period in seconds, e.g. `period 0.01` for 100 Hz")
        return value

    def _bounds(self, path: DataPath, bounds: tuple[str, str] | None, what: str
                ) -> tuple[sp.Expr, sp.Expr] | None:
        if bounds is None:
            return None
        lo = self.constant(path + (0,), bounds[0], f"the bounds of {what}")
        hi = self.constant(path + (1,), bounds[1], f"the bounds of {what}")
        for k, value in enumerate((lo, hi)):
            if _finite_float(value) is None:
                raise SpecValidationError(
                    f"a bound of {what} is not a finite number a float can hold", self.smap.location(path + (k,)),
                    "bounds are compared and sampled in floats: keep them within ±1.8e308")
        if bool(lo > hi):
            raise SpecValidationError(
                f"empty bounds for {what}: {lo} > {hi}", self.smap.location(path),
                "write [lower, upper]",
            )
        return lo, hi


    def _region(self, path: DataPath, value: Any, leaf: str) -> Region | SwitchingRegion:
        if isinstance(value, d.Switching):
            sw = value.switching
            inner = self._region(path + ("switching", "inner"), sw.inner, leaf)
            outer = self._region(path + ("switching", "outer"), sw.outer, leaf)
            assert isinstance(inner, Region) and isinstance(outer, Region)
            return SwitchingRegion(inner, outer, sw.initial, sp.Symbol(f"m_{leaf}"))
        text = str(value).strip()
        predicate = self.predicate(path, value, f"the regions of leaf '{leaf}'")
        return Region(predicate, text if self.kinds.get(text) == "region" else None)

    def _node(self, node: Any, path: DataPath, counter: list[int],
              names: dict[str, DataPath]) -> TreeNode:
        node_id = counter[0]
        counter[0] += 1
        if node_id == MAX_TREE_NODES:
            raise SpecValidationError(
                f"the tree has more than {MAX_TREE_NODES} nodes, the most btlang compiles and checks as one tree",
                self.smap.location(path, key=True),
                "split the tree into subtrees specified and checked on their own, or merge leaves that share "
                "a controller and regions")
        if isinstance(node, d.Sequence | d.Fallback):
            if sum(isinstance(p, int) for p in path) >= MAX_TREE_LEVELS:
                raise SpecValidationError(
                    f"the tree is nested more than {MAX_TREE_LEVELS} levels deep here",
                    self.smap.location(path, key=True),
                    "flatten it: a sequence inside a sequence (or a fallback inside a fallback) is the same "
                    "as one node with all their children")
            kind: Literal["sequence", "fallback"] = (
                "sequence" if isinstance(node, d.Sequence) else "fallback"
            )
            name = node.name or f"{kind}{node_id}"
            self._leaf_name(name, path, names, key="name" if node.name else None)
            out = TreeNode(node_id, kind, name, path)
            for i, child in enumerate(getattr(node, kind)):
                out.children.append(self._node(child, path + (kind, i), counter, names))
            return out
        if isinstance(node, d.Action):
            self._leaf_name(node.action, path, names, key="action")
            if node.controller not in self.doc.controllers:
                raise SpecValidationError(
                    f"unknown controller '{node.controller}'",
                    self.smap.location(path + ("controller",)),
                    did_you_mean(node.controller, self.doc.controllers)
                    or "define it under controllers",
                )
            success = self._region(path + ("success",), node.success, node.action)
            failure = self._region(path + ("failure",), node.failure, node.action)
            if isinstance(failure, SwitchingRegion):
                raise SpecValidationError("only success regions may switch",
                                          self.smap.location(path + ("failure",)))
            return TreeNode(node_id, "action", node.action, path, controller=node.controller,
                            success=success, failure=failure, fts=self._fts(node, path))
        assert isinstance(node, d.Condition)
        self._leaf_name(node.condition, path, names, key="condition")
        success = self._region(path + ("success",), node.success, node.condition)
        if isinstance(success, SwitchingRegion):
            raise SpecValidationError("a condition's success region cannot switch",
                                      self.smap.location(path + ("success",)))
        return TreeNode(node_id, "condition", node.condition, path, success=success,
                        failure=Region(sp.Not(success.predicate)))

    def _fts(self, node: Any, path: DataPath) -> FtsSpec | None:
        contract = node.fts
        if contract is None:
            return None
        base = path + ("fts",)
        start = self._region(base + ("from",), contract.from_, node.action)
        assert isinstance(start, Region)
        if contract.decrease is not None and contract.rate is not None:
            raise SpecValidationError(f"fts of leaf '{node.action}' has both a decrease and a rate",
                                      self.smap.location(base + ("rate",), key=True),
                                      "give `decrease = ε` (V̇ ≤ −ε) or `rate = λ` (V̇ ≤ −λV), not both")
        if contract.exits and (contract.safe or contract.safeguarding):
            flag = "safeguarding" if contract.safeguarding else "safe"
            raise SpecValidationError(f"fts of leaf '{node.action}' is both `exits` and `{flag}`",
                                      self.smap.location(base + ("exits",), key=True),
                                      f"`{flag}` rests on B being invariant, which `exits` does not promise: "
                                      "drop one of them")
        has_rate = contract.decrease is not None or contract.rate is not None
        if (contract.certificate is None) != (not has_rate):
            given, missing = (("certificate", "decrease or rate") if contract.certificate is not None
                              else ("decrease" if contract.decrease is not None else "rate", "certificate"))
            raise SpecValidationError(f"fts of leaf '{node.action}' has a {given} but no {missing}",
                                      self.smap.location(base + (given,), key=True),
                                      "give `certificate` with `decrease` (or `rate`), or none of them (then "
                                      "the reach claim is tested by simulation)")
        if contract.certificate is None:
            return FtsSpec(start, None, None, contract.safe or contract.safeguarding, contract.safeguarding,
                           exits=contract.exits)
        if contract.rate is not None:
            V = self.expression(base + ("certificate",), contract.certificate, {"state", "param", "definition"},
                                f"the certificate of leaf '{node.action}'")
            lam = self.constant(base + ("rate",), contract.rate, f"the rate of leaf '{node.action}'")
            if not (lam.is_number and lam.is_positive):
                raise SpecValidationError(f"the rate of leaf '{node.action}' must be a positive number",
                                          self.smap.expression_base(base + ("rate",)),
                                          "write a rate λ > 0, e.g. `rate: 1/2`")
            return FtsSpec(start, V, None, safe=contract.safe or contract.safeguarding,
                           safeguarding=contract.safeguarding, rate=lam, exits=contract.exits)
        V = self.expression(base + ("certificate",), contract.certificate, {"state", "param", "definition"},
                            f"the certificate of leaf '{node.action}'")
        assert contract.decrease is not None
        eps = self.constant(base + ("decrease",), contract.decrease, f"the decrease rate of leaf '{node.action}'")
        if not (eps.is_number and eps.is_positive):
            raise SpecValidationError(f"the decrease rate of leaf '{node.action}' must be a positive number",
                                      self.smap.expression_base(base + ("decrease",)),
                                      "write a rate ε > 0, e.g. `decrease: 1/2`")
        return FtsSpec(start, V, eps, contract.safe or contract.safeguarding, contract.safeguarding,
                       exits=contract.exits)

    def _leaf_name(self, name: str, path: DataPath, names: dict[str, DataPath],
                   key: str | None) -> None:
        loc = self.smap.location(path + (key,) if key else path)
        require_identifier(name, "node", loc)
        if name in names:
            first = self.smap.location(names[name])
            raise SpecValidationError(
                f"duplicate node name '{name}' (first at line {first.line})", loc,
                "every node of the tree needs its own name",
            )
        names[name] = path + (key,) if key else path

    def _guarantees(self, leaves: dict[str, DataPath]) -> ResolvedGuarantees | None:
        g = self.doc.guarantees
        if g is None:
            return None
        base: DataPath = ("guarantees",)
        for key in ("unsafe", "goal", "high_cost"):
            value = getattr(g, key)
            if value is not None and self.kinds.get(value) != "region":
                raise SpecValidationError(
                    f"guarantees.{key}: '{value}' is not a region", self.smap.location(base + (key,)),
                    did_you_mean(value, [n for n, k in self.kinds.items() if k == "region"])
                    or "name a region defined under regions",
                )
        roles = g.roles.model_dump(exclude_none=True)
        for role, leaf in roles.items():
            if leaf not in leaves:
                raise SpecValidationError(
                    f"role {role}: no node named '{leaf}'", self.smap.location(base + ("roles", role)),
                    did_you_mean(leaf, leaves),
                )
        b5 = None
        if g.b5 is not None:
            b5 = self.predicate(base + ("b5",), g.b5, "B5")
        for state in g.domain:
            if state not in self.doc.system.states:
                raise SpecValidationError(
                    f"domain bound for '{state}', which is not a state",
                    self.smap.location(base + ("domain", state), key=True),
                    did_you_mean(state, self.doc.system.states),
                )
        equilibria: dict[str, dict[str, sp.Expr] | None] = {}
        for which in ("safety", "goal"):
            given = getattr(g, f"{which}_equilibrium")
            if given is None:
                equilibria[which] = None
                continue
            point = {}
            for state, text in given.items():
                where = base + (f"{which}_equilibrium", state)
                if state not in self.doc.system.states:
                    raise SpecValidationError(f"'{state}' is not a state", self.smap.location(where, key=True),
                                              did_you_mean(state, self.doc.system.states))
                point[state] = self.constant(where, text, "an equilibrium")
            equilibria[which] = point
        horizon_value = self.constant(base + ("horizon",), g.horizon, "the horizon")
        if not (horizon_value.is_real and horizon_value.is_finite and 0 < horizon_value <= MAX_HORIZON):
            raise SpecValidationError(f"the horizon must be a number of seconds in (0, {MAX_HORIZON:g}], got "
                                      f"{sp.sstr(horizon_value)}", self.smap.location(base + ("horizon",)))
        horizon = float(horizon_value)
        start = self.predicate(base + ("from",), g.from_, "guarantees.from") if g.from_ is not None else None
        return ResolvedGuarantees(g.theorem, g.unsafe, g.goal, g.high_cost, roles, b5,
                                  equilibria["safety"], equilibria["goal"], g.samples, horizon, start)

    def _domain(self, states: dict[str, StateVar]) -> dict[str, tuple[sp.Expr, sp.Expr] | None]:
        g = self.doc.guarantees
        given = g.domain if g is not None else {}
        domain: dict[str, tuple[sp.Expr, sp.Expr] | None] = {}
        for name, st in states.items():
            if name in given:
                domain[name] = self._bounds(("guarantees", "domain", name), given[name],
                                            f"the domain of {name}")
            elif st.bounds is not None:
                domain[name] = st.bounds
            elif st.angle:
                domain[name] = (-sp.pi, sp.pi)
            else:
                domain[name] = None
        return domain


def resolve(loaded: LoadedDocument, load_weights: bool = True) -> Spec:
    """Resolve a loaded document into a :class:`Spec`; errors point into the source.

    ``load_weights=False`` leaves mlp weights unloaded (for `btlang train`, which writes them).
    """
    return _Resolver(loaded, load_weights).resolve()


def load_spec(path: str | Path) -> Spec:
    """Read, validate and resolve a spec file (.yaml/.yml or .bt)."""
    return resolve(load_document(path))
