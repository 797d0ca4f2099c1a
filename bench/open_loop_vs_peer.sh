#!/usr/bin/env bash
# Runs the open-loop scenario (5 s, rtol 1e-8, atol 1e-10) with armctl (whole
# process, --no-plots) and with the SciPy peer (solver calls only), checks
# that their positions agree, and prints the speed ratio on the last line.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
[ -x bench/peer/.venv/bin/python ] || bash bench/peer/setup.sh
cargo build --release --quiet
work=$(mktemp -d)
sed -e 's/^rtol = .*/rtol = 1e-8/' -e 's/^atol = .*/atol = 1e-10/' scenarios/basic/open-loop.toml > "$work/ol.toml"
start=$(date +%s.%N)
./target/release/armctl run "$work/ol.toml" --out "$work/armctl" --no-plots > /dev/null
end=$(date +%s.%N)
armctl_s=$(echo "$end - $start" | bc -l)
peer_line=$(bench/peer/.venv/bin/python bench/peer/open_loop.py --rtol 1e-8 --atol 1e-10 --out "$work/peer.csv")
echo "$peer_line"
peer_s=$(echo "$peer_line" | sed -E 's/.*: ([0-9.]+) s/\1/')
bench/peer/.venv/bin/python - "$work/armctl/trajectory.csv" "$work/peer.csv" <<'PY'
import sys, numpy as np
a = np.genfromtxt(sys.argv[1], delimiter=",", names=True)
b = np.genfromtxt(sys.argv[2], delimiter=",", names=True)
d = max(np.max(np.abs(a["q1"] - b["q1"])), np.max(np.abs(a["q2"] - b["q2"])))
print(f"max |q_armctl - q_peer| = {d:.2e} rad (tolerance 1e-5)")
sys.exit(0 if d < 1e-5 else 1)
PY
echo "armctl (whole process): ${armctl_s} s"
echo "speed ratio (peer / armctl): $(echo "$peer_s / $armctl_s" | bc -l | xargs printf '%.0f')"
