#!/usr/bin/env bash
# End to end on a real Slurm (issue 18): starts a one-node cluster here
# (bench/slurm/cluster.sh), then
#  1. submits a 4-task array of scenarios/sweeps/friction-mc.toml with
#     `armctl sweep FILE --slurm 4 --out DIR --submit`, waits for the merge
#     job and compares DIR/runs.csv byte for byte (cmp) with a one-machine
#     `armctl sweep`;
#  2. submits it again held (--hold), cancels task 2 (shard 3) with scancel,
#     releases the array, checks that the merge job is left waiting
#     (DependencyNeverSatisfied) and that the merge refuses naming shard 3/4,
#     then that `armctl sweep FILE --slurm 4 --resume DIR --submit` resubmits
#     only shard 3 and its merge matches the one-machine runs.csv too.
# Every daemon it started is stopped by process id on exit.
#
# Needs root; installs slurm-wlm and munge with apt-get if they are missing.
# Exit: 0 passed, 1 failed, 77 skipped (Slurm cannot be installed or started
# here; the reason is printed). ARMCTL=PATH tests another binary (default:
# target/release/armctl, built if cargo is there).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
CLUSTER_NAME=bench/slurm/test.sh
. bench/slurm/cluster.sh

T0=$SECONDS
PASSED=0
pass() {
  PASSED=$((PASSED + 1))
  echo "ok $PASSED: $*"
}
fail() {
  echo "FAILED: $*"
  if [ -n "$CLUSTER_DIR" ]; then
    cluster_logs
    CLUSTER_KEEP=1
    echo "(files kept in $CLUSTER_DIR)"
  fi
  exit 1
}

cluster_install
if [ -z "${ARMCTL:-}" ]; then
  if command -v cargo > /dev/null; then
    cargo build --release -p armctl-cli --quiet || fail "cargo build failed"
  fi
  ARMCTL=$ROOT/target/release/armctl
fi
[ -x "$ARMCTL" ] || fail "no armctl binary at $ARMCTL (build it, or set ARMCTL)"
SWEEP=$ROOT/scenarios/sweeps/friction-mc.toml

trap cluster_stop EXIT
cluster_start
W=$CLUSTER_DIR/work
mkdir -p "$W"

# Waits until job $1 (all its array tasks) has left the queue, $2 s at most.
wait_gone() {
  local t0=$SECONDS
  while [ -n "$(squeue -h -r -j "$1" -o %i 2> /dev/null)" ]; do
    ((SECONDS - t0 < $2)) || fail "job $1 still queued after $2 s: $(squeue -h -r -j "$1")"
    sleep 0.5
  done
}
# The state of a finished job (kept by slurmctld for MinJobAge, 300 s).
job_state() { scontrol show job "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
# The ids recorded in DIR/slurm/submitted: job_id DIR array|merge [N-th].
job_id() { awk -v k="$2" -v nth="${3:-1}" '$1 == k && ++n == nth { print $2 }' "$1/slurm/submitted"; }

"$ARMCTL" sweep "$SWEEP" --out "$W/ref" --threads "$(nproc)" > /dev/null
REF=$W/ref/runs.csv

# 1. The whole path, from the sweep file to the merged results.
t=$SECONDS
"$ARMCTL" sweep "$SWEEP" --slurm 4 --out "$W/s1" --submit | tee "$W/s1.out"
A1=$(job_id "$W/s1" array)
M1=$(job_id "$W/s1" merge)
{ [ -n "$A1" ] && [ -n "$M1" ]; } || fail "no job ids recorded in $W/s1/slurm/submitted"
grep -q "array job $A1: tasks 0-3" "$W/s1.out" || fail "the array job id is not printed"
grep -q "merge job $M1: after every task of $A1" "$W/s1.out" || fail "the merge job id is not printed"
wait_gone "$A1" 120
wait_gone "$M1" 60
[ "$(job_state "$M1")" = COMPLETED ] || fail "merge job $M1 ended $(job_state "$M1"): $(cat "$W"/s1/slurm/logs/*merge* 2> /dev/null)"
cmp "$REF" "$W/s1/runs.csv" || fail "the merged runs.csv differs from the one-machine sweep's"
pass "4-task array $A1 and merge job $M1: runs.csv byte-identical to the one-machine sweep ($((SECONDS - t)) s)"

# 2. A cancelled task, the merge's refusal, and --resume.
t=$SECONDS
"$ARMCTL" sweep "$SWEEP" --slurm 4 --out "$W/s2" --submit --hold > "$W/s2.out"
A2=$(job_id "$W/s2" array)
M2=$(job_id "$W/s2" merge)
scancel "${A2}_2"
scontrol release "$A2"
wait_gone "$A2" 120
for _ in $(seq 60); do
  reason=$(squeue -h -j "$M2" -o %r 2> /dev/null || true)
  [ "$reason" = DependencyNeverSatisfied ] && break
  sleep 0.5
done
[ "$reason" = DependencyNeverSatisfied ] || fail "merge job $M2 is not left waiting (reason: ${reason:-gone})"
{ [ ! -e "$W/s2/shards/3" ] && [ -f "$W/s2/shards/4/runs.csv" ]; } || fail "task 2 was not the one cancelled"
pass "task ${A2}_2 cancelled: merge job $M2 waits with DependencyNeverSatisfied"

set +e
bash "$W/s2/slurm/merge.sbatch" > "$W/merge.out" 2> "$W/merge.err"
rc=$?
set -e
[ "$rc" = 2 ] || fail "the merge exited $rc, not 2 (bad input): $(cat "$W/merge.err")"
{ grep -q "shard 3/4 is missing" "$W/merge.err" &&
  grep -q "$W/s2/shards/3: no sweep.json" "$W/merge.err"; } ||
  fail "the merge's refusal does not name shard 3: $(cat "$W/merge.err")"
[ ! -e "$W/s2/runs.csv" ] || fail "the refused merge wrote runs.csv"
pass "merge refuses: $(cat "$W/merge.err")"

before=$(stat -c %y "$W"/s2/shards/{1,2,4}/runs.csv)
"$ARMCTL" sweep "$SWEEP" --slurm 4 --resume "$W/s2" --submit | tee "$W/resume.out"
A3=$(job_id "$W/s2" array 2)
M3=$(job_id "$W/s2" merge 2)
grep -qx "array $A3 2" "$W/s2/slurm/submitted" || fail "resume did not submit task 2 alone: $(cat "$W/s2/slurm/submitted")"
grep -q "cancelled merge job $M2" "$W/resume.out" || fail "resume did not cancel the waiting merge job $M2"
wait_gone "$A3" 120
wait_gone "$M3" 60
[ "$(job_state "$M3")" = COMPLETED ] || fail "merge job $M3 ended $(job_state "$M3")"
[ "$(job_state "$M2")" = CANCELLED ] || fail "merge job $M2 is $(job_state "$M2"), not CANCELLED"
[ "$before" = "$(stat -c %y "$W"/s2/shards/{1,2,4}/runs.csv)" ] || fail "resume re-ran complete shards"
cmp "$REF" "$W/s2/runs.csv" || fail "the merge after --resume differs from the one-machine sweep's"
pass "--resume resubmitted shard 3 alone (array $A3) and merge $M3: runs.csv byte-identical ($((SECONDS - t)) s)"

"$ARMCTL" sweep "$SWEEP" --slurm 4 --resume "$W/s2" | grep -q "nothing to resubmit" ||
  fail "a second --resume does not say there is nothing to resubmit"
pass "a second --resume has nothing to resubmit"

trap - EXIT
cluster_stop
echo "bench/slurm/test.sh: Slurm end to end in $((SECONDS - T0)) s"
echo "slurm: $PASSED passed, 0 failed"
