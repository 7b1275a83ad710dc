"""The language: a spec from its text to a resolved, typed model.

The ``.bt`` grammar and its parser tables (:mod:`.grammar`), YAML and ``.bt`` documents with their
source map (:mod:`.loader`, :mod:`.document`), expressions parsed into sympy from a whitelist
(:mod:`.expr`), the resolved spec (:mod:`.spec`) and the printers back to text (:mod:`.printer`,
:mod:`.emit`). Imports nothing of btlang but :mod:`btlang.errors` and :mod:`btlang.mlp` (a spec's
learned controllers load their networks).
"""
