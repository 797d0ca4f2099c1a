#!/usr/bin/env bash
# Issue 5's throughput check: 10,000 runs of a 20 s paper scenario
# (scenarios/sweeps/friction-mc.toml: Experiment 1, q(0) = 0.2, repaired
# design, LuGre parameters drawn +-50 %) with `armctl sweep` on every core,
# report included. Prints the wall time and runs per second on its last line.
# Usage: bash bench/sweep_10k.sh [RUNS] (default 10000).
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
runs=${1:-10000}
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -e "s#^base = \"../repaired/#base = \"$top/scenarios/repaired/#" \
    -e "s/^samples = .*/samples = $runs/" scenarios/sweeps/friction-mc.toml > "$work/sweep.toml"
t0=$(date +%s.%N)
./target/release/armctl sweep "$work/sweep.toml" --out "$work/out" > /dev/null
t1=$(date +%s.%N)
rows=$(($(wc -l < "$work/out/runs.csv") - 1))
python3 - "$t0" "$t1" "$rows" "$(nproc)" <<'PY'
import sys
t0, t1, rows, cores = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
wall = t1 - t0
print(f"{rows} runs on {cores} cores in {wall:.1f} s: {rows / wall:.1f} runs/s "
      f"(10,000 runs would take {10000 / (rows / wall):.0f} s; target 60 s)")
PY
