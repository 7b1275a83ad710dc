"""``btlang certify``: a ranking certificate synthesized for a leaf, verified as ``check`` does,
and the leaf's contract written into the spec.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, TextIO

from btlang.errors import BtlangError
from btlang.output import check_not_the_input, check_output_path, write_output
from btlang.cli.arguments import EXIT_FAILED, EXIT_OK, state_text
from btlang.cli.status import stage_progress


def cmd_certify(args: argparse.Namespace, stdout: TextIO) -> int:
    from btlang.check.certify import certify
    from btlang.lang.emit import to_bt, to_yaml
    from btlang.lang.loader import detect_format
    from btlang.lang.spec import load_spec

    # The output is checked before the search: not the input itself, a regular file, and in the
    # format its name says.
    check_not_the_input(args.out, args.spec)
    if args.out is not None:
        check_output_path(args.out)
        if detect_format(Path(args.out)) != detect_format(Path(args.spec)):
            raise BtlangError(f"-o {args.out}: the spec is {detect_format(Path(args.spec))}; name the copy with the same "
                              f"suffix ({Path(args.spec).suffix})")
    spec = load_spec(args.spec)
    status = stage_progress(args.stderr, "certify")
    try:
        found = certify(spec, args.leaf, seed=args.seed, start=args.start, exits=args.exits, progress=status)
    finally:
        if status is not None:
            status(None)
    for a in found.attempts:
        r = a.result
        where = f"; fails at {state_text(r.counterexample)}" if r.counterexample else ""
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
        doc = with_contract(spec.source.document, args.leaf, found)
        text = to_bt(doc) if fmt == "bt" else to_yaml(doc)
        write_output(text, args.out, stdout)
        stdout.write(f"wrote {args.out} (the spec with the contract; `btlang check` verifies it)\n")
    return EXIT_OK


def with_contract(doc: Any, leaf: str, found: Any) -> Any:
    """The document with ``leaf``'s fts contract replaced by the certified one."""
    from btlang.lang.document import FtsContract
    from btlang.lang.printer import to_source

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
