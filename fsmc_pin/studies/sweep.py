"""Monte Carlo sweeps over model error: durable, resumable, local pool or Dask.

A *sweep* draws ``samples`` perturbed plants from a scenario's nominal robot
(:meth:`fsmc_pin.robot.Robot.perturbed` with per-body factors drawn
uniformly in ``[1 - p, 1 + p]``), runs every chosen controller on each, and
records the metrics of every run. Sample ``i`` is reproducible on its own:
its plant seed is derived from ``(seed, i)`` only (:func:`sample_seed`), never
from the order in which samples happen to run.

Everything a sweep produces lives in one folder:

``manifest.json``
    The canonical parameters (:func:`sweep_params`) and their hash, written
    atomically before the first sample runs. A later sweep into the same
    folder must have the same parameters or it is refused
    (:func:`open_store`), with a message naming what differs.
``samples.jsonl``
    One JSON line per finished sample, appended and fsync'd by the one
    process that owns the folder (an exclusive ``flock`` on ``.lock``).
    A killed sweep leaves at most a torn last line; it is cut off and that
    sample recomputed when the sweep is run again.
``summary.json``, ``summary.md``, ``boxplots.png``, ``histograms.png``
    Statistics per controller and metric, computed from the store sorted by
    sample index, so they do not depend on the order samples finished in or
    on interruptions.

A sample whose simulation raises :class:`~fsmc_pin.errors.SimulationDiverged`
is recorded as diverged (with the reason) and never retried. Any other
exception is a bug or bad input: it stops the sweep, the sample is not
recorded, and a rerun tries it again.

Samples run in a local process pool (:class:`concurrent.futures.
ProcessPoolExecutor`) or, given a scheduler address, on an existing
``dask.distributed`` cluster. The worker function :func:`run_sample` is a
plain module-level function of ``(params, index)``: picklable, and this
module imports only the standard library and numpy at import time.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "FORMAT",
    "DEFAULT_PERTURB",
    "PERTURB_KEYS",
    "sweep_params",
    "resolve_params",
    "params_hash",
    "sample_seed",
    "run_sample",
    "SweepStore",
    "open_store",
    "run_sweep",
    "summarize",
    "summary_markdown",
    "write_reports",
    "load_records",
]

#: Version tag of the folder layout, kept in the manifest.
FORMAT = "fsmc-pin-sweep/1"
#: Perturbation used when neither the command nor the scenario gives one:
#: the paper's "masses and friction changed by 15 %".
DEFAULT_PERTURB = {"mass": 0.15, "friction": 0.15}
#: The keywords of :meth:`fsmc_pin.robot.Robot.perturbed`.
PERTURB_KEYS = ("mass", "friction", "inertia")

MANIFEST = "manifest.json"
SAMPLES = "samples.jsonl"
LOCK = ".lock"


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


def _canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def params_hash(params: Mapping) -> str:
    """SHA-256 (hex) of the canonical JSON of ``params``."""
    return hashlib.sha256(_canonical_json(params).encode()).hexdigest()


def _check_perturb(perturb: Mapping) -> dict:
    out = {}
    for key, value in perturb.items():
        if key not in PERTURB_KEYS:
            raise InputError(
                f"--perturb {key}=...: unknown quantity '{key}' (known: {', '.join(PERTURB_KEYS)})"
            )
        try:
            p = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"--perturb {key}={value!r}: not a number") from None
        if p.ndim > 1 or not (np.all(np.isfinite(p)) and np.all(p >= 0) and np.all(p < 1)):
            raise InputError(
                f"--perturb {key}={value!r}: must be a fraction in [0, 1) (or one per joint)"
            )
        out[key] = float(p) if p.ndim == 0 else p.tolist()
    return dict(sorted(out.items()))


def sweep_params(
    scenario: str,
    *,
    samples: int,
    perturb: Mapping[str, float] | None = None,
    controllers: Sequence[str] | None = None,
    seed: int = 0,
    duration: float | None = None,
    scenario_digest: str | None = None,
) -> dict:
    """The canonical, JSON-ready parameters of a sweep (what the manifest holds).

    Parameters
    ----------
    scenario : str
        Bundled scenario name or path to a scenario TOML file.
    samples : int
        Number of perturbed plants N (> 0).
    perturb : mapping, optional
        Fraction p per quantity (``mass``, ``friction``, ``inertia``); each
        body's / joint's factor is drawn uniformly in ``[1 - p, 1 + p]``.
        Default :data:`DEFAULT_PERTURB`.
    controllers : sequence of str, optional
        Controller names of the scenario to run on every plant (default:
        all of the scenario's controllers, resolved by the caller).
    seed : int
        Master seed (>= 0); sample ``i`` uses :func:`sample_seed(seed, i)`.
    duration : float, optional
        Simulated time per run [s]; None keeps the scenario's.
    scenario_digest : str, optional
        A hash of the scenario's content, so that an edited scenario file is
        seen as a changed command.
    """
    if isinstance(samples, bool) or int(samples) != samples or samples <= 0:
        raise InputError(f"--samples {samples}: must be a positive integer")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise InputError(f"--seed {seed}: must be an integer >= 0")
    if duration is not None:
        duration = float(duration)
        if not (math.isfinite(duration) and duration > 0):
            raise InputError(f"--duration {duration}: must be a positive time [s]")
    ctrls = list(controllers or [])
    if len(set(ctrls)) != len(ctrls):
        raise InputError(f"--controller: {ctrls} names a controller twice")
    return {
        "format": FORMAT,
        "scenario": str(scenario),
        "scenario_digest": scenario_digest,
        "samples": int(samples),
        "perturb": _check_perturb(DEFAULT_PERTURB if perturb is None else perturb),
        "controllers": ctrls,
        "seed": int(seed),
        "duration": duration,
    }


def sample_seed(seed: int, index: int) -> int:
    """The plant seed of sample ``index``: a function of ``(seed, index)`` only.

    ``numpy.random.SeedSequence([seed, index])`` mixes both into well-spread
    entropy, so neighbouring indices give unrelated streams and any one
    sample can be recomputed without the others.
    """
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1, np.uint64)[0])


# ---------------------------------------------------------------------------
# The worker: one sample
# ---------------------------------------------------------------------------

# Per-process cache: loading a scenario parses TOML and builds Pinocchio
# models, which costs more than a short run. Keyed by the params hash.
_CONTEXT: dict[str, object] = {}


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _flatten(prefix: str, obj, out: dict, joint_names: Sequence[str]) -> None:
    """Scalars of a nested metrics dict as ``{"a.b.joint": float}``."""
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out, joint_names)
        return
    if isinstance(obj, (bool, str)) or obj is None:
        return
    arr = np.asarray(obj)
    if arr.dtype.kind not in "fiu":
        return
    if arr.ndim == 0:
        out[prefix] = _finite_or_none(arr)
    elif arr.ndim == 1:
        names = joint_names if arr.size == len(joint_names) else [str(i) for i in range(arr.size)]
        for name, val in zip(names, arr):
            out[f"{prefix}.{name}"] = _finite_or_none(val)


def _scenario_text(spec: str) -> str:
    """The TOML text of a scenario (bundled name or path), for its digest."""
    from .scenarios import _bundled_dir, bundled_scenarios

    if spec in bundled_scenarios():
        return (_bundled_dir() / f"{spec}.toml").read_text(encoding="utf-8")
    try:
        return Path(spec).expanduser().read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return ""  # load_scenario reports the error with its own message


def resolve_params(
    scenario: str,
    *,
    samples: int,
    perturb: Mapping | None = None,
    controllers: Sequence[str] | None = None,
    seed: int = 0,
    duration: float | None = None,
) -> dict:
    """:func:`sweep_params` completed from the scenario file itself.

    The scenario is loaded once here, so that a bad file, an unknown
    controller label or a bad duration is reported before anything runs.
    Defaults taken from the scenario: the controllers (all its labels) and
    the perturbation fractions (its ``[perturbation]`` table; an ``inertia``
    equal to ``mass`` is dropped so that each body is scaled as a whole, as
    the scenario's own unseeded 1 + p does).
    """
    from .scenarios import load_scenario

    sc = load_scenario(scenario)
    labels = list(controllers) if controllers else list(sc.controllers)
    for label in labels:
        if label not in sc.controllers:
            raise InputError(
                f"--controller {label}: scenario '{scenario}' has no controller '{label}' "
                f"(it has: {', '.join(sc.controllers)})"
            )
    if perturb is None:
        p = sc.perturbation
        perturb = {"mass": p["mass"], "friction": p["friction"]}
        if p["inertia"] != p["mass"]:
            perturb["inertia"] = p["inertia"]
    dt = sc.simulation["dt"]
    if duration is not None:
        steps = round(float(duration) / dt)
        if steps < 1 or abs(steps * dt - float(duration)) > 1e-9 * max(1.0, float(duration)):
            raise InputError(f"--duration {duration}: not a whole number of samples dt={dt} s")
    digest = hashlib.sha256(_scenario_text(str(scenario)).encode()).hexdigest()
    params = sweep_params(
        str(scenario),
        samples=samples,
        perturb=perturb,
        controllers=labels,
        seed=seed,
        duration=duration,
        scenario_digest=digest,
    )
    return params


class _Context:
    """What every sample of one sweep shares, loaded once per process."""

    def __init__(self, params: Mapping):
        from .scenarios import load_scenario

        self.scenario = sc = load_scenario(params["scenario"])
        self.nominal = sc.nominal_robot()
        self.duration = params["duration"] or sc.duration
        self.reference = sc.make_reference()
        self.options = sc.simulate_options(self.nominal.nv)
        # Noise is drawn per sample (seeded from the sample's index when the
        # scenario gives no seed), so both are passed separately.
        self.noise = self.options.pop("noise_std")
        self.noise_seed = self.options.pop("seed")
        # The reference is checked against the limits once, not per sample.
        from ..sim.trajectories import check_limits

        check_limits(self.reference, self.nominal, self.duration, dt=self.options["dt"])

    def run(self, label: str, plant, seed: int) -> dict:
        """Metrics of controller ``label`` on ``plant``; raises SimulationDiverged."""
        from ..sim.metrics import summary
        from ..sim.simulate import simulate

        controller = self.scenario.make_controller(label, self.nominal)
        noise_seed = self.noise_seed
        if self.noise is not None and noise_seed is None:
            noise_seed = seed % (2**32)  # reproducible per sample, like the plant
        result = simulate(
            plant,
            controller,
            self.reference,
            self.duration,
            noise_std=self.noise,
            seed=noise_seed,
            check_reference=False,
            **self.options,
        )
        m = summary(result)
        names = self.nominal.joint_names
        return {
            "iae": _with_total(m["iae"], names),
            "chattering_index": _with_total(m["chattering_index"], names),
            "effort": _with_total(m["effort"], names),
            "max_abs_error": m["max_abs_error"],
            "hf_power_share": m["hf_power_share"],
        }


def _with_total(per_joint, names) -> dict:
    """Per-joint values by joint name, plus their sum as ``total``."""
    out = {name: float(v) for name, v in zip(names, per_joint)}
    out["total"] = float(np.sum(per_joint))
    return out


def _context(params: Mapping) -> _Context:
    key = params_hash(params)
    ctx = _CONTEXT.get(key)
    if ctx is None:
        ctx = _Context(params)
        _CONTEXT.clear()  # one sweep per process at a time; keep memory flat
        _CONTEXT[key] = ctx
    return ctx


def run_sample(params: Mapping, index: int) -> dict:
    """Run every controller of the sweep on the plant of sample ``index``.

    This is the worker function: module-level and picklable, it depends on
    nothing but its arguments (and a per-process cache of the loaded
    scenario).

    Returns
    -------
    dict
        JSON-ready record: ``index``, ``seed``, ``plant`` (the factors drawn),
        ``runs`` (per controller: ``diverged``, ``reason``, ``metrics``, a
        flat dict of floats), ``wall_s`` and ``cpu_s`` (wall and CPU seconds
        spent on this sample by its worker).
    """
    from ..errors import SimulationDiverged

    t0, c0 = time.perf_counter(), time.process_time()
    ctx = _context(params)
    seed = sample_seed(params["seed"], index)
    plant = ctx.nominal.perturbed(**params["perturb"], seed=seed)
    pert = plant.perturbation or {}
    runs = {}
    for name in params["controllers"]:
        try:
            metrics = ctx.run(name, plant, seed)
        except SimulationDiverged as exc:
            runs[name] = {
                "diverged": True,
                "reason": str(exc),
                "time": _finite_or_none(exc.time),
                "joint": exc.joint,
                "metrics": {},
            }
            continue
        flat: dict = {}
        _flatten("", metrics, flat, ctx.nominal.joint_names)
        runs[name] = {"diverged": False, "reason": None, "time": None, "joint": None}
        runs[name]["metrics"] = flat
    return {
        "index": int(index),
        "seed": seed,
        "plant": {
            "mass_factors": pert.get("mass_factors"),
            "inertia_factors": pert.get("inertia_factors"),
            "friction_factors": pert.get("friction_factors"),
        },
        "runs": runs,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
    }


# ---------------------------------------------------------------------------
# The durable store
# ---------------------------------------------------------------------------


def _diff(old: Mapping, new: Mapping) -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, "<absent>"), new.get(key, "<absent>")
        if a != b:
            if key == "scenario_digest":
                out.append("the scenario file's content changed")
            else:
                out.append(f"{key}: {json.dumps(a)} in DIR, {json.dumps(b)} now")
    return out


class SweepStore:
    """The folder of one sweep: its manifest and its append-only sample log.

    Build it with :func:`open_store`; use it as a context manager so that the
    exclusive lock is released.
    """

    def __init__(self, path: Path, params: Mapping, lock_fd: int):
        self.path = Path(path)
        self.params = dict(params)
        self._lock_fd = lock_fd
        self._fh = None

    @property
    def samples_path(self) -> Path:
        return self.path / SAMPLES

    def records(self, *, repair: bool = True) -> dict[int, dict]:
        """Finished samples by index, from the log (first occurrence wins).

        A last line without its newline is a write the kill interrupted: that
        sample counts as not done, and with ``repair`` (only for the owner of
        the lock) it is cut off the file so that the next append starts on a
        fresh line.
        """
        path = self.samples_path
        if not path.exists():
            return {}
        data = path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end < len(data) and repair:
            with open(path, "r+b") as fh:
                fh.truncate(end)
                fh.flush()
                os.fsync(fh.fileno())
        data = data[:end]
        out: dict[int, dict] = {}
        n = self.params["samples"]
        for lineno, line in enumerate(data.splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                idx = int(rec["index"])
            except (ValueError, KeyError, TypeError):
                raise InputError(
                    f"{path}: line {lineno} is not a sample record; the store is damaged "
                    "(remove the line or the folder)"
                ) from None
            if not 0 <= idx < n:
                raise InputError(f"{path}: line {lineno} has index {idx}, outside 0..{n - 1}")
            out.setdefault(idx, rec)
        return out

    def append(self, record: Mapping) -> None:
        """Append one record as one line and fsync it before returning."""
        if self._fh is None:
            self._fh = open(self.samples_path, "ab")
        self._fh.write((json.dumps(record, sort_keys=True, allow_nan=False) + "\n").encode())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # releases the flock
            self._lock_fd = None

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
    import fcntl

    from ..io import write_atomic

    path = Path(path)
    manifest = path / MANIFEST
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path}: exists and is not a folder")
    path.mkdir(parents=True, exist_ok=True)
    lock_fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(lock_fd)
        raise InputError(f"--out {path}: another sweep is writing to this folder") from None
    try:
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
                old_params = old["params"]
            except (ValueError, KeyError, TypeError):
                raise InputError(f"{manifest}: not a sweep manifest") from None
            if old_params != dict(params):
                diffs = _diff(old_params, params)
                raise InputError(
                    f"--out {path} holds a different sweep ({'; '.join(diffs)}): "
                    "use another --out folder, or repeat the original command to resume"
                )
        else:
            if (path / SAMPLES).exists():
                raise InputError(f"--out {path}: has {SAMPLES} but no {MANIFEST}")
            doc = {"params": dict(params), "hash": params_hash(params)}
            write_atomic(manifest, json.dumps(doc, indent=2, sort_keys=True) + "\n")
    except BaseException:
        os.close(lock_fd)
        raise
    return SweepStore(path, params, lock_fd)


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


# ---------------------------------------------------------------------------
# Execution
# ---------------------------------------------------------------------------


class _Progress:
    """A one-line text progress bar on stderr: done/total, rate, time left."""

    def __init__(self, total: int, done: int, stream=None, enabled: bool = True):
        self.total = total
        self.start_done = done
        self.done = done
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = 0.0
        self.draw(force=True)

    def _line(self) -> str:
        elapsed = time.monotonic() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        fill = int(width * self.done / self.total) if self.total else width
        eta = "--:--" if not math.isfinite(left) else _hms(left)
        return (
            f"[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} samples  "
            f"{rate:.2f}/s  elapsed {_hms(elapsed)}  left {eta}"
        )

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        # A terminal is redrawn in place at most 10 times a second; a log
        # file gets a line every 2 s so that it stays readable.
        if not force and now - self._last < (0.1 if self.tty else 2.0):
            return
        self._last = now
        end = "\r" if self.tty else "\n"
        self.stream.write(self._line() + end)
        self.stream.flush()

    def step(self) -> None:
        self.done += 1
        self.draw(force=self.done == self.total)

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def _pool_context(runner, params):
    """The multiprocessing context of the local pool, and the worker initializer.

    A single-threaded caller (the command line) forks its workers after
    loading the scenario and the simulator's compiled loop itself: every
    worker starts with both in memory, in milliseconds. Forking a process
    that runs threads (a Dask client, an application) can deadlock, so then
    the workers come from a forkserver, a clean single-threaded process that
    imports the heavy modules once; each worker loads the compiled loop from
    numba's disk cache in its initializer.
    """
    import multiprocessing as mp
    import threading

    methods = mp.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        if runner is run_sample:
            _context(params)
        _init_worker()
        return mp.get_context("fork"), None
    if "forkserver" not in methods:
        return mp.get_context("spawn"), _init_worker
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(
        ["fsmc_pin.simulate", "fsmc_pin.scenarios", "fsmc_pin.metrics", "fsmc_pin._compiled"]
    )
    return ctx, _init_worker


def _init_worker() -> None:
    """Load the simulator's compiled loop (numba, cached on disk) before the first sample."""
    try:
        from ..sim import _compiled
    except ImportError:  # no compiled engine: simulate runs its Python loop
        return
    _compiled.warm_up()


def _run_local(runner, params, indices, workers) -> Iterable[dict]:
    if workers == 1:
        for i in indices:
            yield runner(params, i)
        return
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    mp_context, initializer = _pool_context(runner, params)
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=mp_context, initializer=initializer
    ) as pool:
        # Keep a bounded number of tasks in flight so that an interrupt does
        # not leave thousands of pickled tasks behind, and results stream back.
        pending = set()
        it = iter(indices)
        try:
            for i in it:
                pending.add(pool.submit(runner, params, i))
                if len(pending) >= 4 * workers:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
                    nxt = next(it, None)
                    if nxt is not None:
                        pending.add(pool.submit(runner, params, nxt))
        finally:
            for fut in pending:
                fut.cancel()


def _run_dask(runner, params, indices, scheduler) -> Iterable[dict]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:  # pragma: no cover - dask is an optional dependency
        raise InputError(
            "--scheduler needs dask.distributed: pip install 'fsmc-pin[dask]'"
        ) from None
    own = isinstance(scheduler, str)
    try:
        client = Client(scheduler, timeout="10s") if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    tag = params_hash(params)[:12]
    try:
        futures = [
            client.submit(runner, dict(params), i, key=f"fsmc-sweep-{tag}-{i}", pure=False)
            for i in indices
        ]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    finally:
        if own:
            client.close()


def run_sweep(
    params: Mapping,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    runner: Callable[[Mapping, int], dict] | None = None,
    progress: bool = True,
    stream=None,
) -> dict:
    """Run the samples missing from ``out``, then write the reports.

    Parameters
    ----------
    params : dict
        From :func:`sweep_params` (with the controller list resolved).
    out : path
        The sweep folder (created if missing).
    workers : int, optional
        Local process pool size (default ``os.cpu_count()``); 1 runs in this
        process.
    scheduler : str or dask.distributed.Client, optional
        Run on this Dask cluster instead of the local pool.
    runner : callable, optional
        ``runner(params, index) -> record``, a picklable module-level
        function; default :func:`run_sample`.
    progress : bool
        Draw the progress bar on ``stream`` (default stderr).

    Returns
    -------
    dict
        The summary (:func:`summarize`) of all N samples.
    """
    runner = runner or run_sample
    if scheduler is not None and workers is not None:
        raise InputError("give either --workers or --scheduler, not both")
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) != workers or workers < 1:
        raise InputError(f"--workers {workers}: must be a positive integer")
    n = params["samples"]
    with open_store(out, params) as store:
        done = store.records()
        missing = [i for i in range(n) if i not in done]
        bar = _Progress(n, n - len(missing), stream=stream, enabled=progress)
        try:
            if missing:
                if scheduler is not None:
                    results = _run_dask(runner, params, missing, scheduler)
                else:
                    results = _run_local(runner, params, missing, min(int(workers), len(missing)))
                for rec in results:
                    store.append(rec)
                    done.setdefault(int(rec["index"]), rec)
                    bar.step()
        finally:
            bar.close()
        records = [done[i] for i in range(n)]
    summary = summarize(records, params)
    write_reports(out, summary, records)
    return summary


# ---------------------------------------------------------------------------
# Summary and reports
# ---------------------------------------------------------------------------

_PERCENTILES = (5, 50, 95)


def _stats(values: list[float], indices: list[int]) -> dict:
    arr = np.asarray(values, dtype=float)
    out = {"n": int(arr.size)}
    if arr.size == 0:
        out.update(mean=None, std=None, worst=None, worst_index=None)
        out.update({f"p{p}": None for p in _PERCENTILES})
        return out
    out["mean"] = float(arr.mean())
    out["std"] = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    for p in _PERCENTILES:
        out[f"p{p}"] = float(np.percentile(arr, p))
    # Every recorded metric (IAE, chattering, effort) is "larger is worse".
    k = int(np.argmax(arr))
    out["worst"] = float(arr[k])
    out["worst_index"] = int(indices[k])
    return out


def summarize(records: Sequence[Mapping], params: Mapping) -> dict:
    """Statistics per controller and metric over the finished samples.

    For each controller: ``samples`` (records seen), ``failures`` (count of
    diverged runs), ``diverged`` (their indices and reasons), and per metric
    ``n, mean, std (ddof=1), p5, p50, p95, worst (max), worst_index`` over
    the runs that did not diverge. Records are taken in index order, so the
    result does not depend on completion order.
    """
    records = sorted(records, key=lambda r: int(r["index"]))
    out = {"params": dict(params), "hash": params_hash(params), "controllers": {}}
    for name in params["controllers"]:
        values: dict[str, list[float]] = {}
        idx: dict[str, list[int]] = {}
        failures = []
        seen = 0
        for rec in records:
            run = rec["runs"].get(name)
            if run is None:
                continue
            seen += 1
            if run["diverged"]:
                failures.append({"index": int(rec["index"]), "reason": run["reason"]})
                continue
            for key, val in run["metrics"].items():
                if val is None:
                    continue
                values.setdefault(key, []).append(float(val))
                idx.setdefault(key, []).append(int(rec["index"]))
        out["controllers"][name] = {
            "samples": seen,
            "failures": len(failures),
            "diverged": failures,
            "metrics": {k: _stats(values[k], idx[k]) for k in sorted(values)},
        }
    return out


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def summary_markdown(summary: Mapping) -> str:
    """The summary as Markdown: one table per controller."""
    p = summary["params"]
    pert = ", ".join(f"{k} ±{v}" for k, v in p["perturb"].items()) or "none"
    lines = [
        f"# Sweep of `{p['scenario']}`",
        "",
        f"{p['samples']} samples, seed {p['seed']}, perturbation {pert}"
        + (f", duration {p['duration']:g} s" if p.get("duration") else "")
        + f". Parameters hash `{summary['hash'][:16]}`.",
        "",
    ]
    for name, c in summary["controllers"].items():
        lines += [
            f"## {name}",
            "",
            f"{c['samples']} runs, **{c['failures']} diverged**.",
            "",
            "| metric | mean | std | p5 | p50 | p95 | worst | worst sample |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for key, s in c["metrics"].items():
            lines.append(
                f"| {key} | {_g(s['mean'])} | {_g(s['std'])} | {_g(s['p5'])} | {_g(s['p50'])} "
                f"| {_g(s['p95'])} | {_g(s['worst'])} | {s['worst_index']} |"
            )
        if c["diverged"]:
            lines += ["", "Diverged samples:", ""]
            for f in c["diverged"][:20]:
                lines.append(f"- sample {f['index']}: {f['reason']}")
            if len(c["diverged"]) > 20:
                lines.append(f"- ... and {len(c['diverged']) - 20} more (see summary.json)")
        lines.append("")
    return "\n".join(lines)


def _plot_keys(summary: Mapping) -> list[str]:
    """Metrics shown in the figures: totals and scalar indices, not per joint."""
    keys = []
    for c in summary["controllers"].values():
        for k in c["metrics"]:
            if k not in keys:
                keys.append(k)
    preferred = [k for k in keys if k.count(".") == 0 or k.endswith(".total")]
    return preferred or keys[:6]


def _figures(out: Path, summary: Mapping, records: Sequence[Mapping]) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import write_atomic

    names = list(summary["controllers"])
    keys = _plot_keys(summary)[:6]
    if not keys:
        return

    def series(name, key):
        vals = []
        for rec in records:
            run = rec["runs"].get(name)
            if run and not run["diverged"] and run["metrics"].get(key) is not None:
                vals.append(run["metrics"][key])
        return vals

    def save(fig, fname):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        write_atomic(out / fname, buf.getvalue())

    ncol = min(3, len(keys))
    nrow = math.ceil(len(keys) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        data = [series(n, key) for n in names]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
        ax.set_title(key)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle(f"{summary['params']['scenario']}: {summary['params']['samples']} plants")
    fig.tight_layout()
    save(fig, "boxplots.png")

    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        for n in names:
            d = series(n, key)
            if d:
                ax.hist(d, bins=min(30, max(5, len(d) // 4)), alpha=0.5, label=n)
        ax.set_title(key)
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.tight_layout()
    save(fig, "histograms.png")


def write_reports(out, summary: Mapping, records: Sequence[Mapping], *, figures: bool = True):
    """Write summary.json, summary.md and (optionally) the PNG figures, atomically."""
    from ..io import write_atomic, write_json

    out = Path(out)
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary))
    if figures:
        _figures(out, summary, records)
