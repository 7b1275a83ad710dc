"""The compiler: a spec's tree to its influence regions, pathways and operating regions.

:mod:`.compiler` derives the regions of every node (:func:`compile_tree`), on sympy connectives
built with one sort (:mod:`.connectives`) and boolean formulas over masks (:mod:`.formula`);
:mod:`.dispatch` evaluates them on arrays of states (the active leaf), :mod:`.semantics` is the
reference tick walker, :mod:`.render` draws the tree, and :mod:`.constraints` turns safe sets into
{h ≥ 0}. Imports the language (:mod:`btlang.lang`) and nothing above it.
"""

from btlang.regions.compiled import CompiledTree, NodeRegions
from btlang.regions.compiler import compile_tree

__all__ = ["CompiledTree", "NodeRegions", "compile_tree"]
