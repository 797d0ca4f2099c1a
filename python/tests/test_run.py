"""armctl.run against `armctl run`: the same columns, values and summary."""

import shutil

import numpy as np
import pytest

import armctl
from conftest import assert_same_bits, float_column, read_csv_columns, read_json, run_cli

SCENARIOS = [
    "scenarios/repaired/exp1-q0.2.toml",  # the 20 s repaired run, FAFTPC
    "scenarios/paper/exp2-case1.toml",  # the printed design (it diverges)
    "scenarios/basic/open-loop.toml",  # no controller
    "scenarios/ur5/open-loop.toml",  # a URDF chain of 6 joints
]


def cli_run(cli, tmp_path, scenario):
    """`armctl run` of the scenario; its exit code: 0, or 3 if it diverged."""
    out = tmp_path / "cli"
    p = run_cli(cli, "run", scenario, "--out", out, "--no-plots", check=False)
    assert p.returncode in (0, 3), p.stderr
    return out, p.returncode


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_run_equals_the_cli_column_by_column(cli, root, tmp_path, monkeypatch, scenario):
    monkeypatch.chdir(root)  # the CLI and the package get the same relative path
    out, code = cli_run(cli, tmp_path, scenario)
    run = armctl.run(scenario)
    header, cells = read_csv_columns(out / "trajectory.csv")
    assert run.columns == header
    assert list(run.trajectory) == header
    for name in header:
        column = run.trajectory[name]
        assert column.dtype == np.float64 and column.ndim == 1
        assert_same_bits(column, float_column(cells[name]), name)
    assert run.summary == read_json(out / "summary.json")
    assert run.completed is (code == 0) and run.summary["completed"] is run.completed
    assert len(run) == run.summary["samples"]
    # scenario.toml is the resolved file after its two comment lines.
    written = (out / "scenario.toml").read_text().split("\n", 2)[2]
    assert armctl.Scenario.from_file(scenario).to_toml() == written


def test_a_scenario_object_a_toml_string_and_a_path_run_the_same(root, monkeypatch):
    monkeypatch.chdir(root)
    path = "scenarios/repaired/exp1-q0.2.toml"
    text = (root / path).read_text()
    a = armctl.run(path)
    b = armctl.run(armctl.Scenario.from_toml(text, label=path))
    c = armctl.run(armctl.Scenario.from_file(root / path))
    for name in a.columns:
        assert_same_bits(a.trajectory[name], b.trajectory[name], name)
        assert_same_bits(a.trajectory[name], c.trajectory[name], name)
    assert a.summary == b.summary


def test_to_pandas_has_the_columns_in_order(root):
    pandas = pytest.importorskip("pandas")
    run = armctl.run(armctl.Scenario.from_toml("duration = 0.2\n[controller]\nkind = \"pd\"\n"))
    df = run.to_pandas()
    assert isinstance(df, pandas.DataFrame)
    assert list(df.columns) == run.columns and len(df) == 201
    assert_same_bits(df["tau1"].to_numpy(), run.trajectory["tau1"], "tau1")


def test_with_overrides_is_the_edited_file(root, tmp_path):
    base = root / "scenarios/repaired/exp1-q0.2.toml"
    s = armctl.Scenario.from_file(base).with_overrides({"friction.fs": 1.8, "duration": 2.0})
    edited = armctl.Scenario.from_toml(
        armctl.Scenario.from_file(base).to_toml().replace("fs = 1.5", "fs = 1.8").replace(
            "duration = 20.0", "duration = 2.0"
        )
    )
    assert s.to_toml() == edited.to_toml()
    assert "fs = 1.8" in s.to_toml() and s.duration == 2.0
    with pytest.raises(ValueError, match="friction.nope"):
        armctl.Scenario.from_file(base).with_overrides({"friction.nope": 1.0})
    with pytest.raises(ValueError, match="fs"):
        armctl.Scenario.from_file(base).with_overrides({"friction.fs": 0.5})  # fs < fc


def test_progress_only_when_asked(capfd):
    s = armctl.Scenario.from_toml("duration = 2.5\n[controller]\nkind = \"pd\"\n")
    armctl.run(s)
    assert capfd.readouterr().err == ""
    seen = []
    armctl.run(s, progress=seen.append)
    assert seen and seen[-1] == 2.5 and seen == sorted(seen)
    armctl.run(s, progress=True)
    assert "s simulated" in capfd.readouterr().err


def test_a_run_releases_the_gil(root):
    """Another Python thread keeps running while a run goes on: with the GIL
    held it could not take a step between the run's start and its end."""
    import threading
    import time

    s = armctl.Scenario.from_file(root / "scenarios/repaired/exp1-q0.2.toml")
    span = []

    def work():
        start = time.perf_counter()  # this thread holds the GIL here
        run = armctl.run(s)
        span.extend([start, time.perf_counter(), run.completed])

    t = threading.Thread(target=work)
    stamps = []
    t.start()
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    start, end, completed = span
    assert completed
    during = [x for x in stamps if start < x < end]
    assert len(during) > 100, (len(during), end - start)
