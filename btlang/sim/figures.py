"""What `simulate` and `report` write besides text: the figures (a run's states against time,
its phase portrait and region slice; a campaign's time-to-G curves and rates) and a run's trace
(CSV, NPZ or JSON). Everything is rendered in memory first and written with
:func:`btlang.output.write_output`, so a failing figure leaves no file behind."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from btlang.errors import BtlangError
from btlang.output import write_output


def campaign_figures(path: Path, merged, runs, summary, manifest) -> list[tuple[Path, bytes]]:  # type: ignore[no-untyped-def]
    """Time to G as an empirical CDF per run, and the rates with their 95 % intervals."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise BtlangError("--plot needs matplotlib: pip install 'btlang[plot]'") from None
    import numpy as np

    fig, (ax, bars) = plt.subplots(1, 2, figsize=(11, 4))
    for name in runs:
        t = np.sort(merged[name]["time_to_goal"])
        n = len(t)
        reached = t[~np.isnan(t)]
        ax.step(np.r_[0.0, reached, manifest["t_max"]], np.r_[0.0, np.arange(1, len(reached) + 1) / n,
                                                             len(reached) / n], where="post", label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("fraction of starts in G by t")
    ax.set_title(f"time to G, {summary['starts']} starts")
    ax.legend(fontsize=8)
    keys = [("reached_goal", "reached G"), ("in_goal_at_end", "in G at end"), ("entered_unsafe", "entered O")]
    width = 0.8 / max(len(runs), 1)
    for j, name in enumerate(runs):
        row = summary["runs"][name]
        rates = [row[k] / summary["starts"] for k, _ in keys]
        lo = [rates[i] - row["intervals_95"][k][0] for i, (k, _) in enumerate(keys)]
        hi = [row["intervals_95"][k][1] - rates[i] for i, (k, _) in enumerate(keys)]
        bars.bar(np.arange(len(keys)) + j * width, rates, width, yerr=[lo, hi], capsize=3, label=name)
    bars.set_xticks(np.arange(len(keys)) + width * (len(runs) - 1) / 2, [label for _, label in keys])
    bars.set_ylim(0, 1.05)
    bars.set_title("rates with 95 % Clopper–Pearson intervals")
    bars.legend(fontsize=8)
    fig.tight_layout()
    data = figure_bytes(fig, path)
    plt.close(fig)
    return [(path, data)]


def write_trace(path: Path, trace, names, spec, leaf_names, label) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    t, x, u, leaf = trace["t"], trace["x"][:, 0, :], trace["u"][:, 0, :], trace["leaf"][:, 0]
    mem = trace["memory"][:, 0, :] if trace["memory"].size else np.zeros((len(t), 0))
    inputs = list(spec.inputs)
    bits = [str(m) for m in spec.memory_symbols]
    if path.suffix == ".npz":
        import io

        buffer = io.BytesIO()
        np.savez(buffer, t=t, x=x, u=u, leaf=leaf, memory=mem, states=np.array(names), inputs=np.array(inputs))
        write_output(buffer.getvalue(), str(path), sys.stdout, "--trace")
        return
    if path.suffix == ".json":
        rows = [{"t": float(t[k]), **dict(zip(names, x[k].tolist())), **dict(zip(inputs, u[k].tolist())),
                 "leaf": leaf_names.get(int(leaf[k]), ""), **{b: bool(mem[k, j]) for j, b in enumerate(bits)}}
                for k in range(len(t))]
        write_output(json.dumps({"label": label.strip(), "trace": rows}) + "\n", str(path), sys.stdout, "--trace")
        return
    header = ",".join(["t", *names, *inputs, "leaf", *bits])
    body = "\n".join(",".join([f"{t[k]:.4f}", *(f"{v:.8g}" for v in x[k]), *(f"{v:.8g}" for v in u[k]),
                                leaf_names.get(int(leaf[k]), ""), *(str(int(b)) for b in mem[k])])
                      for k in range(len(t)))
    prefix = f"# {label.strip()}\n" if label else ""
    write_output(prefix + header + "\n" + body + "\n", str(path), sys.stdout, "--trace")


def trajectory_figures(path: Path, trace, names, leaf_names, label, sim=None, x0=None) -> list[tuple[Path, bytes]]:  # type: ignore[no-untyped-def]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise BtlangError("--plot needs matplotlib: pip install 'btlang[plot]'") from None
    import numpy as np

    t, x, u, leaf = trace["t"], trace["x"][:, 0, :], trace["u"][:, 0, :], trace["leaf"][:, 0]
    fig, axes = plt.subplots(len(names) + 1, 1, figsize=(9, 1.6 * (len(names) + 1)), sharex=True)
    colors = {lid: plt.cm.tab10(i) for i, lid in enumerate(sorted(leaf_names))}
    for ax, (j, name) in zip(axes, enumerate(names + ["u"])):
        series = x[:, j] if name != "u" else u[:, 0]
        ax.plot(t, series, color="black", lw=1)
        ax.set_ylabel(name)
        changes = np.flatnonzero(np.diff(leaf)) + 1
        bounds = [0, *changes, len(t) - 1]
        for a, b in zip(bounds, bounds[1:]):
            ax.axvspan(t[a], t[b], color=colors.get(int(leaf[a]), "white"), alpha=0.15, lw=0)
    ran = [k for k in colors if np.any(leaf == k)]   # the legend names the leaves that ran
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[k], alpha=0.3) for k in ran]
    axes[0].legend(handles, [leaf_names[k] for k in ran], loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title((label + "states against time, shaded by the active leaf").strip())
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    written = [(path, figure_bytes(fig, path))]
    plt.close(fig)
    spec = sim.spec if sim is not None else None
    angle = next((n for n, st in spec.states.items() if st.angle), None) if spec else None
    if spec is None or angle is None:
        return written
    # The angle's rate: the state its dynamics is (θ' = ω).
    rate = next((n for n in spec.states if spec.dynamics[angle] == spec.states[n].symbol), None)
    if rate is None:
        return written
    ia, ir = names.index(angle), names.index(rate)
    wrapped = np.arctan2(np.sin(x[:, ia]), np.cos(x[:, ia]))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for lid in sorted(set(leaf.tolist())):
        rows = leaf == lid
        ax1.scatter(wrapped[rows], x[rows, ir], s=2, color=colors.get(int(lid), "gray"),
                    label=leaf_names.get(int(lid), "?"))
    ax1.set_xlabel(f"wrap({angle})")
    ax1.set_ylabel(rate)
    ax1.set_title(f"{angle}–{rate} phase portrait, by active leaf")
    ax1.legend(fontsize=7, markerscale=4)
    # A 2-D slice of the operating regions: the other states fixed at x(0), memory bits set.
    grid_a = np.linspace(-np.pi, np.pi, 241)
    lo_r, hi_r = (float(b) for b in spec.domain[rate]) if spec.domain.get(rate) else (-10.0, 10.0)
    grid_r = np.linspace(lo_r, hi_r, 201)
    A, Rr = np.meshgrid(grid_a, grid_r)
    X = np.tile(np.asarray(x0, dtype=float), (A.size, 1))
    X[:, ia], X[:, ir] = A.ravel(), Rr.ravel()
    M = np.ones((len(X), len(spec.memory_symbols)), dtype=bool)
    active = sim.dispatcher.active(X, M).reshape(A.shape)
    ids = sorted(leaf_names)
    index = np.vectorize(lambda v: ids.index(v))(active)
    cmap = matplotlib.colors.ListedColormap([colors[i] for i in ids])
    ax2.pcolormesh(grid_a, grid_r, index, cmap=cmap, vmin=-0.5, vmax=len(ids) - 0.5, shading="auto", alpha=0.6)
    ax2.set_xlabel(angle)
    ax2.set_ylabel(rate)
    others = ", ".join(f"{n}={v:.3g}" for n, v in zip(names, x0) if n not in (angle, rate))
    ax2.set_title(f"operating regions at {others} (memory: outer)", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[i], alpha=0.6) for i in ids]
    ax2.legend(handles, [leaf_names[i] for i in ids], fontsize=7, loc="upper right")
    fig.tight_layout()
    extra = phase_path(path)
    written.append((extra, figure_bytes(fig, extra)))
    plt.close(fig)
    return written


def phase_path(path: Path) -> Path:
    return path.with_name(path.stem + "-phase" + path.suffix)


def figure_bytes(fig: Any, path: Path) -> bytes:
    """The figure rendered in memory, so that nothing is written until every output is ready."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=110, format=path.suffix.lstrip("."))
    return buffer.getvalue()
