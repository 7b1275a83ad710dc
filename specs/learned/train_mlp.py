"""Regenerate specs/learned/mlp.npz and its provenance: a small MLP cloned from the smooth law
u = -tanh(x) for the cart on a rail of specs/learned_leaf.yaml (x' = u, |u| <= 1).

    python specs/learned/train_mlp.py            # writes mlp.npz and mlp.provenance.json here
    python specs/learned/train_mlp.py --check    # retrains and compares with the shipped files

Training pairs are states drawn uniformly from the rail (seeded); the error is measured on a
fresh set of states from another seed, which the training never saw (with one state variable
and an exact target there is no trajectory structure to leak through a split of pairs).
The network is btlang's own numpy MLP (btlang.learn.train): softplus hidden layers, a tanh output.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from btlang.learn.train import to_mlp, train

HERE = Path(__file__).resolve().parent
SETTINGS: dict[str, Any] = {"seed": 0, "test_seed": 1, "pairs": 4096, "test_pairs": 4096, "rail": [-10.0, 10.0],
                            "hidden": [16, 16], "iterations": 3000, "batch": 256, "learning_rate": 1e-2,
                            "final_learning_rate": 1e-4}


def expert(x: np.ndarray) -> np.ndarray:
    return -np.tanh(x)


def build(settings: dict[str, Any] = SETTINGS) -> tuple[Any, dict[str, Any]]:
    """The trained network and its provenance (deterministic for given settings)."""
    lo, hi = settings["rail"]
    x = np.random.default_rng(settings["seed"]).uniform(lo, hi, (settings["pairs"], 1))
    result = train(x, expert(x[:, 0]), 1.0, iterations=settings["iterations"], seed=settings["seed"],
                   batch=settings["batch"], learning_rate=settings["learning_rate"],
                   final_learning_rate=settings["final_learning_rate"], hidden=tuple(settings["hidden"]))
    mlp = to_mlp(result, 1.0)
    x_test = np.random.default_rng(settings["test_seed"]).uniform(lo, hi, (settings["test_pairs"], 1))
    err = mlp(x_test)[:, 0] - expert(x_test[:, 0])
    provenance = {
        "command": "python specs/learned/train_mlp.py",
        "expert": "u = -tanh(x)",
        **settings,
        "train_mse": result.train_mse,
        "fresh_states_mse": float(np.mean(err**2)),
        "fresh_states_max_abs_error": float(np.max(np.abs(err))),
        "architecture": {"inputs": 1, "hidden": settings["hidden"], "activation": "softplus", "output": "tanh"},
    }
    return mlp, provenance


def reproduces(mlp: Any, provenance: dict[str, Any], rtol: float = 1e-9) -> bool:
    """Do a retrained network and provenance match the shipped files? To rounding: another
    machine's BLAS may sum in another order."""
    shipped = json.loads((HERE / "mlp.provenance.json").read_text())
    fresh = json.loads(json.dumps(provenance))
    if shipped.keys() != fresh.keys():
        return False
    for key, value in shipped.items():
        if isinstance(value, float):
            if not np.isclose(value, fresh[key], rtol=1e-6, atol=0.0):
                return False
        elif value != fresh[key]:
            return False
    with np.load(HERE / "mlp.npz") as data:
        return all(np.allclose(data[f"W{i}"], w, rtol=rtol, atol=1e-12) for i, w in enumerate(mlp.weights))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="retrain and compare with the shipped files")
    args = parser.parse_args(argv)
    mlp, provenance = build()
    if args.check:
        same = reproduces(mlp, provenance)
        print("reproduced" if same else "differs from the shipped files")
        return 0 if same else 1
    mlp.save(HERE / "mlp.npz")
    (HERE / "mlp.provenance.json").write_text(json.dumps(provenance, indent=2) + "\n")
    print(f"wrote {HERE / 'mlp.npz'}: fresh-state MSE {provenance['fresh_states_mse']:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
