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
import os
import platform
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from btlang.errors import BtlangError
from btlang.output import write_output  # temp file + rename: a chunk file is whole or absent
from btlang.sim.campaign import Chunk
from btlang.version import __version__

MANIFEST = "manifest.json"
LOCK = ".lock"
FORMAT = 2  # 2: every run also records when its state escaped (escape_time)
# What makes two campaigns the same: their chunks then hold the same numbers.
IDENTITY = ("format", "spec_sha256", "files_sha256", "seed", "samples", "chunk_size", "starts", "t_max", "dt",
            "runs")


# What one chunk holds, per run: every array has one value per start.
RUN_FIELDS = {"time_to_goal": "f", "in_goal_at_end": "b", "entered_unsafe": "b", "min_margin": "f",
              "final_cost": "f", "switches": "iu", "max_switches_per_second": "iu", "escape_time": "f"}


def chunk_bytes_limit(size: int, runs: int) -> int:
    """The most a valid chunk file can inflate to: its starts (at most 64 states) and every run's
    per-start arrays, 8 bytes a value, with room for the archive's headers."""
    return 8 * size * (64 + runs * len(RUN_FIELDS)) + 2**20


def _validated(data: Any, chunk: Chunk, names: list[str]) -> dict[str, Any] | None:
    """The chunk's result if ``data`` is exactly what a chunk of ``chunk.size`` starts and the runs
    ``names`` holds; else None."""
    expected = {"index", "starts", "run_names"} | {f"run{j}.{k}" for j in range(len(names)) for k in RUN_FIELDS}
    if set(data.files) != expected:
        return None
    index, starts, run_names = data["index"], data["starts"], data["run_names"]
    if index.shape != () or int(index) != chunk.index or [str(n) for n in run_names] != names:
        return None
    if starts.dtype.kind != "f" or starts.ndim != 2 or starts.shape[0] != chunk.size or not np.isfinite(starts).all():
        return None
    runs: dict[str, dict[str, Any]] = {}
    for j, name in enumerate(names):
        fields = {}
        for key, kinds in RUN_FIELDS.items():
            value = data[f"run{j}.{key}"]
            if value.dtype.kind not in kinds or value.shape != (chunk.size,):
                return None
            fields[key] = value
        runs[name] = fields
    return {"index": chunk.index, "starts": starts, "runs": runs}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
        "period": spec.period, "runs": [[name, only] for name, only in runs], "label": label,
        "chunks": [{"index": c.index, "size": c.size, "seed": c.seed} for c in chunks],
        "versions": {"btlang": __version__, "numpy": np.__version__, "python": platform.python_version()},
    }


@dataclass
class CampaignDir:
    path: Path
    manifest: dict[str, Any]

    @classmethod
    def open(cls, path: str | Path, manifest: dict[str, Any]) -> "CampaignDir":
        """DIR for this campaign, held by this run until :meth:`release`: created (its parent must
        exist), or reused when its manifest names the same campaign; a folder holding anything
        else is refused, and so is one another live run holds."""
        root = Path(path)
        if root.is_symlink() or (root.exists() and not root.is_dir()):
            raise BtlangError(f"--campaign {path}: not a folder (give a new path or a campaign folder)")
        if not root.exists():
            if not root.parent.is_dir():
                raise BtlangError(f"--campaign {path}: the folder {root.parent} does not exist")
            try:
                root.mkdir()
            except FileExistsError:
                pass  # another run made it a moment ago: its lock decides below
        store = cls(root, manifest)
        store.lock()
        try:
            existing = root / MANIFEST
            if existing.exists():
                old = cls.read_manifest(root)
                differ = [k for k in IDENTITY if old.get(k) != manifest.get(k)]
                if differ:
                    raise BtlangError(f"--campaign {path} holds a different campaign ({', '.join(differ)} "
                                      "differ): give another folder, or the same command that started it")
                store.manifest = old
                return store
            if any(p.name != LOCK for p in root.iterdir()):
                raise BtlangError(f"--campaign {path}: the folder is not empty and holds no campaign "
                                  f"({MANIFEST}): give a new or empty folder")
            write_output(json.dumps(manifest, indent=2) + "\n", str(existing), sys.stdout, "--campaign")
            return store
        except BaseException:
            store.release()
            raise

    def lock(self) -> None:
        """Hold the folder for this run: a lock file created exclusively, naming the process. A
        lock whose process is gone is stale and taken over; a live one refuses the run."""
        lock = self.path / LOCK
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
            except FileExistsError:
                try:
                    pid = int(lock.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid > 0 and _alive(pid):
                    raise BtlangError(f"--campaign {self.path}: another run (process {pid}) is using this folder; "
                                      "wait for it, or stop it") from None
                lock.unlink(missing_ok=True)  # stale: its run is gone
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            self._locked = True
            return
        raise BtlangError(f"--campaign {self.path}: cannot take the folder's lock ({lock})")

    def release(self) -> None:
        if getattr(self, "_locked", False):
            (self.path / LOCK).unlink(missing_ok=True)
            self._locked = False

    @staticmethod
    def read_manifest(root: Path) -> dict[str, Any]:
        try:
            manifest = json.loads((root / MANIFEST).read_text())
        except (OSError, ValueError) as err:
            raise BtlangError(f"{root}: no readable campaign manifest ({MANIFEST}): {err}") from None
        if isinstance(manifest, dict) and type(manifest.get("format")) is int and manifest["format"] < FORMAT:
            raise BtlangError(f"{root / MANIFEST}: a campaign of an older format ({manifest['format']}; this btlang "
                              f"reads {FORMAT}): run it again into a new folder")
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or "chunks" not in manifest:
            raise BtlangError(f"{root / MANIFEST}: not a btlang campaign manifest (format {FORMAT})")
        runs = manifest.get("runs")
        if not (isinstance(runs, list) and runs and all(isinstance(r, list) and len(r) == 2 and isinstance(r[0], str)
                                                        and (r[1] is None or isinstance(r[1], str)) for r in runs)):
            raise BtlangError(f"{root / MANIFEST}: damaged: its runs are not a list of [name, controller or null]")
        return manifest

    @property
    def chunks(self) -> list[Chunk]:
        """The manifest's chunks, checked to be 0, 1, … once each, of positive sizes adding up to
        the campaign's sample count (a hand-edited manifest must not count a chunk twice)."""
        raw = self.manifest.get("chunks")
        try:
            chunks = [Chunk(int(c["index"]), int(c["size"]), int(c["seed"])) for c in raw]  # type: ignore[union-attr]
            samples = int(self.manifest["samples"])
        except (TypeError, KeyError, ValueError):
            raise BtlangError(f"{self.path / MANIFEST}: damaged: its chunks are not a list of index, size and "
                              "seed") from None
        if [c.index for c in chunks] != list(range(len(chunks))) or any(c.size <= 0 for c in chunks) \
                or sum(c.size for c in chunks) != samples:
            raise BtlangError(f"{self.path / MANIFEST}: damaged: its chunks are not 0…{len(chunks) - 1} once each "
                              f"with sizes adding up to its {samples} samples")
        return chunks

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
        """The chunk's result, or None when its file is absent or is not exactly this chunk's data
        (then the chunk runs again, or `report` names it): validated against the schema — the
        keys, dtypes and shapes a chunk of this size and these runs has, finite starts — with the
        zip directory's sizes checked before anything is read."""
        path = self.chunk_file(chunk.index)
        if not path.is_file() or path.is_symlink():
            return None
        names = [str(name) for name, _ in self.manifest["runs"]]
        try:
            with zipfile.ZipFile(path) as archive:
                inflated = sum(info.file_size for info in archive.infolist())
            if inflated > chunk_bytes_limit(chunk.size, len(names)):
                return None
            with np.load(path, allow_pickle=False) as data:
                return _validated(data, chunk, names)
        except (OSError, ValueError, KeyError, IndexError, EOFError, TypeError, zipfile.BadZipFile):
            return None  # a damaged file: the chunk runs again
