"""Building specs in tests without files."""

from __future__ import annotations

from typing import Any

from btlang.document import Document
from btlang.loader import LoadedDocument, SourceMap
from btlang.spec import Spec, resolve


def spec_from_data(data: dict[str, Any]) -> Spec:
    doc = Document.model_validate(data)
    return resolve(LoadedDocument(doc, SourceMap("<test>", [""]), "yaml", None))


def system(states: dict[str, Any]) -> dict[str, Any]:
    return {
        "states": states,
        "inputs": {"u": {"bounds": [-1, 1]}},
        "dynamics": {name: "u" for name in states},
    }
