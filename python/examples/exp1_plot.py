"""The paper's Experiment 1 (Section 4, Figs. 3-8) from Python, plotted with
matplotlib: the tracking errors of both joints for q(0) = 0, 0.2 and 0.5
with the prescribed bound +-sigma(t), and the torques.

    python python/examples/exp1_plot.py [--design repaired|paper] [--out exp1.png]

The default is the repaired design; `--design paper` runs the design as
printed, which diverges within the first second (see the paper report).

Run from the repository's root (the scenarios are scenarios/<design>/exp1-q*.toml).
The numbers are those of `armctl run` on the same files.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import armctl

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--design", choices=["paper", "repaired"], default="repaired")
    parser.add_argument("--out", default="exp1.png")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(11, 9))
    for q0, color in [("0", "C0"), ("0.2", "C1"), ("0.5", "C2")]:
        path = ROOT / "scenarios" / args.design / f"exp1-q{q0}.toml"
        run = armctl.run(path)
        tr = run.trajectory
        m = run.summary["metrics"]
        label = f"q(0) = {q0}" + ("" if run.completed else " (diverged)")
        for j in range(2):
            axes[0, j].plot(tr["t"], tr[f"e{j + 1}"], color=color, label=label)
            late = tr["t"] >= 1.0
            axes[1, j].plot(tr["t"][late], tr[f"e{j + 1}"][late], color=color)
            axes[2, j].plot(tr["t"], tr[f"tau{j + 1}"], color=color, lw=0.8)
        # The bound holds every joint's error (the same sigma(t) for each).
        for j in range(2):
            axes[0, j].plot(tr["t"], tr["sigma"], color=color, ls="--", lw=0.8)
            axes[0, j].plot(tr["t"], -tr["sigma"], color=color, ls="--", lw=0.8)
        print(f"{path.relative_to(ROOT)}: RMS error {m['rms']} rad, peak torque {m['peak_torque']} N m")
    for j in range(2):
        axes[0, j].set_title(f"joint {j + 1} tracking error e = q_d - q (rad)")
        axes[1, j].set_title(f"joint {j + 1} error after 1 s")
        axes[2, j].set_title(f"joint {j + 1} torque (N m)")
        for row in range(3):
            axes[row, j].set_xlabel("t (s)")
    axes[0, 0].legend()
    fig.suptitle(f"Experiment 1, {args.design} design (dashed: +-sigma(t))")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
