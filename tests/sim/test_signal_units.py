"""Results carry the unit of each controller signal; plots label signals with it.

The unit comes from the controller's class attribute ``signal_units`` (read
with ``getattr``: a controller without it falls back), then the built-in
signals' table of :mod:`fsmc_pin.sim.plotting`, then "unit not declared".
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin.control import Controller
from fsmc_pin.sim.plotting import plot_results, signal_unit
from fsmc_pin.sim.recording import signal_units, thinned
from fsmc_pin.sim.result import Result
from fsmc_pin.studies.scenarios import load_scenario


class Declares(Controller):
    """A PD that records three signals: two with declared units, one without."""

    name = "declares"
    signal_names = ("s", "phase", "mystery")
    # "s" is in the built-ins' table too (rad/s or m/s): the declaration wins.
    signal_units = {"s": "1/s", "phase": "rad or m"}

    def __init__(self, robot, kp=55.0, kd=22.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp, self.kd = kp, kd

    def _compute(self, t, q, v, qd, vd, ad):
        e, de = qd - q, vd - v
        self.signals["s"][:] = de + e
        self.signals["phase"][:] = e
        self.signals["mystery"][:] = 1.0
        return self.kp * e + self.kd * de


class Silent(Declares):
    """The same, declaring nothing: every unit from the table or undeclared."""

    name = "silent"
    signal_units = {}


def _run(cls, robot="two_link_payload", ref=None):
    nominal = fsmc_pin.load_robot(robot)
    plant = fsmc_pin.load_robot(robot)
    ref = ref or load_scenario("paper_two_link").make_reference()
    return fsmc_pin.simulate(plant, cls(nominal), ref, 0.05)


def _signal_labels(fig, names) -> dict:
    out = {}
    for ax in fig.axes:
        label = ax.get_ylabel()
        for name in names:
            if label.startswith(f"{name} ["):
                out.setdefault(name, []).append(label)
    return out


def test_the_result_records_the_declared_units_and_the_table_for_the_rest():
    r = _run(Declares)
    assert r.signal_units == {"s": "1/s", "phase": "rad or m"}
    assert r.metadata["signal_units"] == r.signal_units
    assert _run(Silent).signal_units == {"s": "rad/s or m/s"}  # the built-ins' table


def test_units_are_saved_and_read_back(tmp_path):
    r = _run(Declares)
    path = r.save(tmp_path / "r.npz")
    with np.load(path, allow_pickle=False) as z:  # the file's JSON metadata
        assert json.loads(str(z["metadata_json"]))["signal_units"] == r.signal_units
    back = Result.load(path)
    assert back.signal_units == r.signal_units
    assert thinned(back, 5).signal_units == r.signal_units


def test_plot_labels_signals_declared_first_then_the_table_then_undeclared():
    names = ("s", "phase", "mystery")
    labels = _signal_labels(_run(Declares).plot(signals=names), names)
    assert labels == {
        "s": ["s [1/s]"] * 2,
        "phase": ["phase [rad]"] * 2,  # "rad or m" on revolute joints
        "mystery": ["mystery [unit not declared]"] * 2,
    }
    labels = _signal_labels(_run(Silent).plot(signals=names), names)
    assert labels["s"] == ["s [rad/s]"] * 2 and labels["phase"] == ["phase [unit not declared]"] * 2


def test_a_result_saved_without_units_plots_with_the_table(tmp_path):
    r = _run(Declares)
    del r.metadata["signal_units"]
    assert r.signal_units == {}
    labels = _signal_labels(r.plot(signals=["s", "phase"]), ("s", "phase"))
    assert labels == {"s": ["s [rad/s]"] * 2, "phase": ["phase [unit not declared]"] * 2}


def test_a_revolute_or_prismatic_unit_follows_each_joint_type():
    sc = load_scenario("paper_scara")  # joints revolute, revolute, prismatic
    r = _run(Declares, "scara3", sc.make_reference())
    labels = _signal_labels(r.plot(signals=["phase"]), ("phase",))
    assert labels["phase"] == ["phase [rad]", "phase [rad]", "phase [m]"]


def test_overlaid_results_show_each_of_their_units():
    fig = plot_results([_run(Declares), _run(Silent)], signals=["s"])
    assert _signal_labels(fig, ("s",))["s"] == ["s [1/s, rad/s]"] * 2


def test_units_of_a_controller_without_the_attribute_come_from_the_table():
    class Bare:  # any object: the attribute is read with getattr
        pass

    assert signal_units(Bare(), ["s", "kr", "odd"]) == {"s": "rad/s or m/s", "kr": "N m or N"}
    weird = type("Weird", (), {"signal_units": {"s": 3, "kr": "", "odd": "V"}})()
    assert signal_units(weird, ["s", "kr", "odd"]) == {
        "s": "rad/s or m/s",
        "kr": "N m or N",
        "odd": "V",
    }


def test_a_result_built_by_hand_takes_units():
    t = np.arange(3.0)
    z = np.zeros((3, 1))
    r = Result(
        t=t, q=z, v=z, qd=z, vd=z, ad=z, tau=z, tau_cmd=z,
        signals={"x": z}, signal_units={"x": "V"},
    )  # fmt: skip
    assert r.signal_units == {"x": "V"}
    assert json.loads(json.dumps(r.metadata))["signal_units"] == {"x": "V"}


@pytest.mark.parametrize("name", ["fsmc", "smc", "pd"])
def test_built_in_results_carry_units_for_every_signal_the_table_knows(name):
    r = load_scenario("paper_two_link").run(name, duration=0.02)
    known = {s for s in r.signals if signal_unit(s, None)}
    assert known <= set(r.signal_units)
