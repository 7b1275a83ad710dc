"""The program: the parser of every command, :func:`main` (what tests and programs that embed
btlang call) and :func:`run` (the ``btlang`` script and ``python -m btlang``).
"""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
from collections.abc import Sequence
from typing import TextIO

from btlang.version import __version__
from btlang.errors import BtlangError
from btlang.lang.names import MAX_CONSTANT_BITS
from btlang.cli.arguments import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, EXIT_TERMINATED, MAX_DT, MAX_SAMPLES,
                                  MAX_SEED, MAX_T, MIN_DT, PLOT_SUFFIXES, Parser, count_in, finite_in)
from btlang.cli.certify import cmd_certify
from btlang.cli.check import cmd_check
from btlang.cli.convert import cmd_export, cmd_fmt, cmd_import, cmd_schema
from btlang.cli.show import cmd_graph, cmd_regions
from btlang.cli.simulate import cmd_report, cmd_simulate
from btlang.cli.train import cmd_train


PRINTED_DIGITS_LIMIT = 4 * MAX_CONSTANT_BITS * 30103 // 100_000  # four of the largest constants a spec may declare
SPEC_HELP = "the spec: a .yaml or .bt file"
OUT_HELP = "write the output here instead of standard output (a new or regular file, never through a symlink)"
FORMAT_HELP = "text for people (default) or json for programs"
SEED_HELP = "seed of every random draw, so a run can be repeated exactly (default 0)"
PLOT_FORMATS = ", ".join(PLOT_SUFFIXES)
EXIT_CODES = f"""exit codes:
  {EXIT_OK}    done; for check: every guarantee holds (proved or tested, nothing resting on an assumption)
  {EXIT_FAILED}    check: a guarantee is refuted, unknown or rests on an undischarged assumption;
       simulate: a safety check is refuted and --force is not given (nothing runs); otherwise 0
       whatever the runs show (the output reports them);
       report: the campaign is unfinished; certify: no certificate was proved
  {EXIT_INVALID}    invalid input: a spec, option or file with a located message, nothing written
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C); finished campaign chunks are kept
  {EXIT_TERMINATED}  terminated (SIGTERM), as for Ctrl-C

shell completion: pip install 'btlang[completion]', then eval "$(register-python-argcomplete btlang)"
"""

# The cycle collector's thresholds for the program (see run()): collections about 70x rarer.
GC_THRESHOLDS = (50_000, 20, 20)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="btlang", description="Continuous-time behavior trees with guarantees.", epilog=EXIT_CODES,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"btlang {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)

    fmt = sub.add_parser("fmt", help="convert a spec between YAML and .bt")
    fmt.add_argument("spec", help=SPEC_HELP)
    fmt.add_argument("--to", choices=["bt", "yaml"], required=True, help="the format to write")
    fmt.add_argument("-o", "--out", help=OUT_HELP + " (never the spec itself)")
    fmt.set_defaults(run=cmd_fmt)

    schema = sub.add_parser("schema", help="print the JSON Schema of the YAML format")
    schema.add_argument("-o", "--out", help=OUT_HELP)
    schema.set_defaults(run=cmd_schema)

    regions = sub.add_parser("regions", help="influence regions, pathways and operating regions")
    regions.add_argument("spec", help=SPEC_HELP)
    regions.add_argument("--format", choices=["text", "latex", "json"], default="text",
                         help="text (default), latex, or json for programs")
    level = regions.add_mutually_exclusive_group()
    level.add_argument("--abstract", dest="level", action="store_const", const="abstract",
                       help="in terms of named regions and leaf atoms (default)")
    level.add_argument("--concrete", dest="level", action="store_const", const="concrete",
                       help="as predicates over the state")
    level.add_argument("--metadata", dest="level", action="store_const", const="metadata",
                       help="in terms of each leaf's R_i, S_i, F_i, before simplification")
    regions.set_defaults(level="abstract")
    regions.add_argument("-o", "--out", help=OUT_HELP)
    regions.set_defaults(run=cmd_regions)

    export = sub.add_parser("export", help="the tree for another runtime (BehaviorTree.CPP v4 XML, for Groot2 too)")
    export.add_argument("spec", help=SPEC_HELP)
    export.add_argument("--to", choices=["btcpp"], required=True, help="the runtime: btcpp (BehaviorTree.CPP v4 XML)")
    export.add_argument("--latch", choices=["host", "tree"], default="host",
                        help="who latches the switching bits before each tick: the loop that ticks the tree "
                             "(host, the default; the file says how) or the tree itself (tree: BT.CPP's RunOnce, "
                             "Script and ScriptCondition nodes, and two condition nodes per bit)")
    export.add_argument("--ports", action="store_true",
                        help="wire every node's ports to the blackboard entries of their names as attributes "
                             "(y=\"{y}\"): BT.CPP then loads the file only where the nodes declare those ports")
    export.add_argument("-o", "--out", help=OUT_HELP)
    export.set_defaults(run=cmd_export)

    imp = sub.add_parser("import", help="a BehaviorTree.CPP v4 XML file as a btlang spec skeleton")
    imp.add_argument("xml", help="the BehaviorTree.CPP v4 XML file")
    imp.add_argument("--regions", help="sidecar YAML: system, regions, controllers, guarantees and, under "
                                       "leaves:, each leaf's success/failure/controller")
    imp.add_argument("--partial", action="store_true",
                     help="when the tree has nodes btlang refuses, import its largest part that translates exactly, "
                          "and list what was left out (located, with why) at the top of the spec")
    imp.add_argument("--tree", metavar="ID", help="the BehaviorTree to import (default: the file's "
                                                  "main_tree_to_execute; needed when a file has several trees and "
                                                  "names none)")
    imp.add_argument("-o", "--out", help=OUT_HELP)
    imp.set_defaults(run=cmd_import)

    graph = sub.add_parser("graph", help="the tree as Graphviz DOT or Mermaid")
    graph.add_argument("spec", help=SPEC_HELP)
    graph.add_argument("--format", choices=["dot", "mermaid"], default="dot", help="Graphviz dot (default) or Mermaid")
    graph.add_argument("-o", "--out", help=OUT_HELP)
    graph.set_defaults(run=cmd_graph)
    chk = sub.add_parser("check", help="establish the paper's assumptions and theorems for a spec")
    chk.add_argument("spec", help=SPEC_HELP)
    chk.add_argument("--format", choices=["text", "json"], default="text", help=FORMAT_HELP)
    chk.add_argument("--samples", type=count_in(1, MAX_SAMPLES),
                     help="samples/simulations for tested checks (default: the spec's)")
    chk.add_argument("--seed", type=count_in(0, MAX_SEED), default=0, help=SEED_HELP)
    chk.add_argument("--validated", action="store_true",
                     help="also try to prove the tested reach claims by validated integration (slower)")
    chk.add_argument("--workers", type=count_in(1, 1024),
                     help="local worker processes for the tested checks' simulations (default: one per core, "
                          "when --samples makes several pieces of --chunk-size starts)")
    chk.add_argument("--scheduler", help="run the tested checks' simulations on Dask: tcp://HOST:PORT, or local:N")
    chk.add_argument("--chunk-size", type=count_in(1, MAX_SAMPLES), default=10_000,
                     help="starts per piece of a tested check (default 10 000)")
    chk.add_argument("-o", "--out", help=OUT_HELP)
    chk.set_defaults(run=cmd_check)

    sim = sub.add_parser("simulate", help="execute the tree on the plant (single run or Monte Carlo)",
                         description="Execute the tree on the plant. The tree's safety is checked first: a refuted "
                                     "safety check stops the run unless --force, and safety that is not proved labels "
                                     "the output. Convergence and the other guarantees are btlang check's.")
    sim.add_argument("spec", help=SPEC_HELP)
    sim.add_argument("--x0", help="start state, e.g. 'theta=pi' (other states 0; default: the safety equilibrium, "
                                  "or a state of the start set when that lies in O)")
    sim.add_argument("--t-max", type=finite_in(0.0, MAX_T), default=150.0, help=f"simulated time (s, at most {MAX_T:g})")
    sim.add_argument("--dt", type=finite_in(MIN_DT, MAX_DT, strict_lo=False), default=0.01,
                     help=f"BT tick period and RK4 step (zero-order hold; {MIN_DT:g} to {MAX_DT:g} s)")
    sim.add_argument("--integrator", choices=["rk4", "events"], default="rk4",
                     help="rk4: fixed step with a zero-order hold at the tick (how BTs run on robots, the "
                          "default); events: continuous control, switches located by solve_ivp events "
                          "(single runs; --dt is then the trace's sampling period)")
    sim.add_argument("--samples", type=count_in(1, MAX_SAMPLES), help="Monte Carlo: number of random starts")
    sim.add_argument("--backend", choices=["numpy", "numba"], default="numpy",
                     help="how the batch is computed: numpy (default) or numba, compiled per-state loops "
                          "(the fast extra: pip install 'btlang[fast]'; ~3 s to compile, then 1.2-3x faster)")
    sim.add_argument("--starts", help="Monte Carlo: a region to draw starts from (default: outside O)")
    sim.add_argument("--compare", action="store_true", help="also run each controller alone from the same starts")
    sim.add_argument("--only", help="single run: drive the plant with this controller alone (no tree)")
    sim.add_argument("--seed", type=count_in(0, MAX_SEED), default=0, help=SEED_HELP)
    sim.add_argument("--check-samples", type=count_in(1, MAX_SAMPLES), default=40,
                     help="samples for the safety checks run first (convergence is btlang check's)")
    sim.add_argument("--force", action="store_true", help="simulate even if a check is refuted")
    sim.add_argument("--trace", help="write the trace (.csv, .npz or .json)")
    sim.add_argument("--plot", help=f"write a figure ({PLOT_FORMATS}; needs the plot extra)")
    sim.add_argument("--btlog", metavar="FILE", help="single run: also run it with BehaviorTree.CPP ticking the exported "
                                                      "tree and write BT.CPP's log (.btlog, which Groot2 replays; the "
                                                      "btcpp extra)")
    sim.add_argument("--groot2", type=count_in(1, 65534), metavar="PORT",
                     help="single run: also run it in BehaviorTree.CPP in real time, served to Groot2 on PORT and "
                          "PORT+1 (Groot2's default: 1667; the btcpp extra)")
    sim.add_argument("--format", choices=["text", "json"], default="text", help=FORMAT_HELP)
    sim.add_argument("--quiet", action="store_true", help="no progress output")
    sim.add_argument("--workers", type=count_in(1, 1024),
                     help="Monte Carlo: local worker processes (default: one per core, when there are several "
                          "chunks of 10 000 starts)")
    sim.add_argument("--scheduler", help="Monte Carlo on Dask: tcp://HOST:PORT, or local:N for a local cluster")
    sim.add_argument("--campaign", metavar="DIR",
                     help="Monte Carlo: keep a manifest and each finished chunk in DIR; the same command again "
                          "skips the finished chunks (resume), `btlang report DIR` summarizes the files")
    sim.add_argument("--chunk-size", type=count_in(1, MAX_SAMPLES), default=10_000,
                     help="Monte Carlo: starts per chunk (default 10 000; it fixes the chunks' seeds, so a "
                          "different size draws different starts)")
    sim.add_argument("-o", "--out", help=OUT_HELP)
    sim.set_defaults(run=cmd_simulate)

    rep = sub.add_parser("report", help="summarize a campaign folder (simulate --campaign DIR) from its files")
    rep.add_argument("campaign", metavar="DIR", help="the folder simulate --campaign DIR wrote")
    rep.add_argument("--format", choices=["text", "json"], default="text", help=FORMAT_HELP)
    rep.add_argument("--plot", help=f"write the campaign's figures ({PLOT_FORMATS}; needs the plot extra)")
    rep.add_argument("-o", "--out", help=OUT_HELP)
    rep.set_defaults(run=cmd_report)

    cert = sub.add_parser("certify", help="synthesize a ranking certificate for a leaf, verified as check does")
    cert.add_argument("spec", help=SPEC_HELP)
    cert.add_argument("--leaf", required=True, help="the action to certify")
    cert.add_argument("--from", dest="start", help="a region name: the start set B (default: the leaf's fts B, "
                      "else the tree's start set)")
    cert.add_argument("--exits", action="store_true",
                      help="certify the weaker contract: reaches its success region or leaves B (B need not be "
                           "invariant; what a preempted leaf's turn needs)")
    cert.add_argument("--seed", type=count_in(0, MAX_SEED), default=0, help=SEED_HELP)
    cert.add_argument("-o", "--out", help="write a copy of the spec with the contract")
    cert.set_defaults(run=cmd_certify)

    lsp = sub.add_parser("lsp", help="the language server for editors, over stdio (the lsp extra)")
    lsp.set_defaults(run=cmd_lsp)

    train = sub.add_parser("train", help="train a spec's mlp controller from optimal trajectories")
    train.add_argument("spec", help=SPEC_HELP)
    train.add_argument("--controller", help="which mlp controller (default: the first)")
    train.add_argument("--quick", action="store_true", help="a few trajectories and iterations (smoke run)")
    train.add_argument("--trajectories", type=int, help="optimal trajectories to generate (default 348)")
    train.add_argument("--iterations", type=int, help="Adam iterations (default 354918, the paper's)")
    train.add_argument("--seed", type=count_in(0, MAX_SEED), default=0, help=SEED_HELP)
    train.add_argument("--workers", type=count_in(1, 1024), default=2, help="local processes for the walks")
    train.add_argument("--walks", type=count_in(1, 10_000), default=2,
                       help="seeded random walks the trajectories are split over (default 2; the data depend on "
                            "it and the seed, not on the workers; more walks keep a cluster busy)")
    train.add_argument("--scheduler", help="run the walks on Dask: tcp://HOST:PORT, or local:N for a local cluster")
    train.add_argument("-o", "--out", help="weights file (default: the path the spec names)")
    train.add_argument("--onnx", metavar="FILE", help="also write the trained network as ONNX (the onnx extra)")
    train.add_argument("--data", help="dataset .npz: reused if it exists, written otherwise")
    train.add_argument("--lr-decay", action="store_true",
                       help="cosine decay of the learning rate to 1e-5 (default: constant 1e-3, the paper's)")
    train.add_argument("--mirror", action="store_true",
                       help="add the mirror image of every pair, (x, u) -> (-x, -u) (default: the pairs as "
                            "generated, as in the paper)")
    train.add_argument("--evaluate", type=count_in(1, 2000), metavar="N",
                       help="do not train: measure the spec's weights on N fresh optimal trajectories from "
                            "--seed (a seed other than the training's) and record it in the provenance file")
    train.add_argument("--closed-loop", type=count_in(0, 100_000), default=None, metavar="N",
                       help="after training, run the controller alone and in the tree from N fixed starts near "
                            "downright and in B1, recorded in the provenance (default 200; 10 with --quick; 0: skip)")
    train.add_argument("--dagger", type=count_in(0, 100), default=0, metavar="R",
                       help="after behavioral cloning, R rounds of DAgger: run the network in closed loop, label "
                            "the states it visits by new optimal solves, retrain; the best round by the closed-loop "
                            "measures is kept (needs the spec's guarantees: unsafe, goal)")
    train.add_argument("--dagger-labels", type=count_in(1, 100_000), default=None, metavar="N",
                       help="states labelled per DAgger round (default 400; --quick 8)")
    train.add_argument("--dagger-iterations", type=count_in(1, 10_000_000), default=None, metavar="N",
                       help="Adam iterations per DAgger round, from the current weights (default 60000; --quick 50)")
    train.add_argument("--dagger-tree-only", action="store_true",
                       help="label only the states the network visits inside the tree, not alone from B1 "
                            "(faster rounds; the network then loses the controller-alone rates)")
    train.add_argument("--split", choices=["trajectories", "pairs"], default="trajectories",
                       help="trajectories (default): hold out 10 %% of the trajectories whole, then the paper's "
                            "90/10 of the remaining pairs, and report both; pairs: the paper's split alone")
    train.add_argument("--quiet", action="store_true", help="no progress output")
    train.set_defaults(run=cmd_train)
    return p


def main(argv: Sequence[str] | None = None, stdout: TextIO | None = None,
         stderr: TextIO | None = None) -> int:
    out = stdout or sys.stdout
    err = stderr or sys.stderr
    parser = build_parser()
    if argv is None:
        _offer_completions(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_INVALID
    args.stderr = err
    digits = sys.get_int_max_str_digits()
    try:
        # Exact constants are bounded where they are declared (MAX_CONSTANT_BITS per named value);
        # printing one, or a quotient simplification builds from a few, may pass Python's default
        # 4 300-digit guard against unbounded conversions.
        sys.set_int_max_str_digits(max(digits, PRINTED_DIGITS_LIMIT))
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
    except Terminated:  # SIGTERM: as Ctrl-C, with the exit code a terminated process has
        err.write("btlang: terminated\n")
        return EXIT_TERMINATED
    except KeyboardInterrupt:  # Ctrl-C: what was written stays whole (atomic writes), nothing else
        err.write("btlang: interrupted\n")
        return EXIT_INTERRUPTED
    finally:
        sys.set_int_max_str_digits(digits)


def cmd_lsp(args: argparse.Namespace, stdout: TextIO) -> int:
    try:
        from btlang.lsp.server import main as serve
    except ImportError:
        raise BtlangError("btlang lsp needs the language-server extra: pip install 'btlang[lsp]'") from None
    return serve()


def _offer_completions(parser: argparse.ArgumentParser) -> None:
    """Answer the shell's completion request (argcomplete sets _ARGCOMPLETE) and exit; nothing,
    not even the import, otherwise. The completion extra: pip install 'btlang[completion]', then
    eval "$(register-python-argcomplete btlang)"."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    try:
        import argcomplete
    except ImportError:  # the extra is not installed: no completions, and no error in the shell
        return
    argcomplete.autocomplete(parser)


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: workers stopped, saved chunks whole, nothing half-written."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def run() -> int:
    """The program's entry point (the ``btlang`` script and ``python -m btlang``): :func:`main`, with
    the cycle collector tuned for a short-lived process that builds many sympy objects.

    * Collected less often (:data:`GC_THRESHOLDS`, as mypy and others do): the collections walk
      every region built so far, of which little is ever cyclic garbage.
    * The heap frozen on the way out: everything the command built dies with the process, but
      the interpreter's shutdown would still walk it all with the collector. ``atexit``
      handlers, flushing and the exit code are unchanged.

    ``benchmarks/bench_regions.py`` times ``btlang regions`` on a 1 000-node tree both ways
    (collection and shutdown separately). Not done in :func:`main`, which tests and library users
    call many times in one process, where frozen garbage would stay."""
    gc.set_threshold(*GC_THRESHOLDS)
    signal.signal(signal.SIGTERM, _terminate)
    code = main()
    gc.freeze()
    return code
