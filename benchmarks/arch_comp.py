"""The published ARCH-COMP AINNCS networks in trees: what the competition asks, what btlang proves.

    python benchmarks/arch_comp.py                 # writes docs/benchmarks/arch_comp.md
    python benchmarks/arch_comp.py --samples 500   # a quick look (the page says how many)

For each benchmark with a tree in specs/arch_comp/, at the benchmark's own control period:

- ``btlang check``: the tree-safety verdict of the sampled loop from the spec's start set B₀, and
  whether every guarantee holds; B₀'s volume against the competition's initial box (Monte Carlo
  over the declared state bounds, in the states the box does not fix);
- simulation of the same starts under the network alone and under the tree (10⁴ from the
  competition's box and 10⁴ from B₀ by default): the share of runs that break the property, the
  share of ticks the network is the active leaf, and the benchmark's performance figure.

The competition's side of the table (horizon, initial set) is its specification, as
docs/networks.md and specs/arch_comp/SOURCES.md describe it. A benchmark without a tree yet is
listed as such, and its network alone (the plant and the network, in specs/arch_comp/) is
simulated from the competition's box and from a wider set: where the network breaks the
property by itself.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from btlang.check import check  # noqa: E402
from btlang.lang.spec import Spec, load_spec  # noqa: E402
from btlang.output import write_output  # noqa: E402
from btlang.regions import compile_tree  # noqa: E402
from btlang.sim.simulate import Simulator  # noqa: E402
from machine import describe  # noqa: E402

ARCH = ROOT / "specs" / "arch_comp"
REPORT = ROOT / "docs" / "benchmarks" / "arch_comp.md"
Array = np.ndarray


@dataclass(frozen=True)
class Benchmark:
    name: str
    competition: str                  # horizon and initial set the competition asks about
    spec: str | None                  # the tree, in specs/arch_comp
    box: tuple[tuple[float, float], ...] = ()   # the competition's initial box, in the spec's state order
    # For a spec whose states are not the competition's: draws from its box, in the spec's states
    # ((rng, n) → n × states), the box's volume in the spec's free states, and the states it fixes.
    draw_box: Callable[[np.random.Generator, int], Array] | None = None
    box_volume: float = 0.0
    fixed: tuple[tuple[int, float], ...] = ()
    t_max: float = 0.0                # simulated time per run
    dt: float = 0.0                   # RK4 step (the tick period is the spec's)
    performance: str = ""             # what the figure measures
    figure: Callable[[Array, Array, Array, float], str] | None = None   # (t, states, inputs, dt) → text
    # Without a tree yet: the plant and the network alone (a spec whose tree is the network's leaf),
    # simulated from the competition's box and from a wider set (its bounds and how the page names it).
    alone: str | None = None
    wide: tuple[tuple[float, float], ...] = ()
    wide_label: str = ""
    # Starts of B₀ in a narrower box than the declared state bounds, and how the page names them
    # (attitude: B₀ bounds the angular velocity only; the attitude's box is the simulation's choice).
    B0_draw_box: tuple[tuple[float, float], ...] = ()
    B0_label: str = "B₀"


def _pendulum_window(t: Array, X: Array) -> Array:
    """The competition's property: θ in [0, 1] for 0.5 ≤ t ≤ 1 s (broken per run)."""
    window = (t >= 0.5 - 1e-9) & (t <= 1.0 + 1e-9)
    theta = X[window][..., 0]
    return ((theta < 0) | (theta > 1)).any(axis=0)


def _pendulum_figure(t: Array, X: Array, U: Array, dt: float) -> str:
    return f"{100 * (1 - _pendulum_window(t, X).mean()):.1f} % of runs meet the window"


def _acc_box(rng: np.random.Generator, n: int) -> Array:
    """The competition's box (D_rel ∈ [79, 100], v_l ∈ [32, 32.2], v_e ∈ [30, 30.2], γ = 0) in
    acc.bt's states (p, v_l, γ_l, y, γ_e)."""
    D, vl, ve = rng.uniform(79, 100, n), rng.uniform(32, 32.2, n), rng.uniform(30, 30.2, n)
    zero = np.zeros(n)
    return np.column_stack([D - 10 - 1.4 * ve, vl, zero, ve - vl, zero])


def _acc_figure(t: Array, X: Array, U: Array, dt: float) -> str:
    least = X[..., 0].min(axis=0)   # each run's least p = D_rel − D_safe
    return (f"least D_rel − D_safe per run: median {np.median(least):.1f} m, worst {least.min():.1f} m; "
            f"at {t[-1]:.0f} s (the lead stopped): median {np.median(X[-1, :, 0]):.1f} m")


def _docking_figure(t: Array, X: Array, U: Array, dt: float) -> str:
    r = np.hypot(X[..., 0], X[..., 1])
    docked = r <= 1.0
    when = np.where(docked.any(axis=0), t[np.argmax(docked, axis=0)], np.nan)
    fuel = (np.abs(U).sum(axis=2) * dt).sum(axis=0)   # ∫ |Fx| + |Fy| dt, N·s
    share = np.isfinite(when).mean()
    median = np.nanmedian(when) if share else float("nan")
    return (f"{100 * share:.1f} % docked (‖p‖ ≤ 1 m) within {t[-1]:.0f} s, median {median:.0f} s; "
            f"median thrust used {np.median(fuel):.1f} N·s")


def _tora_figure(t: Array, X: Array, U: Array, dt: float) -> str:
    # Settled: the cart within 0.1 of rest (x1 and x2 both in [-0.1, 0.1]) from some time to the end of the run.
    away = (np.abs(X[:, :, 0]) > 0.1) | (np.abs(X[:, :, 1]) > 0.1)
    last = np.where(away.any(axis=0), len(t) - 1 - np.argmax(away[::-1], axis=0), -1)
    settled = last < len(t) - 1
    when = np.where(settled, t[np.minimum(last + 1, len(t) - 1)], np.nan)
    median = f", median {np.nanmedian(when):.1f} s" if settled.any() else ""
    return (f"{100 * settled.mean():.1f} % of runs settle (x1, x2 ∈ [−0.1, 0.1] to the end) within {t[-1]:.0f} s"
            f"{median}")


ATTITUDE_BOX = ((-0.2, 0.0), (-0.5, -0.4), (0.0, 0.2), (-0.7, -0.6), (0.7, 0.8), (-0.4, -0.2))


def _attitude_figure(t: Array, X: Array, U: Array, dt: float) -> str:
    # How far a run stays from the unsafe box: the largest distance of a coordinate outside its range
    # (negative inside the box), least over the run.
    lo, hi = (np.array([b[k] for b in ATTITUDE_BOX]) for k in (0, 1))
    margin = np.maximum(lo - X, X - hi).max(axis=2).min(axis=0)
    attitude = np.linalg.norm(X[-1, :, 3:], axis=1)
    return (f"least distance to the unsafe box per run: median {np.median(margin):.3f}, worst {margin.min():.3f}; "
            f"‖p‖ at {t[-1]:.0f} s: median {np.median(attitude):.2f}")


BENCHMARKS = (
    # (D_rel, v_l, v_e) ↦ (p, v_l, y) = (D_rel − 10 − 1.4 v_e, v_l, v_e − v_l) has Jacobian determinant 1.
    Benchmark("ACC", "5 s; x_l ∈ [90, 110], v_l ∈ [32, 32.2], x_e ∈ [10, 11], v_e ∈ [30, 30.2]", "acc.bt",
              t_max=40.0, dt=0.05, performance="the gap margin once the lead has stopped", figure=_acc_figure,
              draw_box=_acc_box, box_volume=21 * 0.2 * 0.2, fixed=((2, 0.0), (4, 0.0))),
    Benchmark("TORA", "20 s; x1 ∈ [0.6, 0.7], x2 ∈ [−0.7, −0.6], x3 ∈ [−0.4, −0.3], x4 ∈ [0.5, 0.6]", None,
              box=((0.6, 0.7), (-0.7, -0.6), (-0.4, -0.3), (0.5, 0.6)), t_max=40.0, dt=0.05,
              performance="settling time", figure=_tora_figure, alone="tora_network.bt",
              wide=((-2, 2),) * 4, wide_label="the safe box [−2, 2]⁴"),
    Benchmark("single pendulum", "1 s (θ ∈ [0, 1] on [0.5, 1] s); θ ∈ [1, 1.2], ω ∈ [0, 0.2]",
              "single_pendulum.bt", box=((1.0, 1.2), (0.0, 0.2)), t_max=1.0, dt=0.005,
              performance="the competition's window", figure=_pendulum_figure),
    Benchmark("spacecraft docking", "bounded; x, y ∈ [70, 106], ẋ, ẏ ∈ [−0.28, 0.28]", "docking.bt",
              box=((70, 106), (70, 106), (-0.28, 0.28), (-0.28, 0.28)), t_max=1500.0, dt=0.5,
              performance="docking time and thrust", figure=_docking_figure),
    Benchmark("attitude control", "3 s; a box of width 0.01 in each of the six states", "attitude.bt",
              box=((-0.45, -0.44), (-0.55, -0.54), (0.65, 0.66), (-0.75, -0.74), (0.85, 0.86), (-0.65, -0.64)),
              t_max=10.0, dt=0.01, performance="distance to the unsafe box, attitude reached", figure=_attitude_figure,
              # B₀ within this box is the spec's region calm (B₀ at attitudes |pᵢ| ≤ 0.25).
              B0_draw_box=((-0.5, 0.5), (-0.7, 0.7), (-0.8, 0.8), (-0.25, 0.25), (-0.25, 0.25), (-0.25, 0.25)),
              B0_label="B₀ (ω), attitude in [−0.25, 0.25]³"),
)


def _predicate(spec: Spec, region: object) -> Callable[[Array], Array]:
    symbols = spec.state_symbols
    f = sp.lambdify(symbols, region, "numpy")

    def member(X: Array) -> Array:
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(f(*X.T), dtype=bool), (len(X),)).copy()

    return member


def _draw(member: Callable[[Array], Array], lo: Array, hi: Array, n: int, rng: np.random.Generator) -> Array:
    """n states of {member} drawn uniformly by rejection from the box [lo, hi]."""
    out: list[Array] = []
    got = 0
    while got < n:
        P = rng.uniform(lo, hi, (max(4 * n, 10_000), len(lo)))
        P = P[member(P)]
        out.append(P)
        got += len(P)
    return np.concatenate(out)[:n]


def _volume_ratio(spec: Spec, B0: Callable[[Array], Array], bench: Benchmark, rng: np.random.Generator) -> float:
    """vol(B₀)/vol(box) in the coordinates where the box has width, B₀ sliced where the box fixes
    the others (Monte Carlo, 4·10⁶ points)."""
    lo = np.array([s.bounds[0] for s in spec.states.values()], float)
    hi = np.array([s.bounds[1] for s in spec.states.values()], float)
    if bench.draw_box is not None:
        fixed, volume = dict(bench.fixed), bench.box_volume
    else:
        box = np.array(bench.box, float)
        fixed = {j: float(box[j, 0]) for j in range(len(box)) if box[j, 1] <= box[j, 0]}
        volume = float(np.prod([box[j, 1] - box[j, 0] for j in range(len(box)) if j not in fixed]))
    P = rng.uniform(lo, hi, (4_000_000, len(lo)))
    for j, v in fixed.items():
        P[:, j] = v
    free = [j for j in range(len(lo)) if j not in fixed]
    return float(B0(P).mean() * np.prod((hi - lo)[free]) / volume)


def _runs(sim: Simulator, X0: Array, bench: Benchmark, only: str | None) -> dict[str, object]:
    """Simulate X0 in chunks (traces are kept for the figures): O entered, the network's share."""
    entered = 0
    network_time = 0.0
    figures: list[tuple[Array, Array, Array]] = []
    for chunk in np.array_split(X0, max(1, len(X0) // 1000)):
        run = sim.run(chunk, bench.t_max, bench.dt, only=only, record=True)
        t, X, U = run.trace["t"], run.trace["x"], run.trace["u"]
        entered += int(run.entered_unsafe.sum())
        if only is None:
            network_time += float(run.leaf_time["learned"].sum())
        else:
            network_time += bench.t_max * len(chunk)
        figures.append((t, X, U))
    t = figures[0][0]
    X = np.concatenate([f[1] for f in figures], axis=1)
    U = np.concatenate([f[2] for f in figures], axis=1)
    return {"entered": entered / len(X0), "network": network_time / (bench.t_max * len(X0)),
            "figure": bench.figure(t, X, U, bench.dt) if bench.figure else ""}


def measure(bench: Benchmark, samples: int, seed: int) -> dict[str, object]:
    assert bench.spec is not None
    path = ARCH / bench.spec
    spec = load_spec(path)
    start = time.perf_counter()
    report = check(spec, samples=20)
    check_s = time.perf_counter() - start
    safety = next(c for c in report.checks if c.key == "tree-safety")
    rng = np.random.default_rng(seed)
    g = spec.guarantees
    assert g.unsafe is not None
    B0 = _predicate(spec, g.start if g.start is not None else sp.Not(spec.regions[g.unsafe]))
    ratio = _volume_ratio(spec, B0, bench, rng)
    sim = Simulator(compile_tree(spec), unsafe=g.unsafe)
    if bench.draw_box is not None:
        from_box = bench.draw_box(rng, samples)
    else:
        box = np.array(bench.box, float)
        from_box = rng.uniform(box[:, 0], box[:, 1], (samples, len(box)))
    lo = np.array([s.bounds[0] for s in spec.states.values()], float)
    hi = np.array([s.bounds[1] for s in spec.states.values()], float)
    if bench.B0_draw_box:
        lo, hi = (np.array([b[k] for b in bench.B0_draw_box], float) for k in (0, 1))
    from_B0 = _draw(B0, lo, hi, samples, rng)
    out: dict[str, object] = {"spec": bench.spec, "period": spec.period, "safety": safety.verdict.value,
                              "holds": report.holds, "check_s": check_s, "ratio": ratio}
    for where, X0 in (("box", from_box), ("B0", from_B0)):
        out[where] = {"network": _runs(sim, X0, bench, "network"), "tree": _runs(sim, X0, bench, None)}
    return out


def measure_alone(bench: Benchmark, samples: int, seed: int) -> dict[str, object]:
    """The network alone, from the competition's box and from the wider set: no tree to compare."""
    assert bench.alone is not None
    spec = load_spec(ARCH / bench.alone)
    assert spec.guarantees is not None and spec.guarantees.unsafe is not None
    sim = Simulator(compile_tree(spec), unsafe=spec.guarantees.unsafe)
    rng = np.random.default_rng(seed)
    out: dict[str, object] = {"alone": bench.alone}
    for where, bounds in (("box", bench.box), ("wide", bench.wide)):
        b = np.array(bounds, float)
        out[where] = _runs(sim, rng.uniform(b[:, 0], b[:, 1], (samples, len(b))), bench, "network")
    return out


def render(results: dict[str, dict[str, object]], samples: int) -> str:
    lines = ["# The ARCH-COMP networks in trees", "",
             "Written by `python benchmarks/arch_comp.py`: each published network of specs/arch_comp/ "
             "(SOURCES.md) in a tree with a closed-form backup leaf, at the benchmark's own control period. "
             "The competition's tools try to prove the property of network and plant over a bounded horizon "
             "from its initial box; btlang proves the tree's sampled loop safe for all time from the spec's "
             "start set B₀, with nothing proved about the network (docs/checks.md, \"Safety of the sampled "
             "loop\"). A benchmark without a tree yet has its network alone simulated (the plant and the network, "
             "`*_network.bt`; docs/networks.md says what a tree for it must face).", "",
             f"Machine: {describe()}.", "",
             "| benchmark | competition: horizon; initial set | btlang: horizon; start set | tree safety (sampled loop) "
             "| every guarantee | B₀ / box volume |", "|---|---|---|---|---|---:|"]
    for bench in BENCHMARKS:
        r = results.get(bench.name)
        if r is None or "alone" in r:
            lines.append(f"| {bench.name} | {bench.competition} | no tree yet | — | — | — |")
            continue
        lines.append(f"| {bench.name} | {bench.competition} | all time, ticked every {r['period']:g} s; B₀ "
                     f"(`{r['spec']}`) | {r['safety']} | {'hold' if r['holds'] else 'do not all hold'} "
                     f"| {r['ratio']:.0f}× |")
    lines += ["", f"## Simulated: the network alone and the tree, from the same starts ({samples} each)", "",
              "Runs integrate the sampled loop (inputs held for each tick, RK4 substeps between ticks; the "
              "property is looked at every substep). \"Property broken\" is the share of runs that enter O, the "
              "spec's unsafe region (the competition's property, or for the pendulum the edge of the tree's safe "
              "set); the network's share is the time it is the active leaf.", "",
              "| benchmark | starts | network alone: property broken | tree: property broken "
              "| tree: network's share | network alone: performance | tree: performance |",
              "|---|---|---:|---:|---:|---|---|"]
    for bench in BENCHMARKS:
        r = results.get(bench.name)
        if r is None:
            continue
        if "alone" in r:  # no tree yet: the network alone (`<spec>`), from the box and the wider set
            for where, label in (("box", "competition's box"), ("wide", bench.wide_label)):
                alone = r[where]  # type: ignore[index]
                lines.append(f"| {bench.name} (`{r['alone']}`) | {label} | {100 * alone['entered']:.2f} % "
                             f"| no tree yet | — | {alone['figure']} | — |")
            continue
        for where, label in (("box", "competition's box"), ("B0", bench.B0_label)):
            alone, tree = r[where]["network"], r[where]["tree"]  # type: ignore[index]
            lines.append(f"| {bench.name} | {label} | {100 * alone['entered']:.2f} % | {100 * tree['entered']:.2f} % "
                         f"| {100 * tree['network']:.1f} % | {alone['figure']} | {tree['figure']} |")
    checked = [f"{name} {r['check_s']:.1f} s" for name, r in results.items() if "check_s" in r]
    lines += ["", "Check times: " + "; ".join(checked) + "." if checked else "No check run.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000, help="starts per start set (default 10⁴)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every draw (default 0)")
    parser.add_argument("--only", help="run one benchmark (by name) and print, writing nothing")
    parser.add_argument("-o", "--out", default=str(REPORT), help="the page to write (default: %(default)s)")
    args = parser.parse_args(argv)
    results = {}
    for bench in BENCHMARKS:
        if (bench.spec is None and bench.alone is None) or (args.only and bench.name != args.only):
            continue
        start = time.perf_counter()
        results[bench.name] = measure(bench, args.samples, args.seed) if bench.spec is not None \
            else measure_alone(bench, args.samples, args.seed)
        print(f"{bench.name}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    text = render(results, args.samples)
    write_output(text, None if args.only else args.out, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
