"""``fsmc-pin check``: table, JSON file, exit status."""

import json

import pytest

from fsmc_pin.cli import main


def test_check_passes_on_paper_arm_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sub" / "check.json"
    rc = main(["check", "two_link_payload", "--samples", "60", "--seed", "3", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "all checks pass" in text
    for name in ("property_1", "property_6", "lin_param_c"):
        assert name in text
    doc = json.loads(out.read_text())
    assert doc["passed"] is True and doc["samples"] == 60 and doc["seed"] == 3
    names = [p["name"] for p in doc["properties"]]
    assert names[:6] == [f"property_{i}" for i in range(1, 7)]
    for p in doc["properties"]:
        for key in ("name", "passed", "value", "max_error", "tolerance", "samples"):
            assert key in p
    assert not list(out.parent.glob(".check.json.*"))  # no temporary file left behind


def test_check_panda_with_locked_fingers(capsys):
    rc = main(
        [
            "check",
            "panda",
            "--lock",
            "panda_finger_joint1",
            "--lock",
            "panda_finger_joint2",
            "--samples",
            "40",
            "--slotine-li-samples",
            "8",
        ]
    )
    assert rc == 0
    assert "panda: 40 samples" in capsys.readouterr().out


def test_failing_reaching_gain_gives_exit_1(tmp_path, capsys):
    out = tmp_path / "c.json"
    rc = main(
        [
            "check",
            "scara3",
            "--samples",
            "40",
            "--disturbance-bound",
            "5",
            "--reaching-gain",
            "500,500,500",
            "--json",
            str(out),
        ]
    )
    assert rc == 1
    assert "FAIL" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    rg = [p for p in doc["properties"] if p["name"] == "reaching_gain"][0]
    assert rg["passed"] is False and rg["value"] < 0
    assert doc["passed"] is False


@pytest.mark.parametrize(
    "argv",
    [
        ["check", "two_link_payload", "--samples", "0"],
        ["check", "two_link_payload", "--seed", "-2"],
        ["check", "two_link_payload", "--reaching-gain", "1,2,3"],
        ["check", "two_link_payload", "--reaching-gain", "abc"],
        ["check", "two_link_payload", "--disturbance-bound", "-1"],
        ["check", "no_such_robot"],
        ["check", "panda", "--lock", "no_such_joint"],
    ],
)
def test_bad_input_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fsmc-pin check: error:") and "\n" not in err
