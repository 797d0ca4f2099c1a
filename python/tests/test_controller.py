"""Controller.update replaying a CLI run's measurements gives its torques,
bit for bit."""

import numpy as np
import pytest

import armctl
from conftest import assert_same_bits, float_column, read_csv_columns, run_cli

NOISY_PID = """\
duration = 2.0
[plant]
q0 = [0.3, -0.2]
[sensor]
velocity = true
position_noise = 1.0e-4
velocity_noise = 1.0e-3
delay_samples = 2
[actuator]
torque_limit = [40.0, 20.0]
[controller]
kind = "pid"
velocity = "measured"
"""

CASES = [
    "scenarios/repaired/exp1-q0.2.toml",  # FAFTPC: ASMO velocity, fuzzy friction, sigma
    "scenarios/paper/exp1-q0.5.toml",  # the printed design, up to its divergence
    "scenarios/ur5/repaired.toml",  # 6 joints, torque limits
    "noisy-pid",  # measured velocity with noise, delay and saturation
]


def columns(cells, prefix, n):
    return np.stack([float_column(cells[f"{prefix}{i + 1}"]) for i in range(n)], axis=1)


@pytest.mark.parametrize("case", CASES)
def test_replaying_the_measurements_gives_the_cli_torques(cli, root, tmp_path, monkeypatch, case):
    monkeypatch.chdir(root)
    if case == "noisy-pid":
        path = tmp_path / "noisy.toml"
        path.write_text(NOISY_PID)
        case = str(path)
    out = tmp_path / "cli"
    p = run_cli(cli, "run", case, "--out", out, "--no-plots", check=False)
    assert p.returncode in (0, 3), p.stderr  # 3: diverged, its samples up to then
    _, cells = read_csv_columns(out / "trajectory.csv")
    scenario = armctl.Scenario.from_file(case)
    c = armctl.Controller.from_scenario(scenario)
    n = c.n_joints
    assert n == scenario.n_joints and c.period == scenario.control_period
    t = float_column(cells["t"])
    q = columns(cells, "q_meas", n)
    v = columns(cells, "v_meas", n)
    measured_v = not np.isnan(v).all()
    for replay in range(2):  # the second time after reset()
        tau = np.empty_like(q)
        v_est = np.full_like(q, np.nan)
        f_est = np.full_like(q, np.nan)
        sigma = np.full(len(t), np.nan)
        for k in range(len(t)):
            tau[k] = c.update(t[k], q[k], v[k] if measured_v else None)
            if c.velocity_estimate is not None:
                v_est[k] = c.velocity_estimate
            if c.friction_estimate is not None:
                f_est[k] = c.friction_estimate
            if c.sigma is not None:
                sigma[k] = c.sigma
        for i in range(n):
            assert_same_bits(tau[:, i], float_column(cells[f"tau{i + 1}"]), f"tau{i + 1}")
            assert_same_bits(v_est[:, i], float_column(cells[f"v_est{i + 1}"]), f"v_est{i + 1}")
            assert_same_bits(f_est[:, i], float_column(cells[f"friction_est{i + 1}"]), f"friction_est{i + 1}")
        assert_same_bits(sigma, float_column(cells["sigma"]), "sigma")
        c.reset()


def test_the_reference_and_the_limit_are_the_scenarios(root):
    s = armctl.Scenario.from_toml(NOISY_PID)
    c = armctl.Controller.from_scenario(s)
    assert c.tau is None and c.sigma is None
    tau = c.update(0.0, [5.0, -5.0], [0.0, 0.0])  # far from the reference: saturates
    assert np.all(np.abs(tau) <= [40.0, 20.0])
    assert np.any(np.abs(c.tau_commanded) > [40.0, 20.0])
    r = c.reference(1.0)
    run = armctl.run(s)
    k = 1000
    assert run.trajectory["t"][k] == 1.0
    assert r["q"][0] == run.trajectory["qd1"][k] and r["v"][1] == run.trajectory["vd2"][k]


def test_bad_measurements_are_value_errors(root):
    c = armctl.Controller.from_scenario(root / "scenarios/repaired/exp1-q0.2.toml")
    with pytest.raises(ValueError, match=r"q: 3 values given, the arm has 2 joints \(joint1, joint2\)"):
        c.update(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="measures no velocity"):
        c.update(0.0, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="t: NaN is not a finite number"):
        c.update(float("nan"), [0.0, 0.0])
    pid = armctl.Controller.from_scenario(armctl.Scenario.from_toml(NOISY_PID))
    with pytest.raises(ValueError, match="measures velocity"):
        pid.update(0.0, [0.0, 0.0])
