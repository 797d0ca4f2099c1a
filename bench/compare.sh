#!/usr/bin/env bash
# armctl against the NumPy/SciPy peer on Experiment 1, q(0) = 0.2, 20 s at 1 ms:
# the open loop (zero torque; rtol 1e-8, atol 1e-10) and the closed loop with
# the repaired controller (scenarios/repaired/exp1-q0.2.toml; default
# tolerances rtol 1e-6, atol 1e-8). armctl is timed as a whole process with
# --no-plots (it writes its CSV); the peer's loop only (solver calls and
# controller). Checks that the positions agree at every sample within 1e-5
# rad and prints the closed-loop speed ratio on the last line.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
[ -x bench/peer/.venv/bin/python ] || bash bench/peer/setup.sh
cargo build --release --quiet
py=bench/peer/.venv/bin/python
work=$(mktemp -d)
now() { date +%s.%N; }

# Open loop.
sed -e 's/^rtol = .*/rtol = 1e-8/' -e 's/^atol = .*/atol = 1e-10/' -e 's/^duration = .*/duration = 20.0/' \
    -e 's/^q0 = .*/q0 = [0.2, 0.2]/' scenarios/basic/open-loop.toml > "$work/ol.toml"
t0=$(now); ./target/release/armctl run "$work/ol.toml" --out "$work/ol" --no-plots > /dev/null || true; t1=$(now)
ol_armctl=$(echo "$t1 - $t0" | bc -l)
ol_peer=$($py bench/peer/open_loop.py --rtol 1e-8 --atol 1e-10 --duration 20 --q0 0.2 --out "$work/ol_peer.csv" | sed -E 's/.*: ([0-9.]+) s/\1/')

# Closed loop.
t0=$(now); ./target/release/armctl run scenarios/repaired/exp1-q0.2.toml --out "$work/cl" --no-plots > /dev/null; t1=$(now)
cl_armctl=$(echo "$t1 - $t0" | bc -l)
cl_peer=$($py bench/peer/closed_loop.py --duration 20 --out "$work/cl_peer.csv" | sed -E 's/.*: ([0-9.]+) s/\1/')

$py - "$work" <<'PY'
import sys, numpy as np
w = sys.argv[1]
ok = True
for name, a, b in [("open loop", "ol/trajectory.csv", "ol_peer.csv"), ("closed loop", "cl/trajectory.csv", "cl_peer.csv")]:
    x = np.genfromtxt(f"{w}/{a}", delimiter=",", names=True)
    y = np.genfromtxt(f"{w}/{b}", delimiter=",", names=True)
    n = min(len(x), len(y))
    d = max(np.max(np.abs(x["q1"][:n] - y["q1"][:n])), np.max(np.abs(x["q2"][:n] - y["q2"][:n])))
    print(f"{name}: {n} samples, max |q_armctl - q_peer| = {d:.2e} rad (tolerance 1e-5)")
    ok &= d < 1e-5 and len(x) == len(y)
sys.exit(0 if ok else 1)
PY
printf 'open loop: armctl %.3f s (whole process), peer %.3f s: ratio %.0f\n' "$ol_armctl" "$ol_peer" "$(echo "$ol_peer / $ol_armctl" | bc -l)"
printf 'closed loop: armctl %.3f s (whole process), peer %.3f s\n' "$cl_armctl" "$cl_peer"
printf 'speed ratio (closed loop, peer / armctl): %.0f\n' "$(echo "$cl_peer / $cl_armctl" | bc -l)"
