"""Speed of fsmc_pin.sim.simulate against a plain numpy + pin.aba RK4 loop, in one run.

Usage: python benchmarks/bench_simulate.py [--duration 20] [--repeat 3] [--controller fsmc]

Times (best of --repeat rounds, the candidates interleaved in each round; the machine
is shared, so single runs are noisy):
  (a) simulate() with the adaptive FSMC ("fsmc") on paper_two_link (20 s at
      1 kHz, the scenario's plant, disturbance and reference) and on ur5,
      with engine="compiled" (the numba loop of fsmc_pin.sim.compiled) and
      engine="python" (the reference loop);
  (b) a plain reference loop written here: numpy + pin.aba, RK4, a PD law,
      the same step and duration;
plus, to show where the Python engine's time goes, simulate() with PD and
the FSMC controller called alone on the same inputs; and (c) controllers
that are not built in, compiled through the same kernel protocol: the
example plugin TerminalSMC (examples/own_controller/terminal_smc.py, loaded
by path) and a subclass of the built-in FSMC defined here, each as a ratio
to the built-in FSMC's compiled wall time in the same run. Prints real-time
factors (simulated seconds per wall second) and the ratios to the plain
loop. The one-off compile (or on-disk cache load) of the compiled engine and
of each kernel is done first, outside every timed run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from fsmc_pin.control import CONTROLLERS, AdaptiveFSMC, make_controller
from fsmc_pin.sim import compiled
from fsmc_pin.sim.simulate import simulate
from fsmc_pin.studies.scenarios import load_scenario

PLUGIN = str(Path(__file__).resolve().parents[1] / "examples/own_controller/terminal_smc.py")


class PaperFSMC(AdaptiveFSMC):
    """A user's subclass of a built-in: the FSMC with the paper's two-link gains as defaults."""

    name = "paper_fsmc"

    def __init__(self, robot, kp=55.0, kd=22.0, k=50.0, dt=1e-3, **options):
        super().__init__(robot, kp, kd, k, dt, **options)


def plain_loop(robot, qd_fn, duration, dt, kp, kd, q0):
    """The baseline: a straightforward numpy RK4 loop with a PD law and friction."""
    model, data = robot.model, robot.data
    fv, fc = robot.viscous, robot.coulomb
    n = int(round(duration / dt))
    q = np.array(q0, dtype=float)
    v = np.zeros(robot.nv)
    qs = np.empty((n + 1, robot.nv))

    def f(q, v, tau):
        return pin.aba(model, data, q, v, tau - fv * v - fc * np.sign(v))

    for k in range(n + 1):
        qs[k] = q
        if k == n:
            break
        qd, vd = qd_fn(k * dt)
        tau = kp * (qd - q) + kd * (vd - v)
        a1 = f(q, v, tau)
        a2 = f(q + 0.5 * dt * v, v + 0.5 * dt * a1, tau)
        a3 = f(q + 0.5 * dt * (v + 0.5 * dt * a1), v + 0.5 * dt * a2, tau)
        v3 = v + 0.5 * dt * a2
        a4 = f(q + dt * v3, v + dt * a3, tau)
        q = q + dt / 6 * (v + 2 * (v + 0.5 * dt * a1) + 2 * v3 + (v + dt * a3))
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return qs


def interleaved(fns, repeat):
    """Best wall time of each function over ``repeat`` rounds that run them all in turn.

    Interleaving makes a slow moment of the (shared) machine hit every
    candidate alike, so the ratios printed are measured under the same load.
    """
    times = [[] for _ in fns]
    for _ in range(repeat):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [min(ts) for ts in times]


def bench_case(ctrl_name, plant, nominal, ref, dist, gains, q0, T, dt, rep):
    """Wall times: simulate compiled, simulate python, python + PD, controller alone, plain loop."""

    def run(name=ctrl_name, g=gains, engine="python"):
        c = make_controller(name, nominal, dt=dt, **g)
        res = simulate(plant, c, ref, T, dt=dt, disturbance=dist, q0=q0, engine=engine)
        assert res.metadata["simulate"]["engine"] == engine
        return res

    # The controller alone, on the inputs of a recorded run.
    res = run()
    dev = np.max(np.abs(run(engine="compiled").q - res.q))
    c = make_controller(ctrl_name, nominal, dt=dt, **gains)

    def ctrl_only():
        c.reset()
        for k in range(res.t.size):
            c(res.t[k], res.q[k], res.v[k], res.qd[k], res.vd[k], res.ad[k])

    samples = ref.sample(np.arange(int(round(T / dt)) + 1) * dt)

    def qd_fn(t):
        k = int(round(t / dt))
        return samples[0][k], samples[1][k]

    kp = np.broadcast_to(np.asarray(gains["kp"], dtype=float), (plant.nv,))
    kd = np.broadcast_to(np.asarray(gains["kd"], dtype=float), (plant.nv,))
    t_comp, t_sim, t_pd, t_ctrl, t_plain = interleaved(
        [
            lambda: run(engine="compiled"),
            run,
            lambda: run("pd", {"kp": gains["kp"], "kd": gains["kd"]}),
            ctrl_only,
            lambda: plain_loop(plant, qd_fn, T, dt, kp, kd, q0),
        ],
        rep,
    )
    return t_comp, t_sim, t_pd, t_ctrl, t_plain, dev


def bench_plugins(plant, nominal, ref, dist, gains, q0, T, dt, rep):
    """Compiled wall times of the built-in FSMC, the TerminalSMC plugin and a FSMC subclass."""
    g = {k: gains[k] for k in ("kp", "kd", "k")}
    makers = {
        "fsmc (built-in)": lambda: make_controller("fsmc", nominal, dt=dt, **gains),
        "TerminalSMC (plugin file)": lambda: make_controller(
            f"{PLUGIN}:TerminalSMC", nominal, dt=dt, **g
        ),
        "PaperFSMC (subclass)": lambda: make_controller(PaperFSMC, nominal, dt=dt, **gains),
    }

    def run(make):
        res = simulate(plant, make(), ref, T, dt=dt, disturbance=dist, q0=q0, engine="compiled")
        assert res.metadata["simulate"]["engine"] == "compiled"

    for make in makers.values():  # compile (or load) each kernel outside the timing
        simulate(plant, make(), ref, 10 * dt, dt=dt, disturbance=dist, q0=q0, engine="compiled")
    best = interleaved([lambda m=make: run(m) for make in makers.values()], rep)
    return dict(zip(makers, best))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--controller",
        default="fsmc",
        choices=sorted(CONTROLLERS),
        help="registry controller to time (default fsmc; e.g. smc for a model-based one)",
    )
    args = ap.parse_args()
    T, dt, rep = args.duration, 1e-3, args.repeat
    ctrl_name = args.controller

    def scenario_case(name):
        # The bundled scenario's plant, reference, disturbance, q0 and gains. (ur5: gains
        # scaled to the arm; the hand-picked kp = 200, kd = 40 used before put the wrist
        # joints in a saturated sample-rate limit cycle, not a tracking run.)
        sc = load_scenario(name)
        nominal = sc.nominal_robot()
        gains = sc.controllers[ctrl_name]["params"]
        q0 = np.asarray(sc.initial["q0"], dtype=float)
        return sc.plant(nominal), nominal, sc.make_reference(), sc.make_disturbance(), gains, q0

    cases = (
        ("2 DOF paper_two_link", *scenario_case("paper_two_link")),
        ("6 DOF ur5 (scenario ur5)", *scenario_case("ur5")),
    )
    t0 = time.perf_counter()
    compiled.warm_up()
    t_jit = time.perf_counter() - t0
    rows = [(case[0], *bench_case(ctrl_name, *case[1:], T, dt, rep)) for case in cases]
    plugin_rows = [(case[0], bench_plugins(*case[1:], T, dt, rep)) for case in cases]

    print(
        f"compiled engine: first call (compile, or load of numba's on-disk cache) {t_jit:.2f} s, "
        "not in the timings below"
    )
    print(f"duration {T:g} s at 1 kHz (dt = 1 ms, RK4, 1 step per sample), best of {rep}")
    print(f"{'':30s} {'wall s':>8s} {'x real time':>12s} {'vs plain':>9s}")
    for label, t_comp, t_sim, t_pd, t_ctrl, t_plain, dev in rows:
        print(f"{label}   (max |q_compiled - q_python| = {dev:.1e} rad)")
        for name, t in (
            (f"simulate + {ctrl_name} compiled", t_comp),
            (f"simulate + {ctrl_name} python", t_sim),
            ("simulate + pd", t_pd),
            (f"{ctrl_name} calls only", t_ctrl),
            ("plain PD loop", t_plain),
        ):
            print(f"  {name:28s} {t:8.3f} {T / t:12.1f} {t_plain / t:8.2f}x")
        per = 1e6 * dt / T
        print(
            f"  per sample: compiled {t_comp * per:.2f} us; python {t_sim * per:.1f} us = "
            f"controller {t_ctrl * per:.1f} us + loop/integrator {(t_sim - t_ctrl) * per:.1f} us"
        )
    print()
    print("controllers outside the library, compiled through the kernel protocol")
    print(f"{'':30s} {'wall s':>8s} {'x real time':>12s} {'vs fsmc':>9s}")
    for label, times in plugin_rows:
        print(label)
        base = times["fsmc (built-in)"]
        for name, t in times.items():
            print(f"  {name:28s} {t:8.3f} {T / t:12.1f} {t / base:8.2f}x")


if __name__ == "__main__":
    main()
