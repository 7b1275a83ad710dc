"""Compiled per-row kernels for the simulator's ``numba`` backend (the optional ``fast`` extra).

The numpy backend evaluates every expression as a sequence of whole-array passes: the cart-pole's
RK4 step alone is ~40 of them over N rows, each reading and writing memory. Here each group of
expressions becomes one loop over rows whose body is straight-line scalar code, so a state's
values stay in registers: above all :class:`StepKernel`, a whole tick (predicates, switching bits,
operating regions, the active leaf's expression controller, saturation, the four RK4 stages); also
a controller alone, RK4 alone, the goal / unsafe / margin monitors, and a float32 network's softplus
(:class:`FusedMlp`). numba compiles them; nothing of it is imported unless the backend is asked for.

The loop body is *printed from sympy trees* — the ones the project's grammar built from its
whitelist of functions, with every symbol renamed to ``x0, x1, ...`` (states), ``u0, ...``
(inputs), ``m0, ...`` (memory bits) and ``t0, ...`` (common subexpressions) first — never from
spec text, exactly as ``sympy.lambdify`` prints the numpy backend's functions.

Numerics match the numpy backend's operation for operation (the same RK4 sums in the same order,
``min``/``max`` propagating NaN as ``numpy.amin`` does, division by zero giving inf rather than an
exception), except that the scalar ``sin``/``cos``/``exp``/... are the C library's and numpy's may
differ from them in the last bit: trajectories agree to round-off over a step and stay close over
a run (tests/test_kernels.py bounds both). The one deliberate approximation is the float32
softplus, within 1e-6 of the exact one (float32's own rounding of its inputs is larger).
"""

from btlang.kernels.codegen import BACKENDS, BackendUnavailable, numba_available
from btlang.kernels.loops import RowKernel, Rk4Kernel, StepKernel, StepResult, TickKernel, TickPlan
from btlang.kernels.mlp32 import FusedMlp, softplus_f32

__all__ = ["BACKENDS", "BackendUnavailable", "FusedMlp", "Rk4Kernel", "RowKernel", "StepKernel", "StepResult",
           "TickKernel", "TickPlan", "numba_available", "softplus_f32"]
