"""``btlang train``: an mlp controller trained from optimal trajectories (optionally with DAgger
rounds), and a weights file's evaluation against fresh trajectories.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from btlang.errors import BtlangError
from btlang.output import check_not_the_input, check_output_path, write_output
from btlang.cli.arguments import EXIT_OK
from btlang.cli.simulate import campaign_executor


def evaluate_weights(args: argparse.Namespace, stdout: TextIO, ctrl: Any, features: Any, scale: float,
                      out: Path, progress: Any) -> int:
    """train --evaluate N: the weights' error on fresh trajectories, printed and recorded."""
    from btlang.learn.evaluate_mlp import fresh_trajectory_error
    from btlang.mlp import load_mlp

    mlp = load_mlp(out).with_scale(scale)
    provenance_path = out.with_suffix(".provenance.json")
    provenance = json.loads(provenance_path.read_text()) if provenance_path.is_file() else {}
    if provenance.get("seed") == args.seed:
        raise BtlangError(f"--seed {args.seed} is the seed the weights were trained on: give another one")
    result = fresh_trajectory_error(mlp, features, scale, args.evaluate, args.seed, args.workers,
                                    None if args.quiet else progress)
    evaluations = [e for e in provenance.get("fresh_evaluations", [])
                   if (e["seed"], e["trajectories"]) != (result["seed"], result["trajectories"])]
    provenance["fresh_evaluations"] = evaluations + [result]
    write_output(json.dumps(provenance, indent=2) + "\n", str(provenance_path), stdout, "provenance")
    q = result["per_trajectory_mse"]
    lines = [f"{out}: MSE(u) on {result['trajectories']} fresh optimal trajectories (seed {result['seed']}, "
             f"{result['pairs']} pairs): {result['mse']:.3g}"
             + (f" (the pair-split test MSE recorded at training: {provenance['test_mse']:.3g})"
                if "test_mse" in provenance else ""),
             f"  per trajectory: median {q['median']:.3g}, p90 {q['p90']:.3g}, max {q['max']:.3g}"]
    for name, row in result["by_phase"].items():
        mse = f"{row['mse']:.3g}" if row["mse"] is not None else "—"
        lines.append(f"  {name:<30} {row['share_of_pairs']:6.1%} of pairs, MSE {mse}")
    lines.append(f"  recorded in {provenance_path}")
    stdout.write("\n".join(lines) + "\n")
    return EXIT_OK


def cmd_train(args: argparse.Namespace, stdout: TextIO) -> int:
    import numpy as np
    import sympy as sp

    from btlang.errors import SpecValidationError
    from btlang.lang.loader import load_document
    from btlang.lang.spec import MlpControllerSpec, resolve
    from btlang.learn.pipeline import run_pipeline

    spec = resolve(load_document(args.spec), load_weights=False)
    mlps = {n: c for n, c in spec.controllers.items() if isinstance(c, MlpControllerSpec)}
    if args.controller is not None and args.controller not in mlps:
        raise SpecValidationError(f"no mlp controller named '{args.controller}' in the spec")
    if not mlps:
        raise SpecValidationError("the spec has no mlp controller to train")
    name = args.controller or next(iter(mlps))
    ctrl = mlps[name]
    needed = ["y", "v", "theta", "omega"]
    if any(s not in spec.states for s in needed):
        raise SpecValidationError("training data come from the cart-pole: the spec needs states "
                                  "y, v, theta, omega")
    symbols = [spec.states[s].symbol for s in needed]
    feature_fn = sp.lambdify(symbols, list(ctrl.inputs), modules="numpy")

    def features(states: np.ndarray) -> np.ndarray:
        cols = feature_fn(*states.T)
        return np.column_stack([np.broadcast_to(np.asarray(c, dtype=float), (len(states),)) for c in cols])

    scale = float(ctrl.scale)
    quick = args.quick
    if args.closed_loop is None:
        args.closed_loop = 10 if quick else 200
    trajectories = args.trajectories or (4 if quick else 348)
    iterations = args.iterations or (300 if quick else 354_918)
    out = Path(args.out) if args.out else ctrl.path
    if args.out is None:
        # A spec someone sends you must not make `train` write outside the spec's own folder.
        folder = Path(args.spec).resolve().parent
        if not Path(out).resolve().is_relative_to(folder):
            raise SpecValidationError(f"the mlp path of controller '{name}' ({ctrl.path}) points outside the spec's "
                                      f"folder {folder}; name the output with --out to write there")
    check_output_path(str(out), "--out")
    if args.onnx:
        check_not_the_input(args.onnx, args.spec, "--onnx")
        check_output_path(args.onnx, "--onnx")
    # Every file train writes is checked before the work starts: the weights, their provenance
    # and the dataset (each is written atomically, never through a symlink).
    check_output_path(str(Path(out).with_suffix(".provenance.json")), "the provenance file")
    if args.data and not Path(args.data).is_file():  # a dataset that exists is read, not written
        check_output_path(args.data, "--data")
    command = "btlang train " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["train"] else "btlang train"

    def progress(message: str) -> None:
        sys.stderr.write(f"[train] {message}\n")

    if args.evaluate:
        return evaluate_weights(args, stdout, ctrl, features, scale, out, progress)
    data_path = Path(args.data) if args.data else None
    dagger, evaluate = None, None
    if args.dagger:
        from btlang.learn.dagger import DaggerSettings
        from btlang.learn.evaluate_mlp import closed_loop

        g = spec.guarantees
        if g is None or g.unsafe is None or g.goal is None:
            raise SpecValidationError("--dagger runs the network in the tree and measures it there: the spec needs "
                                      "guarantees with unsafe and goal (specs/pendulum.yaml has them)")
        if args.mirror:
            raise BtlangError("--dagger and --mirror: choose one (DAgger labels the states the network visits, "
                              "mirror images would double them unlabelled)")
        quick_settings = {"starts": 4, "labels": 8, "rollout_s": 10.0, "iterations": 50}
        dagger = DaggerSettings(rounds=args.dagger, seed=args.seed, alone=not args.dagger_tree_only,
                                **{**(quick_settings if quick else {}),
                                   **({"labels": args.dagger_labels} if args.dagger_labels else {}),
                                   **({"iterations": args.dagger_iterations} if args.dagger_iterations else {})})
        if not args.closed_loop:
            raise BtlangError("--dagger compares its rounds in closed loop: --closed-loop must be at least 1")
        starts, horizon = args.closed_loop, 30.0 if quick else 150.0

        def evaluate(mlp: Any) -> dict[str, Any]:
            return closed_loop(spec, name, mlp, starts, args.seed + 100, horizon)
    executor = campaign_executor(args, args.walks) if args.scheduler else None
    try:
        provenance = run_pipeline(features=features, scale=scale, out=out, trajectories=trajectories,
                                  iterations=iterations, seed=args.seed, workers=args.workers,
                                  command=command, data_path=data_path,
                                  final_learning_rate=1e-5 if args.lr_decay else None, mirrored=args.mirror,
                                  split=args.split, walks=args.walks, executor=executor,
                                  dagger=dagger, evaluate=evaluate, spec=spec, controller=name,
                                  progress=None if args.quiet else progress)
    finally:
        if executor is not None:
            executor.shutdown()
    held = provenance["heldout_trajectories"]
    if args.closed_loop and "closed_loop" not in provenance:
        from btlang.learn.evaluate_mlp import closed_loop
        from btlang.mlp import load_mlp

        if not args.quiet:
            progress(f"closed loop: {args.closed_loop} starts per set, alone and in the tree")
        loop = closed_loop(spec, name, load_mlp(out), args.closed_loop,
                           args.seed + 100, 30.0 if quick else 150.0)
        provenance["closed_loop"] = loop
        write_output(json.dumps(provenance, indent=2) + "\n", str(out.with_suffix(".provenance.json")), stdout,
                      "provenance")
    if "dagger" in provenance:
        d = provenance["dagger"]
        stdout.write(f"  DAgger: {len(d['rounds']) - 1} rounds, {d['pairs']} pairs; kept round {d['kept_round']} "
                     "(0 is behavioral cloning), by the closed-loop measures\n")
    if "closed_loop" in provenance:
        for set_name, rows in provenance["closed_loop"].items():
            if isinstance(rows, dict) and "tree" in rows:
                stdout.write(f"  closed loop from {rows['starts']} starts {set_name}: " + "; ".join(
                    f"{run} reached G {r['reached_goal']}, entered O {r['entered_unsafe']}"
                    for run, r in rows.items() if run != "starts") + "\n")
    if args.onnx:
        from btlang.mlp import load_mlp
        from btlang.onnx_export import network_of_mlp, onnx_bytes
        from btlang.output import write_file

        write_file(args.onnx, onnx_bytes(network_of_mlp(load_mlp(out).with_scale(scale))), "--onnx")
        stdout.write(f"wrote {args.onnx} (the network as ONNX)\n")
    stdout.write(f"wrote {out} and {out.with_suffix('.provenance.json').name}: {provenance['trajectories']} "
                 f"trajectories, {provenance['pairs']} pairs, train MSE {provenance['train_mse']:.4e}, "
                 f"pair-split test MSE {provenance['test_mse']:.4e} (paper: 2.1445e-03 / 2.2745e-03)"
                 + (f", held-out trajectories ({held['trajectories']}) MSE {held['mse']:.4e}" if held else "")
                 + f", data sha256 {provenance['data_sha256'][:12]}…, {provenance['wall_seconds']:.0f} s\n")
    return EXIT_OK
