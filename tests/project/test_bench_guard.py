"""benchmarks/oob_demo.py and benchmarks/bench_guard.py run, on tiny settings (not their timings).

The full runs take minutes; here each main() runs once with 2 CLI runs per
variant, or 1 round of a 0.05 s simulation, so that the scripts do not rot.
"""

import pytest

from tests.support.paths import BENCHMARKS, load_script


def _load(name):
    return load_script(BENCHMARKS / f"{name}.py")


@pytest.fixture(scope="module")
def oob_demo():
    return _load("oob_demo")


@pytest.fixture(scope="module")
def bench_guard():
    return _load("bench_guard")


def test_every_variant_is_valid_python_with_one_class_each(oob_demo):
    source = oob_demo.plugin_source(list(oob_demo.VARIANTS))
    compile(source, "oob_laws.py", "exec")
    for cls, _, _ in oob_demo.VARIANTS.values():
        assert f"class {cls}(_PD):" in source


@pytest.mark.slow
def test_the_demo_sees_exit_2_and_one_line_for_every_variant(oob_demo, capsys):
    argv = ["--runs", "2", "--jobs", "2"]
    for name in oob_demo.REQUIRED:
        argv += ["--variant", name]
    assert oob_demo.main(argv) == 0
    out = capsys.readouterr().out
    for name in oob_demo.REQUIRED:
        assert f"{name} (" in out and "[OK]" in out
    assert out.count("exit statuses: 2 x2") == len(oob_demo.REQUIRED), out
    assert "indexes outside its arrays at t=0 s" in out  # the early ones: the probe
    # The late ones, far past and far before the buffer too: the loop's bounds checks.
    assert out.count("indexes outside its arrays at t=0.501 s") == 3, out


@pytest.mark.slow
def test_the_guard_bench_prints_its_tables(bench_guard, capsys):
    argv = ["--duration", "0.05", "--repeat", "1", "--first-repeat", "1"]
    assert bench_guard.main([*argv, "--scenario", "paper_two_link", "--no-cold"]) == 0
    out = capsys.readouterr().out
    assert "paper_two_link wall" in out and "paper_two_link cpu" in out
    assert "paper_two_link (warm cache)" in out and "worst median cost (cpu time)" in out
    # The guard is restored after the patched runs.
    from fsmc_pin.control.binding import LawBinding
    from fsmc_pin.sim.compiled.engine import Plan

    assert (Plan._probe, LawBinding.check_memory) == bench_guard._SHIPPED
