#!/usr/bin/env python3
"""The open-loop peer: the paper's arm with LuGre friction, zero torque,
q0 = (0.5, 0.5), 5 s, integrated with SciPy's solve_ivp (RK45) between 1 ms
samples, as a user without armctl would write it.

Prints the wall time of the solver calls and writes q at every sample to a
CSV for comparison with armctl's trajectory.csv.

Usage: open_loop.py [--rtol 1e-8] [--atol 1e-10] [--out peer.csv]
"""
import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

A, B, C, D, E1, E2 = 6.7, 3.4, 3.0, 0.0, -7.0 / 12.0, 9.8
FC, FS, MU0, MU1, MU2, VS, KAPPA = 1.0, 1.5, 1e3, np.sqrt(1e5), 0.4, 1e-3, 1.0


def rhs(t, y, tau):
    q1, q2, v1, v2, z1, z2 = y
    s2, c2 = np.sin(q2), np.cos(q2)
    c12, s12, c1 = np.cos(q1 + q2), np.sin(q1 + q2), np.cos(q1)
    M = np.array([[A + 2 * C * c2 + 2 * D * s2, B + C * c2 + D * s2], [B + C * c2 + D * s2, B]])
    h = -C * s2 + D * c2
    Cm = np.array([[2 * h * v2, h * v2], [-h * v1, 0.0]])
    G = np.array([C * E2 * c12 + D * E2 * s12 + (A - B + E1) * E2 * c1, C * E2 * c12 + D * E2 * s12])
    v = np.array([v1, v2])
    z = np.array([z1, z2])
    g = FC + (FS - FC) * np.exp(-((v / VS) ** 2))
    dz = v - MU0 * np.abs(v) * z / g
    F = KAPPA * (MU0 * z + MU1 * dz + MU2 * v)
    a = np.linalg.solve(M, tau - Cm @ v - G - F)
    return [v1, v2, a[0], a[1], dz[0], dz[1]]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--q0", type=float, default=0.5)
    ap.add_argument("--out", default="peer_open_loop.csv")
    args = ap.parse_args()
    ts = 1e-3
    n = int(round(args.duration / ts))
    y = np.array([args.q0, args.q0, 0.0, 0.0, 0.0, 0.0])
    tau = np.zeros(2)
    rows = [(0.0, y[0], y[1])]
    start = time.perf_counter()
    for k in range(n):
        sol = solve_ivp(rhs, (k * ts, (k + 1) * ts), y, method="RK45", rtol=args.rtol, atol=args.atol, args=(tau,))
        y = sol.y[:, -1]
        rows.append(((k + 1) * ts, y[0], y[1]))
    elapsed = time.perf_counter() - start
    np.savetxt(args.out, np.array(rows), delimiter=",", header="t,q1,q2", comments="")
    print(f"solve_ivp RK45 rtol={args.rtol} atol={args.atol}: {elapsed:.3f} s")


if __name__ == "__main__":
    main()
