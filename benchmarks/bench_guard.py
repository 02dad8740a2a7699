"""The cost of the compiled engine's out-of-bounds guard: runs with it against runs without.

Usage: python benchmarks/bench_guard.py [--duration 20] [--repeat 15] [--scenario NAME ...]
                                        [--first-repeat 3] [--no-cold]

The guard (fsmc_pin.sim.compiled.engine.Plan and fsmc_pin.control.binding):
the compiled loop's law is bounds-checked at every index of every sample
(``binding.LOOP_BOUNDS_CHECK``; an index outside an array stops the run,
which is redone in Python and reported in one line); the first run of every
Plan sends its first sample through the bounds-checked Python-side adapter
(``Plan._probe``), and every run checks the guard cells around the law's
arrays (``LawBinding.check_memory``: a write into a constant, or by a jitted
helper the law calls). ``simulate`` builds a new Plan for every call, so a
normal compiled run pays the probe and the check once.

Times, for the built-in ``fsmc`` with the scenario's gains, plant, reference,
disturbance and q0 (paper_two_link and ur5, as benchmarks/bench_simulate.py):

  (a) ``simulate(..., engine="compiled")`` as shipped;
  (b) the same with the guard switched off: ``Plan._probe`` patched to a no-op
      that only sets ``self._probed = True``, ``LawBinding.check_memory`` to a
      no-op, and the loop's law compiled without bounds checks;

interleaved in each of ``--repeat`` rounds (the machine is shared; the order
flips every round, garbage is collected before each run), after a warm-up
run of each so that no compile is timed; wall and CPU (process) time, the
median (and the ratio of the bests) of the rounds, the ratio (a)/(b) and the
difference per run in us and %. CPU time is the steadier clock when other
processes load the machine. The bar:
at most 5 % cost. Also timed alone, 1000 calls each on the arguments of a
real run: one probe and one ``check_memory``, the guard's per-run work.

The one-off cost of the first run of a new Plan in a fresh process (the
checked adapter is then loaded from numba's disk cache, or compiled when
cold): a child process loads the loop and the compiled adapter with the guard
off, then times a guarded run (first probe: the checked adapter is loaded)
against a second guarded run. "cold" repeats it with an empty law cache
(``FSMC_PIN_CACHE_DIR``), so the checked adapter is compiled. Thread pools are
limited to one thread (fsmc_pin.threads), as the command line does.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fsmc_pin.control import binding
from fsmc_pin.control.binding import LawBinding
from fsmc_pin.sim import compiled
from fsmc_pin.sim.compiled.engine import Plan
from fsmc_pin.sim.simulate import simulate
from fsmc_pin.studies.scenarios import load_scenario
from fsmc_pin.threads import limit_thread_pools

SCENARIOS = ("paper_two_link", "ur5")
CONTROLLER = "fsmc"
_SHIPPED = (Plan._probe, LawBinding.check_memory)


def _no_probe(self, *args):
    self._probed = True


def _no_check(self, mem, when=""):
    return None


@contextlib.contextmanager
def guard_off():
    """No guard inside the ``with``: the probe, check_memory, the loop's bounds checks."""
    Plan._probe, LawBinding.check_memory = _no_probe, _no_check
    binding.LOOP_BOUNDS_CHECK = False
    try:
        yield
    finally:
        Plan._probe, LawBinding.check_memory = _SHIPPED
        binding.LOOP_BOUNDS_CHECK = True


def scenario_run(name: str, T: float):
    """A function that runs one compiled ``simulate`` of ``fsmc`` on scenario ``name``."""
    sc = load_scenario(name)
    nominal = sc.nominal_robot()
    plant, ref, dist = sc.plant(nominal), sc.make_reference(), sc.make_disturbance()
    q0 = np.asarray(sc.initial["q0"], dtype=float)
    dt = float(sc.simulation["dt"])

    def run():
        ctrl = sc.make_controller(CONTROLLER, nominal)
        res = simulate(plant, ctrl, ref, T, dt=dt, disturbance=dist, q0=q0, engine="compiled")
        assert res.metadata["simulate"]["engine"] == "compiled"
        return res

    return run


def interleaved(fns, repeat):
    """(wall, CPU) seconds of each function over ``repeat`` rounds that run them all in turn.

    The order is reversed every other round (so neither candidate always runs
    after the other) and the garbage is collected before each timed call.
    """
    wall, cpu = [[] for _ in fns], [[] for _ in fns]
    for r in range(repeat):
        order = list(range(len(fns)))[:: -1 if r % 2 else 1]
        for i in order:
            gc.collect()
            t0, c0 = time.perf_counter(), time.process_time()
            fns[i]()
            wall[i].append(time.perf_counter() - t0)
            cpu[i].append(time.process_time() - c0)
    return wall, cpu


def guard_pieces(run, calls: int = 1000) -> tuple[float, float]:
    """(us per probe, us per check_memory), each timed alone on the arguments of a real run."""
    seen = {}

    def probe(self, *args):
        seen["probe"] = (self, args)
        _SHIPPED[0](self, *args)

    def check(self, mem, when=""):
        seen["check"] = (self, mem.copy())
        _SHIPPED[1](self, mem, when)

    Plan._probe, LawBinding.check_memory = probe, check
    try:
        run()
    finally:
        Plan._probe, LawBinding.check_memory = _SHIPPED
    plan, args = seen["probe"]
    binding, mem = seen["check"]
    out = []
    for fn in (lambda: plan._probe(*args), lambda: binding.check_memory(mem, " in the run")):
        fn()
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append(1e6 * (time.perf_counter() - t0) / calls)
    return out[0], out[1]


def bench_scenario(name: str, T: float, repeat: int) -> dict:
    """Median and best wall times, guard on and off, and the guard's pieces, for ``name``."""
    run = scenario_run(name, T)

    def off():
        with guard_off():
            run()

    run()  # compile or load the law's adapters (compiled and checked) outside the timing
    off()
    (on_wall, off_wall), (on_cpu, off_cpu) = interleaved([run, off], repeat)
    probe_us, check_us = guard_pieces(run)
    med = statistics.median
    return {
        "wall": (med(on_wall), med(off_wall), min(on_wall) / min(off_wall)),
        "cpu": (med(on_cpu), med(off_cpu), min(on_cpu) / min(off_cpu)),
        "probe_us": probe_us,
        "check_us": check_us,
    }


def first_run_child(name: str, T: float) -> dict:
    """In a fresh process: seconds of the first guarded run of a new Plan and of a second one."""
    limit_thread_pools()
    run = scenario_run(name, T)
    compiled.warm_up()
    with guard_off():
        run()  # the loop and the law's compiled adapter, loaded (or compiled) here
    loads = []
    adapter = LawBinding.adapter

    def timed_adapter(self, mode="compiled"):
        t0 = time.perf_counter()
        try:
            return adapter(self, mode)
        finally:
            if mode == "checked":
                loads.append(time.perf_counter() - t0)

    LawBinding.adapter = timed_adapter
    try:
        t0 = time.perf_counter()
        run()
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        run()
        second = time.perf_counter() - t0
    finally:
        LawBinding.adapter = adapter
    return {"first": first, "second": second, "checked_load": loads[0] if loads else 0.0}


def first_runs(name: str, T: float, repeat: int, cold: bool) -> dict:
    """Medians of ``first_run_child`` over ``repeat`` fresh processes (empty law cache if cold)."""
    rows = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="fsmc_pin_guard_") as tmp:
            env = dict(os.environ)
            if cold:
                env["FSMC_PIN_CACHE_DIR"] = tmp
            cmd = [sys.executable, __file__, "--child", name, "--duration", f"{T!r}"]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]}


def _print_steady(results: dict, T: float, repeat: int) -> None:
    print(f"steady runs: simulate(engine='compiled'), fsmc, {T:g} s at 1 kHz; median of {repeat}")
    head = f"{'':21s} {'guard on s':>11s} {'guard off s':>12s} {'on/off':>8s}"
    print(f"{head} {'cost us/run':>12s} {'cost %':>8s} {'best on/off':>12s}")
    for name, r in results.items():
        for clock in ("wall", "cpu"):
            on, off, best = r[clock]
            print(
                f"{name + ' ' + clock:21s} {on:11.4f} {off:12.4f} {on / off:8.4f} "
                f"{1e6 * (on - off):12.1f} {100 * (on - off) / off:8.2f} {best:12.4f}"
            )
    print("the guard's work alone (1000 calls each, us per call; once per run)")
    print(f"{'':21s} {'probe':>10s} {'check_memory':>13s} {'sum':>10s} {'% of off run':>13s}")
    for name, r in results.items():
        total = r["probe_us"] + r["check_us"]
        print(
            f"{name:21s} {r['probe_us']:10.1f} {r['check_us']:13.1f} {total:10.1f} "
            f"{100 * total * 1e-6 / r['wall'][1]:13.3f}"
        )


def _print_first(rows: dict, repeat: int) -> None:
    print(f"first run of a new Plan in a fresh process (median of {repeat} processes)")
    head = f"{'':28s} {'first run s':>12s} {'second run s':>13s}"
    print(f"{head} {'one-off s':>10s} {'checked adapter load s':>23s}")
    for title, r in rows.items():
        print(
            f"{title:28s} {r['first']:12.4f} {r['second']:13.4f} "
            f"{r['first'] - r['second']:10.4f} {r['checked_load']:23.4f}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated s (default 20)")
    ap.add_argument("--repeat", type=int, default=15, help="interleaved rounds (default 15)")
    ap.add_argument(
        "--scenario", action="append", choices=SCENARIOS, help="repeatable; default both"
    )
    ap.add_argument(
        "--first-repeat", type=int, default=3, help="fresh processes per first-run row (3)"
    )
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-cache first runs")
    ap.add_argument("--child", metavar="SCENARIO", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    T = args.duration
    if args.child:
        print(json.dumps(first_run_child(args.child, T)))
        return 0
    limit_thread_pools()
    t0 = time.perf_counter()
    compiled.warm_up()
    print(f"compiled loop: first call (compile or cache load) {time.perf_counter() - t0:.2f} s")
    names = args.scenario or list(SCENARIOS)
    results = {name: bench_scenario(name, T, args.repeat) for name in names}
    rows = {}
    for name in names:
        rows[f"{name} (warm cache)"] = first_runs(name, T, args.first_repeat, cold=False)
        if not args.no_cold:
            rows[f"{name} (cold cache)"] = first_runs(name, T, args.first_repeat, cold=True)
    _print_steady(results, T, args.repeat)
    _print_first(rows, args.first_repeat)
    for clock in ("wall", "cpu"):
        worst = max(r[clock][0] / r[clock][1] - 1 for r in results.values())
        print(f"worst median cost ({clock} time) {100 * worst:.2f} % (bar: at most 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
