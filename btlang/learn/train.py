"""Behavioral cloning of optimal swing-up trajectories: data by Pontryagin, an MLP by Adam, in numpy.

The pipeline (``btlang train SPEC``, composed in :mod:`btlang.learn.pipeline`):

1. **Data**: warm-started random walks of start states from downright rest, one per worker
   process, each start solved by indirect shooting (:mod:`btlang.learn.optimal`) and kept only if its
   terminal residual is below 1e-8; states and optimal controls sampled every 0.01 s. Seeded.
2. **Features**: the spec's own ``mlp`` input expressions evaluated on the data states.
3. **Training**: MLP (3 × 50 softplus, output ``scale·tanh``), Adam, learning rate 1e-3,
   mini-batches, 90/10 split of the pairs, seeded; train and test MSE reported.
4. **Artifacts**: the weights ``.npz`` where the spec points, and ``<weights>.provenance.json``
   with seed, data size, errors, wall time and the command that regenerates them.
"""

from __future__ import annotations

import io
import math
import multiprocessing as mp
import queue as queue_module
import time
import zipfile
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from btlang.errors import BtlangError
from btlang.learn.optimal import NOMINAL_COSTATE, NOMINAL_START, Problem, solve
from btlang.mlp import Mlp, MlpFormatError, claimed_elements
from btlang.output import write_file

Array = NDArray[np.float64]


# --- data -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WalkSettings:
    trajectories: int
    seed: int
    u_max: float = 2.0
    alpha: float = 0.0
    step: float = 0.25
    y_bound: float = 25.0      # y_m / 2 for u_m = 2
    v_bound: float = 10.0      # sqrt(u_m y_m)
    omega_bound: float = 3.0


def _walk(settings: WalkSettings, queue: Any = None) -> tuple[list[dict[str, Any]], int]:
    """One random walk of start states; returns accepted trajectories and the number of solves.

    ``queue`` (optional) receives a 1 per accepted trajectory, for the progress display.
    """
    rng = np.random.default_rng(settings.seed)
    problem = Problem(u_max=settings.u_max, alpha=settings.alpha)
    x, lam = NOMINAL_START.copy(), NOMINAL_COSTATE.copy()
    first = solve(problem, x, lam)
    out: list[dict[str, Any]] = []
    attempts = 1
    if first is not None:
        lam = first.costate0
        out.append(_record(first))
        if queue is not None:
            queue.put(1)
    scale = np.array([1.0, 1.0, 1.0, 1.0]) * settings.step
    bounds = np.array([settings.y_bound, settings.v_bound, np.inf, settings.omega_bound])
    while len(out) < settings.trajectories and attempts < 6 * settings.trajectories + 10:
        proposal = np.clip(x + rng.normal(0.0, 1.0, 4) * scale, -bounds, bounds)
        # Continuation: on failure, retry closer to the last solved start.
        for fraction in (1.0, 0.5, 0.25):
            attempts += 1
            candidate = x + fraction * (proposal - x)
            traj = solve(problem, candidate, lam)
            if traj is not None:
                x, lam = candidate, traj.costate0
                out.append(_record(traj))
                if queue is not None:
                    queue.put(1)
                break
    return out, attempts


def _record(traj: Any) -> dict[str, Any]:
    return {"states": traj.states, "controls": traj.controls, "costates": traj.costates,
            "time_to_go": traj.horizon - traj.times, "residual": traj.residual,
            "hamiltonian_spread": traj.hamiltonian_spread, "x0": traj.x0}


WALKS = 2  # random walks per dataset, whatever the worker count: the data depend on the seed only


def generate_dataset(trajectories: int, seed: int, workers: int = 2, u_max: float = 2.0,
                     alpha: float = 0.0, progress: Callable[[str], None] | None = None,
                     walks: int = WALKS, executor: Executor | None = None) -> dict[str, Any]:
    """State–control pairs from optimal trajectories: ``walks`` random walks (walk k seeded
    seed·1000 + k, its share of the trajectories fixed), run on up to ``workers`` processes (or on
    ``executor``: a Dask cluster's, say, with progress per finished walk) and concatenated in walk
    order, so the dataset depends on the seed and the walk count, never on who ran the walks."""
    per = [trajectories // walks + (1 if k < trajectories % walks else 0) for k in range(walks)]
    settings = [WalkSettings(n, seed * 1000 + k, u_max=u_max, alpha=alpha) for k, n in enumerate(per) if n > 0]
    start = time.perf_counter()
    if executor is not None:
        futures = [executor.submit(_walk, s) for s in settings]
        results = []
        for k, future in enumerate(futures):
            results.append(future.result())
            if progress:
                progress(f"walk {k + 1}/{len(futures)} done ({sum(len(w) for w, _ in results)} trajectories)")
    elif len(settings) == 1 or workers <= 1:
        results = [_walk(s) for s in settings]
    else:
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager, ctx.Pool(min(workers, len(settings))) as pool:
            queue = manager.Queue()
            pending = [pool.apply_async(_walk, (s, queue)) for s in settings]
            done = 0
            while not all(r.ready() for r in pending):
                try:
                    done += queue.get(timeout=0.5)
                except queue_module.Empty:  # nothing new in the last half second
                    continue
                if progress and (done % 10 == 0 or done == trajectories):
                    progress(f"{done}/{trajectories} optimal trajectories")
            results = [r.get() for r in pending]
    trajs = [t for walk, _ in results for t in walk]
    solves = sum(a for _, a in results)
    states = np.concatenate([t["states"] for t in trajs])
    controls = np.concatenate([t["controls"] for t in trajs])
    return {
        "states": states, "controls": controls,
        # Costates and time to go per pair: a solve from a state near a pair starts from them (DAgger).
        "costates": np.concatenate([t["costates"] for t in trajs]),
        "time_to_go": np.concatenate([t["time_to_go"] for t in trajs]),
        "trajectory_index": np.concatenate([np.full(len(t["controls"]), i) for i, t in enumerate(trajs)]),
        "starts": np.array([t["x0"] for t in trajs]),
        "trajectories": len(trajs), "solves": solves,
        "max_residual": float(max(t["residual"] for t in trajs)),
        "max_hamiltonian_spread": float(max(t["hamiltonian_spread"] for t in trajs)),
        "seconds": time.perf_counter() - start,
        "sha256": dataset_digest(states, controls),
    }


def dataset_digest(states: Array, controls: Array) -> str:
    """SHA-256 of the pairs as float64 bytes: what the provenance records, what a rerun must match."""
    import hashlib

    digest = hashlib.sha256()
    for a in (states, controls):
        digest.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return digest.hexdigest()


# --- the network: forward, backward, Adam ----------------------------------------------------------
def init_params(sizes: list[int], rng: np.random.Generator) -> list[Array]:
    params: list[Array] = []
    for n_in, n_out in zip(sizes, sizes[1:]):
        limit = math.sqrt(6.0 / (n_in + n_out))  # Glorot uniform
        params += [rng.uniform(-limit, limit, (n_in, n_out)), np.zeros(n_out)]
    return params


def forward(params: list[Array], x: Array, scale: float) -> tuple[Array, list[tuple[Array, Array]]]:
    """Output and, per layer, (input activation, softplus'(pre-activation)) for the gradient."""
    h = x
    cache = []
    layers = len(params) // 2
    for k in range(layers):
        z = h @ params[2 * k] + params[2 * k + 1]
        if k < layers - 1:
            e = np.exp(-np.abs(z))  # shared by softplus and its derivative
            slope = np.where(z >= 0, 1.0, e) / (1.0 + e)
            cache.append((h, slope))
            h = np.maximum(z, 0.0) + np.log1p(e)
        else:
            t = np.tanh(z)
            cache.append((h, t))
            h = scale * t
    return h[:, 0], cache


def loss_and_grad(params: list[Array], x: Array, target: Array, scale: float) -> tuple[float, list[Array]]:
    """Mean squared error and its gradient with respect to every parameter."""
    out, cache = forward(params, x, scale)
    n = len(target)
    err = out - target
    loss = float(np.mean(err**2))
    layers = len(params) // 2
    grads: list[Array] = [np.empty(0)] * len(params)
    t = cache[-1][1]
    delta = (2.0 / n) * err[:, None] * scale * (1.0 - t * t)
    for k in range(layers - 1, -1, -1):
        h_in, _ = cache[k]
        grads[2 * k] = h_in.T @ delta
        grads[2 * k + 1] = delta.sum(axis=0)
        if k > 0:
            delta = (delta @ params[2 * k].T) * cache[k - 1][1]
    return loss, grads


@dataclass
class TrainResult:
    params: list[Array]
    mean: Array
    std: Array
    train_mse: float
    test_mse: float
    iterations: int
    seconds: float
    heldout: dict[str, Any] | None = None  # the held-out trajectories' errors (trajectory-level split)
    held_groups: NDArray[np.int64] | None = None  # which trajectories were held out


def train(features: Array, targets: Array, scale: float, *, iterations: int, seed: int,
          batch: int = 256, learning_rate: float = 1e-3, hidden: tuple[int, ...] = (50, 50, 50),
          final_learning_rate: float | None = None, groups: NDArray[np.int64] | None = None,
          held_out: float = 0.1, initial: TrainResult | None = None,
          progress: Callable[[str], None] | None = None) -> TrainResult:
    """Adam on mini-batches; 90 % of the pairs train, 10 % test (split by a seeded permutation).

    With ``groups`` (the trajectory of each pair), a share ``held_out`` of the *trajectories* is
    set aside first (seeded), whole: the pair split is made on the rest, as the paper's, and the
    held-out trajectories measure what the pair split cannot (every pair-split test pair has a
    training neighbour 0.01 s away). With ``final_learning_rate`` the rate decays from
    ``learning_rate`` along a cosine (a constant rate leaves the loss at Adam's noise floor).
    With ``initial``, training continues from its weights and keeps its input normalization
    (DAgger's rounds: the network's inputs mean the same throughout) and its held-out
    trajectories (they stay out of every round); Adam's moments start at 0.
    """
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    pool = np.arange(len(targets))
    held = np.zeros(0, dtype=np.int64)
    out_groups: NDArray[np.int64] | None = None
    if groups is not None:
        names = np.unique(groups)
        k = max(1, round(held_out * len(names))) if len(names) > 1 else 0
        out_groups = (np.random.default_rng(seed + 1).choice(names, size=k, replace=False)
                      if initial is None or initial.held_groups is None else initial.held_groups)
        mask = np.isin(groups, out_groups)
        held, pool = np.flatnonzero(mask), np.flatnonzero(~mask)
    order = pool[rng.permutation(len(pool))]
    n_train = int(0.9 * len(order))
    tr, te = order[:n_train], order[n_train:]
    if initial is None:
        mean = features[tr].mean(axis=0)
        std = features[tr].std(axis=0)
        std = np.where(std > 1e-12, std, 1.0)
        start_params = init_params([features.shape[1], *hidden, 1], rng)
    else:
        mean, std, start_params = initial.mean, initial.std, initial.params
    X = (features - mean) / std
    shapes = [p.shape for p in start_params]
    flat = np.concatenate([p.ravel() for p in start_params])
    # One flat vector with views per layer: Adam is a handful of vector operations per step.
    params, offset = [], 0
    for shape in shapes:
        size = int(np.prod(shape))
        params.append(flat[offset:offset + size].reshape(shape))
        offset += size
    m, v = np.zeros_like(flat), np.zeros_like(flat)
    b1, b2, eps = 0.9, 0.999, 1e-8
    for it in range(1, iterations + 1):
        idx = tr[rng.integers(0, n_train, batch)]
        loss, grads = loss_and_grad(params, X[idx], targets[idx], scale)
        g = np.concatenate([gk.ravel() for gk in grads])
        m *= b1
        m += (1 - b1) * g
        v *= b2
        v += (1 - b2) * g * g
        rate = learning_rate
        if final_learning_rate is not None:
            rate = final_learning_rate + 0.5 * (learning_rate - final_learning_rate) * (
                1 + math.cos(math.pi * it / iterations))
        step = rate * math.sqrt(1 - b2**it) / (1 - b1**it)
        flat -= step * m / (np.sqrt(v) + eps)
        if progress and it % max(1, iterations // 20) == 0:
            progress(f"iteration {it}/{iterations}, batch MSE {loss:.3e}")

    def mse(rows: NDArray[np.int64]) -> float:
        out, _ = forward(params, X[rows], scale)
        return float(np.mean((out - targets[rows]) ** 2))

    heldout: dict[str, Any] | None = None
    if groups is not None and len(held):
        out, _ = forward(params, X[held], scale)
        error = (out - targets[held]) ** 2
        per = np.array([error[groups[held] == g].mean() for g in np.unique(groups[held])])
        heldout = {"trajectories": int(len(per)), "pairs": int(len(held)), "mse": float(error.mean()),
                   "per_trajectory_mse": {"median": float(np.median(per)), "p90": float(np.quantile(per, 0.9)),
                                          "max": float(per.max())}}
    return TrainResult([p.copy() for p in params], mean, std, mse(tr), mse(te) if len(te) else float("nan"),
                       iterations, time.perf_counter() - start, heldout,
                       out_groups)


def to_mlp(result: TrainResult, scale: float) -> Mlp:
    weights = tuple(result.params[0::2])
    biases = tuple(result.params[1::2])
    return Mlp(weights, biases, result.mean, result.std, scale)


# --- the pipeline ----------------------------------------------------------------------------------
PAPER = {"pairs": 354_918, "train_mse": 2.1445e-3, "test_mse": 2.2745e-3}


def mirror(states: Array, controls: Array) -> tuple[Array, Array]:
    """The cart-pole is symmetric under (y, v, θ, ω, u) → −(y, v, θ, ω, u): double the data."""
    return np.concatenate([states, -states]), np.concatenate([controls, -controls])


def save_dataset(path: Path, data: dict[str, Any]) -> None:
    arrays = {k: np.asarray(v) for k, v in data.items()}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    write_file(path, buffer.getvalue(), "dataset")


MAX_DATASET_BYTES = 2**30   # a dataset's arrays, inflated: 10⁷ pairs with their costates

# What a dataset written by `train --data` holds: (key, kind, shape) with N the pairs and T the
# trajectories; kind "f" is a float array, "i" an integer one, "U" a string.
_DATASET_SCHEMA: tuple[tuple[str, str, tuple[str | int, ...]], ...] = (
    ("states", "f", ("N", 4)), ("controls", "f", ("N",)), ("costates", "f", ("N", 4)),
    ("time_to_go", "f", ("N",)), ("trajectory_index", "i", ("N",)), ("starts", "f", ("T", 4)),
    ("trajectories", "i", ()), ("solves", "i", ()), ("max_residual", "f", ()),
    ("max_hamiltonian_spread", "f", ()), ("seconds", "f", ()),
)


class DatasetFormatError(BtlangError):
    """A `--data` file that is not a dataset `train` wrote: refused before any of it is used."""


def load_dataset(path: Path) -> dict[str, Any]:
    """A dataset written by :func:`save_dataset`, validated: a regular file, its inflated size
    read from the zip directory before anything is read, no pickled objects, every key of the
    schema with its kind and a shape consistent with the others, finite numbers, trajectory
    indices within the trajectories. Every problem is a :class:`DatasetFormatError`."""
    shown = str(path)
    if not path.is_file():
        raise DatasetFormatError(f"--data {shown}: not a regular file")
    try:
        if not zipfile.is_zipfile(path):
            raise DatasetFormatError(f"--data {shown}: not an .npz dataset (train --data FILE writes one)")
        with zipfile.ZipFile(path) as archive:
            inflated = sum(info.file_size for info in archive.infolist())
            # Each array's header against its bytes, before numpy allocates (as for weights).
            for info in archive.infolist():
                claimed_elements(archive, info, shown)
        if inflated > MAX_DATASET_BYTES:
            raise DatasetFormatError(f"--data {shown}: inflates to {inflated / 2**20:,.0f} MiB, more than the "
                                     f"{MAX_DATASET_BYTES // 2**20:,} MiB btlang reads")
        with np.load(path, allow_pickle=False) as d:
            data: dict[str, Any] = {k: np.asarray(d[k]) for k in d.files}
    except DatasetFormatError:
        raise
    except MlpFormatError as err:  # an array's header claims more than the file holds
        raise DatasetFormatError(f"--data {shown}: {err.args[0].split(': ', 1)[-1]}") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, RuntimeError) as err:
        reason = "it holds Python objects, which btlang never unpickles" if "pickle" in str(err) else str(err)
        raise DatasetFormatError(f"--data {shown}: not a readable dataset ({reason})") from None
    sizes: dict[str, int] = {}
    for key, kind, shape in _DATASET_SCHEMA:
        if key not in data:
            raise DatasetFormatError(f"--data {shown}: no array '{key}'; the file holds "
                                     f"{', '.join(sorted(data)) or 'nothing'} (train --data FILE writes a dataset)")
        a = data[key]
        wanted = "floats" if kind == "f" else "integers"
        if a.dtype.kind not in (("f", "i", "u") if kind == "f" else ("i", "u")):
            raise DatasetFormatError(f"--data {shown}: '{key}' holds {a.dtype} values, expected {wanted}")
        if a.ndim != len(shape) or any(isinstance(s, int) and n != s for n, s in zip(a.shape, shape)):
            raise DatasetFormatError(f"--data {shown}: '{key}' has shape {a.shape}, expected "
                                     f"({', '.join(map(str, shape))})")
        for n, s in zip(a.shape, shape):
            if isinstance(s, str) and sizes.setdefault(s, n) != n:
                raise DatasetFormatError(f"--data {shown}: '{key}' has {n} rows where the other arrays have "
                                         f"{sizes[s]}")
        if not np.all(np.isfinite(a)):
            raise DatasetFormatError(f"--data {shown}: '{key}' holds non-finite values")
    if sizes.get("N", 0) == 0:
        raise DatasetFormatError(f"--data {shown}: the dataset holds no state-control pairs")
    index = data["trajectory_index"]
    if int(data["trajectories"]) != sizes["T"] or index.min() < 0 or index.max() >= sizes["T"]:
        raise DatasetFormatError(f"--data {shown}: trajectory_index does not number the {sizes['T']} trajectories")
    for key in ("trajectories", "solves"):
        data[key] = int(data[key])
    for key in ("max_residual", "max_hamiltonian_spread", "seconds"):
        data[key] = float(data[key])
    if "sha256" in data:
        data["sha256"] = str(data["sha256"])
    return data
