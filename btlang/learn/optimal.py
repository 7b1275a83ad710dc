"""Optimal swing-up trajectories by Pontryagin's principle (indirect shooting, fixed final time).

Cart-pole ẏ = v, v̇ = u, θ̇ = ω, ω̇ = sin θ − u cos θ, running cost L = α + (1 − α) u², |u| ≤ u_m.
H = L + λ_y v + λ_v u + λ_θ ω + λ_ω (sin θ − u cos θ) gives, for α < 1,
u* = clip((λ_ω cos θ − λ_v) / (2(1 − α)), −u_m, u_m) and the costate equations
λ̇_y = 0, λ̇_v = −λ_y, λ̇_θ = −λ_ω (cos θ + u sin θ), λ̇_ω = −λ_θ.
Shooting finds λ(0) so that x(T) reaches the upright rest state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import root

Array = NDArray[np.float64]

NOMINAL_START = np.array([0.0, 0.0, math.pi, 0.0])
NOMINAL_T = 10.21795266
NOMINAL_COSTATE = np.array([0.19885557, 0.77306339, 0.99997456, 0.83067696])


@dataclass(frozen=True)
class Problem:
    u_max: float = 2.0
    alpha: float = 0.0
    horizon: float = NOMINAL_T
    target: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    rtol: float = 1e-10
    atol: float = 1e-10

    def control(self, z: Array) -> Array:
        """u* from the state–costate vector(s) z = (y, v, θ, ω, λ_y, λ_v, λ_θ, λ_ω)."""
        theta, lam_v, lam_w = z[2], z[5], z[7]
        u = (lam_w * np.cos(theta) - lam_v) / (2.0 * (1.0 - self.alpha))
        return np.clip(u, -self.u_max, self.u_max)

    def rhs(self, t: float, z: Array) -> Array:
        y, v, theta, w, lam_y, lam_v, lam_t, lam_w = z
        u = self.control(z)
        s, c = math.sin(theta), math.cos(theta)
        return np.array([v, u, w, s - u * c, 0.0, -lam_y, -lam_w * (c + u * s), -lam_t])

    def hamiltonian(self, z: Array) -> Array:
        y, v, theta, w, lam_y, lam_v, lam_t, lam_w = z
        u = self.control(z)
        return (self.alpha + (1 - self.alpha) * u**2 + lam_y * v + lam_v * u + lam_t * w
                + lam_w * (np.sin(theta) - u * np.cos(theta)))

    def integrate(self, x0: Array, lam0: Array, dense: bool = False):  # type: ignore[no-untyped-def]
        sol = solve_ivp(self.rhs, (0.0, self.horizon), np.concatenate([x0, lam0]), method="DOP853",
                        rtol=self.rtol, atol=self.atol, dense_output=dense)
        return sol

    def residual(self, x0: Array, lam0: Array) -> Array:
        sol = self.integrate(x0, lam0)
        if not sol.success:
            return np.full(4, 1e3)
        return sol.y[:4, -1] - np.asarray(self.target)


@dataclass(frozen=True)
class Trajectory:
    x0: Array
    costate0: Array
    times: Array
    states: Array      # (N, 4)
    controls: Array    # (N,)
    costates: Array    # (N, 4): λ(t) at the same times, the warm start for a solve from a nearby state
    residual: float
    hamiltonian_spread: float
    horizon: float     # the final time T: the state at times[k] has T − times[k] to go


def solve(problem: Problem, x0: Array, guess: Array, tol: float = 1e-8,
          max_evaluations: int = 80) -> Trajectory | None:
    """Shoot from ``x0`` with costate guess ``guess``; None if it does not reach the target."""
    # A warm start converges in about ten evaluations; a solve that needs many more is failing,
    # and capping it keeps a failure from costing seconds.
    result = root(lambda lam: problem.residual(x0, lam), guess, method="hybr", tol=1e-12,
                  options={"maxfev": max_evaluations})
    lam0 = result.x
    residual = float(np.max(np.abs(problem.residual(x0, lam0))))
    if not np.all(np.isfinite(lam0)) or residual > tol:
        return None
    sol = problem.integrate(x0, lam0, dense=True)
    if not sol.success:
        return None
    times = np.arange(0.0, problem.horizon, 0.01)
    z = sol.sol(times)
    H = problem.hamiltonian(z)
    return Trajectory(x0, lam0, times, z[:4].T.copy(), problem.control(z), z[4:].T.copy(), residual,
                      float(np.max(H) - np.min(H)), problem.horizon)
