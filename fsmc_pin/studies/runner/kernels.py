"""Compiling a scenario's controller kernels once, before the runs that use them."""

from __future__ import annotations

import time

from ...control.kernel import kernel_status

__all__ = ["compile_scenario_kernels"]


def compile_scenario_kernels(
    scenario, nominal, labels, seen: set | None = None
) -> list[tuple[str, float]]:
    """Compile (or load from the disk cache) the kernels of ``scenario``'s controllers ``labels``.

    Returns ``(label, seconds)`` per step compiled here; a step already in
    ``seen`` (updated: adapter keys), such as one for the same law and layout, is not
    compiled again.
    """
    seen = set() if seen is None else seen
    out = []
    for label in labels:
        controller = scenario.make_controller(label, nominal)
        if not kernel_status(type(controller))[0]:
            continue
        binding = controller.law_binding()
        if binding.key in seen:
            continue
        t0 = time.perf_counter()
        binding.adapter("compiled")
        binding.adapter("checked")  # the first sample of every compiled run goes through it
        seen.add(binding.key)
        out.append((label, time.perf_counter() - t0))
    return out
