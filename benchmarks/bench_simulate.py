"""Speed of fsmc_pin.simulate against a plain numpy + pin.aba RK4 loop, in one run.

Usage: python benchmarks/bench_simulate.py [--duration 20] [--repeat 3]

Times (best of --repeat):
  (a) simulate() with the adaptive FSMC ("fsmc") on paper_two_link (20 s at
      1 kHz, the scenario's plant, disturbance and reference) and on ur5;
  (b) a plain reference loop written here: numpy + pin.aba, RK4, a PD law,
      the same step and duration;
plus, to show where the time goes, simulate() with PD and the FSMC
controller called alone on the same inputs. Prints real-time factors
(simulated seconds per wall second) and the ratios simulate / plain loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from fsmc_pin import load_robot
from fsmc_pin.controllers import CONTROLLERS, make_controller
from fsmc_pin.scenarios import load_scenario
from fsmc_pin.simulate import simulate
from fsmc_pin.trajectories import MultiSine


def plain_loop(robot, qd_fn, duration, dt, kp, kd):
    """The baseline: a straightforward numpy RK4 loop with a PD law and friction."""
    model, data = robot.model, robot.data
    fv, fc = robot.viscous, robot.coulomb
    n = int(round(duration / dt))
    q = np.zeros(robot.nv)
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


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_case(ctrl_name, plant, nominal, ref, dist, gains, q0, T, dt, rep):
    """(simulate + controller, simulate + PD, controller calls alone, plain loop) wall times."""

    def run(name=ctrl_name, g=gains):
        c = make_controller(name, nominal, dt=dt, **g)
        return simulate(plant, c, ref, T, dt=dt, disturbance=dist, q0=q0)

    t_sim = best(run, rep)
    t_pd = best(lambda: run("pd", {"kp": gains["kp"], "kd": gains["kd"]}), rep)
    # The controller alone, on the inputs of a recorded run.
    res = run()
    c = make_controller(ctrl_name, nominal, dt=dt, **gains)

    def ctrl_only():
        c.reset()
        for k in range(res.t.size):
            c(res.t[k], res.q[k], res.v[k], res.qd[k], res.vd[k], res.ad[k])

    t_ctrl = best(ctrl_only, rep)
    samples = ref.sample(np.arange(int(round(T / dt)) + 1) * dt)

    def qd_fn(t):
        k = int(round(t / dt))
        return samples[0][k], samples[1][k]

    kp = np.full(plant.nv, gains["kp"])
    kd = np.full(plant.nv, gains["kd"])
    t_plain = best(lambda: plain_loop(plant, qd_fn, T, dt, kp, kd), rep)
    return t_sim, t_pd, t_ctrl, t_plain


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    T, dt, rep = args.duration, 1e-3, args.repeat
    ctrl_name = "fsmc" if "fsmc" in CONTROLLERS else "pd"
    if ctrl_name != "fsmc":
        print("NOTE: 'fsmc' is not registered; timing PD instead")

    sc = load_scenario("paper_two_link")
    two_nominal = sc.nominal_robot()
    two_plant = sc.plant(two_nominal)
    two_ref = sc.make_reference()
    two_dist = sc.make_disturbance()
    gains2 = sc.controllers["fsmc"]["params"] if ctrl_name == "fsmc" else {"kp": 55.0, "kd": 22.0}

    ur5 = load_robot("ur5")
    q_mid = np.array([0.0, -1.2, 1.4, -1.5, -1.5, 0.0])
    ur5_ref = MultiSine(q_mid, [(j, 0.2, 1.0 + 0.3 * j, 0.0) for j in range(6)])
    gains6 = {"kp": 200.0, "kd": 40.0}
    if ctrl_name == "fsmc":
        gains6["k"] = 50.0

    cases = (
        ("2 DOF paper_two_link", two_plant, two_nominal, two_ref, two_dist, gains2, None),
        ("6 DOF ur5", ur5, load_robot("ur5"), ur5_ref, None, gains6, q_mid),
    )
    rows = [(case[0], *bench_case(ctrl_name, *case[1:], T, dt, rep)) for case in cases]

    print(f"duration {T:g} s at 1 kHz (dt = 1 ms, RK4, 1 step per sample), best of {rep}")
    print(f"{'':22s} {'wall s':>8s} {'x real time':>12s} {'vs plain':>9s}")
    for label, t_sim, t_pd, t_ctrl, t_plain in rows:
        print(label)
        for name, t in (
            (f"simulate + {ctrl_name}", t_sim),
            ("simulate + pd", t_pd),
            (f"{ctrl_name} calls only", t_ctrl),
            ("plain PD loop", t_plain),
        ):
            print(f"  {name:20s} {t:8.3f} {T / t:12.1f} {t_plain / t:8.2f}x")
        per = 1e6 * dt / T
        print(
            f"  per sample: simulate+{ctrl_name} {t_sim * per:.1f} us = controller "
            f"{t_ctrl * per:.1f} us + loop/integrator {(t_sim - t_ctrl) * per:.1f} us"
        )


if __name__ == "__main__":
    main()
