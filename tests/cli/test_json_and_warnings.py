"""The command line's outputs: JSON without Infinity, the sample-count guard, warnings.

JSON outputs write null for non-finite values; ``check`` refuses a sample
count that would not finish (exit 2) and fails (exit 1) only on a failed
check; a warning is one prefixed line after success and never joins a refusal.
"""

import json
import math

import numpy as np
import pytest

from fsmc_pin import InputError
from fsmc_pin.analysis.properties import check_properties
from fsmc_pin.analysis.report import PropertyResult
from fsmc_pin.cli import main
from fsmc_pin.cli._common import json_ready
from tests.support.urdfs import ARM


def _file(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- JSON and the sample-count guard --------------------------------------------


def test_json_outputs_write_null_for_non_finite_values(tmp_path, capsys):
    assert json_ready({"a": [1.0, math.inf], "b": np.float64(-np.inf), "c": np.nan}) == {
        "a": [1.0, None],
        "b": None,
        "c": None,
    }
    result = PropertyResult("p", "t", None, value=math.inf, details={"x": np.array([np.nan])})
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["value"] is None
    urdf = _file(tmp_path, ARM.replace('velocity="10"', 'velocity="0"'))
    assert main(["info", str(urdf), "--json"]) == 0
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    json.loads(text)


def test_check_refuses_a_sample_count_that_would_not_finish(two_link_robot):
    robot = two_link_robot
    with pytest.raises(InputError, match=r"samples=1000000000: .*use at most \d+ samples"):
        check_properties(robot, samples=10**9)
    assert check_properties(robot, samples=20, slotine_li_samples=4).passed


def test_check_cli_exit_codes_two_for_bad_input_one_only_for_a_failed_check(tmp_path, capfd):
    assert main(["check", "two_link_payload", "--lock", "joint1=nan"]) == 2
    assert main(["check", "two_link_payload", "--samples", "1000000000"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(ln.startswith("fsmc-pin check: error: ") for ln in err)
    out = tmp_path / "c.json"
    assert main(["check", "two_link_payload", "--samples", "20", "--json", str(out)]) == 0
    text = out.read_text()
    assert "Infinity" not in text and "NaN" not in text


# -- warnings on the command line: one prefixed line each, never beside a refusal -------


def _noisy_run(fail: bool, tmp_path):
    """A command body that warns as the library can: numpy overflow (ten times, one
    place), a complex cast, and matplotlib's log axis of zeros; then fails if asked."""

    def run(args):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from fsmc_pin.plots import save_figure

        for _ in range(10):
            np.exp(np.array([1000.0]))  # RuntimeWarning: overflow encountered in exp
        np.array([1 + 1j]).astype(float)  # ComplexWarning
        fig, ax = plt.subplots()
        ax.plot([1.0, 2.0], [0.0, 0.0])
        ax.set_yscale("log")  # UserWarning on drawing: no positive values
        save_figure(fig, tmp_path / "fig.png")
        plt.close(fig)
        if fail:
            raise InputError("--out x: a refusal after the warnings")
        print("done")
        return 0

    return run


def test_cli_warnings_are_one_prefixed_line_each_after_success(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(False, tmp_path))
    assert main(["info", "two_link_payload"]) == 0
    out, err = capfd.readouterr()
    assert out == "done\n"
    lines = err.splitlines()
    assert len(lines) == len(set(lines)) == 3, err
    assert all(ln.startswith("fsmc-pin info: warning: ") for ln in lines), err
    assert any("RuntimeWarning: overflow encountered in exp" in ln for ln in lines), err
    assert any("ComplexWarning: Casting complex values to real" in ln for ln in lines), err
    assert any("UserWarning: Data has no positive values" in ln for ln in lines), err


def test_cli_warnings_never_join_a_refusal(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(True, tmp_path))
    assert main(["info", "two_link_payload"]) == 2
    _, err = capfd.readouterr()
    assert err.splitlines() == ["fsmc-pin info: error: --out x: a refusal after the warnings"]


def test_cli_quiet_drops_warnings(tmp_path, capfd, monkeypatch):
    import fsmc_pin.cli.info as info

    monkeypatch.setattr(info, "run", _noisy_run(False, tmp_path))
    assert main(["-q", "info", "two_link_payload"]) == 0
    out, err = capfd.readouterr()
    assert (out, err) == ("done\n", "")
