"""Figures as objects: Result.plot, plot_results, the study figures, `fsmc-pin plot`, units.

Short runs (1 s of the paper's SCARA: joints 1 and 2 revolute, joint 3
prismatic) keep the file quick; figures are drawn with the Agg backend.
"""

from __future__ import annotations

import struct
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from fsmc_pin import plots  # noqa: E402
from fsmc_pin.cli import main  # noqa: E402
from fsmc_pin.errors import InputError  # noqa: E402
from fsmc_pin.sim.result import load_result  # noqa: E402
from fsmc_pin.studies.reproduce import tables as repro_tables  # noqa: E402
from fsmc_pin.studies.scenarios import load_scenario  # noqa: E402
from fsmc_pin.studies.sweep import report as sweep_report  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """FSMC and SMC on the SCARA for 1 s, saved: label -> (Result, path)."""
    folder = tmp_path_factory.mktemp("runs")
    sc = load_scenario("paper_scara")
    out = {}
    for label in ("fsmc", "smc"):
        r = sc.run(label, duration=1.0)
        out[label] = (r, r.save(folder / f"scara_{label}.npz"))
    return out


def _visible_axes(fig):
    return [a for a in fig.axes if a.get_visible()]


def _ylabels(fig) -> list[str]:
    return [a.get_ylabel() for a in _visible_axes(fig)]


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_result_plot_returns_a_figure_with_units_per_joint_type(runs):
    r = runs["fsmc"][0]
    fig = r.plot(signals=("s", "kr"))
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 5 * 3  # position, error, torque, s, kr x 3 joints
    grid = [axes[i * 3 : (i + 1) * 3] for i in range(5)]  # rows of the (5, 3) grid
    assert [a.get_ylabel() for a in grid[0]] == ["position q [rad]"] * 2 + ["position q [m]"]
    assert [a.get_ylabel() for a in grid[2]] == ["torque [N m]"] * 2 + ["force [N]"]
    assert [a.get_ylabel() for a in grid[3]] == ["s [rad/s]"] * 2 + ["s [m/s]"]
    assert [a.get_ylabel() for a in grid[4]] == ["kr [N m]"] * 2 + ["kr [N]"]
    assert all(a.get_xlabel() == "time [s]" for a in axes)
    assert "joint3 (prismatic)" in grid[0][2].get_title()
    # Nothing registered with pyplot: the caller decides whether to show it.
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []


def test_joint_selection_by_index_or_name(runs):
    r = runs["smc"][0]
    fig = r.plot(joints=["joint3"])
    assert len(fig.axes) == 3 and fig.axes[2].get_ylabel() == "force [N]"
    fig = r.plot(joints=0)
    assert len(fig.axes) == 3 and fig.axes[2].get_ylabel() == "torque [N m]"


def test_overlay_of_two_results_has_both_in_the_legend(runs):
    fig = plots.plot_results([runs["fsmc"][0], runs["smc"][0]], labels=["FSMC", "SMC"])
    texts = _legend_texts(fig)
    assert "reference qd" in texts and "FSMC" in texts
    # The SMC's sgn torque chatters: drawn thin and behind, and the legend says so.
    assert any(t.startswith("SMC") and "chattering" in t for t in texts)
    torque = fig.axes[2 * 3]  # row "torque", joint 1
    widths = {line.get_label(): (line.get_linewidth(), line.get_zorder()) for line in torque.lines}
    assert widths["SMC"][0] < widths["FSMC"][0] and widths["SMC"][1] < widths["FSMC"][1]
    # A dict gives the labels; "panels" gives each result its own torque row.
    fig = plots.plot_results({k: v[0] for k, v in runs.items()}, joints=[2], layout="panels")
    assert _ylabels(fig) == [
        "position q [m]",
        "error qd - q [m]",
        "force [N]",
        "force [N]",
    ]
    texts = _legend_texts(fig)
    assert "fsmc" in texts and any(t.startswith("smc") for t in texts)


def test_unknown_joint_or_signal_is_a_clear_error(runs):
    r = runs["smc"][0]
    with pytest.raises(InputError, match=r"no signal 'kr' \(its controller 'smc' records: s, "):
        r.plot(signals=["kr"])
    with pytest.raises(InputError, match=r"no joint 'elbow' \(it has indices 0..2: joint1"):
        r.plot(joints=["elbow"])
    with pytest.raises(InputError, match="no joint 3"):
        plots.plot_results([r], joints=[3])
    with pytest.raises(InputError, match="layout 'grid'"):
        plots.plot_results([r], layout="grid")


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_cli_plot_writes_png_and_svg(runs, tmp_path, capsys):
    f, s = str(runs["fsmc"][1]), str(runs["smc"][1])
    out = tmp_path / "fig" / "both.png"
    argv = ["plot", f, s, "--joints", "1,3", "--signals", "s", "--labels", "A,B"]
    assert main(argv + ["--out", str(out), "--dpi", "50", "--svg"]) == 0
    # Two joint columns: max(6, 2 x 4) x (2 x 4 rows + 1.2) inches at 50 dpi.
    assert _png_size(out.read_bytes()) == (400, 460)
    svg = out.with_suffix(".svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert str(out) in capsys.readouterr().out
    assert main(["plot", f, "--out", str(tmp_path / "one.svg")]) == 0
    assert "<svg" in (tmp_path / "one.svg").read_text()
    # Without --out: beside the first result.
    assert main(["plot", f]) == 0
    beside = runs["fsmc"][1].with_name("scara_fsmc.png")
    assert beside.read_bytes()[:8] == PNG
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]  # no temporary file left


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--joints", "4"], r"scara_fsmc.npz: no joint '4' \(--joints takes 1..3"),
        (["--signals", "s,zz"], r"scara_fsmc.npz: no signal 'zz'"),
        (["--out", "x.jpg"], r"--out x.jpg: unknown figure format '.jpg'"),
        (["--labels", "A,B"], r"--labels 'A,B': 2 label\(s\) for 1 result file"),
        (["--dpi", "0"], r"--dpi 0: must be from 1 to 2000"),
    ],
)
def test_cli_plot_bad_input_is_one_line_exit_2(runs, tmp_path, capsys, monkeypatch, extra, message):
    import re

    monkeypatch.chdir(tmp_path)
    assert main(["plot", str(runs["fsmc"][1]), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fsmc-pin plot: error: "), err
    assert re.search(message, err[0]), err[0]
    assert list(tmp_path.iterdir()) == []


def test_cli_plot_missing_or_broken_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    for path, message in ((tmp_path / "nope.npz", "no such result file"), (bad, "not a valid")):
        assert main(["plot", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(path) in err[0] and message in err[0]


def test_save_figure_is_atomic_and_checks_the_format(runs, tmp_path):
    fig = runs["fsmc"][0].plot(joints=[0])
    written = plots.save_figure(fig, tmp_path / "a.png", dpi=40, svg=True)
    assert [p.name for p in written] == ["a.png", "a.svg"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "a.svg"]
    with pytest.raises(InputError, match="unknown figure format"):
        plots.save_figure(fig, tmp_path / "a.bmp")


def _every_axis_has_an_x_label(fig):
    axes = _visible_axes(fig)
    assert axes
    missing = [a.get_title() or a.get_ylabel() for a in axes if not a.get_xlabel()]
    assert not missing, missing


def test_reproduction_figures_label_every_axis(runs):
    results = {k: v[0] for k, v in runs.items()}
    for j in range(3):
        fig = plots.joint_figure(results, j, "t", labels={"fsmc": "FSMC", "smc": "SMC"})
        _every_axis_has_an_x_label(fig)
        assert {"desired", "FSMC", "SMC"} <= set(_legend_texts(fig))
    assert fig.axes[2].get_ylabel() == "force [N]"  # joint 3 is prismatic
    # The chattering SMC is behind the FSMC, translucent.
    lines = {ln.get_label(): ln for ln in fig.axes[2].lines}
    assert lines["smc"].get_zorder() < lines["fsmc"].get_zorder() and lines["smc"].get_alpha() < 1
    fig = plots.kr_figure(results["fsmc"], "kr")
    _every_axis_has_an_x_label(fig)
    assert _ylabels(fig) == ["kr [N m]", "kr [N m]", "kr [N]"]
    summary = {
        "robots": {
            "scara": {
                "title": "SCARA",
                "joint_names": ["joint1", "joint2", "joint3"],
                "joint_types": ["revolute", "revolute", "prismatic"],
                "controllers": {
                    "fsmc": {"iae": [0.01, 0.02, 0.001]},
                    "smc": {"iae": [0.5, 3.0, 0.1]},
                },
            }
        }
    }
    fig = plots.iae_bar_chart(summary)
    _every_axis_has_an_x_label(fig)
    assert fig.axes[0].get_yscale() == "log"  # 3000x between the smallest and largest
    assert "m s" in [t.get_text() for t in fig.axes[0].get_xticklabels()][2]


def _sweep(values: dict):
    names = list(values)
    n = len(next(iter(values.values())))
    records = [
        {
            "index": i,
            "runs": {c: {"diverged": False, "metrics": values[c][i]} for c in names},
        }
        for i in range(n)
    ]
    params = {"scenario": "paper_scara", "samples": n, "controllers": names}
    params.update(seed=0, perturb={"mass": 0.2}, duration=1.0)
    return sweep_report.summarize(records, params), records


def test_sweep_figures_have_units_and_log_scale_when_spanning_decades():
    fsmc = [{"iae.total": 0.01 * (i + 1), "chattering_index.joint3": 5.0 + i} for i in range(5)]
    smc = [{"iae.total": 10.0 * (i + 1), "chattering_index.joint3": 6.0 + i} for i in range(5)]
    summary, records = _sweep({"fsmc": fsmc, "smc_with_a_long_name": smc})
    assert summary["units"] == {"chattering_index.joint3": "N/s", "iae.total": "rad s + m s"}
    keys = ["iae.total", "chattering_index.joint3"]
    box = plots.sweep_boxplots(summary, records, keys)
    hist = plots.sweep_histograms(summary, records, keys)
    for fig in (box, hist):
        _every_axis_has_an_x_label(fig)
    assert box.axes[0].get_yscale() == "log" and box.axes[1].get_yscale() == "linear"
    assert box.axes[0].get_ylabel() == "iae.total [rad s + m s] (log)"
    assert box.axes[1].get_ylabel() == "chattering_index.joint3 [N/s]"
    assert hist.axes[0].get_xscale() == "log" and hist.axes[1].get_xlabel().endswith("[N/s]")
    assert all(a.get_ylabel() == "samples" for a in hist.axes)
    assert box.get_layout_engine() is not None  # constrained: labels do not overlap
    md = sweep_report.summary_markdown(summary)
    assert "| chattering_index.joint3 [N/s] |" in md and "| iae.total [rad s + m s] |" in md


def test_tables_use_n_for_the_prismatic_joint():
    rob = {
        "joint_names": ["joint1", "joint2", "joint3"],
        "joint_types": ["revolute", "revolute", "prismatic"],
        "controllers": {
            label: {"iae": [1.0, 2.0, 3.0], "chattering_index": [4.0, 5.0, 6.0]}
            | {"effort": [7.0, 8.0, 9.0]}
            for label in ("fsmc", "smc")
        },
    }
    table = repro_tables.render_table3({"robots": {"scara": rob}})
    rows = [line for line in table.splitlines() if "| joint3 |" in line]
    assert rows and "3 m s" in rows[0] and "6 N/s" in rows[0] and "9 N^2 s" in rows[0]
    assert "N m" not in rows[0]
    row1 = next(line for line in table.splitlines() if "| joint1 |" in line)
    assert "4 N m/s" in row1 and "7 N^2 m^2 s" in row1
    assert repro_tables.fmt_joints([1, 2], units=["rad s", "m s"]) == "1 rad s / 2 m s"


def test_run_table_headers_carry_units(tmp_path, capsys):
    argv = ["run", "paper_scara", "--controller", "pd", "--duration", "0.05"]
    assert main(argv + ["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "IAE [rad s / rad s / m s]" in out and "TV(tau)/s [N m/s / N m/s / N/s]" in out


@pytest.mark.subprocess
def test_importing_fsmc_pin_does_not_import_matplotlib():
    code = (
        "import sys, fsmc_pin, fsmc_pin.plots, fsmc_pin.sim.plotting\n"
        "fsmc_pin.Result\n"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_loaded_result_plots_like_the_original(runs):
    r = load_result(runs["fsmc"][1])
    assert _ylabels(r.plot(joints=[2])) == ["position q [m]", "error qd - q [m]", "force [N]"]


def test_envelope_keeps_every_extreme_of_a_chattering_trace():
    from fsmc_pin.sim.plotting import envelope

    rng = np.random.default_rng(1)
    t = np.arange(20001) * 1e-3
    y = np.sign(rng.standard_normal(t.size)) * 70.0 + np.sin(t)
    te, ye = envelope(t, y, points=4000)
    assert ye.size <= 4000 + 10 and np.all(np.diff(te) >= 0)
    # every window of the original has its min and max in the envelope (to one bin, 11 ms)
    for a in range(0, t.size - 200, 997):
        w, we = slice(a, a + 200), (te >= t[a] - 0.012) & (te <= t[a + 199] + 0.012)
        assert ye[we].max() >= y[w].max() - 1e-9 and ye[we].min() <= y[w].min() + 1e-9
    assert set(zip(te, ye)) <= set(zip(t, y))  # only samples of the trace
    short_t, short_y = envelope(t[:100], y[:100])
    assert short_y is not None and short_y.size == 100
