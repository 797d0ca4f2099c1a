"""Benchmarks of the Python package (docs/PERFORMANCE.md, "Python"):

1. Controller.update per call from Python: the repaired FAFTPC of the 20 s
   scenario, replaying its run's measurements (one call per 1 ms sample);
2. armctl.run of the 20 s repaired scenario (scenarios/repaired/exp1-q0.2.toml)
   against the CLI's simulation time: what `armctl run` computes before it
   writes its files (assemble, run, summary), timed inside Rust in the same
   process (armctl._armctl._time_simulation), the two interleaved so that
   both see the same phase of a shared machine; and, for scale, the whole
   `armctl run --no-plots` process, which also writes trajectory.csv.

    python bench/python/bench.py [--cli target/release/armctl] [--repeat 7]

Best of --repeat for each; run from anywhere.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import armctl
from armctl._armctl import _time_simulation

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios/repaired/exp1-q0.2.toml"


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cli", default=str(ROOT / "target/release/armctl"))
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    print(f"{platform.platform()}, Python {platform.python_version()}, numpy {np.__version__}, armctl {armctl.__version__}")

    scenario = armctl.Scenario.from_file(SCENARIO)
    run = armctl.run(scenario)
    tr = run.trajectory
    t = tr["t"]
    q = np.stack([tr["q_meas1"], tr["q_meas2"]], axis=1)
    c = armctl.Controller.from_scenario(scenario)

    def replay():
        c.reset()
        update = c.update
        for k in range(len(t)):
            update(t[k], q[k])

    per_call = best(replay, args.repeat) / len(t)
    empty_loop = best(lambda: [None for k in range(len(t)) if (t[k], q[k])], args.repeat) / len(t)
    print(f"Controller.update: {per_call * 1e6:.2f} us per call ({len(t)} calls; the Python loop and indexing alone {empty_loop * 1e6:.2f} us)")

    py_times, rust_times = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        armctl.run(scenario)
        py_times.append(time.perf_counter() - t0)
        rust_times.append(_time_simulation(scenario, 1))
    py_run, rust_run = min(py_times), min(rust_times)
    py_med, rust_med = float(np.median(py_times)), float(np.median(rust_times))
    with tempfile.TemporaryDirectory() as out:
        cli_run = best(
            lambda: subprocess.run([args.cli, "run", str(SCENARIO), "--out", out, "--no-plots"], check=True, capture_output=True),
            args.repeat,
        )
    print(f"armctl.run (20 s repaired, 20001 samples): {py_run * 1e3:.1f} ms")
    print(f"the CLI's simulation (assemble + run + summary, in Rust): {rust_run * 1e3:.1f} ms")
    print(f"ratio armctl.run / simulation: {py_run / rust_run:.3f} (best of {args.repeat}); medians {py_med * 1e3:.1f} / {rust_med * 1e3:.1f} ms = {py_med / rust_med:.3f}")
    print(f"armctl run --no-plots, whole process (writes trajectory.csv): {cli_run * 1e3:.1f} ms")

if __name__ == "__main__":
    main()
