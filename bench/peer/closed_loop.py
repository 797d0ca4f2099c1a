#!/usr/bin/env python3
"""The closed-loop peer: Experiment 1, q(0) = (0.2, 0.2), the repaired FAFTPC
controller at 1 ms against the paper's arm with LuGre friction, written as a
user without armctl would: NumPy for the controller, SciPy's solve_ivp (RK45)
between the control samples with the torque held. The same equations as
armctl (docs/MODEL.md, sections 1-2 and 6-11).

Prints the wall time of the loop and writes t, q1, q2, tau1, tau2 per sample.

Usage: closed_loop.py [--rtol 1e-6] [--atol 1e-8] [--duration 20] [--out peer.csv]
"""
import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

A, B, C, D, E1, E2 = 6.7, 3.4, 3.0, 0.0, -7.0 / 12.0, 9.8
FC, FS, MU0, MU1, MU2, VS = 1.0, 1.5, 1e3, math.sqrt(1e5), 0.4, 1e-3
TS = 1e-3


def terms(q, v):
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    s12, c12, c1 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1]), math.cos(q[0])
    h = -C * s2 + D * c2
    m12 = B + C * c2 + D * s2
    M = np.array([[A + 2 * C * c2 + 2 * D * s2, m12], [m12, B]])
    Cm = np.array([[2 * h * v[1], h * v[1]], [-h * v[0], 0.0]])
    g2 = C * E2 * c12 + D * E2 * s12
    G = np.array([g2 + (A - B + E1) * E2 * c1, g2])
    return M, Cm, G, h


def rhs(t, y, tau):
    q, v, z = y[0:2], y[2:4], y[4:6]
    M, Cm, G, _ = terms(q, v)
    g = FC + (FS - FC) * np.exp(-((v / VS) ** 2))
    dz = v - MU0 * np.abs(v) * z / g
    F = MU0 * z + MU1 * dz + MU2 * v
    a = np.linalg.solve(M, tau - Cm @ v - G - F)
    return np.concatenate([v, a, dz])


def reference(t):
    w1, w2, w3, w4 = math.pi / 2, math.pi, 0.5, 0.7
    q = np.array([0.2 * math.sin(w1 * t) + 0.2 * math.sin(w2 * t), -0.2 * math.cos(w3 * t - 0.2) + 0.2 * math.cos(w4 * t)])
    v = np.array([0.2 * w1 * math.cos(w1 * t) + 0.2 * w2 * math.cos(w2 * t), 0.2 * w3 * math.sin(w3 * t - 0.2) - 0.2 * w4 * math.sin(w4 * t)])
    a = np.array([-0.2 * w1**2 * math.sin(w1 * t) - 0.2 * w2**2 * math.sin(w2 * t), 0.2 * w3**2 * math.cos(w3 * t - 0.2) - 0.2 * w4**2 * math.cos(w4 * t)])
    return q, v, a


def sgn(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def fal(e, gamma, delta):
    return e / delta ** (1 - gamma) if abs(e) <= delta else abs(e) ** gamma * sgn(e)


class Repaired:
    """The repaired preset: exact law, scaled error, P = M(q), sgn-form ASMO
    (gains 100 / 200), FLS on velocity trained by a momentum observer, torque
    limit (150, 75) N m with feedback scaling."""

    def __init__(self):
        self.alpha1, self.alpha2, self.r, self.eps = 50.0, 5.0, 0.6, 1e-3
        self.k1, self.k2 = 5.0, 20.0
        self.limit = np.array([150.0, 75.0])
        self.q1, self.q2, self.q3, self.phi, self.delta = 4.0, 4.0, 2.0, 1.0, 0.3
        self.gain_small, self.gain_large, self.nu1 = 100.0, 200.0, 1.0
        self.sigma0, self.sigma_inf, self.omega, self.tf = 2.0 / 3.0, 0.05, 0.08, 2.0
        self.centres = np.array([-math.pi / 6, -math.pi / 12, 0.0, math.pi / 12, math.pi / 6])
        self.width = math.pi / 24
        self.rate, self.bound, self.K = 20.0, 5.0, 50.0
        self.z = np.zeros((2, 3))
        self.nu = np.zeros(2)
        self.w = np.zeros((2, 5))
        self.started_obs = False
        self.started = False
        self.last_tau = np.zeros(2)
        self.p0 = None
        self.integral = np.zeros(2)
        self.F_obs = np.zeros(2)
        self.last_qv = None

    def observer(self, q):
        if not self.started_obs:
            self.z[:, 0] = q
            self.started_obs = True
            return self.z[:, 1].copy(), self.z[:, 2].copy()
        out = (self.z[:, 1].copy(), self.z[:, 2].copy())
        for i in range(2):
            z0, z1, z2 = self.z[i]
            e0 = z0 - q[i]
            L = self.gain_large + self.nu[i] if abs(e0) > self.phi else self.gain_small
            self.nu[i] += TS * self.nu1 * max(abs(e0) - self.delta, 0.0)
            k0, k1, k2 = self.q1 * L ** (1 / 3), self.q2 * math.sqrt(L), self.q3 * L
            v0 = -k0 * abs(e0) ** (2 / 3) * sgn(e0) + z1
            v1 = -k1 * math.sqrt(abs(z1 - v0)) * sgn(z1 - v0) + z2
            dz2 = -k2 * sgn(z2 - v1)
            self.z[i] = [z0 + TS * v0 + 0.5 * TS * TS * z2, z1 + TS * v1, z2 + TS * dz2]
        return out

    def sigma(self, t):
        if t >= self.tf:
            return self.sigma_inf, 0.0, 0.0
        d = self.tf - t
        u, du, ddu = t * self.tf / d, self.tf**2 / d**2, 2 * self.tf**2 / d**3
        E = self.sigma0 * math.exp(-self.omega * u)
        return E + self.sigma_inf, -self.omega * du * E, (self.omega**2 * du**2 - self.omega * ddu) * E

    def zeta(self, x):
        d = ((x - self.centres) / self.width) ** 2
        mu = np.exp(d.min() - d)
        return mu / mu.sum()

    def momentum(self, q, v, M):
        p = M @ v
        if self.last_qv is None:
            self.p0 = p
        else:
            ql, vl = self.last_qv
            _, _, Gl, hl = terms(ql, vl)
            Cchr = np.array([[hl * vl[1], hl * (vl[0] + vl[1])], [-hl * vl[0], 0.0]])
            drive = self.last_tau + Cchr.T @ vl - Gl
            self.integral += (drive - self.F_obs) * TS
        self.last_qv = (q.copy(), v.copy())
        self.F_obs = self.K * (self.p0 - p + self.integral)
        return self.F_obs

    def update(self, t, q, qd, vd, ad):
        v, _ = self.observer(q)
        s_val, ds, dds = self.sigma(t)
        e, de = qd - q, vd - v
        M, Cm, G, _ = terms(q, v)
        u = np.zeros(2)
        for i in range(2):
            rho = e[i] / s_val
            rate = de[i] / s_val - e[i] * ds / s_val**2
            gain = 1 / s_val
            drift = -2 * de[i] * ds / s_val**2 - e[i] * dds / s_val**2 + 2 * e[i] * ds**2 / s_val**3
            X = rho
            aX = abs(X)
            sg = aX**self.r * sgn(X)
            dsg = self.r * aX ** (self.r - 1) if aX > self.eps else self.r * self.eps ** (self.r - 1)
            s = rate + self.alpha1 * X + self.alpha2 * sg
            beta = self.alpha1 + self.alpha2 * dsg
            reach = self.k1 * fal(s, 0.2, 0.3) + self.k2 * s
            u[i] = ad[i] + (drift + beta * rate + reach) / gain
        zetas = [self.zeta(v[i]) for i in range(2)]
        fls = np.array([self.w[i] @ zetas[i] for i in range(2)])
        observed = self.momentum(q, v, M)
        z_hat = Cm @ v + G + fls
        ff = M @ ad + z_hat
        fb = M @ (u - ad)
        lam = 1.0
        for i in range(2):
            total = ff[i] + fb[i]
            if abs(total) > self.limit[i] and fb[i] != 0:
                edge = self.limit[i] - ff[i] if fb[i] > 0 else -self.limit[i] - ff[i]
                lam = min(lam, min(max(edge / fb[i], 0.0), 1.0))
        tau = np.clip(ff + lam * fb, -self.limit, self.limit)
        if self.started:
            for i in range(2):
                self.w[i] = np.clip(self.w[i] + TS * self.rate * (observed[i] - fls[i]) * zetas[i], -self.bound, self.bound)
        self.last_tau = tau
        self.started = True
        return tau


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol", type=float, default=1e-8)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default="peer_closed_loop.csv")
    args = ap.parse_args()
    n = int(round(args.duration / TS))
    y = np.array([0.2, 0.2, 0.0, 0.0, 0.0, 0.0])
    ctrl = Repaired()
    rows = []
    start = time.perf_counter()
    for k in range(n + 1):
        t = k * TS
        qd, vd, ad = reference(t)
        tau = np.clip(ctrl.update(t, y[0:2].copy(), qd, vd, ad), [-150.0, -75.0], [150.0, 75.0])
        rows.append((t, y[0], y[1], tau[0], tau[1]))
        if k == n:
            break
        sol = solve_ivp(rhs, (t, t + TS), y, method="RK45", rtol=args.rtol, atol=args.atol, args=(tau,))
        y = sol.y[:, -1]
    elapsed = time.perf_counter() - start
    np.savetxt(args.out, np.array(rows), delimiter=",", header="t,q1,q2,tau1,tau2", comments="")
    print(f"closed loop, solve_ivp RK45 rtol={args.rtol} atol={args.atol}: {elapsed:.3f} s")


if __name__ == "__main__":
    main()
