"""btlang: continuous-time behavior trees with guarantees (Sprague & Ögren).

The pipeline, one module per stage: :mod:`btlang.lang.loader` (YAML / .bt text → document) →
:mod:`btlang.lang.spec` (document → resolved, typed spec) → :mod:`btlang.regions` (influence regions,
pathways, operating regions) → :mod:`btlang.regions.dispatch` (the vectorized active-leaf function).
"""

__version__ = "0.1.0"
