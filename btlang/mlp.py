"""Multilayer perceptrons as data: weights in an .npz file, inference as a few numpy matmuls.

File format (all float arrays): ``W0, b0, W1, b1, ..., Wk, bk`` with ``Wi`` of shape
``(n_in_i, n_out_i)``; hidden layers use softplus, the output ``scale * tanh``. Optional
``input_mean`` and ``input_std`` (shape ``(n_in,)``) normalise the inputs first.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


class MlpFormatError(ValueError):
    """The weights file is missing, unreadable or has inconsistent shapes."""


BLOCK_ROWS = 256      # rows per pass through the layers (see Mlp.__call__)
SOFTPLUS_TAIL = 40.0   # exp(-40) = 4.2e-18: a normal float; below it e^-|z| would go subnormal


def softplus(z: NDArray[np.floating], out: NDArray[np.floating] | None = None) -> NDArray[np.floating]:
    """log(1 + e^z) without overflow and without subnormals: max(z, 0) + log1p(e^-min(|z|, 40)).

    Past |z| = 40 the true tail e^-|z| is below 4.3e-18 and is replaced by log1p(e^-40) ≈ 4.2e-18,
    an absolute error under 4.3e-18; the plain form lets e^-|z| underflow into subnormals for
    |z| > 708 (8–42 % of the shipped MLP's pre-activations on B1 states), which numpy computes
    several times slower. ``out`` (same shape as z) receives the result without a new array."""
    t = np.abs(z)
    np.minimum(t, SOFTPLUS_TAIL, out=t)
    np.negative(t, out=t)
    np.exp(t, out=t)
    np.log1p(t, out=t)
    result = np.maximum(z, 0.0, out=out)
    result += t
    return result


@dataclass(frozen=True)
class Mlp:
    weights: tuple[NDArray[np.floating], ...]
    biases: tuple[NDArray[np.floating], ...]
    input_mean: NDArray[np.float64]
    input_std: NDArray[np.float64]
    scale: float = 1.0
    precision: str = "float64"  # the layers' arithmetic; inputs are normalized in float64 first

    @property
    def n_inputs(self) -> int:
        return int(self.weights[0].shape[0])

    @property
    def n_outputs(self) -> int:
        return int(self.weights[-1].shape[1])

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        return tuple(int(w.shape[1]) for w in self.weights[:-1])

    def __call__(self, x: NDArray[np.floating]) -> NDArray[np.float64]:
        """Outputs for a batch ``x`` of shape (N, n_inputs): shape (N, n_outputs).

        Rows go through the layers in blocks of BLOCK_ROWS, so that a block's activations (256 × 50
        floats) stay in the core's cache through the seven elementwise passes of each layer, which
        is faster than whole-batch passes (benchmarks/bench_mlp.py measures the forward pass). The
        block size is fixed, so results never depend on how a batch is split across workers."""
        rows: NDArray[np.float64] = np.asarray(x, dtype=np.float64)
        if len(rows) <= BLOCK_ROWS:
            return self._forward(rows)
        out = np.empty((len(rows), self.n_outputs))
        for start in range(0, len(rows), BLOCK_ROWS):
            out[start:start + BLOCK_ROWS] = self._forward(rows[start:start + BLOCK_ROWS])
        return out

    def _forward(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        h: NDArray[np.floating] = (x - self.input_mean) / self.input_std
        if self.precision != "float64":
            h = h.astype(self.precision)
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            z = h @ w
            z += b
            h = softplus(z, out=z)   # in place: one buffer per layer, no temporaries for the sum
        out = h @ self.weights[-1]
        out += self.biases[-1]
        np.tanh(out, out=out)
        out *= self.scale
        return out.astype(np.float64, copy=False)

    def with_scale(self, scale: float) -> "Mlp":
        return Mlp(self.weights, self.biases, self.input_mean, self.input_std, float(scale), self.precision)

    def with_precision(self, precision: str) -> "Mlp":
        """The same network computing in ``precision`` ("float64" or "float32"): the weights are
        cast once, here. float32 halves the memory traffic and uses numpy's SIMD exp; the
        closed-loop effect is measured in benchmarks/bench_mlp.py."""
        if precision == self.precision:
            return self
        dtype = np.dtype(precision)
        return Mlp(tuple(w.astype(dtype) for w in self.weights), tuple(b.astype(dtype) for b in self.biases),
                   self.input_mean, self.input_std, self.scale, precision)

    def to_bytes(self) -> bytes:
        """The weights file's content (an .npz archive)."""
        arrays: dict[str, NDArray[np.floating]] = {}
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"W{i}"], arrays[f"b{i}"] = w, b
        arrays["input_mean"], arrays["input_std"] = self.input_mean, self.input_std
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)  # type: ignore[arg-type]
        return buffer.getvalue()

    def save(self, path: str | Path) -> None:
        """Write the weights file atomically; never through a symlink (btlang.output)."""
        from btlang.output import write_file

        write_file(path, self.to_bytes(), "weights file")


MAX_WEIGHTS_BYTES = 256 * 2**20   # uncompressed: a small file that inflates to gigabytes is refused
# Numbers in all arrays: the forward pass holds activations of BLOCK_ROWS × the widest layer in
# float64, so 10⁸ float16 weights (under the byte cap) would ask for tens of GiB.
MAX_PARAMETERS = 20_000_000


def claimed_elements(archive: zipfile.ZipFile, info: zipfile.ZipInfo, shown: str) -> int:
    """The element count a member's .npy header claims, checked against the bytes it holds
    before numpy allocates anything (a 4 kB file may claim 10¹³ elements)."""
    with archive.open(info) as fh:
        try:
            version = np.lib.format.read_magic(fh)
            read = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            if version not in read:
                raise ValueError(version)
            shape, _, dtype = read[version](fh)  # bounded: numpy refuses headers over 10 000 bytes
        except (ValueError, OSError, EOFError):
            raise MlpFormatError(f"weights file '{shown}': {info.filename} is not an .npy array") from None
    count = int(np.prod(shape, dtype=object)) if shape else 1
    if count * max(dtype.itemsize, 1) > info.file_size:
        raise MlpFormatError(f"weights file '{shown}': {info.filename} claims {count:,} numbers but holds "
                             f"{info.file_size:,} bytes")
    return count


def load_mlp(path: str | Path, display: str | None = None) -> Mlp:
    """Load and validate a weights file; every problem is an :class:`MlpFormatError`.

    ``display`` is how messages name the file (the path as the spec wrote it).
    """
    p = Path(path)
    p_shown = display or str(p)
    try:
        exists = p.is_file()
    except (OSError, RuntimeError) as err:   # a symlink loop, a name too long, ...
        raise MlpFormatError(f"weights file '{p_shown}' cannot be opened ({err})") from None
    if not exists:
        if p.exists():  # /dev/zero, a FIFO, a folder: never opened (a FIFO would block)
            raise MlpFormatError(f"weights file '{p_shown}' is not a regular file")
        raise MlpFormatError(f"weights file '{display or p}' does not exist (looked for {p})")
    try:
        if not zipfile.is_zipfile(p):
            raise MlpFormatError(f"weights file '{p_shown}' is not an .npz archive (save it with numpy.savez)")
        with zipfile.ZipFile(p) as archive:
            inflated = sum(info.file_size for info in archive.infolist())
            if inflated > MAX_WEIGHTS_BYTES:
                raise MlpFormatError(f"weights file '{p_shown}' inflates to {inflated / 2**20:.0f} MiB, more than "
                                     f"the {MAX_WEIGHTS_BYTES // 2**20} MiB btlang reads")
            elements = sum(claimed_elements(archive, info, p_shown) for info in archive.infolist())
        if elements > MAX_PARAMETERS:
            raise MlpFormatError(f"weights file '{p_shown}' holds {elements:,} numbers, more than the "
                                 f"{MAX_PARAMETERS:,} btlang runs")
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except MlpFormatError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, RuntimeError) as err:
        raise MlpFormatError(f"weights file '{p_shown}' is not a readable .npz file ({err})") from None
    layers = 0
    while f"W{layers}" in arrays:
        layers += 1
    if layers == 0:
        raise MlpFormatError(f"weights file '{p_shown}' has no layer arrays W0, b0, ...")
    weights: list[NDArray[np.float64]] = []
    biases: list[NDArray[np.float64]] = []
    for i in range(layers):
        if f"b{i}" not in arrays:
            raise MlpFormatError(f"weights file '{p_shown}': W{i} has no bias b{i}")
        w, b = arrays[f"W{i}"], arrays[f"b{i}"]
        if w.ndim != 2 or b.ndim != 1 or b.shape[0] != w.shape[1]:
            raise MlpFormatError(
                f"weights file '{p_shown}': layer {i} has W{i} {w.shape} and b{i} {b.shape}; "
                "expected W (n_in, n_out) and b (n_out,)"
            )
        if i > 0 and w.shape[0] != weights[-1].shape[1]:
            raise MlpFormatError(
                f"weights file '{p_shown}': W{i} takes {w.shape[0]} inputs but layer {i - 1} gives "
                f"{weights[-1].shape[1]}"
            )
        if not (np.issubdtype(w.dtype, np.floating) and np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise MlpFormatError(f"weights file '{p_shown}': layer {i} has non-finite or non-float values")
        weights.append(w.astype(np.float64))
        biases.append(b.astype(np.float64))
    n_in = weights[0].shape[0]
    mean = arrays.get("input_mean", np.zeros(n_in)).astype(np.float64)
    std = arrays.get("input_std", np.ones(n_in)).astype(np.float64)
    if mean.shape != (n_in,) or std.shape != (n_in,) or not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std))
                                                              and np.all(std > 0)):
        raise MlpFormatError(f"weights file '{p_shown}': input_mean/input_std must be finite, of shape ({n_in},), "
                             "with std > 0")
    return Mlp(tuple(weights), tuple(biases), mean, std)
