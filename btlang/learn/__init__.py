"""Learned controllers: optimal-control data, training, DAgger, evaluation.

:mod:`.optimal` solves swing-up trajectories by Pontryagin shooting, :mod:`.train` generates the
dataset and fits an MLP, :mod:`.dagger` labels the states the network visits and retrains,
:mod:`.evaluate_mlp` measures a network against fresh trajectories and in closed loop, and
:mod:`.pipeline` composes them into ``btlang train``. Imports the language, the regions, the
simulator and the checker (for start sets), never the command line.
"""
