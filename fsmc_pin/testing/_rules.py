"""The rules of the controller contract, one function each (see :mod:`fsmc_pin.testing`).

Each rule takes the :class:`~._subject.Subject` and returns a one-line
statement of what it found, raises :class:`~._subject.Broken` (the rule is
broken, and why) or :class:`~._subject.Skipped` (it does not apply).
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..control.binding import record_compile
from ..control.kernel import kernel_status
from ..control.registry import checked_params
from ..errors import FsmcError
from ._subject import (
    Broken,
    Skipped,
    Subject,
    first_difference,
    replay,
    same_state,
    user_failure,
)

# Two runs of one law on identical inputs: the last bits may differ (numba
# contracts x*y+z differently from CPython), never more.
LAW_RTOL, LAW_ATOL = 1e-9, 1e-12
# The engines integrate the same ODE with the same RK4 but in different code:
# over a short run their plants differ in the last bits, which a sliding law
# may amplify a little; a wrong law differs at once and by far more.
ENGINE_TOL = 1e-7


def constructible(sub: Subject) -> str:
    """It is built from its defaults or its gain rule, and calls ``super().__init__``.

    A model-based controller (``model_based``, or a law naming M, N, G or H)
    keeps its nominal model as ``self.robot``.
    """
    c = sub.build()
    found = f"built from {sub.built_from} on {sub.robot.name} ({sub.robot.nv} joints)"
    law = getattr(type(c), "law", None)
    needs = getattr(law, "needs", "")
    if getattr(c, "model_based", False) or needs:
        why = f"its law uses {', '.join(needs)}" if needs else "it is model_based"
        if getattr(c, "robot", None) is not sub.robot:
            raise Broken(
                f"{why}, but it does not keep the robot it was given as self.robot "
                "(its nominal model): set self.robot = robot in __init__"
            )
    if sub.given is None and sub.built_from == "its defaults":
        if sub.has_rule():
            sub.build(sub.rule_params(), "building it from its gain rule")
            found += " and from its gain rule"
    return found


def params_json(sub: Subject) -> str:
    """``params()`` is a dict of JSON data (numbers, strings, lists; never an array)."""
    c = sub.build()
    try:
        params = checked_params(c, sub.label)
    except FsmcError as exc:
        raise Broken(str(exc)) from None
    return f"params() is JSON ({len(params)} entries)"


def params_complete(sub: Subject) -> str:
    """``params()`` names every constructor argument after ``robot``, and nothing else."""
    params = _params(sub)
    args = [p.name for p in sub.constructor_args()]
    missing = [a for a in args if a not in params]
    if missing:
        raise Broken(f"params() lacks the constructor argument(s) {', '.join(missing)}")
    takes_any = any(p.kind is p.VAR_KEYWORD for p in sub.parameters())
    extra = [k for k in params if k not in args]
    if extra and not takes_any:
        raise Broken(f"params() gives {', '.join(extra)}, which the constructor does not take")
    return f"params() lists all {len(args)} constructor arguments"


def params_rebuild(sub: Subject) -> str:
    """``cls(robot, **params())`` is an equal controller: the same params, the same torques."""
    first = sub.build()
    params = _params(sub, first)
    second = sub.build(params, "rebuilding it from params()")
    again = _params(sub, second)
    if json.dumps(again, sort_keys=True) != json.dumps(params, sort_keys=True):
        key = next((k for k in params if again.get(k) != params[k]), None)
        raise Broken(
            "rebuilt from params(), its params() differ"
            + (f" in '{key}': {again.get(key)!r}, not {params[key]!r}" if key else "")
        )
    inputs = sub.inputs()
    diff = first_difference(replay(first, inputs), replay(second, inputs), LAW_RTOL, LAW_ATOL)
    if diff:
        raise Broken(
            f"rebuilt from params(), its torque differs at t={inputs[diff[0]][0]:.4g} s by "
            f"{diff[1]:.3g}: params() does not hold everything that sets the law"
        )
    return "rebuilt from params(): equal parameters and torques"


def reset_restores(sub: Subject) -> str:
    """After a run, ``reset()`` restores the initial state, zero signals and the same torques."""
    c = sub.build()
    initial = c.get_state()
    inputs = sub.inputs()
    before = replay(c, inputs)
    try:
        c.reset()
    except (Exception, SystemExit) as exc:
        raise user_failure(exc, "reset()") from None
    differs = same_state(initial, c.get_state())
    if differs:
        raise Broken(f"after reset() the state {differs}, as it was after __init__")
    for name, value in c.signals.items():
        if np.any(value != 0):
            raise Broken(f"after reset() the signal '{name}' is {value.tolist()}, not zero")
    if np.any(c.tau_applied != 0):
        raise Broken("after reset() tau_applied is not zero (call super().reset())")
    diff = first_difference(before, replay(c, inputs), LAW_RTOL, LAW_ATOL)
    if diff:
        raise Broken(
            f"after reset() the same inputs give another torque at t={inputs[diff[0]][0]:.4g} s"
            f" (by {diff[1]:.3g}): reset() leaves some state behind"
        )
    return f"reset() restores the initial state ({len(initial)} state entries)"


def state_roundtrips(sub: Subject) -> str:
    """``get_state()`` copies all the state: a new controller given it continues identically."""
    c = sub.build()
    names = tuple(getattr(c, "state_names", ()))
    inputs = sub.inputs()
    half = len(inputs) // 2
    replay(c, inputs[:half])
    state = c.get_state()
    if set(state) != set(names):
        raise Broken(f"get_state() has {sorted(state)}, not the state_names {sorted(names)}")
    probe = c.get_state()  # a second copy, changed: the controller must not see it
    for name, value in probe.items():
        if isinstance(value, np.ndarray) and value.size:
            value += 1.0
            if same_state(state, c.get_state()) is not None:
                raise Broken(f"get_state()['{name}'] is the controller's own array, not a copy")
    other = sub.build()
    try:
        other.set_state(state)
    except (Exception, SystemExit) as exc:
        raise user_failure(exc, "set_state(get_state())") from None
    other.tau_applied[:] = c.tau_applied
    diff = first_difference(replay(c, inputs[half:]), replay(other, inputs[half:]), 1e-12, 1e-12)
    if diff:
        raise Broken(
            f"a new controller given get_state() at t={inputs[half][0]:.4g} s gives another "
            f"torque {diff[0]} samples later (by {diff[1]:.3g}): some state is not in state_names"
        )
    return f"the state ({', '.join(names) or 'none'}) round-trips through get_state/set_state"


def torque_shape(sub: Subject) -> str:
    """Every torque is a finite float array of shape (nv,)."""
    c = sub.build()
    inputs = sub.inputs()
    for (t, *_), tau in zip(inputs, replay(c, inputs)):
        if tau.shape != (c.n,):
            raise Broken(f"the torque at t={t:.4g} s has shape {tau.shape}, not ({c.n},)")
        if not np.all(np.isfinite(tau)):
            raise Broken(f"the torque at t={t:.4g} s is {tau.tolist()}, not finite")
    return f"{len(inputs)} torques of shape ({c.n},), all finite"


def signals_written(sub: Subject) -> str:
    """Every signal in ``signal_names`` is an (nv,) array written at every sample."""
    c = sub.build()
    names = tuple(c.signal_names)
    if len(set(names)) != len(names):
        raise Broken(f"signal_names {names} names a signal twice")
    if sorted(c.signals) != sorted(names):
        raise Broken(f"signals holds {sorted(c.signals)}, not the signal_names {sorted(names)}")
    unknown = [u for u in getattr(c, "signal_units", {}) if u not in names]
    if unknown:
        raise Broken(f"signal_units names {', '.join(unknown)}, not among signal_names")
    binding = c.law_binding() if kernel_status(type(c))[0] else None
    for t, q, v, qd, vd, ad in sub.inputs():
        for name in names:  # a signal left unwritten stays NaN
            c.signals[name][:] = math.nan
        if binding is not None:
            for e in binding.signals:
                binding.mem[e.start : e.start + e.size] = math.nan
        replay(c, [(t, q, v, qd, vd, ad)])
        for name in names:
            value = c.signals[name]
            if np.shape(value) != (c.n,):
                raise Broken(f"signal '{name}' has shape {np.shape(value)}, not ({c.n},)")
            if not np.all(np.isfinite(value)):
                raise Broken(f"signal '{name}' is not written at t={t:.4g} s (or is not finite)")
    return f"the signals {', '.join(names) or '(none)'} are written at every sample"


def _runs_a_law(sub: Subject) -> None:
    """Nothing if the class runs a law; Skipped (no law, a Python ``_compute``) or Broken."""
    compiled, why = kernel_status(sub.cls)
    if not compiled:
        if "has no law" in why or "overrides _compute" in why:
            raise Skipped(why)
        raise Broken(why)


def law_compiles(sub: Subject) -> str:
    """The law compiles, bounds-checked and for the compiled loop."""
    _runs_a_law(sub)
    c = sub.build()
    binding = _binding(c)
    for mode in ("checked", "compiled"):
        try:
            binding.adapter(mode)
        except FsmcError as exc:
            raise Broken(str(exc)) from None
    record_compile(binding.law, True)  # for `fsmc-pin controllers`, even if compiled earlier
    return f"law '{binding.law.__name__}' compiles (bounds-checked and for the loop)"


def law_matches_python(sub: Subject) -> str:
    """The compiled law equals the plain Python law on the recorded inputs."""
    _runs_a_law(sub)  # skipped without a law (it compiled: law-compiles is required)
    inputs = sub.inputs()
    runs = {}
    for mode in ("python", "checked"):
        c = sub.build()
        c._law_mode = mode
        torques, signals = [], []
        for step in inputs:
            torques += replay(c, [step], f"running the law ({mode})")
            signals.append(np.concatenate([c.signals[s] for s in c.signal_names] or [[]]))
        runs[mode] = (torques, signals, c.get_state())
    for k, what in ((0, "torque"), (1, "signals")):
        diff = first_difference(runs["python"][k], runs["checked"][k], LAW_RTOL, LAW_ATOL)
        if diff:
            raise Broken(
                f"compiled, the law's {what} differs from its Python run at "
                f"t={inputs[diff[0]][0]:.4g} s by {diff[1]:.3g}"
            )
    differs = same_state(runs["python"][2], runs["checked"][2], LAW_RTOL, LAW_ATOL)
    if differs:
        raise Broken(f"compiled, the law leaves the state {differs} of its Python run")
    return f"compiled and Python laws agree on {len(inputs)} recorded samples"


def engines_agree(sub: Subject) -> str:
    """The compiled and the Python engine give the same short closed-loop run."""
    _runs_a_law(sub)
    runs, states = {}, {}
    for engine in ("python", "compiled"):
        c = sub.build()
        try:
            runs[engine] = sub.simulate(c, engine)
            states[engine] = c.get_state()
        except FsmcError as exc:
            if engine == "compiled" and "cannot run this case" in str(exc):
                raise Skipped(f"the compiled engine cannot run this arm: {exc}") from None
            raise Broken(f"the {engine} engine: {exc}") from None
        except (Exception, SystemExit) as exc:
            raise user_failure(exc, f"running it in the {engine} engine") from None
    p, c = runs["python"], runs["compiled"]
    pairs = [("q", p.q, c.q), ("q'", p.v, c.v), ("tau", p.tau, c.tau)]
    pairs += [(f"signal '{s}'", p.signals[s], c.signals[s]) for s in p.signals]
    for what, x, y in pairs:
        scale = max(1.0, float(np.abs(x).max()))
        err = float(np.abs(x - y).max()) if x.size else 0.0
        if not err <= ENGINE_TOL * scale:
            k = int(np.argmax(np.abs(x - y).max(axis=1)))
            raise Broken(
                f"the engines' {what} differ by {err:.3g} (at t={p.t[k]:.4g} s) over a "
                f"{p.t[-1]:.2g} s run"
            )
    differs = same_state(states["python"], states["compiled"], ENGINE_TOL, ENGINE_TOL)
    if differs:
        raise Broken(f"after the compiled run the state {differs} of the Python run")
    return f"the engines agree over a {p.t[-1]:.2g} s run (to {ENGINE_TOL:g} of the scale)"


def _params(sub: Subject, controller=None) -> dict:
    c = controller if controller is not None else sub.build()
    try:
        return checked_params(c, sub.label)
    except FsmcError as exc:
        raise Broken(str(exc)) from None


def _binding(controller):
    try:
        return controller.law_binding()
    except FsmcError as exc:
        raise Broken(str(exc)) from None


#: The rules, in the order they run: name -> function.
RULES = {
    "constructible": constructible,
    "params-json": params_json,
    "params-complete": params_complete,
    "law-compiles": law_compiles,
    "torque": torque_shape,
    "signals": signals_written,
    "params-rebuild": params_rebuild,
    "reset": reset_restores,
    "state-roundtrip": state_roundtrips,
    "law-matches-python": law_matches_python,
    "engines-agree": engines_agree,
}
_CALLS = ("constructible", "law-compiles", "torque")  # what a rule that runs the law needs
#: rule -> the rules it needs: a rule whose need fails is not run (each fault named once).
REQUIRES = {
    "constructible": (),
    "params-json": ("constructible",),
    "params-complete": ("constructible", "params-json"),
    "law-compiles": ("constructible",),
    "torque": ("constructible", "law-compiles"),
    "signals": _CALLS,
    "params-rebuild": (*_CALLS, "params-json"),
    "reset": _CALLS,
    "state-roundtrip": _CALLS,
    "law-matches-python": _CALLS,
    "engines-agree": (*_CALLS, "params-json"),  # results store params()
}
