"""armctl.sweep against `armctl sweep`'s runs.csv, shards, and the Dask example."""

import subprocess
import sys

import numpy as np
import pytest

import armctl
from conftest import assert_same_bits, float_column, read_csv_columns, run_cli

BASE = """\
duration = 0.5
[plant]
q0 = [0.2, 0.2]
[controller]
kind = "faftpc"
preset = "repaired"
"""

GRID = """\
base = "base.toml"
mode = "grid"
[[axis]]
key = "friction.fs"
values = [0.5, 1.5, 2.0]
[[axis]]
key = "sim.control_period"
values = [0.001, 0.002]
"""

RANDOM = """\
base = "base.toml"
mode = "random"
seed = 7
samples = 7
[[axis]]
key = "friction.mu0"
relative = true
distribution = { kind = "uniform", low = 0.5, high = 1.5 }
"""


@pytest.fixture
def sweeps(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "grid.toml").write_text(GRID)  # fs = 0.5 < fc: an invalid run
    (tmp_path / "random.toml").write_text(RANDOM)
    return tmp_path


def assert_equals_runs_csv(columns, path):
    header, cells = read_csv_columns(path)
    assert list(columns) == header
    assert columns["index"].dtype == np.int64
    assert columns["index"].tolist() == [int(c) for c in cells["index"]]
    for name in header[1:]:
        if name in ("status", "reason"):
            assert columns[name].tolist() == cells[name], name
        else:
            assert_same_bits(columns[name], float_column(cells[name]), name)


@pytest.mark.parametrize("name", ["grid.toml", "random.toml"])
def test_sweep_equals_runs_csv(cli, sweeps, name):
    path = sweeps / name
    run_cli(cli, "sweep", path, "--out", sweeps / "out")
    columns = armctl.sweep(path)
    assert_equals_runs_csv(columns, sweeps / "out" / "runs.csv")
    if name == "grid.toml":
        assert columns["status"].tolist().count("invalid") == 2
        assert columns["status"].tolist().count("ok") == 4


def test_shards_are_the_cli_shards_and_make_up_the_sweep(cli, sweeps):
    path = sweeps / "grid.toml"
    whole = armctl.sweep(path, threads=2)
    seen = []
    for k in (1, 2, 3):
        run_cli(cli, "sweep", path, "--shard", f"{k}/3", "--out", sweeps / f"s{k}")
        part = armctl.sweep(path, threads=1, shard=f"{k}/3")
        assert_equals_runs_csv(part, sweeps / f"s{k}" / "runs.csv")
        assert part["index"].tolist() == [i for i in range(6) if i % 3 == k - 1]
        seen += part["index"].tolist()
    assert sorted(seen) == whole["index"].tolist()


def test_sweep_progress_only_when_asked(sweeps, capfd):
    armctl.sweep(sweeps / "random.toml")
    assert capfd.readouterr().err == ""
    calls = []
    armctl.sweep(sweeps / "random.toml", progress=lambda done, total: calls.append((done, total)))
    assert sorted(calls) == [(k, 7) for k in range(1, 8)]


def test_the_dask_example_merges_shards_into_the_cli_sweep(cli, root, sweeps):
    pytest.importorskip("distributed")
    p = subprocess.run(
        [sys.executable, str(root / "python/examples/dask_sweep.py"), str(sweeps / "grid.toml"),
         "--shards", "3", "--workers", "2", "--cli", cli],
        capture_output=True, text=True, timeout=300,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "merged == armctl.sweep: True" in p.stdout
    assert "merged == the CLI's runs.csv: True" in p.stdout
