"""btlang: continuous-time behavior trees with guarantees (Sprague & Ögren).

The pipeline, one module per stage: :mod:`btlang.loader` (YAML / .bt text → document) →
:mod:`btlang.spec` (document → resolved, typed spec) → :mod:`btlang.regions` (influence regions,
pathways, operating regions) → :mod:`btlang.dispatch` (the vectorized active-leaf function).
"""

__version__ = "0.1.0"
