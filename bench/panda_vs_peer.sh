#!/usr/bin/env bash
# The Panda open loop (1 s, LuGre on every joint, zero torque) against the
# Pinocchio + SciPy solve_ivp RK45 peer at rtol 1e-8 (issue 12's goal):
# both as whole processes (best of 3 for the peer, of 5 for armctl), each
# run's q(1 s) against SciPy's DOP853 at rtol 1e-11 (the committed
# reference). armctl runs a work-precision series: the peer's rtol 1e-8,
# then 1e-7, 3e-7, 5e-7 and 1e-6 (atol = rtol / 100 throughout), so the
# ratio can be read at any accuracy; the goal's accuracy is agreement with
# the reference to 1e-6 rad, and each line says whether the run is within
# it and by what margin. Needs python3 with pin, numpy, scipy ($PYTHON);
# $ARMCTL picks another armctl binary (default: the release build).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
ARMCTL=${ARMCTL:-target/release/armctl}
[ "$ARMCTL" != target/release/armctl ] || cargo build --release -q
RTOLS="1e-7 3e-7 5e-7 1e-6"
for r in $RTOLS; do
  a=$(awk -v r="$r" 'BEGIN { printf "%g", r / 100 }')
  sed -e "s/^rtol = 1e-8/rtol = $r/" -e "s/^atol = 1e-10/atol = $a/" \
    bench/pinocchio/panda_open_loop.toml > "bench/pinocchio/.panda_rtol$r.toml"
done
trap 'for r in $RTOLS; do rm -f "bench/pinocchio/.panda_rtol$r.toml"; done' EXIT
"$PYTHON" - "$PYTHON" "$ARMCTL" $RTOLS <<'PY'
import csv, json, subprocess, sys, tempfile, time
py, armctl, rtols = sys.argv[1], sys.argv[2], sys.argv[3:]
ref = json.load(open("crates/armctl/tests/data/pinocchio/panda-open-loop-dop853.json"))["q"]
err = lambda q: max(abs(a - b) for a, b in zip(q, ref))
tmp = tempfile.mkdtemp()
def best(cmd, n):
    out = []
    for _ in range(n):
        t = time.perf_counter(); subprocess.run(cmd, check=True, capture_output=True); out.append(time.perf_counter() - t)
    return min(out)
peer = best([py, "bench/pinocchio/panda_open_loop.py", "--rtol", "1e-8", "--out", tmp + "/peer.json"], 3)
p = json.load(open(tmp + "/peer.json"))
print(f"peer RK45 rtol 1e-8: {peer:.2f} s whole process ({p['wall_s']:.2f} s in solve_ivp), {p['nfev']} rhs, max |q - q_ref| {err(p['q']):.1e} rad")
bound = 1e-6
for f in ["bench/pinocchio/panda_open_loop.toml"] + [f"bench/pinocchio/.panda_rtol{r}.toml" for r in rtols]:
    t = best([armctl, "run", f, "--out", tmp + "/run", "--no-plots"], 5)
    rows = list(csv.reader(open(tmp + "/run/trajectory.csv")))
    s = json.load(open(tmp + "/run/summary.json"))
    q = [float(x) for x in rows[-1][1:8]]
    e = err(q)
    within = f"within 1e-6 rad ({bound / e:.1f}x margin)" if e <= bound else "NOT within 1e-6 rad"
    print(f"armctl {f}: {t:.4f} s ({s['solver_method']}, {s['solver_steps']} steps, {s['solver_rhs_calls']} rhs), ratio {peer / t:.0f}, max |q - q_ref| {e:.2e} rad, {within}")
PY
