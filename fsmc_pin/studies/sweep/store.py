"""The durable store of a sweep: manifest, append-only samples.jsonl, exclusive lock.

One folder per sweep. ``manifest.json`` holds the parameters and their hash
(written atomically before the first sample); ``samples.jsonl`` one fsync'd
line per finished sample, appended only by the process holding the
``flock`` on ``.lock``. A torn last line (a killed writer) counts as not done.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

from ...errors import InputError
from ...files import check_output_dir, write_atomic
from ..runner import FolderLock, RecordLog
from .inputs import controller_changes
from .params import params_hash

__all__ = [
    "metric_series",
    "MANIFEST",
    "SAMPLES",
    "LOCK",
    "SweepStore",
    "open_store",
    "check_store",
    "load_records",
]

#: The files of a sweep folder (see the module docstring).
MANIFEST = "manifest.json"
SAMPLES = "samples.jsonl"
LOCK = ".lock"


#: How a changed input fingerprint (``params["inputs"]``, :mod:`.inputs`) reads.
_INPUTS = {
    "urdf": "the robot's URDF file",
    "meshes": "the mesh files the robot's URDF references",
    "robot": "the resolved robot model (masses, inertias, placements, limits, friction)",
}


def _diff_inputs(old, new) -> list[str]:
    """The inputs (URDF, meshes, robot model, controller files) whose fingerprint changed."""
    old, new = old or {}, new or {}
    if not old:
        return ["the folder was made by an older fsmc-pin that did not fingerprint the robot"]
    out = []
    order = ("urdf", "meshes", "robot", "controller_files")
    keys = [k for k in order if k in old or k in new]
    for key in keys + sorted((set(old) | set(new)) - set(order)):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == "controller_files":
            for label in sorted(set(a or {}) | set(b or {})):
                out += controller_changes(label, (a or {}).get(label), (b or {}).get(label))
            continue
        last = b or a
        name = (last.get("file") or last.get("name")) if isinstance(last, dict) else None
        what = _INPUTS.get(key, key)
        out.append(f"{what}{f' {name}' if name else ''} changed")
    return out


def _diff(old: Mapping, new: Mapping) -> list[str]:
    """What differs between two parameter dicts, one phrase per key, for the refusal message."""
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, "<absent>"), new.get(key, "<absent>")
        if a != b:
            if key == "scenario_digest":
                out.append("the scenario file's content changed")
            elif key == "inputs":
                out += _diff_inputs(old.get(key), new.get(key))
            elif key == "lock":
                shown = [", ".join(x) if isinstance(x, list) and x else "none" for x in (a, b)]
                out.append(f"--lock: {shown[0]} in DIR, {shown[1]} now")
            else:
                out.append(f"{key}: {json.dumps(a)} in DIR, {json.dumps(b)} now")
    return out


class SweepStore:
    """The folder of one sweep: its manifest and its append-only sample log.

    Build it with :func:`open_store`; use it as a context manager so that the
    exclusive lock is released.
    """

    def __init__(self, path: Path, params: Mapping, lock: FolderLock | None):
        self.path = Path(path)
        self.params = dict(params)
        self._lock = lock
        self._log = RecordLog(self.path / SAMPLES, owner=lock is not None)

    @property
    def samples_path(self) -> Path:
        """The append-only log ``samples.jsonl``."""
        return self.path / SAMPLES

    def records(self, *, repair: bool = True) -> dict[int, dict]:
        """Finished samples by index, from the log (first occurrence wins).

        A last line without its newline is a write the kill interrupted: that
        sample counts as not done, and with ``repair`` (only for the owner of
        the lock) it is cut off the file so that the next append starts on a
        fresh line (:class:`~fsmc_pin.studies.runner.RecordLog`).
        """
        return self._log.read(self.params["samples"], repair=repair)

    def append(self, record: Mapping) -> None:
        """Append one record as one line and fsync it before returning."""
        self._log.append(record)

    def close(self) -> None:
        """Close the log and release the lock (idempotent)."""
        self._log.close()
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_store(path, params: Mapping) -> SweepStore:
    """Open (or create) the sweep folder ``path`` for ``params``.

    Raises
    ------
    InputError
        If the folder holds a sweep with other parameters (naming each
        difference), is not a sweep folder, or another process is writing to
        it.
    """
    path = check_output_dir(path)
    lock = FolderLock(path, LOCK, f"--out {path}: another sweep is writing to this folder")
    try:
        old_params = _check_manifest(path, params)
        if old_params is None:
            doc = {"params": dict(params), "hash": params_hash(params)}
            write_atomic(path / MANIFEST, json.dumps(doc, indent=2, sort_keys=True) + "\n")
        else:
            # The folder's own spelling of an equal sweep (e.g. './a.toml' for 'a.toml').
            params = old_params
    except BaseException:
        # A refusal leaves the folder as it was: what this call created, it removes.
        lock.release(undo=True)
        raise
    return SweepStore(path, params, lock)


def _scenario_key(spec):
    """A scenario spec as compared on resume: a bundled name as is, a file by its resolved path.

    ``./a.toml``, ``a.toml`` and ``sub/../a.toml`` are one scenario; the
    scenario's content is compared separately (``scenario_digest``).
    """
    if not isinstance(spec, str) or "/" not in spec and not spec.endswith(".toml"):
        return spec
    try:
        return str(Path(spec).expanduser().resolve())
    except (OSError, RuntimeError):
        return spec


def _same_sweep(old: Mapping, new: Mapping) -> bool:
    old, new = dict(old), dict(new)
    if old == new:
        return True
    if "scenario" in old and "scenario" in new:
        old["scenario"], new["scenario"] = (
            _scenario_key(old["scenario"]),
            _scenario_key(new["scenario"]),
        )
    return old == new


def _check_manifest(path: Path, params: Mapping) -> dict | None:
    """The parameters of the sweep in ``path`` if they are ``params``'s, None if it has none.

    Raises
    ------
    InputError
        If the folder holds a different sweep (naming each difference), a
        damaged manifest, or samples without a manifest.
    """
    manifest = path / MANIFEST
    if not manifest.exists():
        if (path / SAMPLES).exists():
            raise InputError(f"--out {path}: has {SAMPLES} but no {MANIFEST}")
        return None
    try:
        old_params = json.loads(manifest.read_text())["params"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"{manifest}: not a sweep manifest") from None
    if not isinstance(old_params, dict):
        raise InputError(f"{manifest}: not a sweep manifest")
    if not _same_sweep(old_params, params):
        diffs = _diff(old_params, params)
        raise InputError(
            f"--out {path} holds a different sweep ({'; '.join(diffs)}): "
            "use another --out folder, or repeat the original command to resume"
        )
    return old_params


def check_store(path, params: Mapping) -> None:
    """Refuse now what :func:`open_store` would refuse later; reads only, creates nothing.

    For a command that opens several sweep folders (``compare``): every one
    is checked before the first sample of the first runs.

    Raises
    ------
    InputError
        If the folder holds a different sweep or another process is writing to it.
    """
    import fcntl

    path = check_output_dir(path)
    if not path.is_dir():
        return
    _check_manifest(path, params)
    lock = path / LOCK
    if lock.exists():
        try:
            fd = os.open(lock, os.O_RDWR)
        except OSError:
            return  # open_store will say why it cannot
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"--out {path}: another sweep is writing to this folder") from None
        finally:
            os.close(fd)  # releases the lock taken for the test


def load_records(path) -> tuple[dict, list[dict]]:
    """(params, records sorted by index) of a sweep folder, read-only.

    Safe while a sweep is writing to the folder: a line being written is
    skipped, never cut.
    """
    path = Path(path)
    try:
        params = json.loads((path / MANIFEST).read_text())["params"]
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not a sweep folder ({exc})") from None
    store = SweepStore(path, params, None)
    return params, [r for _, r in sorted(store.records(repair=False).items())]


def metric_series(records, label: str, key: str) -> list[float]:
    """Metric ``key`` of controller ``label``'s runs that did not diverge, in sample order.

    ``records`` are a store's sample records (:func:`load_records`); a run
    without the metric (a sweep of an older fsmc-pin) is skipped.
    """
    out = []
    for rec in records:
        run = rec["runs"].get(label)
        if run and not run["diverged"] and run["metrics"].get(key) is not None:
            out.append(float(run["metrics"][key]))
    return out
