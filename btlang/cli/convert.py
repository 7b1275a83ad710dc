"""``btlang fmt``, ``schema``, ``export`` and ``import``: a spec in the other format, the YAML
format's JSON Schema, and the tree as BehaviorTree.CPP v4 XML both ways.
"""

from __future__ import annotations

import argparse
import json
from typing import TextIO

from btlang.output import check_not_the_input, check_output_path, write_output
from btlang.cli.arguments import EXIT_OK


def cmd_fmt(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.lang.emit import to_bt, to_yaml
    from btlang.lang.spec import resolve
    from btlang.lang.loader import load_document

    check_not_the_input(args.out, args.spec)
    if args.out is not None:
        check_output_path(args.out)
    loaded = load_document(args.spec)
    # A spec that does not resolve is not reformatted; its weights need not exist to be converted.
    resolve(loaded, load_weights=False)
    text = to_bt(loaded.document) if args.to == "bt" else to_yaml(loaded.document)
    write_output(text, args.out, stdout)
    return EXIT_OK


def cmd_schema(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.lang.document import Document

    schema = Document.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "btlang spec (YAML)"
    write_output(json.dumps(schema, indent=2) + "\n", args.out, stdout)
    return EXIT_OK


def cmd_export(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.interop.btcpp_xml import to_btcpp_xml
    from btlang.lang.spec import load_spec

    if args.out:
        check_output_path(args.out)
    write_output(to_btcpp_xml(load_spec(args.spec), latch=args.latch, ports=args.ports), args.out, stdout)
    return EXIT_OK


def cmd_import(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.interop.btcpp_import import import_btcpp, to_yaml

    if args.out:
        check_output_path(args.out)
    imported = import_btcpp(args.xml, args.regions, partial=args.partial, main_tree=args.tree)
    write_output(to_yaml(imported, args.xml), args.out, stdout)
    if imported.cut:
        args.stderr.write(f"btlang: --partial: {len(imported.cut)} node(s) left out, listed at the top of the spec\n")
    if imported.todo:
        args.stderr.write(f"btlang: {len(imported.todo)} leaves need their regions (TODO in the spec)\n")
    return EXIT_OK
