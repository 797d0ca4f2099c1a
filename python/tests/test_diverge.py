"""A run that diverges returns its partial data with completed = False, as
the CLI writes it (exit code 3)."""

import armctl
from conftest import assert_same_bits, float_column, read_csv_columns, read_json, run_cli

DIVERGING = """\
duration = 5.0
[plant]
q0 = [0.2, 0.2]
[controller]
kind = "pd"
kp = [3.0e4, 3.0e4]
kd = [0.0, 0.0]
[sim]
max_speed = 50.0
"""


def test_a_diverging_run_returns_its_data_up_to_the_divergence(cli, tmp_path):
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    out = tmp_path / "cli"
    p = run_cli(cli, "run", path, "--out", out, "--no-plots", check=False)
    assert p.returncode == 3, p.stderr
    run = armctl.run(str(path))
    assert run.completed is False
    summary = read_json(out / "summary.json")
    assert run.summary == summary
    assert summary["status"] == "diverged" and summary["reason"]
    assert run.summary["t_end"] < 5.0
    header, cells = read_csv_columns(out / "trajectory.csv")
    # kp = 3e4 without damping: the joints pass max_speed after some
    # samples (not at the first, where a larger gain's torque would stop
    # the run as a blown-up controller signal).
    assert 1 < len(run) == len(cells["t"]) < 5001
    for name in header:
        assert_same_bits(run.trajectory[name], float_column(cells[name]), name)
