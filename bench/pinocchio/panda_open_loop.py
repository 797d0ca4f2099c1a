"""The Panda open loop as a user without armctl would write it: Pinocchio's
aba for the rigid body, the paper's LuGre friction (Table 1) on every joint,
zero torque, 1 s from q0 = (0, -0.5, 0, -2, 0, 1.5, 0.7), v0 = 0, integrated
by SciPy's solve_ivp. The peer of armctl's Panda open loop (issue 12's
speed goal); DOP853 at rtol 1e-11 is the tight reference it is judged by.

    python3 bench/pinocchio/panda_open_loop.py [--rtol 1e-8] [--method RK45] [--out final.json]
"""

import argparse
import json
import math
import time

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

FC, FS, MU0, MU1, MU2, VS, KAPPA = 1.0, 1.5, 1e3, math.sqrt(1e5), 0.4, 1e-3, 1.0
Q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7])

model = pin.buildModelFromUrdf("robots/panda/panda.urdf")
model = pin.buildReducedModel(
    model, [model.getJointId("panda_finger_joint1"), model.getJointId("panda_finger_joint2")], pin.neutral(model)
)
data = model.createData()
n = model.nv
tau = np.zeros(n)


def rhs(t, y):
    q, v, z = y[:n], y[n : 2 * n], y[2 * n :]
    g = FC + (FS - FC) * np.exp(-((v / VS) ** 2))
    dz = v - MU0 * np.abs(v) * z / g
    friction = KAPPA * (MU0 * z + MU1 * dz + MU2 * v)
    a = pin.aba(model, data, q, v, tau - friction)
    return np.concatenate([v, a, dz])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=None)
    p.add_argument("--method", default="RK45")
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--out")
    a = p.parse_args()
    atol = a.atol if a.atol is not None else a.rtol * 1e-2
    y0 = np.concatenate([Q0, np.zeros(2 * n)])
    start = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, a.duration), y0, method=a.method, rtol=a.rtol, atol=atol)
    wall = time.perf_counter() - start
    q = sol.y[:n, -1]
    print(f"{a.method} rtol {a.rtol:g}: {wall:.2f} s, {sol.nfev} right-hand sides, status {sol.status}")
    print("q(T) =", " ".join(f"{x:.12f}" for x in q))
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"method": a.method, "rtol": a.rtol, "atol": atol, "wall_s": wall, "nfev": int(sol.nfev), "q": q.tolist(), "v": sol.y[n : 2 * n, -1].tolist()}, f, indent=1)


if __name__ == "__main__":
    main()
