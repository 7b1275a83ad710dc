"""A campaign on disk: ``simulate --campaign DIR`` keeps a manifest and one ``.npz`` per
finished chunk, written as each chunk finishes. Re-running the same command with the same DIR
loads the finished chunks and runs only the rest, so an interrupted campaign (Ctrl-C, a killed
worker, a lost machine) loses nothing that was written; ``btlang report DIR`` summarizes from the
files alone.

The manifest names the campaign: the spec's bytes and every weights file it loads (SHA-256), the
seed, the sample count, the chunk size, the start region, t_max, dt and the runs. A DIR that holds
a different campaign is refused rather than mixed. Each chunk file is written to a temporary name
and renamed, so a chunk file is either whole or absent; one that does not load (or does not match
its chunk) is run again.
"""

from __future__ import annotations

import hashlib
import io
import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from btlang.version import __version__
from btlang.sim.campaign import Chunk
from btlang.errors import BtlangError
from btlang.output import write_output  # temp file + rename: a chunk file is whole or absent

MANIFEST = "manifest.json"
FORMAT = 1
# What makes two campaigns the same: their chunks then hold the same numbers.
IDENTITY = ("format", "spec_sha256", "files_sha256", "seed", "samples", "chunk_size", "starts", "t_max", "dt",
            "runs")


def spec_digests(spec: Any, spec_path: str) -> tuple[str, dict[str, str]]:
    """SHA-256 of the spec file and of each weights file its controllers load."""
    from btlang.lang.spec import MlpControllerSpec, OnnxControllerSpec

    files = {}
    for name, ctrl in spec.controllers.items():
        if isinstance(ctrl, MlpControllerSpec | OnnxControllerSpec):
            files[name] = hashlib.sha256(Path(ctrl.path).read_bytes()).hexdigest()
    return hashlib.sha256(Path(spec_path).read_bytes()).hexdigest(), files


def manifest_for(spec: Any, spec_path: str, seed: int, samples: int, chunk_size: int, starts: str | None,
                 t_max: float, dt: float, runs: tuple[tuple[str, str | None], ...], chunks: list[Chunk],
                 label: str) -> dict[str, Any]:
    digest, files = spec_digests(spec, spec_path)
    return {
        "format": FORMAT, "spec": spec_path, "spec_sha256": digest, "files_sha256": files, "seed": seed,
        "samples": samples, "chunk_size": chunk_size, "starts": starts, "t_max": t_max, "dt": dt,
        "runs": [[name, only] for name, only in runs], "label": label,
        "chunks": [{"index": c.index, "size": c.size, "seed": c.seed} for c in chunks],
        "versions": {"btlang": __version__, "numpy": np.__version__, "python": platform.python_version()},
    }


@dataclass
class CampaignDir:
    path: Path
    manifest: dict[str, Any]

    @classmethod
    def open(cls, path: str | Path, manifest: dict[str, Any]) -> "CampaignDir":
        """DIR for this campaign: created (its parent must exist), or reused when its manifest
        names the same campaign; a folder holding anything else is refused."""
        root = Path(path)
        if root.is_symlink() or (root.exists() and not root.is_dir()):
            raise BtlangError(f"--campaign {path}: not a folder (give a new path or a campaign folder)")
        existing = root / MANIFEST
        if root.exists():
            if existing.exists():
                old = cls.read_manifest(root)
                differ = [k for k in IDENTITY if old.get(k) != manifest.get(k)]
                if differ:
                    raise BtlangError(f"--campaign {path} holds a different campaign ({', '.join(differ)} "
                                      "differ): give another folder, or the same command that started it")
                return cls(root, old)
            if any(root.iterdir()):
                raise BtlangError(f"--campaign {path}: the folder is not empty and holds no campaign "
                                  f"({MANIFEST}): give a new or empty folder")
        else:
            if not root.parent.is_dir():
                raise BtlangError(f"--campaign {path}: the folder {root.parent} does not exist")
            root.mkdir()
        write_output(json.dumps(manifest, indent=2) + "\n", str(existing), sys.stdout, "--campaign")
        return cls(root, manifest)

    @staticmethod
    def read_manifest(root: Path) -> dict[str, Any]:
        try:
            manifest = json.loads((root / MANIFEST).read_text())
        except (OSError, ValueError) as err:
            raise BtlangError(f"{root}: no readable campaign manifest ({MANIFEST}): {err}") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or "chunks" not in manifest:
            raise BtlangError(f"{root / MANIFEST}: not a btlang campaign manifest (format {FORMAT})")
        return manifest

    @property
    def chunks(self) -> list[Chunk]:
        return [Chunk(int(c["index"]), int(c["size"]), int(c["seed"])) for c in self.manifest["chunks"]]

    def chunk_file(self, index: int) -> Path:
        return self.path / f"chunk-{index:05d}.npz"

    def save(self, result: dict[str, Any]) -> None:
        """One finished chunk, as one npz: the starts and every run's per-start arrays."""
        arrays: dict[str, Any] = {"index": np.int64(result["index"]), "starts": result["starts"],
                                  "run_names": np.array(list(result["runs"]))}
        for j, run in enumerate(result["runs"].values()):
            for key, value in run.items():
                arrays[f"run{j}.{key}"] = np.asarray(value)
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        write_output(buffer.getvalue(), str(self.chunk_file(result["index"])), sys.stdout, "--campaign")

    def load(self, chunk: Chunk) -> dict[str, Any] | None:
        """The chunk's result, or None when its file is absent or does not hold this chunk."""
        path = self.chunk_file(chunk.index)
        if not path.is_file() or path.is_symlink():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if int(data["index"]) != chunk.index or len(data["starts"]) != chunk.size:
                    return None
                names = [str(n) for n in data["run_names"]]
                runs: dict[str, dict[str, Any]] = {name: {} for name in names}
                for key in data.files:
                    if key.startswith("run") and "." in key:
                        j, field = key[3:].split(".", 1)
                        runs[names[int(j)]][field] = data[key]
                return {"index": chunk.index, "starts": data["starts"], "runs": runs}
        except (OSError, ValueError, KeyError, IndexError, EOFError):
            return None  # a damaged file: the chunk runs again
