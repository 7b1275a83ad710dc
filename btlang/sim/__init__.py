"""Running trees: the simulator and everything that runs it many times.

:mod:`.simulate` integrates the closed loop (the tree dispatching a leaf, the leaf's controller,
the plant), on numpy or compiled :mod:`btlang.kernels`, with :mod:`.events` for the moments a run
records; :mod:`.campaign` and :mod:`.campaign_store` run Monte Carlo campaigns in seeded chunks
and keep them on disk; :mod:`.workers` is the execution seam every parallel job uses;
:mod:`.progress` and :mod:`.figures` report. Imports the language and the regions.
"""
