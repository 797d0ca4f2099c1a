"""Bad input raises ValueError with the CLI's message (the CLI's exit 2)."""

import pytest

import armctl
from conftest import run_cli

BAD = {
    "negative-duration.toml": "duration = -1.0\n",
    "unknown-key.toml": "duration = 1.0\n[controller]\nkind = \"pd\"\nkpp = 3.0\n",
    "bad-friction.toml": "duration = 1.0\n[friction]\nmodel = \"lugre\"\nfs = 0.5\n",
    "empty.toml": "# nothing\n",
    "not-toml.toml": "duration = = 1\n",
}


def cli_message(cli, *args):
    p = run_cli(cli, *args, check=False)
    assert p.returncode == 2, (p.returncode, p.stderr)
    line = p.stderr.strip()
    assert line.startswith("error: "), line
    return line[len("error: "):]


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_scenario_is_a_value_error_with_the_cli_message(cli, tmp_path, name):
    path = tmp_path / name
    path.write_text(BAD[name])
    expected = cli_message(cli, "run", path, "--out", tmp_path / "out", "--no-plots")
    for call in (armctl.run, armctl.Scenario.from_file, armctl.Controller.from_scenario, armctl.Arm.from_scenario):
        with pytest.raises(ValueError) as e:
            call(str(path))
        assert str(e.value) == expected, call
    with pytest.raises(ValueError) as e:
        armctl.Scenario.from_toml(BAD[name], label=str(path))
    assert str(e.value) == expected


def test_a_missing_file(cli, tmp_path):
    path = tmp_path / "missing.toml"
    expected = cli_message(cli, "run", path, "--out", tmp_path / "out")
    with pytest.raises(ValueError) as e:
        armctl.run(path)
    assert str(e.value) == expected


def test_toml_text_given_as_a_path_says_what_to_do():
    with pytest.raises(ValueError, match="Scenario.from_toml"):
        armctl.run("duration = 1.0\n[controller]\nkind = \"pd\"\n")
    with pytest.raises(TypeError, match="armctl.Scenario or the path"):
        armctl.run(42)


def test_sweep_and_compare_arguments(cli, root, tmp_path):
    sweep = root / "scenarios/sweeps/control-period.toml"
    expected = cli_message(cli, "sweep", sweep, "--shard", "3/2", "--out", tmp_path / "s")
    with pytest.raises(ValueError) as e:
        armctl.sweep(sweep, shard="3/2")
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="--shard"):
        armctl.sweep(sweep, shard="x")
    with pytest.raises(ValueError, match=r"--threads.*\[1, 256\]"):
        armctl.sweep(sweep, threads=0)
    scenario = root / "scenarios/repaired/exp1-q0.2.toml"
    expected = cli_message(cli, "compare", scenario, "--controllers", "pd,lqr", "--out", tmp_path / "c")
    with pytest.raises(ValueError) as e:
        armctl.compare(scenario, ["pd", "lqr"])
    assert str(e.value) == expected
    # A scenario file given as a sweep, and a sweep file given as a scenario.
    expected = cli_message(cli, "sweep", scenario, "--out", tmp_path / "s2")
    with pytest.raises(ValueError) as e:
        armctl.sweep(scenario)
    assert str(e.value) == expected
    expected = cli_message(cli, "run", sweep, "--out", tmp_path / "r")
    with pytest.raises(ValueError) as e:
        armctl.run(sweep)
    assert str(e.value) == expected
