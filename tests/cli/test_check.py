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
        ["check", "two_link_payload", "--velocity-limit", "0,1"],
        ["check", "no_such_robot"],
        ["check", "two_link_payload", "--scenario", "no_such_scenario"],
        ["check", "panda", "--lock", "no_such_joint"],
    ],
)
def test_bad_input_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fsmc-pin check: error:") and "\n" not in err


def test_velocity_limit_option_scales_k2(tmp_path):
    # N is linear in q': halving the velocity box halves k2 over the box and
    # leaves k2 per unit velocity unchanged.
    docs = []
    for v in ("2", "1"):
        out = tmp_path / f"v{v}.json"
        argv = ["check", "two_link_payload", "--samples", "80", "--velocity-limit", v]
        assert main([*argv, "--json", str(out)]) == 0
        docs.append(json.loads(out.read_text())["properties"][1]["details"])
    assert docs[0]["velocity_box"] == [2.0, 2.0]
    assert docs[0]["k2"] == pytest.approx(2 * docs[1]["k2"], rel=1e-6)
    assert docs[0]["k2_per_unit_velocity"] == pytest.approx(docs[1]["k2_per_unit_velocity"])


def test_scenario_gives_disturbance_bound_and_gain(tmp_path):
    # paper_two_link: d = 5 sin(3t) on both joints -> ||tau_d|| <= 5 sqrt(2);
    # the paper's k = 50 -> kr_min = 50 / 9.
    out = tmp_path / "s.json"
    argv = ["check", "two_link_payload", "--scenario", "paper_two_link", "--samples", "40"]
    assert main([*argv, "--json", str(out)]) == 1  # eq. (31) fails with the paper's k
    props = {p["name"]: p for p in json.loads(out.read_text())["properties"]}
    assert props["property_5"]["value"] == pytest.approx(5 * 2**0.5)
    assert props["reaching_gain"]["details"]["kr_min"] == pytest.approx(50 / 9)
    # An explicit --disturbance-bound wins over the scenario's.
    assert main([*argv, "--disturbance-bound", "1", "--json", str(out)]) == 1
    props = {p["name"]: p for p in json.loads(out.read_text())["properties"]}
    assert props["property_5"]["value"] == 1.0
