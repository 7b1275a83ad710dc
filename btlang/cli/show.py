"""``btlang regions`` and ``btlang graph``: a spec's influence regions, pathways and operating
regions, and its tree drawn as Graphviz DOT or Mermaid.
"""

from __future__ import annotations

import argparse
from typing import TextIO

from btlang.output import write_output
from btlang.cli.arguments import EXIT_OK, compile_spec


def cmd_regions(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.regions import render

    compiled = compile_spec(args.spec)
    level = args.level
    if args.format == "json":
        text = render.dumps(render.regions_json(compiled))
    elif args.format == "latex":
        text = render.regions_latex(compiled, level)
    else:
        text = render.regions_text(compiled, level)
    write_output(text, args.out, stdout)
    return EXIT_OK


def cmd_graph(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.regions import render

    compiled = compile_spec(args.spec)
    text = render.graph_mermaid(compiled) if args.format == "mermaid" else render.graph_dot(compiled)
    write_output(text, args.out, stdout)
    return EXIT_OK
