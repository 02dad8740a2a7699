"""Every TOML the library writes parses: strings escaped, keys quoted, one table per label.

``fsmc-pin gains ROBOT --toml`` prints tables to paste into a scenario; the
strings in it are file names and controller specs, which may hold quotes,
backslashes, control characters, characters beyond the BMP or (from a file
name that is not UTF-8) lone surrogates. Each output is checked with
``tomllib``, the parser that reads scenarios.
"""

import os
import shutil
import sys

import pytest

from fsmc_pin.cli import main
from fsmc_pin.cli.gains import toml_tables
from fsmc_pin.errors import InputError
from fsmc_pin.files import toml_key, toml_string
from fsmc_pin.studies.scenarios import load_scenario
from tests.support.two_link_scenario import two_link_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

HOSTILE = [
    "",
    "plain",
    'a "quoted" word',
    "back\\slash \\u0041 \\n",
    "every control: " + "".join(chr(c) for c in range(32)) + "\x7f",
    "tab\tnew\nline\rreturn",
    "accents é ü, CJK 漢字, astral 😀 𝄞",
    "'single' and '''triple''' quotes",
    "# not a comment ] [controllers.x]",
    "\u2028\u2029\x85\ufeff",
]


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_toml_string_round_trips(text):
    assert tomllib.loads(f"k = {toml_string(text)}")["k"] == text
    assert tomllib.loads(f"{toml_key(text)} = 1") == {text: 1}


def test_toml_key_is_bare_when_it_can_be():
    assert toml_key("kp") == "kp" and toml_key("k-p_2") == "k-p_2"
    assert toml_key("kα") == '"kα"' and toml_key("a.b") == '"a.b"'


def test_a_lone_surrogate_is_refused_naming_the_bytes():
    name = os.fsdecode(b"arm\xff.urdf")  # what Python makes of a non-UTF-8 file name
    with pytest.raises(InputError, match=r"URDF file 'arm\\xff\.urdf' is not valid UTF-8"):
        toml_string(name, "URDF file")
    with pytest.raises(InputError, match="not valid UTF-8"):
        toml_string("x\ud800y")


def test_toml_tables_parse_with_hostile_header_and_keys(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.py").write_text(TUNED)
    header = os.fsdecode(b"fsmc-pin gains /a\xff/b\x01c.urdf\nsecond line\x7f")
    gains = {"fsmc": {"kp": [1.0, 2.0], "kd": 3.0}, "x.py:Tuned": {"kα": 2.0, "on": True}}
    text = toml_tables(gains, header)
    doc = tomllib.loads(text)
    assert doc["controllers"]["fsmc"] == {"controller": "fsmc", "kp": [1.0, 2.0], "kd": 3.0}
    # Keyed by the registry name (Tuned.name), not the class name.
    assert doc["controllers"]["tuned"] == {"controller": "x.py:Tuned", "kα": 2.0, "on": True}
    comments = [ln for ln in text.splitlines() if ln.startswith("#")]
    assert comments == ["# fsmc-pin gains /a\\xff/b\\x01c.urdf", "# second line\\x7f"]
    assert 'controller = "x.py:Tuned"  # relative to the scenario file\'s folder' in text


def test_toml_tables_refuse_two_specs_of_one_table(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "pd.py").write_text(TUNED)
    clash = r"a/pd\.py:Tuned and --controller b/pd\.py:Tuned .*\[controllers\.tuned\]"
    with pytest.raises(InputError, match=clash):
        toml_tables({"a/pd.py:Tuned": {}, "b/pd.py:Tuned": {}})


TUNED = '''
import numpy as np
from fsmc_pin.control import Controller


class Tuned(Controller):
    """A controller with a blind gain rule and a non-ASCII parameter name."""

    name = "tuned"

    def __init__(self, robot, kα=1.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kα = kα  # kept under its own name: params() reads it

    @classmethod
    def suggest_params(cls, scales):
        return {"kα": 2.0}

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n)
'''

#: File names of the plugin (bytes: what the file system holds).
NAMES = [
    b"tuned.py",
    "tun😀ed.py".encode(),
    b"tun\x7fed.py",
    b'tun"ed.py',
    b"tun\\ed.py",
    b"tun\ned.py",
]


def test_gains_toml_of_plugins_with_hostile_file_names_parses(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = ["gains", "two_link_payload", "--toml"]
    specs = []
    for k, name in enumerate(NAMES):
        folder = tmp_path / f"d{k}"  # one table each: the class name is the table's
        folder.mkdir()
        path = os.path.join(os.fsencode(folder), name)
        with open(path, "w") as fh:
            text = TUNED.replace("Tuned", f"Tuned{k}")
            fh.write(text.replace('name = "tuned"', f'name = "tuned{k}"'))
        specs.append(f"{os.fsdecode(path)}:Tuned{k}")
    for spec in specs:
        argv += ["--controller", spec]
    assert main(argv + ["-c", "fsmc", "-c", "fsmc"]) == 0
    tables = tomllib.loads(capsys.readouterr().out)["controllers"]
    assert {t["controller"] for t in tables.values()} == {*specs, "fsmc"}
    assert all(tables[f"tuned{k}"]["kα"] == 2.0 for k in range(len(NAMES)))


def _cli_refusal(argv, capsys) -> str:
    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert not out and len(lines) == 1 and "Traceback" not in err, (out, err)
    assert lines[0].startswith("fsmc-pin gains: error: "), lines
    return lines[0]


def test_gains_toml_refuses_a_file_name_that_is_not_utf8(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with open(b"tun\xffed.py", "w") as fh:
        fh.write(TUNED)
    spec = os.fsdecode(b"tun\xffed.py") + ":Tuned"
    line = _cli_refusal(["gains", "two_link_payload", "--toml", "-c", spec], capsys)
    assert "--controller 'tun\\xffed.py:Tuned' is not valid UTF-8" in line


def test_gains_toml_refuses_a_label_clash(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "tuned.py").write_text(TUNED)
    argv = ["gains", "two_link_payload", "--toml", "-c", "a/tuned.py:Tuned"]
    line = _cli_refusal(argv + ["-c", "b/tuned.py:Tuned"], capsys)
    assert "both make the table [controllers.tuned]" in line
    # Two specs of one built-in class have one registry name, one table, too.
    argv = ["gains", "two_link_payload", "--toml", "-c", "fsmc"]
    line = _cli_refusal(argv + ["-c", "fsmc_pin.control.fsmc:AdaptiveFSMC"], capsys)
    assert "[controllers.fsmc]" in line


def test_gains_toml_of_a_robot_path_with_control_characters_parses(
    tmp_path, capsys, two_link_robot
):
    folder = tmp_path / "odd\x01 #dir\n"
    folder.mkdir()
    shutil.copy(two_link_robot.urdf_path, folder / "arm.urdf")
    argv = ["gains", str(folder / "arm.urdf"), "--toml", "-c", "pd"]
    assert main(argv) == 0
    doc = tomllib.loads(capsys.readouterr().out)
    assert set(doc["controllers"]) == {"pd"}


def test_gains_toml_of_a_plugin_is_a_scenario_fragment_keyed_by_its_registry_name(
    tmp_path, monkeypatch, capsys
):
    # The tables go under [controllers] of a scenario beside the plugin's file; the
    # label is the one `run --controller NAME` and the scenario loader use.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tuned.py").write_text(TUNED)
    argv = ["gains", "two_link_payload", "--toml", "-c", "tuned.py:Tuned", "-c", "ctc"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    scenario = two_link_scenario(name="frag", description="d", duration=0.02, controllers=text)
    (tmp_path / "frag.toml").write_text(scenario)
    sc = load_scenario("frag.toml")
    assert list(sc.controllers) == ["tuned", "ctc"]
    assert sc.controllers["tuned"] == {"controller": "tuned.py:Tuned", "params": {"kα": 2.0}}
    assert main(["run", "frag.toml", "--controller", "tuned", "--out", "out", "--json"]) == 0
    assert (tmp_path / "out" / "frag_tuned.npz").is_file()
