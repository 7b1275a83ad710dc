"""The command line: thin wrappers over the library, one output path, exit codes by contract.

Exit codes: 0 success (for `check`: every guarantee holds), 1 a check failed or is unknown, 2 the
input is invalid. A user mistake prints a located diagnostic, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from btlang import __version__
from btlang.errors import BtlangError
from btlang.output import check_output_path as _check_output_path
from btlang.output import write_output as _write_output
from btlang.figures import campaign_figures, phase_path, trajectory_figures, write_trace

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2
EXIT_INTERRUPTED = 130  # the shell's convention for SIGINT
# The cycle collector's thresholds for the program (see run()): collections about 70x rarer.
GC_THRESHOLDS = (50_000, 20, 20)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors with exit code 2 and our prefix."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"btlang: error: {message}\n")
        raise SystemExit(EXIT_INVALID)


def _finite_in(lo: float, hi: float, strict_lo: bool = True) -> Any:
    """An argparse type: a finite float in (lo, hi] (or [lo, hi])."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if not math.isfinite(value) or value > hi or (value <= lo if strict_lo else value < lo):
            raise argparse.ArgumentTypeError(f"'{text}': give a number {'>' if strict_lo else '>='} {lo:g} "
                                             f"and <= {hi:g}")
        return value
    return parse


def _count_in(lo: int, hi: int) -> Any:
    """An argparse type: an integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"'{text}': give an integer from {lo} to {hi:,}")
        return value
    return parse


MAX_T = 1e6            # s of simulated time
MIN_DT, MAX_DT = 1e-6, 1.0
MAX_SAMPLES = 10_000_000
MAX_SEED = 2**32 - 1   # numpy seeds are non-negative; campaigns derive chunk seeds from it


def _cmd_fmt(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.emit import to_bt, to_yaml
    from btlang.spec import resolve
    from btlang.loader import load_document

    loaded = load_document(args.spec)
    # A spec that does not resolve is not reformatted; its weights need not exist to be converted.
    resolve(loaded, load_weights=False)
    text = to_bt(loaded.document) if args.to == "bt" else to_yaml(loaded.document)
    _write_output(text, args.out, stdout)
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.document import Document

    schema = Document.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "btlang spec (YAML)"
    _write_output(json.dumps(schema, indent=2) + "\n", args.out, stdout)
    return EXIT_OK


def _compiled(path: str):  # type: ignore[no-untyped-def]
    from btlang.regions import compile_tree
    from btlang.spec import load_spec

    return compile_tree(load_spec(path))


def _cmd_export(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.interop.btcpp_xml import to_btcpp_xml
    from btlang.spec import load_spec

    if args.out:
        _check_output_path(args.out)
    _write_output(to_btcpp_xml(load_spec(args.spec)), args.out, stdout)
    return EXIT_OK


def _cmd_import(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.interop.btcpp_import import import_btcpp, to_yaml

    if args.out:
        _check_output_path(args.out)
    imported = import_btcpp(args.xml, args.regions)
    _write_output(to_yaml(imported, args.xml), args.out, stdout)
    if imported.todo:
        args.stderr.write(f"btlang: {len(imported.todo)} leaves need their regions (TODO in the spec)\n")
    return EXIT_OK


def _evaluate_weights(args: argparse.Namespace, stdout: TextIO, ctrl: Any, features: Any, scale: float,
                      out: Path, progress: Any) -> int:
    """train --evaluate N: the weights' error on fresh trajectories, printed and recorded."""
    from btlang.evaluate_mlp import fresh_trajectory_error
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
    _write_output(json.dumps(provenance, indent=2) + "\n", str(provenance_path), stdout, "provenance")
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


def _cmd_regions(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang import render

    compiled = _compiled(args.spec)
    level = args.level
    if args.format == "json":
        text = render.dumps(render.regions_json(compiled))
    elif args.format == "latex":
        text = render.regions_latex(compiled, level)
    else:
        text = render.regions_text(compiled, level)
    _write_output(text, args.out, stdout)
    return EXIT_OK


def _cmd_graph(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang import render

    compiled = _compiled(args.spec)
    text = render.graph_mermaid(compiled) if args.format == "mermaid" else render.graph_dot(compiled)
    _write_output(text, args.out, stdout)
    return EXIT_OK


def _format_counterexample(ce: dict[str, object] | None) -> str:
    if not ce:
        return ""
    parts = []
    for k, v in ce.items():
        parts.append(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)


def check_text(report) -> str:  # type: ignore[no-untyped-def]
    lines = [f"btlang check: {report.spec.source.source_map.file}"]
    if report.roles:
        lines.append("roles: " + ", ".join(f"{k} = {v}" for k, v in report.roles.items()))
    lines.append("")
    width = max(len(c.title) for c in report.checks) if report.checks else 10
    width = min(width, 70)
    for c in report.checks:
        mark = {"proved": "✓", "tested": "~", "refuted": "✗", "unknown": "?", "assumed": "·"}[c.verdict.value]
        if c.result.assumptions and c.verdict.passes:
            mark = "!"  # proved or tested, provided something no check discharges: not a pass
        lines.append(f"{mark} {c.verdict.value:<8} {c.title[:width]:<{width}}  [{c.reference}]")
        if c.result.assumptions and c.verdict.passes:
            lines.append(f"      {c.verdict.value}, {c.result.provided}: not a pass until that is discharged")
        lines.append(f"      {c.result.evidence()}")
        ce = c.result.counterexample or (c.result.witness if c.verdict.value == "proved" else None)
        if ce:
            label = {"refuted": "counterexample", "proved": "witness"}.get(c.verdict.value, "evidence state")
            lines.append(f"      {label}: {_format_counterexample(ce)}")
    counts: dict[str, int] = {}
    for c in report.checks:
        kind = f"{c.verdict.value} provided" if c.result.assumptions and c.verdict.passes else c.verdict.value
        counts[kind] = counts.get(kind, 0) + 1
    lines.append("")
    lines.append("summary: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) +
                 f" ({report.seconds:.1f} s)")
    if report.bounds:
        lines.append("bounds: " + ", ".join(f"{k} = {v:.1f} s" for k, v in report.bounds.items()))
    for note in report.notes:
        lines.append(f"note: {note}")
    for w in report.warnings:
        lines.append(f"warning: {w}")
    if report.holds:
        lines.append("guarantees hold: every check proved or tested (tested means sampled, not proved)")
    else:
        lines.append("guarantees do NOT hold: a check is refuted, unknown, or rests on an undischarged assumption")
    return "\n".join(lines) + "\n"


def check_json(report) -> dict[str, object]:  # type: ignore[no-untyped-def]
    return {
        "spec": report.spec.source.source_map.file, "holds": report.holds, "roles": report.roles,
        "checks": [{"key": c.key, "title": c.title, "reference": c.reference, "passes": c.result.passes,
                    **c.result.as_dict()}
                   for c in report.checks],
        "bounds": report.bounds, "notes": report.notes, "warnings": report.warnings,
        "seconds": round(report.seconds, 3),
    }


def _cmd_check(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.check import Checker
    from btlang.spec import load_spec

    spec = load_spec(args.spec)
    samples = args.samples or (spec.guarantees.samples if spec.guarantees else 200)
    # The tested reach claims' simulations run on the campaign seam, in pieces of --chunk-size.
    executor = _campaign_executor(args, math.ceil(samples / args.chunk_size))
    try:
        report = Checker(spec, seed=args.seed, samples=args.samples, validated=args.validated, executor=executor,
                         spec_path=str(Path(args.spec).resolve()), chunk_size=args.chunk_size).run()
    finally:
        if executor is not None:
            _shutdown(executor, cancel=True)
    text = json.dumps(check_json(report), indent=2, ensure_ascii=False) + "\n" if args.format == "json" \
        else check_text(report)
    _write_output(text, args.out, stdout)
    return report.exit_code


def _parse_x0(text: str, spec) -> "list[float]":  # type: ignore[no-untyped-def]
    """--x0 'y=0,v=0,theta=pi,omega=0,J=0' (missing states are 0); values are expressions."""
    from btlang.errors import Location, SpecValidationError
    from btlang.expr import Typed, build_expression

    values = {name: 0.0 for name in spec.states}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, expr = part.partition("=")
        name = name.strip()
        if name not in spec.states:
            raise SpecValidationError(f"--x0: '{name}' is not a state", Location("--x0"))

        def resolve(n: str, loc: Location) -> Typed:
            raise SpecValidationError(f"--x0: '{n}' is not a constant", loc)

        value = build_expression(expr.strip(), Location("--x0", 1, 1, expr), resolve).value
        if not getattr(value, "is_number", False) or not value.is_real or not value.is_finite:
            raise SpecValidationError(f"--x0: '{part}': the value of {name} must be a finite real number",
                                      Location("--x0"))
        values[name] = float(value)
    return [values[n] for n in spec.states]


TRACE_SUFFIXES = (".csv", ".npz", ".json")
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _check_simulate_outputs(args: argparse.Namespace) -> None:
    """Every output of a run is checked before the run: a bad one costs nothing and writes nothing."""
    if (args.trace or args.plot) and args.samples:
        raise BtlangError("--trace and --plot record one run: drop --samples, or drop them (a campaign's "
                          "figures: simulate --campaign DIR, then btlang report DIR --plot FILE)")
    if args.campaign and not args.samples:
        raise BtlangError("--campaign DIR keeps a Monte Carlo campaign: give --samples N")
    if args.trace:
        if Path(args.trace).suffix not in TRACE_SUFFIXES:
            raise BtlangError(f"--trace {args.trace}: give a file ending in {', '.join(TRACE_SUFFIXES)}")
        _check_output_path(args.trace, "--trace")
    if args.plot:
        if Path(args.plot).suffix not in PLOT_SUFFIXES:
            raise BtlangError(f"--plot {args.plot}: give a file ending in {', '.join(PLOT_SUFFIXES)}")
        _check_output_path(args.plot, "--plot")
        _check_output_path(str(phase_path(Path(args.plot))), "--plot")
    if args.out:
        _check_output_path(args.out)
    outputs = [p for p in (args.trace, args.plot, args.out) if p]
    if len({str(Path(p).resolve()) for p in outputs}) < len(outputs):
        raise BtlangError("--trace, --plot and -o name the same file: give each its own")


def _cmd_simulate(args: argparse.Namespace, stdout: TextIO) -> int:
    if args.integrator == "events" and args.samples:
        raise BtlangError("--integrator events runs one trajectory: drop --samples, or use the batch "
                          "integrator (--integrator rk4) for Monte Carlo campaigns")
    if args.backend == "numba":
        from btlang.kernels import BackendUnavailable, numba_available

        if args.integrator == "events":
            raise BtlangError("--backend numba computes the batch integrator's steps: drop it, or use "
                              "--integrator rk4")
        if not numba_available():
            raise BackendUnavailable("--backend numba needs numba: pip install 'btlang[fast]' (or drop --backend)")
    _check_simulate_outputs(args)

    from btlang.check import Checker
    from btlang.regions import compile_tree
    from btlang.simulate import Simulator
    from btlang.spec import load_spec

    spec = load_spec(args.spec)
    # Names the run needs, before the checks run: a typo costs nothing.
    if args.only is not None and args.only not in spec.controllers:
        raise BtlangError(f"--only: no controller named '{args.only}'; the spec has "
                          + ", ".join(spec.controllers))
    if args.starts and args.starts not in spec.regions:
        raise BtlangError(f"--starts {args.starts}: no region of that name; the spec has "
                          + (", ".join(spec.regions) or "no regions"))
    if args.x0:
        _parse_x0(args.x0, spec)
    compiled = compile_tree(spec)
    checker = Checker(spec, compiled, seed=args.seed, samples=args.check_samples)
    report = checker.run()
    # Only a refuted *safety* check stops a run: the tree may then enter O. Any other failed or
    # unknown check (a convergence claim, a template that does not apply) is shown in the output.
    refuted = report.refuted_safety
    label = ""
    if refuted:
        if not args.force:
            args.stderr.write(f"btlang: {len(refuted)} safety check(s) refuted (e.g. {refuted[0].title}); "
                             "run `btlang check` to see them, or pass --force to simulate anyway\n")
            return EXIT_FAILED
        label = "GUARANTEES DO NOT HOLD: "
    elif not report.holds:
        label = "NOT ALL GUARANTEES HOLD: "
    if args.samples:  # each chunk's process builds its own simulator
        return _monte_carlo(args, stdout, spec, checker, report, label)
    return _single_run(args, stdout, spec, Simulator(compiled, backend=args.backend), label)


def _campaign_executor(args: argparse.Namespace, chunks: int) -> Any:
    """The executor the campaign's chunks run on: here (one chunk, or --workers 1), a local process
    pool (--workers N, default: one per core), or Dask (--scheduler tcp://HOST:PORT or local:N)."""
    if args.scheduler:
        from btlang.campaign import DaskExecutor

        return DaskExecutor.connect(args.scheduler)
    workers = args.workers or min(os.cpu_count() or 1, chunks)
    if workers <= 1 or chunks <= 1:
        return None
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # Spawned workers inherit the environment: one BLAS thread each, or N processes × N threads
    # oversubscribe the cores (measured: 2 workers slower than 1 on the MLP-heavy pendulum).
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


def _monte_carlo(args: argparse.Namespace, stdout: TextIO, spec, checker, report, label: str) -> int:  # type: ignore[no-untyped-def]
    from btlang.campaign import combine, execute, plan, summarize
    from btlang.progress import ChunkProgress

    g = spec.guarantees
    if args.starts and args.starts not in spec.regions:
        raise BtlangError(f"--starts {args.starts}: no region of that name; the spec has "
                          + (", ".join(spec.regions) or "no regions"))
    if not args.starts and not (g and g.unsafe):
        raise BtlangError("--samples needs guarantees.unsafe or --starts REGION")
    runs: dict[str, str | None] = {"tree": None}
    if args.compare:
        roles = report.roles
        for role in ("data_driven", "model_based"):
            if role in roles:
                runs[f"{role} alone"] = spec.node(roles[role]).controller
    chunks = plan(args.samples, args.seed, args.chunk_size)
    spec_path = str(Path(args.spec).resolve())
    store = None
    if args.campaign:
        from btlang.campaign_store import CampaignDir, manifest_for

        store = CampaignDir.open(args.campaign, manifest_for(
            spec, spec_path, args.seed, args.samples, args.chunk_size, args.starts, args.t_max, args.dt,
            tuple(runs.items()), chunks, label))
    finished = {}
    if store is not None:
        for c in chunks:
            loaded = store.load(c)
            if loaded is not None:
                finished[c.index] = loaded
    quiet = args.quiet or args.format == "json"
    progress = ChunkProgress(args.stderr, args.samples, len(runs) * round(args.t_max / args.dt), enabled=not quiet)

    def run_progress(run_name: str, fraction: float) -> None:
        args.stderr.write(f"\r[simulate] {run_name}: {fraction:4.0%}" + ("\n" if fraction >= 1.0 else ""))
        args.stderr.flush()

    long = args.samples * args.t_max / args.dt > 5e6 and not quiet
    executor = _campaign_executor(args, len(chunks) - len(finished))
    interrupted = False
    try:
        results = execute(executor, spec_path, args.starts, chunks, args.t_max, args.dt, tuple(runs.items()),
                          progress, run_progress if long and len(chunks) == 1 else None, finished,
                          store.save if store is not None else None, backend=args.backend)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        if executor is not None:
            _shutdown(executor, cancel=interrupted)
        if interrupted and store is not None:
            saved = sum(store.chunk_file(c.index).is_file() for c in chunks)
            args.stderr.write(f"\nbtlang: interrupted; {saved} of {len(chunks)} chunks are saved in {args.campaign}: "
                             "run the same command again to finish the rest\n")
    summary, lines = summarize(combine(results), runs, args.seed, label, args.starts, args.t_max, args.dt,
                               len(chunks))
    if store is not None:
        lines.append(f"campaign folder: {args.campaign} (`btlang report {args.campaign}` prints this again)")
    text = json.dumps(summary, indent=2) + "\n" if args.format == "json" else "\n".join(lines) + "\n"
    _write_output(text, args.out, stdout)
    return EXIT_OK


def _shutdown(executor: Any, cancel: bool) -> None:
    """Stop the pool; on an interrupt, drop the chunks not started (Dask's executor has no
    cancel_futures)."""
    try:
        executor.shutdown(wait=True, cancel_futures=cancel)
    except TypeError:
        executor.shutdown(wait=True)


def _cmd_report(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.campaign import combine, summarize
    from btlang.campaign_store import CampaignDir

    root = Path(args.campaign)
    if not root.is_dir():
        raise BtlangError(f"{args.campaign}: not a campaign folder (`btlang simulate SPEC --samples N --campaign "
                          "DIR` makes one)")
    if args.plot:
        if Path(args.plot).suffix not in PLOT_SUFFIXES:
            raise BtlangError(f"--plot {args.plot}: give a file ending in {', '.join(PLOT_SUFFIXES)}")
        _check_output_path(args.plot, "--plot")
    if args.out:
        _check_output_path(args.out)
    store = CampaignDir(root, CampaignDir.read_manifest(root))
    m = store.manifest
    chunks = store.chunks
    results = [r for r in (store.load(c) for c in chunks) if r is not None]
    if not results:
        raise BtlangError(f"{args.campaign}: none of its {len(chunks)} chunks has finished yet")
    complete = len(results) == len(chunks)
    partial = "" if complete else f"PARTIAL ({len(results)} of {len(chunks)} chunks finished): "
    runs = {name: only for name, only in m["runs"]}
    merged = combine(results)
    summary, lines = summarize(merged, runs, m["seed"], m.get("label", ""), m["starts"], m["t_max"], m["dt"],
                               len(chunks), partial)
    summary["complete"] = complete
    summary["spec"], summary["spec_sha256"] = m["spec"], m["spec_sha256"]
    lines.append(f"spec {m['spec']} (sha256 {m['spec_sha256'][:12]}…), btlang {m['versions']['btlang']}")
    if not complete:
        lines.append("run the campaign's command again to finish it (finished chunks are kept)")
    figures = campaign_figures(Path(args.plot), merged, runs, summary, m) if args.plot else []
    for path, data in figures:
        _write_output(data, str(path), stdout, "--plot")
    if figures:
        lines.append(f"figures written to {', '.join(str(p) for p, _ in figures)}")
    text = json.dumps(summary, indent=2) + "\n" if args.format == "json" else "\n".join(lines) + "\n"
    _write_output(text, args.out, stdout)
    return EXIT_OK if complete else EXIT_FAILED


def _single_run(args: argparse.Namespace, stdout: TextIO, spec, sim, label: str) -> int:  # type: ignore[no-untyped-def]
    import numpy as np

    names = list(spec.states)
    x0 = np.array([_parse_x0(args.x0, spec)]) if args.x0 else None
    if x0 is None:
        g = spec.guarantees
        x0 = np.array([[float(g.safety_equilibrium.get(n, 0)) if g and g.safety_equilibrium else 0.0 for n in names]])
    if args.only is not None and args.only not in spec.controllers:
        raise BtlangError(f"--only: no controller named '{args.only}'")
    if args.integrator == "events":
        from btlang.events import run_events

        res = run_events(sim, x0, args.t_max, args.dt, only=args.only)
    else:
        res = sim.run(x0, args.t_max, args.dt, record=True, only=args.only)
    trace = res.trace
    if args.only is not None:
        label = f"{label}controller {args.only} alone (no tree): "
    leaf_names = {leaf.id: leaf.name for leaf in spec.leaves}
    reached = not np.isnan(res.time_to_goal[0])
    g = spec.guarantees
    goal_line = (f"  reached G: {'yes, at t = %.2f s' % res.time_to_goal[0] if reached else 'no'}"
                 f"; in G at the end: {'yes' if res.in_goal_at_end[0] else 'no'}"
                 if g is not None and g.goal else "  reached G: — (the spec names no guarantees.goal)")
    unsafe_line = (f"  entered O: {'YES' if res.entered_unsafe[0] else 'no'}"
                   + (f"; smallest margin to O: {res.min_margin[0]:.4g}" if np.isfinite(res.min_margin[0]) else "")
                   if g is not None and g.unsafe else "  entered O: — (the spec names no guarantees.unsafe)")
    lines = [f"{label}simulation of {args.spec} from " + ", ".join(f"{n}={v:.4g}" for n, v in zip(names, x0[0])),
             goal_line,
             unsafe_line,
             "  max |state|: " + ", ".join(f"{n} {res.max_abs[n][0]:.3g}" for n in names),
             "  time per leaf: " + ", ".join(f"{n} {t[0]:.1f} s" for n, t in res.leaf_time.items() if t[0] > 0),
             f"  switches: {int(res.switches[0])} (max {int(res.max_switches_per_second[0])} in any 1 s)",
             "  final state: " + ", ".join(f"{n}={v:.4g}" for n, v in zip(names, res.final[0]))]
    if args.integrator == "events":
        lines.insert(1, f"  integrator: event-located (DOP853, {trace['events']} region crossings located)")
    if trace.get("chattering"):
        lines.append(f"  stopped at t = {trace['t_stop']:.6g} s: chattering (20 switches within 1 s), a sliding mode "
                     "at a region boundary, which has no classical solution; the run is not continued")
    elif res.max_switches_per_second[0] >= 20:
        lines.append("  warning: chattering (20 or more switches within 1 s): a sliding mode at a region boundary")
    # Every figure is rendered before anything is written: a failing plot leaves no trace file.
    figures = trajectory_figures(Path(args.plot), trace, names, leaf_names, label, sim, x0[0]) if args.plot else []
    if args.trace:
        write_trace(Path(args.trace), trace, names, spec, leaf_names, label)
        lines.append(f"  trace written to {args.trace}")
    for path, data in figures:
        _write_output(data, str(path), stdout, "--plot")
    if figures:
        lines.append(f"  figures written to {', '.join(str(p) for p, _ in figures)}")
    summary = {"label": label.strip(), "x0": dict(zip(names, x0[0].tolist())), "reached_goal": bool(reached),
               "time_to_goal": float(res.time_to_goal[0]) if reached else None,
               "entered_unsafe": bool(res.entered_unsafe[0]), "switches": int(res.switches[0]),
               "smallest_margin_to_unsafe": float(res.min_margin[0]) if np.isfinite(res.min_margin[0]) else None,
               "final_cost": {n: float(res.final[0, j]) for j, (n, st) in enumerate(spec.states.items()) if st.cost},
               "time_per_leaf": {n: float(t[0]) for n, t in res.leaf_time.items()},
               "max_abs": {n: float(v[0]) for n, v in res.max_abs.items()},
               "final": dict(zip(names, res.final[0].tolist()))}
    text = json.dumps(summary, indent=2) + "\n" if args.format == "json" else "\n".join(lines) + "\n"
    _write_output(text, args.out, stdout)
    return EXIT_OK


def _cmd_train(args: argparse.Namespace, stdout: TextIO) -> int:
    import numpy as np
    import sympy as sp

    from btlang.errors import SpecValidationError
    from btlang.loader import load_document
    from btlang.spec import MlpControllerSpec, resolve
    from btlang.pipeline import run_pipeline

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
    _check_output_path(str(out), "--out")
    command = "btlang train " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["train"] else "btlang train"

    def progress(message: str) -> None:
        sys.stderr.write(f"[train] {message}\n")

    if args.evaluate:
        return _evaluate_weights(args, stdout, ctrl, features, scale, out, progress)
    data_path = Path(args.data) if args.data else None
    dagger, evaluate = None, None
    if args.dagger:
        from btlang.dagger import DaggerSettings
        from btlang.evaluate_mlp import closed_loop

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
    executor = _campaign_executor(args, args.walks) if args.scheduler else None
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
        from btlang.evaluate_mlp import closed_loop
        from btlang.mlp import load_mlp

        if not args.quiet:
            progress(f"closed loop: {args.closed_loop} starts per set, alone and in the tree")
        loop = closed_loop(spec, name, load_mlp(out), args.closed_loop,
                           args.seed + 100, 30.0 if quick else 150.0)
        provenance["closed_loop"] = loop
        _write_output(json.dumps(provenance, indent=2) + "\n", str(out.with_suffix(".provenance.json")), stdout,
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
    stdout.write(f"wrote {out} and {out.with_suffix('.provenance.json').name}: {provenance['trajectories']} "
                 f"trajectories, {provenance['pairs']} pairs, train MSE {provenance['train_mse']:.4e}, "
                 f"pair-split test MSE {provenance['test_mse']:.4e} (paper: 2.1445e-03 / 2.2745e-03)"
                 + (f", held-out trajectories ({held['trajectories']}) MSE {held['mse']:.4e}" if held else "")
                 + f", data sha256 {provenance['data_sha256'][:12]}…, {provenance['wall_seconds']:.0f} s\n")
    return EXIT_OK


def _cmd_certify(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.certify import certify
    from btlang.emit import to_bt, to_yaml
    from btlang.loader import detect_format
    from btlang.spec import load_spec

    spec = load_spec(args.spec)
    found = certify(spec, args.leaf, seed=args.seed, start=args.start, exits=args.exits)
    for a in found.attempts:
        r = a.result
        where = f"; fails at {_state_text(r.counterexample)}" if r.counterexample else ""
        tau = f", τ = {r.extra['tau']:.4g} s" if "tau" in r.extra else ""
        stdout.write(f"  {r.verdict.value:<8} {a.form} = {a.value}{tau}: {r.method}{where}\n")
    fmt = "bt" if detect_format(Path(args.spec)) == "bt" else "yaml"
    eq = ", ".join(f"{k}={v:.4g}" for k, v in found.equilibrium.items())
    best = found.best
    if best is None:
        if found.hopeless:
            hint = ("the leaf alone leaves B: certify the weaker contract with --exits (reach S or leave B), or "
                    "choose a B that is invariant" if "invariant" in found.hopeless
                    else "choose a B that does not meet the leaf's failure region")
            stdout.write(f"no certificate can prove this contract for leaf {args.leaf}: {found.hopeless} is "
                         f"refuted ({found.seconds:.1f} s); {hint}\n")
        else:
            stdout.write(f"no candidate proved for leaf {args.leaf} (equilibrium {eq}; {found.seconds:.1f} s): "
                         "write the certificate by hand, or a smaller B\n")
        return EXIT_FAILED
    stdout.write(f"proved for leaf {args.leaf}: τ ≤ {best.result.extra['tau']:.4g} s (equilibrium {eq}; "
                 f"{found.seconds:.1f} s). Add to the leaf:\n  {found.clause(fmt)}\n")
    if args.out:
        doc = _with_contract(spec.source.document, args.leaf, found)
        text = to_bt(doc) if fmt == "bt" else to_yaml(doc)
        _write_output(text, args.out, stdout)
        stdout.write(f"wrote {args.out} (the spec with the contract; `btlang check` verifies it)\n")
    return EXIT_OK


def _state_text(point: dict[str, Any] | None) -> str:
    return ", ".join(f"{k}={float(v):.4g}" for k, v in (point or {}).items())


def _with_contract(doc: Any, leaf: str, found: Any) -> Any:
    """The document with ``leaf``'s fts contract replaced by the certified one."""
    from btlang.document import FtsContract
    from btlang.printer import to_source

    best = found.best
    old = None

    def rebuild(node: Any) -> Any:
        nonlocal old
        for attr in ("sequence", "fallback"):
            if hasattr(node, attr):
                return node.model_copy(update={attr: tuple(rebuild(c) for c in getattr(node, attr))})
        if getattr(node, "action", None) == leaf:
            old = node.fts
            contract = FtsContract.model_validate({
                "from": found.start_text, "certificate": to_source(best.certificate),
                best.form: to_source(best.value),
                "safe": bool(old and old.safe) and not found.exits,
                "safeguarding": bool(old and old.safeguarding) and not found.exits, "exits": found.exits})
            return node.model_copy(update={"fts": contract})
        return node

    return doc.model_copy(update={"tree": rebuild(doc.tree)})


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="btlang", description="Continuous-time behavior trees with guarantees.")
    p.add_argument("--version", action="version", version=f"btlang {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    fmt = sub.add_parser("fmt", help="convert a spec between YAML and .bt")
    fmt.add_argument("spec")
    fmt.add_argument("--to", choices=["bt", "yaml"], required=True)
    fmt.add_argument("-o", "--out", help="write here instead of standard output")
    fmt.set_defaults(run=_cmd_fmt)

    schema = sub.add_parser("schema", help="print the JSON Schema of the YAML format")
    schema.add_argument("-o", "--out")
    schema.set_defaults(run=_cmd_schema)

    regions = sub.add_parser("regions", help="influence regions, pathways and operating regions")
    regions.add_argument("spec")
    regions.add_argument("--format", choices=["text", "latex", "json"], default="text")
    level = regions.add_mutually_exclusive_group()
    level.add_argument("--abstract", dest="level", action="store_const", const="abstract",
                       help="in terms of named regions and leaf atoms (default)")
    level.add_argument("--concrete", dest="level", action="store_const", const="concrete",
                       help="as predicates over the state")
    level.add_argument("--metadata", dest="level", action="store_const", const="metadata",
                       help="in terms of each leaf's R_i, S_i, F_i, before simplification")
    regions.set_defaults(level="abstract")
    regions.add_argument("-o", "--out")
    regions.set_defaults(run=_cmd_regions)

    export = sub.add_parser("export", help="the tree for another runtime (BehaviorTree.CPP v4 XML, for Groot2 too)")
    export.add_argument("spec")
    export.add_argument("--to", choices=["btcpp"], required=True)
    export.add_argument("-o", "--out")
    export.set_defaults(run=_cmd_export)

    imp = sub.add_parser("import", help="a BehaviorTree.CPP v4 XML file as a btlang spec skeleton")
    imp.add_argument("xml")
    imp.add_argument("--regions", help="sidecar YAML: system, regions, controllers, guarantees and, under "
                                       "leaves:, each leaf's success/failure/controller")
    imp.add_argument("-o", "--out")
    imp.set_defaults(run=_cmd_import)

    graph = sub.add_parser("graph", help="the tree as Graphviz DOT or Mermaid")
    graph.add_argument("spec")
    graph.add_argument("--format", choices=["dot", "mermaid"], default="dot")
    graph.add_argument("-o", "--out")
    graph.set_defaults(run=_cmd_graph)
    chk = sub.add_parser("check", help="establish the paper's assumptions and theorems for a spec")
    chk.add_argument("spec")
    chk.add_argument("--format", choices=["text", "json"], default="text")
    chk.add_argument("--samples", type=_count_in(1, MAX_SAMPLES),
                     help="samples/simulations for tested checks (default: the spec's)")
    chk.add_argument("--seed", type=_count_in(0, MAX_SEED), default=0)
    chk.add_argument("--validated", action="store_true",
                     help="also try to prove the tested reach claims by validated integration (slower)")
    chk.add_argument("--workers", type=_count_in(1, 1024),
                     help="local worker processes for the tested checks' simulations (default: one per core, "
                          "when --samples makes several pieces of --chunk-size starts)")
    chk.add_argument("--scheduler", help="run the tested checks' simulations on Dask: tcp://HOST:PORT, or local:N")
    chk.add_argument("--chunk-size", type=_count_in(1, MAX_SAMPLES), default=10_000,
                     help="starts per piece of a tested check (default 10 000)")
    chk.add_argument("-o", "--out")
    chk.set_defaults(run=_cmd_check)

    sim = sub.add_parser("simulate", help="execute the tree on the plant (single run or Monte Carlo)")
    sim.add_argument("spec")
    sim.add_argument("--x0", help="start state, e.g. 'theta=pi' (other states 0; default: the safety equilibrium)")
    sim.add_argument("--t-max", type=_finite_in(0.0, MAX_T), default=150.0, help=f"simulated time (s, at most {MAX_T:g})")
    sim.add_argument("--dt", type=_finite_in(MIN_DT, MAX_DT, strict_lo=False), default=0.01,
                     help=f"BT tick period and RK4 step (zero-order hold; {MIN_DT:g} to {MAX_DT:g} s)")
    sim.add_argument("--integrator", choices=["rk4", "events"], default="rk4",
                     help="rk4: fixed step with a zero-order hold at the tick (how BTs run on robots, the "
                          "default); events: continuous control, switches located by solve_ivp events "
                          "(single runs; --dt is then the trace's sampling period)")
    sim.add_argument("--samples", type=_count_in(1, MAX_SAMPLES), help="Monte Carlo: number of random starts")
    sim.add_argument("--backend", choices=["numpy", "numba"], default="numpy",
                     help="how the batch is computed: numpy (default) or numba, compiled per-state loops "
                          "(the fast extra: pip install 'btlang[fast]'; ~3 s to compile, then 1.2-3x faster)")
    sim.add_argument("--starts", help="Monte Carlo: a region to draw starts from (default: outside O)")
    sim.add_argument("--compare", action="store_true", help="also run each controller alone from the same starts")
    sim.add_argument("--only", help="single run: drive the plant with this controller alone (no tree)")
    sim.add_argument("--seed", type=_count_in(0, MAX_SEED), default=0)
    sim.add_argument("--check-samples", type=_count_in(1, MAX_SAMPLES), default=40,
                     help="samples for the checks run first")
    sim.add_argument("--force", action="store_true", help="simulate even if a check is refuted")
    sim.add_argument("--trace", help="write the trace (.csv, .npz or .json)")
    sim.add_argument("--plot", help="write a figure (.png; needs the plot extra)")
    sim.add_argument("--format", choices=["text", "json"], default="text")
    sim.add_argument("--quiet", action="store_true", help="no progress output")
    sim.add_argument("--workers", type=_count_in(1, 1024),
                     help="Monte Carlo: local worker processes (default: one per core, when there are several "
                          "chunks of 10 000 starts)")
    sim.add_argument("--scheduler", help="Monte Carlo on Dask: tcp://HOST:PORT, or local:N for a local cluster")
    sim.add_argument("--campaign", metavar="DIR",
                     help="Monte Carlo: keep a manifest and each finished chunk in DIR; the same command again "
                          "skips the finished chunks (resume), `btlang report DIR` summarizes the files")
    sim.add_argument("--chunk-size", type=_count_in(1, MAX_SAMPLES), default=10_000,
                     help="Monte Carlo: starts per chunk (default 10 000; it fixes the chunks' seeds, so a "
                          "different size draws different starts)")
    sim.add_argument("-o", "--out")
    sim.set_defaults(run=_cmd_simulate)

    rep = sub.add_parser("report", help="summarize a campaign folder (simulate --campaign DIR) from its files")
    rep.add_argument("campaign", metavar="DIR")
    rep.add_argument("--format", choices=["text", "json"], default="text")
    rep.add_argument("--plot", help="write the campaign's figures (.png; needs the plot extra)")
    rep.add_argument("-o", "--out")
    rep.set_defaults(run=_cmd_report)

    cert = sub.add_parser("certify", help="synthesize a ranking certificate for a leaf, verified as check does")
    cert.add_argument("spec")
    cert.add_argument("--leaf", required=True, help="the action to certify")
    cert.add_argument("--from", dest="start", help="a region name: the start set B (default: the leaf's fts B, "
                      "else the tree's start set)")
    cert.add_argument("--exits", action="store_true",
                      help="certify the weaker contract: reaches its success region or leaves B (B need not be "
                           "invariant; what a preempted leaf's turn needs)")
    cert.add_argument("--seed", type=_count_in(0, MAX_SEED), default=0)
    cert.add_argument("-o", "--out", help="write a copy of the spec with the contract")
    cert.set_defaults(run=_cmd_certify)

    train = sub.add_parser("train", help="train a spec's mlp controller from optimal trajectories")
    train.add_argument("spec")
    train.add_argument("--controller", help="which mlp controller (default: the first)")
    train.add_argument("--quick", action="store_true", help="a few trajectories and iterations (smoke run)")
    train.add_argument("--trajectories", type=int, help="optimal trajectories to generate (default 348)")
    train.add_argument("--iterations", type=int, help="Adam iterations (default 354918, the paper's)")
    train.add_argument("--seed", type=_count_in(0, MAX_SEED), default=0)
    train.add_argument("--workers", type=_count_in(1, 1024), default=2, help="local processes for the walks")
    train.add_argument("--walks", type=_count_in(1, 10_000), default=2,
                       help="seeded random walks the trajectories are split over (default 2; the data depend on "
                            "it and the seed, not on the workers; more walks keep a cluster busy)")
    train.add_argument("--scheduler", help="run the walks on Dask: tcp://HOST:PORT, or local:N for a local cluster")
    train.add_argument("--out", help="weights file (default: the path the spec names)")
    train.add_argument("--data", help="dataset .npz: reused if it exists, written otherwise")
    train.add_argument("--lr-decay", action="store_true",
                       help="cosine decay of the learning rate to 1e-5 (default: constant 1e-3, the paper's)")
    train.add_argument("--mirror", action="store_true",
                       help="add the mirror image of every pair, (x, u) -> (-x, -u) (default: the pairs as "
                            "generated, as in the paper)")
    train.add_argument("--evaluate", type=_count_in(1, 2000), metavar="N",
                       help="do not train: measure the spec's weights on N fresh optimal trajectories from "
                            "--seed (a seed other than the training's) and record it in the provenance file")
    train.add_argument("--closed-loop", type=_count_in(0, 100_000), default=None, metavar="N",
                       help="after training, run the controller alone and in the tree from N fixed starts near "
                            "downright and in B1, recorded in the provenance (default 200; 10 with --quick; 0: skip)")
    train.add_argument("--dagger", type=_count_in(0, 100), default=0, metavar="R",
                       help="after behavioral cloning, R rounds of DAgger: run the network in closed loop, label "
                            "the states it visits by new optimal solves, retrain; the best round by the closed-loop "
                            "measures is kept (needs the spec's guarantees: unsafe, goal)")
    train.add_argument("--dagger-labels", type=_count_in(1, 100_000), default=None, metavar="N",
                       help="states labelled per DAgger round (default 400; --quick 8)")
    train.add_argument("--dagger-iterations", type=_count_in(1, 10_000_000), default=None, metavar="N",
                       help="Adam iterations per DAgger round, from the current weights (default 60000; --quick 50)")
    train.add_argument("--dagger-tree-only", action="store_true",
                       help="label only the states the network visits inside the tree, not alone from B1 "
                            "(faster rounds; the network then loses the controller-alone rates)")
    train.add_argument("--split", choices=["trajectories", "pairs"], default="trajectories",
                       help="trajectories (default): hold out 10 %% of the trajectories whole, then the paper's "
                            "90/10 of the remaining pairs, and report both; pairs: the paper's split alone")
    train.add_argument("--quiet", action="store_true")
    train.set_defaults(run=_cmd_train)
    return p


def main(argv: Sequence[str] | None = None, stdout: TextIO | None = None,
         stderr: TextIO | None = None) -> int:
    out = stdout or sys.stdout
    err = stderr or sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_INVALID
    args.stderr = err
    try:
        code: int = args.run(args, out)
        return code
    except BtlangError as exc:
        err.write(exc.format() + "\n")
        return EXIT_INVALID
    except RecursionError:
        err.write("btlang: error: the spec is nested too deeply to process\n")
        return EXIT_INVALID
    except OSError as exc:  # an output path that cannot be written, say
        err.write(f"btlang: error: {exc.strerror or exc}: {exc.filename or ''}\n")
        return EXIT_INVALID
    except KeyboardInterrupt:  # Ctrl-C: what was written stays whole (atomic writes), nothing else
        err.write("btlang: interrupted\n")
        return EXIT_INTERRUPTED


def run() -> int:
    """The program's entry point (the ``btlang`` script and ``python -m btlang``): :func:`main`, with
    the cycle collector tuned for a short-lived process that builds many sympy objects.

    * Collected less often (:data:`GC_THRESHOLDS`, as mypy and others do): the collections walk
      every region built so far, of which little is ever cyclic garbage.
    * The heap frozen on the way out: everything the command built dies with the process, but
      the interpreter's shutdown would still walk it all with the collector. ``atexit``
      handlers, flushing and the exit code are unchanged.

    ``benchmarks/bench_regions.py`` prints ``btlang regions`` on a 1 000-node tree both ways:
    1.22 s against 1.86 s, of which collection 0.08 against 0.23 s and shutdown 0.04 against
    0.50 s (one run). Not done in :func:`main`, which tests and library users call many times in
    one process, where frozen garbage would stay."""
    gc.set_threshold(*GC_THRESHOLDS)
    code = main()
    gc.freeze()
    return code


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(run())
