"""``btlang simulate`` (one run, or a Monte Carlo campaign with its figures and folder) and
``btlang report`` (a campaign folder summarized from its files).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any, TextIO

from btlang.errors import BtlangError
from btlang.output import check_output_path, json_document, write_output
from btlang.cli.status import stage_progress
from btlang.sim.figures import campaign_figures, phase_path, trajectory_figures, write_trace
from btlang.cli.arguments import (EXIT_FAILED, EXIT_OK, MAX_STATE_STEPS, MAX_STEPS, PLOT_SUFFIXES, TRACE_SUFFIXES,
                                  parse_x0)


def check_simulate_outputs(args: argparse.Namespace) -> None:
    """Every output of a run is checked before the run: a bad one costs nothing and writes nothing."""
    if (args.trace or args.plot) and args.samples:
        raise BtlangError("--trace and --plot record one run: drop --samples, or drop them (a campaign's "
                          "figures: simulate --campaign DIR, then btlang report DIR --plot FILE)")
    if args.campaign and not args.samples:
        raise BtlangError("--campaign DIR keeps a Monte Carlo campaign: give --samples N")
    if args.trace:
        if Path(args.trace).suffix not in TRACE_SUFFIXES:
            raise BtlangError(f"--trace {args.trace}: give a file ending in {', '.join(TRACE_SUFFIXES)}")
        check_output_path(args.trace, "--trace")
    if args.plot:
        if Path(args.plot).suffix not in PLOT_SUFFIXES:
            raise BtlangError(f"--plot {args.plot}: give a file ending in {', '.join(PLOT_SUFFIXES)}")
        check_output_path(args.plot, "--plot")
        check_output_path(str(phase_path(Path(args.plot))), "--plot")
    if (args.btlog or args.groot2) and (args.samples or args.only or args.integrator == "events"):
        raise BtlangError("--btlog and --groot2 watch BT.CPP ticking the tree in one run: drop --samples, --only "
                          "and --integrator events")
    if args.btlog:
        if Path(args.btlog).suffix != ".btlog":
            raise BtlangError(f"--btlog {args.btlog}: give a file ending in .btlog (Groot2 opens those)")
        check_output_path(args.btlog, "--btlog")
    if args.out:
        check_output_path(args.out)
    outputs = [p for p in (args.trace, args.plot, args.out, args.btlog) if p]
    if len({str(Path(p).resolve()) for p in outputs}) < len(outputs):
        raise BtlangError("--trace, --plot, --btlog and -o name the same file: give each its own")


def cmd_simulate(args: argparse.Namespace, stdout: TextIO) -> int:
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
    check_simulate_outputs(args)
    if args.campaign is not None and not args.campaign.strip():
        raise BtlangError("--campaign: give a folder, e.g. --campaign runs/pendulum")
    steps = args.t_max / args.dt
    if steps > MAX_STEPS or (args.samples or 1) * steps > MAX_STATE_STEPS:
        raise BtlangError(f"--t-max {args.t_max:g} at --dt {args.dt:g} is {steps:.3g} steps per run"
                          + (f", {args.samples * steps:.3g} state-steps for {args.samples} starts" if args.samples else "")
                          + f": more than btlang runs ({MAX_STEPS:.0e} steps per run, {MAX_STATE_STEPS:.0e} "
                          "state-steps); shorten --t-max, lengthen --dt or use fewer --samples")

    from btlang import api
    from btlang.check import Checker
    from btlang.sim.simulate import Simulator

    spec = api.load(args.spec)
    if args.integrator == "events" and spec.period is not None:
        raise BtlangError(f"--integrator events integrates the continuous-time loop, and this spec ticks every "
                          f"{spec.period:g} s: drop --integrator events (the sampled loop runs RK4 steps of at "
                          "most --dt between ticks)")
    # Names the run needs, before the checks run: a typo costs nothing.
    if args.only is not None and args.only not in spec.controllers:
        raise BtlangError(f"--only: no controller named '{args.only}'; the spec has "
                          + ", ".join(spec.controllers))
    if args.starts and args.starts not in spec.regions:
        raise BtlangError(f"--starts {args.starts}: no region of that name; the spec has "
                          + (", ".join(spec.regions) or "no regions"))
    if args.x0:
        parse_x0(args.x0, spec)
    # On a terminal, a status line while the safety checks (and a single run) take their seconds.
    status = None if args.quiet or args.format == "json" else stage_progress(args.stderr, "simulate")
    if status is not None:
        status("the tree's regions")
    compiled = api.regions_of(spec)
    # Only the checks a run needs: a refuted safety check stops it. Convergence is btlang check's.
    try:
        report = api.verify_safety(spec, args.check_samples, args.seed, compiled=compiled, progress=status)
    finally:
        if status is not None:
            status(None)
    checker = Checker(spec, compiled, seed=args.seed, samples=args.check_samples)  # the campaign's start sampler
    # Only a refuted *safety* check stops a run: the tree may then enter O. Safety that is not
    # proved (unknown, or resting on an assumption) labels the output.
    refuted = report.refuted_safety
    label = ""
    if refuted:
        if not args.force:
            args.stderr.write(f"btlang: {len(refuted)} safety check(s) refuted (e.g. {refuted[0].title}); "
                             "run `btlang check` to see them, or pass --force to simulate anyway\n")
            return EXIT_FAILED
        label = "GUARANTEES DO NOT HOLD: "
    elif not report.holds:
        label = "SAFETY NOT PROVED: "
    if args.samples:  # each chunk's process builds its own simulator
        return monte_carlo(args, stdout, spec, checker, report, label)
    if status is not None:
        status("simulating the run")
    try:
        return single_run(args, stdout, spec, Simulator(compiled, backend=args.backend), label)
    finally:
        if status is not None:
            status(None)


def campaign_executor(args: argparse.Namespace, chunks: int) -> Any:
    """The executor the campaign's chunks run on: here (one chunk, or --workers 1), a local process
    pool (--workers N, default: one per core), or Dask (--scheduler tcp://HOST:PORT or local:N)."""
    if args.scheduler:
        from btlang.sim.campaign import DaskExecutor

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


def monte_carlo(args: argparse.Namespace, stdout: TextIO, spec, checker, report, label: str) -> int:  # type: ignore[no-untyped-def]
    from btlang.sim.campaign import combine, execute, plan, summarize
    from btlang.sim.progress import ChunkProgress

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
        if len(runs) == 1:
            raise BtlangError("--compare runs the data-driven and model-based leaves alone next to the tree, and this "
                              "tree has neither role: name them in guarantees.roles, or drop --compare")
    chunks = plan(args.samples, args.seed, args.chunk_size)
    spec_path = str(Path(args.spec).resolve())
    store = None
    if args.campaign:
        from btlang.sim.campaign_store import CampaignDir, manifest_for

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

    on_terminal = getattr(args.stderr, "isatty", lambda: False)()
    logged: set[tuple[str, int]] = set()

    def run_progress(run_name: str, fraction: float) -> None:
        if on_terminal:  # one line, rewritten in place
            args.stderr.write(f"\r[simulate] {run_name}: {fraction:4.0%}" + ("\n" if fraction >= 1.0 else ""))
        else:  # a log gets whole lines, one per quarter of the run
            quarter = int(fraction * 4 + 1e-9)
            if (run_name, quarter) in logged:
                return
            logged.add((run_name, quarter))
            args.stderr.write(f"[simulate] {run_name}: {quarter * 25}%\n")
        args.stderr.flush()

    long = args.samples * args.t_max / args.dt > 5e6 and not quiet
    executor = campaign_executor(args, len(chunks) - len(finished))
    interrupted = stopped = False
    try:
        results = execute(executor, spec_path, args.starts, chunks, args.t_max, args.dt, tuple(runs.items()),
                          progress, run_progress if long and len(chunks) == 1 else None, finished,
                          store.save if store is not None else None, backend=args.backend)
    except BaseException as err:
        # Ctrl-C, SIGTERM, or a chunk that cannot be saved: stop the pool now, not after the rest
        # of the campaign has been computed for nothing.
        stopped, interrupted = True, isinstance(err, KeyboardInterrupt)
        raise
    finally:
        if executor is not None:
            shutdown(executor, cancel=stopped)
        if store is not None:
            store.release()
        if interrupted and store is not None:
            saved = sum(store.chunk_file(c.index).is_file() for c in chunks)
            args.stderr.write(f"\nbtlang: interrupted; {saved} of {len(chunks)} chunks are saved in {args.campaign}: "
                             "run the same command again to finish the rest\n")
    summary, lines = summarize(combine(results), runs, args.seed, label, args.starts, args.t_max, args.dt,
                               len(chunks), period=spec.period)
    if store is not None:
        lines.append(f"campaign folder: {args.campaign} (`btlang report {args.campaign}` prints this again)")
    text = json_document("btlang.summary/2", summary) if args.format == "json" else "\n".join(lines) + "\n"
    write_output(text, args.out, stdout)
    return EXIT_OK


def shutdown(executor: Any, cancel: bool) -> None:
    """Stop the pool; on an interrupt or an error, drop the chunks not started and stop the local
    workers' running ones (Dask's executor has no cancel_futures)."""
    if cancel:
        # ProcessPoolExecutor waits for running tasks even with cancel_futures; its worker
        # processes are stopped here instead (the chunks they held were not saved: they rerun).
        for process in list(getattr(executor, "_processes", {}).values()):
            process.terminate()
    try:
        executor.shutdown(wait=True, cancel_futures=cancel)
    except TypeError:
        executor.shutdown(wait=True)


def _manifest_period(manifest: dict[str, Any]) -> float | None:
    """The campaign's tick period from its manifest (a file anyone can edit): None, or a positive
    finite number; anything else is a damaged manifest."""
    period = manifest.get("period")
    if period is None:
        return None
    if isinstance(period, bool) or not isinstance(period, int | float) or not math.isfinite(period) or period <= 0:
        raise BtlangError(f"{manifest.get('spec', 'the campaign')}: damaged manifest: its period is not a positive "
                          "number of seconds or null")
    return float(period)


def cmd_report(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.sim.campaign import combine, summarize
    from btlang.sim.campaign_store import CampaignDir

    root = Path(args.campaign)
    if not root.is_dir():
        raise BtlangError(f"{args.campaign}: not a campaign folder (`btlang simulate SPEC --samples N --campaign "
                          "DIR` makes one)")
    if args.plot:
        if Path(args.plot).suffix not in PLOT_SUFFIXES:
            raise BtlangError(f"--plot {args.plot}: give a file ending in {', '.join(PLOT_SUFFIXES)}")
        check_output_path(args.plot, "--plot")
    if args.out:
        check_output_path(args.out)
    store = CampaignDir(root, CampaignDir.read_manifest(root))
    m = store.manifest
    chunks = store.chunks
    loaded = {c.index: store.load(c) for c in chunks}
    results = [r for r in loaded.values() if r is not None]
    damaged = [store.chunk_file(i).name for i, r in loaded.items() if r is None and store.chunk_file(i).exists()]
    if not results:
        raise BtlangError(f"{args.campaign}: none of its {len(chunks)} chunks has finished yet"
                          + (f" ({len(damaged)} chunk files are damaged)" if damaged else ""))
    complete = len(results) == len(chunks)
    partial = "" if complete else f"PARTIAL ({len(results)} of {len(chunks)} chunks finished): "
    runs = {name: only for name, only in m["runs"]}
    merged = combine(results)
    # The manifest is a file anyone can edit: its label and names reach the terminal only printable.
    label = _printable(str(m.get("label", "")))
    runs = {_printable(str(name)): only for name, only in runs.items()}
    merged = {_printable(str(name)): arrays for name, arrays in merged.items()}
    starts = None if m["starts"] is None else _printable(str(m["starts"]))
    summary, lines = summarize(merged, runs, m["seed"], label, starts, m["t_max"], m["dt"],
                               len(chunks), partial, period=_manifest_period(m))
    summary["complete"] = complete
    summary["spec"], summary["spec_sha256"] = m["spec"], m["spec_sha256"]
    lines.append(f"spec {m['spec']} (sha256 {m['spec_sha256'][:12]}…), btlang {m['versions']['btlang']}")
    if damaged:
        lines.append(f"damaged, not counted: {', '.join(damaged[:5])}{' …' if len(damaged) > 5 else ''} (the campaign's "
                     "command recomputes them)")
        summary["damaged_chunks"] = damaged
    if not complete:
        lines.append("run the campaign's command again to finish it (finished chunks are kept)")
    figures = campaign_figures(Path(args.plot), merged, runs, summary, m) if args.plot else []
    for path, data in figures:
        write_output(data, str(path), stdout, "--plot")
    if figures:
        lines.append(f"figures written to {', '.join(str(p) for p, _ in figures)}")
    text = json_document("btlang.summary/2", summary) if args.format == "json" else "\n".join(lines) + "\n"
    write_output(text, args.out, stdout)
    return EXIT_OK if complete else EXIT_FAILED


def single_run(args: argparse.Namespace, stdout: TextIO, spec, sim, label: str) -> int:  # type: ignore[no-untyped-def]
    import numpy as np

    names = list(spec.states)
    x0 = np.array([parse_x0(args.x0, spec)]) if args.x0 else None
    start_note = ""
    if x0 is None:
        g = spec.guarantees
        x0 = np.array([[float(g.safety_equilibrium.get(n, 0)) if g and g.safety_equilibrium else 0.0 for n in names]])
        if g is not None and g.unsafe is not None and _in_region(spec, spec.regions[g.unsafe], x0[0]):
            # The default start must not be a state the tree is not claimed to handle: one of B₀.
            from btlang.check import Checker

            where = g.start if g.start is not None else ~spec.regions[g.unsafe]
            drawn = Checker(spec, samples=40).sample(where, 1, args.seed)
            if len(drawn) == 0:
                raise BtlangError("give --x0: the default start is in O and no state of the start set was found")
            x0 = drawn[:1]
            start_note = "  start: a state of the start set B₀ (the default start lies in O; give --x0 to choose)"
    if args.only is not None and args.only not in spec.controllers:
        raise BtlangError(f"--only: no controller named '{args.only}'")
    if args.integrator == "events":
        from btlang.sim.events import run_events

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
    escaped = bool(np.isfinite(res.escape_time[0]))
    if escaped:
        lines.insert(3, f"  escaped: by t = {res.escape_time[0]:.4g} s the state left every float bound within one "
                        "step (a finite escape time, or a singularity of the dynamics); the run stops there")
    if start_note:
        lines.insert(1, start_note)
    if spec.period is not None:
        from btlang.sim.simulate import substeps

        n, step = substeps(spec.period, args.dt)
        lines.insert(1, f"  sampled loop: the tree ticks every {spec.period:g} s and holds each input until the next "
                        f"tick ({n} RK4 step{'s' if n > 1 else ''} of {step:.4g} s per tick)")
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
        write_output(data, str(path), stdout, "--plot")
    if figures:
        lines.append(f"  figures written to {', '.join(str(p) for p, _ in figures)}")
    if args.btlog or args.groot2:
        lines += btcpp_alongside(args, spec, x0[0], res.final[0])
    summary = {"label": label.strip(), "period": spec.period, "x0": dict(zip(names, x0[0].tolist())),
               "reached_goal": bool(reached),
               "time_to_goal": float(res.time_to_goal[0]) if reached else None,
               "entered_unsafe": bool(res.entered_unsafe[0]), "switches": int(res.switches[0]),
               "escape_time": float(res.escape_time[0]) if escaped else None,
               "smallest_margin_to_unsafe": float(res.min_margin[0]) if np.isfinite(res.min_margin[0]) else None,
               "final_cost": {n: float(res.final[0, j]) for j, (n, st) in enumerate(spec.states.items()) if st.cost},
               "time_per_leaf": {n: float(t[0]) for n, t in res.leaf_time.items()},
               "max_abs": {n: float(v[0]) for n, v in res.max_abs.items()},
               "final": dict(zip(names, res.final[0].tolist()))}
    text = json_document("btlang.simulate/2", summary) if args.format == "json" else "\n".join(lines) + "\n"
    write_output(text, args.out, stdout)
    return EXIT_OK


def btcpp_alongside(args: argparse.Namespace, spec, x0, final) -> list[str]:  # type: ignore[no-untyped-def]
    """The same run with BT.CPP ticking the exported tree, logged (--btlog) or served to Groot2
    (--groot2, in real time); what it reports, including whether it ended where btlang's did."""
    import numpy as np

    from btlang.interop.runtime.btcpp import run_monitored

    if args.groot2:
        args.stderr.write(f"btlang: Groot2 can connect to localhost:{args.groot2} (the run takes {args.t_max:g} s of "
                          "wall clock)\n")
    trajectory = run_monitored(spec, x0, args.t_max, args.dt, args.btlog, args.groot2)
    names = {leaf.id: leaf.name for leaf in spec.leaves}
    last = names[int(trajectory.leaf[-1])] if len(trajectory.leaf) else "—"
    same = trajectory.final is not None and bool(np.allclose(trajectory.final, final, rtol=1e-9, atol=1e-9))
    lines = [f"  BT.CPP ticked the exported tree alongside: {len(trajectory.t)} ticks, last active leaf {last}; "
             f"same final state as btlang's run: {'yes' if same else 'NO'}"]
    if args.btlog:
        lines.append(f"  BT.CPP's log written to {args.btlog} (open it in Groot2 to replay the run)")
    return lines


def _printable(text: str, limit: int = 200) -> str:
    """``text`` with control characters (escape sequences, newlines) shown escaped, and cut short."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text[:limit])


def _in_region(spec: Any, predicate: Any, x: Any) -> bool:
    """Is the state ``x`` in the region ``predicate`` (evaluated as the simulator does)?"""
    import numpy as np

    from btlang.regions.dispatch import vectorize_predicate

    value = vectorize_predicate(spec.state_symbols, predicate)(*np.asarray(x, dtype=float))
    return bool(np.asarray(value))
