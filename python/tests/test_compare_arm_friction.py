"""armctl.compare against `armctl compare`; Arm against `armctl dynamics`;
the friction laws."""

import json
import math

import numpy as np
import pytest

import armctl
from conftest import assert_same_bits, float_column, read_csv_columns, run_cli

SHORT = """\
duration = 1.0
[plant]
q0 = [0.2, 0.2]
"""


def test_compare_equals_comparison_csv(cli, tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    names = ["pd", "faftpc-repaired", "smc"]
    run_cli(cli, "compare", path, "--controllers", ",".join(names), "--out", tmp_path / "out")
    header, cells = read_csv_columns(tmp_path / "out" / "comparison.csv")
    got = armctl.compare(path, names)
    assert list(got) == names
    for row, name in enumerate(cells["controller"]):
        e = got[name]
        assert e["status"] == cells["status"][row] and e["velocity"] == cells["velocity"][row]
        for col in header[3:]:
            assert_same_bits([e["metrics"][col]], [float(cells[col][row])], f"{name} {col}")
        _, traj = read_csv_columns(tmp_path / "out" / "runs" / name / "trajectory.csv")
        for col in e["run"].columns:
            assert_same_bits(e["run"].trajectory[col], float_column(traj[col]), f"{name} {col}")
    assert list(got["pd"]["metrics"]) == armctl.metric_names(2)


@pytest.mark.parametrize(
    "robot,q,v,tau",
    [
        ("scenarios/repaired/exp1-q0.2.toml", [0.3, -0.4], [0.5, 1.0], [2.0, -1.0]),
        ("robots/ur5/ur5.urdf", [0.1, -1.2, 1.2, -1.5, -1.5, 0.3], [0.1, 0.2, -0.3, 0.1, 0.0, 0.5], [1, 2, 3, 0.5, 0.2, 0.1]),
    ],
)
def test_arm_equals_armctl_dynamics(cli, root, monkeypatch, robot, q, v, tau):
    monkeypatch.chdir(root)
    p = run_cli(cli, "dynamics", robot, "--json", "--q", ",".join(map(str, q)), "--v", ",".join(map(str, v)),
                "--tau", ",".join(map(str, tau)))
    expected = json.loads(p.stdout)
    arm = armctl.Arm.from_urdf(robot) if robot.endswith(".urdf") else armctl.Arm.from_scenario(robot)
    assert arm.n_joints == len(q) and arm.joint_names == expected["joint_names"]
    assert arm.name == expected["robot"]
    m = arm.mass_matrix(q)
    assert m.shape == (len(q), len(q))
    assert_same_bits(m.ravel(), np.array(expected["mass_matrix"]).ravel(), "M")
    np.testing.assert_allclose(arm.coriolis(q, v) @ np.array(v), expected["coriolis"], rtol=1e-12, atol=1e-12)
    assert_same_bits(arm.gravity(q), expected["gravity"], "G")
    assert_same_bits(arm.forward_dynamics(q, v, tau), expected["acceleration"], "acceleration")
    a = arm.forward_dynamics(q, v, tau)
    np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), tau, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match=f"q: 1 values given, the arm has {len(q)} joints"):
        arm.gravity([0.0])
    with pytest.raises(ValueError, match="q: NaN is not a finite number"):
        arm.gravity([float("nan")] * len(q))


def test_lugre_steady_state_and_response():
    f = armctl.friction.LuGre()
    p = f.parameters
    v = np.linspace(-0.01, 0.01, 101)
    h = p["fc"] + (p["fs"] - p["fc"]) * np.exp(-((v / p["vs"]) ** 2))
    np.testing.assert_allclose(f.steady_state(v), np.sign(v) * h + p["mu2"] * v, rtol=1e-14, atol=1e-15)
    assert isinstance(f.steady_state(0.5), float)
    assert f.steady_state(v.reshape(101, 1)).shape == (101, 1)
    # At a constant velocity the response settles on the steady-state curve,
    # and from the steady state it stays there.
    t = np.linspace(0.0, 30.0, 3001)  # 30 s: at least 60 time constants mu0 |v| / h(v)
    for speed in (-0.02, 0.002, 0.5):
        torque, z = f.simulate(t, np.full_like(t, speed))
        assert z[0] == 0.0
        assert math.isclose(torque[-1], f.steady_state(speed), rel_tol=1e-9)
        z_ss = f.steady_state_deflection(speed)
        torque, z = f.simulate(t, np.full_like(t, speed), z0=z_ss)
        np.testing.assert_allclose(z, z_ss, rtol=1e-12)
    # Held velocity: the exact solution of dz/dt = v - a z over a step.
    torque, z = f.simulate([0.0, 1e-4], [0.01, 0.01])
    a = p["mu0"] * 0.01 / (p["fc"] + (p["fs"] - p["fc"]) * math.exp(-100.0))
    assert math.isclose(z[1], (0.01 / a) * (1 - math.exp(-a * 1e-4)), rel_tol=1e-12)
    assert math.isclose(torque[1], f.torque(0.01, z[1]), rel_tol=1e-15)
    np.testing.assert_allclose(f.deflection_rate(0.01, z[1]), 0.01 - a * z[1], rtol=1e-12)
    with pytest.raises(ValueError, match="must increase strictly"):
        f.simulate([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="fs"):
        armctl.friction.LuGre(fc=2.0, fs=1.0)


def test_static_laws():
    cv = armctl.friction.CoulombViscous(fc=2.0, viscous=0.5, v_reg=1e-3)
    assert cv.steady_state(1.0) == 2.5 and cv.steady_state(-1.0) == -2.5
    st = armctl.friction.Stribeck()
    assert math.isclose(st.steady_state(1e-3), 1.0 + 0.5 * math.exp(-1.0) + 0.4e-3, rel_tol=1e-14)
    with pytest.raises(ValueError, match="v_reg"):
        armctl.friction.CoulombViscous(v_reg=0.0)
