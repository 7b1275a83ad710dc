"""The command line: thin wrappers over the library, one output path, exit codes by contract.

Exit codes: 0 success (for `check`: every guarantee holds), 1 a check failed or is unknown, 2 the
input is invalid. A user mistake prints a located diagnostic, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from btlang import __version__
from btlang.errors import BtlangError

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors with exit code 2 and our prefix."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"btlang: error: {message}\n")
        raise SystemExit(EXIT_INVALID)


def _write_output(text: str, out: str | None, stdout: TextIO) -> None:
    """Write to ``out`` atomically (temp file + rename), or to stdout: nothing half-written."""
    if out is None:
        stdout.write(text)
        return
    target = Path(out)
    fd, tmp = tempfile.mkstemp(dir=target.parent if str(target.parent) else ".", prefix=".btlang-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _cmd_fmt(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.emit import to_bt, to_yaml
    from btlang.spec import resolve
    from btlang.loader import load_document

    loaded = load_document(args.spec)
    resolve(loaded)  # a spec that does not resolve is not reformatted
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

    graph = sub.add_parser("graph", help="the tree as Graphviz DOT or Mermaid")
    graph.add_argument("spec")
    graph.add_argument("--format", choices=["dot", "mermaid"], default="dot")
    graph.add_argument("-o", "--out")
    graph.set_defaults(run=_cmd_graph)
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
    try:
        code: int = args.run(args, out)
        return code
    except BtlangError as exc:
        err.write(exc.format() + "\n")
        return EXIT_INVALID
    except RecursionError:
        err.write("btlang: error: the spec is nested too deeply to process\n")
        return EXIT_INVALID


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
