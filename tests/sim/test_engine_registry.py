"""The engines registry: simulate(engine=NAME) runs any registered engine, by one signature."""

import numpy as np
import pytest

import fsmc_pin
from fsmc_pin.errors import InputError
from fsmc_pin.sim import engines as E
from fsmc_pin.sim import recording
from fsmc_pin.sim.python_loop import LoopInputs
from fsmc_pin.studies.scenarios import load_scenario

ARRAYS = ("t", "q", "v", "qd", "vd", "ad", "tau", "tau_cmd")


@pytest.fixture
def registry():
    """The registry as it is, put back after the test (a user engine does not leak)."""
    saved = dict(E.ENGINES)
    yield E.ENGINES
    E.ENGINES.clear()
    E.ENGINES.update(saved)


def _run(engine, **kw):
    sc = load_scenario("paper_two_link")
    kw.setdefault("duration", 0.5)
    return sc.run("fsmc", engine=engine, noise_std=(1e-4, 1e-3), seed=3, **kw)


def _assert_same(a, b):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.signals.keys() == b.signals.keys()
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
    assert a.metrics() == b.metrics()
    assert a.metadata["saturation"] == b.metadata["saturation"]


def test_the_builtin_engines_are_listed():
    found = {e.name: e for e in E.available_engines()}
    assert list(found)[:3] == ["python", "compiled", "debug"]
    for name in ("python", "compiled", "debug"):
        assert found[name].origin == "built-in" and found[name].description
        assert found[name].describe() == {
            "name": name,
            "description": found[name].description,
            "origin": "built-in",
        }
    assert E.resolve_engine("python") is E.ENGINES["python"]
    assert E.AUTO == "auto" and E.AUTO_ORDER == ("compiled", "python")
    assert fsmc_pin.sim.simulate.register_engine is E.register_engine  # re-exported


def test_a_registered_engine_is_picked_and_given_the_run_description(registry, monkeypatch):
    monkeypatch.setattr(recording, "CHUNK_SAMPLES", 130)  # several chunks: 0, 130, 260, 390
    seen = []

    def spy(chunk):
        assert isinstance(chunk, E.EngineRun) and isinstance(chunk.inputs, LoopInputs)
        seen.append((chunk.k0, chunk.inputs.n_steps, chunk.Q.shape, chunk.label, chunk.plan))
        return E.ENGINES["python"].run(chunk)  # the Python loop itself

    E.register_engine("spy", spy, description="the Python loop, watched")
    got = _run("spy")
    ref = _run("python")
    assert got.metadata["simulate"]["engine"] == "spy"
    assert got.metadata["simulate"]["engine_fallback"] is None
    assert [s[0] for s in seen] == [0, 130, 260, 390]
    assert [s[1] for s in seen] == [130, 130, 130, 110]
    assert seen[-1][2] == (111, 2)  # the last chunk records the final sample too
    assert {s[3] for s in seen} == {"fsmc"} and {s[4] for s in seen} == {None}
    _assert_same(got, ref)  # the same loop: the same numbers, bit for bit


def test_an_engine_prepares_once_and_may_refuse(registry):
    plans = []

    def prepare(plant, controller):
        plans.append((plant.name, controller.name))
        return {"built for": controller.name}

    def run(chunk):
        assert chunk.plan == {"built for": "fsmc"}
        return E.ENGINES["python"].run(chunk)

    E.register_engine("planned", run, description="with a plan", prepare=prepare)
    _assert_same(_run("planned", duration=0.2), _run("python", duration=0.2))
    assert len(plans) == 1

    def picky(plant, controller):
        raise E.EngineUnsupported(f"no arm called {plant.name!r} here")

    E.register_engine("picky", run, description="refuses every case", prepare=picky)
    robot = fsmc_pin.load_robot("two_link_payload")
    ctrl = fsmc_pin.make_controller("pd", robot, kp=55.0, kd=22.0)
    ref = load_scenario("paper_two_link").make_reference()
    with pytest.raises(InputError) as info:
        fsmc_pin.simulate(robot, ctrl, ref, 0.05, engine="picky")
    assert str(info.value) == (
        "engine='picky' cannot run this case: no arm called 'two_link_payload' here"
    )


def test_a_run_an_engine_refuses_is_redone_in_python(registry):
    calls = []

    def flaky(chunk):
        calls.append(chunk.k0)
        raise E.EngineRefused("flaky gave up")

    E.register_engine("flaky", flaky, description="gives up at once")
    got = _run("flaky", duration=0.2)
    assert calls == [0]
    assert got.metadata["simulate"]["engine"] == "python"
    assert got.metadata["simulate"]["engine_fallback"] == "flaky gave up"
    _assert_same(got, _run("python", duration=0.2))


def test_bad_engine_names_are_refused_in_one_line(registry):
    robot = fsmc_pin.load_robot("two_link_payload")
    ctrl = fsmc_pin.make_controller("pd", robot, kp=55.0, kd=22.0)
    ref = load_scenario("paper_two_link").make_reference()
    for bad in ("numba", "", None, 3):
        with pytest.raises(InputError) as info:
            fsmc_pin.simulate(robot, ctrl, ref, 0.05, engine=bad)
        assert str(info.value) == (
            f"engine={bad!r}: unknown engine, known are auto, python, compiled, debug"
        )

    def run(chunk):
        return E.ENGINES["python"].run(chunk)

    for taken, why in (("python", "already a built-in engine"), ("auto", "not a usable")):
        with pytest.raises(InputError, match=why) as info:
            E.register_engine(taken, run, description="mine")
        assert "\n" not in str(info.value)
    E.register_engine("mine", run, description="mine")
    with pytest.raises(InputError, match="already a registered engine .give replace=True"):
        E.register_engine("mine", run, description="mine again")
    assert E.register_engine("mine", run, description="again", replace=True).description == "again"
    with pytest.raises(
        InputError, match="unknown engine, known are auto, python, compiled, debug, mine"
    ):
        E.resolve_engine("yours")
    for field, value, what in (
        ("run", None, "must be callable"),
        ("description", "", "description must be"),
        ("prepare", "now", "must be callable"),
    ):
        kw = {"run": run, "description": "x", field: value}
        with pytest.raises(InputError, match=what) as info:
            E.register_engine("other", kw.pop("run"), **kw)
        assert "\n" not in str(info.value)
