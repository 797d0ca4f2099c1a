"""Tunes a gain with scipy.optimize over armctl.run: the repaired FAFTPC's
k1 on the 20 s Experiment 1 scenario, minimising the tracking error's RMS
(summed over the joints) plus a price on the torque's variation, by a
bounded scalar search over log10(k1).

    python python/examples/tune_gain.py [--scenario scenarios/repaired/exp1-q0.2.toml] [--key controller.k1]

Each evaluation is one armctl.run (about 0.1 s of simulation); the runs are
deterministic, so the search is too. Any number of the scenario can be
tuned the same way through Scenario.with_overrides and its dotted keys.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

import armctl

ROOT = Path(__file__).resolve().parents[2]


def objective_for(base: armctl.Scenario, key: str, torque_price: float):
    def cost(log_gain: float) -> float:
        run = armctl.run(base.with_overrides({key: 10.0 ** log_gain}))
        if not run.completed:
            return 1e6  # diverged: as bad as it gets
        m = run.summary["metrics"]
        return float(np.sum(m["rms"]) + torque_price * np.sum(m["torque_variation"]))

    return cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios/repaired/exp1-q0.2.toml"))
    parser.add_argument("--key", default="controller.k1", help="the dotted key of the gain")
    parser.add_argument("--low", type=float, default=0.5, help="the smallest gain tried")
    parser.add_argument("--high", type=float, default=50.0, help="the largest gain tried")
    parser.add_argument("--torque-price", type=float, default=1e-5, help="weight of the torque variation (rad per N m)")
    args = parser.parse_args()
    scenario = armctl.Scenario.from_file(args.scenario)
    cost = objective_for(scenario, args.key, args.torque_price)
    bounds = (np.log10(args.low), np.log10(args.high))
    result = minimize_scalar(cost, bounds=bounds, method="bounded", options={"xatol": 1e-3})
    name = args.key.rsplit(".", 1)[-1]
    print(f"{name} = {10.0 ** result.x:.4g} after {result.nfev} runs: cost {result.fun:.6g}")
    current = float(scenario.to_toml().split(f"\n{name} = ", 1)[1].split("\n", 1)[0])
    print(f"the scenario's own {name} = {current:g}: cost {cost(np.log10(current)):.6g}")


if __name__ == "__main__":
    main()
